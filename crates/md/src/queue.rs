//! The event queue: a complete binary tournament tree over the particles'
//! next-event times.
//!
//! Every particle owns exactly one key (the time of its earliest predicted
//! event); an update walks from the leaf to the root, O(log N), and the
//! minimum is the root. Stale events are not removed from the tree: they are
//! recognised when they reach the root by comparing event counters
//! (the "one event per particle" scheme of Rapaport, *The Art of Molecular
//! Dynamics Simulation*, 2nd ed., ch. 14). Ties are broken by the lower
//! particle index, so the order of simultaneous events is deterministic.
//!
//! The update is tuned for the engine's pattern (the minimum's particle and
//! its partner are rescheduled after every event): the internal nodes store
//! the keys as order-preserving unsigned integers (the private `ord`: the
//! bits of a non-negative key with the sign bit set, a negative key's bits
//! complemented), so a level of the leaf-to-root walk is one integer
//! compare and two conditional moves with the tie rule folded into the
//! compare, the running winner stays in
//! registers (no store-to-load round trip per level), and [`EventTree::min`]
//! prefetches what the next update of the minimum's particle will touch.
//! The result (index and key bits) is the same as that of the plain
//! tournament for every sequence of updates.

use granular_kinetics::memory::{self, HugeVec};

/// One node of the tree: the minimal key below it, as [`ord`] bits, and its
/// index (the key is stored inline, so a level of the update reads one
/// cache line and no second, dependent load).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(16))]
struct Node {
    ord: u64,
    idx: u32,
}

/// Keys per leaf group: the lowest `log2 GROUP` levels of the tournament
/// are recomputed from one cache line of keys instead of being stored.
const GROUP: usize = 8;

/// Levels of the tree, counted from the group leaves, that
/// [`EventTree::min`] prefetches for the next update (higher levels are
/// few enough to stay in cache).
const PREFETCH_LEVELS: usize = 3;

/// A hint to load the cache line at `x` (no effect on results).
#[inline(always)]
fn prefetch<T>(x: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is only a hint; it never faults and reads nothing
    // observable, whatever the address.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(x as *const i8);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// Sign bit of an `f64`.
const SIGN: u64 = 1 << 63;

/// The key `k` as an unsigned integer with the order of `<` on `f64`
/// (`-0.0` and `+0.0` map to the same value, as they compare equal).
///
/// For non-negative keys the bits are already ordered, the sign bit is set
/// to put them above the negative ones; negative keys are complemented.
#[inline(always)]
fn ord(k: f64) -> u64 {
    // `+ 0.0` turns `-0.0` into `+0.0` and leaves every other value alone.
    let b = (k + 0.0).to_bits();
    let neg = 0u64.wrapping_sub(b >> 63);
    b ^ (neg | SIGN)
}

/// The inverse of [`ord`] (exact except that `-0.0` comes back as `+0.0`).
#[inline(always)]
fn unord(o: u64) -> f64 {
    let neg = 0u64.wrapping_sub((!o) >> 63);
    f64::from_bits(o ^ (neg | SIGN))
}

/// `(a, ai)` if `a < bound`, else `(b, bi)`, without a branch.
///
/// The outcome is unpredictable (it is a bit of the path to a random leaf);
/// written as `if` (or with masks), the compiler turns the select into a
/// branch because an operand comes from memory, which then mispredicts on
/// about half of the levels.
#[inline(always)]
fn select_less(a: u64, ai: u32, b: u64, bi: u32, bound: u64) -> (u64, u32) {
    #[cfg(target_arch = "x86_64")]
    {
        let (mut o, mut i) = (b, bi);
        // SAFETY: register-only instructions (compare, conditional moves):
        // no memory access, no stack use, flags are declared clobbered by
        // default (no `preserves_flags`).
        unsafe {
            std::arch::asm!(
                "cmp {a}, {bound}",
                "cmovb {o}, {a}",
                "cmovb {i:e}, {ai:e}",
                a = in(reg) a,
                ai = in(reg) ai,
                bound = in(reg) bound,
                o = inout(reg) o,
                i = inout(reg) i,
                options(pure, nomem, nostack),
            );
        }
        (o, i)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        if a < bound {
            (a, ai)
        } else {
            (b, bi)
        }
    }
}

/// Tournament tree of `f64` keys, one per particle.
///
/// The keys live in a flat array; groups of 8 consecutive keys (one
/// cache line) are the leaves of a binary tournament over the groups. An
/// update rewrites one key, reduces its group pairwise (exactly the lowest
/// three levels of a full binary tournament, with the same tie rule) and
/// walks the group tree, which is small enough to stay in cache.
#[derive(Debug, Clone)]
pub struct EventTree {
    /// Number of group leaves (a power of two).
    size: usize,
    /// The keys, `GROUP size` of them (+∞ beyond the particles).
    keys: HugeVec<f64>,
    /// `node[p]`: the minimal (key, index) below node `p` (1-based heap
    /// layout; group leaves at `size..2 size`, siblings share a cache line).
    node: HugeVec<Node>,
    /// Whether a key `-0.0` was ever set: [`EventTree::min`] then reads the
    /// key back from `keys` (bit-exact) instead of inverting [`ord`].
    neg_zero: bool,
}

impl EventTree {
    /// A tree for `n` keys, all +∞.
    pub fn new(n: usize) -> Self {
        let size = n.max(1).div_ceil(GROUP).next_power_of_two();
        let mut node = memory::filled(
            2 * size,
            Node {
                ord: ord(f64::INFINITY),
                idx: 0,
            },
        );
        for g in 0..size {
            node[size + g].idx = (g * GROUP) as u32;
        }
        for p in (1..size).rev() {
            node[p] = node[2 * p];
        }
        Self {
            size,
            keys: memory::filled(GROUP * size, f64::INFINITY),
            node,
            neg_zero: false,
        }
    }

    /// The minimal key and its index in group `g`: a pairwise reduction,
    /// ties to the lower index.
    #[inline(always)]
    fn group_min(&self, g: usize) -> (f64, u32) {
        debug_assert!((g + 1) * GROUP <= self.keys.len());
        // SAFETY: callers pass g = i / GROUP with i < keys.len() = GROUP size.
        let k: &[f64; GROUP] =
            unsafe { &*(self.keys.as_ptr().add(g * GROUP) as *const [f64; GROUP]) };
        let base = (g * GROUP) as u32;
        let pick = |a: (f64, u32), b: (f64, u32)| if b.0 < a.0 { b } else { a };
        let leaf = |m: usize| (k[m], base + m as u32);
        let a = pick(leaf(0), leaf(1));
        let b = pick(leaf(2), leaf(3));
        let c = pick(leaf(4), leaf(5));
        let d = pick(leaf(6), leaf(7));
        pick(pick(a, b), pick(c, d))
    }

    /// Sets key `i` to `k` and restores the tournament, O(log N).
    ///
    /// The walk always goes to the root and keeps the running winner in
    /// registers: at each level it loads only the sibling, whose address
    /// depends on `i` alone (all loads of the path can be in flight at
    /// once), and the dependent chain is one integer compare and select per
    /// level, without branches (the outcomes are unpredictable).
    #[inline]
    pub fn update(&mut self, i: usize, k: f64) {
        assert!(i < self.keys.len(), "key index out of range");
        debug_assert!(!k.is_nan(), "NaN key");
        self.keys[i] = k;
        self.neg_zero |= k.to_bits() == SIGN;
        let g = i / GROUP;
        let (key, mut idx) = self.group_min(g);
        let mut o = ord(key);
        let p = g + self.size;
        assert!(p < self.node.len());
        // The walk in byte offsets (node p at 16 p): saves the scaling of
        // the index at every level.
        const NB: usize = std::mem::size_of::<Node>();
        let base = self.node.as_mut_ptr() as *mut u8;
        let mut off = p * NB;
        debug_assert!(base as usize % NB == 0, "Node alignment");
        // SAFETY: p < node.len() (asserted above); `Node` is 16-aligned.
        unsafe { *(base.add(off) as *mut Node) = Node { ord: o, idx } };
        while off >= 2 * NB {
            debug_assert!((off ^ NB) / NB < self.node.len(), "sibling in range");
            // SAFETY: node p = off / 16 with 2 ≤ p < node.len(), so its
            // sibling p ^ 1 is in range too.
            let sib = unsafe { *(base.add(off ^ NB) as *const Node) };
            // The left child holds the lower indices and wins ties: the
            // sibling wins if strictly smaller, or equal and on the left.
            // (No overflow: only a NaN key, excluded, can map to u64::MAX.)
            let left = ((off / NB) & 1) as u64;
            (o, idx) = select_less(sib.ord, sib.idx, o, idx, o + left);
            off = (off >> 1) & !(NB - 1);
            debug_assert!(
                off / NB >= 1 && off / NB < self.node.len(),
                "parent in range"
            );
            // SAFETY: the parent, 1 ≤ p / 2 < size.
            unsafe { *(base.add(off) as *mut Node) = Node { ord: o, idx } };
        }
    }

    /// The index with the minimal key and the key.
    ///
    /// The minimum's particle is normally the next to be updated: its key
    /// group and the lowest levels of its path are prefetched (at large N
    /// they are cache misses, and the event's processing hides them).
    #[inline]
    pub fn min(&self) -> (usize, f64) {
        let n = self.node[1];
        let i = n.idx as usize;
        let g = i / GROUP;
        // (`wrapping_add`: the addresses are in range, but a hint needs no
        // bounds check.)
        prefetch(self.keys.as_ptr().wrapping_add(g * GROUP));
        let mut p = g + self.size;
        for _ in 0..PREFETCH_LEVELS {
            prefetch(self.node.as_ptr().wrapping_add(p & !1));
            p >>= 1;
        }
        if self.neg_zero {
            (i, self.keys[i])
        } else {
            (i, unord(n.ord))
        }
    }

    /// The key of `i`.
    #[inline]
    pub fn key(&self, i: usize) -> f64 {
        self.keys[i]
    }

    /// Memory used, in bytes.
    pub fn bytes(&self) -> usize {
        self.keys.len() * std::mem::size_of::<f64>() + self.node.len() * std::mem::size_of::<Node>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_and_ties() {
        let mut q = EventTree::new(5);
        for (i, k) in [3.0, 1.0, 2.0, 1.0, 5.0].iter().enumerate() {
            q.update(i, *k);
        }
        assert_eq!(q.min(), (1, 1.0));
        q.update(1, 4.0);
        assert_eq!(q.min(), (3, 1.0));
        q.update(3, f64::INFINITY);
        assert_eq!(q.min(), (2, 2.0));
    }

    /// The brute-force minimum: the minimal key, ties to the lower index
    /// (`-0.0 == +0.0`), returned with the stored bits.
    fn brute(k: &[f64]) -> (usize, f64) {
        let mut b = (0, k[0]);
        for (j, &x) in k.iter().enumerate() {
            if x < b.1 {
                b = (j, x);
            }
        }
        b
    }

    /// A small deterministic generator (LCG, high bits).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> u64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            self.0 >> 16
        }
        fn unit(&mut self) -> f64 {
            (self.next() >> 5) as f64 / (1u64 << 43) as f64
        }
    }

    /// Checks the tree against brute force after every update; `next`
    /// yields the (index, key) updates from the current keys.
    fn check(n: usize, steps: usize, mut next: impl FnMut(&[f64]) -> (usize, f64)) {
        let mut q = EventTree::new(n);
        let mut k = vec![f64::INFINITY; n];
        assert_eq!(q.min().0, 0);
        assert_eq!(q.min().1, f64::INFINITY);
        for _ in 0..steps {
            let (i, v) = next(&k);
            q.update(i, v);
            k[i] = v;
            let (bi, bk) = brute(&k);
            let (qi, qk) = q.min();
            assert_eq!(qi, bi, "index, n = {n}");
            assert_eq!(qk.to_bits(), bk.to_bits(), "key bits, n = {n}");
            assert_eq!(q.key(i).to_bits(), v.to_bits());
        }
    }

    /// Against a brute-force minimum (ties to the lower index) over many
    /// random updates, across several groups.
    #[test]
    fn matches_brute_force() {
        for n in [1, 2, 7, 8, 9, 37, 64, 200, 1000] {
            // few distinct values: many ties; some +∞
            let mut r = Lcg(12345 + n as u64);
            check(n, 5000, |_| {
                let i = r.next() as usize % n;
                let v = match r.next() % 17 {
                    16 => f64::INFINITY,
                    x => x as f64,
                };
                (i, v)
            });
            // continuous values, signs, zeros of both signs
            let mut r = Lcg(999 + n as u64);
            check(n, 5000, |_| {
                let i = r.next() as usize % n;
                let v = match r.next() % 8 {
                    0 => 0.0,
                    1 => -0.0,
                    2 => f64::INFINITY,
                    3 => f64::NEG_INFINITY,
                    4 => -r.unit(),
                    _ => r.unit() * 1e3,
                };
                (i, v)
            });
        }
    }

    /// Engine-like sequences: the minimum's particle is rescheduled at or
    /// after "now" (often exactly now), and so is a partner; some particles
    /// fall idle (+∞) and come back.
    #[test]
    fn matches_brute_force_monotone() {
        for n in [1, 3, 8, 100, 777, 5000] {
            let mut r = Lcg(42 + n as u64);
            let mut partner_turn = false;
            check(n, 20000, |k| {
                let (m, now) = brute(k);
                let now = if now.is_finite() { now } else { 0.0 };
                partner_turn = !partner_turn;
                let i = if partner_turn || n == 1 {
                    m
                } else {
                    r.next() as usize % n
                };
                let v = match r.next() % 16 {
                    0 => now,
                    1 => f64::INFINITY,
                    // a coarse grid: many exact ties
                    2..=5 => now + (r.next() % 4) as f64 * 0.125,
                    _ => now + r.unit() * (n as f64).sqrt(),
                };
                (i, v)
            });
        }
    }

    #[test]
    fn ord_is_monotone_and_invertible() {
        let v = [
            f64::NEG_INFINITY,
            -1e300,
            -1.0,
            -f64::MIN_POSITIVE,
            -5e-324,
            0.0,
            5e-324,
            f64::MIN_POSITIVE,
            1.0,
            1e300,
            f64::INFINITY,
        ];
        for w in v.windows(2) {
            assert!(ord(w[0]) < ord(w[1]), "{} {}", w[0], w[1]);
        }
        for x in v {
            assert_eq!(unord(ord(x)).to_bits(), x.to_bits());
        }
        assert_eq!(ord(-0.0), ord(0.0));
    }
}
