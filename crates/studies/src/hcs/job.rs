//! A steady-state run as the executor ([`crate::exec`]) drives it: in an MPI
//! job this rank's block of replicas, whose steps (the deep sampler's
//! pooling of pilot data included), checkpoints and documents are
//! collective.

use super::document::{document, early_document};
use super::{HcsCheckpoint, HcsPart, HcsResult, HcsRun, HcsStudy};
use crate::exec::checkpoint::{self, RunCheckpoint};
use crate::exec::group::{self, agree, gather_join, Channel, Group, GroupPool};
use crate::exec::resources::check_dsmc_memory_block;
use crate::exec::{with_traffic, ExecError, Job};
use serde_json::Value;
use std::path::Path;
use std::time::Instant;

/// A steady-state run (in an MPI job: this rank's block) with the front
/// end's data that its checkpoints carry.
pub struct HcsJob<G: Group> {
    run: HcsRun,
    outputs: Value,
    start: Instant,
    group: G,
}

/// A completed steady-state run (rank 0).
#[derive(Debug, Clone)]
pub struct HcsFinished {
    /// The study.
    pub study: HcsStudy,
    /// Its result.
    pub result: HcsResult,
    /// Wall-clock seconds of the run (since it started or resumed).
    pub wall: f64,
    /// The traffic between the ranks (None for one process).
    pub traffic: Option<Value>,
}

impl HcsFinished {
    /// The JSON document ([`document`], with the traffic of an MPI job).
    pub fn document(&self) -> Value {
        let doc = document(&self.study, &self.result, self.wall);
        with_traffic(
            serde_json::to_value(doc).expect("a document"),
            self.traffic.clone(),
        )
    }
}

impl<G: Group> HcsJob<G> {
    /// Starts this rank's block of a new run of `study` (the memory check
    /// and the set-up agreed by all ranks); `outputs`: the front end's data.
    pub fn start(study: &HcsStudy, outputs: Value, group: G) -> Result<Self, ExecError> {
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
            .and_then(|()| Ok(HcsRun::new_block(study, block)?)),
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
        read: Option<Result<RunCheckpoint<HcsCheckpoint>, ExecError>>,
        threads: usize,
        group: G,
    ) -> Result<Self, ExecError> {
        let cp = group::scatter_checkpoint(
            &group,
            read,
            |run: &HcsCheckpoint| run.study.replicas,
            HcsCheckpoint::split,
        )?;
        let run = agree(&group, HcsRun::resume(cp.run, threads).map_err(Into::into))?;
        Ok(Self {
            run,
            outputs: cp.outputs,
            start: Instant::now(),
            group,
        })
    }

    /// The study.
    pub fn study(&self) -> &HcsStudy {
        self.run.study()
    }

    /// The front end's data.
    pub fn outputs(&self) -> &Value {
        &self.outputs
    }

    /// The completed run on rank 0 (None on the other ranks; collective).
    pub fn finish(self) -> Result<Option<HcsFinished>, ExecError> {
        let study = self.run.study().clone();
        let whole = gather_join(
            &self.group,
            self.run.part(),
            HcsPart::join,
            Channel::Results,
        )?;
        drop(self.run);
        let traffic = group::traffic(&self.group);
        match whole {
            Some(part) => {
                let result = agree(&self.group, part.into_result().map_err(Into::into))?;
                Ok(Some(HcsFinished {
                    study,
                    result,
                    wall: self.start.elapsed().as_secs_f64(),
                    traffic,
                }))
            }
            None => {
                agree(&self.group, Ok(()))?;
                Ok(None)
            }
        }
    }
}

impl<G: Group> Job for HcsJob<G> {
    const COMMAND: &'static str = "tail";
    type Plan = f64;
    fn plan(&self, work: f64) -> f64 {
        work
    }
    fn step(&mut self, work: f64) -> Result<bool, ExecError> {
        let mut pool = GroupPool {
            group: &self.group,
            replicas: self.run.study().replicas,
        };
        Ok(self.run.advance_pooled(work, &mut pool)?)
    }
    fn initial_work(&self) -> f64 {
        crate::pacing::first_step(self.run.study().particles * self.run.replicas().len())
    }
    fn fraction_done(&self) -> f64 {
        self.run.fraction_done()
    }
    fn at_exact_point(&self) -> bool {
        self.run.can_checkpoint()
    }
    fn save(&self, path: &Path) -> Result<(), ExecError> {
        let g = &self.group;
        let local = agree(g, self.run.checkpoint().map_err(Into::into))?;
        let run = gather_join(g, local, HcsCheckpoint::join, Channel::Checkpoints)?;
        let written = run.map_or(Ok(()), |run| {
            let payload = RunCheckpoint {
                outputs: self.outputs.clone(),
                run,
            };
            checkpoint::write(path, "tail", &payload)
        });
        agree(g, written)
    }
    fn document(&self) -> Result<Value, ExecError> {
        let wall = self.start.elapsed().as_secs_f64();
        let whole = gather_join(
            &self.group,
            self.run.part(),
            HcsPart::join,
            Channel::Results,
        )?;
        let traffic = group::traffic(&self.group);
        Ok(whole.map_or(Value::Null, |part| {
            let doc = match part.into_result() {
                Ok(r) => serde_json::to_value(document(self.run.study(), &r, wall)),
                Err(e) => serde_json::to_value(early_document(&self.run, &e.to_string(), wall)),
            };
            with_traffic(doc.expect("a document"), traffic)
        }))
    }
    fn group(&self) -> &dyn Group {
        &self.group
    }
}
