//! The Smagorinsky subgrid model (`[field] turbulence = "smagorinsky"`): what it does to laminar
//! flows, shedding behind a bluff body, determinism, and the unsteady statistics.

use wespr::lbm::validation::{CaseResult, cylinder, plane_jet_setup, poiseuille, square_cylinder};
use wespr::lbm::{Collision, Control, solve};

const CS: f64 = 0.1;

fn measured(result: &CaseResult, quantity: &str) -> f64 {
    result.checks.iter().find(|c| c.quantity == quantity).unwrap_or_else(|| panic!("{} has no {quantity}", result.name)).measured
}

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
    let c_d = measured(&r, "C_D");
    eprintln!("cylinder Re 20, D = 20, BGK + Smagorinsky: C_D {c_d:.4} (Schäfer–Turek 5.57–5.59)");
    // The laminar test's band: within 2 % of the benchmark's.
    assert!((5.57 * 0.98..=5.59 * 1.02).contains(&c_d), "C_D {c_d}");
}

#[test]
fn a_square_cylinder_sheds_near_okajimas_strouhal_number() {
    // Okajima (1982) measured St ≈ 0.13–0.15 at Re 150–1000. A 2-D lattice of 10 cells per side
    // gives 0.156 (Re 1000) – 0.161 (Re 150) (`wespr validate square-cylinder`): 2-D
    // simulations shed faster than the 3-D wake, so the band is widened by 10 % here.
    let r = square_cylinder(1000.0, 10, 30_000, Some(CS)).unwrap();
    let st = measured(&r, "Strouhal f·D/U");
    eprintln!("square cylinder Re 1000, D = 10, LES: St {st:.4}");
    assert!((0.13 * 0.9..=0.15 * 1.1).contains(&st), "St {st}");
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
    let r = wespr::lbm::validation::cavity(400.0, 128, 200_000, Some(CS)).unwrap();
    let (u, v) = (measured(&r, "RMS u error on x = ½ / U_lid"), measured(&r, "RMS v error on y = ½ / U_lid"));
    eprintln!("cavity Re 400, 128², BGK + Smagorinsky: RMS error u {u:.4}, v {v:.4} of U_lid");
    // The laminar test's band.
    assert!(r.solution.converged && u < 0.02 && v < 0.02, "u {u:.4}, v {v:.4}");
}
