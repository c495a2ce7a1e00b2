//! The inputs of a steady-state study as the front ends give them:
//! [`TailSpec`] (the flags of `granular tail` and the keyword arguments of
//! Python's `estimate`, with their defaults) and the validated
//! [`HcsStudy`] it makes; the word-valued inputs of the deep sampler
//! ([`LevelChoice`], [`PartnerChoice`] by `FromStr`) and its options
//! ([`DeepOptions`], each falling back on [`DeepSpec::default`]).

use super::{HcsDrive, HcsStudy, Model};
use crate::deep::{DeepSpec, LevelChoice, PartnerChoice};
use crate::StudyError;
use granular_dsmc::Clock;
use granular_kinetics::{GasProperties, ParameterError};
use serde::{Deserialize, Serialize};
use std::str::FromStr;

/// The drive of a steady state (words `none` or `scaled`: the scaled HCS;
/// `white-noise`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriveKind {
    /// The scaled homogeneous cooling state.
    None,
    /// The white-noise thermostat.
    WhiteNoise,
}

impl DriveKind {
    /// The scaled HCS under its other name (`scaled`, Python's).
    const SCALED: DriveKind = DriveKind::None;
}

crate::words!(DriveKind, "drive", None => "none", WhiteNoise => "white-noise", SCALED => "scaled");

impl FromStr for LevelChoice {
    type Err = ParameterError;
    /// `auto`, `none` or increasing numbers `z1,z2,…`.
    fn from_str(l: &str) -> Result<Self, ParameterError> {
        Ok(match l.trim() {
            "auto" => LevelChoice::Auto,
            "none" => LevelChoice::None,
            list => LevelChoice::Given(
                list.split(',')
                    .map(|x| {
                        x.trim().parse::<f64>().map_err(|_| {
                            ParameterError::out_of_range(
                                "levels",
                                l,
                                "auto, none or increasing numbers z1,z2,… separated by commas",
                            )
                        })
                    })
                    .collect::<Result<Vec<f64>, _>>()?,
            ),
        })
    }
}

impl FromStr for PartnerChoice {
    type Err = ParameterError;
    /// `auto`, `off` or a number z_p.
    fn from_str(p: &str) -> Result<Self, ParameterError> {
        Ok(match p.trim() {
            "auto" => PartnerChoice::Auto,
            "off" => PartnerChoice::Off,
            x => PartnerChoice::At(x.parse().map_err(|_| {
                ParameterError::out_of_range("partner-z", p, "auto, off or a number > 0")
            })?),
        })
    }
}

/// A level choice as given: its words, or the levels themselves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum LevelsInput {
    /// `auto`, `none` or `z1,z2,…` ([`LevelChoice::from_str`]).
    Words(String),
    /// The levels z1 < z2 < ….
    Given(Vec<f64>),
}

/// A partner threshold as given: its words, or the number.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PartnerInput {
    /// This z_p.
    At(f64),
    /// `auto`, `off` or a number ([`PartnerChoice::from_str`]).
    Words(String),
}

/// The deep sampler's inputs (`--deep` and its flags; Python's `deep=`
/// dict): each absent one takes its [`DeepSpec::default`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeepOptions {
    /// Target depth (levels down to a tail mass of depth/10).
    pub depth: Option<f64>,
    /// Root tracers per replica (default 1000, or the particle number if
    /// that is smaller).
    pub tracers: Option<usize>,
    /// Splitting levels.
    pub levels: Option<LevelsInput>,
    /// Target weight ratio between neighbouring levels.
    pub split: Option<f64>,
    /// The partner threshold.
    pub partner_z: Option<PartnerInput>,
    /// Collisions per particle of each tracer pilot stage.
    pub pilot: Option<f64>,
    /// Tracer warm-up after the pilots (None: automatic).
    pub warmup: Option<f64>,
    /// Cap on the population, × tracers × (levels + 1).
    pub max_population: Option<f64>,
}

impl DeepOptions {
    /// The deep sampler's spec for `particles` bulk particles per replica
    /// (validated with the study): an absent `tracers` is the default 1000
    /// or `particles` if that is smaller (a tracer starts as a copy of a
    /// bulk particle).
    pub fn spec(&self, particles: usize) -> Result<DeepSpec, ParameterError> {
        let mut d = DeepSpec::default();
        if let Some(x) = self.depth {
            d.depth = x;
        }
        d.tracers = self.tracers.unwrap_or(d.tracers.min(particles));
        if let Some(x) = self.split {
            d.split = x;
        }
        if let Some(x) = self.pilot {
            d.pilot = x;
        }
        d.warmup = self.warmup;
        if let Some(x) = self.max_population {
            d.max_population = x;
        }
        if let Some(l) = &self.levels {
            d.levels = match l {
                LevelsInput::Words(w) => w.parse()?,
                LevelsInput::Given(z) => LevelChoice::Given(z.clone()),
            };
        }
        if let Some(p) = &self.partner_z {
            d.partner_z = match p {
                PartnerInput::At(z) => PartnerChoice::At(*z),
                PartnerInput::Words(w) => w.parse()?,
            };
        }
        Ok(d)
    }
}

/// Sampled collisions per particle per replica without `--deep` unless given.
pub const DEFAULT_COLLISIONS: f64 = 3000.0;

/// Sampled collisions per particle per replica with `--deep` unless given.
pub const DEFAULT_DEEP_COLLISIONS: f64 = 1000.0;

/// Every input of a steady-state study, named as the flags of `granular
/// tail` (with `_` for `-`) and the keyword arguments of Python's
/// `estimate`; the one home of their defaults ([`TailSpec::DEFAULT`]) and,
/// through [`TailSpec::study`], of their validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TailSpec {
    /// Spatial dimension (2 = disks, 3 = spheres).
    pub dim: usize,
    /// Restitution coefficient r in (0, 1].
    pub restitution: f64,
    /// Collision model.
    pub model: Model,
    /// Drive: the scaled HCS or white noise.
    pub drive: DriveKind,
    /// White-noise strength ξ0² (None: the value giving T ≈ T0 by van
    /// Noije–Ernst).
    pub xi0_squared: Option<f64>,
    /// White-noise kick interval in mean free times, in (0, 1].
    pub kick_interval: f64,
    /// Particles per replica (≥ 100).
    pub particles: usize,
    /// Independent replicas (their blocks are merged).
    pub replicas: usize,
    /// Sampled collisions per particle per replica, after the warm-up
    /// (None: [`DEFAULT_COLLISIONS`], [`DEFAULT_DEEP_COLLISIONS`] with the
    /// deep sampler).
    pub collisions: Option<f64>,
    /// Warm-up collisions per particle (not sampled).
    pub warmup: f64,
    /// Collisions per particle between snapshots of z.
    pub snapshot_interval: f64,
    /// Batch-means blocks per replica.
    pub blocks: usize,
    /// Histogram bin width in √z ([`HcsStudy::tail_bins`]).
    pub bin_width: f64,
    /// Lower end of the tail-fit window in z (None: automatic).
    pub z_min: Option<f64>,
    /// Upper end of the tail-fit window in z (None: the end of the
    /// significant bins).
    pub z_max: Option<f64>,
    /// Packing fraction η; 0 = dilute (χ = 1).
    pub packing_fraction: f64,
    /// Number density n (ignored when `packing_fraction` > 0).
    pub density: f64,
    /// Particle diameter σ.
    pub diameter: f64,
    /// Particle mass m.
    pub mass: f64,
    /// Initial (scaled HCS: held) temperature T0.
    pub temperature: f64,
    /// Random seed.
    pub seed: u64,
    /// Worker threads (None: all cores). Does not change the result.
    pub threads: Option<usize>,
    /// Clock of the engine.
    pub clock: Clock,
    /// The deep-tail sampler (None: direct sampling only).
    pub deep: Option<DeepOptions>,
}

impl TailSpec {
    /// The defaults: d = 3, r = 0.5, hard spheres, the scaled HCS, 2·10⁴
    /// particles × 4 replicas, 3000 sampled collisions per particle (1000
    /// with the deep sampler) after 50 of warm-up, a snapshot per collision
    /// per particle, 16 blocks, bins of 0.1 in √z, dilute gas with
    /// n = σ = m = 1 at T0 = 1, seed 1, all cores.
    pub const DEFAULT: TailSpec = TailSpec {
        dim: 3,
        restitution: 0.5,
        model: Model::HardSphere,
        drive: DriveKind::None,
        xi0_squared: None,
        kick_interval: 0.25,
        particles: 20_000,
        replicas: 4,
        collisions: None,
        warmup: 50.0,
        snapshot_interval: 1.0,
        blocks: 16,
        bin_width: 0.1,
        z_min: None,
        z_max: None,
        packing_fraction: 0.0,
        density: 1.0,
        diameter: 1.0,
        mass: 1.0,
        temperature: 1.0,
        seed: 1,
        threads: None,
        clock: Clock::Mean,
        deep: None,
    };

    /// The validated study (errors name the parameter as the command
    /// spells it).
    pub fn study(&self) -> Result<HcsStudy, StudyError> {
        if self.packing_fraction.is_nan() || self.packing_fraction < 0.0 {
            return Err(ParameterError::out_of_range(
                "packing-fraction",
                self.packing_fraction,
                "in [0, close packing)",
            )
            .into());
        }
        let gas = GasProperties::from_inputs(
            self.dim,
            self.density,
            self.packing_fraction,
            self.diameter,
            self.mass,
        )?;
        let drive = match self.drive {
            DriveKind::None => {
                if self.xi0_squared.is_some() {
                    return Err(ParameterError::Inconsistent(
                        "xi0-squared needs drive white-noise".into(),
                    )
                    .into());
                }
                HcsDrive::Scaled
            }
            DriveKind::WhiteNoise => HcsDrive::WhiteNoise {
                xi0_sq: self.xi0_squared,
                kick_interval: self.kick_interval,
            },
        };
        let mut study = HcsStudy::new(self.dim, self.restitution, self.model, drive)?;
        study.gas = gas;
        study.temperature = self.temperature;
        study.particles = self.particles;
        study.replicas = self.replicas;
        study.threads = crate::exec::resources::threads(self.threads)?;
        study.deep = self
            .deep
            .as_ref()
            .map(|d| d.spec(self.particles))
            .transpose()?;
        study.collisions = self.collisions.unwrap_or(if study.deep.is_some() {
            DEFAULT_DEEP_COLLISIONS
        } else {
            DEFAULT_COLLISIONS
        });
        study.warmup = self.warmup;
        study.snapshot_interval = self.snapshot_interval;
        study.blocks_per_replica = self.blocks;
        study.bins = HcsStudy::tail_bins(self.bin_width, study.model)?;
        study.z_min = self.z_min;
        study.z_max = self.z_max;
        study.clock = self.clock;
        study.seed = self.seed;
        study.validate()?;
        Ok(study)
    }
}

impl Default for TailSpec {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl FromStr for super::Precision {
    type Err = ParameterError;
    /// `quick`, `standard` or `deep` (the sizes of [`super::Precision::sizes`]).
    fn from_str(s: &str) -> Result<Self, ParameterError> {
        match s.trim() {
            "quick" => Ok(super::Precision::Quick),
            "standard" => Ok(super::Precision::Standard),
            "deep" => Ok(super::Precision::Deep),
            _ => Err(ParameterError::out_of_range(
                "precision",
                s,
                "quick, standard or deep (or give particles, replicas, collisions)",
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deep_tracers_default_to_at_most_the_particles() {
        let deep = DeepOptions::default();
        assert_eq!(deep.spec(20_000).unwrap().tracers, 1000);
        assert_eq!(deep.spec(500).unwrap().tracers, 500);
        let given = DeepOptions {
            tracers: Some(700),
            ..DeepOptions::default()
        };
        // a value given is kept (and refused by the study when > particles)
        assert_eq!(given.spec(500).unwrap().tracers, 700);
        let small = TailSpec {
            particles: 500,
            deep: Some(DeepOptions::default()),
            ..TailSpec::DEFAULT
        };
        assert_eq!(small.study().unwrap().deep.unwrap().tracers, 500);
        let refused = TailSpec {
            particles: 500,
            deep: Some(given),
            ..TailSpec::DEFAULT
        };
        let e = refused.study().unwrap_err().to_string();
        assert!(
            e.contains("tracers") && e.contains("particles = 500"),
            "{e}"
        );
    }
}
