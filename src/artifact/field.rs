//! `wespr.field`: the wind field, one row per cell (row-major, south row first), physical units.

use std::path::Path;
use std::sync::Arc;

use anyhow::Result;
use arrow::array::Float32Array;
use semver::Version;
use serde_json::json;

use super::parquet::{batch, f32_values};
use super::{Artifact, ArtifactMeta, Lineage};
use crate::grid::GridFrame;
use crate::wind::WindField;

const VALUE_COLUMNS: [&str; 5] = ["ux", "uy", "speed", "rms", "density"];

impl Artifact for WindField {
    const SCHEMA: &'static str = "wespr.field";
    const VERSION: Version = Version::new(1, 0, 0);
    const FILE_NAME: &'static str = "field.parquet";

    fn write(&self, path: &Path, lineage: &Lineage) -> Result<()> {
        let layout = self.frame();
        let mut columns = layout.columns(&self.solid);
        for (name, values) in VALUE_COLUMNS.iter().zip([&self.ux, &self.uy, &self.speed, &self.rms, &self.density]) {
            columns.push((name, Arc::new(Float32Array::from(values.clone()))));
        }
        let mut attrs = layout.attrs();
        attrs.insert("units".into(), json!({"ux": "m/s", "uy": "m/s", "speed": "m/s", "rms": "m/s", "density": "lattice"}));
        attrs.insert("info".into(), serde_json::to_value(&self.info)?);
        let meta = ArtifactMeta { schema: Self::SCHEMA.into(), schema_version: Self::VERSION, lineage: lineage.clone(), attrs: attrs.into() };
        super::parquet::write(path, &batch(columns)?, &meta)
    }

    fn read(path: &Path) -> Result<(Self, ArtifactMeta)> {
        let (table, meta) = super::parquet::read(path)?;
        meta.expect_schema(Self::SCHEMA, &Self::VERSION, path)?;
        let (layout, solid) = GridFrame::read(&table, &meta, path)?;
        let values = VALUE_COLUMNS.iter().map(|name| f32_values(&table, name, path)).collect::<Result<Vec<_>>>()?;
        let [ux, uy, speed, rms, density]: [Vec<f32>; 5] = values.try_into().expect("five value columns");
        let field = WindField {
            nx: layout.nx,
            ny: layout.ny,
            resolution: layout.resolution,
            origin: layout.origin,
            solid,
            ux,
            uy,
            speed,
            rms,
            density,
            info: meta.attr("info", path)?,
        };
        Ok((field, meta))
    }
}
