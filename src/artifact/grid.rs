//! `wespr.grid`: the occupancy grid, one row per cell (row-major, south row first).

use std::path::Path;
use std::sync::Arc;

use anyhow::{Result, bail};
use arrow::array::{Array, BooleanArray, Float64Array, UInt32Array};
use nalgebra::Point2;
use semver::Version;
use serde_json::json;

use super::parquet::{batch, column};
use super::{Artifact, ArtifactMeta, Lineage};
use crate::grid::OccupancyGrid;

impl Artifact for OccupancyGrid {
    const SCHEMA: &'static str = "wespr.grid";
    const VERSION: Version = Version::new(1, 0, 0);
    const FILE_NAME: &'static str = "grid.parquet";

    fn write(&self, path: &Path, lineage: &Lineage) -> Result<()> {
        let cells = self.nx * self.ny;
        let (i, j): (Vec<u32>, Vec<u32>) = (0..cells).map(|k| ((k % self.nx) as u32, (k / self.nx) as u32)).unzip();
        let centres: Vec<_> = (0..cells).map(|k| self.cell_centre(k % self.nx, k / self.nx)).collect();
        let table = batch(vec![
            ("i", Arc::new(UInt32Array::from(i))),
            ("j", Arc::new(UInt32Array::from(j))),
            ("x", Arc::new(Float64Array::from_iter_values(centres.iter().map(|c| c.x)))),
            ("y", Arc::new(Float64Array::from_iter_values(centres.iter().map(|c| c.y)))),
            ("solid", Arc::new(BooleanArray::from(self.solid.clone()))),
        ])?;
        let meta = ArtifactMeta {
            schema: Self::SCHEMA.into(),
            schema_version: Self::VERSION,
            lineage: lineage.clone(),
            attrs: json!({
                "nx": self.nx,
                "ny": self.ny,
                "resolution_m": self.resolution,
                "origin_m": [self.origin.x, self.origin.y],
                "h_min_m": self.h_min,
                "solid_cells": self.solid_count(),
            }),
        };
        super::parquet::write(path, &table, &meta)
    }

    fn read(path: &Path) -> Result<(Self, ArtifactMeta)> {
        let (table, meta) = super::parquet::read(path)?;
        meta.expect_schema(Self::SCHEMA, &Self::VERSION, path)?;
        let nx: usize = meta.attr("nx", path)?;
        let ny: usize = meta.attr("ny", path)?;
        let origin: [f64; 2] = meta.attr("origin_m", path)?;
        if table.num_rows() != nx * ny {
            bail!("{}: {} rows, but attrs say {nx} × {ny} = {} cells", path.display(), table.num_rows(), nx * ny);
        }
        let (i, j) = (column::<UInt32Array>(&table, "i", path)?, column::<UInt32Array>(&table, "j", path)?);
        if let Some(k) = (0..nx * ny).find(|&k| i.value(k) as usize != k % nx || j.value(k) as usize != k / nx) {
            bail!("{}: row {k} is cell ({}, {}), rows must be row-major from the south row", path.display(), i.value(k), j.value(k));
        }
        let solid = column::<BooleanArray>(&table, "solid", path)?;
        if solid.null_count() > 0 {
            bail!("{}: column \"solid\" has {} nulls", path.display(), solid.null_count());
        }
        let grid = OccupancyGrid {
            nx,
            ny,
            resolution: meta.attr("resolution_m", path)?,
            origin: Point2::new(origin[0], origin[1]),
            h_min: meta.attr("h_min_m", path)?,
            solid: solid.values().iter().collect(),
        };
        Ok((grid, meta))
    }
}
