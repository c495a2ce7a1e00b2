//! `granular cool`: a free-cooling run, its T(t) trace and Haff's law —
//! the flags of [`granular_studies::cooling::CoolSpec`], the summary and the
//! files of its document ([`granular_studies::cooling::document`]).

use crate::common::{threads, word, OutputArgs};
use crate::driver::{self, RunOutputs};
use crate::ranks::{self, agree};
use clap::Args;
use granular_studies::cooling::job::CoolFinished;
use granular_studies::cooling::{
    document, CoolJob, CoolSpec, CoolingResult, CoolingStudy, CoolingTrace, InitKind, Model,
};
use granular_studies::exec::checkpoint::{self, RunCheckpoint};
use granular_studies::exec::group::{self, Channel, Group};
use granular_studies::words::Word;
use std::path::{Path, PathBuf};

/// The library's defaults, shown by `--help`.
const D: CoolSpec = CoolSpec::DEFAULT;

/// Flags of `granular cool` (those of [`CoolSpec`]).
#[derive(Debug, Clone, Args)]
pub struct CoolArgs {
    /// Spatial dimension (2 = disks, 3 = spheres).
    #[arg(long, default_value_t = D.dim as u8, value_parser = clap::value_parser!(u8).range(2..=3))]
    dim: u8,
    /// Packing fraction η; 0 = dilute (χ = 1). With η > 0 the density follows from η and the Enskog χ is used.
    #[arg(long = "packing-fraction", default_value_t = D.packing_fraction)]
    packing_fraction: f64,
    /// Number density n (ignored when --packing-fraction > 0).
    #[arg(long, default_value_t = D.density)]
    density: f64,
    /// Particle diameter σ.
    #[arg(long, default_value_t = D.diameter)]
    diameter: f64,
    /// Particle mass m.
    #[arg(long, default_value_t = D.mass)]
    mass: f64,
    /// Restitution coefficient r in (0, 1].
    #[arg(long, default_value_t = D.restitution)]
    restitution: f64,
    /// Collision model.
    #[arg(long, value_parser = word::<Model>(), default_value_t = D.model)]
    model: Model,
    /// Particles per replica (N ≥ 2).
    #[arg(long, default_value_t = D.particles)]
    particles: usize,
    /// Independent replicas; the error bars are their scatter. Results do not depend on --threads.
    #[arg(long, default_value_t = D.replicas)]
    replicas: usize,
    /// Initial state: uniform in [−v0, v0]^d (the paper's start) or Maxwellian at --temperature.
    #[arg(long, value_parser = word::<InitKind>(), default_value_t = D.init)]
    init: InitKind,
    /// Half edge of the initial velocity cube (--init uniform).
    #[arg(long, default_value_t = D.v0)]
    v0: f64,
    /// Initial temperature T0 (--init maxwell).
    #[arg(long, default_value_t = D.temperature)]
    temperature: f64,
    /// Stop at this time (samples equally spaced in time).
    #[arg(long = "t-end", conflicts_with = "collisions")]
    t_end: Option<f64>,
    /// Stop after this many collisions per particle (samples equally spaced in τ); default 50.
    #[arg(long)]
    collisions: Option<f64>,
    /// Number of sample intervals.
    #[arg(long, default_value_t = D.samples)]
    samples: usize,
    /// Start of the Haff-fit window (time); default: chosen automatically and reported.
    #[arg(long = "fit-start")]
    fit_start: Option<f64>,
    /// End of the Haff-fit window (time); default: end of the run.
    #[arg(long = "fit-end")]
    fit_end: Option<f64>,
    /// Random seed.
    #[arg(long, default_value_t = D.seed)]
    seed: u64,
    /// Worker threads (default: all cores). Does not change the result.
    #[arg(long)]
    threads: Option<usize>,
    /// Clock of the engine: mean (mean waiting time per candidate) or poisson (exponential waiting times).
    #[arg(long, value_parser = word::<granular_dsmc::Clock>(), default_value = D.clock.word())]
    clock: granular_dsmc::Clock,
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

impl CoolArgs {
    /// The spec of the flags.
    fn spec(&self) -> anyhow::Result<CoolSpec> {
        Ok(CoolSpec {
            dim: self.dim.into(),
            restitution: self.restitution,
            model: self.model,
            particles: self.particles,
            replicas: self.replicas,
            init: self.init,
            v0: self.v0,
            temperature: self.temperature,
            t_end: self.t_end,
            collisions: self.collisions,
            samples: self.samples,
            fit_start: self.fit_start,
            fit_end: self.fit_end,
            packing_fraction: self.packing_fraction,
            density: self.density,
            diameter: self.diameter,
            mass: self.mass,
            seed: self.seed,
            threads: Some(threads(self.threads)?),
            clock: self.clock,
        })
    }
}

/// Runs `granular cool` (in an MPI job: this rank's block of replicas).
pub fn run(args: CoolArgs, g: &dyn Group) -> anyhow::Result<()> {
    // rank 0 checks every input and shares the study with the other ranks
    let setup = g.is_root().then(|| -> anyhow::Result<_> {
        let study = args.spec()?.study()?;
        group::block_of(g, study.replicas)?;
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
        driver::setup_phase(&outputs, "cool", || {
            serde_json::to_value(document::parameters(&study)).expect("parameters")
        });
    }
    let job = CoolJob::start(&study, outputs.to_value(), g)?;
    finish(job, outputs, g)
}

/// How `granular resume` restores a `cool` checkpoint.
pub const RESUMABLE: crate::resume::Resumable = crate::resume::Resumable {
    command: "cool",
    distributed: true,
    restore: |path, read, threads, over, g| {
        let (job, outputs) = restore(path, read.map(|r| r.payload.as_slice()), threads, over, g)?;
        Ok((crate::resume::restoring_replicas(job, finish), outputs))
    },
};

/// Restores a `cool` run from its checkpoint (read by rank 0: `payload`)
/// on `threads` threads per rank, with the outputs it writes; in an MPI
/// job rank 0 shares the replicas out in blocks over the ranks, whatever
/// their number when it was written.
pub fn restore<'g>(
    path: &Path,
    payload: Option<&[u8]>,
    threads: usize,
    over: &crate::driver::ResumeOverrides,
    g: &'g dyn Group,
) -> anyhow::Result<(CoolJob<&'g dyn Group>, RunOutputs)> {
    let read = payload.map(|b| checkpoint::decode::<RunCheckpoint<_>>(path, b));
    let job = CoolJob::resume(read, threads, g).map_err(|e| crate::resume::refused(path, e))?;
    let outputs = RunOutputs::resumed(job.outputs(), path, over)?;
    Ok((job, outputs))
}

/// Runs to the end (checkpointing, interruptible), then rank 0 writes the
/// outputs; a failed analysis keeps the trace (exit code 3).
pub(crate) fn finish(
    mut job: CoolJob<&dyn Group>,
    outputs: RunOutputs,
    g: &dyn Group,
) -> anyhow::Result<()> {
    driver::drive(&mut job, &outputs)?;
    let done = job.finish()?;
    let written = done.map_or(Ok(()), |f| write_results(f, &outputs));
    agree(g, written)
}

/// The outputs of a completed run (rank 0): summary, JSON, CSV, npz, figure.
fn write_results(f: CoolFinished, outputs: &RunOutputs) -> anyhow::Result<()> {
    print_summary(&f.study, &f.trace, f.analysis.as_ref(), f.wall);
    driver::print_traffic(f.traffic.as_ref());
    let doc = f.document();
    driver::all_written([
        outputs.write_json(&doc),
        outputs.write_csv(&doc, || Ok(document::csv(&f.trace)?)),
        outputs.write_npz(|| granular_studies::arrays::cooling_trace(&f.trace.trace)),
        outputs.plot.as_ref().map_or(Ok(()), |p| {
            granular_plot::write_figure(
                p,
                &granular_plot::cooling::figure(&f.study, &f.trace, f.analysis.as_ref().ok()),
            )
            .map_err(Into::into)
        }),
    ])?;
    match f.analysis {
        Ok(_) => Ok(()),
        Err(reason) => Err(anyhow::Error::new(crate::error::AnalysisFailed(format!(
            "the run completed but its cooling-law fit failed: {reason}; {} (exit code {})",
            written(outputs),
            granular_studies::exec::ANALYSIS_FAILED_EXIT
        )))),
    }
}

/// "the trace was written to a.json, a.csv": the files a run wrote.
fn written(o: &RunOutputs) -> String {
    let files: Vec<String> = [&o.json, &o.csv, &o.npz, &o.plot]
        .into_iter()
        .flatten()
        .map(|p| p.display().to_string())
        .collect();
    if files.is_empty() {
        "the trace was not kept (no --json, --csv, --npz or --plot was given)".into()
    } else {
        format!("the trace was written to {}", files.join(", "))
    }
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
            if r.fit.t0.value.is_finite() {
                say!("    T0 = {:.6} ± {:.6}", r.fit.t0.value, r.fit.t0.stderr);
            } else {
                say!(
                    "    T0 not resolved: T0^(-1/2) = {:.4} ± {:.4} extrapolated from T^(-1/2) ≈ {:.4} at the window's start (--fit-start to fit an earlier window); A does not depend on it",
                    r.fit.t0_inv_sqrt.value,
                    r.fit.t0_inv_sqrt.stderr,
                    r.fit.t0_inv_sqrt.value + 0.5 * r.fit.a.value * r.fit.t_min
                );
            }
            say!(
                "    a2 (window mean) = {}   (van Noije–Ernst, approximate: {:.5}); a3 = {}",
                window_mean(r.fit.a2_window),
                r.theory.a2,
                window_mean(r.fit.a3_window)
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
                "  exact IMM rate (1 − r²)ω/(2d) = {:.6} ({}); a2 of the scaling state (exact) {:.5}, window mean {}",
                r.theory.cooling_rate,
                sigma_dev(r.fit.cooling_rate, r.theory.cooling_rate),
                r.theory.a2,
                window_mean(r.fit.a2_window),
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

/// A window mean with its replica error, or "(one replica: no error)": the
/// error is the scatter between replicas.
fn window_mean(e: granular_similarity::Estimate) -> String {
    if e.stderr.is_finite() {
        format!("{:.5} ± {:.5}", e.value, e.stderr)
    } else {
        format!("{:.5} (one replica: no error)", e.value)
    }
}
