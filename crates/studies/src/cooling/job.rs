//! A cooling run as the executor ([`crate::exec`]) drives it: a
//! [`ReplicaRun`] (in an MPI job this rank's block of replicas, whose
//! checkpoints and documents are collective).

use super::document::document;
use super::CoolSpec;
use super::{CoolingCheckpoint, CoolingPart, CoolingResult, CoolingRun, CoolingStep};
use super::{CoolingStudy, CoolingTrace};
use crate::arrays;
use crate::catalog::{self, CatalogError, Inputs, IntoOutput, Output, Run, Study, Table};
use crate::exec::checkpoint::{self, Read};
use crate::exec::group::Solo;
use crate::exec::group::{Channel, Group};
use crate::exec::replicas::{ReplicaJob, ReplicaRun};
use crate::exec::{with_traffic, ExecError};
use crate::StudyError;
use serde_json::Value;
use std::ops::Range;
use std::path::Path;

/// A cooling run driven by the executor.
pub type CoolJob<G> = ReplicaJob<CoolingRun, G>;

/// Bytes per sample point and replica of a cooling run, for the memory
/// check: the sample in the replica's trace (112 bytes) and its copy in a
/// checkpoint or a document's part, and the checkpoint's text (≈ 320
/// bytes: 14 numbers).
pub const BYTES_PER_SAMPLE: f64 = 2.0 * std::mem::size_of::<granular_dsmc::Sample>() as f64 + 320.0;

/// Bytes per sample point of the whole run (rank 0), for the memory check:
/// the replica-averaged point and the documents made of it (the JSON tree
/// of the trace, its text, the CSV) — measured: 10⁶ points of one replica
/// peaked at 1.2 GB.
pub const BYTES_PER_POINT: f64 = 1536.0;

/// A completed cooling run (rank 0).
#[derive(Debug, Clone)]
pub struct CoolFinished {
    /// The study.
    pub study: CoolingStudy,
    /// The replica-averaged trace.
    pub trace: CoolingTrace,
    /// Its analysis, or why it failed (the trace is kept either way).
    pub analysis: Result<CoolingResult, String>,
    /// Wall-clock seconds of the run (since it started or resumed).
    pub wall: f64,
    /// The traffic between the ranks (None for one process).
    pub traffic: Option<Value>,
}

impl CoolFinished {
    /// The JSON document ([`document`], with the traffic of an MPI job).
    pub fn document(&self) -> Value {
        let doc = document(
            &self.study,
            &self.trace,
            self.analysis.as_ref().map_err(String::as_str),
            self.wall,
        );
        with_traffic(
            serde_json::to_value(doc).expect("a document"),
            self.traffic.clone(),
        )
    }
}

impl ReplicaRun for CoolingRun {
    const COMMAND: &'static str = "cool";
    type Study = CoolingStudy;
    type Checkpoint = CoolingCheckpoint;
    type Part = CoolingPart;
    type Plan = CoolingStep;
    type Finished = CoolFinished;

    fn sizes(s: &CoolingStudy) -> (usize, usize, usize) {
        (s.replicas, s.particles, s.gas.dim())
    }
    fn samples_held(s: &CoolingStudy) -> (f64, f64) {
        let points = s.samples as f64 + 1.0;
        (points * BYTES_PER_SAMPLE, points * BYTES_PER_POINT)
    }
    fn start(study: &CoolingStudy, block: Range<usize>) -> Result<Self, StudyError> {
        CoolingRun::new_block(study, block)
    }
    fn resume(cp: CoolingCheckpoint, threads: usize) -> Result<Self, StudyError> {
        CoolingRun::resume(cp, threads)
    }
    fn checkpoint_replicas(cp: &CoolingCheckpoint) -> usize {
        cp.study.replicas
    }
    fn split(
        cp: CoolingCheckpoint,
        blocks: &[Range<usize>],
    ) -> Result<Vec<CoolingCheckpoint>, StudyError> {
        cp.split(blocks)
    }
    fn join(cps: Vec<CoolingCheckpoint>) -> Result<CoolingCheckpoint, StudyError> {
        CoolingCheckpoint::join(cps)
    }
    fn join_parts(parts: Vec<CoolingPart>) -> Result<CoolingPart, StudyError> {
        CoolingPart::join(parts)
    }
    fn study(&self) -> &CoolingStudy {
        CoolingRun::study(self)
    }
    fn block(&self) -> Range<usize> {
        self.replicas()
    }
    fn plan(&self, work: f64) -> CoolingStep {
        CoolingRun::plan(self, work)
    }
    fn step(&mut self, plan: CoolingStep, group: &dyn Group) -> Result<bool, StudyError> {
        let done = self.advance_planned(plan);
        if group.size() == 1 || !matches!(plan, CoolingStep::Points { .. }) {
            return done;
        }
        // on the time axis the collision bound of a step may stop the
        // replicas of one rank short of the last point and not another's:
        // the run is complete when every rank's block is (every rank calls
        // this, whatever its outcome, so that none waits for another)
        let open = group.max_u64(&[u64::from(!matches!(done, Ok(true)))], Channel::Control);
        done.map(|d| d && open[0] == 0)
    }
    fn fraction_done(&self) -> f64 {
        CoolingRun::fraction_done(self)
    }
    fn at_exact_point(&self) -> bool {
        // a checkpoint resumes bit for bit between any two steps
        true
    }
    fn checkpoint(&self) -> Result<CoolingCheckpoint, ExecError> {
        Ok(CoolingRun::checkpoint(self))
    }
    fn part(&self) -> CoolingPart {
        CoolingRun::part(self)
    }
    fn document(&self, part: CoolingPart, wall: f64) -> Value {
        let analysis = part.result().map_err(|e| e.to_string());
        let trace = part.trace();
        let doc = document(
            self.study(),
            &trace,
            analysis.as_ref().map_err(String::as_str),
            wall,
        );
        serde_json::to_value(doc).expect("a document")
    }
    fn finished(
        study: CoolingStudy,
        part: CoolingPart,
        wall: f64,
        traffic: Option<Value>,
    ) -> Result<CoolFinished, StudyError> {
        let trace = part.trace();
        Ok(CoolFinished {
            study,
            trace,
            analysis: part.into_result().map_err(|e| e.to_string()),
            wall,
            traffic,
        })
    }
}

/// `granular cool` / Python's `cool` in the [`catalog`]: the inputs of
/// [`CoolSpec`].
pub static STUDY: Study = Study {
    name: "cool",
    aliases: &[],
    defaults: cool_defaults,
    start: start_cool,
    resume: resume_cool,
};

fn cool_defaults() -> Value {
    catalog::json(&CoolSpec::DEFAULT)
}

fn start_cool(inputs: &Inputs) -> Result<Box<dyn Run>, CatalogError> {
    let spec: CoolSpec = catalog::spec_of(cool_defaults(), inputs)?;
    let study = spec.study().map_err(ExecError::from)?;
    Ok(Box::new(CoolJob::start(&study, Value::Null, Solo)?))
}

fn resume_cool(path: &Path, read: &Read, threads: usize) -> Result<Box<dyn Run>, ExecError> {
    let cp = checkpoint::decode(path, &read.payload);
    Ok(Box::new(CoolJob::resume(Some(cp), threads, Solo)?))
}

impl IntoOutput for CoolFinished {
    /// The document with the replica-averaged trace as a table (`trace`,
    /// [`arrays::cooling_trace`]).
    fn into_output(self) -> Output {
        let trace = arrays::cooling_trace(&self.trace.trace);
        Output {
            document: self.document(),
            tables: vec![Table::at(&["trace"], trace)],
        }
    }
}
