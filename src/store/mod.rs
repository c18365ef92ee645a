//! The content-addressed artifact store (default `.wespr/`).
//!
//! Layout: `objects/<k0k1>/<key>/` holds one stage output — its files plus `manifest.json`
//! with their content hashes; `tmp/` holds entries being written, each beside a `.lock` file
//! its writer holds; `runs/` the run records; `lock` is shared by runs and held alone by `gc`.
//! An entry appears by one directory rename, so a reader sees a complete entry or none. Several
//! processes may run in one store at once (a sweep's points, a cluster's tasks): stages are
//! deterministic, so two writers of one key write the same data (their artifacts differ at most
//! in creation times) and the second keeps the first's entry.

pub mod lock;
pub mod remote;
pub mod runs;

use std::fs::{self, File};
use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

pub use lock::{Access, StoreLock};

const MANIFEST: &str = "manifest.json";
/// A pending entry `tmp/<key>-<random>/` is locked through `tmp/<key>-<random>.lock`.
const LOCK_EXTENSION: &str = "lock";

pub struct Store {
    root: PathBuf,
    /// The shared store this one caches (`--store s3://…`); entries are fetched from it when
    /// missing here and uploaded to it when committed.
    remote: Option<remote::Remote>,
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
/// Its writer holds `<dir>.lock` while it lives, so [`Store::clean_tmp`] leaves it alone.
pub struct PendingEntry {
    key: String,
    stage: String,
    dir: PathBuf,
    lock: Option<(File, PathBuf)>,
}

impl PendingEntry {
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Gives up the entry as a crashed writer would: directory and lock file stay behind.
    #[cfg(test)]
    fn abandon(mut self) {
        self.lock = None;
    }
}

impl Drop for PendingEntry {
    fn drop(&mut self) {
        if let Some((_file, path)) = self.lock.take() {
            let _ = fs::remove_dir_all(&self.dir);
            let _ = fs::remove_file(path);
        }
    }
}

impl Store {
    /// A directory, or `s3://bucket/prefix` (cached locally in [`remote::Remote::default_cache`]).
    pub fn open(location: &Path) -> Result<Store> {
        match location.to_str().filter(|l| l.contains("://")) {
            Some(url) => {
                let remote = remote::Remote::open(url)?;
                let mut store = Store::open(&remote::Remote::default_cache(url))?;
                store.remote = Some(remote);
                Ok(store)
            }
            None => {
                for sub in ["objects", "tmp", "runs"] {
                    fs::create_dir_all(location.join(sub)).with_context(|| format!("cannot create the store at {}", location.display()))?;
                }
                Ok(Store { root: location.to_owned(), remote: None })
            }
        }
    }

    /// How messages name the store: its directory, or the shared store's URL and the local copy.
    pub fn describe(&self) -> String {
        match &self.remote {
            Some(r) => format!("{} (local copy {})", r.url(), self.root.display()),
            None => self.root.display().to_string(),
        }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Waits for, then holds, the store's lock: `Shared` to run stages, `Exclusive` to remove entries.
    pub fn lock(&self, access: Access) -> Result<StoreLock> {
        StoreLock::acquire(&self.root.join("lock"), access)
    }

    pub fn entry_dir(&self, key: &str) -> PathBuf {
        self.root.join("objects").join(&key[..2]).join(key)
    }

    pub fn file(&self, key: &str, name: &str) -> PathBuf {
        self.entry_dir(key).join(name)
    }

    /// Checks an entry against its manifest, rehashing every file; an entry missing here is
    /// fetched from the shared store, if there is one and it has it.
    pub fn verify(&self, key: &str) -> EntryState {
        let local = self.verify_local(key);
        let Some(remote) = self.remote.as_ref().filter(|_| !matches!(local, EntryState::Valid(_))) else { return local };
        match remote.manifest(key) {
            Ok(None) => local,
            Err(reason) => EntryState::Corrupt(format!("{}: {reason}", remote.url())),
            Ok(Some(manifest)) => {
                let fetched = self.begin(key, &manifest.stage).map_err(|e| format!("{e:#}")).and_then(|pending| {
                    remote.download(&manifest, pending.dir())?;
                    self.commit_local(pending, false).map_err(|e| format!("{e:#}"))
                });
                match fetched {
                    Ok(m) => EntryState::Valid(m),
                    Err(reason) => EntryState::Corrupt(format!("{}: {reason}", remote.url())),
                }
            }
        }
    }

    fn verify_local(&self, key: &str) -> EntryState {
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
        let tmp = self.root.join("tmp");
        let context = || format!("cannot create a temporary entry in {}", tmp.display());
        // The lock first, then the directory: a directory whose lock can be taken has no writer.
        let (file, lock_path) = tempfile::Builder::new()
            .prefix(&format!("{key}-"))
            .suffix(&format!(".{LOCK_EXTENSION}"))
            .tempfile_in(&tmp)
            .with_context(context)?
            .keep()?;
        file.lock().with_context(context)?;
        let dir = lock_path.with_extension("");
        fs::create_dir(&dir).with_context(context)?;
        Ok(PendingEntry { key: key.to_owned(), stage: stage.to_owned(), dir, lock: Some((file, lock_path)) })
    }

    /// Hashes and syncs the pending files, writes the manifest, and renames the entry into place.
    /// If another writer committed a valid entry for the key meanwhile, theirs stays (a reader
    /// may be using it; artifacts of one key differ only in their creation times) and its
    /// manifest is returned; a corrupt one is replaced. With a shared store, the entry is then
    /// uploaded to it on the same terms.
    pub fn commit(&self, pending: PendingEntry) -> Result<Manifest> {
        self.put(pending, false)
    }

    /// [`Store::commit`] that replaces a valid entry too: a forced rerun's.
    pub fn replace(&self, pending: PendingEntry) -> Result<Manifest> {
        self.put(pending, true)
    }

    fn put(&self, pending: PendingEntry, replace: bool) -> Result<Manifest> {
        let manifest = self.commit_local(pending, replace)?;
        if let Some(remote) = &self.remote {
            remote.upload(&manifest, &self.entry_dir(&manifest.key), replace)?;
        }
        Ok(manifest)
    }

    fn commit_local(&self, pending: PendingEntry, replace: bool) -> Result<Manifest> {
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
        let existing = self.verify_local(&pending.key);
        match existing {
            EntryState::Valid(theirs) if !replace || theirs.content_hash() == manifest.content_hash() => return Ok(theirs),
            EntryState::Missing => {}
            _ => {
                // Moved aside in one rename, so no reader sees half of it; a crash after this
                // leaves the key missing, which the next run recomputes, and the old copy in tmp/.
                let aside = tempfile::Builder::new().prefix(&format!("{}-replaced-", pending.key)).tempdir_in(self.root.join("tmp"))?;
                let aside = aside.keep().join("entry");
                fs::rename(&target, &aside).with_context(|| format!("cannot replace {}", target.display()))?;
                let _ = fs::remove_dir_all(aside.parent().expect("inside its temporary directory"));
            }
        }
        match fs::rename(&pending.dir, &target) {
            Ok(()) => {}
            // Another writer's entry landed between the check and the rename.
            Err(e) => match self.verify_local(&pending.key) {
                EntryState::Valid(theirs) => return Ok(theirs),
                _ => return Err(e).with_context(|| format!("cannot move {} into place", target.display())),
            },
        }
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

    /// Removes what crashed writers left in `tmp/`: entries whose lock no live writer holds.
    /// Entries other processes are writing stay. Returns how many entries it removed.
    pub fn clean_tmp(&self) -> Result<usize> {
        let tmp = self.root.join("tmp");
        let held = |lock: &Path| File::open(lock).is_ok_and(|f| f.try_lock().is_err());
        let mut removed = 0;
        for entry in fs::read_dir(&tmp)? {
            let path = entry?.path();
            // Lock files go with their entries, or in the pass below.
            if path.extension().is_some_and(|e| e == LOCK_EXTENSION) || held(&path.with_extension(LOCK_EXTENSION)) {
                continue;
            }
            if path.is_dir() { fs::remove_dir_all(&path) } else { fs::remove_file(&path) }
                .with_context(|| format!("cannot remove {}", path.display()))?;
            let _ = fs::remove_file(path.with_extension(LOCK_EXTENSION));
            removed += 1;
        }
        // A lock without its entry: a writer that died before creating it, or after committing.
        for entry in fs::read_dir(&tmp)? {
            let path = entry?.path();
            if path.extension().is_some_and(|e| e == LOCK_EXTENSION) && !path.with_extension("").exists() && !held(&path) {
                let _ = fs::remove_file(&path);
            }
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
    synced_temp(path, bytes)?.persist(path).with_context(|| format!("cannot write {}", path.display()))?;
    sync_dir(path.parent().unwrap_or(Path::new(".")))
}

/// [`write_atomic`], but only if `path` does not exist yet: whether this call wrote it (false:
/// another writer's file is there, untouched).
pub fn write_new(path: &Path, bytes: &[u8]) -> Result<bool> {
    match synced_temp(path, bytes)?.persist_noclobber(path) {
        Ok(_) => sync_dir(path.parent().unwrap_or(Path::new("."))).map(|()| true),
        Err(e) if e.error.kind() == std::io::ErrorKind::AlreadyExists => Ok(false),
        Err(e) => Err(e.error).with_context(|| format!("cannot write {}", path.display())),
    }
}

/// `bytes` in a synced temporary file beside `path`.
fn synced_temp(path: &Path, bytes: &[u8]) -> Result<tempfile::NamedTempFile> {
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
    Ok(tmp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_new_leaves_an_existing_file_as_it_is() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/round.json");
        assert!(write_new(&path, b"first").unwrap());
        assert!(!write_new(&path, b"second").unwrap());
        assert_eq!(fs::read(&path).unwrap(), b"first");
        assert_eq!(fs::read_dir(path.parent().unwrap()).unwrap().count(), 1, "no temporary file left");
    }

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
        // A crash: the temporary directory and its lock file outlive the process.
        pending.abandon();
        assert_eq!(store.clean_tmp().unwrap(), 1);
        assert!(store.keys().unwrap().is_empty());
        assert_eq!(fs::read_dir(store.root().join("tmp")).unwrap().count(), 0, "the lock file goes too");
    }

    /// A second process opening the store removes only what crashed writers left.
    #[test]
    fn cleaning_leaves_entries_a_live_writer_holds() {
        let (_d, store) = store();
        let live = store.begin(KEY, "grid").unwrap();
        fs::write(live.dir().join("grid.parquet"), b"payload").unwrap();
        store.begin("ff00ff00", "grid").unwrap().abandon();
        assert_eq!(store.clean_tmp().unwrap(), 1);
        assert!(live.dir().join("grid.parquet").exists());
        store.commit(live).unwrap();
        assert!(matches!(store.verify(KEY), EntryState::Valid(_)));
        assert_eq!(fs::read_dir(store.root().join("tmp")).unwrap().count(), 0);
    }

    /// Two writers of one key: the second keeps the first's entry (a reader of it is
    /// undisturbed; their bytes differ at most in creation times); a forced rerun replaces it.
    #[test]
    fn a_second_writer_of_a_key_keeps_the_first_entry_and_a_forced_one_replaces_it() {
        let (_d, store) = store();
        let write = |bytes: &[u8]| {
            let pending = store.begin(KEY, "grid").unwrap();
            fs::write(pending.dir().join("grid.parquet"), bytes).unwrap();
            pending
        };
        let (first, second) = (write(b"payload"), write(b"payload"));
        let manifest = store.commit(first).unwrap();
        let reader = File::open(store.file(KEY, "grid.parquet")).unwrap();
        let ino = |f: &File| std::os::unix::fs::MetadataExt::ino(&f.metadata().unwrap());
        store.commit(second).unwrap();
        assert_eq!(ino(&File::open(store.file(KEY, "grid.parquet")).unwrap()), ino(&reader), "the first entry stays");
        assert_eq!(store.commit(write(b"created later")).unwrap().content_hash(), manifest.content_hash(), "theirs is returned");
        assert!(matches!(store.verify(KEY), EntryState::Valid(m) if m.content_hash() == manifest.content_hash()));

        let replaced = store.replace(write(b"other")).unwrap();
        assert_ne!(replaced.content_hash(), manifest.content_hash());
        assert_eq!(fs::read(store.file(KEY, "grid.parquet")).unwrap(), b"other");
        assert_eq!(fs::read_dir(store.root().join("tmp")).unwrap().count(), 0);
    }

    #[test]
    fn an_entry_without_output_is_refused() {
        let (_d, store) = store();
        let pending = store.begin(KEY, "grid").unwrap();
        assert!(store.commit(pending).unwrap_err().to_string().contains("wrote no output"));
        assert!(matches!(store.verify(KEY), EntryState::Missing));
    }
}
