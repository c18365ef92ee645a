//! Logs (tracing) and progress bars (indicatif) share stderr: log lines are written with the
//! bars suspended, so neither garbles the other.

use std::io::{IsTerminal, Write};
use std::sync::LazyLock;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use tracing_subscriber::EnvFilter;

static PROGRESS: LazyLock<MultiProgress> = LazyLock::new(MultiProgress::new);

/// `-q` shows errors only; `-v` adds debug, `-vv` trace. `WESPR_LOG` (an env-filter) overrides.
/// `many_runs` (a sweep's hundreds of pipeline runs) keeps the stages' info lines out unless `-v`.
pub fn init(verbose: u8, quiet: bool, many_runs: bool) {
    let level = match (quiet, verbose) {
        (true, _) => "error",
        (false, 0) => "info",
        (false, 1) => "debug",
        _ => "trace",
    };
    if quiet {
        PROGRESS.set_draw_target(ProgressDrawTarget::hidden());
    }
    let default = match (many_runs, quiet, verbose) {
        (true, false, 0) => "warn,wespr::cli=info,wespr::sweep=info".to_owned(),
        _ => format!("warn,wespr={level}"),
    };
    // Dependencies that log through the `log` facade show their errors here; without a logger
    // set, egobox's solver would install its own, writing to stdout.
    let _ = tracing_log::LogTracer::builder().with_max_level(tracing_log::log::LevelFilter::Error).init();
    let filter = EnvFilter::try_from_env("WESPR_LOG").unwrap_or_else(|_| EnvFilter::new(default));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(|| SuspendingStderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .without_time()
        .try_init();
}

struct SuspendingStderr;

impl Write for SuspendingStderr {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        PROGRESS.suspend(|| std::io::stderr().write_all(buf))?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}

/// A bar of `len` steps; drawn only on a terminal.
pub fn progress_bar(len: u64, message: &str) -> ProgressBar {
    let style = ProgressStyle::with_template("{msg:<28} [{bar:30}] {pos}/{len} ({eta})").expect("the template is valid").progress_chars("=> ");
    PROGRESS.add(ProgressBar::new(len).with_style(style).with_message(message.to_owned()))
}
