//! The configuration of an MD system, validated before a run.

use super::cells::{grid, HYSTERESIS};
use crate::container::{Container, Wall};
use crate::init::InitialVelocities;
use granular_kinetics::error::check;
use granular_kinetics::ParameterError;
use serde::{Deserialize, Serialize};

/// Configuration of an MD system (mass m = 1; k_B = 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MdConfig<const D: usize> {
    /// Number of particles N ≥ 1.
    pub particles: usize,
    /// Particle radius a (σ = 2a).
    pub radius: f64,
    /// The container.
    pub container: Container<D>,
    /// The wall condition (ignored in the periodic box).
    pub wall: Wall,
    /// TC time t_c of Luding & McNamara (1998): a collision in which either
    /// particle collided less than t_c before is elastic. 0 switches it off.
    pub tc: f64,
    /// Initial velocity distribution.
    pub velocities: InitialVelocities,
    /// Seed of the random stream (initial state and thermal wall).
    pub seed: u64,
    /// Collapse threshold on the normalised collision rate ω σ/√(T/m),
    /// with ω = 2 ΔN_coll/(N Δt) over a window of 10 max(N, 1000) events.
    /// A dense gas has ω σ/√T = O(1–100); collapse drives it to ∞.
    pub collapse_threshold: f64,
}

impl<const D: usize> MdConfig<D> {
    /// `particles` particles of radius `radius` in `container`, with the
    /// defaults: elastic wall, TC off, velocities uniform in [−1, 1]^d,
    /// seed 1, collapse threshold 10⁶.
    pub fn new(particles: usize, radius: f64, container: Container<D>) -> Self {
        Self {
            particles,
            radius,
            container,
            wall: Wall::Elastic,
            tc: 0.0,
            velocities: InitialVelocities::Uniform { v0: 1.0 },
            seed: 1,
            collapse_threshold: 1e6,
        }
    }

    /// Sets the wall.
    pub fn with_wall(mut self, wall: Wall) -> Self {
        self.wall = wall;
        self
    }
    /// Sets the TC time (0: off).
    pub fn with_tc(mut self, tc: f64) -> Self {
        self.tc = tc;
        self
    }
    /// Sets the initial velocities.
    pub fn with_velocities(mut self, v: InitialVelocities) -> Self {
        self.velocities = v;
        self
    }
    /// Sets the seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
    /// Sets the collapse threshold.
    pub fn with_collapse_threshold(mut self, x: f64) -> Self {
        self.collapse_threshold = x;
        self
    }

    /// Validates every field (also the geometry: at least 3 cells of side σ
    /// per dimension in the box, the particles fit into the sphere, η below
    /// close packing).
    pub fn validate(&self) -> Result<(), ParameterError> {
        if D != 2 && D != 3 {
            return Err(ParameterError::out_of_range("dim", D, "2 or 3"));
        }
        if self.particles == 0 || self.particles > (u32::MAX - 2) as usize {
            return Err(ParameterError::out_of_range(
                "particles",
                self.particles,
                "in [1, 4294967293]",
            ));
        }
        let a = check("radius", self.radius, |x| x > 0.0, "finite and > 0")?;
        check("tc", self.tc, |x| x >= 0.0, "finite and >= 0")?;
        check(
            "collapse-threshold",
            self.collapse_threshold,
            |x| x > 0.0,
            "finite and > 0",
        )?;
        self.velocities.validate()?;
        if let Wall::Thermal { temperature } = self.wall {
            check(
                "wall-temperature",
                temperature,
                |x| x > 0.0,
                "finite and > 0",
            )?;
        }
        match self.container {
            Container::PeriodicBox { side } => {
                check(
                    "box-side",
                    side,
                    |x| x > 6.0 * a * (1.0 + 1e-9),
                    "more than 3σ = 6a",
                )?;
            }
            Container::Sphere { radius } => {
                check(
                    "container-radius",
                    radius,
                    |x| x >= 2.0 * a,
                    "at least σ = 2a",
                )?;
            }
        }
        self.cell_grid()?;
        let eta = self.container.packing_fraction(self.particles, a);
        let limit = if D == 2 { 0.78 } else { 0.52 };
        if eta >= limit {
            return Err(ParameterError::out_of_range(
                "packing-fraction",
                format!("{eta:.4}"),
                format!("below {limit} (d = {D}; lattice start limit)"),
            ));
        }
        Ok(())
    }

    /// The cell grid of the container (cells of side ≥ σ plus the
    /// hysteresis margin): (cells per dimension, cell side, margin, number of
    /// cells), the container's extent from `origin`. More than 2^28 cells
    /// (a container far larger than its particles) is refused, before any
    /// particle is placed.
    /// Bytes of the engine's cell lists for this configuration (a count
    /// byte, the primary slots and the spill slots of every cell, 4 bytes a
    /// slot): a dilute container has far more cells than particles, so the
    /// memory of a run is not its particles' alone (`md --dim 3 --container
    /// box --particles 100 --packing-fraction 3e-7`, 1.7·10⁸ cells, asked
    /// for 3.4 GB at once: found by tests/fuzz_checkpoint.rs).
    pub fn cell_bytes(&self) -> Result<f64, ParameterError> {
        let g = self.cell_grid()?;
        let cap = super::cells::cell_capacity(D, (g.w + 2.0 * g.hyst) / (2.0 * self.radius));
        Ok(g.cells as f64 * (1.0 + 4.0 * cap.max(super::cells::PRIMARY) as f64))
    }

    pub(super) fn cell_grid(&self) -> Result<CellGrid, ParameterError> {
        let sigma = 2.0 * self.radius;
        let (origin, extent) = match self.container {
            Container::PeriodicBox { side } => (0.0, side),
            Container::Sphere { radius } => (-radius, 2.0 * radius),
        };
        let (nc, w, hyst) = grid(extent, sigma, self.container.is_periodic(), HYSTERESIS[D]);
        let cells = nc
            .checked_pow(D as u32)
            .filter(|&c| c <= 1 << 28)
            .ok_or_else(|| {
                ParameterError::out_of_range(
                    "container",
                    format!("{nc}^{D} cells"),
                    "at most 2^28 cells of side σ",
                )
            })?;
        Ok(CellGrid {
            nc,
            w,
            hyst,
            cells,
            origin,
        })
    }
}

/// The cell grid of a container ([`MdConfig::cell_grid`]).
pub(super) struct CellGrid {
    /// Cells per dimension.
    pub nc: usize,
    /// Cell side.
    pub w: f64,
    /// Hysteresis margin δ.
    pub hyst: f64,
    /// Number of cells, nc^d.
    pub cells: usize,
    /// Lower corner of the grid in every coordinate.
    pub origin: f64,
}
