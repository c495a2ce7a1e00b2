//! The inputs of an event-driven MD cooling run: [`MdSpec`] (the flags of
//! `granular md` and the keyword arguments of Python's `md`, with their
//! defaults, validated with messages that name the parameter), the engine
//! configuration and the observation plan: samples of T(t) log-spaced over
//! three decades up to `t_end` (or equally spaced in collisions), and
//! observation points every `snapshot_window / 8` collisions per particle.

use crate::StudyError;
use granular_kinetics::error::check;
use granular_kinetics::{ConstantRestitution, ParameterError};
use granular_md::observe::{self, RunPlan};
use granular_md::{Container, InitialVelocities, MdConfig, Wall};
use serde::{Deserialize, Serialize};

/// The container of an MD run (words `box`, `circle`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MdContainer {
    /// Periodic square/cube (the homogeneous cooling state).
    Box,
    /// Circle (d = 2) or sphere (d = 3) with a wall (the paper).
    Circle,
}

crate::words!(MdContainer, "container", Box => "box", Circle => "circle");

/// The wall of the circle/sphere (words `elastic`, `thermal`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MdWall {
    /// Specular reflection.
    Elastic,
    /// Diffuse re-emission with the Maxwellian flux at `wall_temperature`.
    Thermal,
}

crate::words!(MdWall, "wall", Elastic => "elastic", Thermal => "thermal");

/// The initial velocities (words `uniform`, `maxwell`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MdInit {
    /// Uniform in [−1, 1]^d (the paper; T0 = 1/3).
    Uniform,
    /// Maxwellian at `temperature`.
    Maxwell,
}

crate::words!(MdInit, "init", Uniform => "uniform", Maxwell => "maxwell");

/// Every input of an MD cooling run, named as the flags of `granular md`
/// (with `_` for `-`) and the keyword arguments of Python's `md`; the one
/// home of their defaults ([`MdSpec::DEFAULT`]: the paper's 5000 disks of
/// radius a = 1 in a circle at η = 50/169, r = 0.999, elastic wall, uniform
/// start, t_end = 10⁴) and of their validation ([`MdSpec::validate`],
/// [`MdSpec::config`]). Units: m = 1, radius a (σ = 2a), k_B = 1
/// (docs/CONVENTIONS.md § 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MdSpec {
    /// Spatial dimension (2 or 3).
    pub dim: usize,
    /// Container.
    pub container: MdContainer,
    /// Wall of the circle/sphere (the box has none).
    pub wall: MdWall,
    /// Temperature of the thermal wall.
    pub wall_temperature: f64,
    /// Number of particles (≥ 2).
    pub particles: usize,
    /// Packing fraction (None: the container radius, else 50/169).
    pub packing_fraction: Option<f64>,
    /// Radius R of the circle/sphere (instead of the packing fraction).
    pub container_radius: Option<f64>,
    /// Particle radius a, in [1e-100, 1e100].
    pub radius: f64,
    /// Restitution coefficient r in (0, 1].
    pub restitution: f64,
    /// TC time t_c (0: off).
    pub tc: f64,
    /// Initial velocities.
    pub init: MdInit,
    /// Initial temperature (Maxwellian start; validated always).
    pub temperature: f64,
    /// End time (None: 10⁴ unless `collisions` is given).
    pub t_end: Option<f64>,
    /// Collisions per particle: alone the end of the run, with `t_end` a cap.
    pub collisions: Option<f64>,
    /// Samples of T(t) besides t = 0, in [1, [`MAX_SAMPLES`]] (None: see
    /// [`MdSpec::sample_count`]).
    pub samples: Option<usize>,
    /// Collisions per particle skipped by the Haff fit at the start.
    pub fit_transient: f64,
    /// Departure threshold ε of the homogeneous window, in (0, 1).
    pub departure_threshold: f64,
    /// Sliding window of the per-particle collision counters, in
    /// collisions per particle.
    pub snapshot_window: f64,
    /// Fraction of most-colliding particles for the collision concentration.
    pub top_fraction: f64,
    /// Shells of the radial profile (circle).
    pub profile_bins: usize,
    /// Collapse threshold on the collision rate per particle, in units of √(T/m)/σ.
    pub collapse_threshold: f64,
    /// Random seed.
    pub seed: u64,
}

impl Default for MdSpec {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl MdSpec {
    /// The defaults (see [`MdSpec`]).
    pub const DEFAULT: MdSpec = MdSpec {
        dim: 2,
        container: MdContainer::Circle,
        wall: MdWall::Elastic,
        wall_temperature: 1.0,
        particles: 5000,
        packing_fraction: None,
        container_radius: None,
        radius: 1.0,
        restitution: 0.999,
        tc: 1e-5,
        init: MdInit::Uniform,
        temperature: 1.0 / 3.0,
        t_end: None,
        collisions: None,
        samples: None,
        fit_transient: 5.0,
        departure_threshold: 0.02,
        snapshot_window: 100.0,
        top_fraction: 0.05,
        profile_bins: 20,
        collapse_threshold: 1e6,
        seed: 1,
    };
}

/// The most samples of T(t) a run takes (the plan holds them all in memory).
pub const MAX_SAMPLES: usize = 1_000_000;

/// The most shells of the radial profile (every sample of the profile
/// keeps 16 bytes per shell: 65 536 shells held 258 MB after a quarter
/// of a second of a small run, found by tests/fuzz_checkpoint.rs).
pub const MAX_PROFILE_BINS: usize = 1000;

fn positive(name: &'static str, x: f64) -> Result<f64, ParameterError> {
    check(name, x, |x| x > 0.0, "finite and > 0")
}

impl MdSpec {
    /// Checks the inputs that the engine configuration does not see (the
    /// run, the analysis and the observers); errors name the parameter.
    pub fn validate(&self) -> Result<(), ParameterError> {
        granular_kinetics::error::check_dim(self.dim)?;
        if self.particles < 2 {
            return Err(ParameterError::out_of_range(
                "particles",
                self.particles,
                ">= 2",
            ));
        }
        // validated even when unused, so that a typo never passes silently
        positive("temperature", self.temperature)?;
        if self.container == MdContainer::Box && self.wall == MdWall::Thermal {
            return Err(ParameterError::Inconsistent(
                "wall thermal applies to container circle: the periodic box has no wall".into(),
            ));
        }
        if self.container == MdContainer::Box && self.container_radius.is_some() {
            return Err(ParameterError::Inconsistent(
                "container-radius applies to container circle; give the packing fraction for the box"
                    .into(),
            ));
        }
        if self.container_radius.is_some() && self.packing_fraction.is_some() {
            return Err(ParameterError::Inconsistent(
                "give the container radius or the packing fraction, not both".into(),
            ));
        }
        if let Some(t) = self.t_end {
            positive("t-end", t)?;
        }
        if let Some(c) = self.collisions {
            positive("collisions", c)?;
        }
        if let Some(k) = self.samples.filter(|k| !(1..=MAX_SAMPLES).contains(k)) {
            return Err(ParameterError::out_of_range(
                "samples",
                k,
                format!("in [1, {MAX_SAMPLES}]"),
            ));
        }
        check(
            "fit-transient",
            self.fit_transient,
            |x| x >= 0.0,
            "finite and >= 0 collisions per particle",
        )?;
        check(
            "departure-threshold",
            self.departure_threshold,
            |x| x > 0.0 && x < 1.0,
            "in (0, 1)",
        )?;
        positive("snapshot-window", self.snapshot_window)?;
        check(
            "top-fraction",
            self.top_fraction,
            |x| x > 0.0 && x <= 1.0,
            "in (0, 1]",
        )?;
        // every sample keeps 16 bytes per shell (a million shells would
        // hold gigabytes after a few thousand samples)
        if !(1..=MAX_PROFILE_BINS).contains(&self.profile_bins) {
            return Err(ParameterError::out_of_range(
                "profile-bins",
                self.profile_bins,
                format!("in [1, {MAX_PROFILE_BINS}]"),
            ));
        }
        Ok(())
    }

    /// The engine configuration (after [`MdSpec::validate`]); `D` must be
    /// `self.dim`.
    pub fn config<const D: usize>(&self) -> Result<MdConfig<D>, StudyError> {
        self.validate()?;
        if D != self.dim {
            return Err(ParameterError::Inconsistent(format!(
                "configuration of dimension {D} for a run of dimension {}",
                self.dim
            ))
            .into());
        }
        // a^d stays finite: the container's size follows from it
        let a = check(
            "radius",
            self.radius,
            |x| (1e-100..=1e100).contains(&x),
            "in [1e-100, 1e100]",
        )?;
        let container = match self.container {
            MdContainer::Circle => match (self.container_radius, self.packing_fraction) {
                (Some(r), _) => Container::sphere(positive("container-radius", r)?)?,
                (None, Some(eta)) => Container::sphere_for_packing(self.particles, a, eta)?,
                (None, None) => Container::sphere_for_packing(self.particles, a, 50.0 / 169.0)?,
            },
            MdContainer::Box => Container::box_for_packing(
                self.particles,
                a,
                self.packing_fraction.unwrap_or(50.0 / 169.0),
            )?,
        };
        let wall = match self.wall {
            MdWall::Elastic => Wall::Elastic,
            MdWall::Thermal => Wall::thermal(self.wall_temperature)?,
        };
        let velocities = match self.init {
            MdInit::Uniform => InitialVelocities::Uniform { v0: 1.0 },
            MdInit::Maxwell => InitialVelocities::Maxwell {
                temperature: self.temperature,
            },
        };
        let cfg = MdConfig::new(self.particles, a, container)
            .with_wall(wall)
            .with_tc(self.tc)
            .with_velocities(velocities)
            .with_seed(self.seed)
            .with_collapse_threshold(self.collapse_threshold);
        cfg.validate()?;
        Ok(cfg)
    }

    /// The restitution model (constant r).
    pub fn restitution_model(&self) -> Result<ConstantRestitution, ParameterError> {
        ConstantRestitution::new(self.restitution)
    }

    /// The number of samples: `samples`, else 100 with `t_end` and 2 per
    /// collision per particle (within [100, 2000]) with `collisions` alone.
    pub fn sample_count(&self) -> usize {
        match (self.samples, self.t_end, self.collisions) {
            (Some(k), _, _) => k,
            (None, None, Some(c)) => ((2.0 * c).ceil() as usize).clamp(100, 2000),
            _ => 100,
        }
    }

    /// The observation plan: samples log-spaced over three decades up to
    /// `t_end` (default 10⁴; `collisions` a cap), or with `collisions` alone
    /// equally spaced in collisions; checkpoints every `snapshot_window / 8`
    /// collisions per particle.
    pub fn plan(&self) -> RunPlan {
        let n = self.particles;
        let samples = self.sample_count();
        let (targets, max_collisions) = match (self.t_end, self.collisions) {
            (t, None) => (observe::log_times(t.unwrap_or(1e4), samples, 3.0), u64::MAX),
            (Some(t), Some(c)) => (
                observe::log_times(t, samples, 3.0),
                (c * n as f64 / 2.0).round() as u64,
            ),
            (None, Some(c)) => (
                observe::linear_collisions((c * n as f64 / 2.0).round() as u64, samples),
                u64::MAX,
            ),
        };
        RunPlan {
            targets,
            max_collisions,
            checkpoint_every: Some(self.snapshot_window / 8.0),
        }
    }
}
