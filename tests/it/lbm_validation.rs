//! The D2Q9 solver against analytic solutions and published benchmark tables (the reference
//! values live beside the cases in `wespr::lbm::validation`, each with its source).

use wespr::lbm::inlet_turbulence::InletTurbulence;
use wespr::lbm::validation::PLANE_JET_U;
use wespr::lbm::validation::{CaseResult, cavity, cylinder, plane_jet_setup, poiseuille, square_cylinder};
use wespr::lbm::{Collision, Control, Domain, SolveError, SolverChoice, solve, solve_with};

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

// The Smagorinsky subgrid model (`[field] turbulence = "smagorinsky"`): what it does to
// laminar flows, shedding behind a bluff body, its stability floor, determinism, and the
// unsteady statistics.

const CS: f64 = 0.1;

#[test]
fn in_laminar_channel_flow_the_eddy_viscosity_stays_below_its_first_order_bound() {
    // BGK at τ = 0.933 is exact without the model (Λ = 3/16). The model adds ν_t = C_s² |S̄|,
    // at most C_s² · √2 · 4 u_max / H at the walls, so the profile moves by at most about
    // ν_t / ν of u_max: 0.01 · √2 · 4 · 0.05 / 24 / 0.1443 = 8.2e-4.
    let tau = 0.5 + 3f64.sqrt() / 4.0;
    let nu = (tau - 0.5) / 3.0;
    let bound = CS * CS * std::f64::consts::SQRT_2 * 4.0 * 0.05 / 24.0 / nu;
    let error = measured(&poiseuille(Collision::Bgk, tau, 24, Some(CS)).unwrap(), "max |u − u_exact| / u_max");
    eprintln!("Poiseuille BGK τ = {tau:.3} with C_s {CS}: max error {error:.2e} of u_max (bound {bound:.2e})");
    assert!(error > 1e-5 && error < bound, "{error:.2e}");
}

#[test]
fn the_steady_cylinder_keeps_its_drag_band_with_the_model_on() {
    let r = cylinder(20.0, 20, 100_000, Some(CS)).unwrap();
    // The laminar test's band: within 2 % of the benchmark's.
    assert!(within(&r, "C_D", 0.02));
}

#[test]
fn a_square_cylinder_sheds_near_okajimas_strouhal_number() {
    // Okajima (1982) measured St ≈ 0.13–0.15 at Re 150–1000. A 2-D lattice of 10 cells per side
    // gives 0.156 (Re 1000) – 0.161 (Re 150) (`wespr validate square-cylinder`): 2-D
    // simulations shed faster than the 3-D wake, so the band is widened by 10 % here.
    let r = square_cylinder(1000.0, 10, 30_000, Some(CS)).unwrap();
    assert!(within(&r, "Strouhal f·D/U", 0.1));
}

#[test]
fn a_turbulent_jet_is_the_same_on_one_thread_and_on_several() {
    let mut setup = plane_jet_setup(3e4, 4, 2_000, Some(CS)).unwrap();
    setup.control = Control { window_steps: 500, spin_up_steps: Some(0), ..setup.control };
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| solve(&setup.domain, &setup.params, &setup.control, &|_| ()).unwrap())
    };
    let (one, several) = (run(1), run(3));
    let rms = one.rms.iter().fold(0.0f32, |a, &b| a.max(b));
    eprintln!("plane jet, slot 4, 2000 steps: max RMS {rms:.4} (lattice), residual {:.3}", one.residual);
    // Turbulent by now (shear-layer eddies), and bit for bit the same.
    assert!(rms > 0.005, "max RMS {rms}");
    assert_eq!(one, several);
}

#[test]
fn a_fluctuating_inlet_puts_its_intensity_into_the_jet_deterministically() {
    // Outlet gusts of intensity I per component add 2(I·U)² to the fluctuation energy beside
    // the slot; the run is bit for bit the same on any thread count. Measured on a laminar jet
    // (Re 40 over the slot), whose own fluctuation there is nil: on the turbulent one (Re 3·10⁴
    // with the subgrid model) the jet's own oscillation at the slot is as large as the gusts'
    // share, and which realisation a run gets depends on f32 rounding — one reordering of the
    // kernel's arithmetic moved the estimate from 0.76 to 0.32 of the gusts' energy.
    let mut setup = plane_jet_setup(40.0, 4, 6_000, None).unwrap();
    setup.control = Control { window_steps: 500, spin_up_steps: Some(500), tolerance: 1e-9, ..setup.control };
    let steady = solve(&setup.domain, &setup.params, &setup.control, &|_| ()).unwrap();
    let intensity = 0.1;
    setup.domain.inlet_turbulence = Some(InletTurbulence { intensity, time_scale_steps: 100.0, seed: 3 });
    let run = |domain: &Domain, threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| solve(domain, &setup.params, &setup.control, &|_| ()).unwrap())
    };
    let gusty = run(&setup.domain, 1);
    let (nx, ny) = (setup.domain.nx, setup.domain.ny);
    // The 4 cells beside the slot.
    let slot: Vec<usize> = (ny / 2 - 2..ny / 2 + 2).map(|j| j * nx).collect();
    let over_slot = |values: &[f32], f: fn(f64) -> f64| slot.iter().map(|&k| f(values[k] as f64)).sum::<f64>() / slot.len() as f64;
    let (base, rms) = (over_slot(&steady.rms, |r| r * r).sqrt(), over_slot(&gusty.rms, |r| r * r).sqrt());
    let passed = (rms * rms - base * base) / (2.0 * (intensity * PLANE_JET_U).powi(2));
    let (steady_mean, gusty_mean) = (over_slot(&steady.mean_ux, |u| u), over_slot(&gusty.mean_ux, |u| u));
    eprintln!(
        "beside the slot: RMS {base:.5} steady, {rms:.5} with gusts (lattice): {passed:.2} of the gusts' energy; mean {steady_mean:.5} → {gusty_mean:.5}"
    );
    // An equilibrium inlet sets the populations it sends, not the velocity of the node beside
    // it, which lags it by some steps: it passes the mean whole (checked) and slow gusts
    // nearly whole, faster ones in part (0.76 of the energy at T = 100 steps, 0.52 at 20, when
    // measured). 5500 steps hold 55 time scales, so the sample energy is known to ~20 %.
    assert!((gusty_mean / steady_mean - 1.0).abs() < 0.01, "mean {steady_mean} without gusts, {gusty_mean} with");
    assert!(passed > 0.5 && passed < 1.2, "{passed} of the gusts' energy reached the jet");
    assert_eq!(gusty, run(&setup.domain, 3));
    // Another seed, other gusts.
    let mut reseeded = setup.domain.clone();
    reseeded.inlet_turbulence = Some(InletTurbulence { intensity, time_scale_steps: 100.0, seed: 4 });
    assert_ne!(gusty.mean_ux, run(&reseeded, 1).mean_ux);
    // Only the CPU backend fluctuates its inlets; "auto" falls back to it, "gpu" says why.
    let err = solve_with(SolverChoice::Gpu, &setup.domain, &setup.params, &setup.control, &|_| ()).unwrap_err();
    assert!(err.to_string().contains("CPU backend only"), "{err}");
}

#[test]
fn unsteady_statistics_pool_the_windows_after_the_spin_up() {
    // A turbulent jet's mean from batch means: the standard error falls as windows are added,
    // and the run stops once it is under the tolerance (or at max_steps, saying it did not).
    let mut setup = plane_jet_setup(3e4, 4, 6_000, Some(CS)).unwrap();
    setup.control = Control { window_steps: 500, spin_up_steps: Some(2_000), tolerance: 1e-9, ..setup.control };
    let short = solve(&setup.domain, &setup.params, &Control { max_steps: 4_000, ..setup.control.clone() }, &|_| ()).unwrap();
    let long = solve(&setup.domain, &setup.params, &setup.control, &|_| ()).unwrap();
    eprintln!("relative standard error: {:.3} after 4 batches, {:.3} after 8", short.residual, long.residual);
    assert!(!long.converged && long.steps == 6_000);
    assert!(short.residual.is_finite() && long.residual < short.residual, "{} → {}", short.residual, long.residual);
    let loose =
        solve(&setup.domain, &setup.params, &Control { tolerance: 2.0 * long.residual.max(short.residual), ..setup.control.clone() }, &|_| ())
            .unwrap();
    assert!(loose.converged && loose.steps < 6_000, "{} steps", loose.steps);
    // Fewer than four batches is refused up front.
    let refused = Control { max_steps: 3_500, ..setup.control }.validate().unwrap_err();
    assert!(refused.contains("4 averaging windows"), "{refused}");
}

#[test]
fn the_lid_driven_cavity_at_re_400_keeps_ghias_band_with_the_model_on() {
    let r = cavity(400.0, 128, 200_000, Some(CS)).unwrap();
    let (u, v) = (measured(&r, "RMS u error on x = ½ / U_lid"), measured(&r, "RMS v error on y = ½ / U_lid"));
    eprintln!("cavity Re 400, 128², BGK + Smagorinsky: RMS error u {u:.4}, v {v:.4} of U_lid");
    // The laminar test's band.
    assert!(r.solution.converged && u < 0.02 && v < 0.02, "u {u:.4}, v {v:.4}");
}

#[test]
fn the_smagorinsky_constant_floor_is_where_a_jet_at_the_fans_reynolds_number_diverges() {
    // SMAGORINSKY_CS_RANGE: the plane jet at Re 10⁵ (8-cell slot) runs at C_s 0.08 and
    // diverges at its slot corners well within 2000 steps at 0.05 (step 1240 when measured).
    let setup = plane_jet_setup(1e5, 8, 2_000, Some(0.08)).unwrap();
    solve(&setup.domain, &setup.params, &setup.control, &|_| ()).expect("C_s 0.08 runs");
    // 0.05 is refused up front; bypass the check to see why.
    assert!(plane_jet_setup(1e5, 8, 2_000, Some(0.05)).is_err());
    let mut params = setup.params;
    params.smagorinsky_cs = Some(0.05);
    match solve(&setup.domain, &params, &setup.control, &|_| ()) {
        Err(SolveError::Diverged { step, i, .. }) => {
            eprintln!("C_s 0.05: diverged at step {step}, column {i}");
            assert!(i < 8, "diverged at column {i}, not at the slot");
        }
        other => panic!("expected divergence at C_s 0.05, got {:?}", other.map(|s| s.steps)),
    }
}
