//! Wind-induced penalty bars: one group per environment and metric, Base and WESPR side by side.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::PenaltyBar;
use super::style::{Entry, INK, Swatch, XY_LEFT, axes, font, frame, legend, planner_colour, plottable, tick_label, xy_chart};
use crate::plan::Planner;

/// The chart's title: one environment's, or the cross-environment one.
pub(super) fn title(env: Option<&str>) -> String {
    match env {
        Some(env) => format!("{env}: wind-induced penalty, fans on vs off (Δ/M_nowind)"),
        None => "Wind-induced penalty by environment, fans on vs off (Δ/M_nowind)".to_string(),
    }
}

/// The metric's long and short names; the short ones are used when a long one does not fit its group.
fn metric_labels(metric: &str) -> (&str, &str) {
    match metric {
        "max_dev_m" => ("max deviation", "max dev."),
        "p95_dev_m" => ("95th-percentile deviation", "p95 dev."),
        "frechet_m" => ("Fréchet distance", "Fréchet"),
        other => (other, other),
    }
}

/// Each bar's slot inside its group's unit interval on the x axis: the planners that have bars
/// share [0.14, 0.86] in table order, 0.02 apart.
fn slot(planner: Planner, present: &[Planner]) -> (f64, f64) {
    const SPAN: (f64, f64) = (0.14, 0.86);
    const GAP: f64 = 0.02;
    let n = present.len().max(1) as f64;
    let width = (SPAN.1 - SPAN.0 - GAP * (n - 1.0)) / n;
    let k = present.iter().position(|&p| p == planner).unwrap_or(0) as f64;
    let x0 = SPAN.0 + k * (width + GAP);
    (x0, x0 + width)
}

/// Draws the bars with [`plottable`] values; groups appear in the order of their first bar.
pub(super) fn draw_penalties<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str, bars: &[PenaltyBar]) -> DrawResult<(), DB> {
    let frame = frame(root, title)?;
    let bars: Vec<&PenaltyBar> = bars.iter().filter(|b| plottable(b.percent)).collect();
    if bars.is_empty() {
        let (w, h) = frame.body.dim_in_pixel();
        let centre = Pos::new(HPos::Center, VPos::Center);
        return frame.body.draw_text("no paired fans-on / fans-off trials to compare", &font(24.0).pos(centre), (w as i32 / 2, h as i32 / 2));
    }
    let present: Vec<Planner> = Planner::ALL.into_iter().filter(|p| bars.iter().any(|b| b.planner == *p)).collect();
    let mut groups: Vec<(&str, &str)> = Vec::new();
    for b in &bars {
        if !groups.contains(&(b.env.as_str(), b.metric.as_str())) {
            groups.push((&b.env, &b.metric));
        }
    }
    let several_envs = groups.iter().any(|g| g.0 != groups[0].0);
    let interval = |b: &PenaltyBar| b.ci95.filter(|&(lo, hi)| plottable(lo) && plottable(hi));
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for b in &bars {
        for v in [Some(b.percent), interval(b).map(|c| c.0), interval(b).map(|c| c.1)].into_iter().flatten() {
            (lo, hi) = (lo.min(v), hi.max(v));
        }
    }
    let pad = 0.08 * (hi - lo).max(1.0);
    let (lo, hi) = (lo - pad, hi + pad);
    let n = groups.len() as f64;
    let mut chart = xy_chart(&frame.body, if several_envs { 64 } else { 40 }, 0.0..n, lo..hi)?;
    let ticks = |v: &f64| tick_label(*v, hi - lo);
    axes(&mut chart.configure_mesh()).disable_x_mesh().x_labels(0).y_label_formatter(&ticks).y_desc("wind-induced penalty (%)").draw()?;
    let plot = chart.plotting_area();
    for b in &bars {
        let Some(g) = groups.iter().position(|&g| g == (b.env.as_str(), b.metric.as_str())) else { continue };
        let (x0, x1) = slot(b.planner, &present);
        let (x0, x1) = (g as f64 + x0, g as f64 + x1);
        plot.draw(&Rectangle::new([(x0, b.percent), (x1, 0.0)], planner_colour(b.planner).filled()))?;
        let xm = (x0 + x1) / 2.0;
        if let Some((c0, c1)) = interval(b) {
            let cap = 0.06;
            for segment in [[(xm, c0), (xm, c1)], [(xm - cap, c0), (xm + cap, c0)], [(xm - cap, c1), (xm + cap, c1)]] {
                plot.draw(&PathElement::new(segment.to_vec(), INK.stroke_width(2)))?;
            }
        }
        // The value just beyond the bar's end (or its interval's), outside the bar.
        let (end, anchor, nudge) = match interval(b) {
            Some((_, c1)) if b.percent >= 0.0 => (c1.max(b.percent), VPos::Bottom, -4),
            Some((c0, _)) => (c0.min(b.percent), VPos::Top, 4),
            None if b.percent >= 0.0 => (b.percent, VPos::Bottom, -4),
            None => (b.percent, VPos::Top, 4),
        };
        let style = font(15.0).pos(Pos::new(HPos::Center, anchor));
        plot.draw(&(EmptyElement::at((xm, end)) + Text::new(format!("{:+.1} %", b.percent), (0, nudge), style)))?;
    }
    plot.draw(&PathElement::new(vec![(0.0, 0.0), (n, 0.0)], INK.stroke_width(2)))?;
    // Group labels under the axis, in screen pixels: data coordinates would be clamped to the plot.
    let (xs, ys) = plot.get_pixel_range();
    let screen = root.use_screen_coord();
    let below = font(17.0).pos(Pos::new(HPos::Center, VPos::Top));
    let group_w = xs.len() as f64 / n;
    let mut long_fits = true;
    for (_, metric) in &groups {
        long_fits &= screen.estimate_text_size(metric_labels(metric).0, &below)?.0 as f64 <= group_w - 8.0;
    }
    for (g, (_, metric)) in groups.iter().enumerate() {
        let (px, _) = plot.map_coordinate(&(g as f64 + 0.5, lo));
        let (long, short) = metric_labels(metric);
        screen.draw_text(if long_fits { long } else { short }, &below, (px, ys.end + 10))?;
    }
    if several_envs {
        // One name under each run of an environment's groups, runs separated by a rule.
        let mut start = 0;
        while start < groups.len() {
            let end = start + groups[start..].iter().take_while(|g| g.0 == groups[start].0).count();
            let (px, _) = plot.map_coordinate(&((start + end) as f64 / 2.0, lo));
            screen.draw_text(groups[start].0, &below, (px, ys.end + 34))?;
            if start > 0 {
                plot.draw(&PathElement::new(vec![(start as f64, lo), (start as f64, hi)], RGBColor(150, 150, 150).stroke_width(1)))?;
            }
            start = end;
        }
    }
    let mut entries: Vec<Entry> = present.into_iter().map(|p| Entry::new(Swatch::Fill(planner_colour(p)), p.label())).collect();
    if bars.iter().any(|b| interval(b).is_some()) {
        entries.push(Entry::new(Swatch::Line { colour: INK.to_rgba(), width: 2, cased: false }, "95 % t-interval"));
    }
    legend(&frame.legend, &entries, XY_LEFT)
}
