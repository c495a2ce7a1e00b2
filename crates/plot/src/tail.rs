//! The figure of `granular tail --plot`: ln φ against the tail form's
//! variable (√z, z^{3/4} or ln c) with the direct and the deep estimates,
//! the fitted tail and the theory's slope, and the local slope or exponent
//! with its windows and the extrapolated asymptote.

use crate::{write_drawing, Drawing, PlotError, PlotResult};
use granular_similarity::histogram::PhiTable;
use granular_similarity::tail::TailForm;
use granular_studies::hcs::{HcsResult, HcsStudy};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// The two panels of the scaled distribution (`tail --plot`).
struct TailPlot<'a> {
    study: &'a HcsStudy,
    result: &'a HcsResult,
}

impl Drawing for TailPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (1400, 600)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> PlotResult<()>
    where
        DB::ErrorType: 'static,
    {
        draw(root, self.study, self.result)
    }
}

/// Draws the two panels of the scaled distribution to `path` (PNG or SVG,
/// written atomically).
pub fn write_tail(path: &Path, s: &HcsStudy, r: &HcsResult) -> Result<(), PlotError> {
    write_drawing(
        path,
        &TailPlot {
            study: s,
            result: r,
        },
    )
}

/// ln Γ(d/2) for d = 2, 3.
fn ln_gamma_half_d(d: usize) -> f64 {
    if d == 2 {
        0.0
    } else {
        (std::f64::consts::PI.sqrt() / 2.0).ln()
    }
}

/// Points (x, ln φ, σ of ln φ) of a φ table, x the tail form's variable.
fn ln_phi_points(t: &PhiTable, form: TailForm) -> Vec<(f64, f64, f64)> {
    t.rows
        .iter()
        .filter(|p| p.count > 0 && p.phi > 0.0 && p.z > 0.0)
        .map(|p| (form.x(p.z), p.phi.ln(), (p.stderr / p.phi).min(5.0)))
        .collect()
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: &HcsStudy,
    r: &HcsResult,
) -> PlotResult<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(size_half(root));
    let d = s.gas.dim();
    let df = d as f64;
    let lg = ln_gamma_half_d(d);
    let form = s.tail_form();
    let z_of = |x: f64| form.z_of_x(x);
    // ln φ = ln f̃ + (d/2 − 1) ln z − ln Γ(d/2)
    let ln_dos = |z: f64| (df / 2.0 - 1.0) * z.ln() - lg;
    let direct = ln_phi_points(&r.phi, form);
    let deep = r
        .deep
        .as_ref()
        .map(|t| ln_phi_points(&t.phi, form))
        .unwrap_or_default();
    let all: Vec<&(f64, f64, f64)> = direct.iter().chain(deep.iter()).collect();
    if all.is_empty() {
        return Ok(());
    }
    let x_lo = all
        .iter()
        .map(|p| p.0)
        .fold(f64::INFINITY, f64::min)
        .min(0.0);
    let x_hi = all.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    let x_hi = x_hi + 0.03 * (x_hi - x_lo).max(1e-9);
    let y_lo = all.iter().map(|p| p.1).fold(f64::INFINITY, f64::min) - 1.0;
    let y_hi = all.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max) + 1.0;
    let x_desc = match form {
        TailForm::Exponential => "√z = c",
        TailForm::Stretched => "z^(3/4) = c^(3/2)",
        TailForm::PowerLaw => "ln c = ½ ln z",
    };
    let title = format!(
        "d = {d}, r = {}, {}{}: ln φ(z)",
        s.restitution,
        s.model.particles(d),
        if s.drive == granular_studies::hcs::HcsDrive::Scaled {
            ", scaled HCS"
        } else {
            ", white noise"
        }
    );
    let mut cb = ChartBuilder::on(&left);
    cb.margin(15)
        .caption(&title, ("sans-serif", 20))
        .x_label_area_size(40)
        .y_label_area_size(55);
    let mut chart = cb.build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("ln φ")
        .label_style(("sans-serif", 14))
        .draw()?;
    let clip = |y: f64| y.max(y_lo).min(y_hi);
    let n_pts = 400;
    let curve = |f: &dyn Fn(f64) -> f64, a: f64, b: f64| -> Vec<(f64, f64)> {
        (0..=n_pts)
            .map(|k| {
                let x = a + (b - a) * k as f64 / n_pts as f64;
                (x, f(z_of(x)))
            })
            .filter(|&(x, y)| x > 0.0 && y >= y_lo && y <= y_hi)
            .collect()
    };
    // the Maxwellian (not setting the range)
    let sr = chart.draw_series(LineSeries::new(
        curve(&|z: f64| ln_dos(z) - z, x_lo.max(1e-3), x_hi),
        BLACK.stroke_width(2),
    ))?;
    sr.label("Maxwellian φ_M")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    let blue = RGBColor(20, 80, 200);
    let orange = RGBColor(230, 120, 0);
    for (pts, colour, label) in [
        (&direct, blue, "direct: φ of the bulk ± 1σ"),
        (&deep, orange, "deep: weighted tracers ± 1σ"),
    ] {
        if pts.is_empty() {
            continue;
        }
        chart.draw_series(pts.iter().map(|&(x, y, e)| {
            ErrorBar::new_vertical(x, clip(y - e), y, clip(y + e), colour.mix(0.5), 3)
        }))?;
        let sr = chart.draw_series(
            pts.iter()
                .map(|&(x, y, _)| Circle::new((x, y), 2, colour.filled())),
        )?;
        sr.label(label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, colour.filled()));
    }
    // the extrapolated asymptote and the theory through it
    let name = match form {
        TailForm::PowerLaw => "a",
        TailForm::Stretched => "β'",
        TailForm::Exponential => "β",
    };
    let q_th = match form {
        TailForm::PowerLaw => r.theory.tail_exponent,
        _ => r.theory.tail_slope,
    };
    let red = RGBColor(200, 30, 30);
    let green = RGBColor(20, 140, 40);
    if let Some((a, f)) = r.asymptote.as_ref().and_then(|a| a.first.map(|f| (a, f))) {
        let c0 = form.c_of_g(f.g_max);
        let x0 = form.x(c0 * c0);
        let fitted = curve(&|z: f64| a.model_ln_reduced(z) + ln_dos(z), x0, x_hi);
        let sr = chart.draw_series(LineSeries::new(fitted, red.stroke_width(2)))?;
        sr.label(format!(
            "asymptote {name}∞ = {:.3} ± {:.3} (total), {}, extrapolated from c ≥ {:.1}",
            a.number.value,
            a.number.total_err(),
            if a.number.converged {
                "converged"
            } else {
                "NOT converged"
            },
            c0
        ))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red));
        if q_th.is_finite() {
            // the theory's asymptote (with the theory's prefactor where
            // there is one) through the model at the approach's start
            let kappa = r.theory.tail_prefactor_exponent;
            let b1 = if kappa.is_finite() {
                -kappa
            } else {
                f.b1.value
            };
            let dshift = if form == TailForm::PowerLaw { df } else { 0.0 };
            let th = |z: f64| -(q_th + dshift) * form.x(z) - b1 * form.approach_term(1, z.sqrt());
            let z0 = form.z_of_x(x0);
            let c0t = a.model_ln_reduced(z0) - th(z0);
            let pred = curve(&|z: f64| c0t + th(z) + ln_dos(z), x0, x_hi);
            let sr = chart.draw_series(DashedLineSeries::new(pred, 8, 5, green.stroke_width(2)))?;
            sr.label(format!("{} {name}∞ = {q_th:.3}", theory_words(form)))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], green));
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    // ---------- right: the local tail quantity, window by window, against 1/c
    let Some(a) = &r.asymptote else {
        return Ok(());
    };
    draw_windows(&right, a, r, name, q_th)
}

/// The right panel: the windows' tail quantity against their effective 1/c,
/// the extrapolation to 1/c = 0 with its total error, the second order,
/// the turning point and the theory.
fn draw_windows<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: &granular_similarity::tail::Asymptote,
    r: &HcsResult,
    name: &str,
    q_th: f64,
) -> PlotResult<()>
where
    DB::ErrorType: 'static,
{
    let red = RGBColor(200, 30, 30);
    let green = RGBColor(20, 140, 40);
    let blue = RGBColor(20, 80, 200);
    let q = a.number;
    // the x range: to the turning region (twice the approach's 1/c), so
    // that the shallow Maxwellian windows do not squeeze the approach
    let g_end = match a.first {
        Some(f) => (2.0 * f.g_max).min(a.windows.iter().map(|w| w.g1).fold(0.0, f64::max)),
        None => a.windows.iter().map(|w| w.g1).fold(0.0, f64::max),
    };
    let g_end = 1.04 * g_end.max(1e-3);
    let approach = a.first.map_or(0, |f| f.windows);
    let wins: Vec<(f64, f64, f64, bool)> = a
        .windows
        .iter()
        .enumerate()
        .map(|(k, w)| (w.g1, w.fit.value.value, w.fit.value.stderr, k < approach))
        .filter(|w| w.1.is_finite() && w.2.is_finite() && w.0 <= g_end)
        .collect();
    if wins.is_empty() {
        return Ok(());
    }
    let mut lo = q.value - 2.0 * q.total_err();
    let mut hi = q.value + 2.0 * q.total_err();
    for w in &wins {
        lo = lo.min(w.1 - w.2);
        hi = hi.max(w.1 + w.2);
    }
    if q_th.is_finite() {
        lo = lo.min(q_th);
        hi = hi.max(q_th);
    }
    let pad = 0.08 * (hi - lo).max(1e-6);
    let (lo, hi) = (lo - pad, hi + pad);
    let local = match a.form {
        TailForm::PowerLaw => "local exponent a",
        TailForm::Stretched => "local β'",
        TailForm::Exponential => "local slope β = −d ln f̃/dc",
    };
    let mut cb = ChartBuilder::on(area);
    cb.margin(15)
        .caption(
            format!("{local} in windows of {} decades of φ", a.decades),
            ("sans-serif", 20),
        )
        .x_label_area_size(40)
        .y_label_area_size(65);
    let mut chart = cb.build_cartesian_2d(0.0..g_end, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc(if a.form == TailForm::PowerLaw {
            "1/c² of the window (0: the asymptote)"
        } else {
            "1/c of the window (0: the asymptote)"
        })
        .y_desc(local)
        .label_style(("sans-serif", 14))
        .draw()?;
    let samples = |g0: f64, g1: f64, f: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> {
        (0..=100)
            .map(|k| {
                let g = g0 + (g1 - g0) * k as f64 / 100.0;
                (g, f(g))
            })
            .filter(|p| p.1 >= lo && p.1 <= hi)
            .collect()
    };
    if let Some(t) = a.turning_point {
        let g = t.powf(-a.form.approach_power());
        if g < g_end {
            let sr = chart.draw_series(DashedLineSeries::new(
                vec![(g, lo), (g, hi)],
                3,
                4,
                BLACK.mix(0.5).stroke_width(1),
            ))?;
            sr.label(format!("turning point c = {t:.1}"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
        }
    }
    if let Some(s2) = a.second {
        let b2 = s2.b2.map_or(0.0, |b| b.value);
        let pts = samples(0.0, s2.g_max, &|g| {
            s2.value.value + s2.b1.value * g + b2 * g * g
        });
        let sr = chart.draw_series(DashedLineSeries::new(
            pts,
            2,
            3,
            red.mix(0.5).stroke_width(1),
        ))?;
        sr.label(format!(
            "with the next order: {name}∞ = {:.3} ± {:.3}",
            s2.value.value, s2.value.stderr
        ))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red.mix(0.5)));
    }
    if let Some(f) = a.first {
        let line = |g: f64| f.value.value + f.b1.value * g;
        chart.draw_series(DashedLineSeries::new(
            samples(0.0, f.g_min, &line),
            6,
            4,
            red.stroke_width(2),
        ))?;
        let sr = chart.draw_series(LineSeries::new(
            samples(f.g_min, f.g_max, &line),
            red.stroke_width(2),
        ))?;
        sr.label(format!(
            "{name}∞ + b/c{}: {name}∞ = {:.3} ± {:.3} ± {:.3}, b = {:.2} ± {:.2}",
            if a.form == TailForm::PowerLaw {
                "²"
            } else {
                ""
            },
            q.value,
            q.stat_err,
            q.sys_err,
            f.b1.value,
            f.b1.stderr
        ))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red));
        let g0 = 0.012 * g_end;
        chart.draw_series(std::iter::once(ErrorBar::new_vertical(
            g0,
            q.value - q.total_err(),
            q.value,
            q.value + q.total_err(),
            red.stroke_width(2),
            8,
        )))?;
    }
    if q_th.is_finite() {
        let kappa = r.theory.tail_prefactor_exponent;
        let e = r.theory.tail_slope_stderr;
        let g0 = 0.03 * g_end;
        if e.is_finite() && e > 0.0 {
            chart.draw_series(std::iter::once(ErrorBar::new_vertical(
                g0,
                q_th - e,
                q_th,
                q_th + e,
                green.stroke_width(2),
                8,
            )))?;
        }
        let label = if kappa.is_finite() {
            format!(
                "{} {q_th:.3}, leading approach −κ/c, κ = {kappa:.3}",
                theory_words(a.form)
            )
        } else {
            format!("{} {q_th:.3}", theory_words(a.form))
        };
        let slope = if kappa.is_finite() { -kappa } else { 0.0 };
        let sr = chart.draw_series(DashedLineSeries::new(
            samples(0.0, g_end, &|g| q_th + slope * g),
            8,
            5,
            green.stroke_width(2),
        ))?;
        sr.label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], green));
    }
    chart.draw_series(
        wins.iter()
            .map(|&(x, y, e, _)| ErrorBar::new_vertical(x, y - e, y, y + e, blue, 4)),
    )?;
    chart.draw_series(
        wins.iter()
            .filter(|w| !w.3)
            .map(|&(x, y, _, _)| Circle::new((x, y), 3, blue.stroke_width(1))),
    )?;
    let sr = chart.draw_series(
        wins.iter()
            .filter(|w| w.3)
            .map(|&(x, y, _, _)| Circle::new((x, y), 3, blue.filled())),
    )?;
    sr.label("windows ± 1σ (filled: the extrapolated approach)")
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, blue.filled()));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

/// How the theory line of a tail form is labelled.
fn theory_words(form: TailForm) -> &'static str {
    match form {
        TailForm::PowerLaw => "exact IMM",
        TailForm::Stretched => "theory (2/3)√(2dβ1/μ2)",
        TailForm::Exponential => "theory dβ1/μ2 (measured μ2):",
    }
}

fn size_half<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>) -> u32 {
    root.dim_in_pixel().0 / 2
}
