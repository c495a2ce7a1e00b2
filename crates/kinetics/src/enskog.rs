//! Gas properties: density, diameter, mass, packing fraction and the Enskog
//! contact value χ.

use crate::error::{check, check_dim, ParameterError};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Close-packing fraction: hexagonal disks π/(2√3) in d = 2, FCC spheres π/(3√2) in d = 3.
pub fn close_packing(d: usize) -> f64 {
    if d == 2 {
        PI / (2.0 * 3f64.sqrt())
    } else {
        PI / (3.0 * 2f64.sqrt())
    }
}

/// Volume of a particle of diameter σ: πσ²/4 (d = 2), πσ³/6 (d = 3).
pub fn particle_volume(d: usize, diameter: f64) -> f64 {
    if d == 2 {
        PI * diameter * diameter / 4.0
    } else {
        PI * diameter.powi(3) / 6.0
    }
}

/// Enskog contact value of the pair correlation (docs/CONVENTIONS.md):
/// d = 2 Henderson χ = (1 − 7η/16)/(1 − η)²; d = 3 Carnahan–Starling
/// χ = (1 − η/2)/(1 − η)³. χ(0) = 1 is the dilute Boltzmann limit.
pub fn chi(d: usize, eta: f64) -> f64 {
    if d == 2 {
        (1.0 - 7.0 * eta / 16.0) / ((1.0 - eta) * (1.0 - eta))
    } else {
        (1.0 - eta / 2.0) / (1.0 - eta).powi(3)
    }
}

/// Validated properties of a homogeneous gas of identical smooth hard
/// disks/spheres: the inputs of every collision rate.
///
/// Deserialised (from a checkpoint) only if it is one of the gases that
/// [`GasProperties::dilute`] or [`GasProperties::enskog`] give: its
/// packing fraction, density and χ those of its other inputs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "StoredGas")]
pub struct GasProperties {
    dim: usize,
    density: f64,
    diameter: f64,
    mass: f64,
    packing_fraction: f64,
    chi: f64,
}

/// The fields of a [`GasProperties`] as stored, before they are checked.
#[derive(Deserialize)]
struct StoredGas {
    dim: usize,
    density: f64,
    diameter: f64,
    mass: f64,
    packing_fraction: f64,
    chi: f64,
}

impl TryFrom<StoredGas> for GasProperties {
    type Error = ParameterError;
    fn try_from(s: StoredGas) -> Result<Self, ParameterError> {
        let g = if s.chi == 1.0 {
            Self::dilute(s.dim, s.density, s.diameter, s.mass)?
        } else {
            Self::enskog(s.dim, s.packing_fraction, s.diameter, s.mass)?
        };
        if (g.density, g.packing_fraction, g.chi) != (s.density, s.packing_fraction, s.chi) {
            return Err(ParameterError::Inconsistent(format!(
                "gas of density {}, packing fraction {} and χ = {}: not those of its diameter {} (density {}, packing fraction {}, χ = {})",
                s.density, s.packing_fraction, s.chi, s.diameter, g.density, g.packing_fraction, g.chi
            )));
        }
        Ok(g)
    }
}

/// The range of a dimensional input (density, diameter, mass): far from
/// the floating-point limits, so that every rate and time derived from
/// them is finite.
const SCALE: &str = "in [1e-100, 1e100]";

fn in_scale(x: f64) -> bool {
    (1e-100..=1e100).contains(&x)
}

impl GasProperties {
    /// A dilute gas (χ = 1) of number density `density`, diameter `diameter`,
    /// mass `mass` (each in [1e-100, 1e100], and n σ^{d−1} too).
    ///
    /// The packing fraction is still computed and reported, but χ is set to 1
    /// (the Boltzmann limit).
    pub fn dilute(
        dim: usize,
        density: f64,
        diameter: f64,
        mass: f64,
    ) -> Result<Self, ParameterError> {
        let dim = check_dim(dim)?;
        let density = check("density", density, in_scale, SCALE)?;
        let diameter = check("diameter", diameter, in_scale, SCALE)?;
        let mass = check("mass", mass, in_scale, SCALE)?;
        let g = Self {
            dim,
            density,
            diameter,
            mass,
            packing_fraction: density * particle_volume(dim, diameter),
            chi: 1.0,
        };
        // the collision rates (and times) stay finite
        check(
            "density",
            density,
            |_| in_scale(g.rate_prefactor()),
            &format!(
                "such that n σ^(d−1) = {:e} lies in [1e-100, 1e100]",
                g.rate_prefactor()
            ),
        )?;
        Ok(g)
    }

    /// A dense (Enskog) gas at packing fraction `eta`: the density follows from
    /// η and σ, and χ from Henderson (d = 2) or Carnahan–Starling (d = 3).
    /// `eta = 0` is not allowed here (use [`GasProperties::dilute`]).
    pub fn enskog(dim: usize, eta: f64, diameter: f64, mass: f64) -> Result<Self, ParameterError> {
        let dim = check_dim(dim)?;
        let cp = close_packing(dim);
        let eta = check(
            "packing-fraction",
            eta,
            |x| x >= 1e-100 && x < cp,
            &format!("0 (dilute) or in [1e-100, {cp:.4}) (close packing in d = {dim})"),
        )?;
        let diameter = check("diameter", diameter, in_scale, SCALE)?;
        let mass = check("mass", mass, in_scale, SCALE)?;
        Ok(Self {
            dim,
            density: eta / particle_volume(dim, diameter),
            diameter,
            mass,
            packing_fraction: eta,
            chi: chi(dim, eta),
        })
    }

    /// Chooses [`GasProperties::dilute`] for `eta == 0` and
    /// [`GasProperties::enskog`] otherwise (the CLI's convention); a
    /// negative or NaN `eta` is refused as `packing-fraction`.
    pub fn from_inputs(
        dim: usize,
        density: f64,
        eta: f64,
        diameter: f64,
        mass: f64,
    ) -> Result<Self, ParameterError> {
        if eta.is_nan() || eta < 0.0 {
            return Err(ParameterError::out_of_range(
                "packing-fraction",
                eta,
                "in [0, close packing)",
            ));
        }
        if eta == 0.0 {
            Self::dilute(dim, density, diameter, mass)
        } else {
            Self::enskog(dim, eta, diameter, mass)
        }
    }

    /// Spatial dimension d.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// Number density n.
    pub fn density(&self) -> f64 {
        self.density
    }
    /// Particle diameter σ.
    pub fn diameter(&self) -> f64 {
        self.diameter
    }
    /// Particle mass m.
    pub fn mass(&self) -> f64 {
        self.mass
    }
    /// Packing fraction η = n·(particle volume).
    pub fn packing_fraction(&self) -> f64 {
        self.packing_fraction
    }
    /// Enskog contact value χ (1 for a dilute gas).
    pub fn chi(&self) -> f64 {
        self.chi
    }
    /// The collision-rate prefactor nχσ^{d−1}.
    pub fn rate_prefactor(&self) -> f64 {
        self.density * self.chi * self.diameter.powi(self.dim as i32 - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn chi_limits() {
        assert_eq!(chi(2, 0.0), 1.0);
        assert_eq!(chi(3, 0.0), 1.0);
        // Henderson at η = 0.3: (1 − 2.1/16)/0.49
        assert_relative_eq!(chi(2, 0.3), (1.0 - 0.13125) / 0.49, max_relative = 1e-15);
        // Carnahan–Starling at η = 0.3: 0.85/0.343
        assert_relative_eq!(chi(3, 0.3), 0.85 / 0.343, max_relative = 1e-15);
    }

    #[test]
    fn validation() {
        assert!(GasProperties::enskog(2, 0.95, 1.0, 1.0).is_err());
        assert!(GasProperties::enskog(3, 0.75, 1.0, 1.0).is_err());
        assert!(GasProperties::enskog(4, 0.1, 1.0, 1.0).is_err());
        assert!(GasProperties::dilute(2, f64::NAN, 1.0, 1.0).is_err());
        let g = GasProperties::enskog(2, 0.3, 2.0, 1.0).unwrap();
        assert_relative_eq!(g.packing_fraction(), 0.3, max_relative = 1e-14);
        assert_relative_eq!(g.density() * PI * 4.0 / 4.0, 0.3, max_relative = 1e-14);
    }
}
