//! The analysis of a steady-state run: the replicas' accumulators merged
//! in replica order into a2, a3, the cooling rate, A, the energy balance,
//! φ(z), the tail fits, the asymptote and the theory values.

use super::observer::ReplicaData;
use super::run::DeepRun;
use super::{HcsDrive, HcsResult, HcsStudy, HcsTheory, Model, TailResult};
use crate::deep::{self, DeepAcc};
use crate::StudyError;
use granular_kinetics::theory;
use granular_similarity::cooling::mu2_from_reduced_haff_a;
use granular_similarity::sonine::{sonine, sonine_robust};
use granular_similarity::stats::jackknife;
use granular_similarity::tail::{
    asymptote, asymptote_jackknife, fit_exponential_tail, fit_power_tail, fit_stretched_tail,
    local_slope, AsymptoteOptions, TailFit, TailWindow,
};
use granular_similarity::{Estimate, PhiTable, SimilarityError};

impl HcsStudy {
    pub(super) fn analyse(
        &self,
        reps: Vec<ReplicaData>,
        deep_data: Option<(Vec<DeepAcc>, DeepRun, f64)>,
    ) -> Result<HcsResult, StudyError> {
        let d = self.gas.dim();
        let df = d as f64;
        let r = self.restitution;
        let mut it = reps.into_iter();
        let first = it.next().expect("at least one replica");
        let mut hist = first.hist;
        let mut cool = first.cool;
        let mut blocks = first.blocks;
        let mut counts = first.counts;
        let mut sampling_seconds = first.seconds;
        for rep in it {
            hist.merge(rep.hist)?;
            cool.merge(rep.cool)?;
            blocks.extend(rep.blocks);
            counts.collisions += rep.counts.collisions;
            counts.candidates += rep.counts.candidates;
            counts.collisions_per_particle += rep.counts.collisions_per_particle;
            sampling_seconds += rep.seconds;
        }
        counts.snapshots = hist.snapshots();
        counts.samples = hist.samples();
        let plain = sonine(&hist)?;
        let son = match self.model {
            Model::HardSphere => plain.clone(),
            Model::Maxwell => sonine_robust(&hist, None)?,
        };
        counts.blocks = son.blocks;
        let mut cooling = cool.estimate()?;
        if self.model == Model::Maxwell {
            // the Maxwell model collides at the fixed ω0(T0), whatever T is:
            // a collision frequency per √T means nothing for it (NaN: null)
            cooling.omega_over_sqrt_t = Estimate::new(f64::NAN, f64::NAN);
        }
        let direct = hist.phi()?;
        let deep = match deep_data {
            Some((accs, run, warmup)) => Some(deep::analyse(
                accs,
                &direct,
                &hist.jackknife_phi()?,
                deep::DeepSetup {
                    levels: run.levels,
                    partner_z: run.partner_z,
                    warmup,
                    roots: self.deep.as_ref().map_or(0, |d| d.tracers),
                    cap: run.cap,
                    short_blocks: run.short_blocks,
                },
            )?),
            None => None,
        };
        // the tail analyses use the deep φ when there is one
        let phi = deep.as_ref().map_or(&direct, |d| &d.phi);
        let white = matches!(self.drive, HcsDrive::WhiteNoise { .. });
        let nan = Estimate::new(f64::NAN, f64::NAN);
        let k = self.gas.rate_prefactor();
        let (haff_a, haff_a_reduced) = match self.model {
            Model::HardSphere => (
                cooling.haff_a,
                Estimate::new(cooling.haff_a.value / k, cooling.haff_a.stderr / k),
            ),
            Model::Maxwell => (nan, nan),
        };
        // temperature and energy balance from the block sums
        // rows: [snapshots, ΣT, Δt, E_diss, E_inj]
        let rows: Vec<Vec<f64>> = blocks.iter().map(|b| b.to_vec()).collect();
        let (temperature, zeta_t, injection) = if white && rows.len() >= 2 {
            let t = jackknife(&rows, |s| s[1] / s[0])?;
            let zt = jackknife(&rows, |s| 2.0 / df * s[3] / s[2])?;
            let inj = jackknife(&rows, |s| 2.0 / df * s[4] / s[2])?;
            (t, zt, inj)
        } else if white {
            (nan, nan, nan)
        } else {
            (Estimate::new(self.temperature, 0.0), nan, nan)
        };
        // tail
        let window = TailWindow {
            z_min: self.z_min,
            z_max: self.z_max,
            ..TailWindow::default()
        };
        let fit = match self.model {
            Model::HardSphere if self.z_min.is_none() => straight_exponential_tail(phi, &window),
            Model::HardSphere => fit_exponential_tail(phi, &window),
            Model::Maxwell => fit_power_tail(phi, &window),
        };
        let (tail, tail_error) = match fit {
            Ok(f) => {
                let (kind, slope, exponent) = match self.model {
                    Model::HardSphere => ("exponential", f.value, nan),
                    Model::Maxwell => ("power-law", nan, f.value),
                };
                let slope_3_2 = if white {
                    // same window as the √z fit (bins are selected by z)
                    let w32 = TailWindow {
                        z_min: Some(f.z_min),
                        z_max: Some(f.z_max),
                        ..window
                    };
                    fit_stretched_tail(phi, &w32, 1.5).map_or(nan, |t| t.value)
                } else {
                    nan
                };
                (
                    Some(TailResult {
                        kind: kind.into(),
                        fit: f,
                        slope,
                        exponent,
                        slope_3_2,
                    }),
                    None,
                )
            }
            Err(e) => (None, Some(e.to_string())),
        };
        let local_slopes = local_slope(
            phi,
            self.local_slope_half_width,
            &TailWindow {
                z_min: None,
                z_max: None,
                ..TailWindow::default()
            },
        )?;
        let depth = phi.depth(0.1);
        // the asymptote with its total error: windows of two decades of φ
        // when the deep sampler reaches below 10⁻¹⁰, else of one decade
        let decades = match depth {
            Some((_, p)) if p < 1e-10 => 2.0,
            _ => 1.0,
        };
        let options = AsymptoteOptions {
            decades,
            // the deep sampler's deepest bins are its noisiest (few
            // families): its windows take bins resolved to 10 %
            max_rel: if deep.is_some() { 0.1 } else { 0.3 },
            ..AsymptoteOptions::default()
        };
        // errors from the delete-one-block estimates of the same φ (the
        // bins of the deep tail are strongly correlated)
        let jackknife = match &deep {
            Some(d) => Some(d.jackknife.clone()),
            None => hist.jackknife_phi().ok(),
        };
        let fitted = match &jackknife {
            Some(jk) => asymptote_jackknife(phi, jk, self.tail_form(), &options),
            None => asymptote(phi, self.tail_form(), &options),
        };
        let (asymptote, asymptote_error) = match fitted {
            Ok(a) => (Some(a), None),
            Err(e) => (None, Some(e.to_string())),
        };
        let hs_hcs = self.model == Model::HardSphere && !white;
        let tail_prefactor_exponent = match asymptote.as_ref().and_then(|a| a.first) {
            Some(f) if hs_hcs => Estimate::new(-f.b1.value, f.b1.stderr),
            _ => nan,
        };
        // theory
        let a2m = son.a2.value;
        // the measured a3 enters A and ζ/ω linearly (a3/64; 0 if not finite)
        let a3m = if son.a3.value.is_finite() {
            son.a3.value
        } else {
            0.0
        };
        let theory = match self.model {
            Model::HardSphere => {
                let a2_vne = if white {
                    theory::a2_white_noise_vne(d, r)
                } else {
                    theory::a2_hcs_vne(d, r)
                };
                let mu2 = mu2_from_reduced_haff_a(d, haff_a_reduced);
                let mu2_first = theory::mu2(d, r, a2_vne);
                let beta = |m: f64| {
                    if white {
                        theory::tail_beta_white_noise(d, m)
                    } else {
                        theory::tail_beta_hcs(d, m)
                    }
                };
                let (a2_best, a3_best) = if white {
                    theory::a2_a3_white_noise_sonine(d, r)?
                } else {
                    theory::a2_a3_hcs_sonine(d, r)?
                };
                HcsTheory {
                    a2_vne,
                    a2_alt: if white {
                        f64::NAN
                    } else {
                        theory::a2_hcs_alt(d, r)
                    },
                    a2: a2_best,
                    a3: a3_best,
                    haff_a: theory::haff_a_sonine(&self.gas, r, a2m, a3m),
                    haff_a_vne: theory::haff_a(&self.gas, r, a2_vne),
                    zeta_over_omega: theory::zeta_over_omega_sonine(d, r, a2m, a3m),
                    tail_slope: if r < 1.0 { beta(mu2.value) } else { f64::NAN },
                    // β ∝ 1/μ2 (HCS), β' ∝ μ2^{−1/2} (white noise)
                    tail_slope_stderr: if r < 1.0 {
                        beta(mu2.value) * mu2.stderr / mu2.value * if white { 0.5 } else { 1.0 }
                    } else {
                        f64::NAN
                    },
                    tail_prefactor_exponent: if r < 1.0 && !white {
                        theory::tail_prefactor_exponent_hcs(d, r)
                    } else {
                        f64::NAN
                    },
                    tail_slope_first_order: if r < 1.0 { beta(mu2_first) } else { f64::NAN },
                    tail_exponent: f64::NAN,
                    temperature: if white {
                        theory::white_noise_temperature(&self.gas, r, self.xi0_sq(), a2m)
                    } else {
                        f64::NAN
                    },
                    mu2_measured: mu2,
                }
            }
            Model::Maxwell => {
                let exact = if white {
                    f64::NAN
                } else {
                    theory::imm_a2(d, r)
                };
                let zo = (1.0 - r * r) / (2.0 * df);
                HcsTheory {
                    a2_vne: exact,
                    a2_alt: f64::NAN,
                    a2: exact,
                    a3: f64::NAN,
                    haff_a: f64::NAN,
                    haff_a_vne: f64::NAN,
                    zeta_over_omega: zo,
                    tail_slope: f64::NAN,
                    tail_slope_stderr: f64::NAN,
                    tail_prefactor_exponent: f64::NAN,
                    tail_slope_first_order: f64::NAN,
                    tail_exponent: if white || r >= 1.0 {
                        f64::NAN
                    } else {
                        theory::imm_tail_exponent(d, r).unwrap_or(f64::NAN)
                    },
                    temperature: if white {
                        self.gas.mass() * self.xi0_sq() / (zo * self.omega())
                    } else {
                        f64::NAN
                    },
                    mu2_measured: nan,
                }
            }
        };
        Ok(HcsResult {
            samples: counts,
            a2: son.a2,
            a3: son.a3,
            sonine: son,
            a2_moments: plain.a2,
            haff_a,
            haff_a_reduced,
            zeta_over_omega: cooling.zeta_over_omega,
            cooling,
            temperature,
            zeta_t,
            injection,
            xi0_sq: self.xi0_sq(),
            phi: direct,
            tail,
            tail_error,
            local_slopes,
            depth,
            asymptote,
            asymptote_error,
            tail_prefactor_exponent,
            deep,
            theory,
            sampling_seconds,
        })
    }
}

/// The automatic window of the hard-sphere tail fit: the lowest z_min (a
/// significant bin at z ≥ 2) from which ln f̃ = c0 − β√z is a straight line
/// within the errors (χ²/dof ≤ 1.5 over ≥ 6 bins) up to the end of the
/// significant bins. The approach to the asymptote is curved (the local
/// slope rises towards β), so a window that starts too low biases β low;
/// if no such window exists, the similarity crate's default window is used.
fn straight_exponential_tail(phi: &PhiTable, w: &TailWindow) -> Result<TailFit, SimilarityError> {
    let default = fit_exponential_tail(phi, w);
    let candidates: Vec<f64> = phi
        .rows
        .iter()
        .filter(|r| {
            r.z >= 2.0
                && r.count >= w.min_count
                && r.phi > 0.0
                && r.stderr > 0.0
                && r.stderr <= w.max_rel * r.phi
        })
        .map(|r| r.z_lo)
        .collect();
    for z0 in candidates {
        let win = TailWindow {
            z_min: Some(z0),
            ..*w
        };
        match fit_exponential_tail(phi, &win) {
            Ok(f) if f.points >= 6 && f.chi2_per_dof <= 1.5 => return Ok(f),
            Ok(f) if f.points < 6 => break,
            Err(_) => break,
            _ => {}
        }
    }
    default
}
