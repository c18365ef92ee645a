//! Flights: the canonical flight record every source produces (simulator, log importers), and
//! the Crazyflie simulator that flies planned paths through the wind field.

pub mod log;

pub use log::{Condition, Event, EventKind, FlightLog, FlightMeta, MotorSample, PoseSample, SetpointSample, Source, VelocitySample};
