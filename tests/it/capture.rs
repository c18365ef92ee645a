//! Perception against the truth the synthetic captures of `datasets/envN/capture/` were rendered
//! from (`wespr capture render pipelines/envN.toml`): the scene file. The capture's occupancy
//! grid must agree with the scene's exact rasterisation, and the planned paths must be the same
//! up to the grid's tolerance.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use wespr::config::Pipeline;
use wespr::grid::{OccupancyGrid, rasterise};
use wespr::lbm::field::compute_field;
use wespr::metrics::frechet::discrete_frechet;
use wespr::plan::{Planner, World, build_cost_map, plan};

const ENVS: [&str; 3] = ["env1", "env2", "env3"];
const CAPTURES: [&str; 2] = ["cloud", "depth"];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `pipelines/<env>.toml` with its scene file swapped for the capture, in a temporary directory.
fn capture_pipeline(dir: &Path, env: &str, capture: &str) -> Pipeline {
    let text = std::fs::read_to_string(root().join(format!("pipelines/{env}.toml"))).unwrap();
    let scene_line = format!("file = \"../datasets/{env}/scene.toml\"");
    assert!(text.contains(&scene_line), "pipelines/{env}.toml names its scene as {scene_line}");
    let capture_path = root().join(format!("datasets/{env}/capture/{capture}.toml"));
    let text = text.replace(&scene_line, &format!("capture = {:?}", capture_path.display().to_string()));
    let path = dir.join(format!("{env}-{capture}.toml"));
    std::fs::write(&path, text).unwrap();
    Pipeline::load(&path).unwrap_or_else(|e| panic!("{env} {capture}: {e}"))
}

fn scene_pipeline(env: &str) -> Pipeline {
    Pipeline::load(&root().join(format!("pipelines/{env}.toml"))).unwrap()
}

fn grid_of(pipeline: &Pipeline) -> OccupancyGrid {
    rasterise(&pipeline.scene, pipeline.grid.resolution_m, pipeline.grid.shape(&pipeline.scene).unwrap(), &|| ())
}

fn iou(a: &OccupancyGrid, b: &OccupancyGrid) -> f64 {
    let both = a.solid.iter().zip(&b.solid).filter(|&(&x, &y)| x && y).count();
    let either = a.solid.iter().zip(&b.solid).filter(|&(&x, &y)| x || y).count();
    // Two empty grids (a scene without boxes) agree completely.
    if either == 0 { 1.0 } else { both as f64 / either as f64 }
}

#[test]
fn capture_grids_agree_with_the_rasterised_scene_at_1_cm() {
    let dir = tempfile::tempdir().unwrap();
    for env in ENVS {
        let truth = scene_pipeline(env);
        assert_eq!(truth.grid.resolution_m, 0.01);
        let expected = grid_of(&truth);
        for capture in CAPTURES {
            let perceived = capture_pipeline(dir.path(), env, capture);
            let grid = grid_of(&perceived);
            let score = iou(&grid, &expected);
            println!("{env} {capture}: IoU {score:.4} ({} obstacles)", perceived.scene.obstacles.len());
            assert!(score >= 0.95, "{env} {capture}: IoU {score:.4} < 0.95");
            assert_eq!(perceived.scene.obstacles.len(), truth.scene.blocking_obstacles().count(), "{env} {capture}: one obstacle per box");
            for o in &perceived.scene.obstacles {
                // The boxes are 0.25 m tall; the tops' noise is 3 mm (cloud) and 1.1 cm (depth, σ).
                assert!((o.height - 0.25).abs() < 0.005, "{env} {capture}: {} is {} m tall", o.name, o.height);
            }
            assert_eq!((perceived.scene.start, perceived.scene.goal), (truth.scene.start, truth.scene.goal));
            assert_eq!(perceived.scene.fans.len(), truth.scene.fans.len());
            for (got, want) in perceived.scene.fans.iter().zip(&truth.scene.fans) {
                assert_eq!(
                    (got.position, got.outlet_width, got.speed_mps, got.setting),
                    (want.position, want.outlet_width, want.speed_mps, want.setting)
                );
                assert!((got.direction - want.direction).norm() < 1e-9, "{env} {capture}: fan {} direction", got.name);
            }
        }
    }
}

fn polyline(path: &wespr::plan::PlannedPath) -> Vec<Vector3<f64>> {
    path.samples.iter().map(|s| Vector3::new(s.position.x, s.position.y, 0.0)).collect()
}

/// Both planners on the field solved over each grid: the capture's paths lie within the
/// planner's own tolerance of the scene's, its safety box half-width `box_half_m` (0.10 m: how
/// far refinement may move a control point from its A* seed, so seeds a planning cell apart may
/// end that far apart), and have the same length to 1 %. Most agree to 2 cm.
#[test]
fn capture_paths_match_the_scene_paths_up_to_grid_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for env in ENVS {
        let truth = scene_pipeline(env);
        let solve = |p: &Pipeline| {
            let grid = grid_of(p);
            let field =
                compute_field(&p.scene, &grid, &p.field, &p.field.backend().unwrap(), &|_, _| indicatif::ProgressBar::hidden()).unwrap().field;
            let costmap = build_cost_map(&p.scene, &grid, &field, &p.costmap);
            let world = World { scene: &p.scene, field: &field, costmap: &costmap };
            Planner::ALL.map(|planner| plan(&world, planner, &p.plan).unwrap())
        };
        let expected = solve(&truth);
        for capture in CAPTURES {
            let perceived = capture_pipeline(dir.path(), env, capture);
            for (want, got) in expected.iter().zip(solve(&perceived)) {
                let name = want.planner.name();
                let distance = discrete_frechet(&polyline(want), &polyline(&got)).unwrap();
                let (a, b) = (want.summary.length_m, got.summary.length_m);
                println!("{env} {capture} {name}: Fréchet {distance:.4} m, length {a:.3} vs {b:.3} m");
                if distance > truth.plan.box_half_m || (a - b).abs() > 0.01 * a {
                    failures.push(format!("{env} {capture} {name}: paths {distance:.3} m apart (Fréchet), length {b:.3} m vs {a:.3} m"));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// A capture directory made from env2's depth capture, for tests to break.
struct Broken {
    dir: tempfile::TempDir,
}

impl Broken {
    fn new(kind: &str) -> Broken {
        let dir = tempfile::tempdir().unwrap();
        let from = root().join("datasets/env2/capture");
        for name in ["depth.toml", "depth.png", "cloud.toml", "cloud.ply", "tags.csv"] {
            std::fs::copy(from.join(name), dir.path().join(name)).unwrap();
        }
        let pipeline = format!("name = \"broken\"\n[scene]\ncapture = \"{kind}.toml\"\n");
        std::fs::write(dir.path().join("pipeline.toml"), pipeline).unwrap();
        Broken { dir }
    }

    fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> &Broken {
        std::fs::write(self.dir.path().join(name), bytes).unwrap();
        self
    }

    fn edit(&self, name: &str, from: &str, to: &str) -> &Broken {
        let text = std::fs::read_to_string(self.dir.path().join(name)).unwrap();
        assert!(text.contains(from), "{name} has no {from:?}");
        self.write(name, text.replacen(from, to, 1))
    }

    /// The load error, which must name `file` and say `what`.
    fn error(&self, file: &str, what: &str) -> String {
        let e = Pipeline::load(&self.dir.path().join("pipeline.toml")).expect_err("a broken capture must not load");
        let shown = format!("{e}");
        assert!(shown.contains(file) && shown.contains(what), "expected {file} and {what:?} in: {shown}");
        shown
    }
}

#[test]
fn broken_captures_fail_with_the_file_and_the_fix() {
    let ply_header = "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
    Broken::new("cloud").write("cloud.ply", ply_header).error("cloud.ply", "no points");
    let nan = f32::NAN.to_le_bytes();
    let mut all_nan = ply_header.replace("vertex 0", "vertex 100").into_bytes();
    all_nan.extend((0..300).flat_map(|_| nan));
    Broken::new("cloud").write("cloud.ply", all_nan).error("cloud.ply", "only 0 of the capture's 100 points or pixels are valid");
    Broken::new("cloud").write("cloud.ply", "ply\nformat ascii 1.0\nelement vertex 1\nend_header\n").error("cloud.ply", "x");
    Broken::new("cloud").edit("cloud.toml", "cloud.ply", "cloud.xyz").error("cloud.xyz", ".ply or .pcd");
    Broken::new("depth").edit("depth.toml", "width = 1280", "width = 640").error("depth.png", "640");
    Broken::new("depth").write("depth.png", b"not a png").error("depth.png", "PNG");
    Broken::new("depth").edit("depth.toml", "rotation_wxyz = [", "rotation_wxyz = [2, ").error("depth.toml", "unit quaternion");
    Broken::new("depth").edit("depth.toml", "fx = ", "fx = -").error("depth.toml", "fx");
    Broken::new("depth").edit("tags.csv", "1,goal,2.7,0.3", "1,goal,3.7,0.3").error("tags.csv:4", "not inside the arena");
    Broken::new("depth").edit("tags.csv", "10,fan,1.45,0,", "10,fan,1.45,-0.2,").error("tags.csv:5", "outside the arena");
    Broken::new("depth").edit("tags.csv", "10,fan,1.45,0,90", "10,fan,1.45,0,270").error("tags.csv:5", "points out of the arena");
    Broken::new("depth").edit("tags.csv", "0,start", "0,launch").error("tags.csv:3", "unknown role");
    Broken::new("depth").edit("tags.csv", "1,goal", "0,goal").error("tags.csv:4", "listed twice");
    Broken::new("depth").edit("tags.csv", "1,goal,2.7,0.3,0,,\n", "").error("tags.csv", "no goal tag");
    Broken::new("depth").edit("tags.csv", ",high,0.3", ",,0.3").error("tags.csv:5", "no speed");
    Broken::new("depth").edit("tags.csv", "0,start,0.3,0.3", "0,start,1.1,0.55").error("tags.csv:3", "inside obstacle");
    Broken::new("depth").edit("tags.csv", "0,start,0.3,0.3,0", "0,start,0.3,zero,0").error("tags.csv:3", "not a number");
    Broken::new("depth")
        .write("pipeline.toml", "name = \"b\"\n[scene]\ncapture = \"depth.toml\"\n[scene.perception]\nceiling_m = 0.1\n")
        .error("depth.toml", "ceiling_m");
    Broken::new("depth").write("pipeline.toml", "name = \"b\"\n[scene]\ncapture = \"missing.toml\"\n").error("missing.toml", "cannot read");
}

#[test]
fn tags_may_be_a_toml_list() {
    let b = Broken::new("depth");
    let toml = "[[tag]]\nid = 0\nrole = \"start\"\nx = 0.3\ny = 0.3\n\n[[tag]]\nid = 1\nrole = \"goal\"\nx = 2.7\ny = 0.3\n\n\
                [[tag]]\nid = 7\nrole = \"fan\"\nx = 1.5\ny = 0.0\nyaw_deg = 90\nspeed = 4.5\noutlet_width = 0.3\n";
    b.write("tags.toml", toml).edit("depth.toml", "tags.csv", "tags.toml");
    let p = Pipeline::load(&b.dir.path().join("pipeline.toml")).unwrap();
    assert_eq!(p.scene.fans.len(), 1);
    assert_eq!((p.scene.fans[0].name.as_str(), p.scene.fans[0].speed_mps, p.scene.fans[0].setting), ("fan_tag7", 4.5, None));
    b.edit("tags.toml", "role = \"goal\"", "role = \"finish\"").error("tags.toml:7", "unknown role");
}
