//! Validated run configuration.

use granular_kinetics::error::{check, ParameterError};
use granular_kinetics::{theory, ConstantRestitution, GasProperties};
use serde::{Deserialize, Serialize};

/// The collision kernel: how the pair rate depends on the velocities.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Kernel {
    /// Inelastic hard spheres: pair rate ∝ (g·σ̂)Θ(g·σ̂), σ̂ from the
    /// hard-sphere scattering law; per-particle frequency ω = nχσ^{d−1}β1⟨|g|⟩.
    HardSphere,
    /// Inelastic Maxwell model: every particle collides at the constant rate
    /// `frequency` (ω), σ̂ uniform on the unit sphere.
    Maxwell {
        /// Collision frequency per particle ω (collisions per particle per unit time).
        frequency: f64,
    },
}

/// What acts on the gas besides collisions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Drive {
    /// Free cooling in physical time: T falls by Haff's law.
    Free,
    /// The scaled homogeneous cooling state: velocities are rescaled to hold
    /// T at the initial value (an exact symmetry of the hard-sphere HCS), the
    /// cooling itself is recorded as ln T and the reduced time s = ∫√T dt.
    Scaled,
    /// White-noise thermostat: independent Gaussian kicks with
    /// ⟨Δv_i Δv_j⟩ = ξ0² δ_ij Δt on every particle.
    WhiteNoise {
        /// Noise strength ξ0² (velocity² per unit time, per component).
        xi0_sq: f64,
        /// Kicks are applied to all particles every `kick_interval` mean
        /// free times (of the current temperature); a splitting parameter.
        kick_interval: f64,
    },
}

/// The initial velocity distribution (zero total momentum is always imposed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Init {
    /// Maxwellian at temperature `temperature`.
    Maxwell {
        /// Initial temperature T0.
        temperature: f64,
    },
    /// Uniform in the cube [−v0, v0]^d (the paper's start).
    Uniform {
        /// Half edge of the cube.
        v0: f64,
    },
}

impl Init {
    /// The expected initial temperature: T0, or m v0²/3 for the uniform cube.
    pub fn temperature(&self, mass: f64) -> f64 {
        match *self {
            Init::Maxwell { temperature } => temperature,
            Init::Uniform { v0 } => mass * v0 * v0 / 3.0,
        }
    }
}

/// How physical time advances between candidate collisions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Clock {
    /// Each candidate advances time by the mean waiting time 1/Λ of the
    /// majorant process: the conditional expectation of the Poisson clock
    /// given the (exact) jump chain; same law of the state sequence, less
    /// noise in t.
    #[default]
    Mean,
    /// Exponential waiting times with rate Λ: the Poisson clock itself.
    Poisson,
}

/// A validated DSMC configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Gas properties (d, n, σ, m, η, χ).
    pub gas: GasProperties,
    /// Restitution coefficient.
    pub restitution: ConstantRestitution,
    /// Collision kernel.
    pub kernel: Kernel,
    /// Drive.
    pub drive: Drive,
    /// Initial state.
    pub init: Init,
    /// Number of simulated particles N per replica.
    pub particles: usize,
    /// Time clock.
    pub clock: Clock,
    /// Master seed.
    pub seed: u64,
}

/// Largest particle number accepted (memory is ~8·d + 1 bytes per particle).
pub const MAX_PARTICLES: usize = 1 << 32;

impl Config {
    /// Validates all inputs. Errors name the parameter and the allowed range.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        gas: GasProperties,
        restitution: f64,
        kernel: Kernel,
        drive: Drive,
        init: Init,
        particles: usize,
        clock: Clock,
        seed: u64,
    ) -> Result<Self, ParameterError> {
        let restitution = ConstantRestitution::new(restitution)?;
        if !(2..=MAX_PARTICLES).contains(&particles) {
            return Err(ParameterError::out_of_range(
                "particles",
                particles,
                format!("in [2, {MAX_PARTICLES}]"),
            ));
        }
        if let Kernel::Maxwell { frequency } = kernel {
            check(
                "maxwell-frequency",
                frequency,
                |x| x > 0.0,
                "finite and > 0",
            )?;
        }
        match init {
            Init::Maxwell { temperature } => {
                // far from the under/overflow of T·4^e and of the squared speeds
                check(
                    "temperature",
                    temperature,
                    |x| (1e-100..=1e100).contains(&x),
                    "in [1e-100, 1e100]",
                )?;
            }
            Init::Uniform { v0 } => {
                check(
                    "v0",
                    v0,
                    |x| (1e-50..=1e50).contains(&x),
                    "in [1e-50, 1e50]",
                )?;
            }
        }
        if let Drive::WhiteNoise {
            xi0_sq,
            kick_interval,
        } = drive
        {
            check("xi0-squared", xi0_sq, |x| x > 0.0, "finite and > 0")?;
            check(
                "kick-interval",
                kick_interval,
                |x| x > 0.0 && x <= 1.0,
                "in (0, 1] mean free times",
            )?;
        }
        Ok(Self {
            gas,
            restitution,
            kernel,
            drive,
            init,
            particles,
            clock,
            seed,
        })
    }

    /// The spatial dimension.
    pub fn dim(&self) -> usize {
        self.gas.dim()
    }

    /// The restitution coefficient r.
    pub fn r(&self) -> f64 {
        self.restitution.value()
    }

    /// The Maxwell-model frequency that matches the hard-sphere Maxwellian
    /// collision frequency ω0 at temperature `t` (the CLI's default).
    pub fn maxwell_frequency_matching(gas: &GasProperties, t: f64) -> f64 {
        theory::omega0(gas, t)
    }
}
