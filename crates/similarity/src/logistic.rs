//! Logistic regression for phase boundaries: where does a binary label
//! (e.g. "clustered") switch on in a plane of two log-scaled parameters?
//!
//! The model is P(y = 1 | u, v) = 1/(1 + e^{−(β0 + β1 u + β2 v)}); its 50 %
//! line β0 + β1 u + β2 v = 0 is the boundary. With u = ln X and
//! v = ln(1 − r) it is the power law 1 − r = C X^p, p = −β1/β2,
//! C = exp(−β0/β2).
//!
//! Phase-diagram data are often (almost) perfectly separable, where the
//! maximum-likelihood estimate does not exist (|β| → ∞). The fit therefore
//! maximises Firth's penalised likelihood ln L + ½ ln det I(β) (Firth,
//! Biometrika 80, 27, 1993; Heinze & Schemper, Stat. Med. 21, 2409, 2002),
//! which is finite for separable data and removes the O(1/n) bias. Errors
//! come from the bootstrap over the observations (resampled with
//! replacement, refitted; the standard deviation of the refitted p and C).

use crate::error::{insufficient, invalid, Result};
use crate::Estimate;
use rand::RngExt;
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// One observation: the two coordinates and the label.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// First coordinate (e.g. ln X).
    pub u: f64,
    /// Second coordinate (e.g. ln(1 − r)).
    pub v: f64,
    /// The label.
    pub y: bool,
}

fn det3(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let d = det3(&a);
    if !d.is_finite() || d.abs() < 1e-300 {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut m = a;
        for i in 0..3 {
            m[i][k] = b[i];
        }
        *xk = det3(&m) / d;
    }
    Some(x)
}

fn inverse3(a: [[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let mut inv = [[0.0; 3]; 3];
    for k in 0..3 {
        let mut e = [0.0; 3];
        e[k] = 1.0;
        let c = solve3(a, e)?;
        for i in 0..3 {
            inv[i][k] = c[i];
        }
    }
    Some(inv)
}

/// Firth-penalised logistic regression of y on (1, u, v): β = (β0, β1, β2).
pub fn firth_logistic(obs: &[Observation]) -> Result<[f64; 3]> {
    if obs.len() < 4 {
        return Err(insufficient(format!(
            "a boundary fit needs ≥ 4 observations, got {}",
            obs.len()
        )));
    }
    if obs.iter().any(|o| !(o.u.is_finite() && o.v.is_finite())) {
        return Err(invalid("observations must have finite coordinates"));
    }
    let ones = obs.iter().filter(|o| o.y).count();
    if ones == 0 || ones == obs.len() {
        return Err(insufficient("both labels must occur for a boundary"));
    }
    let x: Vec<[f64; 3]> = obs.iter().map(|o| [1.0, o.u, o.v]).collect();
    let mut beta = [0.0; 3];
    let penalised = |b: &[f64; 3]| -> Option<f64> {
        let mut ll = 0.0;
        let mut info = [[0.0; 3]; 3];
        for (xi, o) in x.iter().zip(obs) {
            let eta = b[0] * xi[0] + b[1] * xi[1] + b[2] * xi[2];
            // ln p = −ln(1 + e^{−η}), ln(1 − p) = −ln(1 + e^{η})
            ll -= if o.y {
                (-eta).exp().ln_1p()
            } else {
                eta.exp().ln_1p()
            };
            let p = 1.0 / (1.0 + (-eta).exp());
            let w = p * (1.0 - p);
            for a in 0..3 {
                for c in 0..3 {
                    info[a][c] += w * xi[a] * xi[c];
                }
            }
        }
        let det = det3(&info);
        (det > 0.0 && det.is_finite()).then(|| ll + 0.5 * det.ln())
    };
    let mut current = penalised(&beta).ok_or_else(|| insufficient("singular design"))?;
    for _ in 0..200 {
        let mut info = [[0.0; 3]; 3];
        let mut p = Vec::with_capacity(obs.len());
        for xi in &x {
            let eta = beta[0] * xi[0] + beta[1] * xi[1] + beta[2] * xi[2];
            let pi = 1.0 / (1.0 + (-eta).exp());
            let w = pi * (1.0 - pi);
            for a in 0..3 {
                for c in 0..3 {
                    info[a][c] += w * xi[a] * xi[c];
                }
            }
            p.push(pi);
        }
        let inv = inverse3(info).ok_or_else(|| insufficient("singular information matrix"))?;
        // modified score: Σ (y − p + h (½ − p)) x, h the leverages
        let mut score = [0.0; 3];
        for ((xi, o), &pi) in x.iter().zip(obs).zip(&p) {
            let w = pi * (1.0 - pi);
            let mut q = 0.0;
            for a in 0..3 {
                for c in 0..3 {
                    q += xi[a] * inv[a][c] * xi[c];
                }
            }
            let h = w * q;
            let r = f64::from(u8::from(o.y)) - pi + h * (0.5 - pi);
            for a in 0..3 {
                score[a] += r * xi[a];
            }
        }
        let mut step = [0.0; 3];
        for a in 0..3 {
            for c in 0..3 {
                step[a] += inv[a][c] * score[c];
            }
        }
        // step halving on the penalised likelihood
        let mut t = 1.0;
        let mut accepted = false;
        for _ in 0..30 {
            let trial = [
                beta[0] + t * step[0],
                beta[1] + t * step[1],
                beta[2] + t * step[2],
            ];
            if let Some(val) = penalised(&trial) {
                if val >= current - 1e-12 {
                    beta = trial;
                    current = val;
                    accepted = true;
                    break;
                }
            }
            t *= 0.5;
        }
        let size = (step[0].abs() + step[1].abs() + step[2].abs()) * t;
        if !accepted || size < 1e-10 {
            break;
        }
    }
    Ok(beta)
}

/// A fitted power-law boundary v = ln C + p u (1 − r = C X^p).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PowerLawBoundary {
    /// The exponent p = −β1/β2 (bootstrap standard error).
    pub exponent: Estimate,
    /// The prefactor C = exp(−β0/β2) (bootstrap standard error).
    pub prefactor: Estimate,
    /// ln C (bootstrap standard error of ln C: C is known to a factor
    /// e^{±stderr}, also where the error of C exceeds C).
    pub log_prefactor: Estimate,
    /// Observations used.
    pub observations: usize,
    /// Bootstrap resamples that gave a finite boundary.
    pub resamples: usize,
    /// β of the fit on all observations.
    pub beta: [f64; 3],
}

fn boundary_of(b: &[f64; 3]) -> Option<(f64, f64)> {
    if b[2].abs() < 1e-12 {
        return None;
    }
    let p = -b[1] / b[2];
    let c = (-b[0] / b[2]).exp();
    (p.is_finite() && c.is_finite()).then_some((p, c))
}

/// Fits the boundary and bootstraps its errors (`resamples` ≥ 20, seeded).
pub fn power_law_boundary(
    obs: &[Observation],
    resamples: usize,
    seed: u64,
) -> Result<PowerLawBoundary> {
    if resamples < 20 {
        return Err(invalid(format!(
            "bootstrap needs ≥ 20 resamples, got {resamples}"
        )));
    }
    let beta = firth_logistic(obs)?;
    let (p, c) = boundary_of(&beta).ok_or_else(|| {
        insufficient("the fitted boundary does not depend on the second coordinate")
    })?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut ps = Vec::with_capacity(resamples);
    let mut cs = Vec::with_capacity(resamples);
    let mut sample = Vec::with_capacity(obs.len());
    for _ in 0..resamples {
        sample.clear();
        for _ in 0..obs.len() {
            sample.push(obs[rng.random_range(0..obs.len())]);
        }
        if let Some((bp, bc)) = firth_logistic(&sample).ok().as_ref().and_then(boundary_of) {
            ps.push(bp);
            cs.push(bc);
        }
    }
    let sd = |v: &[f64]| -> f64 {
        if v.len() < 2 {
            return f64::NAN;
        }
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
    };
    let log_cs: Vec<f64> = cs.iter().map(|c| c.ln()).collect();
    Ok(PowerLawBoundary {
        exponent: Estimate::new(p, sd(&ps)),
        prefactor: Estimate::new(c, sd(&cs)),
        log_prefactor: Estimate::new(c.ln(), sd(&log_cs)),
        observations: obs.len(),
        resamples: ps.len(),
        beta,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Labels drawn from a known boundary v = ln 2 − 2u with a soft edge:
    /// the fit recovers p = −2, C = 2 within its bootstrap errors, and a
    /// boundary of slope −1 is rejected.
    #[test]
    fn recovers_a_known_boundary() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut obs = Vec::new();
        for i in 0..12 {
            for j in 0..12 {
                let u = 0.2 * i as f64;
                let v = -4.0 + 0.4 * j as f64;
                let margin = v - (2f64.ln() - 2.0 * u);
                let p = 1.0 / (1.0 + (-3.0 * margin).exp());
                for _ in 0..2 {
                    obs.push(Observation {
                        u,
                        v,
                        y: rng.random::<f64>() < p,
                    });
                }
            }
        }
        let b = power_law_boundary(&obs, 100, 1).unwrap();
        assert!(b.exponent.sigmas_from(-2.0) < 3.0, "{b:?}");
        assert!(b.exponent.sigmas_from(-1.0) > 5.0, "{b:?}");
        assert!(b.prefactor.sigmas_from(2.0) < 3.0, "{b:?}");
    }

    #[test]
    fn separable_data_give_a_finite_boundary() {
        // perfectly separated by v = −u: the MLE does not exist, Firth's does
        let mut obs = Vec::new();
        for i in 0..6 {
            for j in 0..6 {
                let (u, v) = (i as f64, -(j as f64));
                obs.push(Observation {
                    u,
                    v,
                    y: v > -u + 0.5,
                });
            }
        }
        let b = firth_logistic(&obs).unwrap();
        assert!(b.iter().all(|x| x.is_finite()));
        let (p, _) = boundary_of(&b).unwrap();
        assert!((p + 1.0).abs() < 0.3, "p = {p}");
        assert!(firth_logistic(&obs[..3]).is_err());
        let all_one: Vec<_> = obs.iter().map(|o| Observation { y: true, ..*o }).collect();
        assert!(firth_logistic(&all_one).is_err());
    }
}
