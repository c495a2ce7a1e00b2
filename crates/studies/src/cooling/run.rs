//! A cooling run: its state machine ([`CoolingRun`]), its checkpoints
//! ([`CoolingCheckpoint`]) and its parts (blocks of replicas run apart and
//! joined in replica order, [`CoolingPart`]).

use super::analysis::{analyse, average};
use super::{CoolingResult, CoolingStudy, CoolingTrace};
use crate::ensemble::{AnyEnsemble, ReplicaStates};
use crate::{parts, StudyError};
use granular_dsmc::{Axis, Trace};
use granular_kinetics::ParameterError;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// A resumable snapshot of a cooling run, taken between any two steps (at
/// a sample point or between two): restoring it continues bit for bit. A snapshot of a block of replicas
/// (a part of a run, [`CoolingRun::new_block`]) holds that block; the
/// blocks' snapshots [`CoolingCheckpoint::join`] into the whole run's, and
/// [`CoolingCheckpoint::split`] shares it out into any blocks again.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CoolingCheckpoint {
    /// The study (all inputs).
    pub study: CoolingStudy,
    /// Index of the next sample point of the replicas furthest behind (on
    /// the time axis the replicas may stand at different points: each
    /// trace holds the points its replica has observed).
    pub next: usize,
    /// The first replica of the snapshot (0 for a whole run; absent in
    /// files of whole runs).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub first_replica: usize,
    /// The samples recorded so far, per replica.
    pub traces: Vec<Trace>,
    /// The engine states.
    pub states: ReplicaStates,
}

/// The traces cut to their first `points` samples (the points that all
/// replicas have).
fn truncated(mut traces: Vec<Trace>, points: usize) -> Vec<Trace> {
    for t in &mut traces {
        t.samples.truncate(points);
    }
    traces
}

pub(crate) fn is_zero(k: &usize) -> bool {
    *k == 0
}

/// `a` and `b` are the same study apart from the thread count (which
/// never changes a result and may differ between the parts of a run).
fn same_study(a: &CoolingStudy, b: &CoolingStudy) -> bool {
    CoolingStudy {
        threads: a.threads,
        ..*b
    } == *a
}

impl CoolingCheckpoint {
    /// The replicas it holds.
    pub fn replicas(&self) -> Range<usize> {
        self.first_replica..self.first_replica + self.traces.len()
    }

    /// Joins the snapshots of the blocks of a run, taken after the same
    /// step and given in block order, into the snapshot of the whole run.
    pub fn join(parts: Vec<CoolingCheckpoint>) -> Result<Self, StudyError> {
        let first = parts::first_of_same_run(
            &parts,
            |p, first| same_study(&p.study, &first.study),
            "different studies",
        )?;
        let study = first.study;
        let next = parts.iter().map(|p| p.next).min().unwrap_or(0);
        let mut traces = Vec::new();
        let mut states = Vec::new();
        for p in parts {
            let range = p.replicas();
            traces.push((range.clone(), p.traces));
            states.push((range, p.states));
        }
        Ok(Self {
            study,
            next,
            first_replica: 0,
            traces: parts::join_blocks(traces, study.replicas)?,
            states: ReplicaStates::join(states, study.replicas)?,
        })
    }

    /// The snapshots of `blocks` of the replicas it holds (contiguous,
    /// covering them, in order): a joined snapshot shared out again.
    pub fn split(self, blocks: &[Range<usize>]) -> Result<Vec<Self>, StudyError> {
        let whole = self.replicas();
        if self.states.len() != self.traces.len() {
            return Err(parts::inconsistent("as many engine states as traces"));
        }
        let traces = parts::split_blocks(self.traces, whole.clone(), blocks)?;
        let states = self.states.split(whole, blocks)?;
        Ok(blocks
            .iter()
            .zip(traces.into_iter().zip(states))
            .map(|(b, (traces, states))| Self {
                study: self.study,
                next: self.next,
                first_replica: b.start,
                traces,
                states,
            })
            .collect())
    }
}

/// Where one step of a cooling run goes: planned by [`CoolingRun::plan`],
/// taken by [`CoolingRun::advance_planned`]. The parts of a run split
/// over processes take the plan of the part that holds replica 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CoolingStep {
    /// On the collisions axis: to this many collisions per particle,
    /// through the sample points up to it.
    Collisions(f64),
    /// On the time axis: through the sample points before index `end`,
    /// each replica with at most `collisions` collisions per particle, so
    /// that a step stays short however far apart the points are (a replica
    /// stopped by the bound stands between two points; the next step goes
    /// on from there, bit for bit).
    Points {
        /// One past the last sample point of the step.
        end: usize,
        /// The most collisions per particle of a replica in the step.
        collisions: f64,
    },
}

/// The samples of a block of replicas of a cooling run: what a part of a
/// run split over processes contributes to the result. The parts
/// [`CoolingPart::join`] into the whole run's, whose trace and analysis
/// are those of the run in one piece, bit for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoolingPart {
    /// The study.
    pub study: CoolingStudy,
    /// Index of the next sample point.
    pub next: usize,
    /// The replicas.
    pub replicas: Range<usize>,
    /// Their samples so far.
    pub traces: Vec<Trace>,
}

impl CoolingPart {
    /// Joins the parts of a run (taken after the same step, block order)
    /// into the whole, at the sample points that all of them have.
    pub fn join(parts: Vec<CoolingPart>) -> Result<Self, StudyError> {
        let first = parts::first_of_same_run(
            &parts,
            |p, first| same_study(&p.study, &first.study),
            "different studies",
        )?;
        let study = first.study;
        let next = parts.iter().map(|p| p.next).min().unwrap_or(0);
        let traces = parts::join_blocks(
            parts
                .into_iter()
                .map(|p| (p.replicas, truncated(p.traces, next))),
            study.replicas,
        )?;
        Ok(Self {
            study,
            next,
            replicas: 0..study.replicas,
            traces,
        })
    }

    /// The replica-averaged trace of its replicas (of the run, for the whole).
    pub fn trace(&self) -> CoolingTrace {
        average(&self.traces)
    }

    /// The analysis of the samples so far (see [`CoolingRun::result`]);
    /// only the whole run has one.
    pub fn result(&self) -> Result<CoolingResult, StudyError> {
        self.clone().into_result()
    }

    /// [`CoolingPart::result`], consuming the part.
    pub fn into_result(self) -> Result<CoolingResult, StudyError> {
        if self.replicas != (0..self.study.replicas) {
            return Err(parts::inconsistent(format!(
                "replicas {:?} are a part of the run of {}: join the parts for its result",
                self.replicas, self.study.replicas
            )));
        }
        if self.next < 3 {
            return Err(StudyError::Analysis(
                granular_similarity::SimilarityError::InsufficientData(format!(
                    "only {} sample points so far",
                    self.next
                )),
            ));
        }
        let mut study = self.study;
        if self.next < study.samples + 1 {
            // analyse the part that was run
            study.samples = self.next - 1;
        }
        analyse(&study, self.traces)
    }
}

/// A cooling run in progress: advance it with [`CoolingRun::step`] (one
/// sample point) or [`CoolingRun::advance`] (a given amount of work),
/// checkpoint it between any two steps, finish it for the result. A run of a
/// block of the replicas ([`CoolingRun::new_block`]) is a part of a run
/// split over processes (see [`crate::parts`]).
pub struct CoolingRun {
    study: CoolingStudy,
    axis: Axis,
    points: Vec<f64>,
    next: usize,
    /// Collisions per particle reached by [`CoolingRun::advance`] between
    /// two sample points (collisions axis only), if the run stands there.
    between: Option<f64>,
    /// The replicas of this run (all, or a block).
    replicas: Range<usize>,
    traces: Vec<Trace>,
    ensemble: AnyEnsemble,
}

impl CoolingRun {
    /// Starts a run (nothing simulated yet).
    pub fn new(study: &CoolingStudy) -> Result<Self, StudyError> {
        Self::new_block(study, 0..study.replicas)
    }

    /// Starts the part of a run that runs replicas `block` (k0..k1, a
    /// non-empty block of 0..`study.replicas`); see [`crate::parts`].
    pub fn new_block(study: &CoolingStudy, block: Range<usize>) -> Result<Self, StudyError> {
        study.validate()?;
        parts::check_block(&block, study.replicas)?;
        let cfg = study.config()?;
        let ensemble = AnyEnsemble::new(&cfg, block.clone(), study.threads)?;
        let (axis, points) = study.axis_points();
        Ok(Self {
            study: *study,
            axis,
            points,
            next: 0,
            between: None,
            traces: vec![Trace::default(); block.len()],
            replicas: block,
            ensemble,
        })
    }

    /// Restores a run (or the part of one, if the checkpoint holds a block
    /// of its replicas) from a checkpoint, on `threads` threads (the result
    /// does not depend on it).
    pub fn resume(cp: CoolingCheckpoint, threads: usize) -> Result<Self, StudyError> {
        let mut study = cp.study;
        study.threads = threads;
        study.validate()?;
        let cfg = study.config()?;
        let (axis, points) = study.axis_points();
        let bad = |what: &str| {
            StudyError::Parameter(ParameterError::Inconsistent(format!(
                "checkpoint is inconsistent: {what}"
            )))
        };
        let block = cp.replicas();
        if cp.next > points.len() || block.is_empty() || block.end > study.replicas {
            return Err(bad("sample index or replica count"));
        }
        if cp
            .traces
            .iter()
            .any(|t| !(cp.next..=points.len()).contains(&t.samples.len()))
        {
            return Err(bad("trace lengths"));
        }
        let next = cp.traces.iter().map(|t| t.samples.len()).min().unwrap_or(0);
        // between two points on the collisions axis: where the replicas stand
        let position = cp.states.collisions_per_particle(study.particles);
        let last = next.checked_sub(1).map_or(0.0, |k| points[k]);
        let between =
            (axis == Axis::CollisionsPerParticle && next < points.len() && position > last)
                .then_some(position);
        let ensemble = AnyEnsemble::from_states(&cfg, cp.states, block.len(), threads)?;
        Ok(Self {
            study,
            axis,
            points,
            next,
            between,
            traces: cp.traces,
            replicas: block,
            ensemble,
        })
    }

    /// The study being run.
    pub fn study(&self) -> &CoolingStudy {
        &self.study
    }

    /// The replicas this run runs (all of the study's, or a block).
    pub fn replicas(&self) -> Range<usize> {
        self.replicas.clone()
    }

    /// Fraction of the run done: sample points, and on the collisions axis
    /// the part of the interval to the next point already simulated.
    pub fn fraction_done(&self) -> f64 {
        if self.axis == Axis::Time {
            // the points each replica has observed
            let seen: usize = self.traces.iter().map(|t| t.samples.len()).sum();
            return seen as f64 / (self.traces.len() * self.points.len()) as f64;
        }
        let part = match (self.between, self.next) {
            (Some(c), k) if k > 0 && k < self.points.len() => {
                let (a, b) = (self.points[k - 1], self.points[k]);
                ((c - a) / (b - a)).clamp(0.0, 1.0)
            }
            _ => 0.0,
        };
        (self.next as f64 + part) / self.points.len() as f64
    }

    /// True when all replicas stand at the same sample point (a
    /// checkpoint resumes bit for bit anywhere: [`CoolingRun::checkpoint`]).
    pub fn at_sample_point(&self) -> bool {
        self.between.is_none() && self.traces.iter().all(|t| t.samples.len() == self.next)
    }

    /// True when every sample point has been taken.
    pub fn is_done(&self) -> bool {
        self.next >= self.points.len()
    }

    /// Advances all replicas to the next sample point and records it.
    /// Returns true when the run is complete.
    pub fn step(&mut self) -> Result<bool, StudyError> {
        if self.is_done() {
            return Ok(true);
        }
        self.observe_through(self.next + 1, u64::MAX);
        Ok(self.is_done())
    }

    /// Advances all replicas by about `work` collisions per particle: on
    /// the collisions axis through the sample points up to that many
    /// collisions per particle beyond the current position, stopping
    /// between two points if the next one is further; on the time axis
    /// through as many sample points as took about that much work so far
    /// (at least one), each replica with at most `work` collisions per
    /// particle (stopping between two points if the next is further).
    /// Returns true when the run is complete.
    ///
    /// The result does not depend on how the run is cut into calls: the
    /// engine stops exactly after a given number of collisions and continues
    /// from there as if it had not stopped (tested), and a checkpoint taken
    /// between two calls resumes bit for bit.
    pub fn advance(&mut self, work: f64) -> Result<bool, StudyError> {
        self.advance_planned(self.plan(work))
    }

    /// The step of [`CoolingRun::advance`]`(work)` from where the run
    /// stands (on the time axis it depends on the first replica's
    /// collisions so far: in a run split into parts, the part that holds
    /// replica 0 plans for all).
    pub fn plan(&self, work: f64) -> CoolingStep {
        let work = crate::ensemble::step_work(work);
        let len = self.points.len();
        match self.axis {
            Axis::CollisionsPerParticle => {
                let here = self
                    .between
                    .unwrap_or_else(|| self.next.checked_sub(1).map_or(0.0, |k| self.points[k]));
                CoolingStep::Collisions(here + work)
            }
            Axis::Time => {
                // collisions per particle per sample interval so far
                let seen = &self.traces[0].samples;
                let per_point = match seen.last() {
                    Some(s) if seen.len() > 1 && s.collisions_per_particle > 0.0 => {
                        s.collisions_per_particle / (seen.len() - 1) as f64
                    }
                    _ => f64::INFINITY,
                };
                let k = ((work / per_point).floor() as usize).max(1);
                CoolingStep::Points {
                    end: self.next.saturating_add(k).min(len),
                    collisions: work,
                }
            }
        }
    }

    /// Takes the step `step` ([`CoolingRun::plan`]); a step that is not
    /// ahead of the run, or not on its axis, does nothing. Returns true
    /// when the run is complete.
    pub fn advance_planned(&mut self, step: CoolingStep) -> Result<bool, StudyError> {
        if self.is_done() {
            return Ok(true);
        }
        match (self.axis, step) {
            (Axis::CollisionsPerParticle, CoolingStep::Collisions(target)) => {
                let end = crate::ensemble::points_through(&self.points, self.next, target);
                if end > self.next {
                    self.observe_through(end, u64::MAX);
                } else {
                    self.ensemble.advance_all(self.axis, target);
                    self.between = Some(target);
                }
            }
            (Axis::Time, CoolingStep::Points { end, collisions }) if end > self.next => {
                // pair collisions: N/2 per collision per particle (at least one)
                let work = crate::ensemble::step_work(collisions);
                let cap = (work * self.study.particles as f64 / 2.0).ceil().max(1.0) as u64;
                self.observe_through(end.min(self.points.len()), cap);
            }
            _ => {}
        }
        Ok(self.is_done())
    }

    /// Advances every replica from the sample points it has observed
    /// through those up to index `end` (exclusive), recording them, with at
    /// most `cap` pair collisions each (a replica stopped by it stands
    /// between two points).
    fn observe_through(&mut self, end: usize, cap: u64) {
        let mut from: Vec<usize> = self.traces.iter().map(|t| t.samples.len()).collect();
        self.ensemble.observe_points_at_most(
            self.axis,
            &self.points[..end],
            &mut from,
            &mut self.traces,
            cap,
        );
        self.next = from.into_iter().min().unwrap_or(end);
        self.between = None;
    }

    /// A checkpoint of the run as it stands (anywhere between two steps:
    /// it resumes bit for bit).
    pub fn checkpoint(&self) -> CoolingCheckpoint {
        CoolingCheckpoint {
            study: self.study,
            next: self.next,
            first_replica: self.replicas.start,
            traces: self.traces.clone(),
            states: self.ensemble.states(),
        }
    }

    /// The samples so far of this run's replicas (what a part contributes
    /// to the result of a run split into parts).
    pub fn part(&self) -> CoolingPart {
        CoolingPart {
            study: self.study,
            next: self.next,
            replicas: self.replicas.clone(),
            traces: truncated(self.traces.clone(), self.next),
        }
    }

    /// The replica-averaged trace so far (at the points all replicas
    /// have), without any fit (what a run keeps when the analysis of its
    /// trace fails; of a part's replicas only).
    pub fn trace(&self) -> CoolingTrace {
        average(&truncated(self.traces.clone(), self.next))
    }

    /// The analysis of the samples so far (a partial result if the run is
    /// not done; needs at least 3 sample points; a part has none, see
    /// [`CoolingPart::join`]).
    pub fn result(&self) -> Result<CoolingResult, StudyError> {
        self.part().into_result()
    }

    /// Finishes the run: the analysis of the complete trace.
    pub fn finish(self) -> Result<CoolingResult, StudyError> {
        self.result()
    }
}
