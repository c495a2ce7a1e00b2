//! The figure of `granular cool --plot`: T(t) with the fitted cooling law
//! and the residuals.

use crate::{Figure, Series};
use granular_studies::cooling::{CoolingResult, CoolingStudy, CoolingTrace, Model};

/// The figure of `cool --plot`: T(t) (log–log) with the fitted law over the
/// fit window, and the residuals T/T_fit − 1 with their error bars.
pub fn figure(s: &CoolingStudy, t: &CoolingTrace, r: Option<&CoolingResult>) -> Figure {
    let pts: Vec<(f64, f64, f64)> = t
        .trace
        .iter()
        .filter(|p| p.t > 0.0)
        .map(|p| (p.t, p.temperature, p.temperature_stderr))
        .collect();
    let d = s.gas.dim();
    let name = s.model.particles(d);
    let mut series = vec![Series::points_with_errors(
        format!(
            "DSMC, {} replicas of N = {} (± 1σ replica scatter)",
            s.replicas, s.particles
        ),
        pts.clone(),
    )];
    let mut residuals = Vec::new();
    let mut label = "T / T_fit − 1".to_string();
    if let Some(r) = r {
        let f = &r.fit;
        let law = |x: f64| match s.model {
            Model::HardSphere => granular_similarity::haff_line_temperature(
                x,
                f.t0_inv_sqrt.value,
                f.t0.value,
                f.a.value,
            ),
            Model::Maxwell => f.t0.value * (-f.cooling_rate.value * x).exp(),
        };
        let (t0, t1) = (f.t_min.max(pts.first().map_or(0.0, |p| p.0)), f.t_max);
        let line: Vec<(f64, f64)> = (0..=100)
            .map(|k| t0 * (t1 / t0).powf(k as f64 / 100.0))
            .map(|x| (x, law(x)))
            .collect();
        series.push(Series::reference(
            match s.model {
                Model::HardSphere => format!(
                    "Haff's law fitted on t ∈ [{:.3}, {:.3}]: A = {:.5} ± {:.5}, {}",
                    f.t_min,
                    f.t_max,
                    f.a.value,
                    f.a.stderr,
                    if f.t0.value.is_finite() {
                        format!("T0 = {:.4}", f.t0.value)
                    } else {
                        "T0 not resolved".to_string()
                    }
                ),
                Model::Maxwell => format!(
                    "T0 exp(−γt) fitted on t ∈ [{:.3}, {:.3}]: γ = {:.5} ± {:.5}",
                    f.t_min, f.t_max, f.cooling_rate.value, f.cooling_rate.stderr
                ),
            },
            line,
        ));
        residuals.push(Series::points_with_errors(
            "DSMC",
            pts.iter()
                .map(|&(x, y, e)| (x, y / law(x) - 1.0, e / law(x)))
                .collect(),
        ));
        label = match s.model {
            Model::HardSphere => "T / T_Haff − 1".into(),
            Model::Maxwell => "T / T_fit − 1".into(),
        };
    }
    Figure {
        file: String::new(),
        title: format!(
            "granular cool: d = {d}, r = {}, {name}: T(t){}",
            s.restitution,
            if r.is_none() { " (no fit)" } else { "" }
        ),
        x_label: "t".into(),
        y_label: "T".into(),
        log_x: true,
        log_y: true,
        series,
        residuals,
        residual_label: label,
    }
}
