//! Event-driven MD cooling runs as `granular md` and Python's `md` run
//! them, so that both give the same bits for the same inputs:
//!
//! - [`spec`]: the inputs ([`MdSpec`]: defaults, validation, the engine
//!   configuration and the observation plan);
//! - [`run`]: the run with its observers and synchronisation points, its
//!   checkpoints;
//! - [`haff`]: Haff's law on the homogeneous window only (shared with the
//!   phase diagram's classifier);
//! - [`analysis`]: the comparison with kinetic theory, the pressure;
//! - [`probe`]: snapshots of the periodic box for the measured causes of
//!   the cooling rate (the md-cooling study's analysis);
//! - [`document`]: the JSON document and the CSV table;
//! - [`job`]: the run as the executor ([`crate::exec`]) drives it.

pub mod analysis;
pub mod document;
pub mod haff;
pub mod job;
pub mod probe;
pub mod run;
pub mod spec;

pub use job::MdJob;
pub use run::{MdCheckpoint, MdRun, SYNC_COLLISIONS_PER_PARTICLE};
pub use spec::{MdContainer, MdInit, MdSpec, MdWall};
