//! The stage interface: a small struct holding its parameters, reading typed inputs from the
//! store and writing typed outputs into its pending entry.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use indicatif::ProgressBar;
use serde_json::Value;

use crate::artifact::{Artifact, InputRef, Lineage};
use crate::store::Store;

pub trait Stage: Send + Sync {
    /// Stable name: the pipeline's parameter table and the run records use it.
    fn name(&self) -> &'static str;
    /// Bump whenever the output for the same inputs and parameters changes.
    fn version(&self) -> &'static str;
    /// Upstream stages whose artifacts this one reads.
    fn inputs(&self) -> &'static [&'static str];
    /// Everything that determines the output besides the inputs; hashed into the key, and
    /// diffed field by field to explain a rerun.
    fn params(&self) -> Value;
    fn run(&self, ctx: &StageContext) -> Result<()>;
}

/// An artifact a stage reads from upstream: the stage that writes it and its type, tied together
/// so that a name cannot be read as another stage's kind of artifact.
pub struct Slot<A> {
    pub stage: &'static str,
    artifact: std::marker::PhantomData<fn() -> A>,
}

impl<A> Slot<A> {
    pub const fn new(stage: &'static str) -> Slot<A> {
        Slot { stage, artifact: std::marker::PhantomData }
    }
}

impl<A> Clone for Slot<A> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<A> Copy for Slot<A> {}

/// What a running stage may touch: its inputs, its output directory, progress.
pub struct StageContext<'a> {
    pub(crate) store: &'a Store,
    pub(crate) inputs: BTreeMap<String, InputRef>,
    pub(crate) out_dir: &'a Path,
    pub(crate) lineage: Lineage,
}

impl StageContext<'_> {
    /// Reads the artifact in `slot`.
    pub fn input<A: Artifact>(&self, slot: Slot<A>) -> Result<A> {
        let (artifact, _) = A::read(&self.store.file(self.key_of(slot.stage)?, A::FILE_NAME))?;
        Ok(artifact)
    }

    /// The store key of declared input `stage`.
    fn key_of(&self, stage: &str) -> Result<&str> {
        let input = self.inputs.get(stage).with_context(|| format!("stage {} did not declare input {stage:?}", self.lineage.producer))?;
        Ok(&input.key)
    }

    /// Reads the artifact in `slot` when its stage wrote one, None when it did not (a field stage
    /// writes its frames only when `[field] frames` asks).
    pub fn input_if_written<A: Artifact>(&self, slot: Slot<A>) -> Result<Option<A>> {
        let file = self.store.file(self.key_of(slot.stage)?, A::FILE_NAME);
        if !file.exists() {
            return Ok(None);
        }
        Ok(Some(A::read(&file)?.0))
    }

    /// Reads the artifact of store entry `key`, for a stage that names its inputs by key in its
    /// parameters (a suite's report) instead of by upstream stage.
    pub fn entry<A: Artifact>(&self, key: &str) -> Result<A> {
        Ok(A::read(&self.store.file(key, A::FILE_NAME))?.0)
    }

    /// Writes this stage's artifact; lineage is filled in here, not by the stage.
    pub fn write<A: Artifact>(&self, artifact: &A) -> Result<()> {
        artifact.write(&self.out_dir.join(A::FILE_NAME), &self.lineage)
    }

    /// Writes one of several artifacts of a kind as `<name>.<FILE_NAME>` (a stage's flights).
    pub fn write_named<A: Artifact>(&self, artifact: &A, name: &str) -> Result<()> {
        artifact.write(&self.named_path::<A>(name), &self.lineage)
    }

    /// Where [`write_named`](Self::write_named) puts artifact `name`, and the lineage it
    /// records: for an artifact written with more than its own data (a flight's surroundings).
    pub fn named_path<A: Artifact>(&self, name: &str) -> std::path::PathBuf {
        self.out_dir.join(format!("{name}.{}", A::FILE_NAME))
    }

    pub fn lineage(&self) -> &crate::artifact::Lineage {
        &self.lineage
    }

    /// Writes a plain file beside this stage's artifact, which indexes it (a report's figures).
    pub fn write_file(&self, name: &str, bytes: &[u8]) -> Result<()> {
        let plain = !name.is_empty() && !name.starts_with('.') && !name.contains(['/', '\\']) && name != "manifest.json";
        if !plain || name.ends_with(".parquet") || name.ends_with(".mcap") {
            anyhow::bail!("stage {} may not write a file named {name:?}", self.lineage.producer);
        }
        std::fs::write(self.out_dir.join(name), bytes).with_context(|| format!("cannot write {name}"))
    }

    /// Every artifact of `slot`'s kind that its stage wrote with [`Self::write_named`], by
    /// name, in name order.
    pub fn inputs_named<A: Artifact>(&self, slot: Slot<A>) -> Result<Vec<(String, A)>> {
        let dir = self.store.entry_dir(self.key_of(slot.stage)?);
        let suffix = format!(".{}", A::FILE_NAME);
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .with_context(|| format!("cannot list {}", dir.display()))?
            .filter_map(|e| e.ok()?.file_name().into_string().ok())
            .filter_map(|n| n.strip_suffix(&suffix).map(str::to_owned))
            .collect();
        names.sort();
        names.into_iter().map(|name| Ok((name.clone(), A::read(&dir.join(format!("{name}{suffix}")))?.0))).collect()
    }

    /// A progress bar for `len` steps of `what`, drawn under the run's other bars.
    pub fn progress(&self, len: u64, what: &str) -> ProgressBar {
        crate::logging::progress_bar(len, &format!("{} {what}", self.lineage.producer))
    }
}
