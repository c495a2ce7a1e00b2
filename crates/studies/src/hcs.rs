//! The scaled homogeneous cooling state (HCS) and the white-noise driven
//! steady state: Sonine coefficients, the cooling rate, Haff's A = ζ/√T and
//! the scaled distribution φ(z) deep into the high-energy tail, all with
//! standard errors.
//!
//! # What a run does
//! Every replica (independent random stream, [`granular_dsmc::run_replicas`])
//! warms up for `warmup` collisions per particle, then takes a snapshot of z =
//! E/T every `snapshot_interval` collisions per particle for `collisions`
//! collisions per particle, feeding
//!
//! - a [`ScaledDistribution`] (φ(z), a2, a3; batch means over blocks of
//!   `collisions / blocks_per_replica` collisions per particle),
//! - a [`CoolingAccumulator`]: in the scaled HCS the rescaling removes the
//!   cooling from the velocities but the engine keeps it in ln T, so ζ/ω =
//!   −Δln T/Δτ and A = ζ/√T = −Δln T/Δs (s = ∫√T dt) exactly, without a fit;
//!   with white noise, Δln T is the collisional part, −ΔE_diss/((d/2)T);
//! - block sums of T and of the dissipated/injected energy (white noise:
//!   the steady temperature and the energy balance m ξ0² = ζT).
//!
//! The per-replica accumulators are merged in replica order, so results are
//! bit-identical for any number of threads. Blocks of different replicas are
//! independent, so the errors are batch-means/jackknife errors over
//! `replicas × blocks_per_replica` blocks.
//!
//! # Units
//! Those of the gas (default n = σ = m = 1, dilute χ = 1). A is in units of
//! 1/(√T·time); the reduced Â = A/(nχσ^{d−1}) is reported alongside.
//!
//! # Library use
//! [`estimate`] is the one-call API ("A(r), a2 and φ for this d, r, model,
//! drive and precision"); [`HcsStudy`] exposes every knob.
//! ```
//! use granular_studies::hcs::{estimate, HcsDrive, Precision};
//! use granular_studies::cooling::Model;
//! // a tiny run (use Precision::Standard or Deep for real work)
//! let size = Precision::Custom { particles: 2_000, replicas: 2, collisions: 40.0 };
//! let res = estimate(3, 0.9, Model::HardSphere, HcsDrive::Scaled, size)?;
//! let a = res.haff_a; // A = ζ/√T with its standard error
//! assert!((a.value - res.theory.haff_a).abs() < 5.0 * a.stderr + 1e-3);
//! assert!(res.a2.stderr > 0.0 && !res.phi.rows.is_empty());
//! # Ok::<(), granular_studies::StudyError>(())
//! ```

pub mod document;
pub mod job;
pub mod spec;

pub use job::HcsJob;
pub use spec::{DeepOptions, DriveKind, TailSpec};

use crate::cooling::nan_estimate;
pub use crate::cooling::Model;
use crate::deep::{self, DeepAcc, LevelChoice, PartnerChoice};
pub use crate::deep::{DeepSpec, DeepTail};
use crate::ensemble::{AnyEnsemble, ReplicaStates};
use crate::parts::{self, PilotData, ReplicaPool, WholeRun};
use crate::StudyError;
use granular_dsmc::{Axis, Config, Drive, Init, Kernel, Observer, Sample, Snapshot};
pub use granular_dsmc::{Clock, Levels};
use granular_kinetics::error::check;
use granular_kinetics::theory;
pub use granular_kinetics::{GasProperties, ParameterError};
use granular_similarity::cooling::mu2_from_reduced_haff_a;
pub use granular_similarity::cooling::CoolingRate;
use granular_similarity::sonine::{sonine, sonine_robust};
pub use granular_similarity::sonine::{Sonine, SonineMethod};
use granular_similarity::stats::jackknife;
use granular_similarity::tail::{
    asymptote, asymptote_jackknife, fit_exponential_tail, fit_power_tail, fit_stretched_tail,
    local_slope, AsymptoteOptions, TailWindow,
};
pub use granular_similarity::tail::{Asymptote, LocalSlope, TailFit, TailForm, TailNumber};
use granular_similarity::SimilarityError;
pub use granular_similarity::{BinSpec, Estimate, PhiRow, PhiTable};
use granular_similarity::{CoolingAccumulator, ScaledDistribution, WeightedDistribution};
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::time::Instant;

/// NaN (theory fields missing from older results).
fn nan() -> f64 {
    f64::NAN
}

/// The drive of a steady-state study.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum HcsDrive {
    /// The scaled HCS: free cooling with the velocities rescaled to T0 (an
    /// exact symmetry of the hard-sphere HCS).
    Scaled,
    /// White-noise thermostat with strength ξ0² (None: the value giving a
    /// steady temperature T ≈ T0 by the van Noije–Ernst theory) and kicks
    /// every `kick_interval` mean free times (a splitting parameter; the
    /// splitting error is O(kick_interval)).
    WhiteNoise {
        /// ξ0² (velocity² per unit time per component); None: automatic.
        xi0_sq: Option<f64>,
        /// Kick interval in mean free times, in (0, 1].
        kick_interval: f64,
    },
}

impl HcsDrive {
    /// White noise with the automatic ξ0² and kicks every 0.25 mean free times.
    pub fn white_noise() -> Self {
        HcsDrive::WhiteNoise {
            xi0_sq: None,
            kick_interval: 0.25,
        }
    }
}

/// A steady-state study: every input, validated by [`HcsStudy::validate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HcsStudy {
    /// Gas properties.
    pub gas: GasProperties,
    /// Restitution coefficient r.
    pub restitution: f64,
    /// Collision model (the Maxwell model runs at ω0(T0)).
    pub model: Model,
    /// Drive.
    pub drive: HcsDrive,
    /// Initial (and, scaled HCS, held) temperature T0.
    pub temperature: f64,
    /// Particles per replica.
    pub particles: usize,
    /// Independent replicas.
    pub replicas: usize,
    /// Worker threads (results do not depend on it).
    pub threads: usize,
    /// Warm-up collisions per particle before sampling.
    pub warmup: f64,
    /// Sampled collisions per particle per replica (after the warm-up).
    pub collisions: f64,
    /// Collisions per particle between snapshots.
    pub snapshot_interval: f64,
    /// Batch-means blocks per replica (≥ 2; block length
    /// `collisions / blocks_per_replica`, but at least
    /// [`MIN_BLOCK_COLLISIONS`] — fewer blocks in short runs — and at least
    /// one snapshot).
    pub blocks_per_replica: usize,
    /// Histogram bins.
    pub bins: BinSpec,
    /// Lower end of the tail-fit window in z (None: automatic).
    pub z_min: Option<f64>,
    /// Upper end of the tail-fit window in z (None: automatic).
    pub z_max: Option<f64>,
    /// Half width in √z of the local-slope windows.
    pub local_slope_half_width: f64,
    /// Engine clock.
    pub clock: Clock,
    /// Master seed.
    pub seed: u64,
    /// The deep-tail sampler (weighted tracers split on energy levels, see
    /// [`crate::deep`]); None: direct sampling only.
    #[serde(default)]
    pub deep: Option<DeepSpec>,
}

/// How much work [`estimate`] spends (wall times on 2 cores, 3D hard spheres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Precision {
    /// 10⁴ particles × 4 replicas × 400 collisions per particle (a few s).
    Quick,
    /// The `granular tail` sizes: 2·10⁴ particles × 4 replicas × 3000
    /// collisions per particle (≈ 15 s on 2 idle cores).
    Standard,
    /// 5·10⁴ particles × 8 replicas × 4000 collisions per particle (minutes).
    Deep,
    /// Explicit sizes.
    Custom {
        /// Particles per replica.
        particles: usize,
        /// Replicas.
        replicas: usize,
        /// Sampled collisions per particle per replica.
        collisions: f64,
    },
}

impl Precision {
    /// (particles per replica, replicas, sampled collisions per particle).
    pub fn sizes(&self) -> (usize, usize, f64) {
        match *self {
            Precision::Quick => (10_000, 4, 400.0),
            Precision::Standard => (20_000, 4, 3000.0),
            Precision::Deep => (50_000, 8, 4000.0),
            Precision::Custom {
                particles,
                replicas,
                collisions,
            } => (particles, replicas, collisions),
        }
    }
}

/// Estimates A(r) = ζ/√T, ζ/ω, a2, a3, φ(z) and its tail for dimension `dim`,
/// restitution `r`, collision `model` and `drive` (dilute gas, n = σ = m = 1,
/// T0 = 1, seed 1, all cores — the result does not depend on the thread
/// count). Returns values with standard errors; never prints.
///
/// Errors: [`StudyError::Parameter`] for invalid inputs (naming the
/// parameter), [`StudyError::Analysis`] if the data do not support an
/// estimate (e.g. too few blocks).
pub fn estimate(
    dim: usize,
    r: f64,
    model: Model,
    drive: HcsDrive,
    precision: Precision,
) -> Result<HcsResult, StudyError> {
    let mut s = HcsStudy::new(dim, r, model, drive)?;
    let (n, k, c) = precision.sizes();
    s.particles = n;
    s.replicas = k;
    s.collisions = c;
    s.threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    s.run()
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
    /// ([`theory::a2_a3_hcs_sonine`]); for white noise the (a2, a3)
    /// solution of the driven state ([`theory::a2_a3_white_noise_sonine`]).
    pub a2: f64,
    /// Hard spheres: a3 of the (a2, a3) Sonine solution (NaN otherwise).
    pub a3: f64,
    /// Haff's A with the measured a2 and a3, (1 + 3a2/16 + a3/64)
    /// ([`theory::haff_a_sonine`]; hard spheres).
    pub haff_a: f64,
    /// Haff's A with the van Noije–Ernst a2 (hard spheres).
    pub haff_a_vne: f64,
    /// ζ/ω: (1−r²)(1+3a2/16+a3/64)/(d(1−a2/16−a3/64)) with the measured a2
    /// and a3 ([`theory::zeta_over_omega_sonine`]; hard spheres);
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
    /// f̃ ≈ B c^κ e^{−βc} ([`theory::tail_prefactor_exponent_hcs`]; the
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

impl HcsStudy {
    /// Defaults for `dim`, `r`, `model`, `drive`: dilute n = σ = m = 1, T0 = 1,
    /// 2·10⁴ particles × 4 replicas, 50 warm-up and 3000 sampled collisions per
    /// particle, a snapshot every collision per particle, 16 blocks per
    /// replica, bins of width 0.1 in √z up to z = 400 then 40 per decade
    /// (as `granular tail`), automatic tail window, 1 thread, seed 1.
    pub fn new(dim: usize, r: f64, model: Model, drive: HcsDrive) -> Result<Self, StudyError> {
        let s = Self {
            gas: GasProperties::dilute(dim, 1.0, 1.0, 1.0)?,
            restitution: r,
            model,
            drive,
            temperature: 1.0,
            particles: 20_000,
            replicas: 4,
            threads: 1,
            warmup: 50.0,
            collisions: 3000.0,
            snapshot_interval: 1.0,
            blocks_per_replica: 16,
            bins: Self::tail_bins(0.1, model)?,
            z_min: None,
            z_max: None,
            local_slope_half_width: 0.5,
            clock: Clock::Mean,
            seed: 1,
            deep: None,
        };
        s.validate()?;
        Ok(s)
    }

    fn omega(&self) -> f64 {
        theory::omega0(&self.gas, self.temperature)
    }

    /// The white-noise strength ξ0² used (NaN for the scaled HCS): the given
    /// one, or ξ0² = ζ(T0)T0/m with the theory a2 (steady T ≈ T0).
    pub fn xi0_sq(&self) -> f64 {
        match self.drive {
            HcsDrive::Scaled => f64::NAN,
            HcsDrive::WhiteNoise {
                xi0_sq: Some(x), ..
            } => x,
            HcsDrive::WhiteNoise { xi0_sq: None, .. } => {
                let d = self.gas.dim();
                let r = self.restitution;
                let zeta = match self.model {
                    Model::HardSphere => theory::zeta(
                        &self.gas,
                        r,
                        self.temperature,
                        theory::a2_white_noise_vne(d, r),
                    ),
                    Model::Maxwell => (1.0 - r * r) * self.omega() / (2.0 * d as f64),
                };
                let x = zeta * self.temperature / self.gas.mass();
                if x > 0.0 {
                    x
                } else {
                    // elastic: no dissipation; any noise heats the gas
                    1e-3 * self.omega() * self.temperature / self.gas.mass()
                }
            }
        }
    }

    /// The engine configuration.
    pub fn config(&self) -> Result<Config, ParameterError> {
        let kernel = match self.model {
            Model::HardSphere => Kernel::HardSphere,
            Model::Maxwell => Kernel::Maxwell {
                frequency: self.omega(),
            },
        };
        let drive = match self.drive {
            HcsDrive::Scaled => Drive::Scaled,
            HcsDrive::WhiteNoise { kick_interval, .. } => Drive::WhiteNoise {
                xi0_sq: self.xi0_sq(),
                kick_interval,
            },
        };
        Config::new(
            self.gas,
            self.restitution,
            kernel,
            drive,
            Init::Maxwell {
                temperature: self.temperature,
            },
            self.particles,
            self.clock,
            self.seed,
        )
    }

    /// Checks every input; errors name the parameter and the allowed range.
    pub fn validate(&self) -> Result<(), ParameterError> {
        check(
            "temperature",
            self.temperature,
            |x| (1e-100..=1e100).contains(&x),
            "in [1e-100, 1e100]",
        )?;
        if let HcsDrive::WhiteNoise {
            xi0_sq: Some(x), ..
        } = self.drive
        {
            check("xi0-squared", x, |x| x > 0.0, "finite and > 0")?;
        }
        self.config()?;
        if self.particles < 100 {
            return Err(ParameterError::out_of_range(
                "particles",
                self.particles,
                ">= 100",
            ));
        }
        if self.replicas == 0 || self.replicas > 4096 {
            return Err(ParameterError::out_of_range(
                "replicas",
                self.replicas,
                "in [1, 4096]",
            ));
        }
        if self.threads == 0 || self.threads > 1024 {
            return Err(ParameterError::out_of_range(
                "threads",
                self.threads,
                "in [1, 1024]",
            ));
        }
        check(
            "warmup",
            self.warmup,
            |x| (0.0..=1e9).contains(&x),
            "in [0, 1e9] collisions per particle",
        )?;
        check(
            "collisions",
            self.collisions,
            |x| x > 0.0 && x <= 1e9,
            "in (0, 1e9] collisions per particle",
        )?;
        check(
            "snapshot-interval",
            self.snapshot_interval,
            |x| x >= 1e-3 && x <= self.collisions,
            "in [0.001, collisions] collisions per particle",
        )?;
        if self.blocks_per_replica < 2 || self.blocks_per_replica > 100_000 {
            return Err(ParameterError::out_of_range(
                "blocks",
                self.blocks_per_replica,
                "in [2, 100000]",
            ));
        }
        let snaps = self.snapshots_per_replica();
        if snaps < 2 * self.blocks_per_replica.max(2) {
            return Err(ParameterError::Inconsistent(format!(
                "collisions / snapshot-interval = {snaps} snapshots per replica: need >= 2 per block × {} blocks",
                self.blocks_per_replica
            )));
        }
        if snaps > 100_000_000 {
            return Err(ParameterError::out_of_range(
                "snapshot-interval",
                self.snapshot_interval,
                "such that collisions/snapshot-interval <= 1e8",
            ));
        }
        for (name, v) in [("z-min", self.z_min), ("z-max", self.z_max)] {
            if let Some(v) = v {
                check(name, v, |x| x >= 0.0, "finite and >= 0")?;
            }
        }
        if let (Some(a), Some(b)) = (self.z_min, self.z_max) {
            if b <= a {
                return Err(ParameterError::Inconsistent(format!(
                    "z-max ({b}) must be greater than z-min ({a})"
                )));
            }
        }
        check(
            "local-slope-half-width",
            self.local_slope_half_width,
            |x| x > 0.0,
            "finite and > 0",
        )?;
        if let Some(d) = &self.deep {
            d.validate(self.particles)?;
        }
        Ok(())
    }

    /// The bins of `granular tail --bin-width W`: width `W` in √z (in
    /// [0.001, 2]) up to z = [`Self::linear_bins_to`] of the model, then 40
    /// logarithmic bins per decade. Hard-sphere tails are straight lines in
    /// √z, so their bins stay uniform in √z (and narrow in ln φ: Δ ln φ ≈ βW)
    /// as deep as the deep sampler reaches; the Maxwell model's power laws
    /// are straight in ln z and reach z ≫ 10⁴, so logarithmic bins (Δ ln φ ≈
    /// (d + a) ln 10/80 ≈ 0.3) take over at z = 400.
    pub fn tail_bins(sqrt_z_width: f64, model: Model) -> Result<BinSpec, ParameterError> {
        let allowed = "in [0.001, 2] (bin width in sqrt(z))";
        let w = check(
            "bin-width",
            sqrt_z_width,
            |x| (1e-3..=2.0).contains(&x),
            allowed,
        )?;
        BinSpec::new(w, Self::linear_bins_to(model), 40.0)
            .map_err(|e| ParameterError::out_of_range("bin-width", w, format!("{allowed}: {e}")))
    }

    /// Where the bins of [`Self::tail_bins`] turn logarithmic: z = 10⁴
    /// (c = 100, far beyond any reachable hard-sphere depth) for hard
    /// spheres, z = 400 for the Maxwell model.
    pub fn linear_bins_to(model: Model) -> f64 {
        match model {
            Model::HardSphere => 1e4,
            Model::Maxwell => 400.0,
        }
    }

    /// Snapshots per replica (the first at the end of the warm-up included).
    pub fn snapshots_per_replica(&self) -> usize {
        (self.collisions / self.snapshot_interval).floor() as usize + 1
    }

    /// The sample points (collisions per particle) of a run without deep
    /// sampling, from the end of the warm-up (see [`Self::snapshot_points_from`]).
    pub fn snapshot_points(&self) -> Vec<f64> {
        self.snapshot_points_from(self.warmup)
    }

    /// The sample points (collisions per particle) from `start` on. Scaled
    /// HCS: equally spaced. White noise: spacing `snapshot_interval` on
    /// average with a golden-ratio jitter, τ_k = start + Δτ(k + frac(kg)), so
    /// that the snapshots do not lock to the phase of the periodic kicks
    /// (with kicks every 0.25 mean free times and one snapshot per collision
    /// per particle, every snapshot would fall at the same point of the
    /// kick–cool sawtooth and T would be biased by half its amplitude).
    pub fn snapshot_points_from(&self, start: f64) -> Vec<f64> {
        let k = self.snapshots_per_replica();
        let g = 0.5 * (5f64.sqrt() - 1.0);
        (0..k)
            .map(|i| {
                let x = i as f64;
                let jitter = match self.drive {
                    HcsDrive::Scaled => 0.0,
                    HcsDrive::WhiteNoise { .. } => (x * g).fract(),
                };
                start + (x + jitter) * self.snapshot_interval
            })
            .collect()
    }

    /// Points of deep pilot `stage` (0: bulk; 1, 2: tracers), one per
    /// snapshot interval.
    fn pilot_points(&self, stage: u8) -> usize {
        let Some(d) = &self.deep else { return 0 };
        let c = if stage == 0 {
            d.bulk_pilot_points() as f64
        } else {
            d.pilot / self.snapshot_interval
        };
        (c.ceil() as usize).max(2)
    }

    /// The form of the tail: exponential (hard-sphere HCS), c^{3/2}
    /// stretched (white noise) or a power law (Maxwell model, scaled HCS).
    pub fn tail_form(&self) -> TailForm {
        match (self.model, self.drive) {
            (Model::Maxwell, HcsDrive::Scaled) => TailForm::PowerLaw,
            (_, HcsDrive::WhiteNoise { .. }) => TailForm::Stretched,
            _ => TailForm::Exponential,
        }
    }

    /// d ln Φ̄/dx of the theory's asymptote in the tail variable x of
    /// [`Self::tail_form`] (−β first order, −β', −a exactly for the Maxwell
    /// model; NaN where there is none, e.g. r = 1), used to extrapolate the
    /// deep levels beyond the pilot's data.
    fn theory_tail_slope(&self) -> f64 {
        let d = self.gas.dim();
        let r = self.restitution;
        if r >= 1.0 {
            return f64::NAN;
        }
        match (self.model, self.drive) {
            (Model::Maxwell, HcsDrive::Scaled) => {
                -theory::imm_tail_exponent(d, r).unwrap_or(f64::NAN)
            }
            (Model::Maxwell, _) => f64::NAN,
            (Model::HardSphere, HcsDrive::Scaled) => {
                -theory::tail_beta_hcs(d, theory::mu2(d, r, theory::a2_hcs_vne(d, r)))
            }
            (Model::HardSphere, _) => -theory::tail_beta_white_noise(
                d,
                theory::mu2(d, r, theory::a2_white_noise_vne(d, r)),
            ),
        }
    }

    /// The time (collisions per particle) in which the deep tail relaxes
    /// down to the deepest level z_L from z_1 (see [`crate::deep`]):
    /// ln(z_L/z_1)/κ with the exact front speed κ (Maxwell model),
    /// ln(z_L/z_1)/(ζ/ω) (hard spheres, first-order ζ/ω: the slowest way up
    /// is not to collide), 30 (white noise, elastic).
    fn deep_relaxation(&self, levels: &Levels) -> f64 {
        let z = levels.z();
        let span = match (z.first(), z.last()) {
            (Some(a), Some(b)) if b > a => (b / a).ln(),
            _ => 1.0,
        };
        let d = self.gas.dim();
        let r = self.restitution;
        let tau = match (self.model, self.drive) {
            _ if r >= 1.0 => 30.0,
            (Model::Maxwell, HcsDrive::Scaled) => match theory::imm_front_speed(d, r) {
                Ok(k) if k > 0.0 => span / k,
                _ => 30.0,
            },
            (Model::HardSphere, HcsDrive::Scaled) => {
                span / theory::zeta_over_omega(d, r, theory::a2_hcs_vne(d, r))
            }
            _ => 30.0,
        };
        tau.clamp(10.0, 3e4)
    }

    /// The deep warm-up after the pilots: the given one, or three
    /// relaxation times ([`Self::deep_relaxation`]) less the `pilots`
    /// collisions per particle of tracer pilots already run (at least 10).
    fn deep_warmup(&self, levels: &Levels, pilots: f64) -> f64 {
        let Some(spec) = &self.deep else { return 0.0 };
        if let Some(w) = spec.warmup {
            return w;
        }
        (3.0 * self.deep_relaxation(levels) - pilots).max(10.0)
    }

    /// Snapshots per block of the deep estimate: at least four relaxation
    /// times (the weighted population is correlated that long: copies of one
    /// ancestor, and the reservoir's feedback; measured: blocks of about 2.7
    /// relaxation times underestimate the errors by 15–25 %, of 3.3 and more
    /// by none within the 10 % of a seed-scatter test), the direct blocks'
    /// length if longer, and at most a quarter of the sampling (two blocks
    /// per half; shorter sampling is flagged, see [`DeepTail::short_blocks`]).
    fn deep_snapshots_per_block(&self, levels: &Levels) -> (usize, bool) {
        let want = (4.0 * self.deep_relaxation(levels) / self.snapshot_interval).ceil() as usize;
        let most = (self.snapshots_per_replica() / 4).max(1);
        let spb = want.max(self.snapshots_per_block() / 2).min(most).max(1);
        (spb, spb < want)
    }

    /// Snapshots per batch-means block: `blocks_per_replica` blocks, but
    /// each at least [`MIN_BLOCK_COLLISIONS`] collisions per particle long
    /// (and at least two blocks per replica), so that consecutive blocks
    /// are independent (a safety margin: measured over 40 seeds at d = 3,
    /// r = 0.9, the a2 scatter/stderr was 1.09 ± 0.11 with blocks of 12.5
    /// collisions per particle, 1.03 with blocks of 50, and 0.98 pooled over
    /// 156 dof with blocks of 25 — all within their uncertainty of 1).
    pub fn snapshots_per_block(&self) -> usize {
        let snaps = self.snapshots_per_replica();
        let min_len = (MIN_BLOCK_COLLISIONS / self.snapshot_interval).ceil() as usize;
        (snaps / self.blocks_per_replica)
            .max(min_len)
            .min(snaps / 2)
            .max(1)
    }

    /// Runs the study.
    pub fn run(&self) -> Result<HcsResult, StudyError> {
        self.run_with_progress(&|_| {})
    }

    /// Runs the study, calling `progress(fraction)` (0 to 1, from any thread)
    /// after every snapshot of every replica.
    pub fn run_with_progress(
        &self,
        progress: &(dyn Fn(f64) + Sync),
    ) -> Result<HcsResult, StudyError> {
        let mut run = HcsRun::new(self)?;
        while !run.step(STEP_POINTS)? {
            progress(run.fraction_done());
        }
        progress(1.0);
        run.finish()
    }

    fn analyse(
        &self,
        reps: Vec<ReplicaData>,
        deep_data: Option<(Vec<DeepAcc>, DeepRun, f64)>,
    ) -> Result<HcsResult, StudyError> {
        let d = self.gas.dim();
        let df = d as f64;
        let r = self.restitution;
        let mut it = reps.into_iter();
        let first = it.next().expect("at least one replica");
        let mut hist = first.hist;
        let mut cool = first.cool;
        let mut blocks = first.blocks;
        let mut counts = first.counts;
        let mut sampling_seconds = first.seconds;
        for rep in it {
            hist.merge(rep.hist)?;
            cool.merge(rep.cool)?;
            blocks.extend(rep.blocks);
            counts.collisions += rep.counts.collisions;
            counts.candidates += rep.counts.candidates;
            counts.collisions_per_particle += rep.counts.collisions_per_particle;
            sampling_seconds += rep.seconds;
        }
        counts.snapshots = hist.snapshots();
        counts.samples = hist.samples();
        let plain = sonine(&hist)?;
        let son = match self.model {
            Model::HardSphere => plain.clone(),
            Model::Maxwell => sonine_robust(&hist, None)?,
        };
        counts.blocks = son.blocks;
        let mut cooling = cool.estimate()?;
        if self.model == Model::Maxwell {
            // the Maxwell model collides at the fixed ω0(T0), whatever T is:
            // a collision frequency per √T means nothing for it (NaN: null)
            cooling.omega_over_sqrt_t = Estimate::new(f64::NAN, f64::NAN);
        }
        let direct = hist.phi()?;
        let deep = match deep_data {
            Some((accs, run, warmup)) => Some(deep::analyse(
                accs,
                &direct,
                &hist.jackknife_phi()?,
                deep::DeepSetup {
                    levels: run.levels,
                    partner_z: run.partner_z,
                    warmup,
                    roots: self.deep.as_ref().map_or(0, |d| d.tracers),
                    cap: run.cap,
                    short_blocks: run.short_blocks,
                },
            )?),
            None => None,
        };
        // the tail analyses use the deep φ when there is one
        let phi = deep.as_ref().map_or(&direct, |d| &d.phi);
        let white = matches!(self.drive, HcsDrive::WhiteNoise { .. });
        let nan = Estimate::new(f64::NAN, f64::NAN);
        let k = self.gas.rate_prefactor();
        let (haff_a, haff_a_reduced) = match self.model {
            Model::HardSphere => (
                cooling.haff_a,
                Estimate::new(cooling.haff_a.value / k, cooling.haff_a.stderr / k),
            ),
            Model::Maxwell => (nan, nan),
        };
        // temperature and energy balance from the block sums
        // rows: [snapshots, ΣT, Δt, E_diss, E_inj]
        let rows: Vec<Vec<f64>> = blocks.iter().map(|b| b.to_vec()).collect();
        let (temperature, zeta_t, injection) = if white && rows.len() >= 2 {
            let t = jackknife(&rows, |s| s[1] / s[0])?;
            let zt = jackknife(&rows, |s| 2.0 / df * s[3] / s[2])?;
            let inj = jackknife(&rows, |s| 2.0 / df * s[4] / s[2])?;
            (t, zt, inj)
        } else if white {
            (nan, nan, nan)
        } else {
            (Estimate::new(self.temperature, 0.0), nan, nan)
        };
        // tail
        let window = TailWindow {
            z_min: self.z_min,
            z_max: self.z_max,
            ..TailWindow::default()
        };
        let fit = match self.model {
            Model::HardSphere if self.z_min.is_none() => straight_exponential_tail(phi, &window),
            Model::HardSphere => fit_exponential_tail(phi, &window),
            Model::Maxwell => fit_power_tail(phi, &window),
        };
        let (tail, tail_error) = match fit {
            Ok(f) => {
                let (kind, slope, exponent) = match self.model {
                    Model::HardSphere => ("exponential", f.value, nan),
                    Model::Maxwell => ("power-law", nan, f.value),
                };
                let slope_3_2 = if white {
                    // same window as the √z fit (bins are selected by z)
                    let w32 = TailWindow {
                        z_min: Some(f.z_min),
                        z_max: Some(f.z_max),
                        ..window
                    };
                    fit_stretched_tail(phi, &w32, 1.5).map_or(nan, |t| t.value)
                } else {
                    nan
                };
                (
                    Some(TailResult {
                        kind: kind.into(),
                        fit: f,
                        slope,
                        exponent,
                        slope_3_2,
                    }),
                    None,
                )
            }
            Err(e) => (None, Some(e.to_string())),
        };
        let local_slopes = local_slope(
            phi,
            self.local_slope_half_width,
            &TailWindow {
                z_min: None,
                z_max: None,
                ..TailWindow::default()
            },
        )?;
        let depth = phi.depth(0.1);
        // the asymptote with its total error: windows of two decades of φ
        // when the deep sampler reaches below 10⁻¹⁰, else of one decade
        let decades = match depth {
            Some((_, p)) if p < 1e-10 => 2.0,
            _ => 1.0,
        };
        let options = AsymptoteOptions {
            decades,
            // the deep sampler's deepest bins are its noisiest (few
            // families): its windows take bins resolved to 10 %
            max_rel: if deep.is_some() { 0.1 } else { 0.3 },
            ..AsymptoteOptions::default()
        };
        // errors from the delete-one-block estimates of the same φ (the
        // bins of the deep tail are strongly correlated)
        let jackknife = match &deep {
            Some(d) => Some(d.jackknife.clone()),
            None => hist.jackknife_phi().ok(),
        };
        let fitted = match &jackknife {
            Some(jk) => asymptote_jackknife(phi, jk, self.tail_form(), &options),
            None => asymptote(phi, self.tail_form(), &options),
        };
        let (asymptote, asymptote_error) = match fitted {
            Ok(a) => (Some(a), None),
            Err(e) => (None, Some(e.to_string())),
        };
        let hs_hcs = self.model == Model::HardSphere && !white;
        let tail_prefactor_exponent = match asymptote.as_ref().and_then(|a| a.first) {
            Some(f) if hs_hcs => Estimate::new(-f.b1.value, f.b1.stderr),
            _ => nan,
        };
        // theory
        let a2m = son.a2.value;
        // the measured a3 enters A and ζ/ω linearly (a3/64; 0 if not finite)
        let a3m = if son.a3.value.is_finite() {
            son.a3.value
        } else {
            0.0
        };
        let theory = match self.model {
            Model::HardSphere => {
                let a2_vne = if white {
                    theory::a2_white_noise_vne(d, r)
                } else {
                    theory::a2_hcs_vne(d, r)
                };
                let mu2 = mu2_from_reduced_haff_a(d, haff_a_reduced);
                let mu2_first = theory::mu2(d, r, a2_vne);
                let beta = |m: f64| {
                    if white {
                        theory::tail_beta_white_noise(d, m)
                    } else {
                        theory::tail_beta_hcs(d, m)
                    }
                };
                let (a2_best, a3_best) = if white {
                    theory::a2_a3_white_noise_sonine(d, r)?
                } else {
                    theory::a2_a3_hcs_sonine(d, r)?
                };
                HcsTheory {
                    a2_vne,
                    a2_alt: if white {
                        f64::NAN
                    } else {
                        theory::a2_hcs_alt(d, r)
                    },
                    a2: a2_best,
                    a3: a3_best,
                    haff_a: theory::haff_a_sonine(&self.gas, r, a2m, a3m),
                    haff_a_vne: theory::haff_a(&self.gas, r, a2_vne),
                    zeta_over_omega: theory::zeta_over_omega_sonine(d, r, a2m, a3m),
                    tail_slope: if r < 1.0 { beta(mu2.value) } else { f64::NAN },
                    // β ∝ 1/μ2 (HCS), β' ∝ μ2^{−1/2} (white noise)
                    tail_slope_stderr: if r < 1.0 {
                        beta(mu2.value) * mu2.stderr / mu2.value * if white { 0.5 } else { 1.0 }
                    } else {
                        f64::NAN
                    },
                    tail_prefactor_exponent: if r < 1.0 && !white {
                        theory::tail_prefactor_exponent_hcs(d, r)
                    } else {
                        f64::NAN
                    },
                    tail_slope_first_order: if r < 1.0 { beta(mu2_first) } else { f64::NAN },
                    tail_exponent: f64::NAN,
                    temperature: if white {
                        theory::white_noise_temperature(&self.gas, r, self.xi0_sq(), a2m)
                    } else {
                        f64::NAN
                    },
                    mu2_measured: mu2,
                }
            }
            Model::Maxwell => {
                let exact = if white {
                    f64::NAN
                } else {
                    theory::imm_a2(d, r)
                };
                let zo = (1.0 - r * r) / (2.0 * df);
                HcsTheory {
                    a2_vne: exact,
                    a2_alt: f64::NAN,
                    a2: exact,
                    a3: f64::NAN,
                    haff_a: f64::NAN,
                    haff_a_vne: f64::NAN,
                    zeta_over_omega: zo,
                    tail_slope: f64::NAN,
                    tail_slope_stderr: f64::NAN,
                    tail_prefactor_exponent: f64::NAN,
                    tail_slope_first_order: f64::NAN,
                    tail_exponent: if white || r >= 1.0 {
                        f64::NAN
                    } else {
                        theory::imm_tail_exponent(d, r).unwrap_or(f64::NAN)
                    },
                    temperature: if white {
                        self.gas.mass() * self.xi0_sq() / (zo * self.omega())
                    } else {
                        f64::NAN
                    },
                    mu2_measured: nan,
                }
            }
        };
        Ok(HcsResult {
            samples: counts,
            a2: son.a2,
            a3: son.a3,
            sonine: son,
            a2_moments: plain.a2,
            haff_a,
            haff_a_reduced,
            zeta_over_omega: cooling.zeta_over_omega,
            cooling,
            temperature,
            zeta_t,
            injection,
            xi0_sq: self.xi0_sq(),
            phi: direct,
            tail,
            tail_error,
            local_slopes,
            depth,
            asymptote,
            asymptote_error,
            tail_prefactor_exponent,
            deep,
            theory,
            sampling_seconds,
        })
    }
}

/// The automatic window of the hard-sphere tail fit: the lowest z_min (a
/// significant bin at z ≥ 2) from which ln f̃ = c0 − β√z is a straight line
/// within the errors (χ²/dof ≤ 1.5 over ≥ 6 bins) up to the end of the
/// significant bins. The approach to the asymptote is curved (the local
/// slope rises towards β), so a window that starts too low biases β low;
/// if no such window exists, the similarity crate's default window is used.
fn straight_exponential_tail(phi: &PhiTable, w: &TailWindow) -> Result<TailFit, SimilarityError> {
    let default = fit_exponential_tail(phi, w);
    let candidates: Vec<f64> = phi
        .rows
        .iter()
        .filter(|r| {
            r.z >= 2.0
                && r.count >= w.min_count
                && r.phi > 0.0
                && r.stderr > 0.0
                && r.stderr <= w.max_rel * r.phi
        })
        .map(|r| r.z_lo)
        .collect();
    for z0 in candidates {
        let win = TailWindow {
            z_min: Some(z0),
            ..*w
        };
        match fit_exponential_tail(phi, &win) {
            Ok(f) if f.points >= 6 && f.chi2_per_dof <= 1.5 => return Ok(f),
            Ok(f) if f.points < 6 => break,
            Err(_) => break,
            _ => {}
        }
    }
    default
}

/// The most tracer pilot stages of a deep run (see [`crate::deep`]).
const MAX_TRACER_PILOTS: u8 = 4;

/// Snapshot points advanced per [`HcsRun::step`] by [`HcsStudy::run`]
/// (and warm-up collisions per particle per step, in units of the snapshot
/// interval), so that a run can be interrupted and checkpointed often.
const STEP_POINTS: usize = 16;

/// Where a run stands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "phase")]
enum Phase {
    /// The bulk warm-up, done up to `done` collisions per particle.
    Warmup { done: f64 },
    /// Deep pilot `stage` (0: bulk snapshots; 1, 2: tracers), next point `next`.
    Pilot { stage: u8, next: usize },
    /// The deep warm-up, next point `next`.
    DeepWarmup { next: usize },
    /// Sampling, next snapshot point `next`.
    Sampling { next: usize },
}

/// The deep sampler's state between steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct DeepRun {
    /// Current levels (provisional during the pilots).
    levels: Levels,
    /// The partner threshold.
    partner_z: Option<f64>,
    /// τ at the start of the current pilot / warm-up phase.
    phase_start: f64,
    /// Points of the deep warm-up.
    warmup_points: usize,
    /// The population cap per replica.
    cap: usize,
    /// True if the sampling is too short for deep blocks of four
    /// relaxation times (the errors may then be underestimated).
    #[serde(default)]
    short_blocks: bool,
}

/// The shortest batch-means block of the bulk estimators, in collisions per
/// particle: several relaxation times of the global ⟨z²⟩ (whose
/// fluctuations decay within a few collisions per particle).
pub const MIN_BLOCK_COLLISIONS: f64 = 50.0;

/// A resumable snapshot of a scaled-HCS / driven run, taken between steps:
/// restoring it continues bit for bit. A snapshot of a block of replicas
/// (a part of a run, [`HcsRun::new_block`]) holds that block; the blocks'
/// snapshots [`HcsCheckpoint::join`] into the whole run's, and
/// [`HcsCheckpoint::split`] shares it out into any blocks again.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HcsCheckpoint {
    /// The study (all inputs).
    pub study: HcsStudy,
    phase: Phase,
    #[serde(default)]
    between: Option<f64>,
    /// τ of the first sampling point.
    sampling_start: f64,
    deep: Option<DeepRun>,
    /// The first replica of the snapshot (0 for a whole run; absent in
    /// files of whole runs).
    #[serde(default, skip_serializing_if = "crate::cooling::is_zero")]
    first_replica: usize,
    /// The per-replica accumulators.
    accs: Vec<ReplicaAcc>,
    /// The engine states.
    states: ReplicaStates,
}

type Shared<'a> = (
    &'a HcsStudy,
    &'a Phase,
    &'a Option<f64>,
    f64,
    &'a Option<DeepRun>,
);

/// The state every part of a run shares (identical on all parts between
/// steps): the study apart from its thread count, the phase, where the
/// sampling started, the deep sampler's levels.
fn same_run(a: Shared<'_>, b: Shared<'_>) -> bool {
    let threads = HcsStudy {
        threads: a.0.threads,
        ..b.0.clone()
    };
    threads == *a.0 && a.1 == b.1 && a.2 == b.2 && a.3.to_bits() == b.3.to_bits() && a.4 == b.4
}

impl HcsCheckpoint {
    /// The replicas it holds.
    pub fn replicas(&self) -> Range<usize> {
        self.first_replica..self.first_replica + self.accs.len()
    }

    fn shared(&self) -> Shared<'_> {
        (
            &self.study,
            &self.phase,
            &self.between,
            self.sampling_start,
            &self.deep,
        )
    }

    /// Joins the snapshots of the blocks of a run, taken between the same
    /// two steps and given in block order, into the snapshot of the whole run.
    pub fn join(parts: Vec<HcsCheckpoint>) -> Result<Self, StudyError> {
        let first = parts
            .first()
            .ok_or_else(|| parts::inconsistent("no parts"))?;
        if parts.iter().any(|p| !same_run(p.shared(), first.shared())) {
            return Err(parts::inconsistent("different studies or phases"));
        }
        let (study, phase, between, sampling_start, deep) = (
            first.study.clone(),
            first.phase,
            first.between,
            first.sampling_start,
            first.deep.clone(),
        );
        let mut accs = Vec::new();
        let mut states = Vec::new();
        for p in parts {
            let range = p.replicas();
            accs.push((range.clone(), p.accs));
            states.push((range, p.states));
        }
        Ok(Self {
            phase,
            between,
            sampling_start,
            deep,
            first_replica: 0,
            accs: parts::join_blocks(accs, study.replicas)?,
            states: ReplicaStates::join(states, study.replicas)?,
            study,
        })
    }

    /// The snapshots of `blocks` of the replicas it holds (contiguous,
    /// covering them, in order): a joined snapshot shared out again.
    pub fn split(self, blocks: &[Range<usize>]) -> Result<Vec<Self>, StudyError> {
        let whole = self.replicas();
        if self.states.len() != self.accs.len() {
            return Err(parts::inconsistent("as many engine states as accumulators"));
        }
        let accs = parts::split_blocks(self.accs, whole.clone(), blocks)?;
        let states = self.states.split(whole, blocks)?;
        Ok(blocks
            .iter()
            .zip(accs.into_iter().zip(states))
            .map(|(b, (accs, states))| Self {
                study: self.study.clone(),
                phase: self.phase,
                between: self.between,
                sampling_start: self.sampling_start,
                deep: self.deep.clone(),
                first_replica: b.start,
                accs,
                states,
            })
            .collect())
    }
}

/// The accumulators of a block of replicas of a scaled-HCS / driven run:
/// what a part of a run split over processes contributes to the result
/// (the engine states stay where they are: this is the accumulator size,
/// independent of N and of the number of collisions). The parts
/// [`HcsPart::join`] into the whole run's, whose analysis is that of the
/// run in one piece, bit for bit.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HcsPart {
    study: HcsStudy,
    phase: Phase,
    between: Option<f64>,
    sampling_start: f64,
    deep: Option<DeepRun>,
    replicas: Range<usize>,
    accs: Vec<ReplicaAcc>,
}

impl HcsPart {
    /// The replicas of the part.
    pub fn replicas(&self) -> Range<usize> {
        self.replicas.clone()
    }

    fn shared(&self) -> Shared<'_> {
        (
            &self.study,
            &self.phase,
            &self.between,
            self.sampling_start,
            &self.deep,
        )
    }

    /// Joins the parts of a run (taken between the same two steps, in
    /// block order) into the whole run's.
    pub fn join(parts: Vec<HcsPart>) -> Result<Self, StudyError> {
        let first = parts
            .first()
            .ok_or_else(|| parts::inconsistent("no parts"))?;
        if parts.iter().any(|p| !same_run(p.shared(), first.shared())) {
            return Err(parts::inconsistent("different studies or phases"));
        }
        let whole = Self {
            study: first.study.clone(),
            phase: first.phase,
            between: first.between,
            sampling_start: first.sampling_start,
            deep: first.deep.clone(),
            replicas: 0..first.study.replicas,
            accs: Vec::new(),
        };
        let accs = parts::join_blocks(
            parts.into_iter().map(|p| (p.replicas, p.accs)),
            whole.study.replicas,
        )?;
        Ok(Self { accs, ..whole })
    }

    /// The analysis of the snapshots so far (see [`HcsRun::result`]); only
    /// the whole run has one.
    pub fn result(&self) -> Result<HcsResult, StudyError> {
        self.clone().into_result()
    }

    /// [`HcsPart::result`], consuming the part.
    pub fn into_result(self) -> Result<HcsResult, StudyError> {
        if self.replicas != (0..self.study.replicas) {
            return Err(parts::inconsistent(format!(
                "replicas {:?} are a part of the run of {}: join the parts for its result",
                self.replicas, self.study.replicas
            )));
        }
        let mut deep_accs = Vec::new();
        let reps = self
            .accs
            .into_iter()
            .map(|mut a| {
                if let Some(d) = a.deep.take() {
                    deep_accs.push(d);
                }
                a.finish()
            })
            .collect::<Result<Vec<_>, _>>()?;
        let deep = match (self.deep, deep_accs.is_empty()) {
            (Some(d), false) => Some((deep_accs, d, self.sampling_start - self.study.warmup)),
            _ => None,
        };
        self.study.analyse(reps, deep)
    }
}

/// A scaled-HCS / driven study in progress: [`HcsRun::step`] advances all
/// replicas (warm-up first, then the deep pilots and warm-up if any, then
/// snapshot points); checkpoint between steps. A run of a block of the
/// replicas ([`HcsRun::new_block`]) is a part of a run split over
/// processes (see [`crate::parts`]); it advances with
/// [`HcsRun::advance_pooled`].
pub struct HcsRun {
    study: HcsStudy,
    phase: Phase,
    /// τ reached between two observation points, if the run stands there.
    between: Option<f64>,
    sampling_start: f64,
    deep: Option<DeepRun>,
    /// The replicas of this run (all, or a block).
    replicas: Range<usize>,
    accs: Vec<ReplicaAcc>,
    ensemble: AnyEnsemble,
}

impl HcsRun {
    /// Starts a run (nothing simulated yet).
    pub fn new(study: &HcsStudy) -> Result<Self, StudyError> {
        Self::new_block(study, 0..study.replicas)
    }

    /// Starts the part of a run that runs replicas `block` (k0..k1, a
    /// non-empty block of 0..`study.replicas`); see [`crate::parts`].
    pub fn new_block(study: &HcsStudy, block: Range<usize>) -> Result<Self, StudyError> {
        study.validate()?;
        parts::check_block(&block, study.replicas)?;
        let cfg = study.config()?;
        let spb = study.snapshots_per_block();
        let accs = block
            .clone()
            .map(|_| ReplicaAcc::new(study, spb))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            study: study.clone(),
            phase: Phase::Warmup { done: 0.0 },
            between: None,
            sampling_start: study.warmup,
            deep: None,
            accs,
            ensemble: AnyEnsemble::new(&cfg, block.clone(), study.threads)?,
            replicas: block,
        })
    }

    /// Restores a run (or the part of one, if the checkpoint holds a block
    /// of its replicas) from a checkpoint on `threads` threads (the result
    /// does not depend on it).
    pub fn resume(cp: HcsCheckpoint, threads: usize) -> Result<Self, StudyError> {
        let block = cp.replicas();
        let mut study = cp.study;
        study.threads = threads;
        study.validate()?;
        let cfg = study.config()?;
        let bad = || {
            StudyError::Parameter(ParameterError::Inconsistent(
                "checkpoint is inconsistent: phase, sample index or replica count".into(),
            ))
        };
        if block.is_empty()
            || block.end > study.replicas
            || (study.deep.is_some()
                && cp.deep.is_none()
                && !matches!(cp.phase, Phase::Warmup { .. }))
        {
            return Err(bad());
        }
        let ok = match cp.phase {
            Phase::Warmup { done } => done <= study.warmup,
            Phase::Pilot { stage, next } => {
                stage <= MAX_TRACER_PILOTS && cp.deep.is_some() && next <= study.pilot_points(stage)
            }
            Phase::DeepWarmup { next } => cp.deep.as_ref().is_some_and(|d| next <= d.warmup_points),
            // a deep study has its tracers from the pilots on (not in the
            // bulk warm-up)
            Phase::Sampling { next } => {
                next <= study.snapshots_per_replica() && (study.deep.is_none() || cp.deep.is_some())
            }
        };
        if !ok {
            return Err(bad());
        }
        Ok(Self {
            study: study.clone(),
            phase: cp.phase,
            between: cp.between,
            sampling_start: cp.sampling_start,
            deep: cp.deep,
            accs: cp.accs,
            ensemble: AnyEnsemble::from_states(&cfg, cp.states, block.len(), threads)?,
            replicas: block,
        })
    }

    /// The study being run.
    pub fn study(&self) -> &HcsStudy {
        &self.study
    }

    /// The replicas this run runs (all of the study's, or a block).
    pub fn replicas(&self) -> Range<usize> {
        self.replicas.clone()
    }

    /// Fraction of the work done (in collisions per particle; the deep
    /// warm-up is estimated until the pilots have fixed it).
    pub fn fraction_done(&self) -> f64 {
        let s = &self.study;
        let dt = s.snapshot_interval;
        let pilots = match &s.deep {
            Some(_) => (s.pilot_points(0) + 2 * s.pilot_points(1)) as f64 * dt,
            None => 0.0,
        };
        let deep_warm = match (&s.deep, &self.deep) {
            (Some(_), Some(d))
                if !matches!(self.phase, Phase::Pilot { .. } | Phase::Warmup { .. }) =>
            {
                d.warmup_points as f64 * dt
            }
            (Some(d), _) => d.warmup.unwrap_or(100.0),
            (None, _) => 0.0,
        };
        let total = s.warmup + pilots + deep_warm + s.collisions;
        let done = match self.phase {
            Phase::Warmup { done } => done,
            Phase::Pilot { stage, next } => {
                s.warmup
                    + (0..stage).map(|k| s.pilot_points(k)).sum::<usize>() as f64 * dt
                    + next as f64 * dt
            }
            Phase::DeepWarmup { next } => s.warmup + pilots + next as f64 * dt,
            Phase::Sampling { next } => {
                s.warmup + pilots + deep_warm + next.saturating_sub(1) as f64 * dt
            }
        };
        (done / total).clamp(0.0, 1.0)
    }

    /// True when every snapshot has been taken.
    pub fn is_done(&self) -> bool {
        matches!(self.phase, Phase::Sampling { next } if next >= self.study.snapshots_per_replica())
    }

    /// One step: `max_points` snapshot intervals of work ([`HcsRun::advance`]).
    /// Returns true when the run is complete.
    pub fn step(&mut self, max_points: usize) -> Result<bool, StudyError> {
        self.advance(max_points.max(1) as f64 * self.study.snapshot_interval)
    }

    /// True while the bulk warm-up is not complete (no snapshots yet).
    pub fn in_warmup(&self) -> bool {
        matches!(self.phase, Phase::Warmup { .. })
    }

    /// True where [`HcsRun::checkpoint`] can be taken: always (the engine
    /// states are complete, running sums included, and the observers only
    /// change at observation points).
    pub fn can_checkpoint(&self) -> bool {
        true
    }

    /// The observation points of the current phase and the index of the
    /// next one (empty in the bulk warm-up).
    fn phase_points(&self) -> (Vec<f64>, usize) {
        let dt = self.study.snapshot_interval;
        let spaced = |start: f64, n: usize| -> Vec<f64> {
            (0..n).map(|i| start + (i + 1) as f64 * dt).collect()
        };
        match (self.phase, &self.deep) {
            (Phase::Warmup { .. }, _) => (Vec::new(), 0),
            (Phase::Pilot { stage, next }, Some(d)) => {
                (spaced(d.phase_start, self.study.pilot_points(stage)), next)
            }
            (Phase::DeepWarmup { next }, Some(d)) => (spaced(d.phase_start, d.warmup_points), next),
            (Phase::Sampling { next }, _) => {
                (self.study.snapshot_points_from(self.sampling_start), next)
            }
            _ => (Vec::new(), 0),
        }
    }

    /// About `work` collisions per particle: a part of the bulk warm-up
    /// until it is complete, then the observation points of the current
    /// phase within `work` of the current position, or a part of the
    /// interval to the next one. Returns true when the run is complete.
    ///
    /// The run in parts gives the same bits as in one piece: the engine
    /// stops exactly after a given number of collisions and continues as if
    /// it had not stopped, and its checkpointed state is complete.
    pub fn advance(&mut self, work: f64) -> Result<bool, StudyError> {
        let mut whole = WholeRun {
            replicas: self.study.replicas,
        };
        self.advance_pooled(work, &mut whole)
    }

    /// [`HcsRun::advance`] of a run that may be a part of one split over
    /// processes: at the end of a deep pilot stage the pilot data of all
    /// replicas are pooled through `pool` (see [`crate::parts`]). Every
    /// part must take the same steps (same `work` from the same point):
    /// the steps depend on nothing but the point and `work`.
    pub fn advance_pooled(
        &mut self,
        work: f64,
        pool: &mut dyn ReplicaPool,
    ) -> Result<bool, StudyError> {
        let work = if work.is_finite() && work > 0.0 {
            work
        } else {
            0.0
        };
        if let Phase::Warmup { done } = self.phase {
            let to = (done + work).min(self.study.warmup);
            self.ensemble.advance_all(Axis::CollisionsPerParticle, to);
            self.phase = if to >= self.study.warmup {
                if self.study.deep.is_some() {
                    self.start_pilot(0);
                    Phase::Pilot { stage: 0, next: 0 }
                } else {
                    Phase::Sampling { next: 0 }
                }
            } else {
                Phase::Warmup { done: to }
            };
            return Ok(self.is_done());
        }
        let (points, next) = self.phase_points();
        let here = self.between.unwrap_or(match next {
            0 => self.phase_origin(),
            k => points[k - 1],
        });
        let target = here + work;
        let end = next + points[next..].iter().take_while(|&&p| p <= target).count();
        if end == next && next < points.len() {
            self.ensemble
                .advance_all(Axis::CollisionsPerParticle, target);
            self.between = Some(target);
            return Ok(false);
        }
        self.between = None;
        self.ensemble.observe_points(
            Axis::CollisionsPerParticle,
            &points[next..end],
            &mut self.accs,
        );
        let done_phase = end >= points.len();
        if let Some(e) = self.accs.iter().find_map(|a| a.err.clone()) {
            if done_phase && matches!(self.phase, Phase::Pilot { .. }) {
                // the other parts are at the pooling now: tell them
                let _ = pool.pool(Err(e.clone().into()));
            }
            return Err(e.into());
        }
        match self.phase {
            Phase::Pilot { stage, .. } => {
                self.phase = Phase::Pilot { stage, next: end };
                if done_phase {
                    self.end_pilot(stage, pool)?;
                }
            }
            Phase::DeepWarmup { .. } => {
                self.phase = Phase::DeepWarmup { next: end };
                if done_phase {
                    let d = self.deep.as_ref().expect("deep state in the warm-up");
                    self.sampling_start =
                        d.phase_start + d.warmup_points as f64 * self.study.snapshot_interval;
                    self.start_sampling();
                }
            }
            Phase::Sampling { .. } => self.phase = Phase::Sampling { next: end },
            Phase::Warmup { .. } => {}
        }
        Ok(self.is_done())
    }

    /// τ where the current phase starts.
    fn phase_origin(&self) -> f64 {
        match (self.phase, &self.deep) {
            (Phase::Pilot { .. } | Phase::DeepWarmup { .. }, Some(d)) => d.phase_start,
            (Phase::Sampling { .. }, _) => self.sampling_start,
            _ => self.study.warmup,
        }
    }

    /// τ now (all replicas are at the same point between steps).
    fn now(&self) -> f64 {
        let dt = self.study.snapshot_interval;
        match (&self.deep, self.phase) {
            (Some(d), Phase::Pilot { next, .. } | Phase::DeepWarmup { next }) => {
                d.phase_start + next as f64 * dt
            }
            _ => self.study.warmup,
        }
    }

    /// Starts pilot `stage`: fresh pilot accumulators; stage 0 observes the bulk.
    fn start_pilot(&mut self, stage: u8) {
        let start = if stage == 0 {
            self.study.warmup
        } else {
            self.now()
        };
        let spec = self.study.deep.clone().expect("deep spec");
        for a in self.accs.iter_mut() {
            a.stage = if stage == 0 {
                Stage::BulkPilot
            } else {
                Stage::TracerPilot
            };
            a.pilot = WeightedDistribution::new(self.study.gas.dim(), self.study.bins, 1).ok();
        }
        match self.deep.as_mut() {
            Some(d) => d.phase_start = start,
            None => {
                self.deep = Some(DeepRun {
                    levels: Levels::none(),
                    partner_z: None,
                    phase_start: start,
                    warmup_points: 0,
                    cap: spec.tracers,
                    short_blocks: false,
                })
            }
        }
    }

    /// The pilot table pooled over all replicas in replica order, through
    /// `pool` (the collective step of a run split into parts).
    fn pilot_table(
        &mut self,
        pool: &mut dyn ReplicaPool,
    ) -> Result<granular_similarity::PhiTable, StudyError> {
        let local = PilotData {
            replicas: self.replicas.clone(),
            pilots: self.accs.iter_mut().map(|a| a.pilot.take()).collect(),
        };
        let mut acc = pool.pool(Ok(local))?.0;
        acc.close_block();
        // the blocks only serve the errors of the tail mass (one block per
        // snapshot and replica)
        Ok(acc.phi()?)
    }

    /// Ends pilot `stage`: places the levels (and after pilot 0 attaches the
    /// tracers), then starts the next stage or the deep warm-up.
    fn end_pilot(&mut self, stage: u8, pool: &mut dyn ReplicaPool) -> Result<(), StudyError> {
        let spec = self.study.deep.clone().expect("deep spec");
        let table = self.pilot_table(pool)?;
        let form = self.study.tail_form();
        let theory = self.study.theory_tail_slope();
        let floor = spec.depth / 10.0;
        let levels = match &spec.levels {
            LevelChoice::Given(z) => Levels::geometric(z.clone(), spec.split)?,
            LevelChoice::None => Levels::none(),
            LevelChoice::Auto => deep::levels_from(&table, form, spec.split, floor, theory)?,
        };
        if stage == 0 {
            let zp = match spec.partner_z {
                PartnerChoice::Off => None,
                PartnerChoice::At(z) => Some(z),
                PartnerChoice::Auto => {
                    deep::z_at_tail_mass(&table, 200.0 / self.study.particles as f64)
                }
            };
            let tc = spec.tracer_config(levels.clone(), zp)?;
            let cap = tc.max_tracers;
            self.ensemble.attach_tracers(&tc)?;
            let d = self.deep.as_mut().expect("deep state");
            d.partner_z = zp;
            d.cap = cap;
        } else {
            self.ensemble.set_tracer_levels(&levels)?;
        }
        self.deep.as_mut().expect("deep state").levels = levels;
        let given = !matches!(spec.levels, LevelChoice::Auto);
        // tracer pilots: at least two, then until the pilot resolves the
        // tail mass to ten times the floor (at most MAX_TRACER_PILOTS)
        let reached = deep::resolved_tail_mass(&table) <= 10.0 * floor;
        let more = stage <= 1 || (stage < MAX_TRACER_PILOTS && !reached);
        if more && !given {
            self.start_pilot(stage + 1);
            self.phase = Phase::Pilot {
                stage: stage + 1,
                next: 0,
            };
        } else {
            let now = self.now();
            let pilots = if given {
                0.0
            } else {
                stage as f64 * self.study.pilot_points(1) as f64 * self.study.snapshot_interval
            };
            let w = self
                .study
                .deep_warmup(&self.deep.as_ref().expect("deep").levels, pilots);
            for a in self.accs.iter_mut() {
                a.stage = Stage::Idle;
            }
            let d = self.deep.as_mut().expect("deep state");
            d.phase_start = now;
            d.warmup_points = (w / self.study.snapshot_interval).ceil() as usize;
            self.phase = Phase::DeepWarmup { next: 0 };
            if d.warmup_points == 0 {
                self.sampling_start = now;
                self.start_sampling();
            }
        }
        Ok(())
    }

    fn start_sampling(&mut self) {
        let half = (self.study.snapshots_per_replica() / 2) as u64;
        let dim = self.study.gas.dim();
        let bins = self.study.bins;
        let deep = self.study.deep.is_some();
        let (deep_spb, short) = self.deep.as_ref().map_or((1, false), |d| {
            self.study.deep_snapshots_per_block(&d.levels)
        });
        if let Some(d) = self.deep.as_mut() {
            d.short_blocks = short;
        }
        for a in self.accs.iter_mut() {
            a.stage = Stage::Sampling;
            if deep {
                a.deep = WeightedDistribution::new(dim, bins, deep_spb)
                    .ok()
                    .map(|h| DeepAcc {
                        halves: [h.clone(), h],
                        population: 0.0,
                        snapshots: 0,
                        max_population: 0,
                        counters: Default::default(),
                    });
                a.half_at = half;
            }
        }
        self.phase = Phase::Sampling { next: 0 };
    }

    /// A checkpoint of the run as it stands (always exact; a `Result` for
    /// the callers that handle runs whose checkpoints are not).
    pub fn checkpoint(&self) -> Result<HcsCheckpoint, StudyError> {
        Ok(HcsCheckpoint {
            study: self.study.clone(),
            phase: self.phase,
            between: self.between,
            sampling_start: self.sampling_start,
            deep: self.deep.clone(),
            first_replica: self.replicas.start,
            accs: self.accs.clone(),
            states: self.ensemble.states(),
        })
    }

    /// The accumulators of this run's replicas as they stand (what a part
    /// contributes to the result of a run split into parts).
    pub fn part(&self) -> HcsPart {
        HcsPart {
            study: self.study.clone(),
            phase: self.phase,
            between: self.between,
            sampling_start: self.sampling_start,
            deep: self.deep.clone(),
            replicas: self.replicas.clone(),
            accs: self.accs.clone(),
        }
    }

    /// The analysis of the snapshots so far (partial if the run is not done;
    /// an error if sampling has not started; a part has none, see
    /// [`HcsPart::join`]).
    pub fn result(&self) -> Result<HcsResult, StudyError> {
        self.part().into_result()
    }

    /// Finishes the run: the analysis of all snapshots.
    pub fn finish(self) -> Result<HcsResult, StudyError> {
        self.result()
    }
}

struct ReplicaData {
    hist: ScaledDistribution,
    cool: CoolingAccumulator,
    /// [snapshots, ΣT, Δt, E_diss, E_inj] per block.
    blocks: Vec<[f64; 5]>,
    counts: SampleCounts,
    seconds: f64,
}

/// What a replica's observer records at the current phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
enum Stage {
    /// Nothing (deep warm-up).
    Idle,
    /// The bulk's z into the pilot histogram.
    BulkPilot,
    /// The tracers' (z, w) into the pilot histogram.
    TracerPilot,
    /// The sampling proper.
    #[default]
    Sampling,
}

/// The per-replica observer state.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct ReplicaAcc {
    dim: usize,
    scaled: bool,
    hist: ScaledDistribution,
    cool: CoolingAccumulator,
    blocks: Vec<[f64; 5]>,
    current: [f64; 5],
    snaps_per_block: usize,
    prev: Option<Sample>,
    first: Option<Sample>,
    #[serde(skip)]
    err: Option<SimilarityError>,
    seconds: f64,
    particles: usize,
    stage: Stage,
    pilot: Option<WeightedDistribution>,
    deep: Option<DeepAcc>,
    /// Snapshots of the sampling so far, and where its second half starts.
    sampled: u64,
    half_at: u64,
}

impl<const D: usize> Observer<D> for ReplicaAcc {
    fn observe(&mut self, sample: &Sample, snapshot: &Snapshot<'_, D>) {
        match self.stage {
            Stage::Idle => {}
            Stage::BulkPilot => {
                if let Some(p) = self.pilot.as_mut() {
                    for z in snapshot.z_values() {
                        let _ = p.add(z, 1.0);
                    }
                    p.end_snapshot();
                }
            }
            Stage::TracerPilot => {
                if let (Some(p), Some(t)) = (self.pilot.as_mut(), snapshot.tracer_z_weights()) {
                    for (z, w) in t {
                        let _ = p.add(z, w);
                    }
                    p.end_snapshot();
                }
            }
            Stage::Sampling => {
                if let (Some(d), Some(t)) = (self.deep.as_mut(), snapshot.tracers()) {
                    let h = usize::from(self.sampled >= self.half_at);
                    let t0 = Instant::now();
                    for (z, w) in snapshot.tracer_z_weights().into_iter().flatten() {
                        if let Err(e) = d.halves[h].add(z, w) {
                            self.err = Some(e);
                        }
                    }
                    d.halves[h].end_snapshot();
                    d.population += t.len() as f64;
                    d.snapshots += 1;
                    d.max_population = d.max_population.max(t.len() as u64);
                    d.counters = *t.counters();
                    self.seconds += t0.elapsed().as_secs_f64();
                }
                self.sampled += 1;
                self.record(sample, snapshot.z_values());
            }
        }
    }
}

impl ReplicaAcc {
    fn new(s: &HcsStudy, snaps_per_block: usize) -> Result<Self, SimilarityError> {
        let d = s.gas.dim();
        let coll_per_block = ((snaps_per_block as f64 * s.snapshot_interval * s.particles as f64
            / 2.0)
            .round() as u64)
            .max(1);
        Ok(Self {
            dim: d,
            scaled: s.drive == HcsDrive::Scaled,
            hist: ScaledDistribution::new(d, s.bins, snaps_per_block)?,
            cool: CoolingAccumulator::new(d, s.particles, coll_per_block)?,
            blocks: Vec::new(),
            current: [0.0; 5],
            snaps_per_block,
            prev: None,
            first: None,
            err: None,
            seconds: 0.0,
            particles: s.particles,
            stage: Stage::Sampling,
            pilot: None,
            deep: None,
            sampled: 0,
            half_at: u64::MAX,
        })
    }

    fn record(&mut self, s: &Sample, z: impl Iterator<Item = f64>) {
        if self.err.is_some() {
            return;
        }
        let t0 = Instant::now();
        if let Err(e) = self.observe_inner(s, z) {
            self.err = Some(e);
        }
        self.seconds += t0.elapsed().as_secs_f64();
    }

    fn observe_inner(
        &mut self,
        s: &Sample,
        z: impl Iterator<Item = f64>,
    ) -> Result<(), SimilarityError> {
        for x in z {
            self.hist.add_z(x)?;
        }
        self.hist.end_snapshot();
        if let Some(p) = self.prev {
            let dc = s.collisions - p.collisions;
            let dt = s.time - p.time;
            if self.scaled {
                self.cool.record_interval(
                    s.ln_temperature - p.ln_temperature,
                    s.reduced_time - p.reduced_time,
                    dt,
                    dc,
                )?;
            } else {
                let tbar = 0.5 * (s.temperature + p.temperature);
                let de = s.energy_dissipated - p.energy_dissipated;
                self.cool.record_interval(
                    -de / (0.5 * self.dim as f64 * tbar),
                    tbar.sqrt() * dt,
                    dt,
                    dc,
                )?;
            }
            self.current[2] += dt;
            self.current[3] += s.energy_dissipated - p.energy_dissipated;
            self.current[4] += s.energy_injected - p.energy_injected;
        } else {
            self.first = Some(*s);
        }
        self.current[0] += 1.0;
        self.current[1] += s.temperature;
        if self.current[0] as usize >= self.snaps_per_block {
            self.blocks.push(std::mem::take(&mut self.current));
        }
        self.prev = Some(*s);
        Ok(())
    }

    fn finish(mut self) -> Result<ReplicaData, SimilarityError> {
        if let Some(e) = self.err {
            return Err(e);
        }
        if self.current[0] > 0.0 && self.current[2] > 0.0 {
            self.blocks.push(self.current);
        }
        let (first, last) = match (self.first, self.prev) {
            (Some(a), Some(b)) => (a, b),
            _ => {
                return Err(SimilarityError::InsufficientData(
                    "no snapshots were taken".into(),
                ))
            }
        };
        let collisions = last.collisions - first.collisions;
        Ok(ReplicaData {
            hist: self.hist,
            cool: self.cool,
            blocks: self.blocks,
            counts: SampleCounts {
                collisions,
                collisions_per_particle: 2.0 * collisions as f64 / self.particles as f64,
                snapshots: 0,
                samples: 0,
                candidates: last.candidates - first.candidates,
                blocks: 0,
            },
            seconds: self.seconds,
        })
    }
}
