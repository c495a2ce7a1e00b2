//! Speed classes: the majorant of the exact hard-sphere jump chain.
//!
//! The velocity array is kept *partitioned* into contiguous segments, one per
//! speed class. Class `k` holds the particles whose squared (stored) speed
//! `w²` has the IEEE-754 exponent and leading mantissa bit of class `k`, so
//! that consecutive classes differ by a factor √2 in energy; its bound
//! `b_k ≥ |w|` is the class's upper speed. The lowest class also holds
//! everything slower (bound still valid), the highest everything faster, with
//! a bound that is the running maximum of its members (again a true bound).
//!
//! Because homogeneous DSMC particles carry no identity, a particle whose class
//! changes is moved by swaps along segment boundaries (O(Δk) swaps), so the
//! structure costs no memory beyond the velocity array itself.
//!
//! Candidate selection (see the crate docs) needs the class weights
//! `W_k = n_k b_k`; they live in a Fenwick tree over the K classes.

/// Number of speed classes.
pub const K: usize = 128;

/// The `w²` value `2^LOW_EXP` is the upper edge of the lowest class' first half.
const LOW_EXP: i64 = -48;
/// Class id (exponent·2 + top mantissa bit) of class 0.
const ID_LO: i64 = 2 * (1023 + LOW_EXP);

/// The class of a squared speed (clamped to `[0, K)`): exponent and top
/// mantissa bit of the IEEE-754 representation, i.e. ⌊2 log2 w²⌋ up to the
/// √2-spacing.
#[inline(always)]
pub fn class_of(w2: f64) -> usize {
    let id = (w2.to_bits() >> 51) as i64 - ID_LO;
    id.clamp(0, K as i64 - 1) as usize
}

/// Static upper bound of |w| in class `k` (the top class has a dynamic bound).
fn static_bound(k: usize) -> f64 {
    let id = ID_LO + k as i64;
    let e = (id >> 1) - 1023;
    let m = if id & 1 == 0 { 1.5 } else { 2.0 };
    (m * 2f64.powi(e as i32)).sqrt()
}

/// Fenwick (binary indexed) tree of class weights with sampling by descent.
#[derive(Debug, Clone)]
struct Fenwick {
    tree: [f64; K],
}

impl Fenwick {
    fn from_weights(w: &[f64; K]) -> Self {
        let mut tree = *w;
        for i in 0..K {
            let j = i | (i + 1);
            if j < K {
                tree[j] += tree[i];
            }
        }
        Self { tree }
    }
    #[inline(always)]
    fn add(&mut self, mut i: usize, dv: f64) {
        while i < K {
            self.tree[i] += dv;
            i |= i + 1;
        }
    }
    fn total(&self) -> f64 {
        // K is a power of two: the last node holds the full sum.
        self.tree[K - 1]
    }
    /// Smallest index whose prefix sum exceeds `u` (0 ≤ u < total).
    #[inline(always)]
    fn find(&self, mut u: f64) -> usize {
        // Descent over the implicit tree; node `idx` (1-based) covers
        // (idx − lowbit(idx), idx].
        let mut idx = 0usize;
        let mut step = K / 2;
        while step > 0 {
            let next = idx + step;
            let t = self.tree[next - 1];
            // branch-free: the comparison is unpredictable
            let take = t <= u;
            u -= if take { t } else { 0.0 };
            idx = if take { next } else { idx };
            step /= 2;
        }
        idx.min(K - 1)
    }
}

/// The partition of the velocity array into speed classes.
#[derive(Debug, Clone)]
pub struct SpeedClasses {
    /// `start[k]..start[k+1]` is the segment of class k.
    start: [usize; K + 1],
    bound: [f64; K],
    fenwick: Fenwick,
}

impl SpeedClasses {
    /// Partitions `w` in place (counting sort) and builds the weights.
    pub fn build<const D: usize>(w: &mut [[f64; D]]) -> Self {
        let mut counts = [0usize; K];
        let mut top = static_bound(K - 1);
        for v in w.iter() {
            let w2 = norm2(v);
            let k = class_of(w2);
            counts[k] += 1;
            if k == K - 1 {
                top = top.max(w2.sqrt());
            }
        }
        let mut start = [0usize; K + 1];
        for k in 0..K {
            start[k + 1] = start[k] + counts[k];
        }
        // in-place cycle sort into segments (American flag sort, one pass)
        let mut next = start;
        for k in 0..K {
            while next[k] < start[k + 1] {
                let p = next[k];
                let c = class_of(norm2(&w[p]));
                if c == k {
                    next[k] += 1;
                } else {
                    w.swap(p, next[c]);
                    next[c] += 1;
                }
            }
        }
        let mut bound = [0.0; K];
        for (k, b) in bound.iter_mut().enumerate() {
            *b = static_bound(k);
        }
        bound[K - 1] = top;
        let mut weights = [0.0; K];
        for k in 0..K {
            weights[k] = counts[k] as f64 * bound[k];
        }
        Self {
            start,
            bound,
            fenwick: Fenwick::from_weights(&weights),
        }
    }

    /// Σ_k n_k b_k: the total candidate weight.
    #[inline(always)]
    pub fn total_weight(&self) -> f64 {
        self.fenwick.total()
    }

    /// Recomputes the Fenwick tree from the counts (removes rounding drift).
    pub fn refresh(&mut self) {
        let mut weights = [0.0; K];
        for k in 0..K {
            weights[k] = (self.start[k + 1] - self.start[k]) as f64 * self.bound[k];
        }
        self.fenwick = Fenwick::from_weights(&weights);
    }

    /// The (dynamic) bound of the top class.
    pub fn top_bound(&self) -> f64 {
        self.bound[K - 1]
    }

    /// Sets the top-class bound (checkpoint restore; must be a true bound:
    /// it is never lowered below the members' maximum speed).
    pub fn set_top_bound(&mut self, b: f64) {
        if b > self.bound[K - 1] {
            self.bound[K - 1] = b;
            self.refresh();
        }
    }

    /// The speed bound of class `k`.
    #[inline(always)]
    pub fn bound(&self, k: usize) -> f64 {
        self.bound[k]
    }

    /// Draws a particle position with probability ∝ its class bound, from two
    /// uniforms `u1 ∈ [0,1)` (class) and the raw 64-bit `r2` (member).
    /// Returns `(position, class)`.
    #[inline(always)]
    pub fn sample(&self, u1: f64, r2: u64) -> (usize, usize) {
        loop {
            let k = self.fenwick.find(u1 * self.fenwick.total());
            let (a, b) = (self.start[k], self.start[k + 1]);
            if b > a {
                return (a + uniform_index(r2, b - a), k);
            }
            // Rounding put us on an empty class: fall back to a scan for the
            // first non-empty class at or after k (probability ~1e-16).
            for kk in (k..K).chain(0..k) {
                if self.start[kk + 1] > self.start[kk] {
                    let (a, b) = (self.start[kk], self.start[kk + 1]);
                    return (a + uniform_index(r2, b - a), kk);
                }
            }
        }
    }

    /// After the velocity at position `p` (class `from` before the change)
    /// was modified: moves it to the segment of its new class and keeps the
    /// bounds true. `*track` is kept pointing at the same particle if the
    /// swaps move it. Returns the new position.
    #[inline]
    pub fn update<const D: usize>(
        &mut self,
        w: &mut [[f64; D]],
        p: usize,
        from: usize,
        track: &mut usize,
    ) -> usize {
        let w2 = norm2(&w[p]);
        let to = class_of(w2);
        if to == from {
            if to == K - 1 && w2.sqrt() > self.bound[K - 1] {
                let n_top = (self.start[K] - self.start[K - 1]) as f64;
                let s = w2.sqrt();
                self.fenwick.add(K - 1, n_top * (s - self.bound[K - 1]));
                self.bound[K - 1] = s;
            }
            return p;
        }
        self.relocate(w, p, from, to, track)
    }

    /// Moves the particle at position `p` from the segment of class `from` to
    /// that of class `to` (O(|to − from|) swaps).
    #[inline]
    fn relocate<const D: usize>(
        &mut self,
        w: &mut [[f64; D]],
        mut p: usize,
        from: usize,
        to: usize,
        track: &mut usize,
    ) -> usize {
        let mut swap = |w: &mut [[f64; D]], p: usize, q: usize| {
            if p != q {
                w.swap(p, q);
                if *track == q {
                    *track = p;
                } else if *track == p {
                    *track = q;
                }
            }
        };
        if to > from {
            for c in from..to {
                let last = self.start[c + 1] - 1;
                swap(w, p, last);
                self.start[c + 1] -= 1;
                p = last;
            }
        } else {
            for c in (to + 1..=from).rev() {
                let first = self.start[c];
                swap(w, p, first);
                self.start[c] += 1;
                p = first;
            }
        }
        self.fenwick.add(from, -self.bound[from]);
        if to == K - 1 {
            let s = norm2(&w[p]).sqrt();
            if s > self.bound[K - 1] {
                // raise the dynamic bound of the top class for all its members
                let n_top = (self.start[K] - self.start[K - 1]) as f64;
                let old = self.bound[K - 1];
                self.bound[K - 1] = s;
                self.fenwick.add(K - 1, (n_top - 1.0) * (s - old));
            }
        }
        self.fenwick.add(to, self.bound[to]);
        p
    }

    /// Checks the invariant: every particle lies in the segment of its class,
    /// and the top-class bound holds. Used by tests.
    pub fn check<const D: usize>(&self, w: &[[f64; D]]) -> bool {
        (0..K).all(|k| {
            w[self.start[k]..self.start[k + 1]].iter().all(|v| {
                let w2 = norm2(v);
                class_of(w2) == k && w2.sqrt() <= self.bound[k]
            })
        }) && self.start[K] == w.len()
    }
}

/// Uniform index in `[0, n)` from 64 random bits (multiply-shift; bias ≤ n/2⁶⁴).
#[inline(always)]
pub fn uniform_index(r: u64, n: usize) -> usize {
    ((r as u128 * n as u128) >> 64) as usize
}

#[inline(always)]
fn norm2<const D: usize>(v: &[f64; D]) -> f64 {
    granular_kinetics::vector::norm2(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_bounds_are_upper_bounds() {
        for &w2 in &[1e-20, 1e-3, 0.7, 1.0, 1.49, 1.5, 1.99, 2.0, 3.7, 1e4] {
            let k = class_of(w2);
            assert!(w2.sqrt() <= static_bound(k) || k == K - 1, "{w2}");
            if k > 0 {
                assert!(w2.sqrt() > static_bound(k - 1), "{w2}");
            }
        }
        assert_eq!(class_of(0.0), 0);
    }

    #[test]
    fn fenwick_find_matches_linear_scan() {
        let mut w = [0.0; K];
        for (i, x) in w.iter_mut().enumerate() {
            *x = ((i * 37) % 11) as f64;
        }
        let f = Fenwick::from_weights(&w);
        let total: f64 = w.iter().sum();
        assert!((f.total() - total).abs() < 1e-9);
        for j in 0..1000 {
            let u = total * j as f64 / 1000.0;
            let mut acc = 0.0;
            let mut expect = 0;
            for (i, x) in w.iter().enumerate() {
                if acc + x > u {
                    expect = i;
                    break;
                }
                acc += x;
            }
            assert_eq!(f.find(u), expect, "u = {u}");
        }
    }
}
