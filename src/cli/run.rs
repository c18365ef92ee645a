//! `wespr run` and `wespr status`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use super::{load, short};
use crate::dag::freshness::Plan;
use crate::dag::runner::{Action, RunOptions, actions};
use crate::store::Store;
use crate::store::runs::Outcome;

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Pipeline file (TOML), e.g. pipelines/env2.toml.
    pipeline: PathBuf,
    /// Rerun stages even if fresh (with --only: just that stage).
    #[arg(long)]
    force: bool,
    /// Print what would run and why; change nothing.
    #[arg(long)]
    dry_run: bool,
    /// Run STAGE and the stale stages it needs, nothing downstream.
    #[arg(long, value_name = "STAGE")]
    only: Option<String>,
    /// Stages and threads at once [default: number of CPUs].
    #[arg(short, long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    jobs: Option<u16>,
}

pub fn run(store_path: &Path, args: &RunArgs, quiet: bool) -> Result<()> {
    let (pipeline, dag) = load(&args.pipeline)?;
    let jobs = args.jobs.map(usize::from).unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    // The global pool serves the threads inside stages; sizing it is what keeps --jobs honest.
    let _ = rayon::ThreadPoolBuilder::new().num_threads(jobs).build_global();
    let opts = RunOptions { force: args.force, only: args.only.clone(), jobs };
    let store = Store::open(store_path)?;
    let _lock = if args.dry_run { None } else { Some(store.lock()?) };
    if !args.dry_run {
        let leftovers = store.clean_tmp()?;
        if leftovers > 0 {
            tracing::warn!("removed {leftovers} unfinished entries left by an interrupted run");
        }
    }
    let latest = store.latest_run(&pipeline.name)?;
    let mut plan = Plan::new(&dag, &store, latest.as_ref());
    let actions = actions(&dag, &mut plan, &opts)?;

    if args.dry_run {
        println!("{} ({}): dry run, nothing is written", pipeline.name, args.pipeline.display());
        for (p, a) in plan.stages.iter().zip(&actions) {
            let (verb, why) = match a {
                Action::Run => ("would run", p.why()),
                Action::Cached => ("cached", p.why()),
                Action::Skip => ("skip", "not needed by --only".to_string()),
            };
            println!("  {:<10} {verb:<10} {}  {why}", p.name, short(&p.key));
        }
        return Ok(());
    }

    let record = crate::dag::run(&pipeline.name, &pipeline.path, &dag, &store, &plan, &actions, jobs)
        .with_context(|| format!("{}: run failed", args.pipeline.display()))?;
    if quiet {
        return Ok(());
    }
    let count = |o: Outcome| record.stages.iter().filter(|s| s.outcome == o).count();
    println!(
        "{}: {} stages, {} ran, {} cached in {:.2} s (store {})",
        pipeline.name,
        record.stages.len(),
        count(Outcome::Ran),
        count(Outcome::Cached),
        record.seconds,
        store.root().display()
    );
    for (s, p) in record.stages.iter().zip(&plan.stages) {
        let detail = match s.outcome {
            Outcome::Ran => format!("{:.2} s  {}", s.seconds, p.why()),
            _ => String::new(),
        };
        println!("  {:<10} {:<8} {}  {detail}", s.stage, format!("{:?}", s.outcome).to_lowercase(), short(&s.key));
    }
    Ok(())
}

pub fn status(store_path: &Path, pipeline_path: &Path) -> Result<()> {
    let (pipeline, dag) = load(pipeline_path)?;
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
