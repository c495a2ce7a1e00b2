//! Kinetic-theory predictions, all in the conventions of CONVENTIONS.md.
//!
//! Every formula cites its source; "first Sonine order" results are
//! approximations (the DSMC is the exact solver), the inelastic Maxwell model
//! (IMM) results are exact.

use crate::enskog::GasProperties;
use crate::error::{check, ParameterError};
use statrs::function::gamma::{gamma, ln_gamma};
use std::f64::consts::PI;

/// β1 = π^{(d−1)/2}/Γ((d+1)/2): the angular integral ∫(ĝ·σ̂)Θ(ĝ·σ̂)dσ̂
/// (2 in d = 2, π in d = 3).
pub fn beta1(d: usize) -> f64 {
    PI.powf((d as f64 - 1.0) / 2.0) / gamma((d as f64 + 1.0) / 2.0)
}

/// Maxwellian collision frequency per particle (CONVENTIONS.md):
/// ω0 = (2π^{(d−1)/2}/Γ(d/2)) nχσ^{d−1} √(T/m).
pub fn omega0(gas: &GasProperties, temperature: f64) -> f64 {
    let d = gas.dim() as f64;
    2.0 * PI.powf((d - 1.0) / 2.0) / gamma(d / 2.0)
        * gas.rate_prefactor()
        * (temperature / gas.mass()).sqrt()
}

/// Cooling rate to first Sonine order, dT/dt = −ζT (CONVENTIONS.md):
/// ζ = (1 − r²) ω0 (1 + 3a2/16)/d.
pub fn zeta(gas: &GasProperties, r: f64, temperature: f64, a2: f64) -> f64 {
    (1.0 - r * r) * omega0(gas, temperature) * (1.0 + 3.0 * a2 / 16.0) / gas.dim() as f64
}

/// Haff constant A of dT/dt = −A T^{3/2} (the paper's Eq. hydone), A = ζ/√T:
/// d = 2 A = √π(1−r²)nχσ(1+3a2/16)/√m; d = 3 A = (4√π/3)(1−r²)nχσ²(1+3a2/16)/√m.
pub fn haff_a(gas: &GasProperties, r: f64, a2: f64) -> f64 {
    zeta(gas, r, 1.0, a2)
}

/// Haff's law T(t) = T0 [1 + (t/2) A √T0]^{−2} (the paper's Eq. tempone).
pub fn haff_temperature(t: f64, t0: f64, a: f64) -> f64 {
    let x = 1.0 + 0.5 * t * a * t0.sqrt();
    t0 / (x * x)
}

/// Cooling per collision in the HCS, ζ/ω ≈ (1−r²)(1 + 3a2/16)/(d(1 − a2/16))
/// (CONVENTIONS.md): d ln T/dτ = −ζ/ω with τ the collisions per particle.
pub fn zeta_over_omega(d: usize, r: f64, a2: f64) -> f64 {
    (1.0 - r * r) * (1.0 + 3.0 * a2 / 16.0) / (d as f64 * (1.0 - a2 / 16.0))
}

/// Sonine coefficient a2 of the HCS, van Noije & Ernst (Granular Matter 1, 57, 1998):
/// a2 = 16(1−r)(1−2r²)/[9 + 24d − r(41 − 8d) + 30r²(1−r)].
pub fn a2_hcs_vne(d: usize, r: f64) -> f64 {
    let d = d as f64;
    16.0 * (1.0 - r) * (1.0 - 2.0 * r * r)
        / (9.0 + 24.0 * d - r * (41.0 - 8.0 * d) + 30.0 * r * r * (1.0 - r))
}

/// The alternative (Santos–Montanero-type) linearisation a2 = a2_vNE/(1 + a2_vNE)
/// (CONVENTIONS.md).
pub fn a2_hcs_alt(d: usize, r: f64) -> f64 {
    let a = a2_hcs_vne(d, r);
    a / (1.0 + a)
}

/// Sonine a2 of the white-noise driven steady state, van Noije & Ernst 1998:
/// a2 = 16(1−r)(1−2r²)/[73 + 56d − 3r(35 + 8d) + 30r²(1−r)].
pub fn a2_white_noise_vne(d: usize, r: f64) -> f64 {
    let d = d as f64;
    16.0 * (1.0 - r) * (1.0 - 2.0 * r * r)
        / (73.0 + 56.0 * d - 3.0 * r * (35.0 + 8.0 * d) + 30.0 * r * r * (1.0 - r))
}

/// Steady temperature of the white-noise thermostat, from m ξ0² = ζ(T) T
/// with ζ = A(a2) √T: T = (m ξ0²/A)^{2/3} (CONVENTIONS.md).
pub fn white_noise_temperature(gas: &GasProperties, r: f64, xi0_sq: f64, a2: f64) -> f64 {
    (gas.mass() * xi0_sq / haff_a(gas, r, a2)).powf(2.0 / 3.0)
}

/// Reduced cooling rate μ2 = (d/2) ζ/(nχσ^{d−1} v_T), v_T = √(2T/m), at first
/// Sonine order: μ2 = (1−r²)(1 + 3a2/16) π^{(d−1)/2}/(√2 Γ(d/2)).
pub fn mu2(d: usize, r: f64, a2: f64) -> f64 {
    let df = d as f64;
    (1.0 - r * r) * (1.0 + 3.0 * a2 / 16.0) * PI.powf((df - 1.0) / 2.0)
        / (2f64.sqrt() * gamma(df / 2.0))
}

/// HCS tail slope β of f̃(c) ~ exp(−βc), β = dβ1/μ2 (CONVENTIONS.md; van
/// Noije & Ernst 1998, Esipov & Pöschel's ln φ ~ −√z/A).
pub fn tail_beta_hcs(d: usize, mu2: f64) -> f64 {
    d as f64 * beta1(d) / mu2
}

/// White-noise tail exponent β' of f̃(c) ~ exp(−β' c^{3/2}),
/// β' = (2/3)√(2dβ1/μ2) (CONVENTIONS.md).
pub fn tail_beta_white_noise(d: usize, mu2: f64) -> f64 {
    (2.0 / 3.0) * (2.0 * d as f64 * beta1(d) / mu2).sqrt()
}

/// Inelastic Maxwell model: exact cooling T(t) = T0 exp(−(1−r²)ωt/(2d)).
pub fn imm_temperature(d: usize, r: f64, omega: f64, t0: f64, t: f64) -> f64 {
    t0 * (-(1.0 - r * r) * omega * t / (2.0 * d as f64)).exp()
}

/// Inelastic Maxwell model: exact a2 of the scaling state,
/// a2 = 6(1−r)²/[4d − 7 + 3r(2 − r)] (Ernst & Brito 2002; Santos 2003).
pub fn imm_a2(d: usize, r: f64) -> f64 {
    6.0 * (1.0 - r).powi(2) / (4.0 * d as f64 - 7.0 + 3.0 * r * (2.0 - r))
}

/// ₂F₁(−s, ½; c; x) by its power series, for s ≥ 0, c > 0, 0 ≤ x < 1.
fn hyp2f1_neg_s(s: f64, c: f64, x: f64) -> f64 {
    let mut term = 1.0;
    let mut sum = 1.0;
    for k in 0..50_000_000u64 {
        let k = k as f64;
        term *= (k - s) * (k + 0.5) / ((k + c) * (k + 1.0)) * x;
        sum += term;
        if term == 0.0 || term.abs() < 1e-17 * sum.abs() {
            break;
        }
    }
    sum
}

/// IMM eigenvalue λ_s of the s-th moment (CONVENTIONS.md; Ernst & Brito 2002):
/// λ_s = 1 − ₂F₁(−s, ½; d/2; 1−q²) − p^{2s} Γ(s+½)Γ(d/2)/(√π Γ(s+d/2)),
/// p = (1+r)/2, q = 1 − p.
pub fn imm_lambda(d: usize, r: f64, s: f64) -> f64 {
    let p = 0.5 * (1.0 + r);
    let q = 1.0 - p;
    let c = d as f64 / 2.0;
    let f = hyp2f1_neg_s(s, c, 1.0 - q * q);
    let g = (2.0 * s * p.ln() + ln_gamma(s + 0.5) + ln_gamma(c) - 0.5 * PI.ln() - ln_gamma(s + c))
        .exp();
    1.0 - f - g
}

/// IMM power-law tail f̃ ~ c^{−(d+a)}: returns a = 2s0, with s0 > 1 the root of
/// λ_s = s λ1, λ1 = (1−r²)/(2d) (Ernst & Brito 2002; CONVENTIONS.md).
///
/// Errors for r outside (0, 1) (r = 1 has no power-law tail).
pub fn imm_tail_exponent(d: usize, r: f64) -> Result<f64, ParameterError> {
    check(
        "restitution",
        r,
        |r| r > 0.0 && r < 1.0,
        "in (0, 1) for a power-law tail",
    )?;
    let lambda1 = (1.0 - r * r) / (2.0 * d as f64);
    let h = |s: f64| imm_lambda(d, r, s) - s * lambda1;
    // h(1) = 0; h > 0 just above 1 and < 0 for large s. Bracket, then bisect.
    let mut lo = 1.0 + 1e-6;
    if h(lo) <= 0.0 {
        lo = 1.0 + 1e-3;
    }
    let mut hi = 2.0;
    while h(hi) > 0.0 {
        lo = hi;
        hi *= 2.0;
        if hi > 1e7 {
            return Err(ParameterError::Inconsistent(format!(
                "no IMM tail root found below s = 1e7 for r = {r}"
            )));
        }
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if h(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-13 * hi {
            break;
        }
    }
    Ok(lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn omega_and_haff_closed_forms() {
        for d in [2, 3] {
            let gas = GasProperties::dilute(d, 0.7, 1.3, 2.0).unwrap();
            let t = 1.7;
            let closed = if d == 2 {
                2.0 * PI.sqrt() * 0.7 * 1.3 * (t / 2.0f64).sqrt()
            } else {
                4.0 * PI.sqrt() * 0.7 * 1.3 * 1.3 * (t / 2.0f64).sqrt()
            };
            assert_relative_eq!(omega0(&gas, t), closed, max_relative = 1e-14);
            let a = if d == 2 {
                PI.sqrt() * (1.0 - 0.81) * 0.7 * 1.3 / 2f64.sqrt()
            } else {
                4.0 * PI.sqrt() / 3.0 * (1.0 - 0.81) * 0.7 * 1.69 / 2f64.sqrt()
            };
            assert_relative_eq!(haff_a(&gas, 0.9, 0.0), a, max_relative = 1e-14);
        }
        assert_relative_eq!(beta1(2), 2.0, max_relative = 1e-14);
        assert_relative_eq!(beta1(3), PI, max_relative = 1e-14);
    }

    #[test]
    fn tail_betas_match_conventions() {
        let r: f64 = 0.5;
        let a2 = a2_hcs_vne(3, r);
        let b3 = tail_beta_hcs(3, mu2(3, r, a2));
        let closed = 3.0 * (PI / 2.0).sqrt() / ((1.0 - r * r) * (1.0 + 3.0 * a2 / 16.0));
        assert_relative_eq!(b3, closed, max_relative = 1e-13);
        let a2 = a2_hcs_vne(2, r);
        let b2 = tail_beta_hcs(2, mu2(2, r, a2));
        let closed = 4.0 * (2.0 / PI).sqrt() / ((1.0 - r * r) * (1.0 + 3.0 * a2 / 16.0));
        assert_relative_eq!(b2, closed, max_relative = 1e-13);
    }

    #[test]
    fn a2_values() {
        // a2 ≈ −0.015 in 3D at r = 0.9 (issue text); sign change near r ≈ 0.70.
        assert_relative_eq!(a2_hcs_vne(3, 0.9), -0.992 / 68.13, max_relative = 1e-12);
        assert!(a2_hcs_vne(3, 0.71) < 0.0 && a2_hcs_vne(3, 0.70) > 0.0);
        assert_eq!(a2_hcs_vne(2, 1.0), 0.0);
        assert_eq!(imm_a2(3, 1.0), 0.0);
    }

    #[test]
    fn imm_lambda_first_moment_is_exact() {
        for d in [2, 3] {
            for r in [0.1, 0.5, 0.9] {
                assert_relative_eq!(
                    imm_lambda(d, r, 1.0),
                    (1.0 - r * r) / (2.0 * d as f64),
                    max_relative = 1e-12
                );
            }
        }
    }

    #[test]
    fn imm_tail_root_solves_equation() {
        // The root finder returns a root of λ_s = s λ1 above s = 1.
        for d in [2, 3] {
            for r in [0.1, 0.5, 0.8] {
                let a = imm_tail_exponent(d, r).unwrap();
                let s0 = a / 2.0;
                assert!(s0 > 1.0);
                let l1 = (1.0 - r * r) / (2.0 * d as f64);
                assert!((imm_lambda(d, r, s0) - s0 * l1).abs() < 1e-9);
            }
        }
        assert!(imm_tail_exponent(3, 1.0).is_err());
    }
}
