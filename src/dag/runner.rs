//! Executes the stale part of a plan: up to `jobs` stages at once, each as soon as its
//! inputs exist, every output committed atomically, one run record at the end.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::mpsc;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};

use super::freshness::{Plan, Reason, State};
use super::{Dag, StageContext};
use crate::artifact::{InputRef, Lineage};
use crate::store::runs::{Outcome, RunRecord, StageRecord};
use crate::store::{Manifest, Store};

#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Rerun stages even when fresh (with `only`: just that stage).
    pub force: bool,
    /// Run this stage and the stale stages it needs; leave downstream alone.
    pub only: Option<String>,
    /// Stages run at once (and threads inside them).
    pub jobs: usize,
}

/// What a run will do with each stage, decided before anything runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Run,
    Cached,
    Skip,
}

/// Decides each stage's action; errors for an unknown `--only` stage.
pub fn actions(dag: &Dag, plan: &mut Plan, opts: &RunOptions) -> Result<Vec<Action>> {
    let only = match &opts.only {
        Some(name) => Some(dag.index_of(name).ok_or_else(|| {
            let names: Vec<_> = dag.order().iter().map(|&k| dag.stage(k).name()).collect();
            anyhow!("--only {name}: no such stage; this pipeline has {}", names.join(", "))
        })?),
        None => None,
    };
    let selected = only.map_or_else(|| vec![true; dag.len()], |k| dag.with_ancestors(k));
    Ok(plan
        .stages
        .iter_mut()
        .map(|p| {
            let forced = opts.force && only.is_none_or(|k| k == p.index);
            if forced && p.is_fresh() {
                p.state = State::Stale(vec![Reason::Forced]);
            }
            match (selected[p.index], p.is_fresh()) {
                (false, _) => Action::Skip,
                (true, true) => Action::Cached,
                (true, false) => Action::Run,
            }
        })
        .collect())
}

/// Runs the plan. The run record is written whether or not a stage fails.
pub fn run(pipeline: &str, pipeline_file: &Path, dag: &Dag, store: &Store, plan: &Plan, actions: &[Action], jobs: usize) -> Result<RunRecord> {
    let started = std::time::SystemTime::now();
    let clock = Instant::now();
    let n = plan.stages.len();
    // Indexed by position in the plan (run order), not by DAG index.
    let pos_of: BTreeMap<usize, usize> = plan.stages.iter().enumerate().map(|(pos, p)| (p.index, pos)).collect();
    let deps: Vec<Vec<usize>> = plan.stages.iter().map(|p| dag.deps(p.index).iter().map(|d| pos_of[d]).collect()).collect();
    let mut manifests: Vec<Option<Manifest>> = plan
        .stages
        .iter()
        .map(|p| match &p.state {
            State::Fresh { manifest, .. } => Some(manifest.clone()),
            State::Stale(_) => None,
        })
        .collect();
    let mut outcomes: Vec<(Outcome, f64)> = actions
        .iter()
        .map(|a| match a {
            Action::Cached => (Outcome::Cached, 0.0),
            Action::Run | Action::Skip => (Outcome::Skipped, 0.0),
        })
        .collect();
    let mut started_stage = vec![false; n];
    let mut failure: Option<anyhow::Error> = None;

    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel();
        let mut running = 0;
        loop {
            while failure.is_none() && running < jobs.max(1) {
                let ready = (0..n).find(|&k| actions[k] == Action::Run && !started_stage[k] && deps[k].iter().all(|&d| manifests[d].is_some()));
                let Some(k) = ready else { break };
                started_stage[k] = true;
                running += 1;
                let inputs: BTreeMap<String, InputRef> = deps[k]
                    .iter()
                    .map(|&d| {
                        let m = manifests[d].as_ref().expect("ready means inputs exist");
                        let stage = plan.stages[d].name.to_owned();
                        (stage.clone(), InputRef { stage, key: m.key.clone(), content_hash: m.content_hash() })
                    })
                    .collect();
                let tx = tx.clone();
                let planned = &plan.stages[k];
                tracing::info!("{}: running ({})", planned.name, planned.why());
                scope.spawn(move || {
                    let t = Instant::now();
                    // A panicking stage must still report, or the loop would wait for it forever.
                    let result =
                        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| execute(dag, store, k, plan, inputs))).unwrap_or_else(|payload| {
                            Err(anyhow::anyhow!("{}: internal error (a bug, please report it): {}", plan.stages[k].name, panic_message(&*payload)))
                        });
                    let _ = tx.send((k, result, t.elapsed().as_secs_f64()));
                });
            }
            if running == 0 {
                break;
            }
            let (k, result, seconds) = rx.recv().expect("a running stage always reports");
            running -= 1;
            match result {
                Ok(manifest) => {
                    tracing::debug!("{}: done in {seconds:.2} s", plan.stages[k].name);
                    manifests[k] = Some(manifest);
                    outcomes[k] = (Outcome::Ran, seconds);
                }
                Err(e) => {
                    outcomes[k] = (Outcome::Failed, seconds);
                    failure.get_or_insert(e);
                }
            }
        }
    });

    let run_id = format!("{}-{}", humantime::format_rfc3339_millis(started).to_string().replace([':', '-', '.'], ""), std::process::id());
    let record = RunRecord {
        run_id: run_id.clone(),
        pipeline: pipeline.to_owned(),
        pipeline_file: pipeline_file.to_owned(),
        started: humantime::format_rfc3339_seconds(started).to_string(),
        seconds: clock.elapsed().as_secs_f64(),
        ok: failure.is_none(),
        error: failure.as_ref().map(|e| format!("{e:#}")),
        stages: plan
            .stages
            .iter()
            .zip(&outcomes)
            .map(|(p, &(outcome, seconds))| StageRecord {
                stage: p.name.into(),
                key: p.key.clone(),
                stage_version: p.version.into(),
                params: p.params.clone(),
                inputs: p.inputs.clone(),
                outcome,
                seconds,
                run_id: run_id.clone(),
            })
            .collect(),
    };
    store.record_run(&record).context("cannot write the run record")?;
    match failure {
        Some(e) => Err(e),
        None => Ok(record),
    }
}

fn execute(dag: &Dag, store: &Store, pos: usize, plan: &Plan, inputs: BTreeMap<String, InputRef>) -> Result<Manifest> {
    let planned = &plan.stages[pos];
    let stage = dag.stage(planned.index);
    let pending = store.begin(&planned.key, planned.name)?;
    let lineage = Lineage {
        producer: planned.name.into(),
        stage_version: planned.version.into(),
        params_hash: planned.params_hash.clone(),
        params: planned.params.clone(),
        inputs: inputs.values().cloned().collect(),
        wespr_version: env!("CARGO_PKG_VERSION").into(),
        created: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
    };
    let ctx = StageContext { store, inputs, out_dir: pending.dir(), lineage };
    stage.run(&ctx).with_context(|| format!("stage {} failed", planned.name))?;
    // A fresh stage runs only when forced: its new entry replaces the old one.
    let stored = if planned.is_fresh() { store.replace(pending) } else { store.commit(pending) };
    stored.with_context(|| format!("stage {}: cannot store its artifact", planned.name))
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| payload.downcast_ref::<String>().cloned()).unwrap_or_else(|| "panic".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dag::Stage;
    use serde_json::{Value, json};

    /// Writes one file, or fails when told to.
    struct Step {
        name: &'static str,
        inputs: &'static [&'static str],
        param: u32,
        fail: bool,
    }

    impl Stage for Step {
        fn name(&self) -> &'static str {
            self.name
        }
        fn version(&self) -> &'static str {
            "1.0.0"
        }
        fn inputs(&self) -> &'static [&'static str] {
            self.inputs
        }
        fn params(&self) -> Value {
            json!({ "param": self.param })
        }
        fn run(&self, ctx: &StageContext) -> Result<()> {
            anyhow::ensure!(!self.fail, "{} broke", self.name);
            Ok(std::fs::write(ctx.out_dir.join("out.txt"), self.param.to_string())?)
        }
    }

    fn dag(b_param: u32, b_fails: bool) -> Dag {
        Dag::new(vec![
            Box::new(Step { name: "a", inputs: &[], param: 1, fail: false }),
            Box::new(Step { name: "b", inputs: &["a"], param: b_param, fail: b_fails }),
            Box::new(Step { name: "c", inputs: &["b"], param: 3, fail: false }),
        ])
        .unwrap()
    }

    fn run_once(store: &Store, dag: &Dag) -> Result<RunRecord> {
        let latest = store.latest_run("p").unwrap();
        let mut plan = Plan::new(dag, store, latest.as_ref());
        let actions = actions(dag, &mut plan, &RunOptions { jobs: 2, ..RunOptions::default() }).unwrap();
        run("p", Path::new("p.toml"), dag, store, &plan, &actions, 2)
    }

    #[test]
    fn a_failing_stage_stops_its_dependents_and_is_recorded() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let good = run_once(&store, &dag(2, false)).unwrap();
        assert!(good.ok && good.stages.iter().all(|s| s.outcome == Outcome::Ran));

        let err = run_once(&store, &dag(20, true)).unwrap_err();
        assert_eq!(format!("{err:#}"), "stage b failed: b broke");
        let history: Vec<RunRecord> = std::fs::read_dir(dir.path().join("runs/p/history"))
            .unwrap()
            .map(|e| serde_json::from_slice(&std::fs::read(e.unwrap().path()).unwrap()).unwrap())
            .collect();
        let failed = history.iter().find(|r| !r.ok).expect("the failed run is recorded");
        let outcomes: Vec<_> = failed.stages.iter().map(|s| s.outcome).collect();
        assert_eq!(outcomes, [Outcome::Cached, Outcome::Failed, Outcome::Skipped]);
        assert_eq!(failed.error.as_deref(), Some("stage b failed: b broke"));
        // The latest state still points at the last good b and c, which gc must keep.
        let latest = store.latest_run("p").unwrap().unwrap();
        assert_eq!(latest.stage("b").unwrap().key, good.stage("b").unwrap().key);
        assert_eq!(latest.stage("c").unwrap().key, good.stage("c").unwrap().key);
        assert_eq!(store.keys().unwrap().len(), 3);
        assert_eq!(std::fs::read_dir(dir.path().join("tmp")).unwrap().count(), 0, "the failed entry is discarded");
    }

    /// `input_if_written` finds an artifact an upstream stage wrote, and answers None (not an
    /// error) for one it did not: a field stage writes its frames only when asked.
    #[test]
    fn an_optional_input_is_read_when_written_and_none_otherwise() {
        use crate::wind::{Precision, WindFrames};
        struct Writer(bool);
        struct Reader;
        impl Stage for Writer {
            fn name(&self) -> &'static str {
                "a"
            }
            fn version(&self) -> &'static str {
                "1.0.0"
            }
            fn inputs(&self) -> &'static [&'static str] {
                &[]
            }
            fn params(&self) -> Value {
                json!({ "frames": self.0 })
            }
            fn run(&self, ctx: &StageContext) -> Result<()> {
                std::fs::write(ctx.out_dir.join("out.txt"), "a")?;
                if self.0 {
                    let grid = crate::grid::GridFrame { nx: 2, ny: 1, resolution: 0.1, origin: nalgebra::Point2::origin() };
                    ctx.write(&WindFrames { grid, start_s: 0.0, interval_s: 0.1, precision: Precision::F32, ux: vec![1.0; 4], uy: vec![0.0; 4] })?;
                }
                Ok(())
            }
        }
        impl Stage for Reader {
            fn name(&self) -> &'static str {
                "b"
            }
            fn version(&self) -> &'static str {
                "1.0.0"
            }
            fn inputs(&self) -> &'static [&'static str] {
                &["a"]
            }
            fn params(&self) -> Value {
                json!({})
            }
            fn run(&self, ctx: &StageContext) -> Result<()> {
                let frames: Option<WindFrames> = ctx.input_if_written(crate::dag::Slot::new("a"))?;
                Ok(std::fs::write(ctx.out_dir.join("out.txt"), frames.map_or("none".into(), |f| f.count().to_string()))?)
            }
        }
        for (write, expected) in [(true, "2"), (false, "none")] {
            let dir = tempfile::tempdir().unwrap();
            let store = Store::open(dir.path()).unwrap();
            let dag = Dag::new(vec![Box::new(Writer(write)), Box::new(Reader)]).unwrap();
            let record = run_once(&store, &dag).unwrap();
            let b = record.stage("b").unwrap();
            assert_eq!(std::fs::read_to_string(store.entry_dir(&b.key).join("out.txt")).unwrap(), expected);
        }
    }
}
