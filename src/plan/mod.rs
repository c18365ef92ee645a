//! Planning numerics: cost map, A*, trajectory refinement (SPEC §4–5).

pub mod astar;
pub mod boxqp;
pub mod bspline;
pub mod costmap;
pub mod planner;
pub mod refine;

pub use costmap::{CostMap, CostParams, Variant, build_cost_map};
pub use planner::{JerkStats, PlanError, PlanSet, PlannedPath, Planner, Sample, Search, Summary, finish, plan, search};
pub use refine::{PlanParams, Refined, World, refine};

/// A tiny deterministic generator for the tests' random-looking inputs (Knuth's MMIX LCG).
#[cfg(test)]
pub(crate) struct Lcg(pub u64);

#[cfg(test)]
impl Lcg {
    /// Uniform in [0, 1) from the top 53 bits.
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn below(&mut self, n: usize) -> usize {
        (self.next() * n as f64) as usize
    }
}
