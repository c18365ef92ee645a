//! Planning numerics: cost map, A*, trajectory refinement (SPEC §4–5).

pub mod astar;
pub mod boxqp;
pub mod bspline;
pub mod costmap;
pub mod distance;
pub mod planner;
pub mod refine;

pub use costmap::{CostMap, CostParams, Variant, build_cost_map};
pub use planner::{JerkStats, PlanError, PlanSet, PlannedPath, Planner, Sample, Search, Summary, finish, plan, search};
pub use refine::{PlanParams, Refined, World, refine};
