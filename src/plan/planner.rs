//! One planner, two cost maps: Base (wind-agnostic) and WESPR (wind-aware) run the same A*,
//! simplification and refinement; only the cost map differs (SPEC §5.4).

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use super::astar::{AstarError, CostGrid, astar};
use super::bspline::{Knots, Spline};
use super::costmap::CostMap;
use super::refine::{PlanParams, Polyline, RefineError, Refined, Terms, World, refine, trapezoid_duration};

/// Whose path a flight flew. `BaseStar` plans nothing: it is Base's path flown in the original's
/// simplified environment (`[fly] base_star`), which is what the original's E2 and E3 Base
/// figures are, so the tables can compare like with like. The `…Compensated` labels plan
/// nothing either: their path's wind flights fly the reference shifted against the predicted
/// wind (`[fly] compensation`), their still-air flights the path itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Planner {
    Base,
    BaseStar,
    Wespr,
    BaseCompensated,
    WesprCompensated,
}

impl Planner {
    /// Every label a flight can carry, in table order.
    pub const ALL: [Planner; 5] = [Planner::Base, Planner::BaseStar, Planner::Wespr, Planner::BaseCompensated, Planner::WesprCompensated];
    /// The planners that plan a path of their own.
    pub const PLANNED: [Planner; 2] = [Planner::Base, Planner::Wespr];

    pub fn name(self) -> &'static str {
        match self {
            Planner::Base => "base",
            Planner::BaseStar => "base_star",
            Planner::Wespr => "wespr",
            Planner::BaseCompensated => "base_compensated",
            Planner::WesprCompensated => "wespr_compensated",
        }
    }

    pub fn parse(name: &str) -> Option<Planner> {
        Planner::ALL.into_iter().find(|p| p.name() == name)
    }

    /// How tables and figures name it.
    pub fn label(self) -> &'static str {
        match self {
            Planner::Base => "Base",
            Planner::BaseStar => "Base*",
            Planner::Wespr => "WESPR",
            Planner::BaseCompensated => "Base + comp.",
            Planner::WesprCompensated => "WESPR + comp.",
        }
    }

    /// The planner whose path this one flies.
    pub fn path_planner(self) -> Planner {
        match self {
            Planner::BaseStar | Planner::BaseCompensated => Planner::Base,
            Planner::WesprCompensated => Planner::Wespr,
            other => other,
        }
    }

    /// The label whose wind flights fly `self`'s path compensated.
    pub fn compensated(self) -> Planner {
        match self.path_planner() {
            Planner::Wespr => Planner::WesprCompensated,
            _ => Planner::BaseCompensated,
        }
    }

    pub fn is_compensated(self) -> bool {
        matches!(self, Planner::BaseCompensated | Planner::WesprCompensated)
    }

    pub fn costs(self, costmap: &CostMap) -> &[f32] {
        match self.path_planner() {
            Planner::Wespr => &costmap.wespr,
            _ => &costmap.base,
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
    /// Analytic jerk of the unoptimised spline on the A* seeds, uniformly re-timed to this
    /// path's duration (jerk scales as 1/T³, so only equal durations compare): the
    /// like-for-like baseline for what the descent does to `jerk`.
    pub seed_jerk: JerkStats,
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

impl PlannedPath {
    /// Mean wind speed along the path, ∫|u| ds / ∫ds over the samples, m/s: how much wind the
    /// path flies through, whatever its direction.
    pub fn mean_wind_along(&self) -> f64 {
        let (mut weighted, mut length) = (0.0, 0.0);
        for w in self.samples.windows(2) {
            let ds = (w[1].position - w[0].position).norm();
            weighted += 0.5 * (w[0].wind.norm() + w[1].wind.norm()) * ds;
            length += ds;
        }
        if length > 0.0 { weighted / length } else { 0.0 }
    }

    /// Largest wind component across the direction of motion at any sample, m/s.
    pub fn peak_crosswind(&self) -> f64 {
        self.samples.iter().filter_map(|s| s.velocity.try_normalize(1e-9).map(|t| (s.wind.x * t.y - s.wind.y * t.x).abs())).fold(0.0, f64::max)
    }
}

impl PlanSet {
    /// The path `planner` flies (Base's for Base*).
    pub fn get(&self, planner: Planner) -> Option<&PlannedPath> {
        self.paths.iter().find(|p| p.planner == planner.path_planner())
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
        jerk: analytic_jerk(&samples),
        headwind_exposure_m: exposure(&samples, dt, |along, _| (-along).max(0.0)),
        crosswind_exposure_m: exposure(&samples, dt, |_, across| across.abs()),
        tailwind_exposure_m: exposure(&samples, dt, |along, _| along.max(0.0)),
        min_clearance_m: refined.min_clearance,
        astar_length_m: raw_line.length(),
        astar_cost: found.cost,
        astar_expanded: found.expanded,
        raw_astar_jerk_fd: finite_difference_jerk(&trapezoid_positions(&raw_line, params.v_max, params.a_max, dt), dt),
        refined_jerk_fd: finite_difference_jerk(&uniform, dt),
        seed_jerk: analytic_jerk(&sample(&retimed(&refined.seed, refined.spline.knots.duration()), world, params.sample_hz)),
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

/// The same curve flown in `duration` seconds.
fn retimed(spline: &Spline, duration: f64) -> Spline {
    let scale = duration / spline.knots.duration();
    Spline::new(Knots::from_durations(&spline.durations().iter().map(|d| d * scale).collect::<Vec<_>>()), spline.points.clone())
}

/// Time mean and peak of ‖jerk‖ over uniformly spaced samples.
fn analytic_jerk(samples: &[Sample]) -> JerkStats {
    JerkStats {
        mean: samples.iter().map(|s| s.jerk.norm()).sum::<f64>() / samples.len() as f64,
        max: samples.iter().map(|s| s.jerk.norm()).fold(0.0, f64::max),
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridFrame;
    use crate::plan::costmap::CostInfo;

    /// Every label parses back and serialises as its name (flight files are named by it); Base*
    /// flies Base's path.
    #[test]
    fn labels_round_trip_and_base_star_flies_bases_path() {
        for p in Planner::ALL {
            assert_eq!(Planner::parse(p.name()), Some(p));
            assert_eq!(serde_json::to_value(p).unwrap(), serde_json::Value::String(p.name().into()));
        }
        assert_eq!(Planner::BaseStar.path_planner(), Planner::Base);
        assert_eq!(Planner::PLANNED.map(Planner::path_planner), Planner::PLANNED);
    }

    fn costmap(nx: usize, ny: usize, blocked: &[(usize, usize)]) -> (CostMap, Vec<f32>) {
        let frame = GridFrame { nx, ny, resolution: 0.02, origin: Point2::origin() };
        let mut obstacle = vec![false; nx * ny];
        for &(i, j) in blocked {
            obstacle[j * nx + i] = true;
        }
        let costs: Vec<f32> = (0..nx * ny).map(|k| 0.5 + ((k * 37) % 11) as f32 / 4.0).collect();
        let zeros = vec![0.0; nx * ny];
        let info = CostInfo::for_tests();
        let map = CostMap {
            frame,
            obstacle,
            clearance: zeros.clone(),
            ux: zeros.clone(),
            uy: zeros.clone(),
            speed: zeros.clone(),
            rms: zeros.clone(),
            wespr: costs.clone(),
            base: zeros,
            info,
        };
        (map, costs)
    }

    /// Between neighbouring cell centres the line integral is A*'s step cost: half the step in
    /// each cell (a diagonal passes exactly through the shared corner).
    #[test]
    fn line_cost_of_a_step_is_the_astar_step_cost() {
        let (map, costs) = costmap(8, 8, &[]);
        let c = |i: usize, j: usize| costs[j * 8 + i] as f64;
        let centre = |i, j| map.frame.centre(i, j);
        let straight = line_cost(&map, &costs, centre(3, 3), centre(4, 3)).unwrap();
        assert!((straight - 0.02 * (c(3, 3) + c(4, 3)) / 2.0).abs() < 1e-12);
        let diagonal = line_cost(&map, &costs, centre(3, 3), centre(4, 4)).unwrap();
        assert!((diagonal - 0.02 * std::f64::consts::SQRT_2 * (c(3, 3) + c(4, 4)) / 2.0).abs() < 1e-12);
        // A long line: the integral is additive over its pieces.
        let (a, m, b) = (centre(0, 1), centre(3, 4), centre(6, 7));
        let whole = line_cost(&map, &costs, a, b).unwrap();
        let parts = line_cost(&map, &costs, a, m).unwrap() + line_cost(&map, &costs, m, b).unwrap();
        assert!((whole - parts).abs() < 1e-12, "{whole} vs {parts}");
    }

    #[test]
    fn line_cost_refuses_obstacles_and_diagonal_squeezes() {
        let (map, costs) = costmap(8, 8, &[(4, 3)]);
        let centre = |i, j| map.frame.centre(i, j);
        assert_eq!(line_cost(&map, &costs, centre(2, 3), centre(6, 3)), None);
        // The diagonal (3,3)→(4,4) passes the corner shared with the blocked (4,3).
        assert_eq!(line_cost(&map, &costs, centre(3, 3), centre(4, 4)), None);
        assert!(line_cost(&map, &costs, centre(2, 5), centre(6, 5)).is_some());
    }

    #[test]
    fn shortcuts_keep_the_ends_and_never_cost_more() {
        let (map, costs) = costmap(12, 6, &[(5, 1), (5, 2), (5, 3)]);
        let path: Vec<Point2<f64>> =
            [(1, 1), (2, 2), (3, 3), (4, 4), (5, 4), (6, 4), (7, 3), (8, 2), (9, 1), (10, 1)].iter().map(|&(i, j)| map.frame.centre(i, j)).collect();
        let simplified = shortcut(&map, &costs, &path);
        assert_eq!((simplified[0], simplified[simplified.len() - 1]), (path[0], path[path.len() - 1]));
        assert!(simplified.len() < path.len());
        let cost = |p: &[Point2<f64>]| p.windows(2).map(|w| line_cost(&map, &costs, w[0], w[1]).unwrap()).sum::<f64>();
        assert!(cost(&simplified) <= cost(&path) * (1.0 + 1e-9));
    }
}
