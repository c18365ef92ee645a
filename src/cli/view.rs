//! `wespr view`: open an environment's Rerun recording (written by the report stage) in the Rerun
//! viewer, or send it to a viewer that is already running.

use std::ffi::OsStr;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use rerun::external::re_log_encoding::DecoderApp;
use rerun::external::re_uri::ProxyUri;
use rerun::sink::{GrpcSink, LogSink};

use crate::config::Pipeline;

/// The viewer matching the recording's encoder (the `rerun` crate is pinned to the same version).
const INSTALL: &str = "pip install rerun-sdk==0.36.3";
/// How long a running viewer may take to accept the whole recording.
const SEND_TIMEOUT: Duration = Duration::from_secs(60);
/// How long to watch a new viewer for failing to start.
const STARTUP: Duration = Duration::from_secs(1);

const VIEW_EXAMPLES: &str = "Examples:\n  \
    wespr view pipelines/env2.toml                      reports/env2/env2.rrd in a new viewer\n  \
    wespr view --rrd /tmp/env2.rrd                      any recording\n  \
    wespr view pipelines/env2.toml --connect            into a running viewer (default URL)\n  \
    wespr view pipelines/env2.toml --connect=rerun+http://host:9876/proxy\n\n\
    The viewer: pip install rerun-sdk==0.36.3 (e.g. into .venv, as in tests/interop/requirements.txt).";

#[derive(Debug, Args)]
#[command(after_help = VIEW_EXAMPLES)]
pub struct ViewArgs {
    /// Pipeline file (TOML) whose recording to open.
    #[arg(required_unless_present = "rrd")]
    pipeline: Option<PathBuf>,
    /// Open this .rrd file instead of the pipeline's.
    #[arg(long, value_name = "FILE")]
    rrd: Option<PathBuf>,
    /// Send the recording to a running viewer (or `rerun --serve-grpc`) instead of starting one;
    /// URL defaults to rerun+http://127.0.0.1:9876/proxy.
    #[arg(long, value_name = "URL", num_args = 0..=1, require_equals = true, default_missing_value = rerun::DEFAULT_CONNECT_URL)]
    connect: Option<String>,
}

pub fn view(args: &ViewArgs) -> Result<()> {
    let repo = args.pipeline.as_deref().map_or_else(|| PathBuf::from("."), repo_of);
    let rrd = match (&args.rrd, &args.pipeline) {
        (Some(rrd), _) => rrd.clone(),
        (None, Some(pipeline)) => recording_path(&Pipeline::load(pipeline)?),
        (None, None) => bail!("name a pipeline file or a recording (--rrd FILE)"),
    };
    check_recording(&rrd, args.pipeline.as_deref())?;
    match &args.connect {
        Some(url) => send(&rrd, url),
        None => {
            let viewer = find_viewer(std::env::var_os("PATH").as_deref(), &repo).ok_or_else(|| {
                anyhow!(
                    "no Rerun viewer to open {}: `rerun` is not on PATH nor in {}; install it: {INSTALL}",
                    rrd.display(),
                    repo.join(".venv/bin").display()
                )
            })?;
            let mut child = Command::new(&viewer).arg(&rrd).stdin(Stdio::null()).spawn().with_context(|| format!("start {}", viewer.display()))?;
            // A viewer that cannot open a window exits at once; one that hands the file to a viewer
            // already running exits successfully.
            std::thread::sleep(STARTUP);
            if let Some(status) = child.try_wait().with_context(|| format!("wait for {}", viewer.display()))?
                && !status.success()
            {
                bail!(
                    "{} exited at once ({status}), see its messages above; without a display, send the recording to a viewer elsewhere with --connect=URL",
                    viewer.display()
                );
            }
            println!("opened {} in {} (pid {})", rrd.display(), viewer.display(), child.id());
            Ok(())
        }
    }
}

/// The repository a pipeline file belongs to (where its `.venv` would be): the directory holding
/// its `pipelines/` directory, else the current directory.
fn repo_of(pipeline: &Path) -> PathBuf {
    match pipeline.parent() {
        Some(dir) if dir.file_name() == Some(OsStr::new("pipelines")) => match dir.parent() {
            Some(repo) if !repo.as_os_str().is_empty() => repo.to_path_buf(),
            _ => PathBuf::from("."),
        },
        _ => PathBuf::from("."),
    }
}

/// Where the report stage publishes a pipeline's recording (its `[report] dir`).
fn recording_path(pipeline: &Pipeline) -> PathBuf {
    pipeline.report_dir.join(format!("{}.rrd", pipeline.name))
}

/// A missing recording is the usual first-time mistake: say how to make it.
fn check_recording(rrd: &Path, pipeline: Option<&Path>) -> Result<()> {
    if rrd.is_file() {
        return Ok(());
    }
    match pipeline {
        Some(p) => {
            bail!("{} does not exist: run the pipeline first (wespr run {}), its report stage writes the recording", rrd.display(), p.display())
        }
        None => bail!("{} does not exist: give an .rrd file, or the pipeline (wespr view PIPELINE) after `wespr run PIPELINE`", rrd.display()),
    }
}

/// `rerun` on `path_var` (a PATH value), else `<repo>/.venv/bin/rerun`.
fn find_viewer(path_var: Option<&OsStr>, repo: &Path) -> Option<PathBuf> {
    let on_path = path_var.into_iter().flat_map(std::env::split_paths).map(|dir| dir.join("rerun"));
    on_path.chain(std::iter::once(repo.join(".venv/bin/rerun"))).find(|p| is_executable(p))
}

fn is_executable(path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        path.metadata().is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    }
    #[cfg(not(unix))]
    {
        path.is_file()
    }
}

/// Streams the file's messages (recording and blueprint) to the viewer at `url`.
fn send(rrd: &Path, url: &str) -> Result<()> {
    let uri: ProxyUri = url.parse().with_context(|| format!("--connect={url}: not a Rerun gRPC URL like {}", rerun::DEFAULT_CONNECT_URL))?;
    let sink = GrpcSink::new(uri);
    // Probe first: while it connects the client queues only a hundred messages, so sending to a
    // viewer that is not there would block instead of failing. The probe gives up after the
    // client's connect timeout (5 s).
    if let Err(e) = sink.flush_blocking(SEND_TIMEOUT) {
        // Dropping a client that never connected waits for it once more and logs an error; the
        // command is about to fail anyway.
        std::mem::forget(sink);
        bail!("no Rerun viewer at {url} ({e}): start one (`rerun`, from {INSTALL}) or leave out --connect");
    }
    let file = std::fs::File::open(rrd).with_context(|| format!("open {}", rrd.display()))?;
    let mut messages = 0usize;
    for msg in DecoderApp::decode_lazy(BufReader::new(file)) {
        sink.send(msg.with_context(|| format!("{} is not a readable Rerun recording", rrd.display()))?);
        messages += 1;
    }
    sink.flush_blocking(SEND_TIMEOUT).map_err(|e| anyhow!("{e}")).with_context(|| format!("send {} to {url}", rrd.display()))?;
    println!("sent {} ({messages} messages) to {url}", rrd.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_recording_is_in_the_pipelines_report_dir_and_the_venv_beside_pipelines() {
        assert_eq!(repo_of(Path::new("pipelines/env2.toml")), PathBuf::from("."));
        assert_eq!(repo_of(Path::new("/srv/wespr/pipelines/env2.toml")), PathBuf::from("/srv/wespr"));
        assert_eq!(repo_of(Path::new("elsewhere/env2.toml")), PathBuf::from("."), "not under pipelines/: the current directory");
        assert_eq!(repo_of(Path::new("env2.toml")), PathBuf::from("."));
        let env2 = Pipeline::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/env2.toml")).unwrap();
        assert_eq!(recording_path(&env2), Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/../reports/env2/env2.rrd"));
    }

    #[test]
    fn a_missing_recording_names_the_file_and_the_fix() {
        let pipeline = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/env2.toml");
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("reports/env2/env2.rrd");
        let args = ViewArgs { pipeline: Some(pipeline.clone()), rrd: Some(missing.clone()), connect: None };
        let message = format!("{:#}", view(&args).unwrap_err());
        assert!(message.contains(&missing.display().to_string()), "{message}");
        assert!(message.contains(&format!("wespr run {}", pipeline.display())), "{message}");

        let args = ViewArgs { pipeline: None, rrd: Some(missing.clone()), connect: None };
        let message = format!("{:#}", view(&args).unwrap_err());
        assert!(message.contains(&missing.display().to_string()) && message.contains("wespr run PIPELINE"), "{message}");
    }

    #[test]
    fn the_viewer_is_found_on_path_then_in_the_venv() {
        let dir = tempfile::tempdir().unwrap();
        let (bin, repo) = (dir.path().join("bin"), dir.path().join("repo"));
        assert_eq!(find_viewer(Some(bin.as_os_str()), &repo), None, "nothing installed");
        let venv = repo.join(".venv/bin/rerun");
        std::fs::create_dir_all(venv.parent().unwrap()).unwrap();
        std::fs::write(&venv, "#!/bin/sh\n").unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            assert_eq!(find_viewer(None, &repo), None, "a file that cannot run is no viewer");
            std::fs::set_permissions(&venv, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        assert_eq!(find_viewer(Some(bin.as_os_str()), &repo), Some(venv.clone()));
        std::fs::create_dir_all(&bin).unwrap();
        std::fs::copy(&venv, bin.join("rerun")).unwrap();
        assert_eq!(find_viewer(Some(bin.as_os_str()), &repo), Some(bin.join("rerun")), "PATH first");
    }
}
