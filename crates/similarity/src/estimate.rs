//! A value with its standard error, the unit of every result of this crate.

use serde::{Deserialize, Serialize};

/// A measured value with its one-standard-deviation error.
///
/// Serialises as `{"value": x, "stderr": s}`, the shape of the CLI's JSON
/// documents. What the standard error means (batch means, replica scatter,
/// nominal least squares, …) is documented at each function returning one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// The estimate.
    pub value: f64,
    /// Its standard error (one σ).
    pub stderr: f64,
}

impl Estimate {
    /// A value with its standard error.
    pub fn new(value: f64, stderr: f64) -> Self {
        Self { value, stderr }
    }

    /// Number of standard errors between `self` and an exact `reference`:
    /// |value − reference|/stderr (∞ if stderr = 0 and they differ).
    pub fn sigmas_from(&self, reference: f64) -> f64 {
        let d = (self.value - reference).abs();
        if d == 0.0 {
            0.0
        } else {
            d / self.stderr
        }
    }

    /// Relative error stderr/|value|.
    pub fn relative_error(&self) -> f64 {
        self.stderr / self.value.abs()
    }
}
