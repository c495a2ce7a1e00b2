//! The result of a steady-state study ([`HcsResult`]): what was sampled,
//! the estimates with their errors, the tail and the theory values.

use crate::cooling::nan_estimate;
use crate::deep::DeepTail;
use granular_similarity::cooling::CoolingRate;
use granular_similarity::sonine::Sonine;
use granular_similarity::tail::{Asymptote, LocalSlope, TailFit};
use granular_similarity::{Estimate, PhiTable};
use serde::{Deserialize, Serialize};

/// NaN (theory fields missing from older results).
pub(super) fn nan() -> f64 {
    f64::NAN
}
/// Counts of what was sampled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SampleCounts {
    /// Accepted collisions during sampling, all replicas.
    pub collisions: u64,
    /// Sampled collisions per particle, summed over replicas.
    pub collisions_per_particle: f64,
    /// Snapshots, all replicas.
    pub snapshots: u64,
    /// Values of z in the histogram.
    pub samples: u64,
    /// Candidate pairs during sampling, all replicas.
    pub candidates: u64,
    /// Batch-means blocks of the histogram.
    pub blocks: usize,
}

/// The fitted high-energy tail.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TailResult {
    /// "exponential" (hard spheres: ln f̃ ≈ c0 − β√z) or "power-law"
    /// (Maxwell model: f̃ ~ c^{−(d+a)}).
    pub kind: String,
    /// The fit (window, χ²/dof, intercept).
    pub fit: TailFit,
    /// β of ln f̃ ≈ c0 − β√z (NaN for the Maxwell model).
    pub slope: Estimate,
    /// a of f̃ ~ c^{−(d+a)} (NaN for hard spheres).
    pub exponent: Estimate,
    /// White noise only: β' of ln f̃ ≈ c0 − β' z^{3/4} (= c^{3/2}) over the
    /// same window (NaN otherwise).
    pub slope_3_2: Estimate,
}

/// Theory values for comparison (docs/CONVENTIONS.md; NaN where none applies).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HcsTheory {
    /// van Noije–Ernst a2 (HCS or white noise); Maxwell model: the exact a2.
    pub a2_vne: f64,
    /// The alternative linearisation a2_vNE/(1 + a2_vNE) (HCS hard spheres).
    pub a2_alt: f64,
    /// The best theory a2: exact for the Maxwell HCS; for the hard-sphere
    /// HCS the first-order (a2, a3) Sonine solution from μ4 and μ6
    /// ([`granular_kinetics::theory::a2_a3_hcs_sonine`]); for white noise the
    /// (a2, a3) solution of the driven state
    /// ([`granular_kinetics::theory::a2_a3_white_noise_sonine`]).
    pub a2: f64,
    /// Hard spheres: a3 of the (a2, a3) Sonine solution (NaN otherwise).
    pub a3: f64,
    /// Haff's A with the measured a2 and a3, (1 + 3a2/16 + a3/64)
    /// ([`granular_kinetics::theory::haff_a_sonine`]; hard spheres).
    pub haff_a: f64,
    /// Haff's A with the van Noije–Ernst a2 (hard spheres).
    pub haff_a_vne: f64,
    /// ζ/ω: (1−r²)(1+3a2/16+a3/64)/(d(1−a2/16−a3/64)) with the measured a2
    /// and a3 ([`granular_kinetics::theory::zeta_over_omega_sonine`]; hard
    /// spheres);
    /// (1−r²)/(2d) exactly (Maxwell model).
    pub zeta_over_omega: f64,
    /// Tail slope β = dβ1/μ2 with the measured μ2 (hard-sphere HCS), or
    /// white noise β' = (2/3)√(2dβ1/μ2).
    pub tail_slope: f64,
    /// The standard error of `tail_slope` from the measured μ2's (the
    /// hard-sphere HCS value is exact given μ2: the loss-only balance of
    /// the large-c equation).
    #[serde(default)]
    pub tail_slope_stderr: f64,
    /// Hard-sphere HCS: the leading-order prefactor exponent κ of
    /// f̃ ≈ B c^κ e^{−βc}
    /// ([`granular_kinetics::theory::tail_prefactor_exponent_hcs`]; the
    /// local slope is β − κ/c + O(c^{−2})); NaN otherwise.
    #[serde(default = "nan")]
    pub tail_prefactor_exponent: f64,
    /// The same with the first-order μ2 and the van Noije–Ernst a2.
    pub tail_slope_first_order: f64,
    /// Maxwell-model HCS: the exact power-law exponent a (root of λ_s = sλ1).
    pub tail_exponent: f64,
    /// White noise: the steady temperature (m ξ0²/A)^{2/3} with the measured a2.
    pub temperature: f64,
    /// μ2 = (d/2)ζ/(nχσ^{d−1}v_T) from the measured A (hard spheres).
    pub mu2_measured: Estimate,
}

/// Result of a steady-state study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HcsResult {
    /// What was sampled.
    pub samples: SampleCounts,
    /// a2 (block jackknife; Maxwell model: robust Hill-tail estimator).
    pub a2: Estimate,
    /// a3 (same estimator as a2; NaN if the tail has no third moment).
    pub a3: Estimate,
    /// The full Sonine result (estimator, tail index).
    pub sonine: Sonine,
    /// Plain-moment a2 (equal to `a2` for hard spheres).
    pub a2_moments: Estimate,
    /// Haff's A = ζ/√T (hard spheres; NaN for the Maxwell model, whose ζ ∝ ω
    /// is independent of T).
    pub haff_a: Estimate,
    /// Reduced Â = A/(nχσ^{d−1}) (m = 1 units).
    pub haff_a_reduced: Estimate,
    /// ζ/ω: cooling per collision per particle.
    pub zeta_over_omega: Estimate,
    /// The full cooling-rate result.
    pub cooling: CoolingRate,
    /// Temperature: the steady T (white noise) or the held T0 (scaled HCS,
    /// stderr 0).
    pub temperature: Estimate,
    /// White noise: ζT measured from the dissipated energy, (2/d)·dE_diss/dt
    /// per particle (equals m ξ0² in the steady state); NaN otherwise.
    pub zeta_t: Estimate,
    /// White noise: energy injected per particle per unit time divided by
    /// (d/2) (equals m ξ0² by construction); NaN otherwise.
    pub injection: Estimate,
    /// White noise: the ξ0² used (NaN otherwise).
    pub xi0_sq: f64,
    /// φ(z) of the bulk snapshots (direct sampling) with batch-means
    /// errors (and f̃, φ/φ_M).
    pub phi: PhiTable,
    /// The tail fit (of the deep φ if there is one), if the data support one.
    pub tail: Option<TailResult>,
    /// Why there is no tail fit (if there is none).
    pub tail_error: Option<String>,
    /// Local slopes −d ln f̃/d√z (of the deep φ if there is one).
    pub local_slopes: Vec<LocalSlope>,
    /// (z, φ) of the smallest φ resolved with ≤ 10 % relative error (deep φ
    /// if there is one).
    pub depth: Option<(f64, f64)>,
    /// The tail quantity (β, β' or a) with statistical and systematic
    /// errors and whether it has converged (of the deep φ if there is one).
    pub asymptote: Option<Asymptote>,
    /// Hard-sphere HCS: the measured prefactor exponent κ = −b1 of the
    /// asymptote's extrapolation (f̃ ≈ B c^κ e^{−βc}); NaN otherwise.
    #[serde(default = "nan_estimate")]
    pub tail_prefactor_exponent: Estimate,
    /// Why there is no asymptote (if there is none).
    pub asymptote_error: Option<String>,
    /// The deep-tail estimate, if the run had the deep sampler.
    pub deep: Option<DeepTail>,
    /// Theory values.
    pub theory: HcsTheory,
    /// CPU seconds spent in the histograms and moment sums (all replicas).
    pub sampling_seconds: f64,
}
