//! One tracer candidate: the tracer and partner picks, the implicit
//! capture, the thinning against the bound, the collision, and the
//! rescaling and kicks of the tracers.

use super::*;

/// Emitted tracers lighter than this fraction of their band's target play
/// Russian roulette (see [`Tracers::collide`]).
const EMISSION_ROULETTE: f64 = 0.125;

impl<const D: usize> Tracers<D> {
    /// The tracer of this candidate, from the word drawn ahead (the first
    /// time: now); draws the next candidate's word and prefetches its
    /// record (a hint: the population may change before).
    #[inline]
    pub(super) fn pick<G: Rng + ?Sized>(&mut self, rng: &mut G) -> usize {
        let raw = match self.ahead.tracer {
            Some(r) => r,
            None => rng.next_u64(),
        };
        let next = rng.next_u64();
        self.ahead.tracer = Some(next);
        let n = self.tr.len();
        prefetch(&self.tr, uniform_index(next, n));
        uniform_index(raw, n)
    }

    /// A uniform bulk partner from the word drawn ahead, as [`Self::pick`]
    /// does for the tracer.
    #[inline]
    pub(super) fn bulk_pick<G: Rng + ?Sized>(
        &mut self,
        bulk: &[[f64; D]],
        rng: &mut G,
    ) -> [f64; D] {
        let raw = match self.ahead.bulk {
            Some(r) => r,
            None => rng.next_u64(),
        };
        let next = rng.next_u64();
        self.ahead.bulk = Some(next);
        prefetch(bulk, uniform_index(next, bulk.len()));
        bulk[uniform_index(raw, bulk.len())]
    }

    /// A reservoir partner (stored units) for the bath's thermal speed `vth`:
    /// member `s` with its isotropic direction.
    #[inline]
    pub(super) fn reservoir_partner<G: Rng + ?Sized>(
        &self,
        s: usize,
        vth: f64,
        rng: &mut G,
    ) -> [f64; D] {
        let dir: [f64; D] = unit_vector(rng);
        scale(self.reservoir.entries[s].c * vth, &dir)
    }

    /// True if bulk particle `wj` belongs to the reservoir's range (refused
    /// as a bulk partner), for the bath's squared thermal speed `vth2`.
    #[inline]
    pub(super) fn in_reservoir_range(&self, wj: &[f64; D], vth2: f64) -> bool {
        match self.cfg.partner_z {
            Some(zp) if self.reservoir.is_active() => norm2(wj) >= zp * vth2,
            _ => false,
        }
    }

    /// Implicit capture at a candidate of tracer `t`: its weight is
    /// multiplied by 1 − p, p the probability that the candidate is a
    /// removal by a reservoir partner faster than the returned speed c_cap
    /// (thermal units, at least the tracer's), and such candidates are then
    /// redrawn (the candidate is drawn conditioned on not being one); the
    /// partners between the tracer's speed and c_cap still remove at random.
    /// E[w'] = w(1 − p): the same expected weighted measure as the random
    /// removal, without the jumps of the total weight that removing a whole
    /// tracer causes (they bias the normalised estimate Σw1[z ∈ bin]/Σw at
    /// order 1/M). p needs the isotropic mean of |v − u| over the captured
    /// partners: the Maxwell model has no |g|; for hard spheres in d = 3 it
    /// is exactly |u| + |v|²/(3|u|), summed over the members above the edge
    /// c_cap of the tracer's cell of [`Reservoir::capture_cell`] (a table
    /// lookup, no search); for hard disks it is |u|·₂F₁(−½, −½; 1;
    /// |v|²/|u|²), summed as a series for partners more than twice as fast
    /// (c_cap = 2x, a search from the tracer's hint). `bound` is the rate
    /// bound of the tracer's candidates, b_t of [`Self::hs_own_bound`]
    /// (units of λ'; at least its speed, which the negligible-p shortcut
    /// needs; the Maxwell model: unused). Returns c_cap (∞ without a
    /// reservoir: nothing captured).
    pub(super) fn capture(&mut self, t: usize, bath: Bath, bound: f64, maxwell: bool) -> f64 {
        if !self.res_active() {
            return f64::INFINITY;
        }
        let vth = bath.vth;
        let x = self.tr[t].speed / vth;
        let negligible = if maxwell {
            self.reservoir.x_negligible_maxwell
        } else {
            self.reservoir.x_negligible
        };
        if x >= negligible {
            // p < 2^−54 for all partners faster than the tracer (twice as
            // fast, disks): 1 − p is exactly 1 (see Reservoir::x_negligible)
            return if maxwell || D == 3 { x } else { 2.0 * x };
        }
        let (p, c_cap) = if maxwell || D == 3 {
            let cell = self.reservoir.capture_cell(x);
            let [s0, s1, sm1] = cell.above;
            let p = if maxwell {
                s0 / (1.0 + self.reservoir.frac_w)
            } else {
                vth * (s1 + x * x * sm1 / 3.0) / bound
            };
            (p, cell.c)
        } else {
            let (m, i) = self.reservoir.disk_mean_far(x, self.tr[t].res);
            self.tr[t].res = i;
            (vth * m / bound, 2.0 * x)
        };
        let tr = &mut self.tr[t];
        tr.weight *= (1.0 - p).max(0.0);
        c_cap
    }

    /// The start of every tracer candidate: counts it, merges the light
    /// tracers when due (None: the population changed, the candidate ends),
    /// else picks its tracer.
    #[inline]
    fn begin_candidate<G: Rng + ?Sized>(&mut self, vth2: f64, rng: &mut G) -> Option<usize> {
        self.counters.candidates += 1;
        if self.merge_due(vth2, rng) {
            return None;
        }
        Some(self.pick(rng))
    }

    /// One hard-sphere tracer candidate against the bulk `bulk` (stored
    /// units) with bulk speed bound `b1` and the bath's thermal speed `bath`.
    /// Returns true if the total tracer rate changed (split, removal,
    /// emission or a new speed bound).
    ///
    /// **Two stages.** The candidates come at the common rate λ'B per tracer
    /// (B with the largest speed s_T, [`Self::hs_bound`]); the first stage
    /// keeps one with probability b_t/B, b_t the same bound with the
    /// tracer's own speed ([`Self::hs_own_bound`]), decided on the tracer's
    /// record alone. The kept candidates are a Poisson stream of rate λ'b_t,
    /// which bounds the tracer's true rate as B does: the capture and the
    /// partner are drawn against b_t (the first stage refuses about half
    /// the candidates of a deep run, before any reservoir lookup or partner
    /// load).
    pub(crate) fn hs_candidate<R: Restitution, G: Rng + ?Sized>(
        &mut self,
        bulk: &[[f64; D]],
        b1: f64,
        bath: Bath,
        restitution: &R,
        rng: &mut G,
    ) -> bool {
        let vth2 = bath.vth2;
        let Some(t) = self.begin_candidate(vth2, rng) else {
            return true;
        };
        let own = self.hs_own_bound(self.tr[t].speed, b1);
        // x < b_t: kept, and then uniform on [0, b_t) (the first partner draw)
        let mut x = rng.random::<f64>() * self.hs_bound(b1);
        let outcome = if x < own {
            let c_cap = self.capture(t, bath, own, false);
            loop {
                let o = self.hs_partner(t, x, own, bulk, b1, bath, rng);
                match o {
                    Some((_, Some(c))) if c > c_cap => x = rng.random::<f64>() * own,
                    _ => break o,
                }
            }
        } else {
            None
        };
        match outcome {
            Some((partner, fast)) => {
                let p = hard_sphere_impulse(&sub(&self.tr[t].v, &partner), rng);
                self.collide(t, partner, fast.is_some(), &p, vth2, restitution, rng)
            }
            // the band is checked at every candidate: the bath's cooling
            // moves z up between collisions, and late splits cost
            // (measured: 3× larger deep errors per CPU second without)
            None => self.check_split(t, vth2),
        }
    }

    /// The partner of tracer `t`'s hard-sphere candidate for the uniform
    /// `x` ∈ [0, `own`) (`own` = b_t, [`Self::hs_own_bound`]) if it is
    /// accepted, and for a reservoir (fast) partner its member's speed c_s
    /// (thermal units): for x below s + s_p (s the tracer's speed) a
    /// uniform bulk partner, accepted with probability |g|/(s + s_p);
    /// beyond, a reservoir member drawn with probability ∝ w_s(s + c_s v̄_th),
    /// accepted with probability |g|/(s + c_s v̄_th).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(super) fn hs_partner<G: Rng + ?Sized>(
        &mut self,
        t: usize,
        x: f64,
        own: f64,
        bulk: &[[f64; D]],
        b1: f64,
        bath: Bath,
        rng: &mut G,
    ) -> Option<([f64; D], Option<f64>)> {
        let vth2 = bath.vth2;
        let s = self.tr[t].speed;
        let a = s + self.bulk_bound(b1);
        debug_assert!(x < own);
        if x < a {
            let wj = self.bulk_pick(bulk, rng);
            if self.in_reservoir_range(&wj, vth2) || x * x >= norm2(&sub(&self.tr[t].v, &wj)) {
                return None;
            }
            Some((wj, None))
        } else {
            let (by_w, by_wc) = (
                self.reservoir.by_w.as_ref()?,
                self.reservoir.by_wc.as_ref()?,
            );
            let m = if x - a < s * self.reservoir.frac_w {
                by_w.sample(rng)
            } else {
                by_wc.sample(rng)
            };
            let c = self.reservoir.entries[m].c;
            let bound = s + c * self.vth.v;
            let u = self.reservoir_partner(m, bath.vth, rng);
            let acc = rng.random::<f64>() * bound;
            if acc * acc >= norm2(&sub(&self.tr[t].v, &u)) {
                return None;
            }
            Some((u, Some(c)))
        }
    }

    /// One Maxwell-model tracer candidate (σ̂ uniform). Returns true if the
    /// population changed (split, removal, emission).
    pub(crate) fn maxwell_candidate<R: Restitution, G: Rng + ?Sized>(
        &mut self,
        bulk: &[[f64; D]],
        bath: Bath,
        restitution: &R,
        rng: &mut G,
    ) -> bool {
        let vth2 = bath.vth2;
        let Some(t) = self.begin_candidate(vth2, rng) else {
            return true;
        };
        let c_cap = self.capture(t, bath, 1.0, true);
        let per_tracer = self.maxwell_rate() / self.tr.len() as f64;
        let partner = loop {
            let x = rng.random::<f64>() * per_tracer;
            let o = if x < 1.0 {
                let wj = self.bulk_pick(bulk, rng);
                (!self.in_reservoir_range(&wj, vth2)).then_some((wj, None))
            } else {
                self.reservoir
                    .by_w
                    .as_ref()
                    .map(|by_w| by_w.sample(rng))
                    .map(|m| {
                        let c = self.reservoir.entries[m].c;
                        (self.reservoir_partner(m, bath.vth, rng), Some(c))
                    })
            };
            match o {
                Some((_, Some(c))) if c > c_cap => continue,
                _ => break o,
            }
        };
        match partner {
            Some((partner, fast)) => {
                let n: [f64; D] = unit_vector(rng);
                let gn = granular_kinetics::vector::dot(&sub(&self.tr[t].v, &partner), &n);
                self.collide(
                    t,
                    partner,
                    fast.is_some(),
                    &scale(gn, &n),
                    vth2,
                    restitution,
                    rng,
                )
            }
            None => self.check_split(t, vth2),
        }
    }

    /// Tracer `t` collides with `partner` (impulse part `p` = (g·σ̂)σ̂). The
    /// collisions of a pair in which the faster particle lies above z_p are
    /// sampled from the faster particle's side (see the module docs): a
    /// tracer that meets a *slower* partner while above z_p takes its
    /// post-collisional velocity and emits a new tracer of its weight at the
    /// partner's post-collisional velocity (the slower particle's gain, by
    /// exchange symmetry); a tracer that meets a *faster* reservoir partner
    /// is removed (the slower particle's loss). Every other collision (both
    /// below z_p) moves the tracer to its post-collisional velocity. Then the
    /// band of a surviving tracer is checked (a split starts every copy from
    /// the parent's post-collisional state). Returns true (the population or
    /// the speed bound changed) unless only the tracer's velocity changed
    /// within the bound.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn collide<R: Restitution, G: Rng + ?Sized>(
        &mut self,
        t: usize,
        partner: [f64; D],
        reservoir: bool,
        p: &[f64; D],
        vth2: f64,
        restitution: &R,
        rng: &mut G,
    ) -> bool {
        self.counters.collisions += 1;
        let active = self.res_active();
        let slower = reservoir && self.tr[t].speed * self.tr[t].speed < norm2(&partner);
        let emits = active
            && !slower
            && self.tr[t].speed * self.tr[t].speed
                >= self.cfg.partner_z.unwrap_or(f64::INFINITY) * vth2;
        let mut changed = false;
        if emits {
            // v2' = v2 + ((1+r)/2) p, with the tracer's weight w; lighter
            // than an eighth of its band's target W_b it survives Russian
            // roulette with probability 8w/W_b at weight W_b/8 (unbiased;
            // most emissions land in shallower bands, where they would only
            // be merged again, and W_b/8 keeps the jumps of the total weight
            // small; the survivor is light and merged at the next control)
            let mut u = partner;
            apply_impulse_to_first(&mut u, &scale(-1.0, p), restitution);
            let s2 = norm2(&u);
            let floor = EMISSION_ROULETTE * self.cfg.levels.target[self.cfg.levels.band(s2 / vth2)];
            let w = self.tr[t].weight;
            let kept = if w >= floor {
                Some(w)
            } else {
                (rng.random::<f64>() * floor < w).then_some(floor)
            };
            if let Some(w) = kept {
                let s = s2.sqrt();
                self.push_tracer(u, s, w, 0);
                self.s_t = self.s_t.max(s);
                self.counters.emissions += 1;
                self.counters.max_population =
                    self.counters.max_population.max(self.tr.len() as u64);
                changed = true;
            }
        }
        if reservoir {
            self.counters.reservoir_collisions += 1;
        }
        if slower {
            self.counters.removals += 1;
            self.remove_tracer(t);
            return true;
        }
        apply_impulse_to_first(&mut self.tr[t].v, p, restitution);
        let s = norm2(&self.tr[t].v).sqrt();
        self.tr[t].speed = s;
        self.tr[t].res = NO_HINT;
        if s > self.s_t {
            self.s_t = s;
            changed = true;
        }
        self.check_split(t, vth2) || changed
    }

    /// Applies a rescaling of the stored units (as done to the bulk) and
    /// refreshes the bounds for the bath's new squared thermal speed.
    pub(crate) fn rescale(&mut self, r: &Rescaling<D>, vth2: f64) {
        for t in self.tr.iter_mut() {
            for (x, shift) in t.v.iter_mut().zip(r.shift) {
                *x = (*x - shift) * r.factor;
            }
            t.speed = norm2(&t.v).sqrt();
        }
        self.tighten(vth2);
    }

    /// White-noise kicks: independent Gaussian increments of standard
    /// deviation `sd` per component, minus the bath's mean kick `shift`
    /// (the frame of the bulk, whose mean kick is removed).
    pub(crate) fn kick<G: Rng + ?Sized>(
        &mut self,
        sd: f64,
        shift: [f64; D],
        vth2: f64,
        rng: &mut G,
    ) {
        for t in self.tr.iter_mut() {
            for (x, m) in t.v.iter_mut().zip(shift) {
                let z: f64 = rng.sample(rand_distr::StandardNormal);
                *x += sd * z - m;
            }
            t.speed = norm2(&t.v).sqrt();
        }
        self.tighten(vth2);
    }
}
