//! Charts of [`Figure`]s: curves, markers with error bars, an optional
//! residual panel, readable ticks on log axes, the legend below the plot so
//! that it never covers data (the validation report's figures, `cool
//! --plot`, `md --plot`, the tail survey's summaries).

use crate::figure::{Figure, Series};
use crate::{write_drawing, Drawing, PlotError, PlotResult};
use plotters::coord::combinators::LogCoord;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Writes `f` to `path` (PNG or SVG by extension), atomically.
pub fn write_figure(path: &Path, f: &Figure) -> Result<(), PlotError> {
    write_drawing(path, &Chart(f))
}

/// Series colours, in order.
const COLORS: [RGBColor; 7] = [
    RGBColor(0, 90, 200),
    RGBColor(220, 50, 32),
    RGBColor(0, 150, 70),
    RGBColor(120, 60, 170),
    RGBColor(230, 140, 0),
    RGBColor(90, 90, 90),
    RGBColor(0, 170, 190),
];

/// Text of a figure: the combining tilde of f̃ has no glyph of its own in
/// the plotting library's text layout, so figures write the reduced
/// distribution as F (their captions say so).
fn text(s: &str) -> String {
    s.replace("f\u{303}", "F")
}

/// Axis tick text: plain for moderate magnitudes, else scientific (1e-5).
pub(crate) fn tick(v: &f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-2..1e4).contains(&a) {
        let e = a.log10().floor();
        let m = v / 10f64.powf(e);
        if (m.round() - m).abs() < 1e-9 {
            format!("{:.0}e{}", m, e)
        } else {
            format!("{:.1}e{}", m, e)
        }
    } else {
        format!("{}", (v * 1e6).round() / 1e6)
    }
}

/// About six "nice" ticks (1, 2, 2.5, 5 × 10^k steps) on [lo, hi].
pub(crate) fn linear_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).abs().max(1e-300);
    if !span.is_finite() {
        return Vec::new();
    }
    let raw = span / 6.0;
    let p = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            if v.abs() < 1e-12 * step {
                0.0
            } else {
                v
            }
        })
        .collect()
}

/// Ticks of a logarithmic axis on [lo, hi] (lo > 0): powers of ten when the
/// range spans several decades (every second or more for many), 1-2-5 steps
/// over one or two, every integer mantissa (or linear ticks) below that, so
/// that a narrow range still gets at least three labels.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi.is_finite()) {
        return Vec::new();
    }
    let decades = (hi / lo).log10();
    // (f64 spans 10^±324: a range read from a file cannot ask for more)
    let k0 = (lo.log10().floor() as i32).max(-330);
    let k1 = (hi.log10().ceil() as i32).min(330);
    let with = |mantissas: &[f64]| -> Vec<f64> {
        (k0..=k1)
            .flat_map(|k| mantissas.iter().map(move |m| m * 10f64.powi(k)))
            .filter(|v| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9))
            .collect()
    };
    if decades > 3.0 {
        let every = ((decades / 8.0).ceil() as i32).max(1);
        return (k0..=k1)
            .filter(|k| k.rem_euclid(every) == 0)
            .map(|k| 10f64.powi(k))
            .filter(|v| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9))
            .collect();
    }
    for m in [
        &[1.0][..],
        &[1.0, 2.0, 5.0][..],
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0][..],
    ] {
        let t = with(m);
        if t.len() >= 4 || (m.len() == 9 && t.len() >= 3) {
            return t;
        }
    }
    linear_ticks(lo, hi)
        .into_iter()
        .filter(|v| *v > 0.0)
        .collect()
}

/// True where a value can be drawn on an axis (positive on a log axis).
fn drawable(x: f64, log: bool) -> bool {
    x.is_finite() && (!log || x > 0.0)
}

/// The range of the values `v` on a log or linear axis, padded.
fn padded(v: &[f64], log: bool) -> (f64, f64) {
    let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    // (kept finite and, on a log axis, positive: values near f64's limits
    // would otherwise give an axis from 0 or to ∞, whose ticks never end)
    if log {
        let f = (hi / lo).powf(0.04).clamp(1.05, 1e10);
        ((lo / f).max(f64::MIN_POSITIVE), (hi * f).min(f64::MAX))
    } else {
        let pad = 0.05 * (hi - lo).max(1e-12 * hi.abs().max(1e-300));
        let pad = pad.min(f64::MAX / 4.0);
        ((lo - pad).max(-f64::MAX), (hi + pad).min(f64::MAX))
    }
}

/// The data ranges of a figure: from the data series (reference curves
/// excluded, unless there is nothing else), error bars included.
fn ranges(series: &[Series], log_x: bool, log_y: bool) -> Option<((f64, f64), (f64, f64))> {
    let data: Vec<&Series> = if series.iter().any(|s| !s.reference) {
        series.iter().filter(|s| !s.reference).collect()
    } else {
        series.iter().collect()
    };
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for s in data {
        for (k, &(x, y)) in s.points.iter().enumerate() {
            if !(drawable(x, log_x) && drawable(y, log_y)) {
                continue;
            }
            xs.push(x);
            ys.push(y);
            let e = s.y_err.as_ref().and_then(|e| e.get(k)).copied();
            if let Some(e) = e.filter(|e| e.is_finite() && *e > 0.0) {
                for v in [y - e, y + e] {
                    // a lower bar below zero on a log axis is drawn cut off
                    if drawable(v, log_y) && (!log_y || v > 0.05 * y) {
                        ys.push(v);
                    }
                }
            }
        }
    }
    if xs.is_empty() {
        return None;
    }
    Some((padded(&xs, log_x), padded(&ys, log_y)))
}

/// A figure as a drawing.
struct Chart<'a>(&'a Figure);

/// Height of one legend row in pixels.
const LEGEND_ROW: u32 = 24;

impl Chart<'_> {
    /// Legend layout: (columns, rows).
    fn legend_grid(&self) -> (usize, usize) {
        let n = self.0.series.len();
        let long = self
            .0
            .series
            .iter()
            .any(|s| text(&s.label).chars().count() > 52);
        let cols = if n > 1 && !long { 2 } else { 1 };
        (cols, n.div_ceil(cols))
    }
}

impl Drawing for Chart<'_> {
    fn size(&self) -> (u32, u32) {
        let (_, rows) = self.legend_grid();
        let residual = if self.0.residuals.is_empty() { 0 } else { 220 };
        (1000, 640 + residual + rows as u32 * LEGEND_ROW + 20)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> PlotResult<()>
    where
        DB::ErrorType: 'static,
    {
        let f = self.0;
        root.fill(&WHITE)?;
        let (cols, rows) = self.legend_grid();
        let (_, h) = root.dim_in_pixel();
        let (plots, legend) = root.split_vertically(h - rows as u32 * LEGEND_ROW - 20);
        let plots = plots.titled(&text(&f.title), ("sans-serif", 22))?;
        let Some(((x0, x1), (y0, y1))) = ranges(&f.series, f.log_x, f.log_y) else {
            return Err("no data".into());
        };
        let (main, lower) = if f.residuals.is_empty() {
            (plots, None)
        } else {
            let (_, ph) = plots.dim_in_pixel();
            let (a, b) = plots.split_vertically(ph - 230);
            (a, Some(b))
        };
        let xa = || Axis::new(x0, x1, f.log_x);
        panel(
            &main,
            xa(),
            Axis::new(y0, y1, f.log_y),
            &f.series,
            (&text(&f.x_label), &text(&f.y_label)),
            false,
            f.log_x,
        )?;
        if let Some(lower) = lower {
            let (_, (r0, r1)) =
                ranges(&f.residuals, f.log_x, false).unwrap_or(((x0, x1), (-1.0, 1.0)));
            panel(
                &lower,
                xa(),
                Axis::new(r0.min(0.0), r1.max(0.0), false),
                &f.residuals,
                (&text(&f.x_label), &text(&f.residual_label)),
                true,
                f.log_x,
            )?;
        }
        draw_legend(&legend, &f.series, cols)?;
        Ok(())
    }
}

/// A linear or logarithmic axis.
enum Scale {
    Lin(RangedCoordf64),
    Log(LogCoord<f64>),
}

/// An axis whose ticks are chosen here ([`linear_ticks`], [`log_ticks`]):
/// the plotting library labels a log axis at powers of ten only, which
/// leaves a narrow range with a single label.
struct Axis {
    scale: Scale,
    ticks: Vec<f64>,
}

impl Axis {
    fn new(lo: f64, hi: f64, log: bool) -> Self {
        if log {
            Self {
                scale: Scale::Log((lo..hi).log_scale().into()),
                ticks: log_ticks(lo, hi),
            }
        } else {
            Self {
                scale: Scale::Lin((lo..hi).into()),
                ticks: linear_ticks(lo, hi),
            }
        }
    }
}

impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        match &self.scale {
            Scale::Lin(r) => r.map(v, limit),
            Scale::Log(r) => r.map(v, limit),
        }
    }
    fn key_points<H: KeyPointHint>(&self, _: H) -> Vec<f64> {
        self.ticks.clone()
    }
    fn range(&self) -> std::ops::Range<f64> {
        match &self.scale {
            Scale::Lin(r) => r.range(),
            Scale::Log(r) => r.range(),
        }
    }
}

/// One panel: the mesh with the axis labels, a zero line (residuals), the
/// series.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x: Axis,
    y: Axis,
    series: &[Series],
    (x_label, y_label): (&str, &str),
    zero: bool,
    log_x: bool,
) -> PlotResult<()>
where
    DB::ErrorType: 'static,
{
    let (x0, x1) = {
        let r = x.range();
        (r.start, r.end)
    };
    let linear_y = matches!(y.scale, Scale::Lin(_));
    let mut b = ChartBuilder::on(area);
    b.margin(12).x_label_area_size(45).y_label_area_size(80);
    let mut chart = b.build_cartesian_2d(x, y)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
    if zero {
        chart.draw_series(LineSeries::new(vec![(x0, 0.0), (x1, 0.0)], BLACK))?;
    }
    for (k, s) in series.iter().enumerate() {
        draw_series(&mut chart, s, COLORS[k % COLORS.len()], log_x, linear_y)?;
    }
    Ok(())
}

/// One series on a chart: a line, or markers with their error bars (a bar
/// that would reach zero on a log axis is cut at the bottom of the panel).
fn draw_series<DB>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<Axis, Axis>>,
    s: &Series,
    col: RGBColor,
    log_x: bool,
    linear_y: bool,
) -> PlotResult<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let ok = |x: f64, y: f64| drawable(x, log_x) && drawable(y, !linear_y);
    let data: Vec<(usize, (f64, f64))> = s
        .points
        .iter()
        .copied()
        .enumerate()
        .filter(|(_, p)| ok(p.0, p.1))
        .collect();
    if s.line {
        let style = if s.reference {
            col.stroke_width(2)
        } else {
            col.stroke_width(3)
        };
        let (xr, yr) = {
            let a = chart.plotting_area();
            (a.get_x_range(), a.get_y_range())
        };
        let pts: Vec<(f64, f64)> = data.into_iter().map(|(_, p)| p).collect();
        for run in clip_line(
            &pts,
            (xr.start, xr.end),
            (yr.start, yr.end),
            log_x,
            !linear_y,
        ) {
            chart.draw_series(LineSeries::new(run, style))?;
        }
        return Ok(());
    }
    if let Some(err) = &s.y_err {
        let (ylo, _) = {
            let r = chart.plotting_area().get_y_range();
            (r.start, r.end)
        };
        chart.draw_series(data.iter().filter_map(|&(k, (x, y))| {
            let e = *err.get(k)?;
            if !(e.is_finite() && e > 0.0) {
                return None;
            }
            let lo = if linear_y { y - e } else { (y - e).max(ylo) };
            Some(ErrorBar::new_vertical(
                x,
                lo,
                y,
                y + e,
                col.mix(0.6).stroke_width(1),
                6,
            ))
        }))?;
    }
    chart.draw_series(data.iter().map(|&(_, p)| Circle::new(p, 3, col.filled())))?;
    Ok(())
}

/// The parts of the polyline `pts` inside the box `x` × `y`, each ending
/// exactly on the box where the line leaves it (interpolated in the axis
/// coordinates, logarithmic where the axis is): a curve that runs out of the
/// panel stops at its edge instead of being pressed onto it.
fn clip_line(
    pts: &[(f64, f64)],
    x: (f64, f64),
    y: (f64, f64),
    log_x: bool,
    log_y: bool,
) -> Vec<Vec<(f64, f64)>> {
    let fx = |v: f64| if log_x { v.ln() } else { v };
    let fy = |v: f64| if log_y { v.ln() } else { v };
    let gx = |v: f64| if log_x { v.exp() } else { v };
    let gy = |v: f64| if log_y { v.exp() } else { v };
    let (x0, x1, y0, y1) = (fx(x.0), fx(x.1), fy(y.0), fy(y.1));
    let inside = |(a, b): (f64, f64)| a >= x0 && a <= x1 && b >= y0 && b <= y1;
    // the point where the segment p → q (p inside, q outside) leaves the box
    let exit = |p: (f64, f64), q: (f64, f64)| -> (f64, f64) {
        let mut t: f64 = 1.0;
        for (pv, qv, lo, hi) in [(p.0, q.0, x0, x1), (p.1, q.1, y0, y1)] {
            if qv < lo {
                t = t.min((lo - pv) / (qv - pv));
            } else if qv > hi {
                t = t.min((hi - pv) / (qv - pv));
            }
        }
        (p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1))
    };
    let mut runs = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let t: Vec<(f64, f64)> = pts.iter().map(|&(a, b)| (fx(a), fy(b))).collect();
    for k in 0..t.len() {
        let p = t[k];
        if inside(p) {
            if cur.is_empty() && k > 0 && !inside(t[k - 1]) {
                cur.push(exit(p, t[k - 1]));
            }
            cur.push(p);
        } else if !cur.is_empty() {
            cur.push(exit(t[k - 1], p));
            runs.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    runs.into_iter()
        .map(|r| r.into_iter().map(|(a, b)| (gx(a), gy(b))).collect())
        .collect()
}

/// The legend in its own area below the plots, in `cols` columns.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[Series],
    cols: usize,
) -> PlotResult<()>
where
    DB::ErrorType: 'static,
{
    let (w, _) = area.dim_in_pixel();
    let col_w = (w as i32 - 120) / cols as i32;
    let style = ("sans-serif", 16).into_font().color(&BLACK);
    for (k, s) in series.iter().enumerate() {
        let (c, r) = (k % cols, k / cols);
        let x = 100 + c as i32 * col_w;
        let y = 8 + r as i32 * LEGEND_ROW as i32 + LEGEND_ROW as i32 / 2;
        let col = COLORS[k % COLORS.len()];
        if s.line {
            area.draw(&PathElement::new(
                vec![(x, y), (x + 30, y)],
                col.stroke_width(if s.reference { 2 } else { 3 }),
            ))?;
        } else {
            area.draw(&Circle::new((x + 15, y), 4, col.filled()))?;
            if s.y_err.is_some() {
                area.draw(&PathElement::new(
                    vec![(x + 15, y - 8), (x + 15, y + 8)],
                    col,
                ))?;
            }
        }
        area.draw(&Text::new(text(&s.label), (x + 40, y - 9), style.clone()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_label_narrow_ranges() {
        // one decade or less: several labels, not just the power of ten
        let t = log_ticks(0.13, 1.3);
        assert!(t.len() >= 4, "{t:?}");
        assert!(t.contains(&0.2) && t.contains(&1.0), "{t:?}");
        let t = log_ticks(0.31, 0.9);
        assert!(
            t.len() >= 3 && t.iter().all(|v| (0.31..=0.9).contains(v)),
            "{t:?}"
        );
        // many decades: powers of ten only
        let t = log_ticks(1e-14, 2.0);
        assert!(t
            .iter()
            .all(|v| (v.log10() - v.log10().round()).abs() < 1e-9));
        assert!((4..=9).contains(&t.len()), "{t:?}");
    }

    #[test]
    fn linear_ticks_are_round() {
        assert_eq!(linear_ticks(0.0, 10.0), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let t = linear_ticks(-0.031, 0.012);
        assert!(t.contains(&0.0) && t.len() >= 3, "{t:?}");
    }

    /// Values near f64's limits (a report read from a file: issue 24's
    /// input fuzz put 1e308 into a log-scale figure, whose axis then ran
    /// from 0 to ∞ and took 22 s of ticks) give a finite axis at once.
    #[test]
    fn extreme_values_give_finite_axes() {
        let (lo, hi) = padded(&[1e-3, 1e308], true);
        assert!(lo > 0.0 && hi.is_finite(), "{lo} {hi}");
        assert!(log_ticks(lo, hi).len() <= 400);
        assert!(log_ticks(0.0, f64::INFINITY).is_empty());
        let (lo, hi) = padded(&[-1e308, 1e308], false);
        assert!(lo.is_finite() && hi.is_finite(), "{lo} {hi}");
        assert!(linear_ticks(lo, hi).len() <= 20);
    }

    #[test]
    fn lines_stop_at_the_panel_edge() {
        // a line leaving through the bottom of a log axis, and one crossing it
        let pts = [(1.0, 1.0), (2.0, 1e-2), (3.0, 1e-4), (4.0, 1e-6)];
        let runs = clip_line(&pts, (0.0, 5.0), (1e-3, 10.0), false, true);
        assert_eq!(runs.len(), 1);
        let last = *runs[0].last().unwrap();
        assert!(
            (last.1 / 1e-3 - 1.0).abs() < 1e-9 && (last.0 - 2.5).abs() < 1e-9,
            "{last:?}"
        );
        let runs = clip_line(
            &[(-1.0, 0.5), (1.0, 0.5)],
            (0.0, 2.0),
            (0.0, 1.0),
            false,
            false,
        );
        assert_eq!(runs, vec![vec![(0.0, 0.5), (1.0, 0.5)]]);
        assert!(clip_line(
            &[(5.0, 5.0), (6.0, 6.0)],
            (0.0, 1.0),
            (0.0, 1.0),
            false,
            false
        )
        .is_empty());
    }

    #[test]
    fn reference_curves_do_not_set_the_range() {
        let data = Series::points("data", vec![(1.0, 1.0), (10.0, 1e-8)]);
        let theory = Series::reference("theory", vec![(1.0, 1.0), (100.0, 1e-14)]);
        let ((x0, x1), (y0, _)) = ranges(&[data, theory], true, true).unwrap();
        assert!(x0 < 1.0 && x1 < 20.0 && y0 > 1e-9, "{x0} {x1} {y0}");
    }
}
