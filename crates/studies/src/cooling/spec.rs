//! The inputs of a free-cooling study: [`CoolSpec`] (the flags of `granular
//! cool` and the keyword arguments of Python's `cool`, with their defaults)
//! and the validated [`CoolingStudy`] it makes.

use super::{CoolingResult, CoolingRun};
use crate::StudyError;
use granular_dsmc::{Axis, Clock, Config, Drive, Init, Kernel};
use granular_kinetics::{theory, GasProperties, ParameterError};
use serde::{Deserialize, Serialize};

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
        crate::exec::resources::threads(Some(self.threads))?;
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

    pub(crate) fn axis_points(&self) -> (Axis, Vec<f64>) {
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

/// The initial state of a cooling run (words `uniform`, `maxwell`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitKind {
    /// Uniform in [−v0, v0]^d (the paper's start).
    Uniform,
    /// Maxwellian at `temperature`.
    Maxwell,
}

crate::words!(InitKind, "init", Uniform => "uniform", Maxwell => "maxwell");

/// Every input of a free-cooling run, named as the flags of `granular cool`
/// (with `_` for `-`) and the keyword arguments of Python's `cool`; the
/// one home of their defaults ([`CoolSpec::DEFAULT`]) and, through
/// [`CoolSpec::study`], of their validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CoolSpec {
    /// Spatial dimension (2 = disks, 3 = spheres).
    pub dim: usize,
    /// Restitution coefficient r in (0, 1].
    pub restitution: f64,
    /// Collision model.
    pub model: Model,
    /// Particles per replica (N ≥ 2).
    pub particles: usize,
    /// Independent replicas; the error bars are their scatter.
    pub replicas: usize,
    /// Initial state.
    pub init: InitKind,
    /// Half edge of the initial velocity cube (`init` uniform).
    pub v0: f64,
    /// Initial temperature T0 (`init` maxwell).
    pub temperature: f64,
    /// Stop at this time (samples equally spaced in time).
    pub t_end: Option<f64>,
    /// Stop after this many collisions per particle (samples equally
    /// spaced in τ); None: 50, unless `t_end` is given.
    pub collisions: Option<f64>,
    /// Number of sample intervals.
    pub samples: usize,
    /// Start of the Haff-fit window (time); None: automatic.
    pub fit_start: Option<f64>,
    /// End of the Haff-fit window (time); None: the end of the run.
    pub fit_end: Option<f64>,
    /// Packing fraction η; 0 = dilute (χ = 1). With η > 0 the density
    /// follows from η and the Enskog χ is used.
    pub packing_fraction: f64,
    /// Number density n (ignored when `packing_fraction` > 0).
    pub density: f64,
    /// Particle diameter σ.
    pub diameter: f64,
    /// Particle mass m.
    pub mass: f64,
    /// Random seed.
    pub seed: u64,
    /// Worker threads (None: all cores). Does not change the result.
    pub threads: Option<usize>,
    /// Clock of the engine.
    pub clock: Clock,
}

/// Collisions per particle of a run given neither `t_end` nor `collisions`.
pub const DEFAULT_COLLISIONS: f64 = 50.0;

impl CoolSpec {
    /// The defaults: d = 2, r = 0.9, hard spheres, 10⁵ particles × 4
    /// replicas, Maxwellian start at T0 = 1, 50 collisions per particle,
    /// 100 samples, dilute gas with n = σ = m = 1, seed 1, all cores.
    pub const DEFAULT: CoolSpec = CoolSpec {
        dim: 2,
        restitution: 0.9,
        model: Model::HardSphere,
        particles: 100_000,
        replicas: 4,
        init: InitKind::Maxwell,
        v0: 1.0,
        temperature: 1.0,
        t_end: None,
        collisions: None,
        samples: 100,
        fit_start: None,
        fit_end: None,
        packing_fraction: 0.0,
        density: 1.0,
        diameter: 1.0,
        mass: 1.0,
        seed: 1,
        threads: None,
        clock: Clock::Mean,
    };

    /// The validated study (errors name the parameter as the command
    /// spells it).
    pub fn study(&self) -> Result<CoolingStudy, StudyError> {
        let gas = GasProperties::from_inputs(
            self.dim,
            self.density,
            self.packing_fraction,
            self.diameter,
            self.mass,
        )?;
        let init = match self.init {
            InitKind::Maxwell => Init::Maxwell {
                temperature: self.temperature,
            },
            InitKind::Uniform => Init::Uniform { v0: self.v0 },
        };
        let stop = match (self.t_end, self.collisions) {
            (Some(_), Some(_)) => {
                return Err(ParameterError::Inconsistent(
                    "give t-end or collisions, not both".into(),
                )
                .into())
            }
            (Some(t), None) => Stop::Time(t),
            (None, Some(c)) => Stop::CollisionsPerParticle(c),
            (None, None) => Stop::CollisionsPerParticle(DEFAULT_COLLISIONS),
        };
        let study = CoolingStudy {
            gas,
            restitution: self.restitution,
            model: self.model,
            init,
            particles: self.particles,
            replicas: self.replicas,
            threads: crate::exec::resources::threads(self.threads)?,
            stop,
            samples: self.samples,
            fit_start: self.fit_start,
            fit_end: self.fit_end,
            clock: self.clock,
            seed: self.seed,
        };
        study.validate()?;
        Ok(study)
    }
}

impl Default for CoolSpec {
    fn default() -> Self {
        Self::DEFAULT
    }
}
