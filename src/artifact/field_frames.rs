//! `wespr.field_frames`: the time-resolved wind field. One row per cell per frame: frame after
//! frame, each row-major from the south row, with the frame number and the velocity (f16 or
//! f32, as the pipeline chose). The cells' coordinates are implicit (the grid in attrs, as in
//! `wespr.field`): per-row i, j, x, y would multiply the file's size for what one line of
//! arithmetic recovers, and the frame column run-length encodes to almost nothing.

use std::path::Path;
use std::sync::Arc;

use anyhow::{Result, bail};
use arrow::array::{Array, Float16Array, Float32Array, UInt32Array};
use nalgebra::Point2;
use semver::Version;
use serde_json::json;

use super::parquet::column;
use super::{Artifact, ArtifactMeta, Lineage};
use crate::grid::GridFrame;
use crate::wind::{Precision, WindFrames};

impl Artifact for WindFrames {
    const SCHEMA: &'static str = "wespr.field_frames";
    const VERSION: Version = Version::new(1, 0, 0);
    const FILE_NAME: &'static str = "field_frames.parquet";

    fn write(&self, path: &Path, lineage: &Lineage) -> Result<()> {
        let cells = self.grid.cells();
        let frame = UInt32Array::from_iter_values((0..self.ux.len()).map(|k| (k / cells) as u32));
        let component = |values: &[f32]| -> Arc<dyn Array> {
            match self.precision {
                Precision::F16 => Arc::new(Float16Array::from_iter_values(values.iter().map(|&v| half::f16::from_f32(v)))),
                Precision::F32 => Arc::new(Float32Array::from(values.to_vec())),
            }
        };
        let mut attrs = self.grid.attrs();
        attrs.insert("start_s".into(), self.start_s.into());
        attrs.insert("interval_s".into(), self.interval_s.into());
        attrs.insert("frames".into(), self.count().into());
        attrs.insert("precision".into(), serde_json::to_value(self.precision)?);
        attrs.insert("units".into(), json!({"ux": "m/s", "uy": "m/s", "time": "s since the fans started"}));
        let meta = ArtifactMeta { schema: Self::SCHEMA.into(), schema_version: Self::VERSION, lineage: lineage.clone(), attrs: attrs.into() };
        let batch = super::parquet::batch(vec![("frame", Arc::new(frame)), ("ux", component(&self.ux)), ("uy", component(&self.uy))])?;
        super::parquet::write_plain(path, &batch, &meta, &["ux", "uy"])
    }

    fn read(path: &Path) -> Result<(Self, ArtifactMeta)> {
        let (table, meta) = super::parquet::read(path)?;
        meta.expect_schema(Self::SCHEMA, &Self::VERSION, path)?;
        let origin: [f64; 2] = meta.attr("origin_m", path)?;
        let grid = GridFrame {
            nx: meta.attr("nx", path)?,
            ny: meta.attr("ny", path)?,
            resolution: meta.attr("resolution_m", path)?,
            origin: Point2::new(origin[0], origin[1]),
        };
        let (frames, precision): (usize, Precision) = (meta.attr("frames", path)?, meta.attr("precision", path)?);
        let cells = grid.cells();
        if table.num_rows() != frames * cells {
            bail!("{}: {} rows, but attrs say {frames} frames of {} × {} cells", path.display(), table.num_rows(), grid.nx, grid.ny);
        }
        let frame = column::<UInt32Array>(&table, "frame", path)?;
        if let Some(k) = (0..table.num_rows()).find(|&k| frame.value(k) as usize != k / cells) {
            bail!("{}: row {k} is in frame {}, but frames must follow one another, {cells} rows each", path.display(), frame.value(k));
        }
        let component = |name: &str| -> Result<Vec<f32>> {
            let values: Vec<f32> = match precision {
                Precision::F16 => column::<Float16Array>(&table, name, path)?.values().iter().map(|v| v.to_f32()).collect(),
                Precision::F32 => column::<Float32Array>(&table, name, path)?.values().to_vec(),
            };
            if table.column_by_name(name).is_some_and(|c| c.null_count() > 0) {
                bail!("{}: column {name:?} has nulls", path.display());
            }
            Ok(values)
        };
        let frames = WindFrames {
            grid,
            start_s: meta.attr("start_s", path)?,
            interval_s: meta.attr("interval_s", path)?,
            precision,
            ux: component("ux")?,
            uy: component("uy")?,
        };
        Ok((frames, meta))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::artifact::Lineage;

    fn frames(precision: Precision) -> WindFrames {
        let grid = GridFrame { nx: 3, ny: 2, resolution: 0.5, origin: Point2::new(1.0, 0.0) };
        // Frame k, cell c: ux = k + c/10, uy = −ux; rounded as the precision stores it.
        let ux: Vec<f32> = (0..3 * 6).map(|k| precision.round((k / 6) as f32 + (k % 6) as f32 / 10.0)).collect();
        let uy = ux.iter().map(|v| -v).collect();
        WindFrames { grid, start_s: 0.5, interval_s: 0.25, precision, ux, uy }
    }

    #[test]
    fn frames_round_trip_in_either_precision() {
        let dir = tempfile::tempdir().unwrap();
        for precision in [Precision::F16, Precision::F32] {
            let path = dir.path().join("f.parquet");
            let written = frames(precision);
            written.write(&path, &Lineage::standalone("test")).unwrap();
            let (read, meta) = WindFrames::read(&path).unwrap();
            assert_eq!(read, written);
            assert_eq!(meta.schema, "wespr.field_frames");
        }
        // f16 keeps 11 significant bits: 1.3 comes back within 2⁻¹¹ of itself, f32 exactly.
        assert!((frames(Precision::F16).ux[3] - 0.3).abs() < 3e-4 && frames(Precision::F32).ux[3] == 0.3);
    }

    #[test]
    fn the_wind_is_interpolated_between_frames_and_absent_outside_them() {
        let f = frames(Precision::F32);
        // Cell (1, 0) centre is (1.75, 0.25): ux = k + 0.1 in frame k.
        let p = Point2::new(1.75, 0.25);
        assert!((f.wind_at(p, 0.5).unwrap().x - 0.1).abs() < 1e-6);
        // Halfway between frames 1 and 2.
        let mid = f.wind_at(p, 0.875).unwrap();
        assert!((mid.x - 1.6).abs() < 1e-6 && (mid.y + 1.6).abs() < 1e-6, "{mid}");
        assert_eq!(f.end_s(), 1.0);
        assert!((f.wind_at(p, 1.0).unwrap().x - 2.1).abs() < 1e-6);
        assert!(f.wind_at(p, 0.49).is_none() && f.wind_at(p, 1.01).is_none());
    }
}
