//! Speed classes: the tight exact majorant of the hard-sphere chain.
//!
//! The triangle inequality |g_ij| ≤ |w_i| + |w_j| splits the pair rate's
//! bound into one term per particle. With S_i ≥ |w_i| for every particle,
//! draw the first particle i with probability S_i / Σ S and the second j
//! uniformly among the other N − 1: the unordered pair {i, j} is proposed
//! with probability (S_i + S_j) / ((N − 1) Σ S). Accepting it with
//! probability |g_ij| / (S_i + S_j) ≤ 1 thins the proposals of rate
//! Λ = λ (N − 1) Σ S to exactly λ|g_ij| for every pair — the exact chain of
//! the crate documentation with a majorant that follows each particle's
//! speed instead of the fastest pair's. For a Maxwellian the acceptance
//! ⟨|g|⟩ / (2⟨S⟩) is ≈ 0.6 (the ideal S_i = |w_i| gives 1/√2); the global
//! bound b1 + b2 of [`crate::majorant::Majorant`] gives ≈ 0.22 at N = 10⁵.
//!
//! The S_i are class bounds. A squared speed s² has the key
//! `s².to_bits() >> 51` (its binary exponent and first mantissa bit: two
//! keys per octave of s², classes √(3/2) and √(4/3) wide in speed); class
//! c = key − base clamped to [0, K − 1], K = [`CLASSES`]. A class below
//! the top holds squared speeds below the smallest s² of the next key, its
//! bound is the square root of that limit (rounded up, in integer units of
//! 2^−F); the top class's bound is the majorant's b1. The base puts the top
//! class above 12⟨|w|²⟩ (set whenever the layout is rebuilt, i.e. at every
//! rescaling and white-noise kick, and at the start).
//!
//! The particles are stored grouped by class (class c at
//! `start[c] .. start[c + 1]`): the first particle of a candidate is a class
//! drawn with probability n_c q_c / Σ n q (exact integer arithmetic,
//! [`lemire64`]), then a uniform member ([`lemire32`]); the class of the
//! second follows from its speed. When a collision moves a particle to
//! another class it travels along the array by one boundary per class
//! crossed (the element at the boundary takes its place), so a collision
//! costs a few copies near the K boundaries, which stay in cache. Particles
//! are exchangeable: the order of the velocities carries no physics.

use crate::majorant::{lemire32, lemire64, prefetch};
use granular_kinetics::vector::norm2;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Number of speed classes.
pub const CLASSES: usize = 8;
const K: usize = CLASSES;

/// The key of a squared speed is its bits shifted right by this: 52 keeps
/// the exponent (classes one octave of s² wide, √2 in speed), 51 also the
/// first mantissa bit (two classes per octave).
const KEY_SHIFT: u32 = 52;

/// Relative margin of the class bounds over the square roots of their
/// limits (covers the rounding of |w|² and of the square root, ≤ 4·2⁻⁵³).
const MARGIN: f64 = 1.0 + 1.0 / (1u64 << 50) as f64;

/// Headroom of the top class's squared limit over ⟨|w|²⟩ when the layout is set.
const TOP_OVER_MEAN: f64 = 12.0;

/// The total integer weight Σ n_c q_c stays below 2^`MAX_WEIGHT_BITS`: no
/// overflow, and the class draw's rejection has probability below 2⁻⁸.
const MAX_WEIGHT_BITS: u32 = 56;

/// The key of a squared speed (exponent and first mantissa bit).
#[inline(always)]
fn key(s2: f64) -> i64 {
    (s2.to_bits() >> KEY_SHIFT) as i64
}

/// The smallest squared speed of key `k`.
#[inline]
fn key_floor(k: i64) -> f64 {
    f64::from_bits((k as u64) << KEY_SHIFT)
}

/// What the velocities do not determine of a [`SpeedClasses`] (checkpoints).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClassLayout {
    /// The key of class 0 (lower keys are in class 0 too).
    pub base: i64,
    /// The bounds are integers in units of 2^−`frac_bits`.
    pub frac_bits: i32,
}

impl ClassLayout {
    /// True if the keys of every class are squared speeds of normal
    /// magnitude and the bound units are representable.
    fn valid(&self) -> bool {
        let keys = 1i64 << (63 - KEY_SHIFT);
        (keys / 32..=keys - keys / 32).contains(&self.base)
            && (-900..=900).contains(&self.frac_bits)
    }
}

/// Speed classes of the particles (see the module documentation).
#[derive(Debug, Clone)]
pub struct SpeedClasses {
    layout: ClassLayout,
    /// Bounds in units of 2^−F.
    q: [u64; K],
    /// Bounds as numbers (q · 2^−F).
    s: [f64; K],
    /// 2^F and 2^−F.
    unit: f64,
    inv_unit: f64,
    /// Class c occupies `start[c] .. start[c + 1]`.
    start: [usize; K + 1],
    /// `cum[c]` = Σ_{c' < c} n_c' q_c'.
    cum: [u64; K + 1],
}

impl SpeedClasses {
    /// Sorts `w` by class (in place, deterministic) with the base set from
    /// ⟨|w|²⟩ and the top bound from `b1` (≥ every speed).
    pub fn build<const D: usize>(w: &mut [[f64; D]], b1: f64) -> Self {
        let n = w.len();
        let mean = w.iter().map(norm2).sum::<f64>() / n as f64;
        let top = key((TOP_OVER_MEAN * mean).max(f64::MIN_POSITIVE)) + 1;
        let keys = 1i64 << (63 - KEY_SHIFT);
        let base = (top + 1 - K as i64).clamp(keys / 32, keys - keys / 32);
        let layout = ClassLayout { base, frac_bits: 0 };
        let mut c = Self::empty(layout);
        // counts, then an in-place bucket permutation (American flag sort)
        let mut count = [0usize; K];
        for v in w.iter() {
            count[c.class_of(norm2(v))] += 1;
        }
        for k in 0..K {
            c.start[k + 1] = c.start[k] + count[k];
        }
        let mut next = c.start;
        for k in 0..K {
            while next[k] < c.start[k + 1] {
                let m = c.class_of(norm2(&w[next[k]]));
                if m == k {
                    next[k] += 1;
                } else {
                    w.swap(next[k], next[m]);
                    next[m] += 1;
                }
            }
        }
        c.fit(n, b1);
        c
    }

    /// The classes of velocities `w` stored by a [`SpeedClasses`] with
    /// `layout` (grouped by class), the top bound from `b1`: the same
    /// classes as those that stored them. `None` if `w` is not grouped by
    /// class, `b1` does not bound the top class, or the layout is invalid.
    pub fn restore<const D: usize>(layout: ClassLayout, w: &[[f64; D]], b1: f64) -> Option<Self> {
        if !layout.valid() {
            return None;
        }
        let mut c = Self::empty(layout);
        let mut k = 0usize;
        for (p, v) in w.iter().enumerate() {
            let m = c.class_of(norm2(v));
            if m < k {
                return None;
            }
            while k < m {
                k += 1;
                c.start[k] = p;
            }
        }
        for s in c.start[k + 1..].iter_mut() {
            *s = w.len();
        }
        if !(b1 * b1 >= c.floor_sq() || c.start[K - 1] == w.len()) {
            return None;
        }
        c.set_bounds(b1);
        if c.cum[K] >> MAX_WEIGHT_BITS != 0 {
            return None;
        }
        Some(c)
    }

    fn empty(layout: ClassLayout) -> Self {
        Self {
            layout,
            q: [0; K],
            s: [0.0; K],
            unit: 1.0,
            inv_unit: 1.0,
            start: [0; K + 1],
            cum: [0; K + 1],
        }
    }

    /// Chooses the bound unit 2^−F for `n` particles and top bound `b1`
    /// (the total weight well below 2^`MAX_WEIGHT_BITS`, with room for b1
    /// to grow 8-fold) and sets the bounds.
    fn fit(&mut self, n: usize, b1: f64) {
        let smax = b1.max(self.floor_sq().sqrt()) * 8.0;
        let log_n = (n as f64).log2().ceil() as i32;
        let log_s = smax.log2().ceil() as i32;
        self.layout.frac_bits = (MAX_WEIGHT_BITS as i32 - 1 - log_n - log_s).clamp(-900, 900);
        self.set_bounds(b1);
    }

    /// Sets every bound for the current unit and top bound `b1`, and the
    /// cumulative weights.
    fn set_bounds(&mut self, b1: f64) {
        let unit = 2f64.powi(self.layout.frac_bits);
        self.unit = unit;
        self.inv_unit = 2f64.powi(-self.layout.frac_bits);
        for c in 0..K - 1 {
            let lim = key_floor(self.layout.base + c as i64 + 1);
            self.q[c] = (lim.sqrt() * MARGIN * unit).ceil() as u64;
        }
        self.q[K - 1] = self.top_units(b1);
        for c in 0..K {
            self.s[c] = self.q[c] as f64 * self.inv_unit;
        }
        self.reweigh();
    }

    /// The top class's bound for top speed bound `b1`, in units.
    #[inline]
    fn top_units(&self, b1: f64) -> u64 {
        ((b1 * MARGIN * self.unit).ceil() as u64).max(self.q[K - 2])
    }

    /// The layout (for checkpoints).
    pub fn layout(&self) -> ClassLayout {
        self.layout
    }

    /// The class of a particle with squared speed `s2`.
    #[inline(always)]
    pub fn class_of(&self, s2: f64) -> usize {
        (key(s2) - self.layout.base).clamp(0, K as i64 - 1) as usize
    }

    /// The bound of class `c` (≥ the speed of each of its particles).
    #[inline(always)]
    pub fn bound(&self, c: usize) -> f64 {
        self.s[c]
    }

    /// Σ_i S_i: the candidate rate is λ (N − 1) times this.
    #[inline(always)]
    pub fn weight(&self) -> f64 {
        self.cum[K] as f64 * self.inv_unit
    }

    /// The lowest squared speed of the top class (every other particle is slower).
    pub fn floor_sq(&self) -> f64 {
        key_floor(self.layout.base + K as i64 - 1)
    }

    /// The positions of the top class.
    pub fn top(&self) -> std::ops::Range<usize> {
        self.start[K - 1]..self.start[K]
    }

    /// The class whose cumulative weights bracket `x` < Σ n q: the largest
    /// c with `cum[c]` ≤ x (never an empty class), branch-free.
    #[inline(always)]
    fn search(&self, x: u64) -> usize {
        let mut a = 0usize;
        let mut step = K / 2;
        while step > 0 {
            if self.cum[a + step] <= x {
                a += step;
            }
            step /= 2;
        }
        a
    }

    /// The first particle of a candidate and its class, from 64 random
    /// bits `r1` (the class) and 32 bits `r2` (the member); exact (rare
    /// rejections draw from `rng`).
    #[inline(always)]
    pub fn draw<R: Rng + ?Sized>(&self, r1: u64, r2: u32, rng: &mut R) -> (usize, usize) {
        let a = self.search(lemire64(r1, self.cum[K], rng));
        let n = (self.start[a + 1] - self.start[a]) as u32;
        (self.start[a] + lemire32(r2, n, rng) as usize, a)
    }

    /// The particle [`SpeedClasses::draw`] would give now without a
    /// rejection (a prefetch hint; no randomness consumed).
    #[inline(always)]
    pub fn hint(&self, r1: u64, r2: u32) -> usize {
        let a = self.search(((r1 as u128 * self.cum[K] as u128) >> 64) as u64);
        let n = (self.start[a + 1] - self.start[a]) as u64;
        self.start[a] + ((r2 as u64 * n) >> 32) as usize
    }

    /// Prefetches what the hinted candidate will load (no effect on results).
    #[inline(always)]
    pub fn prefetch<const D: usize>(&self, w: &[[f64; D]], i: usize, j: usize) {
        prefetch(w, i);
        prefetch(w, j);
    }

    /// Moves the particle at position `p` from class `from` to class `to`
    /// along the array (each boundary crossed gives up its element to the
    /// hole) and returns its new position; the element is *not* written
    /// (the caller stores the new velocity there). A position `track` of
    /// another particle is updated if that particle is moved. The weights
    /// are stale until [`SpeedClasses::reweigh`].
    #[inline(always)]
    pub fn relocate<const D: usize>(
        &mut self,
        w: &mut [[f64; D]],
        mut p: usize,
        from: usize,
        to: usize,
        track: &mut usize,
    ) -> usize {
        if to > from {
            for c in from..to {
                let last = self.start[c + 1] - 1;
                w[p] = w[last];
                if *track == last {
                    *track = p;
                }
                p = last;
                self.start[c + 1] = last;
            }
        } else {
            for c in (to + 1..=from).rev() {
                let first = self.start[c];
                w[p] = w[first];
                if *track == first {
                    *track = p;
                }
                p = first;
                self.start[c] = first + 1;
            }
        }
        p
    }

    /// Recomputes the cumulative weights from the class sizes (after
    /// [`SpeedClasses::relocate`]; exact integers, a short dependency chain).
    #[inline(always)]
    pub fn reweigh(&mut self) {
        let mut acc = 0u64;
        for c in 0..K {
            acc += (self.start[c + 1] - self.start[c]) as u64 * self.q[c];
            self.cum[c + 1] = acc;
        }
    }

    /// Sets the top class's bound from the top speed bound `b1` (after b1
    /// grew, or after it was recomputed) and the weights.
    #[inline]
    pub fn set_top(&mut self, b1: f64) {
        let q = self.top_units(b1);
        let old = self.q[K - 1];
        if q == old {
            return;
        }
        self.q[K - 1] = q;
        self.s[K - 1] = q as f64 * self.inv_unit;
        self.reweigh();
        if self.cum[K] >> (MAX_WEIGHT_BITS - 1) != 0 {
            self.fit(self.start[K], b1);
        }
    }

    /// True if every particle of `w` is stored in its class and every bound
    /// holds (tests, checkpoint validation).
    pub fn check<const D: usize>(&self, w: &[[f64; D]]) -> bool {
        let n = w.len();
        if self.start[0] != 0 || self.start[K] != n {
            return false;
        }
        let mut cum = 0u64;
        for c in 0..K {
            if self.start[c] > self.start[c + 1] || self.cum[c] != cum {
                return false;
            }
            for v in &w[self.start[c]..self.start[c + 1]] {
                let s2 = norm2(v);
                if self.class_of(s2) != c || s2.sqrt() > self.s[c] {
                    return false;
                }
            }
            cum += (self.start[c + 1] - self.start[c]) as u64 * self.q[c];
        }
        self.cum[K] == cum
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;
    use rand_xoshiro::rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn gas(n: usize, seed: u64) -> Vec<[f64; 3]> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        (0..n)
            .map(|_| granular_kinetics::sampling::maxwellian(1.0, 1.0, &mut rng))
            .collect()
    }

    fn b1(w: &[[f64; 3]]) -> f64 {
        w.iter().map(norm2).fold(0.0, f64::max).sqrt()
    }

    #[test]
    fn build_sorts_and_bounds() {
        let mut w = gas(20_000, 1);
        let mut sorted: Vec<f64> = w.iter().map(norm2).collect();
        let top = b1(&w);
        let c = SpeedClasses::build(&mut w, top);
        assert!(c.check(&w));
        // a permutation of the input
        let mut after: Vec<f64> = w.iter().map(norm2).collect();
        sorted.sort_by(f64::total_cmp);
        after.sort_by(f64::total_cmp);
        assert_eq!(sorted, after);
        // the acceptance ⟨|g|⟩/(2⟨S⟩) of a Maxwellian (⟨|g|⟩ = 4/√π)
        let mean_s = c.weight() / w.len() as f64;
        let acc = 4.0 / std::f64::consts::PI.sqrt() / (2.0 * mean_s);
        assert!((0.55..0.71).contains(&acc), "{acc}");
        let r = SpeedClasses::restore(c.layout(), &w, b1(&w)).unwrap();
        assert_eq!((r.start, r.cum, r.q), (c.start, c.cum, c.q));
        // not grouped: refused
        let mut bad = w.clone();
        bad.swap(0, w.len() - 1);
        assert!(SpeedClasses::restore(c.layout(), &bad, b1(&w)).is_none());
    }

    /// Random relocations keep the classes, the weights and a tracked
    /// position consistent.
    #[test]
    fn relocation_keeps_invariants() {
        let mut w = gas(3000, 2);
        let mut top = b1(&w);
        let mut c = SpeedClasses::build(&mut w, top);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        for _ in 0..20_000 {
            let (i, a) = c.draw(rng.next_u64(), rng.next_u32(), &mut rng);
            let mut j = rng.random_range(0..w.len() - 1);
            j += (j >= i) as usize;
            let wj = w[j];
            let b = c.class_of(norm2(&wj));
            let f = 0.5 + 1.2 * rng.random::<f64>();
            let vi = w[i].map(|x| x * f);
            let vj = wj.map(|x| x / f);
            for v in [&vi, &vj] {
                top = top.max(norm2(v).sqrt());
            }
            let pi = c.relocate(&mut w, i, a, c.class_of(norm2(&vi)), &mut j);
            w[pi] = vi;
            assert_eq!(w[j], wj, "tracked partner");
            let mut none = usize::MAX;
            let pj = c.relocate(&mut w, j, b, c.class_of(norm2(&vj)), &mut none);
            w[pj] = vj;
            c.reweigh();
            c.set_top(top);
        }
        assert!(c.check(&w));
    }

    /// The first particle is drawn with probability S_i / Σ S.
    #[test]
    fn draws_follow_the_bounds() {
        let mut w = gas(50, 3);
        let top = b1(&w);
        let c = SpeedClasses::build(&mut w, top);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let mut hits = vec![0u32; w.len()];
        let trials = 400_000;
        for _ in 0..trials {
            let (i, a) = c.draw(rng.next_u64(), rng.next_u32(), &mut rng);
            assert_eq!(c.class_of(norm2(&w[i])), a);
            hits[i] += 1;
        }
        for (i, &h) in hits.iter().enumerate() {
            let p = c.bound(c.class_of(norm2(&w[i]))) / c.weight();
            let e = p * trials as f64;
            assert!((h as f64 - e).abs() < 5.0 * e.sqrt(), "{i}: {h} vs {e}");
        }
    }
}
