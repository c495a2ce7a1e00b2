//! The JSON forms of numbers and estimates of the documents built as JSON
//! values (the phase diagram's; the others are serde types, which write
//! non-finite numbers as `null` themselves).

use granular_similarity::Estimate;
use serde_json::{json, Value};

/// A number, or null if it is not finite (JSON has no NaN).
pub fn num(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// An estimate as `{"value": x, "stderr": s}` ([`num`] each).
pub fn est(e: Estimate) -> Value {
    json!({"value": num(e.value), "stderr": num(e.stderr)})
}
