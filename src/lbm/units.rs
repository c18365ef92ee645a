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
    /// Smagorinsky constant C_s of the subgrid model, or `None` for none (a resolved, laminar
    /// flow). With it, τ⁺ is local: τ₀ plus the eddy viscosity of the cell's own strain rate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub smagorinsky_cs: Option<f64>,
}

/// Smagorinsky constants accepted. The literature's lie in 0.1–0.2 (Lilly 1967 derives 0.17
/// for isotropic turbulence; shear flows want ~0.1, Deardorff 1970). The lower end is measured:
/// below 0.08 the plane jet of `validation::plane_jet_setup` at Re 10⁵ (τ₀ − ½ = 2.4e-5, u_lb
/// 0.1, 8-cell slot) diverges at the slot's corners within 2000 steps (0.065: step 1810, 0.05:
/// 1240), while 0.08 runs (tests/it/lbm_validation.rs). The upper end is a judgement, five times
/// the shear-flow value, that keeps a slip such as C_s = 1 out.
pub const SMAGORINSKY_CS_RANGE: (f64, f64) = (0.08, 0.5);

impl LatticeParams {
    /// ν from Re = u_lb·L/ν, τ = 3ν + ½. With a subgrid model (`smagorinsky_cs`) the per-cell
    /// Reynolds limit does not apply: the eddy viscosity resolves the shear layers instead, and
    /// the molecular τ only has to stay above ½.
    pub fn new(
        collision: Collision,
        u_lb: f64,
        re: f64,
        reference_length_cells: f64,
        magic: f64,
        smagorinsky_cs: Option<f64>,
    ) -> Result<LatticeParams, String> {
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
        if let Some(cs) = smagorinsky_cs {
            let (lo, hi) = SMAGORINSKY_CS_RANGE;
            if !(lo..=hi).contains(&cs) {
                return Err(format!(
                    "smagorinsky_cs = {cs} must be in [{lo}, {hi}]: below {lo} a jet at the fans' Reynolds number diverges at the \
                     outlet corners, above {hi} the model damps every eddy (0.1 is the usual value for shear flows)"
                ));
            }
            // TRT ties τ⁻ to τ⁺ through Λ = (τ⁺ − ½)(τ⁻ − ½): as the local τ⁺ nears ½ in calm
            // air, τ⁻ grows without bound and the odd moments stop relaxing. Measured with a TRT
            // variant of the subgrid sweep (τ⁻ from each cell's τ⁺), dropped for this reason: the
            // plane jet above with C_s 0.1 diverged at the slot corners by step 160; BGK runs.
            if collision == Collision::Trt {
                return Err("collision = \"trt\" with the Smagorinsky model diverges at fan outlets (its odd rate goes to 0 as τ⁺ nears ½); \
                            use collision = \"bgk\""
                    .into());
            }
        }
        let cell_re = re / reference_length_cells;
        if smagorinsky_cs.is_none() && cell_re > MAX_CELL_REYNOLDS {
            return Err(format!(
                "Re {re} over L = {reference_length_cells:.1} cells is {cell_re:.1} per cell, above {MAX_CELL_REYNOLDS}: the flow is \
                 under-resolved and diverges; refine the grid to at least {:.0} cells across L, or lower Re",
                (re / MAX_CELL_REYNOLDS).ceil()
            ));
        }
        let nu = u_lb * reference_length_cells / re;
        let tau = 3.0 * nu + 0.5;
        if smagorinsky_cs.is_none() && tau < collision.min_tau() {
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
        Ok(LatticeParams { collision, u_lb, re, reference_length_cells, nu, tau, magic, omega_plus, omega_minus, smagorinsky_cs })
    }
}

/// The Smagorinsky model in its lattice-Boltzmann form (Hou, Sterling, Chen & Doolen 1996,
/// "A lattice Boltzmann subgrid model for high Reynolds number flows", Fields Inst. Commun. 6):
/// the eddy viscosity ν_t = (C_s Δ)² |S̄| with |S̄| = √(2 S:S), and the strain rate read from
/// the cell's own non-equilibrium momentum flux Π, S = −3Π / (2ρτ) (lattice units, Δ = 1). As τ
/// appears on both sides, τ = τ₀ + 3ν_t is a quadratic with the closed-form root
/// τ = ½ (τ₀ + √(τ₀² + 18√2 C_s² |Π| / ρ)), |Π| = √(Π:Π): no extra pass, no neighbour. Both
/// parts relax at 1/τ (BGK; see [`LatticeParams::new`] for why not TRT).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Subgrid {
    pub tau0: f32,
    /// 18√2 C_s².
    pub strain_coefficient: f32,
}

impl Subgrid {
    pub fn of(params: &LatticeParams) -> Option<Subgrid> {
        params.smagorinsky_cs.map(|cs| Subgrid { tau0: params.tau as f32, strain_coefficient: (18.0 * std::f64::consts::SQRT_2 * cs * cs) as f32 })
    }

    /// The relaxation rate 1/τ of a cell whose momentum-flux norm over density is
    /// `flux_per_rho` = |Π|/ρ, with its τ₀ raised by `extra_tau0` (an absorbing layer).
    #[inline(always)]
    pub fn rate(&self, flux_per_rho: f32, extra_tau0: f32) -> f32 {
        let t0 = self.tau0 + extra_tau0;
        // max(): a stray negative ρ in a non-fluid node (masked afterwards) must not make NaN.
        2.0 / (t0 + (t0 * t0 + self.strain_coefficient * flux_per_rho).max(t0 * t0).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tau_follows_from_reynolds_number() {
        let p = LatticeParams::new(Collision::Trt, 0.1, 250.0, 40.0, 3.0 / 16.0, None).unwrap();
        assert!((p.nu - 0.016).abs() < 1e-12 && (p.tau - 0.548).abs() < 1e-12);
        // Λ = (τ⁺ − ½)(τ⁻ − ½) = 3/16.
        assert!(((p.tau - 0.5) * (1.0 / p.omega_minus - 0.5) - 0.1875).abs() < 1e-12);
    }

    #[test]
    fn the_subgrid_root_solves_its_quadratic_and_vanishes_without_strain() {
        let p = LatticeParams::new(Collision::Bgk, 0.1, 1e5, 30.0, 3.0 / 16.0, Some(0.1)).unwrap();
        let s = Subgrid::of(&p).unwrap();
        // No strain: the molecular rate.
        assert!((s.rate(0.0, 0.0) as f64 - p.omega_plus).abs() < 1e-6, "{} vs {p:?}", s.rate(0.0, 0.0));
        // τ = τ₀ + 3ν_t with ν_t = C_s² |S̄|, |S̄| = √2 · 3|Π| / (2ρτ).
        let flux = 0.01f32;
        let tau = 1.0 / s.rate(flux, 0.0) as f64;
        let strain = std::f64::consts::SQRT_2 * 3.0 * flux as f64 / (2.0 * tau);
        assert!((tau - (p.tau + 3.0 * 0.01 * strain)).abs() < 1e-6, "τ = {tau}");
        // The per-cell Re limit is lifted (Re 10⁵ on 30 cells), the model's own limits hold.
        let refused = |collision, cs| LatticeParams::new(collision, 0.1, 1e5, 30.0, 3.0 / 16.0, Some(cs)).unwrap_err();
        assert!(refused(Collision::Bgk, 0.05).contains("smagorinsky_cs = 0.05 must be in [0.08, 0.5]"));
        assert!(refused(Collision::Trt, 0.1).contains("use collision = \"bgk\""));
    }

    #[test]
    fn unstable_or_compressible_set_ups_are_refused_with_a_fix() {
        let err = LatticeParams::new(Collision::Bgk, 0.1, 250.0, 40.0, 0.1875, None).unwrap_err();
        assert!(err.contains("below 0.55") && err.contains("collision = \"trt\""), "{err}");
        assert!(LatticeParams::new(Collision::Trt, 0.2, 100.0, 40.0, 0.1875, None).unwrap_err().contains("lower it"));
        let err = LatticeParams::new(Collision::Trt, 0.1, 250.0, 20.0, 0.1875, None).unwrap_err();
        assert!(err.contains("12.5 per cell") && err.contains("at least 25 cells across L"), "{err}");
    }
}
