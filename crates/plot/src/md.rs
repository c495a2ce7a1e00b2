//! The T(t) figure of `granular md --plot`: the trace, the Haff fit on the
//! homogeneous window, Enskog theory and the departure time.

use crate::{Figure, Series};
use granular_md::observe::TemperatureTrace;
use granular_studies::md::haff::MdHaff;

/// The T(t) figure: the trace, the Haff fit on the homogeneous window (and
/// its extrapolation), Enskog theory through the fitted T0, and the
/// departure time as a vertical line.
pub fn figure(
    trace: &TemperatureTrace,
    fit: Option<&MdHaff>,
    enskog_a: Option<f64>,
    title: &str,
) -> Figure {
    let pts: Vec<(f64, f64)> = trace
        .samples
        .iter()
        .filter(|s| s.t > 0.0 && s.temperature > 0.0)
        .map(|s| (s.t, s.temperature))
        .collect();
    let mut series = vec![Series::points("MD T(t)", pts.clone())];
    if let Some(r) = fit {
        let f = &r.homogeneous.fit;
        let (t_lo, t_hi) = (
            pts.first().map_or(1.0, |p| p.0),
            pts.last().map_or(1.0, |p| p.0),
        );
        let curve = |a: f64, lo: f64, hi: f64| -> Vec<(f64, f64)> {
            (0..=120)
                .map(|k| {
                    let t = lo * (hi / lo).powf(k as f64 / 120.0);
                    (
                        t,
                        granular_similarity::haff_line_temperature(
                            t,
                            f.t0_inv_sqrt.value,
                            f.t0.value,
                            a,
                        ),
                    )
                })
                .collect()
        };
        series.push(Series::line(
            format!("Haff fit on the homogeneous window, A = {:.4e}", f.a.value),
            curve(f.a.value, f.t_min.max(t_lo), f.t_max),
        ));
        if r.homogeneous.departure_time.is_some() {
            series.push(Series::line(
                "the same law extrapolated",
                curve(f.a.value, f.t_max, t_hi),
            ));
        }
        if let Some(a) = enskog_a {
            series.push(Series::line(
                format!("Enskog theory A = {a:.4e} (same T0)"),
                curve(a, t_lo, t_hi),
            ));
        }
        if let Some(td) = r.homogeneous.departure_time {
            let (lo, hi) = pts.iter().fold((f64::INFINITY, 0.0f64), |(l, h), p| {
                (l.min(p.1), h.max(p.1))
            });
            series.push(Series::line(
                format!(
                    "departure t = {td:.3e} (|T/T_Haff − 1| > {})",
                    r.homogeneous.threshold
                ),
                vec![(td, lo), (td, hi)],
            ));
        }
    }
    // the residual panel: T/T_Haff − 1 of the homogeneous-window law
    let residuals = match fit {
        Some(r) => {
            let f = &r.homogeneous.fit;
            vec![Series::points(
                "T/T_Haff − 1",
                pts.iter()
                    .map(|&(t, temp)| {
                        let th = f.temperature_at(t);
                        (t, temp / th - 1.0)
                    })
                    .collect(),
            )]
        }
        None => Vec::new(),
    };
    Figure {
        file: String::new(),
        title: title.into(),
        x_label: "t".into(),
        y_label: "T".into(),
        log_x: true,
        log_y: true,
        series,
        residuals,
        residual_label: "T/T_Haff − 1".into(),
    }
}
