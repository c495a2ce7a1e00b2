//! `granular md`: event-driven MD of inelastic hard disks/spheres (the
//! paper's experiments), and `granular bench md`.

use crate::checkpoint;
use crate::common::{num, OutputArgs};
use crate::driver::{self, RunOutputs};
use crate::md_fit;
use crate::output::{check_writable, write_json};
use crate::usage;
use clap::{Args, ValueEnum};
use granular_kinetics::{theory, ConstantRestitution, GasProperties};
use granular_md::observe::{
    self, collision_concentration, pressure_estimate, CollisionWindow, Observer, RadialProfile,
    RunOutcome, RunPlan, Runner, TemperatureTrace, View,
};
use granular_md::{Container, Counters, MdConfig, MdError, MdState, Simulation, Wall};
use granular_studies::md_haff::MdHaffOptions;
use granular_studies::md_run;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Container flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
pub enum ContainerArg {
    /// Periodic square/cube (homogeneous cooling state).
    Box,
    /// Circle (d = 2) or sphere (d = 3) with a wall (the paper).
    Circle,
}

/// Wall flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
pub enum WallArg {
    /// Specular reflection.
    Elastic,
    /// Diffuse reflection with the Maxwellian flux at --wall-temperature (the paper's wall).
    Thermal,
}

/// Initial velocities flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
pub enum MdInitArg {
    /// Uniform in [−1, 1]^d (the paper; T0 = 1/3).
    Uniform,
    /// Maxwellian at --temperature.
    Maxwell,
}

/// Flags of `granular md`. Defaults: the paper's 5000 disks of radius 1 in a
/// circle of radius 130 (η = 50/169), r = 0.999, elastic wall, uniform start.
#[derive(Debug, Clone, Args, Serialize, Deserialize)]
#[command(allow_negative_numbers = true)]
pub struct MdArgs {
    /// Spatial dimension (2 = disks, 3 = spheres).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=3))]
    dim: u8,
    /// Container.
    #[arg(long, value_enum, default_value_t = ContainerArg::Circle)]
    container: ContainerArg,
    /// Wall of the circle/sphere (ignored in the box).
    #[arg(long, value_enum, default_value_t = WallArg::Elastic)]
    wall: WallArg,
    /// Temperature of the thermal wall.
    #[arg(long = "wall-temperature", default_value_t = 1.0)]
    wall_temperature: f64,
    /// Number of particles.
    #[arg(long, default_value_t = 5000)]
    particles: usize,
    /// Packing fraction η = N (a/R)^d (circle) or N v_p/L^d (box); default 50/169.
    #[arg(long = "packing-fraction", conflicts_with = "container_radius")]
    packing_fraction: Option<f64>,
    /// Radius R of the circle/sphere (instead of --packing-fraction); default 130 for 5000 disks of radius 1.
    #[arg(long = "container-radius")]
    container_radius: Option<f64>,
    /// Particle radius a (σ = 2a).
    #[arg(long, default_value_t = 1.0)]
    radius: f64,
    /// Restitution coefficient r in (0, 1].
    #[arg(long, default_value_t = 0.999)]
    restitution: f64,
    /// TC time t_c (Luding & McNamara 1998): collisions within t_c of a previous one are elastic; 0 = off.
    #[arg(long, default_value_t = 1e-5)]
    tc: f64,
    /// Initial velocities.
    #[arg(long, value_enum, default_value_t = MdInitArg::Uniform)]
    init: MdInitArg,
    /// Initial temperature (--init maxwell).
    #[arg(long, default_value_t = 1.0 / 3.0)]
    temperature: f64,
    /// End time (samples log-spaced over three decades); default 10⁴ if --collisions is not given.
    #[arg(long = "t-end")]
    t_end: Option<f64>,
    /// Stop after this many collisions per particle (alone: samples equally spaced in collisions; with --t-end: a cap).
    #[arg(long)]
    collisions: Option<f64>,
    /// Number of samples of T(t) (plus t = 0); default 100 with --t-end, and with --collisions C alone
    /// 2 per collision per particle within [100, 2000] (the Haff fit needs ≳ 20 samples in the homogeneous window).
    #[arg(long)]
    samples: Option<usize>,
    /// Collisions per particle skipped by the Haff fit at the start (the initial transient).
    #[arg(long = "fit-transient", default_value_t = 5.0)]
    #[serde(default = "default_fit_transient")]
    fit_transient: f64,
    /// Departure threshold ε: the gas has left the homogeneous cooling state at the first sample where no
    /// single Haff law, fitted from the end of the transient, matches T to |T/T_Haff − 1| ≤ ε.
    #[arg(long = "departure-threshold", default_value_t = 0.02)]
    #[serde(default = "default_departure_threshold")]
    departure_threshold: f64,
    /// T(t) figure FILE.png or FILE.svg: the trace, the Haff fit on the homogeneous window, Enskog theory and
    /// the departure time.
    #[arg(long, value_name = "FILE")]
    #[serde(default)]
    plot: Option<PathBuf>,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Snapshot image FILE.png or FILE.svg, gray-coded by collisions in the last window.
    #[arg(long, value_name = "FILE")]
    snapshot: Option<PathBuf>,
    /// Sliding window of the per-particle collision counters, in collisions per particle.
    #[arg(long = "snapshot-window", default_value_t = 100.0)]
    snapshot_window: f64,
    /// Fraction of most-colliding particles for the collision concentration.
    #[arg(long = "top-fraction", default_value_t = 0.05)]
    top_fraction: f64,
    /// Shells of the radial density/temperature profile (circle), averaged over the second half of the samples.
    #[arg(long = "profile-bins", default_value_t = 20)]
    profile_bins: usize,
    /// Collapse threshold on the collision rate per particle in units of √(T/m)/σ.
    #[arg(long = "collapse-threshold", default_value_t = 1e6)]
    collapse_threshold: f64,
    #[command(flatten)]
    out: OutputArgs,
    /// Write a checkpoint to FILE periodically and on Ctrl-C; continue with `granular resume FILE`.
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// Seconds of wall-clock time between checkpoints (default 300 with --checkpoint).
    #[arg(long = "checkpoint-every", value_name = "SECONDS")]
    checkpoint_every: Option<f64>,
}

fn default_fit_transient() -> f64 {
    5.0
}

fn default_departure_threshold() -> f64 {
    0.02
}

/// Records (t, T, counters) at every sample, for the pressure estimate.
#[derive(Default, Clone, Serialize, Deserialize)]
struct Readings(Vec<(f64, f64, Counters)>);

impl<const D: usize> Observer<D> for Readings {
    fn observe(&mut self, v: &View<'_, D>) {
        if v.kind == observe::ObservationKind::Sample {
            self.0.push((v.time, v.temperature, v.counters));
        }
    }
}

/// Maps engine errors to CLI errors (parameter errors → exit code 2).
fn md_err(e: MdError) -> anyhow::Error {
    match e {
        MdError::Parameter(p) => anyhow::Error::new(p),
        MdError::Placement { .. } => usage(e.to_string()),
        other => anyhow::Error::new(other),
    }
}

impl MdArgs {
    /// The run's inputs for the library ([`md_run::MdSpec`], which checks
    /// them and holds the plan and the synchronisation protocol).
    fn spec(&self) -> md_run::MdSpec {
        md_run::MdSpec {
            dim: self.dim as usize,
            container: match self.container {
                ContainerArg::Box => md_run::MdContainer::Box,
                ContainerArg::Circle => md_run::MdContainer::Circle,
            },
            wall: match self.wall {
                WallArg::Elastic => md_run::MdWall::Elastic,
                WallArg::Thermal => md_run::MdWall::Thermal,
            },
            wall_temperature: self.wall_temperature,
            particles: self.particles,
            packing_fraction: self.packing_fraction,
            container_radius: self.container_radius,
            radius: self.radius,
            restitution: self.restitution,
            tc: self.tc,
            init: match self.init {
                MdInitArg::Uniform => md_run::MdInit::Uniform,
                MdInitArg::Maxwell => md_run::MdInit::Maxwell,
            },
            temperature: self.temperature,
            t_end: self.t_end,
            collisions: self.collisions,
            samples: self.samples,
            fit_transient: self.fit_transient,
            departure_threshold: self.departure_threshold,
            snapshot_window: self.snapshot_window,
            top_fraction: self.top_fraction,
            profile_bins: self.profile_bins,
            collapse_threshold: self.collapse_threshold,
            seed: self.seed,
        }
    }

    fn config<const D: usize>(&self) -> anyhow::Result<MdConfig<D>> {
        self.spec().config::<D>().map_err(|e| match e {
            granular_studies::StudyError::Md(m) => md_err(m),
            other => anyhow::Error::new(other),
        })
    }

    fn check(&self) -> anyhow::Result<()> {
        self.spec().validate()?;
        if let Some(p) = &self.plot {
            crate::plot::check_path(p)?;
        }
        Ok(())
    }

    /// The number of samples ([`md_run::MdSpec::sample_count`]).
    fn sample_count(&self) -> usize {
        self.spec().sample_count()
    }

    /// The outputs, checked up front (`every`: the checkpoint period).
    fn outputs(&self) -> anyhow::Result<RunOutputs> {
        RunOutputs::from_flags(
            &self.out,
            self.snapshot.as_deref().map(|p| ("snapshot", p)),
            self.checkpoint.clone(),
            self.checkpoint_every,
        )
    }
}

/// Runs `granular md`.
pub fn run(args: MdArgs) -> anyhow::Result<()> {
    args.check()?;
    let outputs = args.outputs()?;
    match args.dim {
        2 => MdRun::<2>::new(args, outputs)?.finish(),
        _ => MdRun::<3>::new(args, outputs)?.finish(),
    }
}

/// Continues an `md` run from a checkpoint payload (`quiet`: no progress bar).
pub fn resume(path: &Path, body: &[u8], quiet: bool) -> anyhow::Result<()> {
    #[derive(Deserialize)]
    struct Dim {
        dim: usize,
    }
    let Dim { dim } = checkpoint::decode(path, body)?;
    match dim {
        2 => MdRun::<2>::resume(path, checkpoint::decode(path, body)?, quiet)?.finish(),
        3 => MdRun::<3>::resume(path, checkpoint::decode(path, body)?, quiet)?.finish(),
        d => Err(usage(format!(
            "checkpoint {} refused: dimension {d} is not 2 or 3",
            path.display()
        ))),
    }
}

/// Engine bytes per particle assumed by the memory check, including the
/// canonical state kept from the last synchronisation point.
const BYTES_PER_PARTICLE: f64 = 500.0;

/// The payload of an `md` checkpoint: the (canonical, synchronised)
/// simulation, the run's progress and every observer.
#[derive(Serialize, Deserialize)]
struct MdCheckpoint<const D: usize> {
    dim: usize,
    args: MdArgs,
    every: f64,
    #[serde(flatten)]
    at: Synced<D>,
}

/// The run at a synchronisation point: what a checkpoint holds besides the
/// arguments.
#[derive(Clone, Serialize, Deserialize)]
struct Synced<const D: usize> {
    sim: MdState<D>,
    runner: Runner,
    trace: TemperatureTrace,
    window: CollisionWindow,
    profile: RadialProfile,
    readings: Readings,
    wall_seconds: f64,
}

/// An `md` run in progress, driven by [`driver::drive`].
struct MdRun<const D: usize> {
    args: MdArgs,
    outputs: RunOutputs,
    cfg: MdConfig<D>,
    sim: Simulation<D, ConstantRestitution>,
    runner: Runner,
    trace: TemperatureTrace,
    window: CollisionWindow,
    profile: RadialProfile,
    readings: Readings,
    /// The run at the last synchronisation point (or its start): the
    /// checkpoint an interrupt writes at once, whatever the time since then.
    synced: Box<Synced<D>>,
    /// Pair collisions at the last synchronisation point.
    synced_collisions: u64,
    /// The synchronisation point last written to the checkpoint file.
    saved: std::cell::Cell<Option<u64>>,
    /// Wall-clock seconds of earlier segments (before a resume).
    wall_before: f64,
    start: Instant,
}

impl<const D: usize> MdRun<D> {
    fn new(args: MdArgs, outputs: RunOutputs) -> anyhow::Result<Self> {
        let start = Instant::now();
        let cfg = args.config::<D>()?;
        let restitution = ConstantRestitution::new(args.restitution)?;
        crate::resources::check_memory(
            args.particles as f64 * BYTES_PER_PARTICLE,
            "lower --particles",
        )?;
        driver::setup_phase(&outputs, "md", || parameters(&args, &cfg));
        let mut sim = Simulation::new(cfg, restitution).map_err(md_err)?;
        let runner = Runner::new(Self::plan(&args), args.particles);
        // the start of the run is its first synchronisation point: a new
        // system is canonical already (synchronising it changes nothing),
        // and an interrupt before the next one writes it at once
        let synced = Synced {
            sim: sim.state(),
            runner: runner.clone(),
            trace: TemperatureTrace::default(),
            // dense samples must not multiply the stored count vectors
            window: CollisionWindow::new(args.snapshot_window)
                .with_min_spacing(args.snapshot_window / 16.0),
            profile: RadialProfile::new(args.profile_bins),
            readings: Readings::default(),
            wall_seconds: 0.0,
        };
        Ok(Self {
            runner,
            trace: synced.trace.clone(),
            window: synced.window.clone(),
            profile: synced.profile.clone(),
            readings: Readings::default(),
            args,
            outputs,
            cfg,
            sim,
            synced: Box::new(synced),
            synced_collisions: 0,
            saved: std::cell::Cell::new(None),
            wall_before: 0.0,
            start,
        })
    }

    /// The observation plan of the arguments ([`md_run::MdSpec::plan`]).
    fn plan(args: &MdArgs) -> RunPlan {
        args.spec().plan()
    }

    fn resume(path: &Path, cp: MdCheckpoint<D>, quiet: bool) -> anyhow::Result<Self> {
        let mut args = cp.args;
        if args.checkpoint.is_none() {
            args.checkpoint = Some(path.to_path_buf());
        }
        args.out.quiet |= quiet;
        let outputs = RunOutputs {
            json: args.out.json.clone(),
            csv: args.out.csv.clone(),
            npz: args.out.npz.clone(),
            plot: args.snapshot.clone(),
            quiet: args.out.quiet,
            checkpoint: args.checkpoint.clone(),
            checkpoint_every: cp.every,
        };
        let restitution = ConstantRestitution::new(args.restitution)?;
        let at = cp.at;
        let sim = Simulation::from_state_record(at.sim.clone(), restitution).map_err(|e| {
            usage(format!(
                "checkpoint {} refused: inconsistent MD state ({e})",
                path.display()
            ))
        })?;
        Ok(Self {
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
            saved: std::cell::Cell::new(None),
            args,
            outputs,
            start: Instant::now(),
        })
    }

    fn wall_seconds(&self) -> f64 {
        self.wall_before + self.start.elapsed().as_secs_f64()
    }

    /// Runs to the end (checkpointing, interruptible), then writes the outputs.
    fn finish(mut self) -> anyhow::Result<()> {
        let outputs = self.outputs.clone();
        driver::drive(&mut self, &outputs)?;
        let outcome = self.runner.outcome();
        let doc = self.report(&outcome);
        let (_, window_counts) = self.concentration();
        if let Some(p) = &outputs.plot {
            let weights: Vec<f64> = match &window_counts {
                Some(c) => c.iter().map(|&x| x as f64).collect(),
                None => vec![0.0; self.args.particles],
            };
            self.write_snapshot(p, &weights, &doc)?;
        }
        if let Some(p) = &self.args.plot {
            let inp = self.fit_inputs();
            let title = format!(
                "md: d = {D}, N = {}, r = {}, η = {:.4}: T(t)",
                self.args.particles,
                self.args.restitution,
                self.cfg
                    .container
                    .packing_fraction(self.args.particles, self.cfg.radius)
            );
            let fig = md_fit::figure(&inp, &md_fit::analyse(&inp), &title);
            crate::figures::write_figure(p, &fig)?;
        }
        print_summary(&doc);
        outputs.write_json(&doc)?;
        outputs.write_csv(&doc, || csv_trace(&self.trace))?;
        outputs.write_npz(|| {
            let mut a = granular_studies::arrays::md_trace(&self.trace);
            a.extend_prefixed(
                "",
                granular_studies::arrays::md_state(
                    &self.sim.positions(),
                    &self.sim.velocities(),
                    self.sim.particle_collisions(),
                    window_counts,
                ),
            );
            a
        })?;
        if let Some(e) = &outcome.collapse {
            eprintln!("warning: {e}");
        }
        Ok(())
    }

    /// The snapshot figure: particles gray-coded by their collisions in the
    /// last window, with the scale, t, N, r and the window in the title.
    fn write_snapshot(&self, path: &Path, weights: &[f64], doc: &Value) -> anyhow::Result<()> {
        let span = doc["collision_concentration"]["window_collisions_per_particle"]
            .as_f64()
            .unwrap_or(0.0);
        let title = format!(
            "t = {:.4e}, N = {}, r = {}, {}, {}; gray: collisions in the last {:.1} collisions per particle",
            self.sim.time(),
            self.args.particles,
            self.args.restitution,
            crate::common::particles_name(D, false),
            container_words(&self.cfg),
            span
        );
        let scale =
            format!("collisions of each particle in the last {span:.1} collisions per particle");
        crate::figures::write_snapshot(
            path,
            &crate::figures::Snapshot {
                positions: &self.sim.positions(),
                weights,
                container: self.cfg.container,
                radius: self.cfg.radius,
                title: &title,
                scale_label: &scale,
            },
        )
    }
    /// The collision concentration in the current window and the counts.
    fn concentration(&self) -> ((f64, f64), Option<Vec<u64>>) {
        match self.window.window_counts() {
            Some((c, span)) => (
                (collision_concentration(&c, self.args.top_fraction), span),
                Some(c),
            ),
            None => ((f64::NAN, 0.0), None),
        }
    }

    /// The inputs of the Haff analysis.
    fn fit_inputs(&self) -> md_fit::FitInputs<'_> {
        let (args, cfg) = (&self.args, &self.cfg);
        let gas = GasProperties::enskog(
            D,
            cfg.container.packing_fraction(args.particles, cfg.radius),
            2.0 * cfg.radius,
            1.0,
        )
        .ok();
        let a2 = theory::a2_hcs_vne(D, args.restitution);
        md_fit::FitInputs {
            trace: &self.trace,
            wall: cfg.wall,
            dim: D,
            restitution: args.restitution,
            options: MdHaffOptions {
                transient: args.fit_transient,
                threshold: args.departure_threshold,
                ..Default::default()
            },
            enskog_a: gas.map(|g| theory::haff_a(&g, args.restitution, a2)),
            gas,
            box_side: match cfg.container {
                granular_md::Container::PeriodicBox { side } => Some(side),
                _ => None,
            },
        }
    }

    /// The JSON document of the run so far.
    fn report(&self, outcome: &RunOutcome) -> Value {
        let (args, cfg, sim, n) = (&self.args, &self.cfg, &self.sim, self.args.particles);
        // Haff fit on the homogeneous window only (md_fit), compared with
        // kinetic theory there; the late regime is labelled as such.
        let inp = self.fit_inputs();
        let fit = md_fit::analyse(&inp);
        let ((share, window_span), _) = self.concentration();
        let pressure = pressure_second_half(&self.readings, &cfg.container, n);
        let collapse = outcome.collapse.as_ref().map(|e| e.to_string());
        let wall_seconds = self.wall_seconds();
        json!({
            "command": "md",
            "version": env!("CARGO_PKG_VERSION"),
            "parameters": parameters(args, cfg),
            "collisions": sim.counters().collisions,
            "events": sim.counters().events,
            "time": sim.time(),
            "collisions_per_particle": sim.collisions_per_particle(),
            "temperature": sim.temperature(),
            "counters": sim.counters(),
            "trace": self.trace.samples.iter().map(|s| json!({
                "t": s.t,
                "temperature": s.temperature,
                "collisions_per_particle": s.collisions_per_particle,
            })).collect::<Vec<_>>(),
            "fit": md_fit::fit_json(&inp, &fit),
            "collision_concentration": {
                "top_fraction": args.top_fraction,
                "share": num(share),
                "window_collisions_per_particle": window_span,
            },
            "collapse": {
                "detected": collapse.is_some(),
                "message": collapse,
                "time": outcome.collapse.as_ref().map(|_| sim.time()),
            },
            "radial_profile": self.profile.profile_tail(0.5).iter().map(|b| json!({
                "r_inner": b.r_inner, "r_outer": b.r_outer,
                "density": num(b.density), "packing_fraction": num(b.packing_fraction),
                "temperature": num(b.temperature),
            })).collect::<Vec<_>>(),
            "pressure": pressure,
            "capped": outcome.capped,
            "partial": false,
            "bytes_per_particle": sim.bytes_per_particle(),
            "timing": {
                "wall_seconds": wall_seconds,
                "collisions_per_second": sim.counters().collisions as f64 / wall_seconds,
            },
        })
    }
}

impl<const D: usize> driver::Job for MdRun<D> {
    const COMMAND: &'static str = "md";
    type Plan = f64;
    fn plan(&self, work: f64) -> f64 {
        work
    }
    fn step(&mut self, work: f64) -> anyhow::Result<bool> {
        let n = self.args.particles as f64;
        let budget = ((work * n / 2.0) as u64).max(1);
        let point = md_run::advance(
            &mut self.runner,
            &mut self.synced_collisions,
            &mut self.sim,
            &mut [
                &mut self.trace,
                &mut self.window,
                &mut self.profile,
                &mut self.readings,
            ],
            budget,
        )
        .map_err(md_err)?;
        let md_run::Advance::Point { done, synced } = point else {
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
            };
        }
        Ok(done)
    }
    fn initial_work(&self) -> f64 {
        driver::first_step(self.args.particles)
    }
    fn fraction_done(&self) -> f64 {
        self.runner.fraction_done(&self.sim)
    }
    fn save(&self, path: &Path) -> anyhow::Result<()> {
        if self.saved.get() == Some(self.synced_collisions)
            && self.args.checkpoint.as_deref() == Some(path)
        {
            return Ok(()); // this synchronisation point is in the file already
        }
        let payload = MdCheckpoint {
            dim: D,
            args: self.args.clone(),
            every: self.outputs.checkpoint_every,
            at: (*self.synced).clone(),
        };
        checkpoint::write(path, "md", &payload)?;
        if self.args.checkpoint.as_deref() == Some(path) {
            self.saved.set(Some(self.synced_collisions));
        }
        Ok(())
    }
    fn document(&self) -> anyhow::Result<Value> {
        Ok(self.report(&self.runner.outcome()))
    }
}

/// "circle (elastic wall)", "periodic box" …: the container in words.
fn container_words<const D: usize>(cfg: &MdConfig<D>) -> String {
    let shape = if D == 2 { "circle" } else { "sphere" };
    match (cfg.container, cfg.wall) {
        (Container::PeriodicBox { side }, _) => format!("periodic box of side {side:.4}"),
        (Container::Sphere { radius }, Wall::Elastic) => {
            format!("{shape} of radius {radius} (elastic wall)")
        }
        (Container::Sphere { radius }, Wall::Thermal { temperature }) => {
            format!("{shape} of radius {radius} (thermal wall, T_w = {temperature})")
        }
    }
}

fn pressure_second_half<const D: usize>(r: &Readings, c: &Container<D>, n: usize) -> Value {
    if r.0.len() < 3 {
        return Value::Null;
    }
    let (t0, temp0, c0) = r.0[r.0.len() / 2];
    let (t1, temp1, c1) = *r.0.last().unwrap();
    if t1 <= t0 {
        return Value::Null;
    }
    let p = pressure_estimate(c, n, (t0, &c0, temp0), (t1, &c1, temp1));
    json!({
        "t_from": t0, "t_to": t1,
        "collision_frequency": num(p.collision_frequency),
        "pressure": num(p.pressure),
        "compressibility": num(p.compressibility),
        "wall_pressure": num(p.wall_pressure),
    })
}

fn parameters<const D: usize>(a: &MdArgs, cfg: &MdConfig<D>) -> Value {
    let (container, size) = match cfg.container {
        Container::PeriodicBox { side } => ("box", json!({ "box_side": side })),
        Container::Sphere { radius } => ("circle", json!({ "container_radius": radius })),
    };
    json!({
        "dim": D,
        "container": container,
        "container_size": size,
        "wall": match cfg.wall { Wall::Elastic => "elastic", Wall::Thermal { .. } => "thermal" },
        "wall_temperature": match cfg.wall { Wall::Thermal { temperature } => Some(temperature), _ => None },
        "particles": cfg.particles,
        "packing_fraction": cfg.container.packing_fraction(cfg.particles, cfg.radius),
        "radius": cfg.radius,
        "mass": 1.0,
        "restitution": a.restitution,
        "tc": cfg.tc,
        "init": match a.init { MdInitArg::Uniform => "uniform", MdInitArg::Maxwell => "maxwell" },
        "temperature": match a.init { MdInitArg::Maxwell => Some(a.temperature), _ => None },
        "t_end": a.t_end,
        "collisions": a.collisions,
        "samples": a.sample_count(),
        "fit_transient": a.fit_transient,
        "departure_threshold": a.departure_threshold,
        "seed": a.seed,
        "snapshot_window": a.snapshot_window,
        "top_fraction": a.top_fraction,
        "profile_bins": a.profile_bins,
        "collapse_threshold": cfg.collapse_threshold,
    })
}

fn csv_trace(t: &TemperatureTrace) -> anyhow::Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "t",
        "temperature",
        "collisions_per_particle",
        "collisions",
        "events",
    ])?;
    for s in &t.samples {
        w.write_record([
            s.t.to_string(),
            s.temperature.to_string(),
            s.collisions_per_particle.to_string(),
            s.collisions.to_string(),
            s.events.to_string(),
        ])?;
    }
    Ok(String::from_utf8(w.into_inner()?)?)
}

fn print_summary(doc: &Value) {
    let p = &doc["parameters"];
    let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let text = |v: &Value| v.as_str().unwrap_or("?").to_string();
    let dim = p["dim"].as_u64().unwrap_or(2) as usize;
    let container = match (text(&p["container"]).as_str(), dim) {
        ("box", _) => "periodic box".to_string(),
        (_, 2) => format!("circle ({} wall)", text(&p["wall"])),
        _ => format!("sphere ({} wall)", text(&p["wall"])),
    };
    say!(
        "granular md: d = {dim}, N = {} {}, {container}, η = {:.4}, r = {}, t_c = {}",
        p["particles"],
        crate::common::particles_name(dim, false),
        f(&p["packing_fraction"]),
        f(&p["restitution"]),
        f(&p["tc"])
    );
    say!(
        "  t = {:.4e}, T = {:.4e}, {} collisions ({:.1} per particle), {} events, {:.3e} collisions/s",
        f(&doc["time"]),
        f(&doc["temperature"]),
        doc["collisions"],
        f(&doc["collisions_per_particle"]),
        doc["events"],
        f(&doc["timing"]["collisions_per_second"]),
    );
    for line in md_fit::summary(doc) {
        say!("{line}");
    }
    let c = &doc["collision_concentration"];
    say!(
        "  the top {:.1} % of the particles carry {:.1} % of the collisions (window {:.1} collisions per particle)",
        100.0 * f(&c["top_fraction"]),
        100.0 * f(&c["share"]),
        c["window_collisions_per_particle"].as_f64().unwrap_or(0.0)
    );
    if doc["collapse"]["detected"].as_bool() == Some(true) {
        say!("  collapse detected: {}", text(&doc["collapse"]["message"]));
    }
}

/// Flags of `granular bench md`.
#[derive(Debug, Clone, Args)]
pub struct BenchMdArgs {
    /// Spatial dimension.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(2..=3))]
    dim: u8,
    /// Particle numbers, comma separated; default 32000 (3D) or 5000,20000 (2D).
    #[arg(long, value_delimiter = ',')]
    particles: Option<Vec<usize>>,
    /// Packing fraction; default 0.3 (3D) or 50/169 (2D).
    #[arg(long = "packing-fraction")]
    packing_fraction: Option<f64>,
    /// Restitution coefficient (r < 1: TC on with t_c = 10⁻⁶, T rescaled to 1 after the warm-up).
    #[arg(long, default_value_t = 1.0)]
    restitution: f64,
    /// Timed pair collisions per segment (after a warm-up of 5 collisions per particle).
    #[arg(long = "collisions", default_value_t = 2_000_000)]
    collisions: u64,
    /// Timed segments per system: the table reports their median (robust
    /// against other jobs on the machine) and range.
    #[arg(long, default_value_t = 3)]
    repeat: usize,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write the results as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

/// Runs `granular bench md`.
pub fn bench(a: BenchMdArgs) -> anyhow::Result<()> {
    if let Some(p) = &a.json {
        check_writable("json", p)?;
    }
    if a.collisions == 0 {
        return Err(usage("invalid --collisions 0: must be >= 1"));
    }
    if !(1..=1000).contains(&a.repeat) {
        return Err(usage(format!(
            "invalid --repeat {}: must be in [1, 1000]",
            a.repeat
        )));
    }
    let particles = a.particles.clone().unwrap_or_else(|| {
        if a.dim == 3 {
            vec![32000]
        } else {
            vec![5000, 20000]
        }
    });
    let eta = a
        .packing_fraction
        .unwrap_or(if a.dim == 3 { 0.3 } else { 50.0 / 169.0 });
    say!(
        "granular bench md: d = {}, {}, η = {eta:.4}, r = {}, periodic box, one core, {} × {} timed collisions",
        a.dim,
        crate::common::particles_name(a.dim as usize, false),
        a.restitution,
        a.repeat,
        a.collisions
    );
    say!(
        "{:>9} {:>14} {:>14} {:>10} {:>16} {:>23} {:>8}",
        "N",
        "coll/s",
        "events/s",
        "ns/coll",
        "coll/CPU-s",
        "segments: min – max",
        "B/part"
    );
    let mut results = Vec::new();
    for &n in &particles {
        crate::resources::check_memory(n as f64 * 400.0, "lower --particles")?;
        let r = match a.dim {
            2 => granular_md::bench::throughput::<2>(
                n,
                eta,
                a.restitution,
                5.0,
                a.collisions,
                a.repeat,
                a.seed,
            ),
            _ => granular_md::bench::throughput::<3>(
                n,
                eta,
                a.restitution,
                5.0,
                a.collisions,
                a.repeat,
                a.seed,
            ),
        }
        .map_err(md_err)?;
        let lo = r
            .segment_rates
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let hi = r.segment_rates.iter().copied().fold(0.0, f64::max);
        say!(
            "{:>9} {:>14.4e} {:>14.4e} {:>10.1} {:>16.4e} {:>23} {:>8.1}",
            n,
            r.collisions_per_second,
            r.events_per_second,
            1e9 / r.median_rate,
            r.median_rate,
            format!("{lo:.4e} – {hi:.4e}"),
            r.bytes_per_particle
        );
        results.push(serde_json::to_value(r)?);
    }
    if let Some(p) = &a.json {
        let mut doc = results.first().cloned().unwrap_or(json!({}));
        doc["command"] = json!("bench md");
        doc["version"] = json!(env!("CARGO_PKG_VERSION"));
        doc["results"] = Value::Array(results);
        write_json(p, &doc)?;
    }
    Ok(())
}
