//! A value with its standard error, the unit of every result of this crate.

use serde::{Deserialize, Deserializer, Serialize};

/// Deserialises an `f64` that may have been written as JSON `null`
/// (serde_json writes NaN and ±∞ as `null`): `null` becomes NaN. Used on
/// every result field that can be NaN, so that results round-trip.
pub fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// A measured value with its one-standard-deviation error.
///
/// Serialises as `{"value": x, "stderr": s}`, the shape of the CLI's JSON
/// documents. What the standard error means (batch means, replica scatter,
/// nominal least squares, …) is documented at each function returning one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// The estimate (NaN if undefined; `null` in JSON).
    #[serde(deserialize_with = "f64_or_nan")]
    pub value: f64,
    /// Its standard error (one σ; NaN if undefined).
    #[serde(deserialize_with = "f64_or_nan")]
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
