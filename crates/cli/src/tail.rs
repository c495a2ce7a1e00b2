//! `granular tail`: the scaled HCS (or the white-noise steady state) with the
//! DSMC engine — a2, a3, A = ζ/√T, ζ/ω, φ(z) deep into the high-energy tail
//! and its fitted asymptote, compared with kinetic theory: the flags of
//! [`granular_studies::hcs::TailSpec`], the summary and the files of its
//! document ([`granular_studies::hcs::document`]). The guide's
//! reference/tail.md documents the flags and the JSON document.

use crate::common::{threads, word, OutputArgs};
use crate::driver::{self, RunOutputs};
use crate::ranks::{self, agree};
use clap::Args;
use granular_studies::cooling::Model;
use granular_studies::deep::DeepTail;
use granular_studies::exec::checkpoint::{self, RunCheckpoint};
use granular_studies::exec::group::{self, Channel, Group};
use granular_studies::hcs::job::HcsFinished;
use granular_studies::hcs::spec::{LevelsInput, PartnerInput};
use granular_studies::hcs::{document, DeepOptions, DriveKind, HcsDrive, HcsJob, HcsResult};
use granular_studies::hcs::{HcsStudy, TailSpec};
use granular_studies::words::Word;
use std::path::{Path, PathBuf};

/// The library's defaults, shown by `--help`.
const D: TailSpec = TailSpec::DEFAULT;

/// Flags of `granular tail` (those of [`TailSpec`]).
#[derive(Debug, Clone, Args)]
pub struct TailArgs {
    /// Spatial dimension (2 = disks, 3 = spheres).
    #[arg(allow_negative_numbers = true, long, default_value_t = D.dim as u8, value_parser = clap::value_parser!(u8).range(2..=3))]
    dim: u8,
    /// Restitution coefficient r in (0, 1].
    #[arg(allow_negative_numbers = true, long, default_value_t = D.restitution)]
    restitution: f64,
    /// Collision model.
    #[arg(long, value_parser = word::<Model>(), default_value_t = D.model)]
    model: Model,
    /// Drive: none (the scaled HCS; also `scaled`) or white-noise.
    #[arg(long, value_parser = word::<DriveKind>(), default_value_t = D.drive)]
    drive: DriveKind,
    /// White-noise strength ξ0² (default: the value giving T ≈ 1 by van Noije–Ernst).
    #[arg(allow_negative_numbers = true, long = "xi0-squared")]
    xi0_squared: Option<f64>,
    /// White-noise kick interval in mean free times, in (0, 1].
    #[arg(allow_negative_numbers = true, long = "kick-interval", default_value_t = D.kick_interval)]
    kick_interval: f64,
    /// Particles per replica (≥ 100).
    #[arg(allow_negative_numbers = true, long, default_value_t = D.particles)]
    particles: usize,
    /// Independent replicas (their blocks are merged; results do not depend on --threads).
    #[arg(allow_negative_numbers = true, long, default_value_t = D.replicas)]
    replicas: usize,
    /// Sampled collisions per particle per replica, after the warm-up [3000; 1000 with --deep].
    #[arg(allow_negative_numbers = true, long)]
    collisions: Option<f64>,
    /// Warm-up collisions per particle (not sampled).
    #[arg(allow_negative_numbers = true, long, default_value_t = D.warmup)]
    warmup: f64,
    /// Collisions per particle between snapshots of z.
    #[arg(allow_negative_numbers = true, long = "snapshot-interval", default_value_t = D.snapshot_interval)]
    snapshot_interval: f64,
    /// Batch-means blocks per replica.
    #[arg(allow_negative_numbers = true, long, default_value_t = D.blocks)]
    blocks: usize,
    /// Histogram bin width in √z (uniform in √z; hard spheres to z = 10⁴, the Maxwell model to z = 400, then 40 bins per decade of z).
    #[arg(allow_negative_numbers = true, long = "bin-width", default_value_t = D.bin_width)]
    bin_width: f64,
    /// Lower end of the tail-fit window in z (default: automatic).
    #[arg(allow_negative_numbers = true, long = "z-min")]
    z_min: Option<f64>,
    /// Upper end of the tail-fit window in z (default: end of the significant bins).
    #[arg(allow_negative_numbers = true, long = "z-max")]
    z_max: Option<f64>,
    /// Packing fraction η; 0 = dilute (χ = 1). Shape quantities do not depend on it.
    #[arg(allow_negative_numbers = true, long = "packing-fraction", default_value_t = D.packing_fraction)]
    packing_fraction: f64,
    /// Number density n (ignored when --packing-fraction > 0).
    #[arg(allow_negative_numbers = true, long, default_value_t = D.density)]
    density: f64,
    /// Particle diameter σ.
    #[arg(allow_negative_numbers = true, long, default_value_t = D.diameter)]
    diameter: f64,
    /// Particle mass m.
    #[arg(allow_negative_numbers = true, long, default_value_t = D.mass)]
    mass: f64,
    /// Initial (scaled HCS: held) temperature T0.
    #[arg(allow_negative_numbers = true, long, default_value_t = D.temperature)]
    temperature: f64,
    /// Random seed.
    #[arg(allow_negative_numbers = true, long, default_value_t = D.seed)]
    seed: u64,
    /// Worker threads (default: all cores). Does not change the result.
    #[arg(allow_negative_numbers = true, long)]
    threads: Option<usize>,
    /// Clock of the engine: mean (mean waiting time per candidate) or poisson (exponential waiting times).
    #[arg(long, value_parser = word::<granular_dsmc::Clock>(), default_value = D.clock.word())]
    clock: granular_dsmc::Clock,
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
/// the bulk, split and merged on energy levels (see the guide's reference/tail.md).
#[derive(Debug, Clone, Args)]
pub struct DeepArgs {
    /// Resolve φ(z) deep into the tail with the rare-event sampler (tracers split on energy levels).
    #[arg(long)]
    deep: bool,
    /// Target depth: levels are placed down to a tail mass of DEPTH/10, so φ is resolved at least to DEPTH.
    #[arg(allow_negative_numbers = true, long, value_name = "PHI_MIN")]
    depth: Option<f64>,
    /// Root tracers per replica [1000, or --particles if fewer].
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
    /// Cap on the tracers per replica, as a multiple of TRACERS × (levels + 1) [16]; splits beyond it are
    /// refused (counted in the JSON's deep.tracers.counters.capped).
    #[arg(allow_negative_numbers = true, long = "max-population")]
    max_population: Option<f64>,
}

impl DeepArgs {
    /// The deep options, or None without --deep (then no deep flag may be given).
    fn options(&self) -> anyhow::Result<Option<DeepOptions>> {
        if !self.deep {
            let given = [
                ("depth", self.depth.is_some()),
                ("tracers", self.tracers.is_some()),
                ("levels", self.levels.is_some()),
                ("split", self.split.is_some()),
                ("partner-z", self.partner_z.is_some()),
                ("deep-pilot", self.deep_pilot.is_some()),
                ("deep-warmup", self.deep_warmup.is_some()),
                ("max-population", self.max_population.is_some()),
            ];
            if let Some((name, _)) = given.iter().find(|g| g.1) {
                return Err(crate::error::usage(format!("--{name} needs --deep")));
            }
            return Ok(None);
        }
        Ok(Some(DeepOptions {
            depth: self.depth,
            tracers: self.tracers,
            levels: self.levels.clone().map(LevelsInput::Words),
            split: self.split,
            partner_z: self.partner_z.clone().map(PartnerInput::Words),
            pilot: self.deep_pilot,
            warmup: self.deep_warmup,
            max_population: self.max_population,
        }))
    }
}

impl TailArgs {
    /// The spec of the flags.
    fn spec(&self) -> anyhow::Result<TailSpec> {
        Ok(TailSpec {
            dim: self.dim.into(),
            restitution: self.restitution,
            model: self.model,
            drive: self.drive,
            xi0_squared: self.xi0_squared,
            kick_interval: self.kick_interval,
            particles: self.particles,
            replicas: self.replicas,
            collisions: self.collisions,
            warmup: self.warmup,
            snapshot_interval: self.snapshot_interval,
            blocks: self.blocks,
            bin_width: self.bin_width,
            z_min: self.z_min,
            z_max: self.z_max,
            packing_fraction: self.packing_fraction,
            density: self.density,
            diameter: self.diameter,
            mass: self.mass,
            temperature: self.temperature,
            seed: self.seed,
            threads: self.threads,
            clock: self.clock,
            deep: self.deep.options()?,
        })
    }
}

/// Runs `granular tail` (in an MPI job: this rank's block of replicas).
pub fn run(args: TailArgs, g: &dyn Group) -> anyhow::Result<()> {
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
    let (mut study, outputs): (HcsStudy, RunOutputs) = ranks::share(g, setup, Channel::Setup)?;
    study.threads = threads(args.threads)?;
    if g.is_root() {
        driver::setup_phase(&outputs, "tail", || {
            serde_json::to_value(document::parameters(&study)).expect("parameters")
        });
    }
    let job = HcsJob::start(&study, outputs.to_value(), g)?;
    finish(job, outputs, g)
}

/// How `granular resume` restores a `tail` checkpoint.
pub const RESUMABLE: crate::resume::Resumable = crate::resume::Resumable {
    command: "tail",
    distributed: true,
    restore: |path, read, threads, over, g| {
        let (job, outputs) = restore(path, read.map(|r| r.payload.as_slice()), threads, over, g)?;
        Ok((crate::resume::restoring_replicas(job, finish), outputs))
    },
};

/// Restores a `tail` run from its checkpoint (read by rank 0: `payload`)
/// on `threads` threads per rank, with the outputs it writes; in an MPI
/// job rank 0 shares the replicas out in blocks over the ranks, whatever
/// their number when the checkpoint was written.
pub fn restore<'g>(
    path: &Path,
    payload: Option<&[u8]>,
    threads: usize,
    over: &crate::driver::ResumeOverrides,
    g: &'g dyn Group,
) -> anyhow::Result<(HcsJob<&'g dyn Group>, RunOutputs)> {
    let read = payload.map(|b| checkpoint::decode::<RunCheckpoint<_>>(path, b));
    let job = HcsJob::resume(read, threads, g).map_err(|e| crate::resume::refused(path, e))?;
    let outputs = RunOutputs::resumed(job.outputs(), path, over)?;
    Ok((job, outputs))
}

/// Runs to the end (checkpointing, interruptible), then rank 0 writes the
/// outputs.
pub(crate) fn finish(
    mut job: HcsJob<&dyn Group>,
    outputs: RunOutputs,
    g: &dyn Group,
) -> anyhow::Result<()> {
    driver::drive(&mut job, &outputs)?;
    let done = job.finish()?;
    let written = done.map_or(Ok(()), |f| write_results(f, &outputs));
    agree(g, written)
}

/// The outputs of a completed run (rank 0): summary, JSON, CSV, npz, figure.
fn write_results(f: HcsFinished, outputs: &RunOutputs) -> anyhow::Result<()> {
    print_summary(&f.study, &f.result, f.wall);
    driver::print_traffic(f.traffic.as_ref());
    let doc = f.document();
    driver::all_written([
        outputs.write_json(&doc),
        outputs.write_csv(&doc, || Ok(document::csv(&f.result)?)),
        outputs.write_npz(|| granular_studies::arrays::hcs(&f.result)),
        outputs.plot.as_ref().map_or(Ok(()), |p| {
            granular_plot::tail::write_tail(p, &f.study, &f.result).map_err(Into::into)
        }),
    ])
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
    let doc =
        serde_json::to_value(granular_studies::hcs::document::asymptote(r)).expect("a document");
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
                // the window fit is a local value on a still curved
                // approach, with its statistical error only: compared in
                // relative terms, never in σ (issue 23: 7.086 ± 0.005 was
                // printed 8.5σ from the exact 7.0433); the number to quote
                // is the asymptote's, with its total error
                say!(
                    "  tail window fit (local, stat. error only; quote the asymptote below): f̃ ~ c^−(d+a) over z ∈ [{:.3}, {:.3}]: a = {}   (the exact asymptote {:.5}: {}), χ²/dof = {:.2}",
                    tf.fit.z_min,
                    tf.fit.z_max,
                    pm(tf.exponent),
                    t.tail_exponent,
                    crate::common::rel_dev(tf.exponent.value, t.tail_exponent),
                    tf.fit.chi2_per_dof
                );
            } else if white {
                say!(
                    "  tail window fit (local, stat. error only): ln f̃ ≈ c0 − β√z over z ∈ [{:.3}, {:.3}]: β = {}, χ²/dof = {:.2}",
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
                    "  tail window fit (local, stat. error only; quote the asymptote below): ln f̃ ≈ c0 − β√z over z ∈ [{:.3}, {:.3}]: β = {}   (the asymptote's theory dβ1/μ2 {:.4} with the measured μ2: {}; {:.4} first order), χ²/dof = {:.2}",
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
