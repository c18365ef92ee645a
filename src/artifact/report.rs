//! `wespr.report` (`report.parquet`): the index of a report's files (tables, figures, the Rerun
//! recording), which sit beside it in the same store entry. Publishing copies exactly these files,
//! checked against their hashes, into `reports/<pipeline>/`.

use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result};
use arrow::array::{Array, StringArray, UInt64Array};
use semver::Version;
use serde_json::json;

use super::parquet::{batch, column};
use super::{Artifact, ArtifactMeta, Lineage};

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IndexedFile {
    pub name: String,
    pub bytes: u64,
    pub blake3: String,
}

/// The files of one report, in the order they were rendered.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportIndex {
    /// The pipeline the report is of (its directory under `reports/`).
    pub pipeline: String,
    pub files: Vec<IndexedFile>,
}

impl Artifact for ReportIndex {
    const SCHEMA: &'static str = "wespr.report";
    const VERSION: Version = Version::new(1, 0, 0);
    const FILE_NAME: &'static str = "report.parquet";

    fn write(&self, path: &Path, lineage: &Lineage) -> Result<()> {
        let f = &self.files;
        let columns: Vec<(&str, Arc<dyn Array>)> = vec![
            ("name", Arc::new(f.iter().map(|x| Some(x.name.as_str())).collect::<StringArray>())),
            ("bytes", Arc::new(UInt64Array::from_iter_values(f.iter().map(|x| x.bytes)))),
            ("blake3", Arc::new(f.iter().map(|x| Some(x.blake3.as_str())).collect::<StringArray>())),
        ];
        let meta = ArtifactMeta {
            schema: Self::SCHEMA.into(),
            schema_version: Self::VERSION,
            lineage: lineage.clone(),
            attrs: json!({"pipeline": self.pipeline}),
        };
        super::parquet::write(path, &batch(columns)?, &meta)
    }

    fn read(path: &Path) -> Result<(Self, ArtifactMeta)> {
        let (t, meta) = super::parquet::read(path)?;
        meta.expect_schema(Self::SCHEMA, &Self::VERSION, path)?;
        let pipeline = meta.attrs["pipeline"].as_str().with_context(|| format!("{}: attrs.pipeline is missing", path.display()))?.to_owned();
        let (names, bytes, hashes) =
            (column::<StringArray>(&t, "name", path)?, column::<UInt64Array>(&t, "bytes", path)?, column::<StringArray>(&t, "blake3", path)?);
        let files = (0..t.num_rows())
            .map(|k| {
                if names.is_null(k) || hashes.is_null(k) {
                    anyhow::bail!("{}: row {k} has no file name or hash", path.display());
                }
                Ok(IndexedFile { name: names.value(k).to_owned(), bytes: bytes.value(k), blake3: hashes.value(k).to_owned() })
            })
            .collect::<Result<_>>()?;
        Ok((ReportIndex { pipeline, files }, meta))
    }
}
