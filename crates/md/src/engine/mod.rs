//! The event-driven engine.
//!
//! Exact free flight between events; events are pair collisions, wall
//! collisions (circle/sphere) and cell crossings. Every particle carries its
//! own time (lazy update: positions are advanced only when the particle takes
//! part in an event) and exactly one predicted event in the [`EventTree`].
//! A pair event stores the partner's trajectory-change counter at prediction
//! time; it is stale, and the owner merely re-predicted, when the counter has
//! moved on (Rapaport 2004, ch. 14; Lubachevsky 1991). A full re-prediction
//! follows every change of trajectory; a cell crossing only scans the newly
//! entered layer of cells.
//!
//! Cells with hysteresis. The container is cut into nc^d cells of side w;
//! each particle is *assigned* to one cell (its logical cell index, stored
//! with the particle). It stays assigned while its centre is inside the
//! cell widened by a margin δ on every side, and its crossing event fires
//! when the centre reaches a face + δ (moving up) or face − δ (moving down):
//! it is then assigned to the neighbour in that direction, δ inside it, so
//! a particle rattling about a face no longer crosses it at every turn
//! (an immediate return needs 2δ of travel). With w − 2δ ≥ σ, particles of
//! non-neighbouring assigned cells are ≥ σ apart, so a particle only meets
//! particles of the 3^d neighbouring cells. The margin is a constant per
//! dimension (`HYSTERESIS`: δ = 0.1σ, w ≥ 1.2σ in 2D; δ = 0, w ≥ σ in 3D).
//! In the periodic box a particle leaving cell nc − 1 upwards enters cell 0
//! with its position shifted by −L (and vice versa), so stored positions
//! lie in [−δ, L + δ]; the grid ends of the sphere container are open (no
//! crossing out of the grid).
//!
//! Numerical hazards. Collision times are solved in the cancellation-free
//! form Δt = c/(−b + √(b² − v²c)) with b = r·v, c = r² − σ²; an approaching
//! pair found overlapping by rounding (c ≤ 0, b < 0) collides at once; a
//! receding pair never collides; cell crossings are computed from the logical
//! cell index, not the rounded position, with negative times clamped to zero,
//! so a particle cannot get stuck on a cell face. Simultaneous events are
//! ordered by particle index (deterministic). Collapse (an infinite number of
//! collisions in finite time) is detected from the collision rate and ends the
//! run with [`MdError::Collapse`].
//!
//! Layout, one concept per module: `config` (the validated [`MdConfig`]),
//! this module (the particle records, the [`Simulation`] and its
//! construction, renumbering and observables), `cells` (grid, slots,
//! stencils), `pairs` (the pair tests, SIMD and scalar), `predict` (free
//! flight, neighbour scans, cell crossings), `events` (event processing and
//! the drivers), `walls` (the circle/sphere wall), `invariants` (collapse
//! detection, consistency checks) and `state` (canonical, restorable state).

use crate::container::Container;
use crate::error::MdError;
use crate::init::{initial_velocities, random_positions};
use crate::queue::EventTree;
use cells::{cell_capacity, stencils, CHUNK, PRIMARY};
use granular_kinetics::error::check;
use granular_kinetics::memory::{self, HugeVec};
use granular_kinetics::vector::{norm2, Vector};
use granular_kinetics::{ParameterError, Restitution};
use predict::Scratch;
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

mod cells;
mod config;
mod events;
mod invariants;
mod pairs;
mod predict;
mod state;
mod walls;

pub use config::MdConfig;
pub use state::{CollapseRecord, MdState};

/// The partner of a prediction without an event.
const NONE: u32 = u32::MAX;
/// The partner of a predicted wall collision.
const WALL: u32 = u32::MAX - 1;

/// `last` of a particle that never collided (TC model: never within t_c).
const NEVER_COLLIDED: f64 = f64::NEG_INFINITY;

/// Cumulative event counters and collision sums.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    /// All processed events (including stale ones).
    pub events: u64,
    /// Pair collisions.
    pub collisions: u64,
    /// Wall collisions.
    pub wall_collisions: u64,
    /// Cell crossings.
    pub cell_crossings: u64,
    /// Stale (invalidated) events that were discarded.
    pub stale_events: u64,
    /// Pair collisions made elastic by the TC model.
    pub tc_elastic: u64,
    /// Collisional virial Σ σ |Δp| over pair collisions (m = 1), for the
    /// pressure P = (N T + virial/(d Δt))/V (Alder & Wainwright 1960).
    pub virial: f64,
    /// Σ |Δp_n| over wall collisions: the wall pressure is its rate per unit wall area.
    pub wall_impulse: f64,
    /// Kinetic energy lost in pair collisions, Σ (m/4)(1 − r²)(g·σ̂)².
    pub energy_loss: f64,
    /// Net kinetic energy given to the particles by the thermal wall.
    pub wall_energy: f64,
}

/// One cache line per particle (the pair scan reads one line per partner).
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Particle<const D: usize> {
    pos: Vector<D>,
    vel: Vector<D>,
    time: f64,
    /// Number of trajectory changes (pair and wall collisions): event validity.
    changes: u64,
}

/// The bookkeeping of one particle that every event touches, in one cache
/// line (the predicted events, the cell, the collision counter and time):
/// an event costs one miss here instead of one per array.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Hot<const D: usize> {
    ev: Predicted,
    /// Logical cell coordinates.
    cell: [u32; D],
    /// Pair collisions of the particle.
    ncoll: u64,
    /// Time of its last pair collision (`NEVER_COLLIDED` if none; TC model).
    last: f64,
}

const _: () = assert!(std::mem::size_of::<Hot<3>>() == 64 && std::mem::size_of::<Hot<2>>() == 64);

#[derive(Debug, Clone, Copy)]
struct Predicted {
    /// Time of the predicted pair or wall collision.
    t: f64,
    /// Partner, `WALL`, or `NONE`.
    partner: u32,
    /// Partner's `changes` at prediction time.
    partner_changes: u64,
    /// Time of the next cell crossing.
    cross_t: f64,
    /// Cell crossing direction: 2·dim + (1 if upwards).
    cross_dir: u32,
}

/// `v[k] ← v[order[k]]`.
fn permute<T: Copy>(v: &mut HugeVec<T>, order: &[u32]) {
    let new = memory::collect(order.len(), order.iter().map(|&o| v[o as usize]));
    *v = new;
}

/// A hint to load the cache line of `x` (no effect on results).
#[inline(always)]
fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is only a hint; it never faults and reads nothing
    // observable (the address comes from a valid reference anyway).
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(x as *const T as *const i8);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// An event-driven MD system of `N` smooth inelastic hard disks (D = 2) or
/// spheres (D = 3) of mass 1 with restitution model `R`.
///
/// ```
/// use granular_md::{Container, MdConfig, Simulation};
/// use granular_kinetics::ConstantRestitution;
/// let cfg = MdConfig::<2>::new(500, 0.5, Container::box_for_packing(500, 0.5, 0.2)?);
/// let mut sim = Simulation::new(cfg, ConstantRestitution::new(1.0)?)?;
/// let e0 = sim.kinetic_energy();
/// sim.advance_collisions(10_000)?;
/// assert!((sim.kinetic_energy() / e0 - 1.0).abs() < 1e-12);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct Simulation<const D: usize, R: Restitution> {
    cfg: MdConfig<D>,
    restitution: R,
    rng: Xoshiro256PlusPlus,
    sigma: f64,
    sigma2: f64,
    /// Box side (periodic) or 0.
    side: f64,
    /// Radius reachable by centres, R − a (sphere) or 0.
    wall_r: f64,
    periodic: bool,
    now: f64,
    /// Particle data in internal (cell-sorted) order.
    p: HugeVec<Particle<D>>,
    /// External id of internal particle i.
    id: HugeVec<u32>,
    /// Internal index of external particle id.
    slot: Vec<u32>,
    /// Per-particle bookkeeping ([`Hot`]), internal order.
    hot: HugeVec<Hot<D>>,
    // cells
    nc: usize,
    /// Cell side.
    w: f64,
    origin: f64,
    /// Slots per cell: an upper bound on the particles one cell can hold
    /// ([`cell_capacity`]).
    cap: usize,
    /// Number of particles in each cell.
    count: HugeVec<u8>,
    /// The first `PRIMARY` particles of cell `l` are
    /// `slots[l PRIMARY .. l PRIMARY + min(count[l], PRIMARY)]` (contiguous,
    /// so a scan gathers them with one fixed-size copy; `CHUNK` slots of
    /// padding at the end).
    slots: HugeVec<u32>,
    /// The particles beyond `PRIMARY` of cell `l`:
    /// `spill[l spill_cap ..]`, `spill_cap = cap − PRIMARY` (empty if
    /// `cap ≤ PRIMARY`, as in 2D).
    spill: HugeVec<u32>,
    /// `cap − PRIMARY` (or 0).
    spill_cap: usize,
    /// Scratch buffers of the neighbour scans (no allocation per event; two,
    /// so that both partners of a collision are gathered before testing).
    scratch: [Scratch; 2],
    /// Linear offsets of the neighbour stencils (`stencils`).
    stencils: Vec<Vec<isize>>,
    // events
    tree: EventTree,
    counters: Counters,
    // collapse detection
    window: u64,
    next_check: u64,
    win_t0: f64,
    win_coll0: u64,
    collapse: Option<MdError>,
    /// Hysteresis margin δ (`grid`): a particle assigned to cell c stays
    /// there while its centre is within c widened by δ on every side.
    hyst: f64,
}

impl<const D: usize, R: Restitution> Simulation<D, R> {
    /// Builds the system with a random initial state from `cfg.seed`
    /// (positions: [`random_positions`]; velocities: `cfg.velocities`, zero
    /// total momentum in the periodic box).
    pub fn new(cfg: MdConfig<D>, restitution: R) -> Result<Self, MdError> {
        cfg.validate()?;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(cfg.seed);
        let pos = random_positions(cfg.particles, cfg.radius, &cfg.container, &mut rng)?;
        let vel = initial_velocities::<D, _>(
            cfg.particles,
            cfg.velocities,
            cfg.container.is_periodic(),
            &mut rng,
        );
        Self::build(cfg, restitution, pos, vel, rng)
    }

    /// Builds the system from given positions and velocities (at time 0).
    /// Positions must be non-overlapping and inside the container (checked).
    pub fn from_positions_velocities(
        cfg: MdConfig<D>,
        restitution: R,
        pos: Vec<Vector<D>>,
        vel: Vec<Vector<D>>,
    ) -> Result<Self, MdError> {
        cfg.validate()?;
        if pos.len() != cfg.particles || vel.len() != cfg.particles {
            return Err(ParameterError::Inconsistent(format!(
                "{} positions and {} velocities for {} particles",
                pos.len(),
                vel.len(),
                cfg.particles
            ))
            .into());
        }
        let rng = Xoshiro256PlusPlus::seed_from_u64(cfg.seed);
        let sim = Self::build(cfg, restitution, pos, vel, rng)?;
        sim.check_invariants()?;
        Ok(sim)
    }

    /// A new system at time 0 (positions wrapped into the periodic box).
    fn build(
        cfg: MdConfig<D>,
        restitution: R,
        mut pos: Vec<Vector<D>>,
        vel: Vec<Vector<D>>,
        rng: Xoshiro256PlusPlus,
    ) -> Result<Self, MdError> {
        if let Container::PeriodicBox { side } = cfg.container {
            for x in pos.iter_mut() {
                for xk in x.iter_mut() {
                    *xk = xk.rem_euclid(side);
                }
            }
        }
        let mut sim = Self::assemble(cfg, restitution, pos, vel, rng)?;
        sim.resort(true);
        Ok(sim)
    }

    /// The system with the given particles at time 0, cells from the
    /// positions, before the first [`Simulation::resort`] (no events yet).
    fn assemble(
        cfg: MdConfig<D>,
        restitution: R,
        pos: Vec<Vector<D>>,
        vel: Vec<Vector<D>>,
        rng: Xoshiro256PlusPlus,
    ) -> Result<Self, MdError> {
        let n = cfg.particles;
        let sigma = 2.0 * cfg.radius;
        let (side, wall_r) = match cfg.container {
            Container::PeriodicBox { side } => (side, 0.0),
            Container::Sphere { radius } => (0.0, radius - cfg.radius),
        };
        let periodic = cfg.container.is_periodic();
        let config::CellGrid {
            nc,
            w,
            hyst,
            cells: ncells,
            origin,
        } = cfg.cell_grid()?;
        // (the bound for the widened cell, which holds the assigned centres;
        // w + 2δ < 2σ: at most 4^3 = 64 slots, counted in a u8)
        let cap = cell_capacity(D, (w + 2.0 * hyst) / sigma);
        assert!(cap <= u8::MAX as usize, "cell capacity {cap}");
        let window = 10 * n.max(1000) as u64;
        let mut sim = Self {
            cfg,
            restitution,
            rng,
            sigma,
            sigma2: sigma * sigma,
            side,
            wall_r,
            periodic,
            now: 0.0,
            p: memory::collect(
                n,
                pos.iter().zip(&vel).map(|(x, v)| Particle {
                    pos: *x,
                    vel: *v,
                    time: 0.0,
                    changes: 0,
                }),
            ),
            id: memory::collect(n, 0..n as u32),
            slot: (0..n as u32).collect(),
            hot: memory::filled(
                n,
                Hot {
                    ev: Predicted {
                        t: f64::INFINITY,
                        partner: NONE,
                        partner_changes: 0,
                        cross_t: f64::INFINITY,
                        cross_dir: 0,
                    },
                    cell: [0; D],
                    ncoll: 0,
                    last: NEVER_COLLIDED,
                },
            ),
            nc,
            w,
            origin,
            cap,
            count: memory::filled(ncells, 0),
            slots: memory::filled(ncells * PRIMARY + CHUNK, NONE),
            spill: memory::filled(ncells * cap.saturating_sub(PRIMARY) + CHUNK, NONE),
            spill_cap: cap.saturating_sub(PRIMARY),
            scratch: [Scratch::new(cap), Scratch::new(cap)],
            stencils: stencils::<D>(nc),
            tree: EventTree::new(n),
            counters: Counters::default(),
            window,
            next_check: window,
            win_t0: 0.0,
            win_coll0: 0,
            collapse: None,
            hyst,
        };
        for i in 0..n {
            let mut c = [0u32; D];
            for k in 0..D {
                let ck = ((sim.p[i].pos[k] - origin) / w).floor();
                c[k] = (ck.max(0.0) as usize).min(nc - 1) as u32;
            }
            sim.hot[i].cell = c;
            if !sim.insert(i) {
                return Err(sim.overlap_in_cell(i));
            }
        }
        Ok(sim)
    }

    /// Renumbers the particles internally in cell order (lexicographic in
    /// the cell coordinates), so that the neighbour scans read nearby memory,
    /// then rebuilds the cell lists and the event tree; stored events are
    /// remapped (`predict_all`: predicted afresh, at construction). External ids are unchanged. Deterministic.
    fn resort(&mut self, predict_all: bool) {
        let n = self.p.len();
        let mut order: Vec<u32> = (0..n as u32).collect();
        let keys: Vec<usize> = (0..n).map(|i| self.lin(&self.hot[i].cell)).collect();
        order.sort_by_key(|&i| (keys[i as usize], i));
        let mut new_of = vec![0u32; n];
        for (new, &old) in order.iter().enumerate() {
            new_of[old as usize] = new as u32;
        }
        permute(&mut self.p, &order);
        permute(&mut self.hot, &order);
        permute(&mut self.id, &order);
        for (i, &e) in self.id.iter().enumerate() {
            self.slot[e as usize] = i as u32;
        }
        for e in self.hot.iter_mut().map(|h| &mut h.ev) {
            if e.partner != NONE && e.partner != WALL {
                e.partner = new_of[e.partner as usize];
            }
        }
        self.count.iter_mut().for_each(|c| *c = 0);
        for i in 0..n {
            let ok = self.insert(i);
            assert!(ok, "cell capacity exceeded: overlapping particles");
        }
        self.tree = EventTree::new(n);
        for i in 0..n {
            if predict_all {
                self.predict(i);
            } else {
                let e = self.hot[i].ev;
                self.tree.update(i, e.t.min(e.cross_t));
            }
        }
    }

    /// Current time.
    pub fn time(&self) -> f64 {
        self.now
    }

    /// The configuration.
    pub fn config(&self) -> &MdConfig<D> {
        &self.cfg
    }

    /// The restitution model.
    pub fn restitution(&self) -> &R {
        &self.restitution
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.p.len()
    }

    /// True if there are no particles (never: N ≥ 1 is validated).
    pub fn is_empty(&self) -> bool {
        self.p.is_empty()
    }

    /// Diameter σ.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// Event counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Pair collisions per particle, 2 N_coll/N.
    pub fn collisions_per_particle(&self) -> f64 {
        2.0 * self.counters.collisions as f64 / self.p.len() as f64
    }

    /// Cumulative number of pair collisions of every particle (by id).
    pub fn particle_collisions(&self) -> Vec<u64> {
        self.slot
            .iter()
            .map(|&s| self.hot[s as usize].ncoll)
            .collect()
    }

    /// The collapse error, if collapse was detected.
    pub fn collapse(&self) -> Option<&MdError> {
        self.collapse.as_ref()
    }

    /// Velocity of particle `i` (current: velocities change only at events).
    pub fn velocity(&self, i: usize) -> Vector<D> {
        self.p[self.slot[i] as usize].vel
    }

    /// All velocities (by id).
    pub fn velocities(&self) -> Vec<Vector<D>> {
        self.slot.iter().map(|&s| self.p[s as usize].vel).collect()
    }

    /// Position of particle `i` at the current time (periodic box: in
    /// [0, L)^d up to one cell width of lag near the faces).
    pub fn position(&self, i: usize) -> Vector<D> {
        let p = &self.p[self.slot[i] as usize];
        let dt = self.now - p.time;
        let mut x = p.pos;
        for k in 0..D {
            x[k] += p.vel[k] * dt;
            if self.periodic {
                x[k] = x[k].rem_euclid(self.side);
            }
        }
        x
    }

    /// All positions at the current time.
    pub fn positions(&self) -> Vec<Vector<D>> {
        (0..self.p.len()).map(|i| self.position(i)).collect()
    }

    /// Total kinetic energy Σ m v²/2 (m = 1).
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.p.iter().map(|p| norm2(&p.vel)).sum::<f64>()
    }

    /// Granular temperature T = m⟨|v|²⟩/d (docs/CONVENTIONS.md; m = 1).
    pub fn temperature(&self) -> f64 {
        2.0 * self.kinetic_energy() / (D * self.p.len()) as f64
    }

    /// Total momentum Σ m v.
    pub fn momentum(&self) -> Vector<D> {
        let mut s = [0.0; D];
        for p in self.p.iter() {
            for k in 0..D {
                s[k] += p.vel[k];
            }
        }
        s
    }

    /// Memory of the engine per particle, in bytes (particle data, event
    /// records, queue, cell lists).
    pub fn bytes_per_particle(&self) -> f64 {
        let n = self.p.len();
        let b = n * (std::mem::size_of::<Particle<D>>() + std::mem::size_of::<Hot<D>>() + 8)
            + self.count.len()
            + (self.slots.len() + self.spill.len()) * 4
            + self.tree.bytes();
        b as f64 / n as f64
    }

    /// Scales all velocities by `factor` > 0 and re-predicts all events.
    ///
    /// For hard spheres this is an exact symmetry of the dynamics (it only
    /// changes the unit of time; docs/CONVENTIONS.md § 14): long cooling runs
    /// use it to keep T of order one. The TC model's t_c is not rescaled.
    pub fn rescale_velocities(&mut self, factor: f64) -> Result<(), ParameterError> {
        check("factor", factor, |x| x > 0.0, "finite and > 0")?;
        for i in 0..self.p.len() {
            self.advance(i);
            for v in self.p[i].vel.iter_mut() {
                *v *= factor;
            }
            self.p[i].changes += 1;
        }
        for i in 0..self.p.len() {
            self.predict(i);
        }
        Ok(())
    }

    /// Subtracts the mean velocity ū = Σv/N from every particle, then
    /// scales by `factor` > 0 (v → factor·(v − ū)), and re-predicts all
    /// events; returns ū.
    ///
    /// Collisions conserve momentum only to rounding: the total momentum of
    /// a cooling gas is a random walk of relative size 10⁻¹⁶ that the
    /// thermal speed, decaying, overtakes after ≈ 10³² of cooling in T. A
    /// long cooling run that rescales with [`Self::rescale_velocities`]
    /// amplifies that drift with every rescaling until the whole gas
    /// streams together and hardly collides; rescaling with this method
    /// instead keeps the drift at rounding level. In a periodic box the
    /// shift is a Galilean transformation (exact); with walls it is not.
    ///
    /// With the TC model on, the unit of time changes with the velocities
    /// (v → f v makes the simulation run f times faster): the clock, the
    /// times of the particles' last collisions and t_c are all divided by
    /// f (t → t/f), so the TC model keeps its meaning in the time of the
    /// unscaled system, the rescaling stays an exact symmetry of the
    /// dynamics, and t_c keeps the resolution the clock gives it in the
    /// unscaled run (a clock left as it is grows past t_c/f by the factor
    /// 1/ε after ≈ 10⁻¹³ of cooling in T at t_c = 10⁻⁵, where the TC test
    /// `now − last < t_c` can no longer tell intervals below t_c from
    /// rounding). Without TC (t_c = 0) the clock is left as it is (the
    /// dynamics does not depend on its origin or unit).
    pub fn rescale_peculiar_velocities(
        &mut self,
        factor: f64,
    ) -> Result<Vector<D>, ParameterError> {
        check("factor", factor, |x| x > 0.0, "finite and > 0")?;
        let n = self.p.len().max(1) as f64;
        let mean = self.momentum().map(|m| m / n);
        for i in 0..self.p.len() {
            self.advance(i);
            for (v, u) in self.p[i].vel.iter_mut().zip(&mean) {
                *v = factor * (*v - u);
            }
            self.p[i].changes += 1;
        }
        if self.cfg.tc > 0.0 {
            // every particle was advanced to `now` above
            self.cfg.tc /= factor;
            self.now /= factor;
            self.win_t0 /= factor;
            for p in self.p.iter_mut() {
                p.time = self.now;
            }
            for h in self.hot.iter_mut() {
                h.last /= factor;
            }
        }
        for i in 0..self.p.len() {
            self.predict(i);
        }
        Ok(mean)
    }
}
