//! The serialisable state of a [`Simulation`]: checkpoints of MD runs.
//!
//! A simulation's state holds, besides the particles, derived structures
//! (cell lists, the predicted events, the event tree) whose contents depend
//! on *when* each prediction was made; storing them would tie checkpoints to
//! the engine's internals. Instead a run is brought to a canonical form by
//! [`Simulation::synchronize`]: every particle is advanced to the current
//! time and all derived structures are rebuilt from the per-particle data.
//! [`Simulation::state`] exports that canonical form and
//! [`Simulation::from_state_record`] rebuilds exactly the same simulation,
//! so a run that synchronises at fixed points continues bit-identically after
//! a restore.

use super::{Particle, Simulation, NEVER_COLLIDED};
use crate::engine::{Counters, MdConfig};
use crate::error::MdError;
use granular_kinetics::memory;
use granular_kinetics::{ParameterError, Restitution};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// A detected collapse, as stored in a state (the rate is `None` when it was
/// infinite: simulated time had stopped).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CollapseRecord {
    /// Simulated time at detection.
    pub time: f64,
    /// Pair collisions at detection.
    pub collisions: u64,
    /// Normalised collision rate (None: infinite or undefined).
    pub rate: Option<f64>,
    /// The threshold that was exceeded.
    pub threshold: f64,
}

/// The canonical state of a synchronised [`Simulation`]: every particle at
/// time `now`, in the engine's internal (cell-sorted) order. Vectors are
/// flattened, `D` numbers per particle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MdState<const D: usize> {
    /// The configuration (N, radius, container, wall, TC, seed …).
    pub config: MdConfig<D>,
    /// The current time.
    pub now: f64,
    /// Positions at `now`, `D` per particle.
    pub positions: Vec<f64>,
    /// Velocities, `D` per particle.
    pub velocities: Vec<f64>,
    /// Logical (assigned) cell coordinates, `D` per particle: the position
    /// is within the assigned cell widened by the hysteresis margin, which
    /// depends on the history, so they are stored, not recomputed; a restore
    /// checks every position against its cell (`check_invariants`).
    pub cells: Vec<u32>,
    /// Trajectory-change counters (event validity).
    pub changes: Vec<u64>,
    /// Cumulative pair collisions of every particle.
    pub collisions: Vec<u64>,
    /// Time of every particle's last pair collision (None: never; TC model).
    pub last_collision: Vec<Option<f64>>,
    /// External id of every internal slot.
    pub ids: Vec<u32>,
    /// Random stream (thermal wall).
    pub rng: Xoshiro256PlusPlus,
    /// Cumulative counters.
    pub counters: Counters,
    /// Collapse-detection window length, in events.
    pub window: u64,
    /// Event count of the next collapse check.
    pub next_check: u64,
    /// Time at the start of the current detection window.
    pub window_start_time: f64,
    /// Pair collisions at the start of the current detection window.
    pub window_start_collisions: u64,
    /// The detected collapse, if any.
    pub collapse: Option<CollapseRecord>,
}

fn inconsistent(what: impl Into<String>) -> MdError {
    ParameterError::Inconsistent(format!("MD state: {}", what.into())).into()
}

/// The largest count a restored state may hold: 2⁶² events (centuries of
/// work at 10⁸ events per second), far from the 2⁶⁴ − 1 at which the
/// engine's additions overflow.
const COUNT_LIMIT: u64 = 1 << 62;

/// The counters of a state against each other: every particle's trajectory
/// changes and collisions below [`COUNT_LIMIT`], the collisions of all
/// particles twice the pair collisions (each collision counts for both
/// partners), every kind of event at most all events, the collapse window
/// the engine's own (10 max(N, 1000) events) with its next check within one
/// window ahead and its start not after now. A counter set to 2⁶⁴ − 1 by
/// hand was added to at the next event (found by the checkpoint fuzz under
/// overflow checks: a silent wrap in a release build).
fn check_counters<const D: usize>(state: &MdState<D>) -> Result<(), MdError> {
    let c = &state.counters;
    if c.events > COUNT_LIMIT {
        return Err(inconsistent(format!("{} events: more than 2^62", c.events)));
    }
    let kinds = [
        ("pair collisions", c.collisions),
        ("wall collisions", c.wall_collisions),
        ("cell crossings", c.cell_crossings),
        ("stale events", c.stale_events),
    ];
    if let Some((what, k)) = kinds.iter().find(|(_, k)| *k > c.events) {
        return Err(inconsistent(format!(
            "{k} {what} of {} events in all",
            c.events
        )));
    }
    if c.tc_elastic > c.collisions {
        return Err(inconsistent(format!(
            "{} elastic (TC) collisions of {} pair collisions",
            c.tc_elastic, c.collisions
        )));
    }
    if state.changes.iter().any(|&k| k > COUNT_LIMIT) {
        return Err(inconsistent("a trajectory-change count above 2^62"));
    }
    let per_particle: u128 = state.collisions.iter().map(|&k| k as u128).sum();
    if per_particle != 2 * c.collisions as u128 {
        return Err(inconsistent(format!(
            "the particles' collisions sum to {per_particle}, not twice the {} pair collisions",
            c.collisions
        )));
    }
    let window = 10 * state.config.particles.max(1000) as u64;
    if state.window != window
        || state.next_check <= c.events
        || state.next_check - c.events > window
        || state.window_start_collisions > c.collisions
        || state.window_start_time.is_nan()
        || state.window_start_time > state.now
    {
        return Err(inconsistent(format!(
            "collapse window {} (next check at event {}, from {} collisions, time {}) \
             is not {window} events ahead of event {} at {} collisions, time {}",
            state.window,
            state.next_check,
            state.window_start_collisions,
            state.window_start_time,
            c.events,
            c.collisions,
            state.now
        )));
    }
    Ok(())
}

impl<const D: usize, R: Restitution> Simulation<D, R> {
    /// Brings the simulation to its canonical form at the current time:
    /// advances every particle to `now` and rebuilds the cell lists, the
    /// predicted events and the event tree from the particle data.
    ///
    /// The physics is unchanged (free flight is exact, events are
    /// re-predicted); the rounding of later event times may differ from an
    /// unsynchronised run. Runs that must be resumable bit-identically
    /// synchronise at fixed points (e.g. every so many collisions), and the
    /// state exported there restores exactly.
    pub fn synchronize(&mut self) {
        for i in 0..self.p.len() {
            self.advance(i);
        }
        self.resort(true);
    }

    /// Synchronises ([`Simulation::synchronize`]) and exports the state.
    pub fn state(&mut self) -> MdState<D> {
        self.synchronize();
        let flat = |f: &dyn Fn(&Particle<D>) -> [f64; D]| -> Vec<f64> {
            self.p.iter().flat_map(f).collect()
        };
        MdState {
            config: self.cfg,
            now: self.now,
            positions: flat(&|p| p.pos),
            velocities: flat(&|p| p.vel),
            cells: self.hot.iter().flat_map(|h| h.cell).collect(),
            changes: self.p.iter().map(|p| p.changes).collect(),
            collisions: self.hot.iter().map(|h| h.ncoll).collect(),
            last_collision: self
                .hot
                .iter()
                .map(|h| (h.last != NEVER_COLLIDED).then_some(h.last))
                .collect(),
            ids: self.id.to_vec(),
            rng: self.rng.clone(),
            counters: self.counters,
            window: self.window,
            next_check: self.next_check,
            window_start_time: self.win_t0,
            window_start_collisions: self.win_coll0,
            collapse: self.collapse.as_ref().and_then(|e| match *e {
                MdError::Collapse {
                    time,
                    collisions,
                    rate,
                    threshold,
                } => Some(CollapseRecord {
                    time,
                    collisions,
                    rate: rate.is_finite().then_some(rate),
                    threshold,
                }),
                _ => None,
            }),
        }
    }

    /// Rebuilds the simulation exported by [`Simulation::state`], with the
    /// restitution model `restitution` (which the state does not hold).
    /// Refuses an inconsistent state (lengths, ids, cells, non-finite or
    /// overlapping particles) with a typed error.
    pub fn from_state_record(state: MdState<D>, restitution: R) -> Result<Self, MdError> {
        let cfg = state.config;
        cfg.validate()?;
        let n = cfg.particles;
        let lens = [
            state.positions.len() / D,
            state.velocities.len() / D,
            state.cells.len() / D,
            state.changes.len(),
            state.collisions.len(),
            state.last_collision.len(),
            state.ids.len(),
        ];
        if lens.iter().any(|&l| l != n)
            || [&state.positions, &state.velocities]
                .iter()
                .any(|v| v.len() % D != 0)
            || state.cells.len() % D != 0
        {
            return Err(inconsistent(format!(
                "array lengths {lens:?} do not match {n} particles in d = {D}"
            )));
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(&state.positions) || !finite(&state.velocities) || !state.now.is_finite() {
            return Err(inconsistent("non-finite position, velocity or time"));
        }
        // no particle holding 10¹⁶ times the mean energy of all the others:
        // such a state is not one of this gas (a velocity of 1e308 is
        // finite, and the run crossed its cells in steps of 1e-308 for ever
        // — found by the checkpoint fuzz). Against the others' mean, not
        // the median: in a collapsing gas most particles may nearly stop.
        let speeds: Vec<f64> = state
            .velocities
            .chunks_exact(D)
            .map(|v| v.iter().map(|x| x * x).sum::<f64>())
            .collect();
        let max = speeds.iter().copied().fold(0.0, f64::max);
        let sum: f64 = speeds.iter().sum();
        if !sum.is_finite() {
            return Err(inconsistent("the kinetic energy overflows"));
        }
        if speeds.len() > 1 {
            let others = (sum - max) / (speeds.len() - 1) as f64;
            if others > 0.0 && max > 1e16 * others {
                return Err(inconsistent(format!(
                    "a squared speed of {max:e} against the others' mean {others:e}"
                )));
            }
        }
        check_counters(&state)?;
        let mut seen = vec![false; n];
        for &e in &state.ids {
            let e = e as usize;
            if e >= n || seen[e] {
                return Err(inconsistent("particle ids are not a permutation"));
            }
            seen[e] = true;
        }
        let vec_of = |v: &[f64], i: usize| -> [f64; D] { std::array::from_fn(|k| v[D * i + k]) };
        let pos: Vec<[f64; D]> = (0..n).map(|i| vec_of(&state.positions, i)).collect();
        let vel: Vec<[f64; D]> = (0..n).map(|i| vec_of(&state.velocities, i)).collect();
        let mut sim = Self::assemble(cfg, restitution, pos, vel, state.rng)?;
        let nc = sim.nc as u32;
        if state.cells.iter().any(|&c| c >= nc) {
            return Err(inconsistent(format!("cell index outside 0..{nc}")));
        }
        sim.now = state.now;
        for i in 0..n {
            let p = &mut sim.p[i];
            p.time = state.now;
            p.changes = state.changes[i];
            let h = &mut sim.hot[i];
            h.cell = std::array::from_fn(|k| state.cells[D * i + k]);
            h.ncoll = state.collisions[i];
            h.last = state.last_collision[i].unwrap_or(NEVER_COLLIDED);
        }
        sim.id = memory::collect(n, state.ids);
        for (i, &e) in sim.id.iter().enumerate() {
            sim.slot[e as usize] = i as u32;
        }
        sim.counters = state.counters;
        sim.window = state.window;
        sim.next_check = state.next_check;
        sim.win_t0 = state.window_start_time;
        sim.win_coll0 = state.window_start_collisions;
        // every cell must hold its particles (only overlaps can overfill one)
        let mut count = vec![0usize; sim.count.len()];
        for c in sim.hot.iter().map(|h| &h.cell) {
            let l = sim.lin(c);
            count[l] += 1;
            if count[l] > sim.cap {
                return Err(inconsistent(format!(
                    "more than {} particles in one cell: overlapping particles",
                    sim.cap
                )));
            }
        }
        sim.collapse = state.collapse.map(|c| MdError::Collapse {
            time: c.time,
            collisions: c.collisions,
            rate: c.rate.unwrap_or(f64::INFINITY),
            threshold: c.threshold,
        });
        sim.resort(true);
        sim.check_invariants()?;
        Ok(sim)
    }
}
