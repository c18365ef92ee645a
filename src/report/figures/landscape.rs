//! A sweep's objective landscape: one panel per varied parameter, each setting's objective
//! (mean over the sweep's base pipelines) against that parameter's value, the best ringed.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::style::{Entry, Swatch, XY_LEFT, axes, font, frame, legend, plottable, tick_label, xy_chart};

/// One panel: a parameter and each setting's (value, objective).
#[derive(Debug, Clone, PartialEq)]
pub struct LandscapePanel {
    pub parameter: String,
    /// Values spread over decades are drawn on a log axis.
    pub log: bool,
    /// For a parameter that is not a number: its values in order, placed at 0, 1, …
    pub categories: Vec<String>,
    pub points: Vec<(f64, f64)>,
    pub best: Option<(f64, f64)>,
}

const POINT: RGBColor = RGBColor(0, 114, 178);
const BEST: RGBColor = RGBColor(213, 94, 0);

pub(super) fn draw_landscape<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str, panels: &[LandscapePanel]) -> DrawResult<(), DB> {
    let frame = frame(root, title)?;
    legend(
        &frame.legend,
        &[Entry::new(Swatch::Fill(POINT), "a setting (mean over the base pipelines)"), Entry::new(Swatch::Fill(BEST), "the best")],
        XY_LEFT,
    )?;
    let points = || panels.iter().flat_map(|p| &p.points).filter(|(x, y)| plottable(*x) && plottable(*y));
    if panels.is_empty() || points().next().is_none() {
        let (w, h) = frame.body.dim_in_pixel();
        let centre = Pos::new(HPos::Center, VPos::Center);
        return frame.body.draw_text("no setting has an objective value", &font(24.0).pos(centre), (w as i32 / 2, h as i32 / 2));
    }
    let (lo, hi) = points().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, y)| (lo.min(*y), hi.max(*y)));
    let pad = if hi > lo { 0.08 * (hi - lo) } else { 0.5 * lo.abs().max(1.0) };
    let (y_lo, y_hi) = (lo - pad, hi + pad);
    let areas = frame.body.split_evenly((1, panels.len()));
    for (area, panel) in areas.iter().zip(panels) {
        let shown: Vec<(f64, f64)> =
            panel.points.iter().map(|&(x, y)| (if panel.log { x.log10() } else { x }, y)).filter(|(x, y)| plottable(*x) && plottable(*y)).collect();
        let (x_lo, x_hi) = shown.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (x, _)| (lo.min(*x), hi.max(*x)));
        let x_pad = if x_hi > x_lo { 0.06 * (x_hi - x_lo) } else { 0.5 };
        let (x_lo, x_hi) = if x_lo.is_finite() { (x_lo - x_pad, x_hi + x_pad) } else { (0.0, 1.0) };
        let mut chart = xy_chart(area, 50, x_lo..x_hi, y_lo..y_hi)?;
        let x_label = |v: &f64| {
            if !panel.categories.is_empty() {
                let k = v.round();
                return if (v - k).abs() < 1e-9 && k >= 0.0 { panel.categories.get(k as usize).cloned().unwrap_or_default() } else { String::new() };
            }
            if panel.log { tick_label(10f64.powf(*v), 10f64.powf(*v)) } else { tick_label(*v, x_hi - x_lo) }
        };
        let y_label = |v: &f64| tick_label(*v, y_hi - y_lo);
        let desc = if panel.log { format!("{} (log scale)", panel.parameter) } else { panel.parameter.clone() };
        let mut mesh = chart.configure_mesh();
        axes(&mut mesh).x_label_formatter(&x_label).y_label_formatter(&y_label).x_desc(desc).y_desc("objective (minimised)");
        if !panel.categories.is_empty() {
            mesh.x_labels(panel.categories.len().max(2));
        }
        mesh.draw()?;
        chart.draw_series(shown.iter().map(|&p| Circle::new(p, 6, POINT.filled())))?;
        if let Some((x, y)) = panel.best {
            let x = if panel.log { x.log10() } else { x };
            if plottable(x) && plottable(y) {
                chart.draw_series([Circle::new((x, y), 11, BEST.stroke_width(3)), Circle::new((x, y), 6, BEST.filled())])?;
            }
        }
    }
    Ok(())
}
