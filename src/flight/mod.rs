//! Flights: the canonical flight record every source produces (simulator, log importers), and
//! the Crazyflie simulator that flies planned paths through the wind field.

pub mod compensation;
pub mod controller;
pub mod gust;
pub mod log;
pub mod sim;

pub use log::{Condition, Event, EventKind, FlightId, FlightLog, FlightMeta, MotorSample, PoseSample, SetpointSample, Source, VelocitySample};
