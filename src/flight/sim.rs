//! A 6-DoF Crazyflie flying a planned path through the wind field: rigid body with first-order
//! motors whose saturation the controller feels, linear rotor drag plus quadratic body drag in
//! the air-relative velocity, Dryden turbulence whose strength follows the field's RMS
//! fluctuation, an onboard estimate that drifts with distance flown and is corrected by an
//! overhead camera (the measurement the original's lab made), the Lee controller on that
//! estimate, fixed-step RK4, and collision with the true obstacles.

use nalgebra::{Matrix4, Point2, UnitQuaternion, Vector2, Vector3, Vector4};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::compensation::Compensation;
use super::controller::{Estimate, LeeGains, Setpoint, lee};
use super::gust::DrydenGust;
use super::log::{Condition, Event, EventKind, FlightLog, FlightMeta, MotorSample, PoseSample, SetpointSample, Source, VelocitySample};
use crate::checks::{non_negative, positive};
use crate::crazyflie::{ARM_LENGTH, GRAVITY, INERTIA, MASS, MAX_MOTOR_THRUST, MOTOR_TIME_CONSTANT, TORQUE_PER_THRUST, aero_force};
use crate::plan::{PlannedPath, Sample};
use crate::scene::Scene;
use crate::wind::{WindField, WindFrames};

/// Whether a Wind trial and its No Wind trial share their noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoisePairing {
    /// Every flight draws its own noise, as real flights do: Δ contains the flight-to-flight
    /// scatter the original's figures contain.
    Independent,
    /// A trial's estimate noise is the same with the fans off and on, so Wind − No Wind is the
    /// wind's doing alone (a simulation-only design; say so when reporting it).
    Paired,
}

/// Whether Base is also flown in the original's simplified environment (Base*). The original
/// flew its E2 and E3 Base figures "with obstacles removed or fans switched off, because Base
/// collided" (SPEC §7); Base* flies Base's path, planned with the obstacles, that way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaseStar {
    /// No Base* flights.
    Off,
    /// With the fans on, through the field of the scene without its obstacles (a second field
    /// solve); nothing to collide with.
    ObstaclesRemoved,
    /// With the fans off in both conditions: Base*'s Δ is the flight-to-flight scatter alone.
    FansOff,
}

/// `[fly]` in a pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlyParams {
    /// Flights per planner and condition (the original flew five).
    pub trials: u32,
    /// Base of every flight's seed; the flight's seed is derived from it, the planner, the trial
    /// and (unless `noise = "paired"`) the condition.
    pub seed: u64,
    /// "independent" (default) or "paired".
    pub noise: NoisePairing,
    /// Rigid-body integration rate (RK4), Hz.
    pub integration_hz: f64,
    /// Controller rate, Hz (the firmware runs Lee at 500 Hz).
    pub control_hz: f64,
    /// Logging rate, Hz.
    pub log_hz: f64,
    /// White noise on the estimated velocity, m/s.
    pub velocity_noise_mps: f64,
    /// Random-walk drift of the horizontal position estimate per metre flown, m/√m (optical-flow
    /// odometry integrates velocity, so its error grows with distance).
    pub estimate_drift_m_per_sqrt_m: f64,
    /// Rate of the overhead camera's position fixes, Hz (0 = none: the estimate only drifts).
    pub camera_hz: f64,
    /// Noise of one camera fix, m (1σ per horizontal axis). Between fixes the estimate's
    /// position error is the drift; there is no separate white position noise, since the
    /// estimator's output (what the controller uses and the lab logs) is filtered.
    pub camera_noise_m: f64,
    /// Gust σ per axis = gust_scale · RMS fluctuation / √2 of the field at the drone.
    pub gust_scale: f64,
    /// Integral length scale L of the Dryden turbulence, m.
    pub gust_length_scale_m: f64,
    /// Hover at the goal this long after the path ends, s.
    pub settle_s: f64,
    /// "off" (default), "obstacles_removed" or "fans_off": Base* flights beside Base's.
    pub base_star: BaseStar,
    /// "none" (default) or "predicted_wind": both planners' paths flown again with the fans on
    /// through the reference shifted against the wind the field predicts (rows "Base + comp."
    /// and "WESPR + comp."; their still-air flights fly the path itself).
    #[serde(skip_serializing_if = "is_uncompensated")]
    pub compensation: Compensation,
}

fn is_uncompensated(c: &Compensation) -> bool {
    *c == Compensation::None
}

impl Default for FlyParams {
    fn default() -> Self {
        FlyParams {
            trials: 5,
            seed: 0,
            noise: NoisePairing::Independent,
            integration_hz: 1000.0,
            control_hz: 500.0,
            log_hz: 100.0,
            velocity_noise_mps: 0.03,
            estimate_drift_m_per_sqrt_m: 0.02,
            camera_hz: 30.0,
            camera_noise_m: 0.01,
            gust_scale: 1.0,
            gust_length_scale_m: 0.1,
            settle_s: 1.0,
            base_star: BaseStar::Off,
            compensation: Compensation::None,
        }
    }
}

impl FlyParams {
    pub fn validate(&self) -> Result<(), String> {
        if self.trials == 0 || self.trials > 1000 {
            return Err(format!("trials = {} must be between 1 and 1000", self.trials));
        }
        positive(&[
            ("integration_hz", self.integration_hz),
            ("control_hz", self.control_hz),
            ("log_hz", self.log_hz),
            ("gust_length_scale_m", self.gust_length_scale_m),
        ])?;
        if self.integration_hz < 500.0 {
            return Err(format!("integration_hz = {} must be ≥ 500 (the motor and attitude dynamics need it)", self.integration_hz));
        }
        for (name, rate) in [("control_hz", self.control_hz), ("log_hz", self.log_hz)] {
            let ratio = self.integration_hz / rate;
            if rate > self.integration_hz || (ratio - ratio.round()).abs() > 1e-9 {
                return Err(format!("{name} = {rate} must divide integration_hz = {}", self.integration_hz));
            }
        }
        non_negative(&[
            ("velocity_noise_mps", self.velocity_noise_mps),
            ("estimate_drift_m_per_sqrt_m", self.estimate_drift_m_per_sqrt_m),
            ("camera_hz", self.camera_hz),
            ("camera_noise_m", self.camera_noise_m),
            ("gust_scale", self.gust_scale),
            ("settle_s", self.settle_s),
        ])?;
        if self.camera_hz > self.control_hz {
            return Err(format!(
                "camera_hz = {} must not exceed control_hz = {} (fixes are fused at control steps)",
                self.camera_hz, self.control_hz
            ));
        }
        Ok(())
    }
}

/// The seed of one flight. With paired noise it does not depend on the condition, so a trial's
/// noise and gust draws are the same with the fans off and on.
pub fn flight_seed(params: &FlyParams, planner: crate::plan::Planner, condition: Condition, trial: u32) -> u64 {
    let key = match params.noise {
        NoisePairing::Paired => format!("wespr.fly/{}/{}/{trial}", params.seed, planner.name()),
        NoisePairing::Independent => format!("wespr.fly/{}/{}/{}/{trial}", params.seed, planner.name(), condition.name()),
    };
    let hash = blake3::hash(key.as_bytes());
    u64::from_le_bytes(hash.as_bytes()[..8].try_into().expect("8 bytes"))
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct State {
    p: Vector3<f64>,
    v: Vector3<f64>,
    q: UnitQuaternion<f64>,
    w: Vector3<f64>,
    /// Thrust of each motor, N.
    f: Vector4<f64>,
}

/// d/dt of the state (the quaternion's as a raw 4-vector).
struct Rate {
    p: Vector3<f64>,
    v: Vector3<f64>,
    q: Vector4<f64>,
    w: Vector3<f64>,
    f: Vector4<f64>,
}

/// Motor layout (X configuration, seen from above, x forward): positions and spin directions
/// (+1 counter-clockwise). The allocation maps motor thrusts to (collective, τx, τy, τz).
fn allocation() -> Matrix4<f64> {
    let a = ARM_LENGTH / std::f64::consts::SQRT_2;
    let motors = [(a, -a, -1.0), (-a, -a, 1.0), (-a, a, -1.0), (a, a, 1.0)];
    Matrix4::from_fn(|row, k| {
        let (x, y, spin) = motors[k];
        match row {
            0 => 1.0,
            1 => y,
            2 => -x,
            _ => spin * TORQUE_PER_THRUST,
        }
    })
}

fn derivative(s: &State, command: &Vector4<f64>, wind: &Vector3<f64>, allocation: &Matrix4<f64>) -> Rate {
    let wrench = allocation * s.f;
    let thrust_world = s.q * Vector3::new(0.0, 0.0, wrench[0]);
    let drag = Vector3::from(aero_force((wind - s.v).into()));
    let accel = (thrust_world + drag) / MASS - Vector3::z() * GRAVITY;
    let j = Vector3::from(INERTIA);
    let moment = Vector3::new(wrench[1], wrench[2], wrench[3]);
    let w_dot = (moment - s.w.cross(&j.component_mul(&s.w))).component_div(&j);
    // q̇ = ½ q ⊗ (0, ω)
    let q = s.q.quaternion();
    let omega = nalgebra::Quaternion::new(0.0, s.w.x, s.w.y, s.w.z);
    let q_dot = (q * omega) * 0.5;
    Rate { p: s.v, v: accel, q: q_dot.coords, w: w_dot, f: (command - s.f) / MOTOR_TIME_CONSTANT }
}

fn advance(s: &State, r: &Rate, h: f64) -> State {
    let q = nalgebra::Quaternion::from(s.q.quaternion().coords + r.q * h);
    State { p: s.p + r.p * h, v: s.v + r.v * h, q: UnitQuaternion::new_normalize(q), w: s.w + r.w * h, f: s.f + r.f * h }
}

fn rk4(s: &State, command: &Vector4<f64>, wind: &Vector3<f64>, alloc: &Matrix4<f64>, h: f64) -> State {
    let k1 = derivative(s, command, wind, alloc);
    let k2 = derivative(&advance(s, &k1, h / 2.0), command, wind, alloc);
    let k3 = derivative(&advance(s, &k2, h / 2.0), command, wind, alloc);
    let k4 = derivative(&advance(s, &k3, h), command, wind, alloc);
    let q = s.q.quaternion().coords + (k1.q + k2.q * 2.0 + k3.q * 2.0 + k4.q) * (h / 6.0);
    State {
        p: s.p + (k1.p + k2.p * 2.0 + k3.p * 2.0 + k4.p) * (h / 6.0),
        v: s.v + (k1.v + k2.v * 2.0 + k3.v * 2.0 + k4.v) * (h / 6.0),
        q: UnitQuaternion::new_normalize(nalgebra::Quaternion::from(q)),
        w: s.w + (k1.w + k2.w * 2.0 + k3.w * 2.0 + k4.w) * (h / 6.0),
        f: s.f + (k1.f + k2.f * 2.0 + k3.f * 2.0 + k4.f) * (h / 6.0),
    }
}

/// Motor thrusts for a commanded wrench (collective, τx, τy, τz), and whether a motor limit cut
/// into it. When a motor would exceed its maximum, all four come down by the excess, so the
/// moments survive and the collective thrust gives way: the priority of the firmware's
/// `powerDistributionCap` (crazyflie-firmware `power_distribution_quadrotor.c`). The controller
/// feels the shortfall through its position error.
fn mix(mixer: &Matrix4<f64>, wrench: Vector4<f64>) -> (Vector4<f64>, bool) {
    let f = mixer * wrench;
    let excess = f.max() - MAX_MOTOR_THRUST;
    let f = if excess > 0.0 { f.add_scalar(-excess) } else { f };
    let saturated = excess > 0.0 || f.min() < 0.0;
    (f.map(|x| x.clamp(0.0, MAX_MOTOR_THRUST)), saturated)
}

/// The onboard position estimate's horizontal error: a random walk per metre flown (optical
/// flow integrates velocity), pulled back by each camera fix through the scalar Kalman update
/// of that error (variance P grows by drift²·distance, a fix of variance r has gain P/(P + r)).
struct EstimateError {
    error: Vector2<f64>,
    variance: f64,
}

impl EstimateError {
    fn fly(&mut self, distance: f64, drift: f64, rng: &mut ChaCha8Rng) {
        let sd = drift * distance.sqrt();
        self.error += Vector2::new(StandardNormal.sample(rng), StandardNormal.sample(rng)) * sd;
        self.variance += sd * sd;
    }

    fn fix(&mut self, noise: f64, rng: &mut ChaCha8Rng) {
        let r = noise * noise;
        let gain = if self.variance + r > 0.0 { self.variance / (self.variance + r) } else { 0.0 };
        let reading: Vector2<f64> = Vector2::new(StandardNormal.sample(rng), StandardNormal.sample(rng)) * noise;
        self.error += (reading - self.error) * gain;
        self.variance *= 1.0 - gain;
    }
}

/// The path's setpoint at `t` (linear between samples; the goal, at rest, after the end), at
/// the flight altitude.
pub(crate) fn setpoint_at(samples: &[Sample], t: f64, altitude: f64) -> Setpoint {
    let k = samples.partition_point(|s| s.t <= t);
    let lift = |v: Vector2<f64>, z: f64| Vector3::new(v.x, v.y, z);
    if k >= samples.len() {
        let last = samples[samples.len() - 1];
        return Setpoint { position: lift(last.position.coords, altitude), velocity: Vector3::zeros(), acceleration: Vector3::zeros(), yaw: 0.0 };
    }
    let (a, b) = (samples[k.saturating_sub(1)], samples[k]);
    let u = if b.t > a.t { ((t - a.t) / (b.t - a.t)).clamp(0.0, 1.0) } else { 0.0 };
    let mix = |x: Vector2<f64>, y: Vector2<f64>| x + (y - x) * u;
    Setpoint {
        position: lift(mix(a.position.coords, b.position.coords), altitude),
        velocity: lift(mix(a.velocity, b.velocity), 0.0),
        acceleration: lift(mix(a.acceleration, b.acceleration), 0.0),
        yaw: 0.0,
    }
}

/// The recorded wind at `p` and flight time `t`, the flight starting at the first frame. Past the
/// last frame the last snapshot is carried on by the local mean wind (Taylor's frozen
/// turbulence): the air at `p` is what was `ū·(t − t_end)` upstream of it then.
pub fn resolved_wind(frames: &WindFrames, field: &WindField, p: Point2<f64>, t: f64) -> Vector2<f64> {
    let at = frames.start_s + t;
    if let Some(w) = frames.wind_at(p, at) {
        return w;
    }
    let late = (at - frames.end_s()).max(0.0);
    frames.wind_at(p - field.wind_at(p) * late, frames.end_s()).unwrap_or_else(Vector2::zeros)
}

/// Flies `path` once. `field` is None with the fans off.
pub fn fly(scene: &Scene, path: &PlannedPath, field: Option<&WindField>, params: &FlyParams, trial: u32) -> FlightLog {
    let condition = if field.is_some() { Condition::Wind } else { Condition::NoWind };
    fly_in(scene, path, condition, field, None, params, trial)
}

/// Flies `path` once in still air, labelled and seeded as a flight of `condition`: a Wind trial
/// whose fans were switched off (Base* with `[fly] base_star = "fans_off"`).
pub fn fly_in_still_air(scene: &Scene, path: &PlannedPath, condition: Condition, params: &FlyParams, trial: u32) -> FlightLog {
    fly_in(scene, path, condition, None, None, params, trial)
}

/// Flies `path` once with the fans on through the time-resolved wind `frames` (the field's
/// fluctuations are in them, so no synthetic gust is added; see [`resolved_wind`]).
pub fn fly_through_frames(scene: &Scene, path: &PlannedPath, field: &WindField, frames: &WindFrames, params: &FlyParams, trial: u32) -> FlightLog {
    fly_in(scene, path, Condition::Wind, Some(field), Some(frames), params, trial)
}

/// Flies `path` once: in still air, in the mean `field` with Dryden gusts, or through `frames`.
///
/// The pose it logs is what the lab measures, the onboard estimate fused with the camera (the
/// original's tracking errors are of that); the true position is kept as `true.x`, `true.y`,
/// `true.z`, and collisions are judged on it.
fn fly_in(
    scene: &Scene,
    path: &PlannedPath,
    condition: Condition,
    field: Option<&WindField>,
    frames: Option<&WindFrames>,
    params: &FlyParams,
    trial: u32,
) -> FlightLog {
    let seed = flight_seed(params, path.planner, condition, trial);
    let mut noise_rng = ChaCha8Rng::seed_from_u64(seed);
    // Gusts draw from their own stream, so with paired noise the estimate's noise is identical
    // with fans off and on.
    let mut gust_rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
    let normal = |rng: &mut ChaCha8Rng| -> f64 { StandardNormal.sample(rng) };

    let alloc = allocation();
    let mixer = alloc.try_inverse().expect("the X allocation is invertible");
    let gains = LeeGains::default();
    let altitude = scene.h_min;
    let h = 1.0 / params.integration_hz;
    let control_every = (params.integration_hz / params.control_hz).round() as usize;
    let log_every = (params.integration_hz / params.log_hz).round() as usize;
    let control_dt = control_every as f64 * h;
    let camera_every = (params.camera_hz > 0.0).then(|| (params.control_hz / params.camera_hz).round().max(1.0) as usize);
    let duration = path.spline.knots.duration() + params.settle_s;
    let steps = (duration / h).round() as usize;

    let start = Vector3::new(scene.start.x, scene.start.y, altitude);
    let hover = Vector4::repeat(MASS * GRAVITY / 4.0);
    let mut state = State { p: start, v: Vector3::zeros(), q: UnitQuaternion::identity(), w: Vector3::zeros(), f: hover };
    let mut command = hover;
    let mut saturated = false;
    let mut gust = DrydenGust::stationary(&mut gust_rng);
    let mut estimate_error = EstimateError { error: Vector2::zeros(), variance: 0.0 };
    let mut last_xy = Vector2::new(start.x, start.y);
    let mut wind = Vector3::zeros();
    let mut measured = start;

    let meta = FlightMeta { planner: Some(path.planner), condition: Some(condition), trial: Some(trial), source: Source::Simulated { seed } };
    let mut log = FlightLog::empty(meta);
    log.motor_unit = "N".into();
    log.events.push(Event { t: 0.0, kind: EventKind::Takeoff, detail: "airborne at the start, hovering at h_min".into() });
    let series = ["wind.x", "wind.y", "true.x", "true.y", "true.z", "motors.saturated"];
    let mut extra: Vec<Vec<(f64, f64)>> = vec![Vec::new(); series.len()];
    for step in 0..=steps {
        let t = step as f64 * h;
        let (clearance, what) = scene.clearance(Point2::new(state.p.x, state.p.y));
        if clearance < scene.drone_radius {
            log.events.push(Event { t, kind: EventKind::Collision, detail: format!("{what} (centre {clearance:.3} m from it)") });
            break;
        }
        let setpoint = setpoint_at(&path.samples, t, altitude);
        if step % control_every == 0 {
            let xy = Vector2::new(state.p.x, state.p.y);
            if let Some(field) = field {
                let at = Point2::from(xy);
                let w = match frames {
                    Some(frames) => resolved_wind(frames, field, at, t),
                    None => {
                        let rms = field.frame().bilinear(&field.rms, at);
                        let mean = field.wind_at(at);
                        // Taylor's hypothesis: the eddies pass the drone at the air's speed relative
                        // to it; the fluctuation itself keeps them turning over where the mean air is still.
                        let relative = mean - Vector2::new(state.v.x, state.v.y);
                        let passing = (relative.norm_squared() + rms * rms).sqrt();
                        if passing > 0.0 {
                            gust.step(control_dt, params.gust_length_scale_m / passing, &mut gust_rng);
                        }
                        mean + gust.velocity(params.gust_scale * rms / std::f64::consts::SQRT_2, relative)
                    }
                };
                wind = Vector3::new(w.x, w.y, field.vertical_at(at));
            }
            estimate_error.fly((xy - last_xy).norm(), params.estimate_drift_m_per_sqrt_m, &mut noise_rng);
            last_xy = xy;
            if camera_every.is_some_and(|every| (step / control_every).is_multiple_of(every)) {
                estimate_error.fix(params.camera_noise_m, &mut noise_rng);
            }
            let velocity_noise = Vector3::new(normal(&mut noise_rng), normal(&mut noise_rng), normal(&mut noise_rng)) * params.velocity_noise_mps;
            let drift = estimate_error.error;
            measured = state.p + Vector3::new(drift.x, drift.y, 0.0);
            let estimate = Estimate { position: measured, velocity: state.v + velocity_noise, attitude: state.q, rate: state.w };
            let c = lee(&estimate, &setpoint, &gains, MASS);
            (command, saturated) = mix(&mixer, Vector4::new(c.thrust, c.moment.x, c.moment.y, c.moment.z));
        }
        if step % log_every == 0 {
            log.pose.push(PoseSample { t, position: measured, orientation: state.q });
            log.velocity.push(VelocitySample { t, velocity: state.v });
            log.setpoint.push(SetpointSample {
                t,
                position: setpoint.position,
                velocity: setpoint.velocity,
                acceleration: setpoint.acceleration,
                yaw: setpoint.yaw,
            });
            log.motors.push(MotorSample { t, motors: state.f.into() });
            let values = [wind.x, wind.y, state.p.x, state.p.y, state.p.z, if saturated { 1.0 } else { 0.0 }];
            for (column, value) in extra.iter_mut().zip(values) {
                column.push((t, value));
            }
        }
        if step == steps {
            log.events.push(Event { t, kind: EventKind::Landing, detail: "settled at the goal".into() });
            break;
        }
        state = rk4(&state, &command, &wind, &alloc, h);
    }
    log.extra = series.iter().map(|s| s.to_string()).zip(extra).collect();
    log
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crazyflie::DRAG_PER_MASS;

    /// The allocation's inverse splits a pure collective thrust equally and a pure yaw moment
    /// into ± equal motor pairs.
    #[test]
    fn mixer_splits_thrust_and_yaw() {
        let mixer = allocation().try_inverse().unwrap();
        let f = mixer * Vector4::new(0.4, 0.0, 0.0, 0.0);
        assert!(f.iter().all(|&x| (x - 0.1).abs() < 1e-12), "{f:?}");
        let y = mixer * Vector4::new(0.0, 0.0, 0.0, 1e-4);
        let expected = 1e-4 / (4.0 * TORQUE_PER_THRUST);
        assert!((y[1] - expected).abs() < 1e-12 && (y[0] + expected).abs() < 1e-12, "{y:?}");
    }

    /// The estimate's error: without fixes a random walk of variance drift²·distance per axis; with
    /// a fix every d metres it settles at the steady-state Kalman posterior
    /// P = P⁻r/(P⁻ + r), P⁻ = (q + √(q² + 4qr))/2, q = drift²·d, r = σ_cam² — the filter's own
    /// variance and the sampled spread of its error both.
    #[test]
    fn the_estimate_drifts_with_distance_and_the_camera_bounds_it() {
        let (drift, noise, step, fix_every) = (0.02, 0.01, 0.002, 17);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let runs = 4000;
        let (mut walk, mut fused, mut reported) = (0.0, 0.0, 0.0);
        for _ in 0..runs {
            let mut free = EstimateError { error: Vector2::zeros(), variance: 0.0 };
            let mut corrected = EstimateError { error: Vector2::zeros(), variance: 0.0 };
            for k in 1..=(fix_every * 200) {
                free.fly(step, drift, &mut rng);
                corrected.fly(step, drift, &mut rng);
                if k % fix_every == 0 {
                    corrected.fix(noise, &mut rng);
                }
            }
            walk += free.error.x * free.error.x;
            fused += corrected.error.x * corrected.error.x;
            reported = corrected.variance;
        }
        let distance = step * (fix_every * 200) as f64;
        let walk = walk / runs as f64;
        assert!((walk / (drift * drift * distance) - 1.0).abs() < 0.06, "{walk} vs {}", drift * drift * distance);
        let (q, r) = (drift * drift * step * fix_every as f64, noise * noise);
        let prior = (q + (q * q + 4.0 * q * r).sqrt()) / 2.0;
        let posterior = prior * r / (prior + r);
        assert!((reported / posterior - 1.0).abs() < 1e-9, "{reported} vs {posterior}");
        let fused = fused / runs as f64;
        assert!((fused / posterior - 1.0).abs() < 0.06, "{fused} vs {posterior}");
    }

    /// A demand past a motor's limit keeps the moments and gives up collective thrust.
    #[test]
    fn saturation_keeps_the_moments_and_cuts_the_collective() {
        let alloc = allocation();
        let mixer = alloc.try_inverse().unwrap();
        let demand = Vector4::new(4.0 * MAX_MOTOR_THRUST, 2e-4, -1e-4, 0.0);
        let (f, saturated) = mix(&mixer, demand);
        assert!(saturated && f.max() <= MAX_MOTOR_THRUST + 1e-15, "{f:?}");
        let wrench = alloc * f;
        assert!((wrench[1] - 2e-4).abs() < 1e-12 && (wrench[2] + 1e-4).abs() < 1e-12, "{wrench:?}");
        assert!(wrench[0] < demand[0]);
        let (hover, saturated) = mix(&mixer, Vector4::new(MASS * GRAVITY, 0.0, 0.0, 0.0));
        assert!(!saturated && (hover.sum() - MASS * GRAVITY).abs() < 1e-12);
    }

    /// Hover thrust with no wind: the body stays put (RK4 keeps the equilibrium exactly up to rounding).
    #[test]
    fn hover_is_an_equilibrium() {
        let alloc = allocation();
        let hover = Vector4::repeat(MASS * GRAVITY / 4.0);
        let mut s = State { p: Vector3::zeros(), v: Vector3::zeros(), q: UnitQuaternion::identity(), w: Vector3::zeros(), f: hover };
        for _ in 0..1000 {
            s = rk4(&s, &hover, &Vector3::zeros(), &alloc, 1e-3);
        }
        assert!(s.p.norm() < 1e-12 && s.v.norm() < 1e-12, "{:?}", s.p);
    }

    /// In a steady wind u with hover thrust, the body's horizontal velocity relaxes towards u.
    #[test]
    fn linear_drag_relaxes_towards_the_wind() {
        let alloc = allocation();
        let hover = Vector4::repeat(MASS * GRAVITY / 4.0);
        let wind = Vector3::new(2.0, 0.0, 0.0);
        let mut s = State { p: Vector3::zeros(), v: Vector3::zeros(), q: UnitQuaternion::identity(), w: Vector3::zeros(), f: hover };
        for _ in 0..2000 {
            s = rk4(&s, &hover, &wind, &alloc, 1e-3);
        }
        // Rotor drag alone: v(t) = u (1 − e^{−κ t}); the quadratic body drag makes it faster.
        let rotor_only = 2.0 * (1.0 - (-DRAG_PER_MASS[0] * 2.0f64).exp());
        assert!(s.v.x > rotor_only && s.v.x < 2.0, "{} vs {rotor_only}", s.v.x);
    }
}
