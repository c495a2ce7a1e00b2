//! Population control: bands, splits, merges of the light tracers, and the
//! rebuilds of the reservoir.

use super::*;

/// Candidates per tracer between merges of the light tracers (see
/// [`Tracers::merge_due`]). Measured (d = 3, r = 0.5, the default deep run):
/// merging only at the control points leaves 3.3× the population (tracers
/// that fell into shallower bands, light there, colliding until the next
/// control) for the same errors; every 4, 1 and ¼ candidates per tracer
/// cost 0.85, 0.67 and 0.80 of the CPU time at equal errors.
const MERGE_EVERY: f64 = 1.0;

impl<const D: usize> Tracers<D> {
    /// The band of tracer `t`'s current z, walking from its cached band
    /// (exactly [`Levels::band`]).
    #[inline]
    pub(super) fn band_of(&mut self, t: usize, z: f64) -> usize {
        let lz = &self.cfg.levels.z;
        let mut b = (self.tr[t].band as usize).min(lz.len());
        while b < lz.len() && lz[b] <= z {
            b += 1;
        }
        while b > 0 && lz[b - 1] > z {
            b -= 1;
        }
        self.tr[t].band = b as u32;
        b
    }

    /// Appends a tracer.
    #[inline]
    pub(super) fn push_tracer(&mut self, v: [f64; D], speed: f64, weight: f64, band: u32) {
        self.tr.push(Tracer::new(v, speed, weight, band));
    }

    /// Removes tracer `t` (the last one takes its place).
    #[inline]
    pub(super) fn remove_tracer(&mut self, t: usize) {
        self.tr.swap_remove(t);
    }

    /// Keeps the tracers not marked dead, in order.
    pub(super) fn retain_tracers(&mut self, dead: &[bool]) {
        let mut i = 0;
        self.tr.retain(|_| {
            i += 1;
            !dead[i - 1]
        });
    }

    /// Checks tracer `t`'s band and splits it if its weight holds ≥ 2
    /// targets. Returns true if the population changed.
    #[inline]
    pub(super) fn check_split(&mut self, t: usize, vth2: f64) -> bool {
        if self.cfg.levels.z.is_empty() {
            return false;
        }
        let z = self.tr[t].speed * self.tr[t].speed / vth2;
        let band = self.band_of(t, z);
        let target = self.cfg.levels.target[band];
        let ratio = self.tr[t].weight / target;
        // round(ratio) ≥ 2
        if ratio < 1.5 {
            return false;
        }
        let k = ratio.round().min(1e9) as usize;
        if self.tr.len() + k - 1 > self.cfg.max_tracers {
            self.counters.capped += 1;
            return false;
        }
        let w = if self.cfg.undivided_copies {
            self.tr[t].weight
        } else {
            self.tr[t].weight / k as f64
        };
        self.tr[t].weight = w;
        // (copies keep the band and the reservoir hint)
        let copy = self.tr[t];
        self.tr.extend(std::iter::repeat_n(copy, k - 1));
        self.counters.splits += 1;
        self.counters.copies += (k - 1) as u64;
        self.counters.max_population = self.counters.max_population.max(self.tr.len() as u64);
        true
    }

    /// Counts a candidate and merges the light tracers of every band when
    /// the population has had [`MERGE_EVERY`] candidates per tracer since the
    /// last merge (between the control points as well: tracers that fell
    /// into shallower bands carry little weight there but cost as much per
    /// collision as any other). Returns true if it merged.
    #[inline]
    pub(super) fn merge_due<G: Rng + ?Sized>(&mut self, vth2: f64, rng: &mut G) -> bool {
        self.since_merge += 1;
        if self.cfg.levels.z.is_empty()
            || (self.since_merge as f64) < MERGE_EVERY * self.tr.len() as f64
        {
            return false;
        }
        self.since_merge = 0;
        self.merge_light(vth2, rng);
        true
    }

    /// Tightens the speed bound to the largest speed and sets the thermal
    /// bound to the bath's current value.
    pub(super) fn tighten(&mut self, vth2: f64) {
        self.s_t = self.tr.iter().map(|t| t.speed).fold(0.0, f64::max);
        self.vth = ThermalBound::new(vth2, self.cfg.partner_z);
    }

    /// Population control at an observation point: merges the light tracers
    /// of each band, tightens the bounds and rebuilds the reservoir, for
    /// the bath's squared thermal speed `vth2`.
    pub(crate) fn control<G: Rng + ?Sized>(&mut self, vth2: f64, rng: &mut G) {
        if !self.cfg.levels.z.is_empty() {
            self.merge_light(vth2, rng);
        }
        // removals and emissions conserve the total weight only on average:
        // hold it at the roots' total (a common factor, invisible to the
        // normalised estimate Σ w 1[z ∈ bin]/Σ w)
        let total = self.total_weight();
        if total > 0.0 {
            let f = self.cfg.roots as f64 / total;
            for t in self.tr.iter_mut() {
                t.weight *= f;
            }
        }
        self.tighten(vth2);
        self.rebuild_reservoir(vth2);
    }

    /// Merges the light tracers (w < W_b/2) of every band b, in index order:
    /// groups whose summed weight reaches W_b keep one member, chosen with
    /// probability ∝ weight, with the group's weight; a band's light
    /// remainder merges on its own if it holds W_b/2, else joins the band's
    /// last survivor. One pass over the tracers (bands by walking from the
    /// cached band), with reused buffers.
    pub(super) fn merge_light<G: Rng + ?Sized>(&mut self, vth2: f64, rng: &mut G) {
        let nb = self.cfg.levels.target.len();
        let n = self.tr.len();
        let mut groups = std::mem::take(&mut self.scratch_groups);
        groups.resize_with(nb, Vec::new);
        for g in groups.iter_mut() {
            g.clear();
        }
        let mut sums = vec![0.0f64; nb];
        let mut prev: Vec<Option<u32>> = vec![None; nb];
        let mut dead = std::mem::take(&mut self.scratch_dead);
        dead.clear();
        dead.resize(n, false);
        let mut any = false;
        for t in 0..n {
            let z = self.tr[t].speed * self.tr[t].speed / vth2;
            let b = self.band_of(t, z);
            let target = self.cfg.levels.target[b];
            if self.tr[t].weight >= 0.5 * target {
                continue;
            }
            groups[b].push(t as u32);
            sums[b] += self.tr[t].weight;
            if sums[b] >= target {
                let keep = self.merge_group(&groups[b], sums[b], &mut dead, rng);
                prev[b] = Some(keep);
                groups[b].clear();
                sums[b] = 0.0;
                any = true;
            }
        }
        for b in 0..nb {
            if groups[b].is_empty() {
                continue;
            }
            let target = self.cfg.levels.target[b];
            if sums[b] < 0.5 * target {
                // a light remainder joins the band's last survivor
                match prev[b] {
                    Some(p) => {
                        groups[b].push(p);
                        sums[b] += self.tr[p as usize].weight;
                    }
                    None => continue,
                }
            }
            self.merge_group(&groups[b], sums[b], &mut dead, rng);
            any = true;
        }
        if any {
            self.retain_tracers(&dead);
        }
        self.scratch_groups = groups;
        self.scratch_dead = dead;
    }

    /// Merges `group` (summed weight `sum`) into one member chosen with
    /// probability ∝ weight (unbiased: E[W g(v_chosen)] = Σ w_i g(v_i)),
    /// marking the others dead; returns the survivor.
    pub(super) fn merge_group<G: Rng + ?Sized>(
        &mut self,
        group: &[u32],
        sum: f64,
        dead: &mut [bool],
        rng: &mut G,
    ) -> u32 {
        let x = rng.random::<f64>() * sum;
        let mut acc = 0.0;
        let mut keep = *group.last().expect("non-empty group");
        for &g in group {
            acc += self.tr[g as usize].weight;
            if x < acc {
                keep = g;
                break;
            }
        }
        for &g in group {
            dead[g as usize] = g != keep;
        }
        self.tr[keep as usize].weight = sum;
        self.counters.merges += 1;
        self.counters.merged_away += (group.len() - 1) as u64;
        keep
    }

    pub(super) fn rebuild_reservoir(&mut self, vth2: f64) {
        let Some(zp) = self.cfg.partner_z else {
            self.reservoir = Reservoir::default();
            return;
        };
        let members: Vec<(f64, f64)> = self
            .tr
            .iter()
            .filter_map(|t| {
                let z = t.speed * t.speed / vth2;
                (z >= zp).then(|| (z.sqrt(), t.weight))
            })
            .collect();
        self.reservoir = Reservoir::new(members, self.total_weight(), D == 2);
        for t in self.tr.iter_mut() {
            t.res = NO_HINT;
        }
    }
}
