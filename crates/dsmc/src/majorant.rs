//! The majorant of the exact hard-sphere jump chain (the bounds of the
//! largest speeds), and the candidate selector: uniform pairs from a
//! SIMD-stepped stream, read ahead to prefetch.

use granular_kinetics::vector::norm2;
use granular_kinetics::ParameterError;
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
/// keep it tight while the gas cools (in the two-stage thinning, which
/// uses per-particle bounds ([`crate::levels`]), only while tracers are
/// attached: b1 bounds their partners, see [`crate::tracers`]), and after
/// every rescaling and white-noise kick.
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

    /// True if the bounds hold for `w` (tests).
    pub fn bounds<const D: usize>(&self, w: &[[f64; D]]) -> bool {
        let exact = Self::of(w);
        exact.b1_sq <= self.b1_sq && exact.b2_sq <= self.b2_sq && self.b1.is_finite()
    }

    /// Checks bounds restored from a checkpoint against the restored
    /// velocities `w`; the error names the field.
    ///
    /// Always (every update sets them so): b1² and b2² finite and ≥ 0,
    /// b1 = √b1² and b2 = √b2² exactly, b2 ≤ b1. For the chain that thins
    /// against them (`thinned`: the hard-sphere kernel) also:
    ///
    /// - **at least the exact top-two speeds** of `w`: a smaller bound
    ///   would accept pairs faster than G with probability 1 instead of
    ///   |g|/G, a silent bias of the collision rates;
    /// - **at most [`LOOSEST_SQ`] · max(N·d, Σ|w|²)** (b1²): the bounds grow
    ///   only by the speeds of the run (b1² ≤ Σ|w|² when it was reached, as
    ///   a collision creates no energy) and the stored units keep
    ///   Σ|w|² ≤ 4·N·d between two recomputations (a kick or rescaling
    ///   recomputes them), so a true state has b1² ≤ 4·N·d or
    ///   b1² ≤ Σ|w|² — a factor 16 inside this limit. A looser bound is not
    ///   a bias but a cost: the candidates per collision grow as G/⟨|g|⟩
    ///   until the next recomputation (N/2 collisions), and a bound of
    ///   10¹⁹ stalls the run for ever.
    pub fn check_restored<const D: usize>(
        &self,
        w: &[[f64; D]],
        thinned: bool,
    ) -> Result<(), ParameterError> {
        let field = |name: &'static str, value: f64, allowed: String| {
            Err(ParameterError::out_of_range(name, value, allowed))
        };
        for (name, b, sq) in [
            ("checkpoint majorant.b1", self.b1, self.b1_sq),
            ("checkpoint majorant.b2", self.b2, self.b2_sq),
        ] {
            if !(sq.is_finite() && sq >= 0.0) {
                return field(name, sq, "a finite square speed ≥ 0 (b_sq)".into());
            }
            if b != sq.sqrt() {
                return field(name, b, format!("the square root of its square {sq}"));
            }
        }
        if self.b2_sq > self.b1_sq {
            return field(
                "checkpoint majorant.b2",
                self.b2,
                format!("at most b1 = {}", self.b1),
            );
        }
        if !thinned {
            // (the Maxwell chain never consults them between rescalings)
            return Ok(());
        }
        let exact = Self::of(w);
        if self.b1_sq < exact.b1_sq {
            return field(
                "checkpoint majorant.b1",
                self.b1,
                format!("at least the largest speed of the velocities, {}", exact.b1),
            );
        }
        if self.b2_sq < exact.b2_sq {
            return field(
                "checkpoint majorant.b2",
                self.b2,
                format!(
                    "at least the second-largest speed of the velocities, {}",
                    exact.b2
                ),
            );
        }
        let nd = (w.len() * D) as f64;
        let e: f64 = w.iter().map(norm2).sum();
        let limit = LOOSEST_SQ * nd.max(e);
        if self.b1_sq > limit {
            return field(
                "checkpoint majorant.b1",
                self.b1,
                format!(
                    "at most √({LOOSEST_SQ}·max(N·d, Σ|w|²)) = {} for these velocities \
                     (largest speed {})",
                    limit.sqrt(),
                    exact.b1
                ),
            );
        }
        Ok(())
    }
}

/// The loosest b1² a restored [`Majorant`] may hold, in units of
/// max(N·d, Σ|w|²) (see [`Majorant::check_restored`]).
pub const LOOSEST_SQ: f64 = 64.0;

/// Interleaved lanes of the candidate stream (see [`Selector`]); part of
/// the definition of the stream, the same on every machine.
pub const LANES: usize = 8;

/// Candidates in the selector's ring (a power of two).
const RING: usize = 64;

/// Candidates produced per refill (a divisor of `RING`): three words each.
const CHUNK: usize = 2 * LANES;

/// A candidate of the hard-sphere chain (and a pair of the Maxwell chain).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// The first particle.
    pub i: u32,
    /// The second (≠ i).
    pub j: u32,
    /// 32 random bits for the first thinning stage.
    pub x: u32,
    /// 32 more (a rejection of x).
    pub y: u32,
    /// A uniform number in [0, 1) (53 bits) for the second stage.
    pub u: f64,
}

/// The candidates of a replica: uniform ordered pairs (i, j), i ≠ j, each
/// with 64 random bits (x, y) for its first thinning stage and a uniform u
/// for its second ([`Candidate`]), drawn from
/// xoshiro256++ (Blackman & Vigna 2021) in [`LANES`] interleaved lanes and
/// buffered in a ring, so that a candidate can be read ahead of its turn
/// (to prefetch its velocities) and a refill steps all lanes at once in
/// SIMD registers.
///
/// Lane l starts at the replica's engine stream advanced by (l + 1) long
/// jumps of 2¹⁹² steps, the generator for rejections at l = LANES + 1;
/// replica r's engine stream starts r jumps of 2¹²⁸ after the master
/// state, so for fewer than 2⁶⁴ replicas every lane and every engine stream
/// run in disjoint stretches of the one period. A refill takes 6 steps of
/// the lanes (48 words, word k of a step from lane k): candidate c of the
/// chunk has i from the low and j from the high half of word 3c, x and y
/// from the halves of word 3c + 1, u from the 53 high bits of word 3c + 2.
/// Indices are exactly uniform (Lemire's
/// multiply–shift; a rejection, probability < n/2³², draws from the
/// rejection generator), so the candidates are a function of the seed
/// alone (bit-identical whatever SIMD width computes them).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Selector {
    /// Lane states: `lanes[w][l]` is word w of lane l.
    lanes: [[u64; LANES]; 4],
    /// The rejection generator.
    spare: Xoshiro256PlusPlus,
    /// The buffered candidates, candidate k at `ring[k mod RING]`.
    #[serde(with = "ring_serde")]
    ring: Box<[Candidate; RING]>,
    /// Candidates consumed so far.
    pos: u64,
    /// Candidates produced so far (a multiple of `CHUNK`).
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
        rng.long_jump();
        Self {
            lanes,
            spare: rng,
            ring: Box::new([Candidate::default(); RING]),
            pos: 0,
            filled: 0,
            n: n as u32,
        }
    }

    /// Makes at least `k` (≤ `RING − CHUNK`) candidates available (more
    /// than one chunk from an empty ring: a fresh or restored selector).
    #[inline(always)]
    pub fn ensure(&mut self, k: usize) {
        debug_assert!(k <= RING - CHUNK);
        while self.filled - self.pos < k as u64 {
            self.refill();
        }
    }

    /// Produces the next `CHUNK` candidates.
    #[inline(never)]
    fn refill(&mut self) {
        let mut words = [0u64; 3 * CHUNK];
        fill_lanes(&mut self.lanes, &mut words);
        // `filled` is a multiple of CHUNK, and CHUNK divides RING: the chunk
        // is contiguous in the ring; it overwrites only consumed candidates,
        // as `ensure` refills while fewer than RING − CHUNK are pending
        let at = (self.filled % RING as u64) as usize;
        let n = self.n as u64;
        // multiply–shift for all (vectorisable), then the rare rejections
        let mut low = 0u32;
        let chunk: &mut [Candidate; CHUNK] = (&mut self.ring[at..at + CHUNK]).try_into().unwrap();
        for (c, out) in chunk.iter_mut().enumerate() {
            let (r, t, v) = (words[3 * c], words[3 * c + 1], words[3 * c + 2]);
            let pi = (r & 0xffff_ffff) * n;
            let pj = (r >> 32) * (n - 1);
            let (i, j) = ((pi >> 32) as u32, (pj >> 32) as u32);
            *out = Candidate {
                i,
                j: j + (j >= i) as u32,
                x: t as u32,
                y: (t >> 32) as u32,
                u: (v >> 11) as f64 * (1.0 / (1u64 << 53) as f64),
            };
            low |= (((pi as u32) < n as u32) | ((pj as u32) < (n - 1) as u32)) as u32;
        }
        if low != 0 {
            for (c, out) in chunk.iter_mut().enumerate() {
                let r = words[3 * c];
                let i = lemire32(r as u32, n as u32, &mut self.spare);
                let j = lemire32((r >> 32) as u32, n as u32 - 1, &mut self.spare);
                out.i = i;
                out.j = j + (j >= i) as u32;
            }
        }
        self.filled += CHUNK as u64;
    }

    /// The next candidate (after [`Selector::ensure`]).
    #[inline(always)]
    pub fn take(&mut self) -> Candidate {
        debug_assert!(self.pos < self.filled);
        let c = self.ring[(self.pos as usize) % RING];
        self.pos += 1;
        c
    }

    /// Consumes `k` candidates (read with [`Selector::peek`]).
    #[inline(always)]
    pub fn skip(&mut self, k: usize) {
        debug_assert!(self.pos + k as u64 <= self.filled);
        self.pos += k as u64;
    }

    /// The candidate `ahead` places after the next one, without consuming
    /// it (`ahead` below what [`Selector::ensure`] made available).
    #[inline(always)]
    pub fn peek(&self, ahead: usize) -> Candidate {
        debug_assert!(self.pos + (ahead as u64) < self.filled);
        self.ring[(self.pos as usize + ahead) % RING]
    }

    /// True if the selector was built for `n` particles and its buffer is
    /// consistent.
    pub fn fits(&self, n: usize) -> bool {
        self.n as usize == n
            && self.pos <= self.filled
            && self.filled - self.pos <= RING as u64
            && self.filled % CHUNK as u64 == 0
            && self
                .ring
                .iter()
                .all(|c| c.i < self.n && c.j < self.n && c.i != c.j && (0.0..1.0).contains(&c.u))
            && self.lanes[0]
                .iter()
                .zip(&self.lanes[1])
                .zip(self.lanes[2].iter().zip(&self.lanes[3]))
                .all(|((a, b), (c, d))| (a | b | c | d) != 0)
    }
}

/// Serde of the ring as a sequence.
mod ring_serde {
    use super::{Candidate, RING};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(r: &[Candidate; RING], s: S) -> Result<S::Ok, S::Error> {
        r.as_slice().serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Box<[Candidate; RING]>, D::Error> {
        let v = Vec::<Candidate>::deserialize(d)?;
        let b: Box<[Candidate]> = v.into_boxed_slice();
        b.try_into()
            .map_err(|_| serde::de::Error::custom("selector ring of the wrong length"))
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
    if std::mem::size_of::<T>() > 1 {
        prefetch_line(
            w.as_ptr()
                .wrapping_add(i)
                .cast::<u8>()
                .wrapping_add(std::mem::size_of::<T>() - 1),
        );
    }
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

    /// A restored majorant must hold the velocities' speeds, be
    /// self-consistent and not be absurdly loose; each refusal names the field.
    #[test]
    fn restored_majorant_is_checked() {
        let w: Vec<[f64; 2]> = vec![[1.0, 0.0], [0.0, -3.0], [2.0, 2.0], [0.1, 0.1]];
        let exact = Majorant::of(&w);
        let name = |m: Majorant, thinned| match m.check_restored(&w, thinned) {
            Ok(()) => String::new(),
            Err(ParameterError::OutOfRange { name, .. }) => name.to_string(),
            Err(e) => panic!("{e}"),
        };
        assert_eq!(name(exact, true), "");
        // grown by a speed of the run: still accepted
        let mut grown = exact;
        grown.include(30.0);
        assert_eq!(name(grown, true), "");
        // at the limit: 64·max(N·d, Σ|w|²) = 64·max(8, 18.02)
        let mut loose = exact;
        loose.include(64.0 * 18.0);
        assert_eq!(name(loose, true), "");
        loose.include(64.0 * 18.1);
        assert_eq!(name(loose, true), "checkpoint majorant.b1");
        // (the Maxwell chain does not thin against it)
        assert_eq!(name(loose, false), "");
        let tight = Majorant {
            b1: 2.9,
            b1_sq: 8.41,
            ..exact
        };
        assert_eq!(name(tight, true), "checkpoint majorant.b1");
        assert_eq!(name(tight, false), "");
        let low2 = Majorant {
            b2: 2.0,
            b2_sq: 4.0,
            ..exact
        };
        assert_eq!(name(low2, true), "checkpoint majorant.b2");
        let torn = Majorant { b1: 1.0, ..exact };
        assert_eq!(name(torn, false), "checkpoint majorant.b1");
        let swapped = Majorant {
            b2: 4.0,
            b2_sq: 16.0,
            ..exact
        };
        assert_eq!(name(swapped, false), "checkpoint majorant.b2");
        let negative = Majorant {
            b2_sq: -1.0,
            ..exact
        };
        assert_eq!(name(negative, false), "checkpoint majorant.b2");
    }

    #[test]
    fn selector_is_uniform_over_ordered_pairs() {
        use rand_xoshiro::rand_core::SeedableRng;
        let base = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut s = Selector::new(&base, 5);
        let mut counts = [[0u32; 5]; 5];
        let mut xs = 0u64;
        let trials = 200_000;
        for k in 0..trials {
            s.ensure(4);
            let ahead = s.peek(3);
            let Candidate { i, j, x, .. } = s.take();
            assert!(i != j && i < 5 && j < 5);
            counts[i as usize][j as usize] += 1;
            xs += (x >> 31) as u64;
            if k % 7 == 0 {
                let mut c = s.clone();
                c.take();
                c.take();
                assert_eq!(c.take(), ahead);
            }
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
        assert!((xs as f64 / trials as f64 - 0.5).abs() < 0.01);
    }

    /// The lanes are xoshiro256++ started 1, 2, … long jumps after the
    /// base, interleaved; the candidates follow from their words.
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
        // a power of two: no rejections, indices are the high bits
        let n = 1u64 << 20;
        let mut s = Selector::new(&base, n as usize);
        for _ in 0..50 {
            let words: Vec<u64> = (0..3 * CHUNK)
                .map(|k| lanes[k % LANES].next_u64())
                .collect();
            s.ensure(CHUNK);
            for c in 0..CHUNK {
                let Candidate { i, j, x, y, u } = s.take();
                let (r, t, v) = (words[3 * c], words[3 * c + 1], words[3 * c + 2]);
                let jj = ((r >> 32) * (n - 1)) >> 32;
                assert_eq!(i as u64, (r as u32 as u64 * n) >> 32);
                assert_eq!(j as u64, jj + (jj >= i as u64) as u64);
                assert_eq!((x, y), (t as u32, (t >> 32) as u32));
                assert_eq!(u, (v >> 11) as f64 / (1u64 << 53) as f64);
            }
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
