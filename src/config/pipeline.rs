//! The pipeline TOML: a name, the scene (a file or inline), and one parameter table per stage.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use toml::Spanned;

use super::scene::SceneDoc;
use super::source::{ConfigError, SourceFile};
use crate::export::trajectory::Format;
use crate::flight::sim::FlyParams;
use crate::grid::GridParams;
use crate::lbm::field::FieldParams;
use crate::logs::replay::{ReplayDoc, ReplaySource};
use crate::perception::occupancy::PerceptionParams;
use crate::plan::{CostParams, PlanParams};
use crate::scene::Scene;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PipelineDoc {
    name: Spanned<String>,
    scene: Spanned<SceneSourceDoc>,
    #[serde(default)]
    grid: Option<Spanned<GridParams>>,
    #[serde(default)]
    field: Option<Spanned<FieldParams>>,
    #[serde(default)]
    costmap: Option<Spanned<CostParams>>,
    #[serde(default)]
    plan: Option<Spanned<PlanParams>>,
    #[serde(default)]
    fly: Option<Spanned<FlyParams>>,
    #[serde(default)]
    replay: Option<Spanned<ReplayDoc>>,
    #[serde(default)]
    report: Option<ReportDoc>,
}

/// `[report]`: where the report stage's files are published, and what goes with them.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReportDoc {
    /// Directory holding one folder per pipeline, relative to the pipeline file.
    dir: Option<Spanned<String>>,
    /// Each planner's path as a Crazyflie trajectory beside the tables (`wespr export trajectory`).
    trajectory: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneSourceDoc {
    /// Path relative to the pipeline file.
    file: Option<Spanned<String>>,
    inline: Option<SceneDoc>,
    /// A capture TOML (point cloud or depth image, and tags), relative to the pipeline file.
    capture: Option<Spanned<String>>,
    /// How the capture becomes obstacles.
    perception: Option<Spanned<PerceptionParams>>,
}

/// A loaded, validated pipeline: everything the stages need, nothing left to check.
#[derive(Debug, Clone)]
pub struct Pipeline {
    pub name: String,
    pub path: PathBuf,
    pub scene: Scene,
    /// Where the scene was written (a scene file, or this pipeline file when inline).
    pub scene_source: PathBuf,
    pub grid: GridParams,
    pub field: FieldParams,
    pub costmap: CostParams,
    pub plan: PlanParams,
    pub fly: FlyParams,
    /// Recorded flights to use instead of the simulator, when `[replay]` is given.
    pub replay: Option<ReplaySource>,
    /// Where the report is published: `<[report] dir>/<name>/`, the directory relative to the
    /// pipeline file (default: `reports/` beside it).
    pub report_dir: PathBuf,
    /// `[report] trajectory`: each planner's path as a Crazyflie trajectory in the report.
    pub trajectory: Option<Format>,
}

impl Pipeline {
    pub fn load(path: &Path) -> Result<Pipeline, ConfigError> {
        let src = SourceFile::read(path)?;
        let doc: PipelineDoc = src.parse()?;
        let name = doc.name.get_ref().clone();
        if !super::is_valid_name(&name) {
            return Err(src.error(Some(doc.name.span()), format!("pipeline name {name:?} must be non-empty letters, digits, '-' or '_'")));
        }
        let (grid, grid_span) = match &doc.grid {
            Some(g) => (g.get_ref().clone(), Some(g.span())),
            None => (GridParams::default(), None),
        };
        let source = doc.scene.get_ref();
        if let (Some(p), None) = (&source.perception, &source.capture) {
            return Err(
                src.error(Some(p.span()), "[scene.perception] applies to a capture only; add `capture = \"path/to/capture.toml\"` or remove it")
            );
        }
        let (scene, scene_source) = match (&source.file, &source.inline, &source.capture) {
            (Some(file), None, None) => {
                let scene_path = path.parent().unwrap_or(Path::new(".")).join(file.get_ref());
                let scene_src = SourceFile::read(&scene_path)
                    .map_err(|e| src.error(Some(file.span()), format!("scene file {}: {}", scene_path.display(), e.message)))?;
                let scene = scene_src.parse::<SceneDoc>()?.validate(&scene_src)?;
                (scene, scene_path)
            }
            (None, Some(inline), None) => (inline.validate(&src)?, path.to_owned()),
            (None, None, Some(capture)) => {
                let capture_path = path.parent().unwrap_or(Path::new(".")).join(capture.get_ref());
                let perception = source.perception.as_ref().map(|p| p.get_ref().clone()).unwrap_or_default();
                let scene = super::capture::load(&capture_path, &grid, &perception).map_err(|e| match e.location {
                    None if e.path == capture_path && e.message.starts_with("cannot read") => {
                        src.error(Some(capture.span()), format!("capture file {}: {}", capture_path.display(), e.message))
                    }
                    _ => e,
                })?;
                (scene, capture_path)
            }
            _ => {
                return Err(src.error(
                    Some(doc.scene.span()),
                    "[scene] needs exactly one of `file = \"path/to/scene.toml\"`, `capture = \"path/to/capture.toml\"` or an `[scene.inline]` table",
                ));
            }
        };
        let (field, field_span) = table(&doc.field);
        let (costmap, costmap_span) = table(&doc.costmap);
        let (plan, plan_span) = table(&doc.plan);
        let (fly, fly_span) = table(&doc.fly);
        check_tables(&scene, &grid, &field, &costmap, &plan, &fly).map_err(|(table, m)| {
            let span = match table {
                "grid" => grid_span,
                "field" => field_span,
                "costmap" => costmap_span,
                "plan" => plan_span,
                _ => fly_span,
            };
            match (table, span) {
                ("grid", None) => src.error(None, format!("the default [grid] {m}; add a [grid] table with a resolution_m that fits")),
                (_, span) => src.error(span, format!("[{table}] {m}")),
            }
        })?;
        let replay = match &doc.replay {
            Some(r) => {
                Some(r.get_ref().resolve(path.parent().unwrap_or(Path::new("."))).map_err(|m| src.error(Some(r.span()), format!("[replay] {m}")))?)
            }
            None => None,
        };
        let pipeline_dir = path.parent().unwrap_or(Path::new("."));
        let report = doc.report.as_ref();
        let report_root = match report.and_then(|r| r.dir.as_ref()) {
            Some(dir) if dir.get_ref().trim().is_empty() => {
                return Err(src.error(Some(dir.span()), "[report] dir is empty; name a directory, e.g. dir = \"../reports\""));
            }
            Some(dir) => pipeline_dir.join(dir.get_ref()),
            None => pipeline_dir.join("reports"),
        };
        let report_dir = report_root.join(&name);
        let trajectory = match report.and_then(|r| r.trajectory.as_ref()) {
            None => None,
            Some(t) => trajectory_format(t.get_ref()).map_err(|m| src.error(Some(t.span()), format!("[report] {m}")))?,
        };
        Ok(Pipeline { name, path: path.to_owned(), scene, scene_source, grid, field, costmap, plan, fly, replay, report_dir, trajectory })
    }
}

impl Pipeline {
    /// This pipeline with `set` applied to its stage tables and checked again: each key is
    /// `table.key` (e.g. `"costmap.model"`) over `grid`, `field`, `costmap`, `plan` or `fly`,
    /// checked as the file's own tables are, or `report.trajectory`. A sweep's point.
    pub fn with(&self, set: &BTreeMap<String, toml::Value>) -> Result<Pipeline, String> {
        let mut p = self.clone();
        for (path, value) in set {
            let (table, key) = path.split_once('.').ok_or_else(|| format!("set key {path:?} must be TABLE.KEY, e.g. \"costmap.model\""))?;
            let done = match table {
                "grid" => set_key(&mut p.grid, key, value),
                "field" => set_key(&mut p.field, key, value),
                "costmap" => set_key(&mut p.costmap, key, value),
                "plan" => set_key(&mut p.plan, key, value),
                "fly" => set_key(&mut p.fly, key, value),
                "report" if key == "trajectory" => value.as_str().ok_or_else(|| "expected a string".to_owned()).and_then(|v| {
                    p.trajectory = trajectory_format(v)?;
                    Ok(())
                }),
                _ => return Err(format!("set key {path:?}: no stage table {table:?}; use grid, field, costmap, plan, fly or report.trajectory")),
            };
            done.map_err(|e| match super::changes::find(table, key) {
                Some(change) => format!("set {path:?}: {}", change.message()),
                None => format!("set {path:?}: {e}"),
            })?;
        }
        check_tables(&p.scene, &p.grid, &p.field, &p.costmap, &p.plan, &p.fly).map_err(|(table, m)| format!("[{table}] {m}"))?;
        Ok(p)
    }

    /// [`Pipeline::with`], named `name`, its report beside this one's under `name`. A variant is
    /// a comparison, so it writes no Crazyflie trajectories unless `set` asks for them: the
    /// pipeline's own report has those.
    pub fn variant(&self, name: &str, set: &BTreeMap<String, toml::Value>) -> Result<Pipeline, String> {
        let mut p = Pipeline { trajectory: None, ..self.clone() }.with(set)?;
        p.rename(name)?;
        Ok(p)
    }

    /// This pipeline with its flights from `source` instead of the simulator, named `name`
    /// (default `<name>-replay`) so the simulated run's records and report stay as they are.
    pub fn replayed(&self, source: ReplaySource, name: Option<&str>) -> Result<Pipeline, String> {
        // The replay recomputes the pipeline's own plan: its trajectories are in the pipeline's report.
        let mut p = Pipeline { replay: Some(source), trajectory: None, ..self.clone() };
        p.rename(name.unwrap_or(&format!("{}-replay", self.name)))?;
        Ok(p)
    }

    /// Names the pipeline `name`, its report beside the old one's.
    fn rename(&mut self, name: &str) -> Result<(), String> {
        if !super::is_valid_name(name) {
            return Err(format!("name {name:?} must be non-empty letters, digits, '-' or '_'"));
        }
        self.report_dir = self.report_dir.with_file_name(name);
        self.name = name.to_owned();
        Ok(())
    }
}

/// `[report] trajectory`'s value: a format, or "off".
fn trajectory_format(value: &str) -> Result<Option<Format>, String> {
    match value {
        "off" => Ok(None),
        v => Format::parse(v).map(Some).ok_or_else(|| format!("trajectory = {v:?}: expected \"poly4d\", \"compressed\", \"csv\" or \"off\"")),
    }
}

/// Checks the stage tables against the scene and each other, in stage order; on failure, which
/// table and why.
fn check_tables(
    scene: &Scene,
    grid: &GridParams,
    field: &FieldParams,
    costmap: &CostParams,
    plan: &PlanParams,
    fly: &FlyParams,
) -> Result<(), (&'static str, String)> {
    grid.validate(scene).map_err(|m| ("grid", m))?;
    field.validate(grid.resolution_m, scene).map_err(|m| ("field", m))?;
    costmap.validate(scene).map_err(|m| ("costmap", m))?;
    plan.validate().map_err(|m| ("plan", m))?;
    fly.validate().map_err(|m| ("fly", m))
}

/// Sets `key` of `params` to `value` through the table's own serde shape, so an unknown key or a
/// value of the wrong type is refused as in a file.
fn set_key<T: Serialize + DeserializeOwned>(params: &mut T, key: &str, value: &toml::Value) -> Result<(), String> {
    let mut table = toml::Table::try_from(&*params).map_err(|e| e.to_string())?;
    table.insert(key.to_owned(), value.clone());
    *params = table.try_into::<T>().map_err(|e| e.message().to_owned())?;
    Ok(())
}

/// A stage's parameter table (its defaults when absent) and where it was written.
fn table<T: Clone + Default>(doc: &Option<Spanned<T>>) -> (T, Option<std::ops::Range<usize>>) {
    match doc {
        Some(t) => (t.get_ref().clone(), Some(t.span())),
        None => (T::default(), None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// env2 writes trajectories; its variants do not unless `set` asks, in a format it checks.
    #[test]
    fn variants_write_trajectories_only_when_set_asks() {
        let env2 = Pipeline::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/env2.toml")).unwrap();
        assert_eq!(env2.trajectory, Some(Format::Poly4d));
        assert_eq!(env2.variant("v", &BTreeMap::new()).unwrap().trajectory, None);
        let set = |v: &str| BTreeMap::from([("report.trajectory".to_owned(), toml::Value::String(v.into()))]);
        assert_eq!(env2.variant("v", &set("csv")).unwrap().trajectory, Some(Format::Csv));
        assert_eq!(env2.variant("v", &set("off")).unwrap().trajectory, None);
        let err = env2.variant("v", &set("bezier")).unwrap_err();
        assert!(err.contains("report.trajectory") && err.contains("expected \"poly4d\""), "{err}");
    }

    /// A sweep's `[set]` or `[axes]` naming a key of an earlier wespr is told what it became.
    #[test]
    fn setting_an_old_key_says_what_it_became() {
        let env2 = Pipeline::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/env2.toml")).unwrap();
        let set = |key: &str| BTreeMap::from([(key.to_owned(), toml::Value::Float(0.1))]);
        let err = env2.with(&set("fly.gust_correlation_s")).unwrap_err();
        assert!(
            err.starts_with("set \"fly.gust_correlation_s\": [fly] `gust_correlation_s`") && err.contains("renamed to `gust_length_scale_m`"),
            "{err}"
        );
        assert!(env2.with(&set("fly.gust_length_scale_m")).is_ok());
    }
}
