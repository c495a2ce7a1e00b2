//! `granular resume FILE`: continues the run of a checkpoint (written by
//! `--checkpoint` or on Ctrl-C), whatever command wrote it.

use crate::driver::RunOutputs;
use crate::error::usage;
use crate::{common, cool, md, phase, ranks, tail};
use granular_studies::cooling::CoolJob;
use granular_studies::exec::checkpoint;
use granular_studies::exec::group::{Channel, Group};
use granular_studies::hcs::HcsJob;
use granular_studies::md::MdJob;
use granular_studies::phase::sweep::SweepJob;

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
/// driven to its end ([`Restored::finish`]). `granular resume` is
/// [`restore`] then [`Restored::finish`]; the two are apart so that the
/// decoders and the restore checks can be exercised on their own
/// (tests/fuzz_checkpoint.rs steps the restored jobs with a time budget).
pub enum Restored<'g> {
    /// A `cool` run (this rank's block of its replicas).
    Cool(CoolJob<&'g dyn Group>),
    /// A `tail` run (this rank's block of its replicas).
    Tail(HcsJob<&'g dyn Group>),
    /// A `phase` sweep (this rank's share of its runs).
    Phase(SweepJob<&'g dyn Group>),
    /// An `md` run of disks (one process).
    Md2(MdJob<2>),
    /// An `md` run of spheres (one process).
    Md3(MdJob<3>),
}

impl Restored<'_> {
    /// Runs the job to its end (checkpointing, interruptible), then writes
    /// its `outputs` (rank 0).
    pub fn finish(self, outputs: RunOutputs, g: &dyn Group) -> anyhow::Result<()> {
        match self {
            Restored::Cool(job) => cool::finish(job, outputs, g),
            Restored::Tail(job) => tail::finish(job, outputs, g),
            Restored::Phase(job) => phase::finish(job, outputs, g),
            Restored::Md2(job) => md::finish(job, outputs),
            Restored::Md3(job) => md::finish(job, outputs),
        }
    }
}

/// Reads the checkpoint of `a` (rank 0 alone in an MPI job, which shares
/// the replicas out over the ranks) and restores its run with the outputs
/// it writes (`a`'s overrides applied): every check of the file, of its
/// payload and of the state it holds, before any work.
pub fn restore<'g>(a: &ResumeArgs, g: &'g dyn Group) -> anyhow::Result<(Restored<'g>, RunOutputs)> {
    let threads = ranks::agree(g, common::threads(a.threads))?;
    let read = g.is_root().then(|| checkpoint::read(&a.file));
    let (command, read) = match read {
        Some(Ok(r)) => (Ok(r.command.clone()), Some(r)),
        Some(Err(e)) => (Err(anyhow::Error::new(e)), None),
        None => (Ok(String::new()), None),
    };
    let command: String = ranks::share(g, g.is_root().then_some(command), Channel::Setup)?;
    let payload = read.as_ref().map(|r| r.payload.as_slice());
    let over = crate::driver::ResumeOverrides {
        outputs: a.outputs.clone(),
        checkpoint: a.checkpoint.clone(),
        checkpoint_every: a.checkpoint_every,
    };
    let file = &a.file;
    Ok(match command.as_str() {
        "cool" => {
            let (job, o) = cool::restore(file, payload, threads, &over, g)?;
            (Restored::Cool(job), o)
        }
        "tail" => {
            let (job, o) = tail::restore(file, payload, threads, &over, g)?;
            (Restored::Tail(job), o)
        }
        "phase" => {
            let payload = read.as_ref().map(|r| (r.format, r.payload.as_slice()));
            let (job, o) = phase::restore(file, payload, threads, &over, g)?;
            (Restored::Phase(job), o)
        }
        "md" if g.size() == 1 => {
            let r = read.expect("read by this process");
            md::restore(file, r.format, &r.payload, &over)?
        }
        "md" => return Err(crate::error::not_distributed("resume of an md run")),
        other => {
            return Err(usage(format!(
                "checkpoint {} is of command `{other}`, which cannot be resumed by this build",
                file.display()
            )))
        }
    })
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
/// [`Restored::finish`].
pub fn run(a: ResumeArgs, g: &dyn Group) -> anyhow::Result<()> {
    let (job, outputs) = restore(&a, g)?;
    job.finish(outputs, g)
}
