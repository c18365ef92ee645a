//! The experiment's three tables (SPEC §7) for one environment or several: the quantitative
//! comparison (tracking, displacement Δ, reduction η_r), the wind-induced penalty, and path
//! length, jerk and collisions, each with the original's figures in side columns.
//!
//! The metrics stage's long-format summary and per-flight rows become polars frames; the tables
//! are filters, joins and group-bys over them, so one query serves one environment and the
//! cross-environment report alike (which adds a row over all environments).

use anyhow::{Context, Result};
use polars::prelude::*;

use super::original;
use super::table::{Cell, Column as TableColumn, Stat, Table};
use crate::flight::{Condition, FlightLog};
use crate::metrics::align::{Alignment, Method};
use crate::metrics::experiment::{DISPLACEMENT_METRICS, FlightRow, HOVER_METRICS, SummaryRow};
use crate::plan::{PlanSet, Planner};

/// What the tables need of one environment.
#[derive(Debug, Clone, Copy)]
pub struct EnvResults<'a> {
    pub env: &'a str,
    pub summary: &'a [SummaryRow],
    pub flights: &'a [FlightRow],
    pub plans: &'a PlanSet,
    /// The wind was solved in 3-D (its plane at h_min is what the planner and the drone met).
    pub three_d: bool,
}

/// The label of the row that averages over environments.
const MEAN_ROW: &str = "mean of environments";

fn metric_label(metric: &str) -> &str {
    match metric {
        "max_dev_m" => "Max Dev",
        "p95_dev_m" => "P95 Dev",
        "frechet_m" => "Fréchet",
        other => other,
    }
}

fn planner_label(name: &str) -> String {
    Planner::parse(name).map_or_else(|| name.to_owned(), |p| p.label().to_owned())
}

fn summary_frame(envs: &[EnvResults]) -> PolarsResult<DataFrame> {
    let rows = || envs.iter().flat_map(|e| e.summary.iter().map(move |r| (e.env, r)));
    df![
        "env" => rows().map(|(e, _)| e).collect::<Vec<_>>(),
        "kind" => rows().map(|(_, r)| r.kind.as_str()).collect::<Vec<_>>(),
        "planner" => rows().map(|(_, r)| r.planner.map(Planner::name)).collect::<Vec<_>>(),
        "condition" => rows().map(|(_, r)| r.condition.map(Condition::name)).collect::<Vec<_>>(),
        "metric" => rows().map(|(_, r)| r.metric.as_str()).collect::<Vec<_>>(),
        "n" => rows().map(|(_, r)| r.n as u64).collect::<Vec<_>>(),
        "mean" => rows().map(|(_, r)| r.mean).collect::<Vec<_>>(),
        "sd" => rows().map(|(_, r)| r.sd).collect::<Vec<_>>(),
        "lo" => rows().map(|(_, r)| r.ci_lo).collect::<Vec<_>>(),
        "hi" => rows().map(|(_, r)| r.ci_hi).collect::<Vec<_>>(),
    ]
}

fn flights_frame(envs: &[EnvResults]) -> PolarsResult<DataFrame> {
    let rows = || envs.iter().flat_map(|e| e.flights.iter().filter(|f| f.planner.is_some() && f.condition.is_some()).map(move |f| (e.env, f)));
    df![
        "env" => rows().map(|(e, _)| e).collect::<Vec<_>>(),
        "planner" => rows().map(|(_, f)| f.planner.map(Planner::name)).collect::<Vec<_>>(),
        "condition" => rows().map(|(_, f)| f.condition.map(Condition::name)).collect::<Vec<_>>(),
        "collided" => rows().map(|(_, f)| u32::from(f.collided)).collect::<Vec<_>>(),
    ]
}

/// One row per planner that flew in each environment: the planned ones, and Base* and the
/// compensated labels (their planner's path) where they flew.
fn paths_frame(envs: &[EnvResults]) -> PolarsResult<DataFrame> {
    let rows = || {
        envs.iter().flat_map(|e| {
            Planner::ALL
                .into_iter()
                .filter(|&p| Planner::PLANNED.contains(&p) || e.flights.iter().any(|f| f.planner == Some(p)))
                .filter_map(move |p| e.plans.get(p).map(|path| (e.env, p, path)))
        })
    };
    df![
        "env" => rows().map(|(e, _, _)| e).collect::<Vec<_>>(),
        "planner" => rows().map(|(_, p, _)| p.name()).collect::<Vec<_>>(),
        "length" => rows().map(|(_, _, p)| p.summary.length_m).collect::<Vec<_>>(),
        "planned_jerk" => rows().map(|(_, _, p)| p.summary.jerk.mean).collect::<Vec<_>>(),
    ]
}

/// Rows of `frame` whose string columns equal the given values.
fn rows_where(frame: &DataFrame, conditions: &[(&str, &str)]) -> PolarsResult<DataFrame> {
    let mut mask = BooleanChunked::full("mask".into(), true, frame.height());
    for (column, value) in conditions {
        mask = &mask & &frame.column(column)?.str()?.equal(*value);
    }
    frame.filter(&mask)
}

/// Rows whose metric is one SPEC §7 reports displacement for.
fn reported_metrics(frame: &DataFrame) -> PolarsResult<DataFrame> {
    let metric = frame.column("metric")?.str()?;
    let mut mask = BooleanChunked::full("mask".into(), false, frame.height());
    for m in DISPLACEMENT_METRICS {
        mask = &mask | &metric.equal(m);
    }
    frame.filter(&mask)
}

/// `columns` of `frame`, renamed `(from, to)`.
fn select_as(frame: &DataFrame, columns: &[(&str, &str)]) -> PolarsResult<DataFrame> {
    let mut out = frame.select(columns.iter().map(|(from, _)| *from))?;
    for (from, to) in columns {
        if from != to {
            out.rename(from, (*to).into())?;
        }
    }
    Ok(out)
}

/// Rows matching `conditions`, keyed by env, planner, metric, with the statistics renamed
/// `<prefix>_mean`, `<prefix>_sd`, `<prefix>_lo`, `<prefix>_hi`.
fn pick(summary: &DataFrame, conditions: &[(&str, &str)], prefix: &str) -> PolarsResult<DataFrame> {
    let names = ["mean", "sd", "lo", "hi"].map(|s| format!("{prefix}_{s}"));
    select_as(
        &rows_where(summary, conditions)?,
        &[("env", "env"), ("planner", "planner"), ("metric", "metric"), ("mean", &names[0]), ("sd", &names[1]), ("lo", &names[2]), ("hi", &names[3])],
    )
}

fn join(left: &DataFrame, right: &DataFrame, on: &[&str], how: JoinType) -> PolarsResult<DataFrame> {
    left.join(right, on.iter().copied(), on.iter().copied(), JoinArgs::new(how), None)
}

/// Appends, when there are several environments, one row per `group` over all of them: the mean
/// of the `mean` columns, the sum of the `sum` columns, the env column [`MEAN_ROW`], and null
/// elsewhere (a mean of intervals is not an interval).
// polars 0.53 marks the eager group-by aggregations deprecated in favour of lazy ones, but its lazy
// group-by needs the streaming engine (the `new_streaming` feature, a large extra build); the
// eager ones are still public, tested API.
#[allow(deprecated)]
fn with_row_over_envs(frame: DataFrame, envs: usize, group: &[&str], mean: &[&str], sum: &[&str]) -> PolarsResult<DataFrame> {
    if envs < 2 {
        return Ok(frame);
    }
    let groups = || frame.group_by_stable(group.iter().copied());
    let mut over = groups()?.select(mean.iter().copied()).mean()?;
    for c in mean {
        over.rename(&format!("{c}_mean"), (*c).into())?;
    }
    if !sum.is_empty() {
        let mut sums = groups()?.select(sum.iter().copied()).sum()?;
        for c in sum {
            sums.rename(&format!("{c}_sum"), (*c).into())?;
        }
        over = join(&over, &sums, group, JoinType::Inner)?;
    }
    let h = over.height();
    let columns = frame
        .columns()
        .iter()
        .map(|c| match over.column(c.name()) {
            Ok(v) => v.cast(c.dtype()),
            Err(_) if c.name().as_str() == "env" => Ok(Column::new("env".into(), vec![MEAN_ROW; h])),
            Err(_) => Ok(Column::full_null(c.name().clone(), h, c.dtype())),
        })
        .collect::<PolarsResult<Vec<_>>>()?;
    frame.vstack(&DataFrame::new(h, columns)?)
}

/// The collected frame's rows in report order: environments as given (mean row last), then
/// metric, then planner.
struct Rows {
    frame: DataFrame,
    order: Vec<usize>,
}

impl Rows {
    fn new(frame: DataFrame, envs: &[EnvResults]) -> Result<Rows> {
        let env = strings(&frame, "env")?;
        let planner = strings(&frame, "planner")?;
        let metric = if frame.schema().contains("metric") { strings(&frame, "metric")? } else { vec![None; frame.height()] };
        let rank = |e: &Option<String>| envs.iter().position(|x| Some(x.env) == e.as_deref()).unwrap_or(envs.len());
        let metric_rank = |m: &Option<String>| DISPLACEMENT_METRICS.iter().position(|x| Some(*x) == m.as_deref()).unwrap_or(usize::MAX);
        let planner_rank = |p: &Option<String>| Planner::ALL.iter().position(|x| Some(x.name()) == p.as_deref()).unwrap_or(usize::MAX);
        let mut order: Vec<usize> = (0..frame.height()).collect();
        order.sort_by_key(|&k| (rank(&env[k]), metric_rank(&metric[k]), planner_rank(&planner[k])));
        Ok(Rows { frame, order })
    }

    fn text(&self, name: &str) -> Result<Vec<String>> {
        let v = strings(&self.frame, name)?;
        Ok(self.order.iter().map(|&k| v[k].clone().unwrap_or_default()).collect())
    }

    fn number(&self, name: &str) -> Result<Vec<Option<f64>>> {
        let column = self.frame.column(name).with_context(|| format!("report table: no column {name}"))?;
        let column = column.cast(&DataType::Float64)?;
        let v: Vec<Option<f64>> = column.f64()?.into_iter().collect();
        Ok(self.order.iter().map(|&k| v[k]).collect())
    }

    fn stat(&self, prefix: &str) -> Result<Vec<Stat>> {
        let [mean, sd, lo, hi] = ["mean", "sd", "lo", "hi"].map(|s| self.number(&format!("{prefix}_{s}")));
        let (mean, sd, lo, hi) = (mean?, sd?, lo?, hi?);
        Ok((0..mean.len()).map(|k| Stat { mean: mean[k], sd: sd[k], lo: lo[k], hi: hi[k] }).collect())
    }
}

fn strings(frame: &DataFrame, name: &str) -> Result<Vec<Option<String>>> {
    let column = frame.column(name).with_context(|| format!("report table: no column {name}"))?;
    Ok(column.str()?.into_iter().map(|s| s.map(str::to_owned)).collect())
}

/// The original's figure for a row, when the row's environment is one of E1–E3.
fn original_for<T>(env: &str, pick: impl Fn(usize) -> Option<T>) -> Option<T> {
    original::environment(env).and_then(pick)
}

/// η_r rows of `kind`, as column `name`, on the row of the planner they name (a compensated
/// label's), or WESPR's where they name none.
fn reduction_column(summary: &DataFrame, kind: &str, name: &str) -> PolarsResult<DataFrame> {
    let rows = rows_where(summary, &[("kind", kind)])?;
    let planner: Vec<&str> = rows.column("planner")?.str()?.into_iter().map(|p| p.unwrap_or(Planner::Wespr.name())).collect();
    let mut reduction = select_as(&rows, &[("env", "env"), ("metric", "metric"), ("mean", name)])?;
    reduction.with_column(Column::new("planner".into(), planner))?;
    Ok(reduction)
}

fn comparison(summary: &DataFrame, envs: &[EnvResults]) -> Result<Table> {
    let on = ["env", "planner", "metric"];
    let frame = join(
        &pick(summary, &[("kind", "trials"), ("condition", "no_wind")], "calm")?,
        &pick(summary, &[("kind", "trials"), ("condition", "wind")], "wind")?,
        &on,
        JoinType::Inner,
    )?;
    let frame = join(&frame, &pick(summary, &[("kind", "displacement")], "delta")?, &on, JoinType::Left)?;
    let frame = join(&frame, &reduction_column(summary, "reduction", "eta")?, &on, JoinType::Left)?;
    let frame = reported_metrics(&join(&frame, &reduction_column(summary, "reduction_vs_base_star", "eta_star")?, &on, JoinType::Left)?)?;
    let frame = with_row_over_envs(frame, envs.len(), &["planner", "metric"], &["calm_mean", "wind_mean", "delta_mean", "eta", "eta_star"], &[])?;
    let rows = Rows::new(frame, envs)?;
    let (env, metric, planner) = (rows.text("env")?, rows.text("metric")?, rows.text("planner")?);
    let (calm, wind, delta, eta, eta_star) =
        (rows.stat("calm")?, rows.stat("wind")?, rows.stat("delta")?, rows.number("eta")?, rows.number("eta_star")?);
    // The Base* column and its note only where some environment flew Base*.
    let with_star = eta_star.iter().any(Option::is_some) || planner.iter().any(|p| p == Planner::BaseStar.name());
    let table_rows = (0..env.len())
        .map(|k| {
            let orig = original_for(&env[k], |e| original::COMPARISON[e].iter().find(|c| c.metric == metric[k]).copied());
            // The original's Base figures beside Base and Base* alike (for E2 and E3 they are
            // Base*'s), and each planner's beside its compensated label (the original has none).
            let wespr = Planner::parse(&planner[k]).map(Planner::path_planner) == Some(Planner::Wespr);
            let side = orig.map(|o| if wespr { [o.wespr_no_wind, o.wespr_wind, o.wespr_delta] } else { [o.base_no_wind, o.base_wind, o.base_delta] });
            let mut row = vec![
                Cell::Text(env[k].clone()),
                Cell::Text(metric_label(&metric[k]).into()),
                Cell::Text(planner_label(&planner[k])),
                Cell::Stat(calm[k]),
                Cell::Stat(wind[k]),
                Cell::Stat(delta[k]),
                Cell::Value(eta[k]),
            ];
            if with_star {
                row.push(Cell::Value(eta_star[k]));
            }
            row.extend([
                Cell::Value(side.map(|s| s[0])),
                Cell::Value(side.map(|s| s[1])),
                Cell::Value(side.map(|s| s[2])),
                Cell::Value(if planner[k] == Planner::Wespr.name() { orig.map(|o| o.reduction) } else { None }),
            ]);
            row
        })
        .collect();
    let mut columns = vec![("env", 0), ("metric", 0), ("planner", 0), ("No Wind (m)", 3), ("Wind (m)", 3), ("Δ (m)", 3), ("η_r (%)", 1)];
    if with_star {
        columns.push(("η_r vs Base* (%)", 1));
    }
    columns.extend([("orig. No Wind", 3), ("orig. Wind", 3), ("orig. Δ", 3), ("orig. η_r", 1)]);
    let mut notes = vec![
        "Ours: over the flight up to the planned path's end (the goal hover after it is in the hover table); mean ± sample sd [95 % Student-t interval of the mean, which holds its coverage at n = 5 where a percentile bootstrap under-covers] over the trials; Δ between each Wind trial and the No Wind trial of the same number (simulated flights draw independent noise unless `[fly] noise = \"paired\"`); η_r = (Δ_Base − Δ_WESPR)/Δ_Base of the mean Δ.".into(),
    ];
    if planner.iter().any(|p| Planner::parse(p).is_some_and(Planner::is_compensated)) {
        notes.push("Base + comp., WESPR + comp.: the planner's path flown with the fans on through the reference shifted against the wind the field predicts (`[fly] compensation`), in still air through the path itself; measured against the planned path; η_r = (Δ_Base − Δ)/Δ_Base. The original compensated nothing: the original's figures beside them are their planner's.".into());
    }
    if with_star {
        notes.push(format!("Base*: Base's path flown in the original's simplified environment ({BASE_STAR_NOTE}); η_r vs Base* = (Δ_Base* − Δ_WESPR)/Δ_Base*. The original's Base figures stand beside both Base rows: for E2 and E3 they are Base*'s."));
    }
    notes.push(format!("{}.", original::SOURCE));
    Ok(Table {
        name: "comparison".into(),
        title: "Tracking error, trajectory displacement Δ and relative reduction η_r".into(),
        columns: columns.into_iter().map(|(h, d)| TableColumn::new(h, d)).collect(),
        rows: table_rows,
        notes,
    })
}

/// How Base* was flown, for the tables' notes.
const BASE_STAR_NOTE: &str = "`[fly] base_star`: `obstacles_removed` flies it with the fans on through the field of the scene without its obstacles, `fans_off` with the fans off in both conditions; the original flew its E2 and E3 Base flights with obstacles removed or fans off, because Base collided";

/// The goal hover after the path, reported apart from the flight (SPEC §7's figures are over the
/// flight: a goal inside a jet holds every planner downwind alike).
fn hover(summary: &DataFrame, envs: &[EnvResults]) -> Result<Table> {
    let on = ["env", "planner", "metric"];
    let metric = HOVER_METRICS[0];
    let frame = join(
        &pick(summary, &[("kind", "trials"), ("condition", "no_wind"), ("metric", metric)], "calm")?,
        &pick(summary, &[("kind", "trials"), ("condition", "wind"), ("metric", metric)], "wind")?,
        &on,
        JoinType::Inner,
    )?;
    let frame = join(&frame, &pick(summary, &[("kind", "displacement"), ("metric", metric)], "delta")?, &on, JoinType::Left)?;
    let frame = with_row_over_envs(frame, envs.len(), &["planner", "metric"], &["calm_mean", "wind_mean", "delta_mean"], &[])?;
    let rows = Rows::new(frame, envs)?;
    let (env, planner) = (rows.text("env")?, rows.text("planner")?);
    let (calm, wind, delta) = (rows.stat("calm")?, rows.stat("wind")?, rows.stat("delta")?);
    let table_rows = (0..env.len())
        .map(|k| {
            vec![Cell::Text(env[k].clone()), Cell::Text(planner_label(&planner[k])), Cell::Stat(calm[k]), Cell::Stat(wind[k]), Cell::Stat(delta[k])]
        })
        .collect();
    Ok(Table {
        name: "hover".into(),
        title: "The goal hover after the path, apart from the flight".into(),
        columns: [("env", 0), ("planner", 0), ("Max Dev from the goal, No Wind (m)", 3), ("Max Dev from the goal, Wind (m)", 3), ("Δ during the hover (m)", 3)]
            .map(|(h, d)| TableColumn::new(h, d))
            .to_vec(),
        rows: table_rows,
        notes: vec![
            "From the end of the planned path to the end of the flight (`[fly] settle_s`): the largest distance from the goal setpoint, and the largest distance between each Wind trial and its No Wind trial over that time; mean ± sd [95 % Student-t interval] over trials. The comparison and penalty tables stop where the path ends.".into(),
        ],
    })
}

fn penalty(summary: &DataFrame, envs: &[EnvResults]) -> Result<Table> {
    let figure = |kind: &str, name: &str| -> PolarsResult<DataFrame> {
        select_as(
            &rows_where(summary, &[("kind", kind)])?,
            &[("env", "env"), ("planner", "planner"), ("metric", "metric"), ("mean", name), ("n", "n")],
        )
    };
    let keys = ["env", "planner", "metric"];
    let paired = figure("penalty_mean_of_paired_ratios", "mean_of_ratios")?.drop("n")?;
    let displacement = figure("penalty_displacement", "displacement_over_calm")?.drop("n")?;
    let printed = join(&figure("penalty_ratio_of_means", "ratio_of_means")?, &paired, &keys, JoinType::Inner)?;
    let mut frame = reported_metrics(&join(&displacement, &printed, &keys, JoinType::Inner)?)?;
    let n = frame.column("n")?.cast(&DataType::Float64)?;
    frame.with_column(n)?;
    let frame =
        with_row_over_envs(frame, envs.len(), &["planner", "metric"], &["displacement_over_calm", "ratio_of_means", "mean_of_ratios", "n"], &[])?;
    let rows = Rows::new(frame, envs)?;
    let (env, metric, planner) = (rows.text("env")?, rows.text("metric")?, rows.text("planner")?);
    let (displacement, ratio, paired, n) =
        (rows.number("displacement_over_calm")?, rows.number("ratio_of_means")?, rows.number("mean_of_ratios")?, rows.number("n")?);
    let table_rows = (0..env.len())
        .map(|k| {
            let orig = original_for(&env[k], |e| {
                original::PENALTY[e].iter().find(|p| p.0 == metric[k]).map(|p| if planner[k] == Planner::Wespr.name() { p.2 } else { p.1 })
            });
            vec![
                Cell::Text(env[k].clone()),
                Cell::Text(metric_label(&metric[k]).into()),
                Cell::Text(planner_label(&planner[k])),
                Cell::Value(displacement[k]),
                Cell::Value(orig),
                Cell::Value(ratio[k]),
                Cell::Value(paired[k]),
                Cell::Value(n[k]),
            ]
        })
        .collect();
    Ok(Table {
        name: "penalty".into(),
        title: "Wind-induced penalty: Δ_p / M_nowind, as the original's figures are; and (M_wind − M_nowind)/M_nowind, as its text prints".into(),
        columns: [
            ("env", 0),
            ("metric", 0),
            ("planner", 0),
            ("P = Δ/M_nowind (%)", 1),
            ("orig. P (%)", 1),
            ("(M_wind − M_nowind)/M_nowind, ratio of means (%)", 1),
            ("(M_wind − M_nowind)/M_nowind, mean of paired ratios (%)", 1),
            ("pairs", 0),
        ]
        .map(|(h, d)| TableColumn::new(h, d))
        .to_vec(),
        rows: table_rows,
        notes: vec![
            "P = Δ/M_nowind: the mean Wind-vs-No-Wind displacement Δ over the mean No Wind tracking error of the same metric. Each of the original's 18 penalty figures is this quantity from its own mean table (within 0.3 pp), so it is the column to compare with orig. P.".into(),
            "(M_wind − M_nowind)/M_nowind is the formula the original's text prints, in two aggregations. Ratio of means: (mean M_wind − mean M_nowind)/mean M_nowind. Mean of paired ratios: the mean over trials of each Wind trial's ratio to the No Wind trial of the same number.".into(),
            format!("{}.", original::SOURCE),
        ],
    })
}

fn paths(summary: &DataFrame, envs: &[EnvResults]) -> Result<Table> {
    let on = ["env", "planner"];
    let jerk = |condition: &str, name: &str| {
        pick(summary, &[("kind", "trials"), ("metric", "mean_jerk"), ("condition", condition)], name).and_then(|f| f.drop("metric"))
    };
    let flights = flights_frame(envs)?;
    let collisions = |condition: &str, name: &str| -> PolarsResult<DataFrame> {
        let rows = rows_where(&flights, &[("condition", condition)])?;
        #[allow(deprecated)] // see with_row_over_envs
        let hits = rows.group_by_stable(on)?.select(["collided"]).sum()?;
        let flown = rows.group_by_stable(on)?.select(["collided"]).count()?;
        let (hits_name, flown_name) = (format!("{name}_hits"), format!("{name}_flights"));
        join(
            &select_as(&hits, &[("env", "env"), ("planner", "planner"), ("collided_sum", &hits_name)])?,
            &select_as(&flown, &[("env", "env"), ("planner", "planner"), ("collided_count", &flown_name)])?,
            &on,
            JoinType::Inner,
        )
    };
    let mut frame = paths_frame(envs)?;
    for part in [jerk("no_wind", "jerk_calm")?, jerk("wind", "jerk_wind")?, collisions("no_wind", "calm")?, collisions("wind", "wind")?] {
        frame = join(&frame, &part, &on, JoinType::Left)?;
    }
    // WESPR's flown jerk in wind relative to Base's in the same environment.
    let (env, planner, wind) = (strings(&frame, "env")?, strings(&frame, "planner")?, frame.column("jerk_wind_mean")?.f64()?.to_vec());
    let base_of =
        |e: &Option<String>| (0..env.len()).find(|&k| env[k] == *e && planner[k].as_deref() == Some(Planner::Base.name())).and_then(|k| wind[k]);
    let change: Vec<Option<f64>> = (0..env.len())
        .map(|k| match (planner[k].as_deref() == Some(Planner::Wespr.name()), wind[k], base_of(&env[k])) {
            (true, Some(w), Some(b)) => Some((w - b) / b * 100.0),
            _ => None,
        })
        .collect();
    frame.with_column(Column::new("jerk_change".into(), change))?;
    // Collisions add up over environments; the other figures average.
    let frame = with_row_over_envs(
        frame,
        envs.len(),
        &["planner"],
        &["length", "planned_jerk", "jerk_calm_mean", "jerk_wind_mean", "jerk_change"],
        &["calm_hits", "calm_flights", "wind_hits", "wind_flights"],
    )?;
    let rows = Rows::new(frame, envs)?;
    let (env, planner) = (rows.text("env")?, rows.text("planner")?);
    let with_star = planner.iter().any(|p| p == Planner::BaseStar.name());
    let (length, planned_jerk, jerk_calm, jerk_wind, change) =
        (rows.number("length")?, rows.number("planned_jerk")?, rows.stat("jerk_calm")?, rows.stat("jerk_wind")?, rows.number("jerk_change")?);
    let hits = |name: &str| -> Result<Vec<String>> {
        let (h, n) = (rows.number(&format!("{name}_hits"))?, rows.number(&format!("{name}_flights"))?);
        Ok(h.iter()
            .zip(&n)
            .map(|(h, n)| match (h, n) {
                (Some(h), Some(n)) => format!("{h:.0}/{n:.0}"),
                _ => "—".into(),
            })
            .collect())
    };
    let (calm_hits, wind_hits) = (hits("calm")?, hits("wind")?);
    let table_rows = (0..env.len())
        .map(|k| {
            let orig = original_for(&env[k], |e| Some(original::PATHS[e][usize::from(planner[k] == Planner::Wespr.name())]));
            vec![
                Cell::Text(env[k].clone()),
                Cell::Text(planner_label(&planner[k])),
                Cell::Value(length[k]),
                Cell::Value(planned_jerk[k]),
                Cell::Stat(jerk_calm[k]),
                Cell::Stat(jerk_wind[k]),
                Cell::Value(change[k]),
                Cell::Text(calm_hits[k].clone()),
                Cell::Text(wind_hits[k].clone()),
                Cell::Value(orig.map(|o| o.length_m)),
                Cell::Value(orig.map(|o| o.mean_jerk)),
                Cell::Text(orig.map_or("—", |o| if o.collided { "yes" } else { "no" }).into()),
            ]
        })
        .collect();
    Ok(Table {
        name: "paths".into(),
        title: "Path length, mean jerk and collisions".into(),
        columns: [
            ("env", 0),
            ("planner", 0),
            ("path (m)", 3),
            ("planned jerk (m/s³)", 2),
            ("flown jerk, No Wind (m/s³)", 2),
            ("flown jerk, Wind (m/s³)", 2),
            ("jerk vs Base, Wind (%)", 1),
            ("collided, No Wind", 0),
            ("collided, Wind", 0),
            ("orig. path (m)", 3),
            ("orig. jerk", 2),
            ("orig. collided", 0),
        ]
        .map(|(h, d)| TableColumn::new(h, d))
        .to_vec(),
        rows: table_rows,
        notes: [
            Some("Path: the planned curve's length. Planned jerk: time mean of the curve's analytic ‖jerk‖. Flown jerk: time mean of ‖jerk‖ of the flown positions up to the path's end (Savitzky–Golay; the true positions of a simulated flight, whose measured pose carries the camera fixes' steps), mean ± sd [95 % Student-t interval] over trials. Collided: flights that hit an obstacle, of those flown.".into()),
            with_star.then(|| format!("Base*: Base's path in the original's simplified environment ({BASE_STAR_NOTE}).")),
            Some(format!("{}. Its E2 and E3 Base flights were flown with obstacles removed or fans off, because Base collided.", original::SOURCE)),
        ]
        .into_iter()
        .flatten()
        .collect(),
    })
}

/// Largest and mean horizontal distance between a log's own setpoints and the recomputed path
/// at the same time on the path's clock (the flight already aligned; the path held at its ends).
fn setpoint_distance(flight: &FlightLog, path: &crate::plan::PlannedPath) -> Option<(f64, f64)> {
    path.samples.first()?;
    flight.setpoint.first()?;
    let d: Vec<f64> =
        flight.setpoint.iter().map(|s| (s.position.xy() - crate::flight::sim::setpoint_at(&path.samples, s.t, 0.0).position.xy()).norm()).collect();
    let max = d.iter().copied().fold(0.0, f64::max);
    Some((max, d.iter().sum::<f64>() / d.len() as f64))
}

/// For replayed logs: how each was aligned to its path, and how far its recorded setpoints are
/// from the path the current code plans for its planner. Near zero when the planner is
/// unchanged; a changed planner shows here. The notes say, per flight, why a cell is empty.
pub fn setpoint_check(flights: &[(String, FlightLog)], alignments: &[Alignment], plans: &PlanSet) -> Table {
    let mut notes = vec![
        "Distance in the horizontal plane between each recorded setpoint and the recomputed path at the same time since the path's start in the log (`path start`: found by fitting the log's setpoints, or its positions when it has none, to the path from its take-off on; `metrics::align`).".to_owned(),
    ];
    let rows = flights
        .iter()
        .zip(alignments)
        .map(|((name, flight), alignment)| {
            let path = flight.meta.planner.and_then(|p| plans.get(p));
            let d = path.and_then(|p| setpoint_distance(flight, p));
            match (path, flight.setpoint.is_empty()) {
                (None, _) => notes.push(format!(
                    "{name}: no planner recorded or no such path, so nothing to compare with; name the log <planner>-<condition>-<trial>."
                )),
                (Some(_), true) => notes.push(format!(
                    "{name}: no setpoints logged, so no distances; its tracking is measured against the recomputed path. Alignment: {}.",
                    alignment.describe()
                )),
                (Some(_), false) if !alignment.is_identity() => notes.push(format!("{name}: {}.", alignment.describe())),
                _ => {}
            }
            let duration = |log: &FlightLog| Some(log.setpoint.last()?.t - log.setpoint.first()?.t);
            let aligned_on = match alignment.method {
                Method::Simulated => "—",
                Method::Setpoints => "setpoints",
                Method::Positions => "positions",
            };
            vec![
                Cell::Text(name.clone()),
                Cell::Text(flight.meta.planner.map_or("—", Planner::label).into()),
                Cell::Text(aligned_on.into()),
                Cell::Value(path.map(|_| alignment.offset_s)),
                Cell::Value(d.map(|d| d.0)),
                Cell::Value(d.map(|d| d.1)),
                Cell::Value(duration(flight)),
                Cell::Value(path.map(|p| p.summary.duration_s)),
            ]
        })
        .collect();
    Table {
        name: "replay_check".into(),
        title: "Recorded setpoints against the recomputed paths".into(),
        columns: [
            ("flight", 0),
            ("planner", 0),
            ("aligned on", 0),
            ("path start (s)", 3),
            ("max distance (m)", 3),
            ("mean distance (m)", 3),
            ("recorded duration (s)", 2),
            ("recomputed duration (s)", 2),
        ]
        .map(|(h, d)| TableColumn::new(h, d))
        .to_vec(),
        rows,
        notes,
    }
}

/// The three tables over `envs` (one environment, or several with a mean row).
pub fn tables(envs: &[EnvResults]) -> Result<Vec<Table>> {
    let summary = summary_frame(envs)?;
    let mut tables = vec![comparison(&summary, envs)?, penalty(&summary, envs)?, paths(&summary, envs)?, hover(&summary, envs)?];
    for table in tables.iter_mut().filter(|t| lacks_our_figures(t)) {
        table.notes.push(why_empty(envs));
    }
    Ok(tables)
}

/// Whether a table of flown spreads has none: no rows, or no mean in any of them.
fn lacks_our_figures(table: &Table) -> bool {
    let mut stats = table.rows.iter().flatten().filter_map(|c| match c {
        Cell::Stat(s) => Some(s),
        _ => None,
    });
    table.rows.is_empty() || stats.clone().next().is_some() && stats.all(|s| s.mean.is_none())
}

/// What an empty table needed and which flights there were.
fn why_empty(envs: &[EnvResults]) -> String {
    let mut counts: std::collections::BTreeMap<String, usize> = std::collections::BTreeMap::new();
    for f in envs.iter().flat_map(|e| e.flights) {
        let planner = f.planner.map_or("no planner", Planner::label);
        let condition = f.condition.map_or("no condition", Condition::name);
        *counts.entry(format!("{planner} / {condition}")).or_default() += 1;
    }
    let have: Vec<String> = counts.iter().map(|(k, n)| format!("{k} ×{n}")).collect();
    format!(
        "No flown figures here: this table needs flights of each planner under No Wind and Wind, labelled by their file names (<planner>-<condition>-<trial>) or the log; the flights are: {}.",
        if have.is_empty() { "none".to_owned() } else { have.join(", ") }
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::sample_env;

    fn tables_of(env: &crate::report::EnvData) -> Vec<Table> {
        tables(&[env.results()]).unwrap()
    }

    fn column(table: &Table, heading: &str) -> usize {
        table.columns.iter().position(|c| c.heading == heading).unwrap()
    }

    fn stat_of(cell: &Cell) -> Stat {
        match cell {
            Cell::Stat(s) => *s,
            other => panic!("{other:?} is not a spread"),
        }
    }

    fn find<'a>(rows: &'a [SummaryRow], kind: &str, planner: Option<Planner>, condition: Option<Condition>, metric: &str) -> &'a SummaryRow {
        rows.iter().find(|r| r.kind == kind && r.planner == planner && r.condition == condition && r.metric == metric).unwrap()
    }

    /// The comparison table carries exactly the summary's numbers, in SPEC §7's row order, with
    /// the original's figures beside them.
    #[test]
    fn comparison_rows_are_the_summary_figures() {
        let env = sample_env();
        let t = &tables_of(env)[0];
        assert_eq!(t.rows.len(), 6);
        let labels: Vec<(String, String)> = t
            .rows
            .iter()
            .map(|r| match (&r[1], &r[2]) {
                (Cell::Text(m), Cell::Text(p)) => (m.clone(), p.clone()),
                _ => panic!(),
            })
            .collect();
        assert_eq!(labels[0], ("Max Dev".into(), "Base".into()));
        assert_eq!(labels[1], ("Max Dev".into(), "WESPR".into()));
        assert_eq!(labels[5], ("Fréchet".into(), "WESPR".into()));
        let wind = stat_of(&t.rows[1][column(t, "Wind (m)")]);
        let expected = find(&env.summary, "trials", Some(Planner::Wespr), Some(Condition::Wind), "max_dev_m");
        assert_eq!((wind.mean, wind.sd, wind.lo, wind.hi), (expected.mean, expected.sd, expected.ci_lo, expected.ci_hi));
        let delta = stat_of(&t.rows[2][column(t, "Δ (m)")]);
        assert_eq!(delta.mean, find(&env.summary, "displacement", Some(Planner::Base), None, "p95_dev_m").mean);
        let eta = column(t, "η_r (%)");
        assert_eq!(t.rows[0][eta], Cell::Value(None), "η_r belongs to the WESPR row");
        assert_eq!(t.rows[1][eta], Cell::Value(find(&env.summary, "reduction", None, None, "max_dev_m").mean));
        // E2 in the original: Base Max Dev No Wind 0.297; WESPR η_r 44.3.
        assert_eq!(t.rows[0][column(t, "orig. No Wind")], Cell::Value(Some(0.297)));
        assert_eq!(t.rows[1][column(t, "orig. η_r")], Cell::Value(Some(44.3)));
    }

    #[test]
    fn penalty_and_path_tables_match_their_sources() {
        let env = sample_env();
        let all = tables_of(env);
        let (p, paths) = (&all[1], &all[2]);
        let ratio = column(p, "(M_wind − M_nowind)/M_nowind, ratio of means (%)");
        assert_eq!(p.rows[0][ratio], Cell::Value(find(&env.summary, "penalty_ratio_of_means", Some(Planner::Base), None, "max_dev_m").mean));
        // The original's definition, beside its figure: the mean Δ over the mean No Wind error.
        let by_definition = column(p, "P = Δ/M_nowind (%)");
        let delta = find(&env.summary, "displacement", Some(Planner::Base), None, "max_dev_m").mean.unwrap();
        let calm = find(&env.summary, "trials", Some(Planner::Base), Some(Condition::NoWind), "max_dev_m").mean.unwrap();
        match p.rows[0][by_definition] {
            Cell::Value(Some(v)) => assert!((v - delta / calm * 100.0).abs() < 1e-9, "{v} vs {}", delta / calm * 100.0),
            ref other => panic!("{other:?}"),
        }
        assert_eq!(p.rows[0][column(p, "orig. P (%)")], Cell::Value(Some(76.8)));
        assert_eq!(paths.rows.len(), 2);
        let base = env.plans.get(Planner::Base).unwrap();
        assert_eq!(paths.rows[0][column(paths, "path (m)")], Cell::Value(Some(base.summary.length_m)));
        let hits = env.flights.iter().filter(|(_, f)| f.meta.planner == Some(Planner::Base) && f.meta.condition == Some(Condition::Wind)).count();
        let collided = env
            .flights
            .iter()
            .filter(|(_, f)| f.meta.planner == Some(Planner::Base) && f.meta.condition == Some(Condition::Wind) && f.collided())
            .count();
        assert_eq!(paths.rows[0][column(paths, "collided, Wind")], Cell::Text(format!("{collided}/{hits}")));
        let jerk = |k: usize| stat_of(&paths.rows[k][column(paths, "flown jerk, Wind (m/s³)")]).mean.unwrap();
        let change = match paths.rows[1][column(paths, "jerk vs Base, Wind (%)")] {
            Cell::Value(Some(v)) => v,
            ref other => panic!("{other:?}"),
        };
        assert!((change - (jerk(1) - jerk(0)) / jerk(0) * 100.0).abs() < 1e-9);
    }

    /// The simulator flies the planned path's own setpoints, so against the same plans the
    /// distance is zero; against a path shifted 0.1 m it is 0.1 m.
    #[test]
    fn setpoint_check_measures_the_distance_to_the_recomputed_path() {
        let env = sample_env();
        let same = setpoint_check(&env.flights, &env.alignments, &env.plans);
        assert_eq!(same.rows.len(), env.flights.len());
        for row in &same.rows {
            let Cell::Value(Some(max)) = row[4] else { panic!("{row:?}") };
            assert!(max < 1e-9, "{row:?}");
            assert_eq!(row[2], Cell::Text("—".into()));
        }
        let mut moved = env.plans.clone();
        for path in &mut moved.paths {
            for s in &mut path.samples {
                s.position.y += 0.1;
            }
        }
        for row in &setpoint_check(&env.flights, &env.alignments, &moved).rows {
            let (Cell::Value(Some(max)), Cell::Value(Some(mean))) = (&row[4], &row[5]) else { panic!("{row:?}") };
            assert!((max - 0.1).abs() < 1e-9 && (mean - 0.1).abs() < 1e-9, "{row:?}");
        }
    }

    /// A table with no flown figures says what it needed and which flights there were; one
    /// with figures says nothing of the kind.
    #[test]
    fn empty_tables_say_why() {
        let env = sample_env();
        let full = tables_of(env);
        assert!(full.iter().all(|t| !t.notes.iter().any(|n| n.starts_with("No flown figures here"))));
        let flights: Vec<FlightRow> = env.metrics.iter().filter(|f| f.planner == Some(Planner::Base)).take(1).cloned().collect();
        let none = tables(&[EnvResults { env: "env2", summary: &[], flights: &flights, plans: &env.plans, three_d: false }]).unwrap();
        let comparison = none.iter().find(|t| t.name == "comparison").unwrap();
        let note = comparison.notes.iter().find(|n| n.starts_with("No flown figures here")).expect("a note");
        assert!(note.contains("Base / no_wind ×1"), "{note}");
        // The paths table keeps its planned figures and says why its flown ones are missing.
        let paths = none.iter().find(|t| t.name == "paths").unwrap();
        assert!(paths.rows.iter().flatten().any(|c| matches!(c, Cell::Value(Some(_)))));
        assert!(paths.notes.iter().any(|n| n.starts_with("No flown figures here")), "{:?}", paths.notes);
    }

    /// A log without setpoints has empty distance cells, and the notes say why and how it was
    /// aligned instead.
    #[test]
    fn setpoint_check_explains_a_log_without_setpoints() {
        let env = sample_env();
        let (name, mut flight) = env.flights[0].clone();
        flight.setpoint.clear();
        flight.meta.source = crate::flight::Source::imported("log", "usd", b"");
        let (flight, alignment) = crate::metrics::align::align_to_plan(flight, &env.plans, env.scene.h_min);
        let table = setpoint_check(&[(name.clone(), flight)], &[alignment], &env.plans);
        assert_eq!(table.rows[0][2], Cell::Text("positions".into()));
        assert_eq!(table.rows[0][4], Cell::Value(None));
        let notes = table.notes.join("\n");
        assert!(notes.contains(&format!("{name}: no setpoints logged")) && notes.contains("lag is absorbed"), "{notes}");
    }

    /// Two environments: rows of each, then the mean over both (its value the mean of the two).
    #[test]
    fn several_environments_add_a_mean_row() {
        let env = sample_env();
        let mut other = env.results();
        other.env = "copy";
        let all = tables(&[env.results(), other]).unwrap();
        let t = &all[0];
        assert_eq!(t.rows.len(), 18);
        assert_eq!(t.rows[12][0], Cell::Text(MEAN_ROW.into()));
        let wind = column(t, "Wind (m)");
        assert_eq!(stat_of(&t.rows[12][wind]).mean, stat_of(&t.rows[0][wind]).mean);
        assert_eq!(stat_of(&t.rows[12][wind]).sd, None);
        let paths = &all[2];
        let hits = column(paths, "collided, Wind");
        let single = match &paths.rows[0][hits] {
            Cell::Text(t) => t.split('/').map(|x| x.parse::<u32>().unwrap()).collect::<Vec<_>>(),
            _ => panic!(),
        };
        assert_eq!(paths.rows[4][hits], Cell::Text(format!("{}/{}", 2 * single[0], 2 * single[1])));
    }
}
