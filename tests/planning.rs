//! The planners on constructed scenes and fields, each test against a number that does not come
//! from the planner itself: geometric shortest paths, the wind the test put there, the raw A*
//! path's own jerk, the alignment threshold of SPEC §4.

use nalgebra::{Point2, Vector2};
use wespr::geometry::Polygon;
use wespr::grid::rasterise;
use wespr::lbm::{Collision, LatticeParams};
use wespr::plan::{CostParams, PlanParams, PlannedPath, Planner, Variant, World, build_cost_map, plan};
use wespr::scene::{Obstacle, Scene};
use wespr::wind::{FieldInfo, WindField};

const RES: f64 = 0.01;

fn scene(start: [f64; 2], goal: [f64; 2], boxes: &[([f64; 2], [f64; 2])]) -> Scene {
    Scene {
        name: "constructed".into(),
        arena: Vector2::new(3.0, 1.8),
        walls: vec![],
        h_min: 0.2,
        drone_radius: 0.05,
        start: Point2::new(start[0], start[1]),
        goal: Point2::new(goal[0], goal[1]),
        obstacles: boxes
            .iter()
            .enumerate()
            .map(|(k, (c, s))| Obstacle {
                name: format!("box{k}"),
                footprint: Polygon::rotated_rectangle(Point2::new(c[0], c[1]), Vector2::new(s[0], s[1]), 0.0).unwrap(),
                height: 0.25,
            })
            .collect(),
        fans: vec![],
    }
}

/// A field on the scene's 1 cm grid with velocity `wind(x, y)` in free cells.
fn field(scene: &Scene, wind: impl Fn(f64, f64) -> Vector2<f64>) -> WindField {
    let (nx, ny) = ((scene.arena.x / RES).round() as usize, (scene.arena.y / RES).round() as usize);
    let grid = rasterise(scene, RES, (nx, ny), &|| {});
    let frame = grid.frame();
    let (mut ux, mut uy) = (vec![0.0f32; nx * ny], vec![0.0f32; nx * ny]);
    for k in 0..nx * ny {
        if !grid.solid[k] {
            let c = frame.centre(k % nx, k / nx);
            let u = wind(c.x, c.y);
            (ux[k], uy[k]) = (u.x as f32, u.y as f32);
        }
    }
    let speed = ux.iter().zip(&uy).map(|(x, y)| x.hypot(*y)).collect();
    WindField {
        nx,
        ny,
        resolution: RES,
        origin: Point2::origin(),
        solid: grid.solid,
        ux,
        uy,
        speed,
        rms: vec![0.0; nx * ny],
        density: vec![1.0; nx * ny],
        info: FieldInfo {
            solver: "constructed".into(),
            lattice: LatticeParams::new(Collision::Trt, 0.1, 100.0, 40.0, 3.0 / 16.0).unwrap(),
            metres_per_second_per_lattice: 1.0,
            steps: 0,
            residual: 0.0,
            converged: true,
            wall_s: 0.0,
        },
    }
}

fn plan_both(scene: &Scene, field: &WindField) -> (PlannedPath, PlannedPath, Variant) {
    let costmap = build_cost_map(scene, field, &CostParams::default());
    let world = World { scene, field, costmap: &costmap };
    let params = PlanParams::default();
    let base = plan(&world, Planner::Base, &params).unwrap();
    let wespr = plan(&world, Planner::Wespr, &params).unwrap();
    (base, wespr, costmap.info.variant)
}

/// Length of the shorter boundary chain from `s` to `g` of the convex hull of a convex
/// obstacle's corners together with s and g: the exact shortest path around one convex obstacle.
fn shortest_around_convex(s: Point2<f64>, g: Point2<f64>, corners: &[Point2<f64>]) -> f64 {
    let mut pts: Vec<Point2<f64>> = corners.to_vec();
    pts.push(s);
    pts.push(g);
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: Point2<f64>, a: Point2<f64>, b: Point2<f64>| (a - o).perp(&(b - o));
    let mut hull: Vec<Point2<f64>> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Point2<f64>>> = if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    let (is, ig) = (hull.iter().position(|&p| p == s).unwrap(), hull.iter().position(|&p| p == g).unwrap());
    let n = hull.len();
    let chain = |from: usize, to: usize| {
        let mut length = 0.0;
        let mut k = from;
        while k != to {
            length += (hull[(k + 1) % n] - hull[k]).norm();
            k = (k + 1) % n;
        }
        length
    };
    chain(is, ig).min(chain(ig, is))
}

/// Corners of the box grown by `r`, the rounded corners replaced by their circumscribed
/// polygon (a tight upper bound on the rounded obstacle; 64 sides per quarter circle).
fn dilated_corners(centre: [f64; 2], size: [f64; 2], r: f64) -> Vec<Point2<f64>> {
    let (hx, hy) = (size[0] / 2.0, size[1] / 2.0);
    let rc = r / (std::f64::consts::FRAC_PI_4 / 64.0).cos();
    let mut out = Vec::new();
    for (k, (sx, sy)) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)].into_iter().enumerate() {
        for q in 0..=64 {
            let angle = (k as f64 + q as f64 / 64.0) * std::f64::consts::FRAC_PI_2;
            out.push(Point2::new(centre[0] + sx * hx + rc * angle.cos(), centre[1] + sy * hy + rc * angle.sin()));
        }
    }
    out
}

#[test]
fn base_path_in_a_uniform_field_is_the_geometric_shortest_path() {
    let (centre, size) = ([1.5, 0.8], [0.4, 1.0]);
    let s = scene([0.4, 0.7], [2.6, 1.0], &[(centre, size)]);
    let f = field(&s, |_, _| Vector2::new(0.5, 0.0));
    let (base, _, _) = plan_both(&s, &f);
    let dilation = CostParams::default().buffer_m + s.drone_radius;
    let exact = shortest_around_convex(s.start, s.goal, &dilated_corners(centre, size, dilation));
    let length = base.summary.length_m;
    eprintln!("base {length:.4} m, exact {exact:.4} m, A* {:.4} m, clearance {:.4}", base.summary.astar_length_m, base.summary.min_clearance_m);
    // Grid tolerance: the dilation is resolved to a 2 cm cell and the curve rounds the corners.
    assert!((length - exact).abs() < 0.02 * exact, "base {length:.4} m vs geometric {exact:.4} m");
    // The raw 8-connected A* path is longer (octile metric) but never shorter than the truth.
    assert!(base.summary.astar_length_m > exact - 0.02);
}

#[test]
fn wespr_avoids_a_headwind_jet_that_base_flies_through() {
    let s = scene([0.3, 0.9], [2.7, 0.9], &[]);
    let jet = |x: f64, y: f64| if (1.1..1.9).contains(&x) && (0.45..1.35).contains(&y) { Vector2::new(-3.0, 0.0) } else { Vector2::zeros() };
    let f = field(&s, jet);
    let (base, wespr, _) = plan_both(&s, &f);
    let (b, w) = (&base.summary, &wespr.summary);
    eprintln!(
        "base: {:.3} m, headwind {:.3} m; wespr: {:.3} m, headwind {:.3} m",
        b.length_m, b.headwind_exposure_m, w.length_m, w.headwind_exposure_m
    );
    assert!(w.headwind_exposure_m < 0.5 * b.headwind_exposure_m, "WESPR headwind {} vs Base {}", w.headwind_exposure_m, b.headwind_exposure_m);
    assert!(w.length_m > b.length_m * 1.02);
    // Base flies the straight line through the jet: 2.4 m long, about 0.8 m of it in 3 m/s headwind.
    assert!((b.length_m - 2.4).abs() < 0.02);
}

#[test]
fn refinement_lowers_jerk_against_the_raw_astar_path() {
    let s = scene([0.3, 0.4], [2.7, 1.4], &[([1.1, 0.6], [0.4, 1.0]), ([1.9, 1.2], [0.4, 1.0])]);
    let f = field(&s, |_, _| Vector2::zeros());
    let (base, wespr, _) = plan_both(&s, &f);
    for path in [&base, &wespr] {
        let (raw, refined) = (path.summary.raw_astar_jerk_fd, path.summary.refined_jerk_fd);
        eprintln!("{:?}: raw mean {:.2} max {:.1}; refined mean {:.2} max {:.1}", path.planner, raw.mean, raw.max, refined.mean, refined.max);
        assert!(refined.mean < 0.8 * raw.mean && refined.max < 0.8 * raw.max, "{:?}: {raw:?} → {refined:?}", path.planner);
    }
}

#[test]
fn against_flow_variant_triggers_exactly_below_minus_0_3() {
    let s = scene([0.3, 0.9], [2.7, 0.9], &[]);
    for (alignment, expected) in [(-0.29, Variant::Normal), (-0.31, Variant::AgainstFlow), (0.5, Variant::Normal), (-0.9, Variant::AgainstFlow)] {
        let angle: f64 = f64::acos(alignment);
        let f = field(&s, |_, _| Vector2::new(angle.cos(), angle.sin()) * 2.0);
        let costmap = build_cost_map(&s, &f, &CostParams::default());
        assert!((costmap.info.alignment - alignment).abs() < 1e-6, "{} vs {alignment}", costmap.info.alignment);
        assert_eq!(costmap.info.variant, expected, "alignment {alignment}");
    }
}
