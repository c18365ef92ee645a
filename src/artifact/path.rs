//! `wespr.path`: both planners' trajectories. The table holds the samples (one row per planner
//! and instant: planner, t, position, velocity, acceleration, jerk, snap, wind at the position);
//! `attrs.paths` holds, per planner, the A* waypoints, the simplified path, the de Boor control
//! points, span durations, the equivalent Bézier segments and the summary figures.

use std::path::Path;
use std::sync::Arc;

use anyhow::{Result, bail};
use arrow::array::{Array, Float64Array, StringArray};
use nalgebra::{Point2, Vector2};
use semver::Version;
use serde::{Deserialize, Serialize};

use super::parquet::{batch, column, f64_values};
use super::{Artifact, ArtifactMeta, Lineage};
use crate::plan::bspline::{DEGREE, Knots, Spline};
use crate::plan::{PlanSet, PlannedPath, Planner, Sample, Summary};

const VECTOR_COLUMNS: [(&str, &str); 6] = [("x", "y"), ("vx", "vy"), ("ax", "ay"), ("jx", "jy"), ("sx", "sy"), ("wind_x", "wind_y")];

/// The per-planner geometry kept in attrs.
#[derive(Serialize, Deserialize)]
struct Geometry {
    planner: Planner,
    astar: Vec<[f64; 2]>,
    simplified: Vec<[f64; 2]>,
    control_points: Vec<[f64; 2]>,
    segment_durations_s: Vec<f64>,
    bezier_segments: Vec<[[f64; 2]; DEGREE + 1]>,
    summary: Summary,
}

fn xy(points: &[Point2<f64>]) -> Vec<[f64; 2]> {
    points.iter().map(|p| [p.x, p.y]).collect()
}

fn points(xy: &[[f64; 2]]) -> Vec<Point2<f64>> {
    xy.iter().map(|&[x, y]| Point2::new(x, y)).collect()
}

impl Artifact for PlanSet {
    const SCHEMA: &'static str = "wespr.path";
    const VERSION: Version = Version::new(1, 0, 0);
    const FILE_NAME: &'static str = "path.parquet";

    fn write(&self, path: &Path, lineage: &Lineage) -> Result<()> {
        let rows = || self.paths.iter().flat_map(|p| p.samples.iter().map(move |s| (p.planner, s)));
        let vectors = |s: &Sample| [s.position.coords, s.velocity, s.acceleration, s.jerk, s.snap, s.wind];
        let mut columns: Vec<(&str, Arc<dyn Array>)> = vec![
            ("planner", Arc::new(StringArray::from(rows().map(|(p, _)| p.name()).collect::<Vec<_>>()))),
            ("t", Arc::new(Float64Array::from_iter_values(rows().map(|(_, s)| s.t)))),
        ];
        for (k, (x, y)) in VECTOR_COLUMNS.iter().enumerate() {
            columns.push((x, Arc::new(Float64Array::from_iter_values(rows().map(|(_, s)| vectors(s)[k].x)))));
            columns.push((y, Arc::new(Float64Array::from_iter_values(rows().map(|(_, s)| vectors(s)[k].y)))));
        }
        let geometry: Vec<Geometry> = self
            .paths
            .iter()
            .map(|p| Geometry {
                planner: p.planner,
                astar: xy(&p.astar),
                simplified: xy(&p.simplified),
                control_points: xy(&p.spline.points),
                segment_durations_s: p.spline.durations(),
                bezier_segments: p.spline.bezier_segments().iter().map(|seg| seg.map(|q| [q.x, q.y])).collect(),
                summary: p.summary.clone(),
            })
            .collect();
        let mut attrs = serde_json::Map::new();
        attrs.insert("paths".into(), serde_json::to_value(&geometry)?);
        attrs.insert("bezier_degree".into(), DEGREE.into());
        attrs.insert(
            "units".into(),
            serde_json::json!({"t": "s", "x": "m", "vx": "m/s", "ax": "m/s^2", "jx": "m/s^3", "sx": "m/s^4", "wind_x": "m/s"}),
        );
        let meta = ArtifactMeta { schema: Self::SCHEMA.into(), schema_version: Self::VERSION, lineage: lineage.clone(), attrs: attrs.into() };
        super::parquet::write(path, &batch(columns)?, &meta)
    }

    fn read(path: &Path) -> Result<(Self, ArtifactMeta)> {
        let (table, meta) = super::parquet::read(path)?;
        meta.expect_schema(Self::SCHEMA, &Self::VERSION, path)?;
        let planner_column = column::<StringArray>(&table, "planner", path)?;
        let t = f64_values(&table, "t", path)?;
        let mut vectors = Vec::new();
        for (x, y) in VECTOR_COLUMNS {
            let (xs, ys) = (f64_values(&table, x, path)?, f64_values(&table, y, path)?);
            vectors.push(xs.into_iter().zip(ys).map(|(x, y)| Vector2::new(x, y)).collect::<Vec<_>>());
        }
        let geometry: Vec<Geometry> = meta.attr("paths", path)?;
        let mut paths = Vec::new();
        for g in geometry {
            let rows: Vec<usize> = (0..table.num_rows()).filter(|&r| planner_column.value(r) == g.planner.name()).collect();
            if rows.is_empty() {
                bail!("{}: attrs list planner {:?} but the table has no samples for it", path.display(), g.planner.name());
            }
            let samples = rows
                .iter()
                .map(|&r| Sample {
                    t: t[r],
                    position: Point2::from(vectors[0][r]),
                    velocity: vectors[1][r],
                    acceleration: vectors[2][r],
                    jerk: vectors[3][r],
                    snap: vectors[4][r],
                    wind: vectors[5][r],
                })
                .collect();
            let durations = &g.segment_durations_s;
            if durations.is_empty() || durations.iter().any(|d| !(d.is_finite() && *d > 0.0)) || durations.len() + DEGREE != g.control_points.len() {
                bail!(
                    "{}: planner {:?} has {} control points for {} span durations (needs spans + {DEGREE}, durations > 0)",
                    path.display(),
                    g.planner.name(),
                    g.control_points.len(),
                    g.segment_durations_s.len()
                );
            }
            paths.push(PlannedPath {
                planner: g.planner,
                astar: points(&g.astar),
                simplified: points(&g.simplified),
                spline: Spline::new(Knots::from_durations(durations), points(&g.control_points)),
                samples,
                summary: g.summary,
            });
        }
        Ok((PlanSet { paths }, meta))
    }
}
