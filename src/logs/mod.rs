//! Flight log importers and the uSD writer: every format becomes a [`crate::flight::FlightLog`].
