//! The majorant of the exact hard-sphere jump chain, and the candidate
//! selector with look-ahead prefetching.

use granular_kinetics::vector::norm2;
use rand::Rng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// Upper bounds b1 ≥ b2 of the largest and second-largest stored speed.
///
/// For every pair, |g_ij| ≤ |w_i| + |w_j| ≤ v(1) + v(2) ≤ b1 + b2, so
/// [`Majorant::bound`] is a true upper bound of every pair's relative speed
/// at every instant, provided every new speed is passed to
/// [`Majorant::include`] (the bounds only grow) — the invariant the exact
/// thinning needs. The engine recomputes it exactly every N/2 collisions to
/// keep it tight while the gas cools.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Majorant {
    b1: f64,
    b2: f64,
    b1_sq: f64,
    b2_sq: f64,
}

impl Majorant {
    /// The exact top-two speeds of `w`.
    pub fn of<const D: usize>(w: &[[f64; D]]) -> Self {
        let (mut s1, mut s2) = (0.0f64, 0.0f64);
        for v in w {
            let s = norm2(v);
            if s > s2 {
                if s > s1 {
                    s2 = s1;
                    s1 = s;
                } else {
                    s2 = s;
                }
            }
        }
        Self {
            b1: s1.sqrt(),
            b2: s2.sqrt(),
            b1_sq: s1,
            b2_sq: s2,
        }
    }

    /// Bounds from the particles `top` whose squared speeds are at least
    /// `floor_sq`, all others being slower: the exact top two of `top`,
    /// raised to `floor_sq` where `top` has fewer than two.
    pub fn above<const D: usize>(top: &[[f64; D]], floor_sq: f64) -> Self {
        let m = Self::of(top);
        let (s1, s2) = (m.b1_sq.max(floor_sq), m.b2_sq.max(floor_sq));
        Self {
            b1: s1.sqrt(),
            b2: s2.sqrt(),
            b1_sq: s1,
            b2_sq: s2,
        }
    }

    /// Accounts for a particle whose squared speed became `s`; true if a
    /// bound grew.
    #[inline(always)]
    pub fn include(&mut self, s: f64) -> bool {
        let grew = s > self.b2_sq;
        if grew {
            if s > self.b1_sq {
                self.b2 = self.b1;
                self.b2_sq = self.b1_sq;
                self.b1_sq = s;
                self.b1 = s.sqrt();
            } else {
                self.b2_sq = s;
                self.b2 = s.sqrt();
            }
        }
        grew
    }

    /// b1, the bound of the largest speed.
    #[inline(always)]
    pub fn b1(&self) -> f64 {
        self.b1
    }

    /// G = b1 + b2 ≥ max |g_ij|.
    #[inline(always)]
    pub fn bound(&self) -> f64 {
        self.b1 + self.b2
    }

    /// True if the bounds hold for `w` (checkpoint validation, tests).
    pub fn bounds<const D: usize>(&self, w: &[[f64; D]]) -> bool {
        let exact = Self::of(w);
        exact.b1_sq <= self.b1_sq && exact.b2_sq <= self.b2_sq && self.b1.is_finite()
    }
}

/// Interleaved lanes of the candidate stream (see [`Selector`]); part of
/// the definition of the stream, the same on every machine.
pub const LANES: usize = 8;

/// Entries of the selector's ring (a power of two).
const RING: usize = 512;

/// Entries produced per refill (a divisor of `RING`).
const CHUNK: usize = 8 * LANES;

/// The candidate stream of a replica: xoshiro256++ (Blackman & Vigna 2021)
/// in [`LANES`] interleaved lanes, buffered in a ring, so that a candidate's
/// random words can be read ahead of its turn (to prefetch its velocities)
/// and a refill steps all lanes at once in SIMD registers.
///
/// Lane l starts at the replica's engine stream advanced by (l + 1) long
/// jumps of 2¹⁹² steps; replica r's engine stream starts r jumps of 2¹²⁸
/// after the master state, so for fewer than 2⁶⁴ replicas every lane and
/// every engine stream run in disjoint stretches of the one period. Entry
/// k of the stream is the (k / LANES)-th output of lane k mod LANES: the
/// sequence is a function of the seed alone (bit-identical whatever SIMD
/// width computes it).
///
/// A consumer reads words in order ([`Selector::take`]) after making sure
/// that enough are buffered ([`Selector::ensure`]); [`Selector::peek`] reads
/// ahead without consuming.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Selector {
    /// Lane states: `lanes[w][l]` is word w of lane l.
    lanes: [[u64; LANES]; 4],
    /// The buffered words, entry k at `ring[k mod RING]`.
    ring: Vec<u64>,
    /// Words consumed so far.
    pos: u64,
    /// Words produced so far (a multiple of `CHUNK`).
    filled: u64,
    /// Particles.
    n: u32,
}

impl Selector {
    /// A selector for `n` particles (2 ≤ n < 2³²) whose lanes start at
    /// `base` advanced by 1, 2, … long jumps (2¹⁹² steps each).
    pub fn new(base: &Xoshiro256PlusPlus, n: usize) -> Self {
        assert!(
            (2..1usize << 32).contains(&n),
            "selector needs 2 <= n < 2^32"
        );
        let mut rng = base.clone();
        let mut lanes = [[0u64; LANES]; 4];
        for l in 0..LANES {
            rng.long_jump();
            let st = rng.state();
            for (w, lane) in lanes.iter_mut().enumerate() {
                let mut b = [0u8; 8];
                b.copy_from_slice(&st[8 * w..8 * w + 8]);
                lane[l] = u64::from_le_bytes(b);
            }
        }
        Self {
            lanes,
            ring: vec![0; RING],
            pos: 0,
            filled: 0,
            n: n as u32,
        }
    }

    /// Makes at least `k` (≤ `RING − CHUNK`) words available.
    #[inline(always)]
    pub fn ensure(&mut self, k: usize) {
        debug_assert!(k <= RING - CHUNK);
        if self.filled - self.pos < k as u64 {
            self.refill();
        }
    }

    /// Produces the next `CHUNK` words.
    #[inline(never)]
    fn refill(&mut self) {
        // `filled` is a multiple of CHUNK, and CHUNK divides RING: the chunk
        // is contiguous in the ring; it overwrites only consumed words, as
        // `ensure` refills while fewer than RING − CHUNK are pending
        let at = (self.filled % RING as u64) as usize;
        fill_lanes(&mut self.lanes, &mut self.ring[at..at + CHUNK]);
        self.filled += CHUNK as u64;
    }

    /// The next word (after [`Selector::ensure`]).
    #[inline(always)]
    pub fn take(&mut self) -> u64 {
        debug_assert!(self.pos < self.filled);
        let x = self.ring[(self.pos % RING as u64) as usize];
        self.pos += 1;
        x
    }

    /// The next two words (after [`Selector::ensure`]), with one update of
    /// the read position.
    #[inline(always)]
    pub fn take2(&mut self) -> [u64; 2] {
        debug_assert!(self.pos + 2 <= self.filled);
        let p = self.pos;
        self.pos = p + 2;
        let at = |k: u64| self.ring[((p + k) % RING as u64) as usize];
        [at(0), at(1)]
    }

    /// The word `ahead` places after the next one, without consuming it
    /// (`ahead` below what [`Selector::ensure`] made available).
    #[inline(always)]
    pub fn peek(&self, ahead: usize) -> u64 {
        debug_assert!(self.pos + (ahead as u64) < self.filled);
        self.ring[((self.pos + ahead as u64) % RING as u64) as usize]
    }

    /// A uniform ordered pair i ≠ j from the 64 bits `r` (exact: rejected
    /// bits are replaced from `rng`).
    #[inline(always)]
    pub fn pair<R: Rng + ?Sized>(&self, r: u64, rng: &mut R) -> (usize, usize) {
        let i = self.first(r as u32, rng);
        (i, self.other((r >> 32) as u32, i, rng))
    }

    /// The pair of [`Selector::pair`] for a prefetch hint: the same unless
    /// a rejection would occur (no randomness consumed).
    #[inline(always)]
    pub fn pair_hint(&self, r: u64) -> (usize, usize) {
        let i = ((r as u32 as u64 * self.n as u64) >> 32) as usize;
        (i, self.other_hint((r >> 32) as u32, i))
    }

    /// A uniform index in [0, n) from 32 random bits `x` (exact: rejected
    /// bits are replaced from `rng`).
    #[inline(always)]
    pub fn first<R: Rng + ?Sized>(&self, x: u32, rng: &mut R) -> usize {
        lemire32(x, self.n, rng) as usize
    }

    /// A uniform index among the n − 1 others than `i`, from 32 random bits
    /// `x` (exact: rejected bits are replaced from `rng`).
    #[inline(always)]
    pub fn other<R: Rng + ?Sized>(&self, x: u32, i: usize, rng: &mut R) -> usize {
        let j = lemire32(x, self.n - 1, rng) as usize;
        j + (j >= i) as usize
    }

    /// [`Selector::other`] without rejection (a prefetch hint).
    #[inline(always)]
    pub fn other_hint(&self, x: u32, i: usize) -> usize {
        let j = ((x as u64 * (self.n - 1) as u64) >> 32) as usize;
        j + (j >= i) as usize
    }

    /// The number of particles.
    pub fn particles(&self) -> usize {
        self.n as usize
    }

    /// True if the selector was built for `n` particles and its buffer is
    /// consistent.
    pub fn fits(&self, n: usize) -> bool {
        self.n as usize == n
            && self.ring.len() == RING
            && self.pos <= self.filled
            && self.filled - self.pos <= RING as u64
            && self.filled % CHUNK as u64 == 0
            && self.lanes[0]
                .iter()
                .zip(&self.lanes[1])
                .zip(self.lanes[2].iter().zip(&self.lanes[3]))
                .all(|((a, b), (c, d))| (a | b | c | d) != 0)
    }
}

/// The selector's stream as a generator (each word read in order, as by
/// [`Selector::take`]): the collisions draw their geometry from it.
impl rand::TryRng for Selector {
    type Error = core::convert::Infallible;

    #[inline(always)]
    fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
        Ok((self.try_next_u64()? >> 32) as u32)
    }

    #[inline(always)]
    fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
        self.ensure(1);
        Ok(self.take())
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
        for c in dst.chunks_mut(8) {
            let x = self.try_next_u64()?.to_le_bytes();
            c.copy_from_slice(&x[..c.len()]);
        }
        Ok(())
    }
}

/// An exactly uniform index in [0, m) (m ≥ 1) from 32 random bits `x`
/// (Lemire 2019, multiply–shift with rejection); the rare rejection
/// (probability < m/2³²) draws fresh bits from `rng`.
#[inline(always)]
pub fn lemire32<R: Rng + ?Sized>(mut x: u32, m: u32, rng: &mut R) -> u32 {
    let mut prod = x as u64 * m as u64;
    if (prod as u32) < m {
        let threshold = m.wrapping_neg() % m;
        while (prod as u32) < threshold {
            x = rng.next_u32();
            prod = x as u64 * m as u64;
        }
    }
    (prod >> 32) as u32
}

/// [`lemire32`] for 64-bit ranges: exactly uniform in [0, m) (m ≥ 1) from
/// 64 random bits `x`, rejection (probability < m/2⁶⁴) from `rng`.
#[inline(always)]
pub fn lemire64<R: Rng + ?Sized>(mut x: u64, m: u64, rng: &mut R) -> u64 {
    let mut prod = x as u128 * m as u128;
    if (prod as u64) < m {
        let threshold = m.wrapping_neg() % m;
        while (prod as u64) < threshold {
            x = rng.next_u64();
            prod = x as u128 * m as u128;
        }
    }
    (prod >> 64) as u64
}

/// One step of every lane: the outputs, in lane order.
#[inline(always)]
fn step(s: &mut [[u64; LANES]; 4]) -> [u64; LANES] {
    let mut out = [0u64; LANES];
    for l in 0..LANES {
        out[l] = s[0][l]
            .wrapping_add(s[3][l])
            .rotate_left(23)
            .wrapping_add(s[0][l]);
        let t = s[1][l] << 17;
        s[2][l] ^= s[0][l];
        s[3][l] ^= s[1][l];
        s[1][l] ^= s[2][l];
        s[0][l] ^= s[3][l];
        s[2][l] ^= t;
        s[3][l] = s[3][l].rotate_left(45);
    }
    out
}

/// Fills `out` (a multiple of `LANES` long) with the next outputs of the lanes.
#[inline(always)]
fn fill_generic(s: &mut [[u64; LANES]; 4], out: &mut [u64]) {
    for c in out.chunks_exact_mut(LANES) {
        c.copy_from_slice(&step(s));
    }
}

/// [`fill_generic`] compiled for AVX-512 (one lane set per register, rotates
/// in one instruction).
///
/// # Safety
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn fill_avx512(s: &mut [[u64; LANES]; 4], out: &mut [u64]) {
    fill_generic(s, out)
}

/// [`fill_generic`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn fill_avx2(s: &mut [[u64; LANES]; 4], out: &mut [u64]) {
    fill_generic(s, out)
}

/// [`fill_generic`] in the widest SIMD the CPU has (the same words).
fn fill_lanes(s: &mut [[u64; LANES]; 4], out: &mut [u64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: AVX-512F is available (checked at run time just above).
            unsafe { fill_avx512(s, out) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is available (checked at run time just above).
            unsafe { fill_avx2(s, out) };
            return;
        }
    }
    fill_generic(s, out)
}

/// A uniform index in `[0, n)` from 64 random bits (multiply–shift; the
/// bias is below n/2⁶⁴).
#[inline(always)]
pub fn uniform_index(r: u64, n: usize) -> usize {
    ((r as u128 * n as u128) >> 64) as usize
}

/// A cache prefetch hint for `w[i]` (no effect on results): the lines of
/// its first and of its last byte.
#[inline(always)]
pub(crate) fn prefetch<T>(w: &[T], i: usize) {
    prefetch_line(w.as_ptr().wrapping_add(i).cast::<u8>());
    prefetch_line(
        w.as_ptr()
            .wrapping_add(i)
            .cast::<u8>()
            .wrapping_add(std::mem::size_of::<T>() - 1),
    );
}

/// A cache prefetch hint for the line holding `p` (no effect on results).
#[inline(always)]
fn prefetch_line(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: `_mm_prefetch` is a hint that never faults and does not access
    // memory architecturally; the address is computed with wrapping
    // arithmetic and never dereferenced.
    unsafe {
        core::arch::x86_64::_mm_prefetch(p.cast::<i8>(), core::arch::x86_64::_MM_HINT_T0);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn majorant_bounds_every_pair() {
        let w: Vec<[f64; 2]> = vec![[1.0, 0.0], [0.0, -3.0], [2.0, 2.0], [0.1, 0.1]];
        let mut m = Majorant::of(&w);
        assert!((m.bound() - (3.0 + 8f64.sqrt())).abs() < 1e-12);
        for a in &w {
            for b in &w {
                let g = [a[0] - b[0], a[1] - b[1]];
                assert!(norm2(&g).sqrt() <= m.bound() + 1e-12);
            }
        }
        m.include(25.0);
        assert_eq!(m.bound(), 5.0 + 3.0);
        m.include(10.0);
        assert!((m.bound() - (5.0 + 10f64.sqrt())).abs() < 1e-12);
    }

    #[test]
    fn selector_is_uniform_over_ordered_pairs() {
        use rand_xoshiro::rand_core::SeedableRng;
        let base = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut s = Selector::new(&base, 5);
        let mut rng = base.clone();
        let mut counts = [[0u32; 5]; 5];
        let trials = 200_000;
        for _ in 0..trials {
            s.ensure(1);
            let r = s.take();
            let (i, j) = s.pair(r, &mut rng);
            assert_eq!((i, j), s.pair_hint(r));
            assert!(i != j);
            counts[i][j] += 1;
        }
        let expect = trials as f64 / 20.0;
        for (i, row) in counts.iter().enumerate() {
            for (j, &c) in row.iter().enumerate() {
                if i != j {
                    assert!(
                        (c as f64 - expect).abs() < 5.0 * expect.sqrt(),
                        "{i},{j}: {c}"
                    );
                }
            }
        }
    }

    /// The lanes are xoshiro256++ started 1, 2, … long jumps after the
    /// base, interleaved; reading ahead does not change the stream.
    #[test]
    fn lanes_are_long_jumped_xoshiro() {
        use rand_xoshiro::rand_core::SeedableRng;
        let base = Xoshiro256PlusPlus::seed_from_u64(77);
        let mut lanes: Vec<Xoshiro256PlusPlus> = (0..LANES)
            .scan(base.clone(), |r, _| {
                r.long_jump();
                Some(r.clone())
            })
            .collect();
        let mut s = Selector::new(&base, 10);
        for k in 0..3000 {
            s.ensure(40);
            let ahead = s.peek(39);
            let x = s.take();
            assert_eq!(x, lanes[k % LANES].next_u64(), "word {k}");
            let mut c = s.clone();
            for _ in 0..38 {
                c.take();
            }
            assert_eq!(c.take(), ahead);
        }
        // every SIMD width gives the same words
        let mut a = [[1u64, 2, 3, 4, 5, 6, 7, 8]; 4];
        a[1][3] = 99;
        let mut b = a;
        let (mut x, mut y) = ([0u64; 4 * LANES], [0u64; 4 * LANES]);
        fill_lanes(&mut a, &mut x);
        fill_generic(&mut b, &mut y);
        assert_eq!((a, x), (b, y));
    }
}
