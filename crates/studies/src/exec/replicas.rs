//! The runs of independent replicas (free cooling, the steady states) as
//! the executor drives them: one generic job ([`ReplicaJob`]) over any run
//! that implements [`ReplicaRun`]. In an MPI job each rank runs a static
//! block of the replicas ([`group::block_of`]); checkpoints gather the
//! blocks' states to rank 0 and join them in replica order, a resumed run
//! splits them into the blocks of the ranks it has then, and the documents
//! join the blocks' accumulators ([`crate::parts`]) — so the results are the
//! single-process ones bit for bit whatever the number of ranks.

use super::checkpoint::{self, RunCheckpoint};
use super::group::{self, agree, gather_join, Channel, Group, GroupPool};
use super::resources::{check_dsmc_memory_block, dsmc_block_bytes, Held};
use super::{ExecError, Job};
use crate::StudyError;
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;
use std::ops::Range;
use std::path::Path;
use std::time::Instant;

/// A run of replicas that can be split into blocks (see the module docs).
pub trait ReplicaRun: Sized {
    /// The command (the checkpoint's header).
    const COMMAND: &'static str;
    /// The inputs.
    type Study: Clone + Serialize + DeserializeOwned;
    /// The checkpoint of a block (or of the whole run).
    type Checkpoint: Serialize + DeserializeOwned;
    /// The accumulators of a block, what it contributes to the result.
    type Part: Serialize + DeserializeOwned;
    /// What one step is told to do.
    type Plan: Copy + Serialize + DeserializeOwned;
    /// The completed run.
    type Finished;

    /// The replicas, the particles per replica and the dimension of a study.
    fn sizes(study: &Self::Study) -> (usize, usize, usize);
    /// The most tracers a replica of `study` holds (its population cap; 0
    /// without tracers), for the memory check.
    fn tracers(_study: &Self::Study) -> usize {
        0
    }
    /// The bytes of samples a replica of `study` holds, and those of the
    /// whole run on rank 0, for the memory check (a cooling run's traces;
    /// none by default).
    fn samples_held(_study: &Self::Study) -> (f64, f64) {
        (0.0, 0.0)
    }
    /// Starts the block `block` of the replicas of `study`.
    fn start(study: &Self::Study, block: Range<usize>) -> Result<Self, StudyError>;
    /// Restores a run (a block) from its checkpoint on `threads` threads.
    fn resume(cp: Self::Checkpoint, threads: usize) -> Result<Self, StudyError>;
    /// The replicas of a checkpoint's study.
    fn checkpoint_replicas(cp: &Self::Checkpoint) -> usize;
    /// The checkpoint split into blocks.
    fn split(
        cp: Self::Checkpoint,
        blocks: &[Range<usize>],
    ) -> Result<Vec<Self::Checkpoint>, StudyError>;
    /// The blocks' checkpoints joined in block order.
    fn join(cps: Vec<Self::Checkpoint>) -> Result<Self::Checkpoint, StudyError>;
    /// The blocks' parts joined in block order.
    fn join_parts(parts: Vec<Self::Part>) -> Result<Self::Part, StudyError>;
    /// The study.
    fn study(&self) -> &Self::Study;
    /// The replicas this run holds.
    fn block(&self) -> Range<usize>;
    /// The step of about `work` collisions per particle.
    fn plan(&self, work: f64) -> Self::Plan;
    /// Takes the step `plan` (`group`: for the collective steps); true when
    /// the run is complete.
    fn step(&mut self, plan: Self::Plan, group: &dyn Group) -> Result<bool, StudyError>;
    /// Fraction done.
    fn fraction_done(&self) -> f64;
    /// True where an exact checkpoint can be taken.
    fn at_exact_point(&self) -> bool;
    /// The checkpoint of this block (at an exact point).
    fn checkpoint(&self) -> Result<Self::Checkpoint, ExecError>;
    /// The accumulators of this block.
    fn part(&self) -> Self::Part;
    /// The document of the run so far from the whole run's `part` (partial
    /// results too), after `wall` seconds.
    fn document(&self, part: Self::Part, wall: f64) -> Value;
    /// The completed run from the whole run's `part`.
    fn finished(
        study: Self::Study,
        part: Self::Part,
        wall: f64,
        traffic: Option<Value>,
    ) -> Result<Self::Finished, StudyError>;
}

/// A replica run (in an MPI job: this rank's block) with the front end's
/// data that its checkpoints carry.
pub struct ReplicaJob<R: ReplicaRun, G: Group> {
    run: R,
    outputs: Value,
    start: Instant,
    group: G,
}

impl<R: ReplicaRun, G: Group> ReplicaJob<R, G> {
    /// Starts this rank's block of a new run of `study` (the memory check
    /// and the set-up agreed by all ranks); `outputs`: the front end's data.
    pub fn start(study: &R::Study, outputs: Value, group: G) -> Result<Self, ExecError> {
        let (replicas, particles, dim) = R::sizes(study);
        let block = group::block_of(&group, replicas)?;
        let run = agree(
            &group,
            check_dsmc_memory_block(&group, particles, &block, replicas, dim, held::<R>(study))
                .and_then(|()| Ok(R::start(study, block)?)),
        )?;
        Ok(Self {
            run,
            outputs,
            start: Instant::now(),
            group,
        })
    }

    /// Resumes this rank's share of a checkpoint read by rank 0 (`read`,
    /// None on the other ranks) on `threads` threads per rank, whatever the
    /// number of ranks when it was written.
    pub fn resume(
        read: Option<Result<RunCheckpoint<R::Checkpoint>, ExecError>>,
        threads: usize,
        group: G,
    ) -> Result<Self, ExecError> {
        let cp = group::scatter_checkpoint(&group, read, R::checkpoint_replicas, R::split)?;
        // the run restored, then the memory it will hold (its samples, say,
        // which grow after the restore) checked as a new run's
        let run = agree(
            &group,
            R::resume(cp.run, threads)
                .map_err(ExecError::from)
                .and_then(|run| {
                    let (replicas, particles, dim) = R::sizes(run.study());
                    let held = held::<R>(run.study());
                    check_dsmc_memory_block(&group, particles, &run.block(), replicas, dim, held)
                        .map(|()| run)
                }),
        )?;
        Ok(Self {
            run,
            outputs: cp.outputs,
            start: Instant::now(),
            group,
        })
    }

    /// The memory estimate of this rank's block, in bytes (what the check
    /// up front compares with the machine's memory).
    pub fn memory_estimate(&self) -> f64 {
        let study = self.run.study();
        let (replicas, particles, dim) = R::sizes(study);
        let block = self.run.block();
        dsmc_block_bytes(
            &self.group,
            particles,
            &block,
            replicas,
            dim,
            held::<R>(study),
        )
    }

    /// The run (this rank's block).
    pub fn run(&self) -> &R {
        &self.run
    }

    /// The study.
    pub fn study(&self) -> &R::Study {
        self.run.study()
    }

    /// The front end's data.
    pub fn outputs(&self) -> &Value {
        &self.outputs
    }

    /// The whole run's part: this rank's joined with the others' on rank 0
    /// (None on the other ranks; collective).
    fn whole_part(&self) -> Result<Option<R::Part>, ExecError> {
        gather_join(
            &self.group,
            self.run.part(),
            R::join_parts,
            Channel::Results,
        )
    }

    /// The completed run on rank 0 (None on the other ranks; collective).
    pub fn finish(self) -> Result<Option<R::Finished>, ExecError> {
        let study = self.run.study().clone();
        let whole = self.whole_part()?;
        drop(self.run);
        let traffic = group::traffic(&self.group);
        let wall = self.start.elapsed().as_secs_f64();
        let done = whole
            .map(|part| R::finished(study, part, wall, traffic))
            .transpose()
            .map_err(ExecError::from);
        agree(&self.group, done)
    }
}

impl<R: ReplicaRun, G: Group> Job for ReplicaJob<R, G> {
    const COMMAND: &'static str = R::COMMAND;
    type Plan = R::Plan;
    fn plan(&self, work: f64) -> R::Plan {
        self.run.plan(work)
    }
    fn step(&mut self, plan: R::Plan) -> Result<bool, ExecError> {
        Ok(self.run.step(plan, &self.group)?)
    }
    fn initial_work(&self) -> f64 {
        let (_, particles, _) = R::sizes(self.run.study());
        crate::pacing::first_step(particles * self.run.block().len())
    }
    fn fraction_done(&self) -> f64 {
        self.run.fraction_done()
    }
    fn at_exact_point(&self) -> bool {
        self.run.at_exact_point()
    }
    fn save(&self, path: &Path) -> Result<(), ExecError> {
        let g = &self.group;
        let local = agree(g, self.run.checkpoint())?;
        let run = gather_join(g, local, R::join, Channel::Checkpoints)?;
        let written = run.map_or(Ok(()), |run| {
            let payload = RunCheckpoint {
                outputs: self.outputs.clone(),
                run,
            };
            checkpoint::write(path, R::COMMAND, &payload)
        });
        agree(g, written)
    }
    fn document(&self) -> Result<Value, ExecError> {
        let wall = self.start.elapsed().as_secs_f64();
        let whole = self.whole_part()?;
        let traffic = group::traffic(&self.group);
        Ok(whole.map_or(Value::Null, |part| {
            super::with_traffic(self.run.document(part, wall), traffic)
        }))
    }
    fn group(&self) -> &dyn Group {
        &self.group
    }
    fn memory_estimate(&self) -> f64 {
        ReplicaJob::memory_estimate(self)
    }
}

/// What the replicas of a run of `study` hold besides their particles.
fn held<R: ReplicaRun>(study: &R::Study) -> Held {
    let (samples_per_replica, samples_whole) = R::samples_held(study);
    Held {
        tracers: R::tracers(study),
        samples_per_replica,
        samples_whole,
    }
}

/// The pooling of the deep sampler's pilot data over the ranks of `group`
/// for a run of `replicas` replicas.
pub fn pool(group: &dyn Group, replicas: usize) -> GroupPool<'_> {
    GroupPool { group, replicas }
}
