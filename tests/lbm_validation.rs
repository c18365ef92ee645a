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
