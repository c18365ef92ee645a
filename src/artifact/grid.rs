//! `wespr.grid`: the occupancy grid, one row per cell (row-major, south row first).

use std::path::Path;

use anyhow::Result;
use semver::Version;

use super::parquet::batch;
use super::{Artifact, ArtifactMeta, Lineage};
use crate::grid::{GridFrame, OccupancyGrid};

impl Artifact for OccupancyGrid {
    const SCHEMA: &'static str = "wespr.grid";
    const VERSION: Version = Version::new(1, 0, 0);
    const FILE_NAME: &'static str = "grid.parquet";

    fn write(&self, path: &Path, lineage: &Lineage) -> Result<()> {
        let layout = self.frame();
        let mut attrs = layout.attrs();
        attrs.insert("h_min_m".into(), self.h_min.into());
        attrs.insert("solid_cells".into(), self.solid_count().into());
        let meta = ArtifactMeta { schema: Self::SCHEMA.into(), schema_version: Self::VERSION, lineage: lineage.clone(), attrs: attrs.into() };
        super::parquet::write(path, &batch(layout.columns(&self.solid))?, &meta)
    }

    fn read(path: &Path) -> Result<(Self, ArtifactMeta)> {
        let (table, meta) = super::parquet::read(path)?;
        meta.expect_schema(Self::SCHEMA, &Self::VERSION, path)?;
        let (layout, solid) = GridFrame::read(&table, &meta, path)?;
        let grid = OccupancyGrid {
            nx: layout.nx,
            ny: layout.ny,
            resolution: layout.resolution,
            origin: layout.origin,
            h_min: meta.attr("h_min_m", path)?,
            solid,
        };
        Ok((grid, meta))
    }
}
