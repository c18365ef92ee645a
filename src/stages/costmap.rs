//! `costmap`: the wind-aware and wind-agnostic cost maps on the planning grid (SPEC §4).

use anyhow::Result;
use serde_json::Value;

use super::{FIELD, GRID, SCENE};
use crate::dag::{Stage, StageContext};
use crate::plan::{CostParams, build_cost_map};

pub struct CostmapStage {
    pub params: CostParams,
}

impl Stage for CostmapStage {
    fn name(&self) -> &'static str {
        "costmap"
    }

    fn version(&self) -> &'static str {
        // 1.1: the obstacles' clearance from the occupancy grid, not the field's cells.
        "1.1.0"
    }

    fn inputs(&self) -> &'static [&'static str] {
        &[SCENE.stage, GRID.stage, FIELD.stage]
    }

    fn params(&self) -> Value {
        serde_json::to_value(&self.params).expect("cost map parameters serialise")
    }

    fn run(&self, ctx: &StageContext) -> Result<()> {
        let (scene, grid, field) = (ctx.input(SCENE)?, ctx.input(GRID)?, ctx.input(FIELD)?);
        let costmap = build_cost_map(&scene, &grid, &field, &self.params);
        tracing::info!(
            "costmap: goal alignment of the flow {:.2} → {:?} variant; {} of {} cells blocked after dilating by {:.3} m",
            costmap.info.alignment,
            costmap.info.variant,
            costmap.obstacle.iter().filter(|&&o| o).count(),
            costmap.obstacle.len(),
            costmap.info.dilation_m
        );
        ctx.write(&costmap)
    }
}
