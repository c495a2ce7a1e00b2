//! The JSON document of an MD cooling run (`granular md --json`, Python's
//! `md`; the guide's reference/md.md describes it) and its CSV
//! table. The schema is these types: every field is written in the order
//! declared, non-finite numbers as `null`.

use super::analysis::{pressure_second_half, FitInputs};
use super::haff::MdHaff;
use super::run::MdRun;
use super::{MdInit, MdSpec};
use crate::md_cooling::{window_causes, WindowCauses};
use granular_kinetics::GasProperties;
use granular_md::observe::{RunOutcome, TemperatureTrace};
use granular_md::{Container, Counters, MdConfig, Wall};
use granular_similarity::haff::HaffErrorKind;
use granular_similarity::Estimate;
use serde::Serialize;

/// The document of an MD run.
#[derive(Debug, Clone, Serialize)]
pub struct MdDocument {
    /// `"md"`.
    pub command: &'static str,
    /// The program version.
    pub version: &'static str,
    /// Every input, seed included.
    pub parameters: MdParameters,
    /// Pair collisions.
    pub collisions: u64,
    /// Events (collisions, cell crossings, wall hits …).
    pub events: u64,
    /// The time reached.
    pub time: f64,
    /// Collisions per particle.
    pub collisions_per_particle: f64,
    /// The temperature at the end.
    pub temperature: f64,
    /// The engine's counters.
    pub counters: Counters,
    /// T(t) at the samples.
    pub trace: Vec<TraceDoc>,
    /// Haff's law on the homogeneous window.
    pub fit: FitDoc,
    /// The share of the collisions of the most-colliding particles.
    pub collision_concentration: ConcentrationDoc,
    /// The collapse detector.
    pub collapse: CollapseDoc,
    /// The radial profile over the second half of the samples (circle).
    pub radial_profile: Vec<ProfileDoc>,
    /// The pressure of the second half (null with fewer than 3 samples).
    pub pressure: Option<PressureDoc>,
    /// True if the run stopped at its collision cap.
    pub capped: bool,
    /// True for the partial results of an interrupted run.
    pub partial: bool,
    /// The engine's memory per particle.
    pub bytes_per_particle: f64,
    /// Wall-clock time (the only wall-clock-dependent block).
    pub timing: TimingDoc,
}

/// The `parameters` block.
#[derive(Debug, Clone, Serialize)]
pub struct MdParameters {
    /// Spatial dimension.
    pub dim: usize,
    /// `"box"` or `"circle"`.
    pub container: &'static str,
    /// The box's side or the circle's radius.
    pub container_size: ContainerSize,
    /// `"elastic"` or `"thermal"`.
    pub wall: &'static str,
    /// The thermal wall's temperature.
    pub wall_temperature: Option<f64>,
    /// Particles.
    pub particles: usize,
    /// Packing fraction.
    pub packing_fraction: f64,
    /// Particle radius a.
    pub radius: f64,
    /// Particle mass (1).
    pub mass: f64,
    /// Restitution coefficient.
    pub restitution: f64,
    /// TC time t_c.
    pub tc: f64,
    /// `"uniform"` or `"maxwell"`.
    pub init: MdInit,
    /// The Maxwellian start's temperature.
    pub temperature: Option<f64>,
    /// End time.
    pub t_end: Option<f64>,
    /// Collisions per particle (end, or cap with `t_end`).
    pub collisions: Option<f64>,
    /// Samples of T(t).
    pub samples: usize,
    /// Collisions per particle skipped by the Haff fit.
    pub fit_transient: f64,
    /// The departure threshold.
    pub departure_threshold: f64,
    /// Random seed.
    pub seed: u64,
    /// The collision window.
    pub snapshot_window: f64,
    /// The top fraction of the collision concentration.
    pub top_fraction: f64,
    /// Shells of the radial profile.
    pub profile_bins: usize,
    /// The collapse threshold.
    pub collapse_threshold: f64,
}

/// The container's size.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum ContainerSize {
    /// The periodic box.
    Box {
        /// Its side.
        box_side: f64,
    },
    /// The circle/sphere.
    Circle {
        /// Its radius.
        container_radius: f64,
    },
}

/// A sample of T(t).
#[derive(Debug, Clone, Serialize)]
pub struct TraceDoc {
    /// Time.
    pub t: f64,
    /// Temperature.
    pub temperature: f64,
    /// Collisions per particle.
    pub collisions_per_particle: f64,
}

/// The Haff fit, or why there is none.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum FitDoc {
    /// A fit on the homogeneous window.
    Fit(Box<FitFound>),
    /// No fit.
    None {
        /// Null.
        haff_a: Option<Estimate>,
        /// Null.
        regime: Option<&'static str>,
        /// Why.
        error: String,
        /// The theory.
        theory: Box<MdTheoryDoc>,
    },
}

/// A Haff fit on the homogeneous window.
#[derive(Debug, Clone, Serialize)]
pub struct FitFound {
    /// `"homogeneous"` or `"departed"`.
    pub regime: &'static str,
    /// The departure time (None: homogeneous to the end).
    pub departure_time: Option<f64>,
    /// Collisions per particle at the departure.
    pub departure_collisions_per_particle: Option<f64>,
    /// The departure criterion.
    pub criterion: CriterionDoc,
    /// True if the gas departs within the first samples after the
    /// transient.
    pub window_limited: bool,
    /// A on the window (statistical error).
    pub haff_a: Estimate,
    /// A with the window's systematic error.
    pub haff_a_total: Estimate,
    /// The window's systematic error.
    pub window_systematic: f64,
    /// T0 of the fitted law (NaN, written `null`, when the window does not
    /// resolve it: `granular_similarity::HaffFit::t0_resolved`).
    pub t0: Estimate,
    /// A/(nχσ^{d−1}) with the Enskog gas.
    pub haff_a_reduced: Option<Estimate>,
    /// Window start.
    pub t_min: f64,
    /// Window end.
    pub t_max: f64,
    /// Collisions per particle at the window's start.
    pub collisions_per_particle_min: f64,
    /// Collisions per particle at its end.
    pub collisions_per_particle_max: f64,
    /// Samples fitted.
    pub points: usize,
    /// What the errors are.
    pub error_kind: HaffErrorKind,
    /// rms of T/T_fit − 1.
    pub noise_rms: f64,
    /// The late regime after the departure.
    pub late_fit: Option<LateDoc>,
    /// The theory.
    pub theory: MdTheoryDoc,
}

/// The departure criterion.
#[derive(Debug, Clone, Serialize)]
pub struct CriterionDoc {
    /// `"haff-deviation"`.
    pub kind: &'static str,
    /// ε.
    pub threshold: f64,
    /// Collisions per particle skipped.
    pub transient_collisions_per_particle: f64,
    /// Samples of the early window.
    pub min_points: usize,
    /// In words.
    pub description: String,
}

/// The late regime.
#[derive(Debug, Clone, Serialize)]
pub struct LateDoc {
    /// Start.
    pub t_min: f64,
    /// End.
    pub t_max: f64,
    /// Samples.
    pub points: usize,
    /// p of T ∝ t^(−p).
    pub temperature_exponent: Estimate,
    /// What it is not.
    pub note: &'static str,
}

/// The theory the fit is compared with (on the homogeneous window only).
#[derive(Debug, Clone, Serialize)]
pub struct MdTheoryDoc {
    /// Enskog A with the van Noije–Ernst a2.
    pub haff_a_enskog: Option<f64>,
    /// nχσ^{d−1} (A/Â).
    pub rate_prefactor: Option<f64>,
    /// The formulas.
    pub note: &'static str,
    /// (ζ/ω)·(ω/√T)_MD.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub haff_a_md_collision_frequency: Option<f64>,
    /// (ω/√T)_MD on the window.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub omega_over_sqrt_t_md: Option<f64>,
    /// What the chaos value is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chaos_note: Option<&'static str>,
    /// Why there is no comparison.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub comparison: Option<&'static str>,
    /// A against Enskog.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deviation_enskog: Option<Option<DeviationDoc>>,
    /// A against (ζ/ω)·(ω/√T)_MD.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deviation_md_collision_frequency: Option<DeviationDoc>,
    /// The two factors of A_MD/A_Enskog.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub factors: Option<FactorsDoc>,
    /// L_c = 2π/k⊥ of the shear mode (the periodic box, r < 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shear_critical_length: Option<f64>,
    /// The box side over L_c.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub box_over_critical_length: Option<f64>,
    /// Where L_c comes from.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub critical_length_note: Option<&'static str>,
    /// The measured causes of A_MD/A_Enskog on the window (the periodic
    /// box, r < 1: the factors with the measured a2, the colliding pairs'
    /// ⟨v1·v2⟩, the flow-mode energy f, the cause in words).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub causes: Option<WindowCauses>,
}

/// The two factors of A_MD/A_Enskog (both with the van Noije–Ernst a2):
/// the collision frequency ω_MD/ω_E, ω_E/√T = c_d nχσ^{d−1}(1 − a2/16)
/// (docs/CONVENTIONS.md, `theory::omega0`), and the loss per collision
/// A_MD/((ζ/ω)_E ω_MD); their product is A_MD/A_E exactly.
#[derive(Debug, Clone, Serialize)]
pub struct FactorsDoc {
    /// ω_MD/ω_E − 1.
    pub collision_frequency: f64,
    /// A_MD/((ζ/ω)_E ω_MD) − 1.
    pub loss_per_collision: f64,
    /// Its standard error.
    pub loss_per_collision_stderr: f64,
    /// (product of the factors)/(A_MD/A_E) − 1 (0 up to rounding).
    pub product_check: f64,
    /// The definitions.
    pub note: &'static str,
}

/// The factors of `total` (A_MD) against `enskog_a`, `chaos` = (ζ/ω)_E ω_MD.
fn factors(
    inp: &FitInputs<'_>,
    g: &GasProperties,
    r: &MdHaff,
    total: Estimate,
    enskog_a: f64,
    chaos: f64,
) -> FactorsDoc {
    let a2 = granular_kinetics::theory::a2_hcs_vne(inp.dim, inp.restitution);
    let omega_e = granular_kinetics::theory::omega0(g, 1.0) * (1.0 - a2 / 16.0);
    let freq = r.omega_over_sqrt_t / omega_e;
    let loss = total.value / chaos;
    FactorsDoc {
        collision_frequency: freq - 1.0,
        loss_per_collision: loss - 1.0,
        loss_per_collision_stderr: total.stderr / chaos,
        product_check: freq * loss / (total.value / enskog_a) - 1.0,
        note: "A_MD/A_E = (ω_MD/ω_E)·(A_MD/((ζ/ω)_E ω_MD)), ω_E/√T = c_d nχσ^(d−1)(1 − a2/16), a2 van Noije–Ernst; the causes (the measured a2, the pre-collision correlations of the colliding pairs, the energy in long-wavelength flow modes) are measured by `granular md-cooling`",
    }
}

/// A deviation from a reference.
#[derive(Debug, Clone, Serialize)]
pub struct DeviationDoc {
    /// value/reference − 1.
    pub relative: f64,
    /// In standard errors.
    pub sigmas: f64,
}

fn deviation(a: Estimate, reference: f64) -> DeviationDoc {
    DeviationDoc {
        relative: a.value / reference - 1.0,
        sigmas: (a.value - reference) / a.stderr,
    }
}

/// The collision concentration.
#[derive(Debug, Clone, Serialize)]
pub struct ConcentrationDoc {
    /// The fraction of most-colliding particles.
    pub top_fraction: f64,
    /// Their share of the collisions in the window.
    pub share: f64,
    /// The window in collisions per particle.
    pub window_collisions_per_particle: f64,
}

/// The collapse detector.
#[derive(Debug, Clone, Serialize)]
pub struct CollapseDoc {
    /// True if a collapse was detected.
    pub detected: bool,
    /// What was detected.
    pub message: Option<String>,
    /// When.
    pub time: Option<f64>,
}

/// A shell of the radial profile.
#[derive(Debug, Clone, Serialize)]
pub struct ProfileDoc {
    /// Inner radius.
    pub r_inner: f64,
    /// Outer radius.
    pub r_outer: f64,
    /// Number density.
    pub density: f64,
    /// Packing fraction.
    pub packing_fraction: f64,
    /// Temperature.
    pub temperature: f64,
}

/// The pressure of the second half.
#[derive(Debug, Clone, Serialize)]
pub struct PressureDoc {
    /// From.
    pub t_from: f64,
    /// To.
    pub t_to: f64,
    /// ω per particle.
    pub collision_frequency: f64,
    /// The virial pressure.
    pub pressure: f64,
    /// P/(nT).
    pub compressibility: f64,
    /// The wall pressure.
    pub wall_pressure: f64,
}

/// The `timing` block.
#[derive(Debug, Clone, Serialize)]
pub struct TimingDoc {
    /// Wall-clock seconds (all segments).
    pub wall_seconds: f64,
    /// Collisions per second.
    pub collisions_per_second: f64,
}

/// The `parameters` block of `spec` with configuration `cfg`.
pub fn parameters<const D: usize>(spec: &MdSpec, cfg: &MdConfig<D>) -> MdParameters {
    let (container, size) = match cfg.container {
        Container::PeriodicBox { side } => ("box", ContainerSize::Box { box_side: side }),
        Container::Sphere { radius } => (
            "circle",
            ContainerSize::Circle {
                container_radius: radius,
            },
        ),
    };
    MdParameters {
        dim: D,
        container,
        container_size: size,
        wall: match cfg.wall {
            Wall::Elastic => "elastic",
            Wall::Thermal { .. } => "thermal",
        },
        wall_temperature: match cfg.wall {
            Wall::Thermal { temperature } => Some(temperature),
            _ => None,
        },
        particles: cfg.particles,
        packing_fraction: cfg.container.packing_fraction(cfg.particles, cfg.radius),
        radius: cfg.radius,
        mass: 1.0,
        restitution: spec.restitution,
        tc: cfg.tc,
        init: spec.init,
        temperature: match spec.init {
            MdInit::Maxwell => Some(spec.temperature),
            _ => None,
        },
        t_end: spec.t_end,
        collisions: spec.collisions,
        samples: spec.sample_count(),
        fit_transient: spec.fit_transient,
        departure_threshold: spec.departure_threshold,
        seed: spec.seed,
        snapshot_window: spec.snapshot_window,
        top_fraction: spec.top_fraction,
        profile_bins: spec.profile_bins,
        collapse_threshold: cfg.collapse_threshold,
    }
}

/// The `fit` block of the analysis `res` of the run with inputs `inp`.
pub fn fit(inp: &FitInputs<'_>, res: &Result<MdHaff, String>) -> FitDoc {
    let note = "Enskog A = √π(1−r²)nχσ(1+3a2/16) (d = 2), (4√π/3)(1−r²)nχσ²(1+3a2/16) (d = 3), a2 van Noije–Ernst; n, χ of the mean packing fraction; compared with the homogeneous window only";
    let mut theory = MdTheoryDoc {
        haff_a_enskog: inp.enskog_a,
        rate_prefactor: inp.gas.map(|g| g.rate_prefactor()),
        note,
        haff_a_md_collision_frequency: None,
        omega_over_sqrt_t_md: None,
        chaos_note: None,
        comparison: None,
        deviation_enskog: None,
        deviation_md_collision_frequency: None,
        factors: None,
        shear_critical_length: None,
        box_over_critical_length: None,
        critical_length_note: None,
        causes: None,
    };
    if let (Some(g), Some(side)) = (inp.gas, inp.box_side) {
        if inp.restitution < 1.0 {
            let a2 = granular_kinetics::theory::a2_hcs_vne(inp.dim, inp.restitution);
            let lc = granular_kinetics::theory::shear_critical_length(&g, inp.restitution, a2);
            theory.shear_critical_length = Some(lc);
            theory.box_over_critical_length = Some(side / lc);
            theory.critical_length_note = Some("L_c = 2π/k⊥ of the shear mode from the linear stability of the homogeneous cooling state (granular_kinetics::theory::shear_critical_length: Brey–Dufty–Kim–Santos transport, van Noije–Ernst a2, kinetic viscosity only); a box larger than L_c holds growing shear modes");
        }
    }
    let r = match res {
        Ok(r) => r,
        Err(e) => {
            return FitDoc::None {
                haff_a: None,
                regime: None,
                error: e.clone(),
                theory: Box::new(theory),
            }
        }
    };
    let h = &r.homogeneous;
    let f = &h.fit;
    let total = h.a_total();
    let chaos = r.chaos_a(inp.dim, inp.restitution);
    theory.haff_a_md_collision_frequency = Some(chaos);
    theory.omega_over_sqrt_t_md = Some(r.omega_over_sqrt_t);
    theory.chaos_note = Some("(ζ/ω)·(ω/√T)_MD: first-Sonine ζ/ω with the van Noije–Ernst a2 times the MD's own collision frequency on the window (molecular chaos without the Enskog χ)");
    if h.window_limited {
        theory.comparison = Some("none: the gas departs within the first samples after the transient, so the window is not a homogeneous state");
    } else {
        theory.deviation_enskog = Some(inp.enskog_a.map(|a| deviation(total, a)));
        theory.deviation_md_collision_frequency = Some(deviation(total, chaos));
        if let (Some(g), Some(a)) = (inp.gas, inp.enskog_a) {
            theory.factors = Some(factors(inp, &g, r, total, a, chaos));
        }
        if let (Some(p), Some(side)) = (inp.probe, inp.box_side) {
            // the snapshots of the window; none on an error (a bad snapshot)
            theory.causes = window_causes(
                inp.dim,
                inp.particles,
                side,
                inp.sigma,
                inp.restitution,
                total,
                r.omega_over_sqrt_t,
                &p.between(r.window_collisions.0, r.window_collisions.1),
            )
            .ok()
            .flatten();
        }
    }
    FitDoc::Fit(Box::new(FitFound {
        regime: h.regime.as_str(),
        departure_time: h.departure_time,
        departure_collisions_per_particle: r.departure_collisions,
        criterion: CriterionDoc {
            kind: "haff-deviation",
            threshold: h.threshold,
            transient_collisions_per_particle: inp.options.transient,
            min_points: inp.options.min_points,
            description: h.criterion(),
        },
        window_limited: h.window_limited,
        haff_a: f.a,
        haff_a_total: total,
        window_systematic: h.window_systematic,
        t0: f.t0,
        haff_a_reduced: inp.gas.map(|g| {
            Estimate::new(
                f.a.value / g.rate_prefactor(),
                total.stderr / g.rate_prefactor(),
            )
        }),
        t_min: f.t_min,
        t_max: f.t_max,
        collisions_per_particle_min: r.window_collisions.0,
        collisions_per_particle_max: r.window_collisions.1,
        points: f.points,
        error_kind: f.error_kind,
        noise_rms: h.noise_rms,
        late_fit: r.late.as_ref().map(|l| LateDoc {
            t_min: l.t_min,
            t_max: l.t_max,
            points: l.points,
            temperature_exponent: l.exponent,
            note: "T ∝ t^(−p) after the departure: not the homogeneous cooling state, not compared with kinetic theory (Haff: p = 2)",
        }),
        theory,
    }))
}

/// The document of `run` so far (`outcome`: how it ended).
pub fn document<const D: usize>(run: &MdRun<D>, outcome: &RunOutcome) -> MdDocument {
    let (spec, cfg, sim, n) = (run.spec(), run.config(), run.sim(), run.spec().particles);
    // Haff fit on the homogeneous window only, compared with kinetic
    // theory there; the late regime is labelled as such
    let inp = FitInputs::of(run);
    let res = inp.analyse();
    let ((share, window_span), _) = run.concentration();
    let collapse = outcome.collapse.as_ref().map(|e| e.to_string());
    let wall_seconds = run.wall_seconds();
    MdDocument {
        command: "md",
        version: env!("CARGO_PKG_VERSION"),
        parameters: parameters(spec, cfg),
        collisions: sim.counters().collisions,
        events: sim.counters().events,
        time: sim.time(),
        collisions_per_particle: sim.collisions_per_particle(),
        temperature: sim.temperature(),
        counters: *sim.counters(),
        trace: run
            .trace()
            .samples
            .iter()
            .map(|s| TraceDoc {
                t: s.t,
                temperature: s.temperature,
                collisions_per_particle: s.collisions_per_particle,
            })
            .collect(),
        fit: fit(&inp, &res),
        collision_concentration: ConcentrationDoc {
            top_fraction: spec.top_fraction,
            share,
            window_collisions_per_particle: window_span,
        },
        collapse: CollapseDoc {
            detected: collapse.is_some(),
            message: collapse,
            time: outcome.collapse.as_ref().map(|_| sim.time()),
        },
        radial_profile: run
            .profile()
            .profile_tail(0.5)
            .iter()
            .map(|b| ProfileDoc {
                r_inner: b.r_inner,
                r_outer: b.r_outer,
                density: b.density,
                packing_fraction: b.packing_fraction,
                temperature: b.temperature,
            })
            .collect(),
        pressure: pressure_second_half(run.readings(), &cfg.container, n).map(|(t0, t1, p)| {
            PressureDoc {
                t_from: t0,
                t_to: t1,
                collision_frequency: p.collision_frequency,
                pressure: p.pressure,
                compressibility: p.compressibility,
                wall_pressure: p.wall_pressure,
            }
        }),
        capped: outcome.capped,
        partial: false,
        bytes_per_particle: sim.bytes_per_particle(),
        timing: TimingDoc {
            wall_seconds,
            collisions_per_second: sim.counters().collisions as f64 / wall_seconds,
        },
    }
}

/// The CSV table of the trace (columns
/// `t,temperature,collisions_per_particle,collisions,events`; numbers in
/// Rust's shortest form that reads back exactly).
pub fn csv(t: &TemperatureTrace) -> Result<String, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "t",
        "temperature",
        "collisions_per_particle",
        "collisions",
        "events",
    ])?;
    for s in &t.samples {
        w.write_record([
            s.t.to_string(),
            s.temperature.to_string(),
            s.collisions_per_particle.to_string(),
            s.collisions.to_string(),
            s.events.to_string(),
        ])?;
    }
    let bytes = w.into_inner().map_err(|e| e.into_error())?;
    Ok(String::from_utf8(bytes).expect("CSV of numbers is UTF-8"))
}
