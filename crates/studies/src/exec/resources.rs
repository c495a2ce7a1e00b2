//! Up-front resource checks: a run larger than the machine's memory is
//! refused before it starts, with the estimate and what to lower.

use super::group::{Group, Solo};
use super::ExecError;

/// Refuses a run whose estimated memory exceeds what the machine has
/// (MemAvailable from /proc/meminfo, where readable), with the estimate and
/// `remedy`, what the user can lower (e.g. "lower --particles").
pub fn check_memory(bytes: f64, remedy: &str) -> Result<(), ExecError> {
    let Some(avail) = available_memory() else {
        return Ok(());
    };
    if bytes > 0.9 * avail {
        return Err(ExecError::Refused(format!(
            "the run needs about {:.2} GiB of memory but only {:.2} GiB are available: {remedy}",
            bytes / 2f64.powi(30),
            avail / 2f64.powi(30)
        )));
    }
    Ok(())
}

fn available_memory() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// [`check_memory`] for a DSMC run of `replicas` × `particles` in `dim`
/// dimensions: every replica's velocities (and hard-sphere speed levels)
/// stay in memory (8·d + 1 bytes per particle), and a checkpoint needs a
/// copy and its text (≈ 3× more).
pub fn check_dsmc_memory(particles: usize, replicas: usize, dim: usize) -> Result<(), ExecError> {
    check_dsmc_memory_block(
        &Solo,
        particles,
        &(0..replicas),
        replicas,
        dim,
        Held::default(),
    )
}

/// Bytes per tracer of a deep-tail run in `dim` dimensions, as the
/// particles' in [`check_dsmc_memory_block`]: the record (d velocities,
/// speed, weight, two hints: 8·d + 24 bytes) in a vector that may hold
/// twice its length while it grows, a reservoir member (its speed, weight
/// and suffix sums, 48 bytes; in d = 2 also 27 series sums, 216 more),
/// and a checkpoint's copy (velocities and weight) with its text (≈ 3×
/// more): 4 × (8·d + 8).
pub fn bytes_per_tracer(dim: usize) -> f64 {
    let d = dim as f64;
    let record = 8.0 * d + 24.0;
    let reservoir = 48.0 + if dim == 2 { 216.0 } else { 0.0 };
    let saved = 8.0 * d + 8.0;
    2.0 * record + reservoir + 4.0 * saved
}

/// What the replicas of a DSMC run hold besides their particles, for
/// [`check_dsmc_memory_block`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Held {
    /// The most deep-tail tracers a replica holds (its population cap,
    /// [`bytes_per_tracer`] each; 0 without tracers).
    pub tracers: usize,
    /// Bytes of samples a replica holds (a cooling run's trace, with its
    /// copies in a checkpoint and the checkpoint's text).
    pub samples_per_replica: f64,
    /// Bytes of samples rank 0 holds for the whole run (a cooling run's
    /// replica-averaged trace and its documents).
    pub samples_whole: f64,
}

/// The memory estimate, in bytes, of this rank's `block` of the
/// `replicas` of a DSMC run (`particles` each in `dim` dimensions, with
/// what they hold besides, `held`) split over the ranks of `g`: its
/// replicas' velocities and their checkpoint (≈ 4× the velocities, as for
/// a whole run), their tracers and samples, and on rank 0, which gathers
/// every checkpoint and the documents, the others' checkpoint texts (≈ 3×
/// their velocities and tracers, as much as their samples) and the whole
/// run's samples.
pub fn dsmc_block_bytes(
    g: &dyn Group,
    particles: usize,
    block: &std::ops::Range<usize>,
    replicas: usize,
    dim: usize,
    held: Held,
) -> f64 {
    let per_replica = particles as f64 * (8.0 * dim as f64 + 1.0);
    let t = held.tracers as f64;
    let mine = (4.0 * per_replica + t * bytes_per_tracer(dim) + held.samples_per_replica)
        * block.len() as f64;
    let others = if g.is_root() {
        // (the others' checkpoint texts: ≈ 3× their velocities and weights)
        (3.0 * per_replica + t * 3.0 * (8.0 * dim as f64 + 8.0) + held.samples_per_replica)
            * replicas.saturating_sub(block.len()) as f64
            + held.samples_whole
    } else {
        0.0
    };
    mine + others
}

/// [`check_memory`] for this rank's `block` of the `replicas` of a DSMC
/// run ([`dsmc_block_bytes`]), naming what to lower: the particles and
/// replicas, the tracers' caps of a deep tail, the samples of a run that
/// holds them, more ranks of an MPI job. One process, nothing held
/// besides the particles: exactly [`check_dsmc_memory`].
pub fn check_dsmc_memory_block(
    g: &dyn Group,
    particles: usize,
    block: &std::ops::Range<usize>,
    replicas: usize,
    dim: usize,
    held: Held,
) -> Result<(), ExecError> {
    let bytes = dsmc_block_bytes(g, particles, block, replicas, dim, held);
    let mut flags = vec!["--particles", "--replicas"];
    if held.tracers > 0 {
        flags.extend(["--tracers", "--max-population"]);
    }
    if held.samples_per_replica > 0.0 || held.samples_whole > 0.0 {
        flags.push("--samples");
    }
    let (last, first) = flags.split_last().expect("flags");
    let mut remedy = format!("lower {} or {last}", first.join(", "));
    if g.size() > 1 {
        remedy.push_str(", or start more ranks on other nodes");
    }
    check_memory(bytes, &remedy)
}

/// The most worker threads a run takes (more would only cost memory and
/// thread start-up: every study's work comes in far fewer pieces).
pub const MAX_THREADS: usize = 1024;

/// The worker threads of a run: `threads` (in [1, [`MAX_THREADS`]]), or all
/// available cores (at most [`MAX_THREADS`]). The thread count never changes
/// a result.
pub fn threads(threads: Option<usize>) -> Result<usize, granular_kinetics::ParameterError> {
    match threads {
        Some(k) if !(1..=MAX_THREADS).contains(&k) => {
            Err(granular_kinetics::ParameterError::out_of_range(
                "threads",
                k,
                format!("in [1, {MAX_THREADS}]"),
            ))
        }
        Some(k) => Ok(k),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get().min(MAX_THREADS))),
    }
}

#[cfg(test)]
mod tests {
    use super::{threads, MAX_THREADS};

    #[test]
    fn threads_are_bounded() {
        assert_eq!(threads(Some(1)).unwrap(), 1);
        assert_eq!(threads(Some(MAX_THREADS)).unwrap(), MAX_THREADS);
        let all = threads(None).unwrap();
        assert!((1..=MAX_THREADS).contains(&all));
        // `phase --threads 200000` once started 200 000 threads (minutes)
        for k in [0, MAX_THREADS + 1, 200_000, usize::MAX] {
            let e = threads(Some(k)).unwrap_err().to_string();
            assert_eq!(e, format!("invalid threads = {k}: must be in [1, 1024]"));
        }
    }
}
