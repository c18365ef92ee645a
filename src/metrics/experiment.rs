//! The experiment's numbers (SPEC §7): one row of metrics per flight, then per planner and
//! condition the spread over trials, the Wind − No Wind displacement of paired trials, WESPR's
//! relative reduction over Base, and the wind-induced penalty in both aggregations.

use std::collections::BTreeMap;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::{
    JerkParams, MetricsError, RotorModel, Track, displacement, displacement_penalty, frechet_with_limit, max_dev, max_displacement, mean, mean_jerk,
    nearest_path_deviation, p95_dev, penalty_mean_of_paired_ratios, penalty_ratio_of_means, relative_reduction, rotor_energy, sample_sd, t_mean_ci,
    thrust_impulse, track_length,
};
use crate::flight::{Condition, EventKind, FlightLog};
use crate::plan::Planner;

/// Points each curve keeps for the discrete Fréchet distance (the estimate's error bound is
/// reported with it).
pub const FRECHET_POINTS: usize = 2000;

/// One flight's metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightRow {
    pub flight: String,
    pub planner: Option<Planner>,
    pub condition: Option<Condition>,
    pub trial: Option<u32>,
    /// "simulated" or the importer's format.
    pub source: String,
    pub collided: bool,
    pub collision_t: Option<f64>,
    pub samples: usize,
    /// When the planned path ends and the goal hover begins, s from the start (None when no plan
    /// says). Every metric below but the hover's is over the flight up to it.
    pub path_end_s: Option<f64>,
    pub duration_s: f64,
    pub path_length_m: f64,
    /// Distance of the flown position to the reference setpoint at the same time: max and
    /// 95th percentile (linear interpolation between order statistics).
    pub max_dev_m: f64,
    pub p95_dev_m: f64,
    /// The time-free alternative: largest distance of a flown sample to the reference polyline.
    pub max_path_dev_m: f64,
    /// Discrete Fréchet distance between reference and flown positions, and the bound on the
    /// error downsampling to [`FRECHET_POINTS`] can have introduced.
    pub frechet_m: f64,
    pub frechet_bound_m: f64,
    /// Mean ‖jerk‖ of the flown positions: Savitzky–Golay cubic, 21 samples at 100 Hz. Of the
    /// true positions when the log has them (a simulated flight: the measured pose's camera
    /// fixes would put their own steps into it), else of the logged pose.
    pub mean_jerk: f64,
    /// ∫ Σ motor thrust dt (N·s) and momentum-theory induced rotor energy (J), when the log
    /// has motor thrusts (newtons, or PWM through [`crate::crazyflie::thrust_from_pwm`]).
    pub thrust_impulse_ns: Option<f64>,
    pub rotor_energy_j: Option<f64>,
    /// Largest and 95th-percentile distance to the goal setpoint during the hover after the path
    /// (reported apart: a goal in a jet is held downwind whatever the route).
    pub hover_max_dev_m: Option<f64>,
    pub hover_p95_dev_m: Option<f64>,
}

fn track_of(points: impl Iterator<Item = (f64, Vector3<f64>)>) -> Result<Track, MetricsError> {
    let (t, p): (Vec<f64>, Vec<Vector3<f64>>) = points.unzip();
    Track::new(t, p)
}

/// The flown track of a flight (its pose stream).
pub fn flown_track(flight: &FlightLog) -> Result<Track, MetricsError> {
    track_of(flight.pose.iter().map(|s| (s.t, s.position)))
}

/// The true positions of a simulated flight (its `true.x`, `true.y`, `true.z` series).
pub fn true_track(flight: &FlightLog) -> Option<Track> {
    let series = |name: &str| flight.extra.iter().find(|(n, _)| n == name).map(|(_, v)| v);
    let (x, y, z) = (series("true.x")?, series("true.y")?, series("true.z")?);
    if x.len() != y.len() || x.len() != z.len() {
        return None;
    }
    track_of(x.iter().zip(y).zip(z).map(|((x, y), z)| (x.0, Vector3::new(x.1, y.1, z.1)))).ok()
}

/// The reference a flight tracked: its own setpoint stream.
pub fn setpoint_track(flight: &FlightLog) -> Option<Track> {
    track_of(flight.setpoint.iter().map(|s| (s.t, s.position))).ok()
}

/// When the flight's planned path ends (the goal hover begins), from its planner's plan.
pub fn path_end(plans: &crate::plan::PlanSet, flight: &FlightLog) -> Option<f64> {
    flight.meta.planner.and_then(|p| plans.get(p)).map(|path| path.spline.knots.duration())
}

/// Metrics of one flight against `reference`, with its flown track for the aggregates. With
/// `path_end` the flight is measured up to it and the goal hover after it apart.
pub fn measure(name: &str, flight: &FlightLog, reference: &Track, path_end: Option<f64>) -> Result<Flown, MetricsError> {
    let whole = flown_track(flight)?;
    let end = path_end.unwrap_or(f64::INFINITY);
    let flown = whole.window(f64::NEG_INFINITY, end).ok_or(MetricsError::Empty)?;
    let hover = path_end.and_then(|t| whole.window(t, f64::INFINITY));
    // The time-free metrics compare with the reference over the same span.
    let route = reference.window(f64::NEG_INFINITY, end).unwrap_or_else(|| reference.clone());
    let frechet = frechet_with_limit(route.positions(), flown.positions(), FRECHET_POINTS).ok_or(MetricsError::Empty)?;
    let moving = true_track(flight).and_then(|t| t.window(f64::NEG_INFINITY, end)).unwrap_or_else(|| flown.clone());
    let thrust: Vec<(f64, [f64; 4])> = match flight.motor_unit.as_str() {
        "N" => flight.motors.iter().map(|m| (m.t, m.motors)).collect(),
        "pwm" => flight.motors.iter().map(|m| (m.t, m.motors.map(crate::crazyflie::thrust_from_pwm))).collect(),
        _ => vec![],
    };
    let newtons = thrust.len() >= 2;
    let row = FlightRow {
        flight: name.to_owned(),
        planner: flight.meta.planner,
        condition: flight.meta.condition,
        trial: flight.meta.trial,
        source: flight.meta.source.label(),
        collided: flight.collided(),
        collision_t: flight.events.iter().find(|e| e.kind == EventKind::Collision).map(|e| e.t),
        samples: flown.len(),
        path_end_s: path_end,
        duration_s: flown.end_time() - flown.start_time(),
        path_length_m: track_length(&flown),
        max_dev_m: max_dev(&flown, reference),
        p95_dev_m: p95_dev(&flown, reference),
        max_path_dev_m: nearest_path_deviation(&flown, &route),
        frechet_m: frechet.distance,
        frechet_bound_m: frechet.bound,
        mean_jerk: mean_jerk(&moving, &JerkParams::default())?,
        thrust_impulse_ns: if newtons { Some(thrust_impulse(&thrust)?) } else { None },
        rotor_energy_j: if newtons { Some(rotor_energy(&thrust, &RotorModel::default())?) } else { None },
        hover_max_dev_m: hover.as_ref().map(|h| max_dev(h, reference)),
        hover_p95_dev_m: hover.as_ref().map(|h| p95_dev(h, reference)),
    };
    Ok(Flown { row, track: flown, hover })
}

/// One aggregate figure. `kind` says which: "trials" (a metric over one planner's flights in one
/// condition), "displacement" (Wind vs No Wind of paired trials), "reduction" (η_r of WESPR over
/// Base from the mean displacements), "reduction_vs_base_star" (the same over Base*, when the
/// flights include it), "penalty_displacement" (Δ_p / M_nowind: the original's
/// penalty figures), "penalty_ratio_of_means", "penalty_mean_of_paired_ratios" (the formula its
/// text prints).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    pub kind: String,
    pub planner: Option<Planner>,
    pub condition: Option<Condition>,
    pub metric: String,
    pub n: usize,
    pub mean: Option<f64>,
    pub sd: Option<f64>,
    /// 95 % Student-t interval of the mean (None for fewer than two values).
    pub ci_lo: Option<f64>,
    pub ci_hi: Option<f64>,
}

/// The per-trial metrics the tables aggregate, by name.
pub const TRIAL_METRICS: [&str; 11] = [
    "max_dev_m",
    "p95_dev_m",
    "frechet_m",
    "max_path_dev_m",
    "mean_jerk",
    "path_length_m",
    "duration_s",
    "rotor_energy_j",
    "collided",
    "hover_max_dev_m",
    "hover_p95_dev_m",
];
/// The metrics displacement, reduction and penalty are reported for (SPEC §7).
pub const DISPLACEMENT_METRICS: [&str; 3] = ["max_dev_m", "p95_dev_m", "frechet_m"];
/// The goal hover's metrics, reported apart; the hover's Δ is the largest pointwise displacement.
pub const HOVER_METRICS: [&str; 2] = ["hover_max_dev_m", "hover_p95_dev_m"];

fn metric(row: &FlightRow, name: &str) -> Option<f64> {
    match name {
        "max_dev_m" => Some(row.max_dev_m),
        "p95_dev_m" => Some(row.p95_dev_m),
        "frechet_m" => Some(row.frechet_m),
        "max_path_dev_m" => Some(row.max_path_dev_m),
        "mean_jerk" => Some(row.mean_jerk),
        "path_length_m" => Some(row.path_length_m),
        "duration_s" => Some(row.duration_s),
        "rotor_energy_j" => row.rotor_energy_j,
        "collided" => Some(if row.collided { 1.0 } else { 0.0 }),
        "hover_max_dev_m" => row.hover_max_dev_m,
        "hover_p95_dev_m" => row.hover_p95_dev_m,
        _ => None,
    }
}

fn spread(kind: &str, planner: Option<Planner>, condition: Option<Condition>, metric: &str, values: &[f64]) -> SummaryRow {
    let ci = t_mean_ci(values, 0.95);
    SummaryRow {
        kind: kind.into(),
        planner,
        condition,
        metric: metric.into(),
        n: values.len(),
        mean: mean(values),
        sd: sample_sd(values),
        ci_lo: ci.map(|c| c.lo),
        ci_hi: ci.map(|c| c.hi),
    }
}

fn figure(kind: &str, planner: Option<Planner>, metric: &str, n: usize, value: Option<f64>) -> SummaryRow {
    SummaryRow { kind: kind.into(), planner, condition: None, metric: metric.into(), n, mean: value, sd: None, ci_lo: None, ci_hi: None }
}

/// A flight ready to aggregate: its row, its flown track up to the path's end, and the goal
/// hover after it.
pub struct Flown {
    pub row: FlightRow,
    pub track: Track,
    pub hover: Option<Track>,
}

/// The aggregate table over all flights (flights without planner or condition are left out).
pub fn summarise(flights: &[Flown]) -> Vec<SummaryRow> {
    let mut rows = Vec::new();
    let mut by_trial: BTreeMap<(Planner, Condition, u32), &Flown> = BTreeMap::new();
    for f in flights {
        if let (Some(p), Some(c), Some(k)) = (f.row.planner, f.row.condition, f.row.trial) {
            by_trial.insert((p, c, k), f);
        }
    }
    for planner in Planner::ALL {
        for condition in Condition::ALL {
            let group: Vec<&FlightRow> = by_trial.iter().filter(|((p, c, _), _)| *p == planner && *c == condition).map(|(_, f)| &f.row).collect();
            if group.is_empty() {
                continue;
            }
            for name in TRIAL_METRICS {
                let values: Vec<f64> = group.iter().filter_map(|r| metric(r, name)).collect();
                if !values.is_empty() {
                    rows.push(spread("trials", Some(planner), Some(condition), name, &values));
                }
            }
        }
    }
    let mut mean_delta: BTreeMap<(Planner, &str), f64> = BTreeMap::new();
    for planner in Planner::ALL {
        let pairs: Vec<(&Flown, &Flown)> = by_trial
            .iter()
            .filter(|((p, c, _), _)| *p == planner && *c == Condition::Wind)
            .filter_map(|((_, _, k), wind)| by_trial.get(&(planner, Condition::NoWind, *k)).map(|calm| (*wind, *calm)))
            .collect();
        if pairs.is_empty() {
            continue;
        }
        let deltas: Vec<_> = pairs.iter().map(|(w, c)| displacement(&w.track, &c.track, FRECHET_POINTS)).collect();
        for name in DISPLACEMENT_METRICS {
            let values: Vec<f64> = deltas
                .iter()
                .map(|d| match name {
                    "max_dev_m" => d.max,
                    "p95_dev_m" => d.p95,
                    _ => d.frechet.distance,
                })
                .collect();
            let row = spread("displacement", Some(planner), None, name, &values);
            if let Some(m) = row.mean {
                mean_delta.insert((planner, name), m);
            }
            rows.push(row);
            let calm: Vec<f64> = pairs.iter().filter_map(|(_, c)| metric(&c.row, name)).collect();
            rows.push(figure("penalty_displacement", Some(planner), name, values.len(), displacement_penalty(&values, &calm)));
        }
        let hover: Vec<f64> = pairs.iter().filter_map(|(w, c)| Some(max_displacement(w.hover.as_ref()?, c.hover.as_ref()?))).collect();
        if !hover.is_empty() {
            rows.push(spread("displacement", Some(planner), None, HOVER_METRICS[0], &hover));
        }
        for name in TRIAL_METRICS.iter().copied().filter(|&m| m != "collided") {
            let paired: Vec<(f64, f64)> = pairs.iter().filter_map(|(w, c)| Some((metric(&w.row, name)?, metric(&c.row, name)?))).collect();
            if paired.is_empty() {
                continue;
            }
            let (wind, calm): (Vec<f64>, Vec<f64>) = paired.iter().copied().unzip();
            rows.push(figure("penalty_ratio_of_means", Some(planner), name, paired.len(), penalty_ratio_of_means(&wind, &calm)));
            rows.push(figure("penalty_mean_of_paired_ratios", Some(planner), name, paired.len(), penalty_mean_of_paired_ratios(&paired)));
        }
    }
    for name in DISPLACEMENT_METRICS {
        for (kind, reference) in [("reduction", Planner::Base), ("reduction_vs_base_star", Planner::BaseStar)] {
            if let (Some(&reference), Some(&wespr)) = (mean_delta.get(&(reference, name)), mean_delta.get(&(Planner::Wespr, name))) {
                rows.push(figure(kind, None, name, 2, relative_reduction(reference, wespr)));
            }
        }
        // Each compensated label against Base (its row names it; WESPR's row has none).
        for planner in [Planner::BaseCompensated, Planner::WesprCompensated] {
            if let (Some(&base), Some(&compensated)) = (mean_delta.get(&(Planner::Base, name)), mean_delta.get(&(planner, name))) {
                rows.push(figure("reduction", Some(planner), name, 2, relative_reduction(base, compensated)));
            }
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crazyflie::thrust_from_pwm;
    use crate::flight::{FlightMeta, PoseSample, SetpointSample, Source};
    use nalgebra::UnitQuaternion;

    /// A straight 1 m/s flight along x for 2 s, displaced sideways by `offset` from its setpoints.
    fn flight(planner: Planner, condition: Condition, trial: u32, offset: f64) -> FlightLog {
        let meta = FlightMeta { planner: Some(planner), condition: Some(condition), trial: Some(trial), source: Source::Simulated { seed: 0 } };
        let mut log = FlightLog::empty(meta);
        for k in 0..=200 {
            let t = k as f64 * 0.01;
            let reference = Vector3::new(t, 0.0, 0.2);
            log.setpoint.push(SetpointSample { t, position: reference, velocity: Vector3::x(), acceleration: Vector3::zeros(), yaw: 0.0 });
            log.pose.push(PoseSample { t, position: reference + Vector3::y() * offset, orientation: UnitQuaternion::identity() });
        }
        log
    }

    fn flown(log: &FlightLog, name: &str) -> Flown {
        measure(name, log, &setpoint_track(log).unwrap(), None).unwrap()
    }

    /// Förster's map at full command: 2.130295e-11·65535² + 1.032633e-6·65535 + 5.48456e-4.
    #[test]
    fn pwm_thrust_map_by_hand() {
        assert!((thrust_from_pwm(65535.0) - 0.159715).abs() < 1e-6, "{}", thrust_from_pwm(65535.0));
        assert_eq!(thrust_from_pwm(0.0), 0.0);
    }

    #[test]
    fn a_constant_offset_is_every_deviation_and_no_jerk() {
        let row = flown(&flight(Planner::Base, Condition::Wind, 0, 0.1), "f").row;
        for value in [row.max_dev_m, row.p95_dev_m, row.max_path_dev_m, row.frechet_m] {
            assert!((value - 0.1).abs() < 1e-12, "{row:?}");
        }
        assert!((row.path_length_m - 2.0).abs() < 1e-12 && (row.duration_s - 2.0).abs() < 1e-12);
        assert!(row.mean_jerk.abs() < 1e-9);
        assert_eq!((row.thrust_impulse_ns, row.rotor_energy_j, row.collided), (None, None, false));
    }

    /// With the path ending at 1 s, a drift that starts at 1.5 s is the hover's alone: the
    /// flight's metrics stay zero, the hover's see it, and so does the hover's Δ.
    #[test]
    fn the_goal_hover_is_measured_apart_from_the_flight() {
        let drifting = |condition, offset: f64| {
            let mut log = flight(Planner::Base, condition, 0, 0.0);
            for s in log.pose.iter_mut().filter(|s| s.t >= 1.5) {
                s.position.y += offset;
            }
            log
        };
        let measured = |log: &FlightLog| measure("f", log, &setpoint_track(log).unwrap(), Some(1.0)).unwrap();
        let (calm, wind) = (measured(&drifting(Condition::NoWind, 0.0)), measured(&drifting(Condition::Wind, 0.2)));
        assert_eq!((wind.row.max_dev_m, wind.row.frechet_m, wind.row.path_end_s), (0.0, 0.0, Some(1.0)));
        assert!((wind.row.duration_s - 1.0).abs() < 1e-12 && (wind.row.path_length_m - 1.0).abs() < 1e-12);
        assert!((wind.row.hover_max_dev_m.unwrap() - 0.2).abs() < 1e-12, "{:?}", wind.row.hover_max_dev_m);
        let rows = summarise(&[calm, wind]);
        let hover = rows.iter().find(|r| r.kind == "displacement" && r.metric == "hover_max_dev_m").unwrap();
        assert!((hover.mean.unwrap() - 0.2).abs() < 1e-12);
        let flight_delta = rows.iter().find(|r| r.kind == "displacement" && r.metric == "max_dev_m").unwrap();
        assert_eq!(flight_delta.mean, Some(0.0));
    }

    /// Base: 0.1 m off calm, 0.3 m off in wind → Δ = 0.2, penalty 200 %; WESPR: 0.1 and 0.15 →
    /// Δ = 0.05, penalty 50 %; η_r = (0.2 − 0.05)/0.2 = 75 %. Base*: 0.1 and 0.2 → Δ = 0.1, so η_r
    /// against it is (0.1 − 0.05)/0.1 = 50 %.
    #[test]
    fn displacement_penalty_and_reduction_by_hand() {
        let mut all = Vec::new();
        for trial in 0..3 {
            for (planner, calm, windy) in [(Planner::Base, 0.1, 0.3), (Planner::BaseStar, 0.1, 0.2), (Planner::Wespr, 0.1, 0.15)] {
                all.push(flown(&flight(planner, Condition::NoWind, trial, calm), "calm"));
                all.push(flown(&flight(planner, Condition::Wind, trial, windy), "wind"));
            }
        }
        let rows = summarise(&all);
        let find = |kind: &str, planner: Option<Planner>, metric: &str| {
            rows.iter().find(|r| r.kind == kind && r.planner == planner && r.metric == metric).and_then(|r| r.mean).unwrap()
        };
        assert!((find("displacement", Some(Planner::Base), "max_dev_m") - 0.2).abs() < 1e-12);
        assert!((find("displacement", Some(Planner::Wespr), "frechet_m") - 0.05).abs() < 1e-12);
        assert!((find("penalty_ratio_of_means", Some(Planner::Base), "max_dev_m") - 200.0).abs() < 1e-9);
        assert!((find("penalty_mean_of_paired_ratios", Some(Planner::Wespr), "p95_dev_m") - 50.0).abs() < 1e-9);
        assert!((find("reduction", None, "max_dev_m") - 75.0).abs() < 1e-9);
        assert!((find("reduction_vs_base_star", None, "p95_dev_m") - 50.0).abs() < 1e-9);
        assert!((find("displacement", Some(Planner::BaseStar), "max_dev_m") - 0.1).abs() < 1e-12);
        let trials = rows
            .iter()
            .find(|r| r.kind == "trials" && r.planner == Some(Planner::Base) && r.condition == Some(Condition::Wind) && r.metric == "max_dev_m")
            .unwrap();
        assert_eq!(trials.n, 3);
        assert_eq!(trials.sd, Some(0.0));
        assert_eq!((trials.ci_lo, trials.ci_hi), (Some(0.3), Some(0.3)));
    }
}
