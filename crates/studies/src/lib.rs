//! # granular-studies
//!
//! High-level, library-callable studies that compose the DSMC engine
//! (`granular-dsmc`) and the event-driven MD (`granular-md`) with the
//! similarity analysis (`granular-similarity`).
//! They return values with standard errors and never print; the `granular`
//! CLI is a thin layer over them.
//!
//! - [`cooling`]: a free-cooling run, its T(t) trace and the Haff fit of A.
//! - [`hcs`]: the scaled HCS / white-noise steady state: A = ζ/√T, ζ/ω, a2, a3, φ(z) and its tail.
//! - [`deep`]: the deep tail of φ(z) by rare-event sampling (weighted tracers split on energy levels).
//! - [`md_cooling`]: the MD cooling study: A_MD/A_Enskog split into collision frequency and loss per collision, pre-collision correlations, flow modes, L/L_c.
//! - [`parts`]: runs split into blocks of replicas (the ranks of an MPI job), merged in replica order.
//! - [`md`]: an event-driven MD cooling run as `granular md` runs it (inputs, run, Haff's law on the homogeneous window, document).
//! - [`pacing`]: steps of about 0.2 s of wall-clock time for interruptible long runs.
//! - [`arrays`]: the results as named columns (ndarray), for the command's `--npz` files and the Python package.
//! - [`phase`]: the granular phase diagram (gas, clusters, collapse) measured with the MD.
//! - [`thermal_wall`]: the thermal-wall steady state: the collision share of the top 5 % and the chains.
//!
//! ```no_run
//! use granular_studies::cooling::{CoolingStudy, Model};
//! // Haff's A for 3D hard spheres at r = 0.9, dilute, n = σ = m = 1:
//! let study = CoolingStudy::new(3, 0.9, Model::HardSphere)?;
//! let result = study.run()?;
//! let a = result.fit.a; // value and standard error
//! assert!((a.value - result.theory.haff_a).abs() < 4.0 * a.stderr);
//! # Ok::<(), granular_studies::StudyError>(())
//! ```

#![warn(missing_docs)]

pub mod arrays;
pub mod catalog;
pub mod cooling;
pub mod deep;
pub mod ensemble;
pub mod exec;
pub mod files;
pub mod hcs;
pub mod json;
pub mod md;
pub mod md_cooling;
pub mod pacing;
pub mod parts;
pub mod phase;
pub mod tail_survey;
pub mod thermal_wall;
pub mod words;

pub use granular_kinetics::{GasProperties, ParameterError};
pub use granular_md::MdError;
pub use granular_similarity::{Estimate, PhiRow, PhiTable, SimilarityError};

/// Errors of a study: invalid parameters, or an analysis that failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StudyError {
    /// An input parameter out of range.
    #[error(transparent)]
    Parameter(#[from] ParameterError),
    /// The analysis of the simulated data failed.
    #[error(transparent)]
    Analysis(#[from] SimilarityError),
    /// Another part of a run split into parts failed at a collective step
    /// (see [`parts::ReplicaPool`]); the message says which and why.
    #[error("{0}")]
    Part(String),
    /// The event-driven MD failed (an impossible placement, an invariant
    /// violation; parameter errors are [`StudyError::Parameter`]).
    #[error(transparent)]
    Md(MdError),
}

impl StudyError {
    /// True if the error is the caller's input (the command's exit code 2,
    /// Python's `ValueError`): an invalid parameter, an analysis refused
    /// its inputs, an impossible MD placement.
    pub fn is_bad_input(&self) -> bool {
        match self {
            StudyError::Parameter(_) => true,
            StudyError::Analysis(a) => matches!(
                a,
                SimilarityError::Parameter(_) | SimilarityError::InvalidInput(_)
            ),
            StudyError::Md(m) => matches!(m, MdError::Placement { .. }),
            StudyError::Part(_) => false,
        }
    }
}

impl From<MdError> for StudyError {
    fn from(e: MdError) -> Self {
        match e {
            MdError::Parameter(p) => StudyError::Parameter(p),
            other => StudyError::Md(other),
        }
    }
}
