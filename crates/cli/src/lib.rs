//! # granular-cli
//!
//! The `granular` command-line interface. This crate is the only place in the
//! workspace that prints. Each subcommand lives in its own module with a
//! `clap::Args` struct and a `run` function returning `anyhow::Result<()>`.
//!
//! Exit codes: 0 success; 1 any other failure (also a failed validation
//! case); 2 bad input (usage errors, any library `ParameterError`, or a
//! [`UsageError`]), refused before a run starts where it can be seen then;
//! 3 the run completed and its trace was written, but its analysis failed
//! ([`AnalysisFailed`], e.g. an empty Haff-fit window); 130 interrupted
//! (SIGINT/SIGTERM) after the partial results and a checkpoint were written.
//!
//! With the feature `mpi`, `cool`, `tail` and `resume` started by an MPI
//! launcher split their replicas over the ranks ([`ranks`]); every rank
//! ends with the same exit code, and rank 0 alone prints.

/// `println!` that ignores a closed standard output (`granular tail | head
/// -3`): the run goes on and writes its files; only summary lines are lost
/// (`println!` would panic on the broken pipe).
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

pub mod arrays;
pub mod bench;
pub mod checkpoint;
pub mod common;
pub mod cool;
pub mod driver;
pub mod figures;
pub mod md;
pub mod md_cooling;
mod md_fit;
pub mod output;
pub mod phase;
mod phase_plot;
pub mod plot;
pub mod ranks;
pub mod resources;
pub mod survey;
pub mod tail;
pub mod validate;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// An invalid command-line input: reported with exit code 2.
///
/// Commands return it (inside `anyhow::Error`) for bad input that clap cannot
/// see, e.g. inconsistent flag combinations or an unwritable output path.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// A run that completed, with its trace written, whose analysis failed:
/// reported with exit code [`ANALYSIS_FAILED_EXIT`].
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct AnalysisFailed(pub String);

/// Exit code of a completed run whose analysis failed (outputs written).
pub const ANALYSIS_FAILED_EXIT: u8 = 3;

/// Returns a [`UsageError`] as an `anyhow::Error`.
pub fn usage(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(UsageError(msg.into()))
}

/// Top-level command line.
#[derive(Debug, Parser)]
#[command(
    name = "granular",
    version,
    about = "Kinetic theory of granular gases: exact DSMC, event-driven MD, similarity analysis"
)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Free cooling: T(t), a2(t), the Haff fit of A, compared with kinetic theory.
    #[command(allow_negative_numbers = true)]
    Cool(cool::CoolArgs),
    /// Scaled HCS / white-noise steady state: a2, a3, A = ζ/√T, ζ/ω and φ(z) deep into the tail.
    Tail(tail::TailArgs),
    /// Event-driven MD of inelastic hard disks/spheres: the paper's circle with a thermal wall, or the periodic box.
    Md(md::MdArgs),
    /// The MD cooling study: A_MD/A_Enskog split into collision frequency (χ) and loss per collision (molecular chaos), pre-collision correlations, flow-mode energy, against L/L_c, η and r.
    MdCooling(md_cooling::MdCoolingArgs),
    /// The granular phase diagram: a sweep of cooling MD runs over 1 − r and X = ρLa^(d−1), classified into gas, clusters and collapse, with fitted boundaries.
    #[command(allow_negative_numbers = true)]
    Phase(phase::PhaseArgs),
    /// Continue a checkpointed run (written by --checkpoint or on Ctrl-C).
    Resume(ResumeArgs),
    /// The tail survey: the asymptote of the high-energy tail over the collision model, d and r (deep `tail` runs), against exact theory, with seed-scatter checks; resumable.
    #[command(allow_negative_numbers = true)]
    TailSurvey(survey::SurveyArgs),
    /// Validation suite: DSMC vs EDMD vs kinetic theory, the paper's experiments (report.md, report.json, figures).
    Validate(validate::ValidateArgs),
    /// Throughput benchmarks: `bench dsmc` (collisions per second of the DSMC engine) and `bench md` (the event-driven MD).
    #[command(subcommand)]
    Bench(bench::BenchCommand),
}

/// Flags of `granular resume`.
#[derive(Debug, clap::Args)]
pub struct ResumeArgs {
    /// The checkpoint file.
    pub file: std::path::PathBuf,
    /// Worker threads (default: all cores). Does not change the result.
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar (whatever the interrupted run had).
    #[arg(long)]
    pub quiet: bool,
}

/// Continues the run stored in a checkpoint (read by rank 0 alone in an
/// MPI job, which shares the replicas out over the ranks).
pub(crate) fn resume(a: ResumeArgs, g: &dyn ranks::Group) -> anyhow::Result<()> {
    let threads = ranks::agree(g, common::threads(a.threads))?;
    let read = g.is_root().then(|| checkpoint::read_raw(&a.file));
    let (command, body) = match read {
        Some(Ok((c, b))) => (Ok(c), Some(b)),
        Some(Err(e)) => (Err(e), None),
        None => (Ok(String::new()), None),
    };
    let command: String = ranks::share(g, g.is_root().then_some(command), ranks::Channel::Setup)?;
    let body = body.as_deref();
    match command.as_str() {
        "cool" => cool::resume(&a.file, body, threads, a.quiet, g),
        "tail" => tail::resume(&a.file, body, threads, a.quiet, g),
        "phase" => phase::resume(&a.file, body, threads, a.quiet, g),
        "md" if g.size() == 1 => md::resume(&a.file, body.unwrap_or_default(), a.quiet),
        "md" => Err(not_distributed("resume of an md run")),
        other => Err(usage(format!(
            "checkpoint {} is of command `{other}`, which cannot be resumed by this build",
            a.file.display()
        ))),
    }
}

/// The refusal of a command that does not split over MPI ranks.
fn not_distributed(what: &str) -> anyhow::Error {
    usage(format!(
        "{what} is not distributed over MPI ranks (only cool, tail, phase and their resume are): \
         start it as one process"
    ))
}

/// True if the error is the user's input (exit code 2).
pub(crate) fn is_usage_error(err: &anyhow::Error) -> bool {
    use granular_similarity::SimilarityError;
    use granular_studies::StudyError;
    err.chain().any(|e| {
        e.is::<UsageError>()
            || e.is::<granular_kinetics::ParameterError>()
            || matches!(
                e.downcast_ref::<SimilarityError>(),
                Some(SimilarityError::Parameter(_)) | Some(SimilarityError::InvalidInput(_))
            )
            || matches!(
                e.downcast_ref::<StudyError>(),
                Some(StudyError::Parameter(_))
                    | Some(StudyError::Analysis(SimilarityError::Parameter(_)))
                    | Some(StudyError::Analysis(SimilarityError::InvalidInput(_)))
            )
    })
}

/// Runs the command line from `std::env::args` and maps errors to exit
/// codes; in an MPI job (feature `mpi`) every rank runs it, rank 0 alone
/// prints, and all end with the same code.
pub fn main_entry() -> ExitCode {
    let g = match ranks::join() {
        Ok(g) => g,
        Err(e) => {
            eprintln!("error: {e:#}");
            return ExitCode::from(ranks::exit_code(&e));
        }
    };
    let g = g.as_ref();
    // every rank must run the same command line (rank 0's is checked)
    let args: Vec<String> = std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    if let Err(e) = same_arguments(g, &args) {
        return report(g, e);
    }
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            if g.is_root() {
                let _ = e.print();
            }
            return ExitCode::from(code);
        }
    };
    match run(cli, g) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => report(g, err),
    }
}

/// Refuses a job whose ranks were started with different command lines
/// (rank 0's is shared; a rank whose own differs says so).
fn same_arguments(g: &dyn ranks::Group, args: &[String]) -> anyhow::Result<()> {
    if g.size() == 1 {
        return Ok(());
    }
    let root: Vec<String> = ranks::share(g, Some(Ok(args.to_vec())), ranks::Channel::Setup)?;
    let mine = if root == args {
        Ok(())
    } else {
        Err(usage(format!(
            "started with other arguments than rank 0 ({args:?} instead of {root:?}): every rank \
             of the job must run the same command line"
        )))
    };
    ranks::agree(g, mine)
}

/// Prints `err` (rank 0; another rank only if the error is its own and
/// not agreed: then it aborts the job) and returns its exit code.
fn report(g: &dyn ranks::Group, err: anyhow::Error) -> ExitCode {
    let code = ranks::exit_code(&err);
    let agreed = g.size() == 1 || ranks::is_agreed(&err);
    if g.is_root() || !agreed {
        let rank = if g.size() > 1 {
            format!("rank {}: ", g.rank())
        } else {
            String::new()
        };
        if let Some(i) = err.downcast_ref::<checkpoint::Interrupted>() {
            eprintln!("{i}");
        } else if let Some(a) = err.downcast_ref::<AnalysisFailed>() {
            eprintln!("error: {rank}{a}");
        } else if err.is::<ranks::RankFailure>() {
            eprintln!("error: {err}");
        } else {
            eprintln!("error: {rank}{err:#}");
        }
    }
    if !agreed {
        // the other ranks do not know: end the job rather than let them wait
        g.abort(code);
    }
    ExitCode::from(code)
}

/// Dispatches a parsed command line (`g`: the ranks of an MPI job, or this
/// process alone).
pub fn run(cli: Cli, g: &dyn ranks::Group) -> anyhow::Result<()> {
    if matches!(
        cli.command,
        Command::Cool(_)
            | Command::Tail(_)
            | Command::Md(_)
            | Command::Phase(_)
            | Command::Resume(_)
            | Command::TailSurvey(_)
    ) {
        // from the start: a Ctrl-C while the run is being set up is acted on
        // at its first step (partial results, checkpoint), not lost
        checkpoint::install_interrupt_handler();
    }
    let distributed = matches!(
        cli.command,
        Command::Cool(_)
            | Command::Tail(_)
            | Command::Phase(_)
            | Command::Resume(_)
            | Command::TailSurvey(_)
    );
    if g.size() > 1 && !distributed {
        let what = match &cli.command {
            Command::Md(_) => "granular md",
            Command::Validate(_) => "granular validate",
            Command::MdCooling(_) => "granular md-cooling",
            _ => "granular bench",
        };
        return ranks::agree(g, Err(not_distributed(what)));
    }
    match cli.command {
        Command::Cool(a) => cool::run(a, g),
        Command::Resume(a) => resume(a, g),
        Command::Tail(a) => tail::run(a, g),
        Command::TailSurvey(a) => survey::run(a, g),
        Command::Md(a) => md::run(a),
        Command::MdCooling(a) => md_cooling::run(a),
        Command::Phase(a) => phase::run_cli(a, g),
        Command::Validate(a) => validate::run(a),
        Command::Bench(b) => bench::run(b),
    }
}
