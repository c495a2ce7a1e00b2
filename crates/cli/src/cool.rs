//! `granular cool`: a free-cooling run, its T(t) trace and Haff's law.

use crate::checkpoint;
use crate::common::{est, num, threads, ClockArg, GasArgs, InitArg, ModelArg, OutputArgs};
use crate::driver::{self, RunOutputs};
use crate::ranks::{self, Channel, Group};
use clap::Args;
use granular_dsmc::Init;
use granular_studies::cooling::{
    CoolingCheckpoint, CoolingPart, CoolingResult, CoolingRun, CoolingStep, CoolingStudy,
    CoolingTrace, Model, Stop,
};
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
    /// Plot T(t) with the fitted cooling law and the residuals T/T_fit − 1 to FILE.png or FILE.svg.
    #[arg(long, value_name = "FILE")]
    plot: Option<PathBuf>,
    /// Write a checkpoint to FILE periodically and on Ctrl-C; continue with `granular resume FILE`.
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// Seconds of wall-clock time between checkpoints (default 300 with --checkpoint).
    #[arg(long = "checkpoint-every", value_name = "SECONDS")]
    checkpoint_every: Option<f64>,
}

/// The payload of a `cool` checkpoint.
type CoolCheckpoint = ranks::RunCheckpoint<CoolingCheckpoint>;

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
        Ok(study)
    }
}

/// Runs `granular cool` (in an MPI job: this rank's block of replicas).
pub fn run(args: CoolArgs, g: &dyn Group) -> anyhow::Result<()> {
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
    let (mut study, outputs): (CoolingStudy, RunOutputs) = ranks::share(g, setup, Channel::Setup)?;
    study.threads = threads(args.threads)?;
    if g.is_root() {
        driver::setup_phase(&outputs, "cool", || parameters(&study));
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
        .and_then(|()| Ok(CoolingRun::new_block(&study, block)?)),
    )?;
    finish(run, outputs, g)
}

/// Continues a `cool` run from a checkpoint payload (read by rank 0) on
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
        |run: &CoolingCheckpoint| run.study.replicas,
        CoolingCheckpoint::split,
    )?;
    let run = ranks::agree(g, CoolingRun::resume(cp.run, threads).map_err(Into::into))?;
    finish(run, cp.outputs, g)
}

/// A cooling run (in an MPI job: this rank's block) with its outputs,
/// driven by [`driver::drive`].
struct Job<'g> {
    run: CoolingRun,
    outputs: RunOutputs,
    start: Instant,
    group: &'g dyn Group,
}

impl driver::Job for Job<'_> {
    const COMMAND: &'static str = "cool";
    type Plan = CoolingStep;
    fn plan(&self, work: f64) -> CoolingStep {
        self.run.plan(work)
    }
    fn step(&mut self, plan: CoolingStep) -> anyhow::Result<bool> {
        Ok(self.run.advance_planned(plan)?)
    }
    fn initial_work(&self) -> f64 {
        let s = self.run.study();
        driver::first_step(s.particles * self.run.replicas().len())
    }
    fn fraction_done(&self) -> f64 {
        self.run.fraction_done()
    }
    fn at_exact_point(&self) -> bool {
        self.run.at_sample_point()
    }
    fn save(&self, path: &Path) -> anyhow::Result<()> {
        let g = self.group;
        let run = self
            .run
            .checkpoint()
            .ok_or_else(|| anyhow::anyhow!("no checkpoint between two sample points"));
        let run = ranks::gather_join(
            g,
            ranks::agree(g, run)?,
            CoolingCheckpoint::join,
            Channel::Checkpoints,
        )?;
        let written = run.map_or(Ok(()), |run| {
            let payload = CoolCheckpoint {
                outputs: self.outputs.clone(),
                run,
            };
            checkpoint::write(path, "cool", &payload)
        });
        ranks::agree(g, written)
    }
    fn document(&self) -> anyhow::Result<serde_json::Value> {
        let wall = self.start.elapsed().as_secs_f64();
        let whole = ranks::gather_join(
            self.group,
            self.run.part(),
            CoolingPart::join,
            Channel::Results,
        )?;
        let traffic = ranks::traffic(self.group);
        Ok(whole.map_or(serde_json::Value::Null, |part| {
            let analysis = part.result().map_err(|e| e.to_string());
            let doc = document(self.run.study(), &part.trace(), analysis.as_ref(), wall);
            driver::with_traffic(doc, traffic)
        }))
    }
    fn group(&self) -> &dyn Group {
        self.group
    }
}

/// Runs to the end (checkpointing, interruptible), then rank 0 writes the
/// outputs; a failed analysis keeps the trace (exit code 3).
fn finish(run: CoolingRun, outputs: RunOutputs, g: &dyn Group) -> anyhow::Result<()> {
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
    let study = *run.study();
    let whole = ranks::gather_join(g, run.part(), CoolingPart::join, Channel::Results)?;
    drop(run);
    let traffic = ranks::traffic(g);
    let written = whole.map_or(Ok(()), |part| {
        write_results(&study, part, &outputs, start, traffic)
    });
    ranks::agree(g, written)
}

/// The outputs of a completed run (rank 0): summary, JSON, CSV, figure.
fn write_results(
    study: &CoolingStudy,
    part: CoolingPart,
    outputs: &RunOutputs,
    start: Instant,
    traffic: Option<serde_json::Value>,
) -> anyhow::Result<()> {
    let study = *study;
    let trace = part.trace();
    let analysis = part.into_result().map_err(|e| e.to_string());
    let wall = start.elapsed().as_secs_f64();
    print_summary(&study, &trace, analysis.as_ref(), wall);
    driver::print_traffic(traffic.as_ref());
    let doc = driver::with_traffic(document(&study, &trace, analysis.as_ref(), wall), traffic);
    outputs.write_json(&doc)?;
    outputs.write_csv(&doc, || csv_table(&trace))?;
    outputs.write_npz(|| granular_studies::arrays::cooling_trace(&trace.trace))?;
    if let Some(p) = &outputs.plot {
        granular_plot::write_figure(
            p,
            &granular_plot::cooling::figure(&study, &trace, analysis.as_ref().ok()),
        )?;
    }
    match analysis {
        Ok(_) => Ok(()),
        Err(reason) => Err(anyhow::Error::new(crate::AnalysisFailed(format!(
            "the run completed but its cooling-law fit failed: {reason}; the trace was written{} (exit code {})",
            written(outputs),
            crate::ANALYSIS_FAILED_EXIT
        )))),
    }
}

/// " to a.json, a.csv": the files a run wrote.
fn written(o: &RunOutputs) -> String {
    let files: Vec<String> = [&o.json, &o.csv, &o.npz, &o.plot]
        .into_iter()
        .flatten()
        .map(|p| p.display().to_string())
        .collect();
    if files.is_empty() {
        " to no file (no --json, --csv, --npz or --plot)".into()
    } else {
        format!(" to {}", files.join(", "))
    }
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

/// The JSON document: the trace always, the fit and theory when the
/// analysis succeeded (else `"fit": null` and `"fit_error"`).
fn document(
    s: &CoolingStudy,
    t: &CoolingTrace,
    analysis: Result<&CoolingResult, &String>,
    wall: f64,
) -> serde_json::Value {
    let d = s.gas.dim();
    let (fit, fit_error, theory) = match analysis {
        Ok(r) => (
            json!({
                "haff_a": est(r.fit.a),
                "t0_temperature": est(r.fit.t0),
                "cooling_rate": est(r.fit.cooling_rate),
                "t_min": num(r.fit.t_min),
                "t_max": num(r.fit.t_max),
                "error_kind": r.fit.error_kind,
                "a2_window": est(r.fit.a2_window),
                "a3_window": est(r.fit.a3_window),
            }),
            serde_json::Value::Null,
            json!({
                "haff_a": num(r.theory.haff_a),
                "haff_a_vne": num(r.theory.haff_a_vne),
                "a2": num(r.theory.a2),
                "cooling_rate": num(r.theory.cooling_rate),
            }),
        ),
        Err(e) => {
            // what theory says without the measured a2 of a fit window
            let (a2, haff_vne, rate) = match s.model {
                Model::HardSphere => {
                    let a2 = granular_kinetics::theory::a2_hcs_vne(d, s.restitution);
                    (
                        a2,
                        granular_kinetics::theory::haff_a(&s.gas, s.restitution, a2),
                        f64::NAN,
                    )
                }
                Model::Maxwell => {
                    let omega =
                        granular_kinetics::theory::omega0(&s.gas, s.init.temperature(s.gas.mass()));
                    (
                        granular_kinetics::theory::imm_a2(d, s.restitution),
                        f64::NAN,
                        (1.0 - s.restitution * s.restitution) * omega / (2.0 * d as f64),
                    )
                }
            };
            (
                serde_json::Value::Null,
                json!(e),
                json!({
                    "haff_a": serde_json::Value::Null,
                    "haff_a_vne": num(haff_vne),
                    "a2": num(a2),
                    "cooling_rate": num(rate),
                }),
            )
        }
    };
    json!({
        "command": "cool",
        "version": env!("CARGO_PKG_VERSION"),
        "parameters": parameters(s),
        "fit": fit,
        "fit_error": fit_error,
        "theory": theory,
        "partial": false,
        "samples": { "collisions": t.collisions, "candidates": t.candidates },
        "trace": t.trace.iter().map(|p| json!({
            "t": p.t,
            "collisions_per_particle": p.collisions_per_particle,
            "temperature": p.temperature,
            "temperature_stderr": num(p.temperature_stderr),
            "a2": p.a2,
            "a2_stderr": num(p.a2_stderr),
        })).collect::<Vec<_>>(),
        "timing": {
            "wall_seconds": wall,
            "collisions_per_second": t.collisions as f64 / wall,
        },
    })
}

fn csv_table(t: &CoolingTrace) -> anyhow::Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "t",
        "collisions_per_particle",
        "temperature",
        "temperature_stderr",
        "a2",
        "a2_stderr",
    ])?;
    for p in &t.trace {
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

fn print_summary(
    s: &CoolingStudy,
    t: &CoolingTrace,
    analysis: Result<&CoolingResult, &String>,
    wall: f64,
) {
    use crate::common::{rel_dev, sigma_dev};
    let d = s.gas.dim();
    say!(
        "granular cool: d = {d}, r = {}, {}, N = {} × {} replicas, {}",
        s.restitution,
        s.model.particles(d),
        s.particles,
        s.replicas,
        crate::common::gas_summary(&s.gas)
    );
    if let (Some(first), Some(last)) = (t.trace.first(), t.trace.last()) {
        say!(
            "  T: {:.6} → {:.6e} over t = {:.4} ({:.1} collisions per particle)",
            first.temperature,
            last.temperature,
            last.t,
            last.collisions_per_particle
        );
    }
    match (analysis, s.model) {
        (Err(e), _) => {
            say!("  no fit: {e}");
        }
        (Ok(r), Model::HardSphere) => {
            say!(
                "  Haff fit over t ∈ [{:.4}, {:.4}] ({}):",
                r.fit.t_min,
                r.fit.t_max,
                r.fit.error_kind
            );
            say!(
                "    A  = {:.6} ± {:.6}   (dT/dt = −A T^{{3/2}}; units 1/(√T·time))",
                r.fit.a.value,
                r.fit.a.stderr
            );
            say!("    T0 = {:.6} ± {:.6}", r.fit.t0.value, r.fit.t0.stderr);
            say!(
                "    a2 (window mean) = {:.5} ± {:.5}   (van Noije–Ernst, approximate: {:.5}); a3 = {:.5} ± {:.5}",
                r.fit.a2_window.value, r.fit.a2_window.stderr, r.theory.a2, r.fit.a3_window.value, r.fit.a3_window.stderr
            );
            say!(
                "  approximate theory (Sonine, linear in a2, a3): A = {:.6} with the measured a2, a3 ({} from it), {:.6} with the vNE a2 ({})",
                r.theory.haff_a,
                rel_dev(r.fit.a.value, r.theory.haff_a),
                r.theory.haff_a_vne,
                rel_dev(r.fit.a.value, r.theory.haff_a_vne)
            );
        }
        (Ok(r), Model::Maxwell) => {
            say!(
                "  ln T fit over t ∈ [{:.4}, {:.4}] ({}): rate = {:.6} ± {:.6}",
                r.fit.t_min,
                r.fit.t_max,
                r.fit.error_kind,
                r.fit.cooling_rate.value,
                r.fit.cooling_rate.stderr
            );
            say!(
                "  exact IMM rate (1 − r²)ω/(2d) = {:.6} ({}); a2 of the scaling state (exact) {:.5}, window mean {:.5} ± {:.5}",
                r.theory.cooling_rate,
                sigma_dev(r.fit.cooling_rate, r.theory.cooling_rate),
                r.theory.a2,
                r.fit.a2_window.value,
                r.fit.a2_window.stderr,
            );
        }
    }
    say!(
        "  {} collisions, acceptance {:.3}, {:.2} s wall, {:.2e} collisions/s",
        t.collisions,
        t.collisions as f64 / t.candidates.max(1) as f64,
        wall,
        t.collisions as f64 / wall
    );
}
