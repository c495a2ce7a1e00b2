//! Synthetic samplers with known answers.
#![allow(dead_code)]

use rand::RngExt;
use rand_distr::{ChiSquared, Gamma, StandardNormal};
use rand_xoshiro::rand_core::SeedableRng;
pub use rand_xoshiro::Xoshiro256PlusPlus as Rng;

pub fn rng(seed: u64) -> Rng {
    Rng::seed_from_u64(seed)
}

pub fn maxwell_velocities<const D: usize>(rng: &mut Rng, n: usize) -> Vec<[f64; D]> {
    (0..n)
        .map(|_| {
            let mut v = [0.0; D];
            for x in v.iter_mut() {
                *x = rng.sample(StandardNormal);
            }
            v
        })
        .collect()
}

/// S2(x) = x²/2 − (d+2)x/2 + d(d+2)/8.
pub fn s2(d: f64, x: f64) -> f64 {
    x * x / 2.0 - (d + 2.0) * x / 2.0 + d * (d + 2.0) / 8.0
}

/// z from the density φ_M(z)(1 + a2 S2(z)) (a3 = 0), 0 ≤ a2 < 8/(d+2)
/// (positive density), exactly: with s = d/2 and g_k the Gamma(s + k)
/// density, φ = c0 g0 + c1 g1 + c2 g2, c0 = 1 + a2 d(d+2)/8,
/// c1 = −a2 d(d+2)/4, c2 = a2 d(d+2)/8; sample c0 g0 + c2 g2 and reject
/// with probability |c1| g1/(c0 g0 + c2 g2). Exact ⟨z⟩ = d/2.
pub fn sonine_z(rng: &mut Rng, d: usize, a2: f64, n: usize) -> Vec<f64> {
    assert!(a2 >= 0.0);
    let df = d as f64;
    let s = df / 2.0;
    let k = a2 * df * (df + 2.0) / 8.0;
    let (c0, c1, c2) = (1.0 + k, 2.0 * k, k);
    let g0 = Gamma::new(s, 1.0).unwrap();
    let g2 = Gamma::new(s + 2.0, 1.0).unwrap();
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let z: f64 = if rng.random::<f64>() * (c0 + c2) < c0 {
            rng.sample(g0)
        } else {
            rng.sample(g2)
        };
        let pos = c0 + c2 * z * z / (s * (s + 1.0));
        if rng.random::<f64>() * pos >= c1 * z / s {
            out.push(z);
        }
    }
    out
}

/// z = c² with c ~ Gamma(d, rate beta): f̃ ∝ e^{−βc} exactly.
pub fn exp_tail_z(rng: &mut Rng, d: usize, beta: f64, n: usize) -> Vec<f64> {
    let g = Gamma::new(d as f64, 1.0 / beta).unwrap();
    (0..n)
        .map(|_| {
            let c: f64 = rng.sample(g);
            c * c
        })
        .collect()
}

/// z = c² with c Pareto(1, a): f̃ ∝ c^{−(d+a)} exactly for c ≥ 1.
pub fn power_tail_z(rng: &mut Rng, a: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|_| {
            let u: f64 = 1.0 - rng.random::<f64>();
            u.powf(-2.0 / a)
        })
        .collect()
}

/// |v|² of a d-variate Student t with ν dof: f̃ ~ c^{−(d+ν)}, a2 = 2/(ν − 4).
pub fn student_z(rng: &mut Rng, d: usize, nu: f64, n: usize) -> Vec<f64> {
    let chi = ChiSquared::new(nu).unwrap();
    (0..n)
        .map(|_| {
            let w: f64 = rng.sample(chi);
            let mut g2 = 0.0;
            for _ in 0..d {
                let x: f64 = rng.sample(StandardNormal);
                g2 += x * x;
            }
            g2 * nu / w
        })
        .collect()
}

pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let s = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
    (m, s)
}

pub fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}
