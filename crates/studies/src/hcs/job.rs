//! A steady-state run as the executor ([`crate::exec`]) drives it: a
//! [`ReplicaRun`] (in an MPI job this rank's block of replicas, whose steps
//! — the deep sampler's pooling of pilot data included —, checkpoints and
//! documents are collective).

use super::document::{document, early_document};
use super::{HcsCheckpoint, HcsPart, HcsResult, HcsRun, HcsStudy};
use super::{Precision, TailSpec};
use crate::arrays::{self, Arrays};
use crate::catalog::{self, CatalogError, Inputs, IntoOutput, Output, Run, Study, Table};
use crate::exec::checkpoint::{self, Read};
use crate::exec::group::Group;
use crate::exec::group::Solo;
use crate::exec::replicas::{pool, ReplicaJob, ReplicaRun};
use crate::exec::{with_traffic, ExecError};
use crate::StudyError;
use serde_json::Value;
use std::ops::Range;
use std::path::Path;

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

/// `granular tail` / Python's `estimate` in the [`catalog`]: the inputs of
/// [`TailSpec`] plus `precision` (a [`Precision`] word that sets the sizes
/// before the other inputs).
pub static STUDY: Study = Study {
    name: "tail",
    aliases: &["estimate"],
    defaults: tail_defaults,
    start: start_tail,
    resume: resume_tail,
};

fn tail_defaults() -> Value {
    catalog::json(&TailSpec::DEFAULT)
}

fn start_tail(inputs: &Inputs) -> Result<Box<dyn Run>, CatalogError> {
    let (inputs, precision) = catalog::take(inputs, "precision");
    let mut base = tail_defaults();
    if let Some(p) = precision {
        let Value::String(word) = &p else {
            return Err(CatalogError::WrongType(format!(
                "invalid precision = {p}: must be a str"
            )));
        };
        let (particles, replicas, collisions) = word
            .parse::<Precision>()
            .map_err(|e| ExecError::Refused(e.to_string()))?
            .sizes();
        base["particles"] = particles.into();
        base["replicas"] = replicas.into();
        base["collisions"] = collisions.into();
    }
    let spec: TailSpec = catalog::spec_of(base, &inputs)?;
    let study = spec.study().map_err(ExecError::from)?;
    Ok(Box::new(HcsJob::start(&study, Value::Null, Solo)?))
}

fn resume_tail(path: &Path, read: &Read, threads: usize) -> Result<Box<dyn Run>, ExecError> {
    let cp = checkpoint::decode(path, &read.payload);
    Ok(Box::new(HcsJob::resume(Some(cp), threads, Solo)?))
}

impl IntoOutput for HcsFinished {
    /// The document with φ (`phi`), the local slopes (`local_slope`) and,
    /// with the deep sampler, the deep φ (`deep.phi`) and its level
    /// boundaries (`deep.levels.z`) as tables ([`arrays::hcs`]).
    fn into_output(self) -> Output {
        let document = self.document();
        let (mut phi, mut slope, mut deep) =
            (Arrays::default(), Arrays::default(), Arrays::default());
        let mut levels = Arrays::default();
        for (name, col) in arrays::hcs(&self.result).columns {
            if name == "deep_levels" {
                levels.columns.push(("z".into(), col));
            } else if let Some(k) = name.strip_prefix("deep_") {
                deep.columns.push((k.to_string(), col));
            } else if let Some(k) = name.strip_prefix("local_slope_") {
                slope.columns.push((k.to_string(), col));
            } else if name == "local_slope" {
                slope.columns.push(("slope".into(), col));
            } else {
                phi.columns.push((name, col));
            }
        }
        let mut tables = vec![Table::at(&["phi"], phi), Table::at(&["local_slope"], slope)];
        if document["deep"].is_object() {
            tables.push(Table::at(&["deep", "phi"], deep));
            if !levels.columns.is_empty() {
                tables.push(Table {
                    merge: true,
                    ..Table::at(&["deep", "levels"], levels)
                });
            }
        }
        Output { document, tables }
    }
}
