//! The processes of a run: this one alone, or the ranks of an MPI job
//! (feature `mpi`), which split the replicas of `cool` and `tail` into
//! static blocks ([`crate::parts::block`]) and the runs of a `phase` sweep
//! by cost ([`crate::parts::balanced`]). The transport is the front end's
//! (the command's MPI ranks implement [`Group`]); what travels and how the
//! ranks stay in step is this module's.
//!
//! # How a distributed run proceeds
//! Every rank parses the same command line; rank 0 validates the
//! parameters and the outputs and shares the study, every rank runs its
//! block of replicas on its own cores (rayon), and the ranks move in
//! lockstep: rank 0 plans every step ([`super::Job::plan`]) and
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
//! holds what failed where (`rank 2: …`) and every rank ends with the same
//! exit code ([`ExecError::Ranks`]). An error that escapes this (a bug), or a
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

use super::checkpoint::RunCheckpoint;
use super::ExecError;
use crate::parts::{PilotData, PooledPilot, ReplicaPool};
use crate::StudyError;
use serde::{de::DeserializeOwned, Serialize};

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

    /// Its position in [`Channel::ALL`] (and in [`Group::bytes`]).
    pub fn index(self) -> usize {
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

/// A reference to a group is the group (so that a run can hold its group
/// by value: `&dyn Group` in the command, [`Solo`] in Python).
impl<T: Group + ?Sized> Group for &T {
    fn rank(&self) -> usize {
        (**self).rank()
    }
    fn size(&self) -> usize {
        (**self).size()
    }
    fn broadcast_bytes(&self, bytes: Vec<u8>, ch: Channel) -> Vec<u8> {
        (**self).broadcast_bytes(bytes, ch)
    }
    fn gather_bytes(&self, bytes: Vec<u8>, ch: Channel) -> Option<Vec<Vec<u8>>> {
        (**self).gather_bytes(bytes, ch)
    }
    fn scatter_bytes(&self, parts: Option<Vec<Vec<u8>>>, ch: Channel) -> Vec<u8> {
        (**self).scatter_bytes(parts, ch)
    }
    fn max_u64(&self, local: &[u64], ch: Channel) -> Vec<u64> {
        (**self).max_u64(local, ch)
    }
    fn sum_u64(&self, local: &[u64], ch: Channel) -> Vec<u64> {
        (**self).sum_u64(local, ch)
    }
    fn bytes(&self) -> [u64; 5] {
        (**self).bytes()
    }
    fn abort(&self, code: u8) -> ! {
        (**self).abort(code)
    }
}

fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    // (the types sent are the checkpoints' own, which serialise to JSON)
    serde_json::to_vec(value).expect("serialisable")
}

fn decode<T: DeserializeOwned>(bytes: &[u8], what: &str) -> Result<T, ExecError> {
    serde_json::from_slice(bytes).map_err(|e| {
        ExecError::Failed(format!(
            "a message between the ranks ({what}) does not decode: {e}"
        ))
    })
}

/// The ranks agree on the outcome of a step each took alone: if any
/// failed, every rank gets an [`ExecError::Ranks`] with the largest exit code,
/// and rank 0's message says which ranks failed and why; otherwise every
/// rank keeps its own result. One process: `local` as it is.
pub fn agree<T>(g: &dyn Group, local: Result<T, ExecError>) -> Result<T, ExecError> {
    if g.size() == 1 || local.as_ref().is_err_and(ExecError::is_agreed) {
        return local;
    }
    let code = local.as_ref().err().map_or(0, |e| e.exit_code().max(1));
    let worst = g.max_u64(&[u64::from(code)], Channel::Control)[0];
    if worst == 0 {
        return local;
    }
    Err(failure(g, local.err(), worst as u8))
}

/// The [`ExecError::Ranks`] of code `code` after some rank failed with
/// `err` (None on the ranks that did not): gathers the messages to rank 0.
fn failure(g: &dyn Group, err: Option<ExecError>, code: u8) -> ExecError {
    let text = err.map_or(String::new(), |e| e.full_message());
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
    ExecError::Ranks { code, message }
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
    done: Result<bool, ExecError>,
    interrupted: bool,
    due: bool,
) -> Result<Agreed, ExecError> {
    if g.size() == 1 || done.as_ref().is_err_and(ExecError::is_agreed) {
        return Ok(Agreed {
            done: done?,
            interrupted,
            due,
        });
    }
    let code = done.as_ref().err().map_or(0, |e| e.exit_code().max(1));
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
        return Err(ExecError::Failed(
            "the ranks are out of step (some completed the run, others did not)".into(),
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
    value: Option<Result<T, ExecError>>,
    ch: Channel,
) -> Result<T, ExecError> {
    let nothing = || Err(ExecError::Failed("rank 0 has nothing to share".into()));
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
) -> Result<Option<T>, ExecError> {
    if g.size() == 1 {
        return Ok(Some(local));
    }
    let joined = match g.gather_bytes(encode(&local), ch) {
        Some(all) => all
            .iter()
            .map(|b| decode::<T>(b, "part of a run"))
            .collect::<Result<Vec<T>, ExecError>>()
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
    parts: Option<Result<Vec<T>, ExecError>>,
    ch: Channel,
) -> Result<T, ExecError> {
    if g.size() == 1 {
        return match parts {
            Some(Ok(p)) => p
                .into_iter()
                .next()
                .ok_or_else(|| ExecError::Failed("nothing to scatter".into())),
            Some(Err(e)) => Err(e),
            None => Err(ExecError::Failed("nothing to scatter".into())),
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

/// This rank's share of the replica checkpoint that rank 0 read (`read`:
/// its payload on rank 0, None elsewhere): rank 0 splits its replicas
/// (`replicas` of them) into the ranks' blocks with `split` and scatters
/// them, whatever the number of ranks when it was written; the front
/// end's data travel with every share.
pub fn scatter_checkpoint<R: Serialize + DeserializeOwned>(
    g: &dyn Group,
    read: Option<Result<RunCheckpoint<R>, ExecError>>,
    replicas: impl FnOnce(&R) -> usize,
    split: impl FnOnce(R, &[std::ops::Range<usize>]) -> Result<Vec<R>, StudyError>,
) -> Result<RunCheckpoint<R>, ExecError> {
    let shares = read.map(|cp| -> Result<Vec<RunCheckpoint<R>>, ExecError> {
        let cp = cp?;
        let blocks = blocks(g, replicas(&cp.run))?;
        Ok(split(cp.run, &blocks)?
            .into_iter()
            .map(|run| RunCheckpoint {
                outputs: cp.outputs.clone(),
                run,
            })
            .collect())
    });
    scatter(g, shares, Channel::Checkpoints)
}

/// The static replica blocks of the ranks ([`crate::parts::block`]:
/// equal sizes ±1, contiguous, rank order = replica order); refused as bad
/// input if there are more ranks than replicas.
pub fn blocks(g: &dyn Group, replicas: usize) -> Result<Vec<std::ops::Range<usize>>, ExecError> {
    let n = g.size();
    if n > replicas {
        return Err(ExecError::Refused(format!(
            "{n} MPI ranks but --replicas {replicas}: every rank needs at least one replica \
             (start at most {replicas} ranks, or raise --replicas)"
        )));
    }
    Ok((0..n)
        .map(|r| crate::parts::block(replicas, n, r))
        .collect())
}

/// This rank's block of the `replicas` (see [`blocks`]).
pub fn block_of(g: &dyn Group, replicas: usize) -> Result<std::ops::Range<usize>, ExecError> {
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
