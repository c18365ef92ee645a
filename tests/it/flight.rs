//! The simulator against physics and the designs it offers: tracking in still air, the steady
//! tilt and offset a wind forces, paired or independent noise, determinism, collisions, and the
//! flight artifact round trip.

use crate::common::{field, grid, scene};
use nalgebra::Vector2;
use wespr::artifact::{Artifact, Lineage};
use wespr::crazyflie::{GRAVITY, MASS, aero_force};
use wespr::flight::compensation::{Response, compensate, predicted_deviation};
use wespr::flight::controller::LeeGains;
use wespr::flight::sim::{FlyParams, NoisePairing, fly, fly_through_frames};
use wespr::flight::{Condition, EventKind, FlightLog};
use wespr::plan::{CostParams, PlanParams, PlannedPath, Planner, Sample, World, build_cost_map, plan};
use wespr::scene::Scene;
use wespr::wind::{Precision, WindField, WindFrames};

fn planned(s: &Scene, f: &WindField, planner: Planner) -> PlannedPath {
    let costmap = build_cost_map(s, &grid(s), f, &CostParams::default());
    plan(&World { scene: s, field: f, costmap: &costmap }, planner, &PlanParams::default()).unwrap()
}

/// Largest distance between flown and commanded position at the logged instants.
fn max_deviation(flight: &FlightLog) -> f64 {
    flight.pose.iter().zip(&flight.setpoint).map(|(p, s)| (p.position - s.position).norm()).fold(0.0, f64::max)
}

/// A flight with a perfect estimate: no noise, no drift, no camera.
fn quiet() -> FlyParams {
    FlyParams { velocity_noise_mps: 0.0, estimate_drift_m_per_sqrt_m: 0.0, camera_hz: 0.0, ..FlyParams::default() }
}

#[test]
fn still_air_tracking_is_tight_and_ends_at_the_goal() {
    let s = scene([0.3, 0.9], [2.7, 0.9], &[]);
    let still = field(&s, |_, _| Vector2::zeros());
    let path = planned(&s, &still, Planner::Base);
    let flight = fly(&s, &path, None, &quiet(), 0);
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
    let expected = ((path.spline.knots.duration() + quiet().settle_s) * 100.0).round() as usize + 1;
    assert!((flight.pose.len() as i64 - expected as i64).abs() <= 1, "{} samples, expected {expected}", flight.pose.len());
}

#[test]
fn paired_trials_share_their_noise_and_independent_ones_do_not() {
    let s = scene([0.3, 0.9], [2.7, 0.9], &[]);
    let still = field(&s, |_, _| Vector2::zeros());
    let path = planned(&s, &still, Planner::Wespr);
    let paired = FlyParams { noise: NoisePairing::Paired, ..FlyParams::default() };
    // A "wind" that is zero everywhere: the wind flight must be the no-wind flight, bit for bit.
    let no_wind = fly(&s, &path, None, &paired, 3);
    let zero_wind = fly(&s, &path, Some(&still), &paired, 3);
    assert_eq!(no_wind.pose, zero_wind.pose);
    assert_eq!(no_wind.meta.condition, Some(Condition::NoWind));
    assert_eq!(zero_wind.meta.condition, Some(Condition::Wind));
    // Same trial, same flight; another trial, other noise.
    assert_eq!(fly(&s, &path, None, &paired, 3).pose, no_wind.pose);
    assert_ne!(fly(&s, &path, None, &paired, 4).pose, no_wind.pose);
    // The default: each flight its own noise, as real flights have, and still deterministic.
    let independent = FlyParams::default();
    assert_eq!(independent.noise, NoisePairing::Independent);
    let (off, on) = (fly(&s, &path, None, &independent, 3), fly(&s, &path, Some(&still), &independent, 3));
    assert_ne!(off.pose, on.pose);
    assert_eq!(fly(&s, &path, Some(&still), &independent, 3).pose, on.pose);
}

/// Held in a steady uniform wind u, the thrust vector balances weight and drag, so the drone
/// leans into the wind by tan θ = |f(u)|/(m g) (f the rotor plus body drag of
/// `crazyflie::aero_force`), and the Lee position loop, which has no integrator, settles
/// |f|/(m k_p) downwind of its setpoint (k_p = 7 1/s²).
#[test]
fn a_steady_wind_tilts_the_drone_and_offsets_it_downwind() {
    let s = scene([1.3, 0.9], [1.7, 0.9], &[]);
    let still = field(&s, |_, _| Vector2::zeros());
    let path = planned(&s, &still, Planner::Base);
    let params = FlyParams { settle_s: 6.0, ..quiet() };
    for u in [1.0, 3.0, 6.0] {
        let wind = field(&s, |_, _| Vector2::new(0.0, u));
        let flight = fly(&s, &path, Some(&wind), &params, 0);
        assert!(!flight.collided());
        let last = flight.pose.last().unwrap();
        let drag = aero_force([0.0, u, 0.0])[1];
        let tilt = (last.orientation * nalgebra::Vector3::z()).angle(&nalgebra::Vector3::z());
        let expected_tilt = (drag / (MASS * GRAVITY)).atan();
        let offset = last.position.y - 0.9;
        let expected_offset = drag / (MASS * 7.0);
        eprintln!(
            "u {u}: tilt {:.2}° (expected {:.2}°), offset {offset:.4} m (expected {expected_offset:.4} m)",
            tilt.to_degrees(),
            expected_tilt.to_degrees()
        );
        assert!((tilt - expected_tilt).abs() < 0.02 * expected_tilt, "tilt {tilt} vs {expected_tilt}");
        assert!((offset - expected_offset).abs() < 0.02 * expected_offset, "offset {offset} vs {expected_offset}");
        // Hover thrust: the four motors carry √((mg)² + f²) between them.
        let thrust: f64 = flight.motors.last().unwrap().motors.iter().sum();
        let expected = (MASS * GRAVITY).hypot(drag);
        assert!((thrust - expected).abs() < 1e-3 * expected, "thrust {thrust} vs {expected}");
    }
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

/// Every value exactly; times to the nanosecond, the resolution of MCAP log times and of
/// Foxglove's timestamps, which a flight file's times are.
#[test]
fn flight_artifact_round_trips_values_exactly_and_times_to_the_nanosecond() {
    let s = scene([0.3, 0.9], [2.7, 0.9], &[]);
    let wind = field(&s, |x, _| Vector2::new(1.0, 0.3 * x));
    let path = planned(&s, &wind, Planner::Wespr);
    let flight = fly(&s, &path, Some(&wind), &FlyParams::default(), 1);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join(FlightLog::FILE_NAME);
    flight.write(&file, &Lineage::standalone("test")).unwrap();
    let (back, meta) = FlightLog::read(&file).unwrap();
    assert_eq!(meta.schema, "wespr.flight");
    let mut on_the_nanosecond = flight.clone();
    let round = |t: &mut f64| *t = (*t * 1e9).round() / 1e9;
    on_the_nanosecond.pose.iter_mut().for_each(|s| round(&mut s.t));
    on_the_nanosecond.velocity.iter_mut().for_each(|s| round(&mut s.t));
    on_the_nanosecond.setpoint.iter_mut().for_each(|s| round(&mut s.t));
    on_the_nanosecond.motors.iter_mut().for_each(|s| round(&mut s.t));
    on_the_nanosecond.events.iter_mut().for_each(|e| round(&mut e.t));
    on_the_nanosecond.extra.iter_mut().flat_map(|(_, s)| s.iter_mut()).for_each(|p| round(&mut p.0));
    assert_eq!(back, on_the_nanosecond);
    assert!(flight.pose.iter().zip(&back.pose).all(|(a, b)| (a.t - b.t).abs() <= 0.5e-9));
}

/// Through recorded frames the drone feels them exactly (no synthetic gust on top, although the
/// field has an RMS), interpolated in space and time; past the last frame, that frame carried on
/// by the mean wind: the air at x is what was ū·(t − t_end) upstream.
#[test]
fn a_flight_through_frames_feels_them_and_then_their_advected_last_snapshot() {
    let s = scene([0.3, 0.9], [2.7, 0.9], &[]);
    let mut mean = field(&s, |_, _| Vector2::new(0.5, 0.0));
    mean.rms.iter_mut().for_each(|r| *r = 1.0);
    let path = planned(&s, &field(&s, |_, _| Vector2::zeros()), Planner::Base);
    let grid = mean.frame();
    // Frame k (0.1 s apart, 11 of them): u_x = 1 + 0.1 k + 0.1 x, so at flight time t ≤ 1 s, 1 + t + 0.1 x.
    let (mut ux, mut uy) = (Vec::new(), Vec::new());
    for k in 0..=10 {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                ux.push((1.0 + 0.1 * k as f64 + 0.1 * grid.centre(i, j).x) as f32);
                uy.push(0.0);
            }
        }
    }
    let frames = WindFrames { grid, start_s: 0.5, interval_s: 0.1, precision: Precision::F32, ux, uy };
    let flight = fly_through_frames(&s, &path, &mean, &frames, &quiet(), 0);
    let series = |name: &str| flight.extra.iter().find(|(n, _)| n == name).map(|(_, v)| v.clone()).unwrap();
    let (felt, felt_y, x) = (series("wind.x"), series("wind.y"), series("true.x"));
    let (mut inside, mut after) = (0, 0);
    for ((&(t, w), &(_, wy)), &(_, x)) in felt.iter().zip(&felt_y).zip(&x) {
        assert_eq!(wy, 0.0);
        let expected = if t <= 1.0 {
            inside += 1;
            Some(1.0 + t + 0.1 * x)
        } else {
            let upstream = x - 0.5 * (t - 1.0);
            (t <= 1.5 && upstream > 0.05).then(|| {
                after += 1;
                2.0 + 0.1 * upstream
            })
        };
        if let Some(e) = expected {
            assert!((w - e).abs() < 1e-5, "t = {t}: felt {w}, expected {e}");
        }
    }
    assert!(inside > 90 && after > 40, "{inside} samples in the window, {after} after it");
}

/// The compensation's model against the simulator: hovering in a steady uniform wind, the
/// predicted deviation is the simulator's settled offset. Both settle on |f|/(m k_p) (no
/// integrator), and only how they get there differs. The model's slowest mode decays at
/// 1.07 s⁻¹: the real part of the slowest root of τs³ + (1 + Jτ)s² + (K_d + J)s + K_p, with
/// τ = 0.236 s, J = κ = 0.21 s⁻¹, K_d 4, K_p 7. After 12 s that leaves e^(−12.9) ≈ 2.6·10⁻⁶ of
/// the offset. The simulator's loop, whose tilt and motors lag as the model's force does, is as
/// settled. So 10⁻⁴ of the offset bounds their difference with margin.
#[test]
fn the_predicted_deviation_is_the_simulators_offset_in_a_steady_wind() {
    let s = scene([1.3, 0.9], [1.7, 0.9], &[]);
    let still = field(&s, |_, _| Vector2::zeros());
    let path = planned(&s, &still, Planner::Base);
    let params = FlyParams { settle_s: 12.0, ..quiet() };
    for u in [1.0, 3.0] {
        let wind = field(&s, |_, _| Vector2::new(0.0, u));
        let flight = fly(&s, &path, Some(&wind), &params, 0);
        let calm = fly(&s, &path, None, &params, 0);
        let offset = flight.pose.last().unwrap().position - calm.pose.last().unwrap().position;
        // The hover after the path, as samples at the goal.
        let end = path.samples.last().unwrap();
        let hover: Vec<Sample> =
            (0..=1200).map(|k| Sample { t: k as f64 * 0.01, velocity: Vector2::zeros(), acceleration: Vector2::zeros(), ..*end }).collect();
        let predicted = predicted_deviation(&hover, &wind, &LeeGains::default()).last().unwrap().offset;
        eprintln!("u {u}: simulator {:.5} m, predicted {:.5} m", offset.y, predicted.y);
        assert!((offset.y - predicted.y).abs() < 1e-4 * predicted.y, "simulator {} vs predicted {}", offset.y, predicted.y);
        assert!(offset.x.abs() < 1e-6 && predicted.x.abs() < 1e-12);
    }
}

/// A straight route across a crossflow jet (2 m/s at its core, 0.25 m e-folding half width):
/// flown with the compensated reference the drone keeps to its still-air track, where
/// uncompensated it is blown off; and the loop's lag matters: the quasi-static shift, which
/// ignores it, does worse than no shift at all (measured: 4.7 cm uncompensated, 6.3 cm
/// quasi-static, 1.0 cm closed loop with the actuation lead).
#[test]
fn the_compensated_reference_keeps_the_drone_on_its_still_air_track_across_a_jet() {
    let s = scene([0.3, 0.9], [2.7, 0.9], &[]);
    let still = field(&s, |_, _| Vector2::zeros());
    let path = planned(&s, &still, Planner::Base);
    let jet = field(&s, |x, _| Vector2::new(0.0, 2.0 * (-((x - 1.5) / 0.25).powi(2)).exp()));
    let params = quiet();
    let calm = fly(&s, &path, None, &params, 0);
    let apart = |flight: &FlightLog| flight.pose.iter().zip(&calm.pose).map(|(a, b)| (a.position - b.position).norm()).fold(0.0, f64::max);
    let flown = |response| {
        let c = compensate(&path, &jet, &s, &LeeGains::default(), response).unwrap();
        eprintln!("{response:?}: setpoint peaks {:.3} m/s, {:.3} m/s²", c.max_speed, c.max_acceleration);
        assert_eq!(c.clipped_samples, 0, "{response:?}: nothing to clip in open air");
        assert!(c.fit_error_m <= 1e-3, "{response:?}");
        let flight = fly(&s, &c.path, Some(&jet), &params, 0);
        // The drone flies the plan, so it keeps the plan's speed though its setpoint does not.
        let peak = |f: &FlightLog| f.velocity.iter().map(|v| v.velocity.xy().norm()).fold(0.0, f64::max);
        let (speed, calm_speed) = (peak(&flight), peak(&calm));
        eprintln!("{response:?}: flown peak speed {speed:.3} m/s, in still air {calm_speed:.3}");
        assert!(speed <= calm_speed + 0.01, "{response:?}: flew at {speed}");
        (apart(&flight), c.largest_shift_m, c.predicted_deviation_m)
    };
    let uncompensated = apart(&fly(&s, &path, Some(&jet), &params, 0));
    let (closed, shift, predicted) = flown(Response::ClosedLoop);
    let (quasi, _, _) = flown(Response::QuasiStatic);
    eprintln!(
        "across the jet: uncompensated {uncompensated:.4} m (predicted {predicted:.4}), quasi-static {quasi:.4} m, closed loop {closed:.4} m; largest shift {shift:.4} m"
    );
    // The model predicts the uncompensated deviation to within what its one lag leaves out
    // of the attitude loop's two and of the drag's linearisation (measured: 9 % high).
    assert!((predicted - uncompensated).abs() < 0.2 * uncompensated, "{predicted} vs {uncompensated}");
    assert!(closed < 0.3 * uncompensated, "closed loop {closed} vs uncompensated {uncompensated}");
    assert!(closed < 0.7 * quasi, "closed loop {closed} vs quasi-static {quasi}");
}

/// Where the shift would put the reference into an obstacle it is clipped (and smoothed in
/// and out): the route passes about 0.2 m south of a box with a 5 m/s wind blowing south, so the
/// reference would move north, towards the box, by up to ~0.25 m. Every sample of the refitted
/// reference stays a drone's radius from everything, and it still shifts where it can.
#[test]
fn the_compensated_reference_is_clipped_at_obstacles_and_stays_in_the_free_space() {
    let s = scene([0.3, 0.5], [2.7, 0.5], &[([1.5, 0.9], [0.6, 0.4])]);
    let still = field(&s, |_, _| Vector2::zeros());
    let path = planned(&s, &still, Planner::Base);
    let southerly = field(&s, |_, _| Vector2::new(0.0, -5.0));
    let c = compensate(&path, &southerly, &s, &LeeGains::default(), Response::ClosedLoop).unwrap();
    let nearest = c.path.samples.iter().map(|r| s.clearance(r.position).0).fold(f64::INFINITY, f64::min);
    eprintln!(
        "clipped {} of {} samples, largest shift {:.3} m, nearest {nearest:.4} m (radius {})",
        c.clipped_samples,
        c.path.samples.len(),
        c.largest_shift_m,
        s.drone_radius
    );
    assert!(c.clipped_samples > 0, "the box is in the way");
    assert!(nearest >= s.drone_radius, "{nearest}");
    assert!(c.largest_shift_m > 0.05, "it still shifts away from the box: {}", c.largest_shift_m);
    // The reference keeps the plan's times and ends where the plan ends, less the final shift.
    assert_eq!(c.path.samples.len(), path.samples.len());
    assert!(c.path.samples.iter().zip(&path.samples).all(|(r, p)| r.t == p.t));
}
