//! Mirroring a report from its store entry into a directory the user reads (`reports/<name>/`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::artifact::Artifact;
use crate::artifact::report::ReportIndex;
use crate::output_dir::{Existing, Kept, OutputDir, Overwrite, Put};
use crate::store::Store;

/// What [`publish`] did.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Published {
    pub dir: PathBuf,
    pub written: usize,
    pub unchanged: usize,
    pub removed: usize,
    /// Files left alone: edited since wespr wrote them, or never wespr's.
    pub kept: Vec<Kept>,
}

/// How far [`publish`] may go in a directory that holds files it did not write.
#[derive(Debug, Clone, Copy, Default)]
pub struct PublishOptions {
    /// Publish into a non-empty directory wespr never wrote (`--reports-into-existing`).
    pub into_existing: bool,
    /// Replace or remove report files even where they were edited or are not wespr's (`--overwrite`).
    pub overwrite: bool,
}

impl PublishOptions {
    pub const INTO_EXISTING_FLAG: &str = "--reports-into-existing";

    pub fn overwrite(self) -> Overwrite {
        Overwrite { allowed: self.overwrite, flag: "--overwrite" }
    }

    /// Refuses a directory wespr never wrote unless `ours` accepts everything in it (or the
    /// options say to go ahead).
    pub fn check_dir(self, dir: &OutputDir, ours: impl Fn(&str, &Existing) -> bool) -> Result<()> {
        if self.into_existing || self.overwrite {
            return Ok(());
        }
        dir.refuse_foreign(ours, Self::INTO_EXISTING_FLAG)
    }
}

/// Mirrors the report in store entry `key` into `dir`: writes what differs (atomically, each file
/// checked against the index) and removes the report files it published there before that the
/// index no longer lists. It never touches a file it did not write or one edited since
/// ([`OutputDir`]), and a directory it never wrote must hold nothing but the report's own bytes.
pub fn publish(store: &Store, key: &str, dir: &Path, options: PublishOptions) -> Result<Published> {
    let (index, _) = ReportIndex::read(&store.file(key, ReportIndex::FILE_NAME))?;
    let mut out = OutputDir::open(dir).context("the report directory")?;
    let overwrite = options.overwrite();
    options
        .check_dir(&out, |name, existing| index.files.iter().any(|f| f.name == name && *existing == Existing::File { blake3: f.blake3.clone() }))?;
    let mut done = Published { dir: dir.to_owned(), ..Published::default() };
    for f in &index.files {
        let from_store = || {
            let bytes = std::fs::read(store.file(key, &f.name)).with_context(|| format!("report file {} is missing from the store", f.name))?;
            if blake3::hash(&bytes).to_hex().as_str() != f.blake3 {
                anyhow::bail!("report file {} in the store does not match its index; run `wespr run --force --only report`", f.name);
            }
            Ok(bytes)
        };
        match out.put_hashed(&f.name, &f.blake3, from_store, overwrite)? {
            Put::Written => done.written += 1,
            Put::Unchanged => done.unchanged += 1,
            Put::Kept(k) => done.kept.push(k),
        }
    }
    let (removed, kept) = out.remove_stale(|name| index.files.iter().any(|f| f.name == name), overwrite)?;
    done.removed = removed;
    done.kept.extend(kept);
    out.save()?;
    Ok(done)
}
