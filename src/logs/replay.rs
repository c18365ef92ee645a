//! `[replay]`: which recorded logs a pipeline replays, resolved to files and their hashes.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::{Columns, Format, ImportOptions};

/// `[replay]` in a pipeline.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplayDoc {
    /// Glob of log files, relative to the pipeline file (e.g. "../datasets/env2/flights/*.usd").
    pub logs: String,
    /// A log format ([`Format::name`]); guessed per file when absent.
    pub format: Option<String>,
    /// Refuse a damaged log instead of replaying what could be read of it.
    #[serde(default)]
    pub strict: bool,
    /// The rigid body of motion-capture exports, or the bags' Crazyflie (as `wespr import --body`).
    #[serde(default)]
    pub body: Option<String>,
    /// The bags' LogDataGeneric variable names by topic (as `wespr import --log-vars`).
    #[serde(default)]
    pub log_vars: std::collections::BTreeMap<String, Vec<String>>,
    /// Which columns of CSV logs hold time, position, … (as `wespr import --columns`, e.g.
    /// `columns = "t=time_ms,x=pos_x,y=pos_y,z=pos_z"`).
    #[serde(default)]
    pub columns: Option<Columns>,
}

/// The resolved replay source: the matched files and their content hashes (the stage's
/// parameters, so an edited log reruns everything downstream).
#[derive(Debug, Clone, PartialEq)]
pub struct ReplaySource {
    pub pattern: String,
    pub format: Option<Format>,
    pub options: ImportOptions,
    pub files: Vec<(PathBuf, String)>,
}

impl ReplayDoc {
    pub fn resolve(&self, pipeline_dir: &Path) -> Result<ReplaySource, String> {
        let format = self.format.as_deref().map(|f| f.parse::<Format>()).transpose()?;
        let pattern = pipeline_dir.join(&self.logs);
        let pattern_text = pattern.to_string_lossy().into_owned();
        let mut files = Vec::new();
        // Hidden files (an output directory's manifest among them) are not logs, as in a shell.
        let options = glob::MatchOptions { require_literal_leading_dot: true, ..glob::MatchOptions::new() };
        for entry in glob::glob_with(&pattern_text, options).map_err(|e| format!("logs = {:?} is not a valid glob: {e}", self.logs))? {
            let path = entry.map_err(|e| format!("logs: {e}"))?;
            if path.is_file() {
                let bytes = std::fs::read(&path).map_err(|e| format!("logs: cannot read {}: {e}", path.display()))?;
                files.push((path, blake3::hash(&bytes).to_hex().to_string()));
            }
        }
        if files.is_empty() {
            return Err(format!("logs = {:?} matches no files (looked for {pattern_text})", self.logs));
        }
        files.sort();
        Ok(ReplaySource {
            pattern: self.logs.clone(),
            format,
            options: ImportOptions { strict: self.strict, body: self.body.clone(), log_vars: self.log_vars.clone(), columns: self.columns.clone() },
            files,
        })
    }
}
