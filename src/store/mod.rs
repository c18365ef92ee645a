//! The content-addressed artifact store (default `.wespr/`).
//!
//! Layout: `objects/<k0k1>/<key>/` holds one stage output — its files plus `manifest.json`
//! with their content hashes; `tmp/` holds entries being written; `runs/` the run records;
//! `lock` serialises writers. An entry appears by one directory rename, so a reader sees a
//! complete entry or none.

pub mod lock;
pub mod runs;

use std::fs::{self, File};
use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

pub use lock::StoreLock;

const MANIFEST: &str = "manifest.json";

pub struct Store {
    root: PathBuf,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub key: String,
    pub stage: String,
    pub created: String,
    pub files: Vec<FileEntry>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileEntry {
    pub name: String,
    pub bytes: u64,
    pub blake3: String,
}

impl Manifest {
    /// One hash over all files of the entry: what downstream lineage records.
    pub fn content_hash(&self) -> String {
        let mut h = blake3::Hasher::new();
        for f in &self.files {
            h.update(f.name.as_bytes()).update(b"\0").update(f.blake3.as_bytes()).update(b"\n");
        }
        h.finalize().to_hex().to_string()
    }

    pub fn bytes(&self) -> u64 {
        self.files.iter().map(|f| f.bytes).sum()
    }
}

/// What the store holds under a key.
#[derive(Debug)]
pub enum EntryState {
    Missing,
    Valid(Manifest),
    /// Present but not trustworthy; the reason says what failed.
    Corrupt(String),
}

/// An entry being written: a private directory under `tmp/`, removed if dropped uncommitted.
pub struct PendingEntry {
    key: String,
    stage: String,
    dir: tempfile::TempDir,
}

impl PendingEntry {
    pub fn dir(&self) -> &Path {
        self.dir.path()
    }
}

impl Store {
    pub fn open(root: &Path) -> Result<Store> {
        for sub in ["objects", "tmp", "runs"] {
            fs::create_dir_all(root.join(sub)).with_context(|| format!("cannot create the store at {}", root.display()))?;
        }
        Ok(Store { root: root.to_owned() })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Waits for, then holds, the store's writer lock.
    pub fn lock(&self) -> Result<StoreLock> {
        StoreLock::acquire(&self.root.join("lock"))
    }

    pub fn entry_dir(&self, key: &str) -> PathBuf {
        self.root.join("objects").join(&key[..2]).join(key)
    }

    pub fn file(&self, key: &str, name: &str) -> PathBuf {
        self.entry_dir(key).join(name)
    }

    /// Checks an entry against its manifest, rehashing every file.
    pub fn verify(&self, key: &str) -> EntryState {
        let dir = self.entry_dir(key);
        if !dir.exists() {
            return EntryState::Missing;
        }
        let manifest: Manifest =
            match fs::read(dir.join(MANIFEST)).map_err(|e| e.to_string()).and_then(|b| serde_json::from_slice(&b).map_err(|e| e.to_string())) {
                Ok(m) => m,
                Err(e) => return EntryState::Corrupt(format!("unreadable manifest ({e})")),
            };
        for f in &manifest.files {
            match hash_file(&dir.join(&f.name)) {
                Ok((hash, _)) if hash == f.blake3 => {}
                Ok(_) => return EntryState::Corrupt(format!("{} does not match its content hash", f.name)),
                Err(e) => return EntryState::Corrupt(format!("{} is unreadable ({e:#})", f.name)),
            }
        }
        EntryState::Valid(manifest)
    }

    /// Starts a new entry for `key`; nothing is visible until [`Store::commit`].
    pub fn begin(&self, key: &str, stage: &str) -> Result<PendingEntry> {
        let dir = tempfile::Builder::new()
            .prefix(&format!("{key}-"))
            .tempdir_in(self.root.join("tmp"))
            .with_context(|| format!("cannot create a temporary entry in {}", self.root.join("tmp").display()))?;
        Ok(PendingEntry { key: key.to_owned(), stage: stage.to_owned(), dir })
    }

    /// Hashes and syncs the pending files, writes the manifest, and renames the entry into place.
    pub fn commit(&self, pending: PendingEntry) -> Result<Manifest> {
        let mut files = Vec::new();
        for entry in fs::read_dir(pending.dir())? {
            let entry = entry?;
            let name = entry.file_name().into_string().map_err(|n| anyhow::anyhow!("non-UTF-8 file name {n:?}"))?;
            if !entry.file_type()?.is_file() {
                bail!("stage {} wrote {name:?}, which is not a plain file", pending.stage);
            }
            File::open(entry.path())?.sync_all()?;
            let (blake3, bytes) = hash_file(&entry.path())?;
            files.push(FileEntry { name, bytes, blake3 });
        }
        if files.is_empty() {
            bail!("stage {} wrote no output", pending.stage);
        }
        files.sort_by(|a, b| a.name.cmp(&b.name));
        let manifest = Manifest {
            key: pending.key.clone(),
            stage: pending.stage.clone(),
            created: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
            files,
        };
        let manifest_path = pending.dir().join(MANIFEST);
        fs::write(&manifest_path, serde_json::to_vec_pretty(&manifest)?)?;
        File::open(&manifest_path)?.sync_all()?;
        sync_dir(pending.dir())?;

        let target = self.entry_dir(&pending.key);
        let parent = target.parent().expect("entries live under objects/");
        fs::create_dir_all(parent)?;
        if target.exists() {
            // A forced rerun or a corrupt entry: the new one replaces it. A crash between the
            // two steps leaves the key missing, which the next run simply recomputes.
            fs::remove_dir_all(&target).with_context(|| format!("cannot replace {}", target.display()))?;
        }
        let tmp = pending.dir.keep();
        fs::rename(&tmp, &target).with_context(|| format!("cannot move {} into place", target.display()))?;
        sync_dir(parent)?;
        Ok(manifest)
    }

    /// Every key with an entry directory (valid or not).
    pub fn keys(&self) -> Result<Vec<String>> {
        let mut keys = Vec::new();
        for shard in fs::read_dir(self.root.join("objects"))? {
            for entry in fs::read_dir(shard?.path())? {
                keys.push(entry?.file_name().to_string_lossy().into_owned());
            }
        }
        keys.sort();
        Ok(keys)
    }

    /// Bytes on disk under an entry (manifest or not), for `gc`'s report.
    pub fn entry_bytes(&self, key: &str) -> u64 {
        fs::read_dir(self.entry_dir(key)).into_iter().flatten().filter_map(|e| e.ok()?.metadata().ok()).map(|m| m.len()).sum()
    }

    pub fn remove(&self, key: &str) -> Result<()> {
        fs::remove_dir_all(self.entry_dir(key)).with_context(|| format!("cannot remove entry {key}"))
    }

    /// Removes entries left in `tmp/` by a crashed run. Call with the lock held.
    pub fn clean_tmp(&self) -> Result<usize> {
        let mut removed = 0;
        for entry in fs::read_dir(self.root.join("tmp"))? {
            let path = entry?.path();
            if path.is_dir() { fs::remove_dir_all(&path) } else { fs::remove_file(&path) }
                .with_context(|| format!("cannot remove {}", path.display()))?;
            removed += 1;
        }
        Ok(removed)
    }

    /// The one key starting with `prefix`.
    pub fn resolve_prefix(&self, prefix: &str) -> Result<String> {
        let matches: Vec<_> = self.keys()?.into_iter().filter(|k| k.starts_with(prefix)).collect();
        match matches.as_slice() {
            [key] => Ok(key.clone()),
            [] => bail!("no artifact in {} has a key starting with {prefix:?}", self.root.display()),
            _ => bail!("{} artifacts have keys starting with {prefix:?}; give more characters", matches.len()),
        }
    }
}

fn hash_file(path: &Path) -> Result<(String, u64)> {
    let mut file = File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let mut hasher = blake3::Hasher::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut total = 0u64;
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
        total += n as u64;
    }
    Ok((hasher.finalize().to_hex().to_string(), total))
}

fn sync_dir(dir: &Path) -> Result<()> {
    File::open(dir).and_then(|d| d.sync_all()).with_context(|| format!("cannot sync {}", dir.display()))
}

/// How [`write_atomic`]'s temporary files begin, so that one a crash left behind is known for
/// wespr's (and not mistaken for a user's file in a directory wespr writes into).
pub const TMP_PREFIX: &str = ".wespr-tmp-";

/// Writes `bytes` to `path` so that a reader sees the old file or the new one, never half.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(dir)?;
    let mut tmp = tempfile::Builder::new().prefix(TMP_PREFIX).tempfile_in(dir)?;
    std::io::Write::write_all(&mut tmp, bytes)?;
    // Temporary files are private (0600); the result is an ordinary file for other tools.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file().set_permissions(fs::Permissions::from_mode(0o644))?;
    }
    tmp.as_file().sync_all()?;
    tmp.persist(path).with_context(|| format!("cannot write {}", path.display()))?;
    sync_dir(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn store() -> (tempfile::TempDir, Store) {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        (dir, store)
    }

    const KEY: &str = "ab12cd34ef";

    #[test]
    fn committed_entries_verify_and_tampering_is_detected() {
        let (_d, store) = store();
        let pending = store.begin(KEY, "grid").unwrap();
        fs::write(pending.dir().join("grid.parquet"), b"payload").unwrap();
        let manifest = store.commit(pending).unwrap();
        assert!(matches!(store.verify(KEY), EntryState::Valid(m) if m == manifest));
        assert_eq!(store.keys().unwrap(), vec![KEY.to_string()]);
        assert_eq!(store.resolve_prefix("ab1").unwrap(), KEY);

        fs::write(store.file(KEY, "grid.parquet"), b"pay1oad").unwrap();
        assert!(matches!(store.verify(KEY), EntryState::Corrupt(r) if r.contains("content hash")));
    }

    #[test]
    fn uncommitted_entries_are_invisible_and_cleaned() {
        let (_d, store) = store();
        let pending = store.begin(KEY, "grid").unwrap();
        fs::write(pending.dir().join("grid.parquet"), b"half").unwrap();
        assert!(matches!(store.verify(KEY), EntryState::Missing));
        // A crash: the temporary directory outlives the process.
        let _ = pending.dir.keep();
        assert_eq!(store.clean_tmp().unwrap(), 1);
        assert!(store.keys().unwrap().is_empty());
    }

    #[test]
    fn an_entry_without_output_is_refused() {
        let (_d, store) = store();
        let pending = store.begin(KEY, "grid").unwrap();
        assert!(store.commit(pending).unwrap_err().to_string().contains("wrote no output"));
        assert!(matches!(store.verify(KEY), EntryState::Missing));
    }
}
