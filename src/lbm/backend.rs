//! Which backend solves a field (`solver = "auto" | "cpu" | "gpu"`), and the fallback rules.

use serde::{Deserialize, Serialize};

use super::d3q19::{Domain3, Solution3, solve3};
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

/// The backend a run uses, resolved from a [`SolverChoice`] on this machine before any cache key
/// is computed: what `auto` picks depends on the machine, and a GPU's f32 rounding differs from
/// the CPU's, so a key must name the backend that computes the bytes, not the choice.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Backend {
    /// None for the CPU; else the adapter (name, kind, API, driver).
    gpu: Option<String>,
    choice: SolverChoice,
}

impl Backend {
    pub const CPU: Backend = Backend { gpu: None, choice: SolverChoice::Cpu };

    /// What `choice` runs on here. `cpu_only` names what the run asks that only the CPU
    /// backend does ([`cpu_only`]): `auto` then takes the CPU, `gpu` is an error.
    pub fn resolve(choice: SolverChoice, cpu_only: Option<&str>) -> Result<Backend, SolveError> {
        let on_gpu = |adapter| Backend { gpu: Some(adapter), choice };
        match (choice, cpu_only) {
            (SolverChoice::Cpu, _) => Ok(Backend::CPU),
            (SolverChoice::Gpu, Some(what)) => Err(cpu_only_error(what)),
            (SolverChoice::Gpu, None) => gpu_adapter(false).map(on_gpu),
            // Resolving happens whenever keys are computed (status, dry runs too): the CPU, the
            // default, is noted at debug level only.
            (SolverChoice::Auto, Some(what)) => {
                tracing::debug!("field: auto takes the CPU: {what} run there only");
                Ok(Backend { gpu: None, choice })
            }
            (SolverChoice::Auto, None) => match gpu_adapter(true) {
                Ok(adapter) => Ok(on_gpu(adapter)),
                Err(SolveError::NoGpu(why)) => {
                    tracing::debug!("field: auto takes the CPU: {why}");
                    Ok(Backend { gpu: None, choice })
                }
                Err(why) => {
                    tracing::warn!("field: the GPU cannot be used, auto takes the CPU: {why}");
                    Ok(Backend { gpu: None, choice })
                }
            },
        }
    }

    /// The name a cache key and the field's metadata give it: "cpu", or "gpu: " and the adapter.
    pub fn name(&self) -> String {
        match &self.gpu {
            None => "cpu".into(),
            Some(adapter) => format!("gpu: {adapter}"),
        }
    }

    pub fn is_cpu(&self) -> bool {
        self.gpu.is_none()
    }
}

/// What only the CPU backend does, if a run asks for any of it: fluctuating inlets, recorded
/// frames, 16-bit populations.
pub fn cpu_only(inlet_turbulence: bool, frames: bool, sixteen_bits: bool) -> Option<&'static str> {
    if inlet_turbulence {
        Some("fluctuating fan inlets ([field] inlet_turbulence)")
    } else if frames {
        Some("recording frames ([field] frames)")
    } else if sixteen_bits {
        Some("16-bit populations ([field] storage = \"f16\")")
    } else {
        None
    }
}

/// Why `gpu` cannot run what `cpu_only` names.
fn cpu_only_error(what: &str) -> SolveError {
    SolveError::NoGpu(format!("{what} run on the CPU backend only; use solver = \"cpu\" or \"auto\""))
}

/// A solution (2-D, or [`Solution3`]) and the backend that computed it.
#[derive(Debug, Clone)]
pub struct Solved<S = Solution> {
    pub solution: S,
    /// [`Backend::name`] of the backend that computed it.
    pub backend: String,
}

/// Solves on the backend `choice` resolves to here.
pub fn solve_with(
    choice: SolverChoice,
    domain: &Domain,
    params: &LatticeParams,
    control: &Control,
    on_step: &(dyn Fn(u64) + Sync),
) -> Result<Solved, SolveError> {
    let backend = Backend::resolve(choice, cpu_only(domain.inlet_turbulence.is_some(), false, false))?;
    solve_recorded(&backend, domain, params, control, on_step, None)
}

/// Solves on `backend`, keeping the snapshots `frames` schedules (the CPU backend records
/// them). A GPU that `auto` chose and that fails mid-run hands the solve to the CPU.
pub fn solve_recorded(
    backend: &Backend,
    domain: &Domain,
    params: &LatticeParams,
    control: &Control,
    on_step: &(dyn Fn(u64) + Sync),
    mut frames: Option<&mut Frames>,
) -> Result<Solved, SolveError> {
    let cpu_only = cpu_only(domain.inlet_turbulence.is_some(), frames.is_some(), false);
    let cpu = || {
        let observe = &mut |lattice: &Lattice, step| frames.as_mut().map_or((), |f| f.observe(lattice, step));
        solve_observed(domain, params, control, on_step, observe).map(|solution| Solved { solution, backend: Backend::CPU.name() })
    };
    on_backend(backend, cpu_only, cpu, |hardware_only| solve_gpu(hardware_only, domain, params, control, on_step))
}

/// [`solve_recorded`] for the 3-D lattice (which records no frames).
pub fn solve3_on(
    backend: &Backend,
    domain: &Domain3,
    params: &LatticeParams,
    control: &Control,
    on_step: &(dyn Fn(u64) + Sync),
) -> Result<Solved<Solution3>, SolveError> {
    let cpu = || solve3(domain, params, control, on_step).map(|solution| Solved { solution, backend: Backend::CPU.name() });
    let cpu_only = cpu_only(domain.inlet_turbulence.is_some(), false, !domain.storage.is_f32());
    on_backend(backend, cpu_only, cpu, |hardware_only| solve_gpu3(hardware_only, domain, params, control, on_step))
}

/// Runs `cpu` on the CPU backend, else `gpu(hardware_only)`; a GPU that `auto` chose and that
/// fails mid-run hands the solve to `cpu`. `cpu_only` names what only the CPU does.
fn on_backend<S>(
    backend: &Backend,
    cpu_only: Option<&str>,
    cpu: impl FnOnce() -> Result<Solved<S>, SolveError>,
    gpu: impl FnOnce(bool) -> Result<Solved<S>, SolveError>,
) -> Result<Solved<S>, SolveError> {
    if backend.is_cpu() {
        return cpu();
    }
    if let Some(what) = cpu_only {
        return Err(cpu_only_error(what));
    }
    let auto = backend.choice == SolverChoice::Auto;
    match gpu(auto) {
        Err(SolveError::Gpu(why)) if auto => {
            tracing::warn!("field: the GPU failed, solving on the CPU instead: {why}");
            cpu()
        }
        other => other,
    }
}

/// The adapter the GPU backend would run on (hardware ones only, or any), set up once per process.
#[cfg(feature = "gpu")]
fn gpu_adapter(hardware_only: bool) -> Result<String, SolveError> {
    use super::gpu::{Adapters, GpuContext};
    GpuContext::shared(if hardware_only { Adapters::Hardware } else { Adapters::Any }).map(|c| c.description())
}

#[cfg(not(feature = "gpu"))]
fn gpu_adapter(_: bool) -> Result<String, SolveError> {
    Err(SolveError::NoGpu(NO_GPU_FEATURE.into()))
}

/// The shared context for `hardware_only` adapters, the backend's name, and the sample slots
/// a window of `control` needs.
#[cfg(feature = "gpu")]
fn open_gpu(hardware_only: bool, control: &Control) -> Result<(std::sync::Arc<super::gpu::GpuContext>, String, usize), SolveError> {
    use super::gpu::{Adapters, GpuContext};
    control.validate().map_err(SolveError::Control)?;
    let context = GpuContext::shared(if hardware_only { Adapters::Hardware } else { Adapters::Any })?;
    let backend = format!("gpu: {}", context.description());
    tracing::info!("field: solving on the {backend}");
    Ok((context, backend, (control.window_steps / control.sample_every) as usize))
}

#[cfg(feature = "gpu")]
fn solve_gpu(
    hardware_only: bool,
    domain: &Domain,
    params: &LatticeParams,
    control: &Control,
    on_step: &(dyn Fn(u64) + Sync),
) -> Result<Solved, SolveError> {
    let (context, backend, slots) = open_gpu(hardware_only, control)?;
    let mut lattice = super::gpu::GpuLattice::new(context, domain, params, slots).map_err(SolveError::Gpu)?;
    let solution = super::solver::drive(&mut lattice, domain, control, on_step)?;
    Ok(Solved { solution, backend })
}

#[cfg(feature = "gpu")]
fn solve_gpu3(
    hardware_only: bool,
    domain: &Domain3,
    params: &LatticeParams,
    control: &Control,
    on_step: &(dyn Fn(u64) + Sync),
) -> Result<Solved<Solution3>, SolveError> {
    let (context, backend, slots) = open_gpu(hardware_only, control)?;
    let mut lattice = super::gpu::GpuLattice3::new(context, domain, params, slots).map_err(SolveError::Gpu)?;
    let solution = super::d3q19::solver::drive3(&mut lattice, domain, control, on_step)?;
    Ok(Solved { solution, backend })
}

#[cfg(not(feature = "gpu"))]
const NO_GPU_FEATURE: &str = "this wespr was built without the `gpu` feature; rebuild with default features, or use solver = \"cpu\"";

#[cfg(not(feature = "gpu"))]
fn solve_gpu(_: bool, _: &Domain, _: &LatticeParams, _: &Control, _: &(dyn Fn(u64) + Sync)) -> Result<Solved, SolveError> {
    Err(SolveError::NoGpu(NO_GPU_FEATURE.into()))
}

#[cfg(not(feature = "gpu"))]
fn solve_gpu3(_: bool, _: &Domain3, _: &LatticeParams, _: &Control, _: &(dyn Fn(u64) + Sync)) -> Result<Solved<Solution3>, SolveError> {
    Err(SolveError::NoGpu(NO_GPU_FEATURE.into()))
}
