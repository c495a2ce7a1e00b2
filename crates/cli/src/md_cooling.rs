//! `granular md-cooling`: the MD cooling study of issue 23 (the Haff
//! deficit split into collision frequency and loss per collision, the
//! pre-collision correlations, the flow modes, L/L_c). The cases, runs,
//! analysis and text are [`granular_studies::md_cooling`]'s; this front end
//! translates flags into a spec, prints the table and writes `README.md`
//! and `md-haff.json` into `--out`.

use crate::usage;
use clap::Args;
use granular_plot::{Figure, Series};
use granular_studies::md_cooling::report::{cause_line, conclusions, markdown, percent};
use granular_studies::md_cooling::{run_study_observed, MdCoolingDocument, MdCoolingSpec, Preset};
use granular_studies::md_cooling::{CaseResult, CoolingCase, Quantity, Start};
use granular_studies::StudyError;
use std::path::PathBuf;
use std::str::FromStr;

/// Flags of `granular md-cooling`.
#[derive(Debug, Clone, Args)]
pub struct MdCoolingArgs {
    /// quick (3 small cases, seconds), reduced (the committed grid of validation/results/md-haff,
    /// ≈ 30 cases) or full (the whole grid of issue 23, hours).
    #[arg(long, default_value = "quick")]
    preset: String,
    /// Output folder (README.md, md-haff.json).
    #[arg(long, default_value = "granular-md-cooling")]
    out: PathBuf,
    /// Only these cases (comma-separated names: the preset's, see --list, or any
    /// d{2|3}-eta{η}-r{r}-L{L/L_c}-{eq|uni}, run with the preset's protocol).
    #[arg(long, value_delimiter = ',')]
    cases: Vec<String>,
    /// Seed of the study (each replica's seed follows from it and the case's name).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (default: all cores). Does not change the result.
    #[arg(long)]
    threads: Option<usize>,
    /// No progress lines on stderr.
    #[arg(long)]
    quiet: bool,
    /// List the cases of the preset (N, L/L_c, replicas) and exit.
    #[arg(long)]
    list: bool,
    /// Rewrite README.md of `--out` from its md-haff.json (no runs).
    #[arg(long)]
    render: bool,
}

/// Runs the command.
pub fn run(a: MdCoolingArgs) -> anyhow::Result<()> {
    if a.render {
        return render(&a);
    }
    let preset = Preset::from_str(&a.preset).map_err(|e| usage(e.to_string()))?;
    let mut spec = MdCoolingSpec::preset(preset);
    spec.protocol.seed = a.seed;
    if !a.cases.is_empty() {
        let all = spec.cases.clone();
        spec.cases = a
            .cases
            .iter()
            .map(|n| {
                // a preset's case, or any case by its name (the preset's protocol)
                all.iter()
                    .find(|c| &c.name() == n)
                    .copied()
                    .map_or_else(|| n.parse::<CoolingCase>(), Ok)
                    .map_err(|e| {
                        usage(format!(
                            "invalid --cases = {n}: {e}; the preset's cases are {}",
                            all.iter().map(|c| c.name()).collect::<Vec<_>>().join(", ")
                        ))
                    })
            })
            .collect::<anyhow::Result<_>>()?;
    }
    spec.validate().map_err(|e| usage(e.to_string()))?;
    if a.list {
        for c in &spec.cases {
            let n = c.particles(&spec.protocol)?;
            let lc = c.critical_length()?;
            println!(
                "{:28} N = {:6}  L/L_c = {:5.2}  L_c = {:8.1}  replicas = {}",
                c.name(),
                n,
                c.side(n) / lc,
                lc,
                spec.protocol.replicas(n)
            );
        }
        return Ok(());
    }
    if a.threads == Some(0) {
        return Err(usage("invalid --threads = 0: need >= 1"));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()?;
    let quiet = a.quiet;
    let names: Vec<String> = spec.cases.iter().map(|c| c.name()).collect();
    let start = std::time::Instant::now();
    std::fs::create_dir_all(&a.out)?;
    let total_cases = spec.cases.len();
    let doc = pool.install(|| {
        run_study_observed(
            &spec,
            &|i, done, total| {
                if !quiet && done == total {
                    eprintln!(
                        "[{:6.0} s] case {}/{} {} done ({total} replicas)",
                        start.elapsed().as_secs_f64(),
                        i + 1,
                        names.len(),
                        names[i]
                    );
                }
            },
            &mut |d| {
                write_files(&a, d, total_cases)
                    .map(|_| ())
                    .map_err(|e| StudyError::Part(e.to_string()))
            },
        )
    })?;
    let (title, _) = write_files(&a, &doc, total_cases)?;
    write_figures(&a.out, &doc)?;
    print_summary(&title, &doc);
    println!("wrote {}/README.md and md-haff.json", a.out.display());
    Ok(())
}

/// The figures of the document: the box scan of d = 2, η = 0.1, r = 0.8
/// (A/A_E and its two factors against L/L_c, with the flow's prediction
/// (1 − f)^{3/2}), and the d = 2 and d = 3 grids (A/A_E against η per r,
/// boxes of L_c/2 where N ≥ 100 allows). Error bars: total errors.
fn figures(doc: &MdCoolingDocument) -> Vec<Figure> {
    let mut scan: Vec<&CaseResult> = doc
        .cases
        .iter()
        .filter(|c| c.name.starts_with("d2-eta0.1-r0.8-") && c.name.ends_with("-eq"))
        .collect();
    scan.sort_by(|a, b| a.box_over_lc.total_cmp(&b.box_over_lc));
    let mut out = Vec::new();
    if scan.len() >= 2 {
        let pts = |f: &dyn Fn(&CaseResult) -> Quantity| -> Vec<(f64, f64, f64)> {
            scan.iter()
                .map(|c| {
                    let q = f(c);
                    (c.box_over_lc, q.value, q.total())
                })
                .collect()
        };
        out.push(Figure {
            file: "md-haff-box.png".into(),
            title: "d = 2, η = 0.1, r = 0.8: A/A_Enskog and its factors against the box".into(),
            x_label: "L / L_c".into(),
            y_label: "ratio to Enskog (measured a2)".into(),
            log_x: true,
            series: vec![
                Series::points_with_errors("A/A_E", pts(&|c| c.cooling.ratio)),
                Series::points_with_errors(
                    "F_ω (collision frequency)",
                    pts(&|c| c.cooling.frequency),
                ),
                Series::points_with_errors("F_loss (loss per collision)", pts(&|c| c.cooling.loss)),
                Series::line(
                    "(1 − f)^(3/2), f the flow-mode energy",
                    scan.iter()
                        .map(|c| (c.box_over_lc, c.cooling.flow_prediction))
                        .collect(),
                ),
            ],
            ..Default::default()
        });
    }
    for dim in [2, 3] {
        let mut series = Vec::new();
        for r in [0.99, 0.9, 0.8, 0.6] {
            let pts: Vec<(f64, f64, f64)> = doc
                .spec
                .cases
                .iter()
                .zip(&doc.cases)
                .filter(|(s, _)| {
                    s.dim == dim
                        && s.restitution == r
                        && s.box_over_lc == 0.5
                        && s.start == Start::Equilibrated
                })
                .map(|(s, c)| {
                    (
                        s.packing_fraction,
                        c.cooling.ratio.value,
                        c.cooling.ratio.total(),
                    )
                })
                .collect();
            if pts.len() >= 2 {
                series.push(Series::points_with_errors(format!("r = {r}"), pts));
            }
        }
        if !series.is_empty() {
            out.push(Figure {
                file: if dim == 2 {
                    "md-haff-grid.png".into()
                } else {
                    "md-haff-grid-d3.png".into()
                },
                title: format!("d = {dim}, L = L_c/2 (N ≥ 100): A/A_Enskog (measured a2)"),
                x_label: "packing fraction η".into(),
                y_label: "A / A_E".into(),
                series,
                ..Default::default()
            });
        }
    }
    out
}

/// The README's list of the figures (appended after the library's text).
fn figure_section(doc: &MdCoolingDocument) -> String {
    let f = figures(doc);
    if f.is_empty() {
        return String::new();
    }
    let mut s = "\n## Figures\n\n".to_string();
    for x in f {
        s += &format!("- [{}]({}): {}\n", x.file, x.file, x.title);
    }
    s
}

fn write_figures(dir: &std::path::Path, doc: &MdCoolingDocument) -> anyhow::Result<()> {
    for f in figures(doc) {
        granular_plot::write_figure(&dir.join(&f.file), &f)?;
    }
    Ok(())
}

/// Rewrites README.md from the JSON of a finished (or partial) study.
fn render(a: &MdCoolingArgs) -> anyhow::Result<()> {
    let path = a.out.join("md-haff.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| usage(format!("--render: cannot read {}: {e}", path.display())))?;
    let bad = |e: serde_json::Error| {
        usage(format!(
            "--render: {} is not the document of an md-cooling study ({e})",
            path.display()
        ))
    };
    let v: serde_json::Value = serde_json::from_str(&text).map_err(bad)?;
    let doc: MdCoolingDocument = serde_json::from_value(v["document"].clone()).map_err(bad)?;
    let command = v["regenerate"]
        .as_str()
        .unwrap_or("granular md-cooling")
        .to_string();
    let planned = v["cases_planned"]
        .as_u64()
        .unwrap_or(doc.cases.len() as u64) as usize;
    let preset = v["preset"].as_str().unwrap_or("?");
    let partial = if doc.cases.len() < planned {
        format!(", partial: {} of {planned} cases", doc.cases.len())
    } else {
        String::new()
    };
    let title = format!(
        "MD cooling against Enskog: the two factors of the Haff deficit ({preset} preset{partial})"
    );
    let scope = scope_of(preset, command.contains(" --cases "));
    std::fs::write(
        a.out.join("README.md"),
        markdown(&doc, &title, &command, &scope) + &figure_section(&doc),
    )?;
    write_figures(&a.out, &doc)?;
    print_summary(&title, &doc);
    Ok(())
}

/// The README's scope sentence: the preset's, or, for cases chosen with
/// `--cases`, what they are run with.
fn scope_of(preset: &str, chosen: bool) -> String {
    if chosen {
        format!(
            "Cases chosen with `--cases` (the list in the command below), run with the {preset} \
             preset's protocol: not the preset's grid."
        )
    } else {
        Preset::from_str(preset)
            .map(|p| p.scope())
            .unwrap_or("")
            .to_string()
    }
}

/// Writes README.md and md-haff.json of the cases done so far (a partial
/// document says so in its title); returns the title and the command.
fn write_files(
    a: &MdCoolingArgs,
    doc: &MdCoolingDocument,
    total_cases: usize,
) -> anyhow::Result<(String, String)> {
    let command = format!(
        "granular md-cooling --preset {} --seed {} --out {}{}",
        a.preset,
        a.seed,
        a.out.display(),
        if a.cases.is_empty() {
            String::new()
        } else {
            format!(" --cases {}", a.cases.join(","))
        }
    );
    let partial = if doc.cases.len() < total_cases {
        format!(", partial: {} of {total_cases} cases", doc.cases.len())
    } else {
        String::new()
    };
    let title = format!(
        "MD cooling against Enskog: the two factors of the Haff deficit ({} preset{partial})",
        a.preset
    );
    let scope = scope_of(&a.preset, !a.cases.is_empty());
    std::fs::write(
        a.out.join("README.md"),
        markdown(doc, &title, &command, &scope) + &figure_section(doc),
    )?;
    let json = serde_json::json!({
        "command": "md-cooling",
        "version": env!("CARGO_PKG_VERSION"),
        "regenerate": command,
        "preset": a.preset,
        "cases_done": doc.cases.len(),
        "cases_planned": total_cases,
        "document": doc,
    });
    std::fs::write(
        a.out.join("md-haff.json"),
        serde_json::to_string_pretty(&json)? + "\n",
    )?;
    Ok((title, command))
}

/// The table and the conclusions on stdout.
fn print_summary(title: &str, doc: &MdCoolingDocument) {
    println!("{title}");
    println!(
        "{:28} {:>6} {:>6} {:>20} {:>18} {:>18} {:>18}",
        "case", "N", "L/L_c", "A/A_E − 1", "F_ω − 1 (χ)", "F_loss − 1", "residual − 1"
    );
    for c in &doc.cases {
        let k = &c.cooling;
        println!(
            "{:28} {:>6} {:>6.2} {:>20} {:>18} {:>18} {:>18}",
            c.name,
            c.particles,
            c.box_over_lc,
            percent(&k.ratio),
            percent(&k.frequency),
            percent(&k.loss),
            percent(&k.residual)
        );
    }
    for c in &doc.cases {
        println!("  {}: {}", c.name, cause_line(c));
    }
    for l in conclusions(doc) {
        println!("- {l}");
    }
}
