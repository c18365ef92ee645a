//! A sweep's report page: the best setting, every setting ranked by its objective (only the
//! parameters that vary), and the objective's landscape. Pure: the points' rows in, files out.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::artifact::sweep::{SweepRow, param_number, param_text};
use crate::metrics::stats::mean;
use crate::report::ReportFile;
use crate::report::figures::{LandscapePanel, landscape_chart};

/// The figures the page shows beside the objective.
pub const ETA: &str = "reduction.max_dev_m";
pub const WESPR_COLLIDED: &str = "trials.wespr.wind.collided";
pub const BASE_COLLIDED: &str = "trials.base.wind.collided";
const WESPR_LENGTH: &str = "trials.wespr.wind.path_length_m";
const BASE_LENGTH: &str = "trials.base.wind.path_length_m";

/// One setting over the base pipelines it ran on.
#[derive(Debug, Clone, PartialEq)]
pub struct SettingResult {
    pub setting: usize,
    pub params: BTreeMap<String, toml::Value>,
    /// Mean over the bases; None unless every base has a value.
    pub objective: Option<f64>,
    pub bases: usize,
    /// Mean over the bases of each figure that all of them have.
    pub metrics: BTreeMap<String, f64>,
}

impl SettingResult {
    /// Mean over the bases of the WESPR/Base ratio of the wind flights' path lengths.
    pub fn length_ratio(&self, rows: &[SweepRow]) -> Option<f64> {
        let ratios: Vec<f64> = rows
            .iter()
            .filter(|r| r.setting == self.setting)
            .filter_map(|r| Some(r.metrics.get(WESPR_LENGTH).copied()?? / r.metrics.get(BASE_LENGTH).copied()??))
            .collect();
        mean(&ratios)
    }
}

/// The settings in setting order.
pub fn settings(rows: &[SweepRow]) -> Vec<SettingResult> {
    let mut by_setting: BTreeMap<usize, Vec<&SweepRow>> = BTreeMap::new();
    for r in rows {
        by_setting.entry(r.setting).or_default().push(r);
    }
    by_setting
        .into_iter()
        .map(|(setting, rows)| {
            let objectives: Option<Vec<f64>> = rows.iter().map(|r| r.objective).collect();
            let mut metrics = BTreeMap::new();
            for name in rows[0].metrics.keys() {
                let values: Option<Vec<f64>> = rows.iter().map(|r| r.metrics.get(name).copied().flatten()).collect();
                if let Some(m) = values.as_deref().and_then(mean) {
                    metrics.insert(name.clone(), m);
                }
            }
            SettingResult { setting, params: rows[0].params.clone(), objective: objectives.as_deref().and_then(mean), bases: rows.len(), metrics }
        })
        .collect()
}

/// How many of the points solved their field (the others found it in the store).
pub fn field_solves(rows: &[SweepRow]) -> usize {
    rows.iter().filter(|r| r.ran.iter().any(|s| s == "field")).count()
}

/// The setting with the lowest objective (the first of equals).
pub fn best(settings: &[SettingResult]) -> Option<&SettingResult> {
    settings.iter().filter(|s| s.objective.is_some()).min_by(|a, b| a.objective.partial_cmp(&b.objective).expect("objectives are finite"))
}

/// The parameters whose value differs between settings, in key order.
pub fn varying(settings: &[SettingResult]) -> Vec<String> {
    let Some(first) = settings.first() else { return vec![] };
    first.params.keys().filter(|k| settings.iter().any(|s| s.params.get(*k) != first.params.get(*k))).cloned().collect()
}

/// What the page says of the sweep besides its rows.
pub struct SweepSummary<'a> {
    pub name: &'a str,
    pub objective: &'a str,
    pub strategy: &'a str,
    /// Every axis, varying or not.
    pub axes: Vec<String>,
}

/// `README.md`, `landscape.svg`, `landscape.png`.
pub fn render(summary: &SweepSummary, rows: &[SweepRow]) -> anyhow::Result<Vec<ReportFile>> {
    let settings = settings(rows);
    let varying = varying(&settings);
    let best = best(&settings);
    let bases = settings.first().map_or(0, |s| s.bases);
    let field_solves = field_solves(rows);
    let mut md = format!(
        "# Sweep `{}`\n\n{} settings ({}) × {bases} base pipelines = {} points. Objective, minimised, each setting's mean over its \
         base pipelines:\n\n    {}\n\nField solves: {field_solves} for {} points (the others found their field in the store).\n\n",
        summary.name,
        settings.len(),
        summary.strategy,
        rows.len(),
        summary.objective,
        rows.len()
    );
    let fixed: Vec<&String> = summary.axes.iter().filter(|a| !varying.contains(a)).collect();
    if !fixed.is_empty() {
        let values = fixed.iter().map(|k| format!("`{k}` = {}", settings[0].params.get(*k).map(param_text).unwrap_or_default()));
        let _ = writeln!(md, "Same in every setting: {}.\n", values.collect::<Vec<_>>().join(", "));
    }
    let f = |v: Option<f64>, d: usize| v.filter(|v| v.is_finite()).map_or("—".to_string(), |v| format!("{v:.d$}"));
    // A share of flights, as a percentage.
    let share = |s: &SettingResult, figure: &str| f(s.metrics.get(figure).map(|c| 100.0 * c), 0) + " %";
    match best {
        Some(b) => {
            let _ = writeln!(md, "## Best setting: #{}\n\n| parameter | value |\n|---|---|", b.setting);
            for (k, v) in &b.params {
                let _ = writeln!(md, "| `{k}` | {} |", param_text(v));
            }
            let _ = writeln!(
                md,
                "\nObjective {}; η_r of Max Dev {} % (mean over the bases); WESPR collided in {} of its wind flights, Base in {}.\n",
                f(b.objective, 4),
                f(b.metrics.get(ETA).copied(), 1),
                share(b, WESPR_COLLIDED),
                share(b, BASE_COLLIDED),
            );
        }
        None => md.push_str("## No setting has an objective value\n\nEvery setting lacks a figure the objective needs on some base (see `objective_missing` in sweep.parquet).\n\n"),
    }
    md.push_str("## Settings, best first\n\n| setting |");
    for k in &varying {
        let _ = write!(md, " `{k}` |");
    }
    md.push_str(" objective | η_r Max Dev (%) | WESPR collisions (wind) | WESPR/Base length |\n|---|");
    md.push_str(&"---|".repeat(varying.len() + 4));
    md.push('\n');
    let mut ranked: Vec<&SettingResult> = settings.iter().collect();
    ranked.sort_by(|a, b| match (a.objective, b.objective) {
        (Some(x), Some(y)) => x.partial_cmp(&y).expect("finite").then(a.setting.cmp(&b.setting)),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => a.setting.cmp(&b.setting),
    });
    for s in &ranked {
        let _ = write!(md, "| {} |", s.setting);
        for k in &varying {
            let _ = write!(md, " {} |", s.params.get(k).map(param_text).unwrap_or_default());
        }
        let _ = writeln!(
            md,
            " {} | {} | {} | {} |",
            f(s.objective, 4),
            f(s.metrics.get(ETA).copied(), 1),
            share(s, WESPR_COLLIDED),
            f(s.length_ratio(rows), 3)
        );
    }
    md.push_str(
        "\n![The objective against each parameter that varies](landscape.svg)\n\n\
         Every point (one setting on one base pipeline) is a row of `sweep.parquet`: its parameters (`param.*`), objective, every figure \
         of its metrics summary (`metric.*`), the store key of each stage (`key.*`) and the stages it computed (`stages_run`).\n",
    );
    let panels: Vec<LandscapePanel> = varying
        .iter()
        .map(|k| {
            let numbers: Option<Vec<f64>> = settings.iter().map(|s| s.params.get(k).and_then(param_number)).collect();
            let (categories, x): (Vec<String>, Vec<f64>) = match numbers {
                Some(x) => (vec![], x),
                None => {
                    let mut cats: Vec<String> = settings.iter().filter_map(|s| s.params.get(k).map(param_text)).collect();
                    cats.sort();
                    cats.dedup();
                    let x = settings
                        .iter()
                        .map(|s| s.params.get(k).map_or(f64::NAN, |v| cats.iter().position(|c| *c == param_text(v)).unwrap_or(0) as f64))
                        .collect();
                    (cats, x)
                }
            };
            let log = categories.is_empty()
                && x.iter().all(|v| *v > 0.0)
                && x.iter().copied().fold(0.0, f64::max) >= 10.0 * x.iter().copied().fold(f64::INFINITY, f64::min);
            let points: Vec<(f64, f64)> = settings.iter().zip(&x).filter_map(|(s, x)| Some((*x, s.objective?))).collect();
            let best = best.and_then(|b| Some((x[settings.iter().position(|s| s.setting == b.setting)?], b.objective?)));
            LandscapePanel { parameter: k.clone(), log, categories, points, best }
        })
        .collect();
    let mut files = vec![ReportFile::new("README.md", md)];
    files.extend(landscape_chart(&format!("Sweep {}: the objective's landscape", summary.name), &panels)?);
    Ok(files)
}
