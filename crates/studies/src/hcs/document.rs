//! The JSON document of a steady-state run (`granular tail --json`,
//! Python's `estimate`; the guide's reference/tail.md describes it)
//! and its CSV table. The schema is these types: every field is written in
//! the order declared, non-finite numbers as `null`.

use super::spec::{LevelsInput, PartnerInput};
use super::{HcsDrive, HcsResult, HcsRun, HcsStudy, Model};
use crate::deep::{DeepTail, LevelChoice, PartnerChoice};
use granular_dsmc::{Clock, TracerCounters};
use granular_similarity::sonine::SonineMethod;
use granular_similarity::tail::{Checks, Chi2Test, Extrapolation, TailForm};
use granular_similarity::Estimate;
use serde::Serialize;

/// The document of a completed (or interrupted, `partial`) run.
#[derive(Debug, Clone, Serialize)]
pub struct TailDocument {
    /// `"tail"`.
    pub command: &'static str,
    /// The program version.
    pub version: &'static str,
    /// Every input, seed included (enough to rerun).
    pub parameters: TailParameters,
    /// True for the partial results of an interrupted run.
    pub partial: bool,
    /// What was sampled.
    pub samples: SamplesDoc,
    /// Sonine a2 (block jackknife; Maxwell model: the robust Hill-tail
    /// estimator).
    pub a2: Estimate,
    /// Sonine a3.
    pub a3: Estimate,
    /// The plain-moment a2.
    pub a2_moments: Estimate,
    /// How a2 and a3 were estimated.
    pub sonine_method: SonineDoc,
    /// Haff's A = ζ/√T (hard spheres).
    pub haff_a: Estimate,
    /// Â = A/(nχσ^{d−1}).
    pub haff_a_reduced: Estimate,
    /// ζ/ω.
    pub zeta_over_omega: Estimate,
    /// The collision frequency per √T.
    pub omega_over_sqrt_t: Estimate,
    /// The temperature (held, or the white-noise steady state).
    pub temperature: Estimate,
    /// White noise: ζT from the dissipated energy.
    pub zeta_t: Estimate,
    /// White noise: the injected energy rate.
    pub injection: Estimate,
    /// The tail fit and the asymptote.
    pub tail: TailDoc,
    /// The smallest φ resolved to 10 %.
    pub depth: DepthDoc,
    /// Local slopes −d ln f̃/d√z.
    pub local_slope: Vec<LocalSlopeDoc>,
    /// φ(z) of the direct sampling, the non-empty bins.
    pub phi: Vec<PhiRowDoc>,
    /// The deep sampler's estimate.
    pub deep: Option<DeepDoc>,
    /// Theory values for comparison.
    pub theory: TheoryDoc,
    /// Wall-clock time and rates (the only wall-clock-dependent block).
    pub timing: TimingDoc,
}

/// The `parameters` block.
#[derive(Debug, Clone, Serialize)]
pub struct TailParameters {
    /// Spatial dimension.
    pub dim: usize,
    /// Restitution coefficient.
    pub restitution: f64,
    /// Collision model.
    pub model: Model,
    /// `"none"` or `"white-noise"`.
    pub drive: &'static str,
    /// The white-noise strength ξ0² used (null for the scaled HCS).
    pub xi0_squared: f64,
    /// White noise: the kick interval.
    pub kick_interval: Option<f64>,
    /// Particles per replica.
    pub particles: usize,
    /// Replicas.
    pub replicas: usize,
    /// Sampled collisions per particle per replica.
    pub collisions: f64,
    /// Warm-up collisions per particle.
    pub warmup: f64,
    /// Collisions per particle between snapshots.
    pub snapshot_interval: f64,
    /// Batch-means blocks per replica.
    pub blocks_per_replica: usize,
    /// Lower end of the tail-fit window (None: automatic).
    pub z_min: Option<f64>,
    /// Upper end of the tail-fit window (None: automatic).
    pub z_max: Option<f64>,
    /// Packing fraction η.
    pub packing_fraction: f64,
    /// Number density n.
    pub density: f64,
    /// Diameter σ.
    pub diameter: f64,
    /// Mass m.
    pub mass: f64,
    /// Enskog χ.
    pub chi: f64,
    /// T0.
    pub temperature: f64,
    /// The histogram bins.
    pub bins: BinsDoc,
    /// Engine clock.
    pub clock: Clock,
    /// The deep sampler's inputs.
    pub deep: Option<DeepParameters>,
    /// Random seed.
    pub seed: u64,
}

/// The histogram bins.
#[derive(Debug, Clone, Serialize)]
pub struct BinsDoc {
    /// Bin width in √z.
    pub sqrt_z_width: f64,
    /// Where the bins turn logarithmic.
    pub z_log: f64,
    /// Logarithmic bins per decade.
    pub bins_per_decade: f64,
}

/// The deep sampler's inputs.
#[derive(Debug, Clone, Serialize)]
pub struct DeepParameters {
    /// Target depth.
    pub depth: f64,
    /// Root tracers per replica.
    pub tracers: usize,
    /// `"auto"`, `"none"` or the levels.
    pub levels: LevelsInput,
    /// Weight ratio between levels.
    pub split: f64,
    /// `"auto"`, `"off"` or z_p.
    pub partner_z: PartnerInput,
    /// Collisions per particle of a pilot stage.
    pub pilot: f64,
    /// The deep warm-up (None: automatic).
    pub warmup: Option<f64>,
    /// The population cap factor.
    pub max_population: f64,
}

/// The `samples` block.
#[derive(Debug, Clone, Serialize)]
pub struct SamplesDoc {
    /// Accepted collisions during sampling, all replicas.
    pub collisions: u64,
    /// Sampled collisions per particle, summed over replicas.
    pub collisions_per_particle: f64,
    /// Snapshots, all replicas.
    pub snapshots: u64,
    /// Values of z in the histogram.
    pub z_values: u64,
    /// Batch-means blocks.
    pub blocks: usize,
    /// Candidate pairs during sampling.
    pub candidates: u64,
}

/// How a2 and a3 were estimated.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum SonineDoc {
    /// Plain moments.
    Moments,
    /// Moments with a Hill-estimated power-law tail beyond `z_cut`.
    HillTail {
        /// Where the tail model starts.
        z_cut: f64,
    },
}

/// The tail fit (or why there is none) and the asymptote.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum TailDoc {
    /// A fit.
    Fit {
        /// `"exponential"` or `"power-law"`.
        kind: String,
        /// Window start.
        z_min: f64,
        /// Window end.
        z_max: f64,
        /// Bins fitted.
        points: usize,
        /// χ²/dof.
        chi2_per_dof: f64,
        /// c0.
        intercept: Estimate,
        /// β (hard spheres) of the window fit: a local value of the still
        /// curved approach with its statistical error only — the result to
        /// quote is `asymptote`, with its total error.
        slope: Estimate,
        /// a (Maxwell model) of the window fit (local, statistical error
        /// only; quote `asymptote`).
        exponent: Estimate,
        /// β' (white noise) of the window fit (local, statistical error only).
        slope_3_2: Estimate,
        /// The asymptote.
        asymptote: AsymptoteDoc,
    },
    /// No fit.
    NoFit {
        /// Null.
        kind: Option<String>,
        /// Null.
        z_min: Option<f64>,
        /// Null.
        z_max: Option<f64>,
        /// Null values.
        slope: Estimate,
        /// Null values.
        exponent: Estimate,
        /// Why there is no fit.
        error: Option<String>,
        /// The asymptote.
        asymptote: AsymptoteDoc,
    },
}

/// The tail quantity with its total error (`tail.asymptote`): the value
/// with its errors and verdict, the checks, the extrapolations, every
/// window, and the comparison with theory — in σ of the total error
/// (combined with the theory's own error, μ2's) where the theory is exact
/// (the hard-sphere HCS's dβ1/μ2 given μ2, the Maxwell model's exponent),
/// in relative terms where it is approximate (white noise).
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum AsymptoteDoc {
    /// The asymptote.
    Found(Box<AsymptoteFound>),
    /// Why there is none.
    Missing {
        /// The reason.
        error: Option<String>,
    },
}

/// An asymptote.
#[derive(Debug, Clone, Serialize)]
pub struct AsymptoteFound {
    /// The tail form.
    pub form: TailForm,
    /// `"a"`, `"beta_prime"` or `"beta"`.
    pub quantity: &'static str,
    /// The value.
    pub value: f64,
    /// Statistical error.
    pub stat_err: f64,
    /// Systematic error.
    pub sys_err: f64,
    /// Total error.
    pub total_err: f64,
    /// The verdict.
    pub converged: bool,
    /// One line: what was extrapolated from where.
    pub summary: String,
    /// The checks behind the verdict.
    pub checks: Checks,
    /// Decades of φ per window.
    pub decades_per_window: f64,
    /// The turning point of the local slope in c.
    pub turning_point_c: Option<f64>,
    /// Windows beyond the turning point.
    pub approach_windows: usize,
    /// The extrapolation.
    pub extrapolation: Option<ExtrapolationDoc>,
    /// The next order.
    pub second_order: Option<ExtrapolationDoc>,
    /// Over the reduced range.
    pub reduced_range: Option<ExtrapolationDoc>,
    /// From the turning point on.
    pub turning_fit: Option<ExtrapolationDoc>,
    /// Hard spheres: κ measured and its theory.
    pub prefactor_exponent: Option<PrefactorDoc>,
    /// The comparison with theory.
    pub theory: Option<ComparisonDoc>,
    /// Every window.
    pub windows: Vec<WindowDoc>,
}

/// An extrapolation of the windows' values.
#[derive(Debug, Clone, Serialize)]
pub struct ExtrapolationDoc {
    /// Order in the tail variable.
    pub order: usize,
    /// Windows used.
    pub windows: usize,
    /// The extrapolated value.
    pub value: Estimate,
    /// First-order coefficient.
    pub b1: Estimate,
    /// Second-order coefficient.
    pub b2: Option<Estimate>,
    /// χ².
    pub chi2: f64,
    /// Degrees of freedom.
    pub dof: usize,
    /// p-value.
    pub p_value: f64,
    /// Range in c.
    pub c_min: f64,
    /// Range in c.
    pub c_max: f64,
}

/// The measured prefactor exponent κ and its leading-order theory.
#[derive(Debug, Clone, Serialize)]
pub struct PrefactorDoc {
    /// κ = −b1.
    pub measured: Estimate,
    /// Leading-order theory.
    pub theory: f64,
}

/// The comparison of the asymptote with theory.
#[derive(Debug, Clone, Serialize)]
pub struct ComparisonDoc {
    /// The theory's value.
    pub value: f64,
    /// Its error.
    pub stderr: f64,
    /// True where the theory is exact.
    pub exact: bool,
    /// Deviation in total errors.
    pub sigmas: f64,
    /// Relative deviation.
    pub relative: f64,
}

/// One window of the asymptote.
#[derive(Debug, Clone, Serialize)]
pub struct WindowDoc {
    /// Start.
    pub z_min: f64,
    /// End.
    pub z_max: f64,
    /// Bins.
    pub points: usize,
    /// The window's value.
    pub value: f64,
    /// Its error.
    pub stderr: f64,
    /// Its mean 1/c (or 1/c²).
    pub inv_c: f64,
    /// χ²/dof.
    pub chi2_per_dof: f64,
}

/// The smallest φ resolved to 10 %.
#[derive(Debug, Clone, Serialize)]
pub struct DepthDoc {
    /// 0.1.
    pub max_rel_error: f64,
    /// Its z.
    pub z: Option<f64>,
    /// φ there.
    pub phi: Option<f64>,
}

/// A local slope.
#[derive(Debug, Clone, Serialize)]
pub struct LocalSlopeDoc {
    /// z.
    pub z: f64,
    /// −d ln f̃/d√z.
    pub slope: f64,
    /// Its error.
    pub stderr: f64,
}

/// A bin of φ.
#[derive(Debug, Clone, Serialize)]
pub struct PhiRowDoc {
    /// Mean z in the bin.
    pub z: f64,
    /// φ.
    pub phi: f64,
    /// Its batch-means error.
    pub stderr: f64,
    /// Lower edge.
    pub z_lo: f64,
    /// Upper edge.
    pub z_hi: f64,
    /// Samples.
    pub count: u64,
    /// f̃.
    pub reduced: f64,
    /// φ_M.
    pub maxwell: f64,
    /// φ/φ_M.
    pub ratio_to_maxwell: f64,
    /// Its error.
    pub ratio_stderr: f64,
}

/// A bin of the deep φ.
#[derive(Debug, Clone, Serialize)]
pub struct DeepPhiRowDoc {
    /// Mean z.
    pub z: f64,
    /// φ.
    pub phi: f64,
    /// Its error.
    pub stderr: f64,
    /// Lower edge.
    pub z_lo: f64,
    /// Upper edge.
    pub z_hi: f64,
    /// Samples.
    pub count: u64,
    /// f̃.
    pub reduced: f64,
}

/// The deep sampler's estimate.
#[derive(Debug, Clone, Serialize)]
pub struct DeepDoc {
    /// φ, the non-empty bins.
    pub phi: Vec<DeepPhiRowDoc>,
    /// The smallest φ resolved to 10 %.
    pub min_resolved_phi: Option<f64>,
    /// Its z.
    pub z_at_min_resolved_phi: Option<f64>,
    /// The largest z resolved.
    pub z_max_resolved: f64,
    /// The population.
    pub tracers: TracersDoc,
    /// The splitting levels.
    pub levels: LevelsDoc,
    /// The partner threshold.
    pub partner_z: Option<f64>,
    /// The tracer warm-up.
    pub warmup: f64,
    /// The verdict of the stationarity test.
    pub stationary: bool,
    /// The stationarity test.
    pub stationarity: StationarityDoc,
    /// Deep against direct φ.
    pub overlap: Option<Chi2Doc>,
    /// Largest share of one replica in the deepest decade.
    pub max_replica_share: f64,
    /// True if the deep blocks are short.
    pub short_blocks: bool,
}

/// The tracer population.
#[derive(Debug, Clone, Serialize)]
pub struct TracersDoc {
    /// Roots per replica.
    pub roots: usize,
    /// Replicas.
    pub replicas: usize,
    /// Mean population per replica.
    pub mean_population: f64,
    /// Largest population.
    pub max_population: u64,
    /// The cap.
    pub cap: usize,
    /// The samplers' counters.
    pub counters: TracerCounters,
}

/// The splitting levels.
#[derive(Debug, Clone, Serialize)]
pub struct LevelsDoc {
    /// The levels z.
    pub z: Vec<f64>,
    /// Their weight targets.
    pub targets: Vec<f64>,
}

/// The stationarity test.
#[derive(Debug, Clone, Serialize)]
pub struct StationarityDoc {
    /// First against second half.
    pub test: Option<Chi2Doc>,
    /// Over z ≥ this.
    pub z_from: f64,
}

/// A χ² test.
#[derive(Debug, Clone, Serialize)]
pub struct Chi2Doc {
    /// χ².
    pub chi2: f64,
    /// Degrees of freedom.
    pub dof: usize,
    /// p-value.
    pub p_value: f64,
}

impl From<&Chi2Test> for Chi2Doc {
    fn from(t: &Chi2Test) -> Self {
        Self {
            chi2: t.chi2,
            dof: t.dof,
            p_value: t.p_value,
        }
    }
}

/// The `theory` block.
#[derive(Debug, Clone, Serialize)]
pub struct TheoryDoc {
    /// van Noije–Ernst a2.
    pub a2_vne: f64,
    /// The alternative linearisation.
    pub a2_alt: f64,
    /// The best theory a2.
    pub a2: f64,
    /// a3 of the (a2, a3) Sonine solution.
    pub a3: f64,
    /// A with the measured a2, a3.
    pub haff_a: f64,
    /// A with the van Noije–Ernst a2.
    pub haff_a_vne: f64,
    /// ζ/ω.
    pub zeta_over_omega: f64,
    /// β (or β') with the measured μ2.
    pub tail_slope: f64,
    /// The same, first order.
    pub tail_slope_first_order: f64,
    /// The Maxwell model's exact exponent.
    pub tail_exponent: f64,
    /// White noise: the steady temperature.
    pub temperature: f64,
    /// μ2 from the measured A.
    pub mu2_measured: Estimate,
}

/// The `timing` block.
#[derive(Debug, Clone, Serialize)]
pub struct TimingDoc {
    /// Wall-clock seconds.
    pub wall_seconds: f64,
    /// Collisions per second.
    pub collisions_per_second: f64,
    /// Values of z per second into the histograms.
    pub z_values_per_second: f64,
    /// CPU seconds in the histograms.
    pub histogram_cpu_seconds: f64,
    /// Values per CPU second of sampling.
    pub histogram_samples_per_cpu_second: f64,
    /// Deep runs: tracer candidates per second.
    pub tracer_candidates_per_second: Option<f64>,
}

/// The document of a run interrupted before its results can be analysed
/// (in the warm-up: no snapshots yet): the parameters, how far it got, and
/// why there is nothing else.
#[derive(Debug, Clone, Serialize)]
pub struct EarlyDocument {
    /// `"tail"`.
    pub command: &'static str,
    /// The program version.
    pub version: &'static str,
    /// Every input.
    pub parameters: TailParameters,
    /// True.
    pub partial: bool,
    /// How far it got.
    pub progress: ProgressDoc,
    /// Null: no samples yet.
    pub samples: Option<SamplesDoc>,
    /// Why there are no results.
    pub error: String,
    /// Wall-clock time.
    pub timing: EarlyTimingDoc,
}

/// How far an interrupted run got.
#[derive(Debug, Clone, Serialize)]
pub struct ProgressDoc {
    /// Fraction of the work done.
    pub fraction_done: f64,
    /// True in the bulk warm-up.
    pub in_warmup: bool,
}

/// Wall-clock time of an early document.
#[derive(Debug, Clone, Serialize)]
pub struct EarlyTimingDoc {
    /// Wall-clock seconds.
    pub wall_seconds: f64,
}

/// The `parameters` block of a study: every input, seed included.
pub fn parameters(s: &HcsStudy) -> TailParameters {
    let (drive, kick) = match s.drive {
        HcsDrive::Scaled => ("none", None),
        HcsDrive::WhiteNoise { kick_interval, .. } => ("white-noise", Some(kick_interval)),
    };
    TailParameters {
        dim: s.gas.dim(),
        restitution: s.restitution,
        model: s.model,
        drive,
        xi0_squared: s.xi0_sq(),
        kick_interval: kick,
        particles: s.particles,
        replicas: s.replicas,
        collisions: s.collisions,
        warmup: s.warmup,
        snapshot_interval: s.snapshot_interval,
        blocks_per_replica: s.blocks_per_replica,
        z_min: s.z_min,
        z_max: s.z_max,
        packing_fraction: s.gas.packing_fraction(),
        density: s.gas.density(),
        diameter: s.gas.diameter(),
        mass: s.gas.mass(),
        chi: s.gas.chi(),
        temperature: s.temperature,
        bins: BinsDoc {
            sqrt_z_width: s.bins.sqrt_z_width(),
            z_log: s.bins.z_log(),
            bins_per_decade: s.bins.bins_per_decade(),
        },
        clock: s.clock,
        deep: s.deep.as_ref().map(|d| DeepParameters {
            depth: d.depth,
            tracers: d.tracers,
            levels: match &d.levels {
                LevelChoice::Auto => LevelsInput::Words("auto".into()),
                LevelChoice::None => LevelsInput::Words("none".into()),
                LevelChoice::Given(z) => LevelsInput::Given(z.clone()),
            },
            split: d.split,
            partner_z: match d.partner_z {
                PartnerChoice::Auto => PartnerInput::Words("auto".into()),
                PartnerChoice::Off => PartnerInput::Words("off".into()),
                PartnerChoice::At(z) => PartnerInput::At(z),
            },
            pilot: d.pilot,
            warmup: d.warmup,
            max_population: d.max_population,
        }),
        seed: s.seed,
    }
}

fn extrapolation(e: &Option<Extrapolation>) -> Option<ExtrapolationDoc> {
    e.as_ref().map(|f| ExtrapolationDoc {
        order: f.order,
        windows: f.windows,
        value: f.value,
        b1: f.b1,
        b2: f.b2,
        chi2: f.chi2,
        dof: f.dof,
        p_value: f.p_value,
        c_min: 1.0 / f.g_max,
        c_max: 1.0 / f.g_min,
    })
}

/// The asymptote of a result (`tail.asymptote` of the document).
pub fn asymptote(r: &HcsResult) -> AsymptoteDoc {
    let Some(a) = &r.asymptote else {
        return AsymptoteDoc::Missing {
            error: r.asymptote_error.clone(),
        };
    };
    let n = a.number;
    let t = &r.theory;
    let (name, symbol, theory, theory_err, exact) = match a.form {
        TailForm::PowerLaw => ("a", "a", t.tail_exponent, 0.0, true),
        TailForm::Stretched => ("beta_prime", "β'", t.tail_slope, t.tail_slope_stderr, false),
        TailForm::Exponential => ("beta", "β", t.tail_slope, t.tail_slope_stderr, true),
    };
    let comparison = theory.is_finite().then(|| {
        let e = if theory_err.is_finite() {
            theory_err
        } else {
            0.0
        };
        ComparisonDoc {
            value: theory,
            stderr: e,
            exact,
            sigmas: (n.value - theory) / n.total_err().hypot(e),
            relative: n.value / theory - 1.0,
        }
    });
    AsymptoteDoc::Found(Box::new(AsymptoteFound {
        form: a.form,
        quantity: name,
        value: n.value,
        stat_err: n.stat_err,
        sys_err: n.sys_err,
        total_err: n.total_err(),
        converged: n.converged,
        summary: a.describe(symbol),
        checks: a.checks,
        decades_per_window: a.decades,
        turning_point_c: a.turning_point,
        approach_windows: a.approach_windows,
        extrapolation: extrapolation(&a.first),
        second_order: extrapolation(&a.second),
        reduced_range: extrapolation(&a.reduced),
        turning_fit: extrapolation(&a.wide),
        prefactor_exponent: (a.form == TailForm::Exponential
            && r.tail_prefactor_exponent.value.is_finite())
        .then_some(PrefactorDoc {
            measured: r.tail_prefactor_exponent,
            theory: t.tail_prefactor_exponent,
        }),
        theory: comparison,
        windows: a
            .windows
            .iter()
            .map(|w| WindowDoc {
                z_min: w.fit.z_min,
                z_max: w.fit.z_max,
                points: w.fit.points,
                value: w.fit.value.value,
                stderr: w.fit.value.stderr,
                inv_c: w.g1,
                chi2_per_dof: w.fit.chi2_per_dof,
            })
            .collect(),
    }))
}

/// The `deep` block.
fn deep(d: &DeepTail) -> DeepDoc {
    DeepDoc {
        phi: d
            .phi
            .rows
            .iter()
            .filter(|p| p.count > 0)
            .map(|p| DeepPhiRowDoc {
                z: p.z,
                phi: p.phi,
                stderr: p.stderr,
                z_lo: p.z_lo,
                z_hi: p.z_hi,
                count: p.count,
                reduced: p.reduced,
            })
            .collect(),
        min_resolved_phi: d.depth.map(|x| x.1),
        z_at_min_resolved_phi: d.depth.map(|x| x.0),
        z_max_resolved: d.z_max_resolved,
        tracers: TracersDoc {
            roots: d.tracers.roots,
            replicas: d.tracers.replicas,
            mean_population: d.tracers.mean_population,
            max_population: d.tracers.max_population,
            cap: d.tracers.cap,
            counters: d.tracers.counters,
        },
        levels: LevelsDoc {
            z: d.levels.z().to_vec(),
            targets: d.levels.targets().to_vec(),
        },
        partner_z: d.partner_z,
        warmup: d.warmup,
        stationary: d.stationarity.stationary,
        stationarity: StationarityDoc {
            test: d.stationarity.test.as_ref().map(Chi2Doc::from),
            z_from: d.stationarity.z_from,
        },
        overlap: d.overlap.as_ref().map(Chi2Doc::from),
        max_replica_share: d.max_replica_share,
        short_blocks: d.short_blocks,
    }
}

/// The document of study `s` with result `r` after `wall` seconds.
pub fn document(s: &HcsStudy, r: &HcsResult, wall: f64) -> TailDocument {
    let nan = Estimate::new(f64::NAN, f64::NAN);
    let tail = match &r.tail {
        Some(t) => TailDoc::Fit {
            kind: t.kind.clone(),
            z_min: t.fit.z_min,
            z_max: t.fit.z_max,
            points: t.fit.points,
            chi2_per_dof: t.fit.chi2_per_dof,
            intercept: t.fit.intercept,
            slope: t.slope,
            exponent: t.exponent,
            slope_3_2: t.slope_3_2,
            asymptote: asymptote(r),
        },
        None => TailDoc::NoFit {
            kind: None,
            z_min: None,
            z_max: None,
            slope: nan,
            exponent: nan,
            error: r.tail_error.clone(),
            asymptote: asymptote(r),
        },
    };
    let t = &r.theory;
    TailDocument {
        command: "tail",
        version: env!("CARGO_PKG_VERSION"),
        parameters: parameters(s),
        partial: false,
        samples: SamplesDoc {
            collisions: r.samples.collisions,
            collisions_per_particle: r.samples.collisions_per_particle,
            snapshots: r.samples.snapshots,
            z_values: r.samples.samples,
            blocks: r.samples.blocks,
            candidates: r.samples.candidates,
        },
        a2: r.a2,
        a3: r.a3,
        a2_moments: r.a2_moments,
        sonine_method: match r.sonine.method {
            SonineMethod::Moments => SonineDoc::Moments,
            SonineMethod::HillTail { z_cut } => SonineDoc::HillTail { z_cut },
        },
        haff_a: r.haff_a,
        haff_a_reduced: r.haff_a_reduced,
        zeta_over_omega: r.zeta_over_omega,
        omega_over_sqrt_t: r.cooling.omega_over_sqrt_t,
        temperature: r.temperature,
        zeta_t: r.zeta_t,
        injection: r.injection,
        tail,
        depth: DepthDoc {
            max_rel_error: 0.1,
            z: r.depth.map(|d| d.0),
            phi: r.depth.map(|d| d.1),
        },
        local_slope: r
            .local_slopes
            .iter()
            .map(|l| LocalSlopeDoc {
                z: l.z,
                slope: l.slope.value,
                stderr: l.slope.stderr,
            })
            .collect(),
        phi: r
            .phi
            .rows
            .iter()
            .filter(|p| p.count > 0)
            .map(|p| PhiRowDoc {
                z: p.z,
                phi: p.phi,
                stderr: p.stderr,
                z_lo: p.z_lo,
                z_hi: p.z_hi,
                count: p.count,
                reduced: p.reduced,
                maxwell: p.maxwell,
                ratio_to_maxwell: p.ratio_to_maxwell,
                ratio_stderr: p.ratio_stderr,
            })
            .collect(),
        deep: r.deep.as_ref().map(deep),
        theory: TheoryDoc {
            a2_vne: t.a2_vne,
            a2_alt: t.a2_alt,
            a2: t.a2,
            a3: t.a3,
            haff_a: t.haff_a,
            haff_a_vne: t.haff_a_vne,
            zeta_over_omega: t.zeta_over_omega,
            tail_slope: t.tail_slope,
            tail_slope_first_order: t.tail_slope_first_order,
            tail_exponent: t.tail_exponent,
            temperature: t.temperature,
            mu2_measured: t.mu2_measured,
        },
        timing: TimingDoc {
            wall_seconds: wall,
            collisions_per_second: r.samples.collisions as f64 / wall,
            z_values_per_second: r.samples.samples as f64 / wall,
            histogram_cpu_seconds: r.sampling_seconds,
            histogram_samples_per_cpu_second: r.samples.samples as f64 / r.sampling_seconds,
            // deep runs: the tracer work of the same wall-clock time (the
            // bulk's collisions above are only part of it)
            tracer_candidates_per_second: r
                .deep
                .as_ref()
                .map(|d| d.tracers.counters.candidates as f64 / wall),
        },
    }
}

/// The document of a run interrupted before its results can be analysed
/// (`why`: the analysis's error).
pub fn early_document(run: &HcsRun, why: &str, wall: f64) -> EarlyDocument {
    EarlyDocument {
        command: "tail",
        version: env!("CARGO_PKG_VERSION"),
        parameters: parameters(run.study()),
        partial: true,
        progress: ProgressDoc {
            fraction_done: run.fraction_done(),
            in_warmup: run.in_warmup(),
        },
        samples: None,
        error: if run.in_warmup() {
            "interrupted in the warm-up: no snapshots of z yet".to_string()
        } else {
            why.to_string()
        },
        timing: EarlyTimingDoc { wall_seconds: wall },
    }
}

/// The CSV table of φ (the non-empty bins; columns
/// `z_lo,z_hi,z,count,phi,stderr,reduced,reduced_stderr,maxwell,ratio_to_maxwell,ratio_stderr`).
pub fn csv(r: &HcsResult) -> Result<String, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "z_lo",
        "z_hi",
        "z",
        "count",
        "phi",
        "stderr",
        "reduced",
        "reduced_stderr",
        "maxwell",
        "ratio_to_maxwell",
        "ratio_stderr",
    ])?;
    for p in r.phi.rows.iter().filter(|p| p.count > 0) {
        w.serialize((
            p.z_lo,
            p.z_hi,
            p.z,
            p.count,
            p.phi,
            p.stderr,
            p.reduced,
            p.reduced_stderr,
            p.maxwell,
            p.ratio_to_maxwell,
            p.ratio_stderr,
        ))?;
    }
    let bytes = w.into_inner().map_err(|e| e.into_error())?;
    Ok(String::from_utf8(bytes).expect("CSV of numbers is UTF-8"))
}
