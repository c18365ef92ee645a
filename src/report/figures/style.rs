//! The look every figure shares: canvas, font, colours, the title + legend frame, markers and the
//! colour bar. Defined once so Base is the same orange and a start the same circle everywhere.

use std::ops::Range;

use plotters::chart::MeshStyle;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::plan::Planner;

/// Canvas of every figure: the 3 m × 1.8 m arena at about 330 px/m plus axes, legend and colour bar.
pub(super) const SIZE: (u32, u32) = (1200, 760);
pub(super) const TITLE_H: u32 = 44;
/// Two legend rows: the map figures list up to eight entries.
pub(super) const LEGEND_H: u32 = 60;

/// Okabe–Ito vermillion and blue: told apart with any colour vision, and neither is in viridis;
/// Base* in Okabe–Ito orange, Base's lighter kin; the compensated flights in its reddish purple
/// (Base) and bluish green (WESPR).
const BASE: RGBColor = RGBColor(213, 94, 0);
const BASE_STAR: RGBColor = RGBColor(230, 159, 0);
const WESPR: RGBColor = RGBColor(0, 114, 178);
const BASE_COMPENSATED: RGBColor = RGBColor(204, 121, 167);
const WESPR_COMPENSATED: RGBColor = RGBColor(0, 158, 115);
/// Obstacles at flight altitude; greys do not occur in viridis either.
pub(super) const OBSTACLE: RGBColor = RGBColor(96, 96, 96);
/// Cells the planner may not enter (the dilated obstacles and the arena margin).
pub(super) const BLOCKED: RGBColor = RGBColor(200, 200, 200);
pub(super) const INK: RGBColor = RGBColor(20, 20, 20);

pub(super) fn planner_colour(planner: Planner) -> RGBColor {
    match planner {
        Planner::Base => BASE,
        Planner::BaseStar => BASE_STAR,
        Planner::Wespr => WESPR,
        Planner::BaseCompensated => BASE_COMPENSATED,
        Planner::WesprCompensated => WESPR_COMPENSATED,
    }
}

/// Finite and below 1e12 in magnitude: plotters' tick arithmetic overflows on wider axes.
pub(super) fn plottable(v: f64) -> bool {
    v.is_finite() && v.abs() < 1e12
}

/// Viridis sampled at nine equal steps, interpolated linearly: perceptually ordered and readable
/// in grey scale, which a rainbow map is not.
const VIRIDIS: [(u8, u8, u8); 9] = [
    (0x44, 0x01, 0x54),
    (0x47, 0x2d, 0x7b),
    (0x3b, 0x52, 0x8b),
    (0x2c, 0x72, 0x8e),
    (0x21, 0x90, 0x8c),
    (0x27, 0xad, 0x81),
    (0x5d, 0xc8, 0x63),
    (0xaa, 0xdc, 0x32),
    (0xfd, 0xe7, 0x25),
];

/// Viridis at `t` in [0, 1] (clamped; NaN reads as 0): the figures' and the Rerun recording's maps.
pub(crate) fn viridis(t: f64) -> RGBColor {
    let x = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) } * (VIRIDIS.len() - 1) as f64;
    let k = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - k as f64;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    let lerp = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

/// A value → colour mapping for one colour map and its colour bar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Scale {
    pub lo: f64,
    pub hi: f64,
    /// Share of white mixed in, so tracks drawn over the map stand out (0 = full colour).
    pub fade: f64,
}

impl Scale {
    /// Spans the [`plottable`] values whose cell is not `masked`; `from_zero` pins the low end at 0 (speeds).
    /// A constant or empty field still gets a non-empty span so the bar has ticks.
    pub fn fit(values: &[f32], masked: impl Fn(usize) -> bool, from_zero: bool, fade: f64) -> Scale {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (k, &v) in values.iter().enumerate() {
            if plottable(v as f64) && !masked(k) {
                lo = lo.min(v as f64);
                hi = hi.max(v as f64);
            }
        }
        if from_zero || lo.is_infinite() {
            lo = lo.min(0.0);
        }
        if hi <= lo {
            hi = lo + 1.0;
        }
        Scale { lo, hi, fade }
    }

    pub fn colour(&self, v: f64) -> RGBColor {
        faded(viridis((v - self.lo) / (self.hi - self.lo)), self.fade)
    }
}

/// `colour` with a `fade` share of white mixed in: translucent-looking yet opaque, so overlapping
/// segments of one line do not darken into dots.
pub(super) fn faded(RGBColor(r, g, b): RGBColor, fade: f64) -> RGBColor {
    let mix = |c: u8| (c as f64 + (255.0 - c as f64) * fade).round() as u8;
    RGBColor(mix(r), mix(g), mix(b))
}

/// The one font (Ubuntu Light from `epaint_default_fonts`, registered as "sans-serif") at `size` px.
pub(super) fn font(size: f64) -> TextStyle<'static> {
    FontDesc::new(FontFamily::SansSerif, size, FontStyle::Normal).color(&INK)
}

/// Tick labels with as many decimals as a step of about a fifth of the span needs.
pub(super) fn tick_label(v: f64, span: f64) -> String {
    let step = (span / 5.0).abs();
    let decimals = if step > 0.0 && step.is_finite() { (1.0 - step.log10().floor()).clamp(0.0, 4.0) as usize } else { 1 };
    let text = format!("{v:.decimals$}");
    // "-0.0" reads as a different tick from "0.0".
    if text.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') { text.trim_start_matches('-').to_string() } else { text }
}

pub(super) type XyChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
pub(super) type Mesh<'a, 'b, DB> = MeshStyle<'a, 'b, RangedCoordf64, RangedCoordf64, DB>;

/// The one look of axes: 16 px tick labels, 19 px axis titles, a light grid (the maps disable it).
pub(super) fn axes<'m, 'a, 'b, DB: DrawingBackend>(mesh: &'m mut Mesh<'a, 'b, DB>) -> &'m mut Mesh<'a, 'b, DB> {
    mesh.bold_line_style(RGBColor(215, 215, 215))
        .light_line_style(RGBColor(240, 240, 240))
        .max_light_lines(2)
        .label_style(font(16.0))
        .axis_desc_style(font(19.0))
}

const XY_MARGIN: u32 = 12;
const XY_Y_LABEL_W: u32 = 86;
/// Where the plotting area of [`xy_chart`] starts, px from the left: the legend lines up with it.
pub(super) const XY_LEFT: i32 = (XY_MARGIN + XY_Y_LABEL_W) as i32;

/// A plain x–y chart filling `body`, with `x_label_h` px under it for tick labels and axis title.
pub(super) fn xy_chart<'a, DB: DrawingBackend>(
    body: &DrawingArea<DB, Shift>,
    x_label_h: u32,
    x: Range<f64>,
    y: Range<f64>,
) -> DrawResult<XyChart<'a, DB>, DB> {
    ChartBuilder::on(body)
        .margin_left(XY_MARGIN)
        .margin_right(3 * XY_MARGIN)
        .margin_top(8)
        .margin_bottom(8)
        .x_label_area_size(x_label_h)
        .y_label_area_size(XY_Y_LABEL_W)
        .build_cartesian_2d(x, y)
}

/// The areas under a figure's title: a legend strip and the body.
pub(super) struct Frame<DB: DrawingBackend> {
    pub legend: DrawingArea<DB, Shift>,
    pub body: DrawingArea<DB, Shift>,
}

/// Clears the canvas, writes the title and splits off the legend strip.
pub(super) fn frame<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, title: &str) -> DrawResult<Frame<DB>, DB> {
    root.fill(&WHITE)?;
    let (head, rest) = root.split_vertically(TITLE_H);
    let (w, _) = head.dim_in_pixel();
    head.draw_text(title, &font(26.0).pos(Pos::new(HPos::Center, VPos::Center)), (w as i32 / 2, TITLE_H as i32 / 2))?;
    let (legend, body) = rest.split_vertically(LEGEND_H);
    Ok(Frame { legend, body })
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Marker {
    Start,
    Goal,
    Collision,
}

/// Draws `marker` centred on pixel `at` of `area` (a screen- or shift-coordinate area): markers
/// keep their pixel size at any map scale, and the legend draws exactly the same shape.
pub(super) fn marker<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, (x, y): (i32, i32), marker: Marker) -> DrawResult<(), DB> {
    match marker {
        Marker::Start => {
            area.draw(&Circle::new((x, y), 8, WHITE.filled()))?;
            area.draw(&Circle::new((x, y), 8, INK.stroke_width(2)))
        }
        Marker::Goal => {
            area.draw(&Rectangle::new([(x - 7, y - 7), (x + 7, y + 7)], WHITE.filled()))?;
            area.draw(&Rectangle::new([(x - 7, y - 7), (x + 7, y + 7)], INK.stroke_width(2)))?;
            area.draw(&Circle::new((x, y), 2, INK.filled()))
        }
        Marker::Collision => {
            for (colour, width) in [(WHITE, 6), (INK, 3)] {
                area.draw(&PathElement::new(vec![(x - 7, y - 7), (x + 7, y + 7)], colour.stroke_width(width)))?;
                area.draw(&PathElement::new(vec![(x - 7, y + 7), (x + 7, y - 7)], colour.stroke_width(width)))?;
            }
            Ok(())
        }
    }
}

/// The two barbs and tip of an arrowhead at `tip` pointing along `dir` (any length), `len` long,
/// as a closed triangle; in data or pixel units alike.
pub(super) fn arrow_head(tip: (f64, f64), dir: (f64, f64), len: f64) -> Option<[(f64, f64); 3]> {
    let norm = dir.0.hypot(dir.1);
    if !(norm > 0.0 && norm.is_finite()) {
        return None;
    }
    let (ux, uy) = (dir.0 / norm, dir.1 / norm);
    let (bx, by) = (tip.0 - ux * len, tip.1 - uy * len);
    let half = 0.45 * len;
    Some([tip, (bx - uy * half, by + ux * half), (bx + uy * half, by - ux * half)])
}

/// What a legend entry shows left of its label.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Swatch {
    /// A line of `width` px; `cased` adds the white outline the map figures draw under paths.
    Line {
        colour: RGBAColor,
        width: u32,
        cased: bool,
    },
    Dashed(RGBColor),
    Fill(RGBColor),
    Outline(RGBColor),
    Marker(Marker),
    Arrow,
}

#[derive(Debug, Clone, PartialEq)]
pub(super) struct Entry {
    pub swatch: Swatch,
    pub label: String,
}

impl Entry {
    pub fn new(swatch: Swatch, label: impl Into<String>) -> Entry {
        Entry { swatch, label: label.into() }
    }
}

const SWATCH_W: i32 = 34;
const ROW_H: i32 = 26;

/// Lays the entries out left to right from `left` px, wrapping to a second row.
pub(super) fn legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, entries: &[Entry], left: i32) -> DrawResult<(), DB> {
    let style = font(17.0).pos(Pos::new(HPos::Left, VPos::Center));
    let (w, _) = area.dim_in_pixel();
    let (mut x, mut y) = (left, ROW_H / 2 + 3);
    for entry in entries {
        let (tw, _) = area.estimate_text_size(&entry.label, &style)?;
        let needed = SWATCH_W + 8 + tw as i32;
        if x > left && x + needed > w as i32 - 8 {
            (x, y) = (left, y + ROW_H);
        }
        swatch(area, (x, y), &entry.swatch)?;
        area.draw_text(&entry.label, &style, (x + SWATCH_W + 8, y))?;
        x += needed + 24;
    }
    Ok(())
}

fn swatch<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, (x, y): (i32, i32), swatch: &Swatch) -> DrawResult<(), DB> {
    let (x1, mid) = (x + SWATCH_W, x + SWATCH_W / 2);
    match swatch {
        Swatch::Line { colour, width, cased } => {
            if *cased {
                area.draw(&PathElement::new(vec![(x, y), (x1, y)], WHITE.stroke_width(width + 3)))?;
            }
            area.draw(&PathElement::new(vec![(x, y), (x1, y)], colour.stroke_width(*width)))
        }
        Swatch::Dashed(colour) => {
            for k in 0..3 {
                area.draw(&PathElement::new(vec![(x + 13 * k, y), (x + 13 * k + 8, y)], colour.stroke_width(2)))?;
            }
            Ok(())
        }
        Swatch::Fill(colour) => {
            area.draw(&Rectangle::new([(x + 4, y - 8), (x1 - 4, y + 8)], colour.filled()))?;
            area.draw(&Rectangle::new([(x + 4, y - 8), (x1 - 4, y + 8)], INK.stroke_width(1)))
        }
        Swatch::Outline(colour) => area.draw(&Rectangle::new([(x + 4, y - 8), (x1 - 4, y + 8)], colour.stroke_width(2))),
        Swatch::Marker(m) => marker(area, (mid, y), *m),
        Swatch::Arrow => {
            area.draw(&PathElement::new(vec![(x, y), (x1 - 8, y)], INK.stroke_width(3)))?;
            match arrow_head(((x1) as f64, y as f64), (1.0, 0.0), 12.0) {
                Some(head) => area.draw(&Polygon::new(head.map(|(a, b)| (a.round() as i32, b.round() as i32)).to_vec(), INK.filled())),
                None => Ok(()),
            }
        }
    }
}

/// A vertical colour bar for `scale` in `area`, its ends level with the map's plotting area
/// (`top` px from the area's top, `bottom` px from its bottom), ticks and `label` on the right.
pub(super) fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scale: &Scale,
    label: &str,
    (top, bottom): (u32, u32),
) -> DrawResult<(), DB> {
    const STEPS: usize = 128;
    let (w, _) = area.dim_in_pixel();
    let bar_w = 26;
    let mut chart = ChartBuilder::on(area)
        .margin_top(top)
        .margin_bottom(bottom)
        .margin_left(12)
        .right_y_label_area_size(w.saturating_sub(12 + bar_w))
        .build_cartesian_2d(0.0..1.0, scale.lo..scale.hi)?;
    let span = scale.hi - scale.lo;
    let step = span / STEPS as f64;
    chart.draw_series((0..STEPS).map(|k| {
        let v0 = scale.lo + k as f64 * step;
        Rectangle::new([(0.0, v0 + step), (1.0, v0)], scale.colour(v0 + step / 2.0).filled())
    }))?;
    chart.plotting_area().draw(&Rectangle::new([(0.0, scale.hi), (1.0, scale.lo)], INK.stroke_width(1)))?;
    let ticks = |v: &f64| tick_label(*v, span);
    axes(&mut chart.configure_mesh()).disable_mesh().disable_x_axis().y_labels(6).y_label_formatter(&ticks).draw()?;
    // Read bottom to top along the area's right edge; plotters' own right-hand axis label would
    // start at that edge and run off the canvas.
    let (_, h) = area.dim_in_pixel();
    let middle = (top + h.saturating_sub(top + bottom) / 2) as i32;
    let style = font(19.0).transform(FontTransform::Rotate270).pos(Pos::new(HPos::Center, VPos::Bottom));
    area.draw_text(label, &style, (w as i32 - 12, middle))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_runs_from_purple_to_yellow_and_scales_fade_to_white() {
        assert_eq!(viridis(0.0), RGBColor(0x44, 0x01, 0x54));
        assert_eq!(viridis(1.0), RGBColor(0xfd, 0xe7, 0x25));
        assert_eq!(viridis(0.5), RGBColor(0x21, 0x90, 0x8c));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        let scale = Scale::fit(&[1.0, 3.0, f32::NAN, 100.0], |k| k == 3, false, 1.0);
        assert_eq!((scale.lo, scale.hi), (1.0, 3.0));
        assert_eq!(scale.colour(2.0), RGBColor(255, 255, 255));
        assert_eq!(Scale::fit(&[2.0, 2.0], |_| false, true, 0.0), Scale { lo: 0.0, hi: 2.0, fade: 0.0 });
        assert_eq!(Scale::fit(&[f32::NAN], |_| false, false, 0.0), Scale { lo: 0.0, hi: 1.0, fade: 0.0 });
    }

    #[test]
    fn tick_labels_carry_the_step_precision() {
        assert_eq!(tick_label(0.25, 1.0), "0.25");
        assert_eq!(tick_label(-0.0001, 1.0), "0.00");
        assert_eq!(tick_label(40.0, 200.0), "40");
    }
}
