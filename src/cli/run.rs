//! `wespr run`, `wespr replay` and `wespr status`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use super::{load, load_pipeline, short};
use crate::config::Pipeline;
use crate::config::suite::Suite;
use crate::dag::Dag;
use crate::dag::freshness::Plan;
use crate::dag::runner::{Action, RunOptions, actions};
use crate::lbm::SolverChoice;
use crate::logs::replay::ReplayDoc;
use crate::output_dir::{Existing, OutputDir, Put};
use crate::stages::report::{PublishOptions, publish};
use crate::stages::suite_report::{EnvKeys, SuiteReportStage, report_index};
use crate::store::Store;
use crate::store::runs::{Outcome, RunRecord};

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Pipeline file (TOML), e.g. pipelines/env2.toml, or a suite of pipelines (pipelines/all.toml).
    pipeline: PathBuf,
    /// Print what would run and why; change nothing.
    #[arg(long)]
    dry_run: bool,
    /// Run STAGE and the stale stages it needs, nothing downstream.
    #[arg(long, value_name = "STAGE")]
    only: Option<String>,
    #[command(flatten)]
    common: CommonArgs,
}

/// Options `run` and `replay` share.
#[derive(Debug, clap::Args)]
pub struct CommonArgs {
    /// Rerun stages even if fresh (with --only: just that stage).
    #[arg(long)]
    force: bool,
    /// Stages and threads at once [default: number of CPUs].
    #[arg(short, long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    jobs: Option<u16>,
    /// Publish reports under DIR/<pipeline>/ instead of the pipeline's [report] dir.
    #[arg(long, value_name = "DIR", env = "WESPR_REPORTS")]
    reports: Option<PathBuf>,
    /// Publish into a report directory that already holds files wespr did not write (they are
    /// kept). Without it such a directory is refused, unless it holds only the report's own files.
    #[arg(long)]
    reports_into_existing: bool,
    /// Replace or remove report files even where they were edited since wespr wrote them or were
    /// never wespr's (implies --reports-into-existing). Without it those are kept and named;
    /// files the report does not write are never removed.
    #[arg(long)]
    overwrite: bool,
    /// Wind-field backend for every pipeline, replacing their `[field] solver`: auto (a hardware
    /// GPU when there is one, else the CPU), cpu, or gpu (any adapter, software ones included).
    #[arg(long, value_enum, env = "WESPR_SOLVER")]
    solver: Option<SolverChoice>,
}

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// Pipeline whose scene and parameters recompute the field and paths, e.g. pipelines/env2.toml.
    pipeline: PathBuf,
    /// Recorded logs (a glob, relative to the current directory), named
    /// <planner>-<condition>-<trial> (e.g. base-wind-03.usd) unless the logs say.
    #[arg(long, value_name = "GLOB")]
    logs: String,
    #[arg(long, value_name = "FORMAT", help = format!("{} [default: guessed per file]", crate::logs::names()))]
    format: Option<String>,
    /// Refuse a damaged log (a uSD log with a corrupt record or CRC) instead of replaying what
    /// could be read of it.
    #[arg(long)]
    strict: bool,
    /// The rigid body of motion-capture exports, or the bags' Crazyflie (as `wespr import --body`).
    #[arg(long, value_name = "NAME")]
    body: Option<String>,
    /// The variable names of the bags' LogDataGeneric topics (as `wespr import --log-vars`).
    #[arg(long, value_name = "TOPIC=VARS", value_parser = super::import::parse_log_vars)]
    log_vars: Vec<(String, Vec<String>)>,
    /// Name of the replay's runs and report [default: <pipeline name>-replay].
    #[arg(long, value_name = "NAME")]
    name: Option<String>,
    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The suite to run.
    #[arg(default_value = "pipelines/all.toml")]
    suite: PathBuf,
    #[command(flatten)]
    common: CommonArgs,
}

pub fn run(store_path: &Path, args: &RunArgs, quiet: bool) -> Result<()> {
    with_job(store_path, &args.common, args.only.clone(), args.dry_run, quiet, |job| run_file(job, &args.pipeline))
}

pub fn report(store_path: &Path, args: &ReportArgs, quiet: bool) -> Result<()> {
    if !Suite::is_suite(&args.suite) {
        anyhow::bail!("{} is not a suite file (one that lists `pipelines = [...]`); for one pipeline use `wespr run`", args.suite.display());
    }
    with_job(store_path, &args.common, None, false, quiet, |job| run_suite(job, &Suite::load(&args.suite)?))
}

/// One run of `pipeline` into `store` that prints no summary: up to stage `only` when given,
/// and publishing its report under `reports` when it runs the report stage. For `wespr bench
/// pipeline`, `wespr scenes` and `wespr convergence`.
pub(super) fn run_quietly(store: &Path, pipeline: &Pipeline, only: Option<&str>, reports: &Path) -> Result<RunRecord> {
    let common =
        CommonArgs { force: false, jobs: None, reports: Some(reports.to_owned()), reports_into_existing: false, overwrite: false, solver: None };
    let dag = Dag::new(crate::stages::for_pipeline(pipeline))?;
    let mut record = None;
    with_job(store, &common, only.map(str::to_owned), false, true, |job| {
        record = job.run(pipeline, dag, &pipeline.path)?;
        Ok(())
    })?;
    record.context("the run wrote no record")
}

fn run_file(job: &Job, path: &Path) -> Result<()> {
    if Suite::is_suite(path) {
        return run_suite(job, &Suite::load(path)?);
    }
    let (pipeline, dag) = load(path, job.solver)?;
    job.run(&pipeline, dag, path).map(|_| ())
}

/// The pipeline with its flights taken from `--logs` instead of the simulator, under its own
/// name so the simulated run's records and report stay as they are.
pub fn replay(store_path: &Path, args: &ReplayArgs, quiet: bool) -> Result<()> {
    let doc = ReplayDoc {
        logs: args.logs.clone(),
        format: args.format.clone(),
        strict: args.strict,
        body: args.body.clone(),
        log_vars: args.log_vars.iter().cloned().collect(),
    };
    let (pipeline, dag) = replay_pipeline(&args.pipeline, &doc, Path::new("."), args.name.clone(), args.common.solver).context("--logs")?;
    with_job(store_path, &args.common, None, false, quiet, |job| job.run(&pipeline, dag, &args.pipeline).map(|_| ()))
}

/// The pipeline at `path` with its flights from `logs` (a glob relative to `base`), named
/// `name` (default `<pipeline name>-replay`) and reported under that name.
fn replay_pipeline(path: &Path, logs: &ReplayDoc, base: &Path, name: Option<String>, solver: Option<SolverChoice>) -> Result<(Pipeline, Dag)> {
    let mut pipeline = load_pipeline(path, solver)?;
    pipeline.replay = Some(logs.resolve(base).map_err(anyhow::Error::msg)?);
    // The replay recomputes the pipeline's own plan: its trajectories are in the pipeline's report.
    pipeline.trajectory = None;
    let name = name.unwrap_or_else(|| format!("{}-replay", pipeline.name));
    if !crate::config::is_valid_name(&name) {
        anyhow::bail!("replay name {name:?} must be non-empty letters, digits, '-' or '_'");
    }
    pipeline.report_dir = pipeline.report_dir.with_file_name(&name);
    pipeline.name = name;
    let dag = Dag::new(crate::stages::for_pipeline(&pipeline))?;
    Ok((pipeline, dag))
}

fn with_job(
    store_path: &Path,
    common: &CommonArgs,
    only: Option<String>,
    dry_run: bool,
    quiet: bool,
    f: impl FnOnce(&Job) -> Result<()>,
) -> Result<()> {
    let jobs = common.jobs.map(usize::from).unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    // The global pool serves the threads inside stages; sizing it is what keeps --jobs honest.
    let _ = rayon::ThreadPoolBuilder::new().num_threads(jobs).build_global();
    let opts = RunOptions { force: common.force, only, jobs };
    let store = Store::open(store_path)?;
    let _lock = if dry_run { None } else { Some(store.lock()?) };
    if !dry_run {
        let leftovers = store.clean_tmp()?;
        if leftovers > 0 {
            tracing::warn!("removed {leftovers} unfinished entries left by an interrupted run");
        }
    }
    let publish = PublishOptions { into_existing: common.reports_into_existing, overwrite: common.overwrite };
    f(&Job { store: &store, opts: &opts, dry_run, reports: common.reports.as_deref(), publish, quiet, solver: common.solver })
}

/// What every pipeline of one `wespr run` shares.
struct Job<'a> {
    store: &'a Store,
    opts: &'a RunOptions,
    dry_run: bool,
    reports: Option<&'a Path>,
    publish: PublishOptions,
    quiet: bool,
    solver: Option<SolverChoice>,
}

impl Job<'_> {
    /// Runs one pipeline's DAG and publishes its report; None on a dry run.
    fn run(&self, pipeline: &Pipeline, dag: Dag, file: &Path) -> Result<Option<RunRecord>> {
        let report_dir = self.reports.map_or_else(|| pipeline.report_dir.clone(), |d| d.join(&pipeline.name));
        self.run_dag(&pipeline.name, &dag, file, ("report", &report_dir))
    }

    /// Runs `dag` and publishes the report that stage `report.0` wrote into directory `report.1`.
    fn run_dag(&self, name: &str, dag: &Dag, file: &Path, report: (&str, &Path)) -> Result<Option<RunRecord>> {
        let latest = self.store.latest_run(name)?;
        let mut plan = Plan::new(dag, self.store, latest.as_ref());
        let actions = actions(dag, &mut plan, self.opts)?;
        if self.dry_run {
            println!("{name} ({}): dry run, nothing is written", file.display());
            for (p, a) in plan.stages.iter().zip(&actions) {
                let (verb, why) = match a {
                    Action::Run => ("would run", p.why()),
                    Action::Cached => ("cached", p.why()),
                    Action::Skip => ("skip", "not needed by --only".to_string()),
                };
                println!("  {:<12} {verb:<10} {}  {why}", p.name, short(&p.key));
            }
            return Ok(None);
        }
        let record = crate::dag::run(name, file, dag, self.store, &plan, &actions, self.opts.jobs)
            .with_context(|| format!("{}: run failed", file.display()))?;
        let published = match record.stage(report.0) {
            Some(s) if matches!(s.outcome, Outcome::Ran | Outcome::Cached) => Some(publish(self.store, &s.key, report.1, self.publish)?),
            _ => None,
        };
        if !self.quiet {
            let count = |o: Outcome| record.stages.iter().filter(|s| s.outcome == o).count();
            println!(
                "{name}: {} stages, {} ran, {} cached in {:.2} s (store {})",
                record.stages.len(),
                count(Outcome::Ran),
                count(Outcome::Cached),
                record.seconds,
                self.store.root().display()
            );
            for (s, p) in record.stages.iter().zip(&plan.stages) {
                let detail = match s.outcome {
                    Outcome::Ran => format!("{:.2} s  {}", s.seconds, p.why()),
                    _ => String::new(),
                };
                println!("  {:<12} {:<8} {}  {detail}", s.stage, format!("{:?}", s.outcome).to_lowercase(), short(&s.key));
            }
            if let Some(p) = &published {
                let kept = if p.kept.is_empty() { String::new() } else { format!(", {} kept", p.kept.len()) };
                println!("  report: {} ({} written, {} unchanged, {} removed{kept})", p.dir.display(), p.written, p.unchanged, p.removed);
            }
        }
        for kept in published.iter().flat_map(|p| &p.kept) {
            tracing::warn!("{kept}");
        }
        Ok(Some(record))
    }
}

/// Each pipeline of the suite, then the cross-environment report over the latest artifacts of
/// those it tabulates, and the index of every report.
fn run_suite(job: &Job, suite: &Suite) -> Result<()> {
    let mut loaded = Vec::new();
    let suite_dir = suite.path.parent().unwrap_or(Path::new("."));
    let replays = suite.replays.iter().map(|r| {
        replay_pipeline(&r.pipeline, &r.doc, suite_dir, None, job.solver)
            .with_context(|| format!("{}: [[replay]] of {}", suite.path.display(), r.pipeline.display()))
            .map(|l| (l, &r.pipeline))
    });
    let variants = suite.variants.iter().map(|v| {
        let pipeline = load_pipeline(&v.pipeline, job.solver)?
            .variant(&v.name, &v.set)
            .map_err(anyhow::Error::msg)
            .with_context(|| format!("{}: [[variant]] {:?} of {}", suite.path.display(), v.name, v.pipeline.display()))?;
        let dag = Dag::new(crate::stages::for_pipeline(&pipeline))?;
        Ok(((pipeline, dag), &v.pipeline))
    });
    let pipelines = suite.pipelines.iter().map(|file| load(file, job.solver).map(|l| (l, file)));
    for loaded_pipeline in pipelines.chain(variants).chain(replays) {
        let ((pipeline, dag), file) = loaded_pipeline?;
        if loaded.iter().any(|(p, _, _): &(Pipeline, _, _)| p.name == pipeline.name) {
            anyhow::bail!("{}: two pipelines are named {:?}; their run records would collide", suite.path.display(), pipeline.name);
        }
        loaded.push((pipeline, dag, file));
    }
    let names: Vec<String> = loaded.iter().map(|(p, _, _)| p.name.clone()).collect();
    // Each cross-environment report: the suite's own, then its [[cross_report]]s.
    let cross: Vec<(String, Vec<String>)> = std::iter::once((suite.name.clone(), suite.tables.clone().unwrap_or_else(|| names.clone())))
        .chain(suite.cross_reports.iter().map(|c| (c.name.clone(), c.tables.clone())))
        .collect();
    for (report, tables) in &cross {
        if let Some(missing) = tables.iter().find(|t| !names.contains(t)) {
            anyhow::bail!("{}: {report}'s tables names {missing:?}, which is not one of its pipelines ({})", suite.path.display(), names.join(", "));
        }
        if names.contains(report) {
            anyhow::bail!("{}: the cross-environment report {report:?} has a pipeline's name; their run records would collide", suite.path.display());
        }
    }
    let cross_names: Vec<String> = cross.iter().map(|(n, _)| n.clone()).collect();
    // The index goes into the reports root beside the pipelines' directories: refuse a root that
    // is someone else's before anything runs.
    let reports = job.reports.map_or_else(|| suite.report_root.clone(), Path::to_owned);
    let index = report_index(&names, &cross_names);
    let mut root = if job.dry_run { None } else { Some(OutputDir::open(&reports).context("the reports root")?) };
    if let Some(root) = &root {
        let index_hash = blake3::hash(index.as_bytes()).to_hex().to_string();
        job.publish.check_dir(root, |name, existing| match existing {
            Existing::Dir => cross_names.iter().chain(&names).any(|n| n == name),
            _ => name == "README.md" && *existing == Existing::File { blake3: index_hash.clone() },
        })?;
    }
    let mut envs = Vec::new();
    for (pipeline, dag, file) in loaded {
        let record = job.run(&pipeline, dag, file)?;
        if let Some(record) = record.filter(|_| cross.iter().any(|(_, t)| t.contains(&pipeline.name))) {
            let key = |stage: &str| record.stage(stage).map(|s| s.key.clone()).with_context(|| format!("{}: no {stage} stage", pipeline.name));
            envs.push(EnvKeys { pipeline: pipeline.name.clone(), metrics: key("metrics")?, plan: key("plan")? });
        }
    }
    if job.dry_run {
        return Ok(());
    }
    for (report, tables) in &cross {
        let envs: Vec<EnvKeys> = tables.iter().filter_map(|t| envs.iter().find(|e| e.pipeline == *t).cloned()).collect();
        let dag = Dag::new(vec![Box::new(SuiteReportStage { suite: report.clone(), envs })])?;
        job.run_dag(report, &dag, &suite.path, ("suite_report", &reports.join(report)))?;
    }
    let Some(root) = root.as_mut() else { return Ok(()) };
    if let Put::Kept(kept) = root.put("README.md", index.as_bytes(), job.publish.overwrite())? {
        tracing::warn!("{kept}");
    }
    root.save()
}

pub fn status(store_path: &Path, pipeline_path: &Path, solver: Option<SolverChoice>) -> Result<()> {
    let (pipeline, dag) = load(pipeline_path, solver)?;
    let store = Store::open(store_path)?;
    let latest = store.latest_run(&pipeline.name)?;
    let plan = Plan::new(&dag, &store, latest.as_ref());
    println!("{} ({}), store {}", pipeline.name, pipeline_path.display(), store.root().display());
    if let Some(r) = &latest {
        println!("  latest run {} ({}){}", r.run_id, r.started, if r.ok { "" } else { ", failed" });
    }
    for p in &plan.stages {
        println!("  {:<10} {:<6} {}  {}", p.name, p.label(), short(&p.key), p.why());
    }
    Ok(())
}
