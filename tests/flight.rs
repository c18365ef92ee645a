//! The simulator against physics and the pairing it promises: tracking in still air, identical
//! noise with the fans off and on, determinism, collisions, and the flight artifact round trip.

mod common;

use common::{field, scene};
use nalgebra::Vector2;
use wespr::artifact::{Artifact, Lineage};
use wespr::flight::sim::{FlyParams, fly};
use wespr::flight::{Condition, EventKind, FlightLog};
use wespr::plan::{CostParams, PlanParams, PlannedPath, Planner, World, build_cost_map, plan};
use wespr::scene::Scene;
use wespr::wind::WindField;

fn planned(s: &Scene, f: &WindField, planner: Planner) -> PlannedPath {
    let costmap = build_cost_map(s, f, &CostParams::default());
    plan(&World { scene: s, field: f, costmap: &costmap }, planner, &PlanParams::default()).unwrap()
}

/// Largest distance between flown and commanded position at the logged instants.
fn max_deviation(flight: &FlightLog) -> f64 {
    flight.pose.iter().zip(&flight.setpoint).map(|(p, s)| (p.position - s.position).norm()).fold(0.0, f64::max)
}

#[test]
fn still_air_tracking_is_tight_and_ends_at_the_goal() {
    let s = scene([0.3, 0.9], [2.7, 0.9], &[]);
    let still = field(&s, |_, _| Vector2::zeros());
    let path = planned(&s, &still, Planner::Base);
    let quiet = FlyParams { position_noise_m: 0.0, velocity_noise_mps: 0.0, estimate_drift_m_per_sqrt_s: 0.0, ..FlyParams::default() };
    let flight = fly(&s, &path, None, &quiet, 0);
    let deviation = max_deviation(&flight);
    let end = flight.pose.last().unwrap().position;
    eprintln!("still air, no noise: max deviation {deviation:.4} m, end {end:?}");
    // Feed-forward of the planned acceleration leaves only the attitude loop's lag.
    assert!(deviation < 0.10, "max deviation {deviation}");
    // One second of settling: the position loop (K_p 7, K_d 4: ζ ≈ 0.76, ω ≈ 2.6 rad/s) is within 2 cm.
    assert!((end - nalgebra::Vector3::new(2.7, 0.9, s.h_min)).norm() < 0.02, "ends {end:?}");
    assert!(!flight.collided());
    assert_eq!(flight.events.iter().map(|e| e.kind.clone()).collect::<Vec<_>>(), vec![EventKind::Takeoff, EventKind::Landing]);
    // Logged at 100 Hz for the path's duration plus the settle time.
    let expected = ((path.spline.knots.duration() + quiet.settle_s) * 100.0).round() as usize + 1;
    assert!((flight.pose.len() as i64 - expected as i64).abs() <= 1, "{} samples, expected {expected}", flight.pose.len());
}

#[test]
fn a_trial_has_the_same_noise_with_the_fans_off_and_on() {
    let s = scene([0.3, 0.9], [2.7, 0.9], &[]);
    let still = field(&s, |_, _| Vector2::zeros());
    let path = planned(&s, &still, Planner::Wespr);
    let params = FlyParams::default();
    // A "wind" that is zero everywhere: the wind flight must be the no-wind flight, bit for bit.
    let no_wind = fly(&s, &path, None, &params, 3);
    let zero_wind = fly(&s, &path, Some(&still), &params, 3);
    assert_eq!(no_wind.pose, zero_wind.pose);
    assert_eq!(no_wind.meta.condition, Some(Condition::NoWind));
    assert_eq!(zero_wind.meta.condition, Some(Condition::Wind));
    // Same trial, same flight; another trial, other noise.
    assert_eq!(fly(&s, &path, None, &params, 3).pose, no_wind.pose);
    assert_ne!(fly(&s, &path, None, &params, 4).pose, no_wind.pose);
}

#[test]
fn a_strong_crosswind_pushes_the_drone_into_the_box_and_the_flight_ends_there() {
    // The path passes 0.15 m south of a box; 6 m/s blowing north over the route.
    let s = scene([0.3, 0.5], [2.7, 0.5], &[([1.5, 0.9], [0.6, 0.4])]);
    let still = field(&s, |_, _| Vector2::zeros());
    let path = planned(&s, &still, Planner::Base);
    let gale = field(&s, |_, _| Vector2::new(0.0, 6.0));
    let flight = fly(&s, &path, Some(&gale), &FlyParams::default(), 0);
    let hit = flight.events.iter().find(|e| e.kind == EventKind::Collision).expect("a collision");
    eprintln!("collision at {:.2} s: {}", hit.t, hit.detail);
    assert!(hit.detail.contains("box0") || hit.detail.contains("north"), "{}", hit.detail);
    assert!(flight.events.iter().all(|e| e.kind != EventKind::Landing), "a crashed flight does not land");
    assert!(flight.pose.last().unwrap().t <= hit.t + 1e-9);
}

#[test]
fn flight_artifact_round_trips_exactly() {
    let s = scene([0.3, 0.9], [2.7, 0.9], &[]);
    let wind = field(&s, |x, _| Vector2::new(1.0, 0.3 * x));
    let path = planned(&s, &wind, Planner::Wespr);
    let flight = fly(&s, &path, Some(&wind), &FlyParams::default(), 1);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join(FlightLog::FILE_NAME);
    flight.write(&file, &Lineage::standalone("test")).unwrap();
    let (back, meta) = FlightLog::read(&file).unwrap();
    assert_eq!(meta.schema, "wespr.flight");
    assert_eq!(back, flight);
}
