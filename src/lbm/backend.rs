//! Which backend solves a field (`solver = "auto" | "cpu" | "gpu"`), and the fallback rules.

use serde::{Deserialize, Serialize};

use super::domain::Domain;
use super::frames::Frames;
use super::kernel::Lattice;
use super::solver::{Control, Solution, SolveError, solve_observed};
use super::units::LatticeParams;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum SolverChoice {
    /// A hardware GPU adapter when there is one (software adapters are slower than the CPU
    /// kernel), else the CPU; a GPU that fails mid-run falls back to the CPU too.
    #[default]
    Auto,
    /// The CPU kernel.
    Cpu,
    /// The wgpu backend on the best adapter there is, software ones (lavapipe) included; an
    /// error when there is none.
    Gpu,
}

/// A solution and the backend that computed it.
#[derive(Debug, Clone)]
pub struct Solved {
    pub solution: Solution,
    /// "cpu", or "gpu: " and the adapter (name, kind, API, driver).
    pub backend: String,
}

/// Solves on the backend `choice` names.
pub fn solve_with(
    choice: SolverChoice,
    domain: &Domain,
    params: &LatticeParams,
    control: &Control,
    on_step: &(dyn Fn(u64) + Sync),
) -> Result<Solved, SolveError> {
    solve_recorded(choice, domain, params, control, on_step, None)
}

/// [`solve_with`], keeping the snapshots `frames` schedules (the CPU backend records them).
pub fn solve_recorded(
    choice: SolverChoice,
    domain: &Domain,
    params: &LatticeParams,
    control: &Control,
    on_step: &(dyn Fn(u64) + Sync),
    mut frames: Option<&mut Frames>,
) -> Result<Solved, SolveError> {
    // What only the CPU backend does, if this run asks for any of it.
    let cpu_only = if domain.inlet_turbulence.is_some() {
        Some("fluctuating fan inlets ([field] inlet_turbulence)")
    } else if frames.is_some() {
        Some("recording frames ([field] frames)")
    } else {
        None
    };
    let mut cpu = || {
        let observe = &mut |lattice: &Lattice, step| frames.as_mut().map_or((), |f| f.observe(lattice, step));
        solve_observed(domain, params, control, on_step, observe).map(|solution| Solved { solution, backend: "cpu".into() })
    };
    let gpu = || match cpu_only {
        Some(what) => Err(SolveError::NoGpu(format!("{what} run on the CPU backend only; use solver = \"cpu\" or \"auto\""))),
        None => solve_gpu(choice == SolverChoice::Auto, domain, params, control, on_step),
    };
    match choice {
        SolverChoice::Cpu => cpu(),
        SolverChoice::Gpu => gpu(),
        SolverChoice::Auto => match gpu() {
            Err(SolveError::NoGpu(why)) => {
                tracing::info!("field: solving on the CPU: {why}");
                cpu()
            }
            Err(SolveError::Gpu(why)) => {
                tracing::warn!("field: the GPU failed, solving on the CPU instead: {why}");
                cpu()
            }
            other => other,
        },
    }
}

#[cfg(feature = "gpu")]
fn solve_gpu(
    hardware_only: bool,
    domain: &Domain,
    params: &LatticeParams,
    control: &Control,
    on_step: &(dyn Fn(u64) + Sync),
) -> Result<Solved, SolveError> {
    use super::gpu::{Adapters, GpuContext, GpuLattice};
    control.validate().map_err(SolveError::Control)?;
    let adapters = if hardware_only { Adapters::Hardware } else { Adapters::Any };
    let context = GpuContext::shared(adapters)?;
    let backend = format!("gpu: {}", context.description());
    tracing::info!("field: solving on the {backend}");
    let slots = (control.window_steps / control.sample_every) as usize;
    let mut lattice = GpuLattice::new(context, domain, params, slots).map_err(SolveError::Gpu)?;
    let solution = super::solver::drive(&mut lattice, domain, control, on_step)?;
    Ok(Solved { solution, backend })
}

#[cfg(not(feature = "gpu"))]
fn solve_gpu(_: bool, _: &Domain, _: &LatticeParams, _: &Control, _: &(dyn Fn(u64) + Sync)) -> Result<Solved, SolveError> {
    Err(SolveError::NoGpu("this wespr was built without the `gpu` feature; rebuild with default features, or use solver = \"cpu\"".into()))
}
