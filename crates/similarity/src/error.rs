//! Typed errors of the similarity analysis.

use granular_kinetics::ParameterError;
use thiserror::Error;

/// Everything that can go wrong in an analysis: invalid input (a caller
/// error, reported verbatim by the CLI with exit code 2) or too little data
/// for the requested estimate.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimilarityError {
    /// A numeric parameter out of range (reused from `granular-kinetics`).
    #[error(transparent)]
    Parameter(#[from] ParameterError),
    /// Input data that are malformed: mismatched lengths, non-finite values,
    /// non-increasing times, non-positive temperatures, …
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// Valid input, but not enough of it for the estimate (e.g. fewer than
    /// two independent blocks for a batch-means error).
    #[error("insufficient data: {0}")]
    InsufficientData(String),
    /// Accumulators that cannot be merged (different bin specs, dimensions
    /// or block sizes).
    #[error("incompatible accumulators: {0}")]
    Incompatible(String),
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, SimilarityError>;

pub(crate) fn invalid(msg: impl Into<String>) -> SimilarityError {
    SimilarityError::InvalidInput(msg.into())
}

pub(crate) fn insufficient(msg: impl Into<String>) -> SimilarityError {
    SimilarityError::InsufficientData(msg.into())
}
