//! `granular phase`: the granular phase diagram (Esipov & Pöschel 1997,
//! Fig. 1) measured — a sweep over 1 − r and X = ρ L a^{d−1} of cooling MD
//! runs in a periodic box, classified into gas, clusters and collapse per
//! observation window, with fitted boundaries 1 − r = C X^p.

use crate::checkpoint;
use crate::common::threads;
use crate::driver::{self, drive, Job, RunOutputs};
use crate::output::check_writable;
use crate::ranks::{self, Channel, Group};
use crate::usage;
use clap::Args;
use granular_studies::phase::report::{self, Preset, SweepOptions};
use granular_studies::phase::{fit_boundaries, summarise_points, Grid, Phase, RunResult, RunSpec};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Flags of `granular phase`.
#[derive(Debug, Clone, Args, Serialize, Deserialize)]
pub struct PhaseArgs {
    /// The CI grid (default): 4 × 4 points, 2 replicas, windows 25 and 100 collisions per particle.
    #[arg(long, conflicts_with = "full")]
    quick: bool,
    /// The committed diagram: 8 × 8 points, 3 replicas, windows 50, 200 and 800 collisions per particle.
    #[arg(long)]
    full: bool,
    /// Spatial dimension.
    #[arg(long, value_parser = clap::value_parser!(u8).range(2..=3))]
    dim: Option<u8>,
    /// Range of r, "LO,HI" with 0 < LO < HI < 1; the grid is log-spaced in 1 − r.
    #[arg(long = "restitution-range", value_delimiter = ',')]
    restitution_range: Option<Vec<f64>>,
    /// Range of X = ρ L a^{d−1}, "LO,HI"; log-spaced (N and L vary at fixed packing fraction).
    #[arg(long = "control-range", value_delimiter = ',')]
    control_range: Option<Vec<f64>>,
    /// Grid points: "K" (K × K) or "KR,KX" (restitutions × controls).
    #[arg(long, value_delimiter = ',')]
    points: Option<Vec<usize>>,
    /// Replicas per grid point (independent seeds).
    #[arg(long)]
    replicas: Option<usize>,
    /// Ends of the observation windows in collisions per particle, e.g. "50,200,800".
    #[arg(long, value_delimiter = ',')]
    windows: Option<Vec<f64>>,
    /// Collisions per particle of every run (the last window; with --windows absent the windows are C/16, C/4, C).
    #[arg(long)]
    collisions: Option<f64>,
    /// Packing fraction η (fixed over the grid).
    #[arg(long = "packing-fraction")]
    packing_fraction: Option<f64>,
    /// TC time of Luding & McNamara (0 = off: collapse is detected, not cured).
    #[arg(long, default_value_t = 0.0)]
    tc: f64,
    /// Bootstrap resamples of the boundary fits.
    #[arg(long, default_value_t = 200)]
    bootstrap: usize,
    /// Skip the elastic (r = 1) control column.
    #[arg(long = "no-controls")]
    no_controls: bool,
    /// Random seed (run k uses seed + k).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (default: all cores). Does not change the result.
    #[arg(long)]
    #[serde(skip)]
    threads: Option<usize>,
    /// Write the JSON document to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write one row per grid point and window to FILE (CSV).
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// The diagram, one panel per window (PNG or SVG).
    #[arg(long, value_name = "FILE")]
    plot: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Write a checkpoint to FILE periodically and on Ctrl-C; continue with `granular resume FILE`.
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// Seconds of wall-clock time between checkpoints (default 300 with --checkpoint).
    #[arg(long = "checkpoint-every", value_name = "SECONDS")]
    checkpoint_every: Option<f64>,
}

impl PhaseArgs {
    /// The options of the flags (the two-number flags checked for their
    /// count here, every value by [`SweepOptions::grid`]).
    fn options(&self) -> anyhow::Result<SweepOptions> {
        let pair = |flag: &str, v: &Option<Vec<f64>>| -> anyhow::Result<Option<[f64; 2]>> {
            match v {
                None => Ok(None),
                Some(v) if v.len() == 2 => Ok(Some([v[0], v[1]])),
                Some(v) => Err(usage(format!(
                    "invalid --{flag}: give two numbers LO,HI, got {}",
                    v.len()
                ))),
            }
        };
        let points = match self.points.as_deref() {
            None => None,
            Some([k]) => Some([*k, *k]),
            Some([kr, kx]) => Some([*kr, *kx]),
            Some(_) => return Err(usage("invalid --points: give K or KR,KX")),
        };
        Ok(SweepOptions {
            preset: self.preset(),
            dim: self.dim.map(usize::from),
            restitution_range: pair("restitution-range", &self.restitution_range)?,
            control_range: pair("control-range", &self.control_range)?,
            points,
            replicas: self.replicas,
            windows: self.windows.clone(),
            collisions: self.collisions,
            packing_fraction: self.packing_fraction,
            tc: self.tc,
            bootstrap: self.bootstrap,
            elastic_controls: !self.no_controls,
            seed: self.seed,
        })
    }

    /// The preset: --quick (the default) or --full.
    fn preset(&self) -> Preset {
        if self.full {
            Preset::Full
        } else {
            Preset::Quick
        }
    }

    /// The grid of the flags (presets: --quick, the default, and --full).
    fn grid(&self) -> anyhow::Result<Grid> {
        Ok(self.options()?.grid()?)
    }

    fn check_outputs(&self) -> anyhow::Result<()> {
        if let Some(p) = &self.json {
            check_writable("json", p)?;
        }
        if let Some(p) = &self.csv {
            check_writable("csv", p)?;
        }
        if let Some(p) = &self.plot {
            crate::output::check_path(p)?;
        }
        if let Some(p) = &self.checkpoint {
            check_writable("checkpoint", p)?;
        }
        Ok(())
    }
}

/// The payload of a `phase` checkpoint: the flags, the grid and every
/// finished run (the rest are rerun from their seeds, bit-identically).
/// An MPI job gathers the finished runs of every rank into it, so it
/// resumes with any number of ranks.
#[derive(Serialize, Deserialize)]
struct PhaseCheckpoint {
    args: PhaseArgs,
    grid: Grid,
    every: f64,
    done: Vec<(usize, RunResult)>,
    wall_seconds: f64,
}

/// What every rank of a resumed job learns from rank 0's checkpoint: all
/// but the finished runs themselves (which stay on rank 0), and which
/// runs those are.
#[derive(Serialize, Deserialize)]
struct ResumeSetup {
    args: PhaseArgs,
    grid: Grid,
    every: f64,
    done: Vec<usize>,
    wall_seconds: f64,
}

/// A sweep in progress, driven by [`drive`]: each step runs the next
/// batch of this process's runs in parallel (largest first). In an MPI job
/// the runs are assigned to the ranks by cost
/// ([`granular_studies::parts::balanced`]), and rank 0 gathers the
/// finished ones for checkpoints and documents: every run is a function of
/// its own seed and the document lists them in job order, so it is the
/// single-process one whatever the number of ranks.
struct Sweep<'g> {
    args: PhaseArgs,
    grid: Grid,
    every: f64,
    jobs: Vec<RunSpec>,
    /// This rank's jobs (all of them for one process) by decreasing cost.
    mine: Vec<usize>,
    /// The finished runs this rank holds (rank 0: also those of the
    /// checkpoint it resumed from).
    results: Vec<Option<RunResult>>,
    /// The cost of the runs finished by all ranks.
    done_cost: f64,
    pool: rayon::ThreadPool,
    batch: usize,
    wall_before: f64,
    start: Instant,
    group: &'g dyn Group,
}

/// A run's cost in whole units (for the all-reduce of the progress).
fn cost_units(spec: &RunSpec) -> u64 {
    Grid::cost(spec).round().max(1.0) as u64
}

impl<'g> Sweep<'g> {
    /// The sweep of `grid` with the runs `done` finished (their indices;
    /// `held`: the finished runs this rank holds, rank 0's checkpoint).
    #[allow(clippy::too_many_arguments)]
    fn new(
        args: PhaseArgs,
        grid: Grid,
        every: f64,
        done: &[usize],
        held: Vec<(usize, RunResult)>,
        wall_before: f64,
        nthreads: usize,
        group: &'g dyn Group,
    ) -> anyhow::Result<Self> {
        let jobs = grid.jobs();
        let mut finished = vec![false; jobs.len()];
        for &i in done {
            if i >= jobs.len() {
                return Err(usage(
                    "checkpoint refused: its finished runs do not match its grid",
                ));
            }
            finished[i] = true;
        }
        let mut results: Vec<Option<RunResult>> = vec![None; jobs.len()];
        for (i, r) in held {
            if i >= jobs.len() || r.spec != jobs[i] || !finished[i] {
                return Err(usage(
                    "checkpoint refused: its finished runs do not match its grid",
                ));
            }
            results[i] = Some(r);
        }
        // the runs left, by decreasing cost, assigned to the ranks by cost
        let left: Vec<usize> = report::by_decreasing_cost(&jobs)
            .into_iter()
            .filter(|&i| !finished[i])
            .collect();
        let costs: Vec<f64> = left.iter().map(|&i| cost_units(&jobs[i]) as f64).collect();
        let part = granular_studies::parts::balanced(&costs, group.size());
        let mine: Vec<usize> = left
            .iter()
            .zip(&part)
            .filter(|(_, &p)| p == group.rank())
            .map(|(&i, _)| i)
            .collect();
        let done_cost = (0..jobs.len())
            .filter(|&i| finished[i])
            .map(|i| cost_units(&jobs[i]) as f64)
            .sum();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(nthreads)
            .build()
            .map_err(|e| anyhow::anyhow!("thread pool: {e}"))?;
        Ok(Self {
            args,
            grid,
            every,
            jobs,
            mine,
            results,
            done_cost,
            pool,
            batch: 2 * nthreads,
            wall_before,
            start: Instant::now(),
            group,
        })
    }

    fn wall_seconds(&self) -> f64 {
        self.wall_before + self.start.elapsed().as_secs_f64()
    }

    /// The document of the finished `results` (in job order).
    fn document_of(&self, results: &[RunResult]) -> Value {
        let preset = self.options().map_or(Preset::Quick, |o| o.preset);
        report::document(
            preset,
            &self.grid,
            self.args.bootstrap,
            results,
            self.wall_seconds(),
        )
    }

    fn options(&self) -> anyhow::Result<SweepOptions> {
        self.args.options()
    }

    fn total_cost(&self) -> f64 {
        self.jobs.iter().map(|j| cost_units(j) as f64).sum()
    }

    /// The finished runs of all ranks, in job order, on rank 0 (None on
    /// the others; collective).
    fn gathered(&self, ch: Channel) -> anyhow::Result<Option<Vec<(usize, RunResult)>>> {
        let held: Vec<(usize, RunResult)> = self
            .results
            .iter()
            .enumerate()
            .filter_map(|(i, r)| r.clone().map(|r| (i, r)))
            .collect();
        ranks::gather_join(
            self.group,
            held,
            |parts| {
                let mut all: Vec<(usize, RunResult)> = parts.into_iter().flatten().collect();
                all.sort_by_key(|(i, _)| *i);
                Ok(all)
            },
            ch,
        )
    }
}

/// The sweep as the driver sees it: a step is the next batch of runs (two
/// per thread on every rank), so Ctrl-C acts after the batch in progress;
/// the checkpoint holds the finished runs (any point between batches is
/// exact).
impl Job for Sweep<'_> {
    const COMMAND: &'static str = "phase";
    type Plan = f64;
    fn plan(&self, work: f64) -> f64 {
        work
    }
    fn step(&mut self, _work: f64) -> anyhow::Result<bool> {
        let next: Vec<usize> = self
            .mine
            .iter()
            .copied()
            .filter(|&i| self.results[i].is_none())
            .take(self.batch)
            .collect();
        let jobs = &self.jobs;
        let out = self.pool.install(|| report::run_batch(jobs, &next));
        let mut failed = None;
        let mut finished = 0;
        for (i, r) in out {
            match r {
                Ok(r) => {
                    finished += cost_units(&jobs[i]);
                    self.results[i] = Some(r);
                }
                Err(e) => failed = failed.or(Some(e)),
            }
        }
        // every rank takes part, failed or not (the ranks then agree on
        // the failure): the runs left anywhere, and the progress
        let left = self
            .mine
            .iter()
            .filter(|&&i| self.results[i].is_none())
            .count() as u64;
        let all = self.group.sum_u64(&[left, finished], Channel::Control);
        self.done_cost += all[1] as f64;
        match failed {
            Some(e) => Err(e.into()),
            None => Ok(all[0] == 0),
        }
    }
    fn initial_work(&self) -> f64 {
        1.0
    }
    fn fraction_done(&self) -> f64 {
        self.done_cost / self.total_cost().max(1.0)
    }
    fn save(&self, path: &Path) -> anyhow::Result<()> {
        let written = self.gathered(Channel::Checkpoints)?.map_or(Ok(()), |done| {
            let payload = PhaseCheckpoint {
                args: self.args.clone(),
                grid: self.grid.clone(),
                every: self.every,
                done,
                wall_seconds: self.wall_seconds(),
            };
            checkpoint::write(path, "phase", &payload)
        });
        ranks::agree(self.group, written)
    }
    fn document(&self) -> anyhow::Result<Value> {
        let done = self.gathered(Channel::Results)?;
        let traffic = ranks::traffic(self.group);
        Ok(done.map_or(Value::Null, |done| {
            let results: Vec<RunResult> = done.into_iter().map(|(_, r)| r).collect();
            let doc = self.document_of(&results);
            driver::with_traffic(doc, traffic)
        }))
    }
    fn group(&self) -> &dyn Group {
        self.group
    }
}

/// Runs `granular phase` (in an MPI job: rank 0 checks the input, every
/// rank runs its share of the grid).
pub fn run_cli(args: PhaseArgs, g: &dyn Group) -> anyhow::Result<()> {
    let setup = g.is_root().then(|| -> anyhow::Result<_> {
        let grid = args.grid()?;
        args.check_outputs()?;
        let every = checkpoint::period(args.checkpoint.as_deref(), args.checkpoint_every)?;
        Ok((grid, every))
    });
    let (grid, every): (Grid, f64) = ranks::share(g, setup, Channel::Setup)?;
    let n = ranks::agree(g, threads(args.threads))?;
    let sweep = ranks::agree(g, Sweep::new(args, grid, every, &[], Vec::new(), 0.0, n, g))?;
    finish(sweep)
}

/// Continues a `phase` sweep from a checkpoint payload (read by rank 0)
/// with `nthreads` threads per rank (`quiet`: no progress bar), with any
/// number of ranks: the runs left are assigned anew.
pub fn resume(
    path: &Path,
    body: Option<&[u8]>,
    nthreads: usize,
    quiet: bool,
    g: &dyn Group,
) -> anyhow::Result<()> {
    let mut held = Vec::new();
    let setup = body.map(|body| -> anyhow::Result<ResumeSetup> {
        let cp: PhaseCheckpoint = checkpoint::decode(path, body)?;
        let mut args = cp.args;
        if args.checkpoint.is_none() {
            args.checkpoint = Some(path.to_path_buf());
        }
        args.quiet |= quiet;
        cp.grid.validate()?;
        let done = cp.done.iter().map(|(i, _)| *i).collect();
        held = cp.done;
        Ok(ResumeSetup {
            args,
            grid: cp.grid,
            every: cp.every,
            done,
            wall_seconds: cp.wall_seconds,
        })
    });
    // (on the checkpoint channel: what a resume shares of its checkpoint)
    let s: ResumeSetup = ranks::share(g, setup, Channel::Checkpoints)?;
    let sweep = ranks::agree(
        g,
        Sweep::new(
            s.args,
            s.grid,
            s.every,
            &s.done,
            held,
            s.wall_seconds,
            nthreads,
            g,
        ),
    )?;
    finish(sweep)
}

/// Runs the sweep to the end (checkpointing, interruptible), then rank 0
/// writes the outputs.
fn finish(mut sweep: Sweep) -> anyhow::Result<()> {
    let out = RunOutputs {
        json: sweep.args.json.clone(),
        csv: sweep.args.csv.clone(),
        npz: None,
        plot: sweep.args.plot.clone(),
        quiet: sweep.args.quiet,
        checkpoint: sweep.args.checkpoint.clone(),
        checkpoint_every: sweep.every,
    };
    drive(&mut sweep, &out)?;
    let g = sweep.group;
    let done = sweep.gathered(Channel::Results)?;
    let traffic = ranks::traffic(g);
    let written = done.map_or(Ok(()), |done| -> anyhow::Result<()> {
        let results: Vec<RunResult> = done.into_iter().map(|(_, r)| r).collect();
        let doc = sweep.document_of(&results);
        print_summary(&doc);
        driver::print_traffic(traffic.as_ref());
        let doc = driver::with_traffic(doc, traffic);
        out.write_json(&doc)?;
        out.write_csv(&doc, || csv(&doc))?;
        if let Some(p) = &out.plot {
            let points = summarise_points(&results);
            let bounds = fit_boundaries(&results, sweep.args.bootstrap, sweep.grid.seed);
            granular_plot::phase::write_phase_diagram(p, &sweep.grid, &points, &bounds)?;
        }
        Ok(())
    });
    ranks::agree(g, written)
}

fn csv(doc: &Value) -> anyhow::Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "restitution",
        "one_minus_r",
        "control",
        "particles",
        "box",
        "window",
        "phase",
        "confidence",
        "gas",
        "cluster",
        "collapse",
        "shear_energy",
        "structure_factor",
        "dispersion",
        "collision_concentration",
        "haff_deviation",
    ])?;
    let rows = doc["points"]
        .as_array()
        .into_iter()
        .flatten()
        .chain(doc["controls"]["elastic"].as_array().into_iter().flatten());
    for p in rows {
        let s = |v: &Value| match v {
            Value::Null => String::new(),
            Value::String(x) => x.clone(),
            x => x.to_string(),
        };
        let o = &p["order"];
        w.write_record([
            s(&p["restitution"]),
            s(&p["one_minus_r"]),
            s(&p["control"]),
            s(&p["particles"]),
            s(&p["box"]),
            s(&p["window"]),
            s(&p["phase"]),
            s(&p["confidence"]),
            s(&p["replicas"]["gas"]),
            s(&p["replicas"]["cluster"]),
            s(&p["replicas"]["collapse"]),
            s(&o["shear_energy"]["value"]),
            s(&o["structure_factor"]["value"]),
            s(&o["dispersion"]["value"]),
            s(&o["collision_concentration"]["value"]),
            s(&o["haff_deviation"]["value"]),
        ])?;
    }
    Ok(String::from_utf8(w.into_inner()?)?)
}

fn print_summary(doc: &Value) {
    let g = &doc["parameters"]["grid"];
    say!(
        "granular phase: d = {}, η = {}, {} × {} points × {} replicas, windows {} collisions per particle, {} runs, {} collisions, {:.1} s",
        g["dim"],
        g["packing_fraction"],
        g["restitutions"].as_array().map_or(0, Vec::len),
        g["controls"].as_array().map_or(0, Vec::len),
        g["replicas"],
        g["windows"],
        doc["samples"]["runs"],
        doc["samples"]["collisions"],
        doc["timing"]["wall_seconds"].as_f64().unwrap_or(f64::NAN),
    );
    let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    for b in doc["boundaries_by_window"].as_array().into_iter().flatten() {
        let line = |name: &str, x: &Value| {
            if x.is_null() {
                format!("{name}: not fitted")
            } else {
                let (c, sc) = (f(&x["prefactor"]["value"]), f(&x["prefactor"]["stderr"]));
                format!(
                    "{name}: 1 − r = ({c:.3} ± {}) X^({:.2} ± {:.2}) (paper {}, {:+.1} σ)",
                    if sc > c {
                        "undetermined".to_string()
                    } else {
                        format!("{sc:.3}")
                    },
                    f(&x["exponent"]["value"]),
                    f(&x["exponent"]["stderr"]),
                    x["paper_exponent"],
                    f(&x["sigmas_from_paper"]),
                )
            }
        };
        say!(
            "  window τ = {}: {}; {}",
            b["window"],
            line("gas–cluster", &b["gas_cluster"]),
            line("cluster–collapse", &b["cluster_collapse"])
        );
        for n in b["notes"].as_array().into_iter().flatten() {
            say!("    note: {}", n.as_str().unwrap_or(""));
        }
    }
    // the spread of the exponents over the threshold variants
    let variants = doc["threshold_sensitivity"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    for (w, b) in doc["boundaries_by_window"]
        .as_array()
        .into_iter()
        .flatten()
        .enumerate()
    {
        let range = |key: &str| -> Option<(f64, f64)> {
            let vals: Vec<f64> = variants
                .iter()
                .filter_map(|v| v["boundaries_by_window"][w][key]["exponent"]["value"].as_f64())
                .chain(b[key]["exponent"]["value"].as_f64())
                .collect();
            (!vals.is_empty()).then(|| {
                (
                    vals.iter().cloned().fold(f64::INFINITY, f64::min),
                    vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
                )
            })
        };
        let show = |r: Option<(f64, f64)>| {
            r.map_or("–".to_string(), |(a, b)| format!("[{a:.2}, {b:.2}]"))
        };
        say!(
            "  window τ = {}: exponents over the threshold variants: gas–cluster {}, cluster–collapse {}",
            b["window"],
            show(range("gas_cluster")),
            show(range("cluster_collapse"))
        );
    }
    let elastic = doc["controls"]["elastic"]
        .as_array()
        .filter(|e| !e.is_empty());
    if let Some(e) = elastic {
        let non_gas = e
            .iter()
            .filter(|p| p["phase"] != Phase::Gas.as_str())
            .count();
        say!(
            "  elastic controls (r = 1): {} of {} points × windows classified gas",
            e.len() - non_gas,
            e.len()
        );
    }
}
