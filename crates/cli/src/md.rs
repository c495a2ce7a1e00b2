//! `granular md`: event-driven MD of inelastic hard disks/spheres (the
//! paper's experiments) — the flags of [`granular_studies::md::MdSpec`],
//! the summary, the figures and the files of its document
//! ([`granular_studies::md::document`]) — and `granular bench md`.

use crate::common::{word, OutputArgs};
use crate::driver::{self, RunOutputs};
use crate::error::usage;
use crate::output::{check_writable, write_json};
use clap::Args;
use granular_md::{Container, MdConfig, MdError, Wall};
use granular_studies::exec::checkpoint::FormatVersion;
use granular_studies::md::analysis::FitInputs;
use granular_studies::md::{document, MdContainer, MdInit, MdJob, MdSpec, MdWall};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// The library's defaults, shown by `--help`.
const D: MdSpec = MdSpec::DEFAULT;

/// Flags of `granular md` (those of [`MdSpec`]). Defaults: the paper's 5000
/// disks of radius 1 in a circle of radius 130 (η = 50/169), r = 0.999,
/// elastic wall, uniform start.
#[derive(Debug, Clone, Args)]
#[command(allow_negative_numbers = true)]
pub struct MdArgs {
    /// Spatial dimension (2 = disks, 3 = spheres).
    #[arg(long, default_value_t = D.dim as u8, value_parser = clap::value_parser!(u8).range(2..=3))]
    dim: u8,
    /// Container: box (periodic square/cube, the homogeneous cooling state) or circle (circle/sphere with a wall, the paper).
    #[arg(long, value_parser = word::<MdContainer>(), default_value_t = D.container)]
    container: MdContainer,
    /// Wall of the circle/sphere (ignored in the box): elastic (specular) or thermal (diffuse, the Maxwellian flux at --wall-temperature: the paper's wall).
    #[arg(long, value_parser = word::<MdWall>(), default_value_t = D.wall)]
    wall: MdWall,
    /// Temperature of the thermal wall.
    #[arg(long = "wall-temperature", default_value_t = D.wall_temperature)]
    wall_temperature: f64,
    /// Number of particles.
    #[arg(long, default_value_t = D.particles)]
    particles: usize,
    /// Packing fraction η = N (a/R)^d (circle) or N v_p/L^d (box); default 50/169.
    #[arg(long = "packing-fraction", conflicts_with = "container_radius")]
    packing_fraction: Option<f64>,
    /// Radius R of the circle/sphere (instead of --packing-fraction); default 130 for 5000 disks of radius 1.
    #[arg(long = "container-radius")]
    container_radius: Option<f64>,
    /// Particle radius a (σ = 2a).
    #[arg(long, default_value_t = D.radius)]
    radius: f64,
    /// Restitution coefficient r in (0, 1].
    #[arg(long, default_value_t = D.restitution)]
    restitution: f64,
    /// TC time t_c (Luding & McNamara 1998): collisions within t_c of a previous one are elastic; 0 = off.
    #[arg(long, default_value_t = D.tc)]
    tc: f64,
    /// Initial velocities: uniform in [−1, 1]^d (the paper; T0 = 1/3) or maxwell at --temperature.
    #[arg(long, value_parser = word::<MdInit>(), default_value_t = D.init)]
    init: MdInit,
    /// Initial temperature (--init maxwell).
    #[arg(long, default_value_t = D.temperature)]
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
    #[arg(long = "fit-transient", default_value_t = D.fit_transient)]
    fit_transient: f64,
    /// Departure threshold ε: the gas has left the homogeneous cooling state at the first sample where no
    /// single Haff law, fitted from the end of the transient, matches T to |T/T_Haff − 1| ≤ ε.
    #[arg(long = "departure-threshold", default_value_t = D.departure_threshold)]
    departure_threshold: f64,
    /// T(t) figure FILE.png or FILE.svg: the trace, the Haff fit on the homogeneous window, Enskog theory and
    /// the departure time.
    #[arg(long, value_name = "FILE")]
    plot: Option<PathBuf>,
    /// Random seed.
    #[arg(long, default_value_t = D.seed)]
    seed: u64,
    /// Snapshot image FILE.png or FILE.svg, gray-coded by collisions in the last window.
    #[arg(long, value_name = "FILE")]
    snapshot: Option<PathBuf>,
    /// Sliding window of the per-particle collision counters, in collisions per particle.
    #[arg(long = "snapshot-window", default_value_t = D.snapshot_window)]
    snapshot_window: f64,
    /// Fraction of most-colliding particles for the collision concentration.
    #[arg(long = "top-fraction", default_value_t = D.top_fraction)]
    top_fraction: f64,
    /// Shells of the radial density/temperature profile (circle), averaged over the second half of the samples.
    #[arg(long = "profile-bins", default_value_t = D.profile_bins)]
    profile_bins: usize,
    /// Collapse threshold on the collision rate per particle in units of √(T/m)/σ.
    #[arg(long = "collapse-threshold", default_value_t = D.collapse_threshold)]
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

/// Maps engine errors to CLI errors (parameter errors → exit code 2).
fn md_err(e: MdError) -> anyhow::Error {
    match e {
        MdError::Parameter(p) => anyhow::Error::new(p),
        MdError::Placement { .. } => usage(e.to_string()),
        other => anyhow::Error::new(other),
    }
}

impl MdArgs {
    /// The spec of the flags.
    fn spec(&self) -> MdSpec {
        MdSpec {
            dim: self.dim as usize,
            container: self.container,
            wall: self.wall,
            wall_temperature: self.wall_temperature,
            particles: self.particles,
            packing_fraction: self.packing_fraction,
            container_radius: self.container_radius,
            radius: self.radius,
            restitution: self.restitution,
            tc: self.tc,
            init: self.init,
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

    /// The outputs, checked up front.
    fn outputs(&self) -> anyhow::Result<RunOutputs> {
        if let Some(p) = &self.plot {
            crate::output::check_path(p)?;
        }
        let mut o = RunOutputs::from_flags(
            &self.out,
            self.snapshot.as_deref().map(|p| ("snapshot", p)),
            self.checkpoint.clone(),
            self.checkpoint_every,
        )?;
        o.trace_plot = self.plot.clone();
        Ok(o)
    }
}

/// Runs `granular md`.
pub fn run(args: MdArgs) -> anyhow::Result<()> {
    let spec = args.spec();
    spec.validate()?;
    let outputs = args.outputs()?;
    match spec.dim {
        2 => start::<2>(&spec, outputs),
        _ => start::<3>(&spec, outputs),
    }
}

fn start<const D: usize>(spec: &MdSpec, outputs: RunOutputs) -> anyhow::Result<()> {
    let cfg = spec.config::<D>()?;
    driver::setup_phase(&outputs, "md", || {
        serde_json::to_value(document::parameters(spec, &cfg)).expect("parameters")
    });
    finish(MdJob::<D>::start(spec, outputs.to_value())?, outputs)
}

/// How `granular resume` restores an `md` checkpoint (one process).
pub const RESUMABLE: crate::resume::Resumable = crate::resume::Resumable {
    command: "md",
    distributed: false,
    restore: |path, read, _threads, over, _g| {
        let r = read.expect("read by the one process");
        restore(path, r.format, &r.payload, over)
    },
};

/// Restores an `md` run from its checkpoint payload, with the outputs it
/// writes.
pub fn restore(
    path: &Path,
    format: FormatVersion,
    body: &[u8],
    over: &crate::driver::ResumeOverrides,
) -> anyhow::Result<(crate::resume::Restored<'static>, RunOutputs)> {
    use crate::resume::refused;
    let outputs = |o: &Value| RunOutputs::resumed(o, path, over);
    Ok(
        match granular_studies::md::run::payload_dim(path, body).map_err(|e| refused(path, e))? {
            2 => {
                let job = MdJob::<2>::resume(path, format, body).map_err(|e| refused(path, e))?;
                let o = outputs(job.outputs())?;
                (restoring(job), o)
            }
            3 => {
                let job = MdJob::<3>::resume(path, format, body).map_err(|e| refused(path, e))?;
                let o = outputs(job.outputs())?;
                (restoring(job), o)
            }
            d => {
                return Err(usage(format!(
                    "checkpoint {} refused: dimension {d} is not 2 or 3",
                    path.display()
                )))
            }
        },
    )
}

/// A restored run as `granular resume` drives it.
fn restoring<const D: usize>(job: MdJob<D>) -> crate::resume::Restored<'static> {
    Box::new(crate::resume::Restoring {
        job,
        finish: |j, outputs, _g| finish(j, outputs),
        final_document: |j| Ok(j.document()),
    })
}

/// Runs to the end (checkpointing, interruptible), then writes the outputs.
pub(crate) fn finish<const D: usize>(mut job: MdJob<D>, outputs: RunOutputs) -> anyhow::Result<()> {
    driver::drive(&mut job, &outputs)?;
    let doc = job.document();
    let run = job.run();
    let (_, window_counts) = run.concentration();
    print_summary(&doc);
    // the JSON first, then every other output, each whatever became of the others
    let written = driver::all_written([
        outputs.write_json(&doc),
        outputs.write_csv(&doc, || Ok(document::csv(run.trace())?)),
        outputs.write_npz(|| {
            let sim = run.sim();
            let mut a = granular_studies::arrays::md_trace(run.trace());
            a.extend_prefixed(
                "",
                granular_studies::arrays::md_state(
                    &sim.positions(),
                    &sim.velocities(),
                    sim.particle_collisions(),
                    window_counts.clone(),
                ),
            );
            a
        }),
        outputs.plot.as_ref().map_or(Ok(()), |p| {
            let weights: Vec<f64> = match &window_counts {
                Some(c) => c.iter().map(|&x| x as f64).collect(),
                None => vec![0.0; run.spec().particles],
            };
            write_snapshot(&job, p, &weights, &doc)
        }),
        outputs.trace_plot.as_ref().map_or(Ok(()), |p| {
            let inp = FitInputs::of(run);
            let title = format!(
                "md: d = {D}, N = {}, r = {}, η = {:.4}: T(t)",
                run.spec().particles,
                run.spec().restitution,
                run.config()
                    .container
                    .packing_fraction(run.spec().particles, run.config().radius)
            );
            let fit = inp.analyse();
            let fig = granular_plot::md::figure(inp.trace, fit.as_ref().ok(), inp.enskog_a, &title);
            granular_plot::write_figure(p, &fig).map_err(Into::into)
        }),
    ]);
    if let Some(e) = &run.outcome().collapse {
        eprintln!("warning: {e}");
    }
    written
}

/// The snapshot figure: particles gray-coded by their collisions in the
/// last window, with the scale, t, N, r and the window in the title.
fn write_snapshot<const D: usize>(
    job: &MdJob<D>,
    path: &Path,
    weights: &[f64],
    doc: &Value,
) -> anyhow::Result<()> {
    let run = job.run();
    let span = doc["collision_concentration"]["window_collisions_per_particle"]
        .as_f64()
        .unwrap_or(0.0);
    let title = format!(
        "t = {:.4e}, N = {}, r = {}, {}, {}; gray: collisions in the last {:.1} collisions per particle",
        run.sim().time(),
        run.spec().particles,
        run.spec().restitution,
        granular_studies::cooling::Model::HardSphere.particles(D),
        container_words(run.config()),
        span
    );
    let scale =
        format!("collisions of each particle in the last {span:.1} collisions per particle");
    granular_plot::snapshot::write_snapshot(
        path,
        &granular_plot::snapshot::Snapshot {
            positions: &run.sim().positions(),
            weights,
            container: run.config().container,
            radius: run.config().radius,
            title: &title,
            scale_label: &scale,
        },
    )?;
    Ok(())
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
        granular_studies::cooling::Model::HardSphere.particles(dim),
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
    for line in fit_summary(doc) {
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

/// The summary lines of the fit (printed by `granular md`).
fn fit_summary(doc: &Value) -> Vec<String> {
    let f = &doc["fit"];
    let g = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let mut out = Vec::new();
    let Some(a) = f["haff_a"]["value"].as_f64() else {
        if let Some(e) = f["error"].as_str() {
            out.push(format!("  no Haff fit: {e}"));
        }
        return out;
    };
    let eps = 100.0 * g(&f["criterion"]["threshold"]);
    let window = format!(
        "t ∈ [{:.4e}, {:.4e}], τ ∈ [{:.1}, {:.1}], {} samples",
        g(&f["t_min"]),
        g(&f["t_max"]),
        g(&f["collisions_per_particle_min"]),
        g(&f["collisions_per_particle_max"]),
        f["points"]
    );
    if f["regime"] == "departed" {
        out.push(format!(
            "  regime: departed from Haff's law at t = {:.4e} (τ = {:.1}): no Haff law fits T to {eps:.1} % beyond it",
            g(&f["departure_time"]),
            g(&f["departure_collisions_per_particle"]),
        ));
    } else {
        out.push(format!(
            "  regime: homogeneous (Haff's law fits T to {eps:.1} % from τ = {:.1} to the end of the run)",
            g(&f["collisions_per_particle_min"]),
        ));
    }
    let t0 = g(&f["t0"]["value"]);
    out.push(format!(
        "  Haff fit on the homogeneous window ({window}): A = {a:.5e} ± {:.1e} (stat.) ± {:.1e} (window), {}",
        g(&f["haff_a"]["stderr"]),
        g(&f["window_systematic"]),
        if t0.is_finite() {
            format!("T0 = {t0:.4}")
        } else {
            "T0 not resolved by the window".to_string()
        },
    ));
    let noise = g(&f["noise_rms"]);
    if noise > g(&f["criterion"]["threshold"]) / 3.0 {
        out.push(format!(
            "  note: T scatters about the fitted law by {:.2} % (rms), more than a third of the threshold: the departure time is uncertain; raise --departure-threshold or use more particles",
            100.0 * noise
        ));
    }
    let th = &f["theory"];
    if g(&th["haff_a_enskog"]) == 0.0 {
        out.push("  r = 1: no cooling, nothing to compare with Haff's law".into());
    } else if f["window_limited"] == true {
        out.push(
            "  not compared with kinetic theory: the gas departs within the first samples after the transient".into(),
        );
    } else {
        let cmp = |name: &str, v: &Value, dev: &Value| -> String {
            format!(
                "{name} {:.5e} ({:+.1} %)",
                g(v),
                100.0 * g(&dev["relative"]),
            )
        };
        out.push(format!(
            "    vs approximate theory (first Sonine order): {}; {}",
            cmp("Enskog", &th["haff_a_enskog"], &th["deviation_enskog"]),
            cmp(
                "(ζ/ω)·ω_MD",
                &th["haff_a_md_collision_frequency"],
                &th["deviation_md_collision_frequency"]
            ),
        ));
        let c = &th["causes"];
        if c.is_object() {
            // the factors with the measured a2, and what they are made of
            let e = |v: &Value| (g(&v["value"]), g(&v["stderr"]));
            let pc = |v: &Value| {
                let (x, s) = e(v);
                format!("{:+.1} ± {:.1} %", 100.0 * (x - 1.0), 100.0 * s)
            };
            let (ratio, ratio_err) = e(&c["ratio"]);
            let (dot, dot_err) = e(&c["pair_dot"]);
            let (flow, flow_err) = e(&c["flow"]);
            out.push(format!(
                "    measured (a2 = {:.4} ± {:.4} on {} snapshots of the window): A/A_E(a2) = {ratio:.3} ± {ratio_err:.3}: collision frequency {:+.1} % (against Enskog's χ; χ_eq needs an elastic phase: `granular md-cooling`), loss per collision {}",
                g(&c["a2"]["value"]),
                g(&c["a2"]["stderr"]),
                c["snapshots"],
                100.0 * (g(&c["frequency"]["value"]) - 1.0),
                pc(&c["loss"]),
            ));
            out.push(format!(
                "    colliding pairs ⟨v1·v2⟩_coll/T = {dot:.3} ± {dot_err:.3} vs chaotic {:.3} (the flow's {:.3}); flow-mode energy f = {:.1} ± {:.1} % predicts (1 − f)^(3/2) = {:.3}, residual {}",
                g(&c["pair_dot_chaos"]),
                g(&c["pair_dot_flow"]),
                100.0 * flow,
                100.0 * flow_err,
                g(&c["flow_prediction"]),
                pc(&c["residual"]),
            ));
            out.push(format!("    cause: {}", c["cause"].as_str().unwrap_or("?")));
        } else if let Some(fa) = th["factors"].as_object() {
            out.push(format!(
                "    the two factors: collision frequency {:+.1} % (against Enskog's χ), loss per collision {:+.1} ± {:.1} % (against molecular chaos, van Noije–Ernst a2); `granular md-cooling` measures their causes",
                100.0 * g(&fa["collision_frequency"]),
                100.0 * g(&fa["loss_per_collision"]),
                100.0 * g(&fa["loss_per_collision_stderr"]),
            ));
        }
    }
    if let Some(x) = th["box_over_critical_length"].as_f64() {
        let lc = g(&th["shear_critical_length"]);
        if x > 1.0 {
            out.push(format!(
                "  warning: the box is {x:.1} × L_c (L_c = {lc:.1} from the shear mode's linear stability): shear modes grow, the homogeneous window is short and the flow-mode energy lowers A below Enskog (a box below L_c: fewer particles or a higher r)"
            ));
        } else {
            out.push(format!(
                "  box L = {x:.2} × L_c (L_c = {lc:.1} from the shear mode's linear stability): no growing shear mode"
            ));
        }
    }
    if let Some(l) = f["late_fit"].as_object() {
        out.push(format!(
            "  late regime (t ∈ [{:.4e}, {:.4e}], not the homogeneous cooling state, not compared with theory): T ∝ t^-p, p = {:.3} ± {:.3}",
            g(&l["t_min"]),
            g(&l["t_max"]),
            g(&l["temperature_exponent"]["value"]),
            g(&l["temperature_exponent"]["stderr"]),
        ));
    }
    out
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
        granular_studies::cooling::Model::HardSphere.particles(a.dim as usize),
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
