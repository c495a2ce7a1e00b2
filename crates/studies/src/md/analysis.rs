//! The analysis of an MD cooling run: Haff's law on the homogeneous window
//! only ([`super::haff`]), compared with kinetic theory there — the Enskog
//! A of the mean packing fraction, A = √π(1−r²)nχσ(1+3a2/16) (d = 2) and
//! (4√π/3)(1−r²)nχσ²(1+3a2/16) (d = 3) with the van Noije–Ernst a2
//! (docs/CONVENTIONS.md), and (ζ/ω)·(ω/√T)_MD with the MD's own collision
//! frequency — the late regime labelled and never compared with theory;
//! and the pressure of the second half of the run.

use super::haff::{md_haff, MdHaff, MdHaffOptions};
use super::probe::FlowProbe;
use super::run::{MdRun, Readings};
use granular_kinetics::{theory, GasProperties};
use granular_md::observe::{pressure_estimate, PressureEstimate, TemperatureTrace};
use granular_md::{Container, Wall};

/// What the Haff analysis needs to know about a run.
#[derive(Debug, Clone)]
pub struct FitInputs<'a> {
    /// T(t).
    pub trace: &'a TemperatureTrace,
    /// The wall (a thermal wall drives the gas: no Haff law).
    pub wall: Wall,
    /// Spatial dimension.
    pub dim: usize,
    /// Restitution coefficient.
    pub restitution: f64,
    /// The window's options.
    pub options: MdHaffOptions,
    /// The Enskog gas of the mean packing fraction (None if χ is undefined).
    pub gas: Option<GasProperties>,
    /// Enskog A with the van Noije–Ernst a2.
    pub enskog_a: Option<f64>,
    /// The side of the periodic box (None: the circle).
    pub box_side: Option<f64>,
    /// Particles.
    pub particles: usize,
    /// Particle diameter σ.
    pub sigma: f64,
    /// The box's snapshots (None: none taken).
    pub probe: Option<&'a FlowProbe>,
}

impl<'a> FitInputs<'a> {
    /// The inputs of the analysis of `run`.
    pub fn of<const D: usize>(run: &'a MdRun<D>) -> Self {
        let (spec, cfg) = (run.spec(), run.config());
        let gas = GasProperties::enskog(
            D,
            cfg.container.packing_fraction(spec.particles, cfg.radius),
            2.0 * cfg.radius,
            1.0,
        )
        .ok();
        let a2 = theory::a2_hcs_vne(D, spec.restitution);
        Self {
            trace: run.trace(),
            wall: cfg.wall,
            dim: D,
            restitution: spec.restitution,
            options: MdHaffOptions {
                transient: spec.fit_transient,
                threshold: spec.departure_threshold,
                ..Default::default()
            },
            enskog_a: gas.map(|g| theory::haff_a(&g, spec.restitution, a2)),
            gas,
            box_side: match cfg.container {
                Container::PeriodicBox { side } => Some(side),
                _ => None,
            },
            particles: spec.particles,
            sigma: 2.0 * cfg.radius,
            probe: Some(run.probe()).filter(|p| p.enabled()),
        }
    }

    /// The Haff analysis (an error message for the thermal wall or a trace
    /// that is too short).
    pub fn analyse(&self) -> Result<MdHaff, String> {
        if matches!(self.wall, Wall::Thermal { .. }) {
            return Err("thermal wall: driven, Haff's law does not apply".into());
        }
        md_haff(self.trace, &self.options).map_err(|e| e.to_string())
    }
}

/// The pressure between the middle and the end of the samples (the second
/// half of the run), with the times it spans; None with fewer than 3
/// samples or no time between them.
pub fn pressure_second_half<const D: usize>(
    r: &Readings,
    c: &Container<D>,
    n: usize,
) -> Option<(f64, f64, PressureEstimate)> {
    if r.0.len() < 3 {
        return None;
    }
    let (t0, temp0, c0) = r.0[r.0.len() / 2];
    let (t1, temp1, c1) = *r.0.last().expect("samples");
    if t1 <= t0 {
        return None;
    }
    Some((
        t0,
        t1,
        pressure_estimate(c, n, (t0, &c0, temp0), (t1, &c1, temp1)),
    ))
}
