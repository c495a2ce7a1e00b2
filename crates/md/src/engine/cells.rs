//! The cell grid: cells of side w ≥ σ + 2δ (hysteresis margin δ), each
//! particle assigned to one cell and stored in its slots (`PRIMARY` contiguous
//! slots per cell, the rest of the proven capacity in a spill array), and the
//! neighbour stencils of the scans.

use super::Simulation;
use crate::error::MdError;
use granular_kinetics::vector::norm2;
use granular_kinetics::Restitution;

/// Cell slots are copied in chunks of this many (spilled slots; the scratch
/// buffers' padding).
pub(super) const CHUNK: usize = 8;

/// Slots per cell kept in the primary slot array (16 bytes, four cells per
/// cache line). A cell of side ≈ σ holds on average ρσ^d < 1 particle (0.57
/// at η = 0.3 in 3D), rarely more than 4; the slots beyond `PRIMARY` up to
/// the proven capacity live in a separate, normally untouched array, so the
/// neighbour scans read a quarter of the slot memory of a full-capacity
/// layout (3D: cap = 8).
pub(super) const PRIMARY: usize = 4;

/// Slots per cell: an upper bound on the number of particles (centres at
/// mutual distances ≥ σ) that a cell of side `w_over_sigma` σ can hold.
/// Split the cell into m^d sub-cells of side w/m with √d w/m < σ: each
/// holds at most one centre (two centres in one sub-cell would be closer
/// than σ), so m^d is a bound. The factor 1.001 keeps the argument valid
/// for positions that are off their logical cell or overlapping by rounding.
pub(super) fn cell_capacity(d: usize, w_over_sigma: f64) -> usize {
    let m = (w_over_sigma * (d as f64).sqrt() * 1.001).floor() as usize + 1;
    m.pow(d as u32)
}

/// Hysteresis margin δ/σ of the cells, indexed by the dimension: a particle
/// stays assigned to its cell while its centre is within the cell widened by
/// δ on every side. 2D: crossings dominate the event count and particles
/// jitter across faces, so the margin pays, if modestly (δ = 0.1σ,
/// w ≈ 1.2σ at η = 0.3: crossings per collision 1.36 → 0.93, events
/// 2.49 → 2.07, instructions −6 %, collisions per CPU-s +0–9 % on a noisy
/// host, the larger cells' extra pair tests eat part of it; the widened
/// side 1.4σ keeps 4 slots per cell, while δ ≥ 0.125σ needs 9 and was no
/// faster); 3D: bigger cells cost more pair tests than the saved crossings
/// (measured), δ = 0.
pub(super) const HYSTERESIS: [f64; 4] = [0.0, 0.0, 0.1, 0.0];

/// The cell grid of a container of `extent` per dimension for diameter
/// `sigma` and hysteresis margin `margin` σ: (cells per dimension nc, cell
/// side w, margin δ), with w − 2δ ≥ σ (two particles whose assigned cells are
/// not neighbours are then ≥ σ apart: the 3^d-neighbour search is exact).
/// The target side is σ + 2 margin σ; a periodic grid keeps at least 3
/// cells (the stencil must not see a cell twice), shrinking δ if needed.
pub(super) fn grid(extent: f64, sigma: f64, periodic: bool, margin: f64) -> (usize, f64, f64) {
    let target = sigma * (1.0 + 2.0 * margin);
    let mut nc = ((extent / target) * (1.0 - 1e-12)).floor().max(1.0) as usize;
    if periodic {
        // (validate: extent > 3σ)
        nc = nc.max(3);
    }
    let w = extent / nc as f64;
    let delta = (margin * sigma)
        .min(0.5 * (w - sigma) * (1.0 - 1e-9))
        .max(0.0);
    (nc, w, delta)
}

/// Raw pointers to the cell arrays (`count`, `slots`, `spill` of a
/// [`Simulation`]), so that a scan can copy from them while it writes its
/// scratch buffers.
#[derive(Clone, Copy)]
pub(super) struct CellSlots {
    count: *const u8,
    slots: *const u32,
    spill: *const u32,
    spill_cap: usize,
}

impl CellSlots {
    /// The spill slots per cell (a copy writes at most `PRIMARY` + this).
    #[inline(always)]
    pub(super) fn spill_cap(self) -> usize {
        self.spill_cap
    }

    /// Copies the particles of cell `l` to `dst` and returns their number;
    /// writes `PRIMARY` entries, or `PRIMARY + spill_cap` = cap if the cell
    /// holds more than `PRIMARY` (entries beyond the count are garbage).
    ///
    /// # Safety
    /// The arrays must be alive and unchanged, `l` < the number of cells and
    /// `dst` valid for `cap.max(PRIMARY)` writes.
    #[inline(always)]
    pub(super) unsafe fn copy(self, l: usize, dst: *mut u32) -> usize {
        // SAFETY: l < nc^D (caller); slots has nc^D PRIMARY entries, spill
        // nc^D spill_cap; dst is valid for cap.max(PRIMARY) writes (caller).
        unsafe {
            let c = *self.count.add(l) as usize;
            std::ptr::copy_nonoverlapping(self.slots.add(l * PRIMARY), dst, PRIMARY);
            if c > PRIMARY {
                std::ptr::copy_nonoverlapping(
                    self.spill.add(l * self.spill_cap),
                    dst.add(PRIMARY),
                    self.spill_cap,
                );
            }
            c
        }
    }
}

/// Offset bounds per dimension of stencil `which` (see `Simulation::scan`).
pub(super) fn stencil_bounds<const D: usize>(which: usize) -> ([i64; D], [i64; D]) {
    let mut lo = [-1; D];
    let mut hi = [1; D];
    if which < 2 * D {
        let o = if which & 1 == 1 { 1 } else { -1 };
        lo[which >> 1] = o;
        hi[which >> 1] = o;
    }
    (lo, hi)
}

/// Linear cell-index offsets of the stencils (index as in
/// `Simulation::scan`), for cells away from the grid faces.
pub(super) fn stencils<const D: usize>(nc: usize) -> Vec<Vec<isize>> {
    (0..=2 * D)
        .map(|which| {
            let (lo, hi) = stencil_bounds::<D>(which);
            let mut offs = vec![0isize];
            for k in 0..D {
                let mut next = Vec::new();
                for &o in &offs {
                    for d in lo[k]..=hi[k] {
                        next.push(o * nc as isize + d as isize);
                    }
                }
                offs = next;
            }
            offs
        })
        .collect()
}

impl<const D: usize, R: Restitution> Simulation<D, R> {
    #[inline(always)]
    pub(super) fn lin(&self, c: &[u32; D]) -> usize {
        let mut l = 0usize;
        for &ck in c.iter() {
            l = l * self.nc + ck as usize;
        }
        l
    }

    /// Slot `k` (< cap) of cell `l`.
    #[inline(always)]
    pub(super) fn slot_of(&self, l: usize, k: usize) -> u32 {
        if k < PRIMARY {
            self.slots[l * PRIMARY + k]
        } else {
            self.spill[l * self.spill_cap + k - PRIMARY]
        }
    }

    /// Sets slot `k` (< cap) of cell `l`.
    #[inline(always)]
    pub(super) fn set_slot(&mut self, l: usize, k: usize, x: u32) {
        if k < PRIMARY {
            self.slots[l * PRIMARY + k] = x;
        } else {
            self.spill[l * self.spill_cap + k - PRIMARY] = x;
        }
    }

    /// The particles of cell `l`.
    pub(super) fn cell_members(&self, l: usize) -> impl Iterator<Item = u32> + '_ {
        (0..self.count[l] as usize).map(move |k| self.slot_of(l, k))
    }

    /// Appends `i` to the slots of its cell; false (and nothing changed) if
    /// the cell is full, which only overlapping particles can cause.
    #[inline]
    pub(super) fn insert(&mut self, i: usize) -> bool {
        let l = self.lin(&self.hot[i].cell);
        let c = self.count[l] as usize;
        if c == self.cap {
            return false;
        }
        self.set_slot(l, c, i as u32);
        self.count[l] = (c + 1) as u8;
        true
    }

    /// Removes `i` from the slots of its cell (the last slot fills the gap).
    #[inline]
    pub(super) fn remove(&mut self, i: usize) {
        let l = self.lin(&self.hot[i].cell);
        let c = self.count[l] as usize;
        let k = (0..c).find(|&k| self.slot_of(l, k) == i as u32);
        debug_assert!(k.is_some(), "particle {i} not in its cell");
        if let Some(k) = k {
            let last = self.slot_of(l, c - 1);
            self.set_slot(l, k, last);
            self.count[l] = (c - 1) as u8;
        }
    }

    /// Raw view of the cell slots for the scans ([`CellSlots::copy`]).
    #[inline(always)]
    pub(super) fn cell_slots(&self) -> CellSlots {
        CellSlots {
            count: self.count.as_ptr(),
            slots: self.slots.as_ptr(),
            spill: self.spill.as_ptr(),
            spill_cap: self.spill_cap,
        }
    }

    /// The error for a cell that is full when `i` is inserted: the closest
    /// pair among its particles and `i` (by pigeonhole closer than σ).
    pub(super) fn overlap_in_cell(&self, i: usize) -> MdError {
        let l = self.lin(&self.hot[i].cell);
        let mut m: Vec<usize> = self.cell_members(l).map(|x| x as usize).collect();
        m.push(i);
        let mut best = (f64::INFINITY, i, i);
        for (a, &x) in m.iter().enumerate() {
            for &y in &m[a + 1..] {
                let mut dr = [0.0; D];
                for k in 0..D {
                    dr[k] = self.p[y].pos[k] - self.p[x].pos[k];
                }
                let d = norm2(&dr).sqrt();
                if d < best.0 {
                    best = (d, x, y);
                }
            }
        }
        MdError::Overlap {
            i: self.id[best.1] as usize,
            j: self.id[best.2] as usize,
            time: self.now,
            distance: best.0,
            sigma: self.sigma,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::container::Container;
    use crate::engine::MdConfig;
    use granular_kinetics::vector::Vector;
    use rand::RngExt;
    use rand_xoshiro::rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// An elastic system from given positions and velocities.
    fn elastic<const D: usize>(
        cfg: MdConfig<D>,
        pos: Vec<Vector<D>>,
        vel: Vec<Vector<D>>,
    ) -> Simulation<D, granular_kinetics::ConstantRestitution> {
        let r = granular_kinetics::ConstantRestitution::new(1.0).unwrap();
        Simulation::from_positions_velocities(cfg, r, pos, vel).unwrap()
    }

    /// A cell holding more than `PRIMARY` particles (8 spheres at the
    /// corners of a cube of side 1.0002 σ inside one cell of side 1.01 σ):
    /// the spilled slots must take part in every scan, or the crowded
    /// particles would pass through each other (an overlap the invariant
    /// check finds); energy is conserved.
    #[test]
    fn crowded_cells_use_the_spill_slots() {
        let mut pos: Vec<Vector<3>> = (0..8)
            .map(|c| std::array::from_fn(|k| 0.002 + 1.0002 * ((c >> k) & 1) as f64))
            .collect();
        pos.extend((0..8).map(|c| std::array::from_fn(|k| 2.1 + 1.2 * ((c >> k) & 1) as f64)));
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let vel: Vec<Vector<3>> = (0..pos.len())
            .map(|_| std::array::from_fn(|_| rng.random::<f64>() * 2.0 - 1.0))
            .collect();
        let cfg = MdConfig::<3>::new(pos.len(), 0.5, Container::PeriodicBox { side: 4.04 });
        let mut sim = elastic(cfg, pos, vel);
        assert_eq!((sim.cap, sim.spill_cap), (8, 4));
        assert_eq!(sim.count[0], 8, "all eight corners in cell 0");
        let e0 = sim.kinetic_energy();
        for _ in 0..200 {
            for _ in 0..50 {
                sim.step().unwrap();
            }
            sim.check_invariants().unwrap();
        }
        assert!(sim.counters().collisions > 1000);
        assert!((sim.kinetic_energy() / e0 - 1.0).abs() < 1e-12);
    }

    /// A ring of 20 disks along x in a periodic box of side 22σ, spaced
    /// 1.1σ = σ + δ with alternating velocities ±1: each disk rattles by
    /// ±δ/2 about its home. Disk 0 sits on the periodic face x = 0 and disk 10
    /// on the interior face 9w (18 cells of side 22σ/18): without the margin
    /// both would cross a face at every rattle (0.2 crossings per
    /// collision); with it, nobody leaves the widened initial cell.
    #[test]
    fn hysteresis_stops_face_jitter() {
        let (side, n) = (22.0, 20);
        let (nc, w, delta) = grid(side, 1.0, true, HYSTERESIS[2]);
        assert!(delta >= 0.05 && w - 2.0 * delta >= 1.0, "{w} {delta}");
        let s = side / n as f64;
        assert!(s - 1.0 < 2.0 * delta, "rattle amplitude below δ");
        let pos: Vec<Vector<2>> = (0..n).map(|j| [j as f64 * s, 0.5 * w]).collect();
        let vel: Vec<Vector<2>> = (0..n)
            .map(|j| [if j % 2 == 0 { 1.0 } else { -1.0 }, 0.0])
            .collect();
        assert!((10.0 * s - 9.0 * w).abs() < 1e-12 && nc == 18);
        let cfg = MdConfig::<2>::new(n, 0.5, Container::PeriodicBox { side });
        let mut sim = elastic(cfg, pos, vel);
        assert_eq!((sim.nc, sim.hyst), (nc, delta));
        let e0 = sim.kinetic_energy();
        for _ in 0..2000 {
            for _ in 0..10 {
                sim.step().unwrap();
            }
            sim.check_invariants().unwrap();
        }
        let c = sim.counters();
        assert!(c.collisions > 15_000, "{c:?}");
        assert_eq!(c.cell_crossings, 0, "{c:?}");
        assert!((sim.kinetic_energy() / e0 - 1.0).abs() < 1e-12);
    }

    /// Particles wrapping around the periodic box in both directions
    /// (cell nc − 1 → 0 and 0 → nc − 1) in a box of 4 × 4 cells, with the
    /// invariants (no overlap, every centre within its widened cell) checked
    /// every 3 events; the exported state restores and runs on identically.
    #[test]
    fn periodic_wrap_with_hysteresis() {
        use granular_kinetics::ConstantRestitution;
        let side = 5.0;
        let (nc, _, delta) = grid(side, 1.0, true, HYSTERESIS[2]);
        assert!(nc == 4 && delta > 0.0);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let pos: Vec<Vector<2>> = (0..8)
            .map(|j| [0.6 + 1.25 * (j % 4) as f64, 0.6 + 2.5 * (j / 4) as f64])
            .collect();
        let vel: Vec<Vector<2>> = (0..pos.len())
            .map(|_| [rng.random::<f64>() * 2.0 - 1.0, rng.random::<f64>() - 0.5])
            .collect();
        let cfg = MdConfig::<2>::new(pos.len(), 0.5, Container::PeriodicBox { side });
        let mut sim = elastic(cfg, pos, vel);
        let e0 = sim.kinetic_energy();
        let last = nc as u32 - 1;
        let (mut up, mut down) = (0, 0);
        for _ in 0..10_000 {
            for _ in 0..3 {
                let before: Vec<[u32; 2]> = sim.hot.iter().map(|h| h.cell).collect();
                sim.step().unwrap();
                for (b, h) in before.iter().zip(sim.hot.iter()) {
                    for k in 0..2 {
                        up += (b[k] == last && h.cell[k] == 0) as u32;
                        down += (b[k] == 0 && h.cell[k] == last) as u32;
                    }
                }
            }
            sim.check_invariants().unwrap();
        }
        assert!(up > 200 && down > 200, "{up} {down}");
        assert!((sim.kinetic_energy() / e0 - 1.0).abs() < 1e-12);
        let state = sim.state();
        let mut restored =
            Simulation::from_state_record(state, ConstantRestitution::new(1.0).unwrap()).unwrap();
        for _ in 0..5000 {
            sim.step().unwrap();
            restored.step().unwrap();
        }
        restored.check_invariants().unwrap();
        assert_eq!(sim.positions(), restored.positions());
    }

    /// The grid: w − 2δ ≥ σ, at least 3 cells in the periodic box (δ shrinks
    /// in a small box), δ = 0 without margin.
    #[test]
    fn grid_keeps_neighbour_search_exact() {
        for &(extent, periodic) in &[
            (3.0001, true),
            (3.5, true),
            (22.0, true),
            (2.0, false),
            (141.4, true),
            (7.3, false),
        ] {
            for margin in [0.0, 0.05, 0.1, 0.15] {
                let (nc, w, delta) = grid(extent, 1.0, periodic, margin);
                assert!(w - 2.0 * delta >= 1.0 && delta >= 0.0 && delta <= margin);
                assert!((w * nc as f64 - extent).abs() < 1e-12);
                assert!(!periodic || nc >= 3);
                if margin == 0.0 {
                    assert_eq!(delta, 0.0);
                }
            }
        }
        assert_eq!(grid(22.0, 1.0, true, 0.1).0, 18);
    }

    #[test]
    fn cell_capacity_bounds() {
        assert_eq!(cell_capacity(2, 1.0), 4);
        assert_eq!(cell_capacity(3, 1.0), 8);
        assert_eq!(cell_capacity(3, 1.2), 27);
        assert!(cell_capacity(3, 2.0) <= 64);
        assert!(cell_capacity(2, 2.0) <= 9);
    }
}
