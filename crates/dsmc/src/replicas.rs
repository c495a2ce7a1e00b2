//! Independent replicas of one run, in parallel, merged deterministically.

use crate::config::Config;
use crate::engine::{Axis, EngineState, Simulation};
use crate::observe::Observer;
use granular_kinetics::ParameterError;
use rayon::prelude::*;

/// Runs `replicas` independent replicas of `cfg` on a pool of `threads`
/// threads. Replica `k` uses the random stream [`crate::replica_rng`]`(seed, k)`
/// and `job(k, simulation)` returns its result; results come back in replica
/// order, so the output is bit-identical for any number of threads.
pub fn run_replicas<const D: usize, T, F>(
    cfg: &Config,
    replicas: usize,
    threads: usize,
    job: F,
) -> Result<Vec<T>, ParameterError>
where
    T: Send,
    F: Fn(usize, Simulation<D>) -> T + Sync + Send,
{
    let pool = thread_pool(replicas, threads)?;
    pool.install(|| {
        (0..replicas)
            .into_par_iter()
            .map(|k| Simulation::<D>::new(cfg, k).map(|sim| job(k, sim)))
            .collect()
    })
}

/// A pool of `threads` workers for `replicas` replicas (both ≥ 1).
fn thread_pool(replicas: usize, threads: usize) -> Result<rayon::ThreadPool, ParameterError> {
    if replicas == 0 {
        return Err(ParameterError::out_of_range("replicas", 0, ">= 1"));
    }
    if threads == 0 {
        return Err(ParameterError::out_of_range("threads", 0, ">= 1"));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| ParameterError::Inconsistent(format!("cannot start threads: {e}")))
}

/// A set of replicas advanced together, sample point by sample point, on a
/// fixed thread pool: the unit of checkpointing. Replica k uses stream k, so
/// results do not depend on the number of threads.
pub struct Ensemble<const D: usize> {
    sims: Vec<Simulation<D>>,
    pool: rayon::ThreadPool,
}

impl<const D: usize> Ensemble<D> {
    /// `replicas` fresh replicas of `cfg` on `threads` threads.
    pub fn new(cfg: &Config, replicas: usize, threads: usize) -> Result<Self, ParameterError> {
        Self::new_block(cfg, 0..replicas, threads)
    }

    /// Fresh replicas `block` (k0..k1, not empty) of a run of `cfg`, on
    /// `threads` threads: replica k uses stream [`crate::replica_rng`]`(seed, k)`
    /// whichever block (process) it is run in, so blocks run apart and merged
    /// in replica order give the bits of the whole run.
    pub fn new_block(
        cfg: &Config,
        block: std::ops::Range<usize>,
        threads: usize,
    ) -> Result<Self, ParameterError> {
        let n = block.len();
        let sims = block
            .map(|k| Simulation::<D>::new(cfg, k))
            .collect::<Result<Vec<_>, _>>()?;
        Self::with_sims(sims, n, threads)
    }

    /// Replicas restored from checkpointed states `(state, held temperature)`.
    pub fn from_states(
        cfg: &Config,
        states: Vec<(EngineState<D>, f64)>,
        threads: usize,
    ) -> Result<Self, ParameterError> {
        let n = states.len();
        let sims = states
            .into_iter()
            .map(|(s, t)| Simulation::from_state(cfg, cfg.restitution, s, t))
            .collect::<Result<Vec<_>, _>>()?;
        Self::with_sims(sims, n, threads)
    }

    fn with_sims(
        sims: Vec<Simulation<D>>,
        replicas: usize,
        threads: usize,
    ) -> Result<Self, ParameterError> {
        let pool = thread_pool(replicas, threads)?;
        Ok(Self { sims, pool })
    }

    /// Number of replicas.
    pub fn len(&self) -> usize {
        self.sims.len()
    }

    /// Never true (an ensemble has at least one replica).
    pub fn is_empty(&self) -> bool {
        self.sims.is_empty()
    }

    /// Advances every replica to `point` on `axis` in parallel and lets
    /// replica k's observer `observers[k]` observe it there.
    pub fn observe_at<O: Observer<D> + Send>(
        &mut self,
        axis: Axis,
        point: f64,
        observers: &mut [O],
    ) {
        self.observe_points(axis, &[point], observers)
    }

    /// Advances every replica through `points` (ascending) in parallel,
    /// replica k's observer `observers[k]` observing at each point.
    pub fn observe_points<O: Observer<D> + Send>(
        &mut self,
        axis: Axis,
        points: &[f64],
        observers: &mut [O],
    ) {
        assert_eq!(observers.len(), self.sims.len(), "one observer per replica");
        let sims = &mut self.sims;
        self.pool.install(|| {
            sims.par_iter_mut()
                .zip(observers.par_iter_mut())
                .for_each(|(sim, obs)| sim.run(axis, points, obs));
        });
    }

    /// [`Ensemble::observe_points`] in steps of bounded work: replica k
    /// goes on from point `from[k]` of `points` (the points before it it has
    /// observed), observing each point it reaches, with at most
    /// `max_collisions` collisions ([`Simulation::run_at_most`]); `from[k]`
    /// becomes the index of its next point. The replicas may so stand at
    /// different points (or between two) after a call; calls continue bit
    /// for bit, so the result does not depend on the bound.
    pub fn observe_points_at_most<O: Observer<D> + Send>(
        &mut self,
        axis: Axis,
        points: &[f64],
        from: &mut [usize],
        observers: &mut [O],
        max_collisions: u64,
    ) {
        assert_eq!(observers.len(), self.sims.len(), "one observer per replica");
        assert_eq!(from.len(), self.sims.len(), "one position per replica");
        let sims = &mut self.sims;
        self.pool.install(|| {
            sims.par_iter_mut()
                .zip(observers.par_iter_mut())
                .zip(from.par_iter_mut())
                .for_each(|((sim, obs), k)| {
                    let start = (*k).min(points.len());
                    *k = start + sim.run_at_most(axis, &points[start..], obs, max_collisions);
                });
        });
    }

    /// Advances every replica to `until` on `axis` in parallel, without observing.
    pub fn advance_all(&mut self, axis: Axis, until: f64) {
        let sims = &mut self.sims;
        self.pool.install(|| {
            sims.par_iter_mut().for_each(|sim| sim.advance(axis, until));
        });
    }

    /// The states of all replicas with their held temperatures (take them
    /// right after [`Ensemble::observe_at`] for bit-exact resumption).
    pub fn states(&self) -> Vec<(EngineState<D>, f64)> {
        self.sims
            .iter()
            .map(|s| (s.state(), s.held_temperature()))
            .collect()
    }

    /// Attaches tracers with configuration `cfg` to every replica (see
    /// [`Simulation::attach_tracers`]; each replica seeds them from its own
    /// stream).
    pub fn attach_tracers(&mut self, cfg: &crate::TracerConfig) -> Result<(), ParameterError> {
        self.sims
            .iter_mut()
            .try_for_each(|s| s.attach_tracers(cfg.clone()))
    }

    /// Replaces the tracers' levels of every replica.
    pub fn set_tracer_levels(&mut self, levels: &crate::Levels) -> Result<(), ParameterError> {
        self.sims
            .iter_mut()
            .try_for_each(|s| s.set_tracer_levels(levels.clone()))
    }

    /// The replicas.
    pub fn simulations(&self) -> &[Simulation<D>] {
        &self.sims
    }
}
