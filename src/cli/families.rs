//! `wespr bench families`: the planner over generated scene families, each scene run as a whole
//! pipeline (field, both cost models, paths, simulated flights) in one temporary store, so the
//! second model reuses the first one's field.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};

use crate::artifact::Artifact;
use crate::artifact::metrics::MetricsSummary;
use crate::config::Pipeline;
use crate::metrics::stats::{bootstrap_mean_ci95, mean};
use crate::plan::costmap::CostModel;
use crate::plan::{PlanSet, Planner};
use crate::scene_family::{Family, generate, pipeline_toml};
use crate::store::write_atomic;

/// What one scene's run says about the planners.
#[derive(Debug, Clone)]
struct SceneResult {
    scene: String,
    family: Family,
    model: CostModel,
    detour_ratio: Option<f64>,
    base_length: f64,
    wespr_length: f64,
    base_wind: f64,
    wespr_wind: f64,
    base_crosswind: f64,
    wespr_crosswind: f64,
    /// η_r of the Max Dev displacement, %.
    eta_max_dev: Option<f64>,
}

impl SceneResult {
    /// WESPR's path flies through at most half of Base's mean wind.
    fn avoided(&self) -> bool {
        self.wespr_wind <= 0.5 * self.base_wind
    }
}

pub fn bench_families(families: &[Family], count: usize, seed: u64, csv: Option<&Path>) -> Result<()> {
    let work = tempfile::tempdir().context("cannot create a temporary directory")?;
    let store = work.path().join("store");
    let session = super::run::quiet_session(&store, None, &work.path().join("reports"))?;
    let opened = session.store();
    let bar = crate::logging::progress_bar((families.len() * count * CostModel::ALL.len()) as u64, "scenes");
    let mut results = Vec::new();
    for &family in families {
        for i in 0..count {
            let g = generate(family, seed, i, None)?;
            let scene_file = format!("{}.scene.toml", g.name);
            write_atomic(&work.path().join(&scene_file), g.scene_toml.as_bytes())?;
            for model in CostModel::ALL {
                let name = format!("{}-{}", g.name, model.name());
                let pipeline = work.path().join(format!("{name}.toml"));
                write_atomic(&pipeline, pipeline_toml(&name, &g, &scene_file, model).as_bytes())?;
                let record = Pipeline::load(&pipeline)
                    .map_err(anyhow::Error::from)
                    .and_then(|p| session.pipeline(&p).map(|run| run.record))
                    .with_context(|| format!("{}: the generated pipeline failed", g.name))?;
                let key = |stage: &str| record.stage(stage).map(|s| s.key.clone()).with_context(|| format!("{name}: no {stage} stage"));
                let plans = PlanSet::read(&opened.file(&key("plan")?, PlanSet::FILE_NAME))?.0;
                let summary = MetricsSummary::read(&opened.file(&key("metrics")?, MetricsSummary::FILE_NAME))?.0;
                let path = |p: Planner| plans.get(p).with_context(|| format!("{name}: no {} path", p.name()));
                let (base, wespr) = (path(Planner::Base)?, path(Planner::Wespr)?);
                results.push(SceneResult {
                    scene: g.name.clone(),
                    family,
                    model,
                    detour_ratio: g.detour_ratio,
                    base_length: base.summary.length_m,
                    wespr_length: wespr.summary.length_m,
                    base_wind: base.mean_wind_along(),
                    wespr_wind: wespr.mean_wind_along(),
                    base_crosswind: base.peak_crosswind(),
                    wespr_crosswind: wespr.peak_crosswind(),
                    eta_max_dev: summary.0.iter().find(|r| r.kind == "reduction" && r.metric == "max_dev_m").and_then(|r| r.mean),
                });
                bar.inc(1);
            }
        }
    }
    bar.finish_and_clear();
    print!("{}", table(families, &results, count, seed));
    if let Some(path) = csv {
        write_atomic(path, per_scene_csv(&results).as_bytes()).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// Model × family: how often WESPR's path halves the mean wind it flies through, what that
/// costs in length, the peak crosswind against Base's, and η_r with its interval over scenes.
fn table(families: &[Family], results: &[SceneResult], count: usize, seed: u64) -> String {
    let mut out = format!(
        "scene families, {count} scenes each (seed {seed}), every scene a whole pipeline (5 trials per planner and condition)\n\n\
         | family | model | wind halved | WESPR/Base length: mean (max) | WESPR/Base mean wind | WESPR/Base peak crosswind | η_r Max Dev (%) [95 % CI over scenes] |\n\
         |---|---|---|---|---|---|---|\n"
    );
    for &family in families {
        for model in CostModel::ALL {
            let rows: Vec<&SceneResult> = results.iter().filter(|r| r.family == family && r.model == model).collect();
            if rows.is_empty() {
                continue;
            }
            let ratios = |f: &dyn Fn(&SceneResult) -> (f64, f64)| -> Vec<f64> {
                rows.iter().map(|r| f(r)).filter(|(_, b)| *b > 0.0).map(|(a, b)| a / b).collect()
            };
            let length = ratios(&|r| (r.wespr_length, r.base_length));
            let wind = ratios(&|r| (r.wespr_wind, r.base_wind));
            let cross = ratios(&|r| (r.wespr_crosswind, r.base_crosswind));
            let eta: Vec<f64> = rows.iter().filter_map(|r| r.eta_max_dev).collect();
            let ci = bootstrap_mean_ci95(&eta, seed).map(|c| format!(" [{:.1}, {:.1}]", c.lo, c.hi)).unwrap_or_default();
            let f = |v: &[f64]| mean(v).map_or("—".to_string(), |m| format!("{m:.3}"));
            let _ = writeln!(
                out,
                "| {} | {} | {}/{} | {} ({:.3}) | {} | {} | {}{ci} |",
                family.name(),
                model.name(),
                rows.iter().filter(|r| r.avoided()).count(),
                rows.len(),
                f(&length),
                length.iter().copied().fold(0.0, f64::max),
                f(&wind),
                f(&cross),
                mean(&eta).map_or("—".to_string(), |m| format!("{m:.1}")),
            );
        }
    }
    out
}

fn per_scene_csv(results: &[SceneResult]) -> String {
    let mut out = String::from(
        "scene,family,model,detour_ratio,base_length_m,wespr_length_m,base_mean_wind_mps,wespr_mean_wind_mps,base_peak_crosswind_mps,wespr_peak_crosswind_mps,eta_r_max_dev_pct\n",
    );
    let opt = |v: Option<f64>| v.map(|x| format!("{x:.6}")).unwrap_or_default();
    for r in results {
        let _ = writeln!(
            out,
            "{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{}",
            r.scene,
            r.family.name(),
            r.model.name(),
            opt(r.detour_ratio),
            r.base_length,
            r.wespr_length,
            r.base_wind,
            r.wespr_wind,
            r.base_crosswind,
            r.wespr_crosswind,
            opt(r.eta_max_dev)
        );
    }
    out
}
