//! `wespr.costmap`: both cost maps on the planning grid, one row per cell (row-major, south row
//! first). `solid` is the dilated obstacle set the planner never enters; `clearance` the distance
//! to the undilated obstacles or the arena edge; ux … rms the field interpolated onto the grid.

use std::path::Path;
use std::sync::Arc;

use anyhow::Result;
use arrow::array::Float32Array;
use semver::Version;
use serde_json::json;

use super::parquet::{batch, f32_values};
use super::{Artifact, ArtifactMeta, Lineage};
use crate::grid::GridFrame;
use crate::plan::CostMap;

const VALUE_COLUMNS: [&str; 7] = ["clearance", "ux", "uy", "speed", "rms", "cost_wespr", "cost_base"];

impl Artifact for CostMap {
    const SCHEMA: &'static str = "wespr.costmap";
    const VERSION: Version = Version::new(1, 0, 0);
    const FILE_NAME: &'static str = "costmap.parquet";

    fn write(&self, path: &Path, lineage: &Lineage) -> Result<()> {
        let mut columns = self.frame.columns(&self.obstacle);
        let values = [&self.clearance, &self.ux, &self.uy, &self.speed, &self.rms, &self.wespr, &self.base];
        for (name, values) in VALUE_COLUMNS.iter().zip(values) {
            columns.push((name, Arc::new(Float32Array::from(values.clone()))));
        }
        let mut attrs = self.frame.attrs();
        attrs.insert(
            "units".into(),
            json!({"clearance": "m", "ux": "m/s", "uy": "m/s", "speed": "m/s", "rms": "m/s", "cost_wespr": "1", "cost_base": "1"}),
        );
        attrs.insert("info".into(), serde_json::to_value(&self.info)?);
        let meta = ArtifactMeta { schema: Self::SCHEMA.into(), schema_version: Self::VERSION, lineage: lineage.clone(), attrs: attrs.into() };
        super::parquet::write(path, &batch(columns)?, &meta)
    }

    fn read(path: &Path) -> Result<(Self, ArtifactMeta)> {
        let (table, meta) = super::parquet::read(path)?;
        meta.expect_schema(Self::SCHEMA, &Self::VERSION, path)?;
        let (frame, obstacle) = GridFrame::read(&table, &meta, path)?;
        let values = VALUE_COLUMNS.iter().map(|name| f32_values(&table, name, path)).collect::<Result<Vec<_>>>()?;
        let [clearance, ux, uy, speed, rms, wespr, base]: [Vec<f32>; 7] = values.try_into().expect("seven value columns");
        let costmap = CostMap { frame, obstacle, clearance, ux, uy, speed, rms, wespr, base, info: meta.attr("info", path)? };
        Ok((costmap, meta))
    }
}
