//! The wind field of a scene from the lattice-Boltzmann solver (SPEC §3): `[field]`'s
//! parameters, and the solve from a scene and its occupancy grid to a `WindField`.

use std::borrow::Cow;
use std::time::Instant;

use anyhow::{Result, anyhow};
use serde::{Deserialize, Serialize};

use super::backend::cpu_only;
use super::d3q19::Storage;
use super::d3q19::from_scene::wind_problem3;
use super::frames::{FrameSchedule, Frames};
use super::from_scene::wind_problem;
use super::inlet_turbulence::InletTurbulence;
use super::solver::DIVERGENCE_SPEED;
use super::{Backend, Collision, Control, Domain, LatticeParams, SolveError, Solved, SolverChoice, solve_recorded, solve3_on};
use crate::grid::GridParams;
use crate::grid::OccupancyGrid;
use crate::scene::Scene;
use crate::wind::{FieldInfo, Precision, WindField, WindFrames, WindVolume};

/// Kinematic viscosity of air at 20 °C and 1 atm, m²/s (1.516e-5: Kadoya, Matsunaga &
/// Nagashima 1985, J. Phys. Chem. Ref. Data 14:947, as tabulated in the CRC Handbook).
pub const AIR_VISCOSITY_M2_S: f64 = 1.5e-5;

/// Smagorinsky constant for shear flows: 0.1 (Deardorff 1970, J. Fluid Mech. 41:453, found
/// Lilly's isotropic-turbulence value 0.17 too dissipative in sheared flow; 0.1 is the usual
/// choice for jets and mixing layers, Pope 2000 §13.4).
pub const DEFAULT_SMAGORINSKY_CS: f64 = 0.1;

/// Width of the absorbing layer inside a turbulent field's open edges, cells. Without it, env2
/// at the fans' Reynolds number diverged after 75 640 steps three cells inside its north edge,
/// where an eddy leaving the room met the edge's still inflow; with 16 cells it runs 80 000.
pub const OPEN_EDGE_SPONGE_CELLS: usize = 16;

/// `[field] turbulence`: how the eddies below the grid are modelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Turbulence {
    /// None: the lattice flow is laminar at `re`, whose low value stands in for mixing.
    #[default]
    None,
    /// Smagorinsky LES: the fans' physical Reynolds number, eddies resolved down to the grid.
    Smagorinsky,
}

impl Turbulence {
    fn is_none(&self) -> bool {
        *self == Turbulence::None
    }
}

/// `[field] model`: the lattice the wind is solved on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Model {
    /// D2Q9 in the plane of flight: obstacles are walls of any height, fans slots.
    #[default]
    D2q9,
    /// D3Q19 in the room (`[arena] height`): obstacles stand to their heights, fans are discs;
    /// the planner reads the plane at `h_min`.
    D3q19,
}

impl Model {
    fn is_d2q9(&self) -> bool {
        *self == Model::D2q9
    }
}

/// `[field.inlet_turbulence]`: synthetic turbulence at every fan outlet (see
/// [`crate::lbm::inlet_turbulence`]). No defaults for the fan's own figures: they are the
/// fan's, measured (a hot-wire's RMS over the mean at the outlet, and its integral time scale).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InletTurbulenceParams {
    /// RMS of each velocity component over the fan's mean speed.
    pub intensity: f64,
    /// Integral time scale of the fluctuation, seconds.
    pub time_scale_s: f64,
    /// Seed of the fluctuations (default 0); the same seed gives the same field.
    #[serde(default)]
    pub seed: u64,
}

/// `[field.frames]`: the time-resolved field, written beside the mean (`field_frames.parquet`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FramesParams {
    /// Seconds between frames, rounded to whole samples (`sample_every` steps); the artifact
    /// holds the interval used.
    pub interval_s: f64,
    /// Seconds of flow recorded, from the end of the spin-up.
    pub duration_s: f64,
    /// Storage of each velocity component (default f16).
    #[serde(default)]
    pub precision: Precision,
}

/// `[field]` in a pipeline. Defaults follow SPEC §3, but for Re: the fan calibration's
/// ([`crate::scene::CALIBRATED_RE`]) rather than the original's 250, or with the subgrid model
/// the air's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FieldParams {
    /// The lattice: "d2q9" (default) or "d3q19" (needs the scene's `[arena] height`).
    #[serde(skip_serializing_if = "Model::is_d2q9")]
    pub model: Model,
    /// Cell edge of the lattice, metres (default: the occupancy grid's); must divide the arena.
    /// The obstacles are rasterised again at this edge; the cost map keeps the grid's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resolution_m: Option<f64>,
    /// Reynolds number U·L/ν of the fastest fan on the reference length. Default: 15.625
    /// without a turbulence model; with one, the physical value, ν = air's 1.5e-5 m²/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub re: Option<f64>,
    #[serde(skip_serializing_if = "Turbulence::is_none")]
    pub turbulence: Turbulence,
    /// C_s of `turbulence = "smagorinsky"` (default 0.1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub smagorinsky_cs: Option<f64>,
    /// Lattice speed of the fastest fan (≤ 0.1).
    pub u_lb: f64,
    /// Reference length L of Re, metres (default: the boxes' 0.4 m width).
    pub reference_length_m: f64,
    pub collision: Collision,
    /// TRT Λ; 3/16 puts bounce-back walls exactly halfway.
    pub trt_magic: f64,
    pub max_steps: u64,
    pub window_steps: u64,
    pub sample_every: u64,
    /// Without turbulence: the relative L2 change of the window mean below which the field
    /// counts as converged. With it: the mean's relative standard error (batch means).
    pub tolerance: f64,
    /// With turbulence: steps before averaging starts (default: the time air at half the
    /// fastest fan's speed takes to cross the arena's longer side, in whole windows).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spin_up_steps: Option<u64>,
    /// With turbulence: the time-resolved field (CPU backend only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames: Option<FramesParams>,
    /// With turbulence: fluctuating fan outlets (CPU backend only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inlet_turbulence: Option<InletTurbulenceParams>,
    /// Backend: "auto" (a hardware GPU if there is one, else the CPU), "cpu" or "gpu".
    pub solver: SolverChoice,
    /// How the 3-D lattice stores its populations: "f32" (default) or "f16", half the memory
    /// (Lehmann et al. 2022's FP16S; model = "d3q19" on the CPU backend only).
    #[serde(skip_serializing_if = "Storage::is_f32")]
    pub storage: Storage,
}

impl Default for FieldParams {
    fn default() -> Self {
        let control = Control::default();
        FieldParams {
            model: Model::D2q9,
            resolution_m: None,
            re: None,
            turbulence: Turbulence::None,
            smagorinsky_cs: None,
            u_lb: 0.1,
            reference_length_m: 0.4,
            collision: Collision::Trt,
            trt_magic: 3.0 / 16.0,
            max_steps: control.max_steps,
            window_steps: control.window_steps,
            sample_every: control.sample_every,
            tolerance: control.tolerance,
            spin_up_steps: None,
            frames: None,
            inlet_turbulence: None,
            solver: SolverChoice::default(),
            storage: Storage::F32,
        }
    }
}

impl FieldParams {
    /// The backend `solver` resolves to on this machine; the field stage keys on it.
    pub fn backend(&self) -> Result<Backend, SolveError> {
        Backend::resolve(self.solver, cpu_only(self.inlet_turbulence.is_some(), self.frames.is_some(), !self.storage.is_f32()))
    }

    /// The Reynolds number the lattice runs at, for a scene whose fastest fan blows at
    /// `fastest_fan_mps`.
    pub fn reynolds(&self, fastest_fan_mps: f64) -> f64 {
        match (self.re, self.turbulence) {
            (Some(re), _) => re,
            (None, Turbulence::None) => crate::scene::CALIBRATED_RE,
            (None, Turbulence::Smagorinsky) => fastest_fan_mps * self.reference_length_m / AIR_VISCOSITY_M2_S,
        }
    }

    /// These settings with `turbulence`, and the collision it runs with (BGK for the subgrid
    /// model, see `LatticeParams::new`).
    pub fn with_turbulence(self, turbulence: Turbulence) -> FieldParams {
        let collision = if turbulence == Turbulence::Smagorinsky { Collision::Bgk } else { self.collision };
        FieldParams { turbulence, collision, ..self }
    }

    /// C_s when the subgrid model is on.
    pub fn subgrid(&self) -> Option<f64> {
        (self.turbulence == Turbulence::Smagorinsky).then(|| self.smagorinsky_cs.unwrap_or(DEFAULT_SMAGORINSKY_CS))
    }

    pub fn lattice(&self, resolution: f64, fastest_fan_mps: f64) -> Result<LatticeParams, String> {
        if self.turbulence == Turbulence::None && self.smagorinsky_cs.is_some() {
            return Err("smagorinsky_cs is set but turbulence = \"none\"; add turbulence = \"smagorinsky\" or remove smagorinsky_cs".into());
        }
        self.lattice_at(self.reynolds(fastest_fan_mps), resolution)
    }

    /// These settings at Reynolds number `re` instead.
    pub fn lattice_at(&self, re: f64, resolution: f64) -> Result<LatticeParams, String> {
        LatticeParams::new(self.collision, self.u_lb, re, self.reference_length_m / resolution, self.trt_magic, self.subgrid())
    }

    /// The run's control on a lattice whose longer side is `longest_side_cells`.
    pub fn control(&self, longest_side_cells: usize) -> Control {
        let flow_through = || (2.0 * longest_side_cells as f64 / self.u_lb).ceil() as u64;
        let spin_up_steps = match self.turbulence {
            Turbulence::None => None,
            Turbulence::Smagorinsky => {
                Some(self.spin_up_steps.unwrap_or_else(|| flow_through().div_ceil(self.window_steps.max(1)) * self.window_steps))
            }
        };
        Control {
            max_steps: self.max_steps,
            window_steps: self.window_steps,
            sample_every: self.sample_every,
            tolerance: self.tolerance,
            spin_up_steps,
            min_steps: 0,
        }
    }

    /// Seconds per lattice step, for a grid of `resolution` whose fastest fan blows at
    /// `fastest_fan_mps` (that fan runs at `u_lb`).
    pub fn step_s(&self, resolution: f64, fastest_fan_mps: f64) -> f64 {
        resolution * self.u_lb / fastest_fan_mps
    }

    /// The run's control for `scene` gridded at `resolution`, and the frames it records: a
    /// run that records goes on until its last frame.
    pub fn run_control(&self, scene: &Scene, resolution: f64) -> Result<(Control, Option<FrameSchedule>), String> {
        let mut control = self.control(longest_side_cells(scene, resolution));
        let Some(frames) = self.frames else { return Ok((control, None)) };
        let Some(first_step) = control.spin_up_steps else {
            return Err("frames is set but turbulence = \"none\" (a steady field has no time-resolved flow to record); add turbulence = \"smagorinsky\" or remove frames".into());
        };
        let dt = self.step_s(resolution, scene.fastest_fan_mps());
        let samples = (frames.interval_s / (dt * self.sample_every as f64)).round();
        if !(frames.interval_s.is_finite() && samples >= 1.0) {
            return Err(format!(
                "frames.interval_s = {} is shorter than one sample ({} steps = {:.2e} s here); raise it or lower sample_every",
                frames.interval_s,
                self.sample_every,
                dt * self.sample_every as f64
            ));
        }
        let every = samples as u64 * self.sample_every;
        let count = (frames.duration_s / (every as f64 * dt)).floor() + 1.0;
        if !(frames.duration_s.is_finite() && count >= 2.0) {
            return Err(format!("frames.duration_s = {} holds fewer than two frames {:.2e} s apart; raise it", frames.duration_s, every as f64 * dt));
        }
        let schedule = FrameSchedule { first_step, every, count: count as usize };
        control.min_steps = schedule.last_step();
        Ok((control, Some(schedule)))
    }

    /// The inlets' fluctuation in lattice time, for a scene gridded at `resolution` whose
    /// fastest fan blows at `fastest_fan_mps`; None for steady outlets.
    pub fn inlet_turbulence(&self, resolution: f64, fastest_fan_mps: f64) -> Result<Option<InletTurbulence>, String> {
        let Some(spec) = self.inlet_turbulence else { return Ok(None) };
        if self.turbulence == Turbulence::None {
            return Err("inlet_turbulence is set but turbulence = \"none\" (a steady field cannot carry it); add turbulence = \"smagorinsky\" or remove inlet_turbulence".into());
        }
        // The outlet's four-standard-deviation gust (both components) must stay below the
        // solver's divergence limit: u_lb·(1 + 4√2·I) < DIVERGENCE_SPEED.
        let largest = (f64::from(DIVERGENCE_SPEED) / self.u_lb - 1.0) / (4.0 * std::f64::consts::SQRT_2);
        if !(spec.intensity > 0.0 && spec.intensity <= largest) {
            return Err(format!(
                "inlet_turbulence.intensity = {} must lie in (0, {largest:.3}]: at u_lb = {} a four-standard-deviation gust would reach the divergence limit {DIVERGENCE_SPEED}",
                spec.intensity, self.u_lb
            ));
        }
        let dt = self.step_s(resolution, fastest_fan_mps);
        if !(spec.time_scale_s.is_finite() && spec.time_scale_s >= dt) {
            return Err(format!(
                "inlet_turbulence.time_scale_s = {} must be at least one lattice step ({dt:.2e} s here); the lattice cannot carry faster fluctuations",
                spec.time_scale_s
            ));
        }
        Ok(Some(InletTurbulence { intensity: spec.intensity, time_scale_steps: spec.time_scale_s / dt, seed: spec.seed }))
    }

    /// What these settings add to a scene's lattice problem: the absorbing layer of a turbulent
    /// field and its inlets' fluctuation. The field stage and the fan calibration both call it,
    /// so a fan is fitted in the flow the environments run.
    pub fn prepare(&self, domain: &mut Domain, resolution: f64, fastest_fan_mps: f64) -> Result<(), String> {
        (domain.sponge_cells, domain.inlet_turbulence) = self.additions(resolution, fastest_fan_mps)?;
        Ok(())
    }

    /// [`FieldParams::prepare`]'s additions, for either lattice: the absorbing layer's width
    /// and the inlets' fluctuation.
    fn additions(&self, resolution: f64, fastest_fan_mps: f64) -> Result<(usize, Option<InletTurbulence>), String> {
        let sponge = if self.turbulence == Turbulence::Smagorinsky { OPEN_EDGE_SPONGE_CELLS } else { 0 };
        Ok((sponge, self.inlet_turbulence(resolution, fastest_fan_mps)?))
    }

    /// The lattice's cell edge, for a pipeline whose occupancy grid has `grid_resolution`.
    pub fn resolution(&self, grid_resolution: f64) -> f64 {
        self.resolution_m.unwrap_or(grid_resolution)
    }

    /// The obstacles at the lattice's cell edge: `grid` itself, or `scene` rasterised again.
    pub fn lattice_grid<'a>(&self, scene: &Scene, grid: &'a OccupancyGrid) -> Result<Cow<'a, OccupancyGrid>, String> {
        match self.resolution_m {
            Some(r) if r != grid.resolution => {
                let shape = GridParams { resolution_m: r }.shape(scene)?;
                Ok(Cow::Owned(crate::grid::rasterise(scene, r, shape, &|| {})))
            }
            _ => Ok(Cow::Borrowed(grid)),
        }
    }

    /// Everything checkable before a run, for a pipeline whose occupancy grid has `grid_resolution`.
    pub fn validate(&self, grid_resolution: f64, scene: &Scene) -> Result<(), String> {
        if let Some(r) = self.resolution_m {
            GridParams { resolution_m: r }.shape(scene)?;
        }
        let resolution = self.resolution(grid_resolution);
        self.lattice(resolution, scene.fastest_fan_mps())?;
        self.inlet_turbulence(resolution, scene.fastest_fan_mps())?;
        if self.model == Model::D2q9 && !self.storage.is_f32() {
            return Err("storage = \"f16\" is for the 3-D lattice: add model = \"d3q19\" or remove storage".into());
        }
        if self.model == Model::D3q19 {
            if self.frames.is_some() {
                return Err("frames is set with model = \"d3q19\"; the 3-D field records no frames yet: remove frames or use model = \"d2q9\"".into());
            }
            if scene.room.is_none() {
                return Err("model = \"d3q19\" needs the room's height: add `height = …` (metres above the floor) to the scene's [arena]".into());
            }
        }
        if self.turbulence == Turbulence::None && self.spin_up_steps.is_some() {
            return Err("spin_up_steps is set but turbulence = \"none\" (a steady field has no spin-up); remove it".into());
        }
        self.run_control(scene, resolution)?.0.validate()
    }
}

/// Cells along the arena's longer side.
pub fn longest_side_cells(scene: &Scene, resolution: f64) -> usize {
    (scene.arena.x.max(scene.arena.y) / resolution).round() as usize
}

/// What the field stage computes: the statistics, and the frames when `[field.frames]` asks.
pub struct ComputedField {
    /// The plane the planner reads (with `model = "d3q19"`: the volume's plane at `h_min`).
    pub field: WindField,
    pub frames: Option<WindFrames>,
    /// The 3-D field, with `model = "d3q19"`.
    pub volume: Option<WindVolume>,
}

/// Solves the scene's wind field on `backend` ([`FieldParams::backend`]). `progress(len,
/// label)` makes a progress bar.
pub fn compute_field(
    scene: &Scene,
    grid: &OccupancyGrid,
    params: &FieldParams,
    backend: &Backend,
    progress: &dyn Fn(u64, &str) -> indicatif::ProgressBar,
) -> Result<ComputedField> {
    let started = Instant::now();
    if params.model == Model::D3q19 {
        return compute_volume(scene, params.resolution(grid.resolution), params, backend, progress, started);
    }
    let grid = params.lattice_grid(scene, grid).map_err(|m| anyhow!("[field] {m}"))?;
    let grid: &OccupancyGrid = &grid;
    let lattice = params.lattice(grid.resolution, scene.fastest_fan_mps()).map_err(|m| anyhow!("[field] {m}"))?;
    let (control, schedule) = params.run_control(scene, grid.resolution).map_err(|m| anyhow!("[field] {m}"))?;
    let mut recording = schedule.map(|s| Frames::new(s, grid.nx, grid.ny));
    let mut problem = wind_problem(scene, grid, params.u_lb).map_err(|m| anyhow!("[field] {m}"))?;
    params.prepare(&mut problem.domain, grid.resolution, scene.fastest_fan_mps()).map_err(|m| anyhow!("[field] {m}"))?;
    let cells = grid.nx * grid.ny;
    let solution = if scene.fans.is_empty() {
        tracing::warn!("field: scene {:?} has no fans; the wind field is still air", scene.name);
        None
    } else {
        let bar = progress(params.max_steps, "lattice steps");
        let solved =
            solve_recorded(backend, &problem.domain, &lattice, &control, &|n| bar.inc(n), recording.as_mut()).map_err(|e| anyhow!("field: {e}"))?;
        bar.finish_and_clear();
        let solution = &solved.solution;
        if !solution.converged {
            let (measure, over) = match params.turbulence {
                Turbulence::None => ("window change", "the last window"),
                Turbulence::Smagorinsky => ("relative standard error of the mean", "every window after the spin-up"),
            };
            tracing::warn!(
                "field: not converged after {} steps ({measure} {:.2e} > {:.0e}); the mean is over {over}",
                solution.steps,
                solution.residual,
                params.tolerance
            );
        }
        Some(solved)
    };
    let scale = problem.metres_per_second_per_lattice;
    let physical = |v: &[f32]| v.iter().map(|&u| (u as f64 * scale) as f32).collect::<Vec<_>>();
    let (ux, uy, rms, density, steps, residual, converged, backend) = match solution {
        Some(Solved { solution: s, backend }) => {
            (physical(&s.mean_ux), physical(&s.mean_uy), physical(&s.rms), s.mean_rho, s.steps, s.residual, s.converged, backend)
        }
        None => (vec![0.0; cells], vec![0.0; cells], vec![0.0; cells], vec![1.0; cells], 0, 0.0, true, "none (no fans)".into()),
    };
    let speed = ux.iter().zip(&uy).map(|(x, y)| x.hypot(*y)).collect();
    let dt = params.step_s(grid.resolution, scene.fastest_fan_mps());
    let frames = recording.map(|r| {
        let precision = params.frames.map(|f| f.precision).unwrap_or_default();
        // Solid cells hold zero, as in the mean field.
        let physical = |v: &[f32]| {
            v.iter().enumerate().map(|(k, &u)| if grid.solid[k % cells] { 0.0 } else { precision.round((u as f64 * scale) as f32) }).collect()
        };
        WindFrames {
            grid: grid.frame(),
            start_s: r.schedule.first_step as f64 * dt,
            interval_s: r.schedule.every as f64 * dt,
            precision,
            ux: physical(&r.ux),
            uy: physical(&r.uy),
        }
    });
    tracing::debug!("field: {steps} steps, residual {residual:.2e}, τ = {:.4}", lattice.tau);
    let field = WindField {
        nx: grid.nx,
        ny: grid.ny,
        resolution: grid.resolution,
        origin: grid.origin,
        solid: grid.solid.clone(),
        ux,
        uy,
        speed,
        rms,
        density,
        uz: Vec::new(),
        info: FieldInfo {
            solver: backend,
            solver_params: serde_json::to_value(lattice).expect("lattice parameters serialise"),
            metres_per_second_per_lattice: scale,
            steps,
            residual,
            converged,
            wall_s: started.elapsed().as_secs_f64(),
        },
    };
    Ok(ComputedField { field, frames, volume: None })
}

/// The 3-D solve of `compute_field`: the room on D3Q19 cells of `resolution`, and its plane at
/// `h_min` for the planner.
fn compute_volume(
    scene: &Scene,
    resolution: f64,
    params: &FieldParams,
    backend: &Backend,
    progress: &dyn Fn(u64, &str) -> indicatif::ProgressBar,
    started: Instant,
) -> Result<ComputedField> {
    // A fan named by its setting blows at the 3-D fit's outlet speed; the scene's speed for it
    // is the 2-D model's fit.
    let mut scene = scene.clone();
    for fan in &mut scene.fans {
        if let Some(setting) = fan.setting {
            fan.speed_mps = setting.calibrated_outlet_speed_3d();
        }
    }
    let scene = &scene;
    let fastest = scene.fastest_fan_mps();
    let lattice = params.lattice(resolution, fastest).map_err(|m| anyhow!("[field] {m}"))?;
    let (control, _) = params.run_control(scene, resolution).map_err(|m| anyhow!("[field] {m}"))?;
    let mut problem = wind_problem3(scene, resolution, params.u_lb).map_err(|m| anyhow!("[field] {m}"))?;
    (problem.domain.sponge_cells, problem.domain.inlet_turbulence) = params.additions(resolution, fastest).map_err(|m| anyhow!("[field] {m}"))?;
    problem.domain.storage = params.storage;
    let domain = &problem.domain;
    let solid: Vec<bool> = domain.fluid_mask().iter().map(|f| !f).collect();
    let cells = solid.len();
    let scale = problem.metres_per_second_per_lattice;
    let physical = |v: &[f32]| v.iter().map(|&u| (u as f64 * scale) as f32).collect::<Vec<_>>();
    let (u, rms, density, steps, residual, converged, solver) = if scene.fans.is_empty() {
        tracing::warn!("field: scene {:?} has no fans; the wind field is still air", scene.name);
        ([vec![0.0; cells], vec![0.0; cells], vec![0.0; cells]], vec![0.0; cells], vec![1.0; cells], 0, 0.0, true, backend.name())
    } else {
        let bar = progress(params.max_steps, "lattice steps (3-D)");
        let Solved { solution: s, backend } = solve3_on(backend, domain, &lattice, &control, &|n| bar.inc(n)).map_err(|e| anyhow!("field: {e}"))?;
        bar.finish_and_clear();
        if !s.converged {
            tracing::warn!("field: the 3-D field is not converged after {} steps (residual {:.2e} > {:.0e})", s.steps, s.residual, params.tolerance);
        }
        (s.mean_u.each_ref().map(|c| physical(c)), physical(&s.rms), s.mean_rho, s.steps, s.residual, s.converged, backend)
    };
    let [ux, uy, uz] = u;
    let volume = WindVolume {
        nx: domain.nx,
        ny: domain.ny,
        nz: domain.nz,
        resolution,
        origin: nalgebra::Point2::origin(),
        solid,
        ux,
        uy,
        uz,
        rms,
        density,
        info: FieldInfo {
            solver: format!("{solver} (d3q19)"),
            solver_params: serde_json::to_value(lattice).expect("lattice parameters serialise"),
            metres_per_second_per_lattice: scale,
            steps,
            residual,
            converged,
            wall_s: started.elapsed().as_secs_f64(),
        },
    };
    Ok(ComputedField { field: volume.slice_at(scene.h_min), frames: None, volume: Some(volume) })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn les() -> FieldParams {
        FieldParams::default().with_turbulence(Turbulence::Smagorinsky)
    }

    #[test]
    fn the_subgrid_model_runs_the_fans_physical_reynolds_number() {
        // An 8.85 m/s fan on the 0.4 m reference length in air: Re = 8.85 · 0.4 / 1.5e-5.
        let p = les().lattice(0.01, 8.85).unwrap();
        assert!((p.re - 236_000.0).abs() < 1.0 && p.smagorinsky_cs == Some(DEFAULT_SMAGORINSKY_CS), "{p:?}");
        // ν_lb = u_lb · L / Re: τ a hair above ½, which only the model makes stable.
        assert!(p.tau > 0.5 && p.tau < 0.5001, "τ = {}", p.tau);
        // Without the model, the calibrated laminar Re as before.
        assert_eq!(FieldParams::default().lattice(0.01, 8.85).unwrap().re, crate::scene::CALIBRATED_RE);
    }

    #[test]
    fn sixteen_bit_storage_is_for_the_3d_lattice_only() {
        let (scene, _) = jet_room();
        let p = FieldParams { storage: Storage::F16, ..FieldParams::default() };
        assert!(p.validate(0.02, &scene).unwrap_err().contains("add model = \"d3q19\""));
    }

    #[test]
    fn the_spin_up_defaults_to_a_flow_through_in_whole_windows() {
        // 300 cells at half of u_lb 0.1: 6000 steps; the laminar field has none.
        assert_eq!(les().control(300).spin_up_steps, Some(6_000));
        assert_eq!(les().control(310).spin_up_steps, Some(7_000));
        assert_eq!(FieldParams::default().control(300).spin_up_steps, None);
    }

    #[test]
    fn inlet_turbulence_is_converted_to_lattice_time_and_its_limits_are_refused() {
        let gusts = |intensity, time_scale_s| InletTurbulenceParams { intensity, time_scale_s, seed: 9 };
        // 1 cm cells, u_lb 0.1, an 8.85 m/s fan: dt = 0.01 · 0.1 / 8.85 s = 0.113 ms.
        let p = FieldParams { inlet_turbulence: Some(gusts(0.1, 0.03)), ..les() };
        let t = p.inlet_turbulence(0.01, 8.85).unwrap().unwrap();
        assert!((t.time_scale_steps - 265.5).abs() < 0.1 && t.intensity == 0.1 && t.seed == 9, "{t:?}");
        // Laminar fields are steady: refused, with the fix.
        let laminar = FieldParams { inlet_turbulence: Some(gusts(0.1, 0.03)), ..FieldParams::default() };
        assert!(laminar.inlet_turbulence(0.01, 8.85).unwrap_err().contains("add turbulence = \"smagorinsky\""));
        // u_lb 0.1 · (1 + 4√2 · I) < 0.3 allows I up to 0.354.
        let strong = FieldParams { inlet_turbulence: Some(gusts(0.36, 0.03)), ..les() };
        assert!(strong.inlet_turbulence(0.01, 8.85).unwrap_err().contains("(0, 0.354]"));
        let fast = FieldParams { inlet_turbulence: Some(gusts(0.1, 1e-5)), ..les() };
        assert!(fast.inlet_turbulence(0.01, 8.85).unwrap_err().contains("at least one lattice step"));
    }

    /// A 1 m × 0.6 m room at 2 cm with a 5 m/s fan on its west edge and a box in the jet.
    fn jet_room() -> (Scene, OccupancyGrid) {
        use nalgebra::{Point2, Vector2};
        let (nx, ny) = (50, 30);
        let solid = (0..nx * ny).map(|k| (25..30).contains(&(k % nx)) && (13..17).contains(&(k / nx))).collect();
        let grid = OccupancyGrid { nx, ny, resolution: 0.02, origin: Point2::origin(), h_min: 0.2, solid };
        let fan = crate::scene::Fan {
            name: "west".into(),
            position: Point2::new(0.0, 0.3),
            direction: Vector2::new(1.0, 0.0),
            outlet_width: 0.1,
            speed_mps: 5.0,
            setting: None,
            diameter: None,
            centre_height: None,
            tilt: None,
        };
        let scene = Scene {
            name: "jet room".into(),
            arena: Vector2::new(1.0, 0.6),
            walls: vec![],
            h_min: 0.2,
            drone_radius: 0.05,
            start: Point2::new(0.1, 0.1),
            goal: Point2::new(0.9, 0.5),
            obstacles: vec![],
            fans: vec![fan],
            room: None,
        };
        (scene, grid)
    }

    #[test]
    fn recorded_frames_are_the_states_the_mean_averages() {
        let (scene, grid) = jet_room();
        // Spin-up 400 steps, then four 200-step windows sampled every 20 steps; frames every
        // sample over the same span (the frame at the spin-up's end starts the record).
        let dt = les().step_s(0.02, 5.0);
        let frames = FramesParams { interval_s: 20.0 * dt, duration_s: 800.0 * dt, precision: Precision::F32 };
        let params = FieldParams {
            max_steps: 1_200,
            window_steps: 200,
            spin_up_steps: Some(400),
            tolerance: 1e-12,
            solver: SolverChoice::Cpu,
            frames: Some(frames),
            ..les()
        };
        let hidden = |_: u64, _: &str| indicatif::ProgressBar::hidden();
        let ComputedField { field, frames, .. } = compute_field(&scene, &grid, &params, &Backend::CPU, &hidden).unwrap();
        let frames = frames.expect("frames were asked for");
        assert_eq!(frames.count(), 41);
        assert!((frames.start_s - 400.0 * dt).abs() < 1e-12 && (frames.interval_s - 20.0 * dt).abs() < 1e-12);
        let cells = grid.nx * grid.ny;
        // The mean averages the 40 samples after the spin-up: the frames after the first.
        let mut worst = 0.0f64;
        for k in (0..cells).filter(|&k| !grid.solid[k]) {
            let mean = (1..41).map(|f| frames.ux[f * cells + k] as f64).sum::<f64>() / 40.0;
            worst = worst.max((mean - field.ux[k] as f64).abs());
        }
        assert!(worst < 1e-4, "frames and mean differ by {worst} m/s");
        // Solid cells are still; the flow moves from frame to frame.
        assert!((0..41).all(|f| frames.ux[f * cells + 15 * grid.nx + 27] == 0.0));
        let changed = (0..cells).filter(|&k| frames.ux[k] != frames.ux[40 * cells + k]).count();
        assert!(changed > cells / 2, "only {changed} cells changed");
        // A run that would stop before its last frame is refused, with the fix.
        let short = FieldParams { frames: Some(FramesParams { duration_s: 2000.0 * dt, ..frames_params(dt) }), ..params.clone() };
        let err = short.validate(0.02, &scene).unwrap_err();
        assert!(err.contains("raise max_steps to at least 2400"), "{err}");
        let laminar = FieldParams { frames: Some(frames_params(dt)), ..FieldParams::default() };
        assert!(laminar.validate(0.02, &scene).unwrap_err().contains("add turbulence = \"smagorinsky\""));
    }

    fn frames_params(dt: f64) -> FramesParams {
        FramesParams { interval_s: 20.0 * dt, duration_s: 800.0 * dt, precision: Precision::F16 }
    }

    #[test]
    fn the_field_is_solved_at_its_own_cell_edge_when_one_is_set() {
        let (scene, grid) = jet_room();
        let params = FieldParams { resolution_m: Some(0.04), max_steps: 200, window_steps: 100, solver: SolverChoice::Cpu, ..FieldParams::default() };
        let hidden = |_: u64, _: &str| indicatif::ProgressBar::hidden();
        let field = compute_field(&scene, &grid, &params, &Backend::CPU, &hidden).unwrap().field;
        assert_eq!((field.nx, field.ny, field.resolution), (25, 15, 0.04));
        // The obstacles are the scene's, rasterised again (the room's grid box is not in its scene).
        assert!(field.solid.iter().all(|&s| !s));
        assert!(field.speed.iter().any(|&s| s > 1.0), "the fan blows");
        // The default is the grid's edge.
        let own = FieldParams { max_steps: 200, window_steps: 100, solver: SolverChoice::Cpu, ..FieldParams::default() };
        assert_eq!(compute_field(&scene, &grid, &own, &Backend::CPU, &hidden).unwrap().field.resolution, 0.02);
        let err = FieldParams { resolution_m: Some(0.03), ..FieldParams::default() }.validate(0.02, &scene).unwrap_err();
        assert!(err.contains("resolution_m = 0.03 does not divide the arena width"), "{err}");
    }

    #[test]
    fn contradictory_turbulence_settings_are_refused_with_the_fix() {
        let cs_alone = FieldParams { smagorinsky_cs: Some(0.1), ..FieldParams::default() };
        assert!(cs_alone.lattice(0.01, 5.0).unwrap_err().contains("add turbulence = \"smagorinsky\""));
        let trt = FieldParams { collision: Collision::Trt, ..les() };
        assert!(trt.lattice(0.01, 5.0).unwrap_err().contains("use collision = \"bgk\""));
        // The default 10 000 steps hold the 6000-step spin-up and four windows; 9000 do not.
        let short = FieldParams { max_steps: 9_000, ..les() };
        let err = short.control(300).validate().unwrap_err();
        assert!(err.contains("raise max_steps to at least 10000"), "{err}");
    }
}
