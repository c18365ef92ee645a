//! `plan`: A* and trajectory refinement for both planners over their cost maps (SPEC §5).

use anyhow::{Context, Result};
use serde_json::Value;

use super::{COSTMAP, FIELD, SCENE};
use crate::dag::{Stage, StageContext};
use crate::plan::{PlanParams, PlanSet, Planner, World, plan};

pub struct PlanStage {
    pub params: PlanParams,
}

impl Stage for PlanStage {
    fn name(&self) -> &'static str {
        "plan"
    }

    fn version(&self) -> &'static str {
        "1.1.0"
    }

    fn inputs(&self) -> &'static [&'static str] {
        &[SCENE.stage, FIELD.stage, COSTMAP.stage]
    }

    fn params(&self) -> Value {
        serde_json::to_value(&self.params).expect("plan parameters serialise")
    }

    fn run(&self, ctx: &StageContext) -> Result<()> {
        let (scene, field, costmap) = (ctx.input(SCENE)?, ctx.input(FIELD)?, ctx.input(COSTMAP)?);
        let world = World { scene: &scene, field: &field, costmap: &costmap };
        let (base, wespr) = rayon::join(|| plan(&world, Planner::Base, &self.params), || plan(&world, Planner::Wespr, &self.params));
        let mut paths = Vec::new();
        for (planner, result) in [(Planner::Base, base), (Planner::Wespr, wespr)] {
            let path = result.with_context(|| format!("plan: {} planner", planner.name()))?;
            let s = &path.summary;
            tracing::info!(
                "plan: {:<5} {:.3} m in {:.2} s, mean jerk {:.2} m/s³, headwind exposure {:.3} m, min clearance {:.3} m",
                planner.name(),
                s.length_m,
                s.duration_s,
                s.jerk.mean,
                s.headwind_exposure_m,
                s.min_clearance_m
            );
            paths.push(path);
        }
        ctx.write(&PlanSet { paths })
    }
}
