//! A steady-state run as the executor ([`crate::exec`]) drives it: a
//! [`ReplicaRun`] (in an MPI job this rank's block of replicas, whose steps
//! — the deep sampler's pooling of pilot data included —, checkpoints and
//! documents are collective).

use super::document::{document, early_document};
use super::{HcsCheckpoint, HcsPart, HcsResult, HcsRun, HcsStudy};
use crate::exec::group::Group;
use crate::exec::replicas::{pool, ReplicaJob, ReplicaRun};
use crate::exec::{with_traffic, ExecError};
use crate::StudyError;
use serde_json::Value;
use std::ops::Range;

/// A steady-state run driven by the executor.
pub type HcsJob<G> = ReplicaJob<HcsRun, G>;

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

impl ReplicaRun for HcsRun {
    const COMMAND: &'static str = "tail";
    type Study = HcsStudy;
    type Checkpoint = HcsCheckpoint;
    type Part = HcsPart;
    type Plan = f64;
    type Finished = HcsFinished;

    fn sizes(s: &HcsStudy) -> (usize, usize, usize) {
        (s.replicas, s.particles, s.gas.dim())
    }
    fn tracers(s: &HcsStudy) -> usize {
        s.deep
            .as_ref()
            .map_or(0, |d| d.max_population_per_replica())
    }
    fn start(study: &HcsStudy, block: Range<usize>) -> Result<Self, StudyError> {
        HcsRun::new_block(study, block)
    }
    fn resume(cp: HcsCheckpoint, threads: usize) -> Result<Self, StudyError> {
        HcsRun::resume(cp, threads)
    }
    fn checkpoint_replicas(cp: &HcsCheckpoint) -> usize {
        cp.study.replicas
    }
    fn split(cp: HcsCheckpoint, blocks: &[Range<usize>]) -> Result<Vec<HcsCheckpoint>, StudyError> {
        cp.split(blocks)
    }
    fn join(cps: Vec<HcsCheckpoint>) -> Result<HcsCheckpoint, StudyError> {
        HcsCheckpoint::join(cps)
    }
    fn join_parts(parts: Vec<HcsPart>) -> Result<HcsPart, StudyError> {
        HcsPart::join(parts)
    }
    fn study(&self) -> &HcsStudy {
        HcsRun::study(self)
    }
    fn block(&self) -> Range<usize> {
        self.replicas()
    }
    fn plan(&self, work: f64) -> f64 {
        work
    }
    fn step(&mut self, work: f64, group: &dyn Group) -> Result<bool, StudyError> {
        let replicas = self.study().replicas;
        self.advance_pooled(work, &mut pool(group, replicas))
    }
    fn fraction_done(&self) -> f64 {
        HcsRun::fraction_done(self)
    }
    fn at_exact_point(&self) -> bool {
        self.can_checkpoint()
    }
    fn checkpoint(&self) -> Result<HcsCheckpoint, ExecError> {
        Ok(HcsRun::checkpoint(self)?)
    }
    fn part(&self) -> HcsPart {
        HcsRun::part(self)
    }
    fn document(&self, part: HcsPart, wall: f64) -> Value {
        let doc = match part.into_result() {
            Ok(r) => serde_json::to_value(document(self.study(), &r, wall)),
            Err(e) => serde_json::to_value(early_document(self, &e.to_string(), wall)),
        };
        doc.expect("a document")
    }
    fn finished(
        study: HcsStudy,
        part: HcsPart,
        wall: f64,
        traffic: Option<Value>,
    ) -> Result<HcsFinished, StudyError> {
        Ok(HcsFinished {
            result: part.into_result()?,
            study,
            wall,
            traffic,
        })
    }
}
