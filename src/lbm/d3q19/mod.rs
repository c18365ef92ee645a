//! The D3Q19 lattice-Boltzmann solver: the room in three dimensions. The same discipline as
//! the D2Q9 solver (`super::kernel`): one lattice streamed in place by the AA pattern,
//! populations stored shifted by their weights, TRT or BGK with the Smagorinsky subgrid model
//! ([`super::units::Subgrid`]), a ghost layer that carries the domain's faces, sparse boundary
//! passes over precomputed lists, threads in lockstep over bands of rows, and the same window
//! statistics and convergence rules ([`super::solver::Control`]).
//!
//! The velocity set (Qian, d'Humières & Lallemand 1992, Europhys. Lett. 17:479): the rest
//! velocity (weight 1/3), six axis velocities (1/18) and twelve face diagonals (1/36). Opposite
//! directions are neighbours, q and q + 1 for odd q.

pub mod cube;
pub mod domain;
pub mod fan;
pub mod from_scene;
pub mod kernel;
pub mod reference;
pub mod round_jet;
pub mod solver;
pub mod storage;
pub mod validation;

pub use domain::{Domain3, Face, Node3};
pub use solver::{Solution3, solve3};
pub use storage::Storage;

/// Lattice velocities (x, y, z); z is up.
pub const C: [[i32; 3]; 19] = [
    [0, 0, 0],
    [1, 0, 0],
    [-1, 0, 0],
    [0, 1, 0],
    [0, -1, 0],
    [0, 0, 1],
    [0, 0, -1],
    [1, 1, 0],
    [-1, -1, 0],
    [1, -1, 0],
    [-1, 1, 0],
    [1, 0, 1],
    [-1, 0, -1],
    [1, 0, -1],
    [-1, 0, 1],
    [0, 1, 1],
    [0, -1, -1],
    [0, 1, -1],
    [0, -1, 1],
];

const W0: f32 = 1.0 / 3.0;
const W1: f32 = 1.0 / 18.0;
const W2: f32 = 1.0 / 36.0;

pub const W: [f32; 19] = [W0, W1, W1, W1, W1, W1, W1, W2, W2, W2, W2, W2, W2, W2, W2, W2, W2, W2, W2];

pub const OPPOSITE: [usize; 19] = [0, 2, 1, 4, 3, 6, 5, 8, 7, 10, 9, 12, 11, 14, 13, 16, 15, 18, 17];

/// Second-order equilibrium of direction `q` at `rho` and `u`, minus the weight `W[q]` (the
/// shifted storage of `super::super::lattice`).
#[inline(always)]
pub fn shifted_equilibrium(q: usize, rho: f32, u: [f32; 3]) -> f32 {
    let c = C[q];
    let cu = c[0] as f32 * u[0] + c[1] as f32 * u[1] + c[2] as f32 * u[2];
    let usq = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
    W[q] * ((rho - 1.0) + rho * (3.0 * cu + 4.5 * cu * cu - 1.5 * usq))
}

/// Density and velocity of a set of shifted populations.
#[inline(always)]
pub fn moments(h: &[f32; 19]) -> (f32, [f32; 3]) {
    let rho = 1.0 + h.iter().sum::<f32>();
    let mut j = [0.0f32; 3];
    for (q, c) in C.iter().enumerate() {
        for d in 0..3 {
            j[d] += c[d] as f32 * h[q];
        }
    }
    (rho, j.map(|v| v / rho))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_velocity_set_is_isotropic_to_second_order() {
        assert!((W.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        for q in 0..19 {
            assert_eq!(C[OPPOSITE[q]], C[q].map(|c| -c), "direction {q}");
        }
        // Σ w c_a c_b = δ_ab / 3; Σ w c_a = 0.
        for a in 0..3 {
            assert!(W.iter().zip(&C).map(|(w, c)| w * c[a] as f32).sum::<f32>().abs() < 1e-7);
            for b in 0..3 {
                let m: f32 = W.iter().zip(&C).map(|(w, c)| w * (c[a] * c[b]) as f32).sum();
                assert!((m - if a == b { 1.0 / 3.0 } else { 0.0 }).abs() < 1e-7, "({a}, {b}): {m}");
            }
        }
        let (rho, u) = (1.02, [0.05, -0.03, 0.02]);
        let h: [f32; 19] = std::array::from_fn(|q| shifted_equilibrium(q, rho, u));
        let (r, v) = moments(&h);
        assert!((r - rho).abs() < 1e-6 && (0..3).all(|d| (v[d] - u[d]).abs() < 1e-6), "{r} {v:?}");
    }
}
