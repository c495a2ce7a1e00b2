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
            } else {
                Preset::Quick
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
        if let Some(p) = &self.checkpoint {
            check_writable("checkpoint", p)?;
        }
        Ok(RunOutputs {
            json: self.json.clone(),
            csv: self.csv.clone(),
            npz: None,
            plot: self.plot.clone(),
            trace_plot: None,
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
        driver::all_written([
            out.write_json(&doc),
            out.write_csv(&doc, || csv(&doc)),
            out.plot.as_ref().map_or(Ok(()), |p| {
                let points = summarise_points(&f.results);
                let bounds = fit_boundaries(&f.results, f.options.bootstrap, f.grid.seed);
                granular_plot::phase::write_phase_diagram(p, &f.grid, &points, &bounds)
                    .map_err(Into::into)
            }),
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
