//! # granular-similarity
//!
//! Similarity analysis of granular gases, independent of how the samples were
//! produced (DSMC, MD, synthetic): it consumes plain data — temperature
//! traces, velocity snapshots `&[[f64; D]]`, or values of z = E/T — in the
//! conventions of CONVENTIONS.md (T = m⟨|v|²⟩/d, z = E/T = c², φ(z) the
//! probability density of z, f̃ ∝ φ/z^{d/2−1}).
//!
//! - [`haff`]: Haff's law fits, A and T0 with standard errors;
//! - [`stats`]: straight-line least squares, batch means, jackknife.
//!
//! Every estimate is an [`Estimate`] (value and standard error); each
//! function documents what its standard error means. Errors are typed
//! ([`SimilarityError`]); results are `serde`-serialisable.

#![warn(missing_docs)]

pub mod error;
pub mod estimate;
pub mod haff;
pub mod stats;

pub use error::{Result, SimilarityError};
pub use estimate::Estimate;
pub use haff::{fit_haff, fit_haff_replicas, HaffFit, HaffOptions, HaffTrace};
