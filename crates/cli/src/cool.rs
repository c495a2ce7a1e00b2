//! `granular cool`: a free-cooling run, its T(t) trace and Haff's law.

use crate::checkpoint;
use crate::common::{est, num, threads, ClockArg, GasArgs, InitArg, ModelArg, OutputArgs};
use crate::output::{write_atomic, write_json};
use clap::Args;
use granular_dsmc::Init;
use granular_studies::cooling::{
    CoolingCheckpoint, CoolingResult, CoolingRun, CoolingStudy, Model, Stop,
};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Flags of `granular cool`.
#[derive(Debug, Clone, Args)]
pub struct CoolArgs {
    #[command(flatten)]
    gas: GasArgs,
    /// Restitution coefficient r in (0, 1].
    #[arg(long, default_value_t = 0.9)]
    restitution: f64,
    /// Collision model.
    #[arg(long, value_enum, default_value_t = ModelArg::HardSphere)]
    model: ModelArg,
    /// Particles per replica (N ≥ 2).
    #[arg(long, default_value_t = 100_000)]
    particles: usize,
    /// Independent replicas; the error bars are their scatter. Results do not depend on --threads.
    #[arg(long, default_value_t = 4)]
    replicas: usize,
    /// Initial state.
    #[arg(long, value_enum, default_value_t = InitArg::Maxwell)]
    init: InitArg,
    /// Half edge of the initial velocity cube (--init uniform).
    #[arg(long, default_value_t = 1.0)]
    v0: f64,
    /// Initial temperature T0 (--init maxwell).
    #[arg(long, default_value_t = 1.0)]
    temperature: f64,
    /// Stop at this time (samples equally spaced in time).
    #[arg(long = "t-end", conflicts_with = "collisions")]
    t_end: Option<f64>,
    /// Stop after this many collisions per particle (samples equally spaced in τ); default 50.
    #[arg(long)]
    collisions: Option<f64>,
    /// Number of sample intervals.
    #[arg(long, default_value_t = 100)]
    samples: usize,
    /// Start of the Haff-fit window (time); default: chosen automatically and reported.
    #[arg(long = "fit-start")]
    fit_start: Option<f64>,
    /// End of the Haff-fit window (time); default: end of the run.
    #[arg(long = "fit-end")]
    fit_end: Option<f64>,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (default: all cores). Does not change the result.
    #[arg(long)]
    threads: Option<usize>,
    /// Clock of the engine.
    #[arg(long, value_enum, default_value_t = ClockArg::Mean)]
    clock: ClockArg,
    #[command(flatten)]
    out: OutputArgs,
    /// Write a checkpoint to FILE periodically and on Ctrl-C; continue with `granular resume FILE`.
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// Seconds of wall-clock time between checkpoints (default 300 with --checkpoint).
    #[arg(long = "checkpoint-every", value_name = "SECONDS")]
    checkpoint_every: Option<f64>,
}

/// Where a cooling run writes its outputs; stored in its checkpoints so that
/// `granular resume` writes the same files.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CoolOutputs {
    json: Option<PathBuf>,
    csv: Option<PathBuf>,
    quiet: bool,
    checkpoint: Option<PathBuf>,
    checkpoint_every: f64,
}

/// The payload of a `cool` checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct CoolCheckpoint {
    outputs: CoolOutputs,
    run: CoolingCheckpoint,
}

impl CoolArgs {
    fn study(&self) -> anyhow::Result<CoolingStudy> {
        let gas = self.gas.gas()?;
        let init = match self.init {
            InitArg::Maxwell => Init::Maxwell {
                temperature: self.temperature,
            },
            InitArg::Uniform => Init::Uniform { v0: self.v0 },
        };
        let stop = match (self.t_end, self.collisions) {
            (Some(t), _) => Stop::Time(t),
            (None, Some(c)) => Stop::CollisionsPerParticle(c),
            (None, None) => Stop::CollisionsPerParticle(50.0),
        };
        let study = CoolingStudy {
            gas,
            restitution: self.restitution,
            model: match self.model {
                ModelArg::HardSphere => Model::HardSphere,
                ModelArg::Maxwell => Model::Maxwell,
            },
            init,
            particles: self.particles,
            replicas: self.replicas,
            threads: threads(self.threads)?,
            stop,
            samples: self.samples,
            fit_start: self.fit_start,
            fit_end: self.fit_end,
            clock: self.clock.into(),
            seed: self.seed,
        };
        study.validate()?;
        crate::resources::check_memory(
            (self.particles as f64)
                * (self.replicas.min(study.threads) as f64)
                * 8.0
                * self.gas.dim as f64,
        )?;
        Ok(study)
    }
}

/// Runs `granular cool`.
pub fn run(args: CoolArgs) -> anyhow::Result<()> {
    let study = args.study()?;
    args.out.check()?;
    let every = checkpoint::period(args.checkpoint.as_deref(), args.checkpoint_every)?;
    if let Some(p) = &args.checkpoint {
        crate::output::check_writable("checkpoint", p)?;
    }
    let outputs = CoolOutputs {
        json: args.out.json.clone(),
        csv: args.out.csv.clone(),
        quiet: args.out.quiet,
        checkpoint: args.checkpoint.clone(),
        checkpoint_every: every,
    };
    finish(CoolingRun::new(&study)?, outputs)
}

/// Continues a `cool` run from a checkpoint payload on `threads` threads.
pub fn resume(path: &Path, body: &[u8], threads: usize) -> anyhow::Result<()> {
    let cp: CoolCheckpoint = checkpoint::decode(path, body)?;
    let mut outputs = cp.outputs;
    if outputs.checkpoint.is_none() {
        outputs.checkpoint = Some(path.to_path_buf());
    }
    finish(CoolingRun::resume(cp.run, threads)?, outputs)
}

/// A cooling run with its outputs, driven by [`checkpoint::drive`].
struct Driver {
    run: CoolingRun,
    outputs: CoolOutputs,
    start: Instant,
}

impl checkpoint::Stepper for Driver {
    fn step(&mut self) -> anyhow::Result<bool> {
        Ok(self.run.step()?)
    }
    fn fraction_done(&self) -> f64 {
        self.run.fraction_done()
    }
    fn save(&self, path: &Path) -> anyhow::Result<()> {
        let payload = CoolCheckpoint {
            outputs: self.outputs.clone(),
            run: self.run.checkpoint(),
        };
        checkpoint::write(path, "cool", &payload)
    }
    fn write_partial(&self) -> anyhow::Result<Option<String>> {
        match (&self.outputs.json, self.run.result()) {
            (Some(p), Ok(r)) => {
                let mut doc = document(self.run.study(), &r, self.start.elapsed().as_secs_f64());
                doc["partial"] = json!(true);
                write_json(p, &doc)?;
                Ok(Some(p.display().to_string()))
            }
            _ => Ok(None),
        }
    }
}

/// Runs to the end (checkpointing, interruptible), then writes the outputs.
fn finish(run: CoolingRun, outputs: CoolOutputs) -> anyhow::Result<()> {
    let how_path = outputs.checkpoint.clone();
    let how = checkpoint::Driving {
        quiet: outputs.quiet,
        label: "cool",
        checkpoint: how_path.as_deref(),
        every: outputs.checkpoint_every,
    };
    let mut d = Driver {
        run,
        outputs,
        start: Instant::now(),
    };
    checkpoint::drive(&mut d, &how)?;
    let Driver {
        run,
        outputs,
        start,
    } = d;
    let study = *run.study();
    let result = run.finish()?;
    let wall = start.elapsed().as_secs_f64();
    print_summary(&study, &result, wall);
    if let Some(p) = &outputs.json {
        write_json(p, &document(&study, &result, wall))?;
    }
    if let Some(p) = &outputs.csv {
        write_atomic(p, csv_table(&result)?.as_bytes())?;
    }
    Ok(())
}

/// The `parameters` block: every input, seed included (enough to rerun).
fn parameters(s: &CoolingStudy) -> serde_json::Value {
    let (axis, end) = match s.stop {
        Stop::Time(t) => ("t-end", t),
        Stop::CollisionsPerParticle(c) => ("collisions", c),
    };
    json!({
        "dim": s.gas.dim(),
        "restitution": s.restitution,
        "model": match s.model { Model::HardSphere => "hard-sphere", Model::Maxwell => "maxwell" },
        "particles": s.particles,
        "replicas": s.replicas,
        "packing_fraction": s.gas.packing_fraction(),
        "density": s.gas.density(),
        "diameter": s.gas.diameter(),
        "mass": s.gas.mass(),
        "chi": s.gas.chi(),
        "init": match s.init {
            Init::Maxwell { temperature } => json!({"kind": "maxwell", "temperature": temperature}),
            Init::Uniform { v0 } => json!({"kind": "uniform", "v0": v0}),
        },
        "stop": { "axis": axis, "value": end },
        "samples": s.samples,
        "fit_start": s.fit_start,
        "fit_end": s.fit_end,
        "clock": match s.clock { granular_dsmc::Clock::Mean => "mean", granular_dsmc::Clock::Poisson => "poisson" },
        "seed": s.seed,
    })
}

fn document(s: &CoolingStudy, r: &CoolingResult, wall: f64) -> serde_json::Value {
    json!({
        "command": "cool",
        "version": env!("CARGO_PKG_VERSION"),
        "parameters": parameters(s),
        "fit": {
            "haff_a": est(r.fit.a),
            "t0_temperature": est(r.fit.t0),
            "cooling_rate": est(r.fit.cooling_rate),
            "t_min": num(r.fit.t_min),
            "t_max": num(r.fit.t_max),
            "error_kind": r.fit.error_kind,
            "a2_window": est(r.fit.a2_window),
        },
        "theory": {
            "haff_a": num(r.theory.haff_a),
            "haff_a_vne": num(r.theory.haff_a_vne),
            "a2": num(r.theory.a2),
            "cooling_rate": num(r.theory.cooling_rate),
        },
        "partial": false,
        "samples": { "collisions": r.collisions, "candidates": r.candidates },
        "trace": r.trace.iter().map(|p| json!({
            "t": p.t,
            "collisions_per_particle": p.collisions_per_particle,
            "temperature": p.temperature,
            "temperature_stderr": num(p.temperature_stderr),
            "a2": p.a2,
            "a2_stderr": num(p.a2_stderr),
        })).collect::<Vec<_>>(),
        "timing": {
            "wall_seconds": wall,
            "collisions_per_second": r.collisions as f64 / wall,
        },
    })
}

fn csv_table(r: &CoolingResult) -> anyhow::Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "t",
        "collisions_per_particle",
        "temperature",
        "temperature_stderr",
        "a2",
        "a2_stderr",
    ])?;
    for p in &r.trace {
        w.serialize((
            p.t,
            p.collisions_per_particle,
            p.temperature,
            p.temperature_stderr,
            p.a2,
            p.a2_stderr,
        ))?;
    }
    Ok(String::from_utf8(w.into_inner()?)?)
}

fn print_summary(s: &CoolingStudy, r: &CoolingResult, wall: f64) {
    let d = s.gas.dim();
    println!(
        "granular cool: d = {d}, r = {}, {}, N = {} × {} replicas, {}",
        s.restitution,
        match s.model {
            Model::HardSphere => "hard spheres",
            Model::Maxwell => "Maxwell model",
        },
        s.particles,
        s.replicas,
        crate::common::gas_summary(&s.gas)
    );
    let first = r.trace.first().expect("trace");
    let last = r.trace.last().expect("trace");
    println!(
        "  T: {:.6} → {:.6e} over t = {:.4} ({:.1} collisions per particle)",
        first.temperature, last.temperature, last.t, last.collisions_per_particle
    );
    match s.model {
        Model::HardSphere => {
            println!(
                "  Haff fit over t ∈ [{:.4}, {:.4}] ({}):",
                r.fit.t_min, r.fit.t_max, r.fit.error_kind
            );
            println!(
                "    A  = {:.6} ± {:.6}   (dT/dt = −A T^{{3/2}}; units 1/(√T·time))",
                r.fit.a.value, r.fit.a.stderr
            );
            println!("    T0 = {:.6} ± {:.6}", r.fit.t0.value, r.fit.t0.stderr);
            println!(
                "    a2 (window mean) = {:.5} ± {:.5}   (van Noije–Ernst: {:.5})",
                r.fit.a2_window.value, r.fit.a2_window.stderr, r.theory.a2
            );
            let dev = (r.fit.a.value - r.theory.haff_a) / r.fit.a.stderr;
            println!(
                "  theory: A = {:.6} with measured a2 ({:+.2} σ), {:.6} with vNE a2",
                r.theory.haff_a, dev, r.theory.haff_a_vne
            );
        }
        Model::Maxwell => {
            println!(
                "  ln T fit over t ∈ [{:.4}, {:.4}] ({}): rate = {:.6} ± {:.6}",
                r.fit.t_min,
                r.fit.t_max,
                r.fit.error_kind,
                r.fit.cooling_rate.value,
                r.fit.cooling_rate.stderr
            );
            let dev =
                (r.fit.cooling_rate.value - r.theory.cooling_rate) / r.fit.cooling_rate.stderr;
            println!(
                "  exact IMM rate (1 − r²)ω/(2d) = {:.6} ({:+.2} σ); exact a2 = {:.5}, measured {:.5} ± {:.5}",
                r.theory.cooling_rate, dev, r.theory.a2, r.fit.a2_window.value, r.fit.a2_window.stderr
            );
        }
    }
    println!(
        "  {} collisions, acceptance {:.3}, {:.2} s wall, {:.2e} collisions/s",
        r.collisions,
        r.collisions as f64 / r.candidates.max(1) as f64,
        wall,
        r.collisions as f64 / wall
    );
}
