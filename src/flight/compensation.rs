//! Wind compensation (issue 34): the reference to give the drone so that, in the predicted
//! wind, it flies the planned path as it would in still air.
//!
//! **The model.** Per horizontal axis, the Lee controller (`super::controller`) with position
//! reference r commands m·(r″ + K_p(r − x) + K_d(r′ − x′)), and the air adds D(w − x′), the
//! drag of `crate::crazyflie::aero_force`. Linearised about the planned path p (x = p + small),
//! the wind's part of the drag is the acceleration a_w = [D(w − p′) − D(−p′)]/m: what the wind
//! adds to the still-air flight. Without compensation the wind deviation δ obeys
//! δ″ + (K_d + J)δ′ + K_p δ = a_w, J the drag's Jacobian in the relative velocity (the wind also
//! damps the error). With the reference shifted to r = p − c, the flight stays on its still-air
//! course (δ = 0, so J drops out) when
//!
//! > c″ + K_d c′ + K_p c = a_w(t),  c(0) = c′(0) = 0,
//!
//! and the setpoints are r′ = p′ − c′, r″ = p″ − c″. In steady wind both reduce to the
//! quasi-static offset a_w/K_p (≈ 3 cm per m/s with the committed constants, the drag-offset
//! cost's κ/K_p). Along a path the wind changes in a time comparable to the loop's
//! (ω_n = √K_p = 2.6 rad/s, ζ = K_d/(2√K_p) = 0.76 with the firmware's gains), so the
//! shift is the loop's filtered response, not the quasi-static value.
//!
//! **Actuation lag.** The force the shift asks for arrives late: the thrust must tilt (the
//! attitude loop J θ″ + K_ω θ′ + K_R θ = K_R θ_d, whose time constants sum to K_ω/K_R =
//! 0.164 s with the firmware's gains) and the motors must spin up (τ_m = 0.072 s,
//! `crate::crazyflie::MOTOR_TIME_CONSTANT`). At the wind's frequencies a chain of lags is a
//! delay of the sum of its time constants, so the shift is computed from the wind
//! [`actuation_lag`] ahead of each instant. The uncompensated prediction, whose loop the lag
//! is inside, applies the loop's force through a first-order lag of that delay.
//!
//! **The reference.** The shifted positions are refitted by least squares as a clamped quintic
//! spline on the plan's knots, knots inserted at the worst span's middle until the fit is within
//! [`FIT_TOLERANCE_M`]. The shift is clipped where it would put the reference closer to an
//! obstacle or an arena edge than the drone's radius (and smoothed in and out of the clip on the
//! loop's time scale); the count of clipped samples is reported.
//!
//! **Limits.** The drone, compensated, flies the plan, so its speed and acceleration are the
//! plan's, within the planner's v_max and a_max by construction. The setpoints are not: p′ − c′
//! and p″ − c″ add the shift's own rates, and a time-optimal plan touches both limits, so
//! holding the setpoints to them would leave no compensation at all (measured on env2: a
//! global scale of 0.01). What the setpoints must respect is the airframe: the thrust the
//! reference's acceleration demands, with the weight, must be within the motors' (refused
//! otherwise). The setpoints' peaks are reported.

use nalgebra::{DMatrix, DVector, Matrix2, Point2, Vector2};
use serde::{Deserialize, Serialize};

use super::controller::LeeGains;
use crate::crazyflie::{AIR_DENSITY, BODY_DRAG_AREA, DRAG_PER_MASS, GRAVITY, MASS, MAX_MOTOR_THRUST, MOTOR_TIME_CONSTANT, aero_force};
use crate::plan::bspline::{Knots, Spline};
use crate::plan::{PlannedPath, Sample};
use crate::scene::Scene;
use crate::wind::WindField;

/// `[fly] compensation`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Compensation {
    /// Fly the planned path as the reference.
    #[default]
    None,
    /// Fly the reference shifted against the wind the field predicts ([`compensate`]).
    PredictedWind,
}

/// Which response of the closed loop the shift cancels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Response {
    /// The quasi-static offset a_w/K_p at each instant: right in steady wind, late where the
    /// wind changes along the path.
    QuasiStatic,
    /// The loop's filtered response, c″ + K_d c′ + K_p c = a_w ([`cancelling_shift`]).
    ClosedLoop,
}

/// How close the refitted reference stays to the shifted samples.
pub const FIT_TOLERANCE_M: f64 = 1e-3;
/// Knot insertions the refit may make before it gives up.
const MAX_INSERTIONS: usize = 200;

/// The wind's horizontal acceleration on the airframe flying at `velocity` through `wind`: the
/// drag minus the still-air drag at that velocity, per unit mass.
pub fn wind_acceleration(wind: Vector2<f64>, velocity: Vector2<f64>) -> Vector2<f64> {
    let drag = |u: Vector2<f64>| {
        let f = aero_force([u.x, u.y, 0.0]);
        Vector2::new(f[0], f[1]) / MASS
    };
    drag(wind - velocity) - drag(-velocity)
}

/// ∂(drag/m)/∂(relative velocity) at relative velocity `u`: κ·I plus the body drag's
/// c(|u| I + u uᵀ/|u|), c = ½ρ C_D A / m.
fn drag_jacobian(u: Vector2<f64>) -> Matrix2<f64> {
    let c = 0.5 * AIR_DENSITY * BODY_DRAG_AREA[0] / MASS;
    let speed = u.norm();
    let quadratic = if speed > 0.0 { Matrix2::identity() * speed + u * u.transpose() / speed } else { Matrix2::zeros() };
    Matrix2::identity() * DRAG_PER_MASS[0] + quadratic * c
}

/// The shift (and its first two derivatives) at each sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shift {
    pub offset: Vector2<f64>,
    pub velocity: Vector2<f64>,
    pub acceleration: Vector2<f64>,
}

/// Integrates x″ = a(t) − damping(t)·x′ + u from rest over the samples' times by RK4 (forcing
/// and damping linear between samples), where the loop's force u = −K_p x − K_d x′ arrives
/// through a first-order lag of `lag` seconds (τ u′ = u_cmd − u; 0: at once).
fn respond(samples: &[Sample], gains: &LeeGains, forcing: &[Vector2<f64>], damping: &[Matrix2<f64>], lag: f64) -> Vec<Shift> {
    let (kp, kd) = (Matrix2::from_diagonal(&gains.kp.xy()), Matrix2::from_diagonal(&gains.kd.xy()));
    // State (x, v, u); with no lag u is the command itself.
    let command = |x: Vector2<f64>, v: Vector2<f64>| -(kp * x) - kd * v;
    let rate = |(x, v, u): (Vector2<f64>, Vector2<f64>, Vector2<f64>), a: Vector2<f64>, d: Matrix2<f64>| {
        let applied = if lag > 0.0 { u } else { command(x, v) };
        let du = if lag > 0.0 { (command(x, v) - u) / lag } else { Vector2::zeros() };
        (v, a - d * v + applied, du)
    };
    let step = |s: (Vector2<f64>, Vector2<f64>, Vector2<f64>), r: (Vector2<f64>, Vector2<f64>, Vector2<f64>), h: f64| {
        (s.0 + r.0 * h, s.1 + r.1 * h, s.2 + r.2 * h)
    };
    let mut state = (Vector2::zeros(), Vector2::zeros(), Vector2::zeros());
    let mut out = Vec::with_capacity(samples.len());
    out.push(Shift { offset: state.0, velocity: state.1, acceleration: rate(state, forcing[0], damping[0]).1 });
    for k in 1..samples.len() {
        let h = samples[k].t - samples[k - 1].t;
        let (a0, a1) = (forcing[k - 1], forcing[k]);
        let (d0, d1) = (damping[k - 1], damping[k]);
        let (am, dm) = ((a0 + a1) / 2.0, (d0 + d1) / 2.0);
        let k1 = rate(state, a0, d0);
        let k2 = rate(step(state, k1, h / 2.0), am, dm);
        let k3 = rate(step(state, k2, h / 2.0), am, dm);
        let k4 = rate(step(state, k3, h), a1, d1);
        let sum = (k1.0 + (k2.0 + k3.0) * 2.0 + k4.0, k1.1 + (k2.1 + k3.1) * 2.0 + k4.1, k1.2 + (k2.2 + k3.2) * 2.0 + k4.2);
        state = step(state, sum, h / 6.0);
        out.push(Shift { offset: state.0, velocity: state.1, acceleration: rate(state, a1, d1).1 });
    }
    out
}

/// The wind each sample meets, at its planned position.
fn forcing(samples: &[Sample], field: &WindField) -> Vec<Vector2<f64>> {
    samples.iter().map(|s| wind_acceleration(field.wind_at(s.position), s.velocity)).collect()
}

/// The delay from a commanded to an applied horizontal force, s: the attitude loop's and the
/// motors' time constants summed (see the module's note).
pub fn actuation_lag(gains: &LeeGains) -> f64 {
    gains.kw.x / gains.kr.x + MOTOR_TIME_CONSTANT
}

/// `values` (one per sample) read `lead` seconds later, linearly between samples and held
/// past the last.
fn ahead(samples: &[Sample], values: &[Vector2<f64>], lead: f64) -> Vec<Vector2<f64>> {
    samples
        .iter()
        .map(|s| {
            let t = s.t + lead;
            let k = samples.partition_point(|x| x.t <= t);
            if k >= samples.len() {
                return values[values.len() - 1];
            }
            let (a, b) = (&samples[k - 1], &samples[k]);
            let u = (t - a.t) / (b.t - a.t);
            values[k - 1] + (values[k] - values[k - 1]) * u
        })
        .collect()
}

/// The deviation from the still-air flight the wind is predicted to cause without
/// compensation: δ″ + J δ′ = a_w + u, the loop's force u = −K_p δ − K_d δ′ applied through
/// the [`actuation_lag`].
pub fn predicted_deviation(samples: &[Sample], field: &WindField, gains: &LeeGains) -> Vec<Shift> {
    let damping: Vec<Matrix2<f64>> = samples.iter().map(|s| drag_jacobian(field.wind_at(s.position) - s.velocity)).collect();
    respond(samples, gains, &forcing(samples, field), &damping, actuation_lag(gains))
}

/// The shift that cancels the predicted deviation: c″ + K_d c′ + K_p c = a_w, the wind read
/// [`actuation_lag`] ahead.
pub fn cancelling_shift(samples: &[Sample], field: &WindField, gains: &LeeGains) -> Vec<Shift> {
    let lead = ahead(samples, &forcing(samples, field), actuation_lag(gains));
    respond(samples, gains, &lead, &vec![Matrix2::zeros(); samples.len()], 0.0)
}

/// A compensated reference and what was done to it.
#[derive(Debug, Clone, PartialEq)]
pub struct Compensated {
    /// The planned path with the compensated spline and samples (each sample's `wind` is still
    /// the wind at the planned position, where the drone flies).
    pub path: PlannedPath,
    /// Largest |δ| without compensation, m.
    pub predicted_deviation_m: f64,
    /// Largest |shift| of the reference from the plan, m, after clipping and scaling.
    pub largest_shift_m: f64,
    /// Samples whose shift was cut to keep the reference in the free space.
    pub clipped_samples: usize,
    /// Largest distance between the refitted spline and the shifted samples, m.
    pub fit_error_m: f64,
    /// Peak speed and acceleration of the reference's setpoints (above the plan's by the
    /// shift's own rates; see the module's note on limits).
    pub max_speed: f64,
    pub max_acceleration: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CompensationError {
    #[error(
        "the compensated reference of the {planner} path cannot be refitted within {tolerance_m} m (best {error_m:.4} m between t = {from_s:.2} and {to_s:.2} s after {insertions} knot insertions)"
    )]
    Fit { planner: &'static str, tolerance_m: f64, error_m: f64, from_s: f64, to_s: f64, insertions: usize },
    #[error(
        "the compensated reference of the {planner} path comes {clearance_m:.3} m from {what} at t = {t:.2} s, inside the drone's {radius_m} m radius, even with the shift clipped; fly it uncompensated"
    )]
    Clearance { planner: &'static str, clearance_m: f64, what: String, t: f64, radius_m: f64 },
    #[error(
        "the compensated reference of the {planner} path asks for {needed_n:.3} N of thrust at t = {t:.2} s, more than the motors' {available_n:.3} N"
    )]
    Thrust { planner: &'static str, needed_n: f64, available_n: f64, t: f64 },
}

/// The reference for `path` that cancels the wind `field` predicts (its `response`), for a
/// drone with `gains`, kept in `scene`'s free space and within the motors' thrust.
pub fn compensate(
    path: &PlannedPath,
    field: &WindField,
    scene: &Scene,
    gains: &LeeGains,
    response: Response,
) -> Result<Compensated, CompensationError> {
    let samples = &path.samples;
    let deviation = predicted_deviation(samples, field, gains);
    let predicted_deviation_m = deviation.iter().map(|d| d.offset.norm()).fold(0.0, f64::max);
    // Only the offsets: the reference's rates come from the refitted spline.
    let shift: Vec<Vector2<f64>> = match response {
        Response::ClosedLoop => cancelling_shift(samples, field, gains).into_iter().map(|c| c.offset).collect(),
        Response::QuasiStatic => forcing(samples, field).into_iter().map(|a| a.component_div(&gains.kp.xy())).collect(),
    };
    // Clip: per sample the largest fraction of the shift that keeps the reference a drone's
    // radius from everything (bisection on the fraction; clearance is continuous in it).
    // Clipped a fit tolerance inside the free space, so the refit stays in it.
    let free = |p: Point2<f64>| scene.clearance(p).0 >= scene.drone_radius;
    let clear = |p: Point2<f64>| scene.clearance(p).0 >= scene.drone_radius + FIT_TOLERANCE_M;
    let mut fraction = vec![1.0f64; samples.len()];
    for (k, (s, c)) in samples.iter().zip(&shift).enumerate() {
        if !clear(s.position - c) {
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..20 {
                let mid = 0.5 * (lo + hi);
                if clear(s.position - c * mid) { lo = mid } else { hi = mid }
            }
            fraction[k] = lo;
        }
    }
    let clipped_samples = fraction.iter().filter(|&&f| f < 1.0).count();
    let fraction = smoothed(samples, &fraction, 1.0 / gains.kp.x.sqrt());
    let planner = path.planner.name();
    let spline = fit(samples, &shift, &fraction, &path.spline.knots, planner)?;
    let reference: Vec<Sample> = samples
        .iter()
        .map(|s| {
            let [p, v, a, j, sn] = spline.derivatives(s.t);
            Sample { t: s.t, position: Point2::from(p), velocity: v, acceleration: a, jerk: j, snap: sn, wind: s.wind }
        })
        .collect();
    if let Some((r, s)) = reference.iter().zip(samples).find(|(r, _)| !free(r.position)) {
        let (clearance_m, what) = scene.clearance(r.position);
        return Err(CompensationError::Clearance { planner, clearance_m, what: what.to_string(), t: s.t, radius_m: scene.drone_radius });
    }
    // The thrust the setpoint's acceleration and the weight need, against all four motors'.
    let available_n = 4.0 * MAX_MOTOR_THRUST;
    for r in &reference {
        let needed_n = MASS * r.acceleration.norm().hypot(GRAVITY);
        if needed_n > available_n {
            return Err(CompensationError::Thrust { planner, needed_n, available_n, t: r.t });
        }
    }
    let target = |k: usize| samples[k].position - shift[k] * fraction[k];
    let fit_error_m = reference.iter().enumerate().map(|(k, r)| (r.position - target(k)).norm()).fold(0.0, f64::max);
    let largest_shift_m = reference.iter().zip(samples).map(|(r, s)| (r.position - s.position).norm()).fold(0.0, f64::max);
    let (max_speed, max_acceleration) =
        reference.iter().fold((0.0, 0.0), |(v, a), r| (f64::max(v, r.velocity.norm()), f64::max(a, r.acceleration.norm())));
    let mut compensated = path.clone();
    compensated.spline = spline;
    compensated.samples = reference;
    Ok(Compensated { path: compensated, predicted_deviation_m, largest_shift_m, clipped_samples, fit_error_m, max_speed, max_acceleration })
}

/// `fraction` made smooth without exceeding it: the least value within ±`width` of each
/// instant (an erosion), then its mean over ±`width`. Every instant t lies in the erosion window
/// of every s within `width` of it, so each averaged value is at most f(t): the smoothed shift
/// keeps to the free space wherever the clipped one did. A clipped shift that jumps where the
/// reference meets an obstacle would ask the loop for a step it cannot follow and the spline
/// for a kink it cannot fit; smoothed, it fades in and out on the loop's own time scale.
fn smoothed(samples: &[Sample], fraction: &[f64], width: f64) -> Vec<f64> {
    let within = |k: usize| {
        let t = samples[k].t;
        let from = samples.partition_point(|s| s.t < t - width);
        let to = samples.partition_point(|s| s.t <= t + width);
        from..to
    };
    let eroded: Vec<f64> = (0..samples.len()).map(|k| fraction[within(k)].iter().copied().fold(1.0, f64::min)).collect();
    (0..samples.len())
        .map(|k| {
            let window = &eroded[within(k)];
            window.iter().sum::<f64>() / window.len() as f64
        })
        .collect()
}

/// Least-squares clamped quintic through p − fraction·c at the samples' times, on `knots`
/// refined by midpoint insertion until within [`FIT_TOLERANCE_M`].
fn fit(samples: &[Sample], shift: &[Vector2<f64>], fraction: &[f64], knots: &Knots, planner: &'static str) -> Result<Spline, CompensationError> {
    let targets: Vec<Point2<f64>> = samples.iter().zip(shift).zip(fraction).map(|((s, c), f)| s.position - c * *f).collect();
    let mut durations: Vec<f64> = (0..knots.spans()).map(|s| knots.span_duration(s)).collect();
    let mut insertions = 0;
    loop {
        let knots = Knots::from_durations(&durations);
        let spline = least_squares(&knots, samples, &targets);
        // The worst span: where the fit is furthest from its targets.
        let mut worst = vec![0.0f64; knots.spans()];
        for (s, target) in samples.iter().zip(&targets) {
            let span = knots.span_at(s.t);
            worst[span] = worst[span].max((Point2::from(spline.derivatives(s.t)[0]) - target).norm());
        }
        let (span, &error) = worst.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).expect("a spline has spans");
        if error <= FIT_TOLERANCE_M {
            return Ok(spline);
        }
        // Each span needs samples enough to pin its new points down.
        let samples_in = samples.iter().filter(|s| knots.span_at(s.t) == span).count();
        if insertions == MAX_INSERTIONS || samples_in < 4 {
            let (from_s, to_s) = (knots.span_start(span), knots.span_start(span) + knots.span_duration(span));
            return Err(CompensationError::Fit { planner, tolerance_m: FIT_TOLERANCE_M, error_m: error, from_s, to_s, insertions });
        }
        let half = durations[span] / 2.0;
        durations.splice(span..=span, [half, half]);
        insertions += 1;
    }
}

/// The control points minimising Σ|spline(t_k) − target_k|², by the normal equations (the
/// basis matrix is banded and well conditioned for samples spread over every span).
fn least_squares(knots: &Knots, samples: &[Sample], targets: &[Point2<f64>]) -> Spline {
    let n = knots.points();
    let mut normal = DMatrix::<f64>::zeros(n, n);
    let (mut bx, mut by) = (DVector::<f64>::zeros(n), DVector::<f64>::zeros(n));
    for (s, target) in samples.iter().zip(targets) {
        let t = s.t.clamp(0.0, knots.duration());
        let basis = knots.basis_to(knots.span_at(t), t, 0);
        let row = &basis.rows[0];
        for (a, &wa) in row.iter().enumerate() {
            bx[basis.first + a] += wa * target.x;
            by[basis.first + a] += wa * target.y;
            for (b, &wb) in row.iter().enumerate() {
                normal[(basis.first + a, basis.first + b)] += wa * wb;
            }
        }
    }
    let cholesky = normal.cholesky().expect("every span holds samples, so the normal matrix is positive definite");
    let (x, y) = (cholesky.solve(&bx), cholesky.solve(&by));
    Spline::new(knots.clone(), (0..n).map(|k| Point2::new(x[k], y[k])).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wind_acceleration_is_the_drag_the_wind_adds() {
        // Hovering: the whole drag of the wind.
        let a = wind_acceleration(Vector2::new(2.0, 0.0), Vector2::zeros());
        assert!((a.x - aero_force([2.0, 0.0, 0.0])[0] / MASS).abs() < 1e-12 && a.y == 0.0);
        // Flying with the wind at its speed: no relative air, so the wind cancels the still-air drag.
        let b = wind_acceleration(Vector2::new(0.5, 0.0), Vector2::new(0.5, 0.0));
        assert!((b.x - aero_force([0.5, 0.0, 0.0])[0] / MASS).abs() < 1e-12);
        // The quasi-static offset per m/s at low speed is the cost map's κ/K_p; the body
        // drag adds c·|u|/κ = 0.13 % of it at 1 cm/s.
        let slow = wind_acceleration(Vector2::new(0.01, 0.0), Vector2::zeros()).x / 0.01 / 7.0;
        assert!((slow - DRAG_PER_MASS[0] / 7.0).abs() < 2e-3 * slow, "{slow}");
    }

    /// A constant forcing settles on the quasi-static offset a/K_p, with or without the lag:
    /// the loop is stable with e-folding time about 2/(K_d + κ) ≈ 0.47 s, so after 20 s the
    /// transient is far below 10⁻⁹ of it.
    #[test]
    fn a_steady_wind_settles_on_the_quasi_static_offset() {
        let samples: Vec<Sample> = (0..=2000)
            .map(|k| Sample {
                t: k as f64 * 0.01,
                position: Point2::origin(),
                velocity: Vector2::zeros(),
                acceleration: Vector2::zeros(),
                jerk: Vector2::zeros(),
                snap: Vector2::zeros(),
                wind: Vector2::zeros(),
            })
            .collect();
        let a = Vector2::new(0.6, -0.2);
        let gains = LeeGains::default();
        for damping in [Matrix2::zeros(), Matrix2::identity() * 0.3] {
            let out = respond(&samples, &gains, &vec![a; samples.len()], &vec![damping; samples.len()], 0.2);
            let last = out.last().unwrap();
            assert!((last.offset - a / 7.0).norm() < 1e-9, "{:?}", last.offset);
            assert!(last.velocity.norm() < 1e-9 && last.acceleration.norm() < 1e-8);
            // The first step starts from rest with the whole forcing as acceleration.
            assert_eq!(out[0].acceleration, a);
        }
    }

    #[test]
    fn the_drag_jacobian_is_the_derivative_of_the_drag() {
        let u = Vector2::new(1.3, -0.7);
        let drag = |u: Vector2<f64>| wind_acceleration(u, Vector2::zeros());
        let j = drag_jacobian(u);
        let h = 1e-6;
        for axis in 0..2 {
            let e = Vector2::ith(axis, h);
            let numeric = (drag(u + e) - drag(u - e)) / (2.0 * h);
            assert!((numeric - j.column(axis)).norm() < 1e-6, "{numeric:?} vs {:?}", j.column(axis));
        }
    }
}
