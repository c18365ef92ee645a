//! Named time series (Crazyflie log variables such as `stateEstimate.x`) → [`FlightLog`]: the
//! mapping shared by the uSD and cfclient-CSV importers.
//!
//! | variables | becomes |
//! |---|---|
//! | `stateEstimate.x/y/z` (m) | [`FlightLog::pose`] position |
//! | `stateEstimate.qx/qy/qz/qw`, else `stateEstimate.roll/pitch/yaw`, else `stabilizer.roll/pitch/yaw` (degrees), else identity | pose orientation |
//! | `stateEstimate.vx/vy/vz` (m/s) | [`FlightLog::velocity`] |
//! | `ctrltarget.x/y/z`, `.vx/vy/vz`, `.ax/ay/az` (SI), `ctrltarget.yaw` (degrees) | [`FlightLog::setpoint`] (yaw in radians) |
//! | `motor.m1..m4` | [`FlightLog::motors`], `motor_unit` "pwm" |
//! | everything else | [`FlightLog::extra`] (merged by name, sorted by time) |
//!
//! **Sampling.** A stream (pose, velocity, setpoint, motors) has one sample at each time its
//! *anchor* is logged: the first of its components that is present, in the order of the table
//! (`stateEstimate.x`, then `.y`, `.z`; `vx`; `ctrltarget.x`, …; `motor.m1`). Every other
//! component is sampled at that time by its nearest *earlier or equal* logged value (zero-order
//! hold); before its first sample it takes its first value. A component that is never logged is 0
//! (a stream's missing orientation is the identity). A stream none of whose components is
//! logged is empty, and its variables (e.g. orientation without any position) stay in `extra`.
//! The quaternion is used only when all four components are present; the Euler angles
//! of one group are used when any of them is present (missing angles 0).
//!
//! **Euler angles.** The Crazyflie firmware logs attitude in degrees, roll/pitch/yaw about the
//! body x/y/z axes, composed as yaw·pitch·roll (ZYX, the same as
//! [`UnitQuaternion::from_euler_angles`]), but in its "legacy CF2" convention the logged pitch
//! has the opposite sign (positive = nose up). This module assumes that *both*
//! `stabilizer.pitch` and `stateEstimate.pitch` carry that inverted sign (in the firmware both
//! log the same `state.attitude.pitch`) and negates them; see [`orientation_from_logged_euler`].
//! The quaternion `stateEstimate.q*` is not inverted and is used as is (normalized).
//!
//! **Time.** Every output time is the logged time minus `t0` (the importers pass the log's
//! earliest timestamp, so flights start at 0). Samples with a non-finite time are dropped.

use std::collections::HashMap;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::flight::{FlightLog, FlightMeta, MotorSample, PoseSample, SetpointSample, VelocitySample};
use crate::logs::Imported;

/// One variable's samples: (time in seconds, value).
pub type Series = Vec<(f64, f64)>;

pub const POSITION: [&str; 3] = ["stateEstimate.x", "stateEstimate.y", "stateEstimate.z"];
/// x, y, z, w.
pub const QUATERNION: [&str; 4] = ["stateEstimate.qx", "stateEstimate.qy", "stateEstimate.qz", "stateEstimate.qw"];
pub const ESTIMATE_EULER: [&str; 3] = ["stateEstimate.roll", "stateEstimate.pitch", "stateEstimate.yaw"];
pub const STABILIZER_EULER: [&str; 3] = ["stabilizer.roll", "stabilizer.pitch", "stabilizer.yaw"];
pub const VELOCITY: [&str; 3] = ["stateEstimate.vx", "stateEstimate.vy", "stateEstimate.vz"];
/// Position, velocity, acceleration, yaw (degrees), in this order.
pub const SETPOINT: [&str; 10] = [
    "ctrltarget.x",
    "ctrltarget.y",
    "ctrltarget.z",
    "ctrltarget.vx",
    "ctrltarget.vy",
    "ctrltarget.vz",
    "ctrltarget.ax",
    "ctrltarget.ay",
    "ctrltarget.az",
    "ctrltarget.yaw",
];
pub const MOTORS: [&str; 4] = ["motor.m1", "motor.m2", "motor.m3", "motor.m4"];
/// [`FlightLog::motor_unit`] of `motor.m*` values.
pub const MOTOR_UNIT: &str = "pwm";

/// Orientation from Crazyflie-logged roll, pitch, yaw in degrees, where the logged pitch has
/// the inverted ("legacy CF2") sign: the rotation is `Rz(yaw)·Ry(−pitch)·Rx(roll)`.
pub fn orientation_from_logged_euler(roll_deg: f64, logged_pitch_deg: f64, yaw_deg: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(roll_deg.to_radians(), -logged_pitch_deg.to_radians(), yaw_deg.to_radians())
}

/// Orientation from logged quaternion components, normalized; the identity where they are
/// not finite or (nearly) zero.
pub fn orientation_from_quaternion(x: f64, y: f64, z: f64, w: f64) -> UnitQuaternion<f64> {
    let q = Quaternion::new(w, x, y, z);
    let norm = q.norm();
    if !norm.is_finite() || norm < 1e-9 { UnitQuaternion::identity() } else { UnitQuaternion::new_unchecked(q / norm) }
}

/// The earliest finite time in any series.
pub fn earliest_time(vars: &[(String, Series)]) -> Option<f64> {
    vars.iter().flat_map(|(_, s)| s.iter().map(|p| p.0)).filter(|t| t.is_finite()).min_by(f64::total_cmp)
}

/// Map named series to a flight (see the module docs); `notes` say which orientation source was
/// used and what was dropped. Duplicate names are merged (e.g. one variable logged in two uSD
/// event types).
pub fn to_flight(vars: Vec<(String, Series)>, meta: FlightMeta, t0: f64) -> Imported {
    let mut notes = Vec::new();
    let mut order: Vec<String> = Vec::new();
    let mut by_name: HashMap<String, Series> = HashMap::new();
    let mut dropped = 0usize;
    for (name, series) in vars {
        let before = series.len();
        let series: Series = series.into_iter().filter(|p| p.0.is_finite()).map(|(t, v)| (t - t0, v)).collect();
        dropped += before - series.len();
        match by_name.get_mut(&name) {
            Some(existing) => existing.extend(series),
            None => {
                order.push(name.clone());
                by_name.insert(name, series);
            }
        }
    }
    if dropped > 0 {
        notes.push(format!("dropped {} with a non-finite time", crate::text::count(dropped, "sample", "samples")));
    }
    for series in by_name.values_mut() {
        series.sort_by(|a, b| a.0.total_cmp(&b.0));
    }

    let mut flight = FlightLog::empty(meta);

    // Pose.
    let position = take(&mut by_name, &POSITION);
    if let Some(times) = anchor_times(&position) {
        let quaternion = take(&mut by_name, &QUATERNION);
        let orientation: Box<dyn Fn(f64) -> UnitQuaternion<f64>> = if quaternion.iter().all(Option::is_some) {
            notes.push("orientation from stateEstimate.qx/qy/qz/qw".into());
            Box::new(move |t| {
                let [x, y, z, w] = [0, 1, 2, 3].map(|i| sample(&quaternion[i], t));
                orientation_from_quaternion(x, y, z, w)
            })
        } else {
            restore(&mut by_name, &QUATERNION, quaternion);
            let estimate = take(&mut by_name, &ESTIMATE_EULER);
            let euler = if estimate.iter().any(Option::is_some) {
                Some(("stateEstimate", estimate))
            } else {
                restore(&mut by_name, &ESTIMATE_EULER, estimate);
                let stabilizer = take(&mut by_name, &STABILIZER_EULER);
                if stabilizer.iter().any(Option::is_some) {
                    Some(("stabilizer", stabilizer))
                } else {
                    restore(&mut by_name, &STABILIZER_EULER, stabilizer);
                    None
                }
            };
            match euler {
                Some((group, angles)) => {
                    notes.push(format!("orientation from {group}.roll/pitch/yaw (degrees, logged pitch sign inverted)"));
                    Box::new(move |t| orientation_from_logged_euler(sample(&angles[0], t), sample(&angles[1], t), sample(&angles[2], t)))
                }
                None => {
                    notes.push("no orientation logged: identity".into());
                    Box::new(|_| UnitQuaternion::identity())
                }
            }
        };
        flight.pose = times
            .iter()
            .map(|&t| PoseSample { t, position: Vector3::from([0, 1, 2].map(|i| sample(&position[i], t))), orientation: orientation(t) })
            .collect();
    }

    let velocity = take(&mut by_name, &VELOCITY);
    if let Some(times) = anchor_times(&velocity) {
        flight.velocity = times.iter().map(|&t| VelocitySample { t, velocity: Vector3::from([0, 1, 2].map(|i| sample(&velocity[i], t))) }).collect();
    }

    let setpoint = take(&mut by_name, &SETPOINT);
    if let Some(times) = anchor_times(&setpoint) {
        flight.setpoint = times
            .iter()
            .map(|&t| {
                let v = |i: usize| sample(&setpoint[i], t);
                SetpointSample {
                    t,
                    position: Vector3::new(v(0), v(1), v(2)),
                    velocity: Vector3::new(v(3), v(4), v(5)),
                    acceleration: Vector3::new(v(6), v(7), v(8)),
                    yaw: v(9).to_radians(),
                }
            })
            .collect();
    }

    let motors = take(&mut by_name, &MOTORS);
    if let Some(times) = anchor_times(&motors) {
        flight.motors = times.iter().map(|&t| MotorSample { t, motors: [0, 1, 2, 3].map(|i| sample(&motors[i], t)) }).collect();
        flight.motor_unit = MOTOR_UNIT.into();
    }

    flight.extra = order.into_iter().filter_map(|name| by_name.remove(&name).map(|s| (name, s))).collect();
    Imported { flight, notes }
}

/// Remove the series of `names` (in that order) from `by_name`.
fn take(by_name: &mut HashMap<String, Series>, names: &[&str]) -> Vec<Option<Series>> {
    names.iter().map(|n| by_name.remove(*n)).collect()
}

/// Put series taken for a stream that was not formed back, so they end up in `extra`.
fn restore(by_name: &mut HashMap<String, Series>, names: &[&str], taken: Vec<Option<Series>>) {
    for (name, series) in names.iter().zip(taken) {
        if let Some(series) = series {
            by_name.insert((*name).to_string(), series);
        }
    }
}

/// The times of the first present component (the anchor); `None` when none is present.
fn anchor_times(components: &[Option<Series>]) -> Option<Vec<f64>> {
    components.iter().flatten().next().map(|s| s.iter().map(|p| p.0).collect())
}

/// The value at time `t`: the last sample at or before `t`, else the first sample; 0 when the
/// component was never logged.
fn sample(series: &Option<Series>, t: f64) -> f64 {
    let Some(s) = series else { return 0.0 };
    match s.partition_point(|p| p.0 <= t) {
        0 => s.first().map_or(0.0, |p| p.1),
        i => s[i - 1].1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flight::Source;

    fn meta() -> FlightMeta {
        FlightMeta { planner: None, condition: None, trial: None, source: Source::Simulated { seed: 0 } }
    }

    fn var(name: &str, s: &[(f64, f64)]) -> (String, Series) {
        (name.to_string(), s.to_vec())
    }

    #[test]
    fn streams_are_anchored_on_x_and_other_components_hold_earlier_values() {
        let vars = vec![
            var("stateEstimate.x", &[(1.0, 1.0), (2.0, 2.0), (3.0, 3.0)]),
            // y logged at other times: 1.5 → held at 2.0; before its first sample → first value.
            var("stateEstimate.y", &[(1.5, 10.0), (2.5, 20.0)]),
            var("stateEstimate.vx", &[(1.0, 0.5)]),
            var("pm.vbat", &[(2.0, 3.7), (1.0, 3.8)]),
        ];
        let out = to_flight(vars, meta(), 1.0);
        let f = &out.flight;
        assert_eq!(f.pose.iter().map(|p| p.t).collect::<Vec<_>>(), vec![0.0, 1.0, 2.0]);
        assert_eq!(f.pose.iter().map(|p| p.position.y).collect::<Vec<_>>(), vec![10.0, 10.0, 20.0]);
        assert!(f.pose.iter().all(|p| p.position.z == 0.0 && p.orientation == UnitQuaternion::identity()));
        assert_eq!(f.velocity.len(), 1);
        assert_eq!(f.velocity[0].velocity, Vector3::new(0.5, 0.0, 0.0));
        assert!(f.setpoint.is_empty() && f.motors.is_empty() && f.motor_unit.is_empty());
        assert_eq!(f.extra, vec![var("pm.vbat", &[(0.0, 3.8), (1.0, 3.7)])]);
        assert!(out.notes.iter().any(|n| n.contains("identity")));
    }

    #[test]
    fn anchor_falls_back_to_first_present_component() {
        let out = to_flight(vec![var("stateEstimate.z", &[(0.0, 1.0), (1.0, 2.0)]), var("ctrltarget.yaw", &[(0.0, 90.0)])], meta(), 0.0);
        assert_eq!(out.flight.pose.len(), 2);
        assert_eq!(out.flight.pose[1].position, Vector3::new(0.0, 0.0, 2.0));
        assert_eq!(out.flight.setpoint.len(), 1);
        assert!((out.flight.setpoint[0].yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(out.flight.setpoint[0].position, Vector3::zeros());
    }

    #[test]
    fn quaternion_beats_euler_and_is_normalized() {
        let vars = vec![
            var("stateEstimate.x", &[(0.0, 0.0)]),
            var("stateEstimate.qx", &[(0.0, 0.0)]),
            var("stateEstimate.qy", &[(0.0, 0.0)]),
            var("stateEstimate.qz", &[(0.0, 2.0)]),
            var("stateEstimate.qw", &[(0.0, 2.0)]),
            var("stabilizer.yaw", &[(0.0, 10.0)]),
        ];
        let out = to_flight(vars, meta(), 0.0);
        let q = out.flight.pose[0].orientation;
        assert!((q.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((q.axis().unwrap().z - 1.0).abs() < 1e-12);
        // Euler variables not used for orientation are kept.
        assert_eq!(out.flight.extra.len(), 1);
        assert_eq!(out.flight.extra[0].0, "stabilizer.yaw");
    }

    #[test]
    fn partial_quaternion_falls_back_to_stabilizer_euler_with_inverted_pitch() {
        let vars = vec![
            var("stateEstimate.x", &[(0.0, 0.0)]),
            var("stateEstimate.qw", &[(0.0, 1.0)]),
            var("stabilizer.roll", &[(0.0, 0.0)]),
            var("stabilizer.pitch", &[(0.0, 30.0)]),
            var("stabilizer.yaw", &[(0.0, 0.0)]),
        ];
        let out = to_flight(vars, meta(), 0.0);
        let (r, p, y) = out.flight.pose[0].orientation.euler_angles();
        assert!(r.abs() < 1e-12 && y.abs() < 1e-12);
        assert!((p + 30f64.to_radians()).abs() < 1e-12, "logged +30° pitch is −30° about y: {p}");
        // Logged pitch +30 (nose up): the body x axis points up.
        assert!((out.flight.pose[0].orientation * Vector3::x()).z > 0.0);
        assert_eq!(out.flight.extra, vec![var("stateEstimate.qw", &[(0.0, 1.0)])]);
        assert!(out.notes.iter().any(|n| n.contains("stabilizer.roll/pitch/yaw")));
    }

    #[test]
    fn orientation_without_position_stays_extra_and_duplicates_merge() {
        let vars = vec![var("stabilizer.roll", &[(2.0, 1.0)]), var("motor.m3", &[(1.0, 7.0)]), var("stabilizer.roll", &[(1.0, 2.0)])];
        let out = to_flight(vars, meta(), 0.0);
        assert!(out.flight.pose.is_empty());
        assert_eq!(out.flight.extra, vec![var("stabilizer.roll", &[(1.0, 2.0), (2.0, 1.0)])]);
        assert_eq!(out.flight.motors, vec![MotorSample { t: 1.0, motors: [0.0, 0.0, 7.0, 0.0] }]);
        assert_eq!(out.flight.motor_unit, "pwm");
    }

    #[test]
    fn degenerate_quaternion_is_identity_and_non_finite_times_are_dropped() {
        assert_eq!(orientation_from_quaternion(0.0, 0.0, 0.0, 0.0), UnitQuaternion::identity());
        assert_eq!(orientation_from_quaternion(f64::NAN, 0.0, 0.0, 1.0), UnitQuaternion::identity());
        let out = to_flight(vec![var("a.b", &[(f64::NAN, 1.0), (0.0, 2.0)])], meta(), 0.0);
        assert_eq!(out.flight.extra, vec![var("a.b", &[(0.0, 2.0)])]);
        assert!(out.notes.iter().any(|n| n.contains("non-finite")));
        assert_eq!(earliest_time(&[var("a", &[(f64::NAN, 0.0), (3.0, 0.0)]), var("b", &[(2.0, 0.0)])]), Some(2.0));
        assert_eq!(earliest_time(&[]), None);
    }
}
