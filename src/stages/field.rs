//! `field`: the wind field from the lattice-Boltzmann solver (SPEC §3).

use std::time::Instant;

use anyhow::{Result, anyhow};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::dag::{Stage, StageContext};
use crate::grid::OccupancyGrid;
use crate::lbm::from_scene::wind_problem;
use crate::lbm::{Collision, Control, LatticeParams, Solved, SolverChoice, solve_with};
use crate::scene::Scene;
use crate::wind::{FieldInfo, WindField};

/// `[field]` in a pipeline. Defaults follow SPEC §3, but for Re: the fan calibration's
/// ([`crate::scene::CALIBRATED_RE`]) rather than the original's 250.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FieldParams {
    /// Reynolds number of the lattice flow, u_lb · L / ν.
    pub re: f64,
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
    /// Relative L2 change of the window mean below which the field counts as converged.
    pub tolerance: f64,
    /// Backend: "auto" (a hardware GPU if there is one, else the CPU), "cpu" or "gpu".
    pub solver: SolverChoice,
}

impl Default for FieldParams {
    fn default() -> Self {
        let control = Control::default();
        FieldParams {
            re: crate::scene::CALIBRATED_RE,
            u_lb: 0.1,
            reference_length_m: 0.4,
            collision: Collision::Trt,
            trt_magic: 3.0 / 16.0,
            max_steps: control.max_steps,
            window_steps: control.window_steps,
            sample_every: control.sample_every,
            tolerance: control.tolerance,
            solver: SolverChoice::default(),
        }
    }
}

impl FieldParams {
    pub fn lattice(&self, resolution: f64) -> Result<LatticeParams, String> {
        LatticeParams::new(self.collision, self.u_lb, self.re, self.reference_length_m / resolution, self.trt_magic)
    }

    pub fn control(&self) -> Control {
        Control { max_steps: self.max_steps, window_steps: self.window_steps, sample_every: self.sample_every, tolerance: self.tolerance }
    }

    /// Everything checkable before a run, for a grid of this resolution.
    pub fn validate(&self, resolution: f64) -> Result<(), String> {
        self.lattice(resolution)?;
        self.control().validate()
    }
}

pub struct FieldStage {
    pub params: FieldParams,
}

impl Stage for FieldStage {
    fn name(&self) -> &'static str {
        "field"
    }

    fn version(&self) -> &'static str {
        "1.0.0"
    }

    fn inputs(&self) -> &'static [&'static str] {
        &["scene", "grid"]
    }

    fn params(&self) -> Value {
        serde_json::to_value(&self.params).expect("field parameters serialise")
    }

    fn run(&self, ctx: &StageContext) -> Result<()> {
        let scene: Scene = ctx.input("scene")?;
        let grid: OccupancyGrid = ctx.input("grid")?;
        ctx.write(&compute_field(&scene, &grid, &self.params, &|len, label| ctx.progress(len, label))?)
    }
}

/// Solves the scene's wind field. `progress(len, label)` makes a progress bar.
pub fn compute_field(
    scene: &Scene,
    grid: &OccupancyGrid,
    params: &FieldParams,
    progress: &dyn Fn(u64, &str) -> indicatif::ProgressBar,
) -> Result<WindField> {
    let started = Instant::now();
    let lattice = params.lattice(grid.resolution).map_err(|m| anyhow!("[field] {m}"))?;
    let problem = wind_problem(scene, grid, params.u_lb).map_err(|m| anyhow!("[field] {m}"))?;
    let cells = grid.nx * grid.ny;
    let solution = if scene.fans.is_empty() {
        tracing::warn!("field: scene {:?} has no fans; the wind field is still air", scene.name);
        None
    } else {
        let bar = progress(params.max_steps, "lattice steps");
        let solved = solve_with(params.solver, &problem.domain, &lattice, &params.control(), &|n| bar.inc(n)).map_err(|e| anyhow!("field: {e}"))?;
        bar.finish_and_clear();
        let solution = &solved.solution;
        if !solution.converged {
            tracing::warn!(
                "field: not converged after {} steps (window change {:.2e} > {:.0e}); the mean is over the last window",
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
    tracing::debug!("field: {steps} steps, residual {residual:.2e}, τ = {:.4}", lattice.tau);
    Ok(WindField {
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
        info: FieldInfo {
            solver: backend,
            lattice,
            metres_per_second_per_lattice: scale,
            steps,
            residual,
            converged,
            wall_s: started.elapsed().as_secs_f64(),
        },
    })
}
