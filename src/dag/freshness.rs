//! Keys and freshness. A stage's key hashes (stage, version, parameters, input keys), so every
//! key of the pipeline is known before anything runs; a stage is fresh when the store holds a
//! valid entry under its key. When it does not, the reasons come from diffing against the
//! pipeline's latest run record.

use std::collections::BTreeMap;
use std::fmt;

use serde_json::{Value, json};

use super::Dag;
use crate::store::runs::RunRecord;
use crate::store::{EntryState, Manifest, Store};

#[derive(Debug)]
pub struct PlannedStage {
    pub index: usize,
    pub name: &'static str,
    pub version: &'static str,
    pub key: String,
    pub params: Value,
    pub params_hash: String,
    /// Upstream stage → key.
    pub inputs: BTreeMap<String, String>,
    pub state: State,
}

#[derive(Debug)]
pub enum State {
    /// The store holds a valid entry; `earlier` when it is not the latest run's (a reverted change).
    Fresh {
        manifest: Manifest,
        earlier: bool,
    },
    Stale(Vec<Reason>),
}

#[derive(Debug, Clone, PartialEq)]
pub enum Reason {
    NeverRun,
    Forced,
    StageVersion {
        old: String,
        new: String,
    },
    Param {
        path: String,
        old: Option<String>,
        new: Option<String>,
    },
    /// More parameter changes than are worth listing.
    MoreParams(usize),
    Input {
        stage: String,
    },
    /// The latest run made it, but the store no longer has it.
    Missing,
    Corrupt(String),
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let show = |v: &Option<String>| v.clone().unwrap_or_else(|| "(unset)".into());
        match self {
            Reason::NeverRun => write!(f, "never run with this store"),
            Reason::Forced => write!(f, "--force"),
            Reason::StageVersion { old, new } => write!(f, "stage version changed {old} → {new}"),
            Reason::Param { path, old, new } => write!(f, "parameter {path} changed {} → {}", show(old), show(new)),
            Reason::MoreParams(n) => write!(f, "and {n} more parameter changes"),
            Reason::Input { stage } => write!(f, "input {stage} changed"),
            Reason::Missing => write!(f, "its artifact is no longer in the store (gc or deleted)"),
            Reason::Corrupt(why) => write!(f, "its stored artifact is corrupt: {why}"),
        }
    }
}

pub struct Plan {
    /// In the DAG's run order.
    pub stages: Vec<PlannedStage>,
}

/// Parameter changes listed one by one before summarising.
const MAX_LISTED_PARAMS: usize = 6;

pub fn hash_json(value: &Value) -> String {
    // serde_json's map is ordered by key, so equal values serialise identically.
    blake3::hash(value.to_string().as_bytes()).to_hex().to_string()
}

impl Plan {
    pub fn new(dag: &Dag, store: &Store, latest: Option<&RunRecord>) -> Plan {
        let mut keys: Vec<Option<String>> = vec![None; dag.len()];
        let mut stages = Vec::new();
        for &k in dag.order() {
            let stage = dag.stage(k);
            let params = stage.params();
            let inputs: BTreeMap<String, String> =
                dag.deps(k).iter().map(|&d| (dag.stage(d).name().to_owned(), keys[d].clone().expect("inputs are planned first"))).collect();
            let key = hash_json(&json!({
                "stage": stage.name(),
                "stage_version": stage.version(),
                "params": params,
                "inputs": inputs,
            }));
            keys[k] = Some(key.clone());
            let previous = latest.and_then(|r| r.stage(stage.name()));
            let state = match store.verify(&key) {
                EntryState::Valid(manifest) => State::Fresh { manifest, earlier: previous.is_some_and(|p| p.key != key) },
                EntryState::Corrupt(why) => State::Stale(vec![Reason::Corrupt(why)]),
                EntryState::Missing => State::Stale(match previous {
                    None => vec![Reason::NeverRun],
                    Some(p) if p.key == key => vec![Reason::Missing],
                    Some(p) => {
                        let mut reasons = Vec::new();
                        if p.stage_version != stage.version() {
                            reasons.push(Reason::StageVersion { old: p.stage_version.clone(), new: stage.version().into() });
                        }
                        reasons.extend(param_changes(&p.params, &params));
                        reasons
                            .extend(inputs.iter().filter(|(s, key)| p.inputs.get(*s) != Some(key)).map(|(s, _)| Reason::Input { stage: s.clone() }));
                        reasons
                    }
                }),
            };
            let params_hash = hash_json(&params);
            stages.push(PlannedStage { index: k, name: stage.name(), version: stage.version(), key, params, params_hash, inputs, state });
        }
        Plan { stages }
    }

    pub fn get(&self, name: &str) -> Option<&PlannedStage> {
        self.stages.iter().find(|s| s.name == name)
    }
}

impl PlannedStage {
    pub fn is_fresh(&self) -> bool {
        matches!(self.state, State::Fresh { .. })
    }

    pub fn label(&self) -> &'static str {
        if self.is_fresh() { "fresh" } else { "stale" }
    }

    /// Why the stage is stale (reasons joined by "; "), or a note on a fresh one.
    pub fn why(&self) -> String {
        match &self.state {
            State::Fresh { earlier: false, .. } => String::new(),
            State::Fresh { earlier: true, .. } => "an earlier run's artifact matches the current inputs".into(),
            State::Stale(reasons) => reasons.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "),
        }
    }
}

/// Leaf-by-leaf differences between two parameter sets, as dotted paths.
fn param_changes(old: &Value, new: &Value) -> Vec<Reason> {
    let (mut a, mut b) = (BTreeMap::new(), BTreeMap::new());
    flatten(old, String::new(), &mut a);
    flatten(new, String::new(), &mut b);
    let mut paths: Vec<&String> = a.keys().chain(b.keys()).collect();
    paths.sort();
    paths.dedup();
    let changed: Vec<_> = paths.into_iter().filter(|p| a.get(*p) != b.get(*p)).collect();
    let mut reasons: Vec<_> = changed
        .iter()
        .take(MAX_LISTED_PARAMS)
        .map(|p| Reason::Param { path: (*p).clone(), old: a.get(*p).cloned(), new: b.get(*p).cloned() })
        .collect();
    if changed.len() > MAX_LISTED_PARAMS {
        reasons.push(Reason::MoreParams(changed.len() - MAX_LISTED_PARAMS));
    }
    reasons
}

fn flatten(v: &Value, path: String, out: &mut BTreeMap<String, String>) {
    let join = |seg: String| if path.is_empty() { seg } else { format!("{path}.{seg}") };
    match v {
        Value::Object(m) => m.iter().for_each(|(k, v)| flatten(v, join(k.clone()), out)),
        // Short arrays of numbers (points, sizes) read better whole.
        Value::Array(items) if items.len() <= 4 && items.iter().all(Value::is_number) => {
            out.insert(path, v.to_string());
        }
        Value::Array(items) => items.iter().enumerate().for_each(|(k, v)| flatten(v, format!("{path}[{k}]"), out)),
        leaf => {
            out.insert(path, leaf.to_string());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_diffs_name_the_leaf() {
        let old = json!({"resolution_m": 0.01, "obstacles": [{"centre": [1.0, 2.0]}]});
        let new = json!({"resolution_m": 0.02, "obstacles": [{"centre": [1.5, 2.0]}], "extra": true});
        let reasons: Vec<String> = param_changes(&old, &new).iter().map(ToString::to_string).collect();
        assert_eq!(
            reasons,
            [
                "parameter extra changed (unset) → true",
                "parameter obstacles[0].centre changed [1.0,2.0] → [1.5,2.0]",
                "parameter resolution_m changed 0.01 → 0.02",
            ]
        );
        assert!(param_changes(&old, &old).is_empty());
    }
}
