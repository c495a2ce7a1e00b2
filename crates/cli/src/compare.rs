//! `granular bench compare`: the engines beside the reference codes of
//! their field, alternated in one run, with the ratios over rounds.
//!
//! The references are SPARTA (Sandia's DSMC, serial build) for the DSMC
//! engine, the Skoge–Donev event-driven code (2D) and Smallenburg's EDMD
//! "Cell" variant (3D) for the MD engine, built by
//! `shared/bench-references/build.sh` (which also holds their inputs):
//! `--references` is the folder the builds went to (`ANCHORS` there), and
//! `--inputs` the folder of the inputs. A reference that is not built is
//! skipped with a note (the engine is still measured). Each round runs the
//! reference, then `granular bench` in a child process, so that both meet
//! the same machine; the table gives min / median / max over the rounds of
//! each side and of the per-round ratio.

use crate::output::write_json;
use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The comparisons.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Case {
    /// DSMC, 3D hard spheres, N = 10⁵, one thread, against SPARTA (collisions per wall second).
    Dsmc1e5,
    /// The same at N = 10⁷ (SPARTA: the same deck, 5 steps).
    Dsmc1e7,
    /// EDMD, 2D disks, N = 5000 at η = 0.296, against Skoge–Donev (collisions per CPU second).
    Md2d,
    /// EDMD, 3D spheres, N = 32000 at η = 0.3, against Smallenburg's Cell variant (per CPU second).
    Md3d,
}

/// Flags of `granular bench compare`.
#[derive(Debug, Clone, Args)]
pub struct CompareArgs {
    /// The folder of the reference builds (ANCHORS of `build.sh`); default:
    /// the environment variable GRANULAR_REFERENCES.
    #[arg(long, value_name = "DIR")]
    references: Option<PathBuf>,
    /// The folder of the references' inputs (`shared/bench-references/inputs`);
    /// default: GRANULAR_REFERENCE_INPUTS, else `inputs` in --references.
    #[arg(long, value_name = "DIR")]
    inputs: Option<PathBuf>,
    /// Rounds (each runs the reference and the engine once).
    #[arg(long, default_value_t = 3)]
    rounds: usize,
    /// The comparisons, comma separated.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "dsmc1e5,dsmc1e7,md2d,md3d"
    )]
    cases: Vec<Case>,
    /// Write the results as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

/// Where the references and their inputs are.
struct Places {
    references: Option<PathBuf>,
    inputs: Option<PathBuf>,
}

impl Case {
    fn name(self) -> &'static str {
        match self {
            Case::Dsmc1e5 => "DSMC 3D N=1e5, 1 thread (coll/s, wall)",
            Case::Dsmc1e7 => "DSMC 3D N=1e7, 1 thread (coll/s, wall)",
            Case::Md2d => "EDMD 2D N=5000 eta=0.296 (coll/CPU-s)",
            Case::Md3d => "EDMD 3D N=32000 eta=0.3 (coll/CPU-s)",
        }
    }

    /// The reference's program, relative to the references folder.
    fn program(self) -> &'static str {
        match self {
            Case::Dsmc1e5 | Case::Dsmc1e7 => "sparta/src/spa_serial",
            Case::Md2d => "bench/skoge/build_dim2/spheres",
            Case::Md3d => "edmd/bench/Cell/md",
        }
    }

    /// The `granular` arguments and the JSON key of the rate.
    fn engine(self) -> (Vec<&'static str>, &'static str) {
        match self {
            Case::Dsmc1e5 => (dsmc_args("100000"), "collisions_per_second"),
            Case::Dsmc1e7 => (dsmc_args("10000000"), "collisions_per_second"),
            Case::Md2d => (
                md_args("2", "5000", "0.295858"),
                "collisions_per_cpu_second",
            ),
            Case::Md3d => (md_args("3", "32000", "0.3"), "collisions_per_cpu_second"),
        }
    }

    /// One run of the reference: its rate, or why it cannot run.
    fn reference(self, at: &Places) -> anyhow::Result<f64> {
        let refs = at
            .references
            .as_ref()
            .context("no --references (or GRANULAR_REFERENCES) given")?;
        let prog = refs.join(self.program());
        if !prog.is_file() {
            bail!("{} not built", prog.display());
        }
        let dir = tempfile::tempdir()?;
        let inputs = || {
            at.inputs
                .as_ref()
                .context("no --inputs (or GRANULAR_REFERENCE_INPUTS) given")
        };
        match self {
            Case::Dsmc1e5 | Case::Dsmc1e7 => {
                let inp = inputs()?;
                for f in ["in.hsrelax", "hs.species", "hs.vss"] {
                    std::fs::copy(inp.join(f), dir.path().join(f))
                        .with_context(|| format!("input {}", inp.join(f).display()))?;
                }
                let (n, steps) = match self {
                    Case::Dsmc1e5 => ("100000", "200"),
                    _ => ("10000000", "5"),
                };
                let args = [
                    "-in",
                    "in.hsrelax",
                    "-v",
                    "N",
                    n,
                    "-v",
                    "nsteps",
                    steps,
                    "-v",
                    "dtfac",
                    "1.0",
                    "-v",
                    "diag",
                    "0",
                    "-log",
                    "log",
                    "-screen",
                    "none",
                ];
                run(&prog, &args, dir.path())?;
                let log = std::fs::read_to_string(dir.path().join("log"))?;
                let coll = after(&log, "Collide occurs")
                    .and_then(|s| s.trim_start_matches([' ', '=']).split_whitespace().next())
                    .and_then(|s| s.parse::<f64>().ok());
                let loop_t = after(&log, "Loop time of ")
                    .and_then(|s| s.split_whitespace().next())
                    .and_then(|s| s.parse::<f64>().ok());
                match (coll, loop_t) {
                    (Some(c), Some(t)) if t > 0.0 => Ok(c / t),
                    _ => bail!("SPARTA's log lacks 'Collide occurs' or 'Loop time'"),
                }
            }
            Case::Md2d => {
                let input = inputs()?.join("skoge_input_2d_N5000_bench");
                let out = run(
                    &prog,
                    &[input.to_str().unwrap_or(""), "1", "0.295858", "0.2958"],
                    dir.path(),
                )?;
                per_cpu(&out)
            }
            Case::Md3d => per_cpu(&run(&prog, &["32000", "0.3", "5", "25"], dir.path())?),
        }
    }

    /// One run of the engine (`granular bench` in a child process).
    fn granular(self) -> anyhow::Result<f64> {
        let (args, key) = self.engine();
        let dir = tempfile::tempdir()?;
        let json = dir.path().join("bench.json");
        let me = std::env::current_exe()?;
        let mut a: Vec<&str> = args;
        let j = json.to_str().context("temporary path is not UTF-8")?;
        a.extend(["--json", j]);
        run(&me, &a, dir.path())?;
        let doc: Value = serde_json::from_str(&std::fs::read_to_string(&json)?)?;
        doc[key]
            .as_f64()
            .with_context(|| format!("granular bench wrote no {key}"))
    }
}

/// The arguments of `granular bench dsmc` for `n` hard spheres on one thread.
fn dsmc_args(n: &'static str) -> Vec<&'static str> {
    vec![
        "bench",
        "dsmc",
        "--dim",
        "3",
        "--particles",
        n,
        "--threads",
        "1",
    ]
}

/// The arguments of `granular bench md` for an elastic system.
fn md_args(dim: &'static str, n: &'static str, eta: &'static str) -> Vec<&'static str> {
    vec![
        "bench",
        "md",
        "--dim",
        dim,
        "--particles",
        n,
        "--packing-fraction",
        eta,
        "--restitution",
        "1",
    ]
}

/// Runs `prog args` in `dir`; its standard output.
fn run(prog: &Path, args: &[&str], dir: &Path) -> anyhow::Result<String> {
    let out = Command::new(prog)
        .args(args)
        .current_dir(dir)
        .output()
        .with_context(|| format!("cannot run {}", prog.display()))?;
    if !out.status.success() {
        bail!(
            "{} failed ({}): {}",
            prog.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The text after the first occurrence of `key` in `text`.
fn after<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    text.find(key).map(|k| &text[k + key.len()..])
}

/// The `coll_per_cpu_s` line of the MD references' drivers.
fn per_cpu(out: &str) -> anyhow::Result<f64> {
    out.lines()
        .find_map(|l| l.strip_prefix("coll_per_cpu_s "))
        .and_then(|s| s.trim().parse().ok())
        .context("the reference printed no coll_per_cpu_s")
}

/// (min, median, max).
fn spread(v: &[f64]) -> Option<(f64, f64, f64)> {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    let med = match n {
        0 => return None,
        _ if n % 2 == 1 => s[n / 2],
        _ => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    };
    Some((s[0], med, s[n - 1]))
}

fn show(x: Option<(f64, f64, f64)>, scale: f64, digits: usize) -> String {
    match x {
        Some((a, b, c)) => format!(
            "{:.d$} / {:.d$} / {:.d$}",
            a / scale,
            b / scale,
            c / scale,
            d = digits
        ),
        None => "—".into(),
    }
}

/// Runs `granular bench compare`.
pub fn run_compare(a: CompareArgs) -> anyhow::Result<()> {
    if let Some(p) = &a.json {
        crate::output::check_writable("json", p)?;
    }
    if a.rounds == 0 {
        return Err(crate::usage("invalid --rounds 0: must be >= 1"));
    }
    let references = a
        .references
        .clone()
        .or_else(|| std::env::var_os("GRANULAR_REFERENCES").map(PathBuf::from));
    let inputs = a
        .inputs
        .clone()
        .or_else(|| std::env::var_os("GRANULAR_REFERENCE_INPUTS").map(PathBuf::from))
        .or_else(|| references.as_ref().map(|r| r.join("inputs")));
    let at = Places { references, inputs };
    say!(
        "granular bench compare: {} round(s), each the reference then granular; min / median / max",
        a.rounds
    );
    say!(
        "{:<40} {:>30} {:>30} {:>24}",
        "case",
        "granular [M/s]",
        "reference [M/s]",
        "ratio"
    );
    let mut rows = Vec::new();
    for &case in &a.cases {
        let (mut g, mut r, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
        let mut note = None;
        for _ in 0..a.rounds {
            let rr = if note.is_none() {
                match case.reference(&at) {
                    Ok(x) => Some(x),
                    Err(e) => {
                        note = Some(format!("reference skipped: {e:#}"));
                        None
                    }
                }
            } else {
                None
            };
            let gg = case.granular()?;
            g.push(gg);
            if let Some(x) = rr {
                r.push(x);
                ratio.push(gg / x);
            }
        }
        let (gs, rs, qs) = (spread(&g), spread(&r), spread(&ratio));
        say!(
            "{:<40} {:>30} {:>30} {:>24}",
            case.name(),
            show(gs, 1e6, 3),
            show(rs, 1e6, 3),
            show(qs, 1.0, 2)
        );
        if let Some(n) = &note {
            say!("  ({n})");
        }
        rows.push(json!({
            "case": case.name(),
            "granular": g,
            "reference": r,
            "ratio": ratio,
            "ratio_min_median_max": qs.map(|(a, b, c)| [a, b, c]),
            "note": note,
        }));
    }
    if let Some(p) = &a.json {
        write_json(
            p,
            &json!({
                "command": "bench compare",
                "version": env!("CARGO_PKG_VERSION"),
                "rounds": a.rounds,
                "results": rows,
            }),
        )?;
    }
    Ok(())
}
