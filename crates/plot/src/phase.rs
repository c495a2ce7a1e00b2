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
        let panels = self.grid.windows.len().max(1) as u32;
        (600 * panels + 40, 760)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> PlotResult
    where
        DB::ErrorType: 'static,
    {
        draw(root, self.grid, self.points, self.bounds)
    }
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
    let panels = root.split_evenly((1, grid.windows.len().max(1)));
    for (k, area) in panels.iter().enumerate() {
        let w = grid.windows[k];
        let mut cb = ChartBuilder::on(area);
        cb.margin(12);
        if text {
            cb.caption(
                format!(
                    "d = {}, η = {}: window τ = {w} collisions per particle",
                    grid.dim, grid.packing_fraction
                ),
                ("sans-serif", 17),
            )
            .x_label_area_size(45)
            .y_label_area_size(60);
        } else {
            cb.x_label_area_size(10).y_label_area_size(10);
        }
        let mut chart = cb.build_cartesian_2d((xlo..xhi).log_scale(), (ylo..yhi).log_scale())?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc("X = ρ L a^(d−1)")
                .y_desc("1 − r")
                .x_labels(12)
                .y_labels(16)
                .label_style(("sans-serif", 13))
                .x_label_formatter(&|v| format!("{v}"))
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
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()?;
        }
    }
    root.present()?;
    Ok(())
}
