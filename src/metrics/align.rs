//! Where a recorded flight's planned path starts on the log's clock, and where the arena's
//! origin is in the log's frame.
//!
//! A simulated flight starts its path at t = 0 in the arena's frame. A real one does not: the
//! uSD log starts on the ground, the Crazyflie takes off, hovers, then starts the trajectory
//! (`wespr export trajectory`'s script waits [`TAKEOFF_HOLD_S`] after take-off), and with a Flow
//! deck it flies relative to its take-off point. [`align`] finds the path's start by fitting the
//! log's horizontal track (its setpoints when it has them, else its positions) to the planned
//! path, over start times from the take-off on; a log whose horizontal position at take-off is
//! at the origin while the path starts elsewhere is taken to be in take-off-relative
//! coordinates and moved to the path's start.
//!
//! Fitting the positions (no setpoints) absorbs any steady lag of the drone behind its
//! setpoint into the offset, so the tracking errors measured after it are a lower bound;
//! [`Alignment::describe`] says which fit was used.

use nalgebra::{Vector2, Vector3};

use crate::flight::{FlightLog, Source};
use crate::plan::PlanSet;
use crate::plan::planner::Sample;

/// A rise above the first logged height that counts as take-off (m): above the Flow deck's
/// ~1 cm noise, below any hover height.
pub const TAKEOFF_RISE_M: f64 = 0.05;
/// What the exported fly script holds between take-off and the trajectory's start (s); stated
/// for readers, the fit does not assume it.
pub const TAKEOFF_HOLD_S: f64 = 1.0;
/// A horizontal position this close to (0, 0) at take-off reads as take-off-relative (m).
const ORIGIN_TOLERANCE_M: f64 = 0.05;
/// ...when the path starts at least this far from (0, 0) (m).
const ORIGIN_MIN_START_M: f64 = 0.25;
/// The coarse and fine steps of the offset search (s).
const COARSE_STEP_S: f64 = 0.02;
const FINE_STEP_S: f64 = 0.001;

/// What the offset was fitted on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// A simulated flight: its path starts at t = 0 by construction.
    Simulated,
    /// The log's setpoints against the path.
    Setpoints,
    /// The log's positions against the path (no setpoints logged).
    Positions,
}

/// What the start-time search began from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Takeoff {
    /// The height rose by [`TAKEOFF_RISE_M`] at this time.
    Position(f64),
    /// The motors spun up at this time (the height never rose: e.g. a log of only the hover).
    Thrust(f64),
    /// The log starts in the air: searched from its first sample.
    InTheAir,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// Log time at which the path starts (s).
    pub offset_s: f64,
    /// Added to the log's horizontal positions to put them in the arena's frame (m).
    pub origin: Vector2<f64>,
    pub method: Method,
    pub takeoff: Takeoff,
    /// Mean horizontal distance between the fitted track and the path at the offset (m).
    pub residual_m: f64,
}

impl Alignment {
    /// The flight as logged (a simulated one).
    pub const AS_LOGGED: Alignment =
        Alignment { offset_s: 0.0, origin: Vector2::new(0.0, 0.0), method: Method::Simulated, takeoff: Takeoff::InTheAir, residual_m: 0.0 };

    /// Whether the flight is used as logged.
    pub fn is_identity(&self) -> bool {
        self.offset_s == 0.0 && self.origin == Vector2::zeros()
    }

    /// One line for the report: which fit, from where, the offset and what moved.
    pub fn describe(&self) -> String {
        let fit = match self.method {
            Method::Simulated => return "simulated: the path starts at t = 0".into(),
            Method::Setpoints => "setpoints fitted to the path",
            Method::Positions => "positions fitted to the path (no setpoints: a steady lag is absorbed)",
        };
        let from = match self.takeoff {
            Takeoff::Position(t) => format!("take-off at {t:.2} s (height)"),
            Takeoff::Thrust(t) => format!("take-off at {t:.2} s (motors)"),
            Takeoff::InTheAir => "log starts in the air".into(),
        };
        let moved = if self.origin == Vector2::zeros() {
            String::new()
        } else {
            format!("; take-off-relative, moved by ({:.2}, {:.2}) m", self.origin.x, self.origin.y)
        };
        format!("{fit}; {from}; path starts at {:.3} s, mean residual {:.3} m{moved}", self.offset_s, self.residual_m)
    }

    /// The flight on the path's clock (t = 0 at the path's start) and in the arena's frame.
    pub fn apply(&self, flight: &mut FlightLog) {
        if self.is_identity() {
            return;
        }
        let (dt, shift) = (self.offset_s, Vector3::new(self.origin.x, self.origin.y, 0.0));
        for s in &mut flight.pose {
            s.t -= dt;
            s.position += shift;
        }
        for s in &mut flight.setpoint {
            s.t -= dt;
            s.position += shift;
        }
        flight.velocity.iter_mut().for_each(|s| s.t -= dt);
        flight.motors.iter_mut().for_each(|s| s.t -= dt);
        flight.events.iter_mut().for_each(|e| e.t -= dt);
        flight.extra.iter_mut().flat_map(|(_, series)| series.iter_mut()).for_each(|p| p.0 -= dt);
    }
}

/// The alignment of `flight` to the planned path `samples` flown at `altitude` (see the module
/// docs). A simulated flight, or a path without samples, is used as it is.
pub fn align(flight: &FlightLog, samples: &[Sample], altitude: f64) -> Alignment {
    if matches!(flight.meta.source, Source::Simulated { .. }) || samples.is_empty() || flight.pose.is_empty() {
        return Alignment::AS_LOGGED;
    }
    let takeoff = takeoff(flight, altitude);
    let start = match takeoff {
        Takeoff::Position(t) | Takeoff::Thrust(t) => t,
        Takeoff::InTheAir => flight.pose[0].t,
    };
    let (method, track): (Method, Vec<(f64, Vector2<f64>)>) = if flight.setpoint.len() >= 2 {
        (Method::Setpoints, flight.setpoint.iter().map(|s| (s.t, s.position.xy())).collect())
    } else {
        (Method::Positions, flight.pose.iter().map(|s| (s.t, s.position.xy())).collect())
    };
    let path_start = samples[0].position.coords;
    let at_takeoff = interpolate(&track, start);
    let origin = if at_takeoff.norm() <= ORIGIN_TOLERANCE_M && path_start.norm() >= ORIGIN_MIN_START_M { path_start } else { Vector2::zeros() };

    // Every 20 ms of the path; the mean distance to the log's track started at `offset`.
    let step = (samples.len() / ((samples[samples.len() - 1].t - samples[0].t) / COARSE_STEP_S).max(1.0) as usize).max(1);
    let probes: Vec<&Sample> = samples.iter().step_by(step).collect();
    let cost = |offset: f64| {
        probes.iter().map(|s| (interpolate(&track, offset + s.t) + origin - s.position.coords).norm()).sum::<f64>() / probes.len() as f64
    };
    let duration = samples[samples.len() - 1].t;
    let last = track[track.len() - 1].0;
    let latest = (last - duration).max(start);
    let best = |from: f64, to: f64, step: f64| {
        let n = ((to - from) / step).floor().max(0.0) as usize;
        (0..=n).map(|k| from + k as f64 * step).map(|t| (cost(t), t)).min_by(|a, b| a.0.total_cmp(&b.0)).expect("at least one candidate")
    };
    let (_, coarse) = best(start, latest, COARSE_STEP_S);
    let (residual_m, fine) = best((coarse - COARSE_STEP_S).max(start), (coarse + COARSE_STEP_S).min(latest), FINE_STEP_S);
    Alignment { offset_s: fine, origin, method, takeoff, residual_m }
}

/// `flight` moved onto its planner's path in `plans` (as logged when it has no planner or
/// the plans no such path), and how.
pub fn align_to_plan(mut flight: FlightLog, plans: &PlanSet, altitude: f64) -> (FlightLog, Alignment) {
    let samples = flight.meta.planner.and_then(|p| plans.get(p)).map_or(&[][..], |path| path.samples.as_slice());
    let alignment = align(&flight, samples, altitude);
    alignment.apply(&mut flight);
    (flight, alignment)
}

/// When the flight left the ground: its height rising [`TAKEOFF_RISE_M`] above the first
/// logged height (when that is below half the flight altitude), else its motors reaching half
/// their median over the log.
fn takeoff(flight: &FlightLog, altitude: f64) -> Takeoff {
    let z0 = flight.pose[0].position.z;
    if z0 >= 0.5 * altitude {
        return Takeoff::InTheAir;
    }
    if let Some(s) = flight.pose.iter().find(|s| s.position.z > z0 + TAKEOFF_RISE_M) {
        return Takeoff::Position(s.t);
    }
    let mut sums: Vec<f64> = flight.motors.iter().map(|m| m.motors.iter().sum()).collect();
    if sums.is_empty() {
        return Takeoff::InTheAir;
    }
    sums.sort_by(f64::total_cmp);
    let half_median = 0.5 * sums[sums.len() / 2];
    match flight.motors.iter().find(|m| m.motors.iter().sum::<f64>() > half_median && half_median > 0.0) {
        Some(m) => Takeoff::Thrust(m.t),
        None => Takeoff::InTheAir,
    }
}

/// The track's position at `t`, linear between samples and held at its ends.
fn interpolate(track: &[(f64, Vector2<f64>)], t: f64) -> Vector2<f64> {
    let k = track.partition_point(|p| p.0 <= t);
    match k {
        0 => track[0].1,
        k if k == track.len() => track[k - 1].1,
        k => {
            let ((t0, a), (t1, b)) = (track[k - 1], track[k]);
            let u = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
            a + (b - a) * u
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flight::{FlightMeta, MotorSample, PoseSample, SetpointSample};
    use nalgebra::{Point2, UnitQuaternion};

    /// A straight 2 s path from (1, 0.5) to (2, 0.5) at 100 Hz.
    fn path() -> Vec<Sample> {
        (0..=200)
            .map(|k| {
                let t = k as f64 * 0.01;
                Sample {
                    t,
                    position: Point2::new(1.0 + 0.5 * t, 0.5),
                    velocity: Vector2::new(0.5, 0.0),
                    acceleration: Vector2::zeros(),
                    jerk: Vector2::zeros(),
                    snap: Vector2::zeros(),
                    wind: Vector2::zeros(),
                }
            })
            .collect()
    }

    /// A real-looking log: 0.8 s on the ground, 1.5 s climb to 0.4 m, hold, the path from
    /// `start` s on (`lag` s behind it), hover; positions relative to take-off when `relative`.
    fn log(start: f64, lag: f64, relative: bool, setpoints: bool) -> FlightLog {
        let meta = FlightMeta { planner: None, condition: None, trial: None, source: Source::imported("log", "usd", b"") };
        let mut f = FlightLog::empty(meta);
        let origin = if relative { Vector2::new(1.0, 0.5) } else { Vector2::zeros() };
        let xy = |t: f64| Vector2::new(1.0 + 0.5 * (t - start).clamp(0.0, 2.0), 0.5) - origin;
        for k in 0..800 {
            let t = 10.0 + k as f64 * 0.01; // the Crazyflie clock need not start at 0
            let z = (0.4 * (t - 10.8) / 1.5).clamp(0.0, 0.4);
            let p = xy(t - lag);
            f.pose.push(PoseSample { t, position: Vector3::new(p.x, p.y, z), orientation: UnitQuaternion::identity() });
            if setpoints {
                let s = xy(t);
                f.setpoint.push(SetpointSample {
                    t,
                    position: Vector3::new(s.x, s.y, z),
                    velocity: Vector3::zeros(),
                    acceleration: Vector3::zeros(),
                    yaw: 0.0,
                });
            }
            let m = if t < 10.7 { 0.0 } else { 40000.0 };
            f.motors.push(MotorSample { t, motors: [m; 4] });
        }
        f
    }

    #[test]
    fn setpoints_give_the_path_start_to_the_millisecond_and_keep_the_lag() {
        let a = align(&log(13.3, 0.15, false, true), &path(), 0.4);
        assert_eq!(a.method, Method::Setpoints);
        assert!(matches!(a.takeoff, Takeoff::Position(t) if (t - 10.99).abs() < 0.011), "{a:?}");
        assert!((a.offset_s - 13.3).abs() <= 0.0011, "{a:?}");
        assert_eq!(a.origin, Vector2::zeros());
        assert!(a.residual_m < 1e-3, "{a:?}");
    }

    #[test]
    fn positions_alone_absorb_the_lag_and_say_so() {
        let a = align(&log(13.3, 0.15, false, false), &path(), 0.4);
        assert_eq!(a.method, Method::Positions);
        assert!((a.offset_s - 13.45).abs() <= 0.0011, "{a:?}");
        assert!(a.describe().contains("lag is absorbed"), "{}", a.describe());
    }

    #[test]
    fn a_take_off_relative_log_is_moved_to_the_path_start() {
        let mut f = log(12.5, 0.0, true, false);
        let a = align(&f, &path(), 0.4);
        assert_eq!(a.origin, Vector2::new(1.0, 0.5));
        assert!((a.offset_s - 12.5).abs() <= 0.0011, "{a:?}");
        a.apply(&mut f);
        let at = |t: f64| f.pose.iter().find(|s| s.t >= t - 1e-9).unwrap().position;
        assert!((at(1.0) - Vector3::new(1.5, 0.5, 0.4)).norm() < 0.01, "{:?}", at(1.0));
        assert!(a.describe().contains("take-off-relative"));
    }

    #[test]
    fn thrust_finds_take_off_when_the_height_never_rises() {
        let mut f = log(13.0, 0.0, false, true);
        f.pose.iter_mut().for_each(|s| s.position.z = 0.0);
        let a = align(&f, &path(), 0.4);
        assert!(matches!(a.takeoff, Takeoff::Thrust(t) if (t - 10.7).abs() < 0.011), "{a:?}");
        assert!((a.offset_s - 13.0).abs() <= 0.0011);
    }

    #[test]
    fn simulated_flights_are_left_as_they_are() {
        let mut f = log(13.0, 0.0, false, true);
        f.meta.source = Source::Simulated { seed: 1 };
        let a = align(&f, &path(), 0.4);
        assert!(a.is_identity());
        let before = f.clone();
        a.apply(&mut f);
        assert_eq!(f, before);
    }
}
