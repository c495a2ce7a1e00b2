//! The energy levels (bands) and target weights of the tracers, and the
//! tracer configuration (see [`super`]).

use super::*;

/// Energy levels z_1 < … < z_L and the target weight of a tracer in each
/// band: `target(0) = 1` for z < z_1, `target(ℓ)` for z_ℓ ≤ z < z_{ℓ+1}.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawLevels")]
pub struct Levels {
    pub(super) z: Vec<f64>,
    pub(super) target: Vec<f64>,
}

#[derive(Deserialize)]
struct RawLevels {
    z: Vec<f64>,
    target: Vec<f64>,
}

impl TryFrom<RawLevels> for Levels {
    type Error = ParameterError;
    fn try_from(r: RawLevels) -> Result<Self, ParameterError> {
        Levels::new(r.z, r.target)
    }
}

impl Levels {
    /// Levels `z` (finite, > 0, strictly increasing, at most 1000) with the
    /// band targets `target` (length `z.len() + 1`, `target[0] = 1`, finite,
    /// > 0 and non-increasing).
    pub fn new(z: Vec<f64>, target: Vec<f64>) -> Result<Self, ParameterError> {
        if z.len() > 1000 {
            return Err(ParameterError::out_of_range(
                "levels",
                z.len(),
                "at most 1000 levels",
            ));
        }
        if z.iter().any(|x| !(x.is_finite() && *x > 0.0)) || z.windows(2).any(|p| p[1] <= p[0]) {
            return Err(ParameterError::Inconsistent(format!(
                "levels must be finite, > 0 and strictly increasing in z, got {z:?}"
            )));
        }
        if target.len() != z.len() + 1
            || target[0] != 1.0
            || target.iter().any(|x| !(x.is_finite() && *x > 0.0))
            || target.windows(2).any(|p| p[1] > p[0])
        {
            return Err(ParameterError::Inconsistent(format!(
                "level targets must number levels + 1, start at 1 and be positive and non-increasing, got {target:?}"
            )));
        }
        Ok(Self { z, target })
    }

    /// Levels with targets falling by the factor `split` ≥ 1 per level,
    /// W_ℓ = split^{−ℓ}.
    pub fn geometric(z: Vec<f64>, split: f64) -> Result<Self, ParameterError> {
        if !(split.is_finite() && (1.0..=1e3).contains(&split)) {
            return Err(ParameterError::out_of_range("split", split, "in [1, 1000]"));
        }
        let target = (0..=z.len()).map(|l| split.powi(-(l as i32))).collect();
        Self::new(z, target)
    }

    /// No levels: plain weighted tracers, never split or merged.
    pub fn none() -> Self {
        Self {
            z: Vec::new(),
            target: vec![1.0],
        }
    }

    /// The level thresholds z_ℓ.
    pub fn z(&self) -> &[f64] {
        &self.z
    }

    /// The band targets W_ℓ.
    pub fn targets(&self) -> &[f64] {
        &self.target
    }

    /// The band of z: the number of levels z_ℓ ≤ z.
    #[inline]
    pub fn band(&self, z: f64) -> usize {
        self.z.partition_point(|&l| l <= z)
    }
}

/// The tracer parameters of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TracerConfig {
    /// Root tracers M (weight 1 each, seeded from distinct bulk particles).
    pub roots: usize,
    /// Splitting levels and targets.
    pub levels: Levels,
    /// Cap on the number of tracers: a split that would exceed it is skipped
    /// (still unbiased, only less efficient) and counted.
    pub max_tracers: usize,
    /// Partners above this z are drawn from the weighted tracer reservoir
    /// instead of the bulk (see the module docs); `None`: bulk partners only.
    pub partner_z: Option<f64>,
    /// Negative control for tests only: copies keep the parent's full weight
    /// (a deliberately wrong, weight-creating rule that must be detected).
    #[doc(hidden)]
    #[serde(default)]
    pub undivided_copies: bool,
}

impl TracerConfig {
    /// Validated tracer parameters (1 ≤ roots ≤ 10⁷, max_tracers ≥ roots,
    /// partner_z finite and > 0).
    pub fn new(
        roots: usize,
        levels: Levels,
        max_tracers: usize,
        partner_z: Option<f64>,
    ) -> Result<Self, ParameterError> {
        let c = Self {
            roots,
            levels,
            max_tracers,
            partner_z,
            undivided_copies: false,
        };
        c.validate()?;
        Ok(c)
    }

    pub(super) fn validate(&self) -> Result<(), ParameterError> {
        if !(1..=10_000_000).contains(&self.roots) {
            return Err(ParameterError::out_of_range(
                "tracers",
                self.roots,
                "in [1, 10000000]",
            ));
        }
        if self.max_tracers < self.roots || self.max_tracers > 100_000_000 {
            return Err(ParameterError::out_of_range(
                "max-tracers",
                self.max_tracers,
                format!("in [tracers = {}, 100000000]", self.roots),
            ));
        }
        if let Some(z) = self.partner_z {
            granular_kinetics::error::check("partner-z", z, |x| x > 0.0, "finite and > 0")?;
        }
        Ok(())
    }
}
