//! `wespr run`, `wespr replay` and `wespr status`.

use std::path::{Path, PathBuf};

use anyhow::Result;

use super::short;
use crate::config::Pipeline;
use crate::config::suite::Suite;
use crate::dag::runner::Action;
use crate::lbm::SolverChoice;
use crate::logs::replay::ReplayDoc;
use crate::report::publish::PublishOptions;
use crate::run::{PipelineRun, Session, SessionOptions, StagePreview};
use crate::store::runs::Outcome;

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
    /// Which columns of CSV logs hold time, position, … (as `wespr import --columns`).
    #[arg(long, value_name = "QUANTITY=COLUMN[:UNIT],…")]
    columns: Option<crate::logs::Columns>,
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
    let options = args.common.options(args.only.clone());
    let suite = Suite::is_suite(&args.pipeline).then(|| Suite::load(&args.pipeline)).transpose()?;
    if args.dry_run {
        let session = Session::read_only(store_path, options)?;
        let pipelines = match &suite {
            Some(suite) => session.plan_suite(suite)?.pipelines,
            None => vec![session.load(&args.pipeline)?],
        };
        for pipeline in &pipelines {
            print_preview(pipeline, &session.preview(pipeline)?);
        }
        return Ok(());
    }
    let session = Session::open(store_path, options)?;
    match &suite {
        Some(suite) => session.suite(suite, &mut |run| print_run(&session, run, quiet)).map(|_| ()),
        None => session.pipeline(&session.load(&args.pipeline)?).map(|run| print_run(&session, &run, quiet)),
    }
}

pub fn report(store_path: &Path, args: &ReportArgs, quiet: bool) -> Result<()> {
    if !Suite::is_suite(&args.suite) {
        anyhow::bail!("{} is not a suite file (one that lists `pipelines = [...]`); for one pipeline use `wespr run`", args.suite.display());
    }
    let suite = Suite::load(&args.suite)?;
    let session = Session::open(store_path, args.common.options(None))?;
    session.suite(&suite, &mut |run| print_run(&session, run, quiet)).map(|_| ())
}

/// A session for runs that print no summary (`wespr bench pipeline`, `wespr scenes`, `wespr
/// convergence`): up to stage `only` when given, publishing reports under `reports`.
pub(super) fn quiet_session(store: &Path, only: Option<&str>, reports: &Path) -> Result<Session> {
    Session::open(store, SessionOptions { only: only.map(str::to_owned), reports: Some(reports.to_owned()), ..SessionOptions::default() })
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
        columns: args.columns.clone(),
    };
    let session = Session::open(store_path, args.common.options(None))?;
    let pipeline = session.load(&args.pipeline)?;
    let run = session.replay(&pipeline, &doc, Path::new("."), args.name.as_deref())?;
    print_run(&session, &run, quiet);
    Ok(())
}

impl CommonArgs {
    fn options(&self, only: Option<String>) -> SessionOptions {
        let defaults = SessionOptions::default();
        SessionOptions {
            force: self.force,
            only,
            jobs: self.jobs.map_or(defaults.jobs, usize::from),
            reports: self.reports.clone(),
            publish: PublishOptions { into_existing: self.reports_into_existing, overwrite: self.overwrite },
            solver: self.solver,
        }
    }
}

fn print_preview(pipeline: &Pipeline, stages: &[StagePreview]) {
    println!("{} ({}): dry run, nothing is written", pipeline.name, pipeline.path.display());
    for s in stages {
        let (verb, why) = match s.action {
            Action::Run => ("would run", s.why.clone()),
            Action::Cached => ("cached", s.why.clone()),
            Action::Skip => ("skip", "not needed by --only".to_string()),
        };
        println!("  {:<12} {verb:<10} {}  {why}", s.stage, short(&s.key));
    }
}

/// A run's summary (unless `quiet`): its stages, what ran and why, where its report went.
fn print_run(session: &Session, run: &PipelineRun, quiet: bool) {
    if quiet {
        return;
    }
    let record = &run.record;
    let count = |o: Outcome| record.stages.iter().filter(|s| s.outcome == o).count();
    println!(
        "{}: {} stages, {} ran, {} cached in {:.2} s (store {})",
        run.pipeline,
        record.stages.len(),
        count(Outcome::Ran),
        count(Outcome::Cached),
        record.seconds,
        session.store().describe()
    );
    for (s, why) in record.stages.iter().zip(&run.why) {
        let detail = match s.outcome {
            Outcome::Ran => format!("{:.2} s  {why}", s.seconds),
            _ => String::new(),
        };
        println!("  {:<12} {:<8} {}  {detail}", s.stage, format!("{:?}", s.outcome).to_lowercase(), short(&s.key));
    }
    if let Some(p) = &run.published {
        let kept = if p.kept.is_empty() { String::new() } else { format!(", {} kept", p.kept.len()) };
        println!("  report: {} ({} written, {} unchanged, {} removed{kept})", p.dir.display(), p.written, p.unchanged, p.removed);
    }
}

pub fn status(store_path: &Path, pipeline_path: &Path) -> Result<()> {
    let session = Session::read_only(store_path, SessionOptions::default())?;
    let pipeline = session.load(pipeline_path)?;
    let stages = session.preview(&pipeline)?;
    let latest = session.store().latest_run(&pipeline.name)?;
    println!("{} ({}), store {}", pipeline.name, pipeline_path.display(), session.store().describe());
    if let Some(r) = &latest {
        println!("  latest run {} ({}){}", r.run_id, r.started, if r.ok { "" } else { ", failed" });
    }
    for s in &stages {
        println!("  {:<10} {:<6} {}  {}", s.stage, s.state, short(&s.key), s.why);
    }
    Ok(())
}
