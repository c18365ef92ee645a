//! The Python of the interop tests: `$WESPR_PYTHON` if set, else `<crate>/.venv/bin/python`
//! (made by `.ci/run` from tests/interop/requirements.txt).
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

fn manifest_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The Python to use, or why there is none that imports `modules`.
pub fn find_python(modules: &str) -> Result<PathBuf, String> {
    let python = match std::env::var_os("WESPR_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => manifest_dir().join(".venv/bin/python"),
    };
    let probe = Command::new(&python).args(["-c", &format!("import {modules}")]).output();
    match probe {
        Err(e) => Err(format!("cannot run {} ({e})", python.display())),
        Ok(out) if !out.status.success() => Err(format!(
            "{} cannot import {modules}: {}",
            python.display(),
            String::from_utf8_lossy(&out.stderr).trim().lines().last().unwrap_or("(no output)")
        )),
        Ok(_) => Ok(python),
    }
}

/// Skips (visibly) on a developer machine; fails under CI, where the venv must exist.
pub fn python_or_skip(modules: &str) -> Option<PathBuf> {
    match find_python(modules) {
        Ok(p) => Some(p),
        Err(why) => {
            let setup = "python3 -m venv .venv && .venv/bin/pip install -r tests/interop/requirements.txt";
            if std::env::var("CI").as_deref() == Ok("true") {
                panic!("interop test needs Python with {modules}: {why}. Run .ci/run, which creates the venv ({setup}), or set WESPR_PYTHON");
            }
            // Straight to the process's stderr: libtest captures eprintln! of passing tests.
            let _ = writeln!(std::io::stderr(), "SKIPPED interop: {why}; to run it: {setup} (or set WESPR_PYTHON)");
            None
        }
    }
}
