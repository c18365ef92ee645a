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

/// Markdown bullets: per finding of the original, its figure and ours, environment by environment.
pub fn findings(envs: &[EnvResults]) -> String {
    let mut out = String::from("## What the simulation reproduces of the original's findings\n\n");
    out += "Generated from the tables below; “orig.” is the original's real-flight figure (SPEC §7).\n\n";
    let orig = |env: &str| original::environment(env);

    out += "- **WESPR reduces the wind displacement Δ** (η_r, Max Dev / P95 Dev / Fréchet):";
    for e in envs {
        let ours: Vec<String> = DISPLACEMENT_METRICS.iter().map(|m| percent(figure(e.summary, "reduction", None, None, m))).collect();
        out += &format!(" {} {}", e.env, ours.join(" / "));
        if let Some(k) = orig(e.env) {
            let theirs: Vec<String> = original::COMPARISON[k].iter().map(|c| format!("{:+.1} %", c.reduction)).collect();
            out += &format!(" (orig. {})", theirs.join(" / "));
        }
        out += ";";
    }
    out.pop();
    out += ".\n";

    out += "- **WESPR's wind-induced penalty is below Base's** (ratio of means, cells of 3 metrics):";
    for e in envs {
        let lower = |base: &dyn Fn(&str) -> Option<f64>, wespr: &dyn Fn(&str) -> Option<f64>| {
            DISPLACEMENT_METRICS.iter().filter(|m| matches!((base(m), wespr(m)), (Some(b), Some(w)) if w < b)).count()
        };
        let ours = lower(&|m| figure(e.summary, "penalty_ratio_of_means", Some(Planner::Base), None, m), &|m| {
            figure(e.summary, "penalty_ratio_of_means", Some(Planner::Wespr), None, m)
        });
        out += &format!(" {} {ours} of 3", e.env);
        if let Some(k) = orig(e.env) {
            out += &format!(" (orig. {} of 3)", original::PENALTY[k].iter().filter(|p| p.2 < p.1).count());
        }
        out += ";";
    }
    out.pop();
    out += ".\n";

    out += "- **Collisions in wind** (flights that hit an obstacle, Base / WESPR):";
    for e in envs {
        let hits = |p: Planner| {
            let flown: Vec<_> = e.flights.iter().filter(|f| f.planner == Some(p) && f.condition == Some(Condition::Wind)).collect();
            format!("{}/{}", flown.iter().filter(|f| f.collided).count(), flown.len())
        };
        out += &format!(" {} {} / {}", e.env, hits(Planner::Base), hits(Planner::Wespr));
        if let Some(k) = orig(e.env) {
            let said = |c: bool| if c { "yes" } else { "no" };
            out += &format!(" (orig. {} / {})", said(original::PATHS[k][0].collided), said(original::PATHS[k][1].collided));
        }
        out += ";";
    }
    out.pop();
    out += ".\n";

    out += "- **Mean jerk, WESPR against Base** (flown, in wind):";
    for e in envs {
        let jerk = |p| figure(e.summary, "trials", Some(p), Some(Condition::Wind), "mean_jerk");
        let ours = match (jerk(Planner::Base), jerk(Planner::Wespr)) {
            (Some(b), Some(w)) => Some(change(w, b)),
            _ => None,
        };
        out += &format!(" {} {}", e.env, percent(ours));
        if let Some(k) = orig(e.env) {
            out += &format!(" (orig. {:+.1} %)", change(original::PATHS[k][1].mean_jerk, original::PATHS[k][0].mean_jerk));
        }
        out += ";";
    }
    out.pop();
    out += ".\n";

    out += "- **Path length, WESPR against Base** (planned):";
    for e in envs {
        let length = |p| e.plans.get(p).map(|x| x.summary.length_m);
        let ours = match (length(Planner::Base), length(Planner::Wespr)) {
            (Some(b), Some(w)) => Some(change(w, b)),
            _ => None,
        };
        out += &format!(" {} {}", e.env, percent(ours));
        if let Some(k) = orig(e.env) {
            out += &format!(" (orig. {:+.1} %)", change(original::PATHS[k][1].length_m, original::PATHS[k][0].length_m));
        }
        out += ";";
    }
    out.pop();
    out += ".\n";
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
