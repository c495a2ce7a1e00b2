//! # granular
//!
//! Facade of the granular workspace: re-exports the library crates so that
//! other Rust code depends on one crate. The `granular` binary (see the
//! README) is built from this package.

pub use granular_dsmc as dsmc;
pub use granular_kinetics as kinetics;
pub use granular_md as md;
pub use granular_similarity as similarity;
pub use granular_studies as studies;
pub use granular_validation as validation;
