//! Random directions and velocities.
//!
//! All samplers take any [`rand::Rng`] so that callers choose the stream
//! (the engines use `rand_xoshiro::Xoshiro256PlusPlus`).

use crate::vector::Vector;
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;

/// A point uniform in the unit disc, by rejection from the square
/// (acceptance π/4), returned with its squared radius s ∈ (0, 1).
#[inline]
fn unit_disc<R: Rng + ?Sized>(rng: &mut R) -> (f64, f64, f64) {
    loop {
        let x = 2.0 * rng.random::<f64>() - 1.0;
        let y = 2.0 * rng.random::<f64>() - 1.0;
        let s = x * x + y * y;
        if s < 1.0 && s > 0.0 {
            return (x, y, s);
        }
    }
}

/// A uniformly distributed angle as (cos φ, sin φ) without trigonometry:
/// von Neumann's trick, (x² − y², 2xy)/s for (x, y) uniform in the unit disc.
#[inline]
pub fn random_angle<R: Rng + ?Sized>(rng: &mut R) -> (f64, f64) {
    let (x, y, s) = unit_disc(rng);
    ((x * x - y * y) / s, 2.0 * x * y / s)
}

/// A unit vector uniform on the sphere S^{D−1} (D = 2: von Neumann; D = 3:
/// Marsaglia 1972).
#[inline]
pub fn unit_vector<const D: usize, R: Rng + ?Sized>(rng: &mut R) -> Vector<D> {
    let mut out = [0.0; D];
    if D == 2 {
        let (c, s) = random_angle(rng);
        out[..2].copy_from_slice(&[c, s]);
    } else {
        let (x, y, s) = unit_disc(rng);
        let f = 2.0 * (1.0 - s).sqrt();
        out[..3].copy_from_slice(&[x * f, y * f, 1.0 - 2.0 * s]);
    }
    out
}

/// The line of centres σ̂ of a hard-sphere collision with relative-velocity
/// direction `g_hat`: density ∝ (ĝ·σ̂) Θ(ĝ·σ̂) on the unit sphere, the
/// hard-sphere scattering law.
///
/// d = 2: with θ the angle to ĝ, the density ∝ cos θ on (−π/2, π/2), so
/// sin θ = 2U − 1 exactly. d = 3: the density ∝ cos θ sin θ dθ dφ gives
/// cos θ = √U and φ uniform; the azimuth is taken in an orthonormal frame
/// built branch-free (Duff et al., J. Comput. Graph. Tech. 6, 2017).
#[inline]
pub fn hard_sphere_normal<const D: usize, R: Rng + ?Sized>(
    g_hat: &Vector<D>,
    rng: &mut R,
) -> Vector<D> {
    let g = &g_hat[..];
    let mut out = [0.0; D];
    if D == 2 {
        let s = 2.0 * rng.random::<f64>() - 1.0;
        let c = (1.0 - s * s).max(0.0).sqrt();
        out[..2].copy_from_slice(&[c * g[0] - s * g[1], c * g[1] + s * g[0]]);
    } else {
        let u: f64 = rng.random();
        let c = u.sqrt();
        let s = (1.0 - u).sqrt();
        let (cp, sp) = random_angle(rng);
        let (e1, e2) = orthonormal_frame([g[0], g[1], g[2]]);
        let a = s * cp;
        let b = s * sp;
        for k in 0..3 {
            out[k] = c * g[k] + a * e1[k] + b * e2[k];
        }
    }
    out
}

/// The normal part p = (g·σ̂)σ̂ of the relative velocity `g` of a hard-sphere
/// collision, with σ̂ drawn from the hard-sphere scattering law (density
/// ∝ (ĝ·σ̂)Θ(ĝ·σ̂)), without building σ̂ explicitly.
///
/// d = 3: elastic hard-sphere scattering is isotropic, g − 2(g·σ̂)σ̂ = |g|ω̂
/// with ω̂ uniform on the sphere, hence p = (g − |g|ω̂)/2 exactly.
/// d = 2: with sin θ = 2U − 1 (see [`hard_sphere_normal`]) and g⊥ the rotation
/// of g by π/2, p = cos²θ g + cos θ sin θ g⊥.
#[inline]
pub fn hard_sphere_impulse<const D: usize, R: Rng + ?Sized>(
    g: &Vector<D>,
    rng: &mut R,
) -> Vector<D> {
    let mut p = [0.0; D];
    if D == 2 {
        let s = 2.0 * rng.random::<f64>() - 1.0;
        let c2 = 1.0 - s * s;
        let cs = s * c2.max(0.0).sqrt();
        p[0] = c2 * g[0] - cs * g[1];
        p[1] = c2 * g[1] + cs * g[0];
    } else {
        let gl = crate::vector::norm2(g).sqrt();
        let w: Vector<D> = unit_vector(rng);
        for k in 0..D {
            p[k] = 0.5 * (g[k] - gl * w[k]);
        }
    }
    p
}

/// Two unit vectors completing the unit vector `n` to an orthonormal frame
/// (Duff et al. 2017, "Building an orthonormal basis, revisited").
#[inline]
pub fn orthonormal_frame(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let sign = 1f64.copysign(n[2]);
    let a = -1.0 / (sign + n[2]);
    let b = n[0] * n[1] * a;
    (
        [1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]],
        [b, sign + n[1] * n[1] * a, -n[1]],
    )
}

/// A Maxwellian velocity at temperature `t` for mass `m`: each component
/// Gaussian with variance T/m.
#[inline]
pub fn maxwellian<const D: usize, R: Rng + ?Sized>(t: f64, m: f64, rng: &mut R) -> Vector<D> {
    let s = (t / m).sqrt();
    let mut v = [0.0; D];
    for x in v.iter_mut() {
        let z: f64 = rng.sample(StandardNormal);
        *x = s * z;
    }
    v
}

/// A velocity uniform in the cube [−v0, v0]^D (the paper's initial state).
#[inline]
pub fn uniform_cube<const D: usize, R: Rng + ?Sized>(v0: f64, rng: &mut R) -> Vector<D> {
    let mut v = [0.0; D];
    for x in v.iter_mut() {
        *x = v0 * (2.0 * rng.random::<f64>() - 1.0);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vector::{dot, norm2};
    use rand_xoshiro::rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn mean_cos<const D: usize>(g: [f64; D]) -> (f64, f64) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let n = 200_000;
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let s = hard_sphere_normal(&g, &mut rng);
            assert!((norm2(&s) - 1.0).abs() < 1e-12);
            let c = dot(&s, &g);
            assert!(c >= -1e-12);
            s1 += c;
            s2 += c * c;
        }
        (s1 / n as f64, s2 / n as f64)
    }

    fn impulse_moments<const D: usize>(g: [f64; D]) -> (f64, f64) {
        // ⟨(g·σ̂)⟩/|g| and ⟨(g·σ̂)²⟩/|g|² from p, with |p| = g·σ̂ ≥ 0
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        let n = 200_000;
        let gl = norm2(&g).sqrt();
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let p = hard_sphere_impulse(&g, &mut rng);
            // p ∥ σ̂ and (g − p)·p = 0 (p is the projection of g on σ̂)
            let gp = dot(&g, &p);
            assert!((gp - norm2(&p)).abs() < 1e-12 * gl * gl);
            let c = norm2(&p).sqrt() / gl;
            s1 += c;
            s2 += c * c;
        }
        (s1 / n as f64, s2 / n as f64)
    }

    #[test]
    fn hard_sphere_impulse_follows_the_scattering_law() {
        let (m1, m2) = impulse_moments([0.6, 0.8]);
        assert!((m1 - std::f64::consts::PI / 4.0).abs() < 4.0 * 0.2 / 447.0);
        assert!((m2 - 2.0 / 3.0).abs() < 4.0 * 0.25 / 447.0);
        let (m1, m2) = impulse_moments([0.48, -0.6, 0.64]);
        assert!((m1 - 2.0 / 3.0).abs() < 4.0 * 0.24 / 447.0);
        assert!((m2 - 0.5).abs() < 4.0 * 0.29 / 447.0);
    }

    #[test]
    fn hard_sphere_law_moments() {
        // d = 2: density cos θ/2 on (−π/2, π/2): ⟨cos θ⟩ = π/4, ⟨cos² θ⟩ = 2/3.
        let (m1, m2) = mean_cos([0.6, 0.8]);
        assert!((m1 - std::f64::consts::PI / 4.0).abs() < 4.0 * 0.2 / 447.0);
        assert!((m2 - 2.0 / 3.0).abs() < 4.0 * 0.25 / 447.0);
        // d = 3: cos θ = √U: ⟨cos θ⟩ = 2/3, ⟨cos² θ⟩ = 1/2.
        let g = [0.48, -0.6, 0.64];
        let (m1, m2) = mean_cos(g);
        assert!((m1 - 2.0 / 3.0).abs() < 4.0 * 0.24 / 447.0);
        assert!((m2 - 0.5).abs() < 4.0 * 0.29 / 447.0);
        // frame is orthonormal also for n = −ẑ
        for n in [[0.0, 0.0, -1.0], [0.48, -0.6, 0.64]] {
            let (a, b) = orthonormal_frame(n);
            assert!(dot(&a, &b).abs() < 1e-14 && dot(&a, &n).abs() < 1e-14);
            assert!((norm2(&a) - 1.0).abs() < 1e-14 && (norm2(&b) - 1.0).abs() < 1e-14);
        }
    }
}
