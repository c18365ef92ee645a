//! A suite file (`pipelines/all.toml`): several pipelines run one after the other, then the
//! cross-environment report over some of them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use super::source::{ConfigError, SourceFile};
use crate::logs::replay::ReplayDoc;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SuiteDoc {
    name: Spanned<String>,
    /// Pipeline files, relative to the suite file, run in this order.
    pipelines: Spanned<Vec<Spanned<String>>>,
    /// Names of the pipelines the cross-environment tables cover (default: all of them).
    #[serde(default)]
    tables: Option<Spanned<Vec<Spanned<String>>>>,
    report: ReportDoc,
    /// Recorded flights replayed through a pipeline, each run as `<pipeline name>-replay`.
    #[serde(default)]
    replay: Vec<ReplayEntryDoc>,
    /// A pipeline run again under another name with some parameters changed.
    #[serde(default)]
    variant: Vec<VariantEntryDoc>,
    /// Further cross-environment reports, each over its own pipelines.
    #[serde(default)]
    cross_report: Vec<CrossReport>,
}

/// A `[[cross_report]]`: the cross-environment tables over `tables`, published as `<dir>/<name>/`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrossReport {
    pub name: String,
    pub tables: Vec<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct VariantEntryDoc {
    pipeline: Spanned<String>,
    name: String,
    /// `"table.key" = value`, e.g. `"costmap.model" = "drag_offset"`.
    set: BTreeMap<String, toml::Value>,
}

/// One `[[variant]]` of a suite.
#[derive(Debug, Clone, PartialEq)]
pub struct SuiteVariant {
    pub pipeline: PathBuf,
    pub name: String,
    pub set: BTreeMap<String, toml::Value>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReplayEntryDoc {
    pipeline: Spanned<String>,
    /// Glob of logs, relative to the suite file.
    logs: String,
    format: Option<String>,
    #[serde(default)]
    strict: bool,
    #[serde(default)]
    body: Option<String>,
    #[serde(default)]
    log_vars: BTreeMap<String, Vec<String>>,
    #[serde(default)]
    columns: Option<crate::logs::Columns>,
}

/// One `[[replay]]` of a suite.
#[derive(Debug, Clone, PartialEq)]
pub struct SuiteReplay {
    pub pipeline: PathBuf,
    /// What the replay reads, as a pipeline's `[replay]` (its `logs` relative to the suite file).
    pub doc: ReplayDoc,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReportDoc {
    dir: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Suite {
    pub name: String,
    pub path: PathBuf,
    pub pipelines: Vec<PathBuf>,
    pub replays: Vec<SuiteReplay>,
    pub variants: Vec<SuiteVariant>,
    /// Pipeline names in the cross-environment tables, in order.
    pub tables: Option<Vec<String>>,
    pub cross_reports: Vec<CrossReport>,
    /// The report root: the suite's report goes to `<dir>/<name>/`, its index to `<dir>/README.md`.
    pub report_root: PathBuf,
}

impl Suite {
    /// True when `path` is a suite file rather than a pipeline (it lists `pipelines`).
    pub fn is_suite(path: &Path) -> bool {
        std::fs::read_to_string(path).ok().and_then(|t| t.parse::<toml::Table>().ok()).is_some_and(|t| t.contains_key("pipelines"))
    }

    pub fn load(path: &Path) -> Result<Suite, ConfigError> {
        let src = SourceFile::read(path)?;
        let doc: SuiteDoc = src.parse()?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let name = doc.name.get_ref().clone();
        if !super::is_valid_name(&name) {
            return Err(src.error(Some(doc.name.span()), format!("suite name {name:?} must be non-empty letters, digits, '-' or '_'")));
        }
        if doc.pipelines.get_ref().is_empty() {
            return Err(src.error(Some(doc.pipelines.span()), "pipelines is empty; list pipeline files, e.g. pipelines = [\"env1.toml\"]"));
        }
        let pipeline_file = |p: &Spanned<String>| {
            let file = dir.join(p.get_ref());
            if !file.is_file() {
                return Err(src.error(Some(p.span()), format!("pipeline file {} does not exist", file.display())));
            }
            if Suite::is_suite(&file) {
                return Err(src.error(Some(p.span()), format!("{} is a suite; a suite lists pipelines, not suites", file.display())));
            }
            Ok(file)
        };
        let pipelines = doc.pipelines.get_ref().iter().map(pipeline_file).collect::<Result<Vec<_>, _>>()?;
        let replays = doc
            .replay
            .iter()
            .map(|r| {
                Ok(SuiteReplay {
                    pipeline: pipeline_file(&r.pipeline)?,
                    doc: ReplayDoc {
                        logs: r.logs.clone(),
                        format: r.format.clone(),
                        strict: r.strict,
                        body: r.body.clone(),
                        log_vars: r.log_vars.clone(),
                        columns: r.columns.clone(),
                    },
                })
            })
            .collect::<Result<Vec<_>, ConfigError>>()?;
        let variants = doc
            .variant
            .iter()
            .map(|v| Ok(SuiteVariant { pipeline: pipeline_file(&v.pipeline)?, name: v.name.clone(), set: v.set.clone() }))
            .collect::<Result<Vec<_>, ConfigError>>()?;
        let tables = doc.tables.map(|t| t.into_inner().into_iter().map(Spanned::into_inner).collect());
        if let Some(bad) = doc.cross_report.iter().find(|c| !super::is_valid_name(&c.name) || c.name == name) {
            return Err(src.error(None, format!("[[cross_report]] name {:?} must be letters, digits, '-' or '_', and not the suite's own", bad.name)));
        }
        Ok(Suite {
            name,
            path: path.to_owned(),
            pipelines,
            replays,
            variants,
            tables,
            cross_reports: doc.cross_report,
            report_root: dir.join(doc.report.dir),
        })
    }
}
