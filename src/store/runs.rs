//! Run records: what each `wespr run` did, and per pipeline the latest artifact of every
//! stage (`latest.json`), which `status` diffs against and `gc` keeps.

use std::collections::BTreeMap;
use std::fs;
use std::path::PathBuf;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::{Store, write_atomic};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    Ran,
    Cached,
    Failed,
    /// Not run: not selected (`--only`), or an earlier stage failed.
    Skipped,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageRecord {
    pub stage: String,
    pub key: String,
    pub stage_version: String,
    pub params: Value,
    /// Upstream stage → its key.
    pub inputs: BTreeMap<String, String>,
    pub outcome: Outcome,
    pub seconds: f64,
    /// The run that produced or confirmed this entry.
    pub run_id: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub run_id: String,
    pub pipeline: String,
    pub pipeline_file: PathBuf,
    pub started: String,
    pub seconds: f64,
    pub ok: bool,
    pub error: Option<String>,
    pub stages: Vec<StageRecord>,
}

impl Store {
    fn runs_dir(&self, pipeline: &str) -> PathBuf {
        self.root().join("runs").join(pipeline)
    }

    /// The latest known artifact of every stage of `pipeline`, if it ever ran here.
    pub fn latest_run(&self, pipeline: &str) -> Result<Option<RunRecord>> {
        let path = self.runs_dir(pipeline).join("latest.json");
        match fs::read(&path) {
            Ok(bytes) => serde_json::from_slice(&bytes)
                .map(Some)
                .with_context(|| format!("{}: unreadable run record; delete it to start afresh", path.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
        }
    }

    /// Every pipeline's latest record, for `gc`.
    pub fn all_latest_runs(&self) -> Result<Vec<RunRecord>> {
        let mut records = Vec::new();
        for entry in fs::read_dir(self.root().join("runs"))? {
            let name = entry?.file_name().to_string_lossy().into_owned();
            records.extend(self.latest_run(&name)?);
        }
        Ok(records)
    }

    /// Saves `record` in the history, and folds it into `latest.json`: stages that ran or were
    /// cached replace their entry; skipped or failed ones keep the previous entry.
    pub fn record_run(&self, record: &RunRecord) -> Result<()> {
        let dir = self.runs_dir(&record.pipeline);
        write_atomic(&dir.join("history").join(format!("{}.json", record.run_id)), &serde_json::to_vec_pretty(record)?)?;
        let previous = self.latest_run(&record.pipeline)?;
        let mut latest = record.clone();
        latest.stages = record
            .stages
            .iter()
            .filter_map(|s| match s.outcome {
                Outcome::Ran | Outcome::Cached => Some(s.clone()),
                Outcome::Failed | Outcome::Skipped => previous.as_ref().and_then(|p| p.stages.iter().find(|old| old.stage == s.stage).cloned()),
            })
            .collect();
        write_atomic(&dir.join("latest.json"), &serde_json::to_vec_pretty(&latest)?)
    }
}

impl RunRecord {
    pub fn stage(&self, name: &str) -> Option<&StageRecord> {
        self.stages.iter().find(|s| s.stage == name)
    }
}
