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
//! ⟨|g|⟩ / (2⟨S⟩) is ≈ 0.58 with [`CLASSES`] = 8 (the ideal S_i = |w_i|
//! gives 1/√2); the global bound b1 + b2 of [`crate::majorant::Majorant`]
//! gives ≈ 0.22 at N = 10⁵.
//!
//! **Classes.** The S_i are class bounds. A squared speed s² has the key
//! `s².to_bits() >> 52` (its binary exponent: classes one octave of s², √2
//! of speed wide); class c = key − base clamped to [0, K − 1]. A class
//! below the top holds squared speeds below the smallest s² of the next key
//! and its bound is the square root of that limit (rounded up, in integer
//! units of 2^−F); the top class's bound is the majorant's b1. The base puts
//! the top class above 12⟨|w|²⟩ (set whenever the layout is rebuilt: at the
//! start, at every rescaling and white-noise kick).
//!
//! **Regions.** The velocities are stored grouped by class (class c at
//! `start[c] .. start[c + 1]`). When a collision moves a particle to
//! another class it travels along the array by one boundary per class
//! crossed (the element at each boundary takes its place), a few copies
//! near the K boundaries, which stay in cache. Particles are exchangeable:
//! the order of the velocities carries no physics.
//!
//! **Windows.** The first particle is drawn through fixed windows, not the
//! moving regions: class c with probability C_c q_c / Σ C q (exact integer
//! arithmetic, [`lemire64`]), then a uniform position in its window of C_c
//! positions ([`lemire32`]), which contains the region with a margin; a
//! position outside the region is a void candidate (no collision). Each
//! particle is proposed with probability S_c / Σ_c C_c S_c, i.e. the rate is
//! Λ = λ (N − 1) Σ C S, a few per cent above the ideal. A candidate's
//! positions thus depend on its random words alone, not on the collisions
//! before it: they are drawn [`AHEAD`] candidates early, the velocities
//! prefetched, and the next candidate never waits for the previous
//! collision's bookkeeping. The windows (and the weights) change only when
//! a region leaves its window or the top bound changes; then the drawn
//! candidates are drawn again from their words.

use crate::majorant::{lemire32, lemire64, prefetch, Selector};
use granular_kinetics::vector::norm2;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Number of speed classes.
pub const CLASSES: usize = 8;
const K: usize = CLASSES;

/// The key of a squared speed is its bits shifted right by this: 52 keeps
/// the exponent (classes one octave of s² wide), 51 also the first
/// mantissa bit (two classes per octave).
const KEY_SHIFT: u32 = 52;

/// Candidates drawn ahead of their turn.
pub const AHEAD: usize = 16;

/// Relative margin of the class bounds over the square roots of their
/// limits (covers the rounding of |w|² and of the square root, ≤ 4·2⁻⁵³).
const MARGIN: f64 = 1.0 + 1.0 / (1u64 << 50) as f64;

/// Headroom of the top class's squared limit over ⟨|w|²⟩ when the layout is set.
const TOP_OVER_MEAN: f64 = 4.0;

/// The total integer weight Σ C_c q_c stays below 2^`MAX_WEIGHT_BITS`: no
/// overflow, and the class draw's rejection has probability below 2⁻¹⁶.
const MAX_WEIGHT_BITS: u32 = 48;

/// The key of a squared speed.
#[inline(always)]
fn key(s2: f64) -> i64 {
    (s2.to_bits() >> KEY_SHIFT) as i64
}

/// The smallest squared speed of key `k`.
#[inline]
fn key_floor(k: i64) -> f64 {
    f64::from_bits((k as u64) << KEY_SHIFT)
}

/// The margin of a window around a region of `n` positions.
#[inline]
fn window_margin(n: usize) -> usize {
    8 + n / 128
}

/// A candidate drawn ahead: its random words, the positions and class
/// they give under the windows at the time, and whether that is still so.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Class, member and partner, acceptance.
    pub words: [u64; 3],
    /// Position of the first particle (in its class's window).
    pub i: u32,
    /// Position of the partner (uniform among the other positions).
    pub j: u32,
    /// The first particle's class.
    pub class: u8,
    /// False after the windows changed: draw again from the words.
    pub drawn: bool,
}

/// The state of a [`SpeedClasses`] that the velocities do not determine
/// (checkpoints).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassState {
    /// The key of class 0 (lower keys are in class 0 too).
    pub base: i64,
    /// The bounds are integers in units of 2^−`frac_bits`.
    pub frac_bits: i32,
    /// The windows: class c draws positions in `window[c] .. window[c + 1]`
    /// (as pairs: `[lo, hi]`).
    pub windows: Vec<[u64; 2]>,
    /// The candidates drawn ahead, in order of use from `head`.
    pub ahead: Vec<Candidate>,
    /// The next candidate to use.
    pub head: usize,
}

/// Speed classes of the particles (see the module documentation).
#[derive(Debug, Clone)]
pub struct SpeedClasses {
    base: i64,
    frac_bits: i32,
    /// Bounds in units of 2^−F.
    q: [u64; K],
    /// Bounds as numbers (q · 2^−F).
    s: [f64; K],
    /// 2^F and 2^−F.
    unit: f64,
    inv_unit: f64,
    /// Class c occupies `start[c] .. start[c + 1]`.
    start: [usize; K + 1],
    /// Class c's window `lo[c] .. hi[c]`.
    lo: [usize; K],
    hi: [usize; K],
    /// `cum[c]` = Σ_{c' < c} C_c' q_c' (C: window lengths).
    cum: [u64; K + 1],
    /// A region left its window (set by `relocate`, cleared by `settle`).
    outside: bool,
    /// Candidates drawn ahead (a ring) and the next one.
    ahead: [Candidate; AHEAD],
    head: usize,
    /// Window changes so far (diagnostics).
    rebalances: u64,
}

impl SpeedClasses {
    /// Sorts `w` by class (in place, deterministic) with the base set from
    /// ⟨|w|²⟩ and the top bound from `b1` (≥ every speed); draws the first
    /// [`AHEAD`] candidates from `sel` (rejections from `rng`).
    pub fn build<const D: usize, R: Rng + ?Sized>(
        w: &mut [[f64; D]],
        b1: f64,
        sel: &mut Selector,
        rng: &mut R,
    ) -> Self {
        let n = w.len();
        let mean = w.iter().map(norm2).sum::<f64>() / n as f64;
        let top = key((TOP_OVER_MEAN * mean).max(f64::MIN_POSITIVE)) + 1;
        let keys = 1i64 << (63 - KEY_SHIFT);
        let base = (top + 1 - K as i64).clamp(keys / 32, keys - keys / 32);
        let mut c = Self::empty(base, 0);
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
        c.fit(b1);
        c.set_windows();
        for k in 0..AHEAD {
            sel.ensure(3);
            let words = sel.take3();
            c.ahead[k] = c.draw(words, sel, rng);
        }
        c
    }

    /// The classes of velocities `w` stored by a [`SpeedClasses`] with
    /// state `st` (grouped by class), the top bound from `b1`: the same
    /// classes as those that stored them. `None` if `w` is not grouped by
    /// class, a region is outside its window, `b1` does not bound the top
    /// class, or the state is malformed.
    pub fn restore<const D: usize>(st: &ClassState, w: &[[f64; D]], b1: f64) -> Option<Self> {
        let keys = 1i64 << (63 - KEY_SHIFT);
        let n = w.len();
        if !(keys / 32..=keys - keys / 32).contains(&st.base)
            || !(-900..=900).contains(&st.frac_bits)
            || st.windows.len() != K
            || st.ahead.len() != AHEAD
            || st.head >= AHEAD
        {
            return None;
        }
        let mut c = Self::empty(st.base, st.frac_bits);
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
            *s = n;
        }
        if !(b1 * b1 >= c.floor_sq() || c.start[K - 1] == n) {
            return None;
        }
        for (m, win) in st.windows.iter().enumerate() {
            let (lo, hi) = (win[0] as usize, win[1] as usize);
            if lo > c.start[m] || hi < c.start[m + 1] || hi > n || lo >= hi {
                return None;
            }
            c.lo[m] = lo;
            c.hi[m] = hi;
        }
        c.set_bounds(b1);
        if c.cum[K] >> MAX_WEIGHT_BITS != 0 {
            return None;
        }
        for (d, a) in c.ahead.iter_mut().zip(&st.ahead) {
            let fits = |x: u32| (x as usize) < n;
            if !fits(a.i) || !fits(a.j) || a.i == a.j || a.class as usize >= K {
                return None;
            }
            *d = *a;
        }
        c.head = st.head;
        Some(c)
    }

    /// The state the velocities do not determine (see [`ClassState`]).
    pub fn state(&self) -> ClassState {
        ClassState {
            base: self.base,
            frac_bits: self.frac_bits,
            windows: (0..K)
                .map(|c| [self.lo[c] as u64, self.hi[c] as u64])
                .collect(),
            ahead: self.ahead.to_vec(),
            head: self.head,
        }
    }

    fn empty(base: i64, frac_bits: i32) -> Self {
        Self {
            base,
            frac_bits,
            q: [0; K],
            s: [0.0; K],
            unit: 1.0,
            inv_unit: 1.0,
            start: [0; K + 1],
            lo: [0; K],
            hi: [0; K],
            cum: [0; K + 1],
            outside: false,
            ahead: [Candidate::default(); AHEAD],
            head: 0,
            rebalances: 0,
        }
    }

    /// Chooses the bound unit 2^−F for top bound `b1` (the total weight
    /// below 2^`MAX_WEIGHT_BITS` with room for b1 to grow 8-fold) and sets
    /// the bounds.
    fn fit(&mut self, b1: f64) {
        let n = self.start[K];
        let smax = b1.max(self.floor_sq().sqrt()) * 8.0;
        // (windows exceed the regions by less than N)
        let log_n = ((2 * n) as f64).log2().ceil() as i32;
        let log_s = smax.log2().ceil() as i32;
        self.frac_bits = (MAX_WEIGHT_BITS as i32 - 1 - log_n - log_s).clamp(-900, 900);
        self.set_bounds(b1);
    }

    /// Sets every bound for the current unit and top bound `b1`, and the
    /// weights.
    fn set_bounds(&mut self, b1: f64) {
        self.unit = 2f64.powi(self.frac_bits);
        self.inv_unit = 2f64.powi(-self.frac_bits);
        for c in 0..K - 1 {
            let lim = key_floor(self.base + c as i64 + 1);
            self.q[c] = (lim.sqrt() * MARGIN * self.unit).ceil() as u64;
        }
        self.q[K - 1] = self.top_units(b1);
        for c in 0..K {
            self.s[c] = self.q[c] as f64 * self.inv_unit;
        }
        self.reweigh();
    }

    /// The windows around the current regions, with margins.
    fn set_windows(&mut self) {
        let n = self.start[K];
        for c in 0..K {
            let m = window_margin(self.start[c + 1] - self.start[c]);
            self.lo[c] = self.start[c].saturating_sub(m);
            self.hi[c] = (self.start[c + 1] + m).min(n);
        }
        self.reweigh();
    }

    /// The cumulative weights of the windows.
    fn reweigh(&mut self) {
        let mut acc = 0u64;
        for c in 0..K {
            acc += (self.hi[c] - self.lo[c]) as u64 * self.q[c];
            self.cum[c + 1] = acc;
        }
    }

    /// The top class's bound for top speed bound `b1`, in units.
    #[inline]
    fn top_units(&self, b1: f64) -> u64 {
        ((b1 * MARGIN * self.unit).ceil() as u64).max(self.q[K - 2])
    }

    /// The class of a particle with squared speed `s2`.
    #[inline(always)]
    pub fn class_of(&self, s2: f64) -> usize {
        (key(s2) - self.base).clamp(0, K as i64 - 1) as usize
    }

    /// The bound of class `c` (≥ the speed of each of its particles).
    #[inline(always)]
    pub fn bound(&self, c: usize) -> f64 {
        self.s[c]
    }

    /// Σ_c C_c S_c: the candidate rate is λ (N − 1) times this.
    #[inline(always)]
    pub fn weight(&self) -> f64 {
        self.cum[K] as f64 * self.inv_unit
    }

    /// The lowest squared speed of the top class (every other particle is slower).
    pub fn floor_sq(&self) -> f64 {
        key_floor(self.base + K as i64 - 1)
    }

    /// The positions of the top class.
    pub fn top(&self) -> std::ops::Range<usize> {
        self.start[K - 1]..self.start[K]
    }

    /// Window changes so far.
    pub fn rebalances(&self) -> u64 {
        self.rebalances
    }

    /// The class whose cumulative window weights bracket `x` < Σ C q: the
    /// largest c with `cum[c]` ≤ x, branch-free.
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

    /// The candidate of `words` under the current windows (exact; rare
    /// rejections draw from `rng`).
    #[inline(always)]
    fn draw<R: Rng + ?Sized>(&self, words: [u64; 3], sel: &Selector, rng: &mut R) -> Candidate {
        let a = self.search(lemire64(words[0], self.cum[K], rng));
        let len = (self.hi[a] - self.lo[a]) as u32;
        let i = self.lo[a] + lemire32(words[1] as u32, len, rng) as usize;
        let j = sel.other((words[1] >> 32) as u32, i, rng);
        Candidate {
            words,
            i: i as u32,
            j: j as u32,
            class: a as u8,
            drawn: true,
        }
    }

    /// The next candidate: the one drawn [`AHEAD`] candidates ago (drawn
    /// again if the windows changed since), replaced by a new one from
    /// `sel` whose velocities in `w` are prefetched. Its first particle is
    /// real if [`SpeedClasses::holds`] it.
    #[inline(always)]
    pub fn next<const D: usize, R: Rng + ?Sized>(
        &mut self,
        sel: &mut Selector,
        w: &[[f64; D]],
        rng: &mut R,
    ) -> Candidate {
        let h = self.head;
        let mut c = self.ahead[h];
        if !c.drawn {
            c = self.draw(c.words, sel, rng);
        }
        sel.ensure(3);
        let fresh = self.draw(sel.take3(), sel, rng);
        prefetch(w, fresh.i as usize);
        prefetch(w, fresh.j as usize);
        self.ahead[h] = fresh;
        self.head = (h + 1) % AHEAD;
        c
    }

    /// True if position `i` is in the region of class `a` (a real candidate).
    #[inline(always)]
    pub fn holds(&self, i: u32, a: u8) -> bool {
        let (i, a) = (i as usize, a as usize);
        self.start[a] <= i && i < self.start[a + 1]
    }

    /// Moves the particle at position `p` from class `from` to class `to`
    /// along the array (each boundary crossed gives up its element to the
    /// hole) and returns its new position; the element is *not* written
    /// (the caller stores the new velocity there). A position `track` of
    /// another particle is updated if that particle is moved. Call
    /// [`SpeedClasses::settle`] before the next candidate.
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
                self.outside |= last < self.lo[c + 1];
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
                self.outside |= first + 1 > self.hi[c - 1];
            }
        }
        p
    }

    /// After relocations: if a region left its window, sets new windows
    /// (and weights) around the regions and returns true (the candidate
    /// rate changed).
    #[inline(always)]
    pub fn settle(&mut self) -> bool {
        if !self.outside {
            return false;
        }
        self.outside = false;
        self.set_windows();
        self.redraw();
        self.rebalances += 1;
        true
    }

    /// Marks the candidates drawn ahead for drawing again (the windows or
    /// weights changed).
    fn redraw(&mut self) {
        for c in self.ahead.iter_mut() {
            c.drawn = false;
        }
    }

    /// Sets the top class's bound from the top speed bound `b1` (after b1
    /// grew, or after it was recomputed); true if the weights changed.
    #[inline]
    pub fn set_top(&mut self, b1: f64) -> bool {
        let q = self.top_units(b1);
        if q == self.q[K - 1] {
            return false;
        }
        self.q[K - 1] = q;
        self.s[K - 1] = q as f64 * self.inv_unit;
        self.reweigh();
        if self.cum[K] >> (MAX_WEIGHT_BITS - 1) != 0 {
            self.fit(b1);
        }
        self.redraw();
        true
    }

    /// True if every particle of `w` is stored in its class, every bound
    /// holds and every region is in its window (tests, checkpoint
    /// validation).
    pub fn check<const D: usize>(&self, w: &[[f64; D]]) -> bool {
        let n = w.len();
        if self.start[0] != 0 || self.start[K] != n {
            return false;
        }
        let mut cum = 0u64;
        for c in 0..K {
            if self.start[c] > self.start[c + 1]
                || self.cum[c] != cum
                || self.lo[c] > self.start[c]
                || self.hi[c] < self.start[c + 1]
                || self.hi[c] > n
            {
                return false;
            }
            for v in &w[self.start[c]..self.start[c + 1]] {
                let s2 = norm2(v);
                if self.class_of(s2) != c || s2.sqrt() > self.s[c] {
                    return false;
                }
            }
            cum += (self.hi[c] - self.lo[c]) as u64 * self.q[c];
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

    fn setup(n: usize, seed: u64) -> (Vec<[f64; 3]>, SpeedClasses, Selector, Xoshiro256PlusPlus) {
        let mut w = gas(n, seed);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed + 100);
        let mut sel = Selector::new(&rng, n);
        let top = b1(&w);
        let c = SpeedClasses::build(&mut w, top, &mut sel, &mut rng);
        (w, c, sel, rng)
    }

    #[test]
    fn build_sorts_and_bounds() {
        let before = gas(20_000, 1);
        let (w, c, _, _) = setup(20_000, 1);
        assert!(c.check(&w));
        // a permutation of the input
        let sorted = |v: &[[f64; 3]]| {
            let mut s: Vec<f64> = v.iter().map(norm2).collect();
            s.sort_by(f64::total_cmp);
            s
        };
        assert_eq!(sorted(&before), sorted(&w));
        // the acceptance ⟨|g|⟩/(2⟨S⟩) of a Maxwellian (⟨|g|⟩ = 4/√π),
        // windows included
        let mean_s = c.weight() / w.len() as f64;
        let acc = 4.0 / std::f64::consts::PI.sqrt() / (2.0 * mean_s);
        assert!((0.5..0.71).contains(&acc), "{acc}");
        let r = SpeedClasses::restore(&c.state(), &w, b1(&w)).unwrap();
        assert_eq!((r.start, r.cum, r.q), (c.start, c.cum, c.q));
        assert_eq!(r.state(), c.state());
        // not grouped: refused
        let mut bad = w.clone();
        bad.swap(0, w.len() - 1);
        assert!(SpeedClasses::restore(&c.state(), &bad, b1(&w)).is_none());
    }

    /// Random relocations keep the classes, the windows, the weights and a
    /// tracked position consistent.
    #[test]
    fn relocation_keeps_invariants() {
        let (mut w, mut c, mut sel, mut rng) = setup(3000, 2);
        let mut top = b1(&w);
        let mut moved = 0;
        for _ in 0..20_000 {
            let cand = c.next(&mut sel, &w, &mut rng);
            if !c.holds(cand.i, cand.class) {
                continue;
            }
            let (i, a, mut j) = (cand.i as usize, cand.class as usize, cand.j as usize);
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
            c.settle();
            c.set_top(top);
            moved += 1;
        }
        assert!(moved > 15_000 && c.rebalances() > 0, "{moved}");
        assert!(c.check(&w));
    }

    /// Each particle is proposed with probability S_i / Σ C S; the partner
    /// uniformly among the others.
    #[test]
    fn proposals_follow_the_bounds() {
        let (w, mut c, mut sel, mut rng) = setup(50, 3);
        let mut hits = vec![0u32; w.len()];
        let mut first = vec![0u32; w.len()];
        let mut partners = vec![0u32; w.len()];
        let trials = 400_000;
        for _ in 0..trials {
            let cand = c.next(&mut sel, &w, &mut rng);
            assert!(cand.i != cand.j);
            first[cand.i as usize] += 1;
            partners[cand.j as usize] += 1;
            if c.holds(cand.i, cand.class) {
                assert_eq!(c.class_of(norm2(&w[cand.i as usize])), cand.class as usize);
                hits[cand.i as usize] += 1;
            }
        }
        for (i, (&h, &p)) in hits.iter().zip(&partners).enumerate() {
            let e = c.bound(c.class_of(norm2(&w[i]))) / c.weight() * trials as f64;
            assert!((h as f64 - e).abs() < 5.0 * e.sqrt(), "{i}: {h} vs {e}");
            // uniform among the positions other than the first
            let e = (trials - first[i]) as f64 / (w.len() - 1) as f64;
            assert!((p as f64 - e).abs() < 5.0 * e.sqrt(), "{i}: {p} vs {e}");
        }
    }
}
