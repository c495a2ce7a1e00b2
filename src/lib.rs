//! Facade crate of the granular workspace.
pub use granular_kinetics as kinetics;
