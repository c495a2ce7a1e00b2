//! The run of a steady-state study in steps ([`HcsRun`]): the bulk warm-up,
//! the deep sampler's pilots and warm-up, the sampling; its checkpoints and
//! parts ([`super::parts`]).

use super::observer::{ReplicaAcc, Stage};
use super::{HcsCheckpoint, HcsPart, HcsResult, HcsStudy};
use crate::deep::{self, DeepAcc, LevelChoice, PartnerChoice};
use crate::ensemble::AnyEnsemble;
use crate::parts::{self, PilotData, ReplicaPool, WholeRun};
use crate::StudyError;
use granular_dsmc::{Axis, Levels};
use granular_kinetics::ParameterError;
use granular_similarity::WeightedDistribution;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// The most tracer pilot stages of a deep run (see [`crate::deep`]).
pub(super) const MAX_TRACER_PILOTS: u8 = 4;

/// Snapshot points advanced per [`HcsRun::step`] by [`HcsStudy::run`]
/// (and warm-up collisions per particle per step, in units of the snapshot
/// interval), so that a run can be interrupted and checkpointed often.
pub(super) const STEP_POINTS: usize = 16;

/// Where a run stands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "phase")]
pub(super) enum Phase {
    /// The bulk warm-up, done up to `done` collisions per particle.
    Warmup { done: f64 },
    /// Deep pilot `stage` (0: bulk snapshots; 1, 2: tracers), next point `next`.
    Pilot { stage: u8, next: usize },
    /// The deep warm-up, next point `next`.
    DeepWarmup { next: usize },
    /// Sampling, next snapshot point `next`.
    Sampling { next: usize },
}

/// The deep sampler's state between steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct DeepRun {
    /// Current levels (provisional during the pilots).
    pub(super) levels: Levels,
    /// The partner threshold.
    pub(super) partner_z: Option<f64>,
    /// τ at the start of the current pilot / warm-up phase.
    pub(super) phase_start: f64,
    /// Points of the deep warm-up.
    pub(super) warmup_points: usize,
    /// The population cap per replica.
    pub(super) cap: usize,
    /// True if the sampling is too short for deep blocks of four
    /// relaxation times (the errors may then be underestimated).
    #[serde(default)]
    pub(super) short_blocks: bool,
}

/// A scaled-HCS / driven study in progress: [`HcsRun::step`] advances all
/// replicas (warm-up first, then the deep pilots and warm-up if any, then
/// snapshot points); checkpoint between steps. A run of a block of the
/// replicas ([`HcsRun::new_block`]) is a part of a run split over
/// processes (see [`crate::parts`]); it advances with
/// [`HcsRun::advance_pooled`].
pub struct HcsRun {
    study: HcsStudy,
    phase: Phase,
    /// τ reached between two observation points, if the run stands there.
    between: Option<f64>,
    sampling_start: f64,
    deep: Option<DeepRun>,
    /// The replicas of this run (all, or a block).
    replicas: Range<usize>,
    accs: Vec<ReplicaAcc>,
    ensemble: AnyEnsemble,
}

impl HcsRun {
    /// Starts a run (nothing simulated yet).
    pub fn new(study: &HcsStudy) -> Result<Self, StudyError> {
        Self::new_block(study, 0..study.replicas)
    }

    /// Starts the part of a run that runs replicas `block` (k0..k1, a
    /// non-empty block of 0..`study.replicas`); see [`crate::parts`].
    pub fn new_block(study: &HcsStudy, block: Range<usize>) -> Result<Self, StudyError> {
        study.validate()?;
        parts::check_block(&block, study.replicas)?;
        let cfg = study.config()?;
        let spb = study.snapshots_per_block();
        let accs = block
            .clone()
            .map(|_| ReplicaAcc::new(study, spb))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            study: study.clone(),
            phase: Phase::Warmup { done: 0.0 },
            between: None,
            sampling_start: study.warmup,
            deep: None,
            accs,
            ensemble: AnyEnsemble::new(&cfg, block.clone(), study.threads)?,
            replicas: block,
        })
    }

    /// Restores a run (or the part of one, if the checkpoint holds a block
    /// of its replicas) from a checkpoint on `threads` threads (the result
    /// does not depend on it).
    pub fn resume(cp: HcsCheckpoint, threads: usize) -> Result<Self, StudyError> {
        let block = cp.replicas();
        let mut study = cp.study;
        study.threads = threads;
        study.validate()?;
        let cfg = study.config()?;
        let bad = || {
            StudyError::Parameter(ParameterError::Inconsistent(
                "checkpoint is inconsistent: phase, sample index or replica count".into(),
            ))
        };
        if block.is_empty()
            || block.end > study.replicas
            || (study.deep.is_some()
                && cp.deep.is_none()
                && !matches!(cp.phase, Phase::Warmup { .. }))
        {
            return Err(bad());
        }
        // a deep sampler's state or phase in a study without its deep spec
        // (`study.deep` = null in a pilot: a panic when the pilot ended,
        // found by the long checkpoint fuzz)
        if study.deep.is_none()
            && (cp.deep.is_some()
                || matches!(cp.phase, Phase::Pilot { .. } | Phase::DeepWarmup { .. }))
        {
            return Err(StudyError::Parameter(ParameterError::Inconsistent(
                "checkpoint is inconsistent: a deep sampler's state or phase in a study without \
                 deep"
                    .into(),
            )));
        }
        let ok = match cp.phase {
            Phase::Warmup { done } => done <= study.warmup,
            Phase::Pilot { stage, next } => {
                stage <= MAX_TRACER_PILOTS && cp.deep.is_some() && next <= study.pilot_points(stage)
            }
            Phase::DeepWarmup { next } => cp.deep.as_ref().is_some_and(|d| next <= d.warmup_points),
            // a deep study has its tracers from the pilots on (not in the
            // bulk warm-up)
            Phase::Sampling { next } => {
                next <= study.snapshots_per_replica() && (study.deep.is_none() || cp.deep.is_some())
            }
        };
        // the clocks of the phases: finite, not before the start and not
        // beyond any run's length (collisions ≤ 1e9 per particle per stage;
        // a phase start of −9.2·10¹⁸ was accepted and the run failed at
        // its end with "no blocks", found by the checkpoint fuzz)
        let clock_ok = |t: f64| t.is_finite() && (0.0..=1e10).contains(&t);
        if !clock_ok(cp.sampling_start)
            || cp.deep.as_ref().is_some_and(|d| !clock_ok(d.phase_start))
        {
            return Err(StudyError::Parameter(ParameterError::Inconsistent(
                "checkpoint is inconsistent: a phase starts outside [0, 1e10] collisions per particle"
                    .into(),
            )));
        }
        // ... nor ahead of the replicas: a phase started where the replicas
        // were (the engines stop at the first collision at or past a point),
        // and sampling_start is the warm-up's end until sampling starts (a
        // sampling start of 2³¹ collisions per particle in the sampling
        // phase ran the replicas there first: found by the long checkpoint
        // fuzz)
        let position = cp.states.collisions_per_particle(study.particles);
        let reached = |t: f64| t <= position * (1.0 + 1e-12) + 1e-9;
        let starts_ok = match (cp.phase, cp.deep.as_ref()) {
            (Phase::Sampling { .. }, _) => reached(cp.sampling_start),
            (Phase::Pilot { .. } | Phase::DeepWarmup { .. }, Some(d)) => {
                reached(d.phase_start) && cp.sampling_start == study.warmup
            }
            _ => cp.sampling_start == study.warmup,
        };
        if !starts_ok {
            return Err(StudyError::Parameter(ParameterError::Inconsistent(
                format!(
                "checkpoint is inconsistent: its phase starts (sampling_start, deep.phase_start) \
                 are not where its replicas are ({position} collisions per particle)"
            ),
            )));
        }
        if !ok {
            return Err(bad());
        }
        for acc in &cp.accs {
            acc.check(&study).map_err(|e| {
                StudyError::Parameter(ParameterError::Inconsistent(format!(
                    "checkpoint is inconsistent: accumulator: {e}"
                )))
            })?;
        }
        Ok(Self {
            study: study.clone(),
            phase: cp.phase,
            between: cp.between,
            sampling_start: cp.sampling_start,
            deep: cp.deep,
            accs: cp.accs,
            ensemble: AnyEnsemble::from_states(&cfg, cp.states, block.len(), threads)?,
            replicas: block,
        })
    }

    /// The study being run.
    pub fn study(&self) -> &HcsStudy {
        &self.study
    }

    /// The replicas this run runs (all of the study's, or a block).
    pub fn replicas(&self) -> Range<usize> {
        self.replicas.clone()
    }

    /// Fraction of the work done (in collisions per particle; the deep
    /// warm-up is estimated until the pilots have fixed it).
    pub fn fraction_done(&self) -> f64 {
        let s = &self.study;
        let dt = s.snapshot_interval;
        let pilots = match &s.deep {
            Some(_) => (s.pilot_points(0) + 2 * s.pilot_points(1)) as f64 * dt,
            None => 0.0,
        };
        let deep_warm = match (&s.deep, &self.deep) {
            (Some(_), Some(d))
                if !matches!(self.phase, Phase::Pilot { .. } | Phase::Warmup { .. }) =>
            {
                d.warmup_points as f64 * dt
            }
            (Some(d), _) => d.warmup.unwrap_or(100.0),
            (None, _) => 0.0,
        };
        let total = s.warmup + pilots + deep_warm + s.collisions;
        let done = match self.phase {
            Phase::Warmup { done } => done,
            Phase::Pilot { stage, next } => {
                s.warmup
                    + (0..stage).map(|k| s.pilot_points(k)).sum::<usize>() as f64 * dt
                    + next as f64 * dt
            }
            Phase::DeepWarmup { next } => s.warmup + pilots + next as f64 * dt,
            Phase::Sampling { next } => {
                s.warmup + pilots + deep_warm + next.saturating_sub(1) as f64 * dt
            }
        };
        (done / total).clamp(0.0, 1.0)
    }

    /// True when every snapshot has been taken.
    pub fn is_done(&self) -> bool {
        matches!(self.phase, Phase::Sampling { next } if next >= self.study.snapshots_per_replica())
    }

    /// One step: `max_points` snapshot intervals of work ([`HcsRun::advance`]).
    /// Returns true when the run is complete.
    pub fn step(&mut self, max_points: usize) -> Result<bool, StudyError> {
        self.advance(max_points.max(1) as f64 * self.study.snapshot_interval)
    }

    /// True while the bulk warm-up is not complete (no snapshots yet).
    pub fn in_warmup(&self) -> bool {
        matches!(self.phase, Phase::Warmup { .. })
    }

    /// True where [`HcsRun::checkpoint`] can be taken: always (the engine
    /// states are complete, running sums included, and the observers only
    /// change at observation points).
    pub fn can_checkpoint(&self) -> bool {
        true
    }

    /// The observation points of the current phase and the index of the
    /// next one (empty in the bulk warm-up).
    fn phase_points(&self) -> (Vec<f64>, usize) {
        let dt = self.study.snapshot_interval;
        let spaced = |start: f64, n: usize| -> Vec<f64> {
            (0..n).map(|i| start + (i + 1) as f64 * dt).collect()
        };
        match (self.phase, &self.deep) {
            (Phase::Warmup { .. }, _) => (Vec::new(), 0),
            (Phase::Pilot { stage, next }, Some(d)) => {
                (spaced(d.phase_start, self.study.pilot_points(stage)), next)
            }
            (Phase::DeepWarmup { next }, Some(d)) => (spaced(d.phase_start, d.warmup_points), next),
            (Phase::Sampling { next }, _) => {
                (self.study.snapshot_points_from(self.sampling_start), next)
            }
            _ => (Vec::new(), 0),
        }
    }

    /// About `work` collisions per particle: a part of the bulk warm-up
    /// until it is complete, then the observation points of the current
    /// phase within `work` of the current position, or a part of the
    /// interval to the next one. Returns true when the run is complete.
    ///
    /// The run in parts gives the same bits as in one piece: the engine
    /// stops exactly after a given number of collisions and continues as if
    /// it had not stopped, and its checkpointed state is complete.
    pub fn advance(&mut self, work: f64) -> Result<bool, StudyError> {
        let mut whole = WholeRun {
            replicas: self.study.replicas,
        };
        self.advance_pooled(work, &mut whole)
    }

    /// [`HcsRun::advance`] of a run that may be a part of one split over
    /// processes: at the end of a deep pilot stage the pilot data of all
    /// replicas are pooled through `pool` (see [`crate::parts`]). Every
    /// part must take the same steps (same `work` from the same point):
    /// the steps depend on nothing but the point and `work`.
    pub fn advance_pooled(
        &mut self,
        work: f64,
        pool: &mut dyn ReplicaPool,
    ) -> Result<bool, StudyError> {
        let work = if work.is_finite() && work > 0.0 {
            work
        } else {
            0.0
        };
        if let Phase::Warmup { done } = self.phase {
            let to = (done + work).min(self.study.warmup);
            self.ensemble.advance_all(Axis::CollisionsPerParticle, to);
            self.phase = if to >= self.study.warmup {
                if self.study.deep.is_some() {
                    self.start_pilot(0);
                    Phase::Pilot { stage: 0, next: 0 }
                } else {
                    Phase::Sampling { next: 0 }
                }
            } else {
                Phase::Warmup { done: to }
            };
            return Ok(self.is_done());
        }
        let (points, next) = self.phase_points();
        let here = self.between.unwrap_or(match next {
            0 => self.phase_origin(),
            k => points[k - 1],
        });
        let target = here + work;
        let end = next + points[next..].iter().take_while(|&&p| p <= target).count();
        if end == next && next < points.len() {
            self.ensemble
                .advance_all(Axis::CollisionsPerParticle, target);
            self.between = Some(target);
            return Ok(false);
        }
        self.between = None;
        self.ensemble.observe_points(
            Axis::CollisionsPerParticle,
            &points[next..end],
            &mut self.accs,
        );
        let done_phase = end >= points.len();
        if let Some(e) = self.accs.iter().find_map(|a| a.err.clone()) {
            if done_phase && matches!(self.phase, Phase::Pilot { .. }) {
                // the other parts are at the pooling now: tell them
                let _ = pool.pool(Err(e.clone().into()));
            }
            return Err(e.into());
        }
        match self.phase {
            Phase::Pilot { stage, .. } => {
                self.phase = Phase::Pilot { stage, next: end };
                if done_phase {
                    self.end_pilot(stage, pool)?;
                }
            }
            Phase::DeepWarmup { .. } => {
                self.phase = Phase::DeepWarmup { next: end };
                if done_phase {
                    let d = self.deep.as_ref().expect("deep state in the warm-up");
                    self.sampling_start =
                        d.phase_start + d.warmup_points as f64 * self.study.snapshot_interval;
                    self.start_sampling();
                }
            }
            Phase::Sampling { .. } => self.phase = Phase::Sampling { next: end },
            Phase::Warmup { .. } => {}
        }
        Ok(self.is_done())
    }

    /// τ where the current phase starts.
    fn phase_origin(&self) -> f64 {
        match (self.phase, &self.deep) {
            (Phase::Pilot { .. } | Phase::DeepWarmup { .. }, Some(d)) => d.phase_start,
            (Phase::Sampling { .. }, _) => self.sampling_start,
            _ => self.study.warmup,
        }
    }

    /// τ now (all replicas are at the same point between steps).
    fn now(&self) -> f64 {
        let dt = self.study.snapshot_interval;
        match (&self.deep, self.phase) {
            (Some(d), Phase::Pilot { next, .. } | Phase::DeepWarmup { next }) => {
                d.phase_start + next as f64 * dt
            }
            _ => self.study.warmup,
        }
    }

    /// Starts pilot `stage`: fresh pilot accumulators; stage 0 observes the bulk.
    fn start_pilot(&mut self, stage: u8) {
        let start = if stage == 0 {
            self.study.warmup
        } else {
            self.now()
        };
        let spec = self.study.deep.clone().expect("deep spec");
        for a in self.accs.iter_mut() {
            a.stage = if stage == 0 {
                Stage::BulkPilot
            } else {
                Stage::TracerPilot
            };
            a.pilot = WeightedDistribution::new(self.study.gas.dim(), self.study.bins, 1).ok();
        }
        match self.deep.as_mut() {
            Some(d) => d.phase_start = start,
            None => {
                self.deep = Some(DeepRun {
                    levels: Levels::none(),
                    partner_z: None,
                    phase_start: start,
                    warmup_points: 0,
                    cap: spec.tracers,
                    short_blocks: false,
                })
            }
        }
    }

    /// The pilot table pooled over all replicas in replica order, through
    /// `pool` (the collective step of a run split into parts).
    fn pilot_table(
        &mut self,
        pool: &mut dyn ReplicaPool,
    ) -> Result<granular_similarity::PhiTable, StudyError> {
        let local = PilotData {
            replicas: self.replicas.clone(),
            pilots: self.accs.iter_mut().map(|a| a.pilot.take()).collect(),
        };
        let mut acc = pool.pool(Ok(local))?.0;
        acc.close_block();
        // the blocks only serve the errors of the tail mass (one block per
        // snapshot and replica)
        Ok(acc.phi()?)
    }

    /// Ends pilot `stage`: places the levels (and after pilot 0 attaches the
    /// tracers), then starts the next stage or the deep warm-up.
    fn end_pilot(&mut self, stage: u8, pool: &mut dyn ReplicaPool) -> Result<(), StudyError> {
        let spec = self.study.deep.clone().expect("deep spec");
        let table = self.pilot_table(pool)?;
        let form = self.study.tail_form();
        let theory = self.study.theory_tail_slope();
        let floor = spec.depth / 10.0;
        let levels = match &spec.levels {
            LevelChoice::Given(z) => Levels::geometric(z.clone(), spec.split)?,
            LevelChoice::None => Levels::none(),
            LevelChoice::Auto => deep::levels_from(&table, form, spec.split, floor, theory)?,
        };
        if stage == 0 {
            let zp = match spec.partner_z {
                PartnerChoice::Off => None,
                PartnerChoice::At(z) => Some(z),
                PartnerChoice::Auto => {
                    deep::z_at_tail_mass(&table, 200.0 / self.study.particles as f64)
                }
            };
            let tc = spec.tracer_config(levels.clone(), zp)?;
            let cap = tc.max_tracers;
            self.ensemble.attach_tracers(&tc)?;
            let d = self.deep.as_mut().expect("deep state");
            d.partner_z = zp;
            d.cap = cap;
        } else {
            self.ensemble.set_tracer_levels(&levels)?;
        }
        self.deep.as_mut().expect("deep state").levels = levels;
        let given = !matches!(spec.levels, LevelChoice::Auto);
        // tracer pilots: at least two, then until the pilot resolves the
        // tail mass to ten times the floor (at most MAX_TRACER_PILOTS)
        let reached = deep::resolved_tail_mass(&table) <= 10.0 * floor;
        let more = stage <= 1 || (stage < MAX_TRACER_PILOTS && !reached);
        if more && !given {
            self.start_pilot(stage + 1);
            self.phase = Phase::Pilot {
                stage: stage + 1,
                next: 0,
            };
        } else {
            let now = self.now();
            let pilots = if given {
                0.0
            } else {
                stage as f64 * self.study.pilot_points(1) as f64 * self.study.snapshot_interval
            };
            let w = self
                .study
                .deep_warmup(&self.deep.as_ref().expect("deep").levels, pilots);
            for a in self.accs.iter_mut() {
                a.stage = Stage::Idle;
            }
            let d = self.deep.as_mut().expect("deep state");
            d.phase_start = now;
            d.warmup_points = (w / self.study.snapshot_interval).ceil() as usize;
            self.phase = Phase::DeepWarmup { next: 0 };
            if d.warmup_points == 0 {
                self.sampling_start = now;
                self.start_sampling();
            }
        }
        Ok(())
    }

    fn start_sampling(&mut self) {
        let half = (self.study.snapshots_per_replica() / 2) as u64;
        let dim = self.study.gas.dim();
        let bins = self.study.bins;
        let deep = self.study.deep.is_some();
        let (deep_spb, short) = self.deep.as_ref().map_or((1, false), |d| {
            self.study.deep_snapshots_per_block(&d.levels)
        });
        if let Some(d) = self.deep.as_mut() {
            d.short_blocks = short;
        }
        for a in self.accs.iter_mut() {
            a.stage = Stage::Sampling;
            if deep {
                a.deep = WeightedDistribution::new(dim, bins, deep_spb)
                    .ok()
                    .map(|h| DeepAcc {
                        halves: [h.clone(), h],
                        population: 0.0,
                        snapshots: 0,
                        max_population: 0,
                        counters: Default::default(),
                    });
                a.half_at = half;
            }
        }
        self.phase = Phase::Sampling { next: 0 };
    }

    /// A checkpoint of the run as it stands (always exact; a `Result` for
    /// the callers that handle runs whose checkpoints are not).
    pub fn checkpoint(&self) -> Result<HcsCheckpoint, StudyError> {
        Ok(HcsCheckpoint {
            study: self.study.clone(),
            phase: self.phase,
            between: self.between,
            sampling_start: self.sampling_start,
            deep: self.deep.clone(),
            first_replica: self.replicas.start,
            accs: self.accs.clone(),
            states: self.ensemble.states(),
        })
    }

    /// The accumulators of this run's replicas as they stand (what a part
    /// contributes to the result of a run split into parts).
    pub fn part(&self) -> HcsPart {
        HcsPart {
            study: self.study.clone(),
            phase: self.phase,
            between: self.between,
            sampling_start: self.sampling_start,
            deep: self.deep.clone(),
            replicas: self.replicas.clone(),
            accs: self.accs.clone(),
        }
    }

    /// The analysis of the snapshots so far (partial if the run is not done;
    /// an error if sampling has not started; a part has none, see
    /// [`HcsPart::join`]).
    pub fn result(&self) -> Result<HcsResult, StudyError> {
        self.part().into_result()
    }

    /// Finishes the run: the analysis of all snapshots.
    pub fn finish(self) -> Result<HcsResult, StudyError> {
        self.result()
    }
}
