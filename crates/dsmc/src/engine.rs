//! The DSMC engine: an exact sequential jump chain with a true majorant.

use crate::at_most;
use crate::config::{Clock, Config, Drive, Init, Kernel};
use crate::levels::{LevelState, SpeedLevels};
use crate::majorant::{prefetch, Candidate, Majorant, Selector};
use crate::observe::{Moments, Observer, Sample, Snapshot};
use crate::tracers::{Bath, Levels, Rescaling, TracerConfig, TracerState, Tracers};
use granular_kinetics::memory::{self, HugeVec};
use granular_kinetics::sampling::{hard_sphere_impulse, maxwellian, uniform_cube, unit_vector};
use granular_kinetics::vector::{norm2, sub};
use granular_kinetics::{
    apply_impulse, collide, theory, ConstantRestitution, ParameterError, Restitution,
};
use rand::RngExt;
use rand_distr::StandardNormal;
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// "Never" for event times: finite, so that engine states serialise to JSON.
const NEVER: f64 = f64::MAX;

/// Look-ahead of the candidates' prefetch.
const AHEAD: usize = 16;

/// Velocity arrays above this size are thinned in two stages with speed
/// levels, and prefetched only for candidates whose first stage passes
/// (see [`Simulation::two_stage`]).
const LEVEL_BYTES: usize = 8 << 20;

/// How a stretch of the hard-sphere chain ended.
enum Exit {
    /// The chain ended (true: at the time limit).
    Done(bool),
    /// ⟨|w|²⟩/d left [1/4, 4]: rescale.
    Rescale,
    /// A speed's level exceeded a byte: set the levels anew.
    Overflow,
}

/// 2^e exactly (|e| ≤ 1022: from the exponent bits; else `powi`).
#[inline(always)]
fn pow2(e: i32) -> f64 {
    if (-1022..=1023).contains(&e) {
        f64::from_bits(((1023 + e) as u64) << 52)
    } else {
        2f64.powi(e)
    }
}

/// The per-candidate increments (dt, ds) of the reported and the reduced
/// time at candidate rate 1/`inv_rate` in stored units (w), with
/// `c = (√(m/(N d T_s)), √(m/(N d)))` (`Simulation::increment_factors`):
/// dt = unit/Λ_w and ds = √T_w dt_w. The unit of physical time is 2^−exp2
/// (Λ_phys = Λ_w 2^exp2); the scaled drive reports the time of a gas held
/// at T_s (hard spheres: rates ∝ √T, so the unit is √(T_w/T_s),
/// independent of exp2).
#[inline(always)]
fn incr(
    sum_w2: f64,
    inv_rate: f64,
    c: (f64, f64),
    drive: Drive,
    kernel: Kernel,
    exp2: i32,
) -> (f64, f64) {
    let r = sum_w2.sqrt();
    let unit = match (drive, kernel) {
        (Drive::Scaled, Kernel::HardSphere) => r * c.0,
        _ => pow2(-exp2),
    };
    (unit * inv_rate, r * c.1 * inv_rate)
}

/// The energy dissipated per particle by a collision with loss `de_w`
/// (stored units, per mass), with `factor` of `Simulation::energy_factor`.
#[inline(always)]
fn dissipated(de_w: f64, scaled: bool, factor: f64, sum_w2: f64) -> f64 {
    if scaled {
        de_w * factor / sum_w2
    } else {
        de_w * factor
    }
}

/// The axis along which sample points and stopping points are given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Axis {
    /// Time (see [`Sample::time`]).
    Time,
    /// Collisions per particle τ.
    CollisionsPerParticle,
}

/// The random stream of replica `replica` of a run with master seed `seed`:
/// Xoshiro256++ seeded by SplitMix64 from `seed`, then advanced by
/// `replica` jumps of 2¹²⁸ steps, so streams never overlap.
pub fn replica_rng(seed: u64, replica: usize) -> Xoshiro256PlusPlus {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    for _ in 0..replica {
        rng.jump();
    }
    rng
}

/// Serializable engine state (for checkpoints): restoring it continues the
/// run bit for bit.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EngineState<const D: usize> {
    /// Stored velocities (particles keep their index).
    #[serde(with = "serde_vec_array")]
    pub velocities: Vec<[f64; D]>,
    /// Physical velocity = stored · 2^exp2.
    pub exp2: i32,
    /// The majorant (speed bounds).
    pub majorant: Majorant,
    /// The candidate selector (its stream and look-ahead ring).
    pub selector: Selector,
    /// The speed levels' state (hard spheres with the two-stage thinning).
    #[serde(default)]
    pub levels: Option<LevelState>,
    /// The engine stream: collision geometry, Poisson waiting times, kicks.
    pub rng: Xoshiro256PlusPlus,
    /// Counters and clocks.
    pub clocks: Clocks,
    /// The tracers, if attached (absent in states of runs without them).
    #[serde(default)]
    pub tracers: Option<TracerState>,
    /// The running Σ|w|² (with its rounding history), so that a state taken
    /// anywhere resumes bit for bit; absent: recomputed from the velocities
    /// (exact at observation points, where the engine recomputes it).
    #[serde(default)]
    pub sum_w2: Option<f64>,
}

/// Counters and clocks of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Clocks {
    /// Physical time (see [`Sample::time`]).
    pub time: f64,
    /// Reduced time s = ∫√T dt.
    pub reduced_time: f64,
    /// Accepted collisions.
    pub collisions: u64,
    /// Candidate pairs.
    pub candidates: u64,
    /// Accepted candidates whose relative speed exceeded the majorant (a
    /// violation of the exactness; never expected).
    #[serde(default)]
    pub majorant_violations: u64,
    /// Energy dissipated per particle (see [`Sample::energy_dissipated`]).
    pub energy_dissipated: f64,
    /// Energy injected per particle.
    pub energy_injected: f64,
    /// Time of the next white-noise kick round.
    pub next_kick: f64,
    /// Time of the last white-noise kick round.
    pub last_kick: f64,
    /// Mean clock: waiting-time units (of 1/Λ) left for the next candidate
    /// (1 after every candidate; less after a kick interrupted the wait, so
    /// that the integrated candidate rate is kept exactly across kicks).
    pub pending: f64,
    /// Mean clock: the units that would be left if the run were
    /// interrupted at the last time limit (used by a kick).
    pub remaining_at_limit: f64,
}

impl Clocks {
    /// Mean clock: moves the clocks to the k-th candidate after the last
    /// event (at `t_c`, `s_c`), where an event happens now.
    #[inline(always)]
    fn commit(&mut self, t_c: f64, s_c: f64, k: u64, dt_unit: f64, ds_unit: f64) {
        let units = self.pending + (k - 1) as f64;
        self.time = t_c + units * dt_unit;
        self.reduced_time = s_c + units * ds_unit;
        self.candidates += k;
        self.pending = 1.0;
    }
}

mod serde_vec_array {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    pub fn serialize<S: Serializer, const D: usize>(
        v: &[[f64; D]],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        let flat: Vec<f64> = v.iter().flat_map(|x| x.iter().copied()).collect();
        flat.serialize(s)
    }
    pub fn deserialize<'de, De: Deserializer<'de>, const D: usize>(
        d: De,
    ) -> Result<Vec<[f64; D]>, De::Error> {
        let flat = Vec::<f64>::deserialize(d)?;
        if flat.len() % D != 0 {
            return Err(serde::de::Error::custom(
                "velocity array length not a multiple of d",
            ));
        }
        Ok(flat
            .chunks_exact(D)
            .map(|c| {
                let mut a = [0.0; D];
                a.copy_from_slice(c);
                a
            })
            .collect())
    }
}

/// One DSMC replica in `D` dimensions with restitution model `R`.
///
/// See the crate documentation for the algorithm and why it is exact.
#[derive(Debug, Clone)]
pub struct Simulation<const D: usize, R: Restitution = ConstantRestitution> {
    cfg: Config,
    restitution: R,
    w: HugeVec<[f64; D]>,
    exp2: i32,
    majorant: Majorant,
    /// The speed levels: hard spheres whose velocities exceed a cache
    /// ([`Simulation::two_stage`]; see [`crate::levels`]).
    levels: Option<SpeedLevels>,
    selector: Selector,
    rng: Xoshiro256PlusPlus,
    sum_w2: f64,
    clocks: Clocks,
    /// The temperature held by the scaled drive (the initial temperature).
    t_hold: f64,
    /// Weighted test particles run in the same jump chain (see [`crate::tracers`]).
    tracers: Option<Tracers<D>>,
}

impl<const D: usize> Simulation<D, ConstantRestitution> {
    /// A new replica with the configuration's constant restitution.
    pub fn new(cfg: &Config, replica: usize) -> Result<Self, ParameterError> {
        Self::with_restitution(cfg, cfg.restitution, replica)
    }
}

impl<const D: usize, R: Restitution> Simulation<D, R> {
    /// A new replica with an explicit restitution model (the configuration's
    /// `restitution` is then only metadata).
    pub fn with_restitution(
        cfg: &Config,
        restitution: R,
        replica: usize,
    ) -> Result<Self, ParameterError> {
        if cfg.dim() != D {
            return Err(ParameterError::Inconsistent(format!(
                "configuration has dim = {} but the engine was built for d = {D}",
                cfg.dim()
            )));
        }
        let mut rng = replica_rng(cfg.seed, replica);
        let n = cfg.particles;
        let m = cfg.gas.mass();
        let mut w: HugeVec<[f64; D]> = memory::collect(
            n,
            (0..n).map(|_| match cfg.init {
                Init::Maxwell { temperature } => maxwellian(temperature, m, &mut rng),
                Init::Uniform { v0 } => uniform_cube(v0, &mut rng),
            }),
        );
        // zero total momentum
        let mut mean = [0.0; D];
        for v in w.iter() {
            for k in 0..D {
                mean[k] += v[k];
            }
        }
        for x in mean.iter_mut() {
            *x /= n as f64;
        }
        for v in w.iter_mut() {
            for k in 0..D {
                v[k] -= mean[k];
            }
        }
        // choose the power-of-two scale so that ⟨w²⟩/d ≈ 1
        let s2: f64 = w.iter().map(norm2).sum::<f64>() / (n * D) as f64;
        if !(s2 > 0.0 && s2.is_finite()) {
            return Err(ParameterError::Inconsistent(
                "initial velocities have zero or non-finite temperature".into(),
            ));
        }
        let exp2 = (0.5 * s2.log2()).round() as i32;
        let f = 2f64.powi(-exp2);
        for v in w.iter_mut() {
            for x in v.iter_mut() {
                *x *= f;
            }
        }
        let majorant = Majorant::of(&w);
        let selector = Selector::new(&rng, n);
        let levels = Self::two_stage(cfg).then(|| SpeedLevels::new(&w));
        let sum_w2 = w.iter().map(norm2).sum();
        let mut sim = Self {
            cfg: *cfg,
            restitution,
            w,
            exp2,
            majorant,
            levels,
            selector,
            rng,
            sum_w2,
            clocks: Clocks {
                pending: 1.0,
                ..Clocks::default()
            },
            t_hold: 0.0,
            tracers: None,
        };
        sim.t_hold = sim.physical_temperature();
        sim.clocks.next_kick = sim.kick_interval_time();
        Ok(sim)
    }

    /// Restores a replica from a checkpointed state.
    pub fn from_state(
        cfg: &Config,
        restitution: R,
        state: EngineState<D>,
        t_hold: f64,
    ) -> Result<Self, ParameterError> {
        if state.velocities.len() != cfg.particles {
            return Err(ParameterError::Inconsistent(
                "checkpoint particle count differs from its configuration".into(),
            ));
        }
        let w = memory::collect(state.velocities.len(), state.velocities);
        // the Maxwell chain never consults the speed bound (its rate is
        // constant), so it does not keep it up to date between rescalings:
        // only hard-sphere states must hold a true majorant, and levels
        // for the two-stage thinning
        let hard_sphere = Self::hard_sphere_kernel(cfg);
        let two = Self::two_stage(cfg);
        let levels = match (two, state.levels) {
            (true, Some(st)) => SpeedLevels::restore(st, &w),
            _ => None,
        };
        state.majorant.check_restored(&w, hard_sphere)?;
        // the clocks: the time starts at 0 and only grows (from −9.2·10¹⁸
        // the chain ran for ever towards its first point), and the mean
        // clock's pending units are a fraction of one wait (−10³⁰⁸ moved
        // the time backwards for ever): both found by the long fuzz
        let c = &state.clocks;
        for (name, v, ok) in [
            ("checkpoint clocks.time", c.time, c.time >= 0.0),
            (
                "checkpoint clocks.reduced_time",
                c.reduced_time,
                c.reduced_time >= 0.0,
            ),
            (
                "checkpoint clocks.last_kick",
                c.last_kick,
                (0.0..=c.time).contains(&c.last_kick),
            ),
            // (to rounding: the Maxwell chain computes them as e·(1 − x))
            (
                "checkpoint clocks.pending",
                c.pending,
                (-1e-9..=1.0 + 1e-9).contains(&c.pending),
            ),
            (
                "checkpoint clocks.remaining_at_limit",
                c.remaining_at_limit,
                c.remaining_at_limit >= -1e-9
                    && (cfg.clock == Clock::Poisson || c.remaining_at_limit <= 1.0 + 1e-9),
            ),
        ] {
            if !(ok && v.is_finite()) {
                return Err(ParameterError::out_of_range(
                    name,
                    v,
                    "finite, ≥ 0 (time, reduced time), ≤ the time (last kick), a fraction of \
                     one wait (pending units)",
                ));
            }
        }
        if let Some(l) = levels.as_ref() {
            // MΔ, the bound of the two-stage thinning: Δ is set (to a power
            // of two ≤ 2·1.25/255 of the largest speed) when the speeds are
            // at most √max(4·N·d, Σ|w|²) (see `Majorant::check_restored`),
            // and M ≤ 256: MΔ ≤ 2.52 times that. Looser is a stall, not a bias.
            let nd = (w.len() * D) as f64;
            let e: f64 = w.iter().map(norm2).sum();
            let limit = 2.6 * (crate::majorant::LOOSEST_SQ * nd.max(e)).sqrt();
            if !at_most(l.bound(), limit) {
                return Err(ParameterError::out_of_range(
                    "checkpoint levels (M·2^delta_exp)",
                    l.bound(),
                    format!("at most {limit} for these velocities"),
                ));
            }
        }
        if two != levels.is_some() {
            return Err(ParameterError::Inconsistent(
                "checkpoint state is inconsistent: its speed levels (levels) do not fit the \
                 velocities or the kernel"
                    .into(),
            ));
        }
        if !state.selector.fits(w.len()) {
            return Err(ParameterError::Inconsistent(format!(
                "checkpoint state is inconsistent: its candidate selector (selector: ring, \
                 positions, lanes) does not fit {} particles",
                w.len()
            )));
        }
        let exact_w2: f64 = w.iter().map(norm2).sum();
        let sum_w2 = state
            .sum_w2
            .filter(|s| s.is_finite() && *s > 0.0)
            .unwrap_or(exact_w2);
        // the running Σ|w|² drifts from the exact sum by rounding only (one
        // subtraction per collision since the last recomputation, which
        // every sample, rescaling and kick does): ~10⁻¹⁶ per collision
        if !at_most((sum_w2 - exact_w2).abs(), 1e-5 * exact_w2) {
            return Err(ParameterError::out_of_range(
                "checkpoint sum_w2",
                sum_w2,
                format!("Σ|w|² of the velocities, {exact_w2}, to a relative 10⁻⁵"),
            ));
        }
        let tracers = match state.tracers {
            Some(s) => {
                let stored_total = s.reservoir_total.is_some();
                let t = Tracers::from_state(s)?;
                // (v_th² as the run computes it: `Simulation::vth2`)
                let vth2 = 2.0 * sum_w2 / (w.len() * D) as f64;
                t.check_restored(vth2, hard_sphere, stored_total)?;
                Some(t)
            }
            None => None,
        };
        Ok(Self {
            cfg: *cfg,
            restitution,
            w,
            exp2: state.exp2,
            majorant: state.majorant,
            levels,
            selector: state.selector,
            rng: state.rng,
            sum_w2,
            clocks: state.clocks,
            t_hold,
            tracers,
        })
    }

    /// The serializable state (see [`EngineState`]): complete, running sums
    /// included, so that restoring it continues the run bit for bit from any
    /// point between two `run`/`advance` calls.
    pub fn state(&self) -> EngineState<D> {
        EngineState {
            velocities: self.w.to_vec(),
            exp2: self.exp2,
            majorant: self.majorant,
            selector: self.selector.clone(),
            levels: self.levels.as_ref().map(SpeedLevels::state),
            rng: self.rng.clone(),
            clocks: self.clocks,
            tracers: self.tracers.as_ref().map(Tracers::state),
            sum_w2: Some(self.sum_w2),
        }
    }

    /// Attaches `cfg.roots` tracers (see [`crate::tracers`]), seeded with the
    /// velocities of distinct bulk particles drawn uniformly with the
    /// engine's stream, weight 1 each. From now on bulk and tracers run in
    /// one jump chain, and every observation point of [`Simulation::run`]
    /// is a population-control point. Only the steady states (scaled HCS,
    /// white noise) take tracers; `roots` must not exceed N.
    pub fn attach_tracers(&mut self, cfg: TracerConfig) -> Result<(), ParameterError> {
        if matches!(self.cfg.drive, Drive::Free) {
            return Err(ParameterError::Inconsistent(
                "tracers need a steady state (scaled HCS or white noise), not free cooling".into(),
            ));
        }
        if self.tracers.is_some() {
            return Err(ParameterError::Inconsistent(
                "tracers are already attached".into(),
            ));
        }
        if cfg.roots > self.w.len() {
            return Err(ParameterError::out_of_range(
                "tracers",
                cfg.roots,
                format!("at most the number of particles ({})", self.w.len()),
            ));
        }
        let idx = rand::seq::index::sample(&mut self.rng, self.w.len(), cfg.roots);
        let seeds = idx.iter().map(|i| self.w[i]).collect();
        self.tracers = Some(Tracers::new(cfg, seeds, self.vth2()));
        Ok(())
    }

    /// The tracers, if attached.
    pub fn tracers(&self) -> Option<&Tracers<D>> {
        self.tracers.as_ref()
    }

    /// Replaces the tracers' splitting levels (e.g. after a pilot stage);
    /// the weights then move to the new targets by splits and merges.
    pub fn set_tracer_levels(&mut self, levels: Levels) -> Result<(), ParameterError> {
        match self.tracers.as_mut() {
            Some(t) => {
                t.set_levels(levels);
                Ok(())
            }
            None => Err(ParameterError::Inconsistent(
                "no tracers are attached".into(),
            )),
        }
    }

    /// The bath's squared thermal speed v_th² = 2⟨|w|²⟩/d in stored units
    /// (mass-free: z = |w|²/v_th²).
    #[inline]
    fn vth2(&self) -> f64 {
        2.0 * self.sum_w2 / (self.w.len() * D) as f64
    }

    /// The temperature held by the scaled drive.
    pub fn held_temperature(&self) -> f64 {
        self.t_hold
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// Counters and clocks.
    pub fn clocks(&self) -> &Clocks {
        &self.clocks
    }

    /// Bytes of heap memory held per particle (the velocity array, and the
    /// speed levels of the two-stage thinning; the majorant and the selector
    /// use O(1) memory).
    pub fn bytes_per_particle(&self) -> f64 {
        let levels = self.levels.as_ref().map_or(0, |l| l.bytes().len());
        (self.w.capacity() * std::mem::size_of::<[f64; D]>() + levels) as f64 / self.w.len() as f64
    }

    /// Physical energy per stored w² unit: 4^exp2 (exact).
    #[inline(always)]
    fn energy_unit(&self) -> f64 {
        pow2(2 * self.exp2)
    }

    /// T of the unscaled gas, from the tracked Σ|w|² (O(1)).
    #[inline]
    fn physical_temperature(&self) -> f64 {
        self.cfg.gas.mass() * self.sum_w2 / (self.w.len() * D) as f64 * self.energy_unit()
    }

    /// Mean free time at the current temperature (1/ω0), for the kick schedule.
    fn kick_interval_time(&self) -> f64 {
        match self.cfg.drive {
            Drive::WhiteNoise { kick_interval, .. } => {
                let omega = match self.cfg.kernel {
                    Kernel::HardSphere => {
                        theory::omega0(&self.cfg.gas, self.physical_temperature())
                    }
                    Kernel::Maxwell { frequency } => frequency,
                };
                self.clocks.time + kick_interval / omega
            }
            _ => NEVER,
        }
    }

    /// Collisions per particle so far.
    pub fn collisions_per_particle(&self) -> f64 {
        2.0 * self.clocks.collisions as f64 / self.w.len() as f64
    }

    /// Runs, observing at each of `points` (ascending, along `axis`), and
    /// stops at the last one. A point at or before the current position is
    /// observed immediately (at the current state).
    pub fn run<O: Observer<D>>(&mut self, axis: Axis, points: &[f64], observer: &mut O) {
        for &p in points {
            self.advance(axis, p);
            self.observe_here(axis, p, observer);
        }
    }

    /// [`Simulation::run`] with at most `max_collisions` collisions more:
    /// observes the points of `points` it reaches and returns how many it
    /// observed; if that is fewer than `points.len()` it stopped right after
    /// its last allowed collision, between two points. Calling it again with
    /// the points not yet observed continues bit for bit as if it had not
    /// stopped (the chain stops after a collision exactly as it does on the
    /// collisions axis), so a run's result does not depend on the bound.
    pub fn run_at_most<O: Observer<D>>(
        &mut self,
        axis: Axis,
        points: &[f64],
        observer: &mut O,
        max_collisions: u64,
    ) -> usize {
        let cap = self.clocks.collisions.saturating_add(max_collisions);
        for (k, &p) in points.iter().enumerate() {
            if !self.advance_capped(axis, p, cap) {
                return k;
            }
            self.observe_here(axis, p, observer);
        }
        points.len()
    }

    /// Observes point `p` of `axis`, reached (then, with tracers, their
    /// population control).
    fn observe_here<O: Observer<D>>(&mut self, axis: Axis, p: f64, observer: &mut O) {
        let time = match axis {
            Axis::Time => p.max(self.clocks.time),
            Axis::CollisionsPerParticle => self.clocks.time,
        };
        let (sample, view) = self.sample(time);
        observer.observe(&sample, &view.snapshot(&self.w, self.tracers.as_ref()));
        if let Some(mut t) = self.tracers.take() {
            t.control(self.vth2(), &mut self.rng);
            self.tracers = Some(t);
        }
    }

    /// Advances the run to position `until` on `axis` without observing.
    ///
    /// On the time axis the state reached is the state at time `until` (the
    /// state is constant between candidates; the next candidate lies beyond).
    pub fn advance(&mut self, axis: Axis, until: f64) {
        self.advance_capped(axis, until, u64::MAX);
    }

    /// [`Simulation::advance`], stopping once the run has had `cap`
    /// collisions in all (right after that collision): true if it reached
    /// `until`, false if it stopped at the cap before.
    fn advance_capped(&mut self, axis: Axis, until: f64, cap: u64) -> bool {
        let n = self.w.len() as f64;
        loop {
            let (t_limit, c_limit) = match axis {
                Axis::Time => {
                    if self.clocks.time >= until {
                        return true;
                    }
                    (until.min(self.clocks.next_kick), cap)
                }
                Axis::CollisionsPerParticle => {
                    let c = (until * n / 2.0).ceil().max(0.0) as u64;
                    if self.clocks.collisions >= c {
                        return true;
                    }
                    (self.clocks.next_kick, c.min(cap))
                }
            };
            if self.clocks.collisions >= cap {
                return false;
            }
            let hit_time = match self.cfg.kernel {
                Kernel::HardSphere => self.hard_sphere_chain(t_limit, c_limit),
                Kernel::Maxwell { frequency } => self.maxwell_chain(frequency, t_limit, c_limit),
            };
            if hit_time {
                if self.clocks.next_kick <= t_limit {
                    // The state changes at the kick. Poisson clock: the
                    // pending candidate is void (memoryless). Mean clock: the
                    // part of the waiting time not yet elapsed carries over,
                    // measured in units of the new rate.
                    self.clocks.time = self.clocks.next_kick;
                    if self.cfg.clock == Clock::Mean {
                        self.clocks.pending = self.clocks.remaining_at_limit;
                    }
                    self.kick();
                } else {
                    // reached `until` (time axis). The mean clock keeps the
                    // time of the last candidate, so the pending candidate is
                    // recomputed identically next time; the Poisson clock is
                    // memoryless and restarts at `until`.
                    if self.cfg.clock == Clock::Poisson {
                        self.clocks.time = until;
                    }
                    return true;
                }
            }
        }
    }

    /// Computes a sample at the current state (O(N)), refreshing all
    /// derived sums so that a checkpoint taken here resumes bit for bit.
    fn sample(&mut self, time: f64) -> (Sample, SnapshotView<D>) {
        self.resync();
        let n = self.w.len() as f64;
        let mut mean = [0.0; D];
        for v in self.w.iter() {
            for k in 0..D {
                mean[k] += v[k];
            }
        }
        for x in mean.iter_mut() {
            *x /= n;
        }
        let (mut s2, mut s4, mut s6) = (0.0, 0.0, 0.0);
        for v in self.w.iter() {
            let mut c2 = 0.0;
            for k in 0..D {
                let x = v[k] - mean[k];
                c2 += x * x;
            }
            s2 += c2;
            s4 += c2 * c2;
            s6 += c2 * c2 * c2;
        }
        let (m2w, m4w, m6w) = (s2 / n, s4 / n, s6 / n);
        let m = self.cfg.gas.mass();
        // in logs: the unscaled T of a long scaled run is far below f64's range
        let t_w = m * m2w / D as f64;
        let ln_t = t_w.ln() + 2.0 * self.exp2 as f64 * std::f64::consts::LN_2;
        let t_unscaled = t_w * 4f64.powi(self.exp2);
        let (temperature, vscale) = match self.cfg.drive {
            Drive::Scaled => (self.t_hold, (self.t_hold / t_w).sqrt()),
            _ => (t_unscaled, 2f64.powi(self.exp2)),
        };
        let s2v = vscale * vscale;
        let moments = Moments {
            v2: m2w * s2v,
            v4: m4w * s2v * s2v,
            v6: m6w * s2v * s2v * s2v,
        };
        let sample = Sample {
            time,
            collisions_per_particle: self.collisions_per_particle(),
            collisions: self.clocks.collisions,
            candidates: self.clocks.candidates,
            temperature,
            ln_temperature: ln_t,
            reduced_time: self.clocks.reduced_time,
            moments,
            a2: moments.a2(D),
            a3: moments.a3(D),
            energy_dissipated: self.clocks.energy_dissipated,
            energy_injected: self.clocks.energy_injected,
        };
        let view = SnapshotView {
            scale: vscale,
            mean,
            mean_sq: m2w,
        };
        (sample, view)
    }

    /// Keeps ⟨w²⟩/d in [1/4, 4]: exact power-of-two rescaling, applied to
    /// the tracers `tr` as well. Returns true if it rescaled (the speed
    /// levels must then be set anew: [`Self::regroup`]).
    #[inline]
    fn maybe_rescale(&mut self, tr: &mut Option<Tracers<D>>) -> bool {
        let nd = (self.w.len() * D) as f64;
        if (0.25 * nd..=4.0 * nd).contains(&self.sum_w2) {
            return false;
        }
        let t = self.sum_w2 / nd;
        let e = if t < 0.25 { 1 } else { -1 };
        let f = 2f64.powi(e);
        // Remove the residual mean flow (rounding, ~1e-16 of the speeds)
        // before amplifying: momentum is conserved while T decays, so an
        // unremoved flow would grow like 1/√T relative to the thermal
        // speeds. Collisions depend on relative velocities only (Galilean
        // invariance), so this is exact.
        let n = self.w.len() as f64;
        let mut mean = [0.0; D];
        for v in self.w.iter() {
            for k in 0..D {
                mean[k] += v[k];
            }
        }
        for v in self.w.iter_mut() {
            for k in 0..D {
                v[k] = (v[k] - mean[k] / n) * f;
            }
        }
        self.exp2 -= e;
        self.resum();
        if let Some(t) = tr.as_mut() {
            let shift = mean.map(|x| x / n);
            t.rescale(&Rescaling { shift, factor: f }, self.vth2());
        }
        true
    }

    /// Recomputes Σ|w|² exactly (removes rounding drift; deterministic).
    fn resync(&mut self) {
        self.sum_w2 = self.w.iter().map(norm2).sum();
    }

    /// Recomputes Σ|w|² and the majorant from the velocities.
    fn resum(&mut self) {
        self.sum_w2 = self.w.iter().map(norm2).sum();
        self.majorant = Majorant::of(&self.w);
    }

    /// Sets the speed levels anew, if kept, after all velocities changed.
    fn regroup(&mut self) {
        if let Some(l) = self.levels.as_mut() {
            l.reset(&self.w);
        }
    }

    /// True for the hard-sphere kernel.
    fn hard_sphere_kernel(cfg: &Config) -> bool {
        matches!(cfg.kernel, Kernel::HardSphere)
    }

    /// True if the hard-sphere chain thins in two stages with speed levels
    /// ([`crate::levels`]): once the velocities exceed what a cache holds.
    /// Below, it thins in one stage against the largest relative speed
    /// b1 + b2 of the [`Majorant`] (the same number of candidates; each
    /// loads both velocities, which are in cache, and takes one
    /// unpredictable branch instead of two).
    pub fn two_stage(cfg: &Config) -> bool {
        Self::hard_sphere_kernel(cfg)
            && cfg.particles * std::mem::size_of::<[f64; D]>() > LEVEL_BYTES
    }

    /// The constant factors of [`incr`].
    fn increment_factors(&self) -> (f64, f64) {
        let nd = (self.w.len() * D) as f64;
        let m = self.cfg.gas.mass();
        ((m / (nd * self.t_hold)).sqrt(), (m / nd).sqrt())
    }

    /// The factor of [`dissipated`]: D·T_s for the scaled drive (energy in
    /// units where the temperature is T_s at every collision), else
    /// m·4^exp2/N.
    fn energy_factor(&self) -> f64 {
        match self.cfg.drive {
            Drive::Scaled => D as f64 * self.t_hold,
            _ => self.cfg.gas.mass() * self.energy_unit() / self.w.len() as f64,
        }
    }

    /// Energy bookkeeping for one collision with loss `de_w` (stored units, per mass).
    #[inline]
    fn account(&mut self, de_w: f64) {
        let scaled = matches!(self.cfg.drive, Drive::Scaled);
        self.clocks.energy_dissipated +=
            dissipated(de_w, scaled, self.energy_factor(), self.sum_w2);
        self.sum_w2 -= 2.0 * de_w;
    }

    /// The hard-sphere chain until the next candidate would lie beyond
    /// `t_limit` (returns true) or `c_limit` collisions (returns false).
    ///
    /// Candidates are uniform ordered pairs (i, j) (from the look-ahead
    /// [`Selector`]), thinned against the [`Majorant`]'s G = b1 + b2 ≥ |g_ij|
    /// (candidate rate Λ = λ G N(N−1)/2), or in two stages by the
    /// [`SpeedLevels`] ([`Simulation::two_stage`]): i passes with
    /// probability (q_i + 1)/M, then the pair with probability
    /// |g_ij|/(S_i + S_j) (Λ = λ N(N−1) MΔ, see [`crate::levels`]). With
    /// tracers attached, their candidates (rate λ'·M·B, see
    /// [`crate::tracers`]) are superposed: each candidate is a bulk one with
    /// probability Λ/(Λ + Λ_t).
    fn hard_sphere_chain(&mut self, t_limit: f64, c_limit: u64) -> bool {
        let mut tr = self.tracers.take();
        let mut lv = self.levels.take();
        let hit = loop {
            match self.hard_sphere_run(lv.as_mut(), &mut tr, t_limit, c_limit) {
                Exit::Done(hit) => break hit,
                Exit::Rescale => {
                    // ⟨|w|²⟩/d left [1/4, 4]: rescale, new levels, go on
                    self.maybe_rescale(&mut tr);
                    if let Some(l) = lv.as_mut() {
                        l.reset(&self.w);
                    }
                }
                Exit::Overflow => {
                    if let Some(l) = lv.as_mut() {
                        l.reset(&self.w);
                    }
                }
            }
        };
        self.levels = lv;
        self.tracers = tr;
        hit
    }

    /// [`Self::hard_sphere_chain`] until it ends or a collision needs work
    /// that changes every particle (see [`Exit`]).
    fn hard_sphere_run(
        &mut self,
        lv: Option<&mut SpeedLevels>,
        tr: &mut Option<Tracers<D>>,
        t_limit: f64,
        c_limit: u64,
    ) -> Exit {
        let n = self.w.len();
        // λ' = nχσ^{d−1}β1 per unit relative speed and unit partner mass;
        // the pair rate is λ|g| with λ = λ'/(N − 1), so Λ = λ' N MΔ
        let lam = self.cfg.gas.rate_prefactor() * theory::beta1(D);
        let every = (n as u64 / 2).max(1);
        let mut hs = HardSphere {
            lam,
            pref: lam * n as f64,
            pref_pairs: lam * n as f64 / 2.0,
            factors: self.increment_factors(),
            scaled: matches!(self.cfg.drive, Drive::Scaled),
            e_factor: self.energy_factor(),
            nd: (n * D) as f64,
            every,
            // M and the tracers' top speed bound are recomputed every N/2
            // collisions (counted from the start of the run)
            tighten_at: (self.clocks.collisions / every + 1) * every,
            cfg: &self.cfg,
            restitution: &self.restitution,
            w: &mut self.w,
            exp2: self.exp2,
            majorant: &mut self.majorant,
            sel: &mut self.selector,
            rng: &mut self.rng,
            sum_w2: &mut self.sum_w2,
            clocks: &mut self.clocks,
            lv,
            tr,
            t_limit,
            rate: Rates::default(),
            t_c: 0.0,
            s_c: 0.0,
            k: 0,
            k_max: 0,
            bath: None,
        };
        hs.rates();
        hs.restart(hs.clocks.pending);
        if hs.lv.is_some() {
            hs.run::<true>(c_limit)
        } else {
            hs.run::<false>(c_limit)
        }
    }

    /// Number of candidates of the mean clock that fit before `t_limit`:
    /// the largest k with t_c + (p + k − 1)·dt ≤ t_limit.
    #[inline]
    fn allowed(t_c: f64, t_limit: f64, dt: f64, p: f64) -> u64 {
        if t_limit >= NEVER {
            return u64::MAX;
        }
        let x = ((t_limit - t_c) / dt - p + 1.0).floor();
        if x <= 0.0 {
            0
        } else if x >= u64::MAX as f64 {
            u64::MAX
        } else {
            x as u64
        }
    }

    /// The Maxwell-model chain: every pair at the same rate, σ̂ uniform;
    /// tracers (if attached) at rate ω each (see [`crate::tracers`]).
    fn maxwell_chain(&mut self, omega: f64, t_limit: f64, c_limit: u64) -> bool {
        let mut tr = self.tracers.take();
        let n = self.w.len();
        let bulk_rate = n as f64 * omega / 2.0;
        let mut rate = bulk_rate + tr.as_ref().map_or(0.0, |t| omega * t.maxwell_rate());
        let mut hit = false;
        while self.clocks.collisions < c_limit {
            let e = match self.cfg.clock {
                Clock::Mean => self.clocks.pending,
                Clock::Poisson => {
                    let u: f64 = self.rng.random();
                    -(1.0 - u).ln()
                }
            };
            let dt = e / rate;
            if self.clocks.time + dt > t_limit {
                self.clocks.remaining_at_limit = e * (1.0 - (t_limit - self.clocks.time) / dt);
                hit = true;
                break;
            }
            self.clocks.pending = 1.0;
            self.clocks.time += dt;
            self.clocks.reduced_time += dt * self.physical_temperature().sqrt();
            self.clocks.candidates += 1;
            if let Some(t) = tr.as_mut() {
                if self.rng.random::<f64>() * rate >= bulk_rate {
                    let bath = Bath::of(self.vth2());
                    if t.maxwell_candidate(&self.w, bath, &self.restitution, &mut self.rng) {
                        rate = bulk_rate + omega * t.maxwell_rate();
                    }
                    continue;
                }
            }
            self.selector.ensure(AHEAD + 1);
            let c = self.selector.take();
            let h = self.selector.peek(AHEAD - 1);
            prefetch(&self.w, h.i as usize);
            prefetch(&self.w, h.j as usize);
            let (i, j) = (c.i as usize, c.j as usize);
            let nrm: [f64; D] = unit_vector(&mut self.rng);
            let (a, b) = pair_mut(&mut self.w, i, j);
            let out = collide(a, b, &nrm, &self.restitution);
            self.clocks.collisions += 1;
            self.account(out.energy_loss_per_mass);
            self.maybe_rescale(&mut tr);
        }
        self.tracers = tr;
        hit
    }

    /// One round of white-noise kicks on every particle (exact Brownian
    /// increments over the elapsed interval), with the mean kick removed so
    /// that total momentum stays zero; the variance is enlarged by N/(N−1)
    /// so that each particle still receives ξ0²Δt per component. Tracers
    /// receive independent kicks of variance ξ0²Δt(N−2)/(N−1) per component
    /// in the bulk's frame (minus the bulk's mean kick, whose variance
    /// ξ0²Δt/(N−1) makes up the rest), so that their velocity relative to
    /// the bath changes as that of a bulk particle does.
    fn kick(&mut self) {
        let Drive::WhiteNoise { xi0_sq, .. } = self.cfg.drive else {
            self.clocks.next_kick = NEVER;
            return;
        };
        let n = self.w.len();
        let dt = self.clocks.time - self.clocks.last_kick;
        self.clocks.last_kick = self.clocks.time;
        let sd = (xi0_sq * dt * n as f64 / (n as f64 - 1.0)).sqrt() / 2f64.powi(self.exp2);
        let mut mean = [0.0; D];
        // two passes without an extra array: draw and apply, then subtract the mean
        let before = self.sum_w2;
        for v in self.w.iter_mut() {
            for k in 0..D {
                let z: f64 = self.rng.sample(StandardNormal);
                let dv = sd * z;
                v[k] += dv;
                mean[k] += dv;
            }
        }
        for x in mean.iter_mut() {
            *x /= n as f64;
        }
        for v in self.w.iter_mut() {
            for k in 0..D {
                v[k] -= mean[k];
            }
        }
        self.resum();
        let m = self.cfg.gas.mass();
        self.clocks.energy_injected +=
            0.5 * m * (self.sum_w2 - before) * 4f64.powi(self.exp2) / n as f64;
        let mut tr = self.tracers.take();
        if let Some(t) = tr.as_mut() {
            let nf = n as f64;
            let sd_t =
                (xi0_sq * dt * (nf - 2.0).max(0.0) / (nf - 1.0)).sqrt() / 2f64.powi(self.exp2);
            t.kick(sd_t, mean, self.vth2(), &mut self.rng);
        }
        self.maybe_rescale(&mut tr);
        self.tracers = tr;
        self.regroup();
        self.clocks.next_kick = self.kick_interval_time();
    }
}

/// The candidate rate and the per-candidate clock increments (stored units).
#[derive(Debug, Clone, Copy, Default)]
struct Rates {
    /// The bulk's candidate rate λ' N MΔ.
    bulk: f64,
    /// Bulk and tracers.
    total: f64,
    /// 1/total.
    inv: f64,
    /// Reported time and reduced time per candidate.
    dt: f64,
    ds: f64,
}

/// One stretch of the hard-sphere chain: disjoint borrows of the
/// [`Simulation`]'s fields and the loop's constants and clock.
struct HardSphere<'a, const D: usize, R: Restitution> {
    lam: f64,
    /// λ' N: the two-stage candidate rate per unit of MΔ.
    pref: f64,
    /// λ' N/2: the one-stage candidate rate per unit of b1 + b2.
    pref_pairs: f64,
    factors: (f64, f64),
    scaled: bool,
    e_factor: f64,
    nd: f64,
    every: u64,
    tighten_at: u64,
    cfg: &'a Config,
    restitution: &'a R,
    w: &'a mut HugeVec<[f64; D]>,
    exp2: i32,
    majorant: &'a mut Majorant,
    sel: &'a mut Selector,
    rng: &'a mut Xoshiro256PlusPlus,
    sum_w2: &'a mut f64,
    clocks: &'a mut Clocks,
    /// The levels of the two-stage thinning (`None`: one stage).
    lv: Option<&'a mut SpeedLevels>,
    tr: &'a mut Option<Tracers<D>>,
    t_limit: f64,
    rate: Rates,
    /// Mean clock: the k-th next candidate lies at t_c + (p + k − 1)·dt
    /// with t_c the time of the last event and p the pending units; times
    /// are computed from the count at events only (no per-candidate sums).
    t_c: f64,
    s_c: f64,
    k: u64,
    /// The candidates that fit before `t_limit`.
    k_max: u64,
    /// The bath's thermal speed for the tracers (`None`: the bulk's energy
    /// changed since it was computed).
    bath: Option<Bath>,
}

impl<const D: usize, R: Restitution> HardSphere<'_, D, R> {
    /// The rates (after the levels' M, the majorant or the tracers changed).
    #[inline(always)]
    fn rates(&mut self) {
        self.rate.bulk = match self.lv.as_ref() {
            Some(lv) => self.pref * lv.bound(),
            None => self.pref_pairs * self.majorant.bound(),
        };
        self.rate.total = self.rate.bulk
            + self
                .tr
                .as_ref()
                .map_or(0.0, |t| self.lam * t.hs_rate(self.majorant.b1()));
        self.rate.inv = 1.0 / self.rate.total;
    }

    /// The clock after an event (or at the start, with `pending` units of
    /// the next wait left): increments at the current rate and temperature.
    #[inline(always)]
    fn restart(&mut self, pending: f64) {
        (self.rate.dt, self.rate.ds) = incr(
            *self.sum_w2,
            self.rate.inv,
            self.factors,
            self.cfg.drive,
            self.cfg.kernel,
            self.exp2,
        );
        self.t_c = self.clocks.time;
        self.s_c = self.clocks.reduced_time;
        self.k = 0;
        self.k_max = Simulation::<D, R>::allowed(self.t_c, self.t_limit, self.rate.dt, pending);
    }

    /// Mean clock: the next candidate lies beyond `t_limit`. Stops with the
    /// clock at the last candidate executed.
    fn stop_at_limit(&mut self) -> Exit {
        let c = &mut *self.clocks;
        let units = c.pending + self.k as f64;
        // units left of the pending wait at t_limit (for a kick)
        c.remaining_at_limit = (units - (self.t_limit - self.t_c) / self.rate.dt).clamp(0.0, 1.0);
        if self.k > 0 {
            c.time = self.t_c + (units - 1.0) * self.rate.dt;
            c.reduced_time = self.s_c + (units - 1.0) * self.rate.ds;
            c.pending = 1.0;
            c.candidates += self.k;
        }
        Exit::Done(true)
    }

    /// The acceptance test of candidate `c`: with the levels (`TWO`), the
    /// second stage of a candidate whose first passed, probability
    /// |g_ij|/(S_i + S_j); else the one stage, |g_ij|/(b1 + b2). Then the
    /// collision (see [`Self::collide`]).
    #[inline(always)]
    fn accept<const TWO: bool>(&mut self, c: &Candidate) -> Option<Exit> {
        let (i, j) = (c.i as usize, c.j as usize);
        let (wi, wj) = (self.w[i], self.w[j]);
        let g = sub(&wi, &wj);
        let g2 = norm2(&g);
        let bound = match self.lv.as_ref() {
            Some(lv) if TWO => {
                let q = lv.bytes();
                (q[i] as u32 + q[j] as u32 + 2) as f64 * lv.delta()
            }
            _ => self.majorant.bound(),
        };
        let x = c.u * bound;
        if x * x >= g2 {
            return None;
        }
        Some(self.collide::<TWO>(i, j, &g, g2, bound, wi, wj))
    }

    /// The accepted pair (i, j) collides: new velocities, levels, energy
    /// and clock. `Exit::Done(false)` to go on.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn collide<const TWO: bool>(
        &mut self,
        i: usize,
        j: usize,
        g: &[f64; D],
        g2: f64,
        bound: f64,
        wi: [f64; D],
        wj: [f64; D],
    ) -> Exit {
        // the pair collides at exactly its true rate λ|g|
        if g2 > bound * bound {
            // impossible while the bounds hold (counted, and reported by
            // `granular bench dsmc`)
            self.clocks.majorant_violations += 1;
        }
        if self.cfg.clock == Clock::Mean {
            self.clocks
                .commit(self.t_c, self.s_c, self.k, self.rate.dt, self.rate.ds);
        }
        let p = hard_sphere_impulse(g, &mut *self.rng);
        let (mut vi, mut vj) = (wi, wj);
        let out = apply_impulse(&mut vi, &mut vj, &p, self.restitution);
        self.w[i] = vi;
        self.w[j] = vj;
        let (si, sj) = (norm2(&vi), norm2(&vj));
        let grew = self.majorant.include(si) | self.majorant.include(sj);
        self.clocks.collisions += 1;
        let de_w = out.energy_loss_per_mass;
        self.clocks.energy_dissipated += dissipated(de_w, self.scaled, self.e_factor, *self.sum_w2);
        *self.sum_w2 -= 2.0 * de_w;
        self.bath = None;
        let mut reweighed = match self.lv.as_mut() {
            Some(lv) if TWO => {
                let (Some(li), Some(lj)) = (lv.level(si), lv.level(sj)) else {
                    return Exit::Overflow;
                };
                lv.set(i, li) | lv.set(j, lj)
            }
            _ => grew,
        };
        // (the test of `maybe_rescale`)
        if !(0.25 * self.nd..=4.0 * self.nd).contains(self.sum_w2) {
            return Exit::Rescale;
        }
        if self.clocks.collisions == self.tighten_at {
            // the bounds only grow in between: tighten them
            self.tighten_at += self.every;
            match self.lv.as_mut() {
                Some(lv) if TWO => {
                    reweighed |= lv.tighten();
                    if self.tr.is_some() {
                        // (the tracers' top bound)
                        *self.majorant = Majorant::of(self.w);
                    }
                }
                _ => {
                    *self.majorant = Majorant::of(self.w);
                    reweighed = true;
                }
            }
        }
        if reweighed || self.tr.is_some() {
            self.rates();
        }
        self.restart(1.0);
        Exit::Done(false)
    }

    /// The chain, one candidate at a time; with tracers superposed each
    /// candidate is a bulk one with probability Λ/(Λ + Λ_t). The
    /// velocities of the bulk candidate AHEAD places later are prefetched:
    /// in one stage all of them; in two (`TWO`) only if its first stage
    /// passes now (a hint: the exact test is at its turn).
    fn run<const TWO: bool>(&mut self, c_limit: u64) -> Exit {
        let poisson = self.cfg.clock == Clock::Poisson;
        while self.clocks.collisions < c_limit {
            if poisson {
                let u: f64 = self.rng.random();
                let e = -(1.0 - u).ln();
                let dt = e * self.rate.dt;
                if self.clocks.time + dt > self.t_limit {
                    return Exit::Done(true);
                }
                self.clocks.time += dt;
                self.clocks.reduced_time += e * self.rate.ds;
                self.clocks.candidates += 1;
            } else {
                if self.k == self.k_max {
                    return self.stop_at_limit();
                }
                self.k += 1;
            }
            if let Some(t) = self.tr.as_mut() {
                if self.rng.random::<f64>() * self.rate.total >= self.rate.bulk {
                    // a tracer candidate; only the tracers can change
                    let (sum_w2, nd) = (*self.sum_w2, self.nd);
                    let bath = *self.bath.get_or_insert_with(|| Bath::of(2.0 * sum_w2 / nd));
                    let b1 = self.majorant.b1();
                    if t.hs_candidate(self.w, b1, bath, self.restitution, &mut *self.rng) {
                        if !poisson {
                            self.clocks.commit(
                                self.t_c,
                                self.s_c,
                                self.k,
                                self.rate.dt,
                                self.rate.ds,
                            );
                        }
                        self.rates();
                        self.restart(1.0);
                    }
                    continue;
                }
            }
            self.sel.ensure(2 * AHEAD + 1);
            let c = self.sel.take();
            let h = self.sel.peek(AHEAD - 1);
            let (hi, hj) = match self.lv.as_ref() {
                Some(lv) if TWO => {
                    // (the level byte twice as far ahead, for the hint and the test)
                    prefetch(lv.bytes(), self.sel.peek(2 * AHEAD - 1).i as usize);
                    if lv.first_hint(h.i as usize, h.x) {
                        (h.i as usize, h.j as usize)
                    } else {
                        (0, 0)
                    }
                }
                _ => (h.i as usize, h.j as usize),
            };
            prefetch(self.w, hi);
            prefetch(self.w, hj);
            if let Some(lv) = self.lv.as_ref() {
                if TWO && !lv.first(c.i as usize, c.x, c.y, &mut *self.rng) {
                    continue;
                }
            }
            match self.accept::<TWO>(&c) {
                None | Some(Exit::Done(false)) => {}
                Some(e) => return e,
            }
        }
        // the loop only ends right after an accepted collision (k = 0)
        Exit::Done(false)
    }
}

/// Two distinct elements of a slice, mutably.
#[inline(always)]
fn pair_mut<T>(w: &mut [T], i: usize, j: usize) -> (&mut T, &mut T) {
    debug_assert!(i != j);
    if i < j {
        let (lo, hi) = w.split_at_mut(j);
        (&mut lo[i], &mut hi[0])
    } else {
        let (lo, hi) = w.split_at_mut(i);
        (&mut hi[0], &mut lo[j])
    }
}

/// The scale data of a snapshot, separate from the borrow of the velocities.
#[derive(Debug, Clone, Copy)]
struct SnapshotView<const D: usize> {
    scale: f64,
    mean: [f64; D],
    mean_sq: f64,
}

impl<const D: usize> SnapshotView<D> {
    fn snapshot<'a>(&self, w: &'a [[f64; D]], tracers: Option<&'a Tracers<D>>) -> Snapshot<'a, D> {
        Snapshot {
            stored: w,
            scale: self.scale,
            mean: self.mean,
            mean_sq: self.mean_sq,
            tracers,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::Trace;
    use granular_kinetics::GasProperties;

    fn config(r: f64, drive: Drive, n: usize, seed: u64) -> Config {
        let gas = GasProperties::dilute(3, 1.0, 1.0, 1.0).unwrap();
        let init = Init::Maxwell { temperature: 1.0 };
        Config::new(
            gas,
            r,
            Kernel::HardSphere,
            drive,
            init,
            n,
            Clock::Mean,
            seed,
        )
        .unwrap()
    }

    /// The two-stage thinning (forced at a small N) keeps the elastic
    /// Maxwellian at the exact collision frequency ω0 and its energy, with
    /// no majorant violation; the scaled HCS cools at a rate close to the
    /// one-stage chain's (both exact: same law).
    #[test]
    fn two_stage_chain_is_exact() {
        let run = |two: bool, r: f64, drive: Drive, seed: u64| {
            let cfg = config(r, drive, 20_000, seed);
            let mut sim = Simulation::<3>::new(&cfg, 0).unwrap();
            if two {
                sim.levels = Some(SpeedLevels::new(&sim.w));
            }
            let mut tr = Trace::default();
            let pts: Vec<f64> = (0..=10).map(|k| 2.0 + 2.0 * k as f64).collect();
            sim.run(Axis::CollisionsPerParticle, &pts, &mut tr);
            assert_eq!(sim.clocks().majorant_violations, 0);
            assert_eq!(sim.levels.is_some(), two);
            let s = &tr.samples;
            (s[0], s[s.len() - 1])
        };
        let gas = GasProperties::dilute(3, 1.0, 1.0, 1.0).unwrap();
        let w0 = theory::omega0(&gas, 1.0);
        let mut rates = Vec::new();
        for seed in 0..4 {
            let (a, b) = run(true, 1.0, Drive::Free, seed);
            assert!((b.temperature / a.temperature - 1.0).abs() < 1e-9);
            let rate = (b.collisions_per_particle - a.collisions_per_particle) / (b.time - a.time);
            rates.push(rate / w0);
        }
        let mean = rates.iter().sum::<f64>() / rates.len() as f64;
        assert!((mean - 1.0).abs() < 0.005, "{rates:?}");
        // scaled HCS, r = 0.9: ln T per unit of reduced time, both ways
        let slope = |two: bool| {
            (0..4)
                .map(|seed| {
                    let (a, b) = run(two, 0.9, Drive::Scaled, 10 + seed);
                    (b.ln_temperature - a.ln_temperature) / (b.reduced_time - a.reduced_time)
                })
                .sum::<f64>()
                / 4.0
        };
        let (one, two) = (slope(false), slope(true));
        assert!((two / one - 1.0).abs() < 0.01, "{one} {two}");
    }

    /// The restore checks never refuse a true state: states taken after
    /// every run segment of hard-sphere runs (free cooling at r = 0.2,
    /// scaled HCS, white noise with tracers, a reservoir and levels) all
    /// restore, and continue bit for bit.
    #[test]
    fn true_states_pass_the_restore_checks() {
        let drives = [
            (0.2, Drive::Free),
            (0.7, Drive::Scaled),
            (
                0.8,
                Drive::WhiteNoise {
                    xi0_sq: 1.0,
                    kick_interval: 0.1,
                },
            ),
        ];
        for (k, &(r, drive)) in drives.iter().enumerate() {
            let cfg = config(r, drive, 64, 40 + k as u64);
            let mut sim = Simulation::<3>::new(&cfg, 0).unwrap();
            if !matches!(drive, Drive::Free) {
                let levels = Levels::geometric(vec![2.0, 4.0, 8.0], 4.0).unwrap();
                sim.attach_tracers(TracerConfig::new(16, levels, 4000, Some(4.0)).unwrap())
                    .unwrap();
            }
            let mut tr = Trace::default();
            for step in 1..=60 {
                let at = 0.25 * step as f64;
                if step % 2 == 0 {
                    sim.run(Axis::CollisionsPerParticle, &[at], &mut tr);
                } else {
                    sim.advance(Axis::CollisionsPerParticle, at);
                }
                let st = sim.state();
                let back: EngineState<3> =
                    serde_json::from_str(&serde_json::to_string(&st).unwrap()).unwrap();
                let mut resumed = Simulation::<3>::from_state(
                    &cfg,
                    cfg.restitution,
                    back,
                    sim.held_temperature(),
                )
                .unwrap_or_else(|e| panic!("{drive:?} at {at}: {e}"));
                let mut a = sim.clone();
                a.advance(Axis::CollisionsPerParticle, at + 0.1);
                resumed.advance(Axis::CollisionsPerParticle, at + 0.1);
                assert_eq!(a.clocks(), resumed.clocks());
            }
            assert_eq!(sim.clocks().majorant_violations, 0);
        }
    }

    /// A run bounded in collisions per call ([`Simulation::run_at_most`]),
    /// stopping between sample points and called again, gives the bits of
    /// the run in one call: both axes, both kernels, both clocks, with
    /// white-noise kicks.
    #[test]
    fn runs_bounded_in_collisions_continue_bit_for_bit() {
        let gas = GasProperties::dilute(3, 1.0, 1.0, 1.0).unwrap();
        let kick = Drive::WhiteNoise {
            xi0_sq: 1.0,
            kick_interval: 0.3,
        };
        let maxwell = Kernel::Maxwell { frequency: 1.5 };
        for (kernel, drive) in [
            (Kernel::HardSphere, Drive::Free),
            (Kernel::HardSphere, kick),
            (maxwell, Drive::Free),
            (maxwell, kick),
        ] {
            for clock in [Clock::Mean, Clock::Poisson] {
                let init = Init::Maxwell { temperature: 1.0 };
                let cfg = Config::new(gas, 0.7, kernel, drive, init, 300, clock, 9).unwrap();
                for axis in [Axis::Time, Axis::CollisionsPerParticle] {
                    let pts: Vec<f64> = (1..=12).map(|k| 0.4 * k as f64).collect();
                    let mut one = Simulation::<3>::new(&cfg, 0).unwrap();
                    let mut t1 = Trace::default();
                    one.run(axis, &pts, &mut t1);
                    let mut cut = Simulation::<3>::new(&cfg, 0).unwrap();
                    let mut t2 = Trace::default();
                    let (mut k, mut calls) = (0, 0);
                    while k < pts.len() {
                        k += cut.run_at_most(axis, &pts[k..], &mut t2, 23);
                        calls += 1;
                    }
                    let what = format!("{kernel:?} {drive:?} {clock:?} {axis:?}");
                    assert!(calls > 2 * pts.len(), "{what}: {calls} calls");
                    assert_eq!(t1, t2, "{what}");
                    assert_eq!(one.clocks(), cut.clocks(), "{what}");
                    assert!(one.w.iter().zip(cut.w.iter()).all(|(a, b)| a == b));
                }
            }
        }
    }

    /// Above 8 MiB of velocities the chain has levels, and a state taken
    /// between runs continues bit for bit.
    #[test]
    fn two_stage_state_resumes_bit_for_bit() {
        let cfg = config(0.9, Drive::Scaled, 400_000, 3);
        assert!(Simulation::<3>::two_stage(&cfg));
        let mut sim = Simulation::<3>::new(&cfg, 0).unwrap();
        sim.advance(Axis::CollisionsPerParticle, 0.5);
        let st = sim.state();
        assert!(st.levels.is_some());
        let text = serde_json::to_string(&st).unwrap();
        let back: EngineState<3> = serde_json::from_str(&text).unwrap();
        let mut resumed =
            Simulation::<3>::from_state(&cfg, cfg.restitution, back, sim.held_temperature())
                .unwrap();
        sim.advance(Axis::CollisionsPerParticle, 1.0);
        resumed.advance(Axis::CollisionsPerParticle, 1.0);
        assert_eq!(sim.clocks(), resumed.clocks());
        assert!(sim.w.iter().zip(resumed.w.iter()).all(|(a, b)| a == b));
    }
}
