//! What a grid-convergence study compares between a field solved at one cell edge and the same
//! scene solved at a finer one: the wind and cost at the cost map's cells (what the planner
//! sees), the paths planned over them, and the flight metrics.

use nalgebra::Vector3;

use super::experiment::SummaryRow;
use super::frechet::{DEFAULT_FRECHET_MAX_POINTS, frechet_with_limit};
use crate::flight::Condition;
use crate::plan::{CostMap, PlanSet, Planner};

/// How far one cost map's wind and wind-aware cost lie from a reference's, over the cells free
/// in both.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindChange {
    pub cells: usize,
    /// Largest |Δu| of the mean wind vector, m/s.
    pub max_mps: f64,
    /// Root mean square of |Δu| over the cells, m/s.
    pub rms_mps: f64,
    /// ‖Δu‖₂ / ‖u_reference‖₂ over the cells.
    pub relative_l2: f64,
    /// Largest |Δ| of the RMS fluctuation, m/s.
    pub max_fluctuation_mps: f64,
    /// Largest and mean |Δ| of the wind-aware cost.
    pub max_cost: f64,
    pub mean_cost: f64,
}

/// The change from `reference` to `other`, which must be on the same planning grid.
pub fn wind_change(reference: &CostMap, other: &CostMap) -> Result<WindChange, String> {
    if reference.frame != other.frame {
        return Err(format!(
            "the cost maps lie on different grids ({} × {} at {} m and {} × {} at {} m); give both the same [costmap] resolution_m",
            reference.frame.nx, reference.frame.ny, reference.frame.resolution, other.frame.nx, other.frame.ny, other.frame.resolution
        ));
    }
    let free: Vec<usize> = (0..reference.frame.cells()).filter(|&k| !reference.obstacle[k] && !other.obstacle[k]).collect();
    let (mut max, mut sq, mut norm_sq, mut max_fluct, mut max_cost, mut sum_cost) = (0f64, 0f64, 0f64, 0f64, 0f64, 0f64);
    for &k in &free {
        let d = (f64::from(other.ux[k]) - f64::from(reference.ux[k])).hypot(f64::from(other.uy[k]) - f64::from(reference.uy[k]));
        max = max.max(d);
        sq += d * d;
        norm_sq += f64::from(reference.ux[k]).powi(2) + f64::from(reference.uy[k]).powi(2);
        max_fluct = max_fluct.max((f64::from(other.rms[k]) - f64::from(reference.rms[k])).abs());
        let dc = (f64::from(other.wespr[k]) - f64::from(reference.wespr[k])).abs();
        max_cost = max_cost.max(dc);
        sum_cost += dc;
    }
    let n = free.len().max(1) as f64;
    Ok(WindChange {
        cells: free.len(),
        max_mps: max,
        rms_mps: (sq / n).sqrt(),
        relative_l2: if norm_sq > 0.0 { (sq / norm_sq).sqrt() } else { 0.0 },
        max_fluctuation_mps: max_fluct,
        max_cost,
        mean_cost: sum_cost / n,
    })
}

/// Discrete Fréchet distance between `planner`'s sampled paths in the two plans, metres (an upper
/// bound on the continuous one by at most half the samples' spacing); None when either lacks it.
pub fn path_change(reference: &PlanSet, other: &PlanSet, planner: Planner) -> Option<f64> {
    let points = |plans: &PlanSet| -> Option<Vec<Vector3<f64>>> {
        Some(plans.get(planner)?.samples.iter().map(|s| Vector3::new(s.position.x, s.position.y, 0.0)).collect())
    };
    frechet_with_limit(&points(reference)?, &points(other)?, DEFAULT_FRECHET_MAX_POINTS).map(|f| f.distance)
}

/// The summary row of `kind` for `metric`, `planner` and `condition` (None: any).
pub fn summary_row<'a>(
    rows: &'a [SummaryRow],
    kind: &str,
    metric: &str,
    planner: Option<Planner>,
    condition: Option<Condition>,
) -> Option<&'a SummaryRow> {
    rows.iter().find(|r| r.kind == kind && r.metric == metric && r.planner == planner && r.condition == condition)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridFrame;
    use crate::plan::costmap::CostInfo;

    fn map(u: &[(f32, f32)], wespr: &[f32], obstacle: &[bool]) -> CostMap {
        let n = u.len();
        CostMap {
            frame: GridFrame { nx: n, ny: 1, resolution: 0.02, origin: nalgebra::Point2::origin() },
            obstacle: obstacle.to_vec(),
            clearance: vec![1.0; n],
            ux: u.iter().map(|v| v.0).collect(),
            uy: u.iter().map(|v| v.1).collect(),
            speed: u.iter().map(|v| v.0.hypot(v.1)).collect(),
            rms: vec![0.0; n],
            wespr: wespr.to_vec(),
            base: vec![1.0; n],
            info: CostInfo::for_tests(),
        }
    }

    #[test]
    fn the_wind_change_is_measured_over_the_cells_free_in_both() {
        // Cell 0: Δu = (3, 4), |Δu| = 5; cell 1 unchanged; cell 2 is an obstacle in one map
        // and would add 100 if it counted.
        let a = map(&[(0.0, 0.0), (1.0, 0.0), (0.0, 0.0)], &[1.0, 2.0, 0.0], &[false, false, false]);
        let b = map(&[(3.0, 4.0), (1.0, 0.0), (100.0, 0.0)], &[1.5, 2.0, 9.0], &[false, false, true]);
        let c = wind_change(&a, &b).unwrap();
        assert_eq!(c.cells, 2);
        assert!((c.max_mps - 5.0).abs() < 1e-12 && (c.rms_mps - (25.0f64 / 2.0).sqrt()).abs() < 1e-12, "{c:?}");
        // ‖Δu‖ = 5 against ‖u‖ = 1.
        assert!((c.relative_l2 - 5.0).abs() < 1e-12);
        assert!((c.max_cost - 0.5).abs() < 1e-12 && (c.mean_cost - 0.25).abs() < 1e-12);
        assert_eq!(wind_change(&a, &a).unwrap().max_mps, 0.0);
        let mut other_grid = b.clone();
        other_grid.frame.resolution = 0.01;
        assert!(wind_change(&a, &other_grid).unwrap_err().contains("same [costmap] resolution_m"));
    }
}
