//! `grid`: the occupancy grid at the flight altitude.

use anyhow::{Result, anyhow};
use serde_json::Value;

use super::SCENE;
use crate::dag::{Stage, StageContext};
use crate::grid::{GridParams, rasterise};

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
        &[SCENE.stage]
    }

    fn params(&self) -> Value {
        serde_json::to_value(&self.params).expect("grid parameters serialise")
    }

    fn run(&self, ctx: &StageContext) -> Result<()> {
        let scene = ctx.input(SCENE)?;
        let (nx, ny) = self.params.shape(&scene).map_err(|m| anyhow!("[grid] {m}"))?;
        let bar = ctx.progress(ny as u64, "rasterising rows");
        let grid = rasterise(&scene, self.params.resolution_m, (nx, ny), &|| bar.inc(1));
        bar.finish_and_clear();
        tracing::debug!("grid: {nx} × {ny} cells, {} solid", grid.solid_count());
        ctx.write(&grid)
    }
}
