//! The serialisable state of a tracer population and its counters.

use super::*;

/// What the tracers did (since they were attached).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct TracerCounters {
    /// Tracer candidates.
    pub candidates: u64,
    /// Accepted tracer collisions.
    pub collisions: u64,
    /// Collisions with a reservoir (fast) partner.
    pub reservoir_collisions: u64,
    /// Tracers removed by a collision with a faster reservoir partner.
    pub removals: u64,
    /// Tracers emitted at a partner's post-collisional velocity.
    pub emissions: u64,
    /// Split events.
    pub splits: u64,
    /// Copies created by splits.
    pub copies: u64,
    /// Merge groups.
    pub merges: u64,
    /// Tracers removed by merges.
    pub merged_away: u64,
    /// Splits skipped because the population was at `max_tracers`.
    pub capped: u64,
    /// Largest population seen.
    pub max_population: u64,
}

/// The checkpointable tracer state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TracerState {
    /// The parameters.
    pub config: TracerConfig,
    /// Velocities in the engine's stored units, flattened (d per tracer).
    pub velocities: Vec<f64>,
    /// Weights.
    pub weights: Vec<f64>,
    /// Bound of every tracer speed (stored units).
    pub speed_bound: f64,
    /// Bound of the bath's squared thermal speed since the last refresh.
    pub vth2_bound: f64,
    /// The reservoir: thermal-unit speeds c_s and weights w_s.
    pub reservoir: Vec<(f64, f64)>,
    /// Counters.
    pub counters: TracerCounters,
    /// The total tracer weight W the reservoir was normalised with when it
    /// was last rebuilt (it changes between rebuilds), so that a state
    /// taken anywhere resumes bit for bit; absent: the current total.
    #[serde(default)]
    pub reservoir_total: Option<f64>,
    /// Candidates since the light tracers were last merged.
    #[serde(default)]
    pub since_merge: u64,
    /// The random words drawn ahead for the next candidate's tracer and
    /// bulk partner (see [`Ahead`]); absent: drawn when needed.
    #[serde(default)]
    pub ahead: Ahead,
}

/// Random words of the engine's stream drawn one tracer candidate ahead:
/// the tracer of the next candidate (`uniform_index(word, M)` with the
/// population M at that candidate) and the next bulk partner, so that
/// their records can be fetched into the cache while the chain runs on. A
/// word drawn earlier than it is used is independent of everything in
/// between, so the picks are uniform as before; only the stream's order
/// changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Ahead {
    /// The word of the next tracer pick.
    pub tracer: Option<u64>,
    /// The word of the next bulk partner pick.
    pub bulk: Option<u64>,
}
