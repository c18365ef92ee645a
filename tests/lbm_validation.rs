//! The D2Q9 solver against analytic solutions and published benchmark tables.

use wespr::lbm::kernel::Lattice;
use wespr::lbm::{Collision, Domain, Edge, LatticeParams};

/// Body-force-driven channel, periodic along x, halfway bounce-back walls at y = 0 and y = H:
/// returns the max error against u(y) = F/(2ρν)·y·(H − y), relative to the peak speed. The
/// cross-channel velocity is checked to be ~0 (a staggered f32-noise mode of ~1e-4 u_max is
/// the floor there).
fn poiseuille_error(collision: Collision, tau: f64) -> f64 {
    let (nx, ny) = (4, 24);
    let h = ny as f64;
    let nu = (tau - 0.5) / 3.0;
    let u_max = 0.05;
    let force = 8.0 * nu * u_max / (h * h);
    // Re only sets ν here: pick it so that τ comes out as asked (L = H, U = u_max).
    let params = LatticeParams::new(collision, u_max, u_max * h / nu, h, 3.0 / 16.0).unwrap();
    assert!((params.tau - tau).abs() < 1e-12);
    let mut domain = Domain::new(nx, ny, [Edge::Periodic, Edge::Periodic, Edge::STILL_WALL, Edge::STILL_WALL]);
    domain.force = [force as f32, 0.0];
    let mut lattice = Lattice::new(&domain, &params);
    let steps = (12.0 * h * h / nu) as usize;
    for _ in 0..steps {
        lattice.step();
    }
    (0..ny)
        .map(|j| {
            let y = j as f64 + 0.5;
            // F is a force density, so the steady profile scales with 1/ρ (ρ drifts ~1e-5 in f32).
            let (rho, ux, uy) = lattice.macroscopic(1, j);
            let exact = force / (2.0 * nu * rho as f64) * y * (h - y);
            assert!((uy as f64).abs() < 1e-4 * u_max, "cross-channel velocity {uy} at row {j}");
            (ux as f64 - exact).abs() / u_max
        })
        .fold(0.0, f64::max)
}

#[test]
fn poiseuille_trt_with_magic_three_sixteenths_is_exact_at_any_tau() {
    for tau in [0.6, 0.933, 1.5] {
        let err = poiseuille_error(Collision::Trt, tau);
        eprintln!("Poiseuille TRT Λ=3/16 τ={tau}: max error {err:.2e} of u_max");
        // The f32 floor (~1e-5 of u_max, set by round-off in the slow diffusive relaxation);
        // BGK's wall slip away from its magic τ is 30–200× larger.
        assert!(err < 1e-4, "TRT at τ = {tau}: {err:.2e}");
    }
}

#[test]
fn poiseuille_bgk_is_exact_only_where_its_magic_parameter_is_three_sixteenths() {
    // BGK is TRT with Λ = (τ − ½)²: 3/16 at τ = ½ + √3/4 ≈ 0.933, so exact there.
    let exact_tau = 0.5 + 3f64.sqrt() / 4.0;
    let errors: Vec<(f64, f64)> = [0.6, exact_tau, 1.5].into_iter().map(|tau| (tau, poiseuille_error(Collision::Bgk, tau))).collect();
    for (tau, err) in &errors {
        eprintln!("Poiseuille BGK τ={tau:.3}: max error {err:.2e} of u_max");
    }
    assert!(errors[1].1 < 1e-4, "BGK at τ = {exact_tau}: {:.2e}", errors[1].1);
    assert!(errors[0].1 > 1e-3 && errors[2].1 > 5e-3, "BGK away from τ ≈ 0.933 has a wall-slip error: {errors:?}");
}

/// Ghia, Ghia & Shin (1982), J. Comput. Phys. 48:387–411, Table I: u/U along the vertical
/// centreline x = ½ of the lid-driven cavity; columns y, Re 100, Re 400 (interior points).
const GHIA_U: [(f64, f64, f64); 15] = [
    (0.9766, 0.84123, 0.75837),
    (0.9688, 0.78871, 0.68439),
    (0.9609, 0.73722, 0.61756),
    (0.9531, 0.68717, 0.55892),
    (0.8516, 0.23151, 0.29093),
    (0.7344, 0.00332, 0.16256),
    (0.6172, -0.13641, 0.02135),
    (0.5000, -0.20581, -0.11477),
    (0.4531, -0.21090, -0.17119),
    (0.2813, -0.15662, -0.32726),
    (0.1719, -0.10150, -0.24299),
    (0.1016, -0.06434, -0.14612),
    (0.0703, -0.04775, -0.10338),
    (0.0625, -0.04192, -0.09266),
    (0.0547, -0.03717, -0.08186),
];

/// Same source, Table II: v/U along the horizontal centreline y = ½; columns x, Re 100, Re 400.
const GHIA_V: [(f64, f64, f64); 15] = [
    (0.9688, -0.05906, -0.12146),
    (0.9609, -0.07391, -0.15663),
    (0.9531, -0.08864, -0.19254),
    (0.9453, -0.10313, -0.22847),
    (0.9063, -0.16914, -0.23827),
    (0.8594, -0.22445, -0.44993),
    (0.8047, -0.24533, -0.38598),
    (0.5000, 0.05454, 0.05186),
    (0.2344, 0.17527, 0.30174),
    (0.2266, 0.17507, 0.30203),
    (0.1563, 0.16077, 0.28124),
    (0.0938, 0.12317, 0.22965),
    (0.0781, 0.10890, 0.20920),
    (0.0703, 0.10091, 0.19713),
    (0.0625, 0.09233, 0.18360),
];

/// Table II gives v = −0.23827 at x = 0.9063 for Re 400, between −0.22847 (x = 0.9453) and
/// −0.44993 (x = 0.8594): not monotone where the profile is, and off every later solution
/// (≈ −0.38 there, ours −0.386). We treat it as a misprint and leave it out of the RMS.
const GHIA_V_RE400_SUSPECT_X: f64 = 0.9063;

/// Linear interpolation of `values` at cell centres (k + ½)/n, with `at_0`/`at_1` on the
/// halfway walls at 0 and 1.
fn profile_at(values: &[f64], at_0: f64, at_1: f64, s: f64) -> f64 {
    let n = values.len();
    let mut xs = vec![0.0];
    let mut ys = vec![at_0];
    for (k, v) in values.iter().enumerate() {
        xs.push((k as f64 + 0.5) / n as f64);
        ys.push(*v);
    }
    xs.push(1.0);
    ys.push(at_1);
    let k = xs.windows(2).position(|w| s >= w[0] && s <= w[1]).expect("inside [0, 1]");
    let t = (s - xs[k]) / (xs[k + 1] - xs[k]);
    ys[k] + t * (ys[k + 1] - ys[k])
}

/// RMS deviation from Ghia's centreline profiles, in units of the lid speed: (u error, v error).
fn cavity_errors(re: f64, n: usize) -> (f64, f64) {
    use wespr::lbm::{Control, solve};
    let u_lid = 0.1;
    let params = LatticeParams::new(Collision::Trt, u_lid, re, n as f64, 3.0 / 16.0).unwrap();
    let domain = Domain::new(n, n, [Edge::STILL_WALL, Edge::STILL_WALL, Edge::STILL_WALL, Edge::Wall { ux: u_lid as f32, uy: 0.0 }]);
    let control = Control { max_steps: 200_000, window_steps: 2_000, sample_every: 20, tolerance: 1e-5 };
    let sol = solve(&domain, &params, &control, &|_| ()).unwrap();
    assert!(sol.converged, "cavity Re {re} did not converge: residual {}", sol.residual);
    let at = |field: &[f32], i: usize, j: usize| field[j * n + i] as f64 / u_lid;
    // The centrelines fall between cells n/2 − 1 and n/2: average the two.
    let u_centre: Vec<f64> = (0..n).map(|j| 0.5 * (at(&sol.mean_ux, n / 2 - 1, j) + at(&sol.mean_ux, n / 2, j))).collect();
    let v_centre: Vec<f64> = (0..n).map(|i| 0.5 * (at(&sol.mean_uy, i, n / 2 - 1) + at(&sol.mean_uy, i, n / 2))).collect();
    let column = |row: &(f64, f64, f64)| if re == 100.0 { row.1 } else { row.2 };
    let rms = |table: &[(f64, f64, f64)], profile: &[f64], at_1: f64| {
        let rows: Vec<_> = table.iter().filter(|r| !(re == 400.0 && r.0 == GHIA_V_RE400_SUSPECT_X && table == GHIA_V)).collect();
        let sq: f64 = rows.iter().map(|r| (profile_at(profile, 0.0, at_1, r.0) - column(r)).powi(2)).sum();
        (sq / rows.len() as f64).sqrt()
    };
    let errors = (rms(&GHIA_U, &u_centre, 1.0), rms(&GHIA_V, &v_centre, 0.0));
    eprintln!("cavity Re {re} at {n}²: {} steps, RMS error u {:.4}, v {:.4} of U_lid", sol.steps, errors.0, errors.1);
    errors
}

#[test]
fn lid_driven_cavity_matches_ghia_at_re_100() {
    let (u, v) = cavity_errors(100.0, 96);
    assert!(u < 0.02 && v < 0.02, "Re 100: u {u:.4}, v {v:.4}");
}

#[test]
fn lid_driven_cavity_matches_ghia_at_re_400() {
    let (u, v) = cavity_errors(400.0, 128);
    assert!(u < 0.02 && v < 0.02, "Re 400: u {u:.4}, v {v:.4}");
}
