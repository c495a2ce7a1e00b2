//! `granular tail-survey`: the asymptote of the high-energy tail over the
//! collision model, d and r (the cases, rows and documents are
//! [`granular_studies::tail_survey`]'s), each case a `granular tail --deep`
//! run with its own JSON, figure and checkpoint in `OUT/cases/`, so that an
//! interrupted survey continues where it stopped (finished cases are kept,
//! an interrupted one resumes from its checkpoint); then the table
//! (`README.md`, `survey.json`) and the summary figures.

use crate::error::usage;
use crate::resume::ResumeArgs;
use clap::{Args, Parser};
use granular_studies::exec::group::Group;
use granular_studies::tail_survey::{
    cases, document, markdown, ScatterCheck, SurveyPreset, SurveyRow, SurveySpec,
};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Flags of `granular tail-survey`.
#[derive(Debug, Clone, Args)]
pub struct SurveyArgs {
    /// quick (2 small cases, seconds), standard (18 cases at the `tail --deep` defaults) or deep
    /// (hard spheres to φ ≈ 1e-50, the Maxwell model to 1e-30).
    #[arg(long, default_value = SurveySpec::DEFAULT.preset.name())]
    preset: String,
    /// Output folder (README.md, survey.json, the summary figures, cases/).
    #[arg(long, default_value = "granular-tail-survey")]
    out: PathBuf,
    /// Only these cases (comma-separated names, e.g. hs-d3-r0.5,imm-d2-r0.3; see --list).
    #[arg(long, value_delimiter = ',')]
    cases: Vec<String>,
    /// Seed of the first run (each case uses it; the seed-scatter runs the next ones).
    #[arg(long, default_value_t = SurveySpec::DEFAULT.seed)]
    seed: u64,
    /// Extra independent seeds of the --scatter-cases, to check their error bars by seed scatter.
    #[arg(long, default_value_t = SurveySpec::DEFAULT.scatter_seeds)]
    scatter_seeds: u64,
    /// The cases checked by seed scatter (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    scatter_cases: Vec<String>,
    /// Worker threads of each run (default: all cores). Does not change the result.
    #[arg(long)]
    threads: Option<usize>,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    /// List the cases of the preset and exit.
    #[arg(long)]
    list: bool,
}

/// A `granular tail` command line.
#[derive(Parser)]
struct TailLine {
    #[command(flatten)]
    args: crate::tail::TailArgs,
}

/// CPU seconds (user + system) used by this process so far.
fn cpu_seconds() -> f64 {
    // SAFETY: getrusage writes into the zero-initialised struct it is given
    // and reads nothing else; RUSAGE_SELF is a valid `who`.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `u` is a valid, writable rusage for the call's duration.
    let ok = unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } == 0;
    if !ok {
        return f64::NAN;
    }
    let t = |v: libc::timeval| v.tv_sec as f64 + 1e-6 * v.tv_usec as f64;
    t(u.ru_utime) + t(u.ru_stime)
}

/// Runs (or resumes, or keeps) one `granular tail` run writing `stem.json`,
/// `stem.png` and `stem.checkpoint`; returns its document and CPU seconds.
fn run_case(
    flags: Vec<String>,
    stem: &Path,
    threads: Option<usize>,
    quiet: bool,
    g: &dyn Group,
) -> anyhow::Result<(Value, f64)> {
    // the case names hold dots (hs-d3-r0.5): append, do not replace
    let with = |ext: &str| {
        let mut p = stem.as_os_str().to_owned();
        p.push(".");
        p.push(ext);
        PathBuf::from(p)
    };
    let (json, plot, ck, args_file, cpu_file) = (
        with("json"),
        with("png"),
        with("checkpoint"),
        with("args"),
        with("cpu"),
    );
    let line = flags.join(" ");
    let same_args = std::fs::read_to_string(&args_file).is_ok_and(|s| s.trim() == line);
    if same_args {
        if let Some(doc) = read_complete(&json) {
            let cpu = std::fs::read_to_string(&cpu_file)
                .ok()
                .and_then(|s| s.trim().parse().ok())
                .unwrap_or(f64::NAN);
            say!("  {}: done earlier (kept)", stem.display());
            return Ok((doc, cpu));
        }
    }
    crate::output::write_atomic(&args_file, format!("{line}\n").as_bytes())?;
    let start = cpu_seconds();
    if same_args && ck.exists() {
        say!("  {}: resuming from {}", stem.display(), ck.display());
        crate::resume::run(
            ResumeArgs {
                file: ck.clone(),
                threads,
                outputs: crate::common::OutputArgs {
                    quiet,
                    ..Default::default()
                },
                checkpoint: None,
                checkpoint_every: None,
            },
            &[crate::tail::RESUMABLE],
            g,
        )?;
    } else {
        let mut argv: Vec<String> = vec!["granular".into(), "tail".into()];
        argv.extend(flags);
        for (k, v) in [("--json", &json), ("--plot", &plot), ("--checkpoint", &ck)] {
            argv.push(k.into());
            argv.push(v.display().to_string());
        }
        argv.extend(["--checkpoint-every".into(), "600".into()]);
        if let Some(t) = threads {
            argv.extend(["--threads".into(), t.to_string()]);
        }
        if quiet {
            argv.push("--quiet".into());
        }
        say!("  granular {}", argv[1..].join(" "));
        // the flags after `granular tail`
        let flags = std::iter::once("granular").chain(argv[2..].iter().map(String::as_str));
        let line = TailLine::try_parse_from(flags).map_err(|e| usage(e.to_string()))?;
        crate::tail::run(line.args, g)?;
    }
    let cpu = cpu_seconds() - start;
    crate::output::write_atomic(&cpu_file, format!("{cpu}\n").as_bytes())?;
    let doc = read_complete(&json).ok_or_else(|| {
        anyhow::anyhow!("the run of {} wrote no complete document", stem.display())
    })?;
    Ok((doc, cpu))
}

/// A complete (not partial) `tail` document at `path`.
fn read_complete(path: &Path) -> Option<Value> {
    let doc: Value = serde_json::from_slice(&std::fs::read(path).ok()?).ok()?;
    (doc["command"] == "tail" && doc["partial"] == false).then_some(doc)
}

/// Runs the survey.
pub fn run(a: SurveyArgs, g: &dyn Group) -> anyhow::Result<()> {
    let preset: SurveyPreset = a.preset.parse().map_err(usage)?;
    let all = cases(preset);
    if a.list {
        for c in &all {
            say!(
                "{}  granular tail {}",
                c.name(),
                c.tail_flags(preset, a.seed).join(" ")
            );
        }
        return Ok(());
    }
    let plan = SurveySpec {
        preset,
        seed: a.seed,
        cases: a.cases.clone(),
        scatter_seeds: a.scatter_seeds,
        scatter_cases: a.scatter_cases.clone(),
    }
    .plan()?;
    let chosen = &plan.cases;
    let dir = a.out.join("cases");
    std::fs::create_dir_all(&dir)
        .map_err(|e| usage(format!("cannot create {}: {e}", dir.display())))?;
    let mut rows = Vec::new();
    for (k, c) in chosen.iter().enumerate() {
        say!(
            "tail survey, case {} of {}: {}",
            k + 1,
            chosen.len(),
            c.name()
        );
        let (doc, cpu) = run_case(
            c.tail_flags(preset, a.seed),
            &dir.join(c.name()),
            a.threads,
            a.quiet,
            g,
        )?;
        match SurveyRow::from_document(*c, &doc, cpu) {
            Some(r) => rows.push(r),
            None => say!(
                "  {}: no asymptote ({})",
                c.name(),
                doc["tail"]["asymptote"]["error"]
            ),
        }
    }
    let mut scatter = Vec::new();
    if !plan.scatter.is_empty() {
        let sdir = a.out.join("scatter");
        std::fs::create_dir_all(&sdir)
            .map_err(|e| usage(format!("cannot create {}: {e}", sdir.display())))?;
        for (c, seeds) in &plan.scatter {
            let mut runs = Vec::new();
            for &seed in seeds {
                say!("tail survey, seed scatter of {}: seed {seed}", c.name());
                let (doc, cpu) = run_case(
                    c.tail_flags(preset, seed),
                    &sdir.join(format!("{}-seed{seed}", c.name())),
                    a.threads,
                    a.quiet,
                    g,
                )?;
                runs.extend(SurveyRow::from_document(*c, &doc, cpu));
            }
            scatter.extend(ScatterCheck::new(&c.name(), &runs));
        }
    }
    if !g.is_root() {
        return Ok(());
    }
    let command = format!(
        "granular tail-survey --preset {} --seed {}{}{} --out {}",
        preset.name(),
        a.seed,
        if a.cases.is_empty() {
            String::new()
        } else {
            format!(" --cases {}", a.cases.join(","))
        },
        if a.scatter_seeds >= 2 {
            format!(
                " --scatter-seeds {} --scatter-cases {}",
                a.scatter_seeds,
                a.scatter_cases.join(",")
            )
        } else {
            String::new()
        },
        a.out.display()
    );
    crate::output::write_json(
        &a.out.join("survey.json"),
        &document(preset, a.seed, &rows, &scatter),
    )?;
    crate::output::write_atomic(
        &a.out.join("README.md"),
        markdown(preset, a.seed, &rows, &scatter, &command).as_bytes(),
    )?;
    for f in granular_plot::survey::figures(&rows) {
        granular_plot::write_figure(&a.out.join(&f.file), &f)?;
    }
    let conv = rows.iter().filter(|r| r.converged).count();
    let within = rows.iter().filter(|r| r.sigmas.abs() < 3.0).count();
    say!(
        "tail survey: {conv} of {} converged, {within} within 3 total errors of the exact theory; {}",
        rows.len(),
        a.out.join("README.md").display()
    );
    for c in &scatter {
        say!(
            "  seed scatter of {}: {} seeds, scatter/stat error = {:.2} ± {:.2}, rms pull against the theory {:.2}",
            c.name,
            c.values.len(),
            c.ratio,
            c.ratio_err,
            c.pull_rms
        );
    }
    Ok(())
}
