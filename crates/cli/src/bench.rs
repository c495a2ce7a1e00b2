//! `granular bench`: throughput benchmarks, measured side by side in one run.

use crate::common::ModelArg;
use crate::output::write_json;
use clap::{Args, Subcommand};
use granular_dsmc::{run_replicas, Axis, Clock, Config, Drive, Init, Kernel, Simulation};
use granular_kinetics::{theory, GasProperties};
use granular_md::bench::thread_cpu_seconds;
use serde_json::{json, Value};
use std::path::PathBuf;
use std::time::Instant;

/// The benchmark targets.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// DSMC collision throughput (scaled HCS, one replica per thread).
    #[command(allow_negative_numbers = true)]
    Dsmc(BenchDsmcArgs),
    /// Event-driven MD collision throughput (periodic box, one core).
    #[command(allow_negative_numbers = true)]
    Md(crate::md::BenchMdArgs),
    /// The engines beside the reference codes (SPARTA, Skoge–Donev,
    /// Smallenburg's EDMD), alternated in one run: ratios over rounds.
    Compare(crate::compare::CompareArgs),
}

/// Flags of `granular bench dsmc`.
#[derive(Debug, Clone, Args)]
pub struct BenchDsmcArgs {
    /// Spatial dimension.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(2..=3))]
    dim: u8,
    /// Particle numbers, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "10000,100000,1000000")]
    particles: Vec<usize>,
    /// Thread counts, comma separated (each thread runs its own replica); default: 1 and all cores.
    #[arg(long, value_delimiter = ',')]
    threads: Option<Vec<usize>>,
    /// Collision model.
    #[arg(long, value_enum, default_value_t = ModelArg::HardSphere)]
    model: ModelArg,
    /// Restitution coefficient.
    #[arg(long, default_value_t = 0.9)]
    restitution: f64,
    /// Timed collisions per replica (after a warm-up of one collision per particle).
    #[arg(long = "collisions-total", default_value_t = 20_000_000)]
    collisions_total: u64,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write the results as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

/// Runs a benchmark.
pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Dsmc(a) => bench_dsmc(a),
        BenchCommand::Md(a) => crate::md::bench(a),
        BenchCommand::Compare(a) => crate::compare::run_compare(a),
    }
}

fn bench_dsmc(a: BenchDsmcArgs) -> anyhow::Result<()> {
    if let Some(p) = &a.json {
        crate::output::check_writable("json", p)?;
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = a.threads.clone().unwrap_or_else(|| {
        let mut t = vec![1];
        if cores > 1 {
            t.push(cores);
        }
        t
    });
    if threads.contains(&0) {
        return Err(crate::usage("invalid threads = 0: must be >= 1"));
    }
    if a.collisions_total == 0 {
        return Err(crate::usage("invalid collisions-total = 0: must be >= 1"));
    }
    let mut results = Vec::new();
    say!(
        "granular bench dsmc: d = {}, {}, r = {}, scaled HCS, {} timed collisions per replica",
        a.dim,
        crate::common::particles_name(a.dim as usize, a.model == ModelArg::Maxwell),
        a.restitution,
        a.collisions_total
    );
    say!(
        "{:>10} {:>7} {:>14} {:>14} {:>14} {:>10} {:>8} {:>6} {:>10}",
        "N",
        "threads",
        "coll/s",
        "coll/s/core",
        "cand/s",
        "ns/coll",
        "B/part",
        "accept",
        "violations"
    );
    for &n in &a.particles {
        crate::resources::check_memory(
            n as f64 * (8.0 * a.dim as f64 + 1.0) * *threads.iter().max().unwrap_or(&1) as f64,
            "lower --particles or --threads (one replica per thread)",
        )?;
        for &t in &threads {
            let r = match a.dim {
                2 => measure::<2>(&a, n, t)?,
                _ => measure::<3>(&a, n, t)?,
            };
            say!(
                "{:>10} {:>7} {:>14.4e} {:>14.4e} {:>14.4e} {:>10.1} {:>8.1} {:>6.3} {:>10}",
                n,
                t,
                r["collisions_per_second"].as_f64().unwrap_or(0.0),
                r["collisions_per_second_per_thread"]
                    .as_f64()
                    .unwrap_or(0.0),
                r["candidates_per_second"].as_f64().unwrap_or(0.0),
                r["ns_per_collision_per_thread"].as_f64().unwrap_or(0.0),
                r["bytes_per_particle"].as_f64().unwrap_or(0.0),
                r["acceptance"].as_f64().unwrap_or(0.0),
                r["majorant_violations"].as_u64().unwrap_or(0),
            );
            results.push(r);
        }
    }
    if let Some(p) = &a.json {
        let mut doc = results.first().cloned().unwrap_or(json!({}));
        doc["command"] = json!("bench dsmc");
        doc["version"] = json!(env!("CARGO_PKG_VERSION"));
        doc["results"] = Value::Array(results);
        write_json(p, &doc)?;
    }
    Ok(())
}

fn measure<const D: usize>(a: &BenchDsmcArgs, n: usize, threads: usize) -> anyhow::Result<Value> {
    let gas = GasProperties::dilute(D, 1.0, 1.0, 1.0)?;
    let kernel = match a.model {
        ModelArg::HardSphere => Kernel::HardSphere,
        ModelArg::Maxwell => Kernel::Maxwell {
            frequency: theory::omega0(&gas, 1.0),
        },
    };
    let cfg = Config::new(
        gas,
        a.restitution,
        kernel,
        Drive::Scaled,
        Init::Maxwell { temperature: 1.0 },
        n,
        Clock::Mean,
        a.seed,
    )?;
    let per_particle = 2.0 * a.collisions_total as f64 / n as f64;
    // warm-up (allocation, one collision per particle), then the timed run;
    // every replica is timed on its own thread (wall and CPU time)
    let out = run_replicas::<D, _, _>(&cfg, threads, threads, |_, mut sim: Simulation<D>| {
        sim.advance(Axis::CollisionsPerParticle, 1.0);
        let c0 = sim.clocks().collisions;
        let k0 = sim.clocks().candidates;
        let t0 = Instant::now();
        let cpu0 = thread_cpu_seconds();
        sim.advance(Axis::CollisionsPerParticle, 1.0 + per_particle);
        let dt = t0.elapsed().as_secs_f64();
        // (the kernel updates a thread's CPU time at scheduler ticks: none
        // for a run too short to see one)
        let cpu = cpu0
            .zip(thread_cpu_seconds())
            .and_then(|(a, b)| (b > a).then_some(b - a));
        Timed {
            collisions: sim.clocks().collisions - c0,
            candidates: sim.clocks().candidates - k0,
            seconds: dt,
            cpu_seconds: cpu,
            bytes_per_particle: sim.bytes_per_particle(),
            violations: sim.clocks().majorant_violations,
        }
    })?;
    let coll: u64 = out.iter().map(|o| o.collisions).sum();
    let cand: u64 = out.iter().map(|o| o.candidates).sum();
    let wall = out.iter().map(|o| o.seconds).fold(0.0, f64::max);
    let per_thread: f64 = out
        .iter()
        .map(|o| o.collisions as f64 / o.seconds)
        .sum::<f64>()
        / threads as f64;
    let cpu: Option<f64> = out.iter().map(|o| o.cpu_seconds).sum();
    Ok(json!({
        "dim": D,
        "particles": n,
        "threads": threads,
        "model": match a.model { ModelArg::HardSphere => "hard-sphere", ModelArg::Maxwell => "maxwell" },
        "collisions": coll,
        "candidates": cand,
        "seconds": wall,
        "collisions_per_second": coll as f64 / wall,
        "candidates_per_second": cand as f64 / wall,
        "collisions_per_second_per_thread": per_thread,
        "ns_per_collision_per_thread": 1e9 / per_thread,
        "acceptance": coll as f64 / cand as f64,
        "cpu_seconds": cpu,
        "collisions_per_cpu_second": cpu.map(|c| coll as f64 / c),
        "majorant_violations": out.iter().map(|o| o.violations).sum::<u64>(),
        "bytes_per_particle": out[0].bytes_per_particle,
        "raw_velocity_bytes_per_particle": 8 * D,
    }))
}

/// What one timed replica reports.
struct Timed {
    collisions: u64,
    candidates: u64,
    seconds: f64,
    cpu_seconds: Option<f64>,
    bytes_per_particle: f64,
    /// Accepted candidates above the majorant over the whole run (warm-up
    /// included): the exactness check, always 0.
    violations: u64,
}
