//! Bad scene and pipeline files make `wespr run` exit 1 with `error: path:line:col: what and why`, never a panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use tempfile::TempDir;

/// A 3 m × 1.8 m arena with a start, a goal, one box, one triangle and a south-wall fan blowing north.
const BASE_SCENE: &str = r#"name = "arena"
h_min = 0.20
drone_radius = 0.05
start = [0.30, 0.90]
goal = [2.70, 0.90]

[arena]
size = [3.0, 1.8]
walls = ["north"]

[[boxes]]
name = "crate"
centre = [1.50, 0.90]
size = [0.40, 0.40]
height = 0.25

[[polygons]]
name = "wedge"
vertices = [[2.20, 0.20], [2.60, 0.20], [2.40, 0.60]]
height = 0.30

[[fans]]
name = "fan"
position = [1.50, 0.0]
direction_deg = 90
outlet_width = 0.30
speed = "high"
"#;

const BASE_PIPELINE: &str = r#"name = "errors"

[scene]
file = "scene.toml"

[grid]
resolution_m = 0.01
"#;

/// The base pipeline with a short field run (so stages after it take seconds) and `tables` appended.
fn pipeline_with(tables: &str) -> String {
    format!("{BASE_PIPELINE}\n[field]\nmax_steps = 200\nwindow_steps = 100\n\n{tables}")
}

/// A temporary directory holding the files of one case and the artifact store.
struct Case {
    dir: TempDir,
}

impl Case {
    fn new() -> Case {
        Case { dir: tempfile::tempdir().expect("a temporary directory") }
    }

    fn write(&self, name: &str, text: &str) -> PathBuf {
        let path = self.dir.path().join(name);
        std::fs::write(&path, text).expect("write a case file");
        path
    }

    fn run(&self, pipeline: &Path) -> Output {
        Command::new(env!("CARGO_BIN_EXE_wespr"))
            .arg("--quiet")
            .arg("--store")
            .arg(self.dir.path().join("store"))
            .arg("run")
            .arg(pipeline)
            .env_remove("WESPR_STORE")
            .env_remove("WESPR_LOG")
            .output()
            .expect("run the wespr binary")
    }
}

/// Runs `scene` through the base pipeline; returns the case, the scene path and the output.
fn run_scene(scene: &str) -> (Case, PathBuf, Output) {
    let case = Case::new();
    let scene_path = case.write("scene.toml", scene);
    let pipeline = case.write("pipeline.toml", BASE_PIPELINE);
    let out = case.run(&pipeline);
    (case, scene_path, out)
}

/// Runs `pipeline` (next to the base scene); returns the case, the pipeline path and the output.
fn run_pipeline(pipeline: &str) -> (Case, PathBuf, Output) {
    let case = Case::new();
    case.write("scene.toml", BASE_SCENE);
    let path = case.write("pipeline.toml", pipeline);
    let out = case.run(&path);
    (case, path, out)
}

/// `text` with the one occurrence of `from` replaced by `to`.
#[track_caller]
fn edit(text: &str, from: &str, to: &str) -> String {
    assert_eq!(text.matches(from).count(), 1, "{from:?} must occur exactly once in the text being edited");
    text.replacen(from, to, 1)
}

/// The 1-based line and column of `target` inside the one occurrence of `anchor` in `text`.
#[track_caller]
fn locate(text: &str, anchor: &str, target: &str) -> (usize, usize) {
    assert_eq!(text.matches(anchor).count(), 1, "{anchor:?} must occur exactly once in the file");
    let offset = text.find(anchor).unwrap() + anchor.find(target).expect("target inside anchor");
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().unwrap().chars().count() + 1;
    (line, column)
}

/// The base scene as an `[scene.inline]` table of a pipeline.
fn inline_pipeline(scene: &str) -> String {
    let scene = scene.replace("\n[[", "\n[[scene.inline.").replace("\n[arena]", "\n[scene.inline.arena]");
    format!("name = \"errors\"\n\n[scene.inline]\n{scene}\n[grid]\nresolution_m = 0.01\n")
}

/// The scene with every length scaled from metres to centimetres and `length_unit = "cm"`.
fn in_centimetres(scene: &str) -> String {
    const LENGTHS: [&str; 10] = ["h_min", "drone_radius", "start", "goal", "size", "centre", "height", "vertices", "position", "outlet_width"];
    let scale = |value: &str| {
        let mut out = String::new();
        let mut number = String::new();
        for c in value.chars().chain(std::iter::once(' ')) {
            if c.is_ascii_digit() || c == '.' || c == '-' {
                number.push(c);
                continue;
            }
            if !number.is_empty() {
                out += &format!("{}", (number.parse::<f64>().unwrap() * 100.0).round());
                number.clear();
            }
            out.push(c);
        }
        out.pop();
        out
    };
    let lines = scene.lines().map(|line| match line.split_once(" = ") {
        Some((key, value)) if LENGTHS.contains(&key) => format!("{key} = {}", scale(value)),
        _ => line.to_owned(),
    });
    format!("length_unit = \"cm\"\n{}\n", lines.collect::<Vec<_>>().join("\n"))
}

#[track_caller]
fn assert_runs(out: &Output) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "expected success, got {:?}; stderr:\n{stderr}", out.status);
}

/// Exit 1, no panic, `error: FILE:LINE:COL: …` naming every phrase, then a snippet with a caret under COL.
#[track_caller]
fn assert_fails_at(out: &Output, file: &Path, text: &str, (line, column): (usize, usize), phrases: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "expected exit code 1; stderr:\n{stderr}");
    assert!(!stderr.contains("panicked"), "the binary panicked:\n{stderr}");
    let mut lines = stderr.lines();
    let first = lines.next().unwrap_or_default();
    let location = format!("error: {}:{line}:{column}: ", file.display());
    assert!(first.starts_with(&location), "expected the first stderr line to start with {location:?}, got {first:?}");
    for phrase in phrases {
        assert!(first.contains(phrase), "expected {phrase:?} in {first:?}");
    }
    let source_line = text.lines().nth(line - 1).unwrap();
    assert_eq!(lines.next(), Some(format!("{line:>5} | {source_line}").as_str()), "snippet line; stderr:\n{stderr}");
    assert_eq!(lines.next(), Some(format!("      | {}^", " ".repeat(column - 1)).as_str()), "caret; stderr:\n{stderr}");
}

/// Exit 1, no panic, and a single stderr line `error: …` naming every phrase (a stage's failure, not a config location).
#[track_caller]
fn assert_fails_in_one_line(out: &Output, phrases: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "expected exit code 1; stderr:\n{stderr}");
    assert!(!stderr.contains("panicked"), "the binary panicked:\n{stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "expected one stderr line, got:\n{stderr}");
    assert!(lines[0].starts_with("error: "), "expected an `error: ` line, got {:?}", lines[0]);
    for phrase in phrases {
        assert!(lines[0].contains(phrase), "expected {phrase:?} in {:?}", lines[0]);
    }
}

// ----- accepted -----

#[test]
fn base_scene_runs() {
    let (_case, _, out) = run_scene(BASE_SCENE);
    assert_runs(&out);
}

#[test]
fn base_scene_inline_runs() {
    let (_case, _, out) = run_pipeline(&inline_pipeline(BASE_SCENE));
    assert_runs(&out);
}

#[test]
fn centimetre_scene_runs() {
    let scene = in_centimetres(BASE_SCENE);
    assert!(scene.contains("size = [300, 180]") && scene.contains("outlet_width = 30"), "{scene}");
    let (_case, _, out) = run_scene(&scene);
    assert_runs(&out);
}

#[test]
fn start_inside_obstacle_lower_than_h_min_is_accepted() {
    let scene = edit(&edit(BASE_SCENE, "height = 0.25", "height = 0.15"), "start = [0.30, 0.90]", "start = [1.50, 0.90]");
    let (_case, _, out) = run_scene(&scene);
    assert_runs(&out);
}

// ----- TOML shape -----

#[test]
fn toml_syntax_error() {
    let scene = edit(BASE_SCENE, "drone_radius = 0.05", "drone_radius 0.05");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "drone_radius 0.05", "0.05");
    assert_fails_at(&out, &path, &scene, at, &["expected", "="]);
}

#[test]
fn unknown_scene_field() {
    let scene = edit(BASE_SCENE, "height = 0.25", "hieght = 0.25");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "hieght = 0.25", "hieght");
    assert_fails_at(&out, &path, &scene, at, &["unknown field `hieght`", "expected one of", "`height`"]);
}

#[test]
fn unknown_pipeline_table() {
    let pipeline = edit(BASE_PIPELINE, "[grid]", "[gird]");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[gird]", "gird");
    assert_fails_at(&out, &path, &pipeline, at, &["unknown field `gird`", "expected one of", "`grid`"]);
}

#[test]
fn unknown_length_unit() {
    let scene = format!("length_unit = \"ft\"\n{BASE_SCENE}");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "length_unit = \"ft\"", "\"ft\"");
    assert_fails_at(&out, &path, &scene, at, &["unknown length_unit \"ft\"", "allowed are \"m\", \"cm\", \"mm\""]);
}

#[test]
fn unknown_fan_speed_setting() {
    let scene = edit(BASE_SCENE, "speed = \"high\"", "speed = \"medium\"");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "speed = \"medium\"", "\"medium\"");
    assert_fails_at(&out, &path, &scene, at, &["unknown fan speed \"medium\"", "m/s", "\"low\"", "\"high\""]);
}

#[test]
fn fan_speed_of_wrong_type() {
    let scene = edit(BASE_SCENE, "speed = \"high\"", "speed = true");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "speed = true", "true");
    assert_fails_at(&out, &path, &scene, at, &["fan speed must be a speed in m/s (a number) or a measured setting", "\"low\", \"high\""]);
}

#[test]
fn unknown_wall_side() {
    let scene = edit(BASE_SCENE, "walls = [\"north\"]", "walls = [\"north\", \"up\"]");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "walls = [\"north\", \"up\"]", "\"up\"");
    assert_fails_at(&out, &path, &scene, at, &["unknown wall \"up\"", "allowed are \"west\", \"east\", \"south\", \"north\""]);
}

// ----- lengths -----

#[test]
fn non_positive_box_size() {
    let scene = edit(BASE_SCENE, "size = [0.40, 0.40]", "size = [0.40, 0.0]");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "size = [0.40, 0.0]", "[");
    assert_fails_at(&out, &path, &scene, at, &["box width must be a positive number, got 0"]);
}

#[test]
fn non_positive_height() {
    let scene = edit(BASE_SCENE, "height = 0.30", "height = 0");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "height = 0\n", "0");
    assert_fails_at(&out, &path, &scene, at, &["polygon height must be a positive number, got 0"]);
}

#[test]
fn negative_drone_radius() {
    let scene = edit(BASE_SCENE, "drone_radius = 0.05", "drone_radius = -0.05");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "drone_radius = -0.05", "-0.05");
    assert_fails_at(&out, &path, &scene, at, &["drone_radius must be a positive number, got -0.05"]);
}

#[test]
fn zero_arena_size() {
    let scene = edit(BASE_SCENE, "size = [3.0, 1.8]", "size = [0.0, 1.8]");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "size = [0.0, 1.8]", "[");
    assert_fails_at(&out, &path, &scene, at, &["arena width must be a positive number, got 0"]);
}

// ----- positions -----

#[test]
fn start_outside_arena() {
    let scene = edit(BASE_SCENE, "start = [0.30, 0.90]", "start = [-0.30, 0.90]");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "start = [-0.30, 0.90]", "[");
    assert_fails_at(&out, &path, &scene, at, &["start (-0.3, 0.9) is not inside the arena", "strictly within (0, 3) × (0, 1.8) m"]);
}

#[test]
fn start_on_arena_edge() {
    let scene = edit(BASE_SCENE, "start = [0.30, 0.90]", "start = [0.0, 0.90]");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "start = [0.0, 0.90]", "[");
    assert_fails_at(&out, &path, &scene, at, &["start (0, 0.9) is not inside the arena", "strictly within (0, 3) × (0, 1.8) m, off the edges"]);
}

#[test]
fn goal_inside_obstacle_taller_than_h_min() {
    let scene = edit(BASE_SCENE, "goal = [2.70, 0.90]", "goal = [1.50, 0.90]");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "goal = [1.50, 0.90]", "[");
    assert_fails_at(
        &out,
        &path,
        &scene,
        at,
        &["goal (1.5, 0.9) lies inside obstacle \"crate\"", "taller (0.25 m) than the flight altitude h_min = 0.2 m", "free space"],
    );
}

#[test]
fn start_equal_to_goal() {
    let scene = edit(BASE_SCENE, "goal = [2.70, 0.90]", "goal = [0.30, 0.90]");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "goal = [0.30, 0.90]", "[");
    assert_fails_at(&out, &path, &scene, at, &["goal and start are the same point"]);
}

#[test]
fn fan_outside_arena() {
    let scene = edit(BASE_SCENE, "position = [1.50, 0.0]", "position = [1.50, -0.20]");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "position = [1.50, -0.20]", "[");
    assert_fails_at(&out, &path, &scene, at, &["fan at (1.5, -0.2) is outside the arena", "put it on the perimeter or inside"]);
}

#[test]
fn fan_on_perimeter_pointing_outward() {
    let scene = edit(BASE_SCENE, "direction_deg = 90", "direction_deg = 270");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "direction_deg = 270", "270");
    assert_fails_at(&out, &path, &scene, at, &["on the south edge points out of the arena (direction_deg = 270)", "blow inward"]);
}

// ----- obstacles -----

#[test]
fn polygon_with_two_vertices() {
    let scene = edit(BASE_SCENE, ", [2.40, 0.60]]", "]");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "vertices = [[2.20, 0.20], [2.60, 0.20]]", "[[");
    assert_fails_at(&out, &path, &scene, at, &["polygons[0]", "at least 3 vertices", "has 2"]);
}

#[test]
fn self_intersecting_polygon() {
    let bow_tie = "vertices = [[2.20, 0.20], [2.60, 0.60], [2.60, 0.20], [2.20, 0.60]]";
    let scene = edit(BASE_SCENE, "vertices = [[2.20, 0.20], [2.60, 0.20], [2.40, 0.60]]", bow_tie);
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, bow_tie, "[[");
    assert_fails_at(&out, &path, &scene, at, &["polygons[0]", "cross each other", "boundary order"]);
}

#[test]
fn duplicate_names() {
    let scene = edit(BASE_SCENE, "name = \"wedge\"", "name = \"crate\"");
    let (_case, path, out) = run_scene(&scene);
    // The name defaults when not given, so the error points at the table that reuses it.
    let at = locate(&scene, "[[polygons]]\nname = \"crate\"", "[[polygons]]");
    assert_fails_at(&out, &path, &scene, at, &["the name \"crate\" is used twice", "names must be unique"]);
}

#[test]
fn obstacle_entirely_outside_arena() {
    let scene = edit(BASE_SCENE, "centre = [1.50, 0.90]", "centre = [4.00, 0.90]");
    let (_case, path, out) = run_scene(&scene);
    let at = locate(&scene, "[[boxes]]", "[[boxes]]");
    assert_fails_at(&out, &path, &scene, at, &["obstacle \"crate\" lies entirely outside the 3 m × 1.8 m arena", "move it inside"]);
}

// ----- pipeline -----

#[test]
fn grid_resolution_not_dividing_arena() {
    let pipeline = edit(BASE_PIPELINE, "resolution_m = 0.01", "resolution_m = 0.07");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[grid]", "[grid]");
    assert_fails_at(
        &out,
        &path,
        &pipeline,
        at,
        &["[grid] resolution_m = 0.07 does not divide the arena width (3 m)", "resolutions that fit this arena: 0.05, 0.02, 0.01,"],
    );
}

#[test]
fn non_positive_grid_resolution() {
    let pipeline = edit(BASE_PIPELINE, "resolution_m = 0.01", "resolution_m = 0.0");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[grid]", "[grid]");
    assert_fails_at(&out, &path, &pipeline, at, &["[grid] resolution_m must be a positive number of metres, got 0"]);
}

#[test]
fn scene_with_both_file_and_inline() {
    let pipeline = edit(&inline_pipeline(BASE_SCENE), "[scene.inline]\n", "[scene]\nfile = \"scene.toml\"\n\n[scene.inline]\n");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[scene]\n", "[");
    assert_fails_at(&out, &path, &pipeline, at, &["[scene] needs exactly one of `file", "`[scene.inline]` table"]);
}

#[test]
fn scene_with_neither_file_nor_inline() {
    let pipeline = edit(BASE_PIPELINE, "file = \"scene.toml\"\n", "");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[scene]\n", "[");
    assert_fails_at(&out, &path, &pipeline, at, &["[scene] needs exactly one of `file", "`[scene.inline]` table"]);
}

#[test]
fn missing_scene_file() {
    let pipeline = edit(BASE_PIPELINE, "file = \"scene.toml\"", "file = \"missing.toml\"");
    let (case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "file = \"missing.toml\"", "\"missing.toml\"");
    let missing = case.dir.path().join("missing.toml");
    assert_fails_at(&out, &path, &pipeline, at, &[&format!("scene file {}", missing.display()), "cannot read the file"]);
}

#[test]
fn inline_scene_error_points_into_pipeline() {
    let pipeline = inline_pipeline(&edit(BASE_SCENE, "start = [0.30, 0.90]", "start = [0.30, 2.50]"));
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "start = [0.30, 2.50]", "[");
    assert_fails_at(&out, &path, &pipeline, at, &["start (0.3, 2.5) is not inside the arena", "strictly within (0, 3) × (0, 1.8) m"]);
}

// ----- costmap and plan -----

#[test]
fn unknown_costmap_field() {
    let pipeline = pipeline_with("[costmap]\nbufer_m = 0.1\n");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "bufer_m = 0.1", "bufer_m");
    assert_fails_at(&out, &path, &pipeline, at, &["unknown field `bufer_m`", "expected one of", "`buffer_m`"]);
}

#[test]
fn costmap_resolution_not_dividing_arena() {
    let pipeline = pipeline_with("[costmap]\nresolution_m = 0.07\n");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[costmap]", "[costmap]");
    assert_fails_at(&out, &path, &pipeline, at, &["[costmap] resolution_m = 0.07", "divide the 3 m × 1.8 m arena", "e.g. 0.02"]);
}

#[test]
fn negative_costmap_buffer() {
    let pipeline = pipeline_with("[costmap]\nbuffer_m = -0.1\n");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[costmap]", "[costmap]");
    assert_fails_at(&out, &path, &pipeline, at, &["[costmap] buffer_m = -0.1 must be a finite number ≥ 0"]);
}

#[test]
fn against_flow_threshold_outside_cosine_range() {
    let pipeline = pipeline_with("[costmap]\nagainst_flow_threshold = -2\n");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[costmap]", "[costmap]");
    assert_fails_at(&out, &path, &pipeline, at, &["[costmap] against_flow_threshold = -2 must lie in [-1, 1]", "cosine"]);
}

#[test]
fn zero_speed_limit() {
    let pipeline = pipeline_with("[plan]\nv_max = 0\n");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[plan]", "[plan]");
    assert_fails_at(&out, &path, &pipeline, at, &["[plan] v_max = 0 must be a finite number > 0"]);
}

#[test]
fn zero_path_weight() {
    let pipeline = pipeline_with("[plan]\nlambda_path = 0\n");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[plan]", "[plan]");
    assert_fails_at(&out, &path, &pipeline, at, &["[plan] lambda_path must be > 0", "A* path"]);
}

#[test]
fn zero_plan_iterations() {
    let pipeline = pipeline_with("[plan]\niterations = 0\n");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[plan]", "[plan]");
    assert_fails_at(&out, &path, &pipeline, at, &["[plan] iterations must be ≥ 1"]);
}

#[test]
fn zero_flight_trials() {
    let pipeline = pipeline_with("[fly]\ntrials = 0\n");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[fly]", "[fly]");
    assert_fails_at(&out, &path, &pipeline, at, &["[fly] trials = 0 must be between 1 and 1000"]);
}

/// A key of an earlier wespr: refused at the key with what it became, not as unknown.
#[test]
fn renamed_and_removed_fly_keys_say_what_they_became() {
    let pipeline = pipeline_with("[fly]\ntrials = 2\nestimate_drift_m_per_sqrt_s = 0.02\n");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "estimate_drift_m_per_sqrt_s = 0.02", "estimate");
    assert_fails_at(&out, &path, &pipeline, at, &["renamed to `estimate_drift_m_per_sqrt_m` (per metre flown", "CHANGELOG.md"]);
    let pipeline = pipeline_with("[fly]\nposition_noise_m = 0.01\n");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "position_noise_m = 0.01", "position");
    assert_fails_at(&out, &path, &pipeline, at, &["`position_noise_m` is a key of an earlier wespr", "was removed: the estimator's output"]);
}

#[test]
fn control_rate_not_dividing_the_integration_rate() {
    let pipeline = pipeline_with("[fly]\ncontrol_hz = 300\n");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[fly]", "[fly]");
    assert_fails_at(&out, &path, &pipeline, at, &["[fly] control_hz = 300 must divide integration_hz = 1000"]);
}

#[test]
fn replay_glob_matching_nothing() {
    let pipeline = pipeline_with("[replay]\nlogs = \"flights/*.usd\"\n");
    let (_case, path, out) = run_pipeline(&pipeline);
    let at = locate(&pipeline, "[replay]", "[replay]");
    assert_fails_at(&out, &path, &pipeline, at, &["[replay] logs = \"flights/*.usd\" matches no files"]);
}

#[test]
fn start_within_buffer_of_tall_obstacle_fails_at_plan() {
    // 0.07 m west of the 0.25 m crate: valid scene, but inside the 0.05 + 0.05 m dilation.
    let case = Case::new();
    case.write("scene.toml", &edit(BASE_SCENE, "start = [0.30, 0.90]", "start = [1.23, 0.90]"));
    let out = case.run(&case.write("pipeline.toml", &pipeline_with("")));
    assert_fails_in_one_line(&out, &["stage plan", "start (1.230, 0.900)", "0.070 m from crate", "needs ≥ 0.100 m", "buffer_m"]);
}
