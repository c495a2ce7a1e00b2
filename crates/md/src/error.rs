//! Typed errors of the MD engine.

use granular_kinetics::ParameterError;
use thiserror::Error;

/// Everything that can go wrong when building or running an MD system.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MdError {
    /// An invalid input parameter (names the parameter and the allowed range).
    #[error(transparent)]
    Parameter(#[from] ParameterError),
    /// Inelastic collapse (McNamara & Young 1994): the collision rate per
    /// particle, in units of the thermal rate √(T/m)/σ, exceeded the threshold
    /// or simulated time stopped advancing. The run was ended.
    #[error(
        "inelastic collapse detected at t = {time:.6e} after {collisions} collisions: \
         {rate:.3e} collisions per particle per σ/√(T/m) (threshold {threshold:.1e}); \
         use the TC model (--tc > 0) as a cure"
    )]
    Collapse {
        /// Simulated time at detection.
        time: f64,
        /// Total number of pair collisions at detection.
        collisions: u64,
        /// Normalised collision rate ω σ/√(T/m) over the last detection window.
        rate: f64,
        /// The threshold that was exceeded.
        threshold: f64,
    },
    /// The initial configuration could not be generated (too dense for the container).
    #[error("cannot place {particles} particles: {reason}")]
    Placement {
        /// Requested number of particles.
        particles: usize,
        /// Why placement failed.
        reason: String,
    },
    /// The invariant check found two overlapping particles (a bug, or a
    /// corrupted state).
    #[error("overlap of particles {i} and {j} at t = {time}: distance {distance} < σ = {sigma}")]
    Overlap {
        /// First particle.
        i: usize,
        /// Second particle.
        j: usize,
        /// Time of the check.
        time: f64,
        /// Centre distance.
        distance: f64,
        /// Diameter σ.
        sigma: f64,
    },
    /// A particle was found outside the container (invariant check).
    #[error("particle {i} outside the container at t = {time}")]
    Escaped {
        /// The particle.
        i: usize,
        /// Time of the check.
        time: f64,
    },
}
