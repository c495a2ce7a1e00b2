//! Plots of the scaled distribution (plotters, PNG or SVG by extension).
//!
//! Text needs a TrueType font: `$GRANULAR_FONT` if set, else the first of a
//! few common system paths (DejaVu, Liberation, Noto, FreeFont). Without a
//! font (or with `GRANULAR_FONT=none`) the plot is drawn without any text
//! (axes, grid-free frames and curves only) and a note says so.

use crate::usage;
use granular_studies::cooling::Model;
use granular_studies::hcs::{HcsResult, HcsStudy};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/noto/NotoSans-Regular.ttf",
    "/usr/share/fonts/noto/NotoSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
    "/Library/Fonts/Arial.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Registers a TTF as "sans-serif" once; returns whether text can be drawn.
/// Shared by every command that draws (tail plots, validation figures).
pub(crate) fn font_available() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        let mut paths: Vec<String> = Vec::new();
        if let Ok(p) = std::env::var("GRANULAR_FONT") {
            if p == "none" {
                return false;
            }
            paths.push(p);
        }
        paths.extend(FONT_CANDIDATES.iter().map(|s| s.to_string()));
        for p in paths {
            if let Ok(bytes) = std::fs::read(&p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

#[derive(Clone, Copy, PartialEq)]
enum Format {
    Png,
    Svg,
}

fn format_of(path: &Path) -> Option<Format> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("png") => Some(Format::Png),
        Some("svg") => Some(Format::Svg),
        _ => None,
    }
}

/// Checks the `--plot` path up front: extension .png or .svg, writable directory.
pub fn check_path(path: &Path) -> anyhow::Result<()> {
    if format_of(path).is_none() {
        return Err(usage(format!(
            "invalid plot = {}: the file name must end in .png or .svg",
            path.display()
        )));
    }
    crate::output::check_writable("plot", path)
}

type PlotResult<T> = Result<T, Box<dyn std::error::Error>>;

/// Draws the two panels to `path` (written atomically). Returns a note if
/// the plot had to be drawn without text.
pub fn plot_tail(path: &Path, s: &HcsStudy, r: &HcsResult) -> anyhow::Result<Option<String>> {
    let fmt = format_of(path).ok_or_else(|| usage("--plot: extension must be .png or .svg"))?;
    let text = font_available();
    let size = (1400u32, 600u32);
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    match fmt {
        Fmt::Svg => {
            let mut buf = String::new();
            {
                let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
                draw(&root, s, r, text).map_err(|e| anyhow::anyhow!("plot: {e}"))?;
                root.present().map_err(|e| anyhow::anyhow!("plot: {e}"))?;
            }
            crate::output::write_atomic(path, buf.as_bytes())?;
        }
        Fmt::Png => {
            let tmp = tempfile::Builder::new()
                .prefix(".granular-plot-")
                .suffix(".png")
                .tempfile_in(dir)
                .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
            {
                let root = BitMapBackend::new(tmp.path(), size).into_drawing_area();
                draw(&root, s, r, text).map_err(|e| anyhow::anyhow!("plot: {e}"))?;
                root.present().map_err(|e| anyhow::anyhow!("plot: {e}"))?;
            }
            tmp.persist(path)
                .map_err(|e| anyhow::anyhow!("cannot write {}: {}", path.display(), e.error))?;
        }
    }
    Ok(if text {
        None
    } else {
        Some(
            "no TrueType font (none found, or GRANULAR_FONT=none; set GRANULAR_FONT=/path/to/font.ttf): the plot has no text"
                .into(),
        )
    })
}

use Format as Fmt;

/// ln Γ(d/2) for d = 2, 3.
fn ln_gamma_half_d(d: usize) -> f64 {
    if d == 2 {
        0.0
    } else {
        (std::f64::consts::PI.sqrt() / 2.0).ln()
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: &HcsStudy,
    r: &HcsResult,
    text: bool,
) -> PlotResult<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(size_half(root));
    let d = s.gas.dim();
    let df = d as f64;
    let lg = ln_gamma_half_d(d);
    let ln_dos = |z: f64| (df / 2.0 - 1.0) * z.ln() - lg;
    let rows: Vec<_> = r
        .phi
        .rows
        .iter()
        .filter(|p| p.count > 0 && p.phi > 0.0)
        .collect();
    if rows.is_empty() {
        return Ok(());
    }
    // ---------- left: ln φ vs √z
    let x_max = rows.last().map(|p| p.z.sqrt()).unwrap_or(1.0) * 1.02 + 0.1;
    let y_min_data = rows
        .iter()
        .map(|p| p.phi.ln())
        .fold(f64::INFINITY, f64::min);
    let y_max_data = rows
        .iter()
        .map(|p| p.phi.ln())
        .fold(f64::NEG_INFINITY, f64::max);
    let y_lo = y_min_data - 2.0;
    let y_hi = y_max_data + 1.0;
    let title = format!(
        "d = {d}, r = {}, {}{}: ln φ(z) vs √z",
        s.restitution,
        if s.model == Model::Maxwell {
            "Maxwell model"
        } else {
            "hard spheres"
        },
        if s.drive == granular_studies::hcs::HcsDrive::Scaled {
            ", scaled HCS"
        } else {
            ", white noise"
        }
    );
    let mut cb = ChartBuilder::on(&left);
    cb.margin(15);
    if text {
        cb.caption(&title, ("sans-serif", 20))
            .x_label_area_size(40)
            .y_label_area_size(55);
    } else {
        cb.x_label_area_size(10).y_label_area_size(10);
    }
    let mut chart = cb.build_cartesian_2d(0.0..x_max, y_lo..y_hi)?;
    if text {
        chart
            .configure_mesh()
            .x_desc("√z = c")
            .y_desc("ln φ")
            .label_style(("sans-serif", 14))
            .draw()?;
    } else {
        chart
            .configure_mesh()
            .x_labels(0)
            .y_labels(0)
            .disable_x_mesh()
            .disable_y_mesh()
            .draw()?;
    }
    let clip = |y: f64| y.max(y_lo).min(y_hi);
    // Maxwellian
    let n_pts = 400;
    let maxwell: Vec<(f64, f64)> = (1..=n_pts)
        .map(|k| {
            let u = x_max * k as f64 / n_pts as f64;
            let z = u * u;
            (u, ln_dos(z) - z)
        })
        .filter(|&(_, y)| y >= y_lo)
        .collect();
    let series = chart.draw_series(LineSeries::new(maxwell, BLACK.stroke_width(2)))?;
    if text {
        series
            .label("Maxwellian φ_M")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    }
    // data with error bars
    let blue = RGBColor(20, 80, 200);
    chart.draw_series(rows.iter().filter(|p| p.stderr > 0.0).map(|p| {
        let y = p.phi.ln();
        let e = (p.stderr / p.phi).min(5.0);
        ErrorBar::new_vertical(p.z.sqrt(), clip(y - e), y, clip(y + e), blue.mix(0.5), 3)
    }))?;
    let series = chart.draw_series(
        rows.iter()
            .map(|p| Circle::new((p.z.sqrt(), p.phi.ln()), 2, blue.filled())),
    )?;
    if text {
        series
            .label("DSMC φ(z) ± 1σ")
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, blue.filled()));
    }
    // fitted and predicted asymptotes
    if let Some(tf) = &r.tail {
        let c0 = tf.fit.intercept.value;
        let z0 = (0.5 * tf.fit.z_min).max(0.05);
        let z_end = rows.last().map(|p| p.z).unwrap_or(tf.fit.z_max);
        let line = |f: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> {
            (0..=n_pts)
                .map(|k| {
                    let u = z0.sqrt() + (z_end.sqrt() - z0.sqrt()) * k as f64 / n_pts as f64;
                    (u, f(u * u))
                })
                .filter(|&(_, y)| y >= y_lo && y <= y_hi)
                .collect()
        };
        let red = RGBColor(200, 30, 30);
        let green = RGBColor(20, 140, 40);
        let zm = tf.fit.z_max;
        if s.model == Model::Maxwell {
            let p = df + tf.exponent.value;
            let fitted = line(&|z: f64| c0 - p * 0.5 * z.ln() + ln_dos(z));
            let sr = chart.draw_series(LineSeries::new(fitted, red.stroke_width(2)))?;
            if text {
                sr.label(format!(
                    "fit f̃ ~ c^-(d+a), a = {:.3} ± {:.3}",
                    tf.exponent.value, tf.exponent.stderr
                ))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red));
            }
            let a_th = r.theory.tail_exponent;
            if a_th.is_finite() {
                let pt = df + a_th;
                // same value at the end of the fit window
                let c0t = c0 - p * 0.5 * zm.ln() + pt * 0.5 * zm.ln();
                let pred = line(&|z: f64| c0t - pt * 0.5 * z.ln() + ln_dos(z));
                let sr =
                    chart.draw_series(DashedLineSeries::new(pred, 8, 5, green.stroke_width(2)))?;
                if text {
                    sr.label(format!("exact IMM a = {a_th:.3}"))
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], green));
                }
            }
        } else {
            let white = s.drive != granular_studies::hcs::HcsDrive::Scaled;
            let b = tf.slope.value;
            let fitted = line(&|z: f64| c0 - b * z.sqrt() + ln_dos(z));
            let sr = chart.draw_series(LineSeries::new(fitted, red.stroke_width(2)))?;
            if text {
                sr.label(format!(
                    "fit ln f̃ = c0 − β√z, β = {:.3} ± {:.3}",
                    tf.slope.value, tf.slope.stderr
                ))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red));
            }
            let bt = r.theory.tail_slope;
            if bt.is_finite() {
                // theory through the fitted line at the end of the window
                let (pred, lab) = if white {
                    let c0t = c0 - b * zm.sqrt() + bt * zm.powf(0.75);
                    (
                        line(&|z: f64| c0t - bt * z.powf(0.75) + ln_dos(z)),
                        format!("theory ln f̃ ≈ c0 − β'c^(3/2), β' = {bt:.3}"),
                    )
                } else {
                    let c0t = c0 - b * zm.sqrt() + bt * zm.sqrt();
                    (
                        line(&|z: f64| c0t - bt * z.sqrt() + ln_dos(z)),
                        format!("theory β = dβ1/μ2 = {bt:.3}"),
                    )
                };
                let sr =
                    chart.draw_series(DashedLineSeries::new(pred, 8, 5, green.stroke_width(2)))?;
                if text {
                    sr.label(lab)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], green));
                }
            }
        }
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()?;
    }
    // ---------- right: ln(φ/φ_M) vs z
    let ratio: Vec<(f64, f64, f64)> = rows
        .iter()
        .filter(|p| p.ratio_to_maxwell.is_finite() && p.ratio_to_maxwell > 0.0)
        .map(|p| {
            (
                p.z,
                p.ratio_to_maxwell.ln(),
                (p.ratio_stderr / p.ratio_to_maxwell).min(5.0),
            )
        })
        .collect();
    if ratio.is_empty() {
        return Ok(());
    }
    let zx = ratio.last().map(|p| p.0).unwrap_or(1.0) * 1.02 + 0.1;
    let ylo = ratio.iter().map(|p| p.1).fold(0.0f64, f64::min) - 0.5;
    let yhi = ratio.iter().map(|p| p.1).fold(0.0f64, f64::max) + 0.5;
    let mut cb = ChartBuilder::on(&right);
    cb.margin(15);
    if text {
        cb.caption("ln[φ/φ_M] vs z", ("sans-serif", 20))
            .x_label_area_size(40)
            .y_label_area_size(55);
    } else {
        cb.x_label_area_size(10).y_label_area_size(10);
    }
    let mut chart = cb.build_cartesian_2d(0.0..zx, ylo..yhi)?;
    if text {
        chart
            .configure_mesh()
            .x_desc("z = E/T")
            .y_desc("ln(φ/φ_M)")
            .label_style(("sans-serif", 14))
            .draw()?;
    } else {
        chart
            .configure_mesh()
            .x_labels(0)
            .y_labels(0)
            .disable_x_mesh()
            .disable_y_mesh()
            .draw()?;
    }
    chart.draw_series(LineSeries::new(vec![(0.0, 0.0), (zx, 0.0)], BLACK))?;
    let clip2 = |y: f64| y.max(ylo).min(yhi);
    chart.draw_series(ratio.iter().map(|&(z, y, e)| {
        ErrorBar::new_vertical(z, clip2(y - e), y, clip2(y + e), blue.mix(0.5), 3)
    }))?;
    chart.draw_series(
        ratio
            .iter()
            .map(|&(z, y, _)| Circle::new((z, y), 2, blue.filled())),
    )?;
    Ok(())
}

fn size_half<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>) -> u32 {
    root.dim_in_pixel().0 / 2
}
