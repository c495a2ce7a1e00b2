//! The command's side of the library's executor
//! ([`granular_studies::exec`]): where a run writes its outputs
//! ([`RunOutputs`], stored in its checkpoints so that `granular resume`
//! writes the same files) and how it talks to the user while it runs
//! ([`Terminal`]: a progress bar on stderr, SIGINT/SIGTERM, the partial JSON
//! of an interrupted run).

use crate::common::OutputArgs;
use crate::output::{check_writable, write_atomic, write_json};
use granular_studies::exec::{self, Checkpoints, ExecError, Job, Monitor};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Where a run writes its outputs and checkpoints; stored in its
/// checkpoints, so that `granular resume` writes the same files.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct RunOutputs {
    /// The JSON document.
    pub json: Option<PathBuf>,
    /// The CSV table.
    pub csv: Option<PathBuf>,
    /// The arrays (`--npz`).
    #[serde(default)]
    pub npz: Option<PathBuf>,
    /// The figure (`tail --plot`, `cool --plot`, `md --snapshot`, `phase --plot`).
    #[serde(default)]
    pub plot: Option<PathBuf>,
    /// The second figure (`md --plot`: T(t); `phase --exponent-plot`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trace_plot: Option<PathBuf>,
    /// No progress bar.
    pub quiet: bool,
    /// The checkpoint file (None: `granular-<command>.checkpoint` on Ctrl-C only).
    pub checkpoint: Option<PathBuf>,
    /// Seconds between periodic checkpoints.
    pub checkpoint_every: f64,
}

/// What `granular resume` overrides in the outputs a checkpoint stored.
#[derive(Debug, Clone, Default)]
pub struct ResumeOverrides {
    /// `--json`, `--csv`, `--npz`, `--quiet`.
    pub outputs: OutputArgs,
    /// `--checkpoint` (default: the file resumed from).
    pub checkpoint: Option<PathBuf>,
    /// `--checkpoint-every`.
    pub checkpoint_every: Option<f64>,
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
        let checkpoint_every = exec::period(checkpoint.is_some(), every)?;
        if let Some(p) = &checkpoint {
            check_writable("checkpoint", p)?;
        }
        Ok(Self {
            json: out.json.clone(),
            csv: out.csv.clone(),
            npz: out.npz.clone(),
            plot: plot.map(|(_, p)| p.to_path_buf()),
            trace_plot: None,
            quiet: out.quiet,
            checkpoint,
            checkpoint_every,
        })
    }

    /// The outputs stored in a checkpoint (`null` from Python: none; a
    /// format-1 `md` or `phase` checkpoint: the command's flags), resumed
    /// from `path`, with what `granular resume` overrides: later
    /// checkpoints go to the file it was resumed from (or `--checkpoint`),
    /// so that a checkpoint moved to another folder or machine does not
    /// write back to its old place; `--json`, `--csv`, `--npz` replace the
    /// stored outputs (checked up front); `--quiet` hides the progress bar.
    pub fn resumed(stored: &Value, path: &Path, over: &ResumeOverrides) -> anyhow::Result<Self> {
        let mut o: Self = if stored.is_null() {
            Self {
                checkpoint_every: exec::DEFAULT_CHECKPOINT_SECONDS,
                ..Self::default()
            }
        } else if let Some(flags) = stored.get("flags") {
            Self::of_flags(flags, stored["every"].as_f64())
        } else {
            serde_json::from_value(stored.clone()).map_err(|e| {
                crate::error::usage(format!(
                    "checkpoint {} refused: its outputs do not decode ({e})",
                    path.display()
                ))
            })?
        };
        over.outputs.check()?;
        for (mine, given) in [
            (&mut o.json, &over.outputs.json),
            (&mut o.csv, &over.outputs.csv),
            (&mut o.npz, &over.outputs.npz),
        ] {
            if given.is_some() {
                mine.clone_from(given);
            }
        }
        // the stored outputs too, before any work: a checkpoint moved away
        // from a folder that is gone or full says so now, not at the end
        for (flag, p) in [("json", &o.json), ("csv", &o.csv), ("npz", &o.npz)] {
            if let Some(p) = p {
                check_writable(flag, p).map_err(|e| {
                    crate::error::usage(format!(
                        "{e} (the output the checkpoint names; `granular resume {} --{flag} FILE` writes it elsewhere)",
                        path.display()
                    ))
                })?;
            }
        }
        let checkpoint = over
            .checkpoint
            .clone()
            .unwrap_or_else(|| path.to_path_buf());
        check_writable("checkpoint", &checkpoint)?;
        o.checkpoint = Some(checkpoint);
        if let Some(every) = over.checkpoint_every {
            o.checkpoint_every = exec::period(true, Some(every))?;
        }
        o.quiet |= over.outputs.quiet;
        Ok(o)
    }

    /// The outputs named by the flags of `granular md` or `granular phase`
    /// as format-1 checkpoints stored them (`md`: `out.json`, `--snapshot`
    /// the figure, `--plot` T(t); `phase`: `json`, `csv`, `plot`).
    fn of_flags(flags: &Value, every: Option<f64>) -> Self {
        let out = flags.get("out").unwrap_or(flags);
        let file = |v: &Value| v.as_str().map(PathBuf::from);
        let md = flags.get("snapshot").is_some();
        Self {
            json: file(&out["json"]),
            csv: file(&out["csv"]),
            npz: file(&out["npz"]),
            plot: file(if md {
                &flags["snapshot"]
            } else {
                &flags["plot"]
            }),
            trace_plot: if md { file(&flags["plot"]) } else { None },
            quiet: out["quiet"] == true,
            checkpoint: file(&flags["checkpoint"]),
            checkpoint_every: every.unwrap_or(exec::DEFAULT_CHECKPOINT_SECONDS),
        }
    }

    /// As the checkpoints store them.
    pub fn to_value(&self) -> Value {
        serde_json::to_value(self).expect("serialisable outputs")
    }

    /// The executor's checkpoints: to the checkpoint file every
    /// `checkpoint_every` seconds, and on Ctrl-C to it or to
    /// `granular-<command>.checkpoint`.
    pub fn checkpoints(&self, command: &str) -> Checkpoints {
        Checkpoints {
            path: self.checkpoint.clone(),
            every: self.checkpoint_every,
            on_interrupt: Some(format!("granular-{command}.checkpoint").into()),
        }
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

/// The outcome of writing a run's outputs, each attempted whatever became
/// of the others (an unwritable CSV must not lose the JSON): Ok if all
/// were written, else the first failure, the others reported on stderr.
pub fn all_written(results: impl IntoIterator<Item = anyhow::Result<()>>) -> anyhow::Result<()> {
    let mut first = None;
    for r in results {
        if let Err(e) = r {
            if first.is_none() {
                first = Some(e);
            } else {
                eprintln!("error: {e:#}");
            }
        }
    }
    first.map_or(Ok(()), Err)
}

/// Registers the partial document of a run that is interrupted while it is
/// being set up (nothing simulated yet): the command, the parameters and
/// why there are no results.
pub fn setup_phase(out: &RunOutputs, command: &str, parameters: impl FnOnce() -> Value) {
    crate::interrupt::setup_document(out.json.as_deref(), || {
        serde_json::json!({
            "command": command,
            "version": env!("CARGO_PKG_VERSION"),
            "parameters": parameters(),
            "partial": true,
            "error": "interrupted while the run was being set up: nothing simulated yet",
        })
    });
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

/// The terminal as the executor's monitor: a progress bar with ETA on
/// stderr (rank 0, unless quiet or stderr is not a terminal),
/// SIGINT/SIGTERM, the partial JSON of an interrupted run, notes on stderr.
pub struct Terminal<'a> {
    bar: indicatif::ProgressBar,
    outputs: &'a RunOutputs,
}

impl<'a> Terminal<'a> {
    /// The monitor of `command` writing `outputs` (`root`: the rank that
    /// reports).
    pub fn new(command: &str, outputs: &'a RunOutputs, root: bool) -> Self {
        crate::interrupt::install_handler();
        crate::interrupt::running();
        Self {
            bar: crate::common::progress_bar(outputs.quiet || !root, command),
            outputs,
        }
    }
}

impl Drop for Terminal<'_> {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}

impl Monitor for Terminal<'_> {
    fn progress(&mut self, fraction: f64) {
        self.bar.set_position((fraction * 1000.0) as u64);
    }
    fn interrupts(&mut self) -> usize {
        crate::interrupt::interrupts()
    }
    fn interrupt_probe(&self) -> Option<fn() -> usize> {
        Some(crate::interrupt::interrupts)
    }
    fn wants_partial(&self) -> bool {
        self.outputs.json.is_some()
    }
    fn partial(&mut self, doc: &Value) -> Result<Option<String>, ExecError> {
        self.bar.finish_and_clear();
        match &self.outputs.json {
            Some(p) => {
                crate::error::exec(write_json(p, doc))?;
                Ok(Some(format!("written to {}", p.display())))
            }
            None => Ok(None),
        }
    }
    fn note(&mut self, line: &str) {
        self.bar.finish_and_clear();
        eprintln!("{line}");
    }
}

/// Drives `job` to completion with the terminal as its monitor, writing
/// checkpoints as `outputs` say ([`granular_studies::exec::drive`]).
pub fn drive<J: Job>(job: &mut J, outputs: &RunOutputs) -> anyhow::Result<()> {
    let root = job.group().is_root();
    let mut terminal = Terminal::new(J::COMMAND, outputs, root);
    Ok(exec::drive(
        job,
        &outputs.checkpoints(J::COMMAND),
        &mut terminal,
    )?)
}
