//! Refinement of an A* path into a smooth, time-parameterised trajectory (SPEC §5).
//!
//! The curve is a clamped quintic B-spline in time (a C⁴ piecewise Bézier curve, see
//! [`super::bspline`]). Its interior de Boor points start on the simplified A* path and stay in
//! axis-aligned boxes of free (dilated) space grown around their seeds. Block-coordinate descent
//! alternates two blocks:
//!
//! 1. control points, times fixed: J = λ_p J_path + λ_s J_snap + λ_t J_thrust + λ_w J_wall is a
//!    quadratic in the points once the wind along the curve, the nearest reference points and
//!    the wall pushes are frozen at the current curve (a Gauss–Newton step); the box-constrained
//!    QP is solved exactly per axis ([`super::boxqp`]);
//! 2. span times, points fixed: each span's duration is tried ×(1 ± δ), every candidate rescaled
//!    to the tightest time that respects v_max and a_max, and kept when J drops.
//!
//! J_path is the time-mean squared distance to the reference path, J_snap = ∫‖snap‖² dt,
//! J_thrust = ∫‖a − f_d/m‖² dt (horizontal rotor force per unit mass against the Crazyflie's
//! drag f_d/m = (κ + c|u − v|)(u − v), linear rotor drag plus quadratic body drag,
//! [`crazyflie::aero_force`]; the Gauss–Newton step freezes |u − v| at the current curve),
//! J_wall the time-mean squared shortfall of clearance below the dilation radius. The sampled curve is then checked against the exact obstacle
//! geometry; a span that comes too close is split (knot insertion) and the descent rerun.

use nalgebra::{DMatrix, DVector, Point2};
use serde::{Deserialize, Serialize};

use super::boxqp::{QpError, solve_box_qp};
use super::bspline::{DEGREE, GAUSS4, Knots, Spline};
use super::costmap::CostMap;
use crate::crazyflie;
use crate::scene::Scene;
use crate::wind::WindField;

/// Horizontal linear rotor drag per unit mass of a Crazyflie ([`crazyflie::DRAG_PER_MASS`]).
pub const CRAZYFLIE_DRAG_PER_MASS: f64 = crazyflie::DRAG_PER_MASS[0];
/// Horizontal quadratic body drag per unit mass of a Crazyflie, ½ρ C_D A / m, 1/m
/// ([`crazyflie::BODY_DRAG_AREA`]).
pub const CRAZYFLIE_BODY_DRAG_PER_MASS: f64 = 0.5 * crazyflie::AIR_DENSITY * crazyflie::BODY_DRAG_AREA[0] / crazyflie::MASS;

/// `[plan]` in a pipeline: the trajectory's weights, limits and sampling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanParams {
    /// λ_p, per m² of mean squared distance to the reference path.
    pub lambda_path: f64,
    /// λ_s, per m²/s⁷ of ∫‖snap‖².
    pub lambda_snap: f64,
    /// λ_t, per m²/s³ of ∫‖thrust/m‖².
    pub lambda_thrust: f64,
    /// λ_w, per m² of mean squared clearance shortfall.
    pub lambda_wall: f64,
    /// λ_T, per second of flight: without it the smoothness terms favour flying ever slower, so
    /// the time block would never move time from straights to corners.
    pub lambda_time: f64,
    /// Spacing of the initial de Boor points along the simplified path, metres.
    pub control_spacing_m: f64,
    /// Largest half-width of a control point's safety box, metres.
    pub box_half_m: f64,
    /// Speed limit, m/s.
    pub v_max: f64,
    /// Horizontal acceleration limit, m/s².
    pub a_max: f64,
    /// κ = K/m of the linear rotor drag, 1/s.
    pub drag_per_mass: f64,
    /// c = ½ρ C_D A / m of the quadratic body drag, 1/m.
    pub body_drag_per_mass: f64,
    /// Outer block-coordinate iterations at most.
    pub iterations: usize,
    /// Relative change of J below which the descent stops.
    pub tolerance: f64,
    /// Span splits allowed when the sampled curve comes too close to an obstacle.
    pub max_splits: usize,
    /// Rate of the sampled trajectory, Hz.
    pub sample_hz: f64,
}

impl Default for PlanParams {
    fn default() -> Self {
        PlanParams {
            lambda_path: 1000.0,
            lambda_snap: 1e-3,
            lambda_thrust: 1e-2,
            lambda_wall: 1000.0,
            lambda_time: 1.0,
            control_spacing_m: 0.25,
            box_half_m: 0.10,
            v_max: 1.0,
            a_max: 1.5,
            drag_per_mass: CRAZYFLIE_DRAG_PER_MASS,
            body_drag_per_mass: CRAZYFLIE_BODY_DRAG_PER_MASS,
            iterations: 10,
            tolerance: 1e-3,
            max_splits: 8,
            sample_hz: 100.0,
        }
    }
}

impl PlanParams {
    pub fn validate(&self) -> Result<(), String> {
        crate::checks::non_negative(&[
            ("lambda_path", self.lambda_path),
            ("lambda_snap", self.lambda_snap),
            ("lambda_thrust", self.lambda_thrust),
            ("lambda_wall", self.lambda_wall),
            ("lambda_time", self.lambda_time),
            ("drag_per_mass", self.drag_per_mass),
            ("body_drag_per_mass", self.body_drag_per_mass),
            ("tolerance", self.tolerance),
        ])?;
        crate::checks::positive(&[
            ("control_spacing_m", self.control_spacing_m),
            ("box_half_m", self.box_half_m),
            ("v_max", self.v_max),
            ("a_max", self.a_max),
            ("sample_hz", self.sample_hz),
        ])?;
        if self.lambda_path <= 0.0 {
            return Err("lambda_path must be > 0: it is what ties the curve to the A* path".into());
        }
        if self.iterations == 0 {
            return Err("iterations must be ≥ 1".into());
        }
        Ok(())
    }
}

/// The objective's parts at the final curve.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Terms {
    pub path: f64,
    pub snap: f64,
    pub thrust: f64,
    pub wall: f64,
    /// Duration, s.
    pub time: f64,
    pub total: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Refined {
    pub spline: Spline,
    /// The curve before any descent: de Boor points on their seeds, uniform spans timed to the
    /// limits. Comparing it with `spline` shows what the optimisation itself bought.
    pub seed: Spline,
    pub terms: Terms,
    pub iterations: usize,
    pub splits: usize,
    /// Smallest exact clearance of the densely sampled curve, metres, and where.
    pub min_clearance: f64,
    pub min_clearance_at: Point2<f64>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RefineError {
    #[error(
        "the smoothed trajectory passes {clearance:.3} m from {obstacle} at ({x:.3}, {y:.3}), closer than the drone radius {radius:.3} m, \
         even after {splits} span splits; raise [costmap] buffer_m or lower [plan] control_spacing_m"
    )]
    Collision { x: f64, y: f64, clearance: f64, radius: f64, obstacle: String, splits: usize },
    #[error("control-point QP: {0}")]
    Qp(#[from] QpError),
}

/// What refinement reads from the world.
pub struct World<'a> {
    pub scene: &'a Scene,
    pub field: &'a WindField,
    pub costmap: &'a CostMap,
}

/// Axis-aligned box a control point must stay in.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Aabb {
    lo: Point2<f64>,
    hi: Point2<f64>,
}

/// O(1) "is this rectangle of cells free" over the cost map's obstacle mask.
struct FreeSpace<'a> {
    costmap: &'a CostMap,
    /// Summed-area table of obstacle cells, (nx+1) × (ny+1).
    sum: Vec<u32>,
}

impl<'a> FreeSpace<'a> {
    fn new(costmap: &'a CostMap) -> Self {
        let (nx, ny) = (costmap.frame.nx, costmap.frame.ny);
        let mut sum = vec![0u32; (nx + 1) * (ny + 1)];
        for j in 0..ny {
            for i in 0..nx {
                sum[(j + 1) * (nx + 1) + i + 1] =
                    costmap.obstacle[j * nx + i] as u32 + sum[j * (nx + 1) + i + 1] + sum[(j + 1) * (nx + 1) + i] - sum[j * (nx + 1) + i];
            }
        }
        FreeSpace { costmap, sum }
    }

    fn free(&self, (i0, j0): (usize, usize), (i1, j1): (usize, usize)) -> bool {
        let w = self.costmap.frame.nx + 1;
        self.sum[(j1 + 1) * w + i1 + 1] + self.sum[j0 * w + i0] == self.sum[j0 * w + i1 + 1] + self.sum[(j1 + 1) * w + i0]
    }

    /// The largest box (cell centres, up to `half` metres from the seed cell each way) of free
    /// cells around `seed`, grown one row or column at a time in turn, and widened to hold the seed.
    fn grow(&self, seed: Point2<f64>, half: f64) -> Aabb {
        let frame = &self.costmap.frame;
        let Some((ci, cj)) = frame.cell_of(seed).filter(|&c| self.free(c, c)) else {
            return Aabb { lo: seed, hi: seed };
        };
        let reach = (half / frame.resolution).floor() as usize;
        let (mut lo, mut hi) = ((ci, cj), (ci, cj));
        loop {
            let mut grew = false;
            if lo.0 > 0 && ci - lo.0 < reach && self.free((lo.0 - 1, lo.1), (lo.0 - 1, hi.1)) {
                lo.0 -= 1;
                grew = true;
            }
            if hi.0 + 1 < frame.nx && hi.0 - ci < reach && self.free((hi.0 + 1, lo.1), (hi.0 + 1, hi.1)) {
                hi.0 += 1;
                grew = true;
            }
            if lo.1 > 0 && cj - lo.1 < reach && self.free((lo.0, lo.1 - 1), (hi.0, lo.1 - 1)) {
                lo.1 -= 1;
                grew = true;
            }
            if hi.1 + 1 < frame.ny && hi.1 - cj < reach && self.free((lo.0, hi.1 + 1), (hi.0, hi.1 + 1)) {
                hi.1 += 1;
                grew = true;
            }
            if !grew {
                break;
            }
        }
        let (a, b) = (frame.centre(lo.0, lo.1), frame.centre(hi.0, hi.1));
        Aabb { lo: Point2::new(a.x.min(seed.x), a.y.min(seed.y)), hi: Point2::new(b.x.max(seed.x), b.y.max(seed.y)) }
    }
}

/// A polyline with arc lengths, for projections and resampling.
pub struct Polyline<'a> {
    points: &'a [Point2<f64>],
    arc: Vec<f64>,
}

impl<'a> Polyline<'a> {
    pub fn new(points: &'a [Point2<f64>]) -> Self {
        let mut arc = vec![0.0];
        for w in points.windows(2) {
            arc.push(arc[arc.len() - 1] + (w[1] - w[0]).norm());
        }
        Polyline { points, arc }
    }

    pub fn length(&self) -> f64 {
        self.arc[self.arc.len() - 1]
    }

    /// The point at arc length `s`.
    pub fn at(&self, s: f64) -> Point2<f64> {
        let k = self.arc.partition_point(|&a| a <= s).clamp(1, self.points.len().max(2) - 1);
        let (a, b) = (self.points[k - 1], self.points[k]);
        let len = self.arc[k] - self.arc[k - 1];
        if len > 0.0 { a + (b - a) * ((s - self.arc[k - 1]) / len).clamp(0.0, 1.0) } else { a }
    }

    /// Nearest point on segments `from..` (searching forward only keeps successive projections
    /// of a curve in path order); returns it and its segment.
    fn project_from(&self, p: Point2<f64>, from: usize) -> (Point2<f64>, usize) {
        let mut best = (self.points[from], from, f64::INFINITY);
        for k in from..self.points.len().saturating_sub(1) {
            let q = crate::geometry::closest_on_segment(self.points[k], self.points[k + 1], p);
            let d = (q - p).norm_squared();
            if d < best.2 {
                best = (q, k, d);
            }
        }
        (best.0, best.1)
    }
}

/// Shortest time to cover `length` from rest to rest under v_max and a_max (trapezoid).
pub fn trapezoid_duration(length: f64, v_max: f64, a_max: f64) -> f64 {
    if length >= v_max * v_max / a_max { length / v_max + v_max / a_max } else { 2.0 * (length / a_max).sqrt() }
}

/// Samples per span for the speed and acceleration limits during the descent, and for the
/// final timing (uniform rescaling keeps the shape, so the clearance check still holds).
const LIMIT_SAMPLES: usize = 8;
const FINAL_LIMIT_SAMPLES: usize = 64;
/// Step of the dense clearance check, seconds (a quarter of the 100 Hz output step).
const CHECK_DT: f64 = 0.0025;
/// λ_w a failed clearance check raises from (tenfold per failure), when the parameter is smaller.
const WALL_BOOST_FLOOR: f64 = 100.0;
/// Control points held at each end: P₀ = P₁ = P₂ makes the curve start (and end) at rest
/// with zero acceleration.
const FIXED: usize = 3;

struct Refiner<'a> {
    world: &'a World<'a>,
    reference: Polyline<'a>,
    params: &'a PlanParams,
    /// Clearance the wall term asks for: the dilation radius, raised by twice the shortfall
    /// after each failed check (the soft term settles just short of its target).
    safe: f64,
    /// λ_w in force: the parameter, raised tenfold after each failed clearance check.
    lambda_wall: f64,
}

/// The objective at a curve, and optionally its quadratic model in the control points.
struct Model {
    terms: Terms,
    system: Option<(DMatrix<f64>, [DVector<f64>; 2])>,
}

impl Refiner<'_> {
    fn evaluate(&self, spline: &Spline, assemble: bool) -> Model {
        let p = self.params;
        let n = spline.points.len();
        let duration = spline.knots.duration();
        let mut system = assemble.then(|| (DMatrix::<f64>::zeros(n, n), [DVector::<f64>::zeros(n), DVector::<f64>::zeros(n)]));
        let mut terms = Terms::default();
        let mut segment = 0;
        for span in 0..spline.knots.spans() {
            let (t0, dt) = (spline.knots.span_start(span), spline.knots.span_duration(span));
            for (x, w) in GAUSS4 {
                let t = t0 + x * dt;
                let weight = w * dt;
                let basis = spline.knots.basis_to(span, t, 4);
                let r = Point2::from(basis.eval(0, &spline.points));
                let (v, a, snap) = (basis.eval(1, &spline.points), basis.eval(2, &spline.points), basis.eval(4, &spline.points));
                let wind = self.world.field.wind_at(r);
                let kappa = p.drag_per_mass + p.body_drag_per_mass * (wind - v).norm();
                let (target, seg) = self.reference.project_from(r, segment);
                segment = seg;
                let (clearance, gradient) = self.world.costmap.clearance_at(r);
                let push = (clearance < self.safe).then(|| gradient.try_normalize(1e-9)).flatten().map(|g| (self.safe - clearance, g));
                terms.path += weight * (r - target).norm_squared() / duration;
                terms.snap += weight * snap.norm_squared();
                terms.thrust += weight * (a + (v - wind) * kappa).norm_squared();
                if let Some((shortfall, _)) = push {
                    terms.wall += weight * shortfall * shortfall / duration;
                }
                if let Some((h, b)) = system.as_mut() {
                    let (c0, c1, c2, c4) = (&basis.rows[0], &basis.rows[1], &basis.rows[2], &basis.rows[4]);
                    let e: [f64; DEGREE + 1] = std::array::from_fn(|k| c2[k] + kappa * c1[k]);
                    let wp = p.lambda_path * weight / duration;
                    let ww = if push.is_some() { self.lambda_wall * weight / duration } else { 0.0 };
                    let wall_target = push.map(|(s, g)| r + g * s).unwrap_or(r);
                    for ka in 0..=DEGREE {
                        let ia = basis.first + ka;
                        for kb in 0..=DEGREE {
                            let ib = basis.first + kb;
                            h[(ia, ib)] +=
                                (wp + ww) * c0[ka] * c0[kb] + p.lambda_thrust * weight * e[ka] * e[kb] + p.lambda_snap * weight * c4[ka] * c4[kb];
                        }
                        for axis in 0..2 {
                            b[axis][ia] +=
                                wp * c0[ka] * target[axis] + ww * c0[ka] * wall_target[axis] + p.lambda_thrust * weight * e[ka] * kappa * wind[axis];
                        }
                    }
                }
            }
        }
        terms.time = duration;
        terms.total = p.lambda_path * terms.path
            + p.lambda_snap * terms.snap
            + p.lambda_thrust * terms.thrust
            + self.lambda_wall * terms.wall
            + p.lambda_time * terms.time;
        Model { terms, system }
    }

    /// The same curve re-timed as fast as v_max and a_max allow (uniform time scaling keeps
    /// the shape: speeds scale by 1/c, accelerations by 1/c²).
    fn tighten(&self, spline: &Spline, samples: usize) -> Spline {
        let (mut v_peak, mut a_peak) = (0.0f64, 0.0f64);
        for span in 0..spline.knots.spans() {
            let (t0, dt) = (spline.knots.span_start(span), spline.knots.span_duration(span));
            for q in 0..=samples {
                let t = t0 + dt * q as f64 / samples as f64;
                let basis = spline.knots.basis_to(span, t, 2);
                v_peak = v_peak.max(basis.eval(1, &spline.points).norm());
                a_peak = a_peak.max(basis.eval(2, &spline.points).norm());
            }
        }
        // The final timing keeps a 1e-4 margin for peaks between its samples.
        let margin = if samples == FINAL_LIMIT_SAMPLES { 1.0 + 1e-4 } else { 1.0 };
        let scale = margin * (v_peak / self.params.v_max).max((a_peak / self.params.a_max).sqrt());
        if !(scale.is_finite() && scale > 0.0) {
            return spline.clone();
        }
        let durations: Vec<f64> = spline.durations().iter().map(|d| d * scale).collect();
        Spline::new(Knots::from_durations(&durations), spline.points.clone())
    }

    fn tighten_fast(&self, spline: &Spline) -> Spline {
        self.tighten(spline, LIMIT_SAMPLES)
    }

    /// Block 1: the exact box-constrained QP in the control points, per axis.
    fn points_step(&self, spline: &Spline, boxes: &[Aabb]) -> Result<Spline, QpError> {
        let (h, b) = self.evaluate(spline, true).system.expect("assembled");
        let n = spline.points.len();
        let free: Vec<usize> = (FIXED..n - FIXED).collect();
        let hff = DMatrix::from_fn(free.len(), free.len(), |r, c| h[(free[r], free[c])]);
        let mut points = spline.points.clone();
        for axis in 0..2 {
            let fixed_part = |row: usize| (0..FIXED).chain(n - FIXED..n).map(|c| h[(row, c)] * spline.points[c][axis]).sum::<f64>();
            let rhs = DVector::from_fn(free.len(), |r, _| b[axis][free[r]] - fixed_part(free[r]));
            let lo: Vec<f64> = free.iter().map(|&k| boxes[k].lo[axis]).collect();
            let hi: Vec<f64> = free.iter().map(|&k| boxes[k].hi[axis]).collect();
            let mut x = DVector::from_fn(free.len(), |r, _| spline.points[free[r]][axis]);
            solve_box_qp(&hff, &rhs, &lo, &hi, &mut x)?;
            for (r, &k) in free.iter().enumerate() {
                points[k][axis] = x[r];
            }
        }
        Ok(Spline::new(spline.knots.clone(), points))
    }

    /// Block 2: span durations by a pattern search on their logarithms — each span tries
    /// ×(1 ± step), every candidate re-tightened to the limits; a span's step grows after a
    /// success and halves after a failure.
    fn times_step(&self, spline: Spline, cost: f64, steps: &mut [f64]) -> (Spline, f64) {
        let (mut best, mut best_cost) = (spline, cost);
        for (span, step) in steps.iter_mut().enumerate() {
            let mut improved = false;
            for factor in [1.0 - *step, 1.0 / (1.0 - *step)] {
                let mut durations = best.durations();
                durations[span] *= factor;
                let candidate = self.tighten_fast(&Spline::new(Knots::from_durations(&durations), best.points.clone()));
                let candidate_cost = self.evaluate(&candidate, false).terms.total;
                if candidate_cost < best_cost * (1.0 - 1e-9) {
                    (best, best_cost) = (candidate, candidate_cost);
                    improved = true;
                    break;
                }
            }
            *step = if improved { (*step * 1.5).min(0.5) } else { *step * 0.5 };
        }
        (best, best_cost)
    }

    /// Block-coordinate descent from `spline` until J settles.
    fn descend(&self, mut spline: Spline, boxes: &[Aabb]) -> Result<(Spline, usize), QpError> {
        let mut cost = self.evaluate(&spline, false).terms.total;
        let mut steps = vec![0.2; spline.knots.spans()];
        for iteration in 1..=self.params.iterations {
            spline = self.tighten_fast(&self.points_step(&spline, boxes)?);
            let after_points = self.evaluate(&spline, false).terms.total;
            let (next, next_cost) = self.times_step(spline, after_points, &mut steps);
            spline = next;
            let change = (cost - next_cost).abs() / cost.abs().max(f64::MIN_POSITIVE);
            cost = next_cost;
            if change < self.params.tolerance {
                return Ok((spline, iteration));
            }
        }
        Ok((spline, self.params.iterations))
    }

    /// Smallest exact clearance along the curve, where, and to what.
    fn check(&self, spline: &Spline) -> (f64, f64, Point2<f64>, String) {
        let duration = spline.knots.duration();
        let steps = (duration / CHECK_DT).ceil() as usize;
        let mut worst = (f64::INFINITY, 0.0, Point2::origin(), String::new());
        for q in 0..=steps {
            let t = (q as f64 * CHECK_DT).min(duration);
            let p = Point2::from(spline.derivatives(t)[0]);
            let (clearance, what) = self.world.scene.clearance(p);
            if clearance < worst.0 {
                worst = (clearance, t, p, what.to_owned());
            }
        }
        worst
    }
}

/// Refines the simplified A* path `reference` (start to goal) into a trajectory.
pub fn refine(world: &World, reference: &[Point2<f64>], params: &PlanParams) -> Result<Refined, RefineError> {
    let mut refiner =
        Refiner { world, reference: Polyline::new(reference), params, safe: world.costmap.info.dilation_m, lambda_wall: params.lambda_wall };
    let space = FreeSpace::new(world.costmap);
    let (start, goal) = (reference[0], reference[reference.len() - 1]);
    let length = refiner.reference.length();
    let interior = ((length / params.control_spacing_m).round() as usize).max(2);
    let seeds: Vec<Point2<f64>> = (1..=interior).map(|k| refiner.reference.at(length * k as f64 / (interior + 1) as f64)).collect();
    let mut points = vec![start; FIXED];
    points.extend(&seeds);
    points.extend([goal; FIXED]);
    let fixed_box = |p: Point2<f64>| Aabb { lo: p, hi: p };
    let mut boxes: Vec<Aabb> = points
        .iter()
        .enumerate()
        .map(|(k, &p)| if k < FIXED || k >= points.len() - FIXED { fixed_box(p) } else { space.grow(p, params.box_half_m) })
        .collect();
    let spans = points.len() - DEGREE;
    let span = trapezoid_duration(length.max(1e-3), params.v_max, params.a_max) / spans as f64;
    let seed = refiner.tighten(&Spline::new(Knots::from_durations(&vec![span; spans]), points), FINAL_LIMIT_SAMPLES);
    let mut spline = seed.clone();
    let mut iterations = 0;
    for splits in 0..=params.max_splits {
        let (descended, its) = refiner.descend(spline, &boxes)?;
        spline = descended;
        iterations += its;
        let (clearance, t, at, obstacle) = refiner.check(&spline);
        if clearance >= world.scene.drone_radius {
            let spline = refiner.tighten(&spline, FINAL_LIMIT_SAMPLES);
            let terms = refiner.evaluate(&spline, false).terms;
            return Ok(Refined { spline, seed, terms, iterations, splits, min_clearance: clearance, min_clearance_at: at });
        }
        if splits == params.max_splits {
            return Err(RefineError::Collision { x: at.x, y: at.y, clearance, radius: world.scene.drone_radius, obstacle, splits });
        }
        // Split the offending span and its neighbours (knot insertion keeps the curve), re-box
        // the points that moved around their nearest reference points, and push harder and
        // further from the wall.
        let k = spline.knots.span_at(t);
        for span in (k.saturating_sub(1)..=(k + 1).min(spline.knots.spans() - 1)).rev() {
            let mid = spline.knots.span_start(span) + spline.knots.span_duration(span) / 2.0;
            spline = spline.insert_knot(span, mid);
            let moved = span + 1..=span + DEGREE;
            boxes.insert(*moved.start(), boxes[*moved.start()]);
            let n = spline.points.len();
            for j in moved.filter(|&j| j >= FIXED && j < n - FIXED) {
                let (seed, _) = refiner.reference.project_from(spline.points[j], 0);
                boxes[j] = space.grow(seed, params.box_half_m);
            }
        }
        refiner.lambda_wall = refiner.lambda_wall.max(WALL_BOOST_FLOOR) * 10.0;
        refiner.safe += 2.0 * (world.scene.drone_radius - clearance);
    }
    unreachable!("the loop returns on its last split")
}
