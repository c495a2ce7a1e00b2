//! Haff's law fits: A and T0 from a temperature trace T(t).
//!
//! Haff's law T(t) = T0 [1 + (t/2) A √T0]^{−2} (docs/CONVENTIONS.md) is exactly
//! linear in T^{−1/2}:
//!
//! T^{−1/2}(t) = T0^{−1/2} + (A/2) t,
//!
//! so the fit is a weighted straight line y = b0 + b1 t through
//! y_i = T_i^{−1/2}, with A = 2 b1, T0 = b0^{−2}. Errors on T propagate as
//! σ_y = σ_T T^{−3/2}/2.
//!
//! # What the standard errors mean
//! - [`Weighting::Errors`] (the trace carries σ_T): the nominal least-squares
//!   covariance (XᵀWX)⁻¹, i.e. *independent* points with the given errors;
//!   χ²/dof ≈ 1 checks that assumption.
//! - [`Weighting::ConstantRelative`] (the default without σ_T; DSMC/MD
//!   temperature noise is ≈ a constant fraction of T) and
//!   [`Weighting::Uniform`]: relative weights, the covariance scaled by the
//!   residual χ²/dof — again exact for independent scatter only.
//! - Consecutive samples of one run are correlated (in a free-cooling DSMC
//!   run ln T is a random walk about Haff's law), so the least-squares error
//!   of a single trace is too small. Two honest options:
//!   [`fit_haff_replicas`] fits independent replicas separately and reports
//!   the scatter of their A/√R (recommended; valid for any noise), and
//!   [`HaffErrors::BlockBootstrap`] resamples blocks of residuals of one trace
//!   (valid for stationary noise with a correlation time shorter than the
//!   block; it does *not* capture random-walk noise).
//!   For a single free-cooling trace, whose T^{−1/2} performs a random walk
//!   about the straight line, use [`HaffErrors::Increments`]: the increments
//!   estimator with block-jackknife errors (each increment weighted by the
//!   noise model of the weighting, honest also for samples equally spaced in
//!   collisions, whose time steps grow exponentially).
//!
//! # Transient
//! [`FitStart::Auto`] (default) cuts the trace into segments, fits the local
//! slope (A/2) in each, takes the slope of the later half as reference, and
//! starts the fit at the earliest segment after which *every* local slope
//! agrees with the reference within max(rel_tol·|ref|, 3σ). At most the first
//! half is discarded. To skip a known number of mean free times instead,
//! convert it to a time with the engine's collision counter and pass
//! [`FitStart::At`].

use crate::error::{insufficient, invalid, Result};
use crate::stats::{weighted_line, LineFit};
use crate::Estimate;
use rand::RngExt;
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// A validated temperature trace: strictly increasing finite times, positive
/// finite temperatures and optional positive errors σ_T.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HaffTrace {
    time: Vec<f64>,
    temperature: Vec<f64>,
    sigma: Option<Vec<f64>>,
}

impl HaffTrace {
    /// A trace from times and temperatures of equal length (≥ 3 points).
    pub fn new(time: Vec<f64>, temperature: Vec<f64>) -> Result<Self> {
        if time.len() != temperature.len() {
            return Err(invalid(format!(
                "trace: {} times but {} temperatures",
                time.len(),
                temperature.len()
            )));
        }
        if time.len() < 3 {
            return Err(insufficient(format!(
                "a Haff fit needs at least 3 points, got {}",
                time.len()
            )));
        }
        for (i, (&t, &tt)) in time.iter().zip(&temperature).enumerate() {
            if !t.is_finite() {
                return Err(invalid(format!("trace: time[{i}] = {t} is not finite")));
            }
            if !(tt.is_finite() && tt > 0.0) {
                return Err(invalid(format!(
                    "trace: temperature[{i}] = {tt} must be finite and > 0"
                )));
            }
            if i > 0 && t <= time[i - 1] {
                return Err(invalid(format!(
                    "trace: times must increase strictly (time[{i}] = {t} ≤ time[{}] = {})",
                    i - 1,
                    time[i - 1]
                )));
            }
        }
        Ok(Self {
            time,
            temperature,
            sigma: None,
        })
    }

    /// A trace from (t, T) pairs.
    pub fn from_pairs(pairs: &[(f64, f64)]) -> Result<Self> {
        Self::new(
            pairs.iter().map(|p| p.0).collect(),
            pairs.iter().map(|p| p.1).collect(),
        )
    }

    /// Attaches one-σ errors of the temperatures (all finite and > 0).
    pub fn with_errors(mut self, sigma: Vec<f64>) -> Result<Self> {
        if sigma.len() != self.time.len() {
            return Err(invalid(format!(
                "trace: {} errors for {} points",
                sigma.len(),
                self.time.len()
            )));
        }
        if let Some((i, s)) = sigma
            .iter()
            .enumerate()
            .find(|(_, s)| !(s.is_finite() && **s > 0.0))
        {
            return Err(invalid(format!(
                "trace: error[{i}] = {s} must be finite and > 0"
            )));
        }
        self.sigma = Some(sigma);
        Ok(self)
    }

    /// Times.
    pub fn time(&self) -> &[f64] {
        &self.time
    }

    /// Temperatures.
    pub fn temperature(&self) -> &[f64] {
        &self.temperature
    }

    /// Errors of the temperatures, if given.
    pub fn sigma(&self) -> Option<&[f64]> {
        self.sigma.as_deref()
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Always false (a trace has ≥ 3 points); for API symmetry.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }
}

/// How the points of T^{−1/2} are weighted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Weighting {
    /// [`Weighting::Errors`] if the trace carries errors, else
    /// [`Weighting::ConstantRelative`].
    #[default]
    Auto,
    /// w = 1/σ_y², σ_y = σ_T T^{−3/2}/2; nominal covariance.
    Errors,
    /// σ_T ∝ T (so σ_y ∝ y); covariance scaled by χ²/dof.
    ConstantRelative,
    /// Equal weights in T^{−1/2}; covariance scaled by χ²/dof.
    Uniform,
}

/// Where the fit window starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FitStart {
    /// Start at this time (e.g. after k mean free times, converted by the caller).
    At(f64),
    /// Automatic transient removal by stabilisation of the local slope (see
    /// the module docs).
    Auto {
        /// Number of segments (≥ 4) the window is cut into.
        segments: usize,
        /// Relative tolerance on the local slope (e.g. 0.02).
        rel_tol: f64,
    },
}

impl Default for FitStart {
    fn default() -> Self {
        FitStart::Auto {
            segments: 8,
            rel_tol: 0.02,
        }
    }
}

/// How the standard errors of a single-trace fit are computed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum HaffErrors {
    /// Least-squares covariance (see [`Weighting`]); assumes independent points.
    #[default]
    LeastSquares,
    /// Random-walk noise (free-cooling DSMC/MD: fluctuations of T^{−1/2}
    /// persist, Haff's law has no restoring force): the estimate itself
    /// changes to the increments estimator A = 2 Σ Δy/Σ Δt over the window
    /// (the maximum-likelihood slope for independent increments), T0 from
    /// b0 = mean(y − (A/2) t); standard errors and covariance by the
    /// delete-one-block jackknife over `blocks` contiguous blocks of
    /// increments. Honest when increments are independent beyond a block.
    Increments {
        /// Number of blocks (≥ 2; ≳ 20 recommended).
        blocks: usize,
    },
    /// Moving-block bootstrap of the standardised residuals about the fitted
    /// line, refitted `resamples` times; the standard errors are the scatter
    /// of the refitted A and T0. `block_len: None` picks
    /// max(⌈n^{1/3}⌉, ⌈4 τ_int⌉) from the lag-1 autocorrelation ρ of the
    /// residuals, τ_int = (1+ρ)/(2(1−ρ)), capped at n/4.
    BlockBootstrap {
        /// Block length in points (None: automatic).
        block_len: Option<usize>,
        /// Number of bootstrap resamples (≥ 20).
        resamples: usize,
        /// Seed of the resampling stream.
        seed: u64,
    },
}

/// Options of a Haff fit. `Default` gives automatic start, no upper limit,
/// automatic weighting and least-squares errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct HaffOptions {
    /// Start of the window.
    pub start: FitStart,
    /// End of the window (None: the last point).
    pub t_max: Option<f64>,
    /// Weighting of the points.
    pub weighting: Weighting,
    /// Error method.
    pub errors: HaffErrors,
}

/// What the standard errors of a [`HaffFit`] mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HaffErrorKind {
    /// Nominal least squares with the given σ_T (independent points).
    NominalLeastSquares,
    /// Least squares scaled by the residual χ²/dof (independent points).
    ResidualScaled,
    /// Moving-block bootstrap of residuals (stationary correlated noise).
    BlockBootstrap,
    /// Increments estimator with block-jackknife errors (random-walk noise).
    Increments,
    /// Scatter of independent replicas/√R (any noise).
    ReplicaScatter,
}

/// Result of a Haff fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HaffFit {
    /// Haff constant A of dT/dt = −A T^{3/2} (units of 1/(√T·time)).
    pub a: Estimate,
    /// T0, the temperature of the fitted law at t = 0, or NaN (serialised
    /// `null`) when the window does not resolve it: see [`HaffFit::t0_resolved`].
    pub t0: Estimate,
    /// T0^{−1/2}, the intercept b0 of the straight line T^{−1/2} = b0 + (A/2) t,
    /// with its error of the same kind as A's. Always reported: a window that
    /// starts late (T^{−1/2} ≫ b0 there) extrapolates b0 from far away, and b0
    /// may then be zero or negative within its error although A is sharp.
    #[serde(default = "nan_estimate")]
    pub t0_inv_sqrt: Estimate,
    /// Cov(A, T0) (NaN when T0 is not resolved).
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub cov_a_t0: f64,
    /// χ²/dof of the straight-line fit (≈ 1 for honest independent errors;
    /// ≡ 1 by construction for residual-scaled weightings).
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub chi2_per_dof: f64,
    /// Degrees of freedom (points − 2).
    pub dof: usize,
    /// Start of the window used.
    pub t_min: f64,
    /// End of the window used.
    pub t_max: f64,
    /// Points in the window.
    pub points: usize,
    /// The weighting actually used.
    pub weighting: Weighting,
    /// What the standard errors mean.
    pub error_kind: HaffErrorKind,
    /// Block length of the bootstrap, or increments per jackknife block (if used).
    pub block_len: Option<usize>,
}

impl HaffFit {
    /// The fitted temperature at time t, (b0 + A t/2)^{−2}: defined where the
    /// line is positive, which holds over the fit window even when T0 is not
    /// resolved.
    pub fn temperature_at(&self, t: f64) -> f64 {
        haff_line_temperature(t, self.t0_inv_sqrt.value, self.t0.value, self.a.value)
    }

    /// Whether the window resolves T0: the intercept b0 = T0^{−1/2} is
    /// significantly positive (one-sided p = 0.01 by Student's t on the
    /// errors' degrees of freedom, [`intercept_resolves_t0`]). Otherwise `t0`
    /// is NaN and only `t0_inv_sqrt` is reported.
    pub fn t0_resolved(&self) -> bool {
        self.t0.value.is_finite()
    }
}

/// The NaN estimate: a quantity a document does not hold.
fn nan_estimate() -> Estimate {
    Estimate::new(f64::NAN, f64::NAN)
}

/// One-sided false-alarm probability of "T0 resolved": an intercept b0 ≤ 0
/// reported as positive at most this often.
pub const T0_RESOLVED_P: f64 = 0.01;

/// One-sided false-alarm probability of refusing a fit for a negative
/// intercept (which throws its A away): rarer than [`T0_RESOLVED_P`].
pub const NEGATIVE_INTERCEPT_P: f64 = 1.0e-4;

/// The one-sided Student-t quantile t with P(t_dof > t) = p, for an error
/// estimated with `dof` degrees of freedom (the normal quantile for the
/// bootstrap's infinitely many). A scatter of a few replicas is itself
/// uncertain: at p = 0.01, t = 2.33 for many degrees of freedom, 4.54 for
/// the 3 of four replicas, 31.8 for the 1 of two (with four replicas a
/// normal 3σ rule took a 4σ fluctuation, b0 = 15.5 ± 3.7 where the truth was
/// 0.71, for a resolved T0 = 0.0074 against 2; test
/// `a_late_window_gives_a_but_not_t0`).
pub fn student_t_quantile(dof: f64, p: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, Normal, StudentsT};
    match StudentsT::new(0.0, 1.0, dof) {
        Ok(t) if dof.is_finite() && dof < 1.0e6 => t.inverse_cdf(1.0 - p),
        _ => Normal::standard().inverse_cdf(1.0 - p),
    }
}

/// Whether an intercept b0 ± σ, its error estimated with `dof` degrees of
/// freedom, resolves T0 = b0^{−2}: b0 > t·σ with t the Student-t quantile at
/// [`T0_RESOLVED_P`] (see [`HaffFit::t0_resolved`]).
pub fn intercept_resolves_t0(b0: Estimate, dof: f64) -> bool {
    b0.value > 0.0 && b0.value > student_t_quantile(dof, T0_RESOLVED_P) * b0.stderr
}

/// The temperature of the Haff line T^{−1/2} = b0 + (A/2) t at time t, from
/// the intercept b0 when it is known (finite) and from T0 otherwise (documents
/// written before the intercept was reported).
pub fn haff_line_temperature(t: f64, b0: f64, t0: f64, a: f64) -> f64 {
    if b0.is_finite() {
        let y = b0 + 0.5 * a * t;
        1.0 / (y * y)
    } else {
        granular_kinetics::theory::haff_temperature(t, t0, a)
    }
}

fn resolve_weighting(w: Weighting, trace: &HaffTrace) -> Result<Weighting> {
    match (w, trace.sigma.is_some()) {
        (Weighting::Auto, true) => Ok(Weighting::Errors),
        (Weighting::Auto, false) => Ok(Weighting::ConstantRelative),
        (Weighting::Errors, false) => Err(invalid(
            "weighting by errors requested but the trace has no errors",
        )),
        (w, _) => Ok(w),
    }
}

/// (x, y, w) of the points with t in [t_min, t_max].
fn linearise(
    trace: &HaffTrace,
    w: Weighting,
    t_min: f64,
    t_max: f64,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut x = Vec::new();
    let mut y = Vec::new();
    let mut wt = Vec::new();
    for i in 0..trace.len() {
        let t = trace.time[i];
        if t < t_min || t > t_max {
            continue;
        }
        let tt = trace.temperature[i];
        let yi = 1.0 / tt.sqrt();
        let sy = match w {
            Weighting::Errors => 0.5 * trace.sigma.as_ref().map_or(1.0, |s| s[i]) * yi / tt,
            Weighting::ConstantRelative => yi,
            _ => 1.0,
        };
        x.push(t);
        y.push(yi);
        wt.push(1.0 / (sy * sy));
    }
    (x, y, wt)
}

fn line_fit(x: &[f64], y: &[f64], w: &[f64], weighting: Weighting) -> Result<LineFit> {
    let f = weighted_line(x, y, w)?;
    Ok(match weighting {
        Weighting::Errors => f,
        _ if f.dof() > 0 => {
            let s = f.chi2_per_dof();
            f.scaled(s)
        }
        _ => f,
    })
}

/// Local Haff constants: the window [first point, t_max] cut into `segments`
/// groups of equal numbers of points, each fitted separately. Returns
/// (segment start time, segment midpoint time, local A with least-squares error).
pub fn local_haff_a(
    trace: &HaffTrace,
    segments: usize,
    weighting: Weighting,
    t_max: Option<f64>,
) -> Result<Vec<(f64, f64, Estimate)>> {
    let weighting = resolve_weighting(weighting, trace)?;
    let t_max = t_max.unwrap_or(f64::INFINITY);
    let (x, y, w) = linearise(trace, weighting, f64::NEG_INFINITY, t_max);
    if segments < 1 || x.len() < 3 * segments {
        return Err(insufficient(format!(
            "{} points cannot fill {segments} segments of ≥ 3 points",
            x.len()
        )));
    }
    let len = x.len() / segments;
    let mut out = Vec::with_capacity(segments);
    for k in 0..segments {
        let lo = k * len;
        let hi = if k + 1 == segments { x.len() } else { lo + len };
        let f = line_fit(&x[lo..hi], &y[lo..hi], &w[lo..hi], weighting)?;
        let s = f.slope_estimate();
        out.push((
            x[lo],
            0.5 * (x[lo] + x[hi - 1]),
            Estimate::new(2.0 * s.value, 2.0 * s.stderr),
        ));
    }
    Ok(out)
}

fn auto_start(
    trace: &HaffTrace,
    segments: usize,
    rel_tol: f64,
    weighting: Weighting,
    t_max: f64,
) -> Result<f64> {
    if segments < 4 {
        return Err(invalid(format!(
            "automatic start needs ≥ 4 segments, got {segments}"
        )));
    }
    if !(rel_tol.is_finite() && rel_tol >= 0.0) {
        return Err(invalid(format!(
            "automatic start: rel_tol = {rel_tol} must be ≥ 0"
        )));
    }
    let local = local_haff_a(trace, segments, weighting, Some(t_max))?;
    let half = segments / 2;
    let (x, y, w) = linearise(trace, weighting, local[half].0, t_max);
    let r = line_fit(&x, &y, &w, weighting)?;
    let a_ref = 2.0 * r.slope;
    let s_ref = 2.0 * r.var_slope.sqrt();
    let ok = |e: &Estimate| {
        (e.value - a_ref).abs() <= (rel_tol * a_ref.abs()).max(3.0 * e.stderr.hypot(s_ref))
    };
    let mut k0 = half;
    for k in (0..half).rev() {
        if ok(&local[k].2) {
            k0 = k;
        } else {
            break;
        }
    }
    // every later segment must agree, too; otherwise keep the later half only
    if local[k0..].iter().all(|l| ok(&l.2)) {
        Ok(local[k0].0)
    } else {
        Ok(local[half].0)
    }
}

/// Fits Haff's law to one trace. See the module docs for the meaning of the
/// errors; for correlated samples prefer [`fit_haff_replicas`].
///
/// A window that starts late (where T^{−1/2} is far above T0^{−1/2}, as in a
/// long run whose samples are equally spaced in collisions) fixes A but not
/// the intercept: T0 is then reported as NaN with the intercept and its error
/// in [`HaffFit::t0_inv_sqrt`]. Only an intercept *significantly* below zero
/// (one-sided p = 10⁻⁴ by Student's t, [`NEGATIVE_INTERCEPT_P`]: the line
/// would reach T = ∞ after t = 0) is refused as a trace that does not follow
/// Haff's law.
pub fn fit_haff(trace: &HaffTrace, opts: &HaffOptions) -> Result<HaffFit> {
    let (f, dof) = fit_haff_unchecked(trace, opts)?;
    refuse_negative_intercept(&f.t0_inv_sqrt, dof, f.t_min, f.t_max)?;
    Ok(f)
}

/// The refusal of [`fit_haff`]: an intercept significantly below zero
/// ([`NEGATIVE_INTERCEPT_P`]).
fn refuse_negative_intercept(b0: &Estimate, dof: f64, t_min: f64, t_max: f64) -> Result<()> {
    let t = student_t_quantile(dof, NEGATIVE_INTERCEPT_P);
    if b0.value + t * b0.stderr < 0.0 {
        return Err(invalid(format!(
            "fitted T0^(-1/2) = {} ± {} < 0 by more than {t:.3}σ (one-sided p = 1e-4 at {dof} degrees of freedom): the trace does not follow Haff's law in [{t_min}, {t_max}]",
            b0.value, b0.stderr
        )));
    }
    Ok(())
}

/// [`fit_haff`] without the refusal of a negative intercept (the replica fit
/// judges the intercept by the scatter between replicas instead), and the
/// degrees of freedom of its errors: the line's (points − 2), the
/// jackknife's (blocks − 1), or infinitely many for the bootstrap.
fn fit_haff_unchecked(trace: &HaffTrace, opts: &HaffOptions) -> Result<(HaffFit, f64)> {
    let weighting = resolve_weighting(opts.weighting, trace)?;
    let t_max = match opts.t_max {
        Some(t) if t.is_finite() => t,
        Some(t) => return Err(invalid(format!("t_max = {t} is not finite"))),
        None => *trace.time.last().expect("non-empty"),
    };
    let t_min = match opts.start {
        FitStart::At(t) if t.is_finite() => t,
        FitStart::At(t) => return Err(invalid(format!("t_min = {t} is not finite"))),
        FitStart::Auto { segments, rel_tol } => {
            auto_start(trace, segments, rel_tol, weighting, t_max)?
        }
    };
    if t_min >= t_max {
        return Err(invalid(format!(
            "empty fit window: t_min = {t_min} ≥ t_max = {t_max}"
        )));
    }
    let (x, y, w) = linearise(trace, weighting, t_min, t_max);
    if x.len() < 3 {
        return Err(insufficient(format!(
            "fit window [{t_min}, {t_max}] holds {} points, need ≥ 3",
            x.len()
        )));
    }
    let f = line_fit(&x, &y, &w, weighting)?;
    let raw = weighted_line(&x, &y, &w)?;
    let (b0, b1) = (f.intercept, f.slope);
    let dt0_db0 = -2.0 / (b0 * b0 * b0);
    let (mut var_a, mut var_t0, mut cov, mut var_b0) = (
        4.0 * f.var_slope,
        dt0_db0 * dt0_db0 * f.var_intercept,
        2.0 * dt0_db0 * f.cov,
        f.var_intercept,
    );
    let mut error_kind = if weighting == Weighting::Errors {
        HaffErrorKind::NominalLeastSquares
    } else {
        HaffErrorKind::ResidualScaled
    };
    let mut block_used = None;
    if let HaffErrors::BlockBootstrap {
        block_len,
        resamples,
        seed,
    } = opts.errors
    {
        if resamples < 20 {
            return Err(invalid(format!(
                "block bootstrap needs ≥ 20 resamples, got {resamples}"
            )));
        }
        let n = x.len();
        let e: Vec<f64> = (0..n)
            .map(|i| (y[i] - raw.predict(x[i])) * w[i].sqrt())
            .collect();
        let l = match block_len {
            Some(0) => return Err(invalid("block bootstrap: block_len must be ≥ 1")),
            Some(l) if l > n => {
                return Err(invalid(format!(
                    "block bootstrap: block_len {l} exceeds the {n} points in the window"
                )))
            }
            Some(l) => l,
            None => auto_block_len(&e),
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut ys = vec![0.0; n];
        let mut samples = Vec::with_capacity(resamples);
        // every resample's intercept and A; (A, T0) of those with b0 > 0
        let mut intercepts = Vec::with_capacity(resamples);
        let mut slopes = Vec::with_capacity(resamples);
        for _ in 0..resamples {
            let mut i = 0;
            while i < n {
                let s = rng.random_range(0..=n - l);
                for j in 0..l.min(n - i) {
                    ys[i] = raw.predict(x[i]) + e[s + j] / w[i].sqrt();
                    i += 1;
                }
            }
            let g = weighted_line(&x, &ys, &w)?;
            intercepts.push(g.intercept);
            slopes.push(2.0 * g.slope);
            if g.intercept > 0.0 {
                samples.push((2.0 * g.slope, 1.0 / (g.intercept * g.intercept)));
            }
        }
        let n_all = resamples as f64;
        let ma_all = slopes.iter().sum::<f64>() / n_all;
        var_a = slopes.iter().map(|a| (a - ma_all).powi(2)).sum::<f64>() / (n_all - 1.0);
        let mb = intercepts.iter().sum::<f64>() / n_all;
        var_b0 = intercepts.iter().map(|b| (b - mb).powi(2)).sum::<f64>() / (n_all - 1.0);
        let m = samples.len() as f64;
        let ma = samples.iter().map(|s| s.0).sum::<f64>() / m;
        let mt = samples.iter().map(|s| s.1).sum::<f64>() / m;
        var_t0 = samples.iter().map(|s| (s.1 - mt).powi(2)).sum::<f64>() / (m - 1.0);
        cov = samples.iter().map(|s| (s.0 - ma) * (s.1 - mt)).sum::<f64>() / (m - 1.0);
        error_kind = HaffErrorKind::BlockBootstrap;
        block_used = Some(l);
    }
    let (mut a_val, mut t0_val, mut b0_val) = (2.0 * b1, 1.0 / (b0 * b0), b0);
    if let HaffErrors::Increments { blocks } = opts.errors {
        let n = x.len();
        if blocks < 2 || blocks > n - 1 {
            return Err(invalid(format!(
                "increments estimator: blocks = {blocks} must be in [2, {}]",
                n - 1
            )));
        }
        // block k holds increments i ∈ [k·len, (k+1)·len) and the points i+1;
        // point 0 goes to block 0. Sums: [ΣuΔy, ΣuΔt, Σwy, Σwt, Σw] with the
        // increment weights u (module docs) and the points' fit weights w.
        let len = (n - 1) / blocks;
        let mut rows = vec![vec![0.0; 5]; blocks];
        rows[0][2] += w[0] * y[0];
        rows[0][3] += w[0] * x[0];
        rows[0][4] += w[0];
        for i in 0..n - 1 {
            let k = (i / len).min(blocks - 1);
            let u = increment_weight(weighting, y[i], y[i + 1]);
            let r = &mut rows[k];
            r[0] += u * (y[i + 1] - y[i]);
            r[1] += u * (x[i + 1] - x[i]);
            r[2] += w[i + 1] * y[i + 1];
            r[3] += w[i + 1] * x[i + 1];
            r[4] += w[i + 1];
        }
        // (A, T0, b0) of the sums s
        let est = |s: &[f64]| -> (f64, f64, f64) {
            let half_a = s[0] / s[1];
            let b0 = (s[2] - half_a * s[3]) / s[4];
            (2.0 * half_a, 1.0 / (b0 * b0), b0)
        };
        let tot: Vec<f64> = (0..5).map(|j| rows.iter().map(|r| r[j]).sum()).collect();
        let (af, tf, bf) = est(&tot);
        if !(af.is_finite() && bf.is_finite()) {
            return Err(invalid(
                "increments estimator: A undefined in this window (no time elapses)",
            ));
        }
        let loo: Vec<(f64, f64, f64)> = rows
            .iter()
            .map(|r| {
                let t: Vec<f64> = (0..5).map(|j| tot[j] - r[j]).collect();
                est(&t)
            })
            .collect();
        let b = blocks as f64;
        let ma = loo.iter().map(|l| l.0).sum::<f64>() / b;
        let mt = loo.iter().map(|l| l.1).sum::<f64>() / b;
        let k = (b - 1.0) / b;
        var_a = k * loo.iter().map(|l| (l.0 - ma).powi(2)).sum::<f64>();
        var_t0 = k * loo.iter().map(|l| (l.1 - mt).powi(2)).sum::<f64>();
        cov = k * loo.iter().map(|l| (l.0 - ma) * (l.1 - mt)).sum::<f64>();
        let mb = loo.iter().map(|l| l.2).sum::<f64>() / b;
        var_b0 = k * loo.iter().map(|l| (l.2 - mb).powi(2)).sum::<f64>();
        a_val = af;
        t0_val = tf;
        b0_val = bf;
        error_kind = HaffErrorKind::Increments;
        block_used = Some(len);
    }
    let b0_est = Estimate::new(b0_val, var_b0.sqrt());
    let dof = match (opts.errors, error_kind) {
        (HaffErrors::Increments { blocks }, HaffErrorKind::Increments) => (blocks - 1) as f64,
        (_, HaffErrorKind::BlockBootstrap) => f64::INFINITY,
        _ => f.dof().max(1) as f64,
    };
    let (t0_est, cov) = if intercept_resolves_t0(b0_est, dof) {
        (Estimate::new(t0_val, var_t0.sqrt()), cov)
    } else {
        (nan_estimate(), f64::NAN)
    };
    let fit = HaffFit {
        a: Estimate::new(a_val, var_a.sqrt()),
        t0: t0_est,
        t0_inv_sqrt: b0_est,
        cov_a_t0: cov,
        chi2_per_dof: if weighting == Weighting::Errors {
            raw.chi2_per_dof()
        } else {
            1.0
        },
        dof: f.dof(),
        t_min: x[0].max(t_min),
        t_max: *x.last().expect("≥ 3 points"),
        points: x.len(),
        weighting,
        error_kind,
        block_len: block_used,
    };
    Ok((fit, dof))
}

/// The weight of the increment Δy = y_{i+1} − y_i in the increments
/// estimator A/2 = ΣuΔy/ΣuΔt. With [`Weighting::ConstantRelative`] the noise
/// is that of a cooling gas: ln T random-walks in collisions τ, so
/// var Δy ∝ y² Δτ, and Haff's collision rate dτ/dt ∝ √T = 1/y makes that
/// ∝ y Δt; the best linear estimator then weighs each increment by u = 1/ȳ
/// (ȳ its midpoint). Every increment then carries information ∝ Δτ, so
/// jackknife blocks of equal counts are exchangeable even when the samples
/// are equally spaced in τ and Δt grows exponentially. Measured on
/// `granular cool --collisions 300 --replicas 1`, seeds 1–8: the scatter of
/// A is 1.6·10⁻⁴ against the rms reported error 1.5·10⁻⁴; with u = 1 the
/// errors were honest too (3.3 against 3.6·10⁻⁴), but 2.1 times larger:
/// the last block, holding nearly all of Δt, set the estimate. With
/// additive noise ([`Weighting::Uniform`], [`Weighting::Errors`])
/// var Δy ∝ Δt and u = 1.
fn increment_weight(weighting: Weighting, y0: f64, y1: f64) -> f64 {
    match weighting {
        Weighting::ConstantRelative => 2.0 / (y0 + y1),
        _ => 1.0,
    }
}

fn auto_block_len(e: &[f64]) -> usize {
    let n = e.len();
    let m = e.iter().sum::<f64>() / n as f64;
    let c0: f64 = e.iter().map(|x| (x - m) * (x - m)).sum();
    let c1: f64 = e.windows(2).map(|p| (p[0] - m) * (p[1] - m)).sum();
    let rho = if c0 > 0.0 {
        (c1 / c0).clamp(0.0, 0.99)
    } else {
        0.0
    };
    let tau = (1.0 + rho) / (2.0 * (1.0 - rho));
    let l = ((n as f64).cbrt().ceil() as usize).max((4.0 * tau).ceil() as usize);
    l.clamp(1, (n / 4).max(1))
}

/// Combined fit of independent replicas (e.g. runs with different seeds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HaffReplicaFit {
    /// Mean A over replicas; stderr = scatter/√R (honest for any noise).
    pub a: Estimate,
    /// Mean T0 over replicas; stderr = scatter/√R. NaN when the window does
    /// not resolve T0: a replica's intercept is ≤ 0, or their mean is not
    /// significantly positive by its replica error ([`intercept_resolves_t0`]
    /// with R − 1 degrees of freedom).
    pub t0: Estimate,
    /// Mean intercept T0^{−1/2} over replicas; stderr = scatter/√R.
    #[serde(default = "nan_estimate")]
    pub t0_inv_sqrt: Estimate,
    /// Covariance of the means of A and T0 (sample covariance/R; NaN when T0
    /// is not resolved).
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub cov_a_t0: f64,
    /// Window start used for every replica (the latest automatic start).
    pub t_min: f64,
    /// Scatter of the replica A over their rms single-trace error: ≈ 1 when
    /// the single-trace errors are honest, ≫ 1 when samples are correlated.
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub scatter_over_nominal: f64,
    /// The individual fits.
    pub replicas: Vec<HaffFit>,
}

/// Fits every replica over a common window (with [`FitStart::Auto`] the
/// latest of the automatic starts) and combines them: the means of A and T0
/// with the standard error of the mean from the scatter between replicas.
/// Needs at least two replicas.
pub fn fit_haff_replicas(traces: &[HaffTrace], opts: &HaffOptions) -> Result<HaffReplicaFit> {
    if traces.len() < 2 {
        return Err(insufficient(format!(
            "a replica error needs ≥ 2 replicas, got {}",
            traces.len()
        )));
    }
    let t_min = match opts.start {
        FitStart::At(t) => t,
        FitStart::Auto { .. } => {
            let mut t = f64::NEG_INFINITY;
            for tr in traces {
                t = t.max(fit_haff_unchecked(tr, opts)?.0.t_min);
            }
            t
        }
    };
    let o = HaffOptions {
        start: FitStart::At(t_min),
        ..*opts
    };
    let fits: Vec<HaffFit> = traces
        .iter()
        .map(|tr| fit_haff_unchecked(tr, &o).map(|f| f.0))
        .collect::<Result<_>>()?;
    let r = fits.len() as f64;
    let intercepts: Vec<f64> = fits.iter().map(|f| f.t0_inv_sqrt.value).collect();
    let mb = intercepts.iter().sum::<f64>() / r;
    let vb = intercepts.iter().map(|b| (b - mb).powi(2)).sum::<f64>() / (r - 1.0);
    let b0 = Estimate::new(mb, (vb / r).sqrt());
    let t_max = fits
        .iter()
        .map(|f| f.t_max)
        .fold(f64::NEG_INFINITY, f64::max);
    refuse_negative_intercept(&b0, r - 1.0, t_min, t_max)?;
    let resolved = intercept_resolves_t0(b0, r - 1.0) && intercepts.iter().all(|&b| b > 0.0);
    let ma = fits.iter().map(|f| f.a.value).sum::<f64>() / r;
    // a replica's own T0 is NaN when its own intercept does not resolve it;
    // with the common intercept resolved, take every replica's b0^{-2}
    let t0s: Vec<f64> = intercepts.iter().map(|b| 1.0 / (b * b)).collect();
    let mt = t0s.iter().sum::<f64>() / r;
    let va = fits.iter().map(|f| (f.a.value - ma).powi(2)).sum::<f64>() / (r - 1.0);
    let vt = t0s.iter().map(|t| (t - mt).powi(2)).sum::<f64>() / (r - 1.0);
    let c = fits
        .iter()
        .zip(&t0s)
        .map(|(f, t)| (f.a.value - ma) * (t - mt))
        .sum::<f64>()
        / (r - 1.0);
    let nominal = (fits.iter().map(|f| f.a.stderr.powi(2)).sum::<f64>() / r).sqrt();
    Ok(HaffReplicaFit {
        a: Estimate::new(ma, (va / r).sqrt()),
        t0: if resolved {
            Estimate::new(mt, (vt / r).sqrt())
        } else {
            nan_estimate()
        },
        t0_inv_sqrt: b0,
        cov_a_t0: if resolved { c / r } else { f64::NAN },
        t_min,
        scatter_over_nominal: va.sqrt() / nominal,
        replicas: fits,
    })
}

/// Result of [`fit_exponential_cooling`]: T(t) = T0 e^{−γ t}.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExponentialCoolingFit {
    /// Cooling rate γ = −d ln T/dt.
    pub rate: Estimate,
    /// T0 = T(0) of the fitted law.
    pub t0: Estimate,
    /// Start of the window used.
    pub t_min: f64,
    /// End of the window used.
    pub t_max: f64,
    /// Points in the window.
    pub points: usize,
    /// What the standard errors mean (residual-scaled least squares, or the
    /// increments estimator).
    pub error_kind: HaffErrorKind,
}

/// Exponential cooling, ln T = ln T0 − γ t (the inelastic Maxwell model,
/// docs/CONVENTIONS.md), over [t_min, t_max] (None: whole trace).
///
/// `increments_blocks: None` — unweighted least squares in ln T with the
/// residual-scaled error (independent scatter only). `Some(B)` — the
/// increments estimator γ = −Σ Δln T/Σ Δt with delete-one-block jackknife
/// errors over B blocks: honest for the random-walk noise of a single run,
/// where ln T fluctuations persist.
pub fn fit_exponential_cooling(
    trace: &HaffTrace,
    t_min: Option<f64>,
    t_max: Option<f64>,
    increments_blocks: Option<usize>,
) -> Result<ExponentialCoolingFit> {
    let lo = t_min.unwrap_or(f64::NEG_INFINITY);
    let hi = t_max.unwrap_or(f64::INFINITY);
    if lo.is_nan() || hi.is_nan() || lo >= hi {
        return Err(invalid(format!("empty window [{lo}, {hi}]")));
    }
    let (x, y): (Vec<f64>, Vec<f64>) = trace
        .time
        .iter()
        .zip(&trace.temperature)
        .filter(|(t, _)| **t >= lo && **t <= hi)
        .map(|(t, tt)| (*t, tt.ln()))
        .unzip();
    let n = x.len();
    if n < 3 {
        return Err(insufficient(format!(
            "window [{lo}, {hi}] holds {n} points, need ≥ 3"
        )));
    }
    let (rate, ln_t0, kind) = match increments_blocks {
        None => {
            let f = weighted_line(&x, &y, &vec![1.0; n])?;
            let f = if f.dof() > 0 {
                let s = f.chi2_per_dof();
                f.scaled(s)
            } else {
                f
            };
            (
                Estimate::new(-f.slope, f.var_slope.sqrt()),
                f.intercept_estimate(),
                HaffErrorKind::ResidualScaled,
            )
        }
        Some(blocks) => {
            if blocks < 2 || blocks > n - 1 {
                return Err(invalid(format!(
                    "increments estimator: blocks = {blocks} must be in [2, {}]",
                    n - 1
                )));
            }
            let len = (n - 1) / blocks;
            let mut rows = vec![vec![0.0; 5]; blocks];
            rows[0][2] += y[0];
            rows[0][3] += x[0];
            rows[0][4] += 1.0;
            for i in 0..n - 1 {
                let r = &mut rows[(i / len).min(blocks - 1)];
                r[0] += y[i + 1] - y[i];
                r[1] += x[i + 1] - x[i];
                r[2] += y[i + 1];
                r[3] += x[i + 1];
                r[4] += 1.0;
            }
            let g = crate::stats::jackknife(&rows, |s| -s[0] / s[1])?;
            let c = crate::stats::jackknife(&rows, |s| (s[2] - s[0] / s[1] * s[3]) / s[4])?;
            (g, c, HaffErrorKind::Increments)
        }
    };
    let t0 = ln_t0.value.exp();
    Ok(ExponentialCoolingFit {
        rate,
        t0: Estimate::new(t0, t0 * ln_t0.stderr),
        t_min: x[0],
        t_max: x[n - 1],
        points: n,
        error_kind: kind,
    })
}
