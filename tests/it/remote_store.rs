//! The shared store on S3-compatible object storage, against a real server (moto's, from the
//! interop venv, on 127.0.0.1): round trips between machines (two local caches), concurrent
//! writers of one key, a writer killed mid-upload, and a corrupted object.

use std::io::Write;
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::python::python_or_skip;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const BUCKET: &str = "wespr-test";

/// A moto S3 server on a free port, with one bucket; killed when dropped.
struct S3 {
    child: Child,
    port: u16,
    python: PathBuf,
}

impl Drop for S3 {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl S3 {
    fn start() -> Option<S3> {
        let python = python_or_skip("moto.server, boto3")?;
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let child = Command::new(&python)
            .args(["-m", "moto.server", "-H", "127.0.0.1", "-p", &port.to_string()])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let s3 = S3 { child, port, python };
        let started = Instant::now();
        while TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(started.elapsed() < Duration::from_secs(60), "moto did not start");
            std::thread::sleep(Duration::from_millis(100));
        }
        s3.boto(&format!("s3.create_bucket(Bucket={BUCKET:?})"), b"");
        Some(s3)
    }

    /// Runs `code` with `s3`, a boto3 client of this server, and stdin as `data`; its stdout.
    fn boto(&self, code: &str, data: &[u8]) -> String {
        let script = format!(
            "import boto3, sys\ns3 = boto3.client('s3', endpoint_url='http://127.0.0.1:{}', aws_access_key_id='test', aws_secret_access_key='test', region_name='us-east-1')\ndata = sys.stdin.buffer.read()\n{code}\n",
            self.port
        );
        let mut child =
            Command::new(&self.python).args(["-c", &script]).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        child.stdin.take().unwrap().write_all(data).unwrap();
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "boto3: {code}: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// Every key under `prefix`.
    fn keys(&self, prefix: &str) -> Vec<String> {
        let code = format!(
            "for page in s3.get_paginator('list_objects_v2').paginate(Bucket={BUCKET:?}, Prefix={prefix:?}):\n    for o in page.get('Contents', []):\n        print(o['Key'])"
        );
        self.boto(&code, b"").lines().map(str::to_owned).collect()
    }

    fn get(&self, key: &str) -> String {
        self.boto(&format!("sys.stdout.buffer.write(s3.get_object(Bucket={BUCKET:?}, Key={key:?})['Body'].read())"), b"")
    }

    fn put(&self, key: &str, bytes: &[u8]) {
        self.boto(&format!("s3.put_object(Bucket={BUCKET:?}, Key={key:?}, Body=data)"), bytes);
    }

    /// `wespr --store s3://wespr-test/<prefix> ARGS` with its local cache in `cache`.
    fn wespr(&self, prefix: &str, cache: &Path, args: &[&str]) -> Command {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_wespr"));
        cmd.arg("--store")
            .arg(format!("s3://{BUCKET}/{prefix}"))
            .args(args)
            .env("WESPR_CACHE", cache)
            .env("AWS_ENDPOINT", format!("http://127.0.0.1:{}", self.port))
            .env("AWS_ALLOW_HTTP", "true")
            .env("AWS_ACCESS_KEY_ID", "test")
            .env("AWS_SECRET_ACCESS_KEY", "test")
            .env("AWS_REGION", "us-east-1")
            .env_remove("WESPR_LOG");
        cmd
    }
}

/// A short env2 pipeline in `dir` (the runner's tests' settings: a short field run).
fn pipeline(dir: &Path) -> PathBuf {
    std::fs::copy(Path::new(ROOT).join("datasets/env2/scene.toml"), dir.join("scene.toml")).unwrap();
    let path = dir.join("env2.toml");
    std::fs::write(&path, "name = \"env2\"\n[scene]\nfile = \"scene.toml\"\n[grid]\nresolution_m = 0.02\n[field]\nre = 100\nmax_steps = 200\nwindow_steps = 100\n[fly]\ntrials = 1\n").unwrap();
    path
}

fn ok(out: &Output) -> String {
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "wespr failed:\n{text}");
    text
}

/// Every published manifest names blobs that exist: what a reader trusts is whole.
fn assert_manifests_complete(s3: &S3, prefix: &str) -> usize {
    let blobs = s3.keys(&format!("{prefix}/blobs/"));
    let manifests: Vec<String> = s3.keys(&format!("{prefix}/objects/")).into_iter().filter(|k| k.ends_with("manifest.json")).collect();
    for m in &manifests {
        let manifest: serde_json::Value = serde_json::from_str(&s3.get(m)).unwrap();
        for file in manifest["files"].as_array().unwrap() {
            let blob = format!("{prefix}/blobs/{}", file["blake3"].as_str().unwrap());
            assert!(blobs.contains(&blob), "{m} names {blob}, which is not there");
        }
    }
    manifests.len()
}

const RUN: [&str; 5] = ["--quiet", "run", "--solver", "cpu", "--reports"];

/// A second machine (another cache) finds every stage in the shared store and recomputes
/// nothing; two machines running the same pipeline at once agree on one entry per key.
#[test]
fn two_machines_share_entries_and_concurrent_writers_agree() {
    let Some(s3) = S3::start() else { return };
    let dir = tempfile::tempdir().unwrap();
    let p = pipeline(dir.path());
    let run = |prefix: &str, cache: &str| {
        let mut args: Vec<String> = RUN.iter().map(|s| s.to_string()).collect();
        args.extend([dir.path().join(format!("reports-{cache}")).display().to_string(), p.display().to_string()]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        s3.wespr(prefix, &dir.path().join(cache), &args)
    };
    ok(&run("shared", "a").output().unwrap());
    let published = assert_manifests_complete(&s3, "shared");
    assert!(published >= 7, "{published} entries published");
    // Machine b: an empty cache; every stage comes from the shared store.
    let status = ok(&s3.wespr("shared", &dir.path().join("b"), &["status", p.to_str().unwrap()]).output().unwrap());
    assert!(!status.contains("stale"), "machine b should find every stage fresh:\n{status}");
    ok(&run("shared", "b").output().unwrap());
    let report = |cache: &str| std::fs::read(dir.path().join(format!("reports-{cache}/env2/comparison.csv"))).ok();
    assert!(report("a").is_some() && report("a") == report("b"), "both machines publish the same tables");

    // Two writers of every key at once, each from its own empty cache.
    let (mut c, mut d) = (run("race", "c").spawn().unwrap(), run("race", "d").spawn().unwrap());
    assert!(c.wait().unwrap().success() && d.wait().unwrap().success(), "both concurrent runs succeed");
    assert_eq!(assert_manifests_complete(&s3, "race"), published, "one manifest per key");
    assert_eq!(report("c"), report("a"));
    assert_eq!(report("d"), report("a"));
}

/// A writer killed while it uploads leaves blobs no manifest names, never a manifest without its
/// blobs; a corrupted blob makes its entry corrupt for the next reader, whose rerun publishes
/// it whole again.
#[test]
fn a_killed_upload_and_a_corrupted_object_are_never_trusted() {
    let Some(s3) = S3::start() else { return };
    let dir = tempfile::tempdir().unwrap();
    let p = pipeline(dir.path());
    let reports = dir.path().join("reports");
    let args = |extra: &[&str]| -> Vec<String> {
        RUN.iter()
            .map(|s| s.to_string())
            .chain([reports.display().to_string()])
            .chain(extra.iter().map(|s| s.to_string()))
            .chain([p.display().to_string()])
            .collect()
    };
    let command = |cache: &str, a: &[String]| s3.wespr("kill", &dir.path().join(cache), &a.iter().map(String::as_str).collect::<Vec<_>>());
    let mut child = command("a", &args(&[])).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let started = Instant::now();
    while s3.keys("kill/blobs/").is_empty() {
        assert!(started.elapsed() < Duration::from_secs(300), "nothing uploaded in 5 minutes");
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it could be killed");
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = assert_manifests_complete(&s3, "kill");
    let out = ok(&command("b", &args(&[])).output().unwrap());
    let after = assert_manifests_complete(&s3, "kill");
    assert!(after > before, "the second run publishes what the killed one did not ({before} → {after}): {out}");

    // Corrupt the field's blob; a reader with an empty cache must not trust it.
    let field = s3.keys("kill/objects/").into_iter().find(|k| k.ends_with("manifest.json") && s3.get(k).contains("\"stage\": \"field\"")).unwrap();
    let manifest: serde_json::Value = serde_json::from_str(&s3.get(&field)).unwrap();
    let blob = format!("kill/blobs/{}", manifest["files"][0]["blake3"].as_str().unwrap());
    s3.put(&blob, b"not the field");
    let status = ok(&command("c", &["status".into(), p.display().to_string()]).output().unwrap());
    assert!(status.contains("corrupt") && status.contains("content hash"), "{status}");
    ok(&command("c", &args(&[])).output().unwrap());
    let status = ok(&command("d", &["status".into(), p.display().to_string()]).output().unwrap());
    assert!(!status.contains("corrupt") && !status.contains("stale"), "the rerun republished the field whole:\n{status}");
    assert_manifests_complete(&s3, "kill");
}
