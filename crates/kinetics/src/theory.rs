//! Kinetic-theory predictions, all in the conventions of docs/CONVENTIONS.md.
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

/// Maxwellian collision frequency per particle (docs/CONVENTIONS.md):
/// ω0 = (2π^{(d−1)/2}/Γ(d/2)) nχσ^{d−1} √(T/m).
pub fn omega0(gas: &GasProperties, temperature: f64) -> f64 {
    let d = gas.dim() as f64;
    2.0 * PI.powf((d - 1.0) / 2.0) / gamma(d / 2.0)
        * gas.rate_prefactor()
        * (temperature / gas.mass()).sqrt()
}

/// Cooling rate to first Sonine order, dT/dt = −ζT (docs/CONVENTIONS.md):
/// ζ = (1 − r²) ω0 (1 + 3a2/16)/d.
pub fn zeta(gas: &GasProperties, r: f64, temperature: f64, a2: f64) -> f64 {
    zeta_sonine(gas, r, temperature, a2, 0.0)
}

/// Cooling rate with the second and third Sonine coefficients, linear in
/// each: ζ = (1 − r²) ω0 (1 + 3a2/16 + a3/64)/d, the ⟨g³⟩ of a pair of
/// f = φ_M[1 + a2 S2 + a3 S3] to first order in a2 and a3 (the a3
/// coefficient 1/64 holds in d = 2 and 3; the a2² term, 9a2²/1024, is
/// dropped; Brilliantov & Pöschel, *Kinetic Theory of Granular Gases*, 2004,
/// ch. 7; checked against a quadrature in this module's tests).
pub fn zeta_sonine(gas: &GasProperties, r: f64, temperature: f64, a2: f64, a3: f64) -> f64 {
    (1.0 - r * r) * omega0(gas, temperature) * (1.0 + 3.0 * a2 / 16.0 + a3 / 64.0)
        / gas.dim() as f64
}

/// Haff constant A of dT/dt = −A T^{3/2} (the paper's Eq. hydone), A = ζ/√T:
/// d = 2 A = √π(1−r²)nχσ(1+3a2/16)/√m; d = 3 A = (4√π/3)(1−r²)nχσ²(1+3a2/16)/√m.
pub fn haff_a(gas: &GasProperties, r: f64, a2: f64) -> f64 {
    zeta(gas, r, 1.0, a2)
}

/// Haff's A with the a3 term: A = ζ/√T with [`zeta_sonine`].
pub fn haff_a_sonine(gas: &GasProperties, r: f64, a2: f64, a3: f64) -> f64 {
    zeta_sonine(gas, r, 1.0, a2, a3)
}

/// Haff's law T(t) = T0 [1 + (t/2) A √T0]^{−2} (the paper's Eq. tempone).
pub fn haff_temperature(t: f64, t0: f64, a: f64) -> f64 {
    let x = 1.0 + 0.5 * t * a * t0.sqrt();
    t0 / (x * x)
}

/// Cooling per collision in the HCS, ζ/ω ≈ (1−r²)(1 + 3a2/16)/(d(1 − a2/16))
/// (docs/CONVENTIONS.md): d ln T/dτ = −ζ/ω with τ the collisions per particle.
pub fn zeta_over_omega(d: usize, r: f64, a2: f64) -> f64 {
    zeta_over_omega_sonine(d, r, a2, 0.0)
}

/// ζ/ω with the a3 terms, linear in a2 and a3: the collision frequency
/// ω = ω0 (1 − a2/16 − a3/64) (the ⟨g⟩ of the pair, as for [`zeta_sonine`]),
/// ζ/ω = (1−r²)(1 + 3a2/16 + a3/64)/(d(1 − a2/16 − a3/64)).
pub fn zeta_over_omega_sonine(d: usize, r: f64, a2: f64, a3: f64) -> f64 {
    (1.0 - r * r) * (1.0 + 3.0 * a2 / 16.0 + a3 / 64.0) / (d as f64 * (1.0 - a2 / 16.0 - a3 / 64.0))
}

/// Sonine coefficient a2 of the HCS, van Noije & Ernst (Granular Matter 1, 57, 1998):
/// a2 = 16(1−r)(1−2r²)/[9 + 24d − r(41 − 8d) + 30r²(1−r)].
pub fn a2_hcs_vne(d: usize, r: f64) -> f64 {
    let d = d as f64;
    16.0 * (1.0 - r) * (1.0 - 2.0 * r * r)
        / (9.0 + 24.0 * d - r * (41.0 - 8.0 * d) + 30.0 * r * r * (1.0 - r))
}

/// The alternative (Santos–Montanero-type) linearisation a2 = a2_vNE/(1 + a2_vNE)
/// (docs/CONVENTIONS.md).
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
/// with ζ = A(a2) √T: T = (m ξ0²/A)^{2/3} (docs/CONVENTIONS.md).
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

/// HCS tail slope β of f̃(c) ~ exp(−βc), β = dβ1/μ2 (docs/CONVENTIONS.md; van
/// Noije & Ernst 1998, Esipov & Pöschel's ln φ ~ −√z/A).
pub fn tail_beta_hcs(d: usize, mu2: f64) -> f64 {
    d as f64 * beta1(d) / mu2
}

/// Fraction α = (1+r)(3−r)/4 of the normal part of a fast particle's
/// energy lost when it grazes a particle at rest: its speed goes from c' to
/// c'√(1 − αμ²), μ = ĉ'·σ̂ (from the collision rule of docs/CONVENTIONS.md).
pub fn grazing_loss_fraction(r: f64) -> f64 {
    (1.0 + r) * (3.0 - r) / 4.0
}

/// Prefactor exponent κ of the hard-sphere HCS tail f̃(c) ≈ B c^κ e^{−Ac},
/// A = dβ1/μ2, at leading order in 1/c: κ = S_{d−1}/(αβ1) − d, with
/// S_{d−1} = 2π^{(d−1)/2}/Γ((d−1)/2) (2 in d = 2, 2π in d = 3) and α of
/// [`grazing_loss_fraction`] — d = 2: κ = 1/α − 2; d = 3: κ = 2/α − 3
/// (r = 0.5: −0.933 and −0.867). Equivalently, the local slope approaches
/// A from above as −d ln f̃/dc = A − κ/c + O(c^{−2}).
///
/// Derivation (docs/TAILS.md): at large c the loss rate is β1c (exactly, to
/// O(1/c)), and the only gain of the same exponential order comes from
/// *grazing* collisions of slightly faster particles with the bath,
/// σ̂·v ∝ z^{−1/2} (Esipov & Pöschel, J. Stat. Phys. 86, 1385, 1997, who
/// note that these events make the gain O(z^{−1/2}) relative to the loss,
/// "up to a number"). Evaluating that gain with the bath at rest gives
/// S_{d−1}P(c)/(αA) for the speed density P ∝ c^{d−1}f̃, and the balance of
/// the O(c⁰) terms of the scaled equation (μ2/d)(cP)' = −β1cP + gain fixes
/// κ, independently of μ2. The O(c^{−2}) terms of the slope (bath
/// velocities, the finite grazing angle) are not included.
pub fn tail_prefactor_exponent_hcs(d: usize, r: f64) -> f64 {
    let df = d as f64;
    let s_dm1 = 2.0 * PI.powf((df - 1.0) / 2.0) / gamma((df - 1.0) / 2.0);
    s_dm1 / (grazing_loss_fraction(r) * beta1(d)) - df
}

/// White-noise tail exponent β' of f̃(c) ~ exp(−β' c^{3/2}),
/// β' = (2/3)√(2dβ1/μ2) (docs/CONVENTIONS.md).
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

/// IMM eigenvalue λ_s of the s-th moment (docs/CONVENTIONS.md; Ernst & Brito 2002):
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
/// λ_s = s λ1, λ1 = (1−r²)/(2d) (Ernst & Brito 2002; docs/CONVENTIONS.md).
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

/// IMM: the speed κ (units of ln z per collision per particle) at which the
/// power-law tail relaxes towards its stationary form: a transient of the
/// s-th moment decays as exp(−(λ_s − sλ1)τ), so near the root s0 the
/// density at z relaxes as exp((s0 − s)(ln z − κτ)) with
/// κ = −d(λ_s − sλ1)/ds at s = s0 (central difference): the tail is
/// stationary up to z once κτ ≳ ln z. A derived rate (the moment
/// eigenvalues are those of Ernst & Brito 2002).
pub fn imm_front_speed(d: usize, r: f64) -> Result<f64, ParameterError> {
    let s0 = 0.5 * imm_tail_exponent(d, r)?;
    let lambda1 = (1.0 - r * r) / (2.0 * d as f64);
    let h = 1e-4 * s0;
    let g = |s: f64| imm_lambda(d, r, s) - s * lambda1;
    Ok(-(g(s0 + h) - g(s0 - h)) / (2.0 * h))
}

/// Gauss–Legendre nodes and weights on [a, b] (Newton iteration on P_n).
fn gauss_legendre(n: usize, a: f64, b: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    let (m, h) = (0.5 * (b + a), 0.5 * (b - a));
    for i in 0..n {
        let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let k = k as f64;
                let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
                p0 = p1;
                p1 = p2;
            }
            dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        out.push((m + h * x, h * 2.0 / ((1.0 - x * x) * dp * dp)));
    }
    out
}

/// Sonine polynomial S2(x) = x²/2 − (d+2)x/2 + d(d+2)/8 (docs/CONVENTIONS.md).
pub fn sonine_s2(d: usize, x: f64) -> f64 {
    let d = d as f64;
    x * x / 2.0 - (d + 2.0) * x / 2.0 + d * (d + 2.0) / 8.0
}

/// Sonine polynomial S3(x) = −x³/6 + (d+4)x²/4 − (d+2)(d+4)x/8 + d(d+2)(d+4)/48
/// (the Laguerre polynomial L₃^{(d/2−1)}, same sign convention as S2).
pub fn sonine_s3(d: usize, x: f64) -> f64 {
    let d = d as f64;
    -x * x * x / 6.0 + (d + 4.0) * x * x / 4.0 - (d + 2.0) * (d + 4.0) * x / 8.0
        + d * (d + 2.0) * (d + 4.0) / 48.0
}

/// Collisional moments of smooth inelastic hard spheres, linear in the Sonine
/// coefficients: μ_p = −∫ c₁^p I(f̃, f̃) dc₁ ≈ M_p0 + M_p2 a2 + M_p3 a3 for
/// f̃ = π^{−d/2} e^{−c²}(1 + a2 S2(c²) + a3 S3(c²)), products of Sonine
/// coefficients neglected. Returns `[[M_20, M_22, M_23], [M_40, …], [M_60, …]]`.
///
/// I is the reduced Boltzmann collision integral with unit prefactor,
/// I = ∫dc₂∫dσ̂ Θ(g·σ̂)(g·σ̂)[…], velocities in units of v_T = √(2T/m), so
/// that μ2 is the reduced cooling rate of [`mu2`] (M_20 + M_22 a2 equals it).
/// The definitions follow Brilliantov & Pöschel, *Kinetic Theory of Granular
/// Gases* (OUP 2004), ch. 9, and EPL 74, 424 (2006); the integrals are not
/// copied from there but evaluated here by quadrature over centre-of-mass and
/// relative velocities (Gauss–Legendre in the radii and polar cosines,
/// trapezoidal in the azimuth; the integrands are polynomial × Gaussian, so
/// the result is exact to ~1e-12).
pub fn collisional_moments_linear(d: usize, r: f64) -> Result<[[f64; 3]; 3], ParameterError> {
    crate::error::check_dim(d)?;
    check("restitution", r, |r| r > 0.0 && r <= 1.0, "in (0, 1]")?;
    let q = 0.5 * (1.0 + r);
    let rc = gauss_legendre(32, 0.0, 7.0); // |C|, weight e^{−2C²}
    let rg = gauss_legendre(40, 0.0, 14.0); // |g|, weight e^{−g²/2}
    let mut m = [[0.0; 3]; 3];
    let norm = PI.powf(-(d as f64));
    let mut add = |w: f64, c1: [f64; 3], c2: [f64; 3], gs: f64, sig: [f64; 3]| {
        let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let x1 = dot(&c1, &c1);
        let x2 = dot(&c2, &c2);
        let mut c1p = c1;
        let mut c2p = c2;
        for k in 0..3 {
            c1p[k] -= q * gs * sig[k];
            c2p[k] += q * gs * sig[k];
        }
        let y1 = dot(&c1p, &c1p);
        let y2 = dot(&c2p, &c2p);
        let weight = -0.5 * w * norm * (-x1 - x2).exp() * gs;
        let f = [
            1.0,
            sonine_s2(d, x1) + sonine_s2(d, x2),
            sonine_s3(d, x1) + sonine_s3(d, x2),
        ];
        let delta = [
            y1 + y2 - x1 - x2,
            y1 * y1 + y2 * y2 - x1 * x1 - x2 * x2,
            y1 * y1 * y1 + y2 * y2 * y2 - x1 * x1 * x1 - x2 * x2 * x2,
        ];
        for (p, dp) in delta.iter().enumerate() {
            for (k, fk) in f.iter().enumerate() {
                m[p][k] += weight * fk * dp;
            }
        }
    };
    if d == 3 {
        // g along ẑ (factor 4π g²); σ̂ = (√(1−s²), 0, s), s = cos θ ∈ [0, 1]
        // (azimuth of σ̂ fixed, factor 2π); C = C(√(1−u²)cos φ, √(1−u²) sin φ, u).
        let us = gauss_legendre(8, -1.0, 1.0);
        let ss = gauss_legendre(8, 0.0, 1.0);
        let nphi = 16;
        for &(cc, wc) in &rc {
            for &(g, wg) in &rg {
                for &(u, wu) in &us {
                    for &(s, ws) in &ss {
                        let sig = [(1.0 - s * s).sqrt(), 0.0, s];
                        for j in 0..nphi {
                            let ph = 2.0 * PI * j as f64 / nphi as f64;
                            let st = (1.0 - u * u).sqrt();
                            let c = [cc * st * ph.cos(), cc * st * ph.sin(), cc * u];
                            let c1 = [c[0], c[1], c[2] + 0.5 * g];
                            let c2 = [c[0], c[1], c[2] - 0.5 * g];
                            let w = 4.0
                                * PI
                                * g
                                * g
                                * wg
                                * 2.0
                                * PI
                                * ws
                                * cc
                                * cc
                                * wc
                                * wu
                                * (2.0 * PI / nphi as f64);
                            add(w, c1, c2, g * s, sig);
                        }
                    }
                }
            }
        }
    } else {
        // g along x̂ (factor 2π g); σ̂ = (cos θ, sin θ), θ ∈ (−π/2, π/2);
        // C = C(cos φ, sin φ).
        let ts = gauss_legendre(12, -0.5 * PI, 0.5 * PI);
        let nphi = 16;
        for &(cc, wc) in &rc {
            for &(g, wg) in &rg {
                for &(t, wt) in &ts {
                    let sig = [t.cos(), t.sin(), 0.0];
                    for j in 0..nphi {
                        let ph = 2.0 * PI * j as f64 / nphi as f64;
                        let c = [cc * ph.cos(), cc * ph.sin()];
                        let c1 = [c[0] + 0.5 * g, c[1], 0.0];
                        let c2 = [c[0] - 0.5 * g, c[1], 0.0];
                        let w = 2.0 * PI * g * wg * wt * cc * wc * (2.0 * PI / nphi as f64);
                        add(w, c1, c2, g * t.cos(), sig);
                    }
                }
            }
        }
    }
    Ok(m)
}

/// First-order (a2, a3) Sonine solution of the HCS, from the stationarity of
/// the scaled fourth and sixth moments, μ_p = (p/d) μ2 ⟨c^p⟩ for p = 4, 6, with
/// ⟨c⁴⟩ = d(d+2)(1 + a2)/4, ⟨c⁶⟩ = d(d+2)(d+4)(1 + 3a2 − a3)/8, the collisional
/// moments of [`collisional_moments_linear`], and everything linearised in
/// (a2, a3) — the scheme of Brilliantov & Pöschel, EPL 74, 424 (2006).
///
/// Verified (tests): with a3 ≡ 0 the same machinery reproduces
/// [`a2_hcs_vne`] exactly in d = 2 and 3; M_20 + M_22 a2 reproduces [`mu2`];
/// μ2's a3 coefficient is M_23/M_20 = 1/64 (BP 2006: μ2 ∝ 1 + 3a2/16 + a3/64);
/// the μ4, μ6 coefficients agree with an independent Monte Carlo evaluation.
/// Like vNE it is an approximation: the Sonine series breaks down at strong
/// dissipation (BP 2006); the DSMC is the exact solver. Cost: ~0.1 s (d = 3).
///
/// ```
/// use granular_kinetics::theory::a2_a3_hcs_sonine;
/// let (a2, a3) = a2_a3_hcs_sonine(3, 0.5)?;
/// assert!((a2 - 0.0450).abs() < 2e-4 && (a3 + 0.0177).abs() < 2e-4);
/// let (a2, _) = a2_a3_hcs_sonine(3, 0.9)?;
/// assert!((a2 + 0.0157).abs() < 2e-4); // vNE: −0.0146
/// # Ok::<(), granular_kinetics::ParameterError>(())
/// ```
pub fn a2_a3_hcs_sonine(d: usize, r: f64) -> Result<(f64, f64), ParameterError> {
    let m = collisional_moments_linear(d, r)?;
    let df = d as f64;
    let k4 = df + 2.0;
    let k6 = 3.0 * (df + 2.0) * (df + 4.0) / 4.0;
    let (m2, m4, m6) = (m[0], m[1], m[2]);
    // [A B; C D] (a2, a3) = (e, f)
    let a = m4[1] - k4 * (m2[1] + m2[0]);
    let b = m4[2] - k4 * m2[2];
    let e = k4 * m2[0] - m4[0];
    let c = m6[1] - k6 * (m2[1] + 3.0 * m2[0]);
    let dd = m6[2] - k6 * (m2[2] - m2[0]);
    let f = k6 * m2[0] - m6[0];
    let det = a * dd - b * c;
    if det == 0.0 || !det.is_finite() {
        return Err(ParameterError::Inconsistent(format!(
            "singular (a2, a3) system at r = {r}"
        )));
    }
    Ok(((e * dd - b * f) / det, (a * f - e * c) / det))
}

/// First-order (a2, a3) Sonine solution of the white-noise driven steady
/// state (the thermostat of [`white_noise_temperature`]): the velocity
/// diffusion (ξ0²/2)∇²_v f raises ⟨v^p⟩ at the rate
/// (ξ0²/2) p(p + d − 2)⟨v^{p−2}⟩, so stationarity against the collisional
/// moments of [`collisional_moments_linear`] reads
/// μ_p = μ2 p(p + d − 2)⟨c^{p−2}⟩/(2d): μ4 = (d + 2) μ2 and
/// μ6 = (3(d + 2)(d + 4)/4)(1 + a2) μ2, linearised in (a2, a3) as in
/// [`a2_a3_hcs_sonine`] (the scheme of Brilliantov & Pöschel, EPL 74, 424
/// (2006), here for the driven state; derived in this crate, not copied).
/// With a3 ≡ 0 it is [`a2_white_noise_vne`] exactly (tested).
///
/// ```
/// use granular_kinetics::theory::{a2_a3_white_noise_sonine, a2_white_noise_vne};
/// let (a2, a3) = a2_a3_white_noise_sonine(3, 0.5)?;
/// assert!(a2 > 0.0 && a3.abs() < a2);
/// assert!((a2 - a2_white_noise_vne(3, 0.5)).abs() < 0.1 * a2);
/// # Ok::<(), granular_kinetics::ParameterError>(())
/// ```
pub fn a2_a3_white_noise_sonine(d: usize, r: f64) -> Result<(f64, f64), ParameterError> {
    let m = collisional_moments_linear(d, r)?;
    let df = d as f64;
    let k4 = df + 2.0;
    let k6 = 3.0 * (df + 2.0) * (df + 4.0) / 4.0;
    let (m2, m4, m6) = (m[0], m[1], m[2]);
    // μ4 = k4 μ2; μ6 = k6 (1 + a2) μ2; linear in (a2, a3):
    // [A B; C D] (a2, a3) = (e, f)
    let a = m4[1] - k4 * m2[1];
    let b = m4[2] - k4 * m2[2];
    let e = k4 * m2[0] - m4[0];
    let c = m6[1] - k6 * (m2[1] + m2[0]);
    let dd = m6[2] - k6 * m2[2];
    let f = k6 * m2[0] - m6[0];
    let det = a * dd - b * c;
    if det == 0.0 || !det.is_finite() {
        return Err(ParameterError::Inconsistent(format!(
            "singular (a2, a3) system at r = {r}"
        )));
    }
    Ok(((e * dd - b * f) / det, (a * f - e * c) / det))
}

/// The white-noise a2 of the first Sonine order from the same collisional
/// moments: μ4 = (d + 2) μ2 with a3 ≡ 0 (for the test that
/// [`a2_a3_white_noise_sonine`]'s machinery reproduces vNE).
#[cfg(test)]
fn a2_white_noise_first_order(d: usize, r: f64) -> f64 {
    let m = collisional_moments_linear(d, r).unwrap();
    let k4 = d as f64 + 2.0;
    (k4 * m[0][0] - m[1][0]) / (m[1][1] - k4 * m[0][1])
}

/// Critical wave number of the shear (transverse velocity) mode of the
/// homogeneous cooling state: modes with k < k⊥ grow relative to the thermal
/// velocity, so a periodic box of side L > L_c = 2π/k⊥ leaves the HCS
/// (Goldhirsch & Zanetti, PRL 70, 1619, 1993; Brey, Ruiz-Montero & Cubero,
/// PRE 60, 3150, 1999).
///
/// Linearised Navier–Stokes hydrodynamics in the scaled velocity u/√T: the
/// shear mode grows at the rate ζ/2 − ν k², ν = η/(mn), hence
/// k⊥² = ζ/(2ν) = (m n² T/η0²) ζ*/(2η*), with the reduced quantities of
/// Brey, Dufty, Kim & Santos (PRE 58, 4638, 1998), first Sonine order:
/// η0 = ((d+2)Γ(d/2)/(8π^{(d−1)/2})) σ^{1−d} √(mT) (elastic Boltzmann
/// viscosity), ζ* = ((d+2)/(4d))(1 − r²)(1 + 3a2/16) (= ζ η0/(nT), the
/// ζ of docs/CONVENTIONS.md), η* = 1/(ν*_η − ζ*/2), ν*_η = (3/(4d))(1 − r + 2d/3)(1 + r).
/// The result does not depend on T. Dense gases: the collision frequency
/// (ν0, ζ) carries χ and the viscosity η0/χ (the kinetic part of the
/// Enskog viscosity), so k⊥ ∝ nχ; the collisional transfer of momentum
/// (Garzó & Dufty, PRE 59, 5895, 1999) is neglected — it raises the 2D
/// viscosity by ≈ 25 % at η = 0.1, i.e. lowers k⊥ by ≈ 10 %. a2 corrections
/// to ν*_η (< 1 % for |a2| < 0.05) are neglected too.
pub fn shear_critical_wavenumber(gas: &GasProperties, r: f64, a2: f64) -> f64 {
    let d = gas.dim() as f64;
    let sigma = gas.diameter();
    let eta0_per_sqrt_mt =
        (d + 2.0) * gamma(d / 2.0) / (8.0 * PI.powf((d - 1.0) / 2.0)) * sigma.powf(1.0 - d);
    let zeta_star = (d + 2.0) / (4.0 * d) * (1.0 - r * r) * (1.0 + 3.0 * a2 / 16.0);
    let nu_eta = 3.0 / (4.0 * d) * (1.0 - r + 2.0 * d / 3.0) * (1.0 + r);
    let eta_star = 1.0 / (nu_eta - 0.5 * zeta_star);
    gas.density() * gas.chi() / eta0_per_sqrt_mt * (zeta_star / (2.0 * eta_star)).sqrt()
}

/// The critical box side L_c = 2π/k⊥ of [`shear_critical_wavenumber`].
pub fn shear_critical_length(gas: &GasProperties, r: f64, a2: f64) -> f64 {
    2.0 * PI / shear_critical_wavenumber(gas, r, a2)
}

#[cfg(test)]
mod tests {

    /// κ of [`tail_prefactor_exponent_hcs`] against an independent
    /// quadrature of the grazing gain: for a speed density P(c') =
    /// c'^{d−1+κ} e^{−Ac'} and a bath at rest, the gain into speed c is
    /// ∫dc' P(c') ∫dσ̂ Θ(μ) c'μ δ(c − c'√(1−αμ²)), with dσ̂ =
    /// S_{d−1}(1−μ²)^{(d−3)/2}dμ; its ratio to P(c) must tend to S_{d−1}/(αA)
    /// as c grows (the asymptotic evaluation the formula rests on), and the
    /// balance (μ2/d)(1 + κ_s) = gain/P then returns the formula's κ. The
    /// tolerance (2 % at c = 200) rejects the loss-only prefactor κ = −d
    /// (the gain dropped: the ratio would have to be 0) and an α of 1 (the
    /// elastic grazing loss: 6 % off at r = 0.5).
    #[test]
    fn tail_prefactor_from_the_grazing_gain_quadrature() {
        for d in [2usize, 3] {
            for r in [0.1, 0.5, 0.9] {
                let df = d as f64;
                let a2 = a2_hcs_vne(d, r);
                let a = tail_beta_hcs(d, mu2(d, r, a2));
                let kappa = tail_prefactor_exponent_hcs(d, r);
                let alpha = grazing_loss_fraction(r);
                let s_dm1 = 2.0 * PI.powf((df - 1.0) / 2.0) / gamma((df - 1.0) / 2.0);
                let c = 200.0;
                let ks = kappa + df - 1.0;
                let p = |x: f64| (ks * (x / c).ln() - a * (x - c)).exp();
                // gain/P(c) with P(c) = 1: at fixed μ the δ sets
                // c' = c/√(1−αμ²) and contributes 1/√(1−αμ²) = c'/c, so
                // gain = ∫dμ S(1−μ²)^{(d−3)/2} c'μ (c'/c) P(c')
                let n = 200_000;
                let mut gain = 0.0;
                for k in 0..n {
                    let mu = (k as f64 + 0.5) / n as f64;
                    let cp = c / (1.0 - alpha * mu * mu).sqrt();
                    let jac = (1.0 - mu * mu).powf((df - 3.0) / 2.0);
                    gain += s_dm1 * jac * cp * mu * (cp / c) * p(cp) / n as f64;
                }
                let ratio = gain;
                let expect = s_dm1 / (alpha * a);
                assert!(
                    (ratio / expect - 1.0).abs() < 0.02,
                    "d={d} r={r}: quadrature {ratio} vs asymptotic {expect}"
                );
                // the O(c⁰) balance with μ2/d = β1/A returns κ
                let back = ratio * a / beta1(d) - 1.0 - (df - 1.0);
                assert!(
                    (back - kappa).abs() < 0.03,
                    "d={d} r={r}: κ {back} vs {kappa}"
                );
                assert!(
                    (kappa + df).abs() > 0.5,
                    "loss-only κ = −d must be rejected"
                );
            }
        }
    }

    /// The white-noise (a2, a3) machinery: with a3 ≡ 0 it is van Noije &
    /// Ernst's a2 (to quadrature accuracy); the a3 it adds is small.
    #[test]
    fn white_noise_sonine_reduces_to_vne() {
        for d in [2, 3] {
            for r in [0.1, 0.3, 0.5, 0.7, 0.9, 0.99] {
                let first = a2_white_noise_first_order(d, r);
                let vne = a2_white_noise_vne(d, r);
                assert!(
                    (first - vne).abs() < 1e-9,
                    "d = {d}, r = {r}: {first} vs {vne}"
                );
                let (a2, a3) = a2_a3_white_noise_sonine(d, r).unwrap();
                println!("d = {d}, r = {r}: vNE {vne:.6}, (a2, a3) = ({a2:.6}, {a3:.6})");
                assert!(a3.abs() < 0.02 && a3 < 0.0, "d = {d}, r = {r}: a3 = {a3}");
            }
        }
    }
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

    /// Roots and front speeds against an independent evaluation (mpmath's
    /// ₂F₁ and Γ at 30 digits, secant root): a = 2s0 and
    /// κ = −d(λ_s − sλ1)/ds at s0; also the root without the partner term
    /// p^{2s}Γ(s+½)Γ(d/2)/(√πΓ(s+d/2)), which a tracer in a finite bath
    /// would settle on (it must differ, by 1.3 % to 7 %).
    #[test]
    fn imm_roots_and_front_speed_match_reference() {
        let cases = [
            (
                2,
                0.1,
                4.544269937835296,
                0.1248193729727863,
                4.83465586339405,
            ),
            (
                2,
                0.3,
                5.358658547748517,
                0.12979940542347096,
                5.751024866793085,
            ),
            (
                2,
                0.5,
                7.04329860951182,
                0.12003970943815438,
                7.556534611915483,
            ),
            (
                3,
                0.1,
                5.763172920460853,
                0.08727769154905497,
                5.862443261596383,
            ),
            (
                3,
                0.3,
                7.098785751389975,
                0.09241586072335198,
                7.21553364467065,
            ),
            (
                3,
                0.5,
                9.732990469361544,
                0.08638681174783876,
                9.857532622756139,
            ),
        ];
        for (d, r, a, kappa, a_no_partner) in cases {
            let got = imm_tail_exponent(d, r).unwrap();
            assert!((got / a - 1.0).abs() < 1e-9, "d={d} r={r}: a {got} vs {a}");
            let k = imm_front_speed(d, r).unwrap();
            assert!(
                (k / kappa - 1.0).abs() < 1e-6,
                "d={d} r={r}: κ {k} vs {kappa}"
            );
            assert!(a_no_partner / a - 1.0 > 0.01);
        }
    }
    #[test]
    fn collisional_moments_reproduce_mu2_and_vne() {
        for d in [2usize, 3] {
            for r in [0.1, 0.5, 0.8, 0.95] {
                let m = collisional_moments_linear(d, r).unwrap();
                // μ2 = M_20 + M_22 a2 is the first-order reduced cooling rate
                assert_relative_eq!(m[0][0], mu2(d, r, 0.0), max_relative = 1e-10);
                assert_relative_eq!(m[0][1] / m[0][0], 3.0 / 16.0, max_relative = 1e-9);
                // BP 2006: the a3 coefficient of μ2 is 1/64
                assert_relative_eq!(m[0][2] / m[0][0], 1.0 / 64.0, max_relative = 1e-9);
                // a3 ≡ 0: stationarity of the 4th moment, linearised, is vNE
                let k4 = d as f64 + 2.0;
                let a2 = (k4 * m[0][0] - m[1][0]) / (m[1][1] - k4 * (m[0][1] + m[0][0]));
                assert_relative_eq!(a2, a2_hcs_vne(d, r), max_relative = 1e-9, epsilon = 1e-13);
            }
            // elastic: no cooling, Maxwellian is stationary
            let m = collisional_moments_linear(d, 1.0).unwrap();
            assert!(m[0][0].abs() < 1e-12 && m[1][0].abs() < 1e-12 && m[2][0].abs() < 1e-11);
            let (a2, a3) = a2_a3_hcs_sonine(d, 1.0).unwrap();
            assert!(a2.abs() < 1e-10 && a3.abs() < 1e-10);
        }
        assert!(collisional_moments_linear(4, 0.5).is_err());
        assert!(a2_a3_hcs_sonine(3, 0.0).is_err());
    }

    #[test]
    fn higher_collisional_moments_match_monte_carlo() {
        // Independent check of M_4k, M_6k: Monte Carlo over Maxwellian pairs
        // with σ̂ uniform on the sphere, weight Θ(g·σ̂)(g·σ̂)|S^{d−1}|.
        use crate::sampling::unit_vector;
        use rand::RngExt;
        use rand_distr::StandardNormal;
        use rand_xoshiro::rand_core::SeedableRng;
        let r = 0.5;
        let q = 0.5 * (1.0 + r);
        let exact = collisional_moments_linear(3, r).unwrap();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let n = 400_000;
        let mut acc = [[0.0f64; 3]; 3];
        let mut acc2 = [[0.0f64; 3]; 3];
        for _ in 0..n {
            let mut c1 = [0.0; 3];
            let mut c2 = [0.0; 3];
            for k in 0..3 {
                let a: f64 = rng.sample(StandardNormal);
                let b: f64 = rng.sample(StandardNormal);
                c1[k] = a / 2f64.sqrt();
                c2[k] = b / 2f64.sqrt();
            }
            let s: [f64; 3] = unit_vector(&mut rng);
            let gs: f64 = (0..3).map(|k| (c1[k] - c2[k]) * s[k]).sum();
            if gs <= 0.0 {
                continue;
            }
            let x1: f64 = c1.iter().map(|x| x * x).sum();
            let x2: f64 = c2.iter().map(|x| x * x).sum();
            let mut y1 = 0.0;
            let mut y2 = 0.0;
            for k in 0..3 {
                y1 += (c1[k] - q * gs * s[k]).powi(2);
                y2 += (c2[k] + q * gs * s[k]).powi(2);
            }
            let f = [
                1.0,
                sonine_s2(3, x1) + sonine_s2(3, x2),
                sonine_s3(3, x1) + sonine_s3(3, x2),
            ];
            let dl = [
                y1 + y2 - x1 - x2,
                y1 * y1 + y2 * y2 - x1 * x1 - x2 * x2,
                y1.powi(3) + y2.powi(3) - x1.powi(3) - x2.powi(3),
            ];
            for p in 0..3 {
                for k in 0..3 {
                    let v = -0.5 * 4.0 * PI * gs * f[k] * dl[p];
                    acc[p][k] += v;
                    acc2[p][k] += v * v;
                }
            }
        }
        for p in 1..3 {
            for k in 0..3 {
                let mean = acc[p][k] / n as f64;
                let se = ((acc2[p][k] / n as f64 - mean * mean) / n as f64).sqrt();
                assert!(
                    (mean - exact[p][k]).abs() < 4.0 * se,
                    "M_{}{}: MC {mean} ± {se} vs quadrature {}",
                    2 * p + 2,
                    [0, 2, 3][k],
                    exact[p][k]
                );
            }
        }
    }

    #[test]
    fn a2_a3_solution_is_close_to_vne_for_weak_dissipation() {
        for d in [2usize, 3] {
            for r in [0.9, 0.95, 0.99] {
                let (a2, a3) = a2_a3_hcs_sonine(d, r).unwrap();
                let v = a2_hcs_vne(d, r);
                // a3 is of the same order as a2 (BP 2006) and shifts a2 by ≲ 20 %
                assert!((a2 - v).abs() < 0.2 * v.abs(), "d={d} r={r}: {a2} vs {v}");
                assert!(a3.abs() < a2.abs(), "d={d} r={r}: a3 {a3}");
            }
            // sign change of a2 near r ≈ 0.7 survives
            let (lo, _) = a2_a3_hcs_sonine(d, 0.6).unwrap();
            let (hi, _) = a2_a3_hcs_sonine(d, 0.8).unwrap();
            assert!(lo > 0.0 && hi < 0.0);
        }
    }

    #[test]
    fn shear_critical_wavenumber_limits() {
        // elastic: no instability; 2D: k⊥ = 2√π nχσ √(ζ*/(2η*)) with
        // ζ* = (1−r²)/2 — by hand at r = 0.9, a2 = 0, n = 0.1, σ = 1, χ = 1
        let g = GasProperties::dilute(2, 0.1, 1.0, 1.0).unwrap();
        assert_eq!(shear_critical_wavenumber(&g, 1.0, 0.0), 0.0);
        let zs: f64 = 0.5 * 0.19;
        let nu = 3.0 / 8.0 * (0.1 + 4.0 / 3.0) * 1.9;
        let k = 2.0 * PI.sqrt() * 0.1 * (zs * (nu - zs / 2.0) / 2.0).sqrt();
        assert!((shear_critical_wavenumber(&g, 0.9, 0.0) - k).abs() < 1e-12);
        // quasi-elastic: k⊥ ∝ √(1 − r²)
        let k1 = shear_critical_wavenumber(&g, 0.999, 0.0);
        let k2 = shear_critical_wavenumber(&g, 0.996, 0.0);
        assert!(
            (k2 / k1 - ((1.0 - 0.996f64.powi(2)) / (1.0 - 0.999f64.powi(2))).sqrt()).abs() < 1e-3
        );
        // 3D: η0 = (5/16σ²)√(mT/π), so the prefactor is (16√π/5) nσ²
        let g3 = GasProperties::dilute(3, 0.1, 1.0, 1.0).unwrap();
        let zs3: f64 = 5.0 / 12.0 * 0.19;
        let nu3 = 0.25 * (0.1 + 2.0) * 1.9;
        let k3 = 16.0 * PI.sqrt() / 5.0 * 0.1 * (zs3 * (nu3 - zs3 / 2.0) / 2.0).sqrt();
        assert!((shear_critical_wavenumber(&g3, 0.9, 0.0) - k3).abs() < 1e-12);
        assert!((shear_critical_length(&g3, 0.9, 0.0) * k3 - 2.0 * PI).abs() < 1e-12);
    }

    /// The Sonine coefficients of ⟨g^p⟩ (p = 3: ζ, p = 1: ω) against a
    /// quadrature of the pair average in d = 3: f = φ_M(1 + a S_k) for
    /// one particle, ⟨|c1 − c2|^p⟩ relative to the Maxwellian's, linear in
    /// a, must be 1 + 2a·coef with coef(S2) = 3/16, −1/16 and coef(S3) =
    /// 1/64, −1/64. Rejects a sign error or the a3 coefficient 1/128.
    #[test]
    fn pair_averages_of_sonine_terms() {
        let d = 3.0_f64;
        let s2 = |x: f64| x * x / 2.0 - (d + 2.0) * x / 2.0 + d * (d + 2.0) / 8.0;
        let s3 = |x: f64| {
            -x * x * x / 6.0 + (d + 4.0) * x * x / 4.0 - (d + 2.0) * (d + 4.0) * x / 8.0
                + d * (d + 2.0) * (d + 4.0) / 48.0
        };
        // c1 = (G + u)/√2, c2 = (G − u)/√2 with G, u ∝ e^{−v²} independent:
        // c1² = (G² + u² + 2Gu μ)/2, |c1 − c2| = √2 u; midpoint rule in G, u
        // (weight v² e^{−v²}); the μ average of a cubic in μ is exact with
        // the two Gauss–Legendre nodes ±1/√3
        let (n, vmax) = (400, 7.0);
        let h = vmax / n as f64;
        let ratio = |p: i32, s: &dyn Fn(f64) -> f64| {
            let (mut num, mut den) = (0.0, 0.0);
            for i in 0..n {
                let g = (i as f64 + 0.5) * h;
                let wg = g * g * (-g * g).exp();
                for j in 0..n {
                    let u = (j as f64 + 0.5) * h;
                    let wu = u * u * (-u * u).exp() * u.powi(p);
                    let mu = 1.0 / 3.0_f64.sqrt();
                    let avg = 0.5
                        * (s((g * g + u * u + 2.0 * g * u * mu) / 2.0)
                            + s((g * g + u * u - 2.0 * g * u * mu) / 2.0));
                    num += wg * wu * avg;
                    den += wg * wu;
                }
            }
            num / den
        };
        for (p, c2, c3) in [(3, 3.0 / 16.0, 1.0 / 64.0), (1, -1.0 / 16.0, -1.0 / 64.0)] {
            let q2 = 2.0 * ratio(p, &s2);
            let q3 = 2.0 * ratio(p, &s3);
            assert!(
                (q2 - c2).abs() < 1e-4,
                "p = {p}: S2 coefficient {q2} vs {c2}"
            );
            assert!(
                (q3 - c3).abs() < 1e-4,
                "p = {p}: S3 coefficient {q3} vs {c3}"
            );
        }
        // the formulas use them
        let gas = GasProperties::dilute(3, 1.0, 1.0, 1.0).unwrap();
        let z = zeta_sonine(&gas, 0.5, 1.0, 0.0, 0.64) / zeta(&gas, 0.5, 1.0, 0.0);
        assert!((z - 1.01).abs() < 1e-12);
        let zo = zeta_over_omega_sonine(3, 0.5, 0.0, 0.64) / zeta_over_omega(3, 0.5, 0.0);
        assert!((zo - 1.01 / 0.99).abs() < 1e-12);
    }
}
