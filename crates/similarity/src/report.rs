//! Everything about a sampled scaled state in one serialisable result, with
//! the matching kinetic-theory predictions: the library side of the JSON
//! document of `granular tail` (a2, a3, A, ζ/ω, T, tail, φ, theory).
//!
//! ```
//! use granular_similarity::report::{analyse, AnalysisSpec, Drive, Model};
//! use granular_similarity::{BinSpec, ScaledDistribution};
//! let mut acc = ScaledDistribution::new(2, BinSpec::default(), 1)?;
//! for s in 0..20u64 {
//!     // stand-in for DSMC snapshots: stratified exponential z (2D Maxwellian)
//!     let z: Vec<f64> = (0..2000u64)
//!         .map(|i| -(1.0 - ((i * 20 + s) as f64 + 0.5) / 40_000.0).ln())
//!         .collect();
//!     acc.push_z_snapshot(&z)?;
//! }
//! let spec = AnalysisSpec::new(2, 1.0, Model::HardSphere, Drive::None)?;
//! let a = analyse(&acc, None, None, &spec)?;
//! assert!(a.a2.value.abs() < 0.01);
//! assert!(a.theory.a2.unwrap().abs() < 1e-9); // elastic: Maxwellian
//! # Ok::<(), granular_similarity::SimilarityError>(())
//! ```

use crate::cooling::{mu2_from_reduced_haff_a, CoolingRate};
use crate::error::Result;
use crate::histogram::ScaledDistribution;
use crate::sonine::{sonine, sonine_robust, SonineMethod};
use crate::tail::{fit_exponential_tail, fit_power_tail, fit_stretched_tail, local_slope};
use crate::tail::{LocalSlope, TailFit, TailWindow};
use crate::Estimate;
use granular_kinetics::{theory, GasProperties};
use serde::{Deserialize, Serialize};

/// Collision model of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Model {
    /// Inelastic hard spheres (rate ∝ |g·σ̂|).
    HardSphere,
    /// Inelastic Maxwell model (velocity-independent rate).
    Maxwell,
}

/// Energy input of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Drive {
    /// Free (scaled) cooling: the HCS.
    None,
    /// White-noise thermostat: a driven steady state.
    WhiteNoise,
}

/// What was simulated, and how to analyse it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnalysisSpec {
    /// Dimension (2 or 3).
    pub dim: usize,
    /// Restitution coefficient r ∈ (0, 1].
    pub restitution: f64,
    /// Collision model.
    pub model: Model,
    /// Drive.
    pub drive: Drive,
    /// Tail-fit window (default: automatic).
    pub tail_window: TailWindow,
    /// Use the robust (Hill-tail) Sonine estimator. None: robust for the
    /// Maxwell model when its exact tail exponent is a ≤ 8 (⟨z⁴⟩ = ∞),
    /// plain moments otherwise.
    pub robust_sonine: Option<bool>,
    /// Half width in √z of the local-slope fits.
    pub local_slope_half_width: f64,
}

impl AnalysisSpec {
    /// A validated specification with automatic tail window and estimator.
    pub fn new(dim: usize, restitution: f64, model: Model, drive: Drive) -> Result<Self> {
        granular_kinetics::error::check_dim(dim)?;
        granular_kinetics::error::check(
            "restitution",
            restitution,
            |r| r > 0.0 && r <= 1.0,
            "in (0, 1]",
        )?;
        Ok(Self {
            dim,
            restitution,
            model,
            drive,
            tail_window: TailWindow::default(),
            robust_sonine: None,
            local_slope_half_width: 0.5,
        })
    }
}

/// The tail part of the result (`tail` of the JSON document).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TailSummary {
    /// Lower end of the fit window.
    pub z_min: f64,
    /// Upper end of the fit window.
    pub z_max: f64,
    /// β of ln f̃ ≈ c0 − β√z (hard spheres, HCS); of ln f̃ ≈ c0 − β c^{3/2}
    /// for the white-noise drive.
    pub slope: Option<Estimate>,
    /// a of f̃ ~ c^{−(d+a)} (Maxwell model).
    pub exponent: Option<Estimate>,
    /// The full fit.
    pub fit: TailFit,
}

/// Kinetic-theory values for comparison (`theory` of the JSON document).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TheoryValues {
    /// van Noije–Ernst a2 (hard spheres; HCS or white noise).
    pub a2_vne: Option<f64>,
    /// Best theory a2: first-order (a2, a3) Sonine solution (HCS), vNE
    /// (white noise), exact (Maxwell model).
    pub a2: Option<f64>,
    /// a3 of the (a2, a3) solution (HCS only).
    pub a3: Option<f64>,
    /// Reduced Haff constant Â = A/(nχσ^{d−1}) (m = 1) with the *measured* a2
    /// (hard-sphere HCS).
    pub haff_a: Option<f64>,
    /// ζ/ω: hard spheres (1−r²)(1+3a2/16)/(d(1−a2/16)) with the measured a2;
    /// Maxwell model exactly (1−r²)/(2d).
    pub zeta_over_omega: Option<f64>,
    /// Tail slope: HCS β = dβ1/μ2 with μ2 from the measured Â if a cooling
    /// rate was given, else from the measured a2; white noise β'.
    pub tail_slope: Option<f64>,
    /// Maxwell model: exact tail exponent a (root of the transcendental equation).
    pub tail_exponent: Option<f64>,
}

/// One point of the φ list of the JSON document.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhiPoint {
    /// Representative z of the bin.
    pub z: f64,
    /// φ(z).
    pub phi: f64,
    /// Batch-means standard error.
    pub stderr: f64,
}

/// The analysis of a sampled scaled state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScaledStateAnalysis {
    /// Samples in the histogram.
    pub samples: u64,
    /// Snapshots.
    pub snapshots: u64,
    /// Blocks of the batch means.
    pub blocks: usize,
    /// a2 (estimator in `sonine_method`), block-jackknife error.
    pub a2: Estimate,
    /// a3.
    pub a3: Estimate,
    /// The Sonine estimator used.
    pub sonine_method: SonineMethod,
    /// a2 from the plain moments (for comparison when the robust one is used).
    pub a2_moments: Estimate,
    /// Haff constant from the cooling accumulator (if given).
    pub haff_a: Option<Estimate>,
    /// ζ/ω from the cooling accumulator (if given).
    pub zeta_over_omega: Option<Estimate>,
    /// Steady temperature (driven runs; passed through).
    pub temperature: Option<Estimate>,
    /// Tail fit (None if too few significant bins).
    pub tail: Option<TailSummary>,
    /// Why the tail fit failed, if it did.
    pub tail_error: Option<String>,
    /// Local slope −d ln f̃/d√z.
    pub local_slope: Vec<LocalSlope>,
    /// Smallest φ resolved to 10 % and its z: (z, φ).
    pub depth: Option<(f64, f64)>,
    /// φ(z) over the non-empty bins.
    pub phi: Vec<PhiPoint>,
    /// Theory values.
    pub theory: TheoryValues,
}

/// Analyses a scaled-state accumulator (with optionally the cooling rate of
/// the same run and, for driven runs, the batch-means steady temperature).
/// The cooling rate's `haff_a` must be the reduced Â (units m = σ = nχ = 1)
/// for the theory comparisons to apply. Errors only if the accumulator has
/// < 2 blocks; a failed tail fit is reported in `tail_error`.
pub fn analyse(
    acc: &ScaledDistribution,
    cooling: Option<&CoolingRate>,
    temperature: Option<Estimate>,
    spec: &AnalysisSpec,
) -> Result<ScaledStateAnalysis> {
    let d = spec.dim;
    let r = spec.restitution;
    if acc.dim() != d {
        return Err(crate::SimilarityError::Incompatible(format!(
            "accumulator of dimension {} analysed as d = {d}",
            acc.dim()
        )));
    }
    let imm_a = if spec.model == Model::Maxwell && r < 1.0 {
        Some(theory::imm_tail_exponent(d, r)?)
    } else {
        None
    };
    let robust = spec
        .robust_sonine
        .unwrap_or(matches!(imm_a, Some(a) if a <= 8.0));
    let plain = sonine(acc)?;
    let son = if robust {
        sonine_robust(acc, None).unwrap_or_else(|_| plain.clone())
    } else {
        plain.clone()
    };
    let phi_table = acc.phi()?;
    let a2m = son.a2.value;

    // theory
    let gas = GasProperties::dilute(d, 1.0, 1.0, 1.0)?;
    let mut th = TheoryValues {
        a2_vne: None,
        a2: None,
        a3: None,
        haff_a: None,
        zeta_over_omega: None,
        tail_slope: None,
        tail_exponent: imm_a,
    };
    match (spec.model, spec.drive) {
        (Model::HardSphere, Drive::None) => {
            th.a2_vne = Some(theory::a2_hcs_vne(d, r));
            let (a2, a3) = theory::a2_a3_hcs_sonine(d, r)?;
            th.a2 = Some(a2);
            th.a3 = Some(a3);
            th.haff_a = Some(theory::haff_a(&gas, r, a2m));
            th.zeta_over_omega = Some(theory::zeta_over_omega(d, r, a2m));
            let mu2 = match cooling {
                Some(c) => mu2_from_reduced_haff_a(d, c.haff_a).value,
                None => theory::mu2(d, r, a2m),
            };
            th.tail_slope = (r < 1.0).then(|| theory::tail_beta_hcs(d, mu2));
        }
        (Model::HardSphere, Drive::WhiteNoise) => {
            th.a2_vne = Some(theory::a2_white_noise_vne(d, r));
            th.a2 = th.a2_vne;
            th.tail_slope =
                (r < 1.0).then(|| theory::tail_beta_white_noise(d, theory::mu2(d, r, a2m)));
        }
        (Model::Maxwell, _) => {
            th.a2 = Some(theory::imm_a2(d, r));
            th.zeta_over_omega = Some((1.0 - r * r) / (2.0 * d as f64));
        }
    }

    // tail
    let w = &spec.tail_window;
    let fit = match (spec.model, spec.drive) {
        (Model::Maxwell, _) => fit_power_tail(&phi_table, w),
        (Model::HardSphere, Drive::None) => fit_exponential_tail(&phi_table, w),
        (Model::HardSphere, Drive::WhiteNoise) => fit_stretched_tail(&phi_table, w, 1.5),
    };
    let (tail, tail_error) = match fit {
        Ok(f) => {
            let is_power = spec.model == Model::Maxwell;
            (
                Some(TailSummary {
                    z_min: f.z_min,
                    z_max: f.z_max,
                    slope: (!is_power).then_some(f.value),
                    exponent: is_power.then_some(f.value),
                    fit: f,
                }),
                None,
            )
        }
        Err(e) => (None, Some(e.to_string())),
    };
    let local = local_slope(&phi_table, spec.local_slope_half_width, w).unwrap_or_default();

    Ok(ScaledStateAnalysis {
        samples: phi_table.samples,
        snapshots: phi_table.snapshots,
        blocks: phi_table.blocks,
        a2: son.a2,
        a3: son.a3,
        sonine_method: son.method,
        a2_moments: plain.a2,
        haff_a: cooling.map(|c| c.haff_a),
        zeta_over_omega: cooling.map(|c| c.zeta_over_omega),
        temperature,
        tail,
        tail_error,
        local_slope: local,
        depth: phi_table.depth(0.1),
        phi: phi_table
            .rows
            .iter()
            .filter(|r| r.count > 0)
            .map(|r| PhiPoint {
                z: r.z,
                phi: r.phi,
                stderr: r.stderr,
            })
            .collect(),
        theory: th,
    })
}
