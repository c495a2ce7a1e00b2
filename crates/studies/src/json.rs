//! The JSON forms of numbers and estimates shared by the documents of the
//! command and the Python package.

use granular_similarity::Estimate;
use serde_json::{json, Value};

/// A number, or null if it is not finite (JSON has no NaN).
pub fn num(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// An estimate as `{"value": x, "stderr": s}` ([`num`] each).
pub fn est(e: Estimate) -> Value {
    json!({"value": num(e.value), "stderr": num(e.stderr)})
}

/// The asymptote of a steady-state study's tail (`tail.asymptote` of the
/// command's document and `asymptote` of the Python result): the value with
/// its errors and verdict, the checks, the extrapolations, every window, and
/// the comparison with theory — in σ of the total error (combined with the
/// theory's own error, μ2's) where the theory is exact (the hard-sphere
/// HCS's dβ1/μ2 given μ2, the Maxwell model's exponent), in relative terms
/// where it is approximate (white noise).
pub fn tail_asymptote(r: &crate::hcs::HcsResult) -> Value {
    use granular_similarity::tail::{Extrapolation, TailForm};
    let Some(a) = &r.asymptote else {
        return json!({ "error": r.asymptote_error });
    };
    let ex = |e: &Option<Extrapolation>| match e {
        Some(f) => json!({
            "order": f.order,
            "windows": f.windows,
            "value": est(f.value),
            "b1": est(f.b1),
            "b2": f.b2.map(est),
            "chi2": num(f.chi2),
            "dof": f.dof,
            "p_value": num(f.p_value),
            "c_min": num(1.0 / f.g_max),
            "c_max": num(1.0 / f.g_min),
        }),
        None => Value::Null,
    };
    let n = a.number;
    let t = &r.theory;
    let (name, symbol, theory, theory_err, exact) = match a.form {
        TailForm::PowerLaw => ("a", "a", t.tail_exponent, 0.0, true),
        TailForm::Stretched => ("beta_prime", "β'", t.tail_slope, t.tail_slope_stderr, false),
        TailForm::Exponential => ("beta", "β", t.tail_slope, t.tail_slope_stderr, true),
    };
    let comparison = if theory.is_finite() {
        let e = if theory_err.is_finite() {
            theory_err
        } else {
            0.0
        };
        json!({
            "value": num(theory),
            "stderr": num(e),
            "exact": exact,
            "sigmas": num((n.value - theory) / n.total_err().hypot(e)),
            "relative": num(n.value / theory - 1.0),
        })
    } else {
        Value::Null
    };
    json!({
        "form": a.form,
        "quantity": name,
        "value": num(n.value),
        "stat_err": num(n.stat_err),
        "sys_err": num(n.sys_err),
        "total_err": num(n.total_err()),
        "converged": n.converged,
        "summary": a.describe(symbol),
        "checks": a.checks,
        "decades_per_window": a.decades,
        "turning_point_c": a.turning_point.map(num),
        "approach_windows": a.approach_windows,
        "extrapolation": ex(&a.first),
        "second_order": ex(&a.second),
        "reduced_range": ex(&a.reduced),
        "turning_fit": ex(&a.wide),
        "prefactor_exponent": if a.form == TailForm::Exponential && r.tail_prefactor_exponent.value.is_finite() {
            json!({
                "measured": est(r.tail_prefactor_exponent),
                "theory": num(t.tail_prefactor_exponent),
            })
        } else {
            Value::Null
        },
        "theory": comparison,
        "windows": a.windows.iter().map(|w| json!({
            "z_min": num(w.fit.z_min), "z_max": num(w.fit.z_max), "points": w.fit.points,
            "value": num(w.fit.value.value), "stderr": num(w.fit.value.stderr),
            "inv_c": num(w.g1), "chi2_per_dof": num(w.fit.chi2_per_dof),
        })).collect::<Vec<_>>(),
    })
}
