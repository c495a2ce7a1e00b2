//! An MD cooling run in progress ([`MdRun`]): the engine, the observation
//! plan and the observers (the T(t) trace, the sliding collision window,
//! the radial profile, the readings of the pressure), and its
//! synchronisation points — every [`SYNC_COLLISIONS_PER_PARTICLE`] the
//! engine is synchronised ([`granular_md::Simulation::state`]) at the next
//! observation point, checkpointed or not (synchronising changes the
//! rounding of later event times, so it is part of what determines the
//! result), and the run at the last one is what a checkpoint holds
//! ([`MdCheckpoint`]), so that an interrupt writes it at once.

use super::probe::FlowProbe;
use super::MdSpec;
use crate::exec::checkpoint::FormatVersion;
use crate::exec::ExecError;
use crate::StudyError;
use granular_kinetics::ConstantRestitution;
use granular_md::observe::{
    self, CollisionWindow, Observer, RadialProfile, RunOutcome, Runner, TemperatureTrace, View,
};
use granular_md::{Counters, MdConfig, MdError, MdState, Simulation};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::Path;
use std::time::Instant;

/// Pair collisions per particle between synchronisation points (the
/// possible exact checkpoints of an MD run). One costs about one
/// prediction per particle and renumbers the particles in cell order; side
/// by side at N = 5000 and 20000 the difference from an unsynchronised run
/// was within the timing noise (−19 % … +23 %, no systematic sign).
pub const SYNC_COLLISIONS_PER_PARTICLE: f64 = 50.0;

/// Engine bytes per particle assumed by the memory check, including the
/// canonical state kept from the last synchronisation point.
pub const BYTES_PER_PARTICLE: f64 = 500.0;

/// What [`advance`] did.
#[derive(Debug)]
pub enum Advance<const D: usize> {
    /// Stopped between two observation points (no observer called).
    Partway,
    /// Reached an observation point; `synced`: the state exported at a
    /// synchronisation point.
    Point {
        /// True when the run is complete.
        done: bool,
        /// The canonical state if the run synchronised here.
        synced: Option<Box<MdState<D>>>,
    },
}

/// Advances a run by about `budget` pair collisions: part of the way to the
/// next observation point, or to it (notifying the observers), synchronising
/// the engine there if [`SYNC_COLLISIONS_PER_PARTICLE`] have passed since
/// `synced_collisions` (then updated). How a run is cut into calls never
/// changes its result.
pub fn advance<const D: usize>(
    runner: &mut Runner,
    synced_collisions: &mut u64,
    sim: &mut Simulation<D, ConstantRestitution>,
    observers: &mut [&mut dyn Observer<D>],
    budget: u64,
) -> Result<Advance<D>, MdError> {
    if !runner.advance_partway(sim, budget.max(1))? {
        return Ok(Advance::Partway);
    }
    let done = runner.step(sim, observers, 1)?;
    let n = sim.len() as f64;
    let sync = ((SYNC_COLLISIONS_PER_PARTICLE * n / 2.0) as u64).max(1);
    let synced = if !done && sim.counters().collisions >= synced_collisions.saturating_add(sync) {
        *synced_collisions = sim.counters().collisions;
        Some(Box::new(sim.state()))
    } else {
        None
    };
    Ok(Advance::Point { done, synced })
}

/// Records (t, T, counters) at every sample, for the pressure estimate.
#[derive(Debug, Default, Clone, Serialize, Deserialize)]
pub struct Readings(pub Vec<(f64, f64, Counters)>);

impl<const D: usize> Observer<D> for Readings {
    fn observe(&mut self, v: &View<'_, D>) {
        if v.kind == observe::ObservationKind::Sample {
            self.0.push((v.time, v.temperature, v.counters));
        }
    }
}

/// The run at a synchronisation point: what a checkpoint holds besides the
/// inputs.
#[derive(Clone, Serialize, Deserialize)]
pub struct Synced<const D: usize> {
    sim: MdState<D>,
    runner: Runner,
    trace: TemperatureTrace,
    window: CollisionWindow,
    profile: RadialProfile,
    readings: Readings,
    wall_seconds: f64,
    /// The box's snapshots (absent in checkpoints written before them).
    #[serde(default)]
    probe: FlowProbe,
}

/// The payload of an `md` checkpoint: the inputs, the front end's data and
/// the (canonical, synchronised) run with every observer.
#[derive(Serialize, Deserialize)]
pub struct MdCheckpoint<const D: usize> {
    /// The dimension (read first, to pick `D`).
    pub dim: usize,
    /// The inputs.
    pub spec: MdSpec,
    /// The front end's data (the command's output files; `null` from
    /// Python).
    #[serde(default)]
    pub outputs: Value,
    #[serde(flatten)]
    at: Synced<D>,
}

/// The payload of a format-1 `md` checkpoint: the command's flags (the
/// inputs and the outputs) and the checkpoint period.
#[derive(Deserialize)]
struct LegacyCheckpoint<const D: usize> {
    args: Value,
    every: f64,
    #[serde(flatten)]
    at: Synced<D>,
}

/// The dimension of an `md` checkpoint's payload.
pub fn payload_dim(path: &Path, body: &[u8]) -> Result<usize, ExecError> {
    #[derive(Deserialize)]
    struct Dim {
        dim: usize,
    }
    let Dim { dim } = crate::exec::checkpoint::decode(path, body)?;
    Ok(dim)
}

impl<const D: usize> MdCheckpoint<D> {
    /// Decodes the payload of an `md` checkpoint read from `path`. A
    /// format-1 payload held the command's flags: its inputs become the
    /// spec, and its outputs are the flags with the checkpoint period
    /// (`{"flags": …, "every": …}`), for the command to find its files in.
    pub fn decode(path: &Path, format: FormatVersion, body: &[u8]) -> Result<Self, ExecError> {
        use crate::exec::checkpoint::decode;
        match format {
            FormatVersion::V2 => decode(path, body),
            FormatVersion::V1 => {
                let old: LegacyCheckpoint<D> = decode(path, body)?;
                let mut inputs = old.args.clone();
                if let Some(o) = inputs.as_object_mut() {
                    // the outputs were flags too; the words were capitalised
                    for k in ["out", "plot", "snapshot", "checkpoint", "checkpoint_every"] {
                        o.remove(k);
                    }
                    for k in ["container", "wall", "init"] {
                        if let Some(Value::String(w)) = o.get_mut(k) {
                            *w = w.to_lowercase();
                        }
                    }
                }
                let spec: MdSpec = serde_json::from_value(inputs).map_err(|e| {
                    ExecError::Refused(format!(
                        "checkpoint {} refused: payload does not decode ({e})",
                        path.display()
                    ))
                })?;
                Ok(Self {
                    dim: D,
                    spec,
                    outputs: serde_json::json!({ "flags": old.args, "every": old.every }),
                    at: old.at,
                })
            }
        }
    }
}

/// An MD cooling run of dimension `D` in progress (see the module docs).
pub struct MdRun<const D: usize> {
    spec: MdSpec,
    cfg: MdConfig<D>,
    sim: Simulation<D, ConstantRestitution>,
    runner: Runner,
    trace: TemperatureTrace,
    window: CollisionWindow,
    profile: RadialProfile,
    readings: Readings,
    probe: FlowProbe,
    /// The run at the last synchronisation point (or its start): the
    /// checkpoint an interrupt writes at once, whatever the time since then.
    synced: Box<Synced<D>>,
    /// Pair collisions at the last synchronisation point.
    synced_collisions: u64,
    /// Wall-clock seconds of earlier segments (before a resume).
    wall_before: f64,
    start: Instant,
}

impl<const D: usize> MdRun<D> {
    /// Starts a run of `spec` (nothing simulated yet; `D` must be its
    /// dimension).
    pub fn new(spec: &MdSpec) -> Result<Self, StudyError> {
        let start = Instant::now();
        let cfg = spec.config::<D>()?;
        let restitution = spec.restitution_model()?;
        let mut sim = Simulation::new(cfg, restitution)?;
        let runner = Runner::new(spec.plan(), spec.particles);
        // the start of the run is its first synchronisation point: a new
        // system is canonical already (synchronising it changes nothing),
        // and an interrupt before the next one writes it at once
        let synced = Synced {
            sim: sim.state(),
            runner: runner.clone(),
            trace: TemperatureTrace::default(),
            // dense samples must not multiply the stored count vectors
            window: CollisionWindow::new(spec.snapshot_window)
                .with_min_spacing(spec.snapshot_window / 16.0),
            profile: RadialProfile::new(spec.profile_bins),
            readings: Readings::default(),
            wall_seconds: 0.0,
            probe: FlowProbe::new(spec, &cfg, spec.fit_transient),
        };
        Ok(Self {
            runner,
            trace: synced.trace.clone(),
            window: synced.window.clone(),
            profile: synced.profile.clone(),
            readings: Readings::default(),
            probe: synced.probe.clone(),
            spec: spec.clone(),
            cfg,
            sim,
            synced: Box::new(synced),
            synced_collisions: 0,
            wall_before: 0.0,
            start,
        })
    }

    /// Restores a run from its checkpoint read from `path` (an
    /// inconsistent engine state is refused, naming the file).
    pub fn resume(path: &Path, cp: MdCheckpoint<D>) -> Result<Self, ExecError> {
        let restitution = cp.spec.restitution_model().map_err(StudyError::from)?;
        let at = cp.at;
        let refused = |why: String| {
            ExecError::Refused(format!(
                "checkpoint {} refused: inconsistent MD state ({why})",
                path.display()
            ))
        };
        // the state must be the spec's run: its configuration and plan
        // (what the steps and the document read from the spec); compared
        // before the engine is assembled (its cells follow from the
        // configuration: a container edited in one of the two asked for
        // gigabytes first)
        let cfg = cp.spec.config::<D>()?;
        if cfg != at.sim.config {
            return Err(refused("the engine configuration is not the spec's".into()));
        }
        let sim = Simulation::from_state_record(at.sim.clone(), restitution)
            .map_err(|e| refused(e.to_string()))?;
        if cfg != *sim.config() {
            return Err(refused("the engine configuration is not the spec's".into()));
        }
        if *at.runner.plan() != cp.spec.plan() {
            return Err(refused("the run plan is not the spec's".into()));
        }
        at.runner
            .check(sim.counters().collisions)
            .map_err(|e| refused(format!("run plan: {e}")))?;
        if !at.profile.fits(cp.spec.profile_bins) {
            return Err(refused(format!(
                "the radial profile (profile.bins, profile.history) is not of the spec's {} shells",
                cp.spec.profile_bins
            )));
        }
        // the setup from the spec; a checkpoint written before the probe
        // existed: snapshots from here on
        let probe = FlowProbe::restored(
            &at.probe,
            &cp.spec,
            sim.config(),
            sim.collisions_per_particle(),
        );
        Ok(Self {
            probe,
            cfg: *sim.config(),
            synced_collisions: sim.counters().collisions,
            sim,
            runner: at.runner.clone(),
            trace: at.trace.clone(),
            window: at.window.clone(),
            profile: at.profile.clone(),
            readings: Readings(at.readings.0.clone()),
            wall_before: at.wall_seconds,
            synced: Box::new(at),
            spec: cp.spec,
            start: Instant::now(),
        })
    }

    /// Advances by about `work` collisions per particle ([`advance`]), and
    /// keeps the run at a synchronisation point; true when it is complete.
    pub fn advance(&mut self, work: f64) -> Result<bool, StudyError> {
        let n = self.spec.particles as f64;
        let budget = ((work * n / 2.0) as u64).max(1);
        let point = advance(
            &mut self.runner,
            &mut self.synced_collisions,
            &mut self.sim,
            &mut [
                &mut self.trace,
                &mut self.window,
                &mut self.profile,
                &mut self.readings,
                &mut self.probe,
            ],
            budget,
        )?;
        let Advance::Point { done, synced } = point else {
            return Ok(false);
        };
        if let Some(state) = synced {
            // the canonical state every `SYNC_COLLISIONS_PER_PARTICLE`,
            // checkpointed or not: a resumed run continues bit-identically
            *self.synced = Synced {
                sim: *state,
                runner: self.runner.clone(),
                trace: self.trace.clone(),
                window: self.window.clone(),
                profile: self.profile.clone(),
                readings: Readings(self.readings.0.clone()),
                wall_seconds: self.wall_seconds(),
                probe: self.probe.clone(),
            };
        }
        Ok(done)
    }

    /// The checkpoint of the run at its last synchronisation point, with
    /// the front end's `outputs`.
    pub fn checkpoint(&self, outputs: &Value) -> MdCheckpoint<D> {
        MdCheckpoint {
            dim: D,
            spec: self.spec.clone(),
            outputs: outputs.clone(),
            at: (*self.synced).clone(),
        }
    }

    /// Pair collisions at the last synchronisation point (which identifies
    /// it).
    pub fn synced_collisions(&self) -> u64 {
        self.synced_collisions
    }

    /// Wall-clock seconds of the run so far (over all its segments).
    pub fn wall_seconds(&self) -> f64 {
        self.wall_before + self.start.elapsed().as_secs_f64()
    }

    /// The inputs.
    pub fn spec(&self) -> &MdSpec {
        &self.spec
    }

    /// The engine configuration.
    pub fn config(&self) -> &MdConfig<D> {
        &self.cfg
    }

    /// The engine.
    pub fn sim(&self) -> &Simulation<D, ConstantRestitution> {
        &self.sim
    }

    /// T(t) at the samples.
    pub fn trace(&self) -> &TemperatureTrace {
        &self.trace
    }

    /// The radial profile (circle).
    pub fn profile(&self) -> &RadialProfile {
        &self.profile
    }

    /// The box's snapshots for the measured causes of the cooling rate.
    pub fn probe(&self) -> &FlowProbe {
        &self.probe
    }

    /// (t, T, counters) at every sample.
    pub fn readings(&self) -> &Readings {
        &self.readings
    }

    /// The collision concentration in the current window and the
    /// per-particle counts of the window.
    pub fn concentration(&self) -> ((f64, f64), Option<Vec<u64>>) {
        match self.window.window_counts() {
            Some((c, span)) => (
                (
                    observe::collision_concentration(&c, self.spec.top_fraction),
                    span,
                ),
                Some(c),
            ),
            None => ((f64::NAN, 0.0), None),
        }
    }

    /// Fraction of the plan done.
    pub fn fraction_done(&self) -> f64 {
        self.runner.fraction_done(&self.sim)
    }

    /// How the run ended (so far): samples, cap, collapse.
    pub fn outcome(&self) -> RunOutcome {
        self.runner.outcome()
    }
}
