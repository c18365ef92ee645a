//! The planners on constructed scenes and fields, each test against a number that does not come
//! from the planner itself: geometric shortest paths, the wind the test put there, the raw A*
//! path's own jerk, the alignment threshold of SPEC §4.

use crate::common::{RES, field, grid, scene};
use nalgebra::{Point2, Vector2};
use wespr::plan::costmap::CostModel;
use wespr::plan::{CostParams, PlanParams, PlannedPath, Planner, Variant, World, build_cost_map, plan};
use wespr::scene::Scene;
use wespr::wind::WindField;

fn plan_both(scene: &Scene, field: &WindField) -> (PlannedPath, PlannedPath, Variant) {
    plan_both_with(scene, field, CostModel::DragOffset)
}

fn plan_both_with(scene: &Scene, field: &WindField, model: CostModel) -> (PlannedPath, PlannedPath, Variant) {
    let costmap = build_cost_map(scene, &grid(scene), field, &CostParams { model, ..CostParams::default() });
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
    for model in CostModel::ALL {
        let (base, wespr, _) = plan_both_with(&s, &f, model);
        let (b, w) = (&base.summary, &wespr.summary);
        eprintln!(
            "{model:?}: base: {:.3} m, headwind {:.3} m; wespr: {:.3} m, headwind {:.3} m",
            b.length_m, b.headwind_exposure_m, w.length_m, w.headwind_exposure_m
        );
        assert!(
            w.headwind_exposure_m < 0.5 * b.headwind_exposure_m,
            "{model:?}: WESPR headwind {} vs Base {}",
            w.headwind_exposure_m,
            b.headwind_exposure_m
        );
        assert!(w.length_m > b.length_m * 1.02);
        // Base flies the straight line through the jet: 2.4 m long, about 0.8 m of it in 3 m/s headwind.
        assert!((b.length_m - 2.4).abs() < 0.02);
    }
}

/// The failure the drag-offset model was built for: a 5 m/s jet across the route with calm air
/// beyond its end, 1.2× as long a way round. The original formula prices calm air at no less than
/// two thirds of the jet core, so it stays in the jet; the drag-offset model goes round.
#[test]
fn the_drag_offset_model_takes_a_calm_detour_round_a_crossing_jet() {
    let s = scene([0.3, 0.5], [2.7, 0.5], &[]);
    let jet = |x: f64, y: f64| if (1.35..1.65).contains(&x) && y < 1.1 { Vector2::new(0.0, 5.0) } else { Vector2::zeros() };
    let f = field(&s, jet);
    let (base, wespr, _) = plan_both_with(&s, &f, CostModel::DragOffset);
    let (_, original, _) = plan_both_with(&s, &f, CostModel::Original);
    eprintln!(
        "mean wind along: base {:.3}, drag_offset {:.3} ({:.3} m), original {:.3} ({:.3} m)",
        base.mean_wind_along(),
        wespr.mean_wind_along(),
        wespr.summary.length_m,
        original.mean_wind_along(),
        original.summary.length_m
    );
    assert!(wespr.mean_wind_along() < 0.1 * base.mean_wind_along(), "{} vs {}", wespr.mean_wind_along(), base.mean_wind_along());
    assert!(wespr.peak_crosswind() < 0.1 * base.peak_crosswind());
    // The way round: up past the jet's end (y 1.1 plus the 0.1 m dilation) and back.
    let around = 2.0 * (1.2f64.powi(2) + 0.7f64.powi(2)).sqrt();
    assert!(wespr.summary.length_m > around * 0.98 && wespr.summary.length_m < around * 1.15, "{} vs {around}", wespr.summary.length_m);
}

/// The drag-offset cost is 1 + λ (κ/k_p)² (|ū|² + u'²) / d², whatever the wind's direction, calm
/// air costs exactly 1, and obstacles cast no halo on the free cells beside them.
#[test]
fn the_drag_offset_cost_is_the_mean_square_offset_over_the_margin() {
    let s = scene([0.3, 0.9], [2.7, 0.9], &[([1.5, 0.9], [0.4, 0.6])]);
    let params = CostParams::default();
    assert_eq!(params.model, CostModel::DragOffset, "the default for new pipelines");
    // κ/k_p: the Crazyflie's 0.21 1/s linear drag (Förster 2015) over the Lee position gain 7 1/s².
    assert!((params.offset_per_wind_s - 0.03).abs() < 1e-12);
    let d = params.buffer_m + s.drone_radius;
    let k = 45 * 150 + 30; // cell (30, 45) of the 150 × 90 planning grid: far from obstacles and edges
    for (speed, rms) in [(0.0, 0.0), (1.0, 0.0), (3.0, 0.5), (5.0, 1.0)] {
        let mut costs = Vec::new();
        for angle_deg in [0.0f64, 60.0, 120.0, 180.0] {
            let a = angle_deg.to_radians();
            let mut f = field(&s, |_, _| Vector2::new(a.cos(), a.sin()) * speed);
            f.rms.iter_mut().for_each(|r| *r = rms as f32);
            let costmap = build_cost_map(&s, &grid(&s), &f, &params);
            costs.push(costmap.wespr[k] as f64);
            assert_eq!(costmap.info.variant, Variant::Normal, "no against-flow variant in this model");
        }
        let expected = (1.0 + params.w_offset * (params.offset_per_wind_s / d).powi(2) * (speed * speed + rms * rms)).min(20.0);
        for c in costs {
            assert!((c - expected).abs() < 1e-4 * expected, "speed {speed}, rms {rms}: {c} vs {expected}");
        }
    }
    // Calm air right beside the dilated box costs what calm air costs anywhere.
    let f = field(&s, |_, _| Vector2::zeros());
    let costmap = build_cost_map(&s, &grid(&s), &f, &params);
    let (nx, ny) = (costmap.frame.nx, costmap.frame.ny);
    let near_box = |c: usize| (costmap.frame.centre(c % nx, c / nx) - Point2::new(1.5, 0.9)).abs() < Vector2::new(0.4, 0.55);
    let beside: Vec<usize> = (1..ny - 1)
        .flat_map(|j| (1..nx - 1).map(move |i| j * nx + i))
        .filter(|&c| !costmap.obstacle[c] && near_box(c) && [c + 1, c - 1, c + nx, c - nx].iter().any(|&n| costmap.obstacle[n]))
        .collect();
    assert!(!beside.is_empty());
    assert!(beside.iter().all(|&c| (costmap.wespr[c] - 1.0).abs() < 1e-5), "a halo beside the box");
}

#[test]
fn refinement_lowers_jerk_against_the_raw_astar_path() {
    let s = scene([0.3, 0.4], [2.7, 1.4], &[([1.1, 0.6], [0.4, 1.0]), ([1.9, 1.2], [0.4, 1.0])]);
    let f = field(&s, |_, _| Vector2::zeros());
    let (base, wespr, _) = plan_both(&s, &f);
    for path in [&base, &wespr] {
        let (raw, refined) = (path.summary.raw_astar_jerk_fd, path.summary.refined_jerk_fd);
        let (seed, jerk) = (path.summary.seed_jerk, path.summary.jerk);
        eprintln!(
            "{:?}: raw A* FD mean {:.2} max {:.1} → refined FD mean {:.2} max {:.1}; seed spline mean {:.2} max {:.2} → refined mean {:.2} max {:.2}",
            path.planner, raw.mean, raw.max, refined.mean, refined.max, seed.mean, seed.max, jerk.mean, jerk.max
        );
        // Against the raw polyline (corners are velocity jumps) the gain is orders of magnitude.
        assert!(refined.mean < 0.8 * raw.mean && refined.max < 0.8 * raw.max, "{:?}: {raw:?} → {refined:?}", path.planner);
        // Like for like (the unoptimised spline on the same seeds, same duration): the descent
        // itself lowers mean and peak jerk — the original reported about 20 % (SPEC §5).
        assert!(jerk.mean < 0.8 * seed.mean && jerk.max < 0.8 * seed.max, "{:?}: seed {seed:?} → refined {jerk:?}", path.planner);
        // The same estimator twice: FD of the refined curve agrees with its analytic jerk.
        assert!((refined.mean - jerk.mean).abs() < 0.05 * jerk.mean, "FD {} vs analytic {}", refined.mean, jerk.mean);
    }
}

#[test]
fn against_flow_variant_triggers_exactly_below_minus_0_3() {
    let s = scene([0.3, 0.9], [2.7, 0.9], &[]);
    for (alignment, expected) in [(-0.29, Variant::Normal), (-0.31, Variant::AgainstFlow), (0.5, Variant::Normal), (-0.9, Variant::AgainstFlow)] {
        let angle: f64 = f64::acos(alignment);
        let f = field(&s, |_, _| Vector2::new(angle.cos(), angle.sin()) * 2.0);
        let costmap = build_cost_map(&s, &grid(&s), &f, &CostParams { model: CostModel::Original, ..CostParams::default() });
        assert!((costmap.info.alignment - alignment).abs() < 1e-6, "{} vs {alignment}", costmap.info.alignment);
        assert_eq!(costmap.info.variant, expected, "alignment {alignment}");
    }
}

#[test]
fn wespr_cost_follows_the_spec_formula_and_dilation_matches_exact_clearance() {
    let s = scene([0.3, 0.9], [2.7, 0.9], &[([1.5, 0.9], [0.4, 0.6])]);
    let params = CostParams { model: CostModel::Original, ..CostParams::default() };
    for angle_deg in [0.0f64, 60.0, 120.0, 180.0] {
        let a = angle_deg.to_radians();
        let f = field(&s, |_, _| Vector2::new(a.cos(), a.sin()) * 2.0);
        let costmap = build_cost_map(&s, &grid(&s), &f, &params);
        let alpha = a.cos();
        let w_s = if alpha < params.against_flow_threshold { params.w_speed * params.against_flow_factor } else { params.w_speed };
        let expected = (w_s + params.w_headwind * (1.0 - (alpha + 1.0) / 2.0) + params.w_crosswind * (1.0 - alpha.abs())).clamp(0.1, 20.0);
        // A cell far from obstacles and edges, where smoothing a constant changes nothing.
        let k = 45 * costmap.frame.nx + 30;
        assert!((costmap.wespr[k] as f64 - expected).abs() < 1e-4, "{angle_deg}°: {} vs {expected}", costmap.wespr[k]);
        assert_eq!(costmap.base[k], 0.5);
    }
    let f = field(&s, |_, _| Vector2::zeros());
    let costmap = build_cost_map(&s, &grid(&s), &f, &params);
    let dilation = params.buffer_m + s.drone_radius;
    let frame = costmap.frame;
    let mut disagreements = 0;
    for j in 0..frame.ny {
        for i in 0..frame.nx {
            let (exact, _) = s.clearance(frame.centre(i, j));
            let blocked = costmap.obstacle[j * frame.nx + i];
            if blocked != (exact < dilation) {
                // Only where the exact clearance is within one field cell of the threshold.
                assert!((exact - dilation).abs() < RES, "cell ({i}, {j}): exact clearance {exact:.4}, blocked {blocked}");
                disagreements += 1;
            }
        }
    }
    assert!(disagreements < frame.nx, "{disagreements} boundary disagreements");
}

#[test]
fn a_start_inside_the_dilated_obstacles_is_refused_with_the_shortfall() {
    // 0.07 m east of the box: clear of it, but inside the 0.10 m dilation.
    let s = scene([1.77, 0.9], [2.7, 0.9], &[([1.5, 0.9], [0.4, 0.6])]);
    let f = field(&s, |_, _| Vector2::zeros());
    let costmap = build_cost_map(&s, &grid(&s), &f, &CostParams::default());
    let world = World { scene: &s, field: &f, costmap: &costmap };
    let err = plan(&world, Planner::Base, &PlanParams::default()).unwrap_err().to_string();
    assert!(err.contains("start (1.770, 0.900) is 0.070 m from box0") && err.contains("0.100 m") && err.contains("0.030 m further"), "{err}");
}

#[test]
fn a_walled_off_goal_is_reported_as_unreachable() {
    // A box spanning the arena's depth: no way round.
    let s = scene([0.3, 0.9], [2.7, 0.9], &[([1.5, 0.9], [0.2, 1.8])]);
    let f = field(&s, |_, _| Vector2::zeros());
    let costmap = build_cost_map(&s, &grid(&s), &f, &CostParams::default());
    let world = World { scene: &s, field: &f, costmap: &costmap };
    let err = plan(&world, Planner::Wespr, &PlanParams::default()).unwrap_err().to_string();
    assert!(err.contains("unreachable") && err.contains("buffer_m"), "{err}");
}

/// Loose settings that let the curve cut corners (no buffer, no wall term, sparse control
/// points): each must come out clear of the obstacles — checked here again, independently,
/// every millisecond against the exact geometry — by splitting spans, or be refused with the
/// designed error that names the fix; never emitted colliding.
#[test]
fn loose_settings_are_repaired_by_splitting_never_emitted_colliding() {
    let s = scene([0.3, 0.4], [2.7, 1.4], &[([1.1, 0.6], [0.4, 1.0]), ([1.9, 1.1], [0.4, 1.0])]);
    let f = field(&s, |_, _| Vector2::zeros());
    let costmap = build_cost_map(&s, &grid(&s), &f, &CostParams { buffer_m: 0.0, ..CostParams::default() });
    let world = World { scene: &s, field: &f, costmap: &costmap };
    let (mut splits, mut repaired) = (0, 0);
    for (spacing, lambda_path, box_half) in [(0.6, 1.0, 0.3), (0.45, 10.0, 0.2), (0.3, 1.0, 0.3), (0.25, 1000.0, 0.1)] {
        let params = PlanParams { control_spacing_m: spacing, lambda_path, lambda_wall: 0.0, box_half_m: box_half, ..PlanParams::default() };
        let path = match plan(&world, Planner::Base, &params) {
            Ok(path) => path,
            Err(e) => {
                // The sparsest setting (0.6 m, λ_p = 1) is refused since the thrust term carries
                // the body drag: its curve still cuts a corner after max_splits.
                let e = e.to_string();
                assert!(e.contains("span splits") && e.contains("control_spacing_m"), "spacing {spacing}: {e}");
                continue;
            }
        };
        splits += path.summary.splits;
        repaired += usize::from(path.summary.splits > 0);
        let duration = path.spline.knots.duration();
        let worst = (0..=(duration * 1000.0) as usize)
            .map(|q| s.clearance(Point2::from(path.spline.derivatives(q as f64 / 1000.0)[0])).0)
            .fold(f64::INFINITY, f64::min);
        assert!(worst >= s.drone_radius - 1e-4, "spacing {spacing}: clearance {worst:.4} < radius");
        assert!((path.summary.min_clearance_m - worst).abs() < 5e-3);
    }
    assert!(splits > 0 && repaired > 0, "no setting exercised the split-and-reoptimise path");
}

#[test]
fn artifacts_round_trip_exactly() {
    use wespr::artifact::{Artifact, Lineage};
    use wespr::plan::{CostMap, PlanSet};
    let s = scene([0.3, 0.4], [2.7, 1.4], &[([1.5, 0.9], [0.4, 0.6])]);
    let f = field(&s, |x, y| Vector2::new(1.0 + 0.2 * y, -0.3 * x));
    let (base, wespr, _) = plan_both(&s, &f);
    let costmap = build_cost_map(&s, &grid(&s), &f, &CostParams::default());
    let dir = tempfile::tempdir().unwrap();
    let lineage = Lineage::standalone("test");
    costmap.write(&dir.path().join(CostMap::FILE_NAME), &lineage).unwrap();
    assert_eq!(CostMap::read(&dir.path().join(CostMap::FILE_NAME)).unwrap().0, costmap);
    let plans = PlanSet { paths: vec![base, wespr] };
    plans.write(&dir.path().join(PlanSet::FILE_NAME), &lineage).unwrap();
    let (back, meta) = PlanSet::read(&dir.path().join(PlanSet::FILE_NAME)).unwrap();
    assert_eq!(back, plans);
    assert_eq!(meta.schema, "wespr.path");
}

#[test]
fn samples_respect_the_limits_and_start_and_end_at_rest() {
    let s = scene([0.3, 0.4], [2.7, 1.4], &[([1.1, 0.6], [0.4, 1.0]), ([1.9, 1.2], [0.4, 1.0])]);
    let f = field(&s, |_, y| Vector2::new(2.0 * (y - 0.9), 0.0));
    let (base, wespr, _) = plan_both(&s, &f);
    let params = PlanParams::default();
    for path in [&base, &wespr] {
        let (first, last) = (path.samples[0], path.samples[path.samples.len() - 1]);
        assert!((first.position - s.start).norm() < 1e-12 && (last.position - s.goal).norm() < 1e-12);
        assert!(first.velocity.norm() < 1e-9 && last.velocity.norm() < 1e-9 && first.acceleration.norm() < 1e-9);
        // 100 Hz: uniform steps, the last one possibly shorter.
        for w in path.samples[..path.samples.len() - 1].windows(2) {
            assert!((w[1].t - w[0].t - 0.01).abs() < 1e-9);
        }
        assert!(path.summary.max_speed <= params.v_max, "{:?} v {}", path.planner, path.summary.max_speed);
        assert!(path.summary.max_acceleration <= params.a_max, "{:?} a {}", path.planner, path.summary.max_acceleration);
        // The limit binds somewhere: the time allocation is not needlessly slow.
        assert!(path.summary.max_speed > 0.95 * params.v_max || path.summary.max_acceleration > 0.95 * params.a_max);
    }
}
