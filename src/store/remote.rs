//! A store shared through object storage (`--store s3://bucket/prefix`). The local store stays
//! what stages read and write (a cache of the remote one, `WESPR_CACHE`); the remote holds
//! every committed entry as content-addressed blobs (`<prefix>/blobs/<blake3>`, written first,
//! the same bytes under a name whatever the writer) and one manifest per key
//! (`<prefix>/objects/<key>/manifest.json`), published last with a conditional put. An entry
//! exists remotely exactly when its manifest does: a writer killed mid-upload leaves blobs no
//! manifest names, never a manifest without its blobs; two writers of one key race on the
//! manifest and the loser keeps the winner's (entries of one key differ at most in their
//! creation times). A fetched entry is
//! rehashed before the local store takes it, so a corrupted blob makes the entry corrupt (and
//! its stage reruns and uploads the blob again) rather than wrong.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use object_store::aws::AmazonS3Builder;
use object_store::path::Path as ObjectPath;
use object_store::{ObjectStore, ObjectStoreExt, PutMode, PutPayload};

use super::Manifest;

pub struct Remote {
    url: String,
    objects: Box<dyn ObjectStore>,
    prefix: String,
    runtime: tokio::runtime::Runtime,
}

impl Remote {
    /// An `s3://bucket/prefix` URL; credentials, region and endpoint from the usual AWS
    /// variables (`AWS_ACCESS_KEY_ID`, `AWS_SECRET_ACCESS_KEY`, `AWS_REGION`, `AWS_ENDPOINT`,
    /// `AWS_ALLOW_HTTP` for a local server).
    pub fn open(url: &str) -> Result<Remote> {
        let parsed = url::Url::parse(url).with_context(|| format!("--store {url:?}: not a URL; use s3://bucket/prefix or a directory"))?;
        if parsed.scheme() != "s3" {
            bail!("--store {url:?}: wespr stores on s3:// object storage or in a directory; {}:// is neither", parsed.scheme());
        }
        let bucket =
            parsed.host_str().filter(|b| !b.is_empty()).with_context(|| format!("--store {url:?} names no bucket; use s3://bucket/prefix"))?;
        let objects = AmazonS3Builder::from_env().with_bucket_name(bucket).build().with_context(|| {
            format!("--store {url}: cannot set up the S3 client (set AWS_REGION and credentials, AWS_ENDPOINT for a non-AWS server)")
        })?;
        let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().context("cannot start the I/O runtime")?;
        Ok(Remote { url: url.to_owned(), objects: Box::new(objects), prefix: parsed.path().trim_matches('/').to_owned(), runtime })
    }

    pub fn url(&self) -> &str {
        &self.url
    }

    /// Where the local copy of this store lives: `WESPR_CACHE`, else the user's cache
    /// directory, one folder per store URL.
    pub fn default_cache(url: &str) -> PathBuf {
        let base = std::env::var_os("WESPR_CACHE").map(PathBuf::from).unwrap_or_else(|| {
            let home =
                std::env::var_os("XDG_CACHE_HOME").map(PathBuf::from).or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")));
            home.unwrap_or_else(std::env::temp_dir).join("wespr")
        });
        base.join(&blake3::hash(url.as_bytes()).to_hex()[..16])
    }

    fn path(&self, tail: &str) -> ObjectPath {
        if self.prefix.is_empty() { ObjectPath::from(tail) } else { ObjectPath::from(format!("{}/{tail}", self.prefix)) }
    }

    fn manifest_path(&self, key: &str) -> ObjectPath {
        self.path(&format!("objects/{key}/manifest.json"))
    }

    fn blob_path(&self, blake3: &str) -> ObjectPath {
        self.path(&format!("blobs/{blake3}"))
    }

    /// The remote manifest of `key`: None when there is none, Err(reason) when it is unreadable.
    pub fn manifest(&self, key: &str) -> Result<Option<Manifest>, String> {
        let got = self.runtime.block_on(async { self.objects.get(&self.manifest_path(key)).await?.bytes().await });
        match got {
            Ok(bytes) => serde_json::from_slice(&bytes).map(Some).map_err(|e| format!("remote manifest unreadable ({e})")),
            Err(object_store::Error::NotFound { .. }) => Ok(None),
            Err(e) => Err(format!("cannot read the remote manifest ({e})")),
        }
    }

    /// Downloads the manifest's files into `dir`, each checked against its content hash.
    pub fn download(&self, manifest: &Manifest, dir: &Path) -> Result<(), String> {
        self.blobs(manifest, |name, bytes| std::fs::write(dir.join(name), bytes).map_err(|e| format!("cannot write {name} ({e})")))
    }

    /// Reads every blob of `manifest`, checks it against its content hash and hands it to `each`.
    fn blobs(&self, manifest: &Manifest, mut each: impl FnMut(&str, &[u8]) -> Result<(), String>) -> Result<(), String> {
        for file in &manifest.files {
            let bytes = self
                .runtime
                .block_on(async { self.objects.get(&self.blob_path(&file.blake3)).await?.bytes().await })
                .map_err(|e| format!("remote blob of {} unreadable ({e})", file.name))?;
            if blake3::hash(&bytes).to_hex().as_str() != file.blake3 {
                return Err(format!("remote blob of {} does not match its content hash", file.name));
            }
            each(&file.name, &bytes)?;
        }
        Ok(())
    }

    /// Uploads the committed entry in `dir`: its blobs, then its manifest unless another writer
    /// published a readable one first (`replace`, a forced rerun's, overwrites it).
    pub fn upload(&self, manifest: &Manifest, dir: &Path, replace: bool) -> Result<()> {
        for file in &manifest.files {
            let bytes = std::fs::read(dir.join(&file.name)).with_context(|| format!("cannot read {}", dir.join(&file.name).display()))?;
            // Always written: a blob of this name holds these bytes, so rewriting one repairs a
            // corrupted copy and changes nothing else.
            self.runtime
                .block_on(self.objects.put(&self.blob_path(&file.blake3), PutPayload::from(bytes)))
                .with_context(|| format!("{}: cannot upload {}", self.url, file.name))?;
        }
        let body = PutPayload::from(serde_json::to_vec_pretty(manifest)?);
        let path = self.manifest_path(&manifest.key);
        let mode = if replace { PutMode::Overwrite } else { PutMode::Create };
        match self.runtime.block_on(self.objects.put_opts(&path, body.clone(), mode.into())) {
            Ok(_) => Ok(()),
            Err(object_store::Error::AlreadyExists { .. }) => match self.manifest(&manifest.key) {
                // Another writer's, whole: it stays, as a local entry does.
                Ok(Some(theirs)) if self.blobs(&theirs, |_, _| Ok(())).is_ok() => Ok(()),
                // Unreadable, or naming a corrupted blob (why this entry was computed again): ours replaces it.
                _ => {
                    self.runtime
                        .block_on(self.objects.put(&path, body))
                        .with_context(|| format!("{}: cannot replace the manifest of {}", self.url, manifest.key))?;
                    Ok(())
                }
            },
            Err(e) => Err(e).with_context(|| format!("{}: cannot publish the manifest of {}", self.url, manifest.key)),
        }
    }
}
