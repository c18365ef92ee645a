//! A suite file (`pipelines/all.toml`): several pipelines run one after the other, then the
//! cross-environment report over some of them.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use super::source::{ConfigError, SourceFile};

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
    /// Pipeline names in the cross-environment tables, in order.
    pub tables: Option<Vec<String>>,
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
        let mut pipelines = Vec::new();
        for p in doc.pipelines.get_ref() {
            let file = dir.join(p.get_ref());
            if !file.is_file() {
                return Err(src.error(Some(p.span()), format!("pipeline file {} does not exist", file.display())));
            }
            if Suite::is_suite(&file) {
                return Err(src.error(Some(p.span()), format!("{} is a suite; a suite lists pipelines, not suites", file.display())));
            }
            pipelines.push(file);
        }
        let tables = doc.tables.map(|t| t.into_inner().into_iter().map(Spanned::into_inner).collect());
        Ok(Suite { name, path: path.to_owned(), pipelines, tables, report_root: dir.join(doc.report.dir) })
    }
}
