//! Typed errors for invalid physical parameters.

use thiserror::Error;

/// An input that lies outside the range where the physics is defined.
///
/// Every variant names the parameter and the allowed range, so that a user
/// interface can print it verbatim.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParameterError {
    /// A numeric parameter outside its allowed range (NaN and ±∞ included).
    #[error("invalid {name} = {value}: must be {allowed}")]
    OutOfRange {
        /// Name of the parameter, as the user would type it (e.g. `restitution`).
        name: &'static str,
        /// The offending value, formatted.
        value: String,
        /// The allowed range in words, e.g. `in (0, 1]`.
        allowed: String,
    },
    /// A combination of parameters that is inconsistent.
    #[error("inconsistent parameters: {0}")]
    Inconsistent(String),
}

impl ParameterError {
    /// Builds an [`ParameterError::OutOfRange`] from anything displayable.
    pub fn out_of_range(
        name: &'static str,
        value: impl std::fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        Self::OutOfRange {
            name,
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}

/// Checks that `value` is finite and satisfies `ok`; otherwise an error naming `name`.
pub fn check(
    name: &'static str,
    value: f64,
    ok: impl Fn(f64) -> bool,
    allowed: &str,
) -> Result<f64, ParameterError> {
    if value.is_finite() && ok(value) {
        Ok(value)
    } else {
        Err(ParameterError::out_of_range(name, value, allowed))
    }
}

/// Checks that the spatial dimension is 2 or 3.
pub fn check_dim(d: usize) -> Result<usize, ParameterError> {
    if d == 2 || d == 3 {
        Ok(d)
    } else {
        Err(ParameterError::out_of_range("dim", d, "2 or 3"))
    }
}
