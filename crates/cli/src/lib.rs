//! # granular-cli
//!
//! The `granular` command-line interface. This crate is the only place in the
//! workspace that prints. Each subcommand lives in its own module with a
//! `clap::Args` struct and a `run` function returning `anyhow::Result<()>`.
//!
//! The commands translate: each maps its flags to a study's spec
//! (`granular_studies::cooling::CoolSpec`, `hcs::TailSpec`, `md::MdSpec`,
//! `phase::report::SweepOptions`), has the library's executor
//! ([`granular_studies::exec`]) run it with the terminal as monitor
//! ([`driver`]), prints a summary and writes the study's document and its
//! tables, arrays and figures. Exit codes: [`error`].
//!
//! With the feature `mpi`, `cool`, `tail`, `phase` and `resume` started by
//! an MPI launcher split their work over the ranks ([`ranks`]); every rank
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
pub mod common;
pub mod compare;
pub mod cool;
pub mod driver;
pub mod error;
pub mod interrupt;
pub mod md;
pub mod md_cooling;
pub mod output;
pub mod phase;
pub mod ranks;
pub mod resources;
pub mod resume;
pub mod survey;
pub mod tail;
pub mod validate;

pub use error::{usage, AnalysisFailed, UsageError};

use clap::{Parser, Subcommand};
use granular_studies::exec::group::{Channel, Group};
use granular_studies::exec::ExecError;
use std::process::ExitCode;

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
    Resume(resume::ResumeArgs),
    /// The tail survey: the asymptote of the high-energy tail over the collision model, d and r (deep `tail` runs), against exact theory, with seed-scatter checks; resumable.
    #[command(allow_negative_numbers = true)]
    TailSurvey(survey::SurveyArgs),
    /// Validation suite: DSMC vs EDMD vs kinetic theory, the paper's experiments (report.md, report.json, figures).
    Validate(validate::ValidateArgs),
    /// Throughput benchmarks: `bench dsmc` (collisions per second of the DSMC engine), `bench md` (the event-driven MD) and `bench compare` (both beside the reference codes).
    #[command(subcommand)]
    Bench(bench::BenchCommand),
}

/// The commands whose checkpoints `granular resume` restores (each
/// command's file defines its entry).
pub const RESUMABLE: &[resume::Resumable] = &[
    cool::RESUMABLE,
    tail::RESUMABLE,
    phase::RESUMABLE,
    md::RESUMABLE,
];

/// Runs the command line from `std::env::args` and maps errors to exit
/// codes; in an MPI job (feature `mpi`) every rank runs it, rank 0 alone
/// prints, and all end with the same code.
pub fn main_entry() -> ExitCode {
    let g = match ranks::join() {
        Ok(g) => g,
        Err(e) => {
            eprintln!("error: {e:#}");
            return ExitCode::from(error::exit_code(&e));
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
fn same_arguments(g: &dyn Group, args: &[String]) -> anyhow::Result<()> {
    if g.size() == 1 {
        return Ok(());
    }
    let root: Vec<String> = ranks::share(g, Some(Ok(args.to_vec())), Channel::Setup)?;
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
fn report(g: &dyn Group, err: anyhow::Error) -> ExitCode {
    let code = error::exit_code(&err);
    let exec = err.downcast_ref::<ExecError>();
    let agreed = g.size() == 1 || exec.is_some_and(ExecError::is_agreed);
    if g.is_root() || !agreed {
        let rank = if g.size() > 1 {
            format!("rank {}: ", g.rank())
        } else {
            String::new()
        };
        if let Some(ExecError::Interrupted(i)) = exec {
            eprintln!("{i}");
        } else if let Some(a) = err.downcast_ref::<AnalysisFailed>() {
            eprintln!("error: {rank}{a}");
        } else if let Some(ExecError::Ranks { .. }) = exec {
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
pub fn run(cli: Cli, g: &dyn Group) -> anyhow::Result<()> {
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
        interrupt::install_handler();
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
        return ranks::agree(g, Err(error::not_distributed(what)));
    }
    match cli.command {
        Command::Cool(a) => cool::run(a, g),
        Command::Resume(a) => resume::run(a, RESUMABLE, g),
        Command::Tail(a) => tail::run(a, g),
        Command::TailSurvey(a) => survey::run(a, g),
        Command::Md(a) => md::run(a),
        Command::MdCooling(a) => md_cooling::run(a),
        Command::Phase(a) => phase::run_cli(a, g),
        Command::Validate(a) => validate::run(a),
        Command::Bench(b) => bench::run(b),
    }
}
