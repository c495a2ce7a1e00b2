//! The frozen reservoir of tail partners: the tracers above z_p with their
//! suffix sums, for the capture probability and the fast partners (see
//! [`super`]).

use super::*;

/// The frozen reservoir of tail partners (see the module docs).
#[derive(Debug, Clone, Default)]
pub(super) struct Reservoir {
    /// (c_s, w_s), ascending in c_s.
    pub(super) members: Vec<(f64, f64)>,
    pub(super) by_w: Option<WeightedAliasIndex<f64>>,
    pub(super) by_wc: Option<WeightedAliasIndex<f64>>,
    /// The total tracer weight W at the rebuild.
    pub(super) total: f64,
    /// W_p/W.
    pub(super) frac_w: f64,
    /// Σ w_s c_s / W.
    pub(super) frac_wc: f64,
    /// `entries[i]`: c_i (∞ for i = len) and the suffix sums over the
    /// members k ≥ i, divided by W: Σ w_k, Σ w_k c_k, Σ w_k/c_k (for the
    /// removal probabilities), side by side for the lookups.
    pub(super) entries: Vec<Entry>,
    /// d = 2: suffix sums Σ_{k≥i} w_k c_k^{1−2n}/W, n = 0 … DISK_TERMS − 1.
    pub(super) above_disk: Vec<[f64; DISK_TERMS]>,
    /// Index grid over c: `grid[k]` is the first member with c > k·h.
    pub(super) grid: Vec<u32>,
    /// Cell width h of the grid.
    pub(super) grid_h: f64,
    /// The capture table: for cell k of width `cap_h` over [0, c_max],
    /// its upper edge (k + 1)·h (∞ for the last entry) and the suffix sums
    /// of [`Self::entries`] over the members faster than it (see
    /// [`Self::capture_cell`]).
    pub(super) cap: Vec<Entry>,
    /// Cell width of [`Self::cap`].
    pub(super) cap_h: f64,
    /// Tracers at least this fast (thermal units) have a removal
    /// probability p < 2^−55 per candidate, so that 1 − p rounds to exactly
    /// 1: the implicit capture is skipped for them (bit for bit the same).
    /// Hard spheres: p ≤ (4/3)S1(x)/x, S1(x) = Σ_{c_k>x} w_k c_k/W (d = 3:
    /// x²Σw_k/c_k ≤ S1; d = 2: ₂F₁ ≤ 1.07); `x_negligible_maxwell` for the
    /// Maxwell model, p ≤ Σ_{c_k>x} w_k/W.
    pub(super) x_negligible: f64,
    /// The same for the Maxwell model.
    pub(super) x_negligible_maxwell: f64,
}

/// A reservoir member's speed and the suffix sums from it on (see
/// [`Reservoir`]), in one record of half a cache line.
#[derive(Debug, Clone, Copy)]
#[repr(align(32))]
pub(super) struct Entry {
    pub(super) c: f64,
    pub(super) above: [f64; 3],
}

/// Cells of the capture table (32 B each: 64 KiB, cache-resident). The
/// members within one cell above a tracer remove at random instead of by
/// weight: about β·c_max/CAPTURE_CELLS of the removal probability (≈ 3 %
/// for a deep hard-sphere run).
const CAPTURE_CELLS: usize = 2048;

/// Terms of the series of the isotropic mean |v − u| in d = 2 for
/// |u| ≥ 2|v| (see [`Tracers::capture`]): the remainder is below 10⁻¹⁶.
pub(super) const DISK_TERMS: usize = 27;

/// The coefficients a_n = [(−½)_n/n!]² of ₂F₁(−½, −½; 1; t²) = Σ a_n t^{2n},
/// the isotropic mean of |v − u|/|u| in d = 2 with t = |v|/|u| ≤ 1.
pub(super) fn disk_coefficients() -> [f64; DISK_TERMS] {
    let mut a = [0.0; DISK_TERMS];
    let mut b = 1.0;
    for (n, x) in a.iter_mut().enumerate() {
        if n > 0 {
            b *= (n as f64 - 1.5) / n as f64;
        }
        *x = b * b;
    }
    a
}

impl Reservoir {
    /// The reservoir of `members` (c_s, w_s) for the total tracer weight
    /// `total_weight`; `disks`: also the series sums and the index grid of
    /// the hard-disk capture ([`Self::disk_mean_far`], d = 2 only — in
    /// d = 3 they were built at every control point and never read: about
    /// a tenth of a deep run's time).
    pub(super) fn new(mut members: Vec<(f64, f64)>, total_weight: f64, disks: bool) -> Self {
        if members.is_empty() || total_weight.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        {
            return Self::default();
        }
        members.sort_by(|a, b| a.0.total_cmp(&b.0));
        let w: Vec<f64> = members.iter().map(|m| m.1).collect();
        let wc: Vec<f64> = members.iter().map(|m| m.0 * m.1).collect();
        let frac_w = w.iter().sum::<f64>() / total_weight;
        let frac_wc = wc.iter().sum::<f64>() / total_weight;
        let mut above = vec![[0.0; 3]; members.len() + 1];
        let mut above_disk = vec![[0.0; DISK_TERMS]; if disks { members.len() + 1 } else { 0 }];
        for (i, &(c, w)) in members.iter().enumerate().rev() {
            let a = above[i + 1];
            above[i] = [
                a[0] + w / total_weight,
                a[1] + w * c / total_weight,
                a[2] + w / (c * total_weight),
            ];
            if disks {
                let mut term = w * c / total_weight;
                let inv2 = 1.0 / (c * c);
                let next = above_disk[i + 1];
                for (slot, prev) in above_disk[i].iter_mut().zip(next) {
                    *slot = prev + term;
                    term *= inv2;
                }
            }
        }
        // (the members ascend: the first member above each of the ascending
        // edges by one walk, exactly `partition_point` per edge)
        let firsts_above = |edges: &mut dyn Iterator<Item = f64>| -> Vec<usize> {
            let mut i = 0;
            edges
                .map(|c| {
                    while i < members.len() && members[i].0 <= c {
                        i += 1;
                    }
                    i
                })
                .collect()
        };
        // an index grid of about four cells per member over [0, c_max]
        let c_max = members.last().map_or(1.0, |m| m.0).max(1e-300);
        let cells = (4 * members.len()).clamp(16, 1 << 22);
        let grid_h = c_max / cells as f64;
        let grid = if disks {
            firsts_above(&mut (0..=cells).map(|k| k as f64 * grid_h))
                .into_iter()
                .map(|i| i as u32)
                .collect()
        } else {
            Vec::new()
        };
        // the capture table: the sums over the members above each cell edge
        let cap_h = c_max / CAPTURE_CELLS as f64;
        let edges = || {
            (1..=CAPTURE_CELLS)
                .map(move |k| k as f64 * cap_h)
                .chain([f64::INFINITY])
        };
        let cap: Vec<Entry> = edges()
            .zip(firsts_above(&mut edges()))
            .map(|(c, i)| Entry { c, above: above[i] })
            .collect();
        // the smallest member speed from which the removal probability
        // bounds stay below 2^−55 (they fall with x)
        let eps = 2f64.powi(-55);
        let negligible = |tiny: &dyn Fn(usize) -> bool| -> f64 {
            let mut i = members.len();
            while i > 1 && tiny(i - 1) {
                i -= 1;
            }
            // tiny(i) holds: for x ≥ c_{i−1} the sums are those from i on
            if tiny(i) {
                members[i - 1].0
            } else {
                f64::INFINITY
            }
        };
        let x_negligible = negligible(&|i| (4.0 / 3.0) * above[i][1] < eps * members[i - 1].0);
        let x_negligible_maxwell = negligible(&|i| above[i][0] < eps);
        let entries = members
            .iter()
            .map(|m| m.0)
            .chain([f64::INFINITY])
            .zip(above)
            .map(|(c, above)| Entry { c, above })
            .collect();
        Self {
            total: total_weight,
            x_negligible,
            x_negligible_maxwell,
            by_w: WeightedAliasIndex::new(w).ok(),
            by_wc: WeightedAliasIndex::new(wc).ok(),
            members,
            frac_w,
            frac_wc,
            entries,
            above_disk,
            grid,
            grid_h,
            cap,
            cap_h,
        }
    }

    /// Index of the first member with c > x (the grid's start, then a
    /// short scan; exactly `partition_point`).
    #[inline]
    pub(super) fn first_above(&self, x: f64) -> usize {
        let k = (x / self.grid_h) as usize;
        let Some(&start) = self.grid.get(k) else {
            return self.members.len();
        };
        let mut i = start as usize;
        while i < self.members.len() && self.entries[i].c <= x {
            i += 1;
        }
        i
    }

    /// [`Self::first_above`], tried first at `hint` and the member after
    /// it (the index found for a slightly smaller x), else the grid.
    #[inline]
    pub(super) fn first_above_from(&self, x: f64, hint: u32) -> usize {
        let n = self.members.len();
        let i = hint as usize;
        if i <= n && (i == 0 || self.entries[i - 1].c <= x) {
            // (entries[n].c = ∞)
            if self.entries[i].c > x {
                return i;
            }
            if i < n && self.entries[i + 1].c > x {
                return i + 1;
            }
        }
        self.first_above(x)
    }

    /// The capture cell of speed x (thermal units): the first entry of the
    /// capture table whose edge c is at least x, with the suffix sums over
    /// the members faster than c (all faster than x; those in (x, c] are
    /// not among them). The edges ascend to ∞, so the walk ends; it starts
    /// at the cell of x and steps at most once (rounding of x/h).
    #[inline]
    pub(super) fn capture_cell(&self, x: f64) -> &Entry {
        let mut k = ((x / self.cap_h) as usize).min(self.cap.len() - 1);
        while self.cap[k].c < x {
            k += 1;
        }
        &self.cap[k]
    }

    /// d = 2: Σ_{c_k > 2x} (w_k/W) c_k ₂F₁(−½, −½; 1; (x/c_k)²), the
    /// isotropic mean of |v − u| over the members more than twice as fast
    /// as x, in thermal units (series to machine precision, as x/c_k < ½),
    /// and the index of the first of them, searched from `hint`.
    pub(super) fn disk_mean_far(&self, x: f64, hint: u32) -> (f64, u32) {
        let i = self.first_above_from(2.0 * x, hint);
        let s = &self.above_disk[i];
        let a = disk_coefficients();
        let x2 = x * x;
        let mut xp = 1.0;
        let mut sum = 0.0;
        for n in 0..DISK_TERMS {
            sum += a[n] * xp * s[n];
            xp *= x2;
        }
        (sum, i as u32)
    }

    pub(super) fn is_active(&self) -> bool {
        self.by_w.is_some() && self.by_wc.is_some()
    }
}
