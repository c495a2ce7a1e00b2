//! `granular phase`: the granular phase diagram (Esipov & Pöschel 1997,
//! Fig. 1) measured — a sweep over 1 − r and X = ρ L a^{d−1} of cooling MD
//! runs in a periodic box, classified into gas, clusters and collapse per
//! observation window, with fitted boundaries 1 − r = C X^p: the flags of
//! [`granular_studies::phase::report::SweepOptions`], the summary and the
//! files of its document ([`granular_studies::phase::report::document`]).

use crate::common::threads;
use crate::driver::{self, RunOutputs};
use crate::error::usage;
use crate::output::check_writable;
use crate::ranks::{self, agree};
use clap::Args;
use granular_studies::exec::checkpoint::FormatVersion;
use granular_studies::exec::group::{Channel, Group};
use granular_studies::phase::report::{Preset, SweepOptions};
use granular_studies::phase::sweep::{SweepCheckpoint, SweepJob};
use granular_studies::phase::{fit_boundaries, summarise_points, Grid, Phase};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The library's defaults, shown by `--help`.
const D: SweepOptions = SweepOptions::DEFAULT;

/// Flags of `granular phase` (those of [`SweepOptions`]).
#[derive(Debug, Clone, Args)]
pub struct PhaseArgs {
    /// The CI grid: 4 × 4 points, 2 replicas, windows 25 and 100 collisions per particle (seconds). Without --quick or --full: the standard preset, a 6 × 5 grid then two adaptive rounds of points along both boundaries (minutes).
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
    #[arg(long, default_value_t = D.tc)]
    tc: f64,
    /// Bootstrap resamples of the boundary fits.
    #[arg(long, default_value_t = D.bootstrap)]
    bootstrap: usize,
    /// Skip the elastic (r = 1) control column.
    #[arg(long = "no-controls")]
    no_controls: bool,
    /// Random seed (run k uses seed + k).
    #[arg(long, default_value_t = D.seed)]
    seed: u64,
    /// Adaptive rounds after the grid: points placed along both fitted boundaries of the last window (default: 2 for the standard preset, 0 for --quick and --full).
    #[arg(long = "adaptive-rounds", value_name = "K")]
    adaptive_rounds: Option<usize>,
    /// The windows whose boundaries the adaptive rounds target, e.g. "200,800,3200" (default: the last window).
    #[arg(
        long = "adaptive-windows",
        value_delimiter = ',',
        value_name = "W1,W2,…"
    )]
    adaptive_windows: Option<Vec<f64>>,
    /// Replicas per point of the adaptive rounds (default 3).
    #[arg(long = "adaptive-replicas", value_name = "K")]
    adaptive_replicas: Option<usize>,
    /// The boundary exponents against the observation time with their long-time extrapolation (PNG or SVG).
    #[arg(long = "exponent-plot", value_name = "FILE")]
    exponent_plot: Option<PathBuf>,
    /// Worker threads (default: all cores). Does not change the result.
    #[arg(long)]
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
            preset: if self.full {
                Preset::Full
            } else if self.quick {
                Preset::Quick
            } else {
                Preset::Standard
            },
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
            adaptive_rounds: self.adaptive_rounds,
            adaptive_windows: self.adaptive_windows.clone(),
            adaptive_replicas: self.adaptive_replicas,
        })
    }

    /// The outputs, checked up front.
    fn outputs(&self) -> anyhow::Result<RunOutputs> {
        if let Some(p) = &self.json {
            check_writable("json", p)?;
        }
        if let Some(p) = &self.csv {
            check_writable("csv", p)?;
        }
        if let Some(p) = &self.plot {
            crate::output::check_path(p)?;
        }
        if let Some(p) = &self.exponent_plot {
            crate::output::check_figure_path("exponent-plot", p)?;
        }
        if let Some(p) = &self.checkpoint {
            check_writable("checkpoint", p)?;
        }
        Ok(RunOutputs {
            json: self.json.clone(),
            csv: self.csv.clone(),
            npz: None,
            plot: self.plot.clone(),
            trace_plot: self.exponent_plot.clone(),
            quiet: self.quiet,
            checkpoint: self.checkpoint.clone(),
            checkpoint_every: granular_studies::exec::period(
                self.checkpoint.is_some(),
                self.checkpoint_every,
            )?,
        })
    }
}

/// Runs `granular phase` (in an MPI job: rank 0 checks the input, every
/// rank runs its share of the grid).
pub fn run_cli(args: PhaseArgs, g: &dyn Group) -> anyhow::Result<()> {
    let setup = g.is_root().then(|| -> anyhow::Result<_> {
        let options = args.options()?;
        let grid = options.grid()?;
        let outputs = args.outputs()?;
        Ok((options, grid, outputs))
    });
    let (options, grid, outputs): (SweepOptions, Grid, RunOutputs) =
        ranks::share(g, setup, Channel::Setup)?;
    let n = agree(g, threads(args.threads))?;
    let job = SweepJob::start(options, grid, outputs.to_value(), n, g)?;
    finish(job, outputs, g)
}

/// How `granular resume` restores a `phase` checkpoint.
pub const RESUMABLE: crate::resume::Resumable = crate::resume::Resumable {
    command: "phase",
    distributed: true,
    restore: |path, read, threads, over, g| {
        let payload = read.map(|r| (r.format, r.payload.as_slice()));
        let (job, outputs) = restore(path, payload, threads, over, g)?;
        let job = crate::resume::Restoring {
            job,
            finish,
            final_document: |j| Ok(j.finish()?.expect("one process").document()),
        };
        Ok((Box::new(job), outputs))
    },
};

/// Restores a `phase` sweep from its checkpoint (read by rank 0:
/// `payload` in `format`) with `nthreads` threads per rank, with the
/// outputs it writes, for any number of ranks: the runs left are assigned
/// anew.
pub fn restore<'g>(
    path: &Path,
    payload: Option<(FormatVersion, &[u8])>,
    nthreads: usize,
    over: &crate::driver::ResumeOverrides,
    g: &'g dyn Group,
) -> anyhow::Result<(SweepJob<&'g dyn Group>, RunOutputs)> {
    let read = payload.map(|(f, b)| SweepCheckpoint::decode(path, f, b));
    let job = SweepJob::resume(read, nthreads, g).map_err(|e| crate::resume::refused(path, e))?;
    let outputs = RunOutputs::resumed(job.outputs(), path, over)?;
    Ok((job, outputs))
}

/// Runs the sweep to the end (checkpointing, interruptible), then rank 0
/// writes the outputs.
pub(crate) fn finish(
    mut job: SweepJob<&dyn Group>,
    out: RunOutputs,
    g: &dyn Group,
) -> anyhow::Result<()> {
    driver::drive(&mut job, &out)?;
    let done = job.finish()?;
    let written = done.map_or(Ok(()), |f| -> anyhow::Result<()> {
        let doc = f.document();
        print_summary(&doc);
        driver::print_traffic(f.traffic.as_ref());
        // (every output attempted whatever became of the others)
        let bounds = (out.plot.is_some() || out.trace_plot.is_some())
            .then(|| fit_boundaries(&f.results, f.options.bootstrap, f.grid.seed));
        driver::all_written([
            out.write_json(&doc),
            out.write_csv(&doc, || csv(&doc)),
            match (&out.plot, &bounds) {
                (Some(p), Some(b)) => {
                    let points = summarise_points(&f.results);
                    granular_plot::phase::write_phase_diagram(p, &f.grid, &points, b)
                        .map_err(Into::into)
                }
                _ => Ok(()),
            },
            match (&out.trace_plot, &bounds) {
                (Some(p), Some(b)) => {
                    granular_plot::phase::write_exponents_vs_time(p, &f.grid, b).map_err(Into::into)
                }
                _ => Ok(()),
            },
        ])
    });
    agree(g, written)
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
    let placed: Vec<usize> = g["placed"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|r| r.as_array().map_or(0, Vec::len))
        .collect();
    say!(
        "granular phase ({}): d = {}, η = {}, {} × {} points × {} replicas{}, windows {} collisions per particle, {} runs, {} collisions, {:.1} s",
        doc["parameters"]["preset"].as_str().unwrap_or("?"),
        g["dim"],
        g["packing_fraction"],
        g["restitutions"].as_array().map_or(0, Vec::len),
        g["controls"].as_array().map_or(0, Vec::len),
        g["replicas"],
        if placed.is_empty() {
            String::new()
        } else {
            format!(
                " + adaptive rounds of {} points × {} replicas",
                placed
                    .iter()
                    .map(usize::to_string)
                    .collect::<Vec<_>>()
                    .join(", "),
                g["adaptive"]["replicas"]
            )
        },
        g["windows"],
        doc["samples"]["runs"],
        doc["samples"]["collisions"],
        doc["timing"]["wall_seconds"].as_f64().unwrap_or(f64::NAN),
    );
    let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    for b in doc["boundaries_by_window"].as_array().into_iter().flatten() {
        let line = |name: &str, x: &Value| {
            if x.is_null() {
                return format!("{name}: not fitted");
            }
            let (p, stat) = (f(&x["exponent"]["value"]), f(&x["exponent"]["stderr"]));
            let sys = &x["exponent_systematic"];
            let total = f(&x["exponent_total_error"]);
            let (lc, slc) = (
                f(&x["log_prefactor"]["value"]),
                f(&x["log_prefactor"]["stderr"]),
            );
            let exponent = if total.is_finite() && total <= 1.0 {
                format!(
                    "p = {p:.2} ± {stat:.2} (stat) ± {:.2} (sys: thresholds {:.2}, fit range {:.2})",
                    f(&sys["total"]),
                    f(&sys["thresholds"]),
                    f(&sys["fit_range"]),
                )
            } else {
                format!("p = {p:.2}, not determined (error {total:.2})")
            };
            format!(
                "{name}: 1 − r = C X^p, {exponent}, C = {:.3} ×/÷ {:.2}; paper p = {}{}",
                lc.exp(),
                slc.exp(),
                x["paper_exponent"],
                if total.is_finite() {
                    format!(" ({:+.1} σ)", f(&x["sigmas_from_paper"]))
                } else {
                    String::new()
                },
            )
        };
        say!("  window τ = {}:", b["window"]);
        say!("    {}", line("gas–cluster", &b["gas_cluster"]));
        say!("    {}", line("cluster–collapse", &b["cluster_collapse"]));
        for n in b["notes"].as_array().into_iter().flatten() {
            say!("    note: {}", n.as_str().unwrap_or(""));
        }
    }
    let stalled = &doc["stalled"];
    if stalled["runs"].as_u64().unwrap_or(0) > 0 {
        let w: Vec<String> = stalled["where"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|s| {
                format!(
                    "r = {:.3}, N = {} at τ = {:.0}",
                    f(&s["restitution"]),
                    s["particles"],
                    f(&s["stalled_at"])
                )
            })
            .collect();
        say!(
            "  stalled runs: {} ({}), left out of the fits from their stall on",
            stalled["runs"],
            w.join("; ")
        );
    } else {
        say!("  stalled runs: none");
    }
    // the long-time limit (with three or more windows)
    if doc["boundaries_by_window"].as_array().map_or(0, Vec::len) >= 3 {
        for (key, name) in [
            ("gas_cluster", "gas–cluster"),
            ("cluster_collapse", "cluster–collapse"),
        ] {
            let l = &doc["long_time"][key];
            let reasons: Vec<&str> = l["reasons"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(Value::as_str)
                .collect();
            if l["windows"].as_array().map_or(0, Vec::len) < 3 {
                say!(
                    "  long-time limit, {name}: not extrapolated ({})",
                    reasons.join("; ")
                );
                continue;
            }
            say!(
                "  long-time limit, {name}: p∞ = {:.2} ± {:.2} (stat) ± {:.2} (sys) from p = p∞ + b/τ over τ = {}, {}",
                f(&l["value"]),
                f(&l["stat_err"]),
                f(&l["sys_err"]),
                l["windows"],
                if l["converged"] == true {
                    "converged".to_string()
                } else {
                    format!("not converged: {}", reasons.join("; "))
                }
            );
        }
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
