//! Event prediction: free flight of a particle to the current time, the
//! neighbour scans (gather the candidates of the stencil cells, then the pair
//! tests of [`super::pairs`]), and the next cell crossing; every prediction
//! ends in the event tree.

use super::cells::{stencil_bounds, CHUNK, HYSTERESIS, PRIMARY};
use super::pairs::pair_tests;
use super::{prefetch, Particle, Predicted, Simulation, NONE};
use granular_kinetics::Restitution;

/// Scratch buffers of the neighbour scan: gathered candidates, the
/// neighbour cell (ordinal) each came from, the periodic shift of each cell.
#[derive(Debug, Clone, Default)]
pub(super) struct Scratch {
    pub(super) cand: Vec<u32>,
    pub(super) cell: Vec<u8>,
    pub(super) shift: Vec<[f64; 3]>,
}

impl Scratch {
    pub(super) fn new(cap: usize) -> Self {
        // At most 3^3 cells; every copy writes whole chunks.
        let len = 27 * cap + cap + CHUNK;
        Self {
            cand: vec![NONE; len],
            cell: vec![0; len],
            shift: vec![[0.0; 3]; 27],
        }
    }
}

impl<const D: usize, R: Restitution> Simulation<D, R> {
    #[inline(always)]
    pub(super) fn advance(&mut self, i: usize) {
        let now = self.now;
        let p = &mut self.p[i];
        let dt = now - p.time;
        for k in 0..D {
            p.pos[k] += p.vel[k] * dt;
        }
        p.time = now;
    }

    /// Predicts the next events of particle `i` (which must be at time `now`):
    /// full scan of the 3^d neighbour cells and the wall.
    pub(super) fn predict(&mut self, i: usize) {
        let pi = self.p[i];
        let mut best = self.wall_event(&pi);
        self.scan(i, &pi, 2 * D, &mut best);
        self.finish_prediction(i, &pi, best);
    }

    /// [`Self::predict`] of both partners after a collision, with both
    /// neighbourhoods gathered first (their memory loads overlap) and the
    /// particles of the second prefetched before the first is tested.
    /// Identical results to `predict(i); predict(j)`.
    pub(super) fn predict_pair(&mut self, i: usize, j: usize) {
        let (pi, pj) = (self.p[i], self.p[j]);
        let gi = self.gather(0, i, &pi, 2 * D);
        let gj = self.gather(1, j, &pj, 2 * D);
        for &k in &self.scratch[1].cand[..gj.0] {
            prefetch(&self.p[k as usize]);
        }
        let bi = self.tests(0, i, &pi, gi, self.wall_event(&pi));
        self.finish_prediction(i, &pi, bi);
        // The next event is likely the current minimum already (j's new
        // prediction rarely undercuts it): start loading its particle's
        // lines while j is tested.
        let next = self.tree.min().0;
        prefetch(&self.hot[next]);
        prefetch(&self.p[next]);
        let bj = self.tests(1, j, &pj, gj, self.wall_event(&pj));
        self.finish_prediction(j, &pj, bj);
    }

    /// After a cell crossing of `i` in dimension `k` (upwards if `up`): only
    /// the new layer of neighbour cells is scanned; the previous candidate
    /// stays (it is a real future collision unless stale, and stale events
    /// trigger a full prediction when they come due).
    pub(super) fn predict_after_crossing(&mut self, i: usize, k: usize, up: bool) {
        let pi = self.p[i];
        let e = self.hot[i].ev;
        let mut best = (e.t, e.partner, e.partner_changes);
        self.scan(i, &pi, 2 * k + up as usize, &mut best);
        self.finish_prediction(i, &pi, best);
    }

    /// Scans the neighbour cells of stencil `which` (`2 D`: all 3^d
    /// neighbour cells; `2 k + up`: the layer entered by a crossing in
    /// dimension k) for the earliest pair collision of `i`, improving `best`.
    ///
    /// Two passes: the candidates of all cells are first gathered from the
    /// contiguous cell slots (a fixed-size copy per cell, no data-dependent
    /// branch), then tested in one straight loop whose particle loads are
    /// independent of each other, so that their cache misses overlap. Cells
    /// away from the box faces take a fast path with precomputed offsets and
    /// no periodic shifts.
    #[inline(always)]
    pub(super) fn scan(
        &mut self,
        i: usize,
        pi: &Particle<D>,
        which: usize,
        best: &mut (f64, u32, u64),
    ) {
        let g = self.gather(0, i, pi, which);
        *best = self.tests(0, i, pi, g, *best);
    }

    /// Pass 1 of [`Self::scan`] into scratch buffer `buf`: the number of
    /// candidates and whether they need periodic shifts.
    #[inline(always)]
    pub(super) fn gather(
        &mut self,
        buf: usize,
        i: usize,
        pi: &Particle<D>,
        which: usize,
    ) -> (usize, bool) {
        let ci = self.hot[i].cell;
        let nc = self.nc;
        let n_cells = nc.pow(D as u32);
        let interior = ci.iter().all(|&c| c >= 1 && c as usize + 2 <= nc);
        let cells = self.cell_slots();
        let sc = &mut self.scratch[buf];
        let cand = sc.cand.as_mut_ptr();
        let cand_len = sc.cand.len();
        let mut w = 0usize;
        if interior {
            // The common case: precomputed offsets, one fixed-size copy per cell.
            let l0 = self.lin(&ci);
            for &off in &self.stencils[which] {
                let l = l0.wrapping_add_signed(off);
                debug_assert!(l < n_cells, "interior stencil left the grid");
                debug_assert!(
                    w + PRIMARY + cells.spill_cap() <= cand_len,
                    "candidate buffer"
                );
                // SAFETY: an interior cell has all 3^d neighbours inside the
                // grid, so l < nc^D; w ≤ 26 cap before the last cell, which
                // writes at most cap.max(PRIMARY) ≤ cap + CHUNK entries, and
                // the buffers have 28 cap + CHUNK entries.
                w += unsafe { cells.copy(l, cand.add(w)) };
            }
            return (w, false);
        }
        // Boundary cells: odometer with periodic shifts (or cells outside
        // the grid skipped).
        let (lo, hi) = stencil_bounds::<D>(which);
        let nc = nc as i64;
        let mut idx = [[0usize; 3]; D];
        let mut sh = [[0.0f64; 3]; D];
        let mut cnt = [0usize; D];
        let mut stride = 1usize;
        for k in (0..D).rev() {
            for off in lo[k]..=hi[k] {
                let mut ck = ci[k] as i64 + off;
                let mut s = 0.0;
                if ck < 0 {
                    if !self.periodic {
                        continue;
                    }
                    ck += nc;
                    s = -self.side;
                } else if ck >= nc {
                    if !self.periodic {
                        continue;
                    }
                    ck -= nc;
                    s = self.side;
                }
                idx[k][cnt[k]] = ck as usize * stride;
                sh[k][cnt[k]] = s;
                cnt[k] += 1;
            }
            if cnt[k] == 0 {
                return (0, false);
            }
            stride *= self.nc;
        }
        let from = sc.cell.as_mut_ptr();
        // Odometer over the first D − 1 dimensions; the last dimension's
        // cells are contiguous in memory (inner loop).
        let last = D - 1;
        let mut dig = [0usize; D];
        let mut shift = [0.0; D];
        let mut ncell = 0usize;
        'cells: loop {
            let mut base = 0usize;
            for k in 0..last {
                base += idx[k][dig[k]];
                shift[k] = sh[k][dig[k]] - pi.pos[k];
            }
            for m in 0..cnt[last] {
                shift[last] = sh[last][m] - pi.pos[last];
                let l = base + idx[last][m];
                debug_assert!(l < n_cells, "boundary stencil left the grid");
                debug_assert!(
                    w + PRIMARY + cells.spill_cap() <= cand_len,
                    "candidate buffer"
                );
                sc.shift[ncell][..D].copy_from_slice(&shift);
                // SAFETY: l < nc^D by construction of idx; the buffers as
                // in the interior path.
                let c = unsafe {
                    let c = cells.copy(l, cand.add(w));
                    // (a fixed-size fill, inlined; the rare rest separately)
                    std::ptr::write_bytes(from.add(w), ncell as u8, CHUNK);
                    if c > CHUNK {
                        std::ptr::write_bytes(from.add(w + CHUNK), ncell as u8, c - CHUNK);
                    }
                    c
                };
                w += c;
                ncell += 1;
            }
            let mut k = 0;
            loop {
                if k == last {
                    break 'cells;
                }
                dig[k] += 1;
                if dig[k] < cnt[k] {
                    break;
                }
                dig[k] = 0;
                k += 1;
            }
        }
        (w, true)
    }

    /// Pass 2 of [`Self::scan`] on the candidates `g` gathered into scratch
    /// buffer `buf`.
    #[inline(always)]
    pub(super) fn tests(
        &self,
        buf: usize,
        i: usize,
        pi: &Particle<D>,
        (w, shifted): (usize, bool),
        best: (f64, u32, u64),
    ) -> (f64, u32, u64) {
        let sc = &self.scratch[buf];
        if shifted {
            pair_tests::<D, true>(
                &self.p,
                i,
                pi,
                self.now,
                self.sigma2,
                &sc.cand[..w],
                &sc.cell[..w],
                &sc.shift,
                best,
            )
        } else {
            pair_tests::<D, false>(
                &self.p,
                i,
                pi,
                self.now,
                self.sigma2,
                &sc.cand[..w],
                &[],
                &[],
                best,
            )
        }
    }

    /// Computes the next cell crossing of `i` (from the logical cell index)
    /// and stores the prediction.
    #[inline(always)]
    pub(super) fn finish_prediction(&mut self, i: usize, pi: &Particle<D>, best: (f64, u32, u64)) {
        let now = self.now;
        let ci = self.hot[i].cell;
        let mut cross_t = f64::INFINITY;
        let mut cross_dir = 0u32;
        // Branch-free (the signs of the velocity components are
        // unpredictable): invalid directions get ∞.
        for k in 0..D {
            let v = pi.vel[k];
            let ck = ci[k] as usize;
            let up = v > 0.0;
            let open = if up { ck + 1 < self.nc } else { ck > 0 };
            let valid = (v != 0.0) & (self.periodic | open);
            let mut bound = self.origin + (ck + up as usize) as f64 * self.w;
            // the face widened by the margin: +δ above, −δ below (compiled
            // out where the dimension has no margin: x + 0.0 is not x for
            // x = −0.0, so the compiler would keep the addition)
            if HYSTERESIS[D] != 0.0 {
                bound += if up { self.hyst } else { -self.hyst };
            }
            let t = now + ((bound - pi.pos[k]) / v).max(0.0);
            let m = 0u64.wrapping_sub(valid as u64);
            let t = f64::from_bits((t.to_bits() & m) | (f64::INFINITY.to_bits() & !m));
            if t < cross_t {
                cross_t = t;
                cross_dir = 2 * k as u32 + up as u32;
            }
        }
        self.hot[i].ev = Predicted {
            t: best.0,
            partner: best.1,
            partner_changes: best.2,
            cross_t,
            cross_dir,
        };
        self.tree.update(i, best.0.min(cross_t));
    }
}
