//! `costmap`: the wind-aware and wind-agnostic cost maps on the planning grid (SPEC §4).

use anyhow::Result;
use serde_json::Value;

use crate::dag::{Stage, StageContext};
use crate::grid::OccupancyGrid;
use crate::plan::{CostParams, build_cost_map};
use crate::scene::Scene;
use crate::wind::WindField;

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
        &["scene", "grid", "field"]
    }

    fn params(&self) -> Value {
        serde_json::to_value(&self.params).expect("cost map parameters serialise")
    }

    fn run(&self, ctx: &StageContext) -> Result<()> {
        let scene: Scene = ctx.input("scene")?;
        let grid: OccupancyGrid = ctx.input("grid")?;
        let field: WindField = ctx.input("field")?;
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
