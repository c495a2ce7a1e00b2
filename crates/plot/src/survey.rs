//! The summary figures of `granular tail-survey`.

use crate::{Figure, Series};
use granular_studies::cooling::Model;
use granular_studies::tail_survey::SurveyRow;

/// The summary figures: the deviation from the exact theory against r in
/// units of the total error (hard spheres and the Maxwell model, d = 2 and
/// 3, converged or not), and the hard-sphere prefactor exponent κ against
/// its leading-order theory. (The deviations in per cent are in the table;
/// near-elastic cases not reached span tens of per cent.)
pub fn figures(rows: &[SurveyRow]) -> Vec<Figure> {
    let pulls = |model: Model, dim: usize, converged: bool| -> Vec<(f64, f64, f64)> {
        rows.iter()
            .filter(|r| r.case.model == model && r.case.dim == dim && r.converged == converged)
            .map(|r| {
                // d = 2 and 3 side by side
                let x = r.case.restitution + if dim == 2 { -0.008 } else { 0.008 };
                (x, r.sigmas, 1.0)
            })
            .collect()
    };
    let mut out = Vec::new();
    for (model, name, file, q) in [
        (
            Model::HardSphere,
            "hard spheres: β∞ against A∞ = dβ1/μ2 (measured μ2)",
            "survey-hard-spheres.png",
            "β∞",
        ),
        (
            Model::Maxwell,
            "Maxwell model: a∞ against the exact exponent",
            "survey-maxwell.png",
            "a∞",
        ),
    ] {
        let mut series = Vec::new();
        for dim in [2, 3] {
            for conv in [true, false] {
                let pts = pulls(model, dim, conv);
                if !pts.is_empty() {
                    series.push(Series::points_with_errors(
                        format!(
                            "d = {dim}{}",
                            if conv {
                                ", converged"
                            } else {
                                ", not converged"
                            }
                        ),
                        pts,
                    ));
                }
            }
        }
        if series.is_empty() {
            continue;
        }
        // within the data's r range (reference lines are clipped to it)
        series.push(Series::reference("theory", vec![(0.1, 0.0), (0.9, 0.0)]));
        out.push(Figure {
            file: file.into(),
            title: name.into(),
            x_label: "restitution r".into(),
            y_label: format!("({q} − theory)/total error (bars: ±1)"),
            series,
            ..Figure::default()
        });
    }
    // κ where the approach beyond a turning point was resolved
    let kap: Vec<&SurveyRow> = rows
        .iter()
        .filter(|r| r.kappa.is_finite() && r.turning_point_c.is_finite())
        .collect();
    if !kap.is_empty() {
        let mut series = Vec::new();
        for dim in [2, 3] {
            let pts: Vec<(f64, f64, f64)> = kap
                .iter()
                .filter(|r| r.case.dim == dim)
                .map(|r| (r.case.restitution, r.kappa, r.kappa_err))
                .collect();
            if !pts.is_empty() {
                series.push(Series::points_with_errors(
                    format!("measured, d = {dim}"),
                    pts,
                ));
                let th: Vec<(f64, f64)> = (0..=50)
                    .map(|k| {
                        let r = 0.05 + 0.9 * k as f64 / 50.0;
                        (
                            r,
                            granular_kinetics::theory::tail_prefactor_exponent_hcs(dim, r),
                        )
                    })
                    .collect();
                series.push(Series::reference(
                    format!("leading-order theory, d = {dim}"),
                    th,
                ));
            }
        }
        out.push(Figure {
            file: "survey-prefactor.png".into(),
            title: "hard spheres: prefactor exponent κ of f̃ ≈ B c^κ e^(−Ac) (runs with a turning point)".into(),
            x_label: "restitution r".into(),
            y_label: "κ = −b of β∞ + b/c".into(),
            series,
            ..Figure::default()
        });
    }
    out
}
