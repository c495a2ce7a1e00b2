//! The long-time limit of a boundary exponent: p(τ) measured at the ends
//! of the observation windows, extrapolated to τ → ∞, with a systematic
//! error and a `converged` flag that can say no (the house style of the
//! tail asymptote, `granular_similarity::asymptote`).
//!
//! # The model
//! A box just above the critical size needs a time ∝ 1/((1 − r²)(1 −
//! (L_c/L)²)) for its shear modes to grow: at a finite τ the nearly
//! elastic boxes still look homogeneous, and the measured boundary moves
//! towards its limit as the time needed falls below τ. To first order the
//! boundary's position then approaches its limit as 1/τ, so p(τ) = p∞ +
//! b/τ; [`extrapolate`] fits that line in 1/τ (weighted least squares,
//! weights 1/σ_k² of the total errors of the windows) and checks it
//! against a slower approach, p∞ + b/√τ.
//!
//! # The rule
//! 1. **Extrapolation.** p = p∞ + b/τ over the longest m ≥ 3 windows, the
//!    largest m at which it fits (χ² p ≥ 10⁻²): p∞ ± σ (√max(1, χ²/dof)
//!    scaled). Fewer than 3 windows: the longest window's value, not
//!    converged.
//! 2. **Checks.** (a) *model*: p∞ of the same windows fitted with 1/√τ
//!    must lie within twice σ; (b) *range*: p∞ without the shortest of
//!    the windows within twice σ (so a converged limit needs at least 4
//!    windows in the fit); (c) *reach*: the longest
//!    window within twice the error of its difference from p∞ (the data
//!    must reach the limit, not only point at it). `converged` only if
//!    the model fits and all three hold.
//! 3. **Errors.** sys_err is the larger of the model and range shifts and,
//!    when not converged, at least the distance from p∞ to the longest
//!    window.
//!
//! The windows of one sweep share their runs, so their errors are
//! correlated; the fit treats them as independent (their scatter about
//! the line, through χ², is what scales σ).

use crate::json::num;
use granular_similarity::stats::weighted_least_squares;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// The smallest χ² p-value of a model that "fits".
const P_MIN: f64 = 0.01;

/// An exponent measured at one window: its value and total error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindowExponent {
    /// Window end τ (collisions per particle).
    pub window: f64,
    /// The exponent.
    pub value: f64,
    /// Its total error (statistical ⊕ systematic).
    pub error: f64,
}

/// The long-time limit of a boundary exponent (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LongTime {
    /// p∞ (or the longest window's value without an extrapolation).
    pub value: f64,
    /// Statistical error of p∞.
    pub stat_err: f64,
    /// Systematic error (model, range, distance to the longest window).
    pub sys_err: f64,
    /// True if the extrapolation passed every check.
    pub converged: bool,
    /// The slope b of p = p∞ + b/τ.
    pub slope: f64,
    /// The windows of the fit.
    pub windows: Vec<f64>,
    /// p∞ of the 1/√τ model over the same windows.
    pub sqrt_model: f64,
    /// p∞ without the shortest window of the fit (NaN: not enough windows).
    pub without_shortest: f64,
    /// Why it is not converged (empty if it is).
    pub reasons: Vec<String>,
}

impl LongTime {
    /// √(stat² + sys²).
    pub fn total_err(&self) -> f64 {
        self.stat_err.hypot(self.sys_err)
    }

    /// The JSON of the document.
    pub fn to_json(&self) -> Value {
        json!({
            "value": num(self.value),
            "stat_err": num(self.stat_err),
            "sys_err": num(self.sys_err),
            "total_err": num(self.total_err()),
            "converged": self.converged,
            "model": "p(τ) = p∞ + b/τ",
            "slope": num(self.slope),
            "windows": self.windows,
            "sqrt_model": num(self.sqrt_model),
            "without_shortest": num(self.without_shortest),
            "reasons": self.reasons,
        })
    }
}

/// p∞ ± σ, b and the χ² p-value of p = p∞ + b·g(τ) over `pts`.
fn fit(pts: &[WindowExponent], g: impl Fn(f64) -> f64) -> Option<(f64, f64, f64, f64)> {
    let design: Vec<Vec<f64>> = pts.iter().map(|p| vec![1.0, g(p.window)]).collect();
    let y: Vec<f64> = pts.iter().map(|p| p.value).collect();
    let w: Vec<f64> = pts.iter().map(|p| 1.0 / (p.error * p.error)).collect();
    let f = weighted_least_squares(&design, &y, &w).ok()?;
    let dof = f.dof();
    let pval = if dof == 0 {
        1.0
    } else {
        1.0 - ChiSquared::new(dof as f64).ok()?.cdf(f.chi2)
    };
    let scale = if dof == 0 {
        1.0
    } else {
        (f.chi2 / dof as f64).max(1.0)
    };
    let e = f.estimate(0, scale);
    Some((e.value, e.stderr, f.params[1], pval))
}

/// The long-time limit of the exponents `pts` (any order; windows with a
/// non-finite value or error are left out; module docs).
pub fn extrapolate(pts: &[WindowExponent]) -> LongTime {
    let mut pts: Vec<WindowExponent> = pts
        .iter()
        .filter(|p| p.value.is_finite() && p.error.is_finite() && p.error > 0.0)
        .copied()
        .collect();
    pts.sort_by(|a, b| a.window.total_cmp(&b.window));
    let Some(last) = pts.last().copied() else {
        return LongTime {
            value: f64::NAN,
            stat_err: f64::NAN,
            sys_err: f64::NAN,
            converged: false,
            slope: f64::NAN,
            windows: Vec::new(),
            sqrt_model: f64::NAN,
            without_shortest: f64::NAN,
            reasons: vec!["no window has an exponent".into()],
        };
    };
    // the largest m ≥ 3 of the longest windows at which 1/τ fits
    let chosen = (3..=pts.len()).rev().find_map(|m| {
        let sub = &pts[pts.len() - m..];
        fit(sub, |t| 1.0 / t)
            .filter(|f| f.3 >= P_MIN)
            .map(|f| (sub, f))
    });
    let Some((sub, (p_inf, sigma, slope, _))) = chosen else {
        let prev = pts.len().checked_sub(2).map(|i| pts[i]);
        return LongTime {
            value: last.value,
            stat_err: last.error,
            sys_err: prev.map_or(f64::NAN, |p| (p.value - last.value).abs()),
            converged: false,
            slope: f64::NAN,
            windows: vec![last.window],
            sqrt_model: f64::NAN,
            without_shortest: f64::NAN,
            reasons: vec![if pts.len() < 3 {
                format!(
                    "an exponent at {} of the windows: an extrapolation needs 3",
                    pts.len()
                )
            } else {
                "p∞ + b/τ does not fit any 3 or more of the longest windows".into()
            }],
        };
    };
    let mut reasons = Vec::new();
    let sqrt_model = fit(sub, |t| 1.0 / t.sqrt()).map_or(f64::NAN, |f| f.0);
    let model_shift = (sqrt_model - p_inf).abs();
    // (NaN: the 1/√τ fit failed, which fails the check too)
    if model_shift.is_nan() || model_shift > 2.0 * sigma {
        reasons.push(format!(
            "the 1/√τ model gives p∞ = {sqrt_model:.3}, {:.1} σ away",
            model_shift / sigma
        ));
    }
    let without_shortest = if sub.len() > 3 {
        fit(&sub[1..], |t| 1.0 / t).map_or(f64::NAN, |f| f.0)
    } else {
        f64::NAN
    };
    let range_shift = (without_shortest - p_inf).abs();
    if sub.len() <= 3 {
        reasons.push(format!(
            "{} windows in the fit: the range check needs 4",
            sub.len()
        ));
    } else if range_shift.is_nan() || range_shift > 2.0 * sigma {
        reasons.push(format!(
            "without the shortest window p∞ = {without_shortest:.3}, {:.1} σ away",
            range_shift / sigma
        ));
    }
    let reach = (last.value - p_inf).abs();
    let reach_err = sigma.hypot(last.error);
    if reach > 2.0 * reach_err {
        reasons.push(format!(
            "the longest window (τ = {}) is {:.1} σ from p∞: the data do not reach the limit",
            last.window,
            reach / reach_err
        ));
    }
    let converged = reasons.is_empty();
    let mut sys = model_shift.max(if range_shift.is_finite() {
        range_shift
    } else {
        0.0
    });
    if !converged {
        sys = sys.max(reach);
    }
    LongTime {
        value: p_inf,
        stat_err: sigma,
        sys_err: sys,
        converged,
        slope,
        windows: sub.iter().map(|p| p.window).collect(),
        sqrt_model,
        without_shortest,
        reasons,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(f: impl Fn(f64) -> f64, err: f64) -> Vec<WindowExponent> {
        [50.0, 100.0, 200.0, 400.0, 800.0, 1600.0, 3200.0]
            .iter()
            .map(|&t| WindowExponent {
                window: t,
                value: f(t),
                error: err,
            })
            .collect()
    }

    /// A series that has reached its limit within its errors (p = −2 +
    /// 20/τ, errors 0.1: at τ = 3200 it is 0.006 from −2) extrapolates to
    /// −2 within its error and is converged.
    #[test]
    fn a_converged_series() {
        let l = extrapolate(&series(|t| -2.0 + 20.0 / t, 0.1));
        assert!(l.converged, "{l:?}");
        assert!((l.value + 2.0).abs() < 2.0 * l.total_err(), "{l:?}");
        assert_eq!(l.windows.len(), 7);
    }

    /// A series still moving at its longest window (p = −2 + 2000/τ: −1.4
    /// at τ = 3200, errors 0.05) is not converged, and its systematic
    /// error covers at least the distance from p∞ to the longest window.
    /// Rejects a rule that reports the fitted p∞ as the limit whenever the
    /// line fits.
    #[test]
    fn a_series_still_moving_is_not_converged() {
        let l = extrapolate(&series(|t| -2.0 + 2000.0 / t, 0.05));
        assert!(!l.converged, "{l:?}");
        assert!(l.sys_err >= (l.value - (-2.0 + 2000.0 / 3200.0)).abs() - 1e-12);
        // the 1/τ law itself is recovered
        assert!((l.value + 2.0).abs() < 1e-6, "{l:?}");
    }

    /// A series that approaches as 1/√τ (p = −2 + 10/√τ, errors 0.03) is
    /// not converged (the two models disagree) and its error covers −2.
    #[test]
    fn a_slow_approach_is_not_converged_and_covered() {
        let l = extrapolate(&series(|t| -2.0 + 10.0 / t.sqrt(), 0.03));
        assert!(!l.converged, "{l:?}");
        assert!((l.value + 2.0).abs() <= 2.0 * l.total_err(), "{l:?}");
    }

    /// Two windows: the longest window's value, not converged; three: an
    /// extrapolation, but not converged (no range check).
    #[test]
    fn too_few_windows() {
        let s = series(|t| -2.0 + 20.0 / t, 0.1);
        let l = extrapolate(&s[5..]);
        assert!(!l.converged);
        assert_eq!(l.value, s[6].value);
        let l = extrapolate(&s[4..]);
        assert!(!l.converged && l.windows.len() == 3, "{l:?}");
    }
}
