//! `wespr.scene`: one row per scene element (obstacle, fan, start, goal); scalars in attrs.

use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use arrow::array::{Array, Float64Array, Float64Builder, ListArray, ListBuilder, StringArray};
use nalgebra::{Point2, Vector2};
use semver::Version;
use serde_json::json;

use super::parquet::{batch, column};
use super::{Artifact, ArtifactMeta, Lineage};
use crate::geometry::Polygon;
use crate::scene::{Fan, FanSetting, Obstacle, Scene, Side};

/// One table row; `None` where a column does not apply to the element's kind.
#[derive(Default)]
struct Row {
    kind: &'static str,
    name: String,
    x: f64,
    y: f64,
    height: Option<f64>,
    footprint: Option<Vec<Point2<f64>>>,
    direction: Option<Vector2<f64>>,
    outlet_width: Option<f64>,
    speed_mps: Option<f64>,
    speed_setting: Option<&'static str>,
}

impl Artifact for Scene {
    const SCHEMA: &'static str = "wespr.scene";
    const VERSION: Version = Version::new(1, 0, 0);
    const FILE_NAME: &'static str = "scene.parquet";

    fn write(&self, path: &Path, lineage: &Lineage) -> Result<()> {
        let mut rows = vec![
            Row { kind: "start", name: "start".into(), x: self.start.x, y: self.start.y, ..Row::default() },
            Row { kind: "goal", name: "goal".into(), x: self.goal.x, y: self.goal.y, ..Row::default() },
        ];
        rows.extend(self.obstacles.iter().map(|o| {
            let c = o.footprint.centroid();
            Row {
                kind: "obstacle",
                name: o.name.clone(),
                x: c.x,
                y: c.y,
                height: Some(o.height),
                footprint: Some(o.footprint.vertices().to_vec()),
                ..Row::default()
            }
        }));
        rows.extend(self.fans.iter().map(|f| Row {
            kind: "fan",
            name: f.name.clone(),
            x: f.position.x,
            y: f.position.y,
            direction: Some(f.direction),
            outlet_width: Some(f.outlet_width),
            speed_mps: Some(f.speed_mps),
            speed_setting: f.setting.map(FanSetting::name),
            ..Row::default()
        }));
        let f64s = |f: fn(&Row) -> Option<f64>| Arc::new(rows.iter().map(f).collect::<Float64Array>());
        let footprint = |coord: fn(&Point2<f64>) -> f64| {
            let mut list = ListBuilder::new(Float64Builder::new());
            for r in &rows {
                match &r.footprint {
                    Some(vs) => {
                        list.values().append_slice(&vs.iter().map(coord).collect::<Vec<_>>());
                        list.append(true);
                    }
                    None => list.append(false),
                }
            }
            Arc::new(list.finish())
        };
        let table = batch(vec![
            ("kind", Arc::new(rows.iter().map(|r| Some(r.kind)).collect::<StringArray>())),
            ("name", Arc::new(rows.iter().map(|r| Some(r.name.as_str())).collect::<StringArray>())),
            ("x", f64s(|r| Some(r.x))),
            ("y", f64s(|r| Some(r.y))),
            ("height", f64s(|r| r.height)),
            ("footprint_x", footprint(|p| p.x)),
            ("footprint_y", footprint(|p| p.y)),
            ("dir_x", f64s(|r| r.direction.map(|d| d.x))),
            ("dir_y", f64s(|r| r.direction.map(|d| d.y))),
            ("outlet_width", f64s(|r| r.outlet_width)),
            ("speed_mps", f64s(|r| r.speed_mps)),
            ("speed_setting", Arc::new(rows.iter().map(|r| r.speed_setting).collect::<StringArray>())),
        ])?;
        let meta = ArtifactMeta {
            schema: Self::SCHEMA.into(),
            schema_version: Self::VERSION,
            lineage: lineage.clone(),
            attrs: json!({
                "name": self.name,
                "arena_m": [self.arena.x, self.arena.y],
                "walls": self.walls,
                "h_min_m": self.h_min,
                "drone_radius_m": self.drone_radius,
            }),
        };
        super::parquet::write(path, &table, &meta)
    }

    fn read(path: &Path) -> Result<(Self, ArtifactMeta)> {
        let (table, meta) = super::parquet::read(path)?;
        meta.expect_schema(Self::SCHEMA, &Self::VERSION, path)?;
        let arena: [f64; 2] = meta.attr("arena_m", path)?;
        let walls: Vec<Side> = meta.attr("walls", path)?;
        let kind = column::<StringArray>(&table, "kind", path)?;
        let name = column::<StringArray>(&table, "name", path)?;
        let [x, y, height, dir_x, dir_y, outlet_width, speed] =
            ["x", "y", "height", "dir_x", "dir_y", "outlet_width", "speed_mps"].map(|c| column::<Float64Array>(&table, c, path));
        let (x, y, height, dir_x, dir_y, outlet_width, speed) = (x?, y?, height?, dir_x?, dir_y?, outlet_width?, speed?);
        let setting = column::<StringArray>(&table, "speed_setting", path)?;
        let [fx, fy] = ["footprint_x", "footprint_y"].map(|c| column::<ListArray>(&table, c, path));
        let (fx, fy) = (fx?, fy?);

        let required = |col: &Float64Array, row: usize, what: &str| -> Result<f64> {
            if col.is_null(row) { bail!("{}: row {row} ({}) has no {what}", path.display(), name.value(row)) } else { Ok(col.value(row)) }
        };
        let (mut start, mut goal) = (None, None);
        let (mut obstacles, mut fans) = (Vec::new(), Vec::new());
        for row in 0..table.num_rows() {
            let p = Point2::new(x.value(row), y.value(row));
            match kind.value(row) {
                "start" => start = Some(p),
                "goal" => goal = Some(p),
                "obstacle" => {
                    let coords = |list: &ListArray| -> Result<Vec<f64>> {
                        let values = list.value(row);
                        let values = values.as_any().downcast_ref::<Float64Array>().context("footprint lists must hold f64")?;
                        Ok(values.values().to_vec())
                    };
                    let vertices = coords(fx)?.into_iter().zip(coords(fy)?).map(|(x, y)| Point2::new(x, y)).collect();
                    let footprint =
                        Polygon::new(vertices).with_context(|| format!("{}: obstacle {} has a bad footprint", path.display(), name.value(row)))?;
                    obstacles.push(Obstacle { name: name.value(row).into(), footprint, height: required(height, row, "height")? });
                }
                "fan" => fans.push(Fan {
                    name: name.value(row).into(),
                    position: p,
                    direction: Vector2::new(required(dir_x, row, "dir_x")?, required(dir_y, row, "dir_y")?),
                    outlet_width: required(outlet_width, row, "outlet_width")?,
                    speed_mps: required(speed, row, "speed_mps")?,
                    setting: match setting.is_null(row) {
                        true => None,
                        false => Some(FanSetting::parse(setting.value(row)).with_context(|| {
                            format!("{}: fan {} has unknown speed_setting {:?}", path.display(), name.value(row), setting.value(row))
                        })?),
                    },
                }),
                other => bail!("{}: row {row} has unknown kind {other:?}", path.display()),
            }
        }
        let scene = Scene {
            name: meta.attr("name", path)?,
            arena: Vector2::new(arena[0], arena[1]),
            walls,
            h_min: meta.attr("h_min_m", path)?,
            drone_radius: meta.attr("drone_radius_m", path)?,
            start: start.with_context(|| format!("{}: no start row", path.display()))?,
            goal: goal.with_context(|| format!("{}: no goal row", path.display()))?,
            obstacles,
            fans,
        };
        Ok((scene, meta))
    }
}
