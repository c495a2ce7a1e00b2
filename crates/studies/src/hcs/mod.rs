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
//! - a [`ScaledDistribution`](granular_similarity::ScaledDistribution)
//!   (φ(z), a2, a3; batch means over blocks of
//!   `collisions / blocks_per_replica` collisions per particle),
//! - a [`CoolingAccumulator`](granular_similarity::CoolingAccumulator): in
//!   the scaled HCS the rescaling removes the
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
//! // a tiny run (use Precision::Standard or Deep for real work); four
//! // replicas, as the error bar from two is too uncertain for a 5σ test
//! let size = Precision::Custom { particles: 2_000, replicas: 4, collisions: 40.0 };
//! let res = estimate(3, 0.9, Model::HardSphere, HcsDrive::Scaled, size)?;
//! let a = res.haff_a; // A = ζ/√T with its standard error
//! assert!((a.value - res.theory.haff_a).abs() < 5.0 * a.stderr + 1e-3);
//! assert!(res.a2.stderr > 0.0 && !res.phi.rows.is_empty());
//! # Ok::<(), granular_studies::StudyError>(())
//! ```
//!
//! # Where things are
//! - [`spec`]: the inputs as the front ends give them ([`TailSpec`],
//!   defaults and validation, word-valued inputs);
//! - [`study`]: the validated study ([`HcsStudy`], [`HcsDrive`],
//!   [`Precision`], [`estimate`]) and its schedule (snapshot points,
//!   blocks, the deep sampler's pilots and warm-up);
//! - [`run`]: the run in steps ([`HcsRun`], the state machine);
//! - [`parts`]: its checkpoints and parts, joined and split by blocks of
//!   replicas ([`HcsCheckpoint`], [`HcsPart`]);
//! - `observer`: what each replica records;
//! - `analysis`: the accumulators merged into the result;
//! - [`result`]: the result ([`HcsResult`]);
//! - [`document`]: the JSON document of `granular tail --json` (and of
//!   Python's `estimate`) and its CSV table;
//! - [`job`]: the run as the executor ([`crate::exec`]) drives it.

mod analysis;
pub mod document;
pub mod job;
mod observer;
pub mod parts;
pub mod result;
pub mod run;
pub mod spec;
pub mod study;

pub use job::HcsJob;
pub use parts::{HcsCheckpoint, HcsPart};
pub use result::{HcsResult, HcsTheory, SampleCounts, TailResult};
pub use run::HcsRun;
pub use spec::{DeepOptions, DriveKind, TailSpec};
pub use study::{estimate, HcsDrive, HcsStudy, Precision, MIN_BLOCK_COLLISIONS};

pub use crate::cooling::Model;
pub use crate::deep::{DeepSpec, DeepTail};
pub use granular_dsmc::{Clock, Levels};
pub use granular_kinetics::{GasProperties, ParameterError};
pub use granular_similarity::cooling::CoolingRate;
pub use granular_similarity::sonine::{Sonine, SonineMethod};
pub use granular_similarity::tail::{Asymptote, LocalSlope, TailFit, TailForm, TailNumber};
pub use granular_similarity::{BinSpec, Estimate, PhiRow, PhiTable};
