//! The canonical flight record: what the `flight` artifact stores and every importer produces.
//! SI units, world frame (x east, y north, z up), time in seconds from the log's start.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::plan::Planner;

/// Fans off or on (SPEC §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Condition {
    NoWind,
    Wind,
}

impl Condition {
    pub const ALL: [Condition; 2] = [Condition::NoWind, Condition::Wind];

    pub fn name(self) -> &'static str {
        match self {
            Condition::NoWind => "no_wind",
            Condition::Wind => "wind",
        }
    }

    pub fn parse(name: &str) -> Option<Condition> {
        Condition::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// Which flight of the experiment a log is. Its text, `<planner>-<condition>-<trial>` (e.g.
/// `base-wind-03`), names the simulator's flight files and is what the importers read from a
/// log's file name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct FlightId {
    pub planner: Planner,
    pub condition: Condition,
    pub trial: u32,
}

impl std::fmt::Display for FlightId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}-{}-{:02}", self.planner.name(), self.condition.name(), self.trial)
    }
}

impl std::str::FromStr for FlightId {
    type Err = String;

    fn from_str(s: &str) -> Result<FlightId, String> {
        let mut parts = s.splitn(3, '-');
        let mut next = || parts.next().unwrap_or_default();
        let (planner, condition, trial) = (next(), next(), next());
        let planner = Planner::parse(planner).ok_or_else(|| format!("{s:?}: {planner:?} is not a planner"))?;
        let condition = Condition::parse(condition).ok_or_else(|| format!("{s:?}: {condition:?} is not a condition (no_wind, wind)"))?;
        let trial = trial.parse().map_err(|_| format!("{s:?}: {trial:?} is not a trial number"))?;
        Ok(FlightId { planner, condition, trial })
    }
}

/// Where a flight came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Source {
    Simulated {
        seed: u64,
    },
    /// `format` is the importer's name ("usd", "cfclient_csv", "rosbag2", "mocap_csv");
    /// `blake3` the hash of the imported file's bytes; `damage` what a salvaged log lost
    /// (`None`: read whole).
    Imported {
        file: String,
        format: String,
        blake3: String,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        damage: Option<String>,
    },
}

impl Source {
    /// An intact imported file.
    pub fn imported(file: &str, format: &str, bytes: &[u8]) -> Source {
        Source::Imported { file: file.to_owned(), format: format.to_owned(), blake3: blake3::hash(bytes).to_hex().to_string(), damage: None }
    }

    /// The importer's name with "(damaged)" for a salvaged log; "simulated".
    pub fn label(&self) -> String {
        match self {
            Source::Simulated { .. } => "simulated".into(),
            Source::Imported { format, damage: None, .. } => format.clone(),
            Source::Imported { format, damage: Some(_), .. } => format!("{format} (damaged)"),
        }
    }
}

/// What the flight was: which path, fans off or on, which trial. Importers leave the first
/// three unset unless the user or the log says.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightMeta {
    pub planner: Option<Planner>,
    pub condition: Option<Condition>,
    pub trial: Option<u32>,
    pub source: Source,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseSample {
    pub t: f64,
    pub position: Vector3<f64>,
    pub orientation: UnitQuaternion<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VelocitySample {
    pub t: f64,
    pub velocity: Vector3<f64>,
}

/// The reference the controller was asked to track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SetpointSample {
    pub t: f64,
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub acceleration: Vector3<f64>,
    pub yaw: f64,
}

/// Motor commands: thrust per motor in newtons when simulated; the logged values as they are
/// (e.g. PWM 0–65535) when imported — `FlightLog::motor_unit` says which.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotorSample {
    pub t: f64,
    pub motors: [f64; 4],
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    Takeoff,
    Collision,
    Landing,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub t: f64,
    pub kind: EventKind,
    /// e.g. what was hit.
    pub detail: String,
}

/// One flight. Streams are sorted by time; any may be empty (a motion-capture log has only poses).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightLog {
    pub meta: FlightMeta,
    pub pose: Vec<PoseSample>,
    pub velocity: Vec<VelocitySample>,
    pub setpoint: Vec<SetpointSample>,
    pub motors: Vec<MotorSample>,
    /// "N" (simulated thrust per motor) or what the source logged ("pwm", …).
    pub motor_unit: String,
    pub events: Vec<Event>,
    /// Every other logged variable, by its full name ("pm.vbat"), as (t, value) pairs.
    pub extra: Vec<(String, Vec<(f64, f64)>)>,
}

impl FlightLog {
    pub fn empty(meta: FlightMeta) -> FlightLog {
        FlightLog { meta, pose: vec![], velocity: vec![], setpoint: vec![], motors: vec![], motor_unit: String::new(), events: vec![], extra: vec![] }
    }

    pub fn collided(&self) -> bool {
        self.events.iter().any(|e| e.kind == EventKind::Collision)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every flight's name reads back as the flight, and a name that is not one says which part
    /// is wrong.
    #[test]
    fn flight_ids_round_trip_through_their_names() {
        for planner in Planner::ALL {
            for condition in Condition::ALL {
                for trial in [0, 7, 123] {
                    let id = FlightId { planner, condition, trial };
                    assert_eq!(id.to_string().parse::<FlightId>(), Ok(id));
                }
            }
        }
        assert_eq!(FlightId { planner: Planner::Base, condition: Condition::Wind, trial: 3 }.to_string(), "base-wind-03");
        assert!("base-wind-x".parse::<FlightId>().unwrap_err().contains("trial"));
        assert!("base-gale-01".parse::<FlightId>().unwrap_err().contains("condition"));
        assert!("nobody-wind-01".parse::<FlightId>().unwrap_err().contains("planner"));
        assert!("base-wind".parse::<FlightId>().is_err());
    }
}
