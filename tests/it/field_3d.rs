//! The D3Q19 field against external truth (analytic solutions) and against the 2-D field's
//! structure in a scene where the two models should agree.

use nalgebra::{Point2, Vector2};
use wespr::config::SourceFile;
use wespr::config::scene::SceneDoc;
use wespr::grid::{GridParams, rasterise};
use wespr::lbm::Backend;
use wespr::lbm::d3q19::Storage;
use wespr::lbm::d3q19::validation::{square_duct, taylor_green};
use wespr::lbm::field::{FieldParams, Model, compute_field};
use wespr::scene::{Room, Scene, Top};

#[test]
fn the_kernel_decays_a_taylor_green_vortex_at_the_stokes_rate() {
    let v = taylor_green(32, Storage::F32);
    eprintln!("Taylor–Green 32³: rate {:.6} against {:.6} ({:.2} %)", v.measured_rate, v.analytic_rate, 100.0 * v.relative_error());
    // Lattice viscosity error O((kΔx)²) ≈ 4 % of (2π/32)², and the Re² nonlinear transfer: 2 %.
    assert!(v.relative_error() < 0.02, "{v:?}");
}

#[test]
fn the_kernel_carries_poiseuille_flow_through_a_square_duct() {
    let d = square_duct(24, Storage::F32);
    eprintln!("square duct 24²: L2 error {:.2e}, centre {:.6} against {:.6}", d.l2_error, d.centre, d.analytic_centre);
    // TRT at Λ = 3/16 puts the walls halfway; what is left is the series' discretisation at the
    // cell centres and f32 round-off: 1 % is ten times the measured 3.6e-4.
    assert!(d.l2_error < 0.01, "{d:?}");
}

/// A 2 m × 1 m arena, open on every side, a 0.3 m fan on the west edge blowing east at flight
/// height, and a tall block (0.5 m of a 0.6 m room) in its path: every obstacle blocks the
/// flow at every height of the jet, as the 2-D model assumes.
fn tall_obstacle_scene() -> Scene {
    let text = r#"
name = "tall"
h_min = 0.2
drone_radius = 0.05
start = [0.2, 0.2]
goal = [1.8, 0.8]
[arena]
size = [2.0, 1.0]
walls = []
height = 0.6
top = "open"
[[boxes]]
name = "block"
centre = [1.0, 0.5]
size = [0.3, 0.3]
height = 0.5
[[fans]]
name = "west"
position = [0.0, 0.5]
direction_deg = 0
outlet_width = 0.3
speed = 4.0
"#;
    let src = SourceFile { path: "tall.toml".into(), text: text.into() };
    src.parse::<SceneDoc>().and_then(|doc| doc.validate(&src)).expect("the scene parses")
}

#[test]
fn the_plane_at_h_min_of_a_tall_obstacle_scene_has_the_2d_fields_structure() {
    let scene = tall_obstacle_scene();
    assert_eq!(scene.room, Some(Room { height: 0.6, top: Top::Open }));
    let grid = rasterise(&scene, 0.05, GridParams { resolution_m: 0.05 }.shape(&scene).unwrap(), &|| ());
    let hidden = |_: u64, _: &str| indicatif::ProgressBar::hidden();
    let params = FieldParams { max_steps: 3000, window_steps: 300, ..FieldParams::default() };
    let plane = compute_field(&scene, &grid, &params, &Backend::CPU, &hidden).unwrap().field;
    let computed = compute_field(&scene, &grid, &FieldParams { model: Model::D3q19, ..params }, &Backend::CPU, &hidden).unwrap();
    let (volume, slice) = (computed.volume.expect("a 3-D solve has its volume"), computed.field);
    assert_eq!([volume.nx, volume.ny, volume.nz], [40, 20, 12]);
    assert_eq!((slice.nx, slice.ny), (plane.nx, plane.ny));
    // The same obstacle cells at h_min.
    assert_eq!(slice.solid, plane.solid);
    // Where either field blows (above a tenth of the fan), the directions agree and the speeds
    // correlate; the 3-D jet, which entrains air from above and below as well as from the sides,
    // has slowed more by the block (a round jet's centreline falls as 1/x, a plane one's as
    // 1/√x: Pope 2000 §5.2).
    let cells: Vec<usize> = (0..plane.solid.len()).filter(|&k| !plane.solid[k] && plane.speed[k].max(slice.speed[k]) > 0.4).collect();
    let mean = |v: &[f32]| cells.iter().map(|&k| v[k] as f64).sum::<f64>() / cells.len() as f64;
    let (m2, m3) = (mean(&plane.speed), mean(&slice.speed));
    let (mut cov, mut v2, mut v3, mut cosine, mut weight) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &k in &cells {
        let (a, b) = (plane.speed[k] as f64 - m2, slice.speed[k] as f64 - m3);
        (cov, v2, v3) = (cov + a * b, v2 + a * a, v3 + b * b);
        let (p, s) = (Vector2::new(plane.ux[k] as f64, plane.uy[k] as f64), Vector2::new(slice.ux[k] as f64, slice.uy[k] as f64));
        let w = p.norm() * s.norm();
        cosine += p.dot(&s);
        weight += w;
    }
    let correlation = cov / (v2 * v3).sqrt();
    let alignment = cosine / weight;
    let at = |f: &wespr::wind::WindField, x: f64| f.wind_at(Point2::new(x, 0.5)).norm();
    eprintln!(
        "{} cells: speed correlation {correlation:.3}, direction alignment {alignment:.3}; mean speed 2-D {m2:.2}, 3-D {m3:.2} m/s; \
         axis at 0.5 m {:.2} / {:.2}, behind the block (1.4 m) {:.2} / {:.2}",
        cells.len(),
        at(&plane, 0.5),
        at(&slice, 0.5),
        at(&plane, 1.4),
        at(&slice, 1.4)
    );
    assert!(correlation > 0.8 && alignment > 0.9, "correlation {correlation:.3}, alignment {alignment:.3}");
}

/// In 16 bits (Lehmann et al. 2022's FP16S) the analytic cases stay in the f32 bands. The
/// populations carry 11 significant bits; a force increment below half a unit in their last
/// place rounds away, which shows as a small bias of the duct's driven flow (measured at 24²:
/// L2 4.1e-3 against f32's 3.6e-4, centre 0.5 % slow), and not in the free decay.
#[test]
fn sixteen_bit_populations_keep_the_analytic_cases_in_their_bands() {
    let v = taylor_green(32, Storage::F16);
    eprintln!("Taylor–Green 32³ f16: {:.2} %", 100.0 * v.relative_error());
    assert!(v.relative_error() < 0.02, "{v:?}");
    let d = square_duct(16, Storage::F16);
    eprintln!("square duct 16² f16: L2 error {:.2e}, centre {:.6} against {:.6}", d.l2_error, d.centre, d.analytic_centre);
    assert!(d.l2_error < 0.01, "{d:?}");
}

/// A scene's 3-D field in 16 bits is its f32 field to well within what the planner sees: the
/// steady jet of the tall-obstacle scene differs by under 1 % (relative L2 of the plane's
/// velocity), a tenth of the 5 % a grid must hold to count as converged
/// (docs/grid-convergence.md). The GPU backend keeps f32 only and says so.
#[test]
fn sixteen_bit_populations_give_the_f32_field_of_a_scene() {
    let scene = tall_obstacle_scene();
    let grid = rasterise(&scene, 0.05, GridParams { resolution_m: 0.05 }.shape(&scene).unwrap(), &|| ());
    let hidden = |_: u64, _: &str| indicatif::ProgressBar::hidden();
    let params = FieldParams { model: Model::D3q19, max_steps: 3000, window_steps: 300, ..FieldParams::default() };
    let full = compute_field(&scene, &grid, &params, &Backend::CPU, &hidden).unwrap().field;
    let sixteen = FieldParams { storage: Storage::F16, ..params };
    let half = compute_field(&scene, &grid, &sixteen, &Backend::CPU, &hidden).unwrap().field;
    let (mut difference, mut norm) = (0.0f64, 0.0f64);
    for k in 0..full.ux.len() {
        difference += ((full.ux[k] - half.ux[k]) as f64).powi(2) + ((full.uy[k] - half.uy[k]) as f64).powi(2);
        norm += (full.ux[k] as f64).powi(2) + (full.uy[k] as f64).powi(2);
    }
    let relative = (difference / norm).sqrt();
    eprintln!("f16 against f32: relative L2 {relative:.2e}");
    assert!(relative < 0.01 && relative > 0.0, "{relative}");
    let gpu = FieldParams { solver: wespr::lbm::SolverChoice::Gpu, ..sixteen };
    assert!(gpu.backend().unwrap_err().to_string().contains("16-bit populations"));
}
