//! From physical set-up to lattice parameters, refusing combinations that would not be stable.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Collision {
    Bgk,
    Trt,
}

/// Largest lattice speed accepted: Mach = u·√3 ≈ 0.17, where compressibility errors stay ~1 %.
pub const MAX_LATTICE_SPEED: f64 = 0.1;

/// Largest Re per cell of the reference length (the grid Reynolds number u_lb/ν = Re/L). Above
/// it the shear layers at fan outlets and obstacle corners are under-resolved: env2 at 2 cm
/// (Re/L = 12.5, τ = 0.524) diverges at the south fan's outlet after ~500 steps, ramped or not,
/// while 1 cm (6.25) runs.
pub const MAX_CELL_REYNOLDS: f64 = 10.0;

impl Collision {
    /// Smallest relaxation time the model runs reliably at lattice speeds up to 0.1 (BGK
    /// loses stability first; TRT's free odd rate keeps it stable much closer to ½).
    pub fn min_tau(self) -> f64 {
        match self {
            Collision::Bgk => 0.55,
            Collision::Trt => 0.505,
        }
    }
}

/// Everything the kernel needs to relax: τ and the rates of the even and odd parts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LatticeParams {
    pub collision: Collision,
    /// Lattice speed of the reference (fastest) inlet or lid.
    pub u_lb: f64,
    pub re: f64,
    pub reference_length_cells: f64,
    /// Kinematic viscosity, lattice units.
    pub nu: f64,
    pub tau: f64,
    /// TRT magic parameter Λ = (τ⁺ − ½)(τ⁻ − ½); ignored by BGK.
    pub magic: f64,
    pub omega_plus: f64,
    pub omega_minus: f64,
}

impl LatticeParams {
    /// ν from Re = u_lb·L/ν, τ = 3ν + ½.
    pub fn new(collision: Collision, u_lb: f64, re: f64, reference_length_cells: f64, magic: f64) -> Result<LatticeParams, String> {
        if u_lb.is_nan() || u_lb <= 0.0 || u_lb > MAX_LATTICE_SPEED {
            return Err(format!("u_lb = {u_lb} must be in (0, {MAX_LATTICE_SPEED}] (lattice Mach ≤ 0.17); lower it"));
        }
        if !re.is_finite() || re <= 0.0 {
            return Err(format!("re = {re} must be a positive number"));
        }
        if reference_length_cells.is_nan() || reference_length_cells < 1.0 {
            return Err(format!("the reference length is {reference_length_cells} cells; it must span at least one cell"));
        }
        if !magic.is_finite() || magic <= 0.0 {
            return Err(format!("trt_magic = {magic} must be positive (3/16 = 0.1875 puts bounce-back walls exactly halfway)"));
        }
        let cell_re = re / reference_length_cells;
        if cell_re > MAX_CELL_REYNOLDS {
            return Err(format!(
                "Re {re} over L = {reference_length_cells:.1} cells is {cell_re:.1} per cell, above {MAX_CELL_REYNOLDS}: the flow is \
                 under-resolved and diverges; refine the grid to at least {:.0} cells across L, or lower Re",
                (re / MAX_CELL_REYNOLDS).ceil()
            ));
        }
        let nu = u_lb * reference_length_cells / re;
        let tau = 3.0 * nu + 0.5;
        if tau < collision.min_tau() {
            return Err(format!(
                "τ = {tau:.4} (Re {re}, u_lb {u_lb}, L = {reference_length_cells:.1} cells) is below {}, the stable limit for {:?}; \
                 refine the grid (more cells across L), lower Re, raise u_lb (≤ {MAX_LATTICE_SPEED}){}",
                collision.min_tau(),
                collision,
                if collision == Collision::Bgk { ", or use collision = \"trt\"" } else { "" }
            ));
        }
        let omega_plus = 1.0 / tau;
        let omega_minus = match collision {
            Collision::Bgk => omega_plus,
            Collision::Trt => 1.0 / (magic / (tau - 0.5) + 0.5),
        };
        Ok(LatticeParams { collision, u_lb, re, reference_length_cells, nu, tau, magic, omega_plus, omega_minus })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tau_follows_from_reynolds_number() {
        let p = LatticeParams::new(Collision::Trt, 0.1, 250.0, 40.0, 3.0 / 16.0).unwrap();
        assert!((p.nu - 0.016).abs() < 1e-12 && (p.tau - 0.548).abs() < 1e-12);
        // Λ = (τ⁺ − ½)(τ⁻ − ½) = 3/16.
        assert!(((p.tau - 0.5) * (1.0 / p.omega_minus - 0.5) - 0.1875).abs() < 1e-12);
    }

    #[test]
    fn unstable_or_compressible_set_ups_are_refused_with_a_fix() {
        let err = LatticeParams::new(Collision::Bgk, 0.1, 250.0, 40.0, 0.1875).unwrap_err();
        assert!(err.contains("below 0.55") && err.contains("collision = \"trt\""), "{err}");
        assert!(LatticeParams::new(Collision::Trt, 0.2, 100.0, 40.0, 0.1875).unwrap_err().contains("lower it"));
        let err = LatticeParams::new(Collision::Trt, 0.1, 250.0, 20.0, 0.1875).unwrap_err();
        assert!(err.contains("12.5 per cell") && err.contains("at least 25 cells across L"), "{err}");
    }
}
