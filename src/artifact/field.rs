//! `wespr.field`: the wind field, one row per cell (row-major, south row first), physical units.

use std::path::Path;

use anyhow::Result;
use semver::Version;
use serde_json::json;

use super::cells::{GriddedRead, GriddedTable, read_gridded};
use super::{Artifact, ArtifactMeta, Lineage};
use crate::wind::WindField;

const VALUE_COLUMNS: [&str; 5] = ["ux", "uy", "speed", "rms", "density"];

impl Artifact for WindField {
    const SCHEMA: &'static str = "wespr.field";
    const VERSION: Version = Version::new(1, 0, 0);
    const FILE_NAME: &'static str = "field.parquet";

    fn write(&self, path: &Path, lineage: &Lineage) -> Result<()> {
        let values = [&self.ux, &self.uy, &self.speed, &self.rms, &self.density];
        GriddedTable {
            frame: self.frame(),
            solid: &self.solid,
            values: VALUE_COLUMNS.into_iter().zip(values.map(Vec::as_slice)).collect(),
            units: json!({"ux": "m/s", "uy": "m/s", "speed": "m/s", "rms": "m/s", "density": "lattice"}),
            info: serde_json::to_value(&self.info)?,
        }
        .write(path, Self::SCHEMA, &Self::VERSION, lineage)
    }

    fn read(path: &Path) -> Result<(Self, ArtifactMeta)> {
        let GriddedRead { frame, solid, values, meta } = read_gridded(path, Self::SCHEMA, &Self::VERSION, VALUE_COLUMNS)?;
        let [ux, uy, speed, rms, density] = values;
        let field = WindField {
            nx: frame.nx,
            ny: frame.ny,
            resolution: frame.resolution,
            origin: frame.origin,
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
