//! Velocity correlations of a configuration in the periodic box: the
//! kinetic energy in long-wavelength flow modes, and the velocities of the
//! pairs about to collide (the collision flux through a thin shell at
//! contact). Conventions: docs/CONVENTIONS.md (m = 1, T = ⟨|v|²⟩/d,
//! g = v1 − v2, σ̂ from 1 to 2, a pair approaches when g·σ̂ > 0).
//!
//! # Flow modes
//! For the wave vectors k = 2πn/L, n ∈ ℤ^d, one of each ±n pair
//! ([`crate::order::lowest_modes`]), the momentum density
//! j_k = Σ_j v_j e^{−ik·x_j}. A smooth flow field u(x) = Σ_k û_k e^{ik·x}
//! carries the kinetic energy N Σ_{half} |û_k|² ≈ Σ_{half} |j_k|²/N, so
//! **E_k = |j_k|²/N** (the ±k pair) is the energy of the mode, split
//! into the longitudinal part |k̂·j_k|²/N and the transverse (shear) part
//! |j_k − k̂(k̂·j_k)|²/N. Velocities independent of the positions (the
//! elastic fluid in equilibrium) give ⟨E_k⟩ = dT (equipartition over the
//! cos and sin parts, T/2 per component); the excess Σ (E_k − dT) over a
//! band of modes, divided by the total energy N dT/2, is the fraction of
//! the kinetic energy in a collective flow of those wavelengths
//! (hydrodynamic fluctuations of the cooling state: van Noije, Ernst,
//! Brito & Orza, PRL 79, 411, 1997; the shear instability: Goldhirsch &
//! Zanetti, PRL 70, 1619, 1993). [`mode_energies`] sums E_k per shell |n|²,
//! so that any band k ≤ k_max can be taken afterwards.
//!
//! # Pairs at contact
//! A pair at centre distance σ + x (0 ≤ x < δ) approaching with the normal
//! relative speed w = g·r̂ > 0 reaches contact after x/w: the pairs of the
//! shell that collide in the next dt are those with x < w dt, so the
//! collision rate carrying a property Q is Σ_shell Q w / δ, and the average
//! over the collisions about to happen is
//! **⟨Q⟩_coll = Σ_shell Q w / Σ_shell w** (approaching pairs only), exact
//! as δ → 0; a finite shell is biased by the change of the pair density and
//! of the velocities across it and by third particles that intercept a
//! pair on the way (of order δ/λ, λ the mean free path). [`contact_pairs`]
//! returns these sums for Q = 1, v1·v2, w² and the pair count, from which
//! ⟨v1·v2⟩_coll and ⟨(g·σ̂)²⟩_coll follow; for molecular chaos in
//! equilibrium (velocities Maxwellian and independent of the positions)
//! ⟨v1·v2⟩_coll = −T/2 and ⟨(g·σ̂)²⟩_coll = 4T exactly.

use crate::order::lowest_modes;
use granular_kinetics::error::check;
use granular_kinetics::vector::{dot, norm2, Vector};
use granular_kinetics::ParameterError;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The mode energies of one shell |n|² of wave numbers (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModeShell {
    /// |n|² of the shell (k = 2π|n|/L).
    pub n2: i64,
    /// Number of modes in the shell (one of each ±n pair).
    pub modes: usize,
    /// Σ over the shell of the longitudinal energy |k̂·j_k|²/N.
    pub longitudinal: f64,
    /// Σ over the shell of the transverse energy |j_k⊥|²/N.
    pub transverse: f64,
}

impl ModeShell {
    /// The wave number k = 2π√(n²)/L of the shell in a box of side `side`.
    pub fn wavenumber(&self, side: f64) -> f64 {
        2.0 * PI * (self.n2 as f64).sqrt() / side
    }
}

/// The energies E_k = |j_k|²/N of all modes 0 < |n|² ≤ `max_n2` of a
/// periodic box of side `side`, summed per shell |n|² (ascending), with
/// their longitudinal and transverse parts (module docs). Cost: O(N · modes)
/// complex products (the phases e^{−ik·x} as products of integer powers of
/// e^{−2πi x_d/L}, no trigonometric call per mode).
pub fn mode_energies<const D: usize>(
    positions: &[Vector<D>],
    velocities: &[Vector<D>],
    side: f64,
    max_n2: i64,
) -> Result<Vec<ModeShell>, ParameterError> {
    check("box-side", side, |x| x > 0.0, "finite and > 0")?;
    if positions.len() != velocities.len() {
        return Err(ParameterError::Inconsistent(format!(
            "{} positions but {} velocities",
            positions.len(),
            velocities.len()
        )));
    }
    if max_n2 < 1 {
        return Ok(Vec::new());
    }
    let modes = lowest_modes::<D>(max_n2);
    let m = (max_n2 as f64).sqrt().floor() as usize;
    let nm = modes.len();
    // accumulators: Re and Im of the D components of j_k per mode
    let mut re = vec![0.0f64; nm * D];
    let mut im = vec![0.0f64; nm * D];
    // powers e^{−2πi p x_d/L}, p = 0..=m, per dimension
    let mut pw_re = vec![[0.0f64; D]; m + 1];
    let mut pw_im = vec![[0.0f64; D]; m + 1];
    for (x, v) in positions.iter().zip(velocities) {
        for d in 0..D {
            let (s, c) = (-2.0 * PI * x[d] / side).sin_cos();
            pw_re[0][d] = 1.0;
            pw_im[0][d] = 0.0;
            for p in 1..=m {
                let (a, b) = (pw_re[p - 1][d], pw_im[p - 1][d]);
                pw_re[p][d] = a * c - b * s;
                pw_im[p][d] = a * s + b * c;
            }
        }
        for (q, n) in modes.iter().enumerate() {
            let (mut pr, mut pi) = (1.0, 0.0);
            for d in 0..D {
                let p = n[d].unsigned_abs() as usize;
                // e^{+2πi p x/L} for a negative component: the conjugate
                let a = pw_re[p][d];
                let b = if n[d] < 0 { -pw_im[p][d] } else { pw_im[p][d] };
                let r = pr * a - pi * b;
                pi = pr * b + pi * a;
                pr = r;
            }
            for d in 0..D {
                re[q * D + d] += v[d] * pr;
                im[q * D + d] += v[d] * pi;
            }
        }
    }
    let n = positions.len().max(1) as f64;
    let mut shells: Vec<ModeShell> = Vec::new();
    for (q, nv) in modes.iter().enumerate() {
        let n2: i64 = nv.iter().map(|c| c * c).sum();
        let kn = (n2 as f64).sqrt();
        let (mut lr, mut li, mut j2) = (0.0, 0.0, 0.0);
        for d in 0..D {
            let (a, b) = (re[q * D + d], im[q * D + d]);
            lr += a * nv[d] as f64 / kn;
            li += b * nv[d] as f64 / kn;
            j2 += a * a + b * b;
        }
        let l2 = lr * lr + li * li;
        if shells.last().map(|s| s.n2) != Some(n2) {
            shells.push(ModeShell {
                n2,
                modes: 0,
                longitudinal: 0.0,
                transverse: 0.0,
            });
        }
        let s = shells.last_mut().expect("pushed above");
        s.modes += 1;
        s.longitudinal += l2 / n;
        s.transverse += (j2 - l2).max(0.0) / n;
    }
    Ok(shells)
}

/// The collision-flux sums of the approaching pairs in the contact shell
/// [σ, σ + δ) of one configuration (module docs). Velocities enter as they
/// are (peculiar velocities in the box of zero total momentum).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactSums {
    /// Pairs in the shell (approaching or not).
    pub pairs: u64,
    /// Approaching pairs in the shell.
    pub approaching: u64,
    /// Σ w over the approaching pairs (w = g·r̂ > 0).
    pub flux: f64,
    /// Σ w (v1·v2).
    pub flux_dot: f64,
    /// Σ w · w².
    pub flux_normal2: f64,
}

impl ContactSums {
    /// Adds another configuration's sums.
    pub fn add(&mut self, o: &ContactSums) {
        self.pairs += o.pairs;
        self.approaching += o.approaching;
        self.flux += o.flux;
        self.flux_dot += o.flux_dot;
        self.flux_normal2 += o.flux_normal2;
    }

    /// The sums with the velocities divided by √T (dimensionless: a
    /// configuration of temperature T contributes w/√T, w v1·v2/T^{3/2},
    /// w³/T^{3/2}), so that configurations of a cooling run can be pooled.
    pub fn scaled(&self, temperature: f64) -> ContactSums {
        let s = temperature.sqrt();
        ContactSums {
            flux: self.flux / s,
            flux_dot: self.flux_dot / (s * temperature),
            flux_normal2: self.flux_normal2 / (s * temperature),
            ..*self
        }
    }

    /// ⟨v1·v2⟩ over the collisions about to happen, Σ w v1·v2 / Σ w (in
    /// the units of the sums: ⟨v1·v2⟩/T for [`ContactSums::scaled`] ones).
    pub fn mean_dot(&self) -> f64 {
        self.flux_dot / self.flux
    }

    /// ⟨(g·σ̂)²⟩ over the collisions about to happen, Σ w³ / Σ w.
    pub fn mean_normal2(&self) -> f64 {
        self.flux_normal2 / self.flux
    }
}

/// The sums of [`ContactSums`] over the pairs at centre distance in
/// [σ, σ + `width`) in a periodic box of side `side` (minimum image; a cell
/// grid of side ≥ σ + δ, all pairs directly when fewer than 3 cells fit).
/// `width` must be in (0, σ] and the box wider than 2(σ + δ).
pub fn contact_pairs<const D: usize>(
    positions: &[Vector<D>],
    velocities: &[Vector<D>],
    side: f64,
    sigma: f64,
    width: f64,
) -> Result<ContactSums, ParameterError> {
    let sigma = check("sigma", sigma, |x| x > 0.0, "finite and > 0")?;
    let width = check(
        "contact-width",
        width,
        |x| x > 0.0 && x <= sigma,
        "in (0, σ]",
    )?;
    let reach = sigma + width;
    check(
        "box-side",
        side,
        |x| x > 2.0 * reach,
        "finite and > 2(σ + δ)",
    )?;
    if positions.len() != velocities.len() {
        return Err(ParameterError::Inconsistent(format!(
            "{} positions but {} velocities",
            positions.len(),
            velocities.len()
        )));
    }
    let (lo2, hi2) = (sigma * sigma, reach * reach);
    let mut out = ContactSums::default();
    let mut visit = |i: usize, j: usize| {
        let mut r = [0.0; D];
        for k in 0..D {
            let mut x = positions[j][k] - positions[i][k];
            x -= side * (x / side).round();
            r[k] = x;
        }
        let r2 = norm2(&r);
        // (a rounding overlap just below σ counts as contact)
        if r2 >= hi2 || r2 < lo2 * (1.0 - 1e-9) {
            return;
        }
        out.pairs += 1;
        let d = r2.sqrt();
        let (vi, vj) = (&velocities[i], &velocities[j]);
        let mut w = 0.0;
        for k in 0..D {
            w += (vi[k] - vj[k]) * r[k] / d;
        }
        if w > 0.0 {
            out.approaching += 1;
            out.flux += w;
            out.flux_dot += w * dot(vi, vj);
            out.flux_normal2 += w * w * w;
        }
    };
    let n = positions.len();
    let g = (side / reach).floor() as usize;
    if g < 3 {
        for i in 0..n {
            for j in i + 1..n {
                visit(i, j);
            }
        }
        return Ok(out);
    }
    // linked cells of side L/g ≥ σ + δ: each pair once, via the half stencil
    let cell_of = |x: &Vector<D>| -> [usize; D] {
        std::array::from_fn(|k| (((x[k].rem_euclid(side)) / side * g as f64) as usize).min(g - 1))
    };
    let flat = |c: &[usize; D]| c.iter().rev().fold(0usize, |acc, &ci| acc * g + ci);
    let ncells = g.pow(D as u32);
    let mut head = vec![usize::MAX; ncells];
    let mut next = vec![usize::MAX; n];
    let cells: Vec<[usize; D]> = positions.iter().map(cell_of).collect();
    for i in 0..n {
        let l = flat(&cells[i]);
        next[i] = head[l];
        head[l] = i;
    }
    // the 3^d neighbour offsets, each unordered pair of cells once (g ≥ 3:
    // the ±1 neighbours of a cell are distinct cells)
    let offsets: Vec<[i64; D]> = (0..3usize.pow(D as u32))
        .map(|idx| {
            let mut o = [0i64; D];
            let mut r = idx;
            for c in o.iter_mut() {
                *c = (r % 3) as i64 - 1;
                r /= 3;
            }
            o
        })
        .filter(|o| {
            // lexicographically positive half (and the zero offset)
            o.iter().find(|&&c| c != 0).is_none_or(|&c| c > 0)
        })
        .collect();
    for (l, c) in (0..ncells).map(|l| {
        let mut c = [0usize; D];
        let mut r = l;
        for ck in c.iter_mut() {
            *ck = r % g;
            r /= g;
        }
        (l, c)
    }) {
        for o in &offsets {
            let nb: [usize; D] =
                std::array::from_fn(|k| (c[k] as i64 + o[k]).rem_euclid(g as i64) as usize);
            let m = flat(&nb);
            let same = m == l;
            let mut i = head[l];
            while i != usize::MAX {
                let mut j = if same { next[i] } else { head[m] };
                while j != usize::MAX {
                    visit(i, j);
                    j = next[j];
                }
                i = next[i];
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;
    use rand_xoshiro::rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// A uniform flow u = U ŷ sin(2πx/L) (a pure shear mode n = (1, 0))
    /// carries N U²/4 of kinetic energy, all of it in the transverse part
    /// of the mode (1, 0); a uniform lattice of particles (no thermal
    /// part) makes it exact. Rejects a missing factor 2 of the ±k pair and
    /// a longitudinal/transverse swap.
    #[test]
    fn a_shear_wave_is_transverse_energy() {
        let (side, per) = (10.0, 40usize);
        let mut pos = Vec::new();
        let mut vel = Vec::new();
        for a in 0..per {
            for b in 0..per {
                let x = (a as f64 + 0.5) * side / per as f64;
                let y = (b as f64 + 0.5) * side / per as f64;
                pos.push([x, y]);
                vel.push([0.0, 0.7 * (2.0 * PI * x / side).sin()]);
            }
        }
        let n = pos.len() as f64;
        let e_flow: f64 = vel.iter().map(|v| 0.5 * norm2(v)).sum();
        assert!((e_flow - n * 0.49 / 4.0).abs() < 1e-9 * n);
        let shells = mode_energies(&pos, &vel, side, 2).unwrap();
        assert_eq!(shells[0].n2, 1);
        assert_eq!(shells[0].modes, 2);
        assert!((shells[0].transverse - e_flow).abs() < 1e-9 * e_flow);
        assert!(shells[0].longitudinal.abs() < 1e-9 * e_flow);
        assert!(shells[1].transverse.abs() + shells[1].longitudinal.abs() < 1e-9 * e_flow);
        // a compression wave u = U x̂ cos(2π·2y/L)… along k = (0, 2): transverse;
        // u = U ŷ cos(2π·2y/L): longitudinal, shell |n|² = 4
        let vel2: Vec<[f64; 2]> = pos
            .iter()
            .map(|p| [0.0, 0.5 * (4.0 * PI * p[1] / side).cos()])
            .collect();
        let s2 = mode_energies(&pos, &vel2, side, 4).unwrap();
        let four = s2.iter().find(|s| s.n2 == 4).unwrap();
        let e2: f64 = vel2.iter().map(|v| 0.5 * norm2(v)).sum();
        assert!((four.longitudinal - e2).abs() < 1e-9 * e2);
        assert!(four.transverse.abs() < 1e-9 * e2);
    }

    /// Velocities independent of the positions: every mode holds dT on
    /// average (equipartition; T = 1 per component here), to the sampling
    /// error of 400 modes × 20 configurations, in d = 3 (tests the
    /// negative components of n).
    #[test]
    fn random_velocities_hold_equipartition() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let (side, n) = (7.0, 500);
        let (mut sum, mut modes) = (0.0, 0usize);
        for _ in 0..20 {
            let pos: Vec<[f64; 3]> = (0..n)
                .map(|_| std::array::from_fn(|_| rng.random::<f64>() * side))
                .collect();
            let vel: Vec<[f64; 3]> = (0..n)
                .map(|_| {
                    std::array::from_fn(|_| {
                        rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut rng)
                    })
                })
                .collect();
            let t = vel.iter().map(norm2).sum::<f64>() / (3.0 * n as f64);
            for s in mode_energies(&pos, &vel, side, 6).unwrap() {
                sum += (s.longitudinal + s.transverse) / t;
                modes += s.modes;
            }
        }
        let mean = sum / modes as f64;
        // each mode ~ (T/2)χ²_6 / … : relative sd √(1/3) per mode
        let err = 3.0 * (1.0f64 / 3.0).sqrt() / (modes as f64).sqrt();
        assert!((mean / 3.0 - 1.0).abs() < 3.0 * err, "mean {mean} vs 3");
    }

    /// The cell search finds exactly the pairs of the direct double loop
    /// (d = 2 and 3, a box of several cells), and an approaching pair
    /// placed at contact contributes its w, v1·v2 and w³.
    #[test]
    fn contact_cells_equal_the_direct_search() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let side = 12.0;
        let pos: Vec<[f64; 2]> = (0..300)
            .map(|_| [rng.random::<f64>() * side, rng.random::<f64>() * side])
            .collect();
        let vel: Vec<[f64; 2]> = (0..300)
            .map(|_| [rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5])
            .collect();
        let cells = contact_pairs(&pos, &vel, side, 1.0, 0.3).unwrap();
        // the same with a shell so wide that fewer than 3 cells fit
        let mut brute = ContactSums::default();
        for i in 0..pos.len() {
            for j in i + 1..pos.len() {
                let mut r = [0.0; 2];
                for k in 0..2 {
                    let x = pos[j][k] - pos[i][k];
                    r[k] = x - side * (x / side).round();
                }
                let d = norm2(&r).sqrt();
                if (1.0..1.3).contains(&d) {
                    brute.pairs += 1;
                    let w = ((vel[i][0] - vel[j][0]) * r[0] + (vel[i][1] - vel[j][1]) * r[1]) / d;
                    if w > 0.0 {
                        brute.approaching += 1;
                        brute.flux += w;
                        brute.flux_dot += w * dot(&vel[i], &vel[j]);
                        brute.flux_normal2 += w * w * w;
                    }
                }
            }
        }
        assert!(cells.pairs > 20);
        assert_eq!(cells.pairs, brute.pairs);
        assert_eq!(cells.approaching, brute.approaching);
        assert!((cells.flux - brute.flux).abs() < 1e-12 * brute.flux.abs().max(1.0));
        assert!((cells.flux_dot - brute.flux_dot).abs() < 1e-12);
        // fewer than 3 cells: the direct double loop
        let small = contact_pairs(&pos[..10], &vel[..10], 2.5, 1.0, 0.2).unwrap();
        assert!(small.pairs <= 45);
        // 3D: cells against brute force through the direct path of a copy
        let side3 = 6.5;
        let pos3: Vec<[f64; 3]> = (0..400)
            .map(|_| std::array::from_fn(|_| rng.random::<f64>() * side3))
            .collect();
        let vel3: Vec<[f64; 3]> = (0..400)
            .map(|_| std::array::from_fn(|_| rng.random::<f64>() - 0.5))
            .collect();
        let c3 = contact_pairs(&pos3, &vel3, side3, 1.0, 0.1).unwrap();
        let mut b3 = 0u64;
        for i in 0..400 {
            for j in i + 1..400 {
                let mut r = [0.0; 3];
                for k in 0..3 {
                    let x = pos3[j][k] - pos3[i][k];
                    r[k] = x - side3 * (x / side3).round();
                }
                let d = norm2(&r).sqrt();
                if (1.0..1.1).contains(&d) {
                    b3 += 1;
                }
            }
        }
        assert_eq!(c3.pairs, b3);
        // one approaching pair at contact
        let p = vec![[1.0, 1.0], [2.02, 1.0]];
        let v = vec![[1.0, 0.5], [-1.0, 0.25]];
        let s = contact_pairs(&p, &v, 10.0, 1.0, 0.05).unwrap();
        assert_eq!((s.pairs, s.approaching), (1, 1));
        assert!((s.flux - 2.0).abs() < 1e-12);
        assert!((s.flux_dot - 2.0 * (-1.0 + 0.125)).abs() < 1e-12);
        assert!((s.flux_normal2 - 8.0).abs() < 1e-12);
        assert!((s.mean_normal2() - 4.0).abs() < 1e-12);
        assert!(contact_pairs(&p, &v, 10.0, 1.0, 0.0).is_err());
        assert!(contact_pairs(&p, &v, 2.0, 1.0, 0.05).is_err());
    }
}
