//! Cooling rate of the scaled homogeneous cooling state, without a fit.
//!
//! In the scaled HCS the engine rescales all velocities to hold T fixed
//! (an exact symmetry, docs/CONVENTIONS.md); the energy the collisions remove is
//! then measured directly. Over an interval with temperature T, time step
//! Δt and collisions ΔN_c, with Δln T the change of ln T due to the
//! collisions alone (before the rescaling):
//!
//! - ζ/ω = −Σ Δln T / Σ Δτ, with Δτ = 2ΔN_c/N the collisions per particle
//!   (d ln T/dτ = −ζ/ω exactly in the HCS);
//! - A = ζ/√T = −Σ Δln T / Σ √T Δt (Haff's constant, in the engine's units;
//!   divide by nχσ^{d−1} for the reduced Â, m = 1);
//! - ω/√T = Σ Δτ / Σ √T Δt (collision frequency per √T);
//! - energy removed per collision in units of T, d·ζ/ω (Maxwellian: 1 − r²).
//!
//! # Feeding it
//! ```
//! use granular_similarity::cooling::CoolingAccumulator;
//! let n = 1000; // particles
//! let mut acc = CoolingAccumulator::new(3, n, 10 * n as u64)?; // blocks of 10 collisions/particle
//! // per collision (or per step): energy removed ΔE, total kinetic energy
//! // before it, the time advanced and the temperature T during it
//! acc.record_energy_loss(0.01, 1500.0, 1e-3, 1.0, 1)?;
//! // or directly: acc.record(delta_ln_t, sqrt_t_dt, collisions)?;
//! # Ok::<(), granular_similarity::SimilarityError>(())
//! ```
//! From a stream of engine samples carrying the cumulative ln T of the
//! unscaled gas, the reduced time s = ∫√T dt and the collision count, feed
//! the differences of consecutive samples:
//! `acc.record(s1.ln_t − s0.ln_t, s1.reduced_time − s0.reduced_time, s1.collisions − s0.collisions)`.
//!
//! Errors are block-jackknife errors of the ratio estimators over blocks of
//! `collisions_per_block` collisions (honest when a block is much longer
//! than the correlation time, a few collisions per particle).

use crate::error::{insufficient, invalid, Result, SimilarityError};
use crate::stats::jackknife;
use crate::Estimate;
use serde::{Deserialize, Serialize};

/// Additive statistics of one block of the cooling accumulator.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CoolingBlock {
    /// Σ Δln T (≤ 0).
    pub sum_delta_ln_t: f64,
    /// Σ √T Δt.
    pub sum_sqrt_t_dt: f64,
    /// Σ Δt.
    pub sum_dt: f64,
    /// Collisions.
    pub collisions: u64,
}

/// Block accumulator of the cooling rate (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoolingAccumulator {
    dim: usize,
    particles: usize,
    collisions_per_block: u64,
    blocks: Vec<CoolingBlock>,
    current: CoolingBlock,
}

/// Cooling-rate estimates with block-jackknife errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoolingRate {
    /// ζ/ω, the cooling per collision per particle.
    pub zeta_over_omega: Estimate,
    /// A = ζ/√T in the engine's units.
    pub haff_a: Estimate,
    /// ω/√T in the engine's units.
    pub omega_over_sqrt_t: Estimate,
    /// Energy removed per collision in units of T: d ζ/ω.
    pub energy_loss_per_collision: Estimate,
    /// Collisions recorded.
    pub collisions: u64,
    /// Collisions per particle recorded.
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub collisions_per_particle: f64,
    /// Blocks of the jackknife.
    pub blocks: usize,
}

impl CoolingAccumulator {
    /// An accumulator for `particles` particles in dimension `dim` with
    /// blocks of `collisions_per_block` collisions.
    pub fn new(dim: usize, particles: usize, collisions_per_block: u64) -> Result<Self> {
        granular_kinetics::error::check_dim(dim)?;
        if particles < 2 {
            return Err(invalid(format!("particles = {particles} must be ≥ 2")));
        }
        if collisions_per_block == 0 {
            return Err(invalid("collisions_per_block must be ≥ 1"));
        }
        Ok(Self {
            dim,
            particles,
            collisions_per_block,
            blocks: Vec::new(),
            current: CoolingBlock::default(),
        })
    }

    /// Checks an accumulator read back (from a checkpoint) that should be
    /// of `particles` particles in dimension `dim`: those, and the
    /// invariants of [`CoolingAccumulator::new`].
    pub fn check(&self, dim: usize, particles: usize) -> Result<()> {
        if (self.dim, self.particles) != (dim, particles) {
            return Err(invalid(format!(
                "cooling accumulator for (d, N) = ({}, {}), not ({dim}, {particles})",
                self.dim, self.particles
            )));
        }
        Self::new(self.dim, self.particles, self.collisions_per_block).map(|_| ())
    }

    /// Records an interval: Δln T from the collisions (≤ 0), √T Δt and the
    /// number of collisions. Closes the block when it is full.
    pub fn record_interval(
        &mut self,
        delta_ln_t: f64,
        sqrt_t_dt: f64,
        dt: f64,
        collisions: u64,
    ) -> Result<()> {
        if !(delta_ln_t.is_finite() && sqrt_t_dt.is_finite() && sqrt_t_dt >= 0.0) {
            return Err(invalid(format!(
                "cooling record: Δln T = {delta_ln_t}, √T Δt = {sqrt_t_dt} must be finite (√T Δt ≥ 0)"
            )));
        }
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(invalid(format!("cooling record: Δt = {dt} must be ≥ 0")));
        }
        let c = &mut self.current;
        c.sum_delta_ln_t += delta_ln_t;
        c.sum_sqrt_t_dt += sqrt_t_dt;
        c.sum_dt += dt;
        c.collisions += collisions;
        if c.collisions >= self.collisions_per_block {
            self.close_block();
        }
        Ok(())
    }

    /// Shorthand for [`Self::record_interval`] when Δt is not tracked separately
    /// (then Σ Δt is reported as 0).
    pub fn record(&mut self, delta_ln_t: f64, sqrt_t_dt: f64, collisions: u64) -> Result<()> {
        self.record_interval(delta_ln_t, sqrt_t_dt, 0.0, collisions)
    }

    /// Records collisions that removed `energy_removed` (≥ 0) from a total
    /// kinetic energy `energy_before` during a time `dt` at temperature
    /// `temperature`: Δln T = ln(1 − ΔE/E).
    pub fn record_energy_loss(
        &mut self,
        energy_removed: f64,
        energy_before: f64,
        dt: f64,
        temperature: f64,
        collisions: u64,
    ) -> Result<()> {
        if !(energy_before.is_finite()
            && energy_before > 0.0
            && energy_removed >= 0.0
            && energy_removed < energy_before)
        {
            return Err(invalid(format!(
                "energy loss {energy_removed} from {energy_before}: need 0 ≤ ΔE < E"
            )));
        }
        if !(temperature.is_finite() && temperature > 0.0) {
            return Err(invalid(format!("temperature = {temperature} must be > 0")));
        }
        self.record_interval(
            (-energy_removed / energy_before).ln_1p(),
            temperature.sqrt() * dt,
            dt,
            collisions,
        )
    }

    /// Closes the open block (if it holds collisions).
    pub fn close_block(&mut self) {
        if self.current.collisions > 0 || self.current.sum_sqrt_t_dt > 0.0 {
            self.blocks.push(std::mem::take(&mut self.current));
        }
    }

    /// Merges an accumulator of another thread/replica (same d and N).
    pub fn merge(&mut self, mut other: CoolingAccumulator) -> Result<()> {
        if other.dim != self.dim || other.particles != self.particles {
            return Err(SimilarityError::Incompatible(format!(
                "cooling accumulators for (d, N) = ({}, {}) and ({}, {})",
                self.dim, self.particles, other.dim, other.particles
            )));
        }
        self.close_block();
        other.close_block();
        self.blocks.append(&mut other.blocks);
        Ok(())
    }

    /// Closed blocks.
    pub fn blocks(&self) -> &[CoolingBlock] {
        &self.blocks
    }

    /// The estimates over the closed blocks and the open one (≥ 2 blocks).
    pub fn estimate(&self) -> Result<CoolingRate> {
        let mut bl: Vec<CoolingBlock> = self.blocks.clone();
        if self.current.collisions > 0 {
            bl.push(self.current);
        }
        if bl.len() < 2 {
            return Err(insufficient(format!(
                "cooling-rate errors need ≥ 2 blocks, have {}",
                bl.len()
            )));
        }
        let n = self.particles as f64;
        let rows: Vec<Vec<f64>> = bl
            .iter()
            .map(|b| {
                vec![
                    -b.sum_delta_ln_t,
                    2.0 * b.collisions as f64 / n,
                    b.sum_sqrt_t_dt,
                ]
            })
            .collect();
        let zo = jackknife(&rows, |s| s[0] / s[1])?;
        let a = jackknife(&rows, |s| s[0] / s[2])?;
        let w = jackknife(&rows, |s| s[1] / s[2])?;
        let d = self.dim as f64;
        let collisions: u64 = bl.iter().map(|b| b.collisions).sum();
        Ok(CoolingRate {
            zeta_over_omega: zo,
            haff_a: a,
            omega_over_sqrt_t: w,
            energy_loss_per_collision: Estimate::new(d * zo.value, d * zo.stderr),
            collisions,
            collisions_per_particle: 2.0 * collisions as f64 / n,
            blocks: bl.len(),
        })
    }
}

/// Reduced cooling rate μ2 = (d/2)ζ/(nχσ^{d−1} v_T) from a measured reduced
/// Haff constant Â = A/(nχσ^{d−1}) (m = 1): μ2 = d Â/(2√2).
pub fn mu2_from_reduced_haff_a(d: usize, a_reduced: Estimate) -> Estimate {
    let k = d as f64 / (2.0 * 2f64.sqrt());
    Estimate::new(k * a_reduced.value, k * a_reduced.stderr)
}
