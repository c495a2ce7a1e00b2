//! The JSON document of a cooling run (`granular cool --json`, Python's
//! `cool`; the guide's reference/cool.md describes it) and
//! its CSV table. The schema is these types: every field is written in the
//! order declared, non-finite numbers as `null`.

use super::{CoolingResult, CoolingStudy, CoolingTheory, CoolingTrace, Model, Stop, TracePoint};
use crate::cooling::CoolingErrorKind;
use granular_dsmc::{Clock, Init};
use granular_similarity::Estimate;
use serde::Serialize;

/// The document of a cooling run: the trace always, the fit and the
/// theory when the analysis succeeded (else `"fit": null` and
/// `"fit_error"`, and the theory that needs no fit).
#[derive(Debug, Clone, Serialize)]
pub struct CoolDocument<'a> {
    /// `"cool"`.
    pub command: &'static str,
    /// The program version.
    pub version: &'static str,
    /// Every input, seed included (enough to rerun).
    pub parameters: CoolParameters,
    /// The fit of the cooling law (None if it failed).
    pub fit: Option<FitDoc>,
    /// Why the fit failed.
    pub fit_error: Option<&'a str>,
    /// Theory values for comparison.
    pub theory: TheoryDoc,
    /// True for the partial results of an interrupted run.
    pub partial: bool,
    /// What was simulated.
    pub samples: SamplesDoc,
    /// The replica-averaged trace.
    pub trace: &'a [TracePoint],
    /// Wall-clock time.
    pub timing: TimingDoc,
}

/// The `parameters` block.
#[derive(Debug, Clone, Serialize)]
pub struct CoolParameters {
    /// Spatial dimension.
    pub dim: usize,
    /// Restitution coefficient.
    pub restitution: f64,
    /// Collision model.
    pub model: Model,
    /// Particles per replica.
    pub particles: usize,
    /// Replicas.
    pub replicas: usize,
    /// Packing fraction η (of the density, if dilute).
    pub packing_fraction: f64,
    /// Number density n.
    pub density: f64,
    /// Diameter σ.
    pub diameter: f64,
    /// Mass m.
    pub mass: f64,
    /// Enskog χ (1: dilute).
    pub chi: f64,
    /// Initial state (`{"kind": "maxwell", "temperature"}` or
    /// `{"kind": "uniform", "v0"}`).
    pub init: Init,
    /// Where the run stops.
    pub stop: StopDoc,
    /// Sample intervals.
    pub samples: usize,
    /// Start of the fit window (None: automatic).
    pub fit_start: Option<f64>,
    /// End of the fit window (None: the end of the run).
    pub fit_end: Option<f64>,
    /// Engine clock.
    pub clock: Clock,
    /// Random seed.
    pub seed: u64,
}

/// Where the run stops: `{"axis": "t-end" | "collisions", "value"}`.
#[derive(Debug, Clone, Serialize)]
pub struct StopDoc {
    /// `"t-end"` or `"collisions"`.
    pub axis: &'static str,
    /// The end time or collisions per particle.
    pub value: f64,
}

/// The `fit` block.
#[derive(Debug, Clone, Serialize)]
pub struct FitDoc {
    /// A of dT/dt = −A T^{3/2} (hard spheres).
    pub haff_a: Estimate,
    /// T0 of the fitted law (`null` when the window does not resolve it).
    pub t0_temperature: Estimate,
    /// Hard spheres: the intercept T0^{−1/2} of T^{−1/2} = T0^{−1/2} + (A/2) t
    /// (`null` for the Maxwell model).
    pub t0_inv_sqrt: Estimate,
    /// γ of ln T = ln T0 − γt (Maxwell model).
    pub cooling_rate: Estimate,
    /// Start of the fit window.
    pub t_min: f64,
    /// End of the fit window.
    pub t_max: f64,
    /// What the errors are.
    pub error_kind: CoolingErrorKind,
    /// The measured a2, mean over the fit window.
    pub a2_window: Estimate,
    /// The measured a3, mean over the fit window.
    pub a3_window: Estimate,
}

/// The `theory` block.
#[derive(Debug, Clone, Serialize)]
pub struct TheoryDoc {
    /// Haff's A with the measured a2, a3 (null without a fit).
    pub haff_a: f64,
    /// Haff's A with the van Noije–Ernst a2.
    pub haff_a_vne: f64,
    /// The a2 of the HCS (van Noije–Ernst; Maxwell model: exact).
    pub a2: f64,
    /// Maxwell model: the exact (1 − r²)ω/(2d).
    pub cooling_rate: f64,
}

/// The `samples` block.
#[derive(Debug, Clone, Serialize)]
pub struct SamplesDoc {
    /// Accepted collisions, all replicas.
    pub collisions: u64,
    /// Candidate pairs, all replicas.
    pub candidates: u64,
}

/// The `timing` block (the only wall-clock-dependent one).
#[derive(Debug, Clone, Serialize)]
pub struct TimingDoc {
    /// Wall-clock seconds.
    pub wall_seconds: f64,
    /// Collisions per second of wall-clock time.
    pub collisions_per_second: f64,
}

/// The `parameters` block of a study: every input, seed included.
pub fn parameters(s: &CoolingStudy) -> CoolParameters {
    let (axis, value) = match s.stop {
        Stop::Time(t) => ("t-end", t),
        Stop::CollisionsPerParticle(c) => ("collisions", c),
    };
    CoolParameters {
        dim: s.gas.dim(),
        restitution: s.restitution,
        model: s.model,
        particles: s.particles,
        replicas: s.replicas,
        packing_fraction: s.gas.packing_fraction(),
        density: s.gas.density(),
        diameter: s.gas.diameter(),
        mass: s.gas.mass(),
        chi: s.gas.chi(),
        init: s.init,
        stop: StopDoc { axis, value },
        samples: s.samples,
        fit_start: s.fit_start,
        fit_end: s.fit_end,
        clock: s.clock,
        seed: s.seed,
    }
}

/// The document of a run with trace `t` and its analysis (or why it
/// failed), after `wall` seconds.
pub fn document<'a>(
    s: &CoolingStudy,
    t: &'a CoolingTrace,
    analysis: Result<&CoolingResult, &'a str>,
    wall: f64,
) -> CoolDocument<'a> {
    let (fit, fit_error, theory) = match analysis {
        Ok(r) => (
            Some(FitDoc {
                haff_a: r.fit.a,
                t0_temperature: r.fit.t0,
                t0_inv_sqrt: r.fit.t0_inv_sqrt,
                cooling_rate: r.fit.cooling_rate,
                t_min: r.fit.t_min,
                t_max: r.fit.t_max,
                error_kind: r.fit.error_kind,
                a2_window: r.fit.a2_window,
                a3_window: r.fit.a3_window,
            }),
            None,
            r.theory,
        ),
        Err(e) => (None, Some(e), CoolingTheory::without_fit(s)),
    };
    CoolDocument {
        command: "cool",
        version: env!("CARGO_PKG_VERSION"),
        parameters: parameters(s),
        fit,
        fit_error,
        theory: TheoryDoc {
            haff_a: theory.haff_a,
            haff_a_vne: theory.haff_a_vne,
            a2: theory.a2,
            cooling_rate: theory.cooling_rate,
        },
        partial: false,
        samples: SamplesDoc {
            collisions: t.collisions,
            candidates: t.candidates,
        },
        trace: &t.trace,
        timing: TimingDoc {
            wall_seconds: wall,
            collisions_per_second: t.collisions as f64 / wall,
        },
    }
}

/// The CSV table of the trace (columns
/// `t,collisions_per_particle,temperature,temperature_stderr,a2,a2_stderr`).
pub fn csv(t: &CoolingTrace) -> Result<String, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "t",
        "collisions_per_particle",
        "temperature",
        "temperature_stderr",
        "a2",
        "a2_stderr",
    ])?;
    for p in &t.trace {
        w.serialize((
            p.t,
            p.collisions_per_particle,
            p.temperature,
            p.temperature_stderr,
            p.a2,
            p.a2_stderr,
        ))?;
    }
    let bytes = w.into_inner().map_err(|e| e.into_error())?;
    Ok(String::from_utf8(bytes).expect("CSV of numbers is UTF-8"))
}
