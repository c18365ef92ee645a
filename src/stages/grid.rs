//! `grid`: the occupancy grid at the flight altitude.

use anyhow::{Result, anyhow};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::dag::{Stage, StageContext};
use crate::grid::{cells_along, rasterise};
use crate::scene::Scene;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridParams {
    /// Cell edge, metres; must divide the arena's width and depth.
    #[serde(default = "default_resolution")]
    pub resolution_m: f64,
}

fn default_resolution() -> f64 {
    0.01
}

impl Default for GridParams {
    fn default() -> Self {
        GridParams { resolution_m: default_resolution() }
    }
}

/// Grids beyond this many cells are refused rather than left to exhaust memory.
const MAX_CELLS: usize = 200_000_000;

impl GridParams {
    /// Cells along x and y for this scene, or what to change.
    pub fn shape(&self, scene: &Scene) -> Result<(usize, usize), String> {
        let r = self.resolution_m;
        if !(r.is_finite() && r > 0.0) {
            return Err(format!("resolution_m must be a positive number of metres, got {r}"));
        }
        let along = |length: f64, what: &str| {
            cells_along(length, r).ok_or_else(|| {
                let fits: Vec<String> = [0.05, 0.02, 0.01, 0.005, 0.002, 0.001]
                    .into_iter()
                    .filter(|&c| cells_along(scene.arena.x, c).is_some() && cells_along(scene.arena.y, c).is_some())
                    .map(|c| c.to_string())
                    .collect();
                let hint = if fits.is_empty() {
                    "pick one that divides both arena sides".to_string()
                } else {
                    format!("resolutions that fit this arena: {}", fits.join(", "))
                };
                format!("resolution_m = {r} does not divide the arena {what} ({length} m); {hint}")
            })
        };
        let (nx, ny) = (along(scene.arena.x, "width")?, along(scene.arena.y, "depth")?);
        if nx.saturating_mul(ny) > MAX_CELLS {
            return Err(format!("resolution_m = {r} gives {nx} × {ny} cells, more than {MAX_CELLS}; use a coarser resolution"));
        }
        Ok((nx, ny))
    }

    pub fn validate(&self, scene: &Scene) -> Result<(), String> {
        self.shape(scene).map(|_| ())
    }
}

pub struct GridStage {
    pub params: GridParams,
}

impl Stage for GridStage {
    fn name(&self) -> &'static str {
        "grid"
    }

    fn version(&self) -> &'static str {
        "1.0.0"
    }

    fn inputs(&self) -> &'static [&'static str] {
        &["scene"]
    }

    fn params(&self) -> Value {
        serde_json::to_value(&self.params).expect("grid parameters serialise")
    }

    fn run(&self, ctx: &StageContext) -> Result<()> {
        let scene: Scene = ctx.input("scene")?;
        let (nx, ny) = self.params.shape(&scene).map_err(|m| anyhow!("[grid] {m}"))?;
        let bar = ctx.progress(ny as u64, "rasterising rows");
        let grid = rasterise(&scene, self.params.resolution_m, (nx, ny), &|| bar.inc(1));
        bar.finish_and_clear();
        tracing::debug!("grid: {nx} × {ny} cells, {} solid", grid.solid_count());
        ctx.write(&grid)
    }
}
