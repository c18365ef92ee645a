//! Sweeps and tuning end to end through the `wespr` binary: points through one store, a kill
//! and a resume that recomputes only what was not finished, the held-out tuning, and the Slurm
//! executor on a real single-node Slurm (`tests/slurm/start.sh`; CI starts it).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use arrow::array::{Array, Float64Array, StringArray};
use wespr::artifact::parquet;

/// Short field runs on a 2 cm lattice and one trial per planner and condition keep these tests
/// about the sweep, not the solver.
const FAST: &str = "[set]\n\"field.resolution_m\" = 0.02\n\"field.max_steps\" = 300\n\"field.window_steps\" = 100\n\"fly.trials\" = 1\n";

struct Sandbox {
    dir: tempfile::TempDir,
}

impl Sandbox {
    fn new(name: &str, body: &str) -> Sandbox {
        let dir = tempfile::tempdir().unwrap();
        let text = format!(
            "name = \"{name}\"\n{body}{FAST}[objective]\nminimise = \"displacement.wespr.max_dev_m + 0.05 * trials.wespr.wind.path_length_m\"\n[output]\ndir = \"out\"\n"
        );
        std::fs::write(dir.path().join("sweep.toml"), text).unwrap();
        Sandbox { dir }
    }

    fn file(&self) -> PathBuf {
        self.dir.path().join("sweep.toml")
    }

    fn out(&self, name: &str) -> PathBuf {
        self.dir.path().join("out").join(name)
    }

    fn command(&self, args: &[&str]) -> Command {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_wespr"));
        cmd.arg("--store").arg(self.dir.path().join("store")).args(args).env_remove("WESPR_LOG");
        cmd
    }

    fn wespr(&self, args: &[&str]) -> Output {
        self.command(args).output().unwrap()
    }
}

fn ok(out: &Output) -> String {
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "wespr failed:\n{text}");
    text
}

/// The finished points' result files (`NNNNN.json`), not failures and not a result still being
/// written under a temporary name (a kill then leaves the point unfinished).
fn point_files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let is_result = |p: &Path| {
        let name = p.file_name().unwrap_or_default().to_string_lossy();
        name.strip_suffix(".json").is_some_and(|stem| !stem.is_empty() && stem.bytes().all(|b| b.is_ascii_digit()))
    };
    let mut files: Vec<_> =
        std::fs::read_dir(dir.join("points")).map(|d| d.flatten().map(|e| e.path()).filter(|p| is_result(p)).collect()).unwrap_or_default();
    files.sort();
    files.into_iter().map(|p| (p.clone(), std::fs::read(&p).unwrap())).collect()
}

fn strings(batch: &arrow::array::RecordBatch, name: &str) -> Vec<String> {
    let col = batch.column_by_name(name).unwrap_or_else(|| panic!("no column {name}"));
    let col = col.as_any().downcast_ref::<StringArray>().unwrap();
    (0..col.len()).map(|k| col.value(k).to_owned()).collect()
}

/// Two generated scenes × two weights: killed after its first point, the sweep refuses to
/// start over silently, and `--resume` keeps every finished point as it was and computes the
/// rest, each scene's field once in all.
#[test]
fn a_killed_sweep_resumes_without_recomputing_finished_points() {
    let sandbox = Sandbox::new("resume", "[scenes]\nfamilies = [\"jet_across\"]\ncount = 2\n[axes]\n\"costmap.w_offset\" = [1.0, 16.0]\n");
    let out = sandbox.out("resume");
    let mut child =
        sandbox.command(&["--quiet", "sweep", "--jobs", "1"]).arg(sandbox.file()).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let started = Instant::now();
    while point_files(&out).is_empty() {
        assert!(started.elapsed() < Duration::from_secs(300), "no point finished in 5 minutes");
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended before it could be killed");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = point_files(&out);
    assert!(!before.is_empty() && before.len() < 4, "killed with {} of 4 points done", before.len());

    let refused = sandbox.wespr(&["sweep", sandbox.file().to_str().unwrap()]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success() && err.contains("--resume") && err.contains("--restart"), "{err}");

    ok(&sandbox.wespr(&["--quiet", "sweep", "--resume", sandbox.file().to_str().unwrap()]));
    let after = point_files(&out);
    assert_eq!(after.len(), 4);
    for (path, bytes) in &before {
        assert_eq!(after.iter().find(|(p, _)| p == path).map(|(_, b)| b), Some(bytes), "{} was recomputed", path.display());
    }
    let (batch, meta) = parquet::read(&out.join("sweep.parquet")).unwrap();
    assert_eq!(meta.schema, "sweep");
    assert_eq!(batch.num_rows(), 4);
    let fields = strings(&batch, "key.field");
    assert_eq!(fields.iter().collect::<BTreeSet<_>>().len(), 2, "one field per scene, shared by its two weights: {fields:?}");
    let solves = strings(&batch, "stages_run").iter().filter(|s| s.split(',').any(|s| s == "field")).count();
    assert!(solves <= 2, "{solves} field solves for 2 scenes");
    let objective = batch.column_by_name("objective").unwrap().as_any().downcast_ref::<Float64Array>().unwrap().clone();
    assert_eq!(objective.null_count(), 0);
    let page = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(page.contains("| setting | `costmap.w_offset` | objective |") && out.join("landscape.svg").exists(), "{page}");
    // The killed writer's pending entry was cleared by the resumed run.
    let tmp = std::fs::read_dir(sandbox.dir.path().join("store/tmp")).unwrap().count();
    assert_eq!(tmp, 0, "leftovers in the store's tmp/");
    let status = ok(&sandbox.wespr(&["sweep", "status", sandbox.file().to_str().unwrap()]));
    assert!(status.contains("4 points: 4 done, 0 failed, 0 pending"), "{status}");

    // Results are scored by the sweep's objective as it is now, not as it was when they ran.
    let edited = std::fs::read_to_string(sandbox.file()).unwrap().replace(" + 0.05 * trials.wespr.wind.path_length_m", "");
    std::fs::write(sandbox.file(), edited).unwrap();
    ok(&sandbox.wespr(&["--quiet", "sweep", "--collect", sandbox.file().to_str().unwrap()]));
    let (batch, _) = parquet::read(&out.join("sweep.parquet")).unwrap();
    let column = |n: &str| batch.column_by_name(n).unwrap().as_any().downcast_ref::<Float64Array>().unwrap().values().to_vec();
    assert_eq!(column("objective"), column("metric.displacement.wespr.max_dev_m"));
    assert_ne!(column("objective"), objective.values().to_vec());
}

/// The tuned setting is the training sweep's best; the held-out sweep runs it and the defaults
/// on other scenes, and the page gives the verdict.
#[test]
fn tune_picks_the_best_training_setting_and_judges_it_on_held_out_scenes() {
    let sandbox = Sandbox::new(
        "tune",
        "[scenes]\nfamilies = [\"jet_across\"]\ncount = 1\n[test]\nfamilies = [\"jet_across\"]\ncount = 1\nseed = 1\n[axes]\n\"costmap.w_offset\" = [1.0, 16.0]\n",
    );
    let out = sandbox.out("tune");
    let printed = ok(&sandbox.wespr(&["tune", sandbox.file().to_str().unwrap()]));
    assert!(printed.contains("held out, tuned") && printed.contains("held out, default"), "{printed}");

    let (train, _) = parquet::read(&out.join("train/sweep.parquet")).unwrap();
    let col =
        |b: &arrow::array::RecordBatch, n: &str| b.column_by_name(n).unwrap().as_any().downcast_ref::<Float64Array>().unwrap().values().to_vec();
    let (weights, objectives) = (col(&train, "param.costmap.w_offset"), col(&train, "objective"));
    let best = weights[if objectives[0] <= objectives[1] { 0 } else { 1 }];
    let fragment: toml::Table = std::fs::read_to_string(out.join("tuned.toml")).unwrap().parse().unwrap();
    assert_eq!(fragment["costmap"]["w_offset"].as_float(), Some(best), "{fragment:?}");

    let (test, _) = parquet::read(&out.join("test/sweep.parquet")).unwrap();
    assert_eq!(test.num_rows(), 2);
    assert_eq!(strings(&test, "base"), ["jet_across-000", "jet_across-000"]);
    let train_scene = std::fs::read_to_string(out.join("train/scenes/jet_across-000.scene.toml")).unwrap();
    let test_scene = std::fs::read_to_string(out.join("test/scenes/jet_across-000.scene.toml")).unwrap();
    assert_ne!(train_scene, test_scene, "the held-out scene is another scene");
    let page = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(page.contains("## Held-out scenes") && page.contains("wind-aware planning with the tuned weights"), "{page}");
}

/// Whether a Slurm answers here; under `CI=true` it must.
fn slurm_available() -> bool {
    let available = Command::new("sinfo").arg("-h").output().is_ok_and(|o| o.status.success() && !o.stdout.is_empty());
    if !available {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "CI must start Slurm (tests/slurm/start.sh) before the tests");
        eprintln!("skipped: no Slurm here (start one with tests/slurm/start.sh)");
    }
    available
}

fn slurm_status(sandbox: &Sandbox) -> String {
    ok(&sandbox.wespr(&["sweep", "status", sandbox.file().to_str().unwrap()]))
}

/// Waits until none of the sweep's jobs is queued; the last status.
fn wait_for_jobs(sandbox: &Sandbox) -> String {
    let started = Instant::now();
    loop {
        let status = slurm_status(sandbox);
        if !status.contains("PENDING") && !status.contains("RUNNING") && !status.contains("COMPLETING") && !status.contains("CONFIGURING") {
            return status;
        }
        assert!(started.elapsed() < Duration::from_secs(600), "the Slurm jobs did not end in 10 minutes:\n{status}");
        std::thread::sleep(Duration::from_secs(1));
    }
}

/// Through a real Slurm: the fields array, the points array after it and the collect job; a
/// task cancelled before it ran leaves its point without a result, `status` says so, and a
/// resubmission runs that point alone.
#[test]
fn a_slurm_sweep_runs_as_job_arrays_and_a_lost_task_is_resubmitted() {
    if !slurm_available() {
        return;
    }
    let sandbox = Sandbox::new("slurm", "[scenes]\nfamilies = [\"jet_across\"]\ncount = 2\nseed = 3\n[axes]\n\"costmap.w_offset\" = [1.0, 16.0]\n");
    let out = sandbox.out("slurm");
    let submitted = ok(&sandbox.wespr(&["sweep", "--executor", "slurm", "--max-concurrent", "1", sandbox.file().to_str().unwrap()]));
    assert!(submitted.contains("fields job") && submitted.contains("(2 points)") && submitted.contains("collect job"), "{submitted}");
    // The points array waits for the fields array: cancel its first task before it can run.
    let jobs: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("slurm/jobs.json")).unwrap()).unwrap();
    let points_job = jobs.as_array().unwrap().iter().find(|j| j["role"] == "points").unwrap();
    let lost = points_job["points"][0].as_u64().unwrap();
    let cancelled = Command::new("scancel").arg(format!("{}_0", points_job["id"].as_str().unwrap())).output().unwrap();
    assert!(cancelled.status.success(), "{}", String::from_utf8_lossy(&cancelled.stderr));

    let status = wait_for_jobs(&sandbox);
    assert!(status.contains("3 done, 0 failed, 1 pending") && status.contains("resubmit"), "{status}");
    assert!(!out.join("sweep.parquet").exists(), "the collect job must refuse an unfinished sweep");
    let before = point_files(&out);

    let resubmitted = ok(&sandbox.wespr(&["sweep", "--executor", "slurm", "--resume", sandbox.file().to_str().unwrap()]));
    assert!(resubmitted.contains("points job") && resubmitted.contains("(1 point)") && !resubmitted.contains("fields job"), "{resubmitted}");
    let status = wait_for_jobs(&sandbox);
    assert!(status.contains("4 done, 0 failed, 0 pending") && status.contains("all done"), "{status}");
    let after = point_files(&out);
    assert_eq!(after.len(), 4);
    for (path, bytes) in &before {
        assert_eq!(after.iter().find(|(p, _)| p == path).map(|(_, b)| b), Some(bytes), "{} was recomputed", path.display());
    }
    assert!(after.iter().any(|(p, _)| p.ends_with(format!("{lost:05}.json"))));
    let (batch, _) = parquet::read(&out.join("sweep.parquet")).unwrap();
    assert_eq!(batch.num_rows(), 4);
}

const EGO: &str = "[scenes]\nfamilies = [\"jet_across\"]\ncount = 1\n[axes]\n\"costmap.w_offset\" = { range = [1.0, 64.0], log = true }\n[strategy]\nkind = \"ego\"\nsamples = 4\ninitial = 2\nseed = 5\n";

fn rounds(out: &Path) -> Vec<serde_json::Value> {
    (1..).map_while(|r| std::fs::read(out.join(format!("rounds/{r:03}.json"))).ok()).map(|b| serde_json::from_slice(&b).unwrap()).collect()
}

/// A model-based sweep: an initial design of 2, then rounds of one proposal each, every round
/// recorded (fitted on every setting before it) before its point runs. A resumed sweep
/// proposes nothing again, and the same sweep elsewhere on the same store proposes the same.
#[test]
fn an_ego_sweep_records_its_rounds_and_proposes_the_same_on_a_rerun() {
    let sandbox = Sandbox::new("ego", EGO);
    let out = sandbox.out("ego");
    let printed = ok(&sandbox.wespr(&["sweep", sandbox.file().to_str().unwrap()]));
    assert!(printed.contains("round 1: the model proposes costmap.w_offset = "), "{printed}");
    let recorded = rounds(&out);
    assert!(!recorded.is_empty() && recorded.len() <= 2, "{recorded:?}");
    let (batch, meta) = parquet::read(&out.join("sweep.parquet")).unwrap();
    let settings = 2 + recorded.iter().map(|r| r["proposed"].as_array().unwrap().len()).sum::<usize>();
    assert_eq!(batch.num_rows(), settings, "one row per setting on the one scene");
    assert!(settings == 4 || recorded.last().unwrap()["proposed"].as_array().unwrap().is_empty(), "stopped early without converging");
    for (k, round) in recorded.iter().enumerate() {
        assert_eq!(round["fitted_on"].as_array().unwrap().len(), 2 + k, "round {} fitted on every setting before it: {round}", k + 1);
    }
    assert!(meta.lineage.params["strategy"].as_str().unwrap().contains("efficient global optimisation"), "{:?}", meta.lineage.params);

    let resumed = ok(&sandbox.wespr(&["sweep", "--resume", sandbox.file().to_str().unwrap()]));
    assert!(!resumed.contains("round "), "a resumed sweep proposed again:\n{resumed}");
    assert_eq!(rounds(&out), recorded);
    let status = slurm_status(&sandbox);
    assert!(status.contains(&format!("model-based: {settings} of at most 4 settings")) && status.contains("all done"), "{status}");

    // The same sweep with its results elsewhere: every point is found in the store, and the
    // model, fitted on the same objectives, proposes the same settings.
    let elsewhere = sandbox.dir.path().join("again");
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::fs::copy(sandbox.file(), elsewhere.join("sweep.toml")).unwrap();
    ok(&sandbox.wespr(&["sweep", elsewhere.join("sweep.toml").to_str().unwrap()]));
    assert_eq!(rounds(&elsewhere.join("out/ego")), recorded);
    let (again, _) = parquet::read(&elsewhere.join("out/ego/sweep.parquet")).unwrap();
    assert_eq!(strings(&again, "stages_run").iter().filter(|s| !s.is_empty()).count(), 0, "every stage was in the store");
    assert_eq!(parquet::read(&out.join("sweep.parquet")).unwrap().0.num_rows(), again.num_rows());
}

/// Through Slurm, an ego sweep's collect job proposes the next round and submits it, until
/// the budget is spent.
#[test]
fn a_slurm_ego_sweep_submits_each_round_from_the_last_collect_job() {
    if !slurm_available() {
        return;
    }
    let sandbox = Sandbox::new("ego-slurm", &EGO.replace("samples = 4", "samples = 3"));
    let out = sandbox.out("ego-slurm");
    let submitted = ok(&sandbox.wespr(&["sweep", "--executor", "slurm", "--max-concurrent", "1", sandbox.file().to_str().unwrap()]));
    assert!(submitted.contains("fields job") && submitted.contains("collect job"), "{submitted}");
    let started = Instant::now();
    let status = loop {
        let status = slurm_status(&sandbox);
        if status.contains("all done") {
            break status;
        }
        assert!(started.elapsed() < Duration::from_secs(600), "the sweep did not finish in 10 minutes:\n{status}");
        std::thread::sleep(Duration::from_secs(1));
    };
    let recorded = rounds(&out);
    assert_eq!(recorded.len(), 1, "{status}");
    let settings = 2 + recorded[0]["proposed"].as_array().unwrap().len();
    assert!(status.contains(&format!("{settings} done, 0 failed, 0 pending")), "{status}");
    let jobs: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("slurm/jobs.json")).unwrap()).unwrap();
    let roles: Vec<&str> = jobs.as_array().unwrap().iter().map(|j| j["role"].as_str().unwrap()).collect();
    assert_eq!(roles, ["points", "collect"], "the round's jobs, submitted by the first collect job");
    let wait = Instant::now();
    while !out.join("sweep.parquet").exists() || wait_for_jobs(&sandbox).contains("RUNNING") {
        assert!(wait.elapsed() < Duration::from_secs(120), "no table after the last collect job");
        std::thread::sleep(Duration::from_secs(1));
    }
    assert_eq!(parquet::read(&out.join("sweep.parquet")).unwrap().0.num_rows(), settings);
}
