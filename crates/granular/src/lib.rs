//! # granular
//!
//! The library facade of the granular workspace: one crate for Rust users.
//! It re-exports the library crates and, at the top level, the types of the
//! one-call studies and of their results, so that a signature that takes or
//! returns them needs this crate only. It does not depend on the command
//! line (no clap, indicatif or plotting: `cargo tree -p granular` shows
//! them nowhere); the `granular` binary is built from `granular-cli`.
//!
//! Conventions (T, z = E/T, φ normalisation, units): the repository's
//! docs/CONVENTIONS.md.
//!
//! ```
//! use granular::{estimate, HcsDrive, Model, PhiTable, Precision};
//! fn tail_at(phi: &PhiTable, z: f64) -> Option<f64> {
//!     phi.phi_at(z).map(|e| e.value)
//! }
//! let size = Precision::Custom { particles: 1_000, replicas: 2, collisions: 40.0 };
//! let res = estimate(3, 0.9, Model::HardSphere, HcsDrive::Scaled, size)?;
//! assert!(tail_at(&res.phi, 1.0).unwrap() > 0.0);
//! # Ok::<(), granular::StudyError>(())
//! ```

#![warn(missing_docs)]

pub use granular_dsmc as dsmc;
pub use granular_kinetics as kinetics;
pub use granular_md as md;
pub use granular_similarity as similarity;
pub use granular_studies as studies;
pub use granular_validation as validation;

pub use granular_kinetics::{GasProperties, ParameterError};
pub use granular_similarity::{Estimate, PhiRow, PhiTable};
pub use granular_studies::cooling::{
    CoolingErrorKind, CoolingResult, CoolingRun, CoolingStudy, Model, Stop,
};
pub use granular_studies::deep::{DeepSpec, DeepTail};
pub use granular_studies::hcs::{estimate, HcsDrive, HcsResult, HcsRun, HcsStudy, Precision};
pub use granular_studies::md::{MdRun, MdSpec};
pub use granular_studies::StudyError;

/// The Rust examples of the README and of the user guide (docs/guide), run
/// as doc tests so that a changed API breaks the build, not the reader
/// (tests/guide.rs checks that every page with a Rust block is here).
#[cfg(doctest)]
pub mod guide {
    #[doc = include_str!("../../../README.md")]
    pub struct Readme;
    #[doc = include_str!("../../../docs/guide/src/tutorials/haff-a.md")]
    pub struct TutorialHaffA;
    #[doc = include_str!("../../../docs/guide/src/reference/rust.md")]
    pub struct ReferenceRust;
    #[doc = include_str!("../../../docs/guide/src/reference/tail.md")]
    pub struct ReferenceTail;
}
