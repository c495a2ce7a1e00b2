//! A cooling run as the executor ([`crate::exec`]) drives it: in an MPI job
//! this rank's block of replicas, whose steps, checkpoints and documents
//! are collective.

use super::document::document;
use super::{CoolingCheckpoint, CoolingPart, CoolingResult, CoolingRun, CoolingStep};
use super::{CoolingStudy, CoolingTrace};
use crate::exec::checkpoint::{self, RunCheckpoint};
use crate::exec::group::{self, agree, gather_join, Channel, Group};
use crate::exec::resources::check_dsmc_memory_block;
use crate::exec::{with_traffic, ExecError, Job};
use serde_json::Value;
use std::path::Path;
use std::time::Instant;

/// A cooling run (in an MPI job: this rank's block) with the front end's
/// data that its checkpoints carry.
pub struct CoolJob<G: Group> {
    run: CoolingRun,
    outputs: Value,
    start: Instant,
    group: G,
}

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

impl<G: Group> CoolJob<G> {
    /// Starts this rank's block of a new run of `study` (the memory check
    /// and the set-up agreed by all ranks); `outputs`: the front end's data.
    pub fn start(study: &CoolingStudy, outputs: Value, group: G) -> Result<Self, ExecError> {
        let block = group::block_of(&group, study.replicas)?;
        let run = agree(
            &group,
            check_dsmc_memory_block(
                &group,
                study.particles,
                &block,
                study.replicas,
                study.gas.dim(),
            )
            .and_then(|()| Ok(CoolingRun::new_block(study, block)?)),
        )?;
        Ok(Self {
            run,
            outputs,
            start: Instant::now(),
            group,
        })
    }

    /// Resumes this rank's share of a checkpoint read by rank 0 (`read`,
    /// None on the other ranks) on `threads` threads per rank, whatever the
    /// number of ranks when it was written.
    pub fn resume(
        read: Option<Result<RunCheckpoint<CoolingCheckpoint>, ExecError>>,
        threads: usize,
        group: G,
    ) -> Result<Self, ExecError> {
        let cp = group::scatter_checkpoint(
            &group,
            read,
            |run: &CoolingCheckpoint| run.study.replicas,
            CoolingCheckpoint::split,
        )?;
        let run = agree(
            &group,
            CoolingRun::resume(cp.run, threads).map_err(Into::into),
        )?;
        Ok(Self {
            run,
            outputs: cp.outputs,
            start: Instant::now(),
            group,
        })
    }

    /// The study.
    pub fn study(&self) -> &CoolingStudy {
        self.run.study()
    }

    /// The front end's data.
    pub fn outputs(&self) -> &Value {
        &self.outputs
    }

    /// The completed run on rank 0 (None on the other ranks; collective).
    pub fn finish(self) -> Result<Option<CoolFinished>, ExecError> {
        let study = *self.run.study();
        let whole = gather_join(
            &self.group,
            self.run.part(),
            CoolingPart::join,
            Channel::Results,
        )?;
        let traffic = group::traffic(&self.group);
        Ok(whole.map(|part| {
            let trace = part.trace();
            CoolFinished {
                study,
                trace,
                analysis: part.into_result().map_err(|e| e.to_string()),
                wall: self.start.elapsed().as_secs_f64(),
                traffic,
            }
        }))
    }
}

impl<G: Group> Job for CoolJob<G> {
    const COMMAND: &'static str = "cool";
    type Plan = CoolingStep;
    fn plan(&self, work: f64) -> CoolingStep {
        self.run.plan(work)
    }
    fn step(&mut self, plan: CoolingStep) -> Result<bool, ExecError> {
        Ok(self.run.advance_planned(plan)?)
    }
    fn initial_work(&self) -> f64 {
        crate::pacing::first_step(self.run.study().particles * self.run.replicas().len())
    }
    fn fraction_done(&self) -> f64 {
        self.run.fraction_done()
    }
    fn at_exact_point(&self) -> bool {
        self.run.at_sample_point()
    }
    fn save(&self, path: &Path) -> Result<(), ExecError> {
        let g = &self.group;
        let run = self
            .run
            .checkpoint()
            .ok_or_else(|| ExecError::Failed("no checkpoint between two sample points".into()));
        let run = gather_join(
            g,
            agree(g, run)?,
            CoolingCheckpoint::join,
            Channel::Checkpoints,
        )?;
        let written = run.map_or(Ok(()), |run| {
            let payload = RunCheckpoint {
                outputs: self.outputs.clone(),
                run,
            };
            checkpoint::write(path, "cool", &payload)
        });
        agree(g, written)
    }
    fn document(&self) -> Result<Value, ExecError> {
        let wall = self.start.elapsed().as_secs_f64();
        let whole = gather_join(
            &self.group,
            self.run.part(),
            CoolingPart::join,
            Channel::Results,
        )?;
        let traffic = group::traffic(&self.group);
        Ok(whole.map_or(Value::Null, |part| {
            let analysis = part.result().map_err(|e| e.to_string());
            let trace = part.trace();
            let doc = document(
                self.run.study(),
                &trace,
                analysis.as_ref().map_err(String::as_str),
                wall,
            );
            with_traffic(serde_json::to_value(doc).expect("a document"), traffic)
        }))
    }
    fn group(&self) -> &dyn Group {
        &self.group
    }
}
