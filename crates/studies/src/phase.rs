//! The granular phase diagram of Esipov & Pöschel (J. Stat. Phys. 1997,
//! Fig. 1), measured with the event-driven MD.
//!
//! The paper's sketch: a freely cooling gas of inelastic hard disks/spheres
//! is gas-like for 1 − r ≪ X⁻², condensed (clustering instability) for
//! X⁻² ≪ 1 − r ≪ X⁻¹, and collapses inelastically for 1 − r ≫ X⁻¹, with
//! the control parameter X = ρ L a^{d−1} (ρ the number density, L the system
//! size, a the particle radius: the number of particles in a tube of length
//! L and cross-section a^{d−1}), and with the observation time as a further
//! axis. This module runs one cooling system per (1 − r, X, replica) in a
//! periodic box at fixed packing fraction (L and N vary together), records
//! the order parameters of [`granular_md::order`] at the ends of the
//! observation windows (in collisions per particle), classifies each window
//! as [`Phase::Gas`], [`Phase::Cluster`] or [`Phase::Collapse`], and fits the
//! boundaries 1 − r = C·X^p by logistic regression in log–log space.
//!
//! # The classification (per run and window)
//! - **collapse**: the engine's collapse detector fired before the end of
//!   the window (without the TC model: the collision rate per particle, in
//!   units of √T/σ, exceeded 10⁶, McNamara & Young's inelastic collapse),
//!   or the collisions of the window's last 10 collisions per particle are
//!   concentrated on few particles — the top 5 % carry a share ≥
//!   [`Thresholds::concentration`], the signature of collapsing chains and
//!   clusters (the paper: 5 % of the particles take 96 % of the
//!   collisions). Chain statistics (cluster sizes, aspect ratios of the top
//!   5 %) are reported with every window.
//! - **cluster**: the gas is no longer homogeneous — the shear (K⊥) or the
//!   density (S, D) at the smallest wave numbers exceeds its threshold.
//! - **gas** otherwise.
//!
//! The homogeneity order parameter |T/T_Haff − 1| (the homogeneous-window
//! criterion of [`crate::md::haff`], shared with `granular md`) and the Haff
//! departure are reported with every window but not classified on (see
//! [`DEFAULT_THRESHOLDS`]).
//!
//! The default thresholds ([`Thresholds::default`]) are justified by
//! measurements documented at each field.

pub mod adaptive;
pub mod long_time;
pub mod report;
pub mod sweep;

use crate::md::haff::{haff_regime, MdHaffOptions};
use crate::StudyError;
use adaptive::{Adaptive, Line, Point};
use granular_kinetics::{ConstantRestitution, ParameterError};
use granular_md::observe::{self, ObservationKind};
use granular_md::order::{ChainStats, OrderObserver, OrderSample, OrderSettings};
use granular_md::{Container, InitialVelocities, MdConfig, MdError, Simulation};
use granular_similarity::stats::mean_stderr;
use granular_similarity::Estimate;
use serde::{Deserialize, Serialize};

/// The phase of a cooling system in an observation window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// Homogeneous gas (the homogeneous cooling state).
    Gas,
    /// Clustering instability: inhomogeneous, no collapse.
    Cluster,
    /// Inelastic collapse.
    Collapse,
}

impl Phase {
    /// "gas", "cluster" or "collapse".
    pub fn as_str(&self) -> &'static str {
        match self {
            Phase::Gas => "gas",
            Phase::Cluster => "cluster",
            Phase::Collapse => "collapse",
        }
    }
}

/// Classification thresholds (the measurements behind the defaults are
/// documented at [`DEFAULT_THRESHOLDS`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Thresholds {
    /// K⊥: mean shear-mode energy of the lowest modes over its value for
    /// uncorrelated velocities (1).
    pub transverse: f64,
    /// S: mean structure factor of the lowest modes (1 for Poisson positions).
    pub structure: f64,
    /// D: cell-occupancy index of dispersion (1 for Poisson positions); used
    /// only with ≥ [`MIN_DISPERSION_CELLS`] cells.
    pub dispersion: f64,
    /// Top-5 % share of the collisions of the last 10 collisions per particle.
    pub concentration: f64,
    /// ε of the Haff departure (|T/T_Haff − 1|), reported, not classified on.
    pub haff: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        DEFAULT_THRESHOLDS
    }
}

/// D is noisy with few cells (χ² with M − 1 degrees of freedom): it enters
/// the classification only with at least this many cells (N ≳ 256).
pub const MIN_DISPERSION_CELLS: usize = 16;

/// The default thresholds, each above what a homogeneous gas shows and below
/// what a clustered (collapsing) one shows. Measured (d = 2, η = 0.1,
/// periodic box, `phase_probe` example of this crate and the elastic
/// control column of `granular phase`; numbers in the guide's reference/phase.md):
///
/// - K⊥, S: elastic gases (N = 100 … 10⁴, windows 25–400 collisions per
///   particle) give K⊥ = 0.27 … 1.7 (mean 1) and S = 0.12 … 1.2 (mean 0.6,
///   the hard-disk compressibility); the mean of the 4 lowest modes of a
///   Gaussian field is Gamma(4)-distributed, so K⊥ > 6 has probability
///   10⁻⁷ for mean 1. Clustering systems reach K⊥ = 60 … 1700, S = 8 … 360.
/// - D: elastic 0.55 … 1.04 (N ≥ 1000: 0.65 ± 0.03); clusters 2 … 33.
/// - Collision concentration (top 5 % of the particles, last 10 collisions
///   per particle): 0.085 in an elastic gas (the Poisson value for 10
///   collisions per particle), 0.08 … 0.35 in clustering gases (r ≥ 0.5,
///   τ ≤ 100), 0.73 … 1.0 in dense, collapsing clusters (r ≤ 0.5): 0.5
///   separates them; the engine's collapse detector (rate > 10⁶ √T/σ) does
///   not fire at η = 0.1, because rounding ends each collapse sequence in a
///   rigid cluster (measured up to N = 20000, r = 0.3).
/// - Haff: ε = 0.05 — reported only: in small systems T performs a random
///   walk about Haff's law of width ≈ (1 − r²)√(τ/(2N)) (N = 100, r = 0.9,
///   a box half the critical size: 5 % at τ ≈ 20, 17–29 % at τ = 100–400),
///   so a departure does not discriminate clusters from noise there.
pub const DEFAULT_THRESHOLDS: Thresholds = Thresholds {
    transverse: 6.0,
    structure: 5.0,
    dispersion: 2.5,
    concentration: 0.5,
    haff: 0.05,
};

/// One cooling run of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// Dimension (2 or 3).
    pub dim: usize,
    /// Restitution r.
    pub restitution: f64,
    /// Particles N.
    pub particles: usize,
    /// Packing fraction η.
    pub packing_fraction: f64,
    /// Particle radius a (σ = 2a).
    pub radius: f64,
    /// TC time (0: off, collapse by the detector).
    pub tc: f64,
    /// Ends of the observation windows, in collisions per particle
    /// (ascending; the run ends at the last).
    pub windows: Vec<f64>,
    /// Samples of T per collision per particle (for the Haff analysis).
    pub samples_per_collision: f64,
    /// Seed.
    pub seed: u64,
}

/// The control parameter X = ρ L a^{d−1} of a periodic box of side L with
/// N particles of radius a.
pub fn control_parameter(dim: usize, particles: usize, side: f64, radius: f64) -> f64 {
    particles as f64 / side.powi(dim as i32) * side * radius.powi(dim as i32 - 1)
}

/// The number of particles whose box at packing fraction η has control
/// parameter ≈ X (d = 2: N = πX²/η; d = 3: N = (4π/3)² X³/η²), at least 8.
pub fn particles_for_control(dim: usize, control: f64, packing_fraction: f64) -> usize {
    (particle_number(dim, control, packing_fraction).round() as usize).max(8)
}

/// N of [`particles_for_control`] before rounding.
fn particle_number(dim: usize, control: f64, packing_fraction: f64) -> f64 {
    if dim == 2 {
        std::f64::consts::PI * control * control / packing_fraction
    } else {
        (4.0 * std::f64::consts::PI / 3.0).powi(2) * control.powi(3)
            / (packing_fraction * packing_fraction)
    }
}

/// Summary of the order parameters in one window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Order {
    /// |T/T_Haff − 1| at the end of the window (Haff's law fitted on the
    /// homogeneous window within it).
    #[serde(deserialize_with = "granular_similarity::estimate::f64_or_nan")]
    pub haff_deviation: f64,
    /// Collisions per particle at the Haff departure (None: none in the window).
    pub haff_departure: Option<f64>,
    /// Mean S over the lowest modes (stderr: spread over modes/√m).
    pub structure: Estimate,
    /// Mean K⊥ over the lowest modes.
    pub transverse: Estimate,
    /// Mean K∥ over the lowest modes.
    pub longitudinal: Estimate,
    /// Cell-occupancy dispersion D.
    pub dispersion: Estimate,
    /// Cells of the dispersion (g^d).
    pub dispersion_cells: usize,
    /// Top-5 % share of the collisions of the last `OrderSettings::window`
    /// collisions per particle.
    #[serde(deserialize_with = "granular_similarity::estimate::f64_or_nan")]
    pub concentration: f64,
    /// Chains of the top 5 %.
    pub chains: Option<ChainStats>,
}

/// One window of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WindowResult {
    /// End of the window (collisions per particle).
    pub window: f64,
    /// The phase.
    pub phase: Phase,
    /// The gas had stopped colliding before the end of the window (see
    /// [`RunResult::stalled_at`]); the order parameters are those of the
    /// stalled state.
    #[serde(default)]
    pub stalled: bool,
    /// The order parameters (at collapse, those of the collapsed state).
    pub order: Order,
}

/// The result of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// What was run.
    pub spec: RunSpec,
    /// Box side L.
    pub box_side: f64,
    /// X = ρ L a^{d−1}.
    pub control: f64,
    /// Pair collisions simulated.
    pub collisions: u64,
    /// Collisions per particle at the detected collapse (None: no collapse).
    pub collapse_at: Option<f64>,
    /// Collisions per particle when the gas stopped colliding (more than
    /// [`STALL_EVENTS_PER_COLLISION`] events per collision; None: never).
    pub stalled_at: Option<f64>,
    /// Per window.
    pub windows: Vec<WindowResult>,
}

fn estimate(v: &[f64]) -> Estimate {
    mean_stderr(v).unwrap_or(Estimate::new(
        v.first().copied().unwrap_or(f64::NAN),
        f64::NAN,
    ))
}

fn summarise(s: &OrderSample, haff_deviation: f64, haff_departure: Option<f64>) -> Order {
    let nan = Estimate::new(f64::NAN, f64::NAN);
    let (structure, transverse, longitudinal) = match &s.fourier {
        Some(f) => (
            estimate(&f.structure),
            estimate(&f.transverse),
            estimate(&f.longitudinal),
        ),
        None => (nan, nan, nan),
    };
    Order {
        haff_deviation,
        haff_departure,
        structure,
        transverse,
        longitudinal,
        dispersion: s
            .dispersion
            .map_or(nan, |d| Estimate::new(d.value, d.stderr)),
        dispersion_cells: s.dispersion.map_or(0, |d| d.cells),
        concentration: s.concentration,
        chains: s.chains.clone(),
    }
}

/// The phase of a window from its order parameters (module docs).
pub fn classify(order: &Order, collapsed: bool, th: &Thresholds) -> Phase {
    if collapsed || order.concentration >= th.concentration {
        return Phase::Collapse;
    }
    let above = |e: &Estimate, t: f64| e.value.is_finite() && e.value > t;
    let dispersion_counts = order.dispersion_cells >= MIN_DISPERSION_CELLS;
    if above(&order.transverse, th.transverse)
        || above(&order.structure, th.structure)
        || (dispersion_counts && above(&order.dispersion, th.dispersion))
    {
        Phase::Cluster
    } else {
        Phase::Gas
    }
}

/// The engine configuration of a run: its particles in the periodic box at
/// its packing fraction, a Maxwellian start at T = 1.
fn config<const D: usize>(spec: &RunSpec) -> Result<MdConfig<D>, StudyError> {
    let container =
        Container::<D>::box_for_packing(spec.particles, spec.radius, spec.packing_fraction)?;
    Ok(MdConfig::<D>::new(spec.particles, spec.radius, container)
        .with_tc(spec.tc)
        .with_velocities(InitialVelocities::Maxwell { temperature: 1.0 })
        .with_seed(spec.seed))
}

/// The memory a run of `spec` holds while it runs, in bytes: its
/// particles ([`crate::md::run::BYTES_PER_PARTICLE`] each) and its
/// engine's cell lists ([`MdConfig::cell_bytes`]: a dilute box has many
/// cells per particle — `phase --dim 3 --packing-fraction 0.004` has
/// 2.5·10⁸ cells for 2·10⁶ particles).
pub fn run_bytes(spec: &RunSpec) -> Result<f64, StudyError> {
    let cells = match spec.dim {
        2 => config::<2>(spec)?.cell_bytes()?,
        3 => config::<3>(spec)?.cell_bytes()?,
        d => return Err(ParameterError::out_of_range("dim", d, "2 or 3").into()),
    };
    Ok(spec.particles as f64 * crate::md::run::BYTES_PER_PARTICLE + cells)
}

/// Checks the engine configuration of a run (the box, its cells, the
/// particle number) without starting it.
pub fn check_run(spec: &RunSpec) -> Result<(), StudyError> {
    match spec.dim {
        2 => Ok(config::<2>(spec)?.validate()?),
        3 => Ok(config::<3>(spec)?.validate()?),
        d => Err(ParameterError::out_of_range("dim", d, "2 or 3").into()),
    }
}

/// Runs one cooling system and classifies its windows.
pub fn run(spec: &RunSpec, th: &Thresholds) -> Result<RunResult, StudyError> {
    run_unless(spec, th, &|| false).map(|r| r.expect("a run that is never cancelled ends"))
}

/// [`run`], cancelled (`Ok(None)`) as soon as `cancel` returns true: it
/// is asked every [`CANCEL_EVENTS`] events, so a sweep's largest runs
/// (10⁶ particles and more, minutes each) act on an interrupt within a
/// fraction of a second. A cancelled run leaves nothing behind; run again,
/// it gives the same result (a run is a function of its spec alone).
pub fn run_unless(
    spec: &RunSpec,
    th: &Thresholds,
    cancel: &(dyn Fn() -> bool + Sync),
) -> Result<Option<RunResult>, StudyError> {
    match spec.dim {
        2 => run_dim::<2>(spec, th, cancel),
        3 => run_dim::<3>(spec, th, cancel),
        d => Err(ParameterError::out_of_range("dim", d, "2 or 3").into()),
    }
}

/// Events between two questions of [`run_unless`]'s `cancel` (≈ 0.1 s of
/// work at most).
pub const CANCEL_EVENTS: u64 = 1 << 16;

/// Rescale the velocities to T = 1 when T falls below this (an exact
/// symmetry of hard spheres, with the TC model too: its t_c is rescaled
/// with the velocities, so t_c stays a time of the unscaled system; it
/// keeps the numbers of order one over hundreds of decades of cooling).
/// The mean velocity is removed at each rescaling
/// ([`Simulation::rescale_peculiar_velocities`]): the rounding-level drift
/// of the total momentum, amplified by every rescaling, made 31 of the 216
/// runs of the committed `--full` sweep of version 0.3 stream together and
/// stop colliding after ≈ 10⁻³⁷ of cooling in T (N ≤ 219, the stalls of
/// [`RunResult::stalled_at`]). Runs with the TC model on were not rescaled
/// at all in earlier builds (t_c was not rescaled with the velocities): their
/// drift, 10⁻¹⁶ of the initial thermal speed, overtook the thermal speed
/// after ≈ 10⁻³³ of cooling in T (u²/T → d), and 48 of the 203 runs of the
/// first `--tc 1e-5` sweep stalled.
const RESCALE_BELOW: f64 = 1e-6;

fn run_dim<const D: usize>(
    spec: &RunSpec,
    th: &Thresholds,
    cancel: &(dyn Fn() -> bool + Sync),
) -> Result<Option<RunResult>, StudyError> {
    if spec.windows.is_empty() || spec.windows.windows(2).any(|w| w[1] <= w[0]) {
        return Err(ParameterError::Inconsistent(
            "windows must be non-empty and strictly increasing".into(),
        )
        .into());
    }
    if !(spec.samples_per_collision > 0.0 && spec.samples_per_collision.is_finite()) {
        return Err(ParameterError::out_of_range(
            "samples-per-collision",
            spec.samples_per_collision,
            "finite and > 0",
        )
        .into());
    }
    let cfg = config::<D>(spec)?;
    let side = match cfg.container {
        Container::PeriodicBox { side } => side,
        Container::Sphere { .. } => unreachable!(),
    };
    let mut sim =
        Simulation::new(cfg, ConstantRestitution::new(spec.restitution)?).map_err(md_error)?;
    if cancel() {
        return Ok(None);
    }
    let n = spec.particles as f64;
    let tau_end = *spec.windows.last().expect("non-empty");
    let step = 1.0 / spec.samples_per_collision;
    let mut order = OrderObserver::new(OrderSettings::default(), spec.windows.clone());
    // the physical trace: t and T of the unscaled system
    let (mut scale, mut t_offset, mut t_sim0) = (1.0f64, 0.0f64, 0.0f64);
    let (mut tt, mut temp, mut tau) = (vec![0.0], vec![sim.temperature()], vec![0.0]);
    let mut collapse_at = None;
    let mut stalled_at = None;
    let mut k = 1usize;
    loop {
        let target_tau = (k as f64 * step).min(tau_end);
        let target = (target_tau * n / 2.0).round() as u64;
        match advance(&mut sim, target, cancel) {
            Ok(None) => return Ok(None),
            Ok(Some(true)) => {}
            Ok(Some(false)) => {
                // the gas stopped colliding (e.g. a few rigid clusters
                // streaming past each other): the remaining windows see the
                // state reached here
                stalled_at = Some(sim.collisions_per_particle());
                observe::notify(
                    &sim,
                    ObservationKind::Sample,
                    &mut [&mut RecordNow(&mut order)],
                );
                break;
            }
            Err(MdError::Collapse { .. }) => {
                collapse_at = Some(sim.collisions_per_particle());
                // the order parameters of the collapsed state
                observe::notify(
                    &sim,
                    ObservationKind::Sample,
                    &mut [&mut RecordNow(&mut order)],
                );
                break;
            }
            Err(e) => return Err(md_error(e)),
        }
        observe::notify(&sim, ObservationKind::Sample, &mut [&mut order]);
        let t_phys = t_offset + scale * (sim.time() - t_sim0);
        tt.push(t_phys);
        temp.push(sim.temperature() / (scale * scale));
        tau.push(sim.collisions_per_particle());
        if target_tau >= tau_end {
            break;
        }
        let tsim = sim.temperature();
        if tsim > 0.0 && tsim < RESCALE_BELOW {
            let f = tsim.sqrt().recip();
            // without the drift: the rounding-level mean flow would be
            // amplified by every rescaling until the gas streams together
            // (the stalled runs of earlier versions); the TC model's t_c is
            // rescaled by 1/f with the velocities (the same physical t_c)
            sim.rescale_peculiar_velocities(f)?;
            // after v → f v the simulation runs f times faster than the
            // physical system: with scale = v_sim/v_phys, t_phys = t_offset +
            // scale·(t_sim − t_sim0) and T_phys = T_sim/scale²
            t_offset = t_phys;
            t_sim0 = sim.time();
            scale *= f;
        }
        k += 1;
    }
    let windows = spec
        .windows
        .iter()
        .enumerate()
        .map(|(w, &end)| {
            let collapsed = collapse_at.is_some_and(|c| c <= end);
            let stalled = stalled_at.is_some_and(|c| c <= end);
            let sample = if collapsed || stalled {
                order.samples.last()
            } else {
                order.samples.get(w)
            };
            let (dev, dep) = haff_in_window(&tt, &temp, &tau, end, th.haff);
            let o = sample.map_or_else(
                || summarise(&empty_sample(), dev, dep),
                |s| summarise(s, dev, dep),
            );
            WindowResult {
                window: end,
                phase: classify(&o, collapsed, th),
                stalled,
                order: o,
            }
        })
        .collect();
    Ok(Some(RunResult {
        box_side: side,
        control: control_parameter(D, spec.particles, side, spec.radius),
        collisions: sim.counters().collisions,
        collapse_at,
        stalled_at,
        windows,
        spec: spec.clone(),
    }))
}

/// Records the order parameters of every view it sees (the collapsed state).
struct RecordNow<'a>(&'a mut OrderObserver);

impl<const D: usize> observe::Observer<D> for RecordNow<'_> {
    fn observe(&mut self, v: &observe::View<'_, D>) {
        self.0.record(v);
    }
}

/// A segment that needs more than this many events per pair collision (a
/// homogeneous gas needs 2–3: the collision and a few cell crossings) has
/// stopped colliding: the particles stream in rigid clusters or lanes.
pub const STALL_EVENTS_PER_COLLISION: u64 = 200;

/// Steps until `target` pair collisions; false if the gas stalls first
/// (more than [`STALL_EVENTS_PER_COLLISION`] events per collision of the
/// segment, plus a slack of 10 N) or no event is left.
fn advance<const D: usize>(
    sim: &mut Simulation<D, ConstantRestitution>,
    target: u64,
    cancel: &(dyn Fn() -> bool + Sync),
) -> Result<Option<bool>, MdError> {
    let c0 = *sim.counters();
    let budget = target.saturating_sub(c0.collisions);
    let cap = c0.events + STALL_EVENTS_PER_COLLISION * budget + 10 * sim.len() as u64;
    while sim.counters().collisions < target {
        if sim.counters().events >= cap || !sim.step()? {
            return Ok(Some(false));
        }
        if sim.counters().events % CANCEL_EVENTS == 0 && cancel() {
            return Ok(None);
        }
    }
    Ok(Some(true))
}

fn empty_sample() -> OrderSample {
    OrderSample {
        t: f64::NAN,
        collisions_per_particle: f64::NAN,
        temperature: f64::NAN,
        fourier: None,
        dispersion: None,
        concentration: f64::NAN,
        window: 0.0,
        chains: None,
    }
}

/// |T/T_Haff − 1| at the end of the window τ ≤ `end` and the departure (if
/// any) within it; NaN if the window is too short for a fit.
fn haff_in_window(t: &[f64], temp: &[f64], tau: &[f64], end: f64, eps: f64) -> (f64, Option<f64>) {
    let m = tau.partition_point(|&c| c <= end + 1e-9);
    // samples at the same time (a collapsing cluster can pack many
    // collisions into one rounding unit of t) are merged: keep the first
    let mut keep = vec![0usize];
    for i in 1..m {
        if t[i] > t[*keep.last().expect("non-empty")] {
            keep.push(i);
        }
    }
    let pick = |v: &[f64]| -> Vec<f64> { keep.iter().map(|&i| v[i]).collect() };
    let (t, temp, tau) = (pick(t), pick(temp), pick(tau));
    let opts = MdHaffOptions {
        threshold: eps,
        ..Default::default()
    };
    match haff_regime(&t, &temp, &tau, &opts) {
        Ok(h) => {
            let last = t.len() - 1;
            (
                h.homogeneous.deviation(t[last], temp[last]),
                h.departure_collisions,
            )
        }
        Err(_) => (f64::NAN, None),
    }
}

fn md_error(e: MdError) -> StudyError {
    match e {
        MdError::Parameter(p) => StudyError::Parameter(p),
        other => StudyError::Parameter(ParameterError::Inconsistent(other.to_string())),
    }
}

/// A sweep over a grid of 1 − r and X = ρ L a^{d−1} at fixed packing
/// fraction (N and L vary together), with replicas.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// Dimension.
    pub dim: usize,
    /// Packing fraction η.
    pub packing_fraction: f64,
    /// Particle radius a.
    pub radius: f64,
    /// Restitution coefficients of the grid (r < 1).
    pub restitutions: Vec<f64>,
    /// Target control parameters X (the realised X follows from the integer N).
    pub controls: Vec<f64>,
    /// Replicas per point.
    pub replicas: usize,
    /// Window ends in collisions per particle.
    pub windows: Vec<f64>,
    /// TC time (0: off).
    pub tc: f64,
    /// Samples of T per collision per particle.
    pub samples_per_collision: f64,
    /// Base seed.
    pub seed: u64,
    /// Also run the elastic (r = 1) control at every X.
    pub elastic_controls: bool,
    /// The adaptive rounds after the grid (None: the grid alone; see
    /// [`adaptive`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<Adaptive>,
    /// The points placed by the rounds done so far, one list per round
    /// (their runs follow the grid's in [`Grid::jobs`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub placed: Vec<Vec<Point>>,
}

impl Grid {
    /// Validates the grid (every parameter named with its range).
    pub fn validate(&self) -> Result<(), StudyError> {
        if self.dim != 2 && self.dim != 3 {
            return Err(ParameterError::out_of_range("dim", self.dim, "2 or 3").into());
        }
        let lim = if self.dim == 2 { 0.7 } else { 0.45 };
        if !(self.packing_fraction > 0.0 && self.packing_fraction <= lim) {
            return Err(ParameterError::out_of_range(
                "packing-fraction",
                self.packing_fraction,
                format!("in (0, {lim}]"),
            )
            .into());
        }
        if let Some(r) = self
            .restitutions
            .iter()
            .find(|r| !(r.is_finite() && **r > 0.0 && **r < 1.0))
        {
            return Err(ParameterError::out_of_range("restitution", r, "in (0, 1)").into());
        }
        if let Some(x) = self.controls.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
            return Err(ParameterError::out_of_range("control", x, "finite and > 0").into());
        }
        if self.restitutions.is_empty() || self.controls.is_empty() {
            return Err(ParameterError::Inconsistent("the grid is empty".into()).into());
        }
        if self.replicas == 0 || self.replicas > 1000 {
            return Err(
                ParameterError::out_of_range("replicas", self.replicas, "in [1, 1000]").into(),
            );
        }
        if self.windows.is_empty()
            || self.windows.iter().any(|w| !(w.is_finite() && *w > 0.0))
            || self.windows.windows(2).any(|w| w[1] <= w[0])
        {
            return Err(ParameterError::Inconsistent(
                "windows must be positive and strictly increasing collisions per particle".into(),
            )
            .into());
        }
        if !(self.tc.is_finite() && self.tc >= 0.0) {
            return Err(ParameterError::out_of_range("tc", self.tc, "finite and >= 0").into());
        }
        // every run's box, before any starts: the smallest and the largest
        // control bound the particle numbers (a box too small for its cells,
        // one with more cells or particles than the engine takes)
        let lo = self.controls.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = self.controls.iter().copied().fold(0.0, f64::max);
        for x in [lo, hi] {
            let n = particle_number(self.dim, x, self.packing_fraction);
            // (the engine's own message would show N saturated to usize::MAX)
            let why = if n > u32::MAX as f64 {
                "more than the engine takes".to_string()
            } else {
                match check_run(&self.run_spec(self.restitutions[0], x, self.seed)) {
                    Ok(()) => continue,
                    Err(e) => e.to_string(),
                }
            };
            return Err(ParameterError::Inconsistent(format!(
                "control-range and packing-fraction: the runs at X = {x} and packing fraction {} \
                 have {n:.4e} particles: {why}",
                self.packing_fraction
            ))
            .into());
        }
        if let Some(a) = &self.adaptive {
            if a.rounds > 8 {
                return Err(
                    ParameterError::out_of_range("adaptive-rounds", a.rounds, "in [0, 8]").into(),
                );
            }
            if !(1..=64).contains(&a.controls) {
                return Err(ParameterError::out_of_range(
                    "adaptive controls",
                    a.controls,
                    "in [1, 64]",
                )
                .into());
            }
            if a.replicas == 0 || a.replicas > 1000 {
                return Err(ParameterError::out_of_range(
                    "adaptive-replicas",
                    a.replicas,
                    "in [1, 1000]",
                )
                .into());
            }
            if a.offsets.is_empty() || a.offsets.iter().any(|o| !o.is_finite()) {
                return Err(ParameterError::Inconsistent(
                    "adaptive offsets must be finite and non-empty".into(),
                )
                .into());
            }
            if let Some(w) = a.windows.iter().find(|w| !self.windows.contains(w)) {
                return Err(ParameterError::Inconsistent(format!(
                    "adaptive window {w} is not one of the windows {:?}",
                    self.windows
                ))
                .into());
            }
            if self.placed.len() > a.rounds {
                return Err(ParameterError::Inconsistent(format!(
                    "{} rounds placed, {} planned",
                    self.placed.len(),
                    a.rounds
                ))
                .into());
            }
        } else if !self.placed.is_empty() {
            return Err(ParameterError::Inconsistent(
                "placed points without adaptive rounds".into(),
            )
            .into());
        }
        Ok(())
    }

    /// The run at restitution `r` and control `x` with seed `seed`.
    fn run_spec(&self, r: f64, x: f64, seed: u64) -> RunSpec {
        RunSpec {
            dim: self.dim,
            restitution: r,
            particles: particles_for_control(self.dim, x, self.packing_fraction),
            packing_fraction: self.packing_fraction,
            radius: self.radius,
            tc: self.tc,
            windows: self.windows.clone(),
            samples_per_collision: self.samples_per_collision,
            seed,
        }
    }

    /// True while adaptive rounds are left to place.
    pub fn rounds_left(&self) -> bool {
        self.adaptive
            .as_ref()
            .is_some_and(|a| self.placed.len() < a.rounds)
    }

    /// The spacing of ln(1 − r) of the grid's restitutions (its range for
    /// one restitution, 1 for a single value).
    fn spacing(&self) -> f64 {
        let q: Vec<f64> = self.restitutions.iter().map(|r| (1.0 - r).ln()).collect();
        let (lo, hi) = q
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        match q.len() {
            0 | 1 => 1.0,
            n => ((hi - lo) / (n - 1) as f64).max(1e-3),
        }
    }

    /// The points of the next adaptive round, from the finished runs
    /// `results` (all of the grid's jobs so far): along the boundaries of
    /// every target window ([`adaptive::round_lines`]), within the grid's
    /// ranges of X and 1 − r, at the offsets halved once per round done.
    /// Empty when no round is left or no boundary could be fitted.
    pub fn next_round(&self, results: &[RunResult]) -> Vec<Point> {
        let Some(a) = self.adaptive.as_ref().filter(|_| self.rounds_left()) else {
            return Vec::new();
        };
        let ext = |v: &[f64]| {
            v.iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                    (lo.min(x), hi.max(x))
                })
        };
        let (xlo, xhi) = ext(&self.controls);
        let (rlo, rhi) = ext(&self.restitutions);
        let lines: Vec<Line> = a
            .windows
            .iter()
            .flat_map(|&w| adaptive::round_lines(results, w))
            .flatten()
            .collect();
        let scale = 0.5f64.powi(self.placed.len() as i32);
        adaptive::place(
            &lines,
            [xlo, xhi],
            [1.0 - rhi, 1.0 - rlo],
            a.controls,
            &a.offsets,
            scale * self.spacing(),
        )
    }

    /// All runs, in a fixed order (restitution, control, replica; the
    /// elastic controls; then the placed points of each adaptive round, in
    /// order, with their replicas). Run k has seed `seed + k` (a distinct stream
    /// each), so the results do not depend on the order they are run in.
    pub fn jobs(&self) -> Vec<RunSpec> {
        let mut rs = self.restitutions.clone();
        if self.elastic_controls {
            rs.push(1.0);
        }
        let spec = |restitution: f64, control: f64, k: usize| {
            self.run_spec(restitution, control, self.seed.wrapping_add(k as u64))
        };
        let mut out = Vec::new();
        for &r in &rs {
            for &x in &self.controls {
                for _ in 0..self.replicas {
                    out.push(spec(r, x, out.len()));
                }
            }
        }
        let reps = self.adaptive.as_ref().map_or(0, |a| a.replicas);
        for p in self.placed.iter().flatten() {
            for _ in 0..reps {
                out.push(spec(p.restitution, p.control, out.len()));
            }
        }
        out
    }

    /// The relative cost of a run (pair collisions to the last window).
    pub fn cost(spec: &RunSpec) -> f64 {
        spec.particles as f64 * spec.windows.last().copied().unwrap_or(0.0) / 2.0
    }
}

/// The replicas of one grid point in one window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointSummary {
    /// Restitution r.
    pub restitution: f64,
    /// X = ρ L a^{d−1} (realised).
    pub control: f64,
    /// N.
    pub particles: usize,
    /// L.
    pub box_side: f64,
    /// η.
    pub packing_fraction: f64,
    /// End of the window (collisions per particle).
    pub window: f64,
    /// The majority phase (ties: the less ordered phase, gas < cluster < collapse).
    pub phase: Phase,
    /// Fraction of the replicas in the majority phase.
    pub confidence: f64,
    /// Replicas per phase: gas, cluster, collapse.
    pub counts: [usize; 3],
    /// Mean over replicas of the order parameters (replica-scatter errors).
    pub order: OrderMeans,
}

/// Replica means of the order parameters of a point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrderMeans {
    /// |T/T_Haff − 1| at the end of the window.
    pub haff_deviation: Estimate,
    /// Fraction of replicas that left Haff's law (ε) within the window.
    pub haff_departed: f64,
    /// S(k_min).
    pub structure: Estimate,
    /// K⊥(k_min).
    pub transverse: Estimate,
    /// K∥(k_min).
    pub longitudinal: Estimate,
    /// D.
    pub dispersion: Estimate,
    /// Top-5 % collision share.
    pub concentration: Estimate,
    /// Fraction of the top 5 % in chains (aspect ≥ 3).
    pub chain_fraction: Estimate,
    /// Largest cluster of top-5 % particles.
    pub largest_chain_cluster: Estimate,
    /// Fraction of replicas in which the collapse detector fired.
    pub collapse_detected: f64,
    /// Fraction of replicas that had stopped colliding.
    pub stalled: f64,
}

fn replica_estimate(v: Vec<f64>) -> Estimate {
    let v: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
    match v.len() {
        0 => Estimate::new(f64::NAN, f64::NAN),
        1 => Estimate::new(v[0], f64::NAN),
        _ => mean_stderr(&v).unwrap_or(Estimate::new(f64::NAN, f64::NAN)),
    }
}

/// Groups the runs by (r, N) and summarises each window.
pub fn summarise_points(results: &[RunResult]) -> Vec<PointSummary> {
    let mut keys: Vec<(f64, usize)> = Vec::new();
    for r in results {
        let k = (r.spec.restitution, r.spec.particles);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let mut out = Vec::new();
    for (rest, n) in keys {
        let reps: Vec<&RunResult> = results
            .iter()
            .filter(|r| r.spec.restitution == rest && r.spec.particles == n)
            .collect();
        let first = reps[0];
        for (w, &end) in first.spec.windows.iter().enumerate() {
            let wins: Vec<&WindowResult> = reps.iter().map(|r| &r.windows[w]).collect();
            let mut counts = [0usize; 3];
            for x in &wins {
                counts[x.phase as usize] += 1;
            }
            let best = (0..3)
                .max_by_key(|&k| (counts[k], std::cmp::Reverse(k)))
                .expect("3");
            let phase = [Phase::Gas, Phase::Cluster, Phase::Collapse][best];
            let m = |f: &dyn Fn(&Order) -> f64| {
                replica_estimate(wins.iter().map(|x| f(&x.order)).collect())
            };
            let frac = |f: &dyn Fn(&RunResult, &WindowResult) -> bool| {
                reps.iter().zip(&wins).filter(|(r, x)| f(r, x)).count() as f64 / reps.len() as f64
            };
            out.push(PointSummary {
                restitution: rest,
                control: first.control,
                particles: n,
                box_side: first.box_side,
                packing_fraction: first.spec.packing_fraction,
                window: end,
                phase,
                confidence: counts[best] as f64 / wins.len() as f64,
                counts,
                order: OrderMeans {
                    haff_deviation: m(&|o| o.haff_deviation),
                    haff_departed: frac(&|_, x| x.order.haff_departure.is_some()),
                    structure: m(&|o| o.structure.value),
                    transverse: m(&|o| o.transverse.value),
                    longitudinal: m(&|o| o.longitudinal.value),
                    dispersion: m(&|o| o.dispersion.value),
                    concentration: m(&|o| o.concentration),
                    chain_fraction: m(&|o| {
                        o.chains.as_ref().map_or(f64::NAN, |c| c.chain_fraction)
                    }),
                    largest_chain_cluster: m(&|o| {
                        o.chains.as_ref().map_or(f64::NAN, |c| c.largest as f64)
                    }),
                    collapse_detected: frac(&|r, _| r.collapse_at.is_some_and(|c| c <= end)),
                    stalled: frac(&|_, x| x.stalled),
                },
            });
        }
    }
    out
}

/// The systematic error of a boundary exponent: how far it moves when the
/// classification or the fitted range changes (each the largest shift of
/// its variants, nothing rerun).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ExponentSystematics {
    /// The largest shift over the threshold variants
    /// ([`threshold_variants`]).
    #[serde(deserialize_with = "granular_similarity::estimate::f64_or_nan")]
    pub thresholds: f64,
    /// The largest shift when the observations of the lowest or of the
    /// highest fifth of the ln X range are left out (a boundary that is not
    /// a power law over the range, or finite-size effects at small X).
    #[serde(deserialize_with = "granular_similarity::estimate::f64_or_nan")]
    pub fit_range: f64,
}

impl ExponentSystematics {
    /// The two added in quadrature (NaN if either could not be measured).
    pub fn total(&self) -> f64 {
        self.thresholds.hypot(self.fit_range)
    }
}

/// The fitted boundaries of one window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Boundaries {
    /// End of the window.
    pub window: f64,
    /// gas | (cluster or collapse): 1 − r = C X^p (None if not both sides occur).
    pub gas_cluster: Option<granular_similarity::logistic::PowerLawBoundary>,
    /// (gas or cluster) | collapse.
    pub cluster_collapse: Option<granular_similarity::logistic::PowerLawBoundary>,
    /// The systematic error of the gas–cluster exponent.
    pub gas_cluster_systematics: Option<ExponentSystematics>,
    /// The systematic error of the cluster–collapse exponent.
    pub cluster_collapse_systematics: Option<ExponentSystematics>,
    /// Windows left out of the fits because their run had stopped
    /// colliding ([`RunResult::stalled_at`]).
    pub stalled_excluded: usize,
    /// Why a boundary is missing, and what was left out.
    pub notes: Vec<String>,
}

/// The threshold variants of the systematic error and of the document's
/// `threshold_sensitivity`: the inhomogeneity thresholds (K⊥, S and the
/// excess of D over 1) halved and doubled, the collision share at 0.4 and
/// 0.6.
pub fn threshold_variants() -> Vec<(Thresholds, &'static str)> {
    let th = Thresholds::default();
    let inhomogeneity = |f: f64| Thresholds {
        transverse: f * th.transverse,
        structure: f * th.structure,
        dispersion: f * (th.dispersion - 1.0) + 1.0,
        ..th
    };
    vec![
        (
            inhomogeneity(0.5),
            "inhomogeneity thresholds halved (D: its excess over 1)",
        ),
        (inhomogeneity(2.0), "inhomogeneity thresholds doubled"),
        (
            Thresholds {
                concentration: 0.4,
                ..th
            },
            "collision share 0.4",
        ),
        (
            Thresholds {
                concentration: 0.6,
                ..th
            },
            "collision share 0.6",
        ),
    ]
}

type Observation = granular_similarity::logistic::Observation;

/// The observations of window `w` of the inelastic runs `inel` with the
/// label `label` of their phase; stalled windows left out.
fn observations(inel: &[&RunResult], w: usize, label: &dyn Fn(Phase) -> bool) -> Vec<Observation> {
    inel.iter()
        .filter(|r| !r.windows[w].stalled)
        .map(|r| Observation {
            u: r.control.ln(),
            v: (1.0 - r.spec.restitution).ln(),
            y: label(r.windows[w].phase),
        })
        .collect()
}

/// The exponent of the Firth fit (no bootstrap), None if it fails.
fn point_exponent(obs: &[Observation]) -> Option<f64> {
    granular_similarity::logistic::firth_logistic(obs)
        .ok()
        .as_ref()
        .and_then(adaptive::Line::of_beta)
        .map(|l| l.exponent)
}

/// The largest shift of the exponent `p` when the lowest or the highest
/// fifth of the ln X range is left out (NaN if neither refit works).
fn range_shift(obs: &[Observation], p: f64) -> f64 {
    let (lo, hi) = obs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), o| {
            (a.min(o.u), b.max(o.u))
        });
    let cut = 0.2 * (hi - lo);
    let without = |keep: &dyn Fn(f64) -> bool| -> Option<f64> {
        let sub: Vec<Observation> = obs.iter().filter(|o| keep(o.u)).copied().collect();
        point_exponent(&sub).map(|q| (q - p).abs())
    };
    [without(&|u| u >= lo + cut), without(&|u| u <= hi - cut)]
        .into_iter()
        .flatten()
        .fold(f64::NAN, f64::max)
}

/// Fits both boundaries of every window by Firth logistic regression in
/// (ln X, ln(1 − r)) over the individual replicas (elastic controls and
/// stalled windows excluded), with `resamples` bootstrap resamples, and
/// their systematic errors ([`ExponentSystematics`]).
pub fn fit_boundaries(results: &[RunResult], resamples: usize, seed: u64) -> Vec<Boundaries> {
    use granular_similarity::logistic::power_law_boundary;
    let inel: Vec<&RunResult> = results
        .iter()
        .filter(|r| r.spec.restitution < 1.0)
        .collect();
    let Some(first) = inel.first() else {
        return Vec::new();
    };
    let variants: Vec<Vec<RunResult>> = threshold_variants()
        .iter()
        .map(|(t, _)| reclassify(results, t))
        .collect();
    let variant_inel: Vec<Vec<&RunResult>> = variants
        .iter()
        .map(|v| v.iter().filter(|r| r.spec.restitution < 1.0).collect())
        .collect();
    let gas_cluster = |p: Phase| p != Phase::Gas;
    let cluster_collapse = |p: Phase| p == Phase::Collapse;
    first
        .spec
        .windows
        .iter()
        .enumerate()
        .map(|(w, &end)| {
            let mut notes = Vec::new();
            let stalled = inel.iter().filter(|r| r.windows[w].stalled).count();
            if stalled > 0 {
                notes.push(format!(
                    "{stalled} stalled windows left out of the fits (their runs had stopped colliding)"
                ));
            }
            let mut fit = |name: &str,
                           label: &dyn Fn(Phase) -> bool,
                           k: u64|
             -> (
                Option<granular_similarity::logistic::PowerLawBoundary>,
                Option<ExponentSystematics>,
            ) {
                let obs = observations(&inel, w, label);
                match power_law_boundary(&obs, resamples, seed.wrapping_add(k)) {
                    Ok(b) => {
                        let p = b.exponent.value;
                        let thresholds = variant_inel
                            .iter()
                            .filter_map(|v| point_exponent(&observations(v, w, label)))
                            .map(|q| (q - p).abs())
                            .fold(f64::NAN, f64::max);
                        let sys = ExponentSystematics {
                            thresholds,
                            fit_range: range_shift(&obs, p),
                        };
                        (Some(b), Some(sys))
                    }
                    Err(e) => {
                        notes.push(format!("{name}: {e}"));
                        (None, None)
                    }
                }
            };
            let (gc, gcs) = fit("gas-cluster", &gas_cluster, 2 * w as u64);
            let (cc, ccs) = fit("cluster-collapse", &cluster_collapse, 2 * w as u64 + 1);
            Boundaries {
                window: end,
                gas_cluster: gc,
                cluster_collapse: cc,
                gas_cluster_systematics: gcs,
                cluster_collapse_systematics: ccs,
                stalled_excluded: stalled,
                notes,
            }
        })
        .collect()
}

/// The linear-stability gas–cluster line: X_c(r) = ρ L_c a^{d−1} with
/// L_c = 2π/k⊥ ([`granular_kinetics::theory::shear_critical_length`], Enskog
/// χ of η, van Noije–Ernst a2).
pub fn critical_control(dim: usize, packing_fraction: f64, radius: f64, r: f64) -> Option<f64> {
    let gas =
        granular_kinetics::GasProperties::enskog(dim, packing_fraction, 2.0 * radius, 1.0).ok()?;
    let lc = granular_kinetics::theory::shear_critical_length(
        &gas,
        r,
        granular_kinetics::theory::a2_hcs_vne(dim, r),
    );
    Some(gas.density() * lc * radius.powi(dim as i32 - 1))
}

/// The runs classified again with other thresholds (from their recorded
/// order parameters; nothing is rerun): how much the boundaries depend on
/// the thresholds.
pub fn reclassify(results: &[RunResult], th: &Thresholds) -> Vec<RunResult> {
    results
        .iter()
        .map(|r| {
            let mut r = r.clone();
            for w in r.windows.iter_mut() {
                let collapsed = r.collapse_at.is_some_and(|c| c <= w.window);
                w.phase = classify(&w.order, collapsed, th);
            }
            r
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_parameter_and_particles() {
        // d = 2: X = ηL/(πa) at a = 0.5
        for x in [1.5, 4.0, 20.0] {
            let n = particles_for_control(2, x, 0.1);
            let side = (n as f64 * std::f64::consts::PI * 0.25 / 0.1).sqrt();
            let xr = control_parameter(2, n, side, 0.5);
            assert!((xr / x - 1.0).abs() < 0.05, "{x} → {xr}");
        }
        let n = particles_for_control(3, 2.0, 0.1);
        let side = (n as f64 * 4.0 / 3.0 * std::f64::consts::PI * 0.125 / 0.1).cbrt();
        assert!((control_parameter(3, n, side, 0.5) / 2.0 - 1.0).abs() < 0.01);
        // the linear-stability line has slope −2 for r → 1: X_c ∝ (1 − r²)^{−1/2}
        let a = critical_control(2, 0.1, 0.5, 0.999).unwrap();
        let b = critical_control(2, 0.1, 0.5, 0.996).unwrap();
        let slope = (0.004f64 / 0.001).ln() / (b / a).ln();
        assert!((slope + 2.0).abs() < 0.01, "slope {slope}");
    }

    /// Results go into checkpoints as JSON, where NaN is written as null:
    /// they must read back (a run with windows before any collision window
    /// and without chains has NaN and missing values).
    #[test]
    fn results_round_trip_through_json() {
        let spec = RunSpec {
            dim: 2,
            restitution: 0.9,
            particles: 60,
            packing_fraction: 0.1,
            radius: 0.5,
            tc: 0.0,
            windows: vec![0.5, 3.0],
            samples_per_collision: 2.0,
            seed: 2,
        };
        let r = run(&spec, &Thresholds::default()).unwrap();
        let text = serde_json::to_string(&r).unwrap();
        let back: RunResult = serde_json::from_str(&text).unwrap();
        assert_eq!(serde_json::to_string(&back).unwrap(), text);
        assert_eq!(back.windows.len(), 2);
    }

    /// A strongly inelastic small gas (r = 0.3, N = 31, X ≈ 1) cools by
    /// ≈ 10⁻¹⁵⁰ in T over 800 collisions per particle, with rescalings: it
    /// collides to the end. Rejects rescaling without removing the drift
    /// of the total momentum (this run stalled at 190 collisions per
    /// particle: the gas streamed together, 200 events per collision).
    #[test]
    fn a_long_strongly_inelastic_run_does_not_stall() {
        let spec = RunSpec {
            dim: 2,
            restitution: 0.3,
            particles: 31,
            packing_fraction: 0.1,
            radius: 0.5,
            tc: 0.0,
            windows: vec![50.0, 200.0, 800.0],
            samples_per_collision: 2.0,
            seed: 1,
        };
        let r = run(&spec, &Thresholds::default()).unwrap();
        assert_eq!(r.stalled_at, None);
        assert_eq!(r.collisions, 31 * 800 / 2);
        assert!(r.windows.iter().all(|w| !w.stalled));
    }

    /// The same with the TC model on (t_c = 10⁻⁵): the run of the first
    /// `--tc 1e-5` sweep at r = 0.2, N = 71 (X = 1.5), seed 1 collides to
    /// τ = 800. Before TC runs were rescaled (with t_c rescaled by 1/f) it
    /// stalled at τ = 332.5: the momentum drift, 10⁻¹⁶ of the initial
    /// thermal speed, was by then the whole kinetic energy (u²/T = 2 at
    /// T = 4·10⁻³⁴) and the gas streamed together.
    #[test]
    fn a_long_strongly_inelastic_run_with_tc_does_not_stall() {
        let spec = RunSpec {
            dim: 2,
            restitution: 0.2,
            particles: 71,
            packing_fraction: 0.1,
            radius: 0.5,
            tc: 1e-5,
            windows: vec![50.0, 200.0, 800.0],
            samples_per_collision: 2.0,
            seed: 1,
        };
        let r = run(&spec, &Thresholds::default()).unwrap();
        assert_eq!(r.stalled_at, None);
        assert_eq!(r.collisions, (71.0f64 * 800.0 / 2.0).round() as u64);
        assert!(r.windows.iter().all(|w| !w.stalled));
    }

    #[test]
    fn classification_rules() {
        let e = |v: f64| Estimate::new(v, 0.1);
        let gas = Order {
            haff_deviation: 0.3,
            haff_departure: Some(20.0),
            structure: e(0.6),
            transverse: e(1.0),
            longitudinal: e(1.0),
            dispersion: e(0.65),
            dispersion_cells: 64,
            concentration: 0.085,
            chains: None,
        };
        let th = Thresholds::default();
        // a Haff departure alone does not make a cluster (random-walk noise)
        assert_eq!(classify(&gas, false, &th), Phase::Gas);
        assert_eq!(classify(&gas, true, &th), Phase::Collapse);
        let shear = Order {
            transverse: e(50.0),
            ..gas.clone()
        };
        assert_eq!(classify(&shear, false, &th), Phase::Cluster);
        let dense = Order {
            dispersion: e(5.0),
            ..gas.clone()
        };
        assert_eq!(classify(&dense, false, &th), Phase::Cluster);
        let few_cells = Order {
            dispersion_cells: 4,
            ..dense
        };
        assert_eq!(classify(&few_cells, false, &th), Phase::Gas);
        let chained = Order {
            concentration: 0.9,
            ..shear
        };
        assert_eq!(classify(&chained, false, &th), Phase::Collapse);
    }
}
