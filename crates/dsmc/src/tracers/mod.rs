//! Weighted test particles (tracers) in the bath of the bulk gas, split and
//! merged on energy levels: the rare-event sampler of the deep high-energy
//! tail of φ(z).
//!
//! # The process, and why its stationary law is φ
//!
//! A tracer t is a test particle with velocity v_t and weight w_t. It
//! collides with the members of a background measure ν at the pair rate of
//! the gas, λ'|g| per unit mass of ν (λ' = nχσ^{d−1}β1, hard spheres) or ω
//! per unit mass (Maxwell model), with the same collision rule as the gas;
//! **only the tracer's velocity changes** (the partner is a member of the
//! background). Its law f_t therefore obeys the linear Boltzmann equation
//! ∂f_t/∂t = J(f_t, ν) + (drive), where J(·, ·) is the bilinear Boltzmann
//! collision operator with the tagged particle in the first slot. Since
//! J(f, f) is the Boltzmann operator itself, f_t = φ is a stationary
//! solution when ν = φ: the tracer samples the one-particle law of the gas.
//! The engine runs bulk and tracers as **one exact jump chain**: candidates
//! of the bulk (rate Λ_b, see [`crate::engine`]) and of the tracers (rate
//! Λ_t, below) are superposed Poisson processes, each candidate is a bulk
//! candidate with probability Λ_b/(Λ_b + Λ_t), and both are thinned against
//! true upper bounds of their rates. Rescaling (scaled HCS) and white-noise
//! kicks act on the tracers exactly as on the bulk.
//!
//! **The background ν, and partners faster than the bath has.** With ν
//! the bulk's empirical measure (N particles, weight 1/N each) the tracer
//! misses a gain channel in the deep tail: a slow particle kicked up by a
//! much faster one, because N particles have almost none above z ~ ln N.
//! (For the inelastic Maxwell model that channel is the p^{2s} term of λ_s;
//! without it the tail exponent settles on the root of the equation without
//! that term, 1.3 % too high at d = 3, r = 0.5 and 6–7 % at d = 2.) With
//! `partner_z = Some(z_p)` the background is the bulk below z_p plus the
//! **weighted tracers above z_p**,
//! ν = (1/N) Σ_{z_j < z_p} δ_{v_j} + Σ_{z_s ≥ z_p} (w_s/W) δ_{u_s}, W = Σ w
//! (the tracers estimate φ at every depth). The tracer part is a
//! *reservoir* frozen at each population-control point (speeds in thermal
//! units c_s = |u_s|/v_th, directions isotropic, as φ is) and scaled by the
//! bath's current thermal speed v_th = √(2⟨v²⟩/d) (mass 1); in the
//! stationary state a frozen copy of the population has its law. A slow
//! tracer kicked far up by a fast reservoir partner would arrive deep with
//! a large weight — a rare, heavy event (a "burst"). So the collisions of
//! every pair whose faster member lies above z_p are **sampled from the
//! faster member's side**, which exchange symmetry of the pair rate and of
//! the collision map allows: the gain of the slower particle,
//! ∫∫ f(v_s) ν(v_f)|g| δ(v − v_s'), equals ∫∫ f(v_f) ν(v_s)|g| δ(v − v_s'),
//! so a tracer above z_p that meets a *slower* partner takes its own
//! post-collisional velocity and **emits** a tracer of its weight at the
//! partner's post-collisional velocity; a tracer that meets a *faster*
//! reservoir partner is **removed** (the slower particle's loss). Pairs
//! below z_p are sampled as before (the tracer moves). With f_t = ν = f the
//! four parts J(f_<, f_<), J(f_>, f_<), J(f_>, f_>), J(f_<, f_>) of J(f, f)
//! are all reproduced, so φ stays stationary; the tracers now interact
//! weakly through ν (a consistent, not strictly linear, estimator).
//!
//! **Keeping the total weight smooth.** Removals and emissions conserve W
//! only on average; the weights are renormalised to the roots' total at
//! each control point (a common factor, invisible to the normalised
//! estimate). Jumps of W, though, bias the ratio Σ w 1[z ∈ bin]/Σ w at
//! order 1/M (measured: +1.5 % at z ≈ 4–13 with 200 roots, d = 3,
//! r = 0.5). Two devices remove them: removals are taken as weight
//! (*implicit capture*: at each candidate the tracer's weight is multiplied
//! by 1 − p, p the probability that the candidate would be a removal, and
//! the candidate is drawn conditioned on not being one — exact where p has
//! a closed form, for the partners beyond the edge of the tracer's cell of
//! a 2048-cell table over the reservoir's speeds (d = 3 and the Maxwell
//! model; d = 2: beyond twice the tracer's speed), see [`Tracers`]'s
//! `capture`; the few partners between remove at random), and an emitted tracer
//! lighter than 1/8 of its band's target survives Russian roulette at 1/8
//! of the target (merged later, exactly).
//!
//! **Thinning (hard spheres).** |v_t − v_j| ≤ s_T + s_p for bulk partners
//! (s_T ≥ max tracer speed; s_p = min(b1, √(z_p) v̄_th) bounds the bulk
//! partners used, b1 the bulk speed bound, v̄_th ≥ v_th the thermal speed at
//! the last refresh), and |v_t − u_s| ≤ s_T + c_s v̄_th for reservoir
//! partners. A candidate picks a tracer uniformly (rate λ'B per tracer with
//! B = s_T + s_p + (s_T W_p + v̄_th Σ_res w_s c_s)/W, W_p the reservoir's
//! weight) and a uniform x ∈ [0, B); it is kept if x < b_t, the same bound
//! with the tracer's own speed s in place of s_T (a first stage decided on
//! the tracer's record alone, which refuses about half of a deep run's
//! candidates). Then, x being uniform on [0, b_t): for x < s + s_p a uniform
//! bulk particle, accepted with probability |g|/(s + s_p) (and refused if it
//! lies in the reservoir's range z ≥ z_p); otherwise a reservoir member
//! drawn with probability ∝ w_s(s + c_s v̄_th) (two alias tables), accepted
//! with probability |g|/(s + c_s v̄_th). Every tracer–partner pair then
//! collides at exactly λ'|g| times the partner's mass in ν.
//!
//! # Splitting and merging (weight windows)
//!
//! [`Levels`] z_1 < … < z_L cut the z axis into bands with target weights
//! W_0 = 1 > W_1 > … (the automatic choice makes W_ℓ ≈ the probability
//! P(z > z_ℓ), so that the population is about flat in ln φ). Whenever a
//! tracer is picked for a candidate its band ℓ is checked: if its weight
//! holds k = round(w/W_ℓ) ≥ 2 targets it is **split** into k copies of
//! weight w/k, which then evolve independently (the engine's one stream
//! gives each its own future). At every population-control point (the
//! observation points of [`crate::Simulation::run`]) the **light** tracers
//! of each band (w < W_ℓ/2) are **merged** in groups whose summed weight
//! reaches W_ℓ: one member, chosen with probability ∝ its weight, survives
//! with the group's total weight. Splitting leaves E[Σ w g(v)] unchanged for
//! any g, because the copies have the parent's law; merging leaves it
//! unchanged because E[W_group g(v_chosen)] = Σ w_i g(v_i). Both are
//! decisions taken on the past only, so the weighted histogram is unbiased
//! at every depth, and the total weight W is conserved exactly (merging,
//! unlike Russian roulette, adds no normalisation noise). Copies of one
//! ancestor are correlated: errors must come from independent replicas or
//! long time blocks, never from per-copy counts.

mod bands;
mod candidate;
mod population;
mod reservoir;
mod state;
#[cfg(test)]
mod tests;

pub use bands::{Levels, TracerConfig};
use reservoir::Reservoir;
pub use state::{Ahead, TracerCounters, TracerState};

use crate::at_most;
use crate::majorant::{prefetch, uniform_index};
use granular_kinetics::sampling::{hard_sphere_impulse, unit_vector};
use granular_kinetics::vector::{norm2, scale, sub};
use granular_kinetics::{apply_impulse_to_first, ParameterError, Restitution};
use rand::distr::Distribution;
use rand::{Rng, RngExt};
use rand_distr::weighted::WeightedAliasIndex;
use serde::{Deserialize, Serialize};

/// The tracer population of one replica (see the module docs). Owned by a
/// [`crate::Simulation`], which runs it in one jump chain with the bulk.
#[derive(Debug, Clone)]
pub struct Tracers<const D: usize> {
    cfg: TracerConfig,
    tr: Vec<Tracer<D>>,
    s_t: f64,
    vth: ThermalBound,
    reservoir: Reservoir,
    counters: TracerCounters,
    /// Candidates since the light tracers were last merged.
    since_merge: u64,
    /// Reused buffers of [`Self::merge_light`] (not state).
    scratch_groups: Vec<Vec<u32>>,
    scratch_dead: Vec<bool>,
    ahead: Ahead,
}

/// One tracer in one record (a candidate touches one or two cache lines,
/// not one per field).
#[derive(Debug, Clone, Copy)]
struct Tracer<const D: usize> {
    /// Velocity (stored units).
    v: [f64; D],
    /// |v|.
    speed: f64,
    weight: f64,
    /// The band when last looked at (a hint: the band of the current z is
    /// found by walking from it, usually zero steps).
    band: u32,
    /// The reservoir index found by the last capture lookup of a hard disk
    /// (a hint in the same way; [`NO_HINT`] after a rebuild of the
    /// reservoir).
    res: u32,
}

/// The bound v̄_th² ≥ v_th² of the bath's squared thermal speed, with the
/// square roots every candidate needs (v̄_th and √(z_p) v̄_th), taken once
/// when the bound changes instead of at every candidate (the same numbers
/// bit for bit).
#[derive(Debug, Clone, Copy)]
struct ThermalBound {
    /// v̄_th².
    v2: f64,
    /// v̄_th.
    v: f64,
    /// √(z_p v̄_th²) (∞ without partners from the reservoir).
    s_p: f64,
}

impl ThermalBound {
    fn new(v2: f64, partner_z: Option<f64>) -> Self {
        Self {
            v2,
            v: v2.sqrt(),
            s_p: partner_z.map_or(f64::INFINITY, |zp| (zp * v2).sqrt()),
        }
    }
}

/// The bath's squared thermal speed v_th² = 2⟨w²⟩/d as the run computes it,
/// and v_th: the square root is taken once per change of the bulk's energy,
/// not at every tracer candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Bath {
    /// v_th².
    pub(crate) vth2: f64,
    /// v_th = √(v_th²).
    pub(crate) vth: f64,
}

impl Bath {
    /// The bath of squared thermal speed `vth2`.
    pub(crate) fn of(vth2: f64) -> Self {
        Self {
            vth2,
            vth: vth2.sqrt(),
        }
    }
}

/// A reservoir index hint that is not set.
const NO_HINT: u32 = u32::MAX;

impl<const D: usize> Tracer<D> {
    fn new(v: [f64; D], speed: f64, weight: f64, band: u32) -> Self {
        Self {
            v,
            speed,
            weight,
            band,
            res: NO_HINT,
        }
    }
}

/// A rescaling of the stored velocities: v → (v − shift)·factor.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rescaling<const D: usize> {
    pub(crate) shift: [f64; D],
    pub(crate) factor: f64,
}

impl<const D: usize> Tracers<D> {
    /// Roots seeded with the velocities `seeds` (stored units), weight 1 each;
    /// `vth2` is the bath's current squared thermal speed.
    pub(crate) fn new(cfg: TracerConfig, seeds: Vec<[f64; D]>, vth2: f64) -> Self {
        let m = seeds.len();
        let vth = ThermalBound::new(vth2, cfg.partner_z);
        let mut t = Self {
            cfg,
            tr: seeds
                .into_iter()
                .map(|v| Tracer::new(v, norm2(&v).sqrt(), 1.0, 0))
                .collect(),
            s_t: 0.0,
            vth,
            reservoir: Reservoir::default(),
            counters: TracerCounters::default(),
            since_merge: 0,
            scratch_groups: Vec::new(),
            scratch_dead: Vec::new(),
            ahead: Ahead::default(),
        };
        t.counters.max_population = m as u64;
        t.tighten(vth2);
        t.rebuild_reservoir(vth2);
        t
    }

    /// Restores a checkpointed state.
    pub(crate) fn from_state(s: TracerState) -> Result<Self, ParameterError> {
        s.config.validate()?;
        let bad = |why: &str| ParameterError::Inconsistent(format!("checkpoint tracers: {why}"));
        if s.velocities.len() != D * s.weights.len() {
            return Err(bad(
                "velocities and weights differ in length (d per tracer)",
            ));
        }
        if s.weights.iter().any(|w| !(w.is_finite() && *w > 0.0))
            || s.velocities.iter().any(|x| !x.is_finite())
            || !(s.vth2_bound.is_finite() && s.vth2_bound > 0.0)
            || s.reservoir
                .iter()
                .any(|(c, w)| !(c.is_finite() && w.is_finite() && *w > 0.0))
        {
            return Err(bad(
                "non-finite or non-positive entries (weights, velocities, vth2_bound or reservoir)",
            ));
        }
        let w: Vec<[f64; D]> = s
            .velocities
            .chunks_exact(D)
            .map(|c| {
                let mut a = [0.0; D];
                a.copy_from_slice(c);
                a
            })
            .collect();
        let tr: Vec<Tracer<D>> = w
            .into_iter()
            .zip(&s.weights)
            .map(|(v, &wt)| Tracer::new(v, norm2(&v).sqrt(), wt, 0))
            .collect();
        if tr.iter().any(|t| t.speed > s.speed_bound) {
            return Err(bad("speed_bound below a tracer's speed"));
        }
        let total: f64 = s.weights.iter().sum();
        let vth = ThermalBound::new(s.vth2_bound, s.config.partner_z);
        Ok(Self {
            reservoir: Reservoir::new(
                s.reservoir,
                s.reservoir_total.filter(|w| *w > 0.0).unwrap_or(total),
                D == 2,
            ),
            cfg: s.config,
            tr,
            s_t: s.speed_bound,
            vth,
            counters: s.counters,
            since_merge: s.since_merge,
            scratch_groups: Vec::new(),
            scratch_dead: Vec::new(),
            ahead: s.ahead,
        })
    }

    /// Checks the bounds of a restored state against the bath (`vth2`: its
    /// squared thermal speed v_th² now, as the run computes it) and the
    /// roots; `thinned`: the hard-sphere chain, which thins against s_T,
    /// v̄_th and the reservoir's speeds. The error names the field.
    ///
    /// - **v̄_th² ≥ v_th²** (to a relative 10⁻⁹, for a recomputed Σ|w|²):
    ///   v̄_th² is v_th² at the last refresh (control, rescaling, kick) and
    ///   v_th² only falls between refreshes; a smaller v̄_th would let bulk
    ///   partners above √(z_p)·v̄_th and reservoir partners beyond their
    ///   bound through (a bias).
    /// - **The reservoir**: empty without z_p; its total W (the tracers'
    ///   total at the rebuild, which control sets to the roots M) equal to
    ///   M to a relative 10⁻⁶; Σ w_s ≤ M (the members are tracers of that
    ///   total; a weight of 4·10⁹ makes nearly every tracer candidate a
    ///   reservoir one, redrawn while it would be a removal: a stall);
    ///   every c_s² ≥ z_p (they were the tracers above z_p).
    /// - Thinned only, the upper bounds (a looser bound is not a bias but a
    ///   cost, the tracer candidates grow with it until the next control;
    ///   10¹⁹ stalls the run for ever): v̄_th² ≤ 64·max(2, v_th²) (the
    ///   stored units keep v_th² ≤ 8 between refreshes: a factor 16 of
    ///   margin), and s_T², every tracer's speed² and every c_s²·v̄_th² at
    ///   most [`Self::z_cap`]·v̄_th², 64 times the deepest of 64, the levels
    ///   and z_p: a hard-sphere tail falls at least exponentially in the
    ///   speed, so a tracer 8 times faster than the deepest level is never
    ///   reached (and s_T, the largest speed since the last control, stays
    ///   near the speeds reached).
    ///
    /// `stored_total`: the state held W (`reservoir_total`; older states
    /// did not, and restore it as the current total).
    pub(crate) fn check_restored(
        &self,
        vth2: f64,
        thinned: bool,
        stored_total: bool,
    ) -> Result<(), ParameterError> {
        let bad = |name: &'static str, value: f64, allowed: String| {
            Err(ParameterError::out_of_range(name, value, allowed))
        };
        if !at_most(vth2 * (1.0 - 1e-9), self.vth.v2) {
            return bad(
                "checkpoint tracers.vth2_bound",
                self.vth.v2,
                format!("at least the bath's v_th² = {vth2}"),
            );
        }
        let res = &self.reservoir;
        if !res.members.is_empty() {
            let Some(zp) = self.cfg.partner_z else {
                return Err(ParameterError::Inconsistent(
                    "checkpoint tracers.reservoir: members without partner_z".into(),
                ));
            };
            let m = self.cfg.roots as f64;
            if stored_total && !at_most((res.total - m).abs(), 1e-6 * m) {
                return bad(
                    "checkpoint tracers.reservoir_total",
                    res.total,
                    format!("the roots' total weight {m} (to a relative 10⁻⁶)"),
                );
            }
            let sum: f64 = res.members.iter().map(|m| m.1).sum();
            if !at_most(sum, m * (1.0 + 1e-6)) {
                return bad(
                    "checkpoint tracers.reservoir (Σ of its weights)",
                    sum,
                    format!("at most its total W = {m}, the roots' weight"),
                );
            }
            if let Some(&(c, _)) = res
                .members
                .iter()
                .find(|m| !at_most(zp * (1.0 - 1e-9), m.0 * m.0))
            {
                return bad(
                    "checkpoint tracers.reservoir (a speed)",
                    c,
                    format!("at least √partner_z = {}", zp.sqrt()),
                );
            }
        }
        if !thinned {
            return Ok(());
        }
        let vmax = 64.0 * vth2.max(2.0);
        if !at_most(self.vth.v2, vmax) {
            return bad(
                "checkpoint tracers.vth2_bound",
                self.vth.v2,
                format!("at most 64·max(2, v_th²) = {vmax}"),
            );
        }
        let z = self.z_cap();
        let cap = (z * self.vth.v2).sqrt();
        if !at_most(self.s_t, cap) {
            return bad(
                "checkpoint tracers.speed_bound",
                self.s_t,
                format!("at most √({z}·v̄_th²) = {cap} (z = {z}, 8² times the deepest level)"),
            );
        }
        // (each tracer's speed is at most s_T: checked by `from_state`)
        if let Some(&(c, _)) = res.members.iter().find(|m| !at_most(m.0 * m.0, z)) {
            return bad(
                "checkpoint tracers.reservoir (a speed)",
                c,
                format!("at most √{z} thermal units (8² times the deepest level)"),
            );
        }
        Ok(())
    }

    /// The deepest z a restored hard-sphere state may hold (see
    /// [`Self::check_restored`]): 64·max(64, z_L, z_p).
    fn z_cap(&self) -> f64 {
        let deepest = self.cfg.levels.z.last().copied().unwrap_or(0.0);
        64.0 * deepest.max(self.cfg.partner_z.unwrap_or(0.0)).max(64.0)
    }

    /// The checkpointable state.
    pub fn state(&self) -> TracerState {
        TracerState {
            config: self.cfg.clone(),
            velocities: self.tr.iter().flat_map(|t| t.v).collect(),
            weights: self.weights(),
            speed_bound: self.s_t,
            vth2_bound: self.vth.v2,
            reservoir: self.reservoir.members.clone(),
            counters: self.counters,
            reservoir_total: Some(self.reservoir.total),
            since_merge: self.since_merge,
            ahead: self.ahead,
        }
    }

    /// The parameters.
    pub fn config(&self) -> &TracerConfig {
        &self.cfg
    }

    /// Number of tracers now.
    pub fn len(&self) -> usize {
        self.tr.len()
    }

    /// True if there are no tracers (never after seeding).
    pub fn is_empty(&self) -> bool {
        self.tr.is_empty()
    }

    /// Total weight W (conserved: M roots of weight 1).
    pub fn total_weight(&self) -> f64 {
        self.tr.iter().map(|t| t.weight).sum()
    }

    /// The weights, in tracer order.
    pub fn weights(&self) -> Vec<f64> {
        self.tr.iter().map(|t| t.weight).collect()
    }

    /// Counters.
    pub fn counters(&self) -> &TracerCounters {
        &self.counters
    }

    /// Reservoir members (partners above `partner_z`) at the last control.
    pub fn reservoir_len(&self) -> usize {
        self.reservoir.members.len()
    }

    /// Replaces the levels (e.g. after a pilot run). The weights are kept;
    /// the next splits and merges move them to the new targets (unbiased).
    pub(crate) fn set_levels(&mut self, levels: Levels) {
        self.cfg.levels = levels;
    }

    /// The tracers' z = d|v − u|²/(2⟨|v − u|²⟩) with the bath's mean `mean`
    /// and ⟨|v − u|²⟩ = `mean_sq` (stored units), paired with their weights.
    pub fn z_weights(&self, mean: [f64; D], mean_sq: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        let f = D as f64 / (2.0 * mean_sq);
        self.tr
            .iter()
            .map(move |t| (norm2(&sub(&t.v, &mean)) * f, t.weight))
    }

    fn res_active(&self) -> bool {
        self.cfg.partner_z.is_some() && self.reservoir.is_active()
    }

    /// The bound s_p of the bulk partners' speeds.
    #[inline]
    fn bulk_bound(&self, b1: f64) -> f64 {
        match self.cfg.partner_z {
            Some(_) if self.reservoir.is_active() => b1.min(self.vth.s_p),
            _ => b1,
        }
    }

    /// The per-tracer bound B of the hard-sphere candidate rate, in units of
    /// λ' (stored speed units).
    #[inline]
    fn hs_bound(&self, b1: f64) -> f64 {
        let a = self.s_t + self.bulk_bound(b1);
        if self.res_active() {
            a + self.s_t * self.reservoir.frac_w + self.vth.v * self.reservoir.frac_wc
        } else {
            a
        }
    }

    /// The bound b_t of the hard-sphere candidate rate of one tracer of
    /// speed `speed` (units of λ', stored speed units): B with the tracer's
    /// own speed in place of s_T, s + s_p + (s W_p + v̄_th Σ w_s c_s)/W ≤ B,
    /// since |v_t − v_j| ≤ s + s_p for the bulk partners used and
    /// |v_t − u_s| ≤ s + c_s v̄_th for the reservoir's.
    #[inline]
    fn hs_own_bound(&self, speed: f64, b1: f64) -> f64 {
        let a = speed + self.bulk_bound(b1);
        if self.res_active() {
            a + speed * self.reservoir.frac_w + self.vth.v * self.reservoir.frac_wc
        } else {
            a
        }
    }

    /// Total hard-sphere tracer candidate rate in units of λ': M·B.
    #[inline]
    pub(crate) fn hs_rate(&self, b1: f64) -> f64 {
        self.tr.len() as f64 * self.hs_bound(b1)
    }

    /// Total Maxwell-model tracer candidate rate in units of ω.
    #[inline]
    pub(crate) fn maxwell_rate(&self) -> f64 {
        let f = if self.res_active() {
            1.0 + self.reservoir.frac_w
        } else {
            1.0
        };
        self.tr.len() as f64 * f
    }
}
