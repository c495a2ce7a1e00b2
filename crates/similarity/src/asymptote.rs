//! The asymptote of a high-energy tail: the local slope (or exponent) in
//! windows of fixed decades of φ, extrapolated in 1/c beyond the turning
//! point, with its total error and a `converged` flag that can say no.
//!
//! # The model
//! A tail is a straight line ln f̃ = c0 − q·x in the variable x of its
//! [`TailForm`] only asymptotically. Its local quantity q(c) (−d ln f̃/dx,
//! minus d for a power law) approaches q∞ slowly; for hard spheres
//! q(c) = A − κ/c + O(c^{−2}) with the prefactor exponent κ of
//! f̃ ≈ B c^κ e^{−Ac} (docs/TAILS.md); for the Maxwell model's power law the
//! corrections come in powers of 1/c². The analysis models
//! q(c) = q∞ + b1g (+ b2g²) in g = c^{−p} (p = 1, or 2 for the power law,
//! [`TailForm::approach_power`]), i.e. ln f̃ = c0 − q∞x − b1G1(c) − b2G2(c)
//! with dG_i/dx = g^i ([`TailForm::approach_term`]).
//!
//! # Windows
//! The resolved bins (≥ `min_count` samples, relative error ≤ `max_rel`,
//! z ≥ `z_from`, up to the first gap of more than `decades` decades of φ
//! between neighbours) are cut into windows of `decades` decades of φ from the
//! deepest bin resolved to 10 % upwards (W1 the deepest; a window with
//! fewer than 3 bins takes the next decades too). A weighted
//! straight line over each window gives q_k ± σ_k; because least squares is
//! linear in the data, q_k = q∞ + b1ĝ1_k + b2ĝ2_k **exactly** for the model,
//! with ĝ_ik = cov_w(x, G_i)/var_w(x) over the window's bins
//! ([`WindowFit::g1`] ≈ g at the window, [`WindowFit::g2`] ≈ g²).
//! The q_k are fitted by weighted least squares in the ĝ (weights 1/σ_k²).
//!
//! # Errors
//! Every estimate here is linear in ln f̃ of the bins, so its error follows
//! from the covariance of the window values. With the delete-one-block
//! estimates of φ ([`JackknifePhi`], see [`asymptote_jackknife`]) that
//! covariance is the jackknife one (linearised, δ ln φ = δφ/φ) and holds
//! every correlation between bins and windows: in the deep tail a family of
//! tracer copies feeds many neighbouring bins of one block, so the per-bin
//! errors, which are right one by one, overstate the noise of a slope
//! (common-mode fluctuations of a window cancel in it) and understate
//! nothing that a slope sees only through them. Without it ([`asymptote`])
//! the windows are taken as independent with their straight-line errors.
//! The errors of a fit are √max(1, χ²/dof) scaled.
//!
//! # The rule
//! 1. **Turning point.** The second-order model is fitted to the deepest
//!    m windows for the largest m at which it fits (χ² p ≥ 10⁻²). If its b2 is significant
//!    (> 2σ), its extremum ĝ* = −b1/(2b2) lies inside those windows and the
//!    data return from it — the weighted mean of the windows beyond it
//!    (ĝ1 ≤ 2ĝ*/3) lies on the far side of the windows at it (ĝ*/1.25 ≤
//!    ĝ1 ≤ 1.25ĝ*) by more than twice the error of the difference — the
//!    local curve turns there (for hard spheres: the overshoot of the local
//!    slope near c ≈ 6–7), and the **approach** is the windows well beyond
//!    it, ĝ1 ≤ (2/3)ĝ* (c ≥ 1.5c*), where that fit's b2 term is at most a
//!    third of its b1 term (half at the extremum: nearer to it the first
//!    order cannot describe the curve, and an extrapolation from there is
//!    biased by the curvature); otherwise the approach is that whole range.
//! 2. **Extrapolation.** The first-order model over the deepest m ≥ 3
//!    windows of the approach, the largest m at which it fits (p ≥ 10⁻²):
//!    q∞ ± σ (the value and the statistical error, √max(1, χ²/dof) scaled).
//! 3. **Checks.** q∞ must be stable within twice its statistical error
//!    under the next order and under dropping the approach's shallowest
//!    window. *Next order:* with a located turning point, its effect is the
//!    turning fit's curvature b2 (measured where the curve bends, so at
//!    least as strong as in the approach, and well determined) times the
//!    response Σ_k coef_k ĝ2_k of the extrapolation to a b2ĝ2 term — plus
//!    the shift of a second-order fit over the approach itself when that
//!    shift is significant (beyond twice its standard error, propagated
//!    through the covariance: for independent windows Var Δ = σ₂² − σ₁²);
//!    without a turning point, the shift of the second-order fit over the
//!    approach, which must also lie within twice its own error. *Range:*
//!    the shift without the shallowest window, within twice q∞'s error and
//!    twice its own. Finally the deepest window alone must agree with q∞
//!    within twice the error of their difference. `converged` only if the
//!    model fits and all three hold.
//! 4. **Errors.** sys_err is the larger of the next order's effect and the
//!    range shift, and, when not converged, at least the distance from q∞
//!    to the deepest window. Without an extrapolation (fewer than three
//!    windows in the approach, or no fit) the value is the deepest window,
//!    not converged, with sys_err = its distance to the next window.

use crate::error::{insufficient, invalid, Result};
use crate::histogram::{JackknifePhi, PhiRow, PhiTable};
use crate::stats::weighted_least_squares;
use crate::tail::{fit_rows, weighted_chi2, TailFit, TailWindow};
use crate::Estimate;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// The smallest χ² p-value of a model that "fits".
const P_MIN: f64 = 0.01;

/// The approach starts at ĝ1 = (2/3)ĝ* of the turning point ĝ*: there the
/// turning fit's b2ĝ² is a third of its b1ĝ (half at the extremum).
const APPROACH_FROM: f64 = 2.0 / 3.0;

/// The functional form of a high-energy tail, in the variable in which it
/// is a straight line: ln f̃ = c0 − q·x.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TailForm {
    /// f̃ ~ exp(−βc), x = c = √z, q = β (hard-sphere HCS).
    Exponential,
    /// f̃ ~ exp(−β'c^{3/2}), x = c^{3/2} = z^{3/4}, q = β' (white noise).
    Stretched,
    /// f̃ ~ c^{−(d+a)}, x = ln c = ½ ln z, q = a (inelastic Maxwell model;
    /// the straight-line slope is d + a).
    PowerLaw,
}

impl TailForm {
    /// The straight-line variable x(z).
    pub fn x(&self, z: f64) -> f64 {
        match self {
            TailForm::Exponential => z.sqrt(),
            TailForm::Stretched => z.powf(0.75),
            TailForm::PowerLaw => 0.5 * z.ln(),
        }
    }

    /// The inverse of [`Self::x`]: z(x).
    pub fn z_of_x(&self, x: f64) -> f64 {
        match self {
            TailForm::Exponential => x * x,
            TailForm::Stretched => x.powf(4.0 / 3.0),
            TailForm::PowerLaw => (2.0 * x).exp(),
        }
    }

    /// The tail quantity q from the slope s = d ln f̃/dx in dimension d.
    pub(crate) fn quantity(&self, slope: f64, d: usize) -> f64 {
        match self {
            TailForm::PowerLaw => -slope - d as f64,
            _ => -slope,
        }
    }

    /// The power p of the approach variable g = c^{−p} in which the local
    /// quantity is expanded, q(c) = q∞ + b1g + b2g²: p = 1 for the
    /// exponential tails (hard spheres: q = A − κ/c + O(c^{−2}), the
    /// prefactor c^κ) and the stretched one; p = 2 for the power law (the
    /// Maxwell model's corrections to c^{−(d+a)} come in powers of 1/c²:
    /// the next terms of the singular part k^{2s0}(1 + O(k²)) of its
    /// characteristic function, Ernst & Brito 2002).
    pub fn approach_power(&self) -> f64 {
        match self {
            TailForm::PowerLaw => 2.0,
            _ => 1.0,
        }
    }

    /// c at the approach variable g = c^{−p} (see [`Self::approach_power`]).
    pub fn c_of_g(&self, g: f64) -> f64 {
        g.powf(-1.0 / self.approach_power())
    }

    /// The approach term G_i(c) of order i (1 or 2): the function with
    /// dG_i/dx = g^i = c^{−ip}, so that ln f̃ = c0 − q∞x − b1G1 − b2G2 has the
    /// local quantity q(c) = q∞ + b1g + b2g². Exponential (x = c, g = 1/c):
    /// G1 = ln c, G2 = −1/c (so b1 = −κ of the prefactor c^κ); stretched
    /// (x = c^{3/2}, g = 1/c): G1 = 3c^{1/2}, G2 = −3c^{−1/2}; power law
    /// (x = ln c, g = 1/c²): G1 = −1/(2c²), G2 = −1/(4c⁴).
    pub fn approach_term(&self, order: usize, c: f64) -> f64 {
        match (self, order) {
            (TailForm::Exponential, 1) => c.ln(),
            (TailForm::Exponential, _) => -1.0 / c,
            (TailForm::PowerLaw, 1) => -0.5 / (c * c),
            (TailForm::PowerLaw, _) => -0.25 / (c * c).powi(2),
            (TailForm::Stretched, 1) => 3.0 * c.sqrt(),
            (TailForm::Stretched, _) => -3.0 / c.sqrt(),
        }
    }
}

/// A tail quantity with every error that can be estimated: the statistical
/// error of the extrapolation and the systematic error of the model and the
/// range (see [`asymptote`]), and whether the approach has converged. Not
/// converged means: the value is the best extrapolation the data allow,
/// but the data do not show that it is the asymptote.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TailNumber {
    /// The value (q∞ of the extrapolation, or the deepest window).
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub value: f64,
    /// Statistical error (one σ, from the batch-means errors of the bins).
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub stat_err: f64,
    /// Systematic error (model, range, distance to the deepest window).
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub sys_err: f64,
    /// True if the extrapolation passed every check of [`asymptote`].
    pub converged: bool,
}

impl TailNumber {
    /// √(stat² + sys²).
    pub fn total_err(&self) -> f64 {
        self.stat_err.hypot(self.sys_err)
    }

    /// |value − exact| in units of the total error.
    pub fn sigmas_from(&self, exact: f64) -> f64 {
        (self.value - exact).abs() / self.total_err()
    }

    /// |value − other| in units of the total error combined with the
    /// other value's standard error.
    pub fn sigmas_from_estimate(&self, other: Estimate) -> f64 {
        (self.value - other.value).abs() / self.total_err().hypot(other.stderr)
    }
}

/// Options of [`asymptote`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AsymptoteOptions {
    /// Decades of φ per window (≥ 0.5).
    pub decades: f64,
    /// Bins below this z are not used.
    pub z_from: f64,
    /// Minimum raw samples of a resolved bin.
    pub min_count: u64,
    /// Maximum relative error of a resolved bin.
    pub max_rel: f64,
}

impl Default for AsymptoteOptions {
    /// One-decade windows above z = 2, bins with ≥ 10 samples and ≤ 30 % error.
    fn default() -> Self {
        Self {
            decades: 1.0,
            z_from: 2.0,
            min_count: 10,
            max_rel: 0.3,
        }
    }
}

/// One window's straight-line fit and its abscissas in the approach model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WindowFit {
    /// The straight-line fit over the window (`value` is q_k).
    pub fit: TailFit,
    /// ĝ1 = cov_w(x, G1)/var_w(x): the window's effective approach variable
    /// g = c^{−p} (1/c; 1/c² for the power law; q_k = q∞ + b1ĝ1 + b2ĝ2
    /// exactly for the model of [`asymptote`]).
    pub g1: f64,
    /// ĝ2, the window's effective g².
    pub g2: f64,
}

/// A fit of the window values q_k = q∞ + b1ĝ1_k (+ b2ĝ2_k).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Extrapolation {
    /// 1: q∞ + b1g; 2: + b2g² (g = c^{−p}, [`TailForm::approach_power`]).
    pub order: usize,
    /// The deepest `windows` windows were fitted.
    pub windows: usize,
    /// q∞ (error √max(1, χ²/dof) scaled).
    pub value: Estimate,
    /// b1 (for the exponential form, −κ of the prefactor c^κ).
    pub b1: Estimate,
    /// b2 (second order only).
    pub b2: Option<Estimate>,
    /// χ² of the window values against the model.
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub chi2: f64,
    /// Degrees of freedom.
    pub dof: usize,
    /// P(χ²_dof ≥ chi2).
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub p_value: f64,
    /// The largest ĝ1 (the shallowest window's g) fitted.
    pub g_max: f64,
    /// The smallest ĝ1 (the deepest window's g) fitted.
    pub g_min: f64,
}

impl Extrapolation {
    /// True if the model fits (χ² p ≥ 10⁻²).
    pub fn fits(&self) -> bool {
        self.p_value >= P_MIN
    }
}

/// The checks behind `converged` (see [`asymptote`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Checks {
    /// An extrapolation exists (≥ 3 windows in the approach) and its model
    /// fits the windows.
    pub model_fits: bool,
    /// The next order moves q∞ by at most twice q∞'s statistical error
    /// (see [`asymptote`]).
    pub next_order_stable: bool,
    /// Dropping the shallowest window moves q∞ by at most twice q∞'s
    /// statistical error (and twice the shift's own error).
    pub range_stable: bool,
    /// The deepest window agrees with q∞ within twice its error.
    pub deepest_agrees: bool,
}

impl Checks {
    /// All checks hold.
    pub fn all(&self) -> bool {
        self.model_fits && self.next_order_stable && self.range_stable && self.deepest_agrees
    }
}

/// The asymptotic analysis of a tail (see [`asymptote`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Asymptote {
    /// The form fitted.
    pub form: TailForm,
    /// The tail quantity (β, β' or a) with its total error.
    pub number: TailNumber,
    /// The fits over the windows of `decades` decades of φ, deepest first.
    pub windows: Vec<WindowFit>,
    /// c at the located turning point of the local curve (None: none
    /// located within the data).
    pub turning_point: Option<f64>,
    /// Windows in the approach (beyond the turning point), from the deepest.
    pub approach_windows: usize,
    /// The first-order extrapolation over the approach (the value).
    pub first: Option<Extrapolation>,
    /// The same windows with the second order.
    pub second: Option<Extrapolation>,
    /// The first order without the approach's shallowest window.
    pub reduced: Option<Extrapolation>,
    /// The second-order fit over the widest range it fits, which locates
    /// the turning point.
    pub wide: Option<Extrapolation>,
    /// The checks behind `number.converged`.
    pub checks: Checks,
    /// ln f̃ = intercept − q∞x − b1G1(c) through the approach's bins (for
    /// drawing the extrapolated asymptote; NaN without an extrapolation).
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub intercept: f64,
    /// Decades of φ per window.
    pub decades: f64,
    /// The spatial dimension (the power law's straight-line slope is d + a).
    pub dim: usize,
}

impl Asymptote {
    /// ln f̃ of the first-order model at z (NaN without an extrapolation).
    pub fn model_ln_reduced(&self, z: f64) -> f64 {
        let Some(f) = self.first else {
            return f64::NAN;
        };
        let c = z.sqrt();
        let dx = match self.form {
            TailForm::PowerLaw => f.value.value + self.dim as f64,
            _ => f.value.value,
        };
        self.intercept - dx * self.form.x(z) - f.b1.value * self.form.approach_term(1, c)
    }

    /// One line: what was extrapolated, from where, and the verdict.
    pub fn describe(&self, name: &str) -> String {
        let n = self.number;
        let head = format!(
            "{name} = {:.4} ± {:.4} (stat) ± {:.4} (sys)",
            n.value, n.stat_err, n.sys_err
        );
        let verdict = if n.converged {
            "converged".to_string()
        } else {
            let mut why = Vec::new();
            let c = self.checks;
            if !c.model_fits {
                why.push("no extrapolation fits");
            }
            if c.model_fits && !c.next_order_stable {
                why.push("the next order moves it");
            }
            if c.model_fits && !c.range_stable {
                why.push("the range moves it");
            }
            if c.model_fits && !c.deepest_agrees {
                why.push("the deepest window disagrees");
            }
            format!("NOT converged ({})", why.join(", "))
        };
        let from = match self.first {
            Some(f) => format!(
                "{name}∞ + b/c{} extrapolated from {} windows of {} decades of φ at c = {:.1}–{:.1}{} (b = {:.3} ± {:.3}, χ² = {:.1}/{})",
                if self.form.approach_power() == 2.0 { "²" } else { "" },
                f.windows,
                self.decades,
                self.form.c_of_g(f.g_max),
                self.form.c_of_g(f.g_min),
                match self.turning_point {
                    Some(c) => format!(", beyond the turning point at c = {c:.1}"),
                    None => String::new(),
                },
                f.b1.value,
                f.b1.stderr,
                f.chi2,
                f.dof
            ),
            None => format!(
                "the deepest of {} windows of {} decades of φ (too few beyond the turning point to extrapolate)",
                self.windows.len(),
                self.decades
            ),
        };
        format!("{head}, {verdict}: {from}")
    }
}

/// The asymptote of the tail of `t` in the given form, with the windows
/// taken as independent (see the module docs for the rule; prefer
/// [`asymptote_jackknife`] when the blocks are at hand).
pub fn asymptote(t: &PhiTable, form: TailForm, o: &AsymptoteOptions) -> Result<Asymptote> {
    analyse(t, None, form, o)
}

/// The asymptote of the tail of `t` with every error from the delete-one-
/// block estimates `jk` of the same bins (see the module docs).
pub fn asymptote_jackknife(
    t: &PhiTable,
    jk: &JackknifePhi,
    form: TailForm,
    o: &AsymptoteOptions,
) -> Result<Asymptote> {
    if jk.len() < 2 || jk.phi.iter().any(|p| p.len() < t.rows.len()) {
        return Err(invalid(format!(
            "jackknife of {} estimates does not cover the {} bins of the table",
            jk.len(),
            t.rows.len()
        )));
    }
    analyse(t, Some(jk), form, o)
}

/// A square covariance matrix of the window values (row-major).
struct Cov {
    n: usize,
    m: Vec<f64>,
}

impl Cov {
    /// uᵀ C v over the first `u.len()` (= `v.len()`) windows.
    fn quad(&self, u: &[f64], v: &[f64]) -> f64 {
        let mut s = 0.0;
        for (a, &ua) in u.iter().enumerate() {
            if ua == 0.0 {
                continue;
            }
            for (b, &vb) in v.iter().enumerate() {
                s += ua * self.m[a * self.n + b] * vb;
            }
        }
        s
    }

    fn var(&self, k: usize) -> f64 {
        self.m[k * self.n + k]
    }
}

/// A fit of the window values with the coefficients that make its q∞ a
/// linear function of them (q∞ = Σ_k coef_k q_k).
#[derive(Clone)]
struct Fitted {
    ex: Extrapolation,
    coef: Vec<f64>,
}

fn analyse(
    t: &PhiTable,
    jk: Option<&JackknifePhi>,
    form: TailForm,
    o: &AsymptoteOptions,
) -> Result<Asymptote> {
    if !(o.decades.is_finite() && o.decades >= 0.5) {
        return Err(invalid(format!(
            "window of {} decades must be ≥ 0.5",
            o.decades
        )));
    }
    let w = TailWindow {
        z_min: Some(o.z_from.max(0.0)),
        z_max: None,
        min_count: o.min_count,
        max_rel: o.max_rel,
    };
    w.validate()?;
    // resolved bins with their index in the table, up to the first gap of
    // more than a window's decades of φ between neighbouring resolved bins
    // (scattered deep bins beyond such a gap come from a few families and
    // are not a tail to fit)
    let k = 10f64.powf(o.decades);
    let mut rows: Vec<(usize, &PhiRow)> = Vec::new();
    for (j, r) in t.rows.iter().enumerate() {
        if !(r.z >= o.z_from && w.significant(r)) {
            continue;
        }
        if rows.last().is_some_and(|(_, p)| p.phi > k * r.phi) {
            break;
        }
        rows.push((j, r));
    }
    // the deep end: the smallest φ resolved to 10 % (the deepest window
    // then takes every resolved bin from there on)
    let phi_end = rows
        .iter()
        .filter(|(_, r)| r.stderr <= 0.1 * r.phi)
        .map(|(_, r)| r.phi)
        .fold(f64::INFINITY, f64::min);
    if !phi_end.is_finite() {
        return Err(insufficient("no tail bins resolved to 10 %"));
    }
    let phi_top = rows.iter().map(|(_, r)| r.phi).fold(0.0, f64::max);
    let mut windows_rows: Vec<Vec<(usize, &PhiRow)>> = Vec::new();
    let mut hi = phi_end * k;
    let mut lo = 0.0;
    while lo < phi_top {
        let mut win: Vec<(usize, &PhiRow)> = rows
            .iter()
            .copied()
            .filter(|(_, r)| r.phi > lo && r.phi <= hi)
            .collect();
        if win.len() < 3 {
            // sparse resolved bins (a deep end of scattered bins, coarse
            // logarithmic bins): the window takes the next decades too
            if hi >= phi_top {
                break;
            }
            hi *= k;
            continue;
        }
        win.sort_by(|a, b| a.1.z.total_cmp(&b.1.z));
        windows_rows.push(win);
        lo = hi;
        hi *= k;
    }
    if windows_rows.len() < 2 {
        return Err(insufficient(format!(
            "the resolved tail spans fewer than two windows of {} decades with ≥ 3 bins each",
            o.decades
        )));
    }
    let n = windows_rows.len();
    let mut windows = Vec::with_capacity(n);
    let mut coefs = Vec::with_capacity(n);
    for r in &windows_rows {
        let (wf, c) = window_fit(r, form, t.dim)?;
        windows.push(wf);
        coefs.push(c);
    }
    // the covariance of the window values
    let cov = match jk {
        Some(jk) => {
            let dq: Vec<Vec<f64>> = coefs.iter().map(|c| jackknife_deltas(t, jk, c)).collect();
            let mut m = vec![0.0; n * n];
            for a in 0..n {
                for b in 0..=a {
                    let c = JackknifePhi::covariance(&dq[a], &dq[b]);
                    m[a * n + b] = c;
                    m[b * n + a] = c;
                }
            }
            // the windows' own errors become the jackknife ones
            for (a, wf) in windows.iter_mut().enumerate() {
                wf.fit.value.stderr = m[a * n + a].max(0.0).sqrt();
            }
            m
        }
        None => {
            let mut m = vec![0.0; n * n];
            for (a, wf) in windows.iter().enumerate() {
                m[a * n + a] = wf.fit.value.stderr.powi(2);
            }
            m
        }
    };
    if (0..n).any(|k| !(cov[k * n + k] > 0.0 && cov[k * n + k].is_finite())) {
        return Err(insufficient(
            "a tail window has no error (too few blocks or samples in it)",
        ));
    }
    let cov = Cov { n, m: cov };
    let mut a = decide(form, windows, &cov, o.decades, t.dim);
    if let Some(f) = a.first {
        a.intercept = approach_intercept(&windows_rows[..f.windows], form, t.dim, &f);
    }
    Ok(a)
}

/// The asymptote from given window values `windows` (deepest first) with
/// the covariance `cov` of their q_k (row-major, n × n): the rule of the
/// module docs without the bins (`intercept` is NaN). Errors: a covariance
/// of the wrong size or without positive variances.
pub fn asymptote_of_windows(
    form: TailForm,
    windows: Vec<WindowFit>,
    cov: Vec<f64>,
    decades: f64,
    dim: usize,
) -> Result<Asymptote> {
    let n = windows.len();
    if n < 2 || cov.len() != n * n {
        return Err(invalid(format!(
            "{n} windows need ≥ 2 windows and an {n} × {n} covariance, got {} entries",
            cov.len()
        )));
    }
    if (0..n).any(|k| !(cov[k * n + k] > 0.0 && cov[k * n + k].is_finite())) {
        return Err(insufficient("a tail window has no error"));
    }
    Ok(decide(form, windows, &Cov { n, m: cov }, decades, dim))
}

/// Steps 1–4 of the rule on the window values.
fn decide(
    form: TailForm,
    windows: Vec<WindowFit>,
    cov: &Cov,
    decades: f64,
    dim: usize,
) -> Asymptote {
    let n = windows.len();
    // 1. the widest range of the second-order model, and the turning point
    let mut wide: Option<Fitted> = None;
    for m in 4..=n {
        if let Some(f) = extrapolate(&windows[..m], cov, 2).filter(|f| f.ex.fits()) {
            wide = Some(f);
        }
    }
    let turning = wide.as_ref().and_then(|f| {
        let b2 = f.ex.b2?;
        if b2.value.abs() <= 2.0 * b2.stderr || b2.stderr.is_nan() {
            return None;
        }
        let g = -f.ex.b1.value / (2.0 * b2.value);
        if !(g > f.ex.g_min && g < f.ex.g_max) {
            return None;
        }
        // the data must really turn: the windows beyond it (those of the
        // approach, ĝ1 ≤ 2ĝ*/3) lie on the far side of the windows at the
        // extremum (ĝ*/1.25 ≤ ĝ1 ≤ 1.25ĝ*) by more than twice the error of
        // the difference of their weighted means (a flattening approach
        // with noise puts a spurious extremum inside the data)
        let mean = |sel: &dyn Fn(f64) -> bool| -> Option<(f64, Vec<f64>)> {
            let mut u = vec![0.0; f.ex.windows];
            let mut sw = 0.0;
            for (k, w) in windows[..f.ex.windows].iter().enumerate() {
                if sel(w.g1) {
                    u[k] = 1.0 / cov.var(k);
                    sw += u[k];
                }
            }
            (sw > 0.0).then(|| {
                u.iter_mut().for_each(|x| *x /= sw);
                let m = u
                    .iter()
                    .zip(&windows)
                    .map(|(a, w)| a * w.fit.value.value)
                    .sum();
                (m, u)
            })
        };
        let (top, ut) = mean(&|x| x >= g / 1.25 && x <= 1.25 * g)?;
        let (deep, ud) = mean(&|x| x <= APPROACH_FROM * g)?;
        let u: Vec<f64> = ut.iter().zip(&ud).map(|(a, b)| a - b).collect();
        let err = cov.quad(&u, &u).max(0.0).sqrt();
        // a maximum (b2 < 0) returns downwards, a minimum upwards
        let back = if b2.value < 0.0 {
            top - deep
        } else {
            deep - top
        };
        (back > 2.0 * err).then_some(g)
    });
    // beyond the turning point, where the turning fit's second-order term
    // is at most a third of its first (ĝ1 ≤ 2ĝ*/3, c ≥ 1.5 c*): nearer
    // to the extremum the first order cannot describe the curve
    let approach = match turning {
        Some(g) => windows
            .iter()
            .take_while(|w| w.g1 <= APPROACH_FROM * g)
            .count(),
        None => wide.as_ref().map_or(n, |f| f.ex.windows),
    };
    // 2. the first-order extrapolation over the approach
    let mut first: Option<Fitted> = None;
    for m in 3..=approach {
        if let Some(f) = extrapolate(&windows[..m], cov, 1).filter(|f| f.ex.fits()) {
            first = Some(f);
        }
    }
    let deepest = windows[0].fit.value;
    let (number, second, reduced, checks) = match &first {
        Some(f) => {
            let m = f.ex.windows;
            let second = (m >= 4)
                .then(|| extrapolate(&windows[..m], cov, 2))
                .flatten();
            let reduced = (m >= 4)
                .then(|| extrapolate(&windows[..m - 1], cov, 1))
                .flatten();
            let v = f.ex.value.value;
            // the shift of an alternative and its standard error through
            // the covariance (coefficient vectors padded to m windows)
            let shift = |alt: &Option<Fitted>| {
                alt.as_ref().map(|a| {
                    let mut u = f.coef.clone();
                    for (x, c) in u.iter_mut().zip(&a.coef) {
                        *x -= c;
                    }
                    (
                        (a.ex.value.value - v).abs(),
                        cov.quad(&u, &u).max(0.0).sqrt(),
                    )
                })
            };
            let (s2, sr) = (shift(&second), shift(&reduced));
            let e1 = f.ex.value.stderr;
            // a shift beyond twice its own standard error is a significant
            // model (or range) dependence
            let significant = |s: Option<(f64, f64)>| s.is_some_and(|(d, e)| d > 2.0 * e);
            // the next order's effect on q∞: with a located turning point,
            // the curvature b2 of the turning fit (measured where the curve
            // bends, so at least as strong as in the approach) times the
            // response Σ_k coef_k ĝ2_k of this extrapolation to a b2ĝ2 term;
            // without one, the shift of the second order over the approach
            let bias = match (turning, wide.as_ref().and_then(|w| w.ex.b2)) {
                (Some(_), Some(b2)) => {
                    let response: f64 = f.coef.iter().zip(&windows).map(|(c, w)| c * w.g2).sum();
                    Some((b2.value * response).abs())
                }
                _ => None,
            };
            let next_order = match bias {
                Some(b) => b.max(if significant(s2) {
                    s2.map_or(0.0, |x| x.0)
                } else {
                    0.0
                }),
                None => s2.map_or(f64::INFINITY, |x| x.0),
            };
            let next_order_stable = match bias {
                Some(_) => next_order <= 2.0 * e1,
                None => s2.is_some_and(|(d, e)| d <= 2.0 * e1 && d <= 2.0 * e),
            };
            let range = sr.map_or(f64::INFINITY, |x| x.0);
            let range_stable = sr.is_some_and(|(d, e)| d <= 2.0 * e1 && d <= 2.0 * e);
            // the deepest window against q∞: e_1 − coef
            let mut u: Vec<f64> = f.coef.iter().map(|c| -c).collect();
            u[0] += 1.0;
            let d_err = cov.quad(&u, &u).max(0.0).sqrt();
            let checks = Checks {
                model_fits: f.ex.fits(),
                next_order_stable,
                range_stable,
                deepest_agrees: (deepest.value - v).abs() <= 2.0 * d_err,
            };
            let converged = checks.all();
            let spread = [next_order, range]
                .into_iter()
                .filter(|x| x.is_finite())
                .fold(0.0, f64::max);
            let sys = if converged {
                spread
            } else {
                spread.max((deepest.value - v).abs())
            };
            (
                TailNumber {
                    value: v,
                    stat_err: f.ex.value.stderr,
                    sys_err: sys,
                    converged,
                },
                second.map(|f| f.ex),
                reduced.map(|f| f.ex),
                checks,
            )
        }
        None => {
            let next = windows[1].fit.value;
            (
                TailNumber {
                    value: deepest.value,
                    stat_err: deepest.stderr,
                    sys_err: (deepest.value - next.value).abs(),
                    converged: false,
                },
                None,
                None,
                Checks::default(),
            )
        }
    };
    Asymptote {
        form,
        number,
        windows,
        turning_point: turning.map(|g| form.c_of_g(g)),
        approach_windows: approach,
        first: first.map(|f| f.ex),
        second,
        reduced,
        wide: wide.map(|f| f.ex),
        checks,
        intercept: f64::NAN,
        decades,
        dim,
    }
}

/// δq per deleted block of a window value with slope coefficients `coef`
/// (bin index, a_j): −Σ_j a_j δ ln φ_j, linearised (δ ln φ = δφ/φ).
fn jackknife_deltas(t: &PhiTable, jk: &JackknifePhi, coef: &[(usize, f64)]) -> Vec<f64> {
    jk.phi
        .iter()
        .map(|p| {
            -coef
                .iter()
                .map(|&(j, a)| a * (p[j] - t.rows[j].phi) / t.rows[j].phi)
                .sum::<f64>()
        })
        .collect()
}

/// The tail quantity of one window [z_min, z_max] (the resolved bins of
/// `o` in it, at least 3): the straight-line fit of the form's variable,
/// with the jackknife error if `jk` is given (else the least-squares one
/// from the per-bin errors). The building block of [`asymptote`], for a
/// range chosen by the caller.
pub fn window_over(
    t: &PhiTable,
    jk: Option<&JackknifePhi>,
    form: TailForm,
    z_min: f64,
    z_max: f64,
    o: &AsymptoteOptions,
) -> Result<WindowFit> {
    let w = TailWindow {
        z_min: Some(z_min),
        z_max: Some(z_max),
        min_count: o.min_count,
        max_rel: o.max_rel,
    };
    w.validate()?;
    let rows: Vec<(usize, &PhiRow)> = t
        .rows
        .iter()
        .enumerate()
        .filter(|(_, r)| r.z >= z_min && r.z <= z_max && w.significant(r))
        .collect();
    if rows.len() < 3 {
        return Err(insufficient(format!(
            "the window [{z_min}, {z_max}] holds {} resolved bins, need ≥ 3",
            rows.len()
        )));
    }
    let (mut wf, coef) = window_fit(&rows, form, t.dim)?;
    if let Some(jk) = jk {
        let d = jackknife_deltas(t, jk, &coef);
        wf.fit.value.stderr = JackknifePhi::covariance(&d, &d).max(0.0).sqrt();
    }
    Ok(wf)
}

/// The straight-line fit of one window, its abscissas ĝ1, ĝ2, and the
/// coefficients (bin index, a_j) of its slope Σ_j a_j ln f̃_j.
fn window_fit(
    rows: &[(usize, &PhiRow)],
    form: TailForm,
    d: usize,
) -> Result<(WindowFit, Vec<(usize, f64)>)> {
    let x = |z: f64| form.x(z);
    let plain: Vec<&PhiRow> = rows.iter().map(|(_, r)| *r).collect();
    let f = fit_rows(&plain, x)?;
    let ws: Vec<f64> = plain
        .iter()
        .map(|r| (r.reduced / r.reduced_stderr).powi(2))
        .collect();
    let xs: Vec<f64> = plain.iter().map(|r| x(r.z)).collect();
    let sw: f64 = ws.iter().sum();
    let xm = xs.iter().zip(&ws).map(|(x, w)| x * w).sum::<f64>() / sw;
    let vx: f64 = xs.iter().zip(&ws).map(|(x, w)| w * (x - xm).powi(2)).sum();
    let g = |order: usize| {
        let h: Vec<f64> = plain
            .iter()
            .map(|r| form.approach_term(order, r.z.sqrt()))
            .collect();
        let hm = h.iter().zip(&ws).map(|(h, w)| h * w).sum::<f64>() / sw;
        xs.iter()
            .zip(&h)
            .zip(&ws)
            .map(|((x, h), w)| w * (x - xm) * (h - hm))
            .sum::<f64>()
            / vx
    };
    let coef = rows
        .iter()
        .zip(xs.iter().zip(&ws))
        .map(|(&(j, _), (x, w))| (j, w * (x - xm) / vx))
        .collect();
    Ok((
        WindowFit {
            fit: TailFit {
                value: Estimate::new(form.quantity(f.slope, d), f.var_slope.sqrt()),
                intercept: f.intercept_estimate(),
                z_min: plain[0].z,
                z_max: plain[plain.len() - 1].z,
                points: plain.len(),
                chi2_per_dof: weighted_chi2(&plain, &f, x),
            },
            g1: g(1),
            g2: g(2),
        },
        coef,
    ))
}

/// The weighted least-squares fit (weights 1/C_kk) of the window values of
/// `w` to q∞ + b1ĝ1 (+ b2ĝ2), with errors through the covariance `cov`;
/// None if it cannot be made (too few windows, a singular design).
fn extrapolate(w: &[WindowFit], cov: &Cov, order: usize) -> Option<Fitted> {
    let k = order + 1;
    if w.len() < k + 1 {
        return None;
    }
    let design: Vec<Vec<f64>> = w
        .iter()
        .map(|w| {
            let mut row = vec![1.0, w.g1];
            if order == 2 {
                row.push(w.g2);
            }
            row
        })
        .collect();
    let y: Vec<f64> = w.iter().map(|w| w.fit.value.value).collect();
    let wt: Vec<f64> = (0..w.len()).map(|a| 1.0 / cov.var(a)).collect();
    let f = weighted_least_squares(&design, &y, &wt).ok()?;
    let dof = f.dof();
    let scale = (f.chi2 / dof as f64).max(1.0);
    let p_value = ChiSquared::new(dof as f64).ok()?.sf(f.chi2);
    // p_b = Σ_a [(XᵀWX)⁻¹ Xᵀ W]_ba y_a
    let coef_of = |b: usize| -> Vec<f64> {
        design
            .iter()
            .zip(&wt)
            .map(|(row, &wa)| (0..k).map(|c| f.cov[b * k + c] * row[c]).sum::<f64>() * wa)
            .collect()
    };
    let err = |c: &[f64]| (cov.quad(c, c).max(0.0) * scale).sqrt();
    let coefs: Vec<Vec<f64>> = (0..k).map(coef_of).collect();
    let est = |b: usize| Estimate::new(f.params[b], err(&coefs[b]));
    Some(Fitted {
        ex: Extrapolation {
            order,
            windows: w.len(),
            value: est(0),
            b1: est(1),
            b2: (order == 2).then(|| est(2)),
            chi2: f.chi2,
            dof,
            p_value,
            g_max: w.iter().map(|w| w.g1).fold(f64::MIN, f64::max),
            g_min: w.iter().map(|w| w.g1).fold(f64::MAX, f64::min),
        },
        coef: coefs.into_iter().next().expect("k ≥ 1"),
    })
}

/// The weighted mean of ln f̃ + (q∞ [+ d])x + b1G1 over the bins of the
/// windows `rows`: the intercept of the extrapolated model through them.
fn approach_intercept(
    rows: &[Vec<(usize, &PhiRow)>],
    form: TailForm,
    d: usize,
    f: &Extrapolation,
) -> f64 {
    let slope = match form {
        TailForm::PowerLaw => f.value.value + d as f64,
        _ => f.value.value,
    };
    let (mut s, mut sw) = (0.0, 0.0);
    for (_, r) in rows.iter().flatten() {
        let w = (r.reduced / r.reduced_stderr).powi(2);
        let y =
            r.reduced.ln() + slope * form.x(r.z) + f.b1.value * form.approach_term(1, r.z.sqrt());
        s += w * y;
        sw += w;
    }
    s / sw
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The window abscissas are exact: a tail that is exactly
    /// ln f̃ = c0 − q∞x − b1G1 − b2G2 gives q_k = q∞ + b1ĝ1 + b2ĝ2 in every
    /// window, and ĝ1 ≈ g = c^{−p} at the window's centre.
    #[test]
    fn window_abscissas_are_exact_for_the_model() {
        for form in [
            TailForm::Exponential,
            TailForm::PowerLaw,
            TailForm::Stretched,
        ] {
            let (q, b1, b2) = (5.0, 0.8, -2.0);
            let rows: Vec<PhiRow> = (0..12)
                .map(|i| {
                    let c = 8.0 + 0.1 * i as f64;
                    let z = c * c;
                    let dshift = if form == TailForm::PowerLaw { 3.0 } else { 0.0 };
                    let lnf = 1.0
                        - (q + dshift) * form.x(z)
                        - b1 * form.approach_term(1, c)
                        - b2 * form.approach_term(2, c);
                    let f = lnf.exp();
                    PhiRow {
                        z_lo: z,
                        z_hi: z,
                        z,
                        count: 100,
                        phi: f,
                        stderr: 0.05 * f,
                        reduced: f,
                        reduced_stderr: 0.05 * f,
                        maxwell: 0.0,
                        ratio_to_maxwell: f64::NAN,
                        ratio_stderr: f64::NAN,
                    }
                })
                .collect();
            let refs: Vec<(usize, &PhiRow)> = rows.iter().enumerate().collect();
            let (w, _) = window_fit(&refs, form, 3).unwrap();
            let pred = q + b1 * w.g1 + b2 * w.g2;
            assert!(
                (w.fit.value.value - pred).abs() < 1e-9,
                "{form:?}: window q {} vs model {pred}",
                w.fit.value.value
            );
            let g = 8.55f64.powf(-form.approach_power());
            assert!(
                (w.g1 / g - 1.0).abs() < 0.02,
                "{form:?}: ĝ1 = {} vs {g}",
                w.g1
            );
        }
    }

    /// Window values q_k ± σ_k at the window centres c_k (ĝ1 = 1/c,
    /// ĝ2 = 1/c²), independent.
    fn windows_at(points: &[(f64, f64, f64)]) -> (Vec<WindowFit>, Vec<f64>) {
        windows_at_power(points, 1.0)
    }

    /// The same with ĝ1 = c^{−p}, ĝ2 = c^{−2p}.
    fn windows_at_power(points: &[(f64, f64, f64)], p: f64) -> (Vec<WindowFit>, Vec<f64>) {
        let n = points.len();
        let mut cov = vec![0.0; n * n];
        let w = points
            .iter()
            .enumerate()
            .map(|(k, &(c, q, e))| {
                cov[k * n + k] = e * e;
                WindowFit {
                    fit: TailFit {
                        value: Estimate::new(q, e),
                        intercept: Estimate::new(0.0, 0.0),
                        z_min: (c - 0.4) * (c - 0.4),
                        z_max: (c + 0.4) * (c + 0.4),
                        points: 9,
                        chi2_per_dof: 1.0,
                    },
                    g1: c.powf(-p),
                    g2: c.powf(-2.0 * p),
                }
            })
            .collect();
        (w, cov)
    }

    /// The asymptotic value of the d = 3, r = 0.5 hard-sphere HCS tail with
    /// the measured μ2 (dβ1/μ2, `granular tail --deep --seed 23`).
    const A_INF: f64 = 4.970;

    /// The windows that the old plateau rule called "converged, β = 5.0499
    /// ± 0.0038 ± 0.0000 (sys)", 21 total errors from A∞ (issue 20; deepest
    /// first, `granular tail --deep --dim 3 --restitution 0.5 --seed 23`):
    /// the rule must not call them converged with sys_err 0, and whatever it
    /// calls them must hold A∞ within 3 total errors (it rejects the plateau
    /// mean 5.050 ± 0.004).
    #[test]
    fn the_plateau_that_hid_a_slow_approach_is_not_a_precise_answer() {
        let (w, cov) = windows_at(&[
            (10.8, 4.976, 0.062),
            (9.85, 5.043, 0.022),
            (8.9, 5.060, 0.014),
            (7.95, 5.053, 0.012),
            (7.05, 5.050, 0.009),
            (6.1, 5.054, 0.007),
            (5.15, 5.044, 0.007),
            (4.2, 4.983, 0.0057),
            (3.2, 4.730, 0.0195),
        ]);
        let a = asymptote_of_windows(TailForm::Exponential, w, cov, 2.0, 3).unwrap();
        let n = a.number;
        println!("{}", a.describe("β"));
        assert!(!(n.converged && n.sys_err == 0.0), "{n:?}");
        assert!(n.sigmas_from(A_INF) < 3.0, "{n:?} vs {A_INF}");
        assert!(n.sigmas_from(5.050) > 0.0);
    }

    /// Synthetic window values of q(c) from c = 25 down to 3 in steps of
    /// 0.9, with the deep sampler's growing errors (0.004 (c/4)^1.6, as in
    /// a deep run) and Gaussian noise (fixed seed).
    fn synthetic(q: impl Fn(f64) -> f64, seed: u64) -> Vec<(f64, f64, f64)> {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut pts = Vec::new();
        let mut c = 25.0;
        while c > 3.0 {
            let e = 0.004 * (c / 4.0f64).powf(1.6);
            let noise: f64 = StandardNormal.sample(&mut rng);
            pts.push((c, q(c) + e * noise, e));
            c -= 0.9;
        }
        pts
    }

    /// A synthetic hard-sphere approach with the theory's leading term,
    /// q(c) = A∞ + 0.867/c − 2/c² (κ = −0.867 at d = 3, r = 0.5; maximum
    /// 5.064 at c = 4.6): the turning point is found, the extrapolation
    /// converges, holds A∞ within 3 total errors and is informative (total
    /// error < 1 %; the overshoot's maximum, the plateau-like answer, lies
    /// more than 1.5 of them away). The same curve seen
    /// only up to c = 4.3 (still rising: a shallow direct run) is not
    /// converged.
    #[test]
    fn a_slow_approach_beyond_the_turning_point_is_extrapolated() {
        let q = |c: f64| A_INF + 0.867 / c - 2.0 / (c * c);
        for seed in [11, 12, 13] {
            let pts = synthetic(q, seed);
            let (w, cov) = windows_at(&pts);
            let a = asymptote_of_windows(TailForm::Exponential, w, cov, 2.0, 3).unwrap();
            let n = a.number;
            println!("seed {seed}: {}", a.describe("β"));
            let t = a.turning_point.expect("a turning point");
            assert!((t - 4.6).abs() < 1.0, "turning point at c = {t}");
            assert!(n.converged, "{a:?}");
            assert!(n.sigmas_from(A_INF) < 3.0, "{n:?}");
            // informative: total error below 1 % (the overshoot's maximum
            // lies 2–4 of them away)
            assert!(n.total_err() < 0.05, "{n:?}");
            assert!(n.sigmas_from(5.064) > 1.5, "{n:?}");
            // the shallow part only: still rising, no asymptote in sight
            let shallow: Vec<(f64, f64, f64)> = pts.iter().copied().filter(|p| p.0 < 4.4).collect();
            let (w, cov) = windows_at(&shallow);
            let a = asymptote_of_windows(TailForm::Exponential, w, cov, 1.0, 3).unwrap();
            assert!(!a.number.converged, "{a:?}");
        }
    }

    /// A strongly curved approach, q(c) = A∞ + 1.3/c − 4.5/c² (maximum
    /// 5.064 at c = 6.9, like the measured overshoot), where the first order
    /// over c = 7–25 is biased by +0.05 (2.7σ of its statistical error): the
    /// rule must keep the biased windows out or expose them by the second
    /// order: whether converged or not, the total error holds A∞ within 3
    /// and sys_err is not 0 — never a precise wrong number.
    #[test]
    fn a_curved_approach_is_not_called_precise() {
        let q = |c: f64| A_INF + 1.3 / c - 4.5 / (c * c);
        for seed in [11, 12, 13] {
            let (w, cov) = windows_at(&synthetic(q, seed));
            let a = asymptote_of_windows(TailForm::Exponential, w, cov, 2.0, 3).unwrap();
            let n = a.number;
            println!("seed {seed}: {}", a.describe("β"));
            assert!(n.sigmas_from(A_INF) < 3.0, "{n:?}");
            assert!(n.sys_err > 0.0);
        }
    }

    /// A monotone power-law approach a(c) = 9.733 − 15/c² (no turning
    /// point) converges on the exact exponent: in at least two of three
    /// noise realisations (the deepest-window check alone fails in 5 % of
    /// them), and every result holds the exponent within 3 total errors.
    #[test]
    fn a_monotone_approach_converges_on_the_limit() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut converged = 0;
        for seed in [3, 4, 5] {
            let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
            let pts: Vec<(f64, f64, f64)> = (0..10)
                .map(|k| {
                    let c = 200.0 * 0.6f64.powi(k);
                    let e = 0.02;
                    let noise: f64 = StandardNormal.sample(&mut rng);
                    (c, 9.733 - 15.0 / (c * c) + e * noise, e)
                })
                .collect();
            let (w, cov) = windows_at_power(&pts, 2.0);
            let a = asymptote_of_windows(TailForm::PowerLaw, w, cov, 2.0, 3).unwrap();
            println!("seed {seed}: {}", a.describe("a"));
            assert!(a.turning_point.is_none());
            assert!(a.number.sigmas_from(9.733) < 3.0, "{:?}", a.number);
            converged += usize::from(a.number.converged);
        }
        assert!(converged >= 2, "{converged} of 3 converged");
    }
}
