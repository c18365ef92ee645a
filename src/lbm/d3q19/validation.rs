//! The 3-D kernel against analytic solutions: the decay of a Taylor–Green vortex at low
//! Reynolds number, and Poiseuille flow through a square duct. `wespr validate` runs them, and
//! `tests/it` holds their tolerances.

use std::f64::consts::PI;

use super::domain::{Domain3, Face};
use super::kernel::Lattice3;
use super::storage::Storage;
use crate::lbm::units::{Collision, LatticeParams};

/// A Taylor–Green vortex's measured kinetic-energy decay rate against the Stokes rate.
#[derive(Debug, Clone, PartialEq)]
pub struct TaylorGreen {
    pub cells: usize,
    /// U/(ν k): the nonlinear transfer out of the initial mode is of second order in it.
    pub reynolds: f64,
    /// Per step, from the energies at two times.
    pub measured_rate: f64,
    pub analytic_rate: f64,
}

impl TaylorGreen {
    pub fn relative_error(&self) -> f64 {
        (self.measured_rate - self.analytic_rate).abs() / self.analytic_rate
    }
}

/// The vortex u = U sin kx cos ky cos kz, v = −U cos kx sin ky cos kz, w = 0 (Taylor & Green
/// 1937, Proc. R. Soc. A 158:499) in a periodic box of `n`³ cells, k = 2π/n. Every Fourier mode
/// of it has |k|² = 3k², so in the Stokes limit the velocity decays as e^(−3νk²t) and the
/// kinetic energy as e^(−6νk²t); at Re = U/(νk) = 0.5 the nonlinear correction is of order
/// Re² / 100 (the transfer into the 2k modes, Brachet et al. 1983, J. Fluid Mech. 130:411,
/// §3), below the lattice's own O((k Δx)²) viscosity error.
pub fn taylor_green(n: usize, storage: Storage) -> TaylorGreen {
    let (u0, reynolds) = (0.01, 0.5);
    let k = 2.0 * PI / n as f64;
    let params = LatticeParams::new(Collision::Trt, u0, reynolds, 1.0 / k, 3.0 / 16.0, None).expect("the vortex's lattice is stable");
    let domain = Domain3 { storage, ..Domain3::new(n, n, n, [Face::Periodic; 6]) };
    let mut lattice = Lattice3::new(&domain, &params);
    lattice.initialise(|i, j, l| {
        let (x, y, z) = ((i as f64 + 0.5) * k, (j as f64 + 0.5) * k, (l as f64 + 0.5) * k);
        (1.0, [(u0 * x.sin() * y.cos() * z.cos()) as f32, (-u0 * x.cos() * y.sin() * z.cos()) as f32, 0.0])
    });
    let energy = |lattice: &Lattice3| {
        let mut e = 0.0f64;
        for (i, j, l) in (0..n).flat_map(|i| (0..n).flat_map(move |j| (0..n).map(move |l| (i, j, l)))) {
            let (rho, u) = lattice.macroscopic(i, j, l);
            e += 0.5 * rho as f64 * u.iter().map(|&v| (v as f64).powi(2)).sum::<f64>();
        }
        e
    };
    // The first steps carry the initial state's pressure transient (it starts at uniform
    // density); measure after it.
    let (t1, t2) = (20u64, 20 + (0.5 / (6.0 * params.nu * k * k)).round() as u64 * 2);
    lattice.advance(t1);
    let e1 = energy(&lattice);
    lattice.advance(t2 - t1);
    let e2 = energy(&lattice);
    TaylorGreen { cells: n, reynolds, measured_rate: (e1 / e2).ln() / (t2 - t1) as f64, analytic_rate: 6.0 * params.nu * k * k }
}

/// Fully developed flow through a square duct against its series solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Duct {
    pub cells: usize,
    /// Relative L2 error of the axial velocity over the section.
    pub l2_error: f64,
    /// The centreline velocity, measured and analytic (lattice units).
    pub centre: f64,
    pub analytic_centre: f64,
}

/// Axial velocity at (y, z) of a duct |y| ≤ a, |z| ≤ a driven by a pressure gradient G
/// (force per volume) at viscosity μ: the Fourier series of White, Viscous Fluid Flow (3rd ed.
/// 2006, eq. 3-48), summed to 60 odd terms (each falls as 1/i³).
pub fn duct_velocity(y: f64, z: f64, a: f64, g: f64, mu: f64) -> f64 {
    let mut sum = 0.0;
    for m in 0..60 {
        let i = (2 * m + 1) as f64;
        let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
        let c = i * PI / (2.0 * a);
        sum += sign * (1.0 - (c * z).cosh() / (c * a).cosh()) * (c * y).cos() / i.powi(3);
    }
    16.0 * a * a * g / (mu * PI.powi(3)) * sum
}

/// A duct `n` × `n` cells across (walls halfway outside the outermost cells, TRT with
/// Λ = 3/16, which puts them exactly there for this flow: Ginzburg & d'Humières 2003, Phys.
/// Rev. E 68:066614), one periodic cell long, driven by a uniform body force to a centreline
/// speed of 0.05, stepped until steady.
pub fn square_duct(n: usize, storage: Storage) -> Duct {
    let (nu, centre_target) = (1.0 / 6.0, 0.05);
    let a = n as f64 / 2.0;
    let g = centre_target / duct_velocity(0.0, 0.0, a, 1.0, nu);
    let params = LatticeParams::new(Collision::Trt, centre_target, centre_target * n as f64 / nu, n as f64, 3.0 / 16.0, None)
        .expect("the duct's lattice is stable");
    let faces = [Face::Periodic, Face::Periodic, Face::STILL_WALL, Face::STILL_WALL, Face::STILL_WALL, Face::STILL_WALL];
    let mut domain = Domain3::new(1, n, n, faces);
    domain.force = [g as f32, 0.0, 0.0];
    domain.storage = storage;
    let mut lattice = Lattice3::new(&domain, &params);
    // Ten viscous times a²/ν: the slowest mode has decayed by e^(−10·π²/2).
    lattice.advance(((10.0 * a * a / nu) as u64).next_multiple_of(2));
    let (mut error, mut norm) = (0.0f64, 0.0f64);
    let mut centre = 0.0;
    for (j, k) in (0..n).flat_map(|j| (0..n).map(move |k| (j, k))) {
        let (y, z) = (j as f64 + 0.5 - a, k as f64 + 0.5 - a);
        let exact = duct_velocity(y, z, a, g, nu);
        let u = lattice.macroscopic(0, j, k).1[0] as f64;
        error += (u - exact).powi(2);
        norm += exact * exact;
        if j == n / 2 && k == n / 2 {
            centre = u;
        }
    }
    Duct { cells: n, l2_error: (error / norm).sqrt(), centre, analytic_centre: duct_velocity(0.5, 0.5, a, g, nu) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_series_gives_the_known_centreline_factor() {
        // u_max = 0.2947 G a² / μ for a square duct (White 2006, Table 3-2's 4a² column / 4).
        let u = duct_velocity(0.0, 0.0, 1.0, 1.0, 1.0);
        assert!((u - 0.2947).abs() < 1e-4, "{u}");
        assert!(duct_velocity(1.0, 0.3, 1.0, 1.0, 1.0).abs() < 1e-9);
    }

    #[test]
    fn the_kernel_matches_the_duct_and_the_vortex() {
        let duct = square_duct(16, Storage::F32);
        eprintln!("{duct:?}");
        assert!(duct.l2_error < 0.01, "{duct:?}");
        let vortex = taylor_green(24, Storage::F32);
        eprintln!("{vortex:?} {}", vortex.relative_error());
        assert!(vortex.relative_error() < 0.02, "{vortex:?}");
    }
}
