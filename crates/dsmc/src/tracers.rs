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
//! a closed form, see [`Tracers`]'s `capture`), and an emitted tracer
//! lighter than 1/8 of its band's target survives Russian roulette at 1/8
//! of the target (merged later, exactly).
//!
//! **Thinning (hard spheres).** |v_t − v_j| ≤ s_T + s_p for bulk partners
//! (s_T ≥ max tracer speed; s_p = min(b1, √(z_p) v̄_th) bounds the bulk
//! partners used, b1 the bulk speed bound, v̄_th ≥ v_th the thermal speed at
//! the last refresh), and |v_t − u_s| ≤ s_T + c_s v̄_th for reservoir
//! partners. A candidate picks a tracer uniformly (rate λ'B per tracer with
//! B = s_T + s_p + (s_T W_p + v̄_th Σ_res w_s c_s)/W, W_p the reservoir's
//! weight), then with a uniform x ∈ [0, B): for x < s_T + s_p a uniform bulk
//! particle, accepted with probability |g|/(s_T + s_p) (and refused if it
//! lies in the reservoir's range z ≥ z_p); otherwise a reservoir member
//! drawn with probability ∝ w_s(s_T + c_s v̄_th) (two alias tables),
//! accepted with probability |g|/(s_T + c_s v̄_th). Every tracer–partner
//! pair then collides at exactly λ'|g| times the partner's mass in ν.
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

use crate::majorant::{prefetch, uniform_index};
use granular_kinetics::sampling::{hard_sphere_impulse, unit_vector};
use granular_kinetics::vector::{norm2, scale, sub};
use granular_kinetics::{apply_impulse_to_first, ParameterError, Restitution};
use rand::distr::Distribution;
use rand::{Rng, RngExt};
use rand_distr::weighted::WeightedAliasIndex;
use serde::{Deserialize, Serialize};

/// Energy levels z_1 < … < z_L and the target weight of a tracer in each
/// band: `target(0) = 1` for z < z_1, `target(ℓ)` for z_ℓ ≤ z < z_{ℓ+1}.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawLevels")]
pub struct Levels {
    z: Vec<f64>,
    target: Vec<f64>,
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

    fn validate(&self) -> Result<(), ParameterError> {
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

/// Candidates per tracer between merges of the light tracers (see
/// [`Tracers::merge_due`]). Measured (d = 3, r = 0.5, the default deep run):
/// merging only at the control points leaves 3.3× the population (tracers
/// that fell into shallower bands, light there, colliding until the next
/// control) for the same errors; every 4, 1 and ¼ candidates per tracer
/// cost 0.85, 0.67 and 0.80 of the CPU time at equal errors.
const MERGE_EVERY: f64 = 1.0;

/// Emitted tracers lighter than this fraction of their band's target play
/// Russian roulette (see [`Tracers::collide`]).
const EMISSION_ROULETTE: f64 = 0.125;

/// The frozen reservoir of tail partners (see the module docs).
#[derive(Debug, Clone, Default)]
struct Reservoir {
    /// (c_s, w_s), ascending in c_s.
    members: Vec<(f64, f64)>,
    by_w: Option<WeightedAliasIndex<f64>>,
    by_wc: Option<WeightedAliasIndex<f64>>,
    /// The total tracer weight W at the rebuild.
    total: f64,
    /// W_p/W.
    frac_w: f64,
    /// Σ w_s c_s / W.
    frac_wc: f64,
    /// `entries[i]`: c_i (∞ for i = len) and the suffix sums over the
    /// members k ≥ i, divided by W: Σ w_k, Σ w_k c_k, Σ w_k/c_k (for the
    /// removal probabilities), side by side for the lookups.
    entries: Vec<Entry>,
    /// d = 2: suffix sums Σ_{k≥i} w_k c_k^{1−2n}/W, n = 0 … DISK_TERMS − 1.
    above_disk: Vec<[f64; DISK_TERMS]>,
    /// Index grid over c: `grid[k]` is the first member with c > k·h.
    grid: Vec<u32>,
    /// Cell width h of the grid.
    grid_h: f64,
    /// Tracers at least this fast (thermal units) have a removal
    /// probability p < 2^−55 per candidate, so that 1 − p rounds to exactly
    /// 1: the implicit capture is skipped for them (bit for bit the same).
    /// Hard spheres: p ≤ (4/3)S1(x)/x, S1(x) = Σ_{c_k>x} w_k c_k/W (d = 3:
    /// x²Σw_k/c_k ≤ S1; d = 2: ₂F₁ ≤ 1.07); `x_negligible_maxwell` for the
    /// Maxwell model, p ≤ Σ_{c_k>x} w_k/W.
    x_negligible: f64,
    /// The same for the Maxwell model.
    x_negligible_maxwell: f64,
}

/// A reservoir member's speed and the suffix sums from it on (see
/// [`Reservoir`]), in one record of half a cache line.
#[derive(Debug, Clone, Copy)]
#[repr(align(32))]
struct Entry {
    c: f64,
    above: [f64; 3],
}

/// Terms of the series of the isotropic mean |v − u| in d = 2 for
/// |u| ≥ 2|v| (see [`Tracers::capture`]): the remainder is below 10⁻¹⁶.
const DISK_TERMS: usize = 27;

/// The coefficients a_n = [(−½)_n/n!]² of ₂F₁(−½, −½; 1; t²) = Σ a_n t^{2n},
/// the isotropic mean of |v − u|/|u| in d = 2 with t = |v|/|u| ≤ 1.
fn disk_coefficients() -> [f64; DISK_TERMS] {
    let mut a = [0.0; DISK_TERMS];
    let mut b = 1.0;
    for (n, x) in a.iter_mut().enumerate() {
        if n > 0 {
            b *= (n as f64 - 1.5) / n as f64;
        }
        *x = b * b;
    }
    a
}

impl Reservoir {
    fn new(mut members: Vec<(f64, f64)>, total_weight: f64) -> Self {
        if members.is_empty() || total_weight.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        {
            return Self::default();
        }
        members.sort_by(|a, b| a.0.total_cmp(&b.0));
        let w: Vec<f64> = members.iter().map(|m| m.1).collect();
        let wc: Vec<f64> = members.iter().map(|m| m.0 * m.1).collect();
        let frac_w = w.iter().sum::<f64>() / total_weight;
        let frac_wc = wc.iter().sum::<f64>() / total_weight;
        let mut above = vec![[0.0; 3]; members.len() + 1];
        let mut above_disk = vec![[0.0; DISK_TERMS]; members.len() + 1];
        for (i, &(c, w)) in members.iter().enumerate().rev() {
            let a = above[i + 1];
            above[i] = [
                a[0] + w / total_weight,
                a[1] + w * c / total_weight,
                a[2] + w / (c * total_weight),
            ];
            let mut term = w * c / total_weight;
            let inv2 = 1.0 / (c * c);
            let next = above_disk[i + 1];
            for (slot, prev) in above_disk[i].iter_mut().zip(next) {
                *slot = prev + term;
                term *= inv2;
            }
        }
        // an index grid of about four cells per member over [0, c_max]
        let c_max = members.last().map_or(1.0, |m| m.0).max(1e-300);
        let cells = (4 * members.len()).clamp(16, 1 << 22);
        let grid_h = c_max / cells as f64;
        let grid = (0..=cells)
            .map(|k| members.partition_point(|m| m.0 <= k as f64 * grid_h) as u32)
            .collect();
        // the smallest member speed from which the removal probability
        // bounds stay below 2^−55 (they fall with x)
        let eps = 2f64.powi(-55);
        let negligible = |tiny: &dyn Fn(usize) -> bool| -> f64 {
            let mut i = members.len();
            while i > 1 && tiny(i - 1) {
                i -= 1;
            }
            // tiny(i) holds: for x ≥ c_{i−1} the sums are those from i on
            if tiny(i) {
                members[i - 1].0
            } else {
                f64::INFINITY
            }
        };
        let x_negligible = negligible(&|i| (4.0 / 3.0) * above[i][1] < eps * members[i - 1].0);
        let x_negligible_maxwell = negligible(&|i| above[i][0] < eps);
        let entries = members
            .iter()
            .map(|m| m.0)
            .chain([f64::INFINITY])
            .zip(above)
            .map(|(c, above)| Entry { c, above })
            .collect();
        Self {
            total: total_weight,
            x_negligible,
            x_negligible_maxwell,
            by_w: WeightedAliasIndex::new(w).ok(),
            by_wc: WeightedAliasIndex::new(wc).ok(),
            members,
            frac_w,
            frac_wc,
            entries,
            above_disk,
            grid,
            grid_h,
        }
    }

    /// Index of the first member with c > x (the grid's start, then a
    /// short scan; exactly `partition_point`).
    #[inline]
    fn first_above(&self, x: f64) -> usize {
        let k = (x / self.grid_h) as usize;
        let Some(&start) = self.grid.get(k) else {
            return self.members.len();
        };
        let mut i = start as usize;
        while i < self.members.len() && self.entries[i].c <= x {
            i += 1;
        }
        i
    }

    /// [`Self::first_above`], tried first at `hint` and the member after
    /// it (the index found for a slightly smaller x), else the grid.
    #[inline]
    fn first_above_from(&self, x: f64, hint: u32) -> usize {
        let n = self.members.len();
        let i = hint as usize;
        if i <= n && (i == 0 || self.entries[i - 1].c <= x) {
            // (entries[n].c = ∞)
            if self.entries[i].c > x {
                return i;
            }
            if i < n && self.entries[i + 1].c > x {
                return i + 1;
            }
        }
        self.first_above(x)
    }

    /// The suffix sums over the members faster than x (thermal units) and
    /// the index of the first of them, searched from `hint`.
    #[inline]
    fn faster_than(&self, x: f64, hint: u32) -> ([f64; 3], u32) {
        let i = self.first_above_from(x, hint);
        (self.entries[i].above, i as u32)
    }

    /// d = 2: Σ_{c_k > 2x} (w_k/W) c_k ₂F₁(−½, −½; 1; (x/c_k)²), the
    /// isotropic mean of |v − u| over the members more than twice as fast
    /// as x, in thermal units (series to machine precision, as x/c_k < ½),
    /// and the index of the first of them, searched from `hint`.
    fn disk_mean_far(&self, x: f64, hint: u32) -> (f64, u32) {
        let i = self.first_above_from(2.0 * x, hint);
        let s = &self.above_disk[i];
        let a = disk_coefficients();
        let x2 = x * x;
        let mut xp = 1.0;
        let mut sum = 0.0;
        for n in 0..DISK_TERMS {
            sum += a[n] * xp * s[n];
            xp *= x2;
        }
        (sum, i as u32)
    }

    fn is_active(&self) -> bool {
        self.by_w.is_some() && self.by_wc.is_some()
    }
}

/// The tracer population of one replica (see the module docs). Owned by a
/// [`crate::Simulation`], which runs it in one jump chain with the bulk.
#[derive(Debug, Clone)]
pub struct Tracers<const D: usize> {
    cfg: TracerConfig,
    tr: Vec<Tracer<D>>,
    s_t: f64,
    vth2_bound: f64,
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
    /// The reservoir index found by the last capture lookup (a hint in the
    /// same way; [`NO_HINT`] after a rebuild of the reservoir).
    res: u32,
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
        let mut t = Self {
            cfg,
            tr: seeds
                .into_iter()
                .map(|v| Tracer::new(v, norm2(&v).sqrt(), 1.0, 0))
                .collect(),
            s_t: 0.0,
            vth2_bound: vth2,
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
        let bad = |why: &str| ParameterError::Inconsistent(format!("tracer state: {why}"));
        if s.velocities.len() != D * s.weights.len() {
            return Err(bad("velocity and weight arrays differ in length"));
        }
        if s.weights.iter().any(|w| !(w.is_finite() && *w > 0.0))
            || s.velocities.iter().any(|x| !x.is_finite())
            || !(s.vth2_bound.is_finite() && s.vth2_bound > 0.0)
            || s.reservoir
                .iter()
                .any(|(c, w)| !(c.is_finite() && w.is_finite() && *w > 0.0))
        {
            return Err(bad("non-finite or non-positive entries"));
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
            return Err(bad("speed bound violated"));
        }
        let total: f64 = s.weights.iter().sum();
        Ok(Self {
            reservoir: Reservoir::new(
                s.reservoir,
                s.reservoir_total.filter(|w| *w > 0.0).unwrap_or(total),
            ),
            cfg: s.config,
            tr,
            s_t: s.speed_bound,
            vth2_bound: s.vth2_bound,
            counters: s.counters,
            since_merge: s.since_merge,
            scratch_groups: Vec::new(),
            scratch_dead: Vec::new(),
            ahead: s.ahead,
        })
    }

    /// The checkpointable state.
    pub fn state(&self) -> TracerState {
        TracerState {
            config: self.cfg.clone(),
            velocities: self.tr.iter().flat_map(|t| t.v).collect(),
            weights: self.weights(),
            speed_bound: self.s_t,
            vth2_bound: self.vth2_bound,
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
            Some(zp) if self.reservoir.is_active() => b1.min((zp * self.vth2_bound).sqrt()),
            _ => b1,
        }
    }

    /// The per-tracer bound B of the hard-sphere candidate rate, in units of
    /// λ' (stored speed units).
    #[inline]
    fn hs_bound(&self, b1: f64) -> f64 {
        let a = self.s_t + self.bulk_bound(b1);
        if self.res_active() {
            a + self.s_t * self.reservoir.frac_w + self.vth2_bound.sqrt() * self.reservoir.frac_wc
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

    /// The tracer of this candidate, from the word drawn ahead (the first
    /// time: now); draws the next candidate's word and prefetches its
    /// record (a hint: the population may change before).
    #[inline]
    fn pick<G: Rng + ?Sized>(&mut self, rng: &mut G) -> usize {
        let raw = match self.ahead.tracer {
            Some(r) => r,
            None => rng.next_u64(),
        };
        let next = rng.next_u64();
        self.ahead.tracer = Some(next);
        let n = self.tr.len();
        prefetch(&self.tr, uniform_index(next, n));
        uniform_index(raw, n)
    }

    /// A uniform bulk partner from the word drawn ahead, as [`Self::pick`]
    /// does for the tracer.
    #[inline]
    fn bulk_pick<G: Rng + ?Sized>(&mut self, bulk: &[[f64; D]], rng: &mut G) -> [f64; D] {
        let raw = match self.ahead.bulk {
            Some(r) => r,
            None => rng.next_u64(),
        };
        let next = rng.next_u64();
        self.ahead.bulk = Some(next);
        prefetch(bulk, uniform_index(next, bulk.len()));
        bulk[uniform_index(raw, bulk.len())]
    }

    /// The band of tracer `t`'s current z, walking from its cached band
    /// (exactly [`Levels::band`]).
    #[inline]
    fn band_of(&mut self, t: usize, z: f64) -> usize {
        let lz = &self.cfg.levels.z;
        let mut b = (self.tr[t].band as usize).min(lz.len());
        while b < lz.len() && lz[b] <= z {
            b += 1;
        }
        while b > 0 && lz[b - 1] > z {
            b -= 1;
        }
        self.tr[t].band = b as u32;
        b
    }

    /// Appends a tracer.
    #[inline]
    fn push_tracer(&mut self, v: [f64; D], speed: f64, weight: f64, band: u32) {
        self.tr.push(Tracer::new(v, speed, weight, band));
    }

    /// Removes tracer `t` (the last one takes its place).
    #[inline]
    fn remove_tracer(&mut self, t: usize) {
        self.tr.swap_remove(t);
    }

    /// Keeps the tracers not marked dead, in order.
    fn retain_tracers(&mut self, dead: &[bool]) {
        let mut i = 0;
        self.tr.retain(|_| {
            i += 1;
            !dead[i - 1]
        });
    }

    /// Checks tracer `t`'s band and splits it if its weight holds ≥ 2
    /// targets. Returns true if the population changed.
    #[inline]
    fn check_split(&mut self, t: usize, vth2: f64) -> bool {
        if self.cfg.levels.z.is_empty() {
            return false;
        }
        let z = self.tr[t].speed * self.tr[t].speed / vth2;
        let band = self.band_of(t, z);
        let target = self.cfg.levels.target[band];
        let ratio = self.tr[t].weight / target;
        // round(ratio) ≥ 2
        if ratio < 1.5 {
            return false;
        }
        let k = ratio.round().min(1e9) as usize;
        if self.tr.len() + k - 1 > self.cfg.max_tracers {
            self.counters.capped += 1;
            return false;
        }
        let w = if self.cfg.undivided_copies {
            self.tr[t].weight
        } else {
            self.tr[t].weight / k as f64
        };
        self.tr[t].weight = w;
        // (copies keep the band and the reservoir hint)
        let copy = self.tr[t];
        self.tr.extend(std::iter::repeat_n(copy, k - 1));
        self.counters.splits += 1;
        self.counters.copies += (k - 1) as u64;
        self.counters.max_population = self.counters.max_population.max(self.tr.len() as u64);
        true
    }

    /// A reservoir partner (stored units) for the bath's thermal speed `vth`:
    /// member `s` with its isotropic direction.
    #[inline]
    fn reservoir_partner<G: Rng + ?Sized>(&self, s: usize, vth: f64, rng: &mut G) -> [f64; D] {
        let dir: [f64; D] = unit_vector(rng);
        scale(self.reservoir.entries[s].c * vth, &dir)
    }

    /// True if bulk particle `wj` belongs to the reservoir's range (refused
    /// as a bulk partner), for the bath's squared thermal speed `vth2`.
    #[inline]
    fn in_reservoir_range(&self, wj: &[f64; D], vth2: f64) -> bool {
        match self.cfg.partner_z {
            Some(zp) if self.reservoir.is_active() => norm2(wj) >= zp * vth2,
            _ => false,
        }
    }

    /// Counts a candidate and merges the light tracers of every band when
    /// the population has had [`MERGE_EVERY`] candidates per tracer since the
    /// last merge (between the control points as well: tracers that fell
    /// into shallower bands carry little weight there but cost as much per
    /// collision as any other). Returns true if it merged.
    #[inline]
    fn merge_due<G: Rng + ?Sized>(&mut self, vth2: f64, rng: &mut G) -> bool {
        self.since_merge += 1;
        if self.cfg.levels.z.is_empty()
            || (self.since_merge as f64) < MERGE_EVERY * self.tr.len() as f64
        {
            return false;
        }
        self.since_merge = 0;
        self.merge_light(vth2, rng);
        true
    }

    /// Implicit capture at a candidate of tracer `t`: its weight is
    /// multiplied by 1 − p, p the probability that the candidate is a
    /// removal by a reservoir partner faster than `far` times the tracer's
    /// speed, and such candidates are then redrawn (the candidate is drawn
    /// conditioned on not being one). E[w'] = w(1 − p): the same expected
    /// weighted measure as the random removal, without the jumps of the
    /// total weight that removing a whole tracer causes (they bias the
    /// normalised estimate Σw1[z ∈ bin]/Σw at order 1/M). p needs the
    /// isotropic mean of |v − u| over the faster partners: the Maxwell model
    /// has no |g| (`far` = 1); for hard spheres in d = 3 it is exactly
    /// |u| + |v|²/(3|u|) (`far` = 1); for hard disks it is |u|·₂F₁(−½, −½;
    /// 1; |v|²/|u|²), summed as a series for partners more than twice as
    /// fast (`far` = 2), while partners up to twice as fast still remove at
    /// random. `bound` is the per-tracer candidate rate B (units of λ'; the
    /// Maxwell model: unused). Returns `far` (∞ without a reservoir:
    /// nothing captured).
    fn capture(&mut self, t: usize, vth2: f64, bound: f64, maxwell: bool) -> f64 {
        if !self.res_active() {
            return f64::INFINITY;
        }
        let far = if maxwell || D == 3 { 1.0 } else { 2.0 };
        let vth = vth2.sqrt();
        let x = self.tr[t].speed / vth;
        let negligible = if maxwell {
            self.reservoir.x_negligible_maxwell
        } else {
            self.reservoir.x_negligible
        };
        if x >= negligible {
            // p < 2^−54: 1 − p is exactly 1 (see Reservoir::x_negligible)
            return far;
        }
        let hint = self.tr[t].res;
        let (p, i) = if maxwell {
            let ([s0, _, _], i) = self.reservoir.faster_than(x, hint);
            (s0 / (1.0 + self.reservoir.frac_w), i)
        } else if D == 3 {
            let ([_, s1, sm1], i) = self.reservoir.faster_than(x, hint);
            (vth * (s1 + x * x * sm1 / 3.0) / bound, i)
        } else {
            let (m, i) = self.reservoir.disk_mean_far(x, hint);
            (vth * m / bound, i)
        };
        let tr = &mut self.tr[t];
        tr.res = i;
        tr.weight *= (1.0 - p).max(0.0);
        far
    }

    /// One hard-sphere tracer candidate against the bulk `bulk` (stored
    /// units) with bulk speed bound `b1` and squared thermal speed `vth2`.
    /// Returns true if the total tracer rate changed (split, removal,
    /// emission or a new speed bound).
    pub(crate) fn hs_candidate<R: Restitution, G: Rng + ?Sized>(
        &mut self,
        bulk: &[[f64; D]],
        b1: f64,
        vth2: f64,
        restitution: &R,
        rng: &mut G,
    ) -> bool {
        self.counters.candidates += 1;
        if self.merge_due(vth2, rng) {
            return true;
        }
        let t = self.pick(rng);
        let far = self.capture(t, vth2, self.hs_bound(b1), false);
        let s2 = far * far * self.tr[t].speed * self.tr[t].speed;
        let outcome = loop {
            let o = self.hs_partner(t, bulk, b1, vth2, rng);
            match o {
                Some((u, true)) if norm2(&u) > s2 => continue,
                _ => break o,
            }
        };
        match outcome {
            Some((partner, fast)) => {
                let p = hard_sphere_impulse(&sub(&self.tr[t].v, &partner), rng);
                self.collide(t, partner, fast, &p, vth2, restitution, rng)
            }
            // the band is checked at every candidate: the bath's cooling
            // moves z up between collisions, and late splits cost
            // (measured: 3× larger deep errors per CPU second without)
            None => self.check_split(t, vth2),
        }
    }

    /// The partner of tracer `t`'s hard-sphere candidate if it is accepted,
    /// and whether it is a reservoir (fast) partner.
    #[inline]
    fn hs_partner<G: Rng + ?Sized>(
        &mut self,
        t: usize,
        bulk: &[[f64; D]],
        b1: f64,
        vth2: f64,
        rng: &mut G,
    ) -> Option<([f64; D], bool)> {
        let a = self.s_t + self.bulk_bound(b1);
        let x = rng.random::<f64>() * self.hs_bound(b1);
        if x < a {
            let wj = self.bulk_pick(bulk, rng);
            if self.in_reservoir_range(&wj, vth2) || x * x >= norm2(&sub(&self.tr[t].v, &wj)) {
                return None;
            }
            Some((wj, false))
        } else {
            let (by_w, by_wc) = (
                self.reservoir.by_w.as_ref()?,
                self.reservoir.by_wc.as_ref()?,
            );
            let s = if x - a < self.s_t * self.reservoir.frac_w {
                by_w.sample(rng)
            } else {
                by_wc.sample(rng)
            };
            let bound = self.s_t + self.reservoir.entries[s].c * self.vth2_bound.sqrt();
            let u = self.reservoir_partner(s, vth2.sqrt(), rng);
            let acc = rng.random::<f64>() * bound;
            if acc * acc >= norm2(&sub(&self.tr[t].v, &u)) {
                return None;
            }
            Some((u, true))
        }
    }

    /// One Maxwell-model tracer candidate (σ̂ uniform). Returns true if the
    /// population changed (split, removal, emission).
    pub(crate) fn maxwell_candidate<R: Restitution, G: Rng + ?Sized>(
        &mut self,
        bulk: &[[f64; D]],
        vth2: f64,
        restitution: &R,
        rng: &mut G,
    ) -> bool {
        self.counters.candidates += 1;
        if self.merge_due(vth2, rng) {
            return true;
        }
        let t = self.pick(rng);
        let far = self.capture(t, vth2, 1.0, true);
        let s2 = far * far * self.tr[t].speed * self.tr[t].speed;
        let per_tracer = self.maxwell_rate() / self.tr.len() as f64;
        let partner = loop {
            let x = rng.random::<f64>() * per_tracer;
            let o = if x < 1.0 {
                let wj = self.bulk_pick(bulk, rng);
                (!self.in_reservoir_range(&wj, vth2)).then_some((wj, false))
            } else {
                self.reservoir
                    .by_w
                    .as_ref()
                    .map(|by_w| by_w.sample(rng))
                    .map(|s| (self.reservoir_partner(s, vth2.sqrt(), rng), true))
            };
            match o {
                Some((u, true)) if norm2(&u) > s2 => continue,
                _ => break o,
            }
        };
        match partner {
            Some((partner, fast)) => {
                let n: [f64; D] = unit_vector(rng);
                let gn = granular_kinetics::vector::dot(&sub(&self.tr[t].v, &partner), &n);
                self.collide(t, partner, fast, &scale(gn, &n), vth2, restitution, rng)
            }
            None => self.check_split(t, vth2),
        }
    }

    /// Tracer `t` collides with `partner` (impulse part `p` = (g·σ̂)σ̂). The
    /// collisions of a pair in which the faster particle lies above z_p are
    /// sampled from the faster particle's side (see the module docs): a
    /// tracer that meets a *slower* partner while above z_p takes its
    /// post-collisional velocity and emits a new tracer of its weight at the
    /// partner's post-collisional velocity (the slower particle's gain, by
    /// exchange symmetry); a tracer that meets a *faster* reservoir partner
    /// is removed (the slower particle's loss). Every other collision (both
    /// below z_p) moves the tracer to its post-collisional velocity. Then the
    /// band of a surviving tracer is checked (a split starts every copy from
    /// the parent's post-collisional state). Returns true (the population or
    /// the speed bound changed) unless only the tracer's velocity changed
    /// within the bound.
    #[allow(clippy::too_many_arguments)]
    fn collide<R: Restitution, G: Rng + ?Sized>(
        &mut self,
        t: usize,
        partner: [f64; D],
        reservoir: bool,
        p: &[f64; D],
        vth2: f64,
        restitution: &R,
        rng: &mut G,
    ) -> bool {
        self.counters.collisions += 1;
        let active = self.res_active();
        let slower = reservoir && self.tr[t].speed * self.tr[t].speed < norm2(&partner);
        let emits = active
            && !slower
            && self.tr[t].speed * self.tr[t].speed
                >= self.cfg.partner_z.unwrap_or(f64::INFINITY) * vth2;
        let mut changed = false;
        if emits {
            // v2' = v2 + ((1+r)/2) p, with the tracer's weight w; lighter
            // than an eighth of its band's target W_b it survives Russian
            // roulette with probability 8w/W_b at weight W_b/8 (unbiased;
            // most emissions land in shallower bands, where they would only
            // be merged again, and W_b/8 keeps the jumps of the total weight
            // small; the survivor is light and merged at the next control)
            let mut u = partner;
            apply_impulse_to_first(&mut u, &scale(-1.0, p), restitution);
            let s2 = norm2(&u);
            let floor = EMISSION_ROULETTE * self.cfg.levels.target[self.cfg.levels.band(s2 / vth2)];
            let w = self.tr[t].weight;
            let kept = if w >= floor {
                Some(w)
            } else {
                (rng.random::<f64>() * floor < w).then_some(floor)
            };
            if let Some(w) = kept {
                let s = s2.sqrt();
                self.push_tracer(u, s, w, 0);
                self.s_t = self.s_t.max(s);
                self.counters.emissions += 1;
                self.counters.max_population =
                    self.counters.max_population.max(self.tr.len() as u64);
                changed = true;
            }
        }
        if reservoir {
            self.counters.reservoir_collisions += 1;
        }
        if slower {
            self.counters.removals += 1;
            self.remove_tracer(t);
            return true;
        }
        apply_impulse_to_first(&mut self.tr[t].v, p, restitution);
        let s = norm2(&self.tr[t].v).sqrt();
        self.tr[t].speed = s;
        self.tr[t].res = NO_HINT;
        if s > self.s_t {
            self.s_t = s;
            changed = true;
        }
        self.check_split(t, vth2) || changed
    }

    /// Applies a rescaling of the stored units (as done to the bulk) and
    /// refreshes the bounds for the bath's new squared thermal speed.
    pub(crate) fn rescale(&mut self, r: &Rescaling<D>, vth2: f64) {
        for t in self.tr.iter_mut() {
            for (x, shift) in t.v.iter_mut().zip(r.shift) {
                *x = (*x - shift) * r.factor;
            }
            t.speed = norm2(&t.v).sqrt();
        }
        self.tighten(vth2);
    }

    /// White-noise kicks: independent Gaussian increments of standard
    /// deviation `sd` per component, minus the bath's mean kick `shift`
    /// (the frame of the bulk, whose mean kick is removed).
    pub(crate) fn kick<G: Rng + ?Sized>(
        &mut self,
        sd: f64,
        shift: [f64; D],
        vth2: f64,
        rng: &mut G,
    ) {
        for t in self.tr.iter_mut() {
            for (x, m) in t.v.iter_mut().zip(shift) {
                let z: f64 = rng.sample(rand_distr::StandardNormal);
                *x += sd * z - m;
            }
            t.speed = norm2(&t.v).sqrt();
        }
        self.tighten(vth2);
    }

    /// Tightens the speed bound to the largest speed and sets the thermal
    /// bound to the bath's current value.
    fn tighten(&mut self, vth2: f64) {
        self.s_t = self.tr.iter().map(|t| t.speed).fold(0.0, f64::max);
        self.vth2_bound = vth2;
    }

    /// Population control at an observation point: merges the light tracers
    /// of each band, tightens the bounds and rebuilds the reservoir, for
    /// the bath's squared thermal speed `vth2`.
    pub(crate) fn control<G: Rng + ?Sized>(&mut self, vth2: f64, rng: &mut G) {
        if !self.cfg.levels.z.is_empty() {
            self.merge_light(vth2, rng);
        }
        // removals and emissions conserve the total weight only on average:
        // hold it at the roots' total (a common factor, invisible to the
        // normalised estimate Σ w 1[z ∈ bin]/Σ w)
        let total = self.total_weight();
        if total > 0.0 {
            let f = self.cfg.roots as f64 / total;
            for t in self.tr.iter_mut() {
                t.weight *= f;
            }
        }
        self.tighten(vth2);
        self.rebuild_reservoir(vth2);
    }

    /// Merges the light tracers (w < W_b/2) of every band b, in index order:
    /// groups whose summed weight reaches W_b keep one member, chosen with
    /// probability ∝ weight, with the group's weight; a band's light
    /// remainder merges on its own if it holds W_b/2, else joins the band's
    /// last survivor. One pass over the tracers (bands by walking from the
    /// cached band), with reused buffers.
    fn merge_light<G: Rng + ?Sized>(&mut self, vth2: f64, rng: &mut G) {
        let nb = self.cfg.levels.target.len();
        let n = self.tr.len();
        let mut groups = std::mem::take(&mut self.scratch_groups);
        groups.resize_with(nb, Vec::new);
        for g in groups.iter_mut() {
            g.clear();
        }
        let mut sums = vec![0.0f64; nb];
        let mut prev: Vec<Option<u32>> = vec![None; nb];
        let mut dead = std::mem::take(&mut self.scratch_dead);
        dead.clear();
        dead.resize(n, false);
        let mut any = false;
        for t in 0..n {
            let z = self.tr[t].speed * self.tr[t].speed / vth2;
            let b = self.band_of(t, z);
            let target = self.cfg.levels.target[b];
            if self.tr[t].weight >= 0.5 * target {
                continue;
            }
            groups[b].push(t as u32);
            sums[b] += self.tr[t].weight;
            if sums[b] >= target {
                let keep = self.merge_group(&groups[b], sums[b], &mut dead, rng);
                prev[b] = Some(keep);
                groups[b].clear();
                sums[b] = 0.0;
                any = true;
            }
        }
        for b in 0..nb {
            if groups[b].is_empty() {
                continue;
            }
            let target = self.cfg.levels.target[b];
            if sums[b] < 0.5 * target {
                // a light remainder joins the band's last survivor
                match prev[b] {
                    Some(p) => {
                        groups[b].push(p);
                        sums[b] += self.tr[p as usize].weight;
                    }
                    None => continue,
                }
            }
            self.merge_group(&groups[b], sums[b], &mut dead, rng);
            any = true;
        }
        if any {
            self.retain_tracers(&dead);
        }
        self.scratch_groups = groups;
        self.scratch_dead = dead;
    }

    /// Merges `group` (summed weight `sum`) into one member chosen with
    /// probability ∝ weight (unbiased: E[W g(v_chosen)] = Σ w_i g(v_i)),
    /// marking the others dead; returns the survivor.
    fn merge_group<G: Rng + ?Sized>(
        &mut self,
        group: &[u32],
        sum: f64,
        dead: &mut [bool],
        rng: &mut G,
    ) -> u32 {
        let x = rng.random::<f64>() * sum;
        let mut acc = 0.0;
        let mut keep = *group.last().expect("non-empty group");
        for &g in group {
            acc += self.tr[g as usize].weight;
            if x < acc {
                keep = g;
                break;
            }
        }
        for &g in group {
            dead[g as usize] = g != keep;
        }
        self.tr[keep as usize].weight = sum;
        self.counters.merges += 1;
        self.counters.merged_away += (group.len() - 1) as u64;
        keep
    }

    fn rebuild_reservoir(&mut self, vth2: f64) {
        let Some(zp) = self.cfg.partner_z else {
            self.reservoir = Reservoir::default();
            return;
        };
        let members: Vec<(f64, f64)> = self
            .tr
            .iter()
            .filter_map(|t| {
                let z = t.speed * t.speed / vth2;
                (z >= zp).then(|| (z.sqrt(), t.weight))
            })
            .collect();
        self.reservoir = Reservoir::new(members, self.total_weight());
        for t in self.tr.iter_mut() {
            t.res = NO_HINT;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_xoshiro::rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn levels_validate_and_find_bands() {
        let l = Levels::geometric(vec![2.0, 5.0, 9.0], 4.0).unwrap();
        assert_eq!(l.targets(), &[1.0, 0.25, 0.0625, 0.015625]);
        assert_eq!(l.band(0.5), 0);
        assert_eq!(l.band(2.0), 1);
        assert_eq!(l.band(8.9), 2);
        assert_eq!(l.band(100.0), 3);
        assert!(Levels::new(vec![3.0, 2.0], vec![1.0, 0.5, 0.25]).is_err());
        assert!(Levels::new(vec![2.0], vec![0.5, 0.25]).is_err());
        assert!(Levels::new(vec![2.0], vec![1.0, 2.0]).is_err());
        assert!(Levels::geometric(vec![1.0], f64::NAN).is_err());
        assert!(TracerConfig::new(0, Levels::none(), 10, None).is_err());
        assert!(TracerConfig::new(10, Levels::none(), 5, None).is_err());
        assert!(TracerConfig::new(10, Levels::none(), 50, Some(-1.0)).is_err());
    }

    /// Splitting and merging conserve the total weight exactly (to rounding)
    /// and put every tracer into its band's weight window.
    #[test]
    fn split_and_merge_conserve_weight() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let levels = Levels::geometric(vec![1.0, 4.0, 9.0], 3.0).unwrap();
        let cfg = TracerConfig::new(200, levels, 100_000, None).unwrap();
        let seeds: Vec<[f64; 3]> = (0..200).map(|i| [0.02 * i as f64, 0.0, 0.0]).collect();
        let mut t = Tracers::new(cfg, seeds, 1.0);
        for i in 0..t.len() {
            t.check_split(i, 1.0);
        }
        assert!((t.total_weight() - 200.0).abs() < 1e-9);
        // the tracers of band ℓ now carry weight 3^{-ℓ}
        for tr in &t.tr {
            let b = t.cfg.levels.band(norm2(&tr.v));
            assert!((tr.weight / t.cfg.levels.target[b] - 1.0).abs() < 1e-12);
        }
        // move everybody to band 0: all become light and are merged
        for tr in t.tr.iter_mut() {
            tr.v = [0.1, 0.0, 0.0];
            tr.speed = 0.1;
        }
        let before = t.len();
        t.control(1.0, &mut rng);
        assert!(t.len() < before);
        assert!((t.total_weight() - 200.0).abs() < 1e-9);
        assert!(t.tr.iter().all(|tr| tr.weight >= 0.5));
    }

    /// Merging is unbiased: over many random merges of a fixed population,
    /// E[Σ w g(v)] equals its value before, for g(v) = v_x and v_x² (within
    /// four Monte Carlo standard errors).
    #[test]
    fn merging_is_unbiased() {
        let levels = Levels::geometric(vec![1.0, 2.0, 3.0], 4.0).unwrap();
        let cfg = TracerConfig::new(10, levels, 1000, None).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let seeds: Vec<[f64; 3]> = (0..100)
            .map(|i| [((i * 37) % 100) as f64 * 0.02, 0.0, 0.0])
            .collect();
        let mut base = Tracers::new(cfg, seeds, 1.0);
        for (i, tr) in base.tr.iter_mut().enumerate() {
            tr.weight = 0.01 + 0.001 * (i % 7) as f64;
        }
        let moments = |t: &Tracers<3>| -> (f64, f64) {
            t.tr.iter().fold((0.0, 0.0), |(a, b), tr| {
                (a + tr.weight * tr.v[0], b + tr.weight * tr.v[0] * tr.v[0])
            })
        };
        let (a0, b0) = moments(&base);
        let n = 4000;
        let (mut sa, mut sa2, mut sb, mut sb2) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..n {
            let mut t = base.clone();
            // no renormalisation: the roots' total differs from this population's
            t.merge_light(1.0, &mut rng);
            assert!(t.len() < base.len());
            let (a, b) = moments(&t);
            sa += a;
            sa2 += a * a;
            sb += b;
            sb2 += b * b;
        }
        let nf = n as f64;
        for (s1, s2, exact) in [(sa, sa2, a0), (sb, sb2, b0)] {
            let mean = s1 / nf;
            let se = ((s2 / nf - mean * mean) / nf).sqrt();
            assert!((mean - exact).abs() < 4.0 * se, "{mean} ± {se} vs {exact}");
        }
    }

    /// The isotropic means of |v − u| behind the implicit capture, against
    /// numerical quadrature over the angle: d = 3, |u| + |v|²/(3|u|) for
    /// |u| ≥ |v|; d = 2, the series of ₂F₁(−½, −½; 1; t²) for t = |v|/|u| ≤ ½.
    #[test]
    fn isotropic_mean_relative_speed() {
        let quad = |f: &dyn Fn(f64) -> f64, a: f64, b: f64| -> f64 {
            let n = 20_000;
            let h = (b - a) / n as f64;
            (0..n).map(|k| f(a + (k as f64 + 0.5) * h)).sum::<f64>() * h
        };
        for &(u, v) in &[(3.0, 1.0), (5.0, 2.4), (2.0, 0.1)] {
            let d3 = 0.5
                * quad(
                    &|mu: f64| (u * u + v * v - 2.0 * u * v * mu).sqrt(),
                    -1.0,
                    1.0,
                );
            assert!((d3 - (u + v * v / (3.0 * u))).abs() < 1e-6 * u);
            let d2 = quad(
                &|th: f64| (u * u + v * v - 2.0 * u * v * th.cos()).sqrt(),
                0.0,
                std::f64::consts::PI,
            ) / std::f64::consts::PI;
            let a = disk_coefficients();
            let t2 = (v / u) * (v / u);
            let series: f64 = a
                .iter()
                .enumerate()
                .map(|(n, c)| c * t2.powi(n as i32))
                .sum();
            assert!((d2 - u * series).abs() < 1e-6 * u, "{d2} vs {}", u * series);
        }
        // the reservoir's far sum is the same series over its members
        let res = Reservoir::new(vec![(3.0, 0.5), (5.0, 0.25), (1.5, 0.25)], 1.0);
        let x = 1.2;
        let direct: f64 = [(3.0, 0.5), (5.0, 0.25)]
            .iter()
            .map(|&(c, w): &(f64, f64)| {
                let t2 = (x / c) * (x / c);
                w * c
                    * disk_coefficients()
                        .iter()
                        .enumerate()
                        .map(|(n, a)| a * t2.powi(n as i32))
                        .sum::<f64>()
            })
            .sum();
        assert!((res.disk_mean_far(x, NO_HINT).0 - direct).abs() < 1e-12);
    }

    /// The reservoir's index grid, and the walk from a hint, find exactly
    /// what a binary search finds.
    #[test]
    fn reservoir_grid_matches_binary_search() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
        let members: Vec<(f64, f64)> = (0..500)
            .map(|_| (2.0 + 10.0 * rng.random::<f64>().powi(3), 1.0))
            .collect();
        let res = Reservoir::new(members, 500.0);
        let mut hint = NO_HINT;
        for k in 0..20_000 {
            let x = 14.0 * k as f64 / 20_000.0;
            let exact = res.members.partition_point(|m| m.0 <= x);
            assert_eq!(res.first_above(x), exact, "x = {x}");
            assert_eq!(res.first_above_from(x, hint), exact, "x = {x}");
            // hints from a neighbour below, above, far away and out of range
            for h in [exact.saturating_sub(3), exact + 2, 0, 500, 10_000] {
                assert_eq!(
                    res.first_above_from(x, h as u32),
                    exact,
                    "x = {x}, hint {h}"
                );
            }
            hint = exact as u32;
        }
    }
}
