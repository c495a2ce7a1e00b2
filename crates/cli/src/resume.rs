//! `granular resume FILE`: continues the run of a checkpoint (written by
//! `--checkpoint` or on Ctrl-C), whatever command wrote it.

use crate::driver::{ResumeOverrides, RunOutputs};
use crate::error::usage;
use crate::{common, ranks};
use granular_studies::catalog::IntoOutput;
use granular_studies::exec::group::{Channel, Group};
use granular_studies::exec::replicas::{ReplicaJob, ReplicaRun};
use granular_studies::exec::{checkpoint, ExecError, Job};
use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant};

/// Flags of `granular resume`.
#[derive(Debug, clap::Args)]
pub struct ResumeArgs {
    /// The checkpoint file.
    pub file: std::path::PathBuf,
    /// Worker threads (default: all cores). Does not change the result.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Outputs instead of those the checkpoint names (`--json`, `--csv`,
    /// `--npz`); `--quiet`: no progress bar, whatever the interrupted run had.
    #[command(flatten)]
    pub outputs: common::OutputArgs,
    /// Later checkpoints to FILE (default: the file resumed from, so that a
    /// checkpoint moved elsewhere never writes back to its old place).
    #[arg(long, value_name = "FILE")]
    pub checkpoint: Option<std::path::PathBuf>,
    /// Seconds between periodic checkpoints (default: the run's).
    #[arg(long, value_name = "SECONDS")]
    pub checkpoint_every: Option<f64>,
}

/// A run restored from its checkpoint: the job of its command, ready to be
/// driven to its end ([`Resumed::finish`]). `granular resume` is
/// [`restore`] then `finish`; the two are apart so that the decoders and
/// the restore checks can be exercised on their own (tests/fuzz_checkpoint.rs
/// steps the restored jobs with a time budget: [`Resumed::step_for`]).
pub trait Resumed {
    /// Runs the job to its end (checkpointing, interruptible), then writes
    /// its `outputs` (rank 0).
    fn finish(self: Box<Self>, outputs: RunOutputs, g: &dyn Group) -> anyhow::Result<()>;
    /// Steps the job until it is done or `budget` is spent: true when done.
    fn step_for(&mut self, budget: Duration) -> Result<bool, ExecError>;
    /// The document: the completed run's when `done`, else the partial one.
    fn document(self: Box<Self>, done: bool) -> Result<Value, ExecError>;
    /// The memory the restored run is estimated to hold at most, in bytes
    /// ([`Job::memory_estimate`]; what the restore checked against the
    /// machine's).
    fn memory_estimate(&self) -> f64;
}

/// A restored run of any command.
pub type Restored<'g> = Box<dyn Resumed + 'g>;

/// A command's end of a run: drives the job to its end and writes its
/// outputs.
pub type FinishFn<J> = fn(J, RunOutputs, &dyn Group) -> anyhow::Result<()>;

/// A command's restored job with what `granular resume` does at its end:
/// the [`Resumed`] of every command.
pub struct Restoring<J> {
    /// The job.
    pub job: J,
    /// Drives it to its end and writes its outputs (the command's own).
    pub finish: FinishFn<J>,
    /// The document of the completed job.
    pub final_document: fn(J) -> Result<Value, ExecError>,
}

impl<J: Job> Resumed for Restoring<J> {
    fn finish(self: Box<Self>, outputs: RunOutputs, g: &dyn Group) -> anyhow::Result<()> {
        (self.finish)(self.job, outputs, g)
    }
    fn step_for(&mut self, budget: Duration) -> Result<bool, ExecError> {
        step_for(&mut self.job, budget)
    }
    fn document(self: Box<Self>, done: bool) -> Result<Value, ExecError> {
        if done {
            (self.final_document)(self.job)
        } else {
            Job::document(&self.job)
        }
    }
    fn memory_estimate(&self) -> f64 {
        self.job.memory_estimate()
    }
}

/// Decodes and checks a checkpoint (`path`; `read`: the file as rank 0
/// read it, None on the other ranks) and restores its run on `threads`
/// threads per rank with the outputs it writes.
pub type RestoreFn = for<'g> fn(
    &Path,
    Option<&checkpoint::Read>,
    usize,
    &ResumeOverrides,
    &'g dyn Group,
) -> anyhow::Result<(Restored<'g>, RunOutputs)>;

/// How the checkpoints of one command are restored (the commands' list:
/// [`crate::RESUMABLE`], given to [`restore`]; each command's file defines
/// its entry, so this file names no command).
pub struct Resumable {
    /// The command that writes the checkpoints.
    pub command: &'static str,
    /// Whether an MPI job can resume it.
    pub distributed: bool,
    /// Its restore.
    pub restore: RestoreFn,
}

/// A restored replica run (`cool`, `tail`) with its command's `finish`;
/// its final document is its completed run's ([`IntoOutput`]).
pub fn restoring_replicas<'g, R>(
    job: ReplicaJob<R, &'g dyn Group>,
    finish: FinishFn<ReplicaJob<R, &'g dyn Group>>,
) -> Restored<'g>
where
    R: ReplicaRun + 'g,
    R::Finished: IntoOutput,
{
    Box::new(Restoring {
        job,
        finish,
        final_document: |j| Ok(j.finish()?.expect("one process").into_output().document),
    })
}

/// Steps `job` until it is done or `budget` is spent: true when done (the
/// steps adapt to the measured speed, as the executor's do).
pub fn step_for<J: Job>(job: &mut J, budget: Duration) -> Result<bool, ExecError> {
    let start = Instant::now();
    let mut work = job.initial_work();
    loop {
        let t0 = Instant::now();
        if job.step(job.plan(work))? {
            return Ok(true);
        }
        if start.elapsed() > budget {
            return Ok(false);
        }
        work = granular_studies::pacing::next_work(work, t0.elapsed().as_secs_f64());
    }
}

/// Reads the checkpoint of `a` (rank 0 alone in an MPI job, which shares
/// the replicas out over the ranks) and restores its run with the entry of
/// its command in `commands` ([`crate::RESUMABLE`]) with the outputs
/// it writes (`a`'s overrides applied): every check of the file, of its
/// payload and of the state it holds, before any work.
pub fn restore<'g>(
    a: &ResumeArgs,
    commands: &[Resumable],
    g: &'g dyn Group,
) -> anyhow::Result<(Restored<'g>, RunOutputs)> {
    let threads = ranks::agree(g, common::threads(a.threads))?;
    let read = g.is_root().then(|| checkpoint::read(&a.file));
    let (command, read) = match read {
        Some(Ok(r)) => (Ok(r.command.clone()), Some(r)),
        Some(Err(e)) => (Err(anyhow::Error::new(e)), None),
        None => (Ok(String::new()), None),
    };
    let command: String = ranks::share(g, g.is_root().then_some(command), Channel::Setup)?;
    let over = ResumeOverrides {
        outputs: a.outputs.clone(),
        checkpoint: a.checkpoint.clone(),
        checkpoint_every: a.checkpoint_every,
    };
    let Some(entry) = commands.iter().find(|r| r.command == command) else {
        return Err(usage(format!(
            "checkpoint {} is of command `{command}`, which cannot be resumed by this build",
            a.file.display()
        )));
    };
    if g.size() > 1 && !entry.distributed {
        return Err(crate::error::not_distributed(&format!(
            "resume of an {command} run"
        )));
    }
    (entry.restore)(&a.file, read.as_ref(), threads, &over, g)
}

/// A checkpoint refused by the restore checks behind its decoder (a state
/// that does not fit its study, an input out of range): the error, with
/// "checkpoint FILE refused" in front where its message does not name the
/// file (its exit code is the error's).
pub fn refused(path: &std::path::Path, e: impl Into<anyhow::Error>) -> anyhow::Error {
    let e = e.into();
    let name = path.display().to_string();
    if format!("{e:#}").contains(&name) {
        e
    } else {
        e.context(format!("checkpoint {name} refused"))
    }
}

/// Continues the run stored in a checkpoint: [`restore`], then
/// [`Resumed::finish`].
pub fn run(a: ResumeArgs, commands: &[Resumable], g: &dyn Group) -> anyhow::Result<()> {
    let (job, outputs) = restore(&a, commands, g)?;
    job.finish(outputs, g)
}
