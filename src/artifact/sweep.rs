//! `sweep.parquet`: one row per point of a sweep (one setting run on one base pipeline): the
//! point, its setting's parameters (`param.<table.key>`), its objective, every figure of its
//! metrics summary (`metric.<figure>`), and the store key of every stage (`key.<stage>`).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::Arc;

use anyhow::Result;
use arrow::array::{Array, Float64Array, StringArray, UInt32Array};
use serde::{Deserialize, Serialize};

use super::{ArtifactMeta, Lineage, parquet};

pub const SCHEMA: &str = "sweep";
pub const SCHEMA_VERSION: &str = "1.0.0";

/// One point's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    pub point: usize,
    pub setting: usize,
    /// The base pipeline (or generated scene) the setting was applied to.
    pub base: String,
    pub params: BTreeMap<String, toml::Value>,
    /// None when the summary lacks a figure the objective needs (`missing` names it).
    pub objective: Option<f64>,
    pub missing: Option<String>,
    /// Each figure of the summary by its name (`kind[.planner][.condition].metric`).
    pub metrics: BTreeMap<String, Option<f64>>,
    /// Stage → store key.
    pub keys: BTreeMap<String, String>,
    /// The stages this point computed; the others it found in the store.
    pub ran: Vec<String>,
}

/// A parameter's value as a table cell: numbers as numbers, everything else as its TOML text.
pub fn param_number(v: &toml::Value) -> Option<f64> {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

pub fn param_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Writes the rows (in point order) with the sweep's definition as the file's parameters.
pub fn write(path: &Path, rows: &[SweepRow], definition: serde_json::Value) -> Result<()> {
    let union = |f: &dyn Fn(&SweepRow) -> Vec<String>| rows.iter().flat_map(f).collect::<BTreeSet<String>>();
    let params = union(&|r| r.params.keys().cloned().collect());
    let metrics = union(&|r| r.metrics.keys().cloned().collect());
    let stages = union(&|r| r.keys.keys().cloned().collect());
    let mut columns: Vec<(String, Arc<dyn Array>)> = vec![
        ("point".into(), Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.point as u32)))),
        ("setting".into(), Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.setting as u32)))),
        ("base".into(), Arc::new(StringArray::from_iter_values(rows.iter().map(|r| r.base.as_str())))),
    ];
    for key in &params {
        let values: Vec<Option<&toml::Value>> = rows.iter().map(|r| r.params.get(key)).collect();
        let column: Arc<dyn Array> = if values.iter().flatten().all(|v| param_number(v).is_some()) {
            Arc::new(Float64Array::from(values.iter().map(|v| v.and_then(param_number)).collect::<Vec<_>>()))
        } else {
            Arc::new(StringArray::from(values.iter().map(|v| v.map(param_text)).collect::<Vec<_>>()))
        };
        columns.push((format!("param.{key}"), column));
    }
    columns.push(("objective".into(), Arc::new(Float64Array::from(rows.iter().map(|r| r.objective).collect::<Vec<_>>()))));
    columns.push(("objective_missing".into(), Arc::new(StringArray::from(rows.iter().map(|r| r.missing.clone()).collect::<Vec<_>>()))));
    for name in &metrics {
        columns.push((
            format!("metric.{name}"),
            Arc::new(Float64Array::from(rows.iter().map(|r| r.metrics.get(name).copied().flatten()).collect::<Vec<_>>())),
        ));
    }
    for stage in &stages {
        columns.push((format!("key.{stage}"), Arc::new(StringArray::from(rows.iter().map(|r| r.keys.get(stage).cloned()).collect::<Vec<_>>()))));
    }
    columns.push(("stages_run".into(), Arc::new(StringArray::from_iter_values(rows.iter().map(|r| r.ran.join(","))))));
    let batch = parquet::batch(columns.iter().map(|(n, c)| (n.as_str(), c.clone())).collect())?;
    let lineage = Lineage { params: definition, ..Lineage::standalone("sweep") };
    let meta = ArtifactMeta {
        schema: SCHEMA.into(),
        schema_version: SCHEMA_VERSION.parse().expect("a valid version"),
        lineage,
        attrs: serde_json::json!({ "points": rows.len() }),
    };
    parquet::write(path, &batch, &meta)
}
