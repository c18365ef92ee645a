//! `wespr inspect`: what an artifact is, where it came from, and what is in it.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use arrow::array::{Array, AsArray, RecordBatch};
use arrow::compute::cast;
use arrow::datatypes::{DataType, Float64Type};

use crate::artifact::{self, ArtifactMeta};
use crate::store::{EntryState, Manifest, Store};

pub fn inspect(store_path: &Path, target: &str) -> Result<()> {
    match resolve(store_path, target)? {
        Resolved::File(path) => describe_file(&path),
        Resolved::Entry { store, key } => describe_entry(&store, &key),
    }
}

/// What an ARTIFACT argument of `inspect` or `export` names.
pub(super) enum Resolved {
    /// A file given by its path: in the store or copied out of it.
    File(PathBuf),
    /// A store entry: by key, unique key prefix, entry directory, or PIPELINE:STAGE.
    Entry { store: Store, key: String },
}

/// Resolves `target`, in this order: an existing file; PIPELINE:STAGE through the pipeline's
/// latest run record; an entry directory; a store key or unique prefix. The store is opened
/// (and created) only when `target` is not a file.
pub(super) fn resolve(store_path: &Path, target: &str) -> Result<Resolved> {
    let as_path = Path::new(target);
    if as_path.is_file() {
        return Ok(Resolved::File(as_path.to_owned()));
    }
    let store = Store::open(store_path)?;
    let key = match target.split_once(':') {
        Some((pipeline, stage)) => {
            let run = store
                .latest_run(pipeline)?
                .with_context(|| format!("pipeline {pipeline:?} has never run with the store {}", store.root().display()))?;
            run.stage(stage).with_context(|| format!("pipeline {pipeline:?} has no stage {stage:?} in its latest run"))?.key.clone()
        }
        None if as_path.is_dir() => as_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        None => store.resolve_prefix(target).with_context(|| format!("{target:?} is not a file, a PIPELINE:STAGE, or a store key"))?,
    };
    Ok(Resolved::Entry { store, key })
}

/// The entry's manifest, after rehashing its files; an error for a missing or corrupt entry.
pub(super) fn verified_manifest(store: &Store, key: &str) -> Result<Manifest> {
    match store.verify(key) {
        EntryState::Valid(m) => Ok(m),
        EntryState::Corrupt(why) => bail!("entry {key} is corrupt: {why}; `wespr run` will recompute it"),
        EntryState::Missing => bail!("no entry {key} in {}", store.root().display()),
    }
}

fn describe_entry(store: &Store, key: &str) -> Result<()> {
    println!("entry     {}", store.entry_dir(key).display());
    let manifest = verified_manifest(store, key)?;
    println!("content   verified (blake3 {})", manifest.content_hash());
    for f in &manifest.files {
        println!();
        describe_file(&store.file(key, &f.name))?;
    }
    Ok(())
}

fn describe_file(path: &Path) -> Result<()> {
    let meta = artifact::read_meta(path)?;
    print_meta(path, &meta);
    match path.extension().and_then(|e| e.to_str()) {
        Some("parquet") => {
            let (table, _) = artifact::parquet::read(path)?;
            print_columns(&table)
        }
        _ => {
            let s = artifact::mcap::summary(path)?;
            println!("messages  {:.3} s to {:.3} s", s.start_ns as f64 * 1e-9, s.end_ns as f64 * 1e-9);
            for (topic, schema, count) in s.channels {
                println!("  {topic:<24} {schema:<28} {count} messages");
            }
            Ok(())
        }
    }
}

fn print_meta(path: &Path, meta: &ArtifactMeta) {
    let l = &meta.lineage;
    println!("file      {}", PathBuf::from(path).display());
    println!("schema    {} {}", meta.schema, meta.schema_version);
    println!("producer  stage {} v{} (wespr {}), created {}", l.producer, l.stage_version, l.wespr_version, l.created);
    println!("params    {} (hash {})", l.params, &l.params_hash[..12.min(l.params_hash.len())]);
    if l.inputs.is_empty() {
        println!("inputs    none");
    }
    for input in &l.inputs {
        println!("input     {} key {} content {}", input.stage, input.key, input.content_hash);
    }
    println!("attrs     {}", abridged(&meta.attrs));
}

fn print_columns(table: &RecordBatch) -> Result<()> {
    println!("rows      {}", table.num_rows());
    for (field, column) in table.schema().fields().iter().zip(table.columns()) {
        let nulls = if column.null_count() > 0 { format!(", {} null", column.null_count()) } else { String::new() };
        let summary = match column.data_type() {
            DataType::Boolean => {
                let b = column.as_boolean();
                format!("{} true, {} false", b.true_count(), b.false_count())
            }
            DataType::Utf8 => {
                let mut values: Vec<_> = column.as_string::<i32>().iter().flatten().collect();
                values.sort_unstable();
                values.dedup();
                let shown = values.iter().take(6).copied().collect::<Vec<_>>().join(", ");
                format!("{} distinct: {shown}{}", values.len(), if values.len() > 6 { ", …" } else { "" })
            }
            t if t.is_numeric() => {
                let f = cast(column, &DataType::Float64)?;
                let values: Vec<f64> = f.as_primitive::<Float64Type>().iter().flatten().collect();
                if values.is_empty() {
                    "no values".into()
                } else {
                    let min = values.iter().copied().fold(f64::INFINITY, f64::min);
                    let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    let mean = values.iter().sum::<f64>() / values.len() as f64;
                    format!("min {min:.6} max {max:.6} mean {mean:.6}")
                }
            }
            DataType::List(_) => {
                let lists = column.as_list::<i32>();
                format!("{} lists, {} values", lists.len() - lists.null_count(), lists.values().len())
            }
            _ => String::new(),
        };
        println!("  {:<14} {:<14} {summary}{nulls}", field.name(), field.data_type().to_string());
    }
    Ok(())
}

/// Attrs with long arrays shown by their length (a path's waypoints would fill the screen);
/// the full JSON is in the file's `wespr.attrs` metadata.
fn abridged(value: &serde_json::Value) -> serde_json::Value {
    use serde_json::Value;
    match value {
        Value::Array(items) if items.len() > 8 => Value::String(format!("[{} items]", items.len())),
        Value::Array(items) => Value::Array(items.iter().map(abridged).collect()),
        Value::Object(map) => Value::Object(map.iter().map(|(k, v)| (k.clone(), abridged(v))).collect()),
        other => other.clone(),
    }
}
