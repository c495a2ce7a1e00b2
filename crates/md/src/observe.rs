//! Observers and the run driver: the engine computes, observers record.
//!
//! [`run`] advances a [`Simulation`] through a list of sample [`Target`]s
//! (times or collision counts) and hands a [`View`] of the state to every
//! [`Observer`] at each sample, and additionally at regular checkpoints in
//! collisions per particle (for sliding-window statistics).

use crate::container::Container;
use crate::engine::{Counters, Simulation};
use crate::error::MdError;
use granular_kinetics::vector::{norm2, Vector};
use granular_kinetics::Restitution;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Why an observer is called.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ObservationKind {
    /// A sample point of the run plan.
    Sample,
    /// A checkpoint (every `checkpoint_every` collisions per particle).
    Checkpoint,
}

/// A read-only view of the state at the current time.
#[derive(Debug, Clone)]
pub struct View<'a, const D: usize> {
    /// Sample or checkpoint.
    pub kind: ObservationKind,
    /// Simulated time.
    pub time: f64,
    /// Temperature T = m⟨|v|²⟩/d.
    pub temperature: f64,
    /// Pair collisions per particle, 2 N_coll/N.
    pub collisions_per_particle: f64,
    /// Positions at `time`.
    pub positions: &'a [Vector<D>],
    /// Velocities.
    pub velocities: &'a [Vector<D>],
    /// Cumulative pair collisions of every particle.
    pub particle_collisions: &'a [u64],
    /// Event counters.
    pub counters: Counters,
    /// The container.
    pub container: Container<D>,
    /// Particle radius a.
    pub radius: f64,
}

/// Records something from a [`View`].
pub trait Observer<const D: usize> {
    /// Called at every sample and checkpoint.
    fn observe(&mut self, view: &View<'_, D>);
}

/// A sample point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Target {
    /// Simulated time.
    Time(f64),
    /// Total number of pair collisions.
    Collisions(u64),
}

/// What [`run`] should do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunPlan {
    /// Increasing sample points; the run ends after the last one.
    pub targets: Vec<Target>,
    /// Hard cap on the total number of pair collisions.
    pub max_collisions: u64,
    /// Checkpoint spacing in collisions per particle (`None`: no checkpoints).
    pub checkpoint_every: Option<f64>,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    /// Samples taken.
    pub samples: usize,
    /// True if the collision cap ended the run before the last target.
    pub capped: bool,
    /// `Some` if inelastic collapse ended the run.
    pub collapse: Option<MdError>,
}

/// `n` sample times spaced logarithmically from `t_end·10^{-decades}` to
/// `t_end`, preceded by t = 0.
pub fn log_times(t_end: f64, n: usize, decades: f64) -> Vec<Target> {
    let mut v = vec![Target::Time(0.0)];
    for k in 0..n {
        let x = if n == 1 {
            0.0
        } else {
            -decades * (1.0 - k as f64 / (n - 1) as f64)
        };
        v.push(Target::Time(t_end * 10f64.powf(x)));
    }
    v
}

/// `n` equally spaced sample points in collisions, 0, c/n, …, c.
pub fn linear_collisions(total: u64, n: usize) -> Vec<Target> {
    (0..=n)
        .map(|k| Target::Collisions((total as f64 * k as f64 / n.max(1) as f64).round() as u64))
        .collect()
}

/// Drives `sim` through `plan`, calling the observers. Collapse ends the run
/// early and is reported in the outcome (the observers keep what they saw);
/// other errors propagate. The same as stepping a [`Runner`] to the end in one
/// step.
pub fn run<const D: usize, R: Restitution>(
    sim: &mut Simulation<D, R>,
    plan: &RunPlan,
    observers: &mut [&mut dyn Observer<D>],
) -> Result<RunOutcome, MdError> {
    let mut runner = Runner::new(plan.clone(), sim.len());
    runner.step(sim, observers, u64::MAX)?;
    Ok(runner.outcome())
}

/// A [`RunPlan`] in progress: [`run`] in steps, so that a long run can be
/// checkpointed between them. Serialisable (a checkpoint holds it together
/// with the simulation's [`crate::MdState`] and the observers).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Runner {
    plan: RunPlan,
    /// Checkpoint spacing in pair collisions.
    chk_step: Option<u64>,
    /// Pair collisions of the next checkpoint observation.
    next_chk: u64,
    /// Index of the next target.
    target: usize,
    samples: usize,
    capped: bool,
    done: bool,
    /// Set when collapse ended the run (not stored: a finished run is not
    /// checkpointed).
    #[serde(skip)]
    collapse: Option<MdError>,
}

impl Runner {
    /// A runner at the start of `plan` for `particles` particles.
    pub fn new(plan: RunPlan, particles: usize) -> Self {
        let n = particles as f64;
        let chk_step = plan
            .checkpoint_every
            .map(|c| ((c * n / 2.0).round() as u64).max(1));
        let done = plan.targets.is_empty();
        Self {
            plan,
            next_chk: chk_step.unwrap_or(u64::MAX),
            chk_step,
            target: 0,
            samples: 0,
            capped: false,
            done,
            collapse: None,
        }
    }

    /// Checks a runner read from a checkpoint against the simulation's
    /// `collisions` so far: a checkpoint spacing of at least one collision,
    /// a target index within the plan (the last one reached only when the
    /// run is done), and a next checkpoint observation ahead of the
    /// simulation by at most one spacing — the invariants [`Runner::step`]
    /// relies on to make progress (a spacing of 0, say, would observe the
    /// same point for ever). Returns what is wrong.
    pub fn check(&self, collisions: u64) -> Result<(), String> {
        let n = self.plan.targets.len();
        if self.chk_step == Some(0) {
            return Err("checkpoint spacing of 0 collisions".into());
        }
        if self.target > n || (!self.done && self.target == n) {
            return Err(format!("target {} of a plan of {n}", self.target));
        }
        if self.samples > self.target + 1 {
            return Err(format!(
                "{} samples at target {}",
                self.samples, self.target
            ));
        }
        match self.chk_step {
            Some(step) if !self.done => {
                let ahead = self.next_chk.checked_sub(collisions);
                if !ahead.is_some_and(|a| a > 0 && a <= step) {
                    return Err(format!(
                        "next checkpoint at {} collisions, spacing {step}, simulation at {collisions}",
                        self.next_chk
                    ));
                }
            }
            None if self.next_chk != u64::MAX => {
                return Err("a next checkpoint without a spacing".into());
            }
            _ => {}
        }
        Ok(())
    }

    /// The plan.
    pub fn plan(&self) -> &RunPlan {
        &self.plan
    }

    /// True when the run is complete.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Samples taken so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// How the run ended (so far).
    pub fn outcome(&self) -> RunOutcome {
        RunOutcome {
            samples: self.samples,
            capped: self.capped,
            collapse: self.collapse.clone(),
        }
    }

    /// Advances through observation points (samples and checkpoints) until
    /// at least `budget` pair collisions have been processed in this step or
    /// the run is complete; returns true when it is complete. The step ends
    /// at an observation point, so the boundaries are a deterministic
    /// function of the plan and `budget`.
    pub fn step<const D: usize, R: Restitution>(
        &mut self,
        sim: &mut Simulation<D, R>,
        observers: &mut [&mut dyn Observer<D>],
        budget: u64,
    ) -> Result<bool, MdError> {
        let stop = sim.counters().collisions.saturating_add(budget);
        while !self.done {
            self.next_point(sim, observers)?;
            if sim.counters().collisions >= stop {
                break;
            }
        }
        Ok(self.done)
    }

    /// Advances to the next observation point and notifies the observers.
    fn next_point<const D: usize, R: Restitution>(
        &mut self,
        sim: &mut Simulation<D, R>,
        observers: &mut [&mut dyn Observer<D>],
    ) -> Result<(), MdError> {
        let target = self.plan.targets[self.target];
        let cap = self.plan.max_collisions.min(self.next_chk);
        let res = match target {
            Target::Time(t) => sim.advance_until(t, cap),
            Target::Collisions(c) => sim.advance_until(f64::INFINITY, c.min(cap)),
        };
        match res {
            Err(e @ MdError::Collapse { .. }) => {
                self.collapse = Some(e);
                notify(sim, ObservationKind::Sample, observers);
                self.samples += 1;
                self.done = true;
                return Ok(());
            }
            Err(other) => return Err(other),
            Ok(()) => {}
        }
        let c = sim.counters().collisions;
        if c >= self.next_chk {
            notify(sim, ObservationKind::Checkpoint, observers);
            self.next_chk = self
                .next_chk
                .saturating_add(self.chk_step.unwrap_or(u64::MAX));
            return Ok(());
        }
        notify(sim, ObservationKind::Sample, observers);
        self.samples += 1;
        self.target += 1;
        if c >= self.plan.max_collisions {
            self.capped = self.target < self.plan.targets.len();
            self.done = true;
        } else if self.target == self.plan.targets.len() {
            self.done = true;
        }
        Ok(())
    }

    /// Advances `sim` by at most `budget` pair collisions towards the next
    /// observation point without calling any observer, so that a long
    /// stretch between two points can be cut into pieces of bounded work.
    /// Returns true when the next point is within `budget` (or the run is
    /// complete): [`Runner::step`] then goes on to it. Cutting changes
    /// nothing: the engine stops after a collision and continues from there
    /// exactly as it would have without stopping.
    pub fn advance_partway<const D: usize, R: Restitution>(
        &self,
        sim: &mut Simulation<D, R>,
        budget: u64,
    ) -> Result<bool, MdError> {
        if self.done {
            return Ok(true);
        }
        let cap = self.plan.max_collisions.min(self.next_chk);
        let (t_end, total) = match self.plan.targets[self.target] {
            Target::Time(t) => (t, cap),
            Target::Collisions(c) => (f64::INFINITY, c.min(cap)),
        };
        let limit = sim.counters().collisions.saturating_add(budget.max(1));
        if limit >= total {
            return Ok(true);
        }
        match sim.advance_until(t_end, limit) {
            // (the step that follows reports it at the point, as uncut)
            Err(MdError::Collapse { .. }) => return Ok(true),
            Err(e) => return Err(e),
            Ok(()) => {}
        }
        Ok(sim.counters().collisions < limit)
    }

    /// Fraction of the plan done (by simulated time for time targets, by
    /// collisions otherwise; the collision cap counts too).
    pub fn fraction_done<const D: usize, R: Restitution>(&self, sim: &Simulation<D, R>) -> f64 {
        if self.done {
            return 1.0;
        }
        let by_cap = sim.counters().collisions as f64 / self.plan.max_collisions as f64;
        let by_target = match self.plan.targets.last() {
            Some(Target::Time(t)) if *t > 0.0 => sim.time() / t,
            Some(Target::Collisions(c)) if *c > 0 => sim.counters().collisions as f64 / *c as f64,
            _ => 0.0,
        };
        by_cap.max(by_target).clamp(0.0, 1.0)
    }
}

/// Hands a [`View`] of the current state to every observer.
pub fn notify<const D: usize, R: Restitution>(
    sim: &Simulation<D, R>,
    kind: ObservationKind,
    observers: &mut [&mut dyn Observer<D>],
) {
    let pos: Vec<Vector<D>> = (0..sim.len()).map(|i| sim.position(i)).collect();
    let vel = sim.velocities();
    let pc = sim.particle_collisions();
    let view = View {
        kind,
        time: sim.time(),
        temperature: sim.temperature(),
        collisions_per_particle: sim.collisions_per_particle(),
        positions: &pos,
        velocities: &vel,
        particle_collisions: &pc,
        counters: *sim.counters(),
        container: sim.config().container,
        radius: sim.config().radius,
    };
    for o in observers.iter_mut() {
        o.observe(&view);
    }
}

/// One point of a [`TemperatureTrace`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TraceSample {
    /// Time t.
    pub t: f64,
    /// Temperature T(t).
    pub temperature: f64,
    /// Collisions per particle τ(t).
    pub collisions_per_particle: f64,
    /// Pair collisions so far.
    pub collisions: u64,
    /// Events so far.
    pub events: u64,
}

/// Records T(t) and the collisions per particle at every sample.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct TemperatureTrace {
    /// The samples, in time order.
    pub samples: Vec<TraceSample>,
}

impl<const D: usize> Observer<D> for TemperatureTrace {
    fn observe(&mut self, v: &View<'_, D>) {
        if v.kind == ObservationKind::Sample {
            self.samples.push(TraceSample {
                t: v.time,
                temperature: v.temperature,
                collisions_per_particle: v.collisions_per_particle,
                collisions: v.counters.collisions,
                events: v.counters.events,
            });
        }
    }
}

/// A stored velocity snapshot.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocitySnapshot<const D: usize> {
    /// Time.
    pub t: f64,
    /// Temperature at `t`.
    pub temperature: f64,
    /// Collisions per particle at `t`.
    pub collisions_per_particle: f64,
    /// The velocities.
    pub velocities: Vec<Vector<D>>,
}

impl<const D: usize> VelocitySnapshot<D> {
    /// The scaled energies z = E/T = m v²/(2T) (docs/CONVENTIONS.md), ready for
    /// the similarity crate's φ(z) accumulators.
    pub fn scaled_energies(&self) -> Vec<f64> {
        scaled_energies(&self.velocities, self.temperature)
    }
}

/// z = E/T = v²/(2T) for every velocity (m = 1).
pub fn scaled_energies<const D: usize>(v: &[Vector<D>], temperature: f64) -> Vec<f64> {
    v.iter().map(|x| 0.5 * norm2(x) / temperature).collect()
}

/// Stores the velocities at every `every`-th sample.
#[derive(Debug, Clone)]
pub struct VelocitySnapshots<const D: usize> {
    every: usize,
    seen: usize,
    /// The snapshots.
    pub snapshots: Vec<VelocitySnapshot<D>>,
}

impl<const D: usize> VelocitySnapshots<D> {
    /// Keeps every `every`-th sample (≥ 1; the first sample is kept).
    pub fn new(every: usize) -> Self {
        Self {
            every: every.max(1),
            seen: 0,
            snapshots: Vec::new(),
        }
    }
}

impl<const D: usize> Observer<D> for VelocitySnapshots<D> {
    fn observe(&mut self, v: &View<'_, D>) {
        if v.kind != ObservationKind::Sample {
            return;
        }
        if self.seen % self.every == 0 {
            self.snapshots.push(VelocitySnapshot {
                t: v.time,
                temperature: v.temperature,
                collisions_per_particle: v.collisions_per_particle,
                velocities: v.velocities.to_vec(),
            });
        }
        self.seen += 1;
    }
}

/// Per-particle collision counts over a sliding window of `window`
/// collisions per particle: keeps cumulative count vectors from samples and
/// checkpoints and differences the newest against the newest one that is at
/// least `window` older (the window is therefore ≥ `window`, by at most the
/// checkpoint spacing; use checkpoints every `window/8` or finer).
///
/// With [`CollisionWindow::with_min_spacing`] the history is thinned: an
/// observation closer than the spacing to the one before it replaces the
/// newest entry instead of being added, so memory stays bounded by
/// `window/spacing` count vectors however densely the run is sampled (the
/// window then exceeds `window` by at most the spacing).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CollisionWindow {
    window: f64,
    history: VecDeque<(f64, Vec<u64>)>,
    #[serde(default)]
    min_spacing: Option<f64>,
}

impl CollisionWindow {
    /// A window of `window` collisions per particle (the paper: 10⁵ "time steps").
    pub fn new(window: f64) -> Self {
        Self {
            window,
            history: VecDeque::new(),
            min_spacing: None,
        }
    }

    /// Keeps stored observations at least `spacing` collisions per particle
    /// apart (the newest is always kept).
    pub fn with_min_spacing(mut self, spacing: f64) -> Self {
        self.min_spacing = Some(spacing);
        self
    }

    /// The counts in the current window and its actual span in collisions per
    /// particle; `None` before two observations exist. If the run is shorter
    /// than the window, the whole run is used.
    pub fn window_counts(&self) -> Option<(Vec<u64>, f64)> {
        let (c1, last) = self.history.back()?;
        let (c0, first) = self.history.front()?;
        if self.history.len() < 2 {
            return None;
        }
        Some((
            last.iter().zip(first).map(|(a, b)| a - b).collect(),
            c1 - c0,
        ))
    }
}

impl<const D: usize> Observer<D> for CollisionWindow {
    fn observe(&mut self, v: &View<'_, D>) {
        let now = v.collisions_per_particle;
        if let Some((c, _)) = self.history.back() {
            if *c == now {
                return;
            }
        }
        if let Some(s) = self.min_spacing {
            // the newest entry is only provisional while it is too close to
            // the one before it
            let n = self.history.len();
            if n >= 2 && self.history[n - 1].0 - self.history[n - 2].0 < s {
                self.history.pop_back();
            }
        }
        self.history
            .push_back((now, v.particle_collisions.to_vec()));
        // drop the oldest while the next one is still a full window old
        while self.history.len() > 2 && self.history[1].0 <= now - self.window {
            self.history.pop_front();
        }
    }
}

/// The share of all counted collisions carried by the `top_fraction` of
/// particles with the most collisions (the paper: 5 % of the particles take
/// 96 % of the collisions). Each collision counts for both partners.
pub fn collision_concentration(counts: &[u64], top_fraction: f64) -> f64 {
    let total: u64 = counts.iter().sum();
    if total == 0 || counts.is_empty() {
        return 0.0;
    }
    let mut c = counts.to_vec();
    c.sort_unstable_by(|a, b| b.cmp(a));
    let k = ((top_fraction * counts.len() as f64).round() as usize).clamp(1, counts.len());
    c[..k].iter().sum::<u64>() as f64 / total as f64
}

/// One shell of a [`RadialProfile`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProfileBin {
    /// Inner radius of the shell.
    pub r_inner: f64,
    /// Outer radius of the shell.
    pub r_outer: f64,
    /// Mean number density of centres in the shell.
    pub density: f64,
    /// Mean packing fraction n v_p in the shell.
    pub packing_fraction: f64,
    /// Temperature m⟨|v|²⟩/d of the particles in the shell (NaN if empty).
    pub temperature: f64,
}

/// Radial density and temperature profiles in the circle/sphere: every
/// observed sample is binned in equal-width shells of the centre distance
/// from 0 to R − a; [`RadialProfile::profile`] averages the samples at times
/// ≥ `t_min`, [`RadialProfile::profile_tail`] the last fraction of them.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RadialProfile {
    bins: usize,
    /// (time, counts per shell, Σ v² per shell) of every sample.
    history: Vec<(f64, Vec<f64>, Vec<f64>)>,
    rmax: f64,
    dim: usize,
    radius: f64,
    /// Samples before this time are not averaged (None: all are).
    t_min: Option<f64>,
}

impl RadialProfile {
    /// `bins` shells (≥ 1).
    pub fn new(bins: usize) -> Self {
        Self {
            bins: bins.max(1),
            history: Vec::new(),
            rmax: 0.0,
            dim: 0,
            radius: 0.0,
            t_min: None,
        }
    }

    /// [`RadialProfile::profile`] averages only samples at times ≥ `t_min`.
    pub fn starting_at(mut self, t_min: f64) -> Self {
        self.t_min = Some(t_min);
        self
    }

    /// Number of samples recorded.
    pub fn samples(&self) -> usize {
        self.history.len()
    }

    /// True if it has `bins` shells and every sample holds them (a
    /// restored profile: its averages index every sample by shell).
    pub fn fits(&self, bins: usize) -> bool {
        self.bins == bins
            && self
                .history
                .iter()
                .all(|h| h.1.len() == bins && h.2.len() == bins)
    }

    /// The profile averaged over the samples at times ≥ `t_min` (empty if none).
    pub fn profile(&self) -> Vec<ProfileBin> {
        let from = self
            .t_min
            .map_or(0, |t| self.history.partition_point(|h| h.0 < t));
        self.average(from)
    }

    /// The profile averaged over the last `fraction` ∈ (0, 1] of the samples
    /// (at least one; empty if none was recorded).
    pub fn profile_tail(&self, fraction: f64) -> Vec<ProfileBin> {
        let n = self.history.len();
        let k = ((fraction.clamp(0.0, 1.0) * n as f64).ceil() as usize).clamp(1, n.max(1));
        self.average(n.saturating_sub(k))
    }

    fn average(&self, from: usize) -> Vec<ProfileBin> {
        let used = &self.history[from.min(self.history.len())..];
        if used.is_empty() {
            return Vec::new();
        }
        let dr = self.rmax / self.bins as f64;
        let vp = crate::container::particle_volume(self.dim, self.radius);
        (0..self.bins)
            .map(|b| {
                let count: f64 = used.iter().map(|h| h.1[b]).sum();
                let v2: f64 = used.iter().map(|h| h.2[b]).sum();
                let (r0, r1) = (b as f64 * dr, (b + 1) as f64 * dr);
                let vol = crate::container::ball_volume(self.dim, r1)
                    - crate::container::ball_volume(self.dim, r0);
                let density = count / used.len() as f64 / vol;
                ProfileBin {
                    r_inner: r0,
                    r_outer: r1,
                    density,
                    packing_fraction: density * vp,
                    temperature: v2 / (self.dim as f64 * count),
                }
            })
            .collect()
    }
}

impl<const D: usize> Observer<D> for RadialProfile {
    fn observe(&mut self, v: &View<'_, D>) {
        let Container::Sphere { radius } = v.container else {
            return;
        };
        if v.kind != ObservationKind::Sample {
            return;
        }
        self.rmax = radius - v.radius;
        self.dim = D;
        self.radius = v.radius;
        let mut count = vec![0.0; self.bins];
        let mut v2 = vec![0.0; self.bins];
        for (x, u) in v.positions.iter().zip(v.velocities) {
            let r = norm2(x).sqrt();
            let b = ((r / self.rmax * self.bins as f64) as usize).min(self.bins - 1);
            count[b] += 1.0;
            v2[b] += norm2(u);
        }
        self.history.push((v.time, count, v2));
    }
}

/// Pressure and collision-rate estimates between two counter readings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PressureEstimate {
    /// Collision frequency per particle ω = 2 ΔN_coll/(N Δt).
    pub collision_frequency: f64,
    /// Virial pressure P = n T + virial/(d V Δt) (m = 1; T the mean of the
    /// two readings). Exact for hard spheres in equilibrium (Alder &
    /// Wainwright 1960); a mechanical estimate otherwise.
    pub pressure: f64,
    /// Compressibility factor P/(n T).
    pub compressibility: f64,
    /// Wall pressure: wall impulse per unit time and wall area (0 in the box).
    pub wall_pressure: f64,
}

/// Estimates pressure and collision rate of `n` particles in `container`
/// between readings `(t0, c0, T0)` and `(t1, c1, T1)`.
pub fn pressure_estimate<const D: usize>(
    container: &Container<D>,
    n: usize,
    reading0: (f64, &Counters, f64),
    reading1: (f64, &Counters, f64),
) -> PressureEstimate {
    let (t0, c0, temp0) = reading0;
    let (t1, c1, temp1) = reading1;
    let dt = t1 - t0;
    let vol = container.volume();
    let nd = n as f64 / vol;
    let temp = 0.5 * (temp0 + temp1);
    let omega = 2.0 * (c1.collisions - c0.collisions) as f64 / (n as f64 * dt);
    let pressure = nd * temp + (c1.virial - c0.virial) / (D as f64 * vol * dt);
    let wall_pressure = match *container {
        Container::PeriodicBox { .. } => 0.0,
        Container::Sphere { radius } => {
            // surface of the sphere reachable by centres is irrelevant: the
            // force acts on the container wall of radius R.
            let area = D as f64 * crate::container::ball_volume(D, radius) / radius;
            (c1.wall_impulse - c0.wall_impulse) / (dt * area)
        }
    };
    PressureEstimate {
        collision_frequency: omega,
        pressure,
        compressibility: pressure / (nd * temp),
        wall_pressure,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::MdConfig;
    use granular_kinetics::ConstantRestitution;

    #[test]
    fn concentration() {
        // 100 particles, 5 of them with 96 % of the collisions
        let mut c = vec![1u64; 100];
        for x in c.iter_mut().take(5) {
            *x = 456;
        }
        let share = collision_concentration(&c, 0.05);
        assert!((share - 2280.0 / 2375.0).abs() < 1e-12);
        assert_eq!(collision_concentration(&[0, 0], 0.05), 0.0);
        assert!((collision_concentration(&[3, 3, 3, 3], 0.5) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn window_and_profile() {
        let n = 300;
        let c = Container::<2>::sphere_for_packing(n, 1.0, 0.2).unwrap();
        let cfg = MdConfig::new(n, 1.0, c);
        let mut sim = Simulation::new(cfg, ConstantRestitution::new(0.95).unwrap()).unwrap();
        let mut win = CollisionWindow::new(10.0);
        // thinned to ≥ 2 collisions per particle between stored counts; the
        // checkpoints (every 1.25) are then merged, the window ends the same
        let mut thin = CollisionWindow::new(10.0).with_min_spacing(2.0);
        let mut prof = RadialProfile::new(5);
        let mut snaps = VelocitySnapshots::<2>::new(2);
        let plan = RunPlan {
            targets: linear_collisions(40 * n as u64 / 2, 4),
            max_collisions: u64::MAX,
            checkpoint_every: Some(1.25),
        };
        let out = run(
            &mut sim,
            &plan,
            &mut [&mut win, &mut thin, &mut prof, &mut snaps],
        )
        .unwrap();
        assert_eq!(out.samples, 5);
        assert_eq!(snaps.snapshots.len(), 3);
        let z = snaps.snapshots[2].scaled_energies();
        let mean_z = z.iter().sum::<f64>() / n as f64;
        assert!((mean_z - 1.0).abs() < 1e-12, "⟨z⟩ = d/2 · ... = 1 in 2D");
        let (counts, span) = win.window_counts().unwrap();
        assert!((10.0..=11.5).contains(&span), "span {span}");
        let (tc, tspan) = thin.window_counts().unwrap();
        assert!(
            (10.0..=12.0 + 1e-9).contains(&tspan),
            "thinned span {tspan}"
        );
        assert!((tc.iter().sum::<u64>() as f64 / n as f64 - tspan).abs() < 1e-9);
        assert!(thin.history.len() <= 10 / 2 + 2, "{}", thin.history.len());
        assert!(thin.history.len() < win.history.len());
        let total: u64 = counts.iter().sum();
        assert!((total as f64 / n as f64 - span).abs() < 1e-9);
        let p = prof.profile();
        assert_eq!(p.len(), 5);
        let mean_n: f64 = p
            .iter()
            .map(|b| b.density * crate::container::ball_volume(2, b.r_outer))
            .sum::<f64>();
        assert!(mean_n > 0.0);
        let total_n: f64 = p
            .iter()
            .map(|b| {
                b.density
                    * (crate::container::ball_volume(2, b.r_outer)
                        - crate::container::ball_volume(2, b.r_inner))
            })
            .sum();
        assert!((total_n - n as f64).abs() < 1e-9);
    }
}
