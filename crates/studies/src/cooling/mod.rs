//! Free cooling: T(t), a2(t) and Haff's constant A from independent replicas.
//!
//! - [`spec`]: the inputs ([`CoolSpec`], defaults and validation) and the
//!   validated study ([`CoolingStudy`]);
//! - [`run`]: the run in steps, its checkpoints and parts;
//! - [`analysis`]: the averaged trace, the fit of the cooling law, theory;
//! - [`document`]: the JSON document of `granular cool --json` (and of
//!   Python's `cool`) and its CSV table;
//! - [`job`]: the run as the executor ([`crate::exec`]) drives it.

pub mod analysis;
pub mod document;
pub mod job;
pub mod run;
pub mod spec;

pub(crate) use analysis::nan_estimate;
pub use analysis::{
    CoolingErrorKind, CoolingFit, CoolingResult, CoolingTheory, CoolingTrace, TracePoint,
};
pub use granular_dsmc::{Clock, Init};
pub use granular_kinetics::GasProperties;
pub use granular_similarity::Estimate;
pub use job::CoolJob;
pub(crate) use run::is_zero;
pub use run::{CoolingCheckpoint, CoolingPart, CoolingRun, CoolingStep};
pub use spec::{CoolSpec, CoolingStudy, InitKind, Model, Stop};
