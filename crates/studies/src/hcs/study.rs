//! The validated inputs of a steady-state study ([`HcsStudy`], its drive
//! and the sizes of [`estimate`]) and its schedule: the engine
//! configuration, the snapshot points, the batch-means blocks, the deep
//! sampler's pilots, warm-up and blocks.

use super::run::{HcsRun, STEP_POINTS};
use super::HcsResult;
use crate::cooling::Model;
use crate::deep::DeepSpec;
use crate::StudyError;
use granular_dsmc::{Clock, Config, Drive, Init, Kernel, Levels};
use granular_kinetics::error::check;
use granular_kinetics::theory;
use granular_kinetics::{GasProperties, ParameterError};
use granular_similarity::tail::TailForm;
use granular_similarity::BinSpec;
use serde::{Deserialize, Serialize};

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

/// The shortest batch-means block of the bulk estimators, in collisions per
/// particle: several relaxation times of the global ⟨z²⟩ (whose
/// fluctuations decay within a few collisions per particle).
pub const MIN_BLOCK_COLLISIONS: f64 = 50.0;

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

    pub(super) fn omega(&self) -> f64 {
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
        crate::exec::resources::threads(Some(self.threads))?;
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
    pub(super) fn pilot_points(&self, stage: u8) -> usize {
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
    pub(super) fn theory_tail_slope(&self) -> f64 {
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
    pub(super) fn deep_relaxation(&self, levels: &Levels) -> f64 {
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
    pub(super) fn deep_warmup(&self, levels: &Levels, pilots: f64) -> f64 {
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
    pub(super) fn deep_snapshots_per_block(&self, levels: &Levels) -> (usize, bool) {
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
}
