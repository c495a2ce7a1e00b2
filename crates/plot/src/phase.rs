//! The phase-diagram figure of `granular phase`: one panel per observation
//! window, log–log axes X = ρ L a^{d−1} against 1 − r, the grid points
//! coloured by phase (size by confidence), the fitted boundaries with their
//! bootstrap bands, the paper's slopes −2 and −1 and the linear-stability
//! line of the shear mode.

use crate::{write_drawing, Drawing, PlotError};
use granular_similarity::logistic::PowerLawBoundary;
use granular_studies::phase::{critical_control, Boundaries, Grid, Phase, PointSummary};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

type PlotResult = Result<(), Box<dyn std::error::Error>>;

const GAS: RGBColor = RGBColor(30, 100, 210);
const CLUSTER: RGBColor = RGBColor(230, 140, 0);
const COLLAPSE: RGBColor = RGBColor(200, 20, 30);
const LINE_GC: RGBColor = RGBColor(0, 140, 60);
const LINE_CC: RGBColor = RGBColor(130, 40, 170);

/// Draws the figure to `path` (PNG or SVG by extension), atomically.
pub fn write_phase_diagram(
    path: &Path,
    grid: &Grid,
    points: &[PointSummary],
    bounds: &[Boundaries],
) -> Result<(), PlotError> {
    write_drawing(
        path,
        &Diagram {
            grid,
            points,
            bounds,
        },
    )
}

/// The diagram as a [`Drawing`].
struct Diagram<'a> {
    grid: &'a Grid,
    points: &'a [PointSummary],
    bounds: &'a [Boundaries],
}

impl Drawing for Diagram<'_> {
    fn size(&self) -> (u32, u32) {
        let (rows, cols) = layout(self.grid.windows.len());
        (600 * cols + 40, 760 * rows)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> PlotResult
    where
        DB::ErrorType: 'static,
    {
        draw(root, self.grid, self.points, self.bounds)
    }
}

/// The series labels of `chart` at `pos`, on a white box.
fn legend<'a, DB: DrawingBackend + 'a, X: Ranged, Y: Ranged>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    pos: SeriesLabelPosition,
) -> PlotResult
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()?;
    Ok(())
}

/// The values 1, 2 and 5 × 10^k in [lo, hi] (the labelled ticks of a log
/// axis that spans less than a few decades).
fn nice_log_points(lo: f64, hi: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut p = 10f64.powf(lo.log10().floor());
    while p <= hi {
        for m in [1.0, 2.0, 5.0] {
            let v = m * p;
            if v >= lo && v <= hi {
                out.push(v);
            }
        }
        p *= 10.0;
    }
    out
}

/// Rows × columns of the panels: at most 4 per row.
/// The setting of a sweep for the figure titles: "d = 2, η = 0.1", with
/// ", TC on, t_c = 1e-5" when the TC model is on.
fn setting(grid: &Grid) -> String {
    let base = format!("d = {}, η = {}", grid.dim, grid.packing_fraction);
    if grid.tc > 0.0 {
        format!("{base}, TC on, t_c = {:e}", grid.tc)
    } else {
        base
    }
}

fn layout(windows: usize) -> (u32, u32) {
    let n = windows.max(1) as u32;
    let cols = n.min(4);
    (n.div_ceil(cols), cols)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    grid: &Grid,
    points: &[PointSummary],
    bounds: &[Boundaries],
) -> PlotResult
where
    DB::ErrorType: 'static,
{
    // the figure text is set in the embedded font (always available)
    let text = true;
    root.fill(&WHITE)?;
    let inel: Vec<&PointSummary> = points.iter().filter(|p| p.restitution < 1.0).collect();
    let xs: Vec<f64> = inel.iter().map(|p| p.control).collect();
    let ys: Vec<f64> = inel.iter().map(|p| 1.0 - p.restitution).collect();
    if xs.is_empty() {
        return Ok(());
    }
    let (xlo, xhi) = (
        xs.iter().cloned().fold(f64::INFINITY, f64::min) / 1.4,
        xs.iter().cloned().fold(0.0, f64::max) * 1.4,
    );
    // room below the data for the legend
    let (ylo, yhi) = (
        ys.iter().cloned().fold(f64::INFINITY, f64::min) / 12.0,
        (ys.iter().cloned().fold(0.0, f64::max) * 1.5).min(1.0),
    );
    let data_lo = ys.iter().cloned().fold(f64::INFINITY, f64::min) / 1.5;
    let (rows, cols) = layout(grid.windows.len());
    let panels = root.split_evenly((rows as usize, cols as usize));
    for (k, area) in panels.iter().enumerate().take(grid.windows.len()) {
        let w = grid.windows[k];
        let mut cb = ChartBuilder::on(area);
        cb.margin(12);
        if text {
            // with TC on, the shorter tail leaves room for the model in a
            // 600-pixel panel
            let caption = if grid.tc > 0.0 {
                format!("{}: window τ = {w}", setting(grid))
            } else {
                format!("{}: window τ = {w} collisions per particle", setting(grid))
            };
            cb.caption(caption, ("sans-serif", 17))
                .x_label_area_size(45)
                .y_label_area_size(60);
        } else {
            cb.x_label_area_size(10).y_label_area_size(10);
        }
        let mut chart = cb.build_cartesian_2d(
            (xlo..xhi)
                .log_scale()
                .with_key_points(nice_log_points(xlo, xhi)),
            (ylo..yhi).log_scale(),
        )?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc("X = ρ L a^(d−1)")
                .y_desc("1 − r")
                .y_labels(16)
                .label_style(("sans-serif", 13))
                .x_label_formatter(&crate::chart::tick)
                .y_label_formatter(&|v| format!("{v}"));
        } else {
            mesh.disable_x_axis().disable_y_axis();
        }
        mesh.draw()?;
        let line = |c: f64, p: f64| -> Vec<(f64, f64)> {
            (0..=60)
                .map(|i| {
                    let x = xlo * (xhi / xlo).powf(i as f64 / 60.0);
                    (x, c * x.powf(p))
                })
                .filter(|&(_, y)| y >= data_lo && y <= yhi)
                .collect()
        };
        // linear stability of the shear mode: L = L_c(r)
        let lin: Vec<(f64, f64)> = (0..=60)
            .filter_map(|i| {
                let q = ylo * (yhi / ylo).powf(i as f64 / 60.0);
                critical_control(grid.dim, grid.packing_fraction, grid.radius, 1.0 - q)
                    .map(|x| (x, q))
            })
            .filter(|&(x, q)| x >= xlo && x <= xhi && q >= data_lo)
            .collect();
        let s = chart.draw_series(LineSeries::new(lin, BLACK.stroke_width(1)))?;
        if text {
            s.label("linear stability L = L_c(r) (shear mode)")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
        }
        let b = bounds.iter().find(|b| b.window == w);
        let mut draw_fit =
            |fit: &Option<PowerLawBoundary>, col: RGBColor, paper: f64, name: &str| -> PlotResult {
                let Some(f) = fit else { return Ok(()) };
                let sp_text = if f.exponent.stderr.is_finite() {
                    format!("{:.2}", f.exponent.stderr)
                } else {
                    "?".into()
                };
                let (p, c) = (f.exponent.value, f.prefactor.value);
                // band: the exponent ± 1σ about the boundary's value at the
                // geometric centre of the X range (the pivot of the bootstrap)
                let xc = (xlo * xhi).sqrt();
                let yc = c * xc.powf(p);
                let sp = if f.exponent.stderr.is_finite() {
                    f.exponent.stderr
                } else {
                    f64::INFINITY
                };
                // a band only where the exponent is determined (σ < |p|)
                if sp < p.abs() {
                    let upper: Vec<(f64, f64)> = line(yc / xc.powf(p + sp), p + sp);
                    let lower: Vec<(f64, f64)> = line(yc / xc.powf(p - sp), p - sp);
                    chart.draw_series(LineSeries::new(upper, col.mix(0.35).stroke_width(1)))?;
                    chart.draw_series(LineSeries::new(lower, col.mix(0.35).stroke_width(1)))?;
                }
                let s = chart.draw_series(LineSeries::new(line(c, p), col.stroke_width(3)))?;
                if text {
                    s.label(format!("{name}: exponent {p:.2} ± {sp_text}"))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(3))
                        });
                }
                // the paper's slope through the same pivot
                let s = chart.draw_series(DashedLineSeries::new(
                    line(yc / xc.powf(paper), paper),
                    6,
                    4,
                    col.mix(0.8).stroke_width(2),
                ))?;
                if text {
                    s.label(format!("paper: slope {paper}"))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], col.mix(0.8))
                        });
                }
                Ok(())
            };
        if let Some(b) = b {
            draw_fit(&b.gas_cluster, LINE_GC, -2.0, "gas–cluster")?;
            draw_fit(&b.cluster_collapse, LINE_CC, -1.0, "cluster–collapse")?;
        }
        for (phase, col, name) in [
            (Phase::Gas, GAS, "gas"),
            (Phase::Cluster, CLUSTER, "cluster"),
            (Phase::Collapse, COLLAPSE, "collapse"),
        ] {
            let pts: Vec<&&PointSummary> = inel
                .iter()
                .filter(|p| p.window == w && p.phase == phase)
                .collect();
            let s = chart.draw_series(pts.iter().map(|p| {
                let r = (3.0 + 5.0 * p.confidence).round() as i32;
                Circle::new((p.control, 1.0 - p.restitution), r, col.filled())
            }))?;
            if text {
                s.label(name)
                    .legend(move |(x, y)| Circle::new((x + 9, y), 5, col.filled()));
            }
        }
        if text {
            legend(&mut chart, SeriesLabelPosition::LowerLeft)?;
        }
    }
    root.present()?;
    Ok(())
}

/// Draws the boundary exponents against the observation time to `path`
/// (PNG or SVG by extension), atomically: left, p(τ) with total error
/// bars on a log τ axis, the extrapolated p∞ (band: its total error) and
/// the paper's −2 and −1; right, the same against 1/τ with the fitted
/// lines p∞ + b/τ down to 1/τ = 0.
pub fn write_exponents_vs_time(
    path: &Path,
    grid: &Grid,
    bounds: &[Boundaries],
) -> Result<(), PlotError> {
    write_drawing(path, &Exponents { grid, bounds })
}

struct Exponents<'a> {
    grid: &'a Grid,
    bounds: &'a [Boundaries],
}

impl Drawing for Exponents<'_> {
    fn size(&self) -> (u32, u32) {
        (1300, 620)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> PlotResult
    where
        DB::ErrorType: 'static,
    {
        draw_exponents(root, self.grid, self.bounds)
    }
}

fn draw_exponents<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    grid: &Grid,
    bounds: &[Boundaries],
) -> PlotResult
where
    DB::ErrorType: 'static,
{
    use granular_studies::phase::report::{long_time, window_exponents};
    root.fill(&WHITE)?;
    let series = [
        (true, LINE_GC, "gas–cluster", -2.0),
        (false, LINE_CC, "cluster–collapse", -1.0),
    ];
    let data: Vec<_> = series
        .iter()
        .map(|&(gc, col, name, paper)| {
            (
                window_exponents(bounds, gc),
                long_time(bounds, gc),
                col,
                name,
                paper,
            )
        })
        .collect();
    let all: Vec<f64> = data
        .iter()
        .flat_map(|(w, l, _, _, p)| {
            let mut v: Vec<f64> = w
                .iter()
                .flat_map(|e| [e.value - e.error, e.value + e.error])
                .collect();
            if l.value.is_finite() && l.total_err().is_finite() {
                v.extend([l.value - l.total_err(), l.value + l.total_err()]);
            }
            v.push(*p);
            v
        })
        .filter(|x| x.is_finite())
        .collect();
    let (ylo, yhi) = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    // room below the data for the legends
    let (ylo, yhi) = ((ylo - 0.2).max(-6.0), (yhi + 0.2).min(1.0));
    let ylo = ylo - 0.55 * (yhi - ylo);
    let taus: Vec<f64> = grid.windows.clone();
    let (tlo, thi) = (
        taus.first().copied().unwrap_or(1.0) / 1.5,
        taus.last().copied().unwrap_or(10.0) * 1.5,
    );
    let panels = root.split_evenly((1, 2));
    // left: against τ
    let mut chart = ChartBuilder::on(&panels[0])
        .margin(14)
        .caption(
            if grid.tc > 0.0 {
                format!("boundary exponents p against τ ({})", setting(grid))
            } else {
                format!(
                    "boundary exponents p against the observation time ({})",
                    setting(grid)
                )
            },
            ("sans-serif", 17),
        )
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(
            (tlo..thi)
                .log_scale()
                .with_key_points(nice_log_points(tlo, thi)),
            ylo..yhi,
        )?;
    chart
        .configure_mesh()
        .x_desc("window τ (collisions per particle)")
        .y_desc("exponent p of 1 − r = C X^p")
        .label_style(("sans-serif", 13))
        .x_label_formatter(&crate::chart::tick)
        .draw()?;
    for (w, l, col, name, paper) in &data {
        let col = *col;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(tlo, *paper), (thi, *paper)],
                6,
                4,
                col.mix(0.6).stroke_width(1),
            ))?
            .label(format!("paper {name}: {paper}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.mix(0.6)));
        if l.value.is_finite() && l.total_err().is_finite() {
            let (a, b) = (l.value - l.total_err(), l.value + l.total_err());
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(tlo, a), (thi, b)],
                    col.mix(0.12).filled(),
                )))?
                .label(format!(
                    "{name}: τ → ∞ {:.2} ± {:.2} ({})",
                    l.value,
                    l.total_err(),
                    if l.converged {
                        "converged"
                    } else {
                        "not converged"
                    }
                ))
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 18, y + 5)], col.mix(0.3).filled())
                });
        }
        chart.draw_series(w.iter().map(|e| {
            ErrorBar::new_vertical(
                e.window,
                e.value - e.error,
                e.value,
                e.value + e.error,
                col.stroke_width(2),
                8,
            )
        }))?;
        chart
            .draw_series(
                w.iter()
                    .map(|e| Circle::new((e.window, e.value), 5, col.filled())),
            )?
            .label(format!("{name}: p(τ), total error"))
            .legend(move |(x, y)| Circle::new((x + 9, y), 5, col.filled()));
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    // right: against 1/τ, with the fitted lines
    let gmax = 1.0 / taus.first().copied().unwrap_or(1.0) * 1.1;
    let mut chart = ChartBuilder::on(&panels[1])
        .margin(14)
        .caption("extrapolation p(τ) = p∞ + b/τ", ("sans-serif", 17))
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..gmax, ylo..yhi)?;
    chart
        .configure_mesh()
        .x_desc("1/τ")
        .y_desc("exponent p")
        .label_style(("sans-serif", 13))
        .draw()?;
    for (w, l, col, name, _) in &data {
        let col = *col;
        chart.draw_series(w.iter().map(|e| {
            ErrorBar::new_vertical(
                1.0 / e.window,
                e.value - e.error,
                e.value,
                e.value + e.error,
                col.stroke_width(2),
                8,
            )
        }))?;
        chart.draw_series(
            w.iter()
                .map(|e| Circle::new((1.0 / e.window, e.value), 5, col.filled())),
        )?;
        if l.slope.is_finite() {
            let g1 = l.windows.first().map_or(gmax, |t| 1.0 / t);
            chart
                .draw_series(LineSeries::new(
                    vec![(0.0, l.value), (g1, l.value + l.slope * g1)],
                    col.stroke_width(2),
                ))?
                .label(format!(
                    "{name}: p∞ = {:.2} ± {:.2} (stat) ± {:.2} (sys)",
                    l.value, l.stat_err, l.sys_err
                ))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2))
                });
            chart.draw_series(std::iter::once(ErrorBar::new_vertical(
                0.0,
                l.value - l.total_err(),
                l.value,
                l.value + l.total_err(),
                BLACK.stroke_width(2),
                10,
            )))?;
        }
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use granular_studies::phase::report::SweepOptions;

    /// The titles of a TC-on sweep name the model and its t_c; TC off, the
    /// setting is as before.
    #[test]
    fn titles_say_whether_tc_is_on() {
        let off = SweepOptions::DEFAULT.grid().unwrap();
        assert_eq!(setting(&off), "d = 2, η = 0.1");
        let on = SweepOptions {
            tc: 1e-5,
            ..SweepOptions::DEFAULT
        }
        .grid()
        .unwrap();
        assert_eq!(setting(&on), "d = 2, η = 0.1, TC on, t_c = 1e-5");
    }
}
