//! The D2Q9 solver against analytic solutions and published benchmark tables (the reference
//! values live beside the cases in `wespr::lbm::validation`, each with its source).

use wespr::lbm::Collision;
use wespr::lbm::validation::{CaseResult, cavity, cylinder, poiseuille};

fn measured(result: &CaseResult, quantity: &str) -> f64 {
    result.checks.iter().find(|c| c.quantity == quantity).unwrap_or_else(|| panic!("{} has no {quantity}", result.name)).measured
}

fn within(result: &CaseResult, quantity: &str, relative: f64) -> bool {
    let check = result.checks.iter().find(|c| c.quantity == quantity).unwrap();
    let (lo, hi) = check.reference.expect("a reference value");
    eprintln!("{}: {quantity} = {:.4} (reference {lo}–{hi})", result.name, check.measured);
    check.measured >= lo * (1.0 - relative) && check.measured <= hi * (1.0 + relative)
}

#[test]
fn poiseuille_trt_with_magic_three_sixteenths_is_exact_at_any_tau() {
    for tau in [0.6, 0.933, 1.5] {
        let r = poiseuille(Collision::Trt, tau, 24, None).unwrap();
        let (u, v) = (measured(&r, "max |u − u_exact| / u_max"), measured(&r, "max |v| / u_max"));
        eprintln!("Poiseuille TRT Λ=3/16 τ={tau}: max error {u:.2e} of u_max, |v| {v:.2e}");
        // The f32 floor (≤ 5e-5 of u_max, round-off in the slow diffusive relaxation); BGK's
        // wall slip away from its magic τ is 30–200× larger.
        assert!(u < 1e-4 && v < 1e-4, "TRT at τ = {tau}: {u:.2e}, {v:.2e}");
    }
}

#[test]
fn poiseuille_bgk_is_exact_only_where_its_magic_parameter_is_three_sixteenths() {
    // BGK is TRT with Λ = (τ − ½)²: 3/16 at τ = ½ + √3/4 ≈ 0.933, so exact there only.
    let exact_tau = 0.5 + 3f64.sqrt() / 4.0;
    let error = |tau| measured(&poiseuille(Collision::Bgk, tau, 24, None).unwrap(), "max |u − u_exact| / u_max");
    let (low, magic, high) = (error(0.6), error(exact_tau), error(1.5));
    eprintln!("Poiseuille BGK max error of u_max: τ=0.6 {low:.2e}, τ={exact_tau:.3} {magic:.2e}, τ=1.5 {high:.2e}");
    assert!(magic < 1e-4, "BGK at τ = {exact_tau}: {magic:.2e}");
    assert!(low > 1e-3 && high > 5e-3, "BGK away from τ ≈ 0.933 has a wall-slip error: {low:.2e}, {high:.2e}");
}

fn assert_cavity(re: f64, n: usize) {
    let r = cavity(re, n, 200_000, None).unwrap();
    assert!(r.solution.converged, "cavity Re {re} did not converge: residual {}", r.solution.residual);
    let (u, v) = (measured(&r, "RMS u error on x = ½ / U_lid"), measured(&r, "RMS v error on y = ½ / U_lid"));
    eprintln!("cavity Re {re} at {n}²: {} steps, RMS error u {u:.4}, v {v:.4} of U_lid", r.solution.steps);
    assert!(u < 0.02 && v < 0.02, "Re {re}: u {u:.4}, v {v:.4}");
}

#[test]
fn lid_driven_cavity_matches_ghia_at_re_100() {
    assert_cavity(100.0, 96);
}

#[test]
fn lid_driven_cavity_matches_ghia_at_re_400() {
    assert_cavity(400.0, 128);
}

#[test]
fn steady_cylinder_drag_matches_schaefer_turek_at_re_20() {
    let r = cylinder(20.0, 20, 100_000, None).unwrap();
    // A staircase cylinder of 20 cells: drag within 2 % of the benchmark band.
    assert!(within(&r, "C_D", 0.02));
}
