//! Haff's law in an event-driven MD cooling run, restricted to the
//! homogeneous regime.
//!
//! The MD's [`TemperatureTrace`] records T(t) and the collisions per
//! particle τ(t). [`md_haff`] skips the initial transient (a number of
//! collisions per particle: from a non-Maxwellian start a2 relaxes within a
//! few), finds the homogeneous window and the departure time with
//! [`granular_similarity::regime::homogeneous_fit`], and measures on that
//! window the MD's own collision frequency ω/√T = Δτ/∫√T dt, with which
//! kinetic theory predicts A = (ζ/ω)·(ω/√T) independently of the Enskog χ
//! (a test of molecular chaos, as in the validation suite). After a
//! departure the late regime is described by the decay exponent of
//! T ∝ t^{−p} only: it is not the homogeneous cooling state, and no Haff
//! constant of it is compared with theory.
//!
//! The same analysis gives the phase classifier its homogeneity order
//! parameter |T/T_Haff − 1| (one implementation).

use crate::StudyError;
use granular_kinetics::{theory, ParameterError};
use granular_md::observe::TemperatureTrace;
use granular_similarity::regime::{
    homogeneous_fit, late_decay, omega_over_sqrt_t, HomogeneousFit, HomogeneousOptions, LateDecay,
};
use serde::{Deserialize, Serialize};

/// Options of [`md_haff`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MdHaffOptions {
    /// Collisions per particle skipped at the start (the initial transient).
    pub transient: f64,
    /// Departure threshold ε on |T/T_Haff − 1|.
    pub threshold: f64,
    /// Samples of the early window (≥ 4).
    pub min_points: usize,
}

impl Default for MdHaffOptions {
    /// 5 collisions per particle, ε = 0.02, 8 samples.
    fn default() -> Self {
        Self {
            transient: 5.0,
            threshold: 0.02,
            min_points: 8,
        }
    }
}

/// The Haff analysis of one MD trace.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MdHaff {
    /// The homogeneous window, the fit on it and the departure time.
    pub homogeneous: HomogeneousFit,
    /// Collisions per particle at the start and end of the window.
    pub window_collisions: (f64, f64),
    /// Collisions per particle at the departure (None: homogeneous).
    pub departure_collisions: Option<f64>,
    /// The MD's collision frequency per √T over the window (ω/√T).
    #[serde(deserialize_with = "granular_similarity::estimate::f64_or_nan")]
    pub omega_over_sqrt_t: f64,
    /// The late regime after the departure (None if homogeneous or too short).
    pub late: Option<LateDecay>,
}

impl MdHaff {
    /// Kinetic theory with the MD's own collision frequency:
    /// A = (ζ/ω)(ω/√T), ζ/ω to first Sonine order with the van Noije–Ernst a2
    /// (docs/CONVENTIONS.md: ζ/ω ≈ (1−r²)(1 + 3a2/16)/(d(1 − a2/16))).
    pub fn chaos_a(&self, dim: usize, restitution: f64) -> f64 {
        let a2 = theory::a2_hcs_vne(dim, restitution);
        theory::zeta_over_omega(dim, restitution, a2) * self.omega_over_sqrt_t
    }
}

/// Analyses an MD trace: its samples with T > 0 (see [`haff_regime`]).
pub fn md_haff(trace: &TemperatureTrace, opts: &MdHaffOptions) -> Result<MdHaff, StudyError> {
    let pts: Vec<_> = trace
        .samples
        .iter()
        .filter(|s| s.temperature > 0.0)
        .collect();
    let t: Vec<f64> = pts.iter().map(|s| s.t).collect();
    let temp: Vec<f64> = pts.iter().map(|s| s.temperature).collect();
    let tau: Vec<f64> = pts.iter().map(|s| s.collisions_per_particle).collect();
    haff_regime(&t, &temp, &tau, opts)
}

/// Analyses samples (t, T, τ) of a cooling run (τ the collisions per
/// particle): the window starts at the first sample with τ ≥
/// `opts.transient`.
pub fn haff_regime(
    t: &[f64],
    temp: &[f64],
    tau: &[f64],
    opts: &MdHaffOptions,
) -> Result<MdHaff, StudyError> {
    if tau.len() != t.len() {
        return Err(ParameterError::Inconsistent(format!(
            "{} times but {} collision counts",
            t.len(),
            tau.len()
        ))
        .into());
    }
    let t_start = tau
        .iter()
        .position(|&c| c >= opts.transient)
        .map(|i| t[i])
        .ok_or_else(|| {
            ParameterError::Inconsistent(format!(
                "the run ends before the transient of {} collisions per particle: no Haff fit",
                opts.transient
            ))
        })?;
    let h = homogeneous_fit(
        t,
        temp,
        &HomogeneousOptions {
            t_start,
            threshold: opts.threshold,
            min_points: opts.min_points,
            window_systematic: true,
        },
    )?;
    let (i0, i1) = h.window;
    let omega = omega_over_sqrt_t(t, temp, tau, i0, i1)?;
    let late = h.departure_time.and_then(|td| late_decay(t, temp, td).ok());
    Ok(MdHaff {
        window_collisions: (tau[i0], tau[i1]),
        departure_collisions: h.departure_index.map(|i| tau[i]),
        omega_over_sqrt_t: omega,
        late,
        homogeneous: h,
    })
}
