//! A steady-state run's checkpoints ([`HcsCheckpoint`]) and parts
//! ([`HcsPart`]): the state of a block of replicas, joined in replica order
//! into the whole run's and split into any blocks again.

use super::observer::ReplicaAcc;
use super::run::{DeepRun, Phase};
use super::{HcsResult, HcsStudy};
use crate::ensemble::ReplicaStates;
use crate::parts;
use crate::StudyError;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// A resumable snapshot of a scaled-HCS / driven run, taken between steps:
/// restoring it continues bit for bit. A snapshot of a block of replicas
/// (a part of a run, [`HcsRun::new_block`](super::HcsRun::new_block))
/// holds that block; the blocks' snapshots [`HcsCheckpoint::join`] into the whole run's, and
/// [`HcsCheckpoint::split`] shares it out into any blocks again.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HcsCheckpoint {
    /// The study (all inputs).
    pub study: HcsStudy,
    pub(super) phase: Phase,
    #[serde(default)]
    pub(super) between: Option<f64>,
    /// τ of the first sampling point.
    pub(super) sampling_start: f64,
    pub(super) deep: Option<DeepRun>,
    /// The first replica of the snapshot (0 for a whole run; absent in
    /// files of whole runs).
    #[serde(default, skip_serializing_if = "crate::cooling::is_zero")]
    pub(super) first_replica: usize,
    /// The per-replica accumulators.
    pub(super) accs: Vec<ReplicaAcc>,
    /// The engine states.
    pub(super) states: ReplicaStates,
}

type Shared<'a> = (
    &'a HcsStudy,
    &'a Phase,
    &'a Option<f64>,
    f64,
    &'a Option<DeepRun>,
);

/// The state every part of a run shares (identical on all parts between
/// steps): the study apart from its thread count, the phase, where the
/// sampling started, the deep sampler's levels.
fn same_run(a: Shared<'_>, b: Shared<'_>) -> bool {
    let threads = HcsStudy {
        threads: a.0.threads,
        ..b.0.clone()
    };
    threads == *a.0 && a.1 == b.1 && a.2 == b.2 && a.3.to_bits() == b.3.to_bits() && a.4 == b.4
}

impl HcsCheckpoint {
    /// The replicas it holds.
    pub fn replicas(&self) -> Range<usize> {
        self.first_replica..self.first_replica + self.accs.len()
    }

    fn shared(&self) -> Shared<'_> {
        (
            &self.study,
            &self.phase,
            &self.between,
            self.sampling_start,
            &self.deep,
        )
    }

    /// Joins the snapshots of the blocks of a run, taken between the same
    /// two steps and given in block order, into the snapshot of the whole run.
    pub fn join(parts: Vec<HcsCheckpoint>) -> Result<Self, StudyError> {
        let first = parts::first_of_same_run(
            &parts,
            |p, first| same_run(p.shared(), first.shared()),
            "different studies or phases",
        )?;
        let (study, phase, between, sampling_start, deep) = (
            first.study.clone(),
            first.phase,
            first.between,
            first.sampling_start,
            first.deep.clone(),
        );
        let mut accs = Vec::new();
        let mut states = Vec::new();
        for p in parts {
            let range = p.replicas();
            accs.push((range.clone(), p.accs));
            states.push((range, p.states));
        }
        Ok(Self {
            phase,
            between,
            sampling_start,
            deep,
            first_replica: 0,
            accs: parts::join_blocks(accs, study.replicas)?,
            states: ReplicaStates::join(states, study.replicas)?,
            study,
        })
    }

    /// The snapshots of `blocks` of the replicas it holds (contiguous,
    /// covering them, in order): a joined snapshot shared out again.
    pub fn split(self, blocks: &[Range<usize>]) -> Result<Vec<Self>, StudyError> {
        let whole = self.replicas();
        if self.states.len() != self.accs.len() {
            return Err(parts::inconsistent("as many engine states as accumulators"));
        }
        let accs = parts::split_blocks(self.accs, whole.clone(), blocks)?;
        let states = self.states.split(whole, blocks)?;
        Ok(blocks
            .iter()
            .zip(accs.into_iter().zip(states))
            .map(|(b, (accs, states))| Self {
                study: self.study.clone(),
                phase: self.phase,
                between: self.between,
                sampling_start: self.sampling_start,
                deep: self.deep.clone(),
                first_replica: b.start,
                accs,
                states,
            })
            .collect())
    }
}

/// The accumulators of a block of replicas of a scaled-HCS / driven run:
/// what a part of a run split over processes contributes to the result
/// (the engine states stay where they are: this is the accumulator size,
/// independent of N and of the number of collisions). The parts
/// [`HcsPart::join`] into the whole run's, whose analysis is that of the
/// run in one piece, bit for bit.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HcsPart {
    pub(super) study: HcsStudy,
    pub(super) phase: Phase,
    pub(super) between: Option<f64>,
    pub(super) sampling_start: f64,
    pub(super) deep: Option<DeepRun>,
    pub(super) replicas: Range<usize>,
    pub(super) accs: Vec<ReplicaAcc>,
}

impl HcsPart {
    /// The replicas of the part.
    pub fn replicas(&self) -> Range<usize> {
        self.replicas.clone()
    }

    fn shared(&self) -> Shared<'_> {
        (
            &self.study,
            &self.phase,
            &self.between,
            self.sampling_start,
            &self.deep,
        )
    }

    /// Joins the parts of a run (taken between the same two steps, in
    /// block order) into the whole run's.
    pub fn join(parts: Vec<HcsPart>) -> Result<Self, StudyError> {
        let first = parts::first_of_same_run(
            &parts,
            |p, first| same_run(p.shared(), first.shared()),
            "different studies or phases",
        )?;
        let whole = Self {
            study: first.study.clone(),
            phase: first.phase,
            between: first.between,
            sampling_start: first.sampling_start,
            deep: first.deep.clone(),
            replicas: 0..first.study.replicas,
            accs: Vec::new(),
        };
        let accs = parts::join_blocks(
            parts.into_iter().map(|p| (p.replicas, p.accs)),
            whole.study.replicas,
        )?;
        Ok(Self { accs, ..whole })
    }

    /// The analysis of the snapshots so far (see
    /// [`HcsRun::result`](super::HcsRun::result)); only the whole run has
    /// one.
    pub fn result(&self) -> Result<HcsResult, StudyError> {
        self.clone().into_result()
    }

    /// [`HcsPart::result`], consuming the part.
    pub fn into_result(self) -> Result<HcsResult, StudyError> {
        if self.replicas != (0..self.study.replicas) {
            return Err(parts::inconsistent(format!(
                "replicas {:?} are a part of the run of {}: join the parts for its result",
                self.replicas, self.study.replicas
            )));
        }
        let mut deep_accs = Vec::new();
        let reps = self
            .accs
            .into_iter()
            .map(|mut a| {
                if let Some(d) = a.deep.take() {
                    deep_accs.push(d);
                }
                a.finish()
            })
            .collect::<Result<Vec<_>, _>>()?;
        let deep = match (self.deep, deep_accs.is_empty()) {
            (Some(d), false) => Some((deep_accs, d, self.sampling_start - self.study.warmup)),
            _ => None,
        };
        self.study.analyse(reps, deep)
    }
}
