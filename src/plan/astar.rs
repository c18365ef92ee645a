//! Optimal, deterministic 8-connected A* on the planning cost grid.
//!
//! The coarse path seeds trajectory refinement, so it must be optimal for the cost map (not merely
//! "good") and reproducible bit for bit: the same inputs always give the same cells, whatever else runs.
//! Cells are `(i, j)` with flat index `j * nx + i`, as in the rest of the crate.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::f64::consts::SQRT_2;

/// A cost map with obstacles. `cost` is a per-cell traversal cost per cell of length (finite, >= 0 on
/// free cells); `blocked` cells are never entered.
#[derive(Debug, Clone, Copy)]
pub struct CostGrid<'a> {
    pub nx: usize,
    pub ny: usize,
    pub cost: &'a [f32],
    pub blocked: &'a [bool],
}

/// An optimal path and what it took to find it.
#[derive(Debug, Clone, PartialEq)]
pub struct GridPath {
    /// Cells `(i, j)` from start to goal, both included.
    pub cells: Vec<(usize, usize)>,
    /// Total path cost: the sum of the step costs (see [`astar`]).
    pub cost: f64,
    /// Nodes popped from the open set and expanded (neighbours generated); the goal is not counted.
    pub expanded: usize,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AstarError {
    #[error("cost grid is {nx}×{ny} but cost has {cost_len} and blocked has {blocked_len} entries")]
    SizeMismatch { nx: usize, ny: usize, cost_len: usize, blocked_len: usize },
    #[error("cost grid has {cells} cells; A* supports at most {} (u32 parent indices)", u32::MAX - 1)]
    TooLarge { cells: usize },
    #[error("{endpoint} cell ({i}, {j}) is outside the {nx}×{ny} grid")]
    OutOfGrid { endpoint: &'static str, i: usize, j: usize, nx: usize, ny: usize },
    #[error("start cell is blocked")]
    StartBlocked,
    #[error("goal cell is blocked")]
    GoalBlocked,
    #[error("cost {value} at free cell ({i}, {j}) is not finite and >= 0; A* needs non-negative costs")]
    InvalidCost { i: usize, j: usize, value: f32 },
    #[error("goal is unreachable from start (explored all {expanded} reachable cells)")]
    Unreachable { expanded: usize },
}

/// Open-set entry. `BinaryHeap` pops the greatest, so "greater" means: smaller `f`, then larger `g`
/// (deeper nodes first, which on plateaus of equal `f` heads straight for the goal), then smaller index.
#[derive(Clone, Copy)]
struct Open {
    f: f64,
    g: f64,
    idx: u32,
}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other.f.total_cmp(&self.f).then(self.g.total_cmp(&other.g)).then(other.idx.cmp(&self.idx))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl PartialEq for Open {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Open {}

const NO_PARENT: u32 = u32::MAX;

/// Neighbour offsets (di, dj, step length in cells); fixed order, part of the determinism contract.
const STEPS: [(isize, isize, f64); 8] =
    [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0), (1, 1, SQRT_2), (-1, 1, SQRT_2), (1, -1, SQRT_2), (-1, -1, SQRT_2)];

/// Octile distance in cells: the length of the shortest 8-connected path on an empty grid.
fn octile(di: usize, dj: usize) -> f64 {
    let (lo, hi) = if di < dj { (di, dj) } else { (dj, di) };
    (hi - lo) as f64 + SQRT_2 * lo as f64
}

/// Cheapest 8-connected path from `start` to `goal`, cells given as `(i, j)`.
///
/// A step a→b costs `length × (cost[a] + cost[b]) / 2`, length 1 or √2 cells, so a path costs the same
/// in both directions. A diagonal step needs both orthogonally adjacent cells free: the path never squeezes
/// between two obstacles that touch at a corner. The heuristic, octile distance × the minimum free-cell
/// cost, never overestimates and is consistent, so the returned path is optimal. Ties are broken by a
/// fixed rule and no hash-ordered container is used, so the result is fully deterministic.
pub fn astar(grid: &CostGrid, start: (usize, usize), goal: (usize, usize)) -> Result<GridPath, AstarError> {
    let CostGrid { nx, ny, cost, blocked } = *grid;
    let n = nx * ny;
    if cost.len() != n || blocked.len() != n {
        return Err(AstarError::SizeMismatch { nx, ny, cost_len: cost.len(), blocked_len: blocked.len() });
    }
    if n >= NO_PARENT as usize {
        return Err(AstarError::TooLarge { cells: n });
    }
    for (endpoint, (i, j)) in [("start", start), ("goal", goal)] {
        if i >= nx || j >= ny {
            return Err(AstarError::OutOfGrid { endpoint, i, j, nx, ny });
        }
    }
    let (s, t) = (start.1 * nx + start.0, goal.1 * nx + goal.0);
    if blocked[s] {
        return Err(AstarError::StartBlocked);
    }
    if blocked[t] {
        return Err(AstarError::GoalBlocked);
    }
    let mut cmin = f64::INFINITY;
    for (c, (&v, &b)) in cost.iter().zip(blocked).enumerate() {
        if !b {
            if !(v.is_finite() && v >= 0.0) {
                return Err(AstarError::InvalidCost { i: c % nx, j: c / nx, value: v });
            }
            cmin = cmin.min(f64::from(v));
        }
    }
    let h = |c: usize| octile((c % nx).abs_diff(goal.0), (c / nx).abs_diff(goal.1)) * cmin;

    let mut g = vec![f64::INFINITY; n];
    let mut parent = vec![NO_PARENT; n];
    let mut closed = vec![false; n];
    let mut open = BinaryHeap::new();
    g[s] = 0.0;
    open.push(Open { f: h(s), g: 0.0, idx: s as u32 });
    let mut expanded = 0usize;

    while let Some(Open { g: ga, idx, .. }) = open.pop() {
        let a = idx as usize;
        // Stale entry: already closed, or superseded by a cheaper push (which may tie on f after rounding).
        if closed[a] || ga > g[a] {
            continue;
        }
        if a == t {
            let mut cells = Vec::new();
            let mut c = a as u32;
            while c != NO_PARENT {
                let cu = c as usize;
                cells.push((cu % nx, cu / nx));
                c = parent[cu];
            }
            cells.reverse();
            return Ok(GridPath { cells, cost: ga, expanded });
        }
        closed[a] = true;
        expanded += 1;
        let (ai, aj) = (a % nx, a / nx);
        let ca = f64::from(cost[a]);
        for &(di, dj, len) in &STEPS {
            let (Some(bi), Some(bj)) = (ai.checked_add_signed(di), aj.checked_add_signed(dj)) else { continue };
            if bi >= nx || bj >= ny {
                continue;
            }
            let b = bj * nx + bi;
            if blocked[b] || closed[b] {
                continue;
            }
            // No corner cutting: both cells flanking a diagonal must be free.
            if di != 0 && dj != 0 && (blocked[aj * nx + bi] || blocked[bj * nx + ai]) {
                continue;
            }
            let gb = ga + len * ((ca + f64::from(cost[b])) * 0.5);
            if gb < g[b] {
                g[b] = gb;
                parent[b] = a as u32;
                open.push(Open { f: gb + h(b), g: gb, idx: b as u32 });
            }
        }
    }
    Err(AstarError::Unreachable { expanded })
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::plan::Lcg;

    /// Step cost written out independently of the implementation, `None` if the move is not allowed.
    fn step(nx: usize, ny: usize, cost: &[f32], blocked: &[bool], a: (usize, usize), b: (usize, usize)) -> Option<f64> {
        let (di, dj) = (a.0.abs_diff(b.0), a.1.abs_diff(b.1));
        if b.0 >= nx || b.1 >= ny || (di, dj) == (0, 0) || di > 1 || dj > 1 {
            return None;
        }
        let free = |(i, j): (usize, usize)| !blocked[j * nx + i];
        if !free(a) || !free(b) {
            return None;
        }
        let diagonal = di == 1 && dj == 1;
        if diagonal && !(free((a.0, b.1)) && free((b.0, a.1))) {
            return None;
        }
        let mean = (f64::from(cost[a.1 * nx + a.0]) + f64::from(cost[b.1 * nx + b.0])) / 2.0;
        Some(if diagonal { 2f64.sqrt() * mean } else { mean })
    }

    /// O(cells²) Dijkstra without a heap: repeatedly settle the cheapest unsettled cell.
    fn dijkstra(nx: usize, ny: usize, cost: &[f32], blocked: &[bool], s: (usize, usize), t: (usize, usize)) -> Option<f64> {
        let n = nx * ny;
        let mut dist = vec![f64::INFINITY; n];
        let mut done = vec![false; n];
        dist[s.1 * nx + s.0] = 0.0;
        loop {
            let a = (0..n).filter(|&c| !done[c] && dist[c].is_finite()).min_by(|&x, &y| dist[x].total_cmp(&dist[y]))?;
            if a == t.1 * nx + t.0 {
                return Some(dist[a]);
            }
            done[a] = true;
            let (ai, aj) = (a % nx, a / nx);
            for bj in aj.saturating_sub(1)..=aj + 1 {
                for bi in ai.saturating_sub(1)..=ai + 1 {
                    if let Some(w) = step(nx, ny, cost, blocked, (ai, aj), (bi, bj)) {
                        let b = bj * nx + bi;
                        dist[b] = dist[b].min(dist[a] + w);
                    }
                }
            }
        }
    }

    /// Checks the path is legal and that its own cost adds up; returns the recomputed cost.
    fn check_path(nx: usize, ny: usize, cost: &[f32], blocked: &[bool], p: &GridPath, s: (usize, usize), t: (usize, usize)) -> f64 {
        assert_eq!(p.cells.first(), Some(&s));
        assert_eq!(p.cells.last(), Some(&t));
        let total: f64 = p.cells.windows(2).map(|w| step(nx, ny, cost, blocked, w[0], w[1]).unwrap_or_else(|| panic!("illegal step {w:?}"))).sum();
        assert!((total - p.cost).abs() <= 1e-12 * total.max(1.0), "path sums to {total}, reported {}", p.cost);
        total
    }

    #[test]
    fn uniform_empty_grid_costs_octile_distance() {
        let (nx, ny, c) = (20, 15, 2.5f32);
        let cost = vec![c; nx * ny];
        let blocked = vec![false; nx * ny];
        let grid = CostGrid { nx, ny, cost: &cost, blocked: &blocked };
        for (s, t) in [((0, 0), (19, 14)), ((3, 7), (3, 7)), ((5, 2), (17, 2)), ((0, 14), (19, 0)), ((10, 1), (4, 13)), ((2, 3), (3, 4))] {
            let p = astar(&grid, s, t).unwrap();
            let (di, dj) = (s.0.abs_diff(t.0), s.1.abs_diff(t.1));
            let want = (di.max(dj) - di.min(dj)) as f64 * f64::from(c) + (di.min(dj) as f64) * 2f64.sqrt() * f64::from(c);
            assert!((p.cost - want).abs() <= 1e-12 * want.max(1.0), "{s:?}→{t:?}: {} vs {want}", p.cost);
            assert_eq!(p.cells.len(), di.max(dj) + 1, "{s:?}→{t:?}: optimal octile paths have max(di, dj) steps");
            check_path(nx, ny, &cost, &blocked, &p, s, t);
        }
    }

    /// With the heuristic and the larger-g tie-break, a straight run expands exactly the cells before the goal.
    #[test]
    fn straight_run_expands_only_the_line() {
        let (nx, ny) = (16, 9);
        let cost = vec![1.0f32; nx * ny];
        let blocked = vec![false; nx * ny];
        let p = astar(&CostGrid { nx, ny, cost: &cost, blocked: &blocked }, (2, 4), (12, 4)).unwrap();
        assert_eq!(p.cost, 10.0);
        assert_eq!(p.cells, (2..=12).map(|i| (i, 4)).collect::<Vec<_>>());
        assert_eq!(p.expanded, 10);
    }

    #[test]
    fn matches_brute_force_dijkstra() {
        let mut rng = Lcg(2024);
        let (mut reached, mut unreachable) = (0, 0);
        for case in 0..60 {
            let (nx, ny) = (5 + rng.below(20), 3 + rng.below(18));
            let p_block = [0.0, 0.15, 0.3, 0.4][case % 4];
            let cost: Vec<f32> = (0..nx * ny).map(|_| (0.2 + 4.8 * rng.next()) as f32).collect();
            let mut blocked: Vec<bool> = (0..nx * ny).map(|_| rng.next() < p_block).collect();
            let s = (rng.below(nx), rng.below(ny));
            let t = (rng.below(nx), rng.below(ny));
            blocked[s.1 * nx + s.0] = false;
            blocked[t.1 * nx + t.0] = false;
            let got = astar(&CostGrid { nx, ny, cost: &cost, blocked: &blocked }, s, t);
            match dijkstra(nx, ny, &cost, &blocked, s, t) {
                Some(want) => {
                    let p = got.unwrap_or_else(|e| panic!("case {case}: {e}, Dijkstra found {want}"));
                    assert!((p.cost - want).abs() <= 1e-9 * want.max(1e-300), "case {case}: A* {} vs Dijkstra {want}", p.cost);
                    check_path(nx, ny, &cost, &blocked, &p, s, t);
                    reached += 1;
                }
                None => {
                    assert!(matches!(got, Err(AstarError::Unreachable { .. })), "case {case}: {got:?}");
                    unreachable += 1;
                }
            }
        }
        assert!(reached >= 30 && unreachable >= 1, "test should exercise both outcomes: {reached} / {unreachable}");
    }

    #[test]
    fn no_corner_cutting() {
        // (1,0) and (2,1) touch at a corner: (2,0) cannot slip diagonally to (1,1), and has no other exit.
        let (nx, ny) = (3, 3);
        let cost = vec![1.0f32; 9];
        let mut blocked = vec![false; 9];
        blocked[1] = true; // (1, 0)
        blocked[nx + 2] = true; // (2, 1)
        let grid = CostGrid { nx, ny, cost: &cost, blocked: &blocked };
        assert_eq!(astar(&grid, (2, 0), (1, 1)), Err(AstarError::Unreachable { expanded: 1 }));

        // 4×4 with (1,1) and (2,2) blocked: (2,1)→(1,2) would be one √2 step; without the squeeze the
        // shortest way round is six orthogonal steps (by hand: via (2,0),(1,0),(0,0),(0,1),(0,2)).
        let (nx, ny) = (4, 4);
        let cost = vec![1.0f32; 16];
        let mut blocked = vec![false; 16];
        blocked[nx + 1] = true;
        blocked[2 * nx + 2] = true;
        let p = astar(&CostGrid { nx, ny, cost: &cost, blocked: &blocked }, (2, 1), (1, 2)).unwrap();
        assert_eq!(p.cost, 6.0);
        assert_eq!(p.cells.len(), 7);
        check_path(nx, ny, &cost, &blocked, &p, (2, 1), (1, 2));
    }

    #[test]
    fn errors() {
        let (nx, ny) = (5, 5);
        let cost = vec![1.0f32; 25];
        let mut blocked = vec![false; 25];
        for j in 0..ny {
            blocked[j * nx + 2] = true; // wall down column i = 2
        }
        let grid = CostGrid { nx, ny, cost: &cost, blocked: &blocked };
        assert_eq!(astar(&grid, (2, 3), (0, 0)), Err(AstarError::StartBlocked));
        assert_eq!(astar(&grid, (0, 0), (2, 0)), Err(AstarError::GoalBlocked));
        // The start side of the wall has 2 × 5 cells, all expanded before giving up.
        assert_eq!(astar(&grid, (0, 0), (4, 4)), Err(AstarError::Unreachable { expanded: 10 }));
        assert_eq!(astar(&grid, (5, 0), (0, 0)), Err(AstarError::OutOfGrid { endpoint: "start", i: 5, j: 0, nx, ny }));
        assert_eq!(astar(&grid, (0, 0), (1, 7)), Err(AstarError::OutOfGrid { endpoint: "goal", i: 1, j: 7, nx, ny }));
        assert_eq!(
            astar(&CostGrid { nx, ny, cost: &cost[..24], blocked: &blocked }, (0, 0), (1, 1)),
            Err(AstarError::SizeMismatch { nx, ny, cost_len: 24, blocked_len: 25 })
        );
        let mut bad = cost.clone();
        bad[2] = f32::NAN; // on the wall: ignored
        bad[3 * nx + 4] = -1.0;
        assert_eq!(
            astar(&CostGrid { nx, ny, cost: &bad, blocked: &blocked }, (0, 0), (1, 1)),
            Err(AstarError::InvalidCost { i: 4, j: 3, value: -1.0 })
        );
        assert_eq!(AstarError::StartBlocked.to_string(), "start cell is blocked");
    }

    #[test]
    fn deterministic() {
        let (nx, ny) = (60, 45);
        let mut rng = Lcg(5);
        // Few distinct cost levels so that many paths tie and the tie-break decides.
        let cost: Vec<f32> = (0..nx * ny).map(|_| 1.0 + rng.below(3) as f32).collect();
        let mut blocked: Vec<bool> = (0..nx * ny).map(|_| rng.next() < 0.25).collect();
        let (s, t) = ((0, 0), (nx - 1, ny - 1));
        // Keep the bottom row and right column free so that a path surely exists.
        blocked[..nx].fill(false);
        for j in 0..ny {
            blocked[j * nx + nx - 1] = false;
        }
        let grid = CostGrid { nx, ny, cost: &cost, blocked: &blocked };
        let a = astar(&grid, s, t);
        let b = astar(&grid, s, t);
        assert_eq!(a, b);
        let p = a.unwrap();
        assert_eq!(p.cost.to_bits(), b.unwrap().cost.to_bits());
        check_path(nx, ny, &cost, &blocked, &p, s, t);
    }
}
