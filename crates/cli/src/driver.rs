//! The one driver of the long runs (`cool`, `tail`, `md`): steps a run with
//! a progress bar, writes periodic checkpoints, and on Ctrl-C/SIGTERM acts
//! at once — partial results, a final checkpoint, exit code 130.
//!
//! A command implements [`Job`] for its run (the engine step, the
//! checkpoint payload, the JSON document) and keeps its outputs in a
//! [`RunOutputs`]; [`drive`] does the rest, so that the three commands
//! share every line of run/checkpoint/partial/finish glue.
//!
//! Responsiveness: the driver asks for steps of about [`STEP_SECONDS`] of
//! wall-clock time, measuring how much work a step takes, so an interrupt is
//! seen within a fraction of a second at any system size. The cut of a run
//! into steps never changes its result (each job guarantees it). Where a run
//! cannot be checkpointed exactly in the middle of a step (DSMC between two
//! sample points) the partial results are written at once and the run is
//! completed to the next exact point before the checkpoint is written.
//!
//! The ranks of an MPI job ([`crate::ranks`]) run the same loop in
//! lockstep: rank 0 plans each step for all, after each step they agree
//! on one status (done, failed, interrupted anywhere, checkpoint due by
//! rank 0's clock), and saving and the partial document are collective
//! (the job gathers to rank 0, which alone writes, prints and draws the
//! progress bar).

use crate::checkpoint::{self, Interrupted, Schedule};
use crate::common::OutputArgs;
use crate::output::{check_writable, write_atomic, write_json};
use crate::ranks::{self, Channel, Group, Solo};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::Instant;

use granular_studies::pacing::next_work;
pub use granular_studies::pacing::{first_step, STEP_SECONDS};

/// Where a run writes its outputs and checkpoints; stored in its
/// checkpoints, so that `granular resume` writes the same files.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunOutputs {
    /// The JSON document.
    pub json: Option<PathBuf>,
    /// The CSV table.
    pub csv: Option<PathBuf>,
    /// The arrays (`--npz`).
    #[serde(default)]
    pub npz: Option<PathBuf>,
    /// The figure (`tail --plot`, `cool --plot`, `md --snapshot`).
    #[serde(default)]
    pub plot: Option<PathBuf>,
    /// No progress bar.
    pub quiet: bool,
    /// The checkpoint file (None: `granular-<command>.checkpoint` on Ctrl-C only).
    pub checkpoint: Option<PathBuf>,
    /// Seconds between periodic checkpoints.
    pub checkpoint_every: f64,
}

impl RunOutputs {
    /// The outputs of a new run from its flags, every path checked up front
    /// (`plot`: the figure and the name of its flag).
    pub fn from_flags(
        out: &OutputArgs,
        plot: Option<(&str, &Path)>,
        checkpoint: Option<PathBuf>,
        every: Option<f64>,
    ) -> anyhow::Result<Self> {
        out.check()?;
        if let Some((flag, p)) = plot {
            crate::output::check_figure_path(flag, p)?;
        }
        let checkpoint_every = checkpoint::period(checkpoint.as_deref(), every)?;
        if let Some(p) = &checkpoint {
            check_writable("checkpoint", p)?;
        }
        Ok(Self {
            json: out.json.clone(),
            csv: out.csv.clone(),
            npz: out.npz.clone(),
            plot: plot.map(|(_, p)| p.to_path_buf()),
            quiet: out.quiet,
            checkpoint,
            checkpoint_every,
        })
    }

    /// The outputs of a run resumed from the checkpoint `path`: later
    /// checkpoints go to the file it was resumed from (unless the run named
    /// one), and `quiet` (`granular resume --quiet`) hides the progress bar.
    pub fn resumed(mut self, path: &Path, quiet: bool) -> Self {
        if self.checkpoint.is_none() {
            self.checkpoint = Some(path.to_path_buf());
        }
        self.quiet |= quiet;
        self
    }

    /// Writes `doc` to the JSON file, if there is one.
    pub fn write_json(&self, doc: &Value) -> anyhow::Result<()> {
        match &self.json {
            Some(p) => write_json(p, doc),
            None => Ok(()),
        }
    }

    /// Writes the CSV table made by `table`, if there is a CSV file, behind
    /// the `#` lines of the run's JSON document `doc` (command, version,
    /// parameters: [`crate::arrays::csv_header`]).
    pub fn write_csv(
        &self,
        doc: &Value,
        table: impl FnOnce() -> anyhow::Result<String>,
    ) -> anyhow::Result<()> {
        match &self.csv {
            Some(p) => write_atomic(p, crate::arrays::with_header(doc, &table()?).as_bytes()),
            None => Ok(()),
        }
    }

    /// Writes the arrays made by `arrays` as an npz file, if there is one.
    pub fn write_npz(
        &self,
        arrays: impl FnOnce() -> granular_studies::arrays::Arrays,
    ) -> anyhow::Result<()> {
        match &self.npz {
            Some(p) => crate::arrays::write_npz(p, &arrays()),
            None => Ok(()),
        }
    }
}

/// Registers the partial document of a run that is interrupted while it is
/// being set up (nothing simulated yet): the command, the parameters and
/// why there are no results.
pub fn setup_phase(out: &RunOutputs, command: &str, parameters: impl FnOnce() -> Value) {
    checkpoint::setup_document(out.json.as_deref(), || {
        serde_json::json!({
            "command": command,
            "version": env!("CARGO_PKG_VERSION"),
            "parameters": parameters(),
            "partial": true,
            "error": "interrupted while the run was being set up: nothing simulated yet",
        })
    });
}

/// `doc` with the traffic between the ranks of an MPI job as
/// `timing.mpi` ([`ranks::traffic`]; nothing for one process).
pub fn with_traffic(mut doc: Value, traffic: Option<Value>) -> Value {
    if let (Some(t), Some(timing)) = (traffic, doc.get_mut("timing")) {
        timing["mpi"] = t;
    }
    doc
}

/// The summary line of an MPI job's traffic (nothing for one process).
pub fn print_traffic(traffic: Option<&Value>) {
    if let Some(t) = traffic {
        let b = &t["bytes_received"];
        say!(
            "  MPI: {} ranks, {} bytes between them (set-up {}, control {}, pilots {}, results {}, checkpoints {})",
            t["ranks"], b["total"], b["setup"], b["control"], b["pilots"], b["results"], b["checkpoints"]
        );
    }
}

/// A long run as the driver sees it.
pub trait Job {
    /// The command: progress label, checkpoint header, default checkpoint name.
    const COMMAND: &'static str;
    /// What one step is told to do.
    type Plan: Copy + Serialize + DeserializeOwned;
    /// The step of about `work` collisions per particle from where the run
    /// stands (at least the smallest unit the run can take). In an MPI job
    /// rank 0 plans for every rank, so that they stay in step.
    fn plan(&self, work: f64) -> Self::Plan;
    /// Takes the step `plan`; true when the run is complete. The result of
    /// the run must not depend on how it is cut into steps.
    fn step(&mut self, plan: Self::Plan) -> anyhow::Result<bool>;
    /// Collisions per particle of a first step ([`first_step`]); the
    /// driver then adapts the steps to the measured speed.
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
    fn save(&self, path: &Path) -> anyhow::Result<()>;
    /// The JSON document of the results so far (the driver marks it
    /// `"partial": true` when it writes it for an interrupted run;
    /// collective, the document of rank 0 is the one written).
    fn document(&self) -> anyhow::Result<Value>;
    /// The processes that run the job (this one alone by default).
    fn group(&self) -> &dyn Group {
        &Solo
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
) -> anyhow::Result<ranks::Agreed> {
    let g = job.group();
    let plan = ranks::share(g, g.is_root().then(|| Ok(job.plan(work))), Channel::Control)?;
    let done = job.step(plan);
    ranks::agree_step(job.group(), done, interrupted(), due())
}

/// Steps `job` to completion: progress bar with ETA (unless quiet),
/// periodic checkpoints at exact points, and on SIGINT/SIGTERM the partial
/// JSON at once, a final checkpoint (to the checkpoint file, else
/// `granular-<command>.checkpoint`) and [`Interrupted`] (exit code 130).
pub fn drive<J: Job>(job: &mut J, out: &RunOutputs) -> anyhow::Result<()> {
    checkpoint::install_interrupt_handler();
    checkpoint::running();
    let pb = crate::common::progress_bar(out.quiet || !job.group().is_root(), J::COMMAND);
    let mut schedule = Schedule::every(out.checkpoint_every);
    let mut due = false;
    let mut work = job.initial_work();
    loop {
        let t0 = Instant::now();
        let st = step_agreed(job, work, checkpoint::interrupted, || {
            out.checkpoint.is_some() && schedule.due()
        })?;
        work = next_work(work, t0.elapsed().as_secs_f64());
        pb.set_position((job.fraction_done() * 1000.0) as u64);
        if st.done {
            break;
        }
        if st.interrupted {
            pb.finish_and_clear();
            return Err(interrupt(job, out, work));
        }
        due |= st.due;
        if due && job.at_exact_point() {
            if let Some(p) = &out.checkpoint {
                job.save(p)?;
            }
            due = false;
        }
    }
    pb.finish_and_clear();
    Ok(())
}

/// The interrupted run: partial results now, then (after the run reached an
/// exact point) the checkpoint; returns the error that ends the command.
fn interrupt<J: Job>(job: &mut J, out: &RunOutputs, mut work: f64) -> anyhow::Error {
    let root = job.group().is_root();
    let at = format!("interrupted at {:.0} %", 100.0 * job.fraction_done());
    let mut partial = None;
    if let Some(p) = &out.json {
        let written = job.document().and_then(|mut doc| {
            if root {
                doc["partial"] = Value::Bool(true);
                write_json(p, &doc)?;
            }
            Ok(())
        });
        if let Err(e) = ranks::agree(job.group(), written) {
            return e;
        }
        if root {
            eprintln!("{at}: partial results written to {}", p.display());
        }
        partial = Some(p);
    }
    if !job.at_exact_point() {
        if root {
            eprintln!(
                "completing the current sample interval for an exact checkpoint (Ctrl-C again: exit without it)"
            );
        }
        let seen = checkpoint::interrupts();
        let mut again = false;
        while !job.at_exact_point() {
            if again {
                return anyhow::Error::new(Interrupted(format!(
                    "{at}; interrupted again: no final checkpoint written"
                )));
            }
            let t0 = Instant::now();
            match step_agreed(job, work, || checkpoint::interrupts() > seen, || false) {
                Ok(st) => {
                    work = next_work(work, t0.elapsed().as_secs_f64());
                    again = st.interrupted;
                }
                Err(e) => return e,
            }
        }
    }
    let path = out
        .checkpoint
        .clone()
        .unwrap_or_else(|| format!("granular-{}.checkpoint", J::COMMAND).into());
    if let Err(e) = job.save(&path) {
        return e;
    }
    let done = format!(
        "checkpoint written to {} (continue with `granular resume {}`)",
        path.display(),
        path.display()
    );
    anyhow::Error::new(Interrupted(match partial {
        Some(_) => done,
        None => format!("{at}; {done}"),
    }))
}
