//! The pipeline DAG: stages, their graph, freshness ("why does this rerun") and the runner.

pub mod freshness;
pub mod graph;
pub mod runner;
pub mod stage;

pub use freshness::{Plan, PlannedStage, Reason};
pub use graph::Dag;
pub use runner::{RunOptions, run};
pub use stage::{Slot, Stage, StageContext};
