//! One planner, two cost maps: Base (wind-agnostic) and WESPR (wind-aware) run the same A*,
//! simplification and refinement; only the cost map differs (SPEC §5.4).

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use super::astar::{AstarError, CostGrid, astar};
use super::bspline::Spline;
use super::costmap::CostMap;
use super::refine::{PlanParams, Polyline, RefineError, Refined, Terms, World, refine, trapezoid_duration};

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Planner {
    Base,
    Wespr,
}

impl Planner {
    pub const ALL: [Planner; 2] = [Planner::Base, Planner::Wespr];

    pub fn name(self) -> &'static str {
        match self {
            Planner::Base => "base",
            Planner::Wespr => "wespr",
        }
    }

    pub fn parse(name: &str) -> Option<Planner> {
        Planner::ALL.into_iter().find(|p| p.name() == name)
    }

    pub fn costs(self, costmap: &CostMap) -> &[f32] {
        match self {
            Planner::Base => &costmap.base,
            Planner::Wespr => &costmap.wespr,
        }
    }
}

#[derive(Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error(
        "{which} ({x:.3}, {y:.3}) is {clearance:.3} m from {obstacle}, inside the dilated obstacles (needs ≥ {needed:.3} m = [costmap] buffer_m + drone_radius); \
         move it {short:.3} m further away or lower buffer_m"
    )]
    EndpointBlocked { which: &'static str, x: f64, y: f64, clearance: f64, obstacle: String, needed: f64, short: f64 },
    #[error("A*: {0}; the dilated obstacles wall the goal off — lower [costmap] buffer_m or move the obstacles")]
    Astar(#[from] AstarError),
    #[error("{0}")]
    Refine(#[from] RefineError),
}

/// One instant of the sampled trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub position: Point2<f64>,
    pub velocity: Vector2<f64>,
    pub acceleration: Vector2<f64>,
    pub jerk: Vector2<f64>,
    pub snap: Vector2<f64>,
    /// Mean wind at the position, m/s.
    pub wind: Vector2<f64>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct JerkStats {
    /// Time mean of ‖jerk‖, m/s³.
    pub mean: f64,
    pub max: f64,
}

/// Figures that describe a planned path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub length_m: f64,
    pub duration_s: f64,
    pub max_speed: f64,
    pub max_acceleration: f64,
    /// Analytic jerk of the curve at the samples.
    pub jerk: JerkStats,
    /// ∫ max(0, −u·t̂) dt along the flight, m: wind against the direction of motion.
    pub headwind_exposure_m: f64,
    /// ∫ |u × t̂| dt, m: wind across the direction of motion.
    pub crosswind_exposure_m: f64,
    /// ∫ max(0, u·t̂) dt, m: wind with the motion.
    pub tailwind_exposure_m: f64,
    /// Smallest exact distance of the sampled curve to obstacles or the arena edge, m.
    pub min_clearance_m: f64,
    pub astar_length_m: f64,
    pub astar_cost: f64,
    pub astar_expanded: usize,
    /// Jerk of the raw A* polyline flown with a rest-to-rest trapezoid at v_max/a_max, and of
    /// the refined curve, both from third differences of positions at `sample_hz`: the
    /// smoothing's effect measured with one estimator.
    pub raw_astar_jerk_fd: JerkStats,
    pub refined_jerk_fd: JerkStats,
    pub terms: Terms,
    pub iterations: usize,
    pub splits: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PlannedPath {
    pub planner: Planner,
    /// A* cell centres, with the exact start and goal at the ends.
    pub astar: Vec<Point2<f64>>,
    /// The A* path after cost-preserving shortcuts: the refinement's seed and reference.
    pub simplified: Vec<Point2<f64>>,
    pub spline: Spline,
    pub samples: Vec<Sample>,
    pub summary: Summary,
}

/// Both planners' paths over one cost map: what the `plan` stage writes.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanSet {
    pub paths: Vec<PlannedPath>,
}

impl PlanSet {
    pub fn get(&self, planner: Planner) -> Option<&PlannedPath> {
        self.paths.iter().find(|p| p.planner == planner)
    }
}

/// The graph part of planning: A* over the planner's cost map, then shortcuts.
#[derive(Debug, Clone, PartialEq)]
pub struct Search {
    pub planner: Planner,
    /// A* cell centres, with the exact start and goal at the ends.
    pub astar: Vec<Point2<f64>>,
    /// A* path cost, cost × metres.
    pub cost: f64,
    pub expanded: usize,
    /// The A* path after cost-preserving shortcuts: the refinement's seed and reference.
    pub simplified: Vec<Point2<f64>>,
}

/// Plans `planner`'s path over `world.costmap`: [`search`], [`refine`], [`finish`].
pub fn plan(world: &World, planner: Planner, params: &PlanParams) -> Result<PlannedPath, PlanError> {
    let found = search(world, planner)?;
    let refined = refine(world, &found.simplified, params)?;
    Ok(finish(world, found, refined, params))
}

pub fn search(world: &World, planner: Planner) -> Result<Search, PlanError> {
    let (scene, costmap) = (world.scene, world.costmap);
    let frame = &costmap.frame;
    let needed = costmap.info.dilation_m;
    let mut cells = [(0, 0); 2];
    for (slot, (which, p)) in [("start", scene.start), ("goal", scene.goal)].into_iter().enumerate() {
        let (clearance, obstacle) = scene.clearance(p);
        let cell = frame.cell_of(p).filter(|&(i, j)| !costmap.obstacle[j * frame.nx + i]);
        match cell {
            Some(c) if clearance >= needed => cells[slot] = c,
            _ => {
                let short = (needed - clearance).max(frame.resolution);
                return Err(PlanError::EndpointBlocked { which, x: p.x, y: p.y, clearance, obstacle: obstacle.to_owned(), needed, short });
            }
        }
    }
    let costs = planner.costs(costmap);
    let grid = CostGrid { nx: frame.nx, ny: frame.ny, cost: costs, blocked: &costmap.obstacle };
    let found = astar(&grid, cells[0], cells[1])?;
    let mut raw: Vec<Point2<f64>> = found.cells.iter().map(|&(i, j)| frame.centre(i, j)).collect();
    let last = raw.len() - 1;
    raw[0] = scene.start;
    raw[last] = scene.goal;
    let simplified = shortcut(costmap, costs, &raw);
    Ok(Search { planner, astar: raw, cost: found.cost * frame.resolution, expanded: found.expanded, simplified })
}

/// Samples the refined curve and measures it.
pub fn finish(world: &World, found: Search, refined: Refined, params: &PlanParams) -> PlannedPath {
    let samples = sample(&refined.spline, world, params.sample_hz);
    let dt = 1.0 / params.sample_hz;
    let uniform: Vec<Point2<f64>> = samples.iter().filter(|s| (s.t / dt - (s.t / dt).round()).abs() < 1e-6).map(|s| s.position).collect();
    let raw_line = Polyline::new(&found.astar);
    let summary = Summary {
        length_m: samples.windows(2).map(|w| (w[1].position - w[0].position).norm()).sum(),
        duration_s: refined.spline.knots.duration(),
        max_speed: samples.iter().map(|s| s.velocity.norm()).fold(0.0, f64::max),
        max_acceleration: samples.iter().map(|s| s.acceleration.norm()).fold(0.0, f64::max),
        jerk: JerkStats {
            mean: samples.iter().map(|s| s.jerk.norm()).sum::<f64>() / samples.len() as f64,
            max: samples.iter().map(|s| s.jerk.norm()).fold(0.0, f64::max),
        },
        headwind_exposure_m: exposure(&samples, dt, |along, _| (-along).max(0.0)),
        crosswind_exposure_m: exposure(&samples, dt, |_, across| across.abs()),
        tailwind_exposure_m: exposure(&samples, dt, |along, _| along.max(0.0)),
        min_clearance_m: refined.min_clearance,
        astar_length_m: raw_line.length(),
        astar_cost: found.cost,
        astar_expanded: found.expanded,
        raw_astar_jerk_fd: finite_difference_jerk(&trapezoid_positions(&raw_line, params.v_max, params.a_max, dt), dt),
        refined_jerk_fd: finite_difference_jerk(&uniform, dt),
        terms: refined.terms,
        iterations: refined.iterations,
        splits: refined.splits,
    };
    PlannedPath { planner: found.planner, astar: found.astar, simplified: found.simplified, spline: refined.spline, samples, summary }
}

/// Exact line integral of the cost map along the segment a→b (cost × metres: the length inside
/// each cell times its cost, by grid traversal), or None when it enters an obstacle cell or
/// squeezes diagonally between two. A path of cell centres gets exactly its A* cost, so the
/// shortcut test compares like with like.
fn line_cost(costmap: &CostMap, costs: &[f32], a: Point2<f64>, b: Point2<f64>) -> Option<f64> {
    let frame = &costmap.frame;
    let blocked = |i: usize, j: usize| costmap.obstacle[j * frame.nx + i];
    let (mut i, mut j) = frame.cell_of(a)?;
    let d = b - a;
    let length = d.norm();
    // Parameter s ∈ [0, 1] at which the line next crosses a vertical / horizontal cell edge.
    let axis = |from: f64, origin: f64, delta: f64, cell: usize| {
        if delta == 0.0 {
            return (f64::INFINITY, f64::INFINITY);
        }
        let edge = origin + (cell as f64 + if delta > 0.0 { 1.0 } else { 0.0 }) * frame.resolution;
        ((edge - from) / delta, frame.resolution / delta.abs())
    };
    let (mut next_x, step_x) = axis(a.x, frame.origin.x, d.x, i);
    let (mut next_y, step_y) = axis(a.y, frame.origin.y, d.y, j);
    let mut s = 0.0;
    let mut total = 0.0;
    loop {
        if blocked(i, j) {
            return None;
        }
        let next = next_x.min(next_y).min(1.0);
        total += costs[j * frame.nx + i] as f64 * (next - s) * length;
        if next >= 1.0 {
            return Some(total);
        }
        s = next;
        let move_x = |i: usize| if d.x > 0.0 { i.checked_add(1).filter(|&k| k < frame.nx) } else { i.checked_sub(1) };
        let move_y = |j: usize| if d.y > 0.0 { j.checked_add(1).filter(|&k| k < frame.ny) } else { j.checked_sub(1) };
        if (next_x - next_y).abs() <= 1e-12 {
            // Through a corner: both side cells must be free, as for a diagonal A* step.
            let (ni, nj) = (move_x(i)?, move_y(j)?);
            if blocked(ni, j) || blocked(i, nj) {
                return None;
            }
            (i, j) = (ni, nj);
            next_x += step_x;
            next_y += step_y;
        } else if next_x < next_y {
            i = move_x(i)?;
            next_x += step_x;
        } else {
            j = move_y(j)?;
            next_y += step_y;
        }
    }
}

/// Greedy shortcuts: from each kept point, jump to the farthest later point (before the first
/// line that hits an obstacle) whose straight line costs no more than the A* path between them. Under a uniform cost this is
/// line-of-sight smoothing (the taut path); under the wind-aware cost it keeps the detours.
fn shortcut(costmap: &CostMap, costs: &[f32], path: &[Point2<f64>]) -> Vec<Point2<f64>> {
    let mut prefix = vec![0.0];
    for w in path.windows(2) {
        let c = line_cost(costmap, costs, w[0], w[1]).unwrap_or(f64::INFINITY);
        prefix.push(prefix[prefix.len() - 1] + c);
    }
    let mut kept = vec![path[0]];
    let mut i = 0;
    while i + 1 < path.len() {
        let mut j = i + 1;
        for c in i + 2..path.len() {
            match line_cost(costmap, costs, path[i], path[c]) {
                Some(cost) if cost <= (prefix[c] - prefix[i]) * (1.0 + 1e-9) + 1e-9 => j = c,
                Some(_) => continue,
                None => break,
            }
        }
        kept.push(path[j]);
        i = j;
    }
    kept
}

/// The curve at `sample_hz` from t = 0, plus the final instant.
fn sample(spline: &Spline, world: &World, sample_hz: f64) -> Vec<Sample> {
    let duration = spline.knots.duration();
    let dt = 1.0 / sample_hz;
    let count = (duration / dt + 1e-9).floor() as usize;
    let mut times: Vec<f64> = (0..=count).map(|k| k as f64 * dt).collect();
    if duration - times[count] > 1e-9 {
        times.push(duration);
    }
    times
        .into_iter()
        .map(|t| {
            let [p, v, a, j, s] = spline.derivatives(t);
            let position = Point2::from(p);
            Sample { t, position, velocity: v, acceleration: a, jerk: j, snap: s, wind: world.field.wind_at(position) }
        })
        .collect()
}

/// ∫ f(along, across) dt of the wind resolved on the direction of motion.
fn exposure(samples: &[Sample], dt: f64, f: impl Fn(f64, f64) -> f64) -> f64 {
    samples.iter().filter_map(|s| s.velocity.try_normalize(1e-6).map(|t| f(s.wind.dot(&t), t.perp(&s.wind)))).sum::<f64>() * dt
}

/// Positions along `line` flown rest to rest with a trapezoidal speed profile, every `dt`.
pub fn trapezoid_positions(line: &Polyline, v_max: f64, a_max: f64, dt: f64) -> Vec<Point2<f64>> {
    let length = line.length();
    let total = trapezoid_duration(length, v_max, a_max);
    let v_peak = v_max.min((length * a_max).sqrt());
    let ramp = v_peak / a_max;
    let arc = |t: f64| {
        if t < ramp {
            0.5 * a_max * t * t
        } else if t < total - ramp {
            0.5 * a_max * ramp * ramp + v_peak * (t - ramp)
        } else {
            let left = (total - t).max(0.0);
            length - 0.5 * a_max * left * left
        }
    };
    let count = (total / dt).ceil() as usize;
    (0..=count).map(|k| line.at(arc((k as f64 * dt).min(total)))).collect()
}

/// Jerk from third forward differences of positions every `dt` (exact for cubic motion; use
/// it on noise-free positions only: differencing amplifies noise by 1/dt³).
pub fn finite_difference_jerk(positions: &[Point2<f64>], dt: f64) -> JerkStats {
    let jerks: Vec<f64> = positions.windows(4).map(|w| ((w[3] - w[0]) - (w[2] - w[1]) * 3.0).norm() / dt.powi(3)).collect();
    if jerks.is_empty() {
        return JerkStats::default();
    }
    JerkStats { mean: jerks.iter().sum::<f64>() / jerks.len() as f64, max: jerks.iter().copied().fold(0.0, f64::max) }
}
