//! A sweep's objective: a weighted sum of figures of the metrics summary, minimised, e.g.
//! `displacement.wespr.max_dev_m + 10 * trials.wespr.wind.collided`. Each figure is named
//! `kind[.planner][.condition].metric`, the summary row's fields in that order.

use std::fmt;

use crate::flight::Condition;
use crate::metrics::experiment::{DISPLACEMENT_METRICS, HOVER_METRICS, SummaryRow, TRIAL_METRICS};
use crate::plan::Planner;

/// The displacement rows: the three of SPEC §7 and the goal hover's largest.
const DISPLACEMENT_FIGURES: [&str; 4] = [DISPLACEMENT_METRICS[0], DISPLACEMENT_METRICS[1], DISPLACEMENT_METRICS[2], HOVER_METRICS[0]];

/// One figure of the summary: the `mean` of the row with these fields.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub kind: String,
    pub planner: Option<Planner>,
    pub condition: Option<Condition>,
    pub metric: String,
}

impl Figure {
    /// The figure's name, as the objective and the sweep table's columns write it.
    pub fn of(row: &SummaryRow) -> Figure {
        Figure { kind: row.kind.clone(), planner: row.planner, condition: row.condition, metric: row.metric.clone() }
    }

    pub fn parse(name: &str) -> Result<Figure, String> {
        let parts: Vec<&str> = name.split('.').collect();
        let (kind, metric) = (parts[0], parts[parts.len() - 1]);
        let (shape, metrics): (&[&str], &[&str]) = match kind {
            "trials" => (&["planner", "condition"], &TRIAL_METRICS),
            "displacement" => (&["planner"], &DISPLACEMENT_FIGURES),
            "penalty_displacement" => (&["planner"], &DISPLACEMENT_METRICS),
            "penalty_ratio_of_means" | "penalty_mean_of_paired_ratios" => (&["planner"], &TRIAL_METRICS),
            "reduction" | "reduction_vs_base_star" => (&[], &DISPLACEMENT_METRICS),
            _ => {
                return Err(format!(
                    "{name:?}: unknown kind {kind:?}; use trials, displacement, reduction, reduction_vs_base_star, penalty_displacement, penalty_ratio_of_means or penalty_mean_of_paired_ratios"
                ));
            }
        };
        let example = std::iter::once(kind)
            .chain(shape.iter().map(|s| if *s == "planner" { "wespr" } else { "wind" }))
            .chain([metrics[0]])
            .collect::<Vec<_>>()
            .join(".");
        if parts.len() != shape.len() + 2 {
            return Err(format!(
                "{name:?}: a {kind} figure is {kind}.{}metric, e.g. {example}",
                shape.iter().map(|s| format!("{s}.")).collect::<String>()
            ));
        }
        let (mut planner, mut condition) = (None, None);
        for (part, what) in parts[1..parts.len() - 1].iter().zip(shape) {
            if *what == "planner" {
                planner = Some(Planner::parse(part).ok_or_else(|| format!("{name:?}: unknown planner {part:?}; use base, wespr or base_star"))?);
            } else {
                condition = Some(Condition::parse(part).ok_or_else(|| format!("{name:?}: unknown condition {part:?}; use wind or no_wind"))?);
            }
        }
        if !metrics.contains(&metric) {
            return Err(format!("{name:?}: {kind} has no metric {metric:?}; it has {}", metrics.join(", ")));
        }
        Ok(Figure { kind: kind.into(), planner, condition, metric: metric.into() })
    }

    pub fn value(&self, summary: &[SummaryRow]) -> Option<f64> {
        summary.iter().find(|r| r.kind == self.kind && r.planner == self.planner && r.condition == self.condition && r.metric == self.metric)?.mean
    }
}

impl fmt::Display for Figure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.kind)?;
        if let Some(p) = self.planner {
            write!(f, ".{}", p.name())?;
        }
        if let Some(c) = self.condition {
            write!(f, ".{}", c.name())?;
        }
        write!(f, ".{}", self.metric)
    }
}

/// Σ weight × figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    pub terms: Vec<(f64, Figure)>,
}

impl Objective {
    /// `[w *] figure` terms joined by `+` or `-`.
    pub fn parse(text: &str) -> Result<Objective, String> {
        // Weights are plain decimals (no exponent: its sign would split the number).
        let spaced = text.replace('+', " + ").replace('-', " - ").replace('*', " * ");
        // Names hold '_' but never '-', so splitting on the operators is safe; a leading sign
        // or one after an operator belongs to the next term's weight.
        let mut tokens = spaced.split_whitespace().peekable();
        let mut terms = Vec::new();
        let mut sign = 1.0;
        let mut expect_term = true;
        while let Some(token) = tokens.next() {
            match token {
                "+" | "-" if terms.is_empty() || !expect_term => {
                    if token == "-" {
                        sign = -sign;
                    }
                    expect_term = true;
                }
                "+" | "-" | "*" => return Err(format!("objective {text:?}: {token:?} where a term should be")),
                _ => {
                    let (weight, name) = match token.parse::<f64>() {
                        Ok(w) => {
                            if tokens.next() != Some("*") {
                                return Err(format!(
                                    "objective {text:?}: a weight is followed by `*` and a figure, e.g. 10 * trials.wespr.wind.collided"
                                ));
                            }
                            (w, tokens.next().ok_or_else(|| format!("objective {text:?}: ends after `*`"))?)
                        }
                        Err(_) => (1.0, token),
                    };
                    let figure = Figure::parse(name).map_err(|e| format!("objective: {e}"))?;
                    terms.push((sign * weight, figure));
                    sign = 1.0;
                    expect_term = false;
                }
            }
        }
        if terms.is_empty() || expect_term {
            return Err(format!(
                "objective {text:?} has no complete term; e.g. minimise = \"displacement.wespr.max_dev_m + 10 * trials.wespr.wind.collided\""
            ));
        }
        Ok(Objective { terms })
    }

    /// The objective with each figure's value from `figure`; the first it lacks, if one is.
    pub fn evaluate(&self, figure: impl Fn(&Figure) -> Option<f64>) -> Result<f64, Figure> {
        self.terms.iter().map(|(w, f)| figure(f).map(|v| w * v).ok_or_else(|| f.clone())).sum()
    }
}

impl fmt::Display for Objective {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, (w, figure)) in self.terms.iter().enumerate() {
            let sign = if *w < 0.0 {
                "-"
            } else if k > 0 {
                "+"
            } else {
                ""
            };
            let space = if k > 0 { " " } else { "" };
            match w.abs() {
                1.0 => write!(f, "{space}{sign}{space}{figure}")?,
                a => write!(f, "{space}{sign}{space}{a} * {figure}")?,
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(kind: &str, planner: Option<Planner>, condition: Option<Condition>, metric: &str, mean: f64) -> SummaryRow {
        SummaryRow { kind: kind.into(), planner, condition, metric: metric.into(), n: 5, mean: Some(mean), sd: None, ci_lo: None, ci_hi: None }
    }

    #[test]
    fn an_objective_is_a_weighted_sum_of_summary_figures() {
        let o = Objective::parse("displacement.wespr.max_dev_m + 10*trials.wespr.wind.collided - 0.5 * reduction.max_dev_m").unwrap();
        assert_eq!(o.terms.len(), 3);
        assert_eq!(o.to_string(), "displacement.wespr.max_dev_m + 10 * trials.wespr.wind.collided - 0.5 * reduction.max_dev_m");
        let summary = [
            row("displacement", Some(Planner::Wespr), None, "max_dev_m", 0.04),
            row("trials", Some(Planner::Wespr), Some(Condition::Wind), "collided", 0.2),
            row("trials", Some(Planner::Wespr), Some(Condition::NoWind), "collided", 0.9),
            row("reduction", None, None, "max_dev_m", 30.0),
        ];
        assert!((o.evaluate(|f| f.value(&summary)).unwrap() - (0.04 + 2.0 - 15.0)).abs() < 1e-12);
        let missing = Objective::parse("-reduction_vs_base_star.max_dev_m").unwrap();
        assert_eq!(missing.terms[0].0, -1.0);
        assert_eq!(missing.evaluate(|f| f.value(&summary)).unwrap_err().to_string(), "reduction_vs_base_star.max_dev_m");
    }

    #[test]
    fn bad_objectives_say_what_a_figure_looks_like() {
        for (text, expected) in [
            ("", "no complete term"),
            ("displacement.wespr.max_dev_m +", "no complete term"),
            ("speed.wespr.max_dev_m", "unknown kind \"speed\""),
            ("trials.wespr.max_dev_m", "e.g. trials.wespr.wind.max_dev_m"),
            ("displacement.drone.max_dev_m", "unknown planner \"drone\""),
            ("trials.wespr.gusty.collided", "unknown condition \"gusty\""),
            ("reduction.mean_jerk", "has no metric \"mean_jerk\""),
            ("2 displacement.wespr.max_dev_m", "followed by `*`"),
            ("displacement.wespr.max_dev_m * 2", "where a term should be"),
        ] {
            let err = Objective::parse(text).unwrap_err();
            assert!(err.contains(expected), "{text:?}: {expected:?} not in {err}");
        }
    }
}
