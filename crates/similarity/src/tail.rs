//! High-energy tails of the scaled distribution.
//!
//! - [`fit_exponential_tail`]: ln f̃(z) = c0 − β√z (HCS; f̃ ~ e^{−βc}), a
//!   weighted straight line in √z through the bins of a [`PhiTable`], with
//!   σ(ln f̃) = σ_φ/φ from the batch-means errors;
//! - [`fit_power_tail`]: ln f̃ = c0 − (d + a) ln c (inelastic Maxwell model,
//!   f̃ ~ c^{−(d+a)}), a straight line in ln c = ½ ln z;
//! - [`local_slope`]: −d ln f̃/d√z as a function of z (the approach to the
//!   asymptote);
//! - [`compare_hcs_theory`], [`chi2_vs_maxwellian`]: comparisons;
//! - [`asymptote`] (re-exported from [`crate::asymptote`]): the tail
//!   quantity extrapolated in 1/c with its total error and a `converged`
//!   flag.
//!
//! # Errors
//! Fit errors are the weighted least-squares errors from the per-bin
//! batch-means errors (bins are nearly independent), multiplied by
//! √max(1, χ²/dof) so that a poor fit (curvature: the asymptote not yet
//! reached) widens rather than shrinks the error. The curvature itself is
//! systematic: look at [`local_slope`].
//!
//! # Windows
//! A bin is *significant* if it holds ≥ `min_count` samples and its relative
//! error is ≤ `max_rel`. The automatic window runs from `z_min` to the last
//! bin of the unbroken run of significant bins starting at `z_min`. The
//! automatic `z_min` is the upper half of that range: in √z for the
//! exponential fit (√z_min = √z_end/2, at least z = 2), in ln z for the
//! power law (z_min = √z_end, at least 4). Give `z_min`/`z_max` to override.

use crate::error::{insufficient, invalid, Result};
use crate::histogram::{PhiRow, PhiTable};
use crate::stats::{weighted_line, LineFit};
use crate::Estimate;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

pub use crate::asymptote::{
    asymptote, asymptote_jackknife, asymptote_of_windows, window_over, Asymptote, AsymptoteOptions,
    Checks, Extrapolation, TailForm, TailNumber, WindowFit,
};

/// Fit window in z; `None` bounds are chosen automatically.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TailWindow {
    /// Lower bound of z (None: automatic).
    pub z_min: Option<f64>,
    /// Upper bound of z (None: end of the significant bins).
    pub z_max: Option<f64>,
    /// Minimum samples of a significant bin.
    pub min_count: u64,
    /// Maximum relative error of a significant bin.
    pub max_rel: f64,
}

impl Default for TailWindow {
    /// Automatic bounds, bins with ≥ 10 samples and ≤ 30 % relative error.
    fn default() -> Self {
        Self {
            z_min: None,
            z_max: None,
            min_count: 10,
            max_rel: 0.3,
        }
    }
}

impl TailWindow {
    /// A window with given bounds and the default significance criteria.
    pub fn between(z_min: f64, z_max: f64) -> Result<Self> {
        if !(z_min.is_finite() && z_max.is_finite() && z_min >= 0.0 && z_min < z_max) {
            return Err(invalid(format!(
                "tail window [{z_min}, {z_max}] must satisfy 0 ≤ z_min < z_max < ∞"
            )));
        }
        Ok(Self {
            z_min: Some(z_min),
            z_max: Some(z_max),
            ..Self::default()
        })
    }

    pub(crate) fn validate(&self) -> Result<()> {
        for z in [self.z_min, self.z_max].into_iter().flatten() {
            if !(z.is_finite() && z >= 0.0) {
                return Err(invalid(format!(
                    "tail window bound {z} must be finite and ≥ 0"
                )));
            }
        }
        if let (Some(a), Some(b)) = (self.z_min, self.z_max) {
            if a >= b {
                return Err(invalid(format!("tail window: z_min = {a} ≥ z_max = {b}")));
            }
        }
        if !(self.max_rel.is_finite() && self.max_rel > 0.0) {
            return Err(invalid(format!("max_rel = {} must be > 0", self.max_rel)));
        }
        Ok(())
    }

    pub(crate) fn significant(&self, r: &PhiRow) -> bool {
        r.count >= self.min_count
            && r.phi > 0.0
            && r.stderr > 0.0
            && r.stderr <= self.max_rel * r.phi
    }

    /// The end of the unbroken run of significant bins starting at the
    /// first significant bin at or above `from`.
    fn auto_end(&self, t: &PhiTable, from: f64) -> Option<f64> {
        let mut end = None;
        let mut started = false;
        for r in t.rows.iter().filter(|r| r.z >= from) {
            if self.significant(r) {
                started = true;
                end = Some(r.z);
            } else if started {
                break;
            }
        }
        end
    }
}

/// Result of a straight-line tail fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TailFit {
    /// Exponential tail: β of ln f̃ ≈ c0 − β√z. Power tail: the exponent a
    /// of f̃ ~ c^{−(d+a)}.
    pub value: Estimate,
    /// Intercept c0 of ln f̃.
    pub intercept: Estimate,
    /// Lower end of the window used (representative z of the first bin).
    pub z_min: f64,
    /// Upper end of the window used.
    pub z_max: f64,
    /// Bins in the fit.
    pub points: usize,
    /// χ²/dof of the fit.
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub chi2_per_dof: f64,
}

fn select<'a>(
    t: &'a PhiTable,
    w: &TailWindow,
    default_min: impl Fn(f64) -> f64,
) -> Result<(Vec<&'a PhiRow>, f64, f64)> {
    w.validate()?;
    let first_sig = t
        .rows
        .iter()
        .find(|r| w.significant(r))
        .map(|r| r.z)
        .ok_or_else(|| insufficient("no significant bins in the table"))?;
    let z_end = match w.z_max {
        Some(z) => z,
        None => w
            .auto_end(t, w.z_min.unwrap_or(first_sig))
            .ok_or_else(|| insufficient("no significant bins above z_min"))?,
    };
    let z_min = w.z_min.unwrap_or_else(|| default_min(z_end));
    let rows: Vec<&PhiRow> = t
        .rows
        .iter()
        .filter(|r| r.z >= z_min && r.z <= z_end && w.significant(r))
        .collect();
    if rows.len() < 3 {
        return Err(insufficient(format!(
            "tail window [{z_min}, {z_end}] holds {} significant bins, need ≥ 3",
            rows.len()
        )));
    }
    Ok((rows, z_min, z_end))
}

pub(crate) fn fit_rows(rows: &[&PhiRow], x: impl Fn(f64) -> f64) -> Result<LineFit> {
    let xs: Vec<f64> = rows.iter().map(|r| x(r.z)).collect();
    let ys: Vec<f64> = rows.iter().map(|r| r.reduced.ln()).collect();
    let ws: Vec<f64> = rows
        .iter()
        .map(|r| {
            let s = r.reduced_stderr / r.reduced;
            1.0 / (s * s)
        })
        .collect();
    let f = weighted_line(&xs, &ys, &ws)?;
    let c = f.chi2_per_dof();
    Ok(if c.is_finite() && c > 1.0 {
        f.scaled(c)
    } else {
        f
    })
}

/// Fits ln f̃ = c0 − β√z over the window (see the module docs).
pub fn fit_exponential_tail(t: &PhiTable, w: &TailWindow) -> Result<TailFit> {
    let (rows, _, _) = select(t, w, |z_end| (0.25 * z_end).max(2.0))?;
    let f = fit_rows(&rows, f64::sqrt)?;
    Ok(TailFit {
        value: Estimate::new(-f.slope, f.var_slope.sqrt()),
        intercept: f.intercept_estimate(),
        z_min: rows[0].z,
        z_max: rows[rows.len() - 1].z,
        points: rows.len(),
        chi2_per_dof: weighted_chi2(&rows, &f, f64::sqrt),
    })
}

/// Fits a stretched exponential ln f̃ = c0 − β c^b (c = √z) over the
/// window and returns β; b = 1 is [`fit_exponential_tail`], b = 3/2 the
/// white-noise tail exp(−β' c^{3/2}). The automatic z_min is as for b = 1.
pub fn fit_stretched_tail(t: &PhiTable, w: &TailWindow, b: f64) -> Result<TailFit> {
    if !(b.is_finite() && b > 0.0) {
        return Err(invalid(format!("stretching exponent b = {b} must be > 0")));
    }
    let (rows, _, _) = select(t, w, |z_end| (0.25 * z_end).max(2.0))?;
    let x = move |z: f64| z.powf(0.5 * b);
    let f = fit_rows(&rows, x)?;
    Ok(TailFit {
        value: Estimate::new(-f.slope, f.var_slope.sqrt()),
        intercept: f.intercept_estimate(),
        z_min: rows[0].z,
        z_max: rows[rows.len() - 1].z,
        points: rows.len(),
        chi2_per_dof: weighted_chi2(&rows, &f, x),
    })
}

/// Fits ln f̃ = c0 − (d + a) ln c over the window and returns a.
pub fn fit_power_tail(t: &PhiTable, w: &TailWindow) -> Result<TailFit> {
    let (rows, _, _) = select(t, w, |z_end| z_end.sqrt().max(4.0))?;
    let lnc = |z: f64| 0.5 * z.ln();
    let f = fit_rows(&rows, lnc)?;
    Ok(TailFit {
        value: Estimate::new(-f.slope - t.dim as f64, f.var_slope.sqrt()),
        intercept: f.intercept_estimate(),
        z_min: rows[0].z,
        z_max: rows[rows.len() - 1].z,
        points: rows.len(),
        chi2_per_dof: weighted_chi2(&rows, &f, lnc),
    })
}

pub(crate) fn weighted_chi2(rows: &[&PhiRow], f: &LineFit, x: impl Fn(f64) -> f64) -> f64 {
    let chi2: f64 = rows
        .iter()
        .map(|r| {
            let s = r.reduced_stderr / r.reduced;
            ((r.reduced.ln() - f.predict(x(r.z))) / s).powi(2)
        })
        .sum();
    chi2 / (rows.len() as f64 - 2.0)
}

/// The local slope −d ln f̃/d√z at a bin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocalSlope {
    /// Representative z of the bin.
    pub z: f64,
    /// −d ln f̃/d√z with its error.
    pub slope: Estimate,
}

/// Local slope −d ln f̃/d√z: at every significant bin, a weighted line over
/// the significant bins with |√z' − √z| ≤ `half_width` (≥ 3 bins).
pub fn local_slope(t: &PhiTable, half_width: f64, w: &TailWindow) -> Result<Vec<LocalSlope>> {
    if !(half_width.is_finite() && half_width > 0.0) {
        return Err(invalid(format!("half_width = {half_width} must be > 0")));
    }
    w.validate()?;
    let rows: Vec<&PhiRow> = t.rows.iter().filter(|r| w.significant(r)).collect();
    let mut out = Vec::new();
    for r in &rows {
        let u = r.z.sqrt();
        let near: Vec<&PhiRow> = rows
            .iter()
            .copied()
            .filter(|q| (q.z.sqrt() - u).abs() <= half_width)
            .collect();
        if near.len() < 3 {
            continue;
        }
        if let Ok(f) = fit_rows(&near, f64::sqrt) {
            out.push(LocalSlope {
                z: r.z,
                slope: Estimate::new(-f.slope, f.var_slope.sqrt()),
            });
        }
    }
    Ok(out)
}

/// Comparison of a fitted HCS tail slope with β = dβ1/μ2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TailComparison {
    /// Fitted β.
    pub fitted: Estimate,
    /// Theory β = dβ1/μ2 with the error propagated from μ2.
    pub theory: Estimate,
    /// fitted/theory.
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub ratio: f64,
    /// |fitted − theory| in combined standard errors.
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub sigmas: f64,
}

/// Compares a fitted β with the theory β = dβ1/μ2 for a measured μ2
/// (e.g. [`crate::cooling::mu2_from_reduced_haff_a`]) or a theoretical one
/// (stderr 0).
pub fn compare_hcs_theory(d: usize, fitted: Estimate, mu2: Estimate) -> TailComparison {
    let b = granular_kinetics::theory::tail_beta_hcs(d, mu2.value);
    let theory = Estimate::new(b, b * mu2.stderr / mu2.value);
    let s = fitted.stderr.hypot(theory.stderr);
    TailComparison {
        fitted,
        theory,
        ratio: fitted.value / b,
        sigmas: (fitted.value - b).abs() / s,
    }
}

/// A χ² test result.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Chi2Test {
    /// χ².
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub chi2: f64,
    /// Degrees of freedom.
    pub dof: usize,
    /// P(χ²_dof ≥ chi2).
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub p_value: f64,
}

impl Chi2Test {
    /// The test of a χ² statistic with `dof` degrees of freedom (≥ 1).
    pub fn new(chi2: f64, dof: usize) -> Result<Self> {
        if dof == 0 {
            return Err(insufficient("χ² test with no usable bins"));
        }
        let dist = ChiSquared::new(dof as f64).expect("dof > 0");
        Ok(Self {
            chi2,
            dof,
            p_value: dist.sf(chi2),
        })
    }

    /// χ²/dof.
    pub fn chi2_per_dof(&self) -> f64 {
        self.chi2 / self.dof as f64
    }
}

/// χ² of φ against the Maxwellian φ_M over the bins whose Maxwellian
/// expectation is ≥ `min_expected` samples, with the batch-means errors
/// (an empty bin uses the Poisson error of its expectation). dof = bins.
pub fn chi2_vs_maxwellian(t: &PhiTable, min_expected: f64) -> Result<Chi2Test> {
    let n = t.samples as f64;
    let mut chi2 = 0.0;
    let mut dof = 0;
    for r in &t.rows {
        let dz = r.z_hi - r.z_lo;
        let expected = r.maxwell * dz * n;
        if expected < min_expected {
            continue;
        }
        let s = if r.count > 0 && r.stderr > 0.0 {
            r.stderr
        } else {
            expected.sqrt() / (n * dz)
        };
        chi2 += ((r.phi - r.maxwell) / s).powi(2);
        dof += 1;
    }
    Chi2Test::new(chi2, dof)
}
