//! `granular validate`: runs the validation suite (granular-validation),
//! prints its table and has it write report.md, report.json and the
//! figures ([`granular_validation::render`]).

use crate::error::usage;
use clap::Args;
use granular_validation::render::{table_lines, write_report};
use granular_validation::{case_names, groups, run_suite, Mode, Report, Verdict};
use std::path::{Path, PathBuf};

/// Flags of `granular validate`.
#[derive(Debug, Clone, Args)]
pub struct ValidateArgs {
    /// The CI subset (the default): about 75 CPU-seconds, 1 minute on 2 idle cores, up to 3 on a shared machine.
    #[arg(long, conflicts_with = "full")]
    quick: bool,
    /// Everything at the paper's sizes: about 20 minutes of wall-clock time on 2 cores.
    #[arg(long)]
    full: bool,
    /// Run one case (its group runs at the selected size).
    #[arg(long, value_name = "NAME")]
    case: Option<String>,
    /// Output directory for report.md, report.json and the figures
    /// (default: granular-validate-quick or granular-validate-full in the
    /// current directory, or granular-validate-CASE with --case).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// List the case names and exit.
    #[arg(long)]
    list: bool,
    /// Do not run: re-render report.md and the figures into --out from a
    /// report.json written by an earlier run.
    #[arg(
        long = "from-json",
        value_name = "FILE",
        requires = "out",
        conflicts_with = "case"
    )]
    from_json: Option<PathBuf>,
}

/// Runs `granular validate`. Exit code 1 if a case fails.
pub fn run(a: ValidateArgs) -> anyhow::Result<()> {
    if a.list {
        for n in case_names() {
            say!("{n}");
        }
        return Ok(());
    }
    let mode = if a.full { Mode::Full } else { Mode::Quick };
    if let Some(c) = &a.case {
        if !case_names().contains(&c.as_str()) {
            return Err(usage(format!(
                "unknown --case {c}; cases: {}",
                case_names().join(", ")
            )));
        }
    }
    let dir = a.out.clone().unwrap_or_else(|| {
        PathBuf::from(match &a.case {
            Some(c) => format!("granular-validate-{c}"),
            None if mode == Mode::Full => "granular-validate-full".into(),
            None => "granular-validate-quick".into(),
        })
    });
    if dir.exists() && !dir.is_dir() {
        return Err(usage(format!("--out {}: not a directory", dir.display())));
    }
    let mut report = match &a.from_json {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| usage(format!("--from-json {}: {e}", p.display())))?;
            let mut r: Report = serde_json::from_str(&text).map_err(|e| {
                usage(format!(
                    "--from-json {}: not a validation report ({e})",
                    p.display()
                ))
            })?;
            say!(
                "granular validate: rendering the {} report {} ({} cases, a run of {:.0} s) into {} — no simulation",
                mode_name(r.mode),
                p.display(),
                r.cases.len(),
                r.seconds,
                dir.display()
            );
            // figures added by an earlier rendering are rebuilt below
            for c in &mut r.cases {
                c.figures.retain(|f| f.file != "paper-fig2.png");
            }
            r
        }
        None => {
            create_out(&dir)?;
            say!(
                "granular validate: {} suite{}, output to {}",
                mode_name(mode),
                a.case
                    .as_deref()
                    .map(|c| format!(", case {c}"))
                    .unwrap_or_default(),
                dir.display()
            );
            let total = expected_seconds(mode, a.case.as_deref());
            let pb = progress(total);
            let done = std::sync::Mutex::new(0.0f64);
            let r = run_suite(mode, a.case.as_deref(), &|g| {
                let mut d = done.lock().unwrap_or_else(|e| e.into_inner());
                *d += g.cost(mode);
                pb.set_position((*d).min(total) as u64);
                let line = format!(
                    "  done: {} ({:.0} s)",
                    g.cases.join(", "),
                    pb.elapsed().as_secs_f64()
                );
                if pb.is_hidden() {
                    eprintln!("{line}");
                } else {
                    pb.println(line);
                }
            });
            pb.finish_and_clear();
            r?
        }
    };
    create_out(&dir)?;
    granular_validation::render::combine_fig2(&mut report);
    for line in table_lines(&report) {
        say!("{line}");
    }
    let mut notes = Vec::new();
    if let Some(p) = &a.from_json {
        notes.push(format!(
            "rendered with `granular validate --from-json {}` (no new simulation)",
            p.display()
        ));
    }
    write_report(&mut report, &dir, notes)?;
    say!(
        "report: {} (and report.json, figures)",
        dir.join("report.md").display()
    );
    if report.passed() {
        Ok(())
    } else {
        let failed: Vec<&str> = report
            .cases
            .iter()
            .filter(|c| c.verdict == Verdict::Fail)
            .map(|c| c.name.as_str())
            .collect();
        Err(anyhow::anyhow!("validation failed: {}", failed.join(", ")))
    }
}

fn mode_name(m: Mode) -> &'static str {
    match m {
        Mode::Full => "full",
        Mode::Quick => "quick",
    }
}

/// Creates the output directory (and checks that it is writable).
fn create_out(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| usage(format!("--out {}: cannot create ({e})", dir.display())))?;
    crate::output::check_writable("out", &dir.join("report.md"))
}

/// Expected seconds of the selected groups (their relative costs).
fn expected_seconds(mode: Mode, case: Option<&str>) -> f64 {
    groups()
        .iter()
        .filter(|g| match case {
            Some(c) => g.cases.contains(&c),
            None => mode == Mode::Full || g.quick,
        })
        .map(|g| g.cost(mode))
        .sum()
}

/// The progress bar of a suite run: expected work, elapsed time and ETA.
fn progress(total: f64) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(total.max(1.0) as u64);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "validate [{bar:40}] {percent:>3}% elapsed {elapsed_precise} eta {eta_precise}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    pb.enable_steady_tick(std::time::Duration::from_secs(1));
    pb
}
