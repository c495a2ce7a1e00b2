//! `granular resume FILE`: continues the run of a checkpoint (written by
//! `--checkpoint` or on Ctrl-C), whatever command wrote it.

use crate::error::usage;
use crate::{common, cool, md, phase, ranks, tail};
use granular_studies::exec::checkpoint;
use granular_studies::exec::group::{Channel, Group};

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

/// Continues the run stored in a checkpoint (read by rank 0 alone in an
/// MPI job, which shares the replicas out over the ranks).
pub fn run(a: ResumeArgs, g: &dyn Group) -> anyhow::Result<()> {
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
    match command.as_str() {
        "cool" => cool::resume(&a.file, payload, threads, &over, g),
        "tail" => tail::resume(&a.file, payload, threads, &over, g),
        "phase" => phase::resume(
            &a.file,
            read.as_ref().map(|r| (r.format, r.payload.as_slice())),
            threads,
            &over,
            g,
        ),
        "md" if g.size() == 1 => {
            let r = read.expect("read by this process");
            md::resume(&a.file, r.format, &r.payload, &over)
        }
        "md" => Err(crate::error::not_distributed("resume of an md run")),
        other => Err(usage(format!(
            "checkpoint {} is of command `{other}`, which cannot be resumed by this build",
            a.file.display()
        ))),
    }
}
