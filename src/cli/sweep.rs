//! `wespr sweep` (run, resume, status, a Slurm executor) and `wespr tune`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};

use crate::artifact::sweep::{SweepRow, param_text};
use crate::config::sweep::{StrategyKind, Sweep};
use crate::lbm::SolverChoice;
use crate::report::sweep::{best, field_solves, settings};
use crate::run::{Session, SessionOptions};
use crate::store::write_atomic;
use crate::sweep::slurm::{self, SlurmOptions};
use crate::sweep::tune::{self, HeldOut};
use crate::sweep::{LAST_STAGE, Plan};
use crate::text::count;

#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// Sweep file (TOML), e.g. pipelines/sweep-weights.toml.
    #[arg(required = true)]
    sweep: Option<PathBuf>,
    #[command(flatten)]
    common: SweepCommon,
    /// Where the points run: here (`--jobs` at once) or as Slurm job arrays on a shared store.
    #[arg(long, value_enum, default_value_t = Executor::Local)]
    executor: Executor,
    /// Slurm: tasks of one array running at once (sbatch's --array=…%K).
    #[arg(long, value_name = "K", default_value_t = 4)]
    max_concurrent: usize,
    /// Slurm: an argument for every sbatch, repeatable (e.g. --sbatch-arg=--partition=debug).
    #[arg(long = "sbatch-arg", value_name = "ARG", allow_hyphen_values = true)]
    sbatch_args: Vec<String>,
    /// Run point K only and leave its result (what each Slurm task runs).
    #[arg(long, value_name = "K", conflicts_with_all = ["resume", "restart", "collect"])]
    point: Option<usize>,
    /// Write sweep.parquet and the page from the points' results (a Slurm sweep's last job).
    /// With --executor slurm, an ego sweep with settings left proposes its next round and
    /// submits it instead.
    #[arg(long, conflicts_with_all = ["resume", "restart"])]
    collect: bool,
}

#[derive(Debug, clap::Subcommand)]
enum SweepCommand {
    /// How far a sweep is: points done, failed (with their errors) and pending, and its Slurm jobs.
    Status {
        /// Sweep file (TOML).
        sweep: PathBuf,
    },
}

/// What `sweep` and `tune` share.
#[derive(Debug, clap::Args)]
pub struct SweepCommon {
    /// Go on from an interrupted run: points with a result are kept, the others (failed ones
    /// too) run, each reusing what the store already holds of it.
    #[arg(long, conflicts_with = "restart")]
    resume: bool,
    /// Discard the results of an earlier run and start over (the store keeps its artifacts).
    #[arg(long)]
    restart: bool,
    /// Points at once, and threads [default: number of CPUs].
    #[arg(short, long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    jobs: Option<u16>,
    /// Wind-field backend, replacing every pipeline's `[field] solver`.
    #[arg(long, value_enum, env = "WESPR_SOLVER")]
    solver: Option<SolverChoice>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Executor {
    Local,
    Slurm,
}

#[derive(Debug, clap::Args)]
pub struct TuneArgs {
    /// Sweep file with a [test] table (the held-out scenes), e.g. pipelines/tune-drag-offset.toml.
    sweep: PathBuf,
    #[command(flatten)]
    common: SweepCommon,
}

impl SweepCommon {
    fn session(&self, store: &Path) -> Result<Session> {
        let mut options = SessionOptions { only: Some(LAST_STAGE.into()), solver: self.solver, ..SessionOptions::default() };
        if let Some(j) = self.jobs {
            options.jobs = j as usize;
        }
        Session::open(store, options)
    }
}

pub fn sweep(store: &Path, args: &SweepArgs, quiet: bool) -> Result<()> {
    if let Some(SweepCommand::Status { sweep }) = &args.command {
        return status(store, sweep);
    }
    let path = args.sweep.as_ref().expect("clap requires it without a subcommand");
    let sweep = Sweep::load(path)?;
    let session = args.common.session(store)?;
    if args.common.restart {
        crate::sweep::restart(&sweep)?;
    }
    let mut plan = Plan::new(&sweep, &session)?;
    if let Some(k) = args.point {
        let row = plan.run_point(&session, k)?;
        if !quiet {
            println!(
                "point {k} ({} on {}): objective {}",
                setting_text(&row.params),
                row.base,
                objective_text(row.objective, row.missing.as_deref())
            );
        }
        return Ok(());
    }
    if args.collect {
        let progress = plan.progress()?;
        if !progress.failed.is_empty() || !progress.pending.is_empty() {
            bail!(
                "sweep {:?}: {} of {} points failed and {} have no result yet; `wespr sweep status {}` lists them",
                sweep.name,
                progress.failed.len(),
                plan.points.len(),
                progress.pending.len(),
                path.display()
            );
        }
        if args.executor == Executor::Slurm {
            let next = plan.advance(&progress.done)?;
            if !next.is_empty() {
                return submit(store, &plan, &next, args, path, quiet);
            }
        } else if plan.rounds_left() {
            tracing::warn!("sweep {:?} has settings left for its model to propose; `wespr sweep --resume {}` runs them", sweep.name, path.display());
        }
        return finish(&plan, &progress.done, None, quiet);
    }
    let mut todo = todo(&plan, &args.common, path)?;
    match args.executor {
        Executor::Local => {
            let started = Instant::now();
            let rows = run_rounds(&session, &mut plan, todo, &args.common, quiet)?;
            finish(&plan, &rows, Some(started), quiet)
        }
        Executor::Slurm => {
            if todo.is_empty() {
                todo = plan.advance(&plan.progress()?.done)?;
            }
            submit(store, &plan, &todo, args, path, quiet)
        }
    }
}

/// Submits `todo` as Slurm jobs on the shared store.
fn submit(store: &Path, plan: &Plan, todo: &[usize], args: &SweepArgs, path: &Path, quiet: bool) -> Result<()> {
    let options = SlurmOptions {
        max_concurrent: args.max_concurrent,
        sbatch_args: args.sbatch_args.clone(),
        wespr: std::env::current_exe().context("cannot tell where this wespr is")?,
        // A directory by its absolute path; a shared store's URL as given.
        store: if store.to_str().is_some_and(|s| s.contains("://")) { store.to_owned() } else { std::path::absolute(store)? },
    };
    let jobs = slurm::submit(plan, todo, &options)?;
    if !quiet {
        for job in &jobs {
            println!("submitted {} job {} ({})", job.role, job.id, count(job.points.len(), "point", "points"));
        }
        println!("follow it with: wespr --store {} sweep status {}", store.display(), path.display());
    }
    Ok(())
}

/// The points to run: every point without a result, after the resume check (`--restart` has
/// removed the results before the plan was made).
fn todo(plan: &Plan, common: &SweepCommon, path: &Path) -> Result<Vec<usize>> {
    let progress = plan.progress()?;
    let earlier = progress.done.len() + progress.failed.len();
    if earlier > 0 && !common.resume {
        bail!(
            "{} holds {earlier} point results of an earlier run of {}; pass --resume to go on from them or --restart to start over",
            plan.sweep.out_dir.display(),
            path.display()
        );
    }
    let mut todo: Vec<usize> = progress.pending.iter().copied().chain(progress.failed.iter().map(|f| f.point.index)).collect();
    todo.sort();
    if earlier > 0 {
        tracing::info!("{} of {} points already done; running the other {}", progress.done.len(), plan.points.len(), todo.len());
    }
    Ok(todo)
}

/// Runs `todo` here, then each round an ego sweep's model proposes; every point's result.
fn run_rounds(session: &Session, plan: &mut Plan, mut todo: Vec<usize>, common: &SweepCommon, quiet: bool) -> Result<Vec<SweepRow>> {
    loop {
        let rows = run_local(session, plan, &todo, common, quiet)?;
        todo = plan.advance(&rows)?;
        if todo.is_empty() {
            return Ok(rows);
        }
        if !quiet {
            let round = plan.rounds.last().expect("advance recorded one");
            println!("round {}: the model proposes {}", round.round, round.proposed.iter().map(setting_text).collect::<Vec<_>>().join("; "));
        }
    }
}

/// Runs `todo` here; every point's result (those from before included) once all have one.
fn run_local(session: &Session, plan: &Plan, todo: &[usize], common: &SweepCommon, quiet: bool) -> Result<Vec<SweepRow>> {
    let jobs = common.jobs.map_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()), |j| j as usize);
    if !quiet {
        println!(
            "sweep {}: {} settings × {} bases = {} points; {} to run, {jobs} at once",
            plan.sweep.name,
            plan.settings.len(),
            plan.bases.len(),
            plan.points.len(),
            todo.len()
        );
    }
    let bar = crate::logging::progress_bar(todo.len() as u64, "points");
    let failures = plan.run_local(session, todo, jobs, &|k, result| {
        if let Err(e) = result {
            tracing::warn!("point {k} failed: {e:#}");
        }
        bar.inc(1);
    });
    bar.finish_and_clear();
    if let Some(first) = failures.first() {
        bail!(
            "{} of {} failed (the first, point {} on {}: {}); their errors are in {}; rerun with --resume once fixed",
            failures.len(),
            count(todo.len(), "point", "points"),
            first.point.index,
            first.point.base,
            first.error.lines().next().unwrap_or_default(),
            plan.sweep.out_dir.join("points").display()
        );
    }
    Ok(plan.progress()?.done)
}

fn finish(plan: &Plan, rows: &[SweepRow], started: Option<Instant>, quiet: bool) -> Result<()> {
    let written = plan.collect(rows)?;
    if quiet {
        return Ok(());
    }
    let settings = settings(rows);
    if let Some(b) = best(&settings) {
        println!("best: setting {} ({}), objective {:.4}", b.setting, setting_text(&b.params), b.objective.unwrap_or(f64::NAN));
    }
    let took = started.map_or(String::new(), |t| format!(" in {:.1} s", t.elapsed().as_secs_f64()));
    println!(
        "{}{took}, {}; wrote {}",
        count(rows.len(), "point", "points"),
        count(field_solves(rows), "field solve", "field solves"),
        written.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
    );
    Ok(())
}

fn status(store: &Path, path: &Path) -> Result<()> {
    let sweep = Sweep::load(path)?;
    let session = Session::read_only(store, SessionOptions::default())?;
    let plan = Plan::new(&sweep, &session)?;
    let progress = plan.progress()?;
    println!(
        "sweep {}: {} points: {} done, {} failed, {} pending",
        sweep.name,
        plan.points.len(),
        progress.done.len(),
        progress.failed.len(),
        progress.pending.len()
    );
    if sweep.strategy.kind == StrategyKind::Ego {
        println!(
            "  model-based: {} of at most {} settings so far ({} initial, {} rounds proposed{})",
            plan.settings.len(),
            sweep.strategy.samples,
            sweep.strategy.initial,
            plan.rounds.len(),
            if plan.rounds_left() { "" } else { "; no round left" }
        );
    }
    for f in &progress.failed {
        println!(
            "  failed: point {} ({} on {}): {}",
            f.point.index,
            setting_text(&f.point.params),
            f.point.base,
            f.error.lines().next().unwrap_or_default()
        );
    }
    let jobs = slurm::submitted(&plan)?;
    if !jobs.is_empty() {
        let queue = slurm::queue(&jobs)?;
        for job in &jobs {
            let states: Vec<String> =
                queue.iter().filter(|(id, _)| id.split('_').next() == Some(job.id.as_str())).map(|(id, s)| format!("{id} {s}")).collect();
            let states = if states.is_empty() { "not in the queue (finished)".to_string() } else { states.join(", ") };
            println!("  slurm {} job {}: {states}", job.role, job.id);
        }
        let resume = format!("`wespr --store {} sweep {} --executor slurm --resume`", store.display(), path.display());
        if queue.is_empty() && (!progress.failed.is_empty() || !progress.pending.is_empty()) {
            let missing = progress.failed.len() + progress.pending.len();
            println!("  no job is queued and {} no result: resubmit with {resume}", count(missing, "point has", "points have"));
        } else if queue.is_empty() && plan.rounds_left() {
            println!("  no job is queued and the model has settings left to propose: go on with {resume}");
        }
    }
    if progress.pending.is_empty() && progress.failed.is_empty() {
        if !plan.rounds_left() {
            println!("  all done: {}", plan.sweep.out_dir.join("README.md").display());
        } else if jobs.is_empty() {
            println!("  the model has settings left to propose: go on with `wespr --store {} sweep {} --resume`", store.display(), path.display());
        }
    }
    Ok(())
}

pub fn tune(store: &Path, args: &TuneArgs, quiet: bool) -> Result<()> {
    let sweep = Sweep::load(&args.sweep)?;
    let train_sweep = tune::train_sweep(&sweep)?;
    if args.common.restart {
        crate::sweep::restart(&train_sweep)?;
        crate::sweep::restart(&tune::test_sweep(&sweep)?)?;
    }
    let session = args.common.session(store)?;
    let started = Instant::now();
    let mut train = Plan::new(&train_sweep, &session)?;
    let train_todo = todo(&train, &args.common, &args.sweep)?;
    let rows = run_rounds(&session, &mut train, train_todo, &args.common, quiet)?;
    train.collect(&rows)?;
    let settings = settings(&rows);
    let chosen = best(&settings).with_context(|| format!("{}: no training setting has an objective value", args.sweep.display()))?;
    let test = tune::test_plan(&sweep, &session, &chosen.params)?;
    let test_rows = run_local(&session, &test, &todo(&test, &args.common, &args.sweep)?, &args.common, quiet)?;
    test.collect(&test_rows)?;
    let of =
        |setting: usize, label| HeldOut::of(label, &test_rows.iter().filter(|r| r.setting == setting).collect::<Vec<_>>(), test.sweep.strategy.seed);
    let held_out = [of(0, "tuned"), of(1, "default")];
    let fragment = tune::fragment(&sweep, &chosen.params, chosen.objective.expect("best has one"));
    write_atomic(&sweep.out_dir.join("tuned.toml"), fragment.as_bytes())?;
    write_atomic(&sweep.out_dir.join("README.md"), tune::page(&sweep, &train, &chosen.params, &held_out).as_bytes())?;
    if !quiet {
        println!("tuned on {} points: {}", rows.len(), setting_text(&chosen.params));
        for h in &held_out {
            let ci = h.eta_ci.map_or(String::new(), |(lo, hi)| format!(" [{lo:.1}, {hi:.1}]"));
            println!(
                "held out, {}: η_r Max Dev {:.1} %{ci} over {} scenes; wind collisions WESPR {:.1} %, Base {:.1} %: {}",
                h.label,
                h.eta_mean.unwrap_or(f64::NAN),
                h.scenes,
                100.0 * h.wespr_collided.unwrap_or(f64::NAN),
                100.0 * h.base_collided.unwrap_or(f64::NAN),
                if h.wins() { "wind-aware planning wins" } else { "wind-aware planning does not win" }
            );
        }
        println!(
            "{} in {:.1} s, {}; wrote {}",
            count(rows.len() + test_rows.len(), "point", "points"),
            started.elapsed().as_secs_f64(),
            count(field_solves(&rows) + field_solves(&test_rows), "field solve", "field solves"),
            sweep.out_dir.join("README.md").display()
        );
    }
    Ok(())
}

fn setting_text(params: &crate::sweep::sample::Setting) -> String {
    if params.is_empty() {
        return "the defaults".into();
    }
    params.iter().map(|(k, v)| format!("{k} = {}", param_text(v))).collect::<Vec<_>>().join(", ")
}

fn objective_text(v: Option<f64>, missing: Option<&str>) -> String {
    match (v, missing) {
        (Some(v), _) => format!("{v:.4}"),
        (None, Some(m)) => format!("— (the summary has no {m})"),
        (None, None) => "—".into(),
    }
}
