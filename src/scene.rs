//! The validated scene: what every stage downstream of `scene` sees. Lengths are metres,
//! the arena spans `[0, width] × [0, depth]`, angles are radians.

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use crate::geometry::Polygon;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    pub name: String,
    /// Arena extent (width along x, depth along y), metres.
    pub arena: Vector2<f64>,
    /// Domain edges that are solid walls; the others are open to the room.
    pub walls: Vec<Side>,
    /// Flight altitude: only obstacles taller than this block the drone.
    pub h_min: f64,
    pub drone_radius: f64,
    pub start: Point2<f64>,
    pub goal: Point2<f64>,
    pub obstacles: Vec<Obstacle>,
    pub fans: Vec<Fan>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    West,
    East,
    South,
    North,
}

impl Side {
    pub const ALL: [Side; 4] = [Side::West, Side::East, Side::South, Side::North];

    pub fn name(self) -> &'static str {
        match self {
            Side::West => "west",
            Side::East => "east",
            Side::South => "south",
            Side::North => "north",
        }
    }

    pub fn parse(name: &str) -> Option<Side> {
        Side::ALL.into_iter().find(|s| s.name() == name)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    pub name: String,
    pub footprint: Polygon,
    pub height: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fan {
    pub name: String,
    /// Centre of the outlet.
    pub position: Point2<f64>,
    /// Unit vector of the jet.
    pub direction: Vector2<f64>,
    pub outlet_width: f64,
    /// Jet speed the inlet is calibrated to, m/s.
    pub speed_mps: f64,
    /// The measured setting the speed came from, when the scene named one.
    pub setting: Option<FanSetting>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FanSetting {
    Low,
    High,
}

/// Anemometer readings along the jet axis of the experiment's household fans (SPEC §3,
/// "Fan Speed Measurements over Distance" of the WESPR experiment): (distance m, low m/s, high m/s).
pub const MEASURED_FAN_SPEEDS: [(f64, f64, f64); 4] = [(0.5, 4.1, 5.5), (1.0, 3.2, 3.8), (1.5, 1.7, 2.7), (3.0, 0.7, 1.8)];

impl FanSetting {
    pub const NAMES: [&'static str; 2] = ["low", "high"];

    pub fn parse(name: &str) -> Option<FanSetting> {
        [FanSetting::Low, FanSetting::High].into_iter().find(|s| s.name() == name)
    }

    pub fn name(self) -> &'static str {
        match self {
            FanSetting::Low => "low",
            FanSetting::High => "high",
        }
    }

    /// The inlet speed at which the field stage's free jet best reproduces this setting's
    /// measured profile (least squares over the four probes of [`MEASURED_FAN_SPEEDS`]), with the
    /// lattice of the committed pipelines: 1 cm cells, u_lb 0.1, TRT, Re 15.625 on L = 0.4 m.
    /// From `wespr calibrate-fan --setting high --fit-re` (best Re of 3.9–250 an octave apart:
    /// RMS error 0.14 m/s; at the original's Re 250 the best inlet leaves 1.28 m/s, because a
    /// laminar 2D jet barely decays) and `wespr calibrate-fan --setting low --re 15.625`
    /// (RMS 0.36 m/s). The low Re is an eddy viscosity: it stands in for the 3D turbulent mixing
    /// that makes a real fan's jet decay, which a 2D lattice at Re 250 does not resolve.
    pub fn calibrated_inlet_speed(self) -> f64 {
        match self {
            FanSetting::Low => 6.513,
            FanSetting::High => 8.845,
        }
    }
}

/// The Reynolds number the calibrated inlet speeds were fitted at (see
/// [`FanSetting::calibrated_inlet_speed`]); the committed pipelines' `[field] re`.
pub const CALIBRATED_RE: f64 = 15.625;

impl Scene {
    /// Speed of the fastest fan, m/s (0 without fans): the velocity scale of the wind problem.
    pub fn fastest_fan_mps(&self) -> f64 {
        self.fans.iter().map(|f| f.speed_mps).fold(0.0, f64::max)
    }

    /// Obstacles tall enough to block flight at `h_min`.
    pub fn blocking_obstacles(&self) -> impl Iterator<Item = &Obstacle> {
        self.obstacles.iter().filter(|o| o.height > self.h_min)
    }

    /// Exact clearance of `p` (negative inside an obstacle or outside the arena) and what it is
    /// measured to: the nearest blocking obstacle's name, or the arena edge's side.
    pub fn clearance(&self, p: Point2<f64>) -> (f64, &str) {
        let edges = [(p.x, Side::West), (self.arena.x - p.x, Side::East), (p.y, Side::South), (self.arena.y - p.y, Side::North)];
        let (edge_distance, side) = edges.into_iter().fold((f64::INFINITY, Side::West), |a, b| if b.0 < a.0 { b } else { a });
        let mut nearest = (edge_distance, side.name());
        for obstacle in self.blocking_obstacles() {
            let d = obstacle.footprint.signed_distance(p);
            if d < nearest.0 {
                nearest = (d, obstacle.name.as_str());
            }
        }
        nearest
    }

    pub fn in_arena(&self, p: Point2<f64>) -> bool {
        (0.0..=self.arena.x).contains(&p.x) && (0.0..=self.arena.y).contains(&p.y)
    }
}
