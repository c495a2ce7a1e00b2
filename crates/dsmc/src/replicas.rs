//! Independent replicas of one run, in parallel, merged deterministically.

use crate::config::Config;
use crate::engine::Simulation;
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
    if replicas == 0 {
        return Err(ParameterError::out_of_range("replicas", 0, ">= 1"));
    }
    if threads == 0 {
        return Err(ParameterError::out_of_range("threads", 0, ">= 1"));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| ParameterError::Inconsistent(format!("cannot start threads: {e}")))?;
    pool.install(|| {
        (0..replicas)
            .into_par_iter()
            .map(|k| Simulation::<D>::new(cfg, k).map(|sim| job(k, sim)))
            .collect()
    })
}
