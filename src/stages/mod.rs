//! The pipeline's stages, one file each; every stage adapts pure numerics to artifacts.

pub mod costmap;
pub mod field;
pub mod fly;
pub mod grid;
pub mod metrics;
pub mod plan;
pub mod replay;
pub mod report;
pub mod scene;
pub mod suite_report;

use crate::config::Pipeline;
use crate::dag::Stage;
use crate::flight::sim::BaseStar;

/// The stages of `pipeline`, with their parameters.
pub fn for_pipeline(pipeline: &Pipeline) -> Vec<Box<dyn Stage>> {
    let mut stages: Vec<Box<dyn Stage>> = vec![
        Box::new(scene::SceneStage { scene: pipeline.scene.clone() }),
        Box::new(grid::GridStage { params: pipeline.grid.clone() }),
        Box::new(field::FieldStage { params: pipeline.field.clone(), obstacles_removed: false }),
        Box::new(costmap::CostmapStage { params: pipeline.costmap.clone() }),
        Box::new(plan::PlanStage { params: pipeline.plan.clone() }),
    ];
    if pipeline.replay.is_none() && pipeline.fly.base_star == BaseStar::ObstaclesRemoved {
        stages.push(Box::new(field::FieldStage { params: pipeline.field.clone(), obstacles_removed: true }));
    }
    let flights_from = match &pipeline.replay {
        Some(source) => {
            stages.push(Box::new(replay::ReplayStage { source: source.clone() }));
            "replay"
        }
        None => {
            stages.push(Box::new(fly::FlyStage { params: pipeline.fly.clone() }));
            "fly"
        }
    };
    stages.push(Box::new(metrics::MetricsStage { source: flights_from }));
    stages.push(Box::new(report::ReportStage { pipeline: pipeline.name.clone(), flights_from, trajectory: pipeline.trajectory }));
    stages
}
