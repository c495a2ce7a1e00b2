//! The analysis of a cooling run: the replica-averaged trace, the fit of
//! the cooling law (Haff's T^{−1/2} linear in t for hard spheres, ln T
//! linear in t for the Maxwell model) with replica-scatter errors, and the
//! theory it is compared with.

use super::{CoolingStudy, Model};
use crate::StudyError;
use granular_dsmc::{Sample, Trace};
use granular_kinetics::theory;
use granular_similarity::haff::fit_exponential_cooling;
use granular_similarity::haff::{FitStart, HaffErrors, HaffFit, HaffOptions, HaffTrace};
use granular_similarity::Estimate;
use granular_similarity::{fit_haff, fit_haff_replicas};
use serde::{Deserialize, Serialize};

/// One point of the replica-averaged trace.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TracePoint {
    /// Time (mean over replicas).
    pub t: f64,
    /// Collisions per particle (mean over replicas).
    pub collisions_per_particle: f64,
    /// Temperature (mean over replicas).
    pub temperature: f64,
    /// Standard error of the mean temperature (replica scatter; NaN — null in
    /// JSON — for one replica).
    pub temperature_stderr: f64,
    /// Sonine a2 (mean over replicas).
    pub a2: f64,
    /// Standard error of a2 (replica scatter).
    pub a2_stderr: f64,
}

/// The replica-averaged trace of a run and its counters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoolingTrace {
    /// The trace points (empty before the first sample).
    pub trace: Vec<TracePoint>,
    /// Accepted collisions, all replicas.
    pub collisions: u64,
    /// Candidate pairs, all replicas.
    pub candidates: u64,
}

/// Theory values for comparison.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoolingTheory {
    /// Hard spheres: Haff's A with the (1 + 3a2/16 + a3/64) correction using
    /// the *measured* a2 and a3 of the fit window
    /// ([`theory::haff_a_sonine`]). Maxwell model: NaN.
    pub haff_a: f64,
    /// Hard spheres: A with the van Noije–Ernst a2.
    pub haff_a_vne: f64,
    /// a2 of the HCS: van Noije–Ernst for hard spheres; exact for the Maxwell model.
    pub a2: f64,
    /// Maxwell model: the exact cooling rate (1 − r²)ω/(2d) of ln T; hard
    /// spheres: NaN.
    pub cooling_rate: f64,
}

impl CoolingTheory {
    /// What theory says without the measured a2 of a fit window (the
    /// theory of a run whose fit failed): for hard spheres the van
    /// Noije–Ernst a2 and A with it; for the Maxwell model the exact a2 and
    /// cooling rate (1 − r²)ω/(2d), ω = ω0(T0).
    pub fn without_fit(s: &CoolingStudy) -> Self {
        let d = s.gas.dim();
        let r = s.restitution;
        match s.model {
            Model::HardSphere => {
                let a2 = theory::a2_hcs_vne(d, r);
                Self {
                    haff_a: f64::NAN,
                    haff_a_vne: theory::haff_a(&s.gas, r, a2),
                    a2,
                    cooling_rate: f64::NAN,
                }
            }
            Model::Maxwell => {
                let omega = theory::omega0(&s.gas, s.init.temperature(s.gas.mass()));
                Self {
                    haff_a: f64::NAN,
                    haff_a_vne: f64::NAN,
                    a2: theory::imm_a2(d, r),
                    cooling_rate: (1.0 - r * r) * omega / (2.0 * d as f64),
                }
            }
        }
    }
}

/// What the standard errors of a [`CoolingFit`] are (docs/CONVENTIONS.md § 12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CoolingErrorKind {
    /// ≥ 2 replicas: the scatter of the replicas' fitted values divided by √K.
    ReplicaScatter,
    /// One replica: the increments estimator (mean slope over blocks of the
    /// trace) with a block-jackknife error; honest for the random walk of
    /// T^{−1/2} (or ln T) about the law, unlike a least-squares error.
    IncrementsJackknifeSingleTrace,
}

impl CoolingErrorKind {
    /// The serialised name (`"replica-scatter"`, `"increments-jackknife-single-trace"`).
    pub fn as_str(&self) -> &'static str {
        match self {
            CoolingErrorKind::ReplicaScatter => "replica-scatter",
            CoolingErrorKind::IncrementsJackknifeSingleTrace => "increments-jackknife-single-trace",
        }
    }
}

impl std::fmt::Display for CoolingErrorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Fit of the cooling law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoolingFit {
    /// Haff's A (hard spheres) with its standard error.
    pub a: Estimate,
    /// T0 of Haff's law (hard spheres) or of T0·exp(−γt) (Maxwell model);
    /// NaN for hard spheres when the window does not resolve it (it starts
    /// where T^{−1/2} ≫ T0^{−1/2}; see `granular_similarity::HaffFit::t0_resolved`).
    pub t0: Estimate,
    /// Hard spheres: the intercept T0^{−1/2} of the fitted line
    /// T^{−1/2} = T0^{−1/2} + (A/2) t, reported even when T0 is not resolved
    /// (NaN for the Maxwell model).
    #[serde(default = "nan_estimate")]
    pub t0_inv_sqrt: Estimate,
    /// Maxwell model: the fitted rate γ of ln T = ln T0 − γ t (NaN for hard spheres).
    pub cooling_rate: Estimate,
    /// Window of the fit.
    pub t_min: f64,
    /// End of the window.
    pub t_max: f64,
    /// What the standard errors are (serialised as `"replica-scatter"` or
    /// `"increments-jackknife-single-trace"`).
    pub error_kind: CoolingErrorKind,
    /// The measured a2 averaged over the fit window, with its replica error.
    pub a2_window: Estimate,
    /// The measured a3 averaged over the fit window, with its replica error.
    #[serde(default = "nan_estimate")]
    pub a3_window: Estimate,
}

/// NaN ± NaN (fields missing from older checkpoints).
pub(crate) fn nan_estimate() -> Estimate {
    Estimate::new(f64::NAN, f64::NAN)
}

/// Result of a cooling study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoolingResult {
    /// Replica-averaged trace.
    pub trace: Vec<TracePoint>,
    /// The fit.
    pub fit: CoolingFit,
    /// Theory values.
    pub theory: CoolingTheory,
    /// Accepted collisions, all replicas.
    pub collisions: u64,
    /// Candidate pairs, all replicas.
    pub candidates: u64,
}

fn mean_err(x: &[f64]) -> Estimate {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    if x.len() < 2 {
        // one replica: no scatter to estimate an error from
        return Estimate::new(m, f64::NAN);
    }
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0);
    Estimate::new(m, (v / n).sqrt())
}

fn haff_trace(samples: &[Sample]) -> Result<HaffTrace, StudyError> {
    Ok(HaffTrace::new(
        samples.iter().map(|s| s.time).collect(),
        samples.iter().map(|s| s.temperature).collect(),
    )?)
}

/// The replica average of the samples so far.
pub(crate) fn average(traces: &[Trace]) -> CoolingTrace {
    let npts = traces[0].samples.len();
    let trace: Vec<TracePoint> = (0..npts)
        .map(|k| {
            let col = |f: fn(&Sample) -> f64| -> Vec<f64> {
                traces.iter().map(|t| f(&t.samples[k])).collect()
            };
            let t = mean_err(&col(|s| s.time));
            let tau = mean_err(&col(|s| s.collisions_per_particle));
            let temp = mean_err(&col(|s| s.temperature));
            let a2 = mean_err(&col(|s| s.a2));
            TracePoint {
                t: t.value,
                collisions_per_particle: tau.value,
                temperature: temp.value,
                temperature_stderr: temp.stderr,
                a2: a2.value,
                a2_stderr: a2.stderr,
            }
        })
        .collect();
    let last = |f: fn(&Sample) -> u64| -> u64 {
        traces.iter().filter_map(|t| t.samples.last()).map(f).sum()
    };
    CoolingTrace {
        trace,
        collisions: last(|s| s.collisions),
        candidates: last(|s| s.candidates),
    }
}

pub(crate) fn analyse(
    study: &CoolingStudy,
    traces: Vec<Trace>,
) -> Result<CoolingResult, StudyError> {
    let d = study.gas.dim();
    let r = study.restitution;
    let npts = traces[0].samples.len();
    let CoolingTrace {
        trace,
        collisions,
        candidates,
    } = average(&traces);
    // the end of the averaged trace (on the collisions axis every replica
    // ends at its own time; the mean is the trace's last point)
    let t_last = trace.last().map_or(f64::NAN, |p| p.t);
    let opts = HaffOptions {
        start: match study.fit_start {
            Some(t) => FitStart::At(t),
            // automatic transient removal needs ≥ 3 points in each of ≥ 4
            // segments; the a2 transient from the Maxwellian start changes A
            // by 3a2/16 (1.6 % at d = 2, r = 0.5; a fixed 2 % floor never cut
            // it), so the tolerance is a quarter of that effect (and 3σ)
            None if npts >= 12 => FitStart::Auto {
                segments: (npts / 3).min(8),
                rel_tol: 0.25 * 3.0 / 16.0 * theory::a2_hcs_vne(d, r).abs(),
            },
            None => FitStart::At(0.0),
        },
        t_max: study.fit_end,
        ..HaffOptions::default()
    };
    // the window mean of a sample quantity (a2, a3), replica error
    let window_mean = |t_min: f64, t_max: f64, f: fn(&Sample) -> f64| -> Estimate {
        let per: Vec<f64> = traces
            .iter()
            .map(|tr| {
                let v: Vec<f64> = tr
                    .samples
                    .iter()
                    .filter(|s| s.time >= t_min && s.time <= t_max)
                    .map(f)
                    .collect();
                v.iter().sum::<f64>() / v.len().max(1) as f64
            })
            .collect();
        mean_err(&per)
    };
    match study.model {
        Model::HardSphere => {
            let hts: Vec<HaffTrace> = traces
                .iter()
                .map(|t| haff_trace(&t.samples))
                .collect::<Result<_, _>>()?;
            let (a, t0, b0, t_min, t_max, kind) = if hts.len() >= 2 {
                let f = fit_haff_replicas(&hts, &opts)?;
                // each replica's window ends at its own last sample (or at
                // --fit-end): report their mean, which is within the trace
                let t_max =
                    f.replicas.iter().map(|x| x.t_max).sum::<f64>() / f.replicas.len() as f64;
                (
                    f.a,
                    f.t0,
                    f.t0_inv_sqrt,
                    f.t_min,
                    t_max.min(t_last),
                    CoolingErrorKind::ReplicaScatter,
                )
            } else {
                // one trace: T^{-1/2} random-walks about Haff's line, so the
                // least-squares error is far too small; the increments
                // estimator with block-jackknife errors is honest for it
                let o = HaffOptions {
                    errors: HaffErrors::Increments {
                        blocks: 20.min(npts / 3).max(2),
                    },
                    ..opts
                };
                let f: HaffFit = fit_haff(&hts[0], &o)?;
                (
                    f.a,
                    f.t0,
                    f.t0_inv_sqrt,
                    f.t_min,
                    f.t_max,
                    CoolingErrorKind::IncrementsJackknifeSingleTrace,
                )
            };
            let a2w = window_mean(t_min, t_max, |s| s.a2);
            let a3w = window_mean(t_min, t_max, |s| s.a3);
            let a2_vne = theory::a2_hcs_vne(d, r);
            Ok(CoolingResult {
                trace,
                fit: CoolingFit {
                    a,
                    t0,
                    t0_inv_sqrt: b0,
                    cooling_rate: Estimate::new(f64::NAN, f64::NAN),
                    t_min,
                    t_max,
                    error_kind: kind,
                    a2_window: a2w,
                    a3_window: a3w,
                },
                theory: CoolingTheory {
                    haff_a: theory::haff_a_sonine(&study.gas, r, a2w.value, a3w.value),
                    haff_a_vne: theory::haff_a(&study.gas, r, a2_vne),
                    a2: a2_vne,
                    cooling_rate: f64::NAN,
                },
                collisions,
                candidates,
            })
        }
        Model::Maxwell => {
            // ln T = ln T0 − γ t exactly; fit each replica, combine by scatter.
            let t_min = study.fit_start.unwrap_or(0.0);
            let t_max = study.fit_end.unwrap_or(f64::INFINITY);
            let single = traces.len() < 2;
            let fits = traces
                .iter()
                .map(|tr| {
                    fit_exponential_cooling(
                        &haff_trace(&tr.samples)?,
                        Some(t_min),
                        study.fit_end,
                        // one trace: ln T random-walks, use the increments estimator
                        single.then_some(20.min(npts / 3).max(2)),
                    )
                    .map_err(StudyError::from)
                })
                .collect::<Result<Vec<_>, StudyError>>()?;
            let (rate, t0, kind) = if single {
                (
                    fits[0].rate,
                    fits[0].t0,
                    CoolingErrorKind::IncrementsJackknifeSingleTrace,
                )
            } else {
                let rates: Vec<f64> = fits.iter().map(|f| f.rate.value).collect();
                let t0s: Vec<f64> = fits.iter().map(|f| f.t0.value).collect();
                (
                    mean_err(&rates),
                    mean_err(&t0s),
                    CoolingErrorKind::ReplicaScatter,
                )
            };
            let omega = theory::omega0(&study.gas, study.init.temperature(study.gas.mass()));
            Ok(CoolingResult {
                trace,
                fit: CoolingFit {
                    a: Estimate::new(f64::NAN, f64::NAN),
                    t0,
                    t0_inv_sqrt: nan_estimate(),
                    cooling_rate: rate,
                    t_min,
                    t_max: t_max.min(t_last),
                    error_kind: kind,
                    a2_window: window_mean(t_min, t_max, |s| s.a2),
                    a3_window: window_mean(t_min, t_max, |s| s.a3),
                },
                theory: CoolingTheory {
                    haff_a: f64::NAN,
                    haff_a_vne: f64::NAN,
                    a2: theory::imm_a2(d, r),
                    cooling_rate: (1.0 - r * r) * omega / (2.0 * d as f64),
                },
                collisions,
                candidates,
            })
        }
    }
}
