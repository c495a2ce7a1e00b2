//! An MD run as the executor ([`crate::exec`]) drives it (one process: the
//! event-driven MD is one sequential run). Its exact checkpoints are its
//! synchronisation points; an interrupt writes the last one at once.

use super::document::document;
use super::run::{payload_dim, MdCheckpoint, MdRun, BYTES_PER_PARTICLE};
use super::MdSpec;
use crate::arrays;
use crate::catalog::{self, CatalogError, Finish, Inputs, Output, Run, Study, Table};
use crate::exec::checkpoint::{self, FormatVersion, Read};
use crate::exec::group::{Group, Solo};
use crate::exec::resources::check_memory;
use crate::exec::{ExecError, Job};
use serde_json::Value;
use std::cell::RefCell;
use std::path::{Path, PathBuf};

/// An MD run of dimension `D` with the front end's data that its
/// checkpoints carry.
pub struct MdJob<const D: usize> {
    run: MdRun<D>,
    outputs: Value,
    /// The synchronisation point and file of the last checkpoint written
    /// (the same point is not written to the same file twice).
    saved: RefCell<Option<(u64, PathBuf)>>,
}

impl<const D: usize> MdJob<D> {
    /// Starts a run of `spec` (after the memory check; `D` must be its
    /// dimension); `outputs`: the front end's data.
    pub fn start(spec: &MdSpec, outputs: Value) -> Result<Self, ExecError> {
        let cfg = spec.config::<D>()?;
        spec.restitution_model().map_err(crate::StudyError::from)?;
        check_memory(
            spec.particles as f64 * BYTES_PER_PARTICLE
                + cfg.cell_bytes().map_err(crate::StudyError::from)?,
            "lower --particles, or raise --packing-fraction (a dilute container has many cells)",
        )?;
        Ok(Self {
            run: MdRun::new(spec)?,
            outputs,
            saved: RefCell::new(None),
        })
    }

    /// Resumes the run of the checkpoint payload `body` read from `path`
    /// in `format` (see [`MdCheckpoint::decode`]).
    pub fn resume(path: &Path, format: FormatVersion, body: &[u8]) -> Result<Self, ExecError> {
        let cp = MdCheckpoint::<D>::decode(path, format, body)?;
        let outputs = cp.outputs.clone();
        // (the memory of the run it holds, before the engine is assembled)
        let cfg = cp.spec.config::<D>()?;
        check_memory(
            cp.spec.particles as f64 * BYTES_PER_PARTICLE
                + cfg.cell_bytes().map_err(crate::StudyError::from)?,
            "the checkpoint's run does not fit this machine",
        )?;
        Ok(Self {
            run: MdRun::resume(path, cp)?,
            outputs,
            saved: RefCell::new(None),
        })
    }

    /// The run.
    pub fn run(&self) -> &MdRun<D> {
        &self.run
    }

    /// The front end's data.
    pub fn outputs(&self) -> &Value {
        &self.outputs
    }

    /// The document of the run as it stands.
    pub fn document(&self) -> Value {
        let doc = document(&self.run, &self.run.outcome());
        serde_json::to_value(doc).expect("a document")
    }
}

impl<const D: usize> Job for MdJob<D> {
    const COMMAND: &'static str = "md";
    type Plan = f64;
    fn plan(&self, work: f64) -> f64 {
        work
    }
    fn step(&mut self, work: f64) -> Result<bool, ExecError> {
        Ok(self.run.advance(work)?)
    }
    fn initial_work(&self) -> f64 {
        crate::pacing::first_step(self.run.spec().particles)
    }
    fn fraction_done(&self) -> f64 {
        self.run.fraction_done()
    }
    fn save(&self, path: &Path) -> Result<(), ExecError> {
        let point = self.run.synced_collisions();
        if self
            .saved
            .borrow()
            .as_ref()
            .is_some_and(|(p, f)| *p == point && f == path)
        {
            return Ok(()); // this synchronisation point is in the file already
        }
        checkpoint::write(path, "md", &self.run.checkpoint(&self.outputs))?;
        *self.saved.borrow_mut() = Some((point, path.to_path_buf()));
        Ok(())
    }
    fn document(&self) -> Result<Value, ExecError> {
        Ok(MdJob::document(self))
    }
    fn group(&self) -> &dyn Group {
        &Solo
    }
}

/// `granular md` / Python's `md` in the [`catalog`]: the inputs of
/// [`MdSpec`] (`dim` chooses the engine).
pub static STUDY: Study = Study {
    name: "md",
    aliases: &[],
    defaults: md_defaults,
    start: start_md,
    resume: resume_md,
};

fn md_defaults() -> Value {
    catalog::json(&MdSpec::DEFAULT)
}

fn start_md(inputs: &Inputs) -> Result<Box<dyn Run>, CatalogError> {
    let spec: MdSpec = catalog::spec_of(md_defaults(), inputs)?;
    Ok(match spec.dim {
        2 => Box::new(MdJob::<2>::start(&spec, Value::Null)?),
        _ => Box::new(MdJob::<3>::start(&spec, Value::Null)?),
    })
}

fn resume_md(path: &Path, read: &Read, _threads: usize) -> Result<Box<dyn Run>, ExecError> {
    let body = read.payload.as_slice();
    Ok(match payload_dim(path, body)? {
        2 => Box::new(MdJob::<2>::resume(path, read.format, body)?),
        3 => Box::new(MdJob::<3>::resume(path, read.format, body)?),
        d => {
            return Err(ExecError::Refused(format!(
                "checkpoint {} refused: dimension {d} is not 2 or 3",
                path.display()
            )))
        }
    })
}

impl<const D: usize> Finish for MdJob<D>
where
    MdJob<D>: Send,
{
    /// The document with the temperature trace (`trace`,
    /// [`arrays::md_trace`]) and the final positions, velocities and
    /// collision counts (`state`, [`arrays::md_state`]) as tables.
    fn output(self) -> Result<Output, ExecError> {
        let run = self.run();
        let sim = run.sim();
        let state = arrays::md_state(
            &sim.positions(),
            &sim.velocities(),
            sim.particle_collisions(),
            run.concentration().1,
        );
        Ok(Output {
            document: self.document(),
            tables: vec![
                Table::at(&["trace"], arrays::md_trace(run.trace())),
                Table::at(&["state"], state),
            ],
        })
    }
}
