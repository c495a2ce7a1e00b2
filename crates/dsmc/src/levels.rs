//! Speed levels: one byte per particle that bounds its speed, for the
//! two-stage thinning of the hard-sphere chain (used once the velocities
//! exceed a cache: `Simulation::two_stage`).
//!
//! Particle i has the level q_i = ⌊|w_i|/Δ⌋ (a byte), so S_i = (q_i + 1)Δ
//! bounds its speed, and M > every level. An ordered pair (i, j) is
//! proposed uniformly (N(N − 1) ordered pairs) and accepted with
//!
//! A(i, j) = (q_i + 1)/M · |g_ij| / (S_i + S_j) ≤ 1
//!
//! (triangle inequality: |g_ij| ≤ |w_i| + |w_j| ≤ S_i + S_j). Both orders
//! of a pair together give A(i, j) + A(j, i) = |g_ij|/(MΔ): at the
//! candidate rate Λ = λ N(N − 1) MΔ every pair collides at exactly its rate
//! λ|g_ij| — the exact chain of the crate documentation, thinned against
//! the largest speed MΔ ≈ b1 instead of the largest relative speed
//! b1 + b2 (the same number of candidates per collision, ≈ 4.5 at
//! N = 10⁵).
//!
//! The first stage needs the first particle's byte only: an exactly
//! uniform integer X in [0, M) ([`lemire32`]) passes if X ≤ q_i, with
//! probability (q_i + 1)/M ≈ ⟨|w|⟩/b1 ≈ 0.29 for a Maxwellian. Only
//! the candidates that pass load the velocities; the bytes (N of them) stay
//! in cache where the velocities (8d N) do not, so most candidates cost a
//! byte and two multiplications, and at N = 10⁷ a collision needs about
//! 1.3 pairs of velocities from memory instead of 4.5.
//!
//! Δ is a power of two (the levels are exact), chosen when the levels are
//! set (at the start, at every rescaling and white-noise kick) so that the
//! largest speed has a level near 200; a speed beyond level 255 sets them
//! anew with a larger Δ. M grows with the levels and is recomputed from
//! them every N/2 collisions.

use crate::majorant::lemire32;
use granular_kinetics::memory::{self, HugeVec};
use granular_kinetics::vector::norm2;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Relative margin of a level's bound over the speed it holds (covers the
/// rounding of |w|² and of the square root).
const MARGIN: f64 = 1.0 + 1.0 / (1u64 << 50) as f64;

/// The largest speed's level when the levels are set: ≤ 255/1.25, so the
/// speeds may grow by 25 % before a level overflows its byte.
const HEADROOM: f64 = 1.25;

/// What the velocities do not determine of [`SpeedLevels`] (checkpoints).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LevelState {
    /// Δ = 2^`delta_exp`.
    pub delta_exp: i32,
    /// M: every level is below it (1 ≤ M ≤ 256).
    pub m: u32,
}

/// The speed levels of the particles (see the module documentation).
#[derive(Debug, Clone)]
pub struct SpeedLevels {
    q: HugeVec<u8>,
    delta_exp: i32,
    delta: f64,
    inv_delta: f64,
    m: u32,
}

/// The level of squared speed `s2` for 1/Δ = `inv_delta` (may exceed 255).
#[inline(always)]
fn level_of(s2: f64, inv_delta: f64) -> u64 {
    // (a signed conversion is cheaper; levels are small and non-negative)
    (s2.sqrt() * inv_delta * MARGIN) as i64 as u64
}

impl SpeedLevels {
    /// The levels of `w`, with Δ set from its largest speed.
    pub fn new<const D: usize>(w: &[[f64; D]]) -> Self {
        let mut l = Self::blank(w.len());
        l.reset(w);
        l
    }

    /// Levels for `n` particles, not yet set.
    fn blank(n: usize) -> Self {
        Self {
            q: memory::filled(n, 0u8),
            delta_exp: 0,
            delta: 1.0,
            inv_delta: 1.0,
            m: 1,
        }
    }

    /// Sets Δ from the largest speed of `w` and every level.
    pub fn reset<const D: usize>(&mut self, w: &[[f64; D]]) {
        let s2max = w.iter().map(norm2).fold(0.0, f64::max);
        let want = (s2max.sqrt() * HEADROOM * MARGIN / 255.0).max(f64::MIN_POSITIVE);
        self.set_delta(want.log2().ceil() as i32);
        self.fill(w);
    }

    fn set_delta(&mut self, e: i32) {
        self.delta_exp = e.clamp(-1000, 1000);
        self.delta = 2f64.powi(self.delta_exp);
        self.inv_delta = 2f64.powi(-self.delta_exp);
    }

    /// Every level from `w`, and M = max + 1; false if a level exceeds a byte.
    fn fill<const D: usize>(&mut self, w: &[[f64; D]]) -> bool {
        let mut top = 0u64;
        for (q, v) in self.q.iter_mut().zip(w) {
            let l = level_of(norm2(v), self.inv_delta);
            top = top.max(l);
            *q = l.min(255) as u8;
        }
        self.m = (top + 1).min(256) as u32;
        top <= 255
    }

    /// The levels of velocities `w` for a saved state (the same levels as
    /// those of the run that saved it); `None` if a level does not fit
    /// below M or in a byte.
    pub fn restore<const D: usize>(st: LevelState, w: &[[f64; D]]) -> Option<Self> {
        if !(1..=256).contains(&st.m) || !(-1000..=1000).contains(&st.delta_exp) {
            return None;
        }
        let mut l = Self::blank(w.len());
        l.set_delta(st.delta_exp);
        let fits = l.fill(w) && l.m <= st.m;
        l.m = st.m;
        fits.then_some(l)
    }

    /// The state the velocities do not determine.
    pub fn state(&self) -> LevelState {
        LevelState {
            delta_exp: self.delta_exp,
            m: self.m,
        }
    }

    /// The level bytes.
    #[inline(always)]
    pub fn bytes(&self) -> &[u8] {
        &self.q
    }

    /// Δ.
    #[inline(always)]
    pub fn delta(&self) -> f64 {
        self.delta
    }

    /// MΔ: the candidate rate is λ N(N − 1) times this.
    #[inline(always)]
    pub fn bound(&self) -> f64 {
        self.m as f64 * self.delta
    }

    /// M.
    #[inline(always)]
    pub fn m(&self) -> u32 {
        self.m
    }

    /// The first stage for particle `i` and 64 random bits (x, y): true
    /// with probability (q_i + 1)/M exactly. X uniform in [0, M) comes from
    /// x by multiply–shift; its rare rejection (probability < M/2³²) takes
    /// y, and a second one draws from `rng`: a function of the candidate's
    /// bits and the state (but for that second rejection, of probability
    /// below 2⁻⁴⁸).
    #[inline(always)]
    pub fn first<R: Rng + ?Sized>(&self, i: usize, x: u32, y: u32, rng: &mut R) -> bool {
        self.uniform(x, y, rng) <= self.q[i] as u32
    }

    /// X uniform in [0, M) from x, else y, else `rng` (see [`Self::first`]).
    #[inline(always)]
    fn uniform<R: Rng + ?Sized>(&self, x: u32, y: u32, rng: &mut R) -> u32 {
        let m = self.m as u64;
        let prod = x as u64 * m;
        if (prod as u32 as u64) >= m {
            return (prod >> 32) as u32;
        }
        let threshold = (self.m.wrapping_neg() % self.m) as u64;
        if (prod as u32 as u64) >= threshold {
            return (prod >> 32) as u32;
        }
        let prod = y as u64 * m;
        if (prod as u32 as u64) >= threshold {
            return (prod >> 32) as u32;
        }
        lemire32(rng.next_u32(), self.m, rng)
    }

    /// [`SpeedLevels::first`] for a prefetch hint (no rejection, no randomness).
    #[inline(always)]
    pub fn first_hint(&self, i: usize, x: u32) -> bool {
        ((x as u64 * self.m as u64) >> 32) <= self.q[i] as u64
    }

    /// The level of a particle whose squared speed is `s2`, or `None` if it
    /// does not fit in a byte (then [`SpeedLevels::reset`]).
    #[inline(always)]
    pub fn level(&self, s2: f64) -> Option<u8> {
        let l = level_of(s2, self.inv_delta);
        (l <= 255).then_some(l as u8)
    }

    /// Sets the level of particle `i`; true if M grew (the rate changed).
    #[inline(always)]
    pub fn set(&mut self, i: usize, l: u8) -> bool {
        self.q[i] = l;
        let grew = l as u32 >= self.m;
        if grew {
            self.m = l as u32 + 1;
        }
        grew
    }

    /// M = the largest level + 1 (after speeds fell); true if it changed.
    pub fn tighten(&mut self) -> bool {
        let m = self.q.iter().copied().max().map_or(1, |x| x as u32 + 1);
        let changed = m != self.m;
        self.m = m;
        changed
    }

    /// True if every level bounds its particle's speed and is below M.
    pub fn check<const D: usize>(&self, w: &[[f64; D]]) -> bool {
        self.q.len() == w.len()
            && self.q.iter().zip(w).all(|(&q, v)| {
                (q as u32) < self.m && norm2(v).sqrt() <= (q as f64 + 1.0) * self.delta
            })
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

    #[test]
    fn levels_bound_speeds_and_restore() {
        let mut w = gas(20_000, 1);
        let mut l = SpeedLevels::new(&w);
        assert!(l.check(&w));
        assert!((100..=205).contains(&l.m()), "{}", l.m());
        // the first stage passes with ⟨(q + 1)/M⟩ ≈ ⟨|w|⟩/b1
        let mean: f64 = l
            .bytes()
            .iter()
            .map(|&q| (q as f64 + 1.0) / l.m() as f64)
            .sum::<f64>()
            / w.len() as f64;
        let b1 = w.iter().map(norm2).fold(0.0, f64::max).sqrt();
        let exact = w.iter().map(|v| norm2(v).sqrt()).sum::<f64>() / w.len() as f64 / b1;
        assert!((mean / exact - 1.0).abs() < 0.03, "{mean} {exact}");
        // a faster particle raises M; restoring gives the same levels
        w[7] = [4.0 * b1 / 3f64.sqrt(); 3];
        match l.level(norm2(&w[7])) {
            Some(q) => assert!(l.set(7, q)),
            None => l.reset(&w),
        }
        assert!(l.check(&w));
        let r = SpeedLevels::restore(l.state(), &w).unwrap();
        assert_eq!((r.bytes(), r.state()), (l.bytes(), l.state()));
        assert!(SpeedLevels::restore(LevelState { m: 1, ..l.state() }, &w).is_none());
    }

    /// The first stage passes with probability (q_i + 1)/M.
    #[test]
    fn first_stage_is_exact() {
        let w = gas(10, 2);
        let l = SpeedLevels::new(&w);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let trials = 200_000;
        for i in 0..w.len() {
            let hits = (0..trials)
                .filter(|_| l.first(i, rng.random::<u32>(), rng.random::<u32>(), &mut rng))
                .count() as f64;
            let e = (l.bytes()[i] as f64 + 1.0) / l.m() as f64 * trials as f64;
            assert!(
                (hits - e).abs() < 5.0 * e.sqrt() + 1.0,
                "{i}: {hits} vs {e}"
            );
        }
    }

    /// The two stages on uniform ordered pairs accept each unordered pair
    /// {i, j} with probability exactly |g_ij| / (N(N − 1) MΔ) per candidate
    /// — the pair rate λ|g_ij| at the candidate rate λ N(N − 1) MΔ (the
    /// engine's loop, without the collisions).
    #[test]
    fn two_stages_accept_pairs_at_their_rate() {
        use crate::majorant::Selector;
        use granular_kinetics::vector::sub;
        let mut w = gas(5, 4);
        w[3] = [3.0, 0.0, 0.0]; // a fast one, and a slow one
        w[4] = [0.05, 0.0, 0.0];
        let l = SpeedLevels::new(&w);
        let base = Xoshiro256PlusPlus::seed_from_u64(5);
        let mut sel = Selector::new(&base, w.len());
        let mut rng = base.clone();
        let n = w.len();
        let mut hits = vec![vec![0u64; n]; n];
        let trials = 4_000_000u64;
        for _ in 0..trials {
            sel.ensure(1);
            let c = sel.take();
            let (i, j) = (c.i as usize, c.j as usize);
            if !l.first(i, c.x, c.y, &mut rng) {
                continue;
            }
            let g2 = norm2(&sub(&w[i], &w[j]));
            let bound = (l.bytes()[i] as u32 + l.bytes()[j] as u32 + 2) as f64 * l.delta();
            assert!(g2 <= bound * bound);
            if (c.u * bound).powi(2) < g2 {
                hits[i.min(j)][i.max(j)] += 1;
            }
        }
        for i in 0..n {
            for j in i + 1..n {
                let g = norm2(&sub(&w[i], &w[j])).sqrt();
                let p = g / ((n * (n - 1)) as f64 * l.bound());
                let e = p * trials as f64;
                let h = hits[i][j] as f64;
                assert!((h - e).abs() < 5.0 * e.sqrt() + 1.0, "{i},{j}: {h} vs {e}");
            }
        }
    }
}
