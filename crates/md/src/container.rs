//! Containers and walls.

use granular_kinetics::error::check;
use granular_kinetics::ParameterError;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The container of the particles.
///
/// Radii are those of the container itself: the disks/spheres (radius a)
/// touch the wall of a [`Container::Sphere`] of radius `R` when their centre
/// is at distance `R − a` from the centre, and the packing fraction is
/// η = N (a/R)^d (the paper's "surface fraction covered by particles",
/// 5000·1²/130² = 50/169).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Container<const D: usize> {
    /// A periodic square (d = 2) or cube (d = 3) of side `side`, occupying
    /// [0, side)^d; used for the homogeneous cooling state.
    PeriodicBox {
        /// Side length L.
        side: f64,
    },
    /// A circle (d = 2) or sphere (d = 3) of radius `radius` centred at the origin.
    Sphere {
        /// Container radius R.
        radius: f64,
    },
}

impl<const D: usize> Container<D> {
    /// A periodic box of side `side` (finite, > 0).
    pub fn periodic_box(side: f64) -> Result<Self, ParameterError> {
        check("box-side", side, |x| x > 0.0, "finite and > 0")?;
        Ok(Self::PeriodicBox { side })
    }

    /// A circle/sphere of radius `radius` (finite, > 0).
    pub fn sphere(radius: f64) -> Result<Self, ParameterError> {
        check("container-radius", radius, |x| x > 0.0, "finite and > 0")?;
        Ok(Self::Sphere { radius })
    }

    /// The periodic box holding `n` particles of radius `a` at packing fraction
    /// `eta`: L = (N v_p/η)^{1/d}, v_p = πa² (d = 2), 4πa³/3 (d = 3).
    pub fn box_for_packing(n: usize, a: f64, eta: f64) -> Result<Self, ParameterError> {
        let eta = check("packing-fraction", eta, |x| x > 0.0 && x < 1.0, "in (0, 1)")?;
        let v = n as f64 * particle_volume(D, a);
        Self::periodic_box((v / eta).powf(1.0 / D as f64))
    }

    /// The circle/sphere holding `n` particles of radius `a` at packing
    /// fraction `eta`: R = a (N/η)^{1/d}.
    pub fn sphere_for_packing(n: usize, a: f64, eta: f64) -> Result<Self, ParameterError> {
        let eta = check("packing-fraction", eta, |x| x > 0.0 && x < 1.0, "in (0, 1)")?;
        Self::sphere(a * (n as f64 / eta).powf(1.0 / D as f64))
    }

    /// The volume (area in d = 2) of the container.
    pub fn volume(&self) -> f64 {
        match *self {
            Self::PeriodicBox { side } => side.powi(D as i32),
            Self::Sphere { radius } => ball_volume(D, radius),
        }
    }

    /// The packing fraction of `n` particles of radius `a`.
    pub fn packing_fraction(&self, n: usize, a: f64) -> f64 {
        n as f64 * particle_volume(D, a) / self.volume()
    }

    /// True for the periodic box.
    pub fn is_periodic(&self) -> bool {
        matches!(self, Self::PeriodicBox { .. })
    }
}

/// Volume of a particle of radius `a`: πa² (d = 2), 4πa³/3 (d = 3).
pub fn particle_volume(d: usize, a: f64) -> f64 {
    ball_volume(d, a)
}

/// Volume of a d-ball of radius `r` (d = 2, 3).
pub fn ball_volume(d: usize, r: f64) -> f64 {
    if d == 2 {
        PI * r * r
    } else {
        4.0 * PI * r * r * r / 3.0
    }
}

/// The boundary condition at the wall of a [`Container::Sphere`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Wall {
    /// Specular reflection: the normal velocity component is reversed.
    Elastic,
    /// The paper's thermal wall (Maxwell's diffuse reflection): the particle
    /// leaves with the velocity distribution of the outgoing flux of a
    /// Maxwellian at the wall temperature, f ∝ v_n exp(−m v²/2T_w), i.e. a
    /// cosine law in angle (diffusive scattering) and the flux-weighted
    /// Maxwellian in speed. Normal component: Rayleigh, v_n = √(−2(T_w/m) ln U);
    /// tangential components: Gaussian with variance T_w/m.
    Thermal {
        /// Wall temperature T_w (k_B = 1).
        temperature: f64,
    },
}

impl Wall {
    /// A thermal wall at temperature `temperature` (finite, > 0).
    pub fn thermal(temperature: f64) -> Result<Self, ParameterError> {
        check(
            "wall-temperature",
            temperature,
            |x| x > 0.0,
            "finite and > 0",
        )?;
        Ok(Self::Thermal { temperature })
    }
}
