//! The one executor of the long runs (`cool`, `tail`, `md`, `phase`), shared
//! by the command and the Python package: it steps a run, reports its
//! progress, writes periodic checkpoints, and on an interrupt acts at once
//! — partial results, a final checkpoint, [`ExecError::Interrupted`].
//!
//! A study implements [`Job`] for its run (the step, the checkpoint, the
//! document): the replica runs through one generic job
//! ([`replicas::ReplicaJob`]: `cooling::CoolJob`, `hcs::HcsJob`), and
//! `md::MdJob`, `phase::sweep::SweepJob`; a front end implements [`Monitor`] (a progress bar
//! or a callback, SIGINT or `KeyboardInterrupt`, where partial results
//! go) and calls [`drive`]. The pattern is argmin's `Executor` with its
//! observers: the engines compute, the job holds the run, the monitor
//! talks to the user.
//!
//! Responsiveness: the executor asks for steps of about
//! [`crate::pacing::STEP_SECONDS`] of wall-clock time, measuring how much
//! work a step takes, so an interrupt is seen within a fraction of a
//! second at any system size. The cut of a run into steps never changes
//! its result (each job guarantees it). Where a run cannot be checkpointed
//! exactly in the middle of a step ([`Job::at_exact_point`] false; every
//! run of `cool`, `tail`, `md` and `phase` is exact between any two steps
//! now, `cool` since its steps on the time axis are bounded in collisions)
//! the partial results are written at once and the run is completed to
//! the next exact point before the checkpoint is written.
//!
//! The ranks of an MPI job ([`group`]) run the same loop in lockstep:
//! rank 0 plans each step for all, after each step they agree on one
//! status (done, failed, interrupted anywhere, checkpoint due by rank 0's
//! clock), and saving and the partial document are collective (the job
//! gathers to rank 0, which alone writes and reports).
//!
//! The checkpoint files and their format are [`checkpoint`]'s.

pub mod checkpoint;
pub mod group;
pub mod replicas;
pub mod resources;

use crate::files::WriteError;
use crate::pacing::next_work;
use crate::StudyError;
use group::{Channel, Group};
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Why a run driven by the executor stopped early, or could not start.
#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    /// The study refused its inputs or its analysis failed.
    #[error(transparent)]
    Study(#[from] StudyError),
    /// Bad input that only the executor sees: a checkpoint refused, more
    /// ranks than replicas, a run larger than the memory.
    #[error("{0}")]
    Refused(String),
    /// The run was interrupted (after its partial results and final
    /// checkpoint, which the message names).
    #[error("{0}")]
    Interrupted(String),
    /// One or more ranks of an MPI job failed, agreed by all: every rank
    /// ends with `code`; rank 0's `message` names the ranks and why.
    #[error("{message}")]
    Ranks {
        /// The job's exit code.
        code: u8,
        /// What failed where (empty off rank 0).
        message: String,
    },
    /// A file could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// A failure of the machinery (a message between ranks that does not
    /// decode, ranks out of step).
    #[error("{0}")]
    Failed(String),
    /// An error of the front end raised inside the run (writing its
    /// outputs, say), with the exit code it stands for.
    #[error("{message}")]
    Front {
        /// Its exit code.
        code: u8,
        /// Its message (with its causes).
        message: String,
    },
}

/// Exit code of an interrupted run (after its final checkpoint).
pub const INTERRUPTED_EXIT: u8 = 130;

/// Exit code of a completed run whose analysis failed (outputs written).
pub const ANALYSIS_FAILED_EXIT: u8 = 3;

impl ExecError {
    /// The exit code a command ends with: 130 interrupted, 2 bad input
    /// ([`StudyError::is_bad_input`], [`ExecError::Refused`]), the code of
    /// an agreed failure or of the front end's error, 1 anything else.
    pub fn exit_code(&self) -> u8 {
        match self {
            ExecError::Study(e) if e.is_bad_input() => 2,
            ExecError::Refused(_) => 2,
            ExecError::Interrupted(_) => INTERRUPTED_EXIT,
            ExecError::Ranks { code, .. } | ExecError::Front { code, .. } => *code,
            _ => 1,
        }
    }

    /// True for the errors that every rank of a job has at the same time,
    /// because the ranks decided on them together: an agreed failure, the
    /// interruption that the ranks agreed to act on, and a failure
    /// reported by the deep sampler's pooling ([`group::GroupPool`]).
    /// They need no agreement.
    pub fn is_agreed(&self) -> bool {
        matches!(
            self,
            ExecError::Ranks { .. }
                | ExecError::Interrupted(_)
                | ExecError::Study(StudyError::Part(_))
        )
    }

    /// The message with its causes (`a: b: c`), as rank 0 reports it.
    pub fn full_message(&self) -> String {
        let mut s = self.to_string();
        let mut cause = std::error::Error::source(self);
        // the study's own errors are transparent: their text is the message
        if matches!(self, ExecError::Study(_) | ExecError::Write(_)) {
            return s;
        }
        while let Some(c) = cause {
            let t = c.to_string();
            if !s.ends_with(&t) {
                s.push_str(": ");
                s.push_str(&t);
            }
            cause = c.source();
        }
        s
    }
}

/// A long run as the executor sees it.
pub trait Job {
    /// The command: the checkpoint's header, the default checkpoint name.
    const COMMAND: &'static str;
    /// What one step is told to do.
    type Plan: Copy + Serialize + DeserializeOwned;
    /// The step of about `work` collisions per particle from where the run
    /// stands (at least the smallest unit the run can take). In an MPI job
    /// rank 0 plans for every rank, so that they stay in step.
    fn plan(&self, work: f64) -> Self::Plan;
    /// Takes the step `plan`; true when the run is complete. The result of
    /// the run must not depend on how it is cut into steps.
    fn step(&mut self, plan: Self::Plan) -> Result<bool, ExecError>;
    /// Collisions per particle of a first step
    /// ([`crate::pacing::first_step`]); the executor then adapts the steps
    /// to the measured speed.
    fn initial_work(&self) -> f64;
    /// Fraction of the run done (0 to 1).
    fn fraction_done(&self) -> f64;
    /// True when an exact checkpoint (one that resumes bit for bit) can be
    /// written now.
    fn at_exact_point(&self) -> bool {
        true
    }
    /// Writes the checkpoint of the run to `path` (called only at an exact
    /// point; collective: every rank calls it, the job's parts are gathered
    /// to rank 0, which writes).
    fn save(&self, path: &Path) -> Result<(), ExecError>;
    /// The JSON document of the results so far (the executor marks it
    /// `"partial": true` for an interrupted run; collective, the document
    /// of rank 0 is the one used).
    fn document(&self) -> Result<Value, ExecError>;
    /// The processes that run the job.
    fn group(&self) -> &dyn Group;
    /// The memory the job is estimated to hold at most, in bytes (the
    /// estimate that the check up front compares with the machine's; 0
    /// for a job without one).
    fn memory_estimate(&self) -> f64 {
        0.0
    }
    /// Hands the job `probe`, this process's interrupt count readable from
    /// any thread ([`Monitor::interrupt_probe`]), for a job whose steps may
    /// be long to cut one short where it can go on exactly (the default:
    /// steps are short, the executor acts between them).
    fn watch_interrupts(&mut self, _probe: fn() -> usize) {}
}

/// What a front end does while a run is driven: shows progress, says
/// whether the user asked to stop, keeps partial results, tells the user.
pub trait Monitor {
    /// After every step: the fraction done (every rank calls it).
    fn progress(&mut self, _fraction: f64) {}
    /// How many interrupts (SIGINT, SIGTERM, `KeyboardInterrupt`) this
    /// process has seen so far.
    fn interrupts(&mut self) -> usize;
    /// The same count as a function any thread may call during a step
    /// (given to the job by [`Job::watch_interrupts`]); None: the job is
    /// interrupted between steps only.
    fn interrupt_probe(&self) -> Option<fn() -> usize> {
        None
    }
    /// True if the partial results of an interrupted run are kept (the
    /// same on every rank: their document is collective).
    fn wants_partial(&self) -> bool {
        false
    }
    /// Keeps the partial document of an interrupted run (rank 0); returns
    /// where it went, for the message ("written to run.json").
    fn partial(&mut self, _doc: &Value) -> Result<Option<String>, ExecError> {
        Ok(None)
    }
    /// A line for the user (rank 0).
    fn note(&mut self, _line: &str) {}
    /// How to continue from the checkpoint `path` (the end of the message
    /// of an interrupted run).
    fn resume_hint(&self, path: &Path) -> String {
        format!("continue with `granular resume {}`", path.display())
    }
}

/// The monitor of a run nobody watches: no progress, no interrupts.
#[derive(Debug, Clone, Copy, Default)]
pub struct Unwatched;

impl Monitor for Unwatched {
    fn interrupts(&mut self) -> usize {
        0
    }
}

/// Seconds of wall-clock time between periodic checkpoints unless told.
pub const DEFAULT_CHECKPOINT_SECONDS: f64 = 300.0;

/// Where and how often a run writes its checkpoints.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoints {
    /// The checkpoint file (None: periodic checkpoints off).
    pub path: Option<PathBuf>,
    /// Seconds of wall-clock time between periodic checkpoints.
    pub every: f64,
    /// Where an interrupted run writes its final checkpoint when there is
    /// no `path` (None: nowhere).
    pub on_interrupt: Option<PathBuf>,
}

impl Checkpoints {
    /// No checkpoints.
    pub fn none() -> Self {
        Self {
            path: None,
            every: DEFAULT_CHECKPOINT_SECONDS,
            on_interrupt: None,
        }
    }

    /// Checkpoints to `path` every `every` seconds (default
    /// [`DEFAULT_CHECKPOINT_SECONDS`]): `every` must be finite and > 0,
    /// and needs a file.
    pub fn new(path: Option<PathBuf>, every: Option<f64>) -> Result<Self, ExecError> {
        Ok(Self {
            every: period(path.is_some(), every)?,
            path,
            on_interrupt: None,
        })
    }

    /// The final checkpoint of an interrupted run: the checkpoint file, or
    /// [`Checkpoints::on_interrupt`].
    fn final_path(&self) -> Option<&Path> {
        self.path.as_deref().or(self.on_interrupt.as_deref())
    }
}

/// The period of periodic checkpoints: `every` (finite and > 0, only with a
/// checkpoint file), default [`DEFAULT_CHECKPOINT_SECONDS`].
pub fn period(has_file: bool, every: Option<f64>) -> Result<f64, ExecError> {
    match (has_file, every) {
        (_, Some(x)) if !(x.is_finite() && x > 0.0) => Err(ExecError::Refused(format!(
            "invalid checkpoint-every = {x}: must be finite and > 0 seconds"
        ))),
        (false, Some(_)) => Err(ExecError::Refused(
            "--checkpoint-every needs --checkpoint FILE".into(),
        )),
        (_, Some(x)) => Ok(x),
        (_, None) => Ok(DEFAULT_CHECKPOINT_SECONDS),
    }
}

/// When to write the next periodic checkpoint.
struct Schedule {
    every: Duration,
    last: Instant,
}

impl Schedule {
    fn every(seconds: f64) -> Self {
        Self {
            every: Duration::from_secs_f64(seconds),
            last: Instant::now(),
        }
    }
    /// True (and resets) when a checkpoint is due.
    fn due(&mut self) -> bool {
        if self.last.elapsed() >= self.every {
            self.last = Instant::now();
            true
        } else {
            false
        }
    }
}

/// One step of `job` of about `work` collisions per particle (planned by
/// rank 0), then the status all ranks agree on; `interrupted` this rank's
/// interrupt flag, `due` rank 0's checkpoint clock.
fn step_agreed<J: Job>(
    job: &mut J,
    work: f64,
    interrupted: impl FnOnce() -> bool,
    due: impl FnOnce() -> bool,
) -> Result<group::Agreed, ExecError> {
    let g = job.group();
    let plan = group::share(g, g.is_root().then(|| Ok(job.plan(work))), Channel::Control)?;
    let done = job.step(plan);
    group::agree_step(job.group(), done, interrupted(), due())
}

/// Steps `job` to completion: progress after every step, periodic
/// checkpoints at exact points, and on an interrupt the partial document
/// at once (if the monitor keeps it), a final checkpoint (if there is a
/// file for it) and [`ExecError::Interrupted`].
pub fn drive<J: Job>(
    job: &mut J,
    checkpoints: &Checkpoints,
    monitor: &mut dyn Monitor,
) -> Result<(), ExecError> {
    if let Some(probe) = monitor.interrupt_probe() {
        job.watch_interrupts(probe);
    }
    let mut schedule = Schedule::every(checkpoints.every);
    let mut due = false;
    let mut failing = false;
    let mut work = job.initial_work();
    loop {
        let t0 = Instant::now();
        let st = step_agreed(
            job,
            work,
            || monitor.interrupts() > 0,
            || checkpoints.path.is_some() && schedule.due(),
        )?;
        work = next_work(work, t0.elapsed().as_secs_f64());
        monitor.progress(job.fraction_done());
        if st.done {
            break;
        }
        if st.interrupted {
            return Err(interrupt(job, checkpoints, monitor, work));
        }
        due |= st.due;
        if due && job.at_exact_point() {
            if let Some(p) = &checkpoints.path {
                periodic_save(job, p, monitor, &mut failing)?;
            }
            due = false;
        }
    }
    Ok(())
}

/// A periodic checkpoint. A file that cannot be written (a full disk, a
/// folder gone or read-only) is a warning, not the end of the run: the
/// previous checkpoint stays as it was (the writes are atomic), the next
/// period tries again, and the results are still written at the end
/// (`failing`: whether the last attempt failed, to say when it works again).
fn periodic_save<J: Job>(
    job: &mut J,
    path: &Path,
    monitor: &mut dyn Monitor,
    failing: &mut bool,
) -> Result<(), ExecError> {
    let root = job.group().is_root();
    match job.save(path) {
        Ok(()) => {
            if std::mem::take(failing) && root {
                monitor.note(&format!("checkpoint written to {} again", path.display()));
            }
            Ok(())
        }
        Err(ExecError::Write(e)) => {
            if root {
                monitor.note(&format!(
                    "warning: periodic checkpoint not written ({e}); the run goes on, the previous checkpoint is kept, the next period tries again"
                ));
            }
            *failing = true;
            Ok(())
        }
        Err(e) => Err(e),
    }
}

/// The interrupted run: partial results now, then (after the run reached an
/// exact point) the checkpoint; returns the error that ends the run.
fn interrupt<J: Job>(
    job: &mut J,
    checkpoints: &Checkpoints,
    monitor: &mut dyn Monitor,
    mut work: f64,
) -> ExecError {
    let root = job.group().is_root();
    let at = format!("interrupted at {:.0} %", 100.0 * job.fraction_done());
    let partial = monitor.wants_partial();
    if partial {
        let kept = job.document().and_then(|mut doc| {
            if root {
                doc["partial"] = Value::Bool(true);
                return monitor.partial(&doc);
            }
            Ok(None)
        });
        match group::agree(job.group(), kept) {
            Ok(Some(place)) => monitor.note(&format!("{at}: partial results {place}")),
            Ok(None) => {}
            Err(e) => return e,
        }
    }
    if !job.at_exact_point() {
        if root {
            monitor.note(
                "completing the current sample interval for an exact checkpoint (Ctrl-C again: exit without it)",
            );
        }
        let seen = monitor.interrupts();
        let mut again = false;
        while !job.at_exact_point() {
            if again {
                return ExecError::Interrupted(format!(
                    "{at}; interrupted again: no final checkpoint written"
                ));
            }
            let t0 = Instant::now();
            match step_agreed(job, work, || monitor.interrupts() > seen, || false) {
                Ok(st) => {
                    work = next_work(work, t0.elapsed().as_secs_f64());
                    again = st.interrupted;
                }
                Err(e) => return e,
            }
        }
    }
    let Some(path) = checkpoints.final_path() else {
        return ExecError::Interrupted(at);
    };
    if let Err(e) = job.save(path) {
        return e;
    }
    let done = format!(
        "checkpoint written to {} ({})",
        path.display(),
        monitor.resume_hint(path)
    );
    ExecError::Interrupted(if partial {
        done
    } else {
        format!("{at}; {done}")
    })
}

/// `doc` with the traffic between the ranks of an MPI job as `timing.mpi`
/// ([`group::traffic`]; nothing for one process).
pub fn with_traffic(mut doc: Value, traffic: Option<Value>) -> Value {
    if let (Some(t), Some(timing)) = (traffic, doc.get_mut("timing")) {
        timing["mpi"] = t;
    }
    doc
}
