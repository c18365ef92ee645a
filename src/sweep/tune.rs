//! `wespr tune`: a sweep on training scenes picks the setting with the lowest objective; the
//! held-out scenes (`[test]`, disjoint from them) then judge it against the untuned defaults,
//! both against Base. The tuned setting is written as a pipeline fragment.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use anyhow::{Context, Result};

use super::Plan;
use super::sample::Setting;
use crate::artifact::sweep::{SweepRow, param_text};
use crate::config::sweep::{Bases, Sweep};
use crate::report::sweep::{BASE_COLLIDED, ETA, WESPR_COLLIDED};
use crate::run::Session;

/// The training sweep's results dir and the test sweep's, under the tune's own.
pub fn train_sweep(sweep: &Sweep) -> Result<Sweep> {
    sweep
        .test
        .as_ref()
        .with_context(|| format!("{}: wespr tune needs a [test] table: the held-out scenes (families, count, seed)", sweep.path.display()))?;
    Ok(Sweep { out_dir: sweep.out_dir.join("train"), test: None, ..sweep.clone() })
}

/// The held-out sweep: `[test]`'s scenes, under the tune's `test/`.
pub fn test_sweep(sweep: &Sweep) -> Result<Sweep> {
    train_sweep(sweep)?;
    let test = sweep.test.clone().expect("train_sweep checked it");
    Ok(Sweep { name: format!("{}-test", sweep.name), bases: Bases::Scenes(test), out_dir: sweep.out_dir.join("test"), test: None, ..sweep.clone() })
}

/// The held-out plan: the tuned setting (0) and the defaults (1, no parameter changed) on `[test]`.
pub fn test_plan(sweep: &Sweep, session: &Session, tuned: &Setting) -> Result<Plan> {
    Plan::with_settings(&test_sweep(sweep)?, session, vec![tuned.clone(), Setting::new()])
}

/// One setting on the held-out scenes.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldOut {
    pub label: &'static str,
    pub scenes: usize,
    /// η_r of Max Dev per scene, %: its mean and 95 % bootstrap interval over scenes.
    pub eta_mean: Option<f64>,
    pub eta_ci: Option<(f64, f64)>,
    /// Share of wind flights that collided, WESPR's and Base's, over all scenes.
    pub wespr_collided: Option<f64>,
    pub base_collided: Option<f64>,
}

impl HeldOut {
    pub fn of(label: &'static str, rows: &[&SweepRow], seed: u64) -> HeldOut {
        let values = |name: &str| rows.iter().filter_map(|r| r.metrics.get(name).copied().flatten()).collect::<Vec<f64>>();
        let eta = values(ETA);
        HeldOut {
            label,
            scenes: rows.len(),
            eta_mean: crate::metrics::stats::mean(&eta),
            eta_ci: crate::metrics::stats::bootstrap_mean_ci95(&eta, seed).map(|c| (c.lo, c.hi)),
            wespr_collided: crate::metrics::stats::mean(&values(WESPR_COLLIDED)),
            base_collided: crate::metrics::stats::mean(&values(BASE_COLLIDED)),
        }
    }

    /// Wind-aware planning wins when its η_r interval lies above zero and it collides no more than Base.
    pub fn wins(&self) -> bool {
        self.eta_ci.is_some_and(|(lo, _)| lo > 0.0) && self.wespr_collided.zip(self.base_collided).is_some_and(|(w, b)| w <= b)
    }
}

/// `[table] key = value` lines for the setting, grouped by table.
pub fn fragment(sweep: &Sweep, tuned: &Setting, objective: f64) -> String {
    let mut tables: BTreeMap<&str, Vec<(&str, &toml::Value)>> = BTreeMap::new();
    for (path, value) in tuned {
        let (table, key) = path.split_once('.').expect("Pipeline::with checked TABLE.KEY");
        tables.entry(table).or_default().push((key, value));
    }
    let mut out = format!(
        "# Tuned by `wespr tune {}`: the setting with the lowest objective ({objective:.4}) on its training scenes.\n\
         # Paste these tables into a pipeline (or its [set]) to plan with them.\n",
        sweep.path.display()
    );
    for (table, keys) in tables {
        let _ = writeln!(out, "\n[{table}]");
        for (key, value) in keys {
            let _ = writeln!(out, "{key} = {value}");
        }
    }
    out
}

/// The tune's page: what was fitted where, the held-out figures, and the verdict.
pub fn page(sweep: &Sweep, train: &Plan, tuned: &Setting, held_out: &[HeldOut; 2]) -> String {
    let f = |v: Option<f64>, d: usize| v.filter(|v| v.is_finite()).map_or("—".to_string(), |v| format!("{v:.d$}"));
    let set = |s: &Option<crate::config::sweep::SceneSet>| {
        s.as_ref().map_or(String::new(), |s| {
            format!(
                "{} scene(s) of {} (seed {}, from index {})",
                s.count,
                s.families.iter().map(|f| f.name()).collect::<Vec<_>>().join(", "),
                s.seed,
                s.first
            )
        })
    };
    let train_set = match &train.sweep.bases {
        Bases::Scenes(s) => set(&Some(s.clone())),
        Bases::Pipelines(p) => format!("{} pipeline(s)", p.len()),
    };
    let mut md = format!(
        "# Tuning `{}`\n\nFitted on {train_set}: {} settings, objective `{}` (minimised; `train/README.md` has the landscape).\n\
         Judged on the held-out {}.\n\n## Tuned setting\n\n| parameter | tuned |\n|---|---|\n",
        sweep.name,
        train.settings.len(),
        train.objective,
        set(&sweep.test)
    );
    for (k, v) in tuned {
        let _ = writeln!(md, "| `{k}` | {} |", param_text(v));
    }
    md.push_str("\n## Held-out scenes\n\n| setting | scenes | η_r Max Dev (%) [95 % bootstrap CI over scenes] | WESPR collisions (wind) | Base collisions (wind) |\n|---|---|---|---|---|\n");
    for h in held_out {
        let ci = h.eta_ci.map_or(String::new(), |(lo, hi)| format!(" [{lo:.1}, {hi:.1}]"));
        let pct = |v: Option<f64>| f(v.map(|v| 100.0 * v), 1) + " %";
        let _ = writeln!(md, "| {} | {} | {}{ci} | {} | {} |", h.label, h.scenes, f(h.eta_mean, 1), pct(h.wespr_collided), pct(h.base_collided));
    }
    let [tuned_h, default_h] = held_out;
    let verdict = |h: &HeldOut| if h.wins() { "wins" } else { "does not win" };
    let _ = write!(
        md,
        "\n**On the held-out scenes, wind-aware planning with the tuned weights {} against Base; with the default weights it {}.** \
         (It wins when η_r's interval lies above zero and WESPR collides no more often than Base.)\n\n\
         η_r is the reduction of the mean Max Dev displacement (wind against no wind) from Base to WESPR, per scene; the interval \
         resamples scenes. `tuned.toml` holds the tuned setting as a pipeline fragment.\n",
        verdict(tuned_h),
        verdict(default_h)
    );
    md
}
