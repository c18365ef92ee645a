//! Parquet tables with wespr metadata in the file's key-value metadata.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result};
use arrow::array::{Array, RecordBatch};
use arrow::compute::concat_batches;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::schema::types::ColumnPath;

use super::ArtifactMeta;

/// Writes `batch` with `meta` both in the file's key-value metadata (DuckDB, parquet tools) and
/// on the Arrow schema (what `pyarrow.parquet.read_table(...).schema.metadata` and polars show).
pub fn write(path: &Path, batch: &RecordBatch, meta: &ArtifactMeta) -> Result<()> {
    write_plain(path, batch, meta, &[])
}

/// [`write`], with columns `plain` stored without dictionary encoding: for float columns of
/// millions of distinct values a dictionary only costs the writer its attempt.
pub fn write_plain(path: &Path, batch: &RecordBatch, meta: &ArtifactMeta, plain: &[&str]) -> Result<()> {
    let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let map = meta.to_map();
    let kv = map.iter().map(|(k, v)| KeyValue::new(k.clone(), v.clone())).collect();
    let schema = Arc::new(batch.schema().as_ref().clone().with_metadata(map.into_iter().collect()));
    let batch = batch.clone().with_schema(schema)?;
    let props = plain
        .iter()
        .fold(WriterProperties::builder(), |props, column| props.set_column_dictionary_enabled(ColumnPath::from(*column), false))
        .set_compression(Compression::SNAPPY)
        .set_created_by(format!("wespr {}", env!("CARGO_PKG_VERSION")))
        .set_key_value_metadata(Some(kv))
        .build();
    let mut writer = ArrowWriter::try_new(file, batch.schema(), Some(props))?;
    writer.write(&batch)?;
    writer.close().with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// The whole table as one batch, with its metadata.
pub fn read(path: &Path) -> Result<(RecordBatch, ArtifactMeta)> {
    let file = File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).with_context(|| format!("{}: not a Parquet file", path.display()))?;
    let meta = meta_from(builder.metadata().file_metadata().key_value_metadata(), path)?;
    let schema = builder.schema().clone();
    let batches = builder.build()?.collect::<Result<Vec<_>, _>>().with_context(|| format!("cannot read {}", path.display()))?;
    Ok((concat_batches(&schema, &batches)?, meta))
}

pub fn read_meta(path: &Path) -> Result<ArtifactMeta> {
    let file = File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let reader = SerializedFileReader::new(file).with_context(|| format!("{}: not a Parquet file", path.display()))?;
    meta_from(reader.metadata().file_metadata().key_value_metadata(), path)
}

fn meta_from(kv: Option<&Vec<KeyValue>>, path: &Path) -> Result<ArtifactMeta> {
    let map: BTreeMap<String, String> = kv.into_iter().flatten().filter_map(|e| Some((e.key.clone(), e.value.clone()?))).collect();
    ArtifactMeta::from_map(&map, path)
}

/// A column of the expected Arrow type, or an error naming the file and the column.
pub fn column<'a, T: Array + 'static>(batch: &'a RecordBatch, name: &str, path: &Path) -> Result<&'a T> {
    let col = batch.column_by_name(name).with_context(|| format!("{}: column {name:?} is missing", path.display()))?;
    col.as_any()
        .downcast_ref::<T>()
        .with_context(|| format!("{}: column {name:?} has type {}, expected {}", path.display(), col.data_type(), std::any::type_name::<T>()))
}

/// A non-null Float32 column's values.
pub fn f32_values(batch: &RecordBatch, name: &str, path: &Path) -> Result<Vec<f32>> {
    let col = column::<arrow::array::Float32Array>(batch, name, path)?;
    if col.null_count() > 0 {
        anyhow::bail!("{}: column {name:?} has {} nulls", path.display(), col.null_count());
    }
    Ok(col.values().to_vec())
}

/// A non-null Float64 column's values.
pub fn f64_values(batch: &RecordBatch, name: &str, path: &Path) -> Result<Vec<f64>> {
    let col = column::<arrow::array::Float64Array>(batch, name, path)?;
    if col.null_count() > 0 {
        anyhow::bail!("{}: column {name:?} has {} nulls", path.display(), col.null_count());
    }
    Ok(col.values().to_vec())
}

/// Builds a batch from named columns; a thin wrapper so writers read as a column list.
pub fn batch(columns: Vec<(&str, Arc<dyn Array>)>) -> Result<RecordBatch> {
    Ok(RecordBatch::try_from_iter(columns)?)
}
