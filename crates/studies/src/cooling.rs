//! Free cooling: T(t), a2(t) and Haff's constant A from independent replicas.

use crate::ensemble::{AnyEnsemble, ReplicaStates};
use crate::{parts, StudyError};
use granular_dsmc::{Axis, Config, Drive, Kernel, Sample, Trace};
pub use granular_dsmc::{Clock, Init};
pub use granular_kinetics::GasProperties;
use granular_kinetics::{theory, ParameterError};
use granular_similarity::haff::fit_exponential_cooling;
use granular_similarity::haff::{FitStart, HaffErrors, HaffFit, HaffOptions, HaffTrace};
pub use granular_similarity::Estimate;
use granular_similarity::{fit_haff, fit_haff_replicas};
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// The collision model of a study (words `hard-sphere`, `maxwell`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    /// Inelastic hard spheres (Haff's law).
    HardSphere,
    /// Inelastic Maxwell model at the Maxwellian hard-sphere frequency ω0(T0)
    /// (exponential cooling, exact).
    Maxwell,
}

crate::words!(Model, "model", HardSphere => "hard-sphere", Maxwell => "maxwell");

impl Model {
    /// What the particles are called in a summary or a figure title: "hard
    /// disks" (d = 2), "hard spheres" (d = 3), or the Maxwell model.
    pub fn particles(self, dim: usize) -> &'static str {
        match (self, dim) {
            (Model::Maxwell, _) => "Maxwell model",
            (Model::HardSphere, 2) => "hard disks",
            (Model::HardSphere, _) => "hard spheres",
        }
    }
}

/// Where a run stops.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stop {
    /// At this time; samples are equally spaced in time.
    Time(f64),
    /// After this many collisions per particle; samples equally spaced in τ.
    CollisionsPerParticle(f64),
}

/// A free-cooling study: every input, validated by [`CoolingStudy::validate`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoolingStudy {
    /// Gas properties.
    pub gas: GasProperties,
    /// Restitution coefficient r.
    pub restitution: f64,
    /// Collision model.
    pub model: Model,
    /// Initial state.
    pub init: Init,
    /// Particles per replica.
    pub particles: usize,
    /// Independent replicas (≥ 2 for replica-scatter errors).
    pub replicas: usize,
    /// Worker threads (results do not depend on it).
    pub threads: usize,
    /// Where to stop.
    pub stop: Stop,
    /// Number of sample intervals (samples + 1 points including t = 0).
    pub samples: usize,
    /// Start of the fit window in time (None: automatic).
    pub fit_start: Option<f64>,
    /// End of the fit window in time (None: the end of the run).
    pub fit_end: Option<f64>,
    /// Clock of the engine.
    pub clock: Clock,
    /// Master seed.
    pub seed: u64,
}

impl CoolingStudy {
    /// Defaults for dimension `dim`, restitution `r` and `model`: dilute gas with
    /// n = σ = m = 1, Maxwellian start at T0 = 1, 10⁵ particles × 4 replicas,
    /// 50 collisions per particle, 100 samples, automatic fit window, seed 1.
    pub fn new(dim: usize, r: f64, model: Model) -> Result<Self, StudyError> {
        let s = Self {
            gas: GasProperties::dilute(dim, 1.0, 1.0, 1.0)?,
            restitution: r,
            model,
            init: Init::Maxwell { temperature: 1.0 },
            particles: 100_000,
            replicas: 4,
            threads: 1,
            stop: Stop::CollisionsPerParticle(50.0),
            samples: 100,
            fit_start: None,
            fit_end: None,
            clock: Clock::Mean,
            seed: 1,
        };
        s.validate()?;
        Ok(s)
    }

    /// The engine configuration of this study.
    pub fn config(&self) -> Result<Config, ParameterError> {
        let kernel = match self.model {
            Model::HardSphere => Kernel::HardSphere,
            Model::Maxwell => Kernel::Maxwell {
                frequency: theory::omega0(&self.gas, self.init.temperature(self.gas.mass())),
            },
        };
        Config::new(
            self.gas,
            self.restitution,
            kernel,
            Drive::Free,
            self.init,
            self.particles,
            self.clock,
            self.seed,
        )
    }

    /// Checks every input; errors name the parameter and the allowed range.
    pub fn validate(&self) -> Result<(), ParameterError> {
        self.config()?;
        if self.replicas == 0 || self.replicas > 4096 {
            return Err(ParameterError::out_of_range(
                "replicas",
                self.replicas,
                "in [1, 4096]",
            ));
        }
        if self.threads == 0 || self.threads > 1024 {
            return Err(ParameterError::out_of_range(
                "threads",
                self.threads,
                "in [1, 1024]",
            ));
        }
        if !(2..=1_000_000).contains(&self.samples) {
            return Err(ParameterError::out_of_range(
                "samples",
                self.samples,
                "in [2, 1000000]",
            ));
        }
        match self.stop {
            Stop::Time(t) => {
                granular_kinetics::error::check("t-end", t, |x| x > 0.0, "finite and > 0")?;
            }
            Stop::CollisionsPerParticle(c) => {
                granular_kinetics::error::check(
                    "collisions",
                    c,
                    |x| x > 0.0 && x <= 1e9,
                    "in (0, 1e9] collisions per particle",
                )?;
            }
        }
        for (name, v) in [("fit-start", self.fit_start), ("fit-end", self.fit_end)] {
            if let Some(v) = v {
                granular_kinetics::error::check(name, v, |x| x >= 0.0, "finite and >= 0")?;
            }
        }
        if let (Some(a), Some(b)) = (self.fit_start, self.fit_end) {
            if b <= a {
                return Err(ParameterError::Inconsistent(format!(
                    "fit-end ({b}) must be greater than fit-start ({a})"
                )));
            }
        }
        if let Stop::Time(t_end) = self.stop {
            // samples are equally spaced in time: the window is known now
            let (_, points) = self.axis_points();
            let lo = self.fit_start.unwrap_or(0.0);
            let hi = self.fit_end.unwrap_or(t_end);
            let inside = points.iter().filter(|&&t| t >= lo && t <= hi).count();
            if inside < 3 {
                return Err(ParameterError::Inconsistent(format!(
                    "the fit window [{lo}, {}] holds {inside} of the sample times 0, {}, …, {t_end} \
                     (the Haff fit needs at least 3): lower --fit-start, raise --fit-end or --t-end, \
                     or take more --samples",
                    hi.min(t_end),
                    t_end / self.samples as f64
                )));
            }
        }
        Ok(())
    }

    /// Runs the study.
    pub fn run(&self) -> Result<CoolingResult, StudyError> {
        self.run_with_progress(&|_| {})
    }

    /// Runs the study, calling `progress(fraction)` (0 to 1) after every
    /// sample point.
    pub fn run_with_progress(
        &self,
        progress: &(dyn Fn(f64) + Sync),
    ) -> Result<CoolingResult, StudyError> {
        let mut run = CoolingRun::new(self)?;
        while !run.step()? {
            progress(run.fraction_done());
        }
        progress(1.0);
        run.finish()
    }

    fn axis_points(&self) -> (Axis, Vec<f64>) {
        let (axis, end) = match self.stop {
            Stop::Time(t) => (Axis::Time, t),
            Stop::CollisionsPerParticle(c) => (Axis::CollisionsPerParticle, c),
        };
        let points = (0..=self.samples)
            .map(|k| end * k as f64 / self.samples as f64)
            .collect();
        (axis, points)
    }
}

/// A resumable snapshot of a cooling run, taken between sample points:
/// restoring it continues bit for bit. A snapshot of a block of replicas
/// (a part of a run, [`CoolingRun::new_block`]) holds that block; the
/// blocks' snapshots [`CoolingCheckpoint::join`] into the whole run's, and
/// [`CoolingCheckpoint::split`] shares it out into any blocks again.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CoolingCheckpoint {
    /// The study (all inputs).
    pub study: CoolingStudy,
    /// Index of the next sample point.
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

    /// Joins the snapshots of the blocks of a run, taken at the same point
    /// and given in block order, into the snapshot of the whole run.
    pub fn join(parts: Vec<CoolingCheckpoint>) -> Result<Self, StudyError> {
        let first = parts
            .first()
            .ok_or_else(|| parts::inconsistent("no parts"))?;
        let (study, next) = (first.study, first.next);
        if parts
            .iter()
            .any(|p| !same_study(&p.study, &study) || p.next != next)
        {
            return Err(parts::inconsistent("different studies or sample points"));
        }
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
/// over processes take the plan of the part that holds replica 0, so that
/// they all stand at the same point after every step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CoolingStep {
    /// On the collisions axis: to this many collisions per particle,
    /// through the sample points up to it.
    Collisions(f64),
    /// Through the sample points before this index.
    Points(usize),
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
    /// Joins the parts of a run (same point, block order) into the whole.
    pub fn join(parts: Vec<CoolingPart>) -> Result<Self, StudyError> {
        let first = parts
            .first()
            .ok_or_else(|| parts::inconsistent("no parts"))?;
        let (study, next) = (first.study, first.next);
        if parts
            .iter()
            .any(|p| !same_study(&p.study, &study) || p.next != next)
        {
            return Err(parts::inconsistent("different studies or sample points"));
        }
        let traces = parts::join_blocks(
            parts.into_iter().map(|p| (p.replicas, p.traces)),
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
/// checkpoint it at sample points, finish it for the result. A run of a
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
        if cp.traces.iter().any(|t| t.samples.len() != cp.next) {
            return Err(bad("trace lengths"));
        }
        let ensemble = AnyEnsemble::from_states(&cfg, cp.states, block.len(), threads)?;
        Ok(Self {
            study,
            axis,
            points,
            next: cp.next,
            between: None,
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
        let part = match (self.between, self.next) {
            (Some(c), k) if k > 0 && k < self.points.len() => {
                let (a, b) = (self.points[k - 1], self.points[k]);
                ((c - a) / (b - a)).clamp(0.0, 1.0)
            }
            _ => 0.0,
        };
        (self.next as f64 + part) / self.points.len() as f64
    }

    /// True when the run stands at a sample point, where a checkpoint
    /// resumes bit for bit ([`CoolingRun::checkpoint`]).
    pub fn at_sample_point(&self) -> bool {
        self.between.is_none()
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
        self.observe_through(self.next + 1);
        Ok(self.is_done())
    }

    /// Advances all replicas by about `work` collisions per particle: on
    /// the collisions axis through the sample points up to that many
    /// collisions per particle beyond the current position, stopping
    /// between two points if the next one is further; on the time axis
    /// through as many sample points as took about that much work so far
    /// (at least one). Returns true when the run is complete.
    ///
    /// The result does not depend on how the run is cut into calls: the
    /// engine stops exactly after a given number of collisions and continues
    /// from there as if it had not stopped (tested), and on the time axis
    /// calls end at sample points only. A checkpoint, however, needs a sample
    /// point ([`CoolingRun::at_sample_point`]).
    pub fn advance(&mut self, work: f64) -> Result<bool, StudyError> {
        self.advance_planned(self.plan(work))
    }

    /// The step of [`CoolingRun::advance`]`(work)` from where the run
    /// stands (on the time axis it depends on the first replica's
    /// collisions so far: in a run split into parts, the part that holds
    /// replica 0 plans for all).
    pub fn plan(&self, work: f64) -> CoolingStep {
        let work = crate::ensemble::step_work(work);
        match self.axis {
            Axis::CollisionsPerParticle => {
                let here = self
                    .between
                    .unwrap_or_else(|| self.next.checked_sub(1).map_or(0.0, |k| self.points[k]));
                CoolingStep::Collisions(here + work)
            }
            Axis::Time => {
                // collisions per particle per sample interval so far
                let per_point = match self.traces[0].samples.last() {
                    Some(s) if self.next > 1 && s.collisions_per_particle > 0.0 => {
                        s.collisions_per_particle / (self.next - 1) as f64
                    }
                    _ => f64::INFINITY,
                };
                let k = ((work / per_point).floor() as usize).max(1);
                CoolingStep::Points((self.next + k).min(self.points.len()))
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
                    self.observe_through(end);
                } else {
                    self.ensemble.advance_all(self.axis, target);
                    self.between = Some(target);
                }
            }
            (Axis::Time, CoolingStep::Points(end)) if end > self.next => {
                self.observe_through(end.min(self.points.len()));
            }
            _ => {}
        }
        Ok(self.is_done())
    }

    /// Advances all replicas through the sample points up to index `end`
    /// (exclusive) and records them.
    fn observe_through(&mut self, end: usize) {
        self.ensemble
            .observe_points(self.axis, &self.points[self.next..end], &mut self.traces);
        self.next = end;
        self.between = None;
    }

    /// A checkpoint of the run as it stands, if it stands at a sample point
    /// (None between two: see [`CoolingRun::at_sample_point`]).
    pub fn checkpoint(&self) -> Option<CoolingCheckpoint> {
        self.at_sample_point().then(|| CoolingCheckpoint {
            study: self.study,
            next: self.next,
            first_replica: self.replicas.start,
            traces: self.traces.clone(),
            states: self.ensemble.states(),
        })
    }

    /// The samples so far of this run's replicas (what a part contributes
    /// to the result of a run split into parts).
    pub fn part(&self) -> CoolingPart {
        CoolingPart {
            study: self.study,
            next: self.next,
            replicas: self.replicas.clone(),
            traces: self.traces.clone(),
        }
    }

    /// The replica-averaged trace so far, without any fit (what a run keeps
    /// when the analysis of its trace fails; of a part's replicas only).
    pub fn trace(&self) -> CoolingTrace {
        average(&self.traces)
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

/// One point of the replica-averaged trace.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TracePoint {
    /// Time (mean over replicas).
    pub t: f64,
    /// Collisions per particle (mean over replicas).
    pub collisions_per_particle: f64,
    /// Temperature (mean over replicas).
    pub temperature: f64,
    /// Standard error of the mean temperature (replica scatter; NaN — null in
    /// JSON — for one replica).
    pub temperature_stderr: f64,
    /// Sonine a2 (mean over replicas).
    pub a2: f64,
    /// Standard error of a2 (replica scatter).
    pub a2_stderr: f64,
}

/// The replica-averaged trace of a run and its counters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoolingTrace {
    /// The trace points (empty before the first sample).
    pub trace: Vec<TracePoint>,
    /// Accepted collisions, all replicas.
    pub collisions: u64,
    /// Candidate pairs, all replicas.
    pub candidates: u64,
}

/// Theory values for comparison.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoolingTheory {
    /// Hard spheres: Haff's A with the (1 + 3a2/16 + a3/64) correction using
    /// the *measured* a2 and a3 of the fit window
    /// ([`theory::haff_a_sonine`]). Maxwell model: NaN.
    pub haff_a: f64,
    /// Hard spheres: A with the van Noije–Ernst a2.
    pub haff_a_vne: f64,
    /// a2 of the HCS: van Noije–Ernst for hard spheres; exact for the Maxwell model.
    pub a2: f64,
    /// Maxwell model: the exact cooling rate (1 − r²)ω/(2d) of ln T; hard
    /// spheres: NaN.
    pub cooling_rate: f64,
}

/// What the standard errors of a [`CoolingFit`] are (docs/CONVENTIONS.md § 12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CoolingErrorKind {
    /// ≥ 2 replicas: the scatter of the replicas' fitted values divided by √K.
    ReplicaScatter,
    /// One replica: the increments estimator (mean slope over blocks of the
    /// trace) with a block-jackknife error; honest for the random walk of
    /// T^{−1/2} (or ln T) about the law, unlike a least-squares error.
    IncrementsJackknifeSingleTrace,
}

impl CoolingErrorKind {
    /// The serialised name (`"replica-scatter"`, `"increments-jackknife-single-trace"`).
    pub fn as_str(&self) -> &'static str {
        match self {
            CoolingErrorKind::ReplicaScatter => "replica-scatter",
            CoolingErrorKind::IncrementsJackknifeSingleTrace => "increments-jackknife-single-trace",
        }
    }
}

impl std::fmt::Display for CoolingErrorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Fit of the cooling law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoolingFit {
    /// Haff's A (hard spheres) with its standard error.
    pub a: Estimate,
    /// T0 of Haff's law (hard spheres) or of T0·exp(−γt) (Maxwell model).
    pub t0: Estimate,
    /// Maxwell model: the fitted rate γ of ln T = ln T0 − γ t (NaN for hard spheres).
    pub cooling_rate: Estimate,
    /// Window of the fit.
    pub t_min: f64,
    /// End of the window.
    pub t_max: f64,
    /// What the standard errors are (serialised as `"replica-scatter"` or
    /// `"increments-jackknife-single-trace"`).
    pub error_kind: CoolingErrorKind,
    /// The measured a2 averaged over the fit window, with its replica error.
    pub a2_window: Estimate,
    /// The measured a3 averaged over the fit window, with its replica error.
    #[serde(default = "nan_estimate")]
    pub a3_window: Estimate,
}

/// NaN ± NaN (fields missing from older checkpoints).
pub(crate) fn nan_estimate() -> Estimate {
    Estimate::new(f64::NAN, f64::NAN)
}

/// Result of a cooling study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoolingResult {
    /// Replica-averaged trace.
    pub trace: Vec<TracePoint>,
    /// The fit.
    pub fit: CoolingFit,
    /// Theory values.
    pub theory: CoolingTheory,
    /// Accepted collisions, all replicas.
    pub collisions: u64,
    /// Candidate pairs, all replicas.
    pub candidates: u64,
}

fn mean_err(x: &[f64]) -> Estimate {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    if x.len() < 2 {
        // one replica: no scatter to estimate an error from
        return Estimate::new(m, f64::NAN);
    }
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0);
    Estimate::new(m, (v / n).sqrt())
}

fn haff_trace(samples: &[Sample]) -> Result<HaffTrace, StudyError> {
    Ok(HaffTrace::new(
        samples.iter().map(|s| s.time).collect(),
        samples.iter().map(|s| s.temperature).collect(),
    )?)
}

/// The replica average of the samples so far.
fn average(traces: &[Trace]) -> CoolingTrace {
    let npts = traces[0].samples.len();
    let trace: Vec<TracePoint> = (0..npts)
        .map(|k| {
            let col = |f: fn(&Sample) -> f64| -> Vec<f64> {
                traces.iter().map(|t| f(&t.samples[k])).collect()
            };
            let t = mean_err(&col(|s| s.time));
            let tau = mean_err(&col(|s| s.collisions_per_particle));
            let temp = mean_err(&col(|s| s.temperature));
            let a2 = mean_err(&col(|s| s.a2));
            TracePoint {
                t: t.value,
                collisions_per_particle: tau.value,
                temperature: temp.value,
                temperature_stderr: temp.stderr,
                a2: a2.value,
                a2_stderr: a2.stderr,
            }
        })
        .collect();
    let last = |f: fn(&Sample) -> u64| -> u64 {
        traces.iter().filter_map(|t| t.samples.last()).map(f).sum()
    };
    CoolingTrace {
        trace,
        collisions: last(|s| s.collisions),
        candidates: last(|s| s.candidates),
    }
}

fn analyse(study: &CoolingStudy, traces: Vec<Trace>) -> Result<CoolingResult, StudyError> {
    let d = study.gas.dim();
    let r = study.restitution;
    let npts = traces[0].samples.len();
    let CoolingTrace {
        trace,
        collisions,
        candidates,
    } = average(&traces);
    // the end of the averaged trace (on the collisions axis every replica
    // ends at its own time; the mean is the trace's last point)
    let t_last = trace.last().map_or(f64::NAN, |p| p.t);
    let opts = HaffOptions {
        start: match study.fit_start {
            Some(t) => FitStart::At(t),
            // automatic transient removal needs ≥ 3 points in each of ≥ 4
            // segments; the a2 transient from the Maxwellian start changes A
            // by 3a2/16 (1.6 % at d = 2, r = 0.5; a fixed 2 % floor never cut
            // it), so the tolerance is a quarter of that effect (and 3σ)
            None if npts >= 12 => FitStart::Auto {
                segments: (npts / 3).min(8),
                rel_tol: 0.25 * 3.0 / 16.0 * theory::a2_hcs_vne(d, r).abs(),
            },
            None => FitStart::At(0.0),
        },
        t_max: study.fit_end,
        ..HaffOptions::default()
    };
    // the window mean of a sample quantity (a2, a3), replica error
    let window_mean = |t_min: f64, t_max: f64, f: fn(&Sample) -> f64| -> Estimate {
        let per: Vec<f64> = traces
            .iter()
            .map(|tr| {
                let v: Vec<f64> = tr
                    .samples
                    .iter()
                    .filter(|s| s.time >= t_min && s.time <= t_max)
                    .map(f)
                    .collect();
                v.iter().sum::<f64>() / v.len().max(1) as f64
            })
            .collect();
        mean_err(&per)
    };
    match study.model {
        Model::HardSphere => {
            let hts: Vec<HaffTrace> = traces
                .iter()
                .map(|t| haff_trace(&t.samples))
                .collect::<Result<_, _>>()?;
            let (a, t0, t_min, t_max, kind) = if hts.len() >= 2 {
                let f = fit_haff_replicas(&hts, &opts)?;
                // each replica's window ends at its own last sample (or at
                // --fit-end): report their mean, which is within the trace
                let t_max =
                    f.replicas.iter().map(|x| x.t_max).sum::<f64>() / f.replicas.len() as f64;
                (
                    f.a,
                    f.t0,
                    f.t_min,
                    t_max.min(t_last),
                    CoolingErrorKind::ReplicaScatter,
                )
            } else {
                // one trace: T^{-1/2} random-walks about Haff's line, so the
                // least-squares error is far too small; the increments
                // estimator with block-jackknife errors is honest for it
                let o = HaffOptions {
                    errors: HaffErrors::Increments {
                        blocks: 20.min(npts / 3).max(2),
                    },
                    ..opts
                };
                let f: HaffFit = fit_haff(&hts[0], &o)?;
                (
                    f.a,
                    f.t0,
                    f.t_min,
                    f.t_max,
                    CoolingErrorKind::IncrementsJackknifeSingleTrace,
                )
            };
            let a2w = window_mean(t_min, t_max, |s| s.a2);
            let a3w = window_mean(t_min, t_max, |s| s.a3);
            let a2_vne = theory::a2_hcs_vne(d, r);
            Ok(CoolingResult {
                trace,
                fit: CoolingFit {
                    a,
                    t0,
                    cooling_rate: Estimate::new(f64::NAN, f64::NAN),
                    t_min,
                    t_max,
                    error_kind: kind,
                    a2_window: a2w,
                    a3_window: a3w,
                },
                theory: CoolingTheory {
                    haff_a: theory::haff_a_sonine(&study.gas, r, a2w.value, a3w.value),
                    haff_a_vne: theory::haff_a(&study.gas, r, a2_vne),
                    a2: a2_vne,
                    cooling_rate: f64::NAN,
                },
                collisions,
                candidates,
            })
        }
        Model::Maxwell => {
            // ln T = ln T0 − γ t exactly; fit each replica, combine by scatter.
            let t_min = study.fit_start.unwrap_or(0.0);
            let t_max = study.fit_end.unwrap_or(f64::INFINITY);
            let single = traces.len() < 2;
            let fits = traces
                .iter()
                .map(|tr| {
                    fit_exponential_cooling(
                        &haff_trace(&tr.samples)?,
                        Some(t_min),
                        study.fit_end,
                        // one trace: ln T random-walks, use the increments estimator
                        single.then_some(20.min(npts / 3).max(2)),
                    )
                    .map_err(StudyError::from)
                })
                .collect::<Result<Vec<_>, StudyError>>()?;
            let (rate, t0, kind) = if single {
                (
                    fits[0].rate,
                    fits[0].t0,
                    CoolingErrorKind::IncrementsJackknifeSingleTrace,
                )
            } else {
                let rates: Vec<f64> = fits.iter().map(|f| f.rate.value).collect();
                let t0s: Vec<f64> = fits.iter().map(|f| f.t0.value).collect();
                (
                    mean_err(&rates),
                    mean_err(&t0s),
                    CoolingErrorKind::ReplicaScatter,
                )
            };
            let omega = theory::omega0(&study.gas, study.init.temperature(study.gas.mass()));
            Ok(CoolingResult {
                trace,
                fit: CoolingFit {
                    a: Estimate::new(f64::NAN, f64::NAN),
                    t0,
                    cooling_rate: rate,
                    t_min,
                    t_max: t_max.min(t_last),
                    error_kind: kind,
                    a2_window: window_mean(t_min, t_max, |s| s.a2),
                    a3_window: window_mean(t_min, t_max, |s| s.a3),
                },
                theory: CoolingTheory {
                    haff_a: f64::NAN,
                    haff_a_vne: f64::NAN,
                    a2: theory::imm_a2(d, r),
                    cooling_rate: (1.0 - r * r) * omega / (2.0 * d as f64),
                },
                collisions,
                candidates,
            })
        }
    }
}
