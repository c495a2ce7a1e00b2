//! `granular tail`: the scaled HCS (or the white-noise steady state) with the
//! DSMC engine — a2, a3, A = ζ/√T, ζ/ω, φ(z) deep into the high-energy tail
//! and its fitted asymptote, compared with kinetic theory. The README's
//! `granular tail` section documents the flags and the JSON document.

use crate::checkpoint;
use crate::common::{est, num, threads, ClockArg, ModelArg, OutputArgs};
use crate::driver::{self, RunOutputs};
use crate::ranks::{self, Channel, Group, GroupPool};
use clap::{Args, ValueEnum};
use granular_kinetics::GasProperties;
use granular_studies::cooling::Model;
use granular_studies::deep::{DeepSpec, DeepTail, LevelChoice, PartnerChoice};
use granular_studies::hcs::{HcsCheckpoint, HcsDrive, HcsPart, HcsResult, HcsRun, HcsStudy};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Drive flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DriveArg {
    /// None: the scaled homogeneous cooling state.
    None,
    /// White-noise thermostat.
    WhiteNoise,
}

/// Flags of `granular tail`.
#[derive(Debug, Clone, Args)]
pub struct TailArgs {
    /// Spatial dimension (2 = disks, 3 = spheres).
    #[arg(allow_negative_numbers = true, long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(2..=3))]
    dim: u8,
    /// Restitution coefficient r in (0, 1].
    #[arg(allow_negative_numbers = true, long, default_value_t = 0.5)]
    restitution: f64,
    /// Collision model.
    #[arg(long, value_enum, default_value_t = ModelArg::HardSphere)]
    model: ModelArg,
    /// Drive: none (scaled HCS) or white-noise.
    #[arg(long, value_enum, default_value_t = DriveArg::None)]
    drive: DriveArg,
    /// White-noise strength ξ0² (default: the value giving T ≈ 1 by van Noije–Ernst).
    #[arg(allow_negative_numbers = true, long = "xi0-squared")]
    xi0_squared: Option<f64>,
    /// White-noise kick interval in mean free times, in (0, 1].
    #[arg(
        allow_negative_numbers = true,
        long = "kick-interval",
        default_value_t = 0.25
    )]
    kick_interval: f64,
    /// Particles per replica (≥ 100).
    #[arg(allow_negative_numbers = true, long, default_value_t = 20_000)]
    particles: usize,
    /// Independent replicas (their blocks are merged; results do not depend on --threads).
    #[arg(allow_negative_numbers = true, long, default_value_t = 4)]
    replicas: usize,
    /// Sampled collisions per particle per replica, after the warm-up [3000; 1000 with --deep].
    #[arg(allow_negative_numbers = true, long)]
    collisions: Option<f64>,
    /// Warm-up collisions per particle (not sampled).
    #[arg(allow_negative_numbers = true, long, default_value_t = 50.0)]
    warmup: f64,
    /// Collisions per particle between snapshots of z.
    #[arg(
        allow_negative_numbers = true,
        long = "snapshot-interval",
        default_value_t = 1.0
    )]
    snapshot_interval: f64,
    /// Batch-means blocks per replica.
    #[arg(allow_negative_numbers = true, long, default_value_t = 16)]
    blocks: usize,
    /// Histogram bin width in √z (uniform in √z; hard spheres to z = 10⁴, the Maxwell model to z = 400, then 40 bins per decade of z).
    #[arg(
        allow_negative_numbers = true,
        long = "bin-width",
        default_value_t = 0.1
    )]
    bin_width: f64,
    /// Lower end of the tail-fit window in z (default: automatic).
    #[arg(allow_negative_numbers = true, long = "z-min")]
    z_min: Option<f64>,
    /// Upper end of the tail-fit window in z (default: end of the significant bins).
    #[arg(allow_negative_numbers = true, long = "z-max")]
    z_max: Option<f64>,
    /// Packing fraction η; 0 = dilute (χ = 1). Shape quantities do not depend on it.
    #[arg(
        allow_negative_numbers = true,
        long = "packing-fraction",
        default_value_t = 0.0
    )]
    packing_fraction: f64,
    /// Number density n (ignored when --packing-fraction > 0).
    #[arg(allow_negative_numbers = true, long, default_value_t = 1.0)]
    density: f64,
    /// Particle diameter σ.
    #[arg(allow_negative_numbers = true, long, default_value_t = 1.0)]
    diameter: f64,
    /// Particle mass m.
    #[arg(allow_negative_numbers = true, long, default_value_t = 1.0)]
    mass: f64,
    /// Initial (scaled HCS: held) temperature T0.
    #[arg(allow_negative_numbers = true, long, default_value_t = 1.0)]
    temperature: f64,
    /// Random seed.
    #[arg(allow_negative_numbers = true, long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (default: all cores). Does not change the result.
    #[arg(allow_negative_numbers = true, long)]
    threads: Option<usize>,
    /// Clock of the engine.
    #[arg(long, value_enum, default_value_t = ClockArg::Mean)]
    clock: ClockArg,
    /// Plot ln φ vs √z and ln(φ/φ_M) vs z to FILE.png or FILE.svg.
    #[arg(long, value_name = "FILE")]
    plot: Option<PathBuf>,
    #[command(flatten)]
    out: OutputArgs,
    #[command(flatten)]
    deep: DeepArgs,
    /// Write a checkpoint to FILE periodically and on Ctrl-C; continue with `granular resume FILE`.
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// Seconds of wall-clock time between checkpoints (default 300 with --checkpoint).
    #[arg(
        allow_negative_numbers = true,
        long = "checkpoint-every",
        value_name = "SECONDS"
    )]
    checkpoint_every: Option<f64>,
}

/// The deep-tail sampler's flags (`--deep`): weighted tracers in the bath of
/// the bulk, split and merged on energy levels (see the README).
#[derive(Debug, Clone, Args)]
pub struct DeepArgs {
    /// Resolve φ(z) deep into the tail with the rare-event sampler (tracers split on energy levels).
    #[arg(long)]
    deep: bool,
    /// Target depth: levels are placed down to a tail mass of DEPTH/10, so φ is resolved at least to DEPTH.
    #[arg(allow_negative_numbers = true, long, value_name = "PHI_MIN")]
    depth: Option<f64>,
    /// Root tracers per replica [1000].
    #[arg(allow_negative_numbers = true, long)]
    tracers: Option<usize>,
    /// Splitting levels: auto (from pilot runs), none (plain tracers, a control) or z1,z2,… (increasing).
    #[arg(long, value_name = "auto|none|Z1,Z2,…")]
    levels: Option<String>,
    /// Target weight ratio between neighbouring levels (the population splits by about this factor per level) [4].
    #[arg(allow_negative_numbers = true, long)]
    split: Option<f64>,
    /// Partners above this z are the weighted tracers themselves (the gain from partners faster than the
    /// bath has): auto (where the bulk has 200 particles above), off, or a value.
    #[arg(
        allow_negative_numbers = true,
        long = "partner-z",
        value_name = "auto|off|Z"
    )]
    partner_z: Option<String>,
    /// Collisions per particle of each tracer pilot stage [40].
    #[arg(allow_negative_numbers = true, long = "deep-pilot")]
    deep_pilot: Option<f64>,
    /// Tracer warm-up after the pilots in collisions per particle [auto: three relaxation times of the deep tail].
    #[arg(allow_negative_numbers = true, long = "deep-warmup")]
    deep_warmup: Option<f64>,
}

impl DeepArgs {
    /// The deep spec, or None without --deep (then no deep flag may be given).
    fn spec(&self) -> anyhow::Result<Option<DeepSpec>> {
        if !self.deep {
            let given = [
                ("depth", self.depth.is_some()),
                ("tracers", self.tracers.is_some()),
                ("levels", self.levels.is_some()),
                ("split", self.split.is_some()),
                ("partner-z", self.partner_z.is_some()),
                ("deep-pilot", self.deep_pilot.is_some()),
                ("deep-warmup", self.deep_warmup.is_some()),
            ];
            if let Some((name, _)) = given.iter().find(|g| g.1) {
                return Err(crate::usage(format!("--{name} needs --deep")));
            }
            return Ok(None);
        }
        let mut d = DeepSpec::default();
        if let Some(x) = self.depth {
            d.depth = x;
        }
        if let Some(x) = self.tracers {
            d.tracers = x;
        }
        if let Some(x) = self.split {
            d.split = x;
        }
        if let Some(x) = self.deep_pilot {
            d.pilot = x;
        }
        d.warmup = self.deep_warmup;
        if let Some(l) = &self.levels {
            d.levels = match l.trim() {
                "auto" => LevelChoice::Auto,
                "none" => LevelChoice::None,
                list => LevelChoice::Given(
                    list.split(',')
                        .map(|x| {
                            x.trim().parse::<f64>().map_err(|_| {
                                crate::usage(format!(
                                    "invalid levels = {l}: must be auto, none or increasing numbers z1,z2,… separated by commas"
                                ))
                            })
                        })
                        .collect::<anyhow::Result<Vec<f64>>>()?,
                ),
            };
        }
        if let Some(p) = &self.partner_z {
            d.partner_z = match p.trim() {
                "auto" => PartnerChoice::Auto,
                "off" => PartnerChoice::Off,
                x => PartnerChoice::At(x.parse().map_err(|_| {
                    crate::usage(format!(
                        "invalid partner-z = {p}: must be auto, off or a number > 0"
                    ))
                })?),
            };
        }
        Ok(Some(d))
    }
}

/// The payload of a `tail` checkpoint.
type TailCheckpoint = ranks::RunCheckpoint<HcsCheckpoint>;

impl TailArgs {
    fn study(&self) -> anyhow::Result<HcsStudy> {
        if self.packing_fraction.is_nan() || self.packing_fraction < 0.0 {
            return Err(crate::usage(format!(
                "invalid packing-fraction = {}: must be in [0, close packing)",
                self.packing_fraction
            )));
        }
        let gas = GasProperties::from_inputs(
            self.dim as usize,
            self.density,
            self.packing_fraction,
            self.diameter,
            self.mass,
        )?;
        let drive = match self.drive {
            DriveArg::None => {
                if self.xi0_squared.is_some() {
                    return Err(crate::usage(
                        "--xi0-squared needs --drive white-noise".to_string(),
                    ));
                }
                HcsDrive::Scaled
            }
            DriveArg::WhiteNoise => HcsDrive::WhiteNoise {
                xi0_sq: self.xi0_squared,
                kick_interval: self.kick_interval,
            },
        };
        let mut study = HcsStudy::new(
            self.dim as usize,
            self.restitution,
            match self.model {
                ModelArg::HardSphere => Model::HardSphere,
                ModelArg::Maxwell => Model::Maxwell,
            },
            drive,
        )?;
        study.gas = gas;
        study.temperature = self.temperature;
        study.particles = self.particles;
        study.replicas = self.replicas;
        study.threads = threads(self.threads)?;
        study.deep = self.deep.spec()?;
        study.collisions =
            self.collisions
                .unwrap_or(if study.deep.is_some() { 1000.0 } else { 3000.0 });
        study.warmup = self.warmup;
        study.snapshot_interval = self.snapshot_interval;
        study.blocks_per_replica = self.blocks;
        study.bins = HcsStudy::tail_bins(self.bin_width, study.model)?;
        study.z_min = self.z_min;
        study.z_max = self.z_max;
        study.clock = self.clock.into();
        study.seed = self.seed;
        study.validate()?;
        Ok(study)
    }
}

/// Runs `granular tail` (in an MPI job: this rank's block of replicas).
pub fn run(args: TailArgs, g: &dyn Group) -> anyhow::Result<()> {
    // rank 0 checks every input and shares the study with the other ranks
    let setup = g.is_root().then(|| -> anyhow::Result<_> {
        let study = args.study()?;
        ranks::block_of(g, study.replicas)?;
        let outputs = RunOutputs::from_flags(
            &args.out,
            args.plot.as_deref().map(|p| ("plot", p)),
            args.checkpoint.clone(),
            args.checkpoint_every,
        )?;
        Ok((study, outputs))
    });
    let (mut study, outputs): (HcsStudy, RunOutputs) = ranks::share(g, setup, Channel::Setup)?;
    study.threads = threads(args.threads)?;
    if g.is_root() {
        driver::setup_phase(&outputs, "tail", || parameters(&study));
    }
    let block = ranks::block_of(g, study.replicas)?;
    let run = ranks::agree(
        g,
        crate::resources::check_dsmc_memory_block(
            g,
            study.particles,
            &block,
            study.replicas,
            study.gas.dim(),
        )
        .and_then(|()| Ok(HcsRun::new_block(&study, block)?)),
    )?;
    finish(run, outputs, g)
}

/// Continues a `tail` run from a checkpoint payload (read by rank 0) on
/// `threads` threads per rank (`quiet`: no progress bar); in an MPI job
/// rank 0 shares the replicas out in blocks over the ranks, whatever their
/// number when the checkpoint was written.
pub fn resume(
    path: &Path,
    body: Option<&[u8]>,
    threads: usize,
    quiet: bool,
    g: &dyn Group,
) -> anyhow::Result<()> {
    let cp = ranks::scatter_checkpoint(
        g,
        path,
        body,
        quiet,
        |run: &HcsCheckpoint| run.study.replicas,
        HcsCheckpoint::split,
    )?;
    let run = ranks::agree(g, HcsRun::resume(cp.run, threads).map_err(Into::into))?;
    finish(run, cp.outputs, g)
}

/// A tail run (in an MPI job: this rank's block) with its outputs, driven
/// by [`driver::drive`].
struct Job<'g> {
    run: HcsRun,
    outputs: RunOutputs,
    start: Instant,
    group: &'g dyn Group,
}

impl driver::Job for Job<'_> {
    const COMMAND: &'static str = "tail";
    type Plan = f64;
    fn plan(&self, work: f64) -> f64 {
        work
    }
    fn step(&mut self, work: f64) -> anyhow::Result<bool> {
        let mut pool = GroupPool {
            group: self.group,
            replicas: self.run.study().replicas,
        };
        Ok(self.run.advance_pooled(work, &mut pool)?)
    }
    fn initial_work(&self) -> f64 {
        let s = self.run.study();
        driver::first_step(s.particles * self.run.replicas().len())
    }
    fn fraction_done(&self) -> f64 {
        self.run.fraction_done()
    }
    fn at_exact_point(&self) -> bool {
        self.run.can_checkpoint()
    }
    fn save(&self, path: &Path) -> anyhow::Result<()> {
        let g = self.group;
        let local = ranks::agree(g, self.run.checkpoint().map_err(Into::into))?;
        let run = ranks::gather_join(g, local, HcsCheckpoint::join, Channel::Checkpoints)?;
        let written = run.map_or(Ok(()), |run| {
            let payload = TailCheckpoint {
                outputs: self.outputs.clone(),
                run,
            };
            checkpoint::write(path, "tail", &payload)
        });
        ranks::agree(g, written)
    }
    fn document(&self) -> anyhow::Result<Value> {
        let wall = self.start.elapsed().as_secs_f64();
        let whole =
            ranks::gather_join(self.group, self.run.part(), HcsPart::join, Channel::Results)?;
        let traffic = ranks::traffic(self.group);
        Ok(whole.map_or(Value::Null, |part| {
            let doc = match part.into_result() {
                Ok(r) => document(self.run.study(), &r, wall),
                Err(e) => early_document(&self.run, &e.to_string(), wall),
            };
            driver::with_traffic(doc, traffic)
        }))
    }
    fn group(&self) -> &dyn Group {
        self.group
    }
}

/// The document of a run interrupted before its results can be analysed
/// (in the warm-up: no snapshots yet): the parameters, how far it got, and why
/// there is nothing else.
fn early_document(run: &HcsRun, why: &str, wall: f64) -> Value {
    json!({
        "command": "tail",
        "version": env!("CARGO_PKG_VERSION"),
        "parameters": parameters(run.study()),
        "partial": true,
        "progress": {
            "fraction_done": run.fraction_done(),
            "in_warmup": run.in_warmup(),
        },
        "samples": Value::Null,
        "error": if run.in_warmup() {
            "interrupted in the warm-up: no snapshots of z yet".to_string()
        } else {
            why.to_string()
        },
        "timing": { "wall_seconds": wall },
    })
}

/// Runs to the end (checkpointing, interruptible), then rank 0 writes the
/// outputs.
fn finish(run: HcsRun, outputs: RunOutputs, g: &dyn Group) -> anyhow::Result<()> {
    let mut job = Job {
        run,
        outputs,
        start: Instant::now(),
        group: g,
    };
    let outputs = job.outputs.clone();
    driver::drive(&mut job, &outputs)?;
    let Job {
        run,
        outputs,
        start,
        ..
    } = job;
    let study = run.study().clone();
    let whole = ranks::gather_join(g, run.part(), HcsPart::join, Channel::Results)?;
    drop(run);
    let traffic = ranks::traffic(g);
    let written = whole.map_or(Ok(()), |part| {
        let result = part.into_result()?;
        let wall = start.elapsed().as_secs_f64();
        print_summary(&study, &result, wall);
        driver::print_traffic(traffic.as_ref());
        let doc = driver::with_traffic(document(&study, &result, wall), traffic);
        outputs.write_json(&doc)?;
        outputs.write_csv(&doc, || csv_table(&result))?;
        outputs.write_npz(|| granular_studies::arrays::hcs(&result))?;
        if let Some(p) = &outputs.plot {
            granular_plot::tail::write_tail(p, &study, &result)?;
        }
        Ok(())
    });
    ranks::agree(g, written)
}

fn model_name(m: Model) -> &'static str {
    match m {
        Model::HardSphere => "hard-sphere",
        Model::Maxwell => "maxwell",
    }
}

/// The `parameters` block: every input, seed included (enough to rerun).
fn parameters(s: &HcsStudy) -> Value {
    let (drive, kick) = match s.drive {
        HcsDrive::Scaled => ("none", None),
        HcsDrive::WhiteNoise { kick_interval, .. } => ("white-noise", Some(kick_interval)),
    };
    json!({
        "dim": s.gas.dim(),
        "restitution": s.restitution,
        "model": model_name(s.model),
        "drive": drive,
        "xi0_squared": num(s.xi0_sq()),
        "kick_interval": kick,
        "particles": s.particles,
        "replicas": s.replicas,
        "collisions": s.collisions,
        "warmup": s.warmup,
        "snapshot_interval": s.snapshot_interval,
        "blocks_per_replica": s.blocks_per_replica,
        "z_min": s.z_min,
        "z_max": s.z_max,
        "packing_fraction": s.gas.packing_fraction(),
        "density": s.gas.density(),
        "diameter": s.gas.diameter(),
        "mass": s.gas.mass(),
        "chi": s.gas.chi(),
        "temperature": s.temperature,
        "bins": {
            "sqrt_z_width": s.bins.sqrt_z_width(),
            "z_log": s.bins.z_log(),
            "bins_per_decade": s.bins.bins_per_decade(),
        },
        "clock": match s.clock { granular_dsmc::Clock::Mean => "mean", granular_dsmc::Clock::Poisson => "poisson" },
        "deep": s.deep.as_ref().map(|d| json!({
            "depth": d.depth,
            "tracers": d.tracers,
            "levels": match &d.levels {
                LevelChoice::Auto => json!("auto"),
                LevelChoice::None => json!("none"),
                LevelChoice::Given(z) => json!(z),
            },
            "split": d.split,
            "partner_z": match d.partner_z {
                PartnerChoice::Auto => json!("auto"),
                PartnerChoice::Off => json!("off"),
                PartnerChoice::At(z) => json!(z),
            },
            "pilot": d.pilot,
            "warmup": d.warmup,
            "max_population": d.max_population,
        })),
        "seed": s.seed,
    })
}

/// The JSON document (public interface, documented in the README).
pub fn document(s: &HcsStudy, r: &HcsResult, wall: f64) -> Value {
    let nan = granular_similarity::Estimate::new(f64::NAN, f64::NAN);
    let tail = match &r.tail {
        Some(t) => json!({
            "kind": t.kind,
            "z_min": num(t.fit.z_min),
            "z_max": num(t.fit.z_max),
            "points": t.fit.points,
            "chi2_per_dof": num(t.fit.chi2_per_dof),
            "intercept": est(t.fit.intercept),
            "slope": est(t.slope),
            "exponent": est(t.exponent),
            "slope_3_2": est(t.slope_3_2),
            "asymptote": asymptote_json(r),
        }),
        None => json!({
            "kind": Value::Null,
            "z_min": Value::Null,
            "z_max": Value::Null,
            "slope": est(nan),
            "exponent": est(nan),
            "error": r.tail_error,
            "asymptote": asymptote_json(r),
        }),
    };
    let t = &r.theory;
    json!({
        "command": "tail",
        "version": env!("CARGO_PKG_VERSION"),
        "parameters": parameters(s),
        "partial": false,
        "samples": {
            "collisions": r.samples.collisions,
            "collisions_per_particle": r.samples.collisions_per_particle,
            "snapshots": r.samples.snapshots,
            "z_values": r.samples.samples,
            "blocks": r.samples.blocks,
            "candidates": r.samples.candidates,
        },
        "a2": est(r.a2),
        "a3": est(r.a3),
        "a2_moments": est(r.a2_moments),
        "sonine_method": match r.sonine.method {
            granular_similarity::sonine::SonineMethod::Moments => json!({"kind": "moments"}),
            granular_similarity::sonine::SonineMethod::HillTail { z_cut } => json!({"kind": "hill-tail", "z_cut": num(z_cut)}),
        },
        "haff_a": est(r.haff_a),
        "haff_a_reduced": est(r.haff_a_reduced),
        "zeta_over_omega": est(r.zeta_over_omega),
        "omega_over_sqrt_t": est(r.cooling.omega_over_sqrt_t),
        "temperature": est(r.temperature),
        "zeta_t": est(r.zeta_t),
        "injection": est(r.injection),
        "tail": tail,
        "depth": match r.depth {
            Some((z, phi)) => json!({"max_rel_error": 0.1, "z": z, "phi": phi}),
            None => json!({"max_rel_error": 0.1, "z": Value::Null, "phi": Value::Null}),
        },
        "local_slope": r.local_slopes.iter().map(|l| json!({
            "z": l.z, "slope": num(l.slope.value), "stderr": num(l.slope.stderr),
        })).collect::<Vec<_>>(),
        "phi": r.phi.rows.iter().filter(|p| p.count > 0).map(|p| json!({
            "z": p.z,
            "phi": p.phi,
            "stderr": p.stderr,
            "z_lo": p.z_lo,
            "z_hi": p.z_hi,
            "count": p.count,
            "reduced": num(p.reduced),
            "maxwell": num(p.maxwell),
            "ratio_to_maxwell": num(p.ratio_to_maxwell),
            "ratio_stderr": num(p.ratio_stderr),
        })).collect::<Vec<_>>(),
        "deep": r.deep.as_ref().map(deep_json),
        "theory": {
            "a2_vne": num(t.a2_vne),
            "a2_alt": num(t.a2_alt),
            "a2": num(t.a2),
            "a3": num(t.a3),
            "haff_a": num(t.haff_a),
            "haff_a_vne": num(t.haff_a_vne),
            "zeta_over_omega": num(t.zeta_over_omega),
            "tail_slope": num(t.tail_slope),
            "tail_slope_first_order": num(t.tail_slope_first_order),
            "tail_exponent": num(t.tail_exponent),
            "temperature": num(t.temperature),
            "mu2_measured": est(t.mu2_measured),
        },
        "timing": {
            "wall_seconds": wall,
            "collisions_per_second": r.samples.collisions as f64 / wall,
            "z_values_per_second": r.samples.samples as f64 / wall,
            "histogram_cpu_seconds": r.sampling_seconds,
            "histogram_samples_per_cpu_second": r.samples.samples as f64 / r.sampling_seconds,
            // deep runs: the tracer work of the same wall-clock time (the
            // bulk's collisions above are only part of it)
            "tracer_candidates_per_second": r
                .deep
                .as_ref()
                .map(|d| num(d.tracers.counters.candidates as f64 / wall)),
        },
    })
}

/// The tail quantity with its total error (`tail.asymptote` in the JSON).
fn asymptote_json(r: &HcsResult) -> Value {
    granular_studies::json::tail_asymptote(r)
}

/// The `deep` block of the JSON document.
fn deep_json(d: &DeepTail) -> Value {
    let c = &d.tracers.counters;
    json!({
        "phi": d.phi.rows.iter().filter(|p| p.count > 0).map(|p| json!({
            "z": p.z, "phi": p.phi, "stderr": p.stderr,
            "z_lo": p.z_lo, "z_hi": p.z_hi, "count": p.count,
            "reduced": num(p.reduced),
        })).collect::<Vec<_>>(),
        "min_resolved_phi": d.depth.map(|x| x.1),
        "z_at_min_resolved_phi": d.depth.map(|x| x.0),
        "z_max_resolved": num(d.z_max_resolved),
        "tracers": {
            "roots": d.tracers.roots,
            "replicas": d.tracers.replicas,
            "mean_population": num(d.tracers.mean_population),
            "max_population": d.tracers.max_population,
            "cap": d.tracers.cap,
            "counters": c,
        },
        "levels": { "z": d.levels.z(), "targets": d.levels.targets() },
        "partner_z": d.partner_z,
        "warmup": d.warmup,
        "stationary": d.stationarity.stationary,
        "stationarity": {
            "test": d.stationarity.test.map(|t| json!({"chi2": num(t.chi2), "dof": t.dof, "p_value": num(t.p_value)})),
            "z_from": num(d.stationarity.z_from),
        },
        "overlap": d.overlap.map(|t| json!({"chi2": num(t.chi2), "dof": t.dof, "p_value": num(t.p_value)})),
        "max_replica_share": num(d.max_replica_share),
        "short_blocks": d.short_blocks,
    })
}

fn csv_table(r: &HcsResult) -> anyhow::Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "z_lo",
        "z_hi",
        "z",
        "count",
        "phi",
        "stderr",
        "reduced",
        "reduced_stderr",
        "maxwell",
        "ratio_to_maxwell",
        "ratio_stderr",
    ])?;
    for p in r.phi.rows.iter().filter(|p| p.count > 0) {
        w.serialize((
            p.z_lo,
            p.z_hi,
            p.z,
            p.count,
            p.phi,
            p.stderr,
            p.reduced,
            p.reduced_stderr,
            p.maxwell,
            p.ratio_to_maxwell,
            p.ratio_stderr,
        ))?;
    }
    Ok(String::from_utf8(w.into_inner()?)?)
}

fn pm(e: granular_similarity::Estimate) -> String {
    format!("{:.6} ± {:.6}", e.value, e.stderr)
}

/// The deviation from an exact result, in σ.
fn sig(e: granular_similarity::Estimate, x: f64) -> String {
    crate::common::sigma_dev(e, x)
}

/// The comparison with a theory value: relative for approximate theory,
/// in σ for an exact result (docs/CONVENTIONS.md § 12).
fn versus(e: granular_similarity::Estimate, x: f64, exact: bool) -> String {
    if exact {
        format!("exact {x:.5}: {}", sig(e, x))
    } else {
        format!(
            "approximate theory {x:.5}: {}",
            crate::common::rel_dev(e.value, x)
        )
    }
}

/// The local slope at the deepest bin whose slope has a relative error of
/// at most 10 % (the last bins are the noisiest; their slope says little).
fn deepest_resolved_slope(r: &HcsResult) -> Option<&granular_similarity::tail::LocalSlope> {
    r.local_slopes.iter().rev().find(|l| {
        l.slope.value.is_finite()
            && l.slope.stderr.is_finite()
            && l.slope.stderr <= 0.1 * l.slope.value.abs()
    })
}

/// The deep sampler's lines of the summary.
fn print_deep(d: &DeepTail, direct: Option<(f64, f64)>) {
    say!(
        "  deep sampler: {} roots × {} replicas, {} levels (z {:.3} … {:.3}), partner threshold {}, tracer warm-up {:.0} collisions per particle, population {:.0} on average (largest {}, cap {})",
        d.tracers.roots,
        d.tracers.replicas,
        d.levels.z().len(),
        d.levels.z().first().copied().unwrap_or(f64::NAN),
        d.levels.z().last().copied().unwrap_or(f64::NAN),
        d.partner_z.map_or("off".into(), |z| format!("z_p = {z:.3}")),
        d.warmup,
        d.tracers.mean_population,
        d.tracers.max_population,
        d.tracers.cap
    );
    if let Some((_, phi)) = direct {
        say!("    the direct estimator of the same run resolves φ to {phi:.3e}");
    }
    let test = |t: &Option<granular_similarity::tail::Chi2Test>| match t {
        Some(t) => format!("χ²/dof = {:.1}/{}, p = {:.3}", t.chi2, t.dof, t.p_value),
        None => "no bins".into(),
    };
    say!(
        "    stationary: {} (first against second half of the sampling, z ≥ {:.1}: {}); deep against direct φ where the direct is resolved to 10 %: {}; largest share of one replica in the deepest decade {:.2}",
        if d.stationarity.stationary { "yes" } else { "NO — warm up longer (--deep-warmup)" },
        d.stationarity.z_from,
        test(&d.stationarity.test),
        test(&d.overlap),
        d.max_replica_share
    );
    if d.short_blocks {
        say!(
            "    warning: the sampling is shorter than 16 relaxation times of the deep tail, so its blocks are short and its errors may be too small: raise --collisions"
        );
    }
    if d.tracers.roots < 100 {
        say!(
            "    warning: fewer than 100 root tracers per replica: the errors were measured honest from 100 on (raise --tracers)"
        );
    }
    if d.tracers.counters.capped > 0 {
        say!(
            "    {} splits skipped at the population cap (unbiased, less efficient; raise --split or lower --depth if many)",
            d.tracers.counters.capped
        );
    }
}

/// The asymptote lines: the tail quantity with its total error and what
/// was extrapolated from where, compared in σ with exact theory (the
/// Maxwell model's exponent; the hard-sphere HCS's dβ1/μ2, exact given the
/// measured μ2) and in relative terms with approximate theory (white noise).
fn print_asymptote(r: &HcsResult) {
    let Some(a) = &r.asymptote else {
        if let Some(e) = &r.asymptote_error {
            say!("  asymptote: none ({e})");
        }
        return;
    };
    let doc = asymptote_json(r);
    let name = match a.form {
        granular_similarity::tail::TailForm::PowerLaw => "a",
        granular_similarity::tail::TailForm::Stretched => "β'",
        granular_similarity::tail::TailForm::Exponential => "β",
    };
    say!("  asymptote: {}", a.describe(name));
    let th = &doc["theory"];
    if let (Some(v), Some(sig), Some(rel)) = (
        th["value"].as_f64(),
        th["sigmas"].as_f64(),
        th["relative"].as_f64(),
    ) {
        let what = match a.form {
            granular_similarity::tail::TailForm::PowerLaw => "exact",
            granular_similarity::tail::TailForm::Stretched => "approximate theory (2/3)√(2dβ1/μ2)",
            granular_similarity::tail::TailForm::Exponential => {
                "dβ1/μ2, exact given the measured μ2,"
            }
        };
        let e = th["stderr"].as_f64().unwrap_or(0.0);
        if th["exact"].as_bool() == Some(true) {
            say!(
                "    {what} {v:.4} ± {e:.4}: {sig:+.2} σ of the total error ({:+.2} %)",
                100.0 * rel
            );
        } else {
            say!("    {what} {v:.4}: {:+.2} %", 100.0 * rel);
        }
    }
    if r.tail_prefactor_exponent.value.is_finite() {
        say!(
            "    prefactor f̃ ≈ B c^κ e^(−βc): κ = −b = {:.3} ± {:.3}; leading-order theory (grazing gain, docs/TAILS.md) {:.3}",
            r.tail_prefactor_exponent.value,
            r.tail_prefactor_exponent.stderr,
            r.theory.tail_prefactor_exponent
        );
    }
}

fn print_summary(s: &HcsStudy, r: &HcsResult, wall: f64) {
    let d = s.gas.dim();
    let t = &r.theory;
    let white = matches!(s.drive, HcsDrive::WhiteNoise { .. });
    say!(
        "granular tail: d = {d}, r = {}, {}, {}, N = {} × {} replicas, {}",
        s.restitution,
        s.model.particles(d),
        if white {
            "white-noise drive"
        } else {
            "scaled HCS"
        },
        s.particles,
        s.replicas,
        crate::common::gas_summary(&s.gas),
    );
    say!(
        "  sampled {:.0} collisions per particle ({} collisions), {} snapshots, {:.3e} values of z, {} blocks",
        r.samples.collisions_per_particle,
        r.samples.collisions,
        r.samples.snapshots,
        r.samples.samples as f64,
        r.samples.blocks
    );
    // the IMM results are exact; every hard-sphere formula is approximate
    let imm = s.model == Model::Maxwell;
    say!(
        "  a2 = {}   ({}{})",
        pm(r.a2),
        versus(r.a2, t.a2, imm && !white),
        if t.a2_alt.is_finite() {
            format!("; alternative linearisation {:.5}", t.a2_alt)
        } else {
            String::new()
        }
    );
    if t.a3.is_finite() {
        say!(
            "  a3 = {}   ({})",
            pm(r.a3),
            versus(r.a3, t.a3, imm && !white)
        );
    } else {
        say!("  a3 = {}", pm(r.a3));
    }
    say!(
        "  ζ/ω = {}   ({}{})",
        pm(r.zeta_over_omega),
        versus(r.zeta_over_omega, t.zeta_over_omega, imm),
        if imm { "" } else { ", with the measured a2" }
    );
    if r.haff_a.value.is_finite() {
        say!(
            "  A = ζ/√T = {}   ({} with the measured a2; with the vNE a2 {:.6}: {}); Â = A/(nχσ^(d−1)) = {}",
            pm(r.haff_a),
            versus(r.haff_a, t.haff_a, false),
            t.haff_a_vne,
            crate::common::rel_dev(r.haff_a.value, t.haff_a_vne),
            pm(r.haff_a_reduced)
        );
    }
    if white {
        say!(
            "  T = {}   ({}); ζT = {} vs the energy balance m ξ0² = {:.6} (exact: {})",
            pm(r.temperature),
            versus(r.temperature, t.temperature, false),
            pm(r.zeta_t),
            s.gas.mass() * r.xi0_sq,
            sig(r.zeta_t, s.gas.mass() * r.xi0_sq)
        );
    }
    match &r.tail {
        Some(tf) => {
            if s.model == Model::Maxwell {
                say!(
                    "  tail: f̃ ~ c^−(d+a) over z ∈ [{:.3}, {:.3}]: a = {}   ({}), χ²/dof = {:.2}",
                    tf.fit.z_min,
                    tf.fit.z_max,
                    pm(tf.exponent),
                    versus(tf.exponent, t.tail_exponent, true),
                    tf.fit.chi2_per_dof
                );
            } else if white {
                say!(
                    "  tail: ln f̃ ≈ c0 − β√z over z ∈ [{:.3}, {:.3}]: β = {}, χ²/dof = {:.2}",
                    tf.fit.z_min,
                    tf.fit.z_max,
                    pm(tf.slope),
                    tf.fit.chi2_per_dof
                );
                say!(
                    "        ln f̃ ≈ c0 − β'c^(3/2) (same window): β' = {}   (approximate theory (2/3)√(2dβ1/μ2) {:.4} with the measured μ2: {}; {:.4} first order)",
                    pm(tf.slope_3_2),
                    t.tail_slope,
                    crate::common::rel_dev(tf.slope_3_2.value, t.tail_slope),
                    t.tail_slope_first_order
                );
            } else {
                say!(
                    "  tail: ln f̃ ≈ c0 − β√z over z ∈ [{:.3}, {:.3}]: β = {}   (approximate theory dβ1/μ2 {:.4} with the measured μ2: {}; {:.4} first order), χ²/dof = {:.2}",
                    tf.fit.z_min,
                    tf.fit.z_max,
                    pm(tf.slope),
                    t.tail_slope,
                    crate::common::rel_dev(tf.slope.value, t.tail_slope),
                    t.tail_slope_first_order,
                    tf.fit.chi2_per_dof
                );
            }
        }
        None => say!(
            "  tail: no fit ({})",
            r.tail_error.as_deref().unwrap_or("?")
        ),
    }
    match deepest_resolved_slope(r) {
        Some(l) => say!(
            "  local slope −d ln f̃/d√z at z = {:.2} (the deepest bin resolved to 10 %): {}",
            l.z,
            pm(l.slope)
        ),
        None if !r.local_slopes.is_empty() => {
            say!("  local slope −d ln f̃/d√z: no bin resolved to 10 %")
        }
        None => {}
    }
    match r.depth {
        Some((z, phi)) => say!(
            "  depth{}: φ = {phi:.3e} resolved to 10 % at z = {z:.2} (largest z seen {:.2})",
            if r.deep.is_some() {
                " (deep sampler)"
            } else {
                ""
            },
            r.deep.as_ref().map_or(r.phi.z_max, |d| d.phi.z_max)
        ),
        None => say!("  depth: no bin resolved to 10 %"),
    }
    if let Some(d) = &r.deep {
        print_deep(d, r.phi.depth(0.1));
    }
    print_asymptote(r);
    say!(
        "  {:.2} s wall, {:.2e} collisions/s, {:.2e} z-values/s into the histograms ({:.2e} per CPU second of sampling){}",
        wall,
        r.samples.collisions as f64 / wall,
        r.samples.samples as f64 / wall,
        r.samples.samples as f64 / r.sampling_seconds,
        r.deep.as_ref().map_or(String::new(), |d| format!(
            ", and {:.2e} tracer candidates/s",
            d.tracers.counters.candidates as f64 / wall
        ))
    );
}
