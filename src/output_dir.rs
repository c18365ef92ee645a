//! Writing into a directory the user named (`reports/<pipeline>/`, `import --out`,
//! `export usd --out-dir`, `capture render --out`). Such a directory may hold the user's own
//! files, so wespr keeps a manifest there ([`MANIFEST`]: each file it wrote, with the BLAKE3 of
//! the bytes) and replaces or removes a file only while it still holds exactly what wespr wrote.
//!
//! Every doubt resolves towards keeping a file: a file the manifest does not list is the user's,
//! one whose bytes differ from the manifest was edited, and anything that is not a regular file
//! (a symlink above all) is never read through, replaced or removed. The manifest is saved after
//! the writes, so a crash in between leaves new files unlisted: kept, never wrongly deleted.

use std::collections::BTreeMap;
use std::fmt;
use std::fs;
use std::io::ErrorKind;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use crate::store::{TMP_PREFIX, write_atomic};

/// The manifest's file name in each directory wespr writes into.
pub const MANIFEST: &str = ".wespr-manifest.json";

/// A user-named directory, and what wespr has written into it.
#[derive(Debug)]
pub struct OutputDir {
    path: PathBuf,
    /// The manifest as read (None: there was none, so every file here is the user's) …
    listed: Option<BTreeMap<String, String>>,
    /// … and as it will be saved: file name → BLAKE3 (hex) of the bytes wespr wrote.
    written: BTreeMap<String, String>,
}

#[derive(Serialize, Deserialize)]
struct ManifestDoc {
    /// Says what the file is to someone who finds it.
    written_by: String,
    version: u32,
    files: BTreeMap<String, String>,
}

const MANIFEST_VERSION: u32 = 1;

/// What is at a name in the directory, read without following a symlink.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Existing {
    Absent,
    File {
        blake3: String,
    },
    Dir,
    /// A symlink, socket, device …: never read through, replaced or removed.
    Other,
}

/// Why wespr left a file alone that it would have written or removed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reason {
    /// Not in the manifest: the user's (or from before manifests existed).
    NotWrittenByWespr,
    /// In the manifest, with other bytes now.
    EditedSince,
    /// A symlink or other non-file.
    NotAFile,
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Reason::NotWrittenByWespr => "wespr did not write it",
            Reason::EditedSince => "edited since wespr wrote it",
            Reason::NotAFile => "not a regular file (a symlink?)",
        })
    }
}

/// A file left alone, with the flag that would have replaced or removed it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Kept {
    pub path: PathBuf,
    pub reason: Reason,
    pub flag: &'static str,
}

impl fmt::Display for Kept {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "kept {}: {}; delete it or pass {}", self.path.display(), self.reason, self.flag)
    }
}

/// What [`OutputDir::put`] did with one file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Put {
    Written,
    /// The file already held these bytes.
    Unchanged,
    Kept(Kept),
}

/// Whether a file may be replaced whatever it holds (the caller's `--force` / `--overwrite`),
/// and that flag's name for the messages.
#[derive(Debug, Clone, Copy)]
pub struct Overwrite {
    pub allowed: bool,
    pub flag: &'static str,
}

impl OutputDir {
    /// Opens (creating) `path`. The directory itself must be a real one: a symlink there could
    /// send every write out of the tree the user named.
    pub fn open(path: &Path) -> Result<OutputDir> {
        match fs::symlink_metadata(path) {
            Ok(m) if m.file_type().is_symlink() => {
                bail!(
                    "{} is a symlink; wespr writes only into a real directory: name its target, or replace the link with a directory",
                    path.display()
                )
            }
            Ok(m) if !m.is_dir() => bail!("{} exists and is not a directory; name a directory (or a new path) instead", path.display()),
            Ok(_) => {}
            Err(e) if e.kind() == ErrorKind::NotFound => {
                fs::create_dir_all(path).with_context(|| format!("cannot create the directory {}", path.display()))?
            }
            Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
        }
        let manifest = path.join(MANIFEST);
        let listed = match fs::symlink_metadata(&manifest) {
            Err(e) if e.kind() == ErrorKind::NotFound => None,
            Err(e) => return Err(e).with_context(|| format!("cannot read {}", manifest.display())),
            Ok(m) if !m.is_file() => bail!("{} is not a regular file; delete it", manifest.display()),
            Ok(_) => {
                let text = fs::read_to_string(&manifest).with_context(|| format!("cannot read {}", manifest.display()))?;
                let doc: ManifestDoc = serde_json::from_str(&text).with_context(|| {
                    format!(
                        "{} is not a wespr manifest (the list of files wespr wrote there); delete it, and wespr treats every file in {} as yours",
                        manifest.display(),
                        path.display()
                    )
                })?;
                if doc.version != MANIFEST_VERSION {
                    bail!(
                        "{}: manifest version {} is not {MANIFEST_VERSION}, the one this wespr reads; delete it, or use the wespr that wrote it",
                        manifest.display(),
                        doc.version
                    );
                }
                if let Some(bad) = doc.files.keys().find(|n| check_name(n).is_err()) {
                    bail!("{}: lists {bad:?}, which is not a plain file name; delete the manifest", manifest.display());
                }
                Some(doc.files)
            }
        };
        Ok(OutputDir { path: path.to_owned(), written: listed.clone().unwrap_or_default(), listed })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What is at `name` now.
    pub fn existing(&self, name: &str) -> Result<Existing> {
        check_name(name)?;
        let path = self.path.join(name);
        let meta = match fs::symlink_metadata(&path) {
            Err(e) if e.kind() == ErrorKind::NotFound => return Ok(Existing::Absent),
            other => other.with_context(|| format!("cannot read {}", path.display()))?,
        };
        Ok(if meta.is_file() {
            Existing::File { blake3: hash_file(&path)? }
        } else if meta.is_dir() {
            Existing::Dir
        } else {
            Existing::Other
        })
    }

    /// With no manifest here, the entries a caller must vouch for before writing (everything but
    /// wespr's own leftovers); with one, none: the manifest already says what is wespr's.
    pub fn unlisted_entries(&self) -> Result<Vec<(String, Existing)>> {
        if self.listed.is_some() {
            return Ok(Vec::new());
        }
        let mut entries = Vec::new();
        for entry in fs::read_dir(&self.path).with_context(|| format!("cannot list {}", self.path.display()))? {
            let name = entry?.file_name().to_string_lossy().into_owned();
            if name == MANIFEST || name.starts_with(TMP_PREFIX) {
                continue;
            }
            // A name that cannot be checked (odd characters) is someone else's.
            let existing = self.existing(&name).unwrap_or(Existing::Other);
            entries.push((name, existing));
        }
        entries.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(entries)
    }

    /// Refuses a directory wespr never wrote that holds anything `ours` does not accept.
    pub fn refuse_foreign(&self, ours: impl Fn(&str, &Existing) -> bool, flag: &str) -> Result<()> {
        let foreign: Vec<String> = self.unlisted_entries()?.into_iter().filter(|(n, e)| !ours(n, e)).map(|(n, _)| n).collect();
        if foreign.is_empty() {
            return Ok(());
        }
        let shown = foreign.iter().take(3).cloned().collect::<Vec<_>>().join(", ");
        let more = if foreign.len() > 3 { format!(" and {} more", foreign.len() - 3) } else { String::new() };
        bail!(
            "{} is not empty and wespr has not written there before ({shown}{more}); use an empty or new directory, \
             or pass {flag} to write beside those files (none of them is replaced or removed)",
            self.path.display()
        )
    }

    /// Writes `bytes` as `name` unless that would replace a file wespr did not write or that
    /// was edited since.
    pub fn put(&mut self, name: &str, bytes: &[u8], overwrite: Overwrite) -> Result<Put> {
        self.place(name, &blake3::hash(bytes).to_hex(), overwrite, |target| write_atomic(target, bytes))
    }

    /// [`put`](Self::put) for bytes whose BLAKE3 is known: `bytes` is called only if the file
    /// is to be written.
    pub fn put_hashed(&mut self, name: &str, blake3: &str, bytes: impl FnOnce() -> Result<Vec<u8>>, overwrite: Overwrite) -> Result<Put> {
        self.place(name, blake3, overwrite, |target| write_atomic(target, &bytes()?))
    }

    /// Like [`put`](Self::put) for many files, all or nothing: when any would be kept, nothing
    /// is written and the error lists them.
    pub fn put_all(&mut self, files: &[(&str, &[u8])], overwrite: Overwrite) -> Result<()> {
        let mut kept = Vec::new();
        for (name, bytes) in files {
            if let Put::Kept(k) = self.decide(name, &blake3::hash(bytes).to_hex(), overwrite)? {
                kept.push(format!("{} ({})", k.path.display(), k.reason));
            }
        }
        if !kept.is_empty() {
            bail!("would replace {}; nothing was written: delete them, choose another directory, or pass {}", kept.join(", "), overwrite.flag);
        }
        for (name, bytes) in files {
            self.put(name, bytes, overwrite)?;
        }
        Ok(())
    }

    /// Moves the finished file `tmp` (in this directory) to `name`, on [`put`](Self::put)'s terms;
    /// `tmp` is gone afterwards whatever happened.
    pub fn put_file(&mut self, name: &str, tmp: &Path, overwrite: Overwrite) -> Result<Put> {
        let placed = hash_file(tmp).and_then(|blake3| {
            self.place(name, &blake3, overwrite, |target| fs::rename(tmp, target).with_context(|| format!("cannot write {}", target.display())))
        });
        if fs::symlink_metadata(tmp).is_ok() {
            fs::remove_file(tmp).with_context(|| format!("cannot remove {}", tmp.display()))?;
        }
        placed
    }

    /// The one way a file gets here: [`decide`](Self::decide), `write` the target if so, and
    /// record what is now wespr's.
    fn place(&mut self, name: &str, blake3: &str, overwrite: Overwrite, write: impl FnOnce(&Path) -> Result<()>) -> Result<Put> {
        let decision = self.decide(name, blake3, overwrite)?;
        if decision == Put::Written {
            write(&self.path.join(name))?;
        }
        if !matches!(decision, Put::Kept(_)) {
            self.written.insert(name.to_owned(), blake3.to_owned());
        }
        Ok(decision)
    }

    /// Removes the files wespr wrote here that `keep` does not name and that still hold what
    /// it wrote; returns how many went and which stayed.
    pub fn remove_stale(&mut self, keep: impl Fn(&str) -> bool, overwrite: Overwrite) -> Result<(usize, Vec<Kept>)> {
        let stale: Vec<(String, String)> = self.written.iter().filter(|(n, _)| !keep(n)).map(|(n, h)| (n.clone(), h.clone())).collect();
        let (mut removed, mut kept) = (0, Vec::new());
        for (name, blake3) in stale {
            let path = self.path.join(&name);
            let reason = match self.existing(&name)? {
                Existing::Absent => None,
                Existing::File { blake3: now } if now == blake3 || overwrite.allowed => {
                    fs::remove_file(&path).with_context(|| format!("cannot remove the stale file {}", path.display()))?;
                    removed += 1;
                    None
                }
                Existing::File { .. } => Some(Reason::EditedSince),
                Existing::Dir | Existing::Other => Some(Reason::NotAFile),
            };
            match reason {
                // Still listed, so a later run says so again until the user decides.
                Some(reason) => kept.push(Kept { path, reason, flag: overwrite.flag }),
                None => {
                    self.written.remove(&name);
                }
            }
        }
        Ok((removed, kept))
    }

    /// Writes the manifest (when it changed).
    pub fn save(&self) -> Result<()> {
        if self.listed.as_ref() == Some(&self.written) {
            return Ok(());
        }
        let doc = ManifestDoc {
            written_by: "wespr: the files it wrote here; it replaces or removes only these".into(),
            version: MANIFEST_VERSION,
            files: self.written.clone(),
        };
        let mut text = serde_json::to_string_pretty(&doc)?;
        text.push('\n');
        write_atomic(&self.path.join(MANIFEST), text.as_bytes()).with_context(|| format!("cannot write the manifest in {}", self.path.display()))
    }

    fn decide(&self, name: &str, blake3: &str, overwrite: Overwrite) -> Result<Put> {
        let kept = |reason| Put::Kept(Kept { path: self.path.join(name), reason, flag: overwrite.flag });
        Ok(match self.existing(name)? {
            Existing::Absent => Put::Written,
            Existing::File { blake3: now } if now == blake3 => Put::Unchanged,
            Existing::Dir => bail!("{} is a directory; wespr writes a file there: move the directory away", self.path.join(name).display()),
            _ if overwrite.allowed => Put::Written,
            Existing::File { blake3: now } => match self.written.get(name) {
                Some(ours) if *ours == now => Put::Written,
                Some(_) => kept(Reason::EditedSince),
                None => kept(Reason::NotWrittenByWespr),
            },
            Existing::Other => kept(Reason::NotAFile),
        })
    }
}

/// BLAKE3 (hex) of the file at `path`, streamed.
fn hash_file(path: &Path) -> Result<String> {
    let mut hasher = blake3::Hasher::new();
    fs::File::open(path).and_then(|f| hasher.update_reader(f).map(|_| ())).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(hasher.finalize().to_hex().to_string())
}

/// A file name wespr may write: one plain path component, so nothing lands outside the directory.
fn check_name(name: &str) -> Result<()> {
    let plain =
        !name.is_empty() && name != "." && name != ".." && !name.contains(['/', '\\', '\0']) && name != MANIFEST && !name.starts_with(TMP_PREFIX);
    if !plain {
        bail!("{name:?} is not a file name wespr may write (one path component, not its manifest or temporary files)");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const FORCE: Overwrite = Overwrite { allowed: true, flag: "--force" };
    const SAFE: Overwrite = Overwrite { allowed: false, flag: "--force" };

    fn files(dir: &Path) -> Vec<(String, String)> {
        let mut out: Vec<(String, String)> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file())
            .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), fs::read_to_string(&p).unwrap_or_default()))
            .collect();
        out.sort();
        out
    }

    fn kept(put: Put) -> Reason {
        match put {
            Put::Kept(k) => k.reason,
            other => panic!("expected a kept file, got {other:?}"),
        }
    }

    #[test]
    fn writes_replaces_only_its_own_unedited_files_and_removes_only_those() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        let mut out = OutputDir::open(&dir).unwrap();
        assert_eq!(out.put("a.md", b"a1", SAFE).unwrap(), Put::Written);
        assert_eq!(out.put("b.md", b"b1", SAFE).unwrap(), Put::Written);
        out.save().unwrap();
        fs::write(dir.join("notes.md"), "mine").unwrap();

        let mut out = OutputDir::open(&dir).unwrap();
        assert_eq!(out.put("a.md", b"a1", SAFE).unwrap(), Put::Unchanged);
        assert_eq!(out.put("a.md", b"a2", SAFE).unwrap(), Put::Written);
        fs::write(dir.join("b.md"), "edited").unwrap();
        assert_eq!(kept(out.put("b.md", b"b2", SAFE).unwrap()), Reason::EditedSince);
        assert_eq!(kept(out.put("notes.md", b"x", SAFE).unwrap()), Reason::NotWrittenByWespr);
        // Neither the edited file nor the user's own goes as stale; only wespr's unedited ones.
        let (removed, stale_kept) = out.remove_stale(|n| n == "a.md", SAFE).unwrap();
        assert_eq!((removed, stale_kept.len()), (0, 1));
        assert_eq!(stale_kept[0].to_string(), format!("kept {}: edited since wespr wrote it; delete it or pass --force", dir.join("b.md").display()));
        out.save().unwrap();
        assert_eq!(
            files(&dir).iter().filter(|(n, _)| n != MANIFEST).cloned().collect::<Vec<_>>(),
            [("a.md".into(), "a2".into()), ("b.md".into(), "edited".into()), ("notes.md".into(), "mine".into())]
        );

        // Once a.md is no longer wanted it goes; the user's file stays even under force.
        let mut out = OutputDir::open(&dir).unwrap();
        let (removed, _) = out.remove_stale(|_| false, FORCE).unwrap();
        assert_eq!(removed, 2, "a.md, and b.md under force");
        out.save().unwrap();
        assert!(dir.join("notes.md").exists() && !dir.join("a.md").exists() && !dir.join("b.md").exists());
        assert_eq!(kept(OutputDir::open(&dir).unwrap().put("notes.md", b"x", SAFE).unwrap()), Reason::NotWrittenByWespr);
    }

    #[test]
    fn a_directory_without_a_manifest_is_foreign_unless_vouched_for() {
        let tmp = tempfile::tempdir().unwrap();
        fs::write(tmp.path().join("README.md"), "same").unwrap();
        fs::write(tmp.path().join("holiday.png"), "photo").unwrap();
        fs::write(tmp.path().join(format!("{TMP_PREFIX}leftover")), "").unwrap();
        let out = OutputDir::open(tmp.path()).unwrap();
        let same = |n: &str, e: &Existing| n == "README.md" && *e == Existing::File { blake3: blake3::hash(b"same").to_hex().to_string() };
        let err = out.refuse_foreign(same, "--into-existing").unwrap_err().to_string();
        assert!(err.contains("(holiday.png)") && err.contains("pass --into-existing"), "{err}");
        fs::remove_file(tmp.path().join("holiday.png")).unwrap();
        out.refuse_foreign(same, "--into-existing").unwrap();
        // With a manifest the directory is wespr's, whatever else is in it.
        let mut out = OutputDir::open(tmp.path()).unwrap();
        out.put("README.md", b"same", SAFE).unwrap();
        out.save().unwrap();
        fs::write(tmp.path().join("holiday.png"), "photo").unwrap();
        OutputDir::open(tmp.path()).unwrap().refuse_foreign(|_, _| false, "--into-existing").unwrap();
    }

    #[test]
    fn put_all_writes_nothing_when_one_file_would_be_replaced() {
        let tmp = tempfile::tempdir().unwrap();
        fs::write(tmp.path().join("b.csv"), "mine").unwrap();
        let mut out = OutputDir::open(tmp.path()).unwrap();
        let err = out.put_all(&[("a.csv", b"a"), ("b.csv", b"b")], SAFE).unwrap_err().to_string();
        assert!(err.contains("b.csv (wespr did not write it)") && err.contains("pass --force"), "{err}");
        assert!(!tmp.path().join("a.csv").exists());
        out.put_all(&[("a.csv", b"a"), ("b.csv", b"b")], FORCE).unwrap();
        assert_eq!(fs::read_to_string(tmp.path().join("b.csv")).unwrap(), "b");
    }

    #[cfg(unix)]
    #[test]
    fn symlinks_never_let_a_write_or_a_removal_escape() {
        use std::os::unix::fs::symlink;
        let tmp = tempfile::tempdir().unwrap();
        let outside = tmp.path().join("outside");
        fs::create_dir(&outside).unwrap();
        fs::write(outside.join("precious.md"), "precious").unwrap();
        // A symlinked directory is refused outright.
        symlink(&outside, tmp.path().join("linked")).unwrap();
        let err = OutputDir::open(&tmp.path().join("linked")).unwrap_err().to_string();
        assert!(err.contains("is a symlink"), "{err}");
        // A symlinked file is neither written through nor replaced, even once listed.
        let dir = tmp.path().join("out");
        let mut out = OutputDir::open(&dir).unwrap();
        out.put("a.md", b"a", SAFE).unwrap();
        out.save().unwrap();
        fs::remove_file(dir.join("a.md")).unwrap();
        symlink(outside.join("precious.md"), dir.join("a.md")).unwrap();
        symlink(outside.join("precious.md"), dir.join("b.md")).unwrap();
        let mut out = OutputDir::open(&dir).unwrap();
        assert_eq!(kept(out.put("a.md", b"new", SAFE).unwrap()), Reason::NotAFile);
        assert_eq!(kept(out.put("b.md", b"new", SAFE).unwrap()), Reason::NotAFile);
        let (removed, stale) = out.remove_stale(|_| false, SAFE).unwrap();
        assert_eq!((removed, stale[0].reason), (0, Reason::NotAFile));
        // Forced, the link itself is replaced by a file; its target is untouched.
        assert_eq!(out.put("b.md", b"new", FORCE).unwrap(), Put::Written);
        assert!(!fs::symlink_metadata(dir.join("b.md")).unwrap().file_type().is_symlink());
        assert_eq!(fs::read_to_string(outside.join("precious.md")).unwrap(), "precious");
        // Names that would leave the directory are refused.
        for bad in ["../escape.md", "sub/x.md", "..", MANIFEST, ""] {
            assert!(out.put(bad, b"x", FORCE).is_err(), "{bad:?} accepted");
        }
        assert!(!tmp.path().join("escape.md").exists());
    }

    #[test]
    fn a_corrupt_manifest_is_an_error_that_says_what_to_do() {
        let tmp = tempfile::tempdir().unwrap();
        fs::write(tmp.path().join(MANIFEST), "{not json").unwrap();
        let err = format!("{:#}", OutputDir::open(tmp.path()).unwrap_err());
        assert!(err.contains(MANIFEST) && err.contains("delete it"), "{err}");
    }
}
