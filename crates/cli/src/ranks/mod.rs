//! The processes of a run: this one alone, or the ranks of an MPI job
//! (feature `mpi`), which split the replicas of `cool` and `tail` into
//! static blocks ([`granular_studies::parts::block`]) and the runs of a
//! `phase` sweep by cost ([`granular_studies::parts::balanced`]).
//!
//! # How a distributed run proceeds
//! Every rank parses the same command line; rank 0 validates the
//! parameters and the outputs and shares the study, every rank runs its
//! block of replicas on its own cores (rayon), and the ranks move in
//! lockstep: rank 0 plans every step ([`crate::driver::Job::plan`]) and
//! after it the ranks agree on one status ([`agree_step`]: done, a
//! failure, SIGINT/SIGTERM seen by any rank, a checkpoint due by rank 0's
//! clock). So they stand at the same point whenever they checkpoint,
//! write partial results or pool the deep sampler's pilot data
//! ([`GroupPool`]). Only rank 0 writes files, prints and draws the
//! progress bar; the accumulators are gathered to it and merged in
//! replica order, so its output is the single-process one bit for bit.
//!
//! # Failures never hang
//! Every fallible step that one rank takes alone ends in [`agree`]: the
//! ranks exchange an exit code (an all-reduce), and if any failed, rank 0
//! prints what failed where (`rank 2: …`) and every rank ends with the same
//! exit code ([`RankFailure`]). An error that escapes this (a bug), or a
//! panic, aborts the job (`MPI_Abort`); a rank killed from outside is the
//! MPI launcher's to report, and it ends the job.
//!
//! # What travels ([`Channel`], reported in `timing.mpi` of the JSON)
//! Set-up: the command line and the study; control: one plan (a few
//! bytes) and one status (5 integers) per step of ≈ 0.2 s; pilots: the
//! pilot histograms of the deep sampler, once per pilot stage; results:
//! the accumulators (φ histogram blocks, cooling-rate blocks, traces;
//! the finished runs of a sweep) at the end and for partial results; checkpoints: the engine states (the
//! only traffic that grows with N), when a checkpoint is written.

use crate::checkpoint::Interrupted;
use granular_studies::parts::{PilotData, PooledPilot, ReplicaPool};
use granular_studies::StudyError;
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::sync::atomic::{AtomicUsize, Ordering};

#[cfg(feature = "mpi")]
pub mod mpi;

/// What a collective carries (for the byte counts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// The command line and the study, once.
    Setup,
    /// The plan and the status of every step.
    Control,
    /// The deep sampler's pilot data, once per pilot stage.
    Pilots,
    /// The accumulators, for the result (and partial results).
    Results,
    /// The engine states and accumulators of a checkpoint (a resumed
    /// sweep: the grid and which runs are finished).
    Checkpoints,
}

impl Channel {
    /// All channels, in the order of [`Group::bytes`].
    pub const ALL: [Channel; 5] = [
        Channel::Setup,
        Channel::Control,
        Channel::Pilots,
        Channel::Results,
        Channel::Checkpoints,
    ];

    /// Its name in the JSON.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Setup => "setup",
            Channel::Control => "control",
            Channel::Pilots => "pilots",
            Channel::Results => "results",
            Channel::Checkpoints => "checkpoints",
        }
    }

    #[cfg_attr(not(feature = "mpi"), allow(dead_code))]
    fn index(self) -> usize {
        self as usize
    }
}

/// The processes that run one job together. Every rank must call the
/// collectives in the same order; rank 0 is the root.
pub trait Group {
    /// This process's rank (0 … size − 1).
    fn rank(&self) -> usize;
    /// The number of processes.
    fn size(&self) -> usize;
    /// True on rank 0, the one that writes and prints.
    fn is_root(&self) -> bool {
        self.rank() == 0
    }
    /// The root's `bytes` on every rank (the argument is ignored elsewhere).
    fn broadcast_bytes(&self, bytes: Vec<u8>, ch: Channel) -> Vec<u8>;
    /// Every rank's `bytes`, in rank order, on the root (None elsewhere).
    fn gather_bytes(&self, bytes: Vec<u8>, ch: Channel) -> Option<Vec<Vec<u8>>>;
    /// Rank r's share `parts[r]` of the root's `parts` (None off the root).
    fn scatter_bytes(&self, parts: Option<Vec<Vec<u8>>>, ch: Channel) -> Vec<u8>;
    /// The element-wise maximum of `local` over the ranks, on every rank.
    fn max_u64(&self, local: &[u64], ch: Channel) -> Vec<u64>;
    /// The element-wise sum of `local` over the ranks, on every rank.
    fn sum_u64(&self, local: &[u64], ch: Channel) -> Vec<u64>;
    /// Payload bytes this rank received from other ranks so far, per
    /// channel ([`Channel::ALL`] order).
    fn bytes(&self) -> [u64; 5];
    /// Ends the job at once with `code` (all ranks), for failures that
    /// escaped [`agree`].
    fn abort(&self, code: u8) -> !;
}

/// This process alone: every collective is the identity.
#[derive(Debug, Clone, Copy, Default)]
pub struct Solo;

impl Group for Solo {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn broadcast_bytes(&self, bytes: Vec<u8>, _: Channel) -> Vec<u8> {
        bytes
    }
    fn gather_bytes(&self, bytes: Vec<u8>, _: Channel) -> Option<Vec<Vec<u8>>> {
        Some(vec![bytes])
    }
    fn scatter_bytes(&self, parts: Option<Vec<Vec<u8>>>, _: Channel) -> Vec<u8> {
        parts.and_then(|p| p.into_iter().next()).unwrap_or_default()
    }
    fn max_u64(&self, local: &[u64], _: Channel) -> Vec<u64> {
        local.to_vec()
    }
    fn sum_u64(&self, local: &[u64], _: Channel) -> Vec<u64> {
        local.to_vec()
    }
    fn bytes(&self) -> [u64; 5] {
        [0; 5]
    }
    fn abort(&self, code: u8) -> ! {
        std::process::exit(code.into())
    }
}

/// The rank of this process in its job (0 without MPI), for the messages
/// that only rank 0 prints.
pub fn this_rank() -> usize {
    RANK.load(Ordering::Relaxed)
}

static RANK: AtomicUsize = AtomicUsize::new(0);

/// A failure of one or more ranks, agreed by all of them: every rank ends
/// with `code`; rank 0 prints `message` (which names the ranks).
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct RankFailure {
    /// The exit code of the job.
    pub code: u8,
    /// What failed where (empty off rank 0).
    pub message: String,
}

/// The exit code of an error (see the crate docs): 130 interrupted, 3 a
/// failed analysis, 2 bad input, 1 anything else.
pub fn exit_code(err: &anyhow::Error) -> u8 {
    if let Some(f) = err.downcast_ref::<RankFailure>() {
        return f.code;
    }
    if err.downcast_ref::<Interrupted>().is_some() {
        return crate::checkpoint::INTERRUPTED_EXIT;
    }
    if err.downcast_ref::<crate::AnalysisFailed>().is_some() {
        return crate::ANALYSIS_FAILED_EXIT;
    }
    if crate::is_usage_error(err) {
        2
    } else {
        1
    }
}

fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    // (the types sent are the checkpoints' own, which serialise to JSON)
    serde_json::to_vec(value).expect("serialisable")
}

fn decode<T: DeserializeOwned>(bytes: &[u8], what: &str) -> anyhow::Result<T> {
    serde_json::from_slice(bytes)
        .map_err(|e| anyhow::anyhow!("a message between the ranks ({what}) does not decode: {e}"))
}

/// The ranks agree on the outcome of a step each took alone: if any
/// failed, every rank gets a [`RankFailure`] with the largest exit code,
/// and rank 0's message says which ranks failed and why; otherwise every
/// rank keeps its own result. One process: `local` as it is.
pub fn agree<T>(g: &dyn Group, local: anyhow::Result<T>) -> anyhow::Result<T> {
    if g.size() == 1 || local.as_ref().is_err_and(is_agreed) {
        return local;
    }
    let code = local.as_ref().err().map_or(0, |e| exit_code(e).max(1));
    let worst = g.max_u64(&[u64::from(code)], Channel::Control)[0];
    if worst == 0 {
        return local;
    }
    Err(failure(g, local.err(), worst as u8))
}

/// True for the errors that every rank of a job has at the same time,
/// because the ranks decided on them together: a [`RankFailure`], the
/// interruption that the ranks agreed to act on, and a failure reported by
/// the deep sampler's pooling ([`GroupPool`]). They need no agreement.
pub fn is_agreed(err: &anyhow::Error) -> bool {
    err.is::<RankFailure>()
        || err.is::<Interrupted>()
        || err
            .chain()
            .any(|e| matches!(e.downcast_ref::<StudyError>(), Some(StudyError::Part(_))))
}

/// The [`RankFailure`] of code `code` after some rank failed with `err`
/// (None on the ranks that did not): gathers the messages to rank 0.
fn failure(g: &dyn Group, err: Option<anyhow::Error>, code: u8) -> anyhow::Error {
    let text = err.map_or(String::new(), |e| format!("{e:#}"));
    let message = match g.gather_bytes(text.into_bytes(), Channel::Control) {
        Some(all) => {
            // "rank 1: …" per failure, the ranks with the same one together
            let mut by_text: Vec<(String, Vec<usize>)> = Vec::new();
            for (r, m) in all.iter().enumerate().filter(|(_, m)| !m.is_empty()) {
                let m = String::from_utf8_lossy(m).into_owned();
                match by_text.iter_mut().find(|(t, _)| *t == m) {
                    Some((_, ranks)) => ranks.push(r),
                    None => by_text.push((m, vec![r])),
                }
            }
            by_text
                .iter()
                .map(|(m, ranks)| {
                    let list: Vec<String> = ranks.iter().map(|r| r.to_string()).collect();
                    let s = if ranks.len() > 1 { "s" } else { "" };
                    format!("rank{s} {}: {m}", list.join(", "))
                })
                .collect::<Vec<_>>()
                .join("; ")
        }
        None => String::new(),
    };
    anyhow::Error::new(RankFailure { code, message })
}

/// What the ranks agreed on after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Agreed {
    /// The run is complete.
    pub done: bool,
    /// Some rank saw SIGINT/SIGTERM (or the flag given).
    pub interrupted: bool,
    /// Rank 0's checkpoint clock says a checkpoint is due.
    pub due: bool,
}

/// The status after a step ([`agree`] plus the flags, in one all-reduce):
/// `done` the step's outcome, `interrupted` this rank's flag, `due`
/// rank 0's checkpoint clock.
pub fn agree_step(
    g: &dyn Group,
    done: anyhow::Result<bool>,
    interrupted: bool,
    due: bool,
) -> anyhow::Result<Agreed> {
    if g.size() == 1 || done.as_ref().is_err_and(is_agreed) {
        return Ok(Agreed {
            done: done?,
            interrupted,
            due,
        });
    }
    let code = done.as_ref().err().map_or(0, |e| exit_code(e).max(1));
    let d = matches!(done, Ok(true));
    let v = g.max_u64(
        &[
            u64::from(code),
            u64::from(interrupted),
            u64::from(due && g.is_root()),
            u64::from(d),
            u64::from(!d),
        ],
        Channel::Control,
    );
    if v[0] > 0 {
        return Err(failure(g, done.err(), v[0] as u8));
    }
    if v[3] == 1 && v[4] == 1 {
        // a bug: the steps depend on the plan and the point only
        return Err(anyhow::anyhow!(
            "the ranks are out of step (some completed the run, others did not)"
        ));
    }
    Ok(Agreed {
        done: v[3] == 1,
        interrupted: v[1] == 1,
        due: v[2] == 1,
    })
}

/// Rank 0's `value` (None elsewhere) on every rank, or rank 0's error on
/// every rank (agreed: the other ranks end with the same exit code).
pub fn share<T: Serialize + DeserializeOwned>(
    g: &dyn Group,
    value: Option<anyhow::Result<T>>,
    ch: Channel,
) -> anyhow::Result<T> {
    let nothing = || Err(anyhow::anyhow!("rank 0 has nothing to share"));
    if g.size() == 1 {
        return value.unwrap_or_else(nothing);
    }
    let mine = if g.is_root() {
        value.unwrap_or_else(nothing).map(|v| Some(encode(&v)))
    } else {
        Ok(None)
    };
    let bytes = agree(g, mine)?;
    decode(
        &g.broadcast_bytes(bytes.unwrap_or_default(), ch),
        "shared value",
    )
}

/// Every rank's `local`, joined on rank 0 by `join` (None on the other
/// ranks); every rank gets the same Ok/Err. One process: `local` itself.
pub fn gather_join<T: Serialize + DeserializeOwned>(
    g: &dyn Group,
    local: T,
    join: impl FnOnce(Vec<T>) -> Result<T, StudyError>,
    ch: Channel,
) -> anyhow::Result<Option<T>> {
    if g.size() == 1 {
        return Ok(Some(local));
    }
    let joined = match g.gather_bytes(encode(&local), ch) {
        Some(all) => all
            .iter()
            .map(|b| decode::<T>(b, "part of a run"))
            .collect::<anyhow::Result<Vec<T>>>()
            .and_then(|parts| Ok(join(parts)?))
            .map(Some),
        None => Ok(None),
    };
    agree(g, joined)
}

/// Rank r's part of rank 0's `parts` (one per rank, in rank order; None
/// elsewhere), or rank 0's error on every rank.
pub fn scatter<T: Serialize + DeserializeOwned>(
    g: &dyn Group,
    parts: Option<anyhow::Result<Vec<T>>>,
    ch: Channel,
) -> anyhow::Result<T> {
    if g.size() == 1 {
        return match parts {
            Some(Ok(p)) => p
                .into_iter()
                .next()
                .ok_or_else(|| anyhow::anyhow!("nothing to scatter")),
            Some(Err(e)) => Err(e),
            None => Err(anyhow::anyhow!("nothing to scatter")),
        };
    }
    let encoded = match parts {
        Some(Ok(p)) if g.is_root() => Ok(Some(p.iter().map(encode).collect::<Vec<_>>())),
        Some(Err(e)) if g.is_root() => Err(e),
        _ => Ok(None),
    };
    let encoded = agree(g, encoded)?;
    decode(&g.scatter_bytes(encoded, ch), "share of a checkpoint")
}

/// The payload of a `cool` or `tail` checkpoint: where the run writes and
/// the state of its replicas.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunCheckpoint<R> {
    /// The outputs (the same files after a resume).
    pub outputs: crate::driver::RunOutputs,
    /// The run's replicas.
    pub run: R,
}

/// This rank's share of the replica checkpoint `body` that rank 0 read
/// from `path` (None elsewhere): rank 0 decodes it, splits its replicas
/// (`replicas` of them) into the ranks' blocks with `split` and scatters
/// them, whatever the number of ranks when it was written; `quiet` hides
/// the progress bar of the resumed run.
pub fn scatter_checkpoint<R: Serialize + DeserializeOwned>(
    g: &dyn Group,
    path: &std::path::Path,
    body: Option<&[u8]>,
    quiet: bool,
    replicas: impl FnOnce(&R) -> usize,
    split: impl FnOnce(R, &[std::ops::Range<usize>]) -> Result<Vec<R>, StudyError>,
) -> anyhow::Result<RunCheckpoint<R>> {
    let shares = body.map(|body| -> anyhow::Result<Vec<RunCheckpoint<R>>> {
        let cp: RunCheckpoint<R> = crate::checkpoint::decode(path, body)?;
        let outputs = cp.outputs.resumed(path, quiet);
        let blocks = blocks(g, replicas(&cp.run))?;
        Ok(split(cp.run, &blocks)?
            .into_iter()
            .map(|run| RunCheckpoint {
                outputs: outputs.clone(),
                run,
            })
            .collect())
    });
    scatter(g, shares, Channel::Checkpoints)
}

/// The static replica blocks of the ranks ([`granular_studies::parts::block`]:
/// equal sizes ±1, contiguous, rank order = replica order); refused with a
/// usage error if there are more ranks than replicas.
pub fn blocks(g: &dyn Group, replicas: usize) -> anyhow::Result<Vec<std::ops::Range<usize>>> {
    let n = g.size();
    if n > replicas {
        return Err(crate::usage(format!(
            "{n} MPI ranks but --replicas {replicas}: every rank needs at least one replica \
             (start at most {replicas} ranks, or raise --replicas)"
        )));
    }
    Ok((0..n)
        .map(|r| granular_studies::parts::block(replicas, n, r))
        .collect())
}

/// This rank's block of the `replicas` (see [`blocks`]).
pub fn block_of(g: &dyn Group, replicas: usize) -> anyhow::Result<std::ops::Range<usize>> {
    Ok(blocks(g, replicas)?.swap_remove(g.rank()))
}

/// The bytes received from other ranks so far, summed over the ranks and
/// per channel, as the `timing.mpi` block of the JSON documents (None for
/// one process: the documents are then exactly the single-process ones).
pub fn traffic(g: &dyn Group) -> Option<serde_json::Value> {
    if g.size() == 1 {
        return None;
    }
    let total = g.sum_u64(&g.bytes(), Channel::Control);
    let mut per = serde_json::Map::new();
    for (ch, b) in Channel::ALL.iter().zip(&total) {
        per.insert(ch.name().into(), (*b).into());
    }
    per.insert("total".into(), total.iter().sum::<u64>().into());
    Some(serde_json::json!({
        "ranks": g.size(),
        "bytes_received": per,
    }))
}

/// The deep sampler's pooling over the ranks ([`ReplicaPool`]): the
/// ranks' pilot data are gathered to rank 0, pooled there in replica
/// order ([`PilotData::pool`]) and the pooled data broadcast, so every
/// rank places the same levels. A failure of any rank reaches all.
pub struct GroupPool<'a> {
    /// The ranks.
    pub group: &'a dyn Group,
    /// The replicas of the run.
    pub replicas: usize,
}

impl ReplicaPool for GroupPool<'_> {
    fn pool(&mut self, local: Result<PilotData, StudyError>) -> Result<PooledPilot, StudyError> {
        let g = self.group;
        if g.size() == 1 {
            return PilotData::pool(vec![local?], self.replicas);
        }
        let local: Result<PilotData, String> = local.map_err(|e| e.to_string());
        let pooled = g.gather_bytes(encode(&local), Channel::Pilots).map(|all| {
            let mut parts = Vec::with_capacity(all.len());
            let mut errors = Vec::new();
            for (r, b) in all.iter().enumerate() {
                match decode::<Result<PilotData, String>>(b, "pilot data") {
                    Ok(Ok(p)) => parts.push(p),
                    Ok(Err(e)) => errors.push(format!("rank {r}: {e}")),
                    Err(e) => errors.push(format!("rank {r}: {e}")),
                }
            }
            if errors.is_empty() {
                PilotData::pool(parts, self.replicas).map_err(|e| format!("rank 0: {e}"))
            } else {
                Err(errors.join("; "))
            }
        });
        let bytes = g.broadcast_bytes(
            pooled.map(|p| encode(&p)).unwrap_or_default(),
            Channel::Pilots,
        );
        decode::<Result<PooledPilot, String>>(&bytes, "pooled pilot data")
            .map_err(|e| e.to_string())
            .and_then(|r| r)
            .map_err(StudyError::Part)
    }
}

/// The launcher's process count, if this process was started by an MPI
/// launcher, from its environment variables (`OMPI_COMM_WORLD_SIZE`: Open
/// MPI's `mpirun`; `PMI_SIZE`: MPICH/Hydra, Slurm's `srun --mpi=pmi2`;
/// `PMIX_RANK`: PMIx launchers such as `srun --mpi=pmix`, size unknown: 1);
/// `GRANULAR_MPI=0` says no, whatever the environment.
pub fn launcher_size() -> Option<usize> {
    if std::env::var("GRANULAR_MPI").is_ok_and(|v| v == "0") {
        return None;
    }
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"]
        .iter()
        .find_map(|v| std::env::var(v).ok()?.parse().ok())
        .or_else(|| std::env::var("PMIX_RANK").is_ok().then_some(1))
}

/// The group of this process: the MPI job it was launched in (feature
/// `mpi`), else this process alone. Without the feature, a process that is
/// one of several started by an MPI launcher is refused (every one would
/// run the whole job and write the same files).
pub fn join() -> anyhow::Result<Box<dyn Group>> {
    #[cfg(feature = "mpi")]
    if launcher_size().is_some() || std::env::var("GRANULAR_MPI").is_ok_and(|v| v == "1") {
        let g = mpi::MpiGroup::init()?;
        RANK.store(g.rank(), Ordering::Relaxed);
        return Ok(Box::new(g));
    }
    #[cfg(not(feature = "mpi"))]
    if let Some(n) = launcher_size().filter(|&n| n > 1) {
        return Err(crate::usage(format!(
            "this granular was built without MPI support but runs as one of {n} processes of an \
             MPI launcher: each would run the whole job and write the same files; build it with \
             `cargo build --release --features mpi`, or start one process"
        )));
    }
    Ok(Box::new(Solo))
}
