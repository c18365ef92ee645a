//! The command line: parsing, dispatch, and the one-line error every failure ends with.

mod bench;
mod calibrate;
mod capture;
mod convergence;
mod export;
mod families;
mod gc;
mod import;
mod inspect;
mod run;
mod scenes;
mod sweep;
mod validate;
mod view;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};

use crate::config::{ConfigError, Pipeline};

#[derive(Debug, Parser)]
#[command(
    name = "wespr",
    version,
    about = "Wind-aware quadrotor planning and experiment replay",
    long_about = "Wind-aware quadrotor planning and experiment replay.\n\n\
        A pipeline file names a scene and parameters for each stage (scene → grid → …). Every stage \
        writes a versioned Parquet or MCAP artifact into a content-addressed store, so rerunning an \
        unchanged pipeline recomputes nothing and a changed parameter recomputes only what depends on it.",
    after_help = "Start with: wespr run pipelines/env2.toml"
)]
pub struct Cli {
    /// More log output (-v debug, -vv trace); WESPR_LOG=<filter> overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Errors only: no logs, no progress bars, no run summary.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Artifact store: a directory, or s3://bucket/prefix for one shared through S3-compatible
    /// object storage (AWS_* variables for credentials and endpoint; copied locally into
    /// WESPR_CACHE, default ~/.cache/wespr/).
    #[arg(long, global = true, env = "WESPR_STORE", default_value = ".wespr")]
    store: PathBuf,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a pipeline, recomputing only stages whose inputs or parameters changed, and publish
    /// its report; or run a suite (pipelines/all.toml): each of its pipelines, then the tables
    /// across environments.
    Run(run::RunArgs),
    /// Run the suite of every environment and rebuild reports/ (same as `wespr run pipelines/all.toml`).
    Report(run::ReportArgs),
    /// Replay recorded flight logs through a pipeline: recompute the field and both paths with the
    /// current code, compare each log's setpoints with them, and rebuild metrics and the report
    /// (under <pipeline name>-replay, beside the simulated run's).
    Replay(run::ReplayArgs),
    /// Show each stage as fresh or stale, and why.
    Status {
        /// Pipeline file (TOML).
        pipeline: PathBuf,
    },
    /// Print the stage graph.
    Dag {
        /// Pipeline file (TOML).
        pipeline: PathBuf,
        #[arg(long, value_enum, default_value_t = DagFormat::Text)]
        format: DagFormat,
    },
    /// Describe an artifact: schema, version, lineage, columns and a summary.
    Inspect {
        /// A .parquet/.mcap file, a store key (or unique prefix), or PIPELINE:STAGE for the
        /// latest artifact of a stage (e.g. env2:grid).
        artifact: String,
    },
    /// Write an artifact in another tool's format: a wind field as VTK for ParaView or meshio, a
    /// flight as a Crazyflie uSD log.
    Export(export::ExportArgs),
    /// Import recorded flight logs (uSD deck, cfclient CSV, rosbag2 MCAP, motion-capture CSV) as
    /// wespr flight files.
    Import(import::ImportArgs),
    /// Synthetic captures for the perception path: a scene rendered as a point cloud and as an
    /// overhead depth image, with tags, ready for a pipeline's `[scene] capture`.
    Capture(capture::CaptureArgs),
    /// Generated families of scenes (a jet across the route with a calm lane, a headwind with a
    /// shelter, a tailwind corridor, weak wind, random arenas), each with a pipeline, for judging
    /// the planner over many scenes.
    Scenes(scenes::ScenesArgs),
    /// Sweep parameters over base pipelines or generated scenes: each point (a setting on a base)
    /// runs through the store up to its metrics, so points that change only cost weights share
    /// the field; results go to <[output] dir>/<name>/: sweep.parquet (a row per point), README.md
    /// (the best setting, every setting ranked, the objective's landscape).
    ///
    /// `--resume` goes on after an interruption, `--executor slurm` submits job arrays, and
    /// `wespr sweep status SWEEP` says how far a sweep is.
    Sweep(sweep::SweepArgs),
    /// Tune parameters on training scenes and judge them on held-out ones: the sweep picks the
    /// setting with the lowest objective on its [scenes], then runs it and the defaults on [test]
    /// and reports η_r (with a bootstrap interval over scenes) and collisions against Base, and
    /// whether wind-aware planning wins there; the setting goes to tuned.toml.
    Tune(sweep::TuneArgs),
    /// Check the wind solver against analytic solutions and published benchmarks.
    Validate(validate::ValidateArgs),
    /// Grid-convergence study: solve each pipeline's field at several cell edges (over the same
    /// flow time) and show what a coarser one changes in what the planner sees: the wind and cost
    /// at the cost map's cells, the planned paths (Fréchet distance) and the flight metrics.
    ///
    /// Each cell edge runs as a variant of the pipeline, <name>-field-<mm>mm, through the store up
    /// to its metrics (no report), so a second study reuses every field.
    Convergence(convergence::ConvergenceArgs),
    /// Measure performance (MLUPS of the wind solver).
    Bench(bench::BenchArgs),
    /// Fit a fan's inlet speed to anemometer readings along its jet and report the RMS error.
    ///
    /// The fan blows east from the middle of a wall into a 2 m wide domain, open on its other three
    /// sides and reaching 0.5 m past the farthest probe; u_lb, the reference length and the
    /// collision model are the [field] defaults. The lattice flow does not depend on the inlet
    /// speed, so each simulation yields the best inlet speed in closed form; --fit-width and
    /// --fit-re add one simulation per outlet width and Reynolds number of a small grid and keep
    /// the one with the lowest RMS error.
    CalibrateFan(calibrate::CalibrateArgs),
    /// Open an environment's Rerun recording (reports/<name>/<name>.rrd) in the Rerun viewer.
    ///
    /// The report stage of `wespr run` writes the recording to reports/<name>/<name>.rrd, <name> being
    /// the pipeline's name and reports/ lying beside the pipelines/ directory of the pipeline file (in
    /// the current directory when the file is elsewhere). The viewer is `rerun` on PATH, else
    /// .venv/bin/rerun of that repository; it starts in the background and wespr returns at once.
    View(view::ViewArgs),
    /// Remove artifacts that no pipeline's latest run references, and leftovers of crashed runs.
    Gc {
        /// List what would be removed, remove nothing.
        #[arg(long)]
        dry_run: bool,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum DagFormat {
    Text,
    Dot,
    Mermaid,
}

pub fn main() -> ExitCode {
    // Like other command-line tools, end quietly when the reader of stdout goes away
    // (`wespr validate | head`) instead of panicking on the failed write.
    #[cfg(unix)]
    // SAFETY: called before any thread starts; SIG_DFL is a valid disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    crate::logging::init(cli.verbose, cli.quiet, matches!(cli.command, Command::Sweep(_) | Command::Tune(_)));
    match dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // An error may quote a file's own bytes (a TSV line, a name with an escape sequence).
            eprintln!("error: {}", crate::text::printable(&format!("{e:#}")));
            if let Some(snippet) = e.downcast_ref::<ConfigError>().and_then(|c| c.snippet.as_ref()) {
                eprintln!("{snippet}");
            }
            ExitCode::FAILURE
        }
    }
}

fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run(args) => run::run(&cli.store, &args, cli.quiet),
        Command::Report(args) => run::report(&cli.store, &args, cli.quiet),
        Command::Replay(args) => run::replay(&cli.store, &args, cli.quiet),
        Command::Status { pipeline } => run::status(&cli.store, &pipeline),
        Command::Dag { pipeline, format } => {
            let pipeline = Pipeline::load(&pipeline)?;
            let dag = crate::run::dag(&pipeline)?;
            let text = match format {
                DagFormat::Text => dag.to_text(),
                DagFormat::Dot => dag.to_dot(&pipeline.name),
                DagFormat::Mermaid => dag.to_mermaid(),
            };
            print!("{text}");
            Ok(())
        }
        Command::Inspect { artifact } => inspect::inspect(&cli.store, &artifact),
        Command::Export(args) => export::export(&cli.store, &args, cli.quiet),
        Command::Import(args) => import::import(&args, cli.quiet),
        Command::Gc { dry_run } => gc::gc(&cli.store, dry_run),
        Command::Bench(args) => bench::bench(&args),
        Command::Convergence(args) => convergence::convergence(&cli.store, &args),
        Command::CalibrateFan(args) => calibrate::calibrate_fan(&args),
        Command::Validate(args) => validate::validate(&args),
        Command::Capture(args) => capture::capture(&args),
        Command::Scenes(args) => scenes::scenes(&args, cli.quiet),
        Command::Sweep(args) => sweep::sweep(&cli.store, &args, cli.quiet),
        Command::Tune(args) => sweep::tune(&cli.store, &args, cli.quiet),
        Command::View(args) => view::view(&args),
    }
}

fn short(key: &str) -> &str {
    &key[..12.min(key.len())]
}
