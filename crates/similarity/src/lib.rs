//! # granular-similarity
//!
//! Similarity analysis of granular gases, independent of how the samples were
//! produced (DSMC, MD, synthetic): it consumes plain data — temperature
//! traces, velocity snapshots `&[[f64; D]]`, or values of z = E/T — in the
//! conventions of docs/CONVENTIONS.md (T = m⟨|v|²⟩/d, z = E/T = c², φ(z) the
//! probability density of z, f̃ ∝ φ/z^{d/2−1}).
//!
//! - [`haff`]: Haff's law fits, A and T0 with standard errors;
//! - [`regime`]: the homogeneous window of a cooling trace (where Haff's law
//!   holds), the departure time and the Haff fit restricted to that window;
//! - [`histogram`]: the scaled-distribution accumulator [`ScaledDistribution`]
//!   (tail-suited bins, mergeable, batch-means errors) and the table
//!   [`PhiTable`] of φ, f̃, φ/φ_M;
//! - [`sonine`]: a2, a3 with block-jackknife errors, plain or robust (Hill tail);
//! - [`cooling`]: ζ/ω and A = ζ/√T of the scaled HCS without a fit;
//! - [`tail`]: exponential and power-law tail fits, the local slope,
//!   comparisons with theory and the Maxwellian;
//! - [`selfsim`]: is φ(z) the same function at different times?
//! - [`report`]: all of the above for one run, with the theory values, serialisable;
//! - [`logistic`]: phase boundaries by Firth-penalised logistic regression
//!   in log–log space, with bootstrap errors;
//! - [`asymptote`]: the tail quantity extrapolated in 1/c beyond the
//!   turning point, with its total error and a `converged` flag;
//! - [`stats`]: straight-line least squares, batch means, jackknife.
//!
//! Every estimate is an [`Estimate`] (value and standard error); each
//! function documents what its standard error means. Errors are typed
//! ([`SimilarityError`]); results are `serde`-serialisable.
//!
//! Typical use on a sampled scaled state (here: exact 2D Maxwellian
//! snapshots, for which z is exponentially distributed):
//! ```
//! use granular_similarity::{sonine, BinSpec, ScaledDistribution};
//! use granular_similarity::tail::chi2_vs_maxwellian;
//! use rand::RngExt;
//! use rand_xoshiro::{rand_core::SeedableRng, Xoshiro256PlusPlus};
//! let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
//! let mut acc = ScaledDistribution::new(2, BinSpec::default(), 1)?;
//! for _ in 0..40 {
//!     let z: Vec<f64> = (0..1000).map(|_| -(1.0 - rng.random::<f64>()).ln()).collect();
//!     acc.push_z_snapshot(&z)?;
//! }
//! let s = sonine::sonine(&acc)?;                  // a2, a3 with jackknife errors
//! assert!(s.a2.sigmas_from(0.0) < 4.0);
//! let phi = acc.phi()?;                            // φ(z), f̃, φ/φ_M with errors
//! assert!(chi2_vs_maxwellian(&phi, 5.0)?.p_value > 1e-4);
//! # Ok::<(), granular_similarity::SimilarityError>(())
//! ```

#![warn(missing_docs)]

pub mod asymptote;
pub mod cooling;
pub mod error;
pub mod estimate;
pub mod haff;
pub mod histogram;
pub mod logistic;
pub mod regime;
pub mod report;
pub mod selfsim;
pub mod sonine;
pub mod stats;
pub mod tail;

pub use cooling::{CoolingAccumulator, CoolingRate};
pub use error::{Result, SimilarityError};
pub use estimate::Estimate;
pub use haff::{
    fit_haff, fit_haff_replicas, haff_line_temperature, intercept_resolves_t0, HaffFit,
    HaffOptions, HaffTrace,
};
pub use histogram::{
    BinSpec, JackknifePhi, PhiRow, PhiTable, ScaledDistribution, WeightedDistribution,
};
pub use report::{analyse, AnalysisSpec, ScaledStateAnalysis};
pub use sonine::{sonine_robust, Sonine};
pub use stats::BatchMeans;
pub use tail::{Chi2Test, TailFit, TailWindow};
