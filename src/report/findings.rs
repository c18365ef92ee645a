//! The original's findings, checked one by one against ours: a few generated sentences for the
//! cross-environment report, so the comparison is always the current numbers' and never prose
//! that has drifted from them.

use super::original;
use super::tables::EnvResults;
use crate::flight::Condition;
use crate::metrics::experiment::{DISPLACEMENT_METRICS, SummaryRow};
use crate::plan::Planner;

fn figure(rows: &[SummaryRow], kind: &str, planner: Option<Planner>, condition: Option<Condition>, metric: &str) -> Option<f64> {
    rows.iter().find(|r| r.kind == kind && r.planner == planner && r.condition == condition && r.metric == metric)?.mean
}

fn percent(v: Option<f64>) -> String {
    v.map_or("—".into(), |v| format!("{v:+.1} %"))
}

fn change(new: f64, old: f64) -> f64 {
    (new - old) / old * 100.0
}

/// One finding: `title`, then per environment our figure and, for E1–E3, the original's.
fn bullet(title: &str, envs: &[EnvResults], per_env: impl Fn(&EnvResults, Option<usize>) -> (String, Option<String>)) -> String {
    let parts: Vec<String> = envs
        .iter()
        .map(|e| match per_env(e, original::environment(e.env)) {
            (ours, Some(theirs)) => format!("{} {ours} (orig. {theirs})", e.env),
            (ours, None) => format!("{} {ours}", e.env),
        })
        .collect();
    format!("- **{title}:** {}.\n", parts.join("; "))
}

/// WESPR's figure relative to Base's, %.
fn relative(base: Option<f64>, wespr: Option<f64>) -> Option<f64> {
    Some(change(wespr?, base?))
}

/// Markdown bullets: per finding of the original, its figure and ours, environment by environment.
pub fn findings(envs: &[EnvResults]) -> String {
    let mut out = String::from("## What the simulation reproduces of the original's findings\n\n");
    out += "Generated from the tables below; “orig.” is the original's real-flight figure (SPEC §7).\n\n";
    out += &bullet("WESPR reduces the wind displacement Δ (η_r, Max Dev / P95 Dev / Fréchet)", envs, |e, k| {
        let ours: Vec<String> = DISPLACEMENT_METRICS.iter().map(|m| percent(figure(e.summary, "reduction", None, None, m))).collect();
        (ours.join(" / "), k.map(|k| original::COMPARISON[k].iter().map(|c| percent(Some(c.reduction))).collect::<Vec<_>>().join(" / ")))
    });
    out += &bullet("WESPR's wind-induced penalty is below Base's (Δ/M_nowind as the original's figures, of the 3 metrics)", envs, |e, k| {
        let penalty = |p, m| figure(e.summary, "penalty_displacement", Some(p), None, m);
        let lower = DISPLACEMENT_METRICS
            .iter()
            .filter(|m| matches!((penalty(Planner::Base, m), penalty(Planner::Wespr, m)), (Some(b), Some(w)) if w < b))
            .count();
        (format!("{lower} of 3"), k.map(|k| format!("{} of 3", original::PENALTY[k].iter().filter(|p| p.2 < p.1).count())))
    });
    out += &bullet("Collisions in wind (flights that hit an obstacle, Base / WESPR)", envs, |e, k| {
        let hits = |p: Planner| {
            let flown: Vec<_> = e.flights.iter().filter(|f| f.planner == Some(p) && f.condition == Some(Condition::Wind)).collect();
            format!("{}/{}", flown.iter().filter(|f| f.collided).count(), flown.len())
        };
        let said = |c: bool| if c { "yes" } else { "no" };
        (
            format!("{} / {}", hits(Planner::Base), hits(Planner::Wespr)),
            k.map(|k| format!("{} / {}", said(original::PATHS[k][0].collided), said(original::PATHS[k][1].collided))),
        )
    });
    out += &bullet("Mean jerk, WESPR against Base (flown, in wind)", envs, |e, k| {
        let jerk = |p| figure(e.summary, "trials", Some(p), Some(Condition::Wind), "mean_jerk");
        (
            percent(relative(jerk(Planner::Base), jerk(Planner::Wespr))),
            k.map(|k| percent(Some(change(original::PATHS[k][1].mean_jerk, original::PATHS[k][0].mean_jerk)))),
        )
    });
    out += &bullet("Path length, WESPR against Base (planned)", envs, |e, k| {
        let length = |p| e.plans.get(p).map(|x| x.summary.length_m);
        (
            percent(relative(length(Planner::Base), length(Planner::Wespr))),
            k.map(|k| percent(Some(change(original::PATHS[k][1].length_m, original::PATHS[k][0].length_m)))),
        )
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::sample_env;

    #[test]
    fn findings_quote_our_figures_beside_the_originals() {
        let env = sample_env();
        let text = findings(&[env.results()]);
        let eta = figure(&env.summary, "reduction", None, None, "max_dev_m").unwrap();
        assert!(text.contains(&format!("env2 {:+.1} %", eta)), "{text}");
        // E2 in the original: η_r 44.3 / 49.5 / 43.8; Base collided, WESPR did not; WESPR's jerk
        // (1.23 − 1.63)/1.63 = −24.5 %; its path (3.484 − 3.326)/3.326 = +4.8 %.
        assert!(text.contains("(orig. +44.3 % / +49.5 % / +43.8 %)"), "{text}");
        assert!(text.contains("(orig. yes / no)") && text.contains("(orig. -24.5 %)") && text.contains("(orig. +4.8 %)"), "{text}");
        assert!(text.contains("(orig. 3 of 3)"), "{text}");
    }
}
