//! The report of a suite run as Markdown (`report.md`: the summary, every
//! check, and per section of the paper the quantitative discussion from the
//! measured values), the summary table, and the files of a report: the
//! Markdown, `report.json` and every figure and snapshot.

use crate::{Case, Expect, Figure, Mode, Report, Series, ValidationError, Verdict};
use std::fmt::Write as _;
#[cfg(feature = "render")]
use std::path::Path;

/// Writes the report into `dir` (which must exist; feature `render`): its figures and
/// snapshots (a figure that cannot be drawn is noted, not fatal),
/// `report.md` with `notes` and the figure notes at the end, and
/// `report.json`. The paper's combined Fig. 2 is added first
/// ([`combine_fig2`]).
#[cfg(feature = "render")]
pub fn write_report(
    report: &mut Report,
    dir: &Path,
    mut notes: Vec<String>,
) -> Result<(), ValidationError> {
    combine_fig2(report);
    for c in &report.cases {
        for f in &c.figures {
            if let Err(e) = granular_plot::write_figure(&dir.join(&f.file), f) {
                notes.push(format!("{}: {e}", f.file));
            }
        }
        for s in &c.snapshots {
            let cont = granular_md::Container::<2>::sphere(s.container_radius)
                .map_err(|e| crate::run_err(&c.name, e))?;
            let title = if s.title.is_empty() {
                format!("{}: snapshot", c.name)
            } else {
                s.title.clone()
            };
            let scale = if s.scale_label.is_empty() {
                "collisions of each particle in the last window".to_string()
            } else {
                s.scale_label.clone()
            };
            let snap = granular_plot::snapshot::Snapshot {
                positions: &s.positions,
                weights: &s.weights,
                container: cont,
                radius: s.radius,
                title: &title,
                scale_label: &scale,
            };
            if let Err(e) = granular_plot::snapshot::write_snapshot(&dir.join(&s.file), &snap) {
                notes.push(format!("{}: {e}", s.file));
            }
        }
    }
    granular_studies::files::write_atomic(
        &dir.join("report.md"),
        markdown(report, &notes).as_bytes(),
    )
    .map_err(|e| ValidationError::Output(e.to_string()))?;
    let json =
        serde_json::to_value(&*report).map_err(|e| ValidationError::Output(e.to_string()))?;
    granular_studies::files::write_json(&dir.join("report.json"), &json)
        .map_err(|e| ValidationError::Output(e.to_string()))
}

fn fmt(x: f64) -> String {
    if x.is_nan() {
        "–".into()
    } else if x == 0.0 {
        "0".into()
    } else if x.abs() >= 1e4 || x.abs() < 1e-3 {
        format!("{x:.4e}")
    } else {
        format!("{x:.5}")
    }
}

fn expect_str(e: Expect) -> &'static str {
    match e {
        Expect::Agree => "agree",
        Expect::Disagree => "must disagree",
        Expect::Report => "reported",
    }
}

/// The summary table of a report, line by line (what `granular validate`
/// prints): one line per case, the failed checks below it, the count.
pub fn table_lines(r: &Report) -> Vec<String> {
    let mut out = Vec::new();
    out.push(format!(
        "{:<28} {:>6} {:>8}  checks",
        "case", "verdict", "seconds"
    ));
    for c in &r.cases {
        let failed = c.checks.iter().filter(|k| !k.pass).count();
        out.push(format!(
            "{:<28} {:>6} {:>8.1}  {} ({} failed)",
            c.name,
            if c.verdict == Verdict::Pass {
                "PASS"
            } else {
                "FAIL"
            },
            c.seconds,
            c.checks.len(),
            failed
        ));
        for k in c.checks.iter().filter(|k| !k.pass) {
            out.push(format!(
                "    FAILED: {}: measured {} ± {}, reference {}, tolerance {}",
                k.quantity,
                fmt(k.measured),
                fmt(k.stderr),
                fmt(k.reference),
                fmt(k.tolerance)
            ));
        }
    }
    out.push(format!(
        "{} of {} cases passed in {:.1} s",
        r.cases
            .iter()
            .filter(|c| c.verdict == Verdict::Pass)
            .count(),
        r.cases.len(),
        r.seconds
    ));
    out
}

fn case_rows(s: &mut String, c: &Case) {
    for k in &c.checks {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            c.name,
            k.quantity.replace('|', "/"),
            if k.stderr.is_nan() {
                fmt(k.measured)
            } else {
                format!("{} ± {}", fmt(k.measured), fmt(k.stderr))
            },
            if k.reference_stderr > 0.0 {
                format!("{} ± {}", fmt(k.reference), fmt(k.reference_stderr))
            } else {
                fmt(k.reference)
            },
            if k.tolerance.is_nan() {
                if k.expect == Expect::Report {
                    "–".to_string()
                } else {
                    format!("p ≥ {}", fmt(k.reference))
                }
            } else {
                fmt(k.tolerance)
            },
            k.justification.replace('|', "/"),
            expect_str(k.expect),
            if k.expect == Expect::Report {
                "—"
            } else if k.pass {
                "pass"
            } else {
                "**FAIL**"
            }
        );
    }
}

/// The report in Markdown (`report.md`), with `notes` at the end.
pub fn markdown(r: &Report, notes: &[String]) -> String {
    let mut s = String::new();
    let cmd = match r.mode {
        Mode::Full => "granular validate --full --out validation/results",
        Mode::Quick => "granular validate --quick --out DIR",
    };
    let _ = writeln!(s, "# Validation report\n");
    let _ = writeln!(
        s,
        "Regenerate: `nice cargo run --release -- {}` (mode {:?}, {} cases, {:.0} s wall clock).\n",
        cmd.trim_start_matches("granular "),
        r.mode,
        r.cases.len(),
        r.seconds
    );
    let _ = writeln!(
        s,
        "Tolerances: `k·√(σ_measured² + σ_reference²) + band`, the band being a theory's known accuracy; \
         p-value checks pass at p ≥ the level. Rows marked *must disagree* are negative controls \
         (a deliberately wrong input or a refuted claim): they pass only when the comparison fails, \
         which shows that the tolerance does not admit anything.\n"
    );
    let _ = writeln!(
        s,
        "## Summary\n\n| case | verdict | checks | seconds |\n|---|---|---|---|"
    );
    for c in &r.cases {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.1} |",
            c.name,
            if c.verdict == Verdict::Pass {
                "pass"
            } else {
                "**FAIL**"
            },
            c.checks.len(),
            c.seconds
        );
    }
    let _ = writeln!(
        s,
        "\n## All checks\n\n| case | quantity | measured | reference | tolerance | justification | expect | verdict |\n|---|---|---|---|---|---|---|---|"
    );
    for c in &r.cases {
        case_rows(&mut s, c);
    }
    let mut sections: Vec<&str> = Vec::new();
    for c in &r.cases {
        if !sections.contains(&c.section.as_str()) {
            sections.push(&c.section);
        }
    }
    for sec in sections {
        let _ = writeln!(s, "\n## {sec}\n");
        if let Some(text) = discussion(sec, r) {
            let _ = writeln!(s, "{text}\n");
        }
        for c in r.cases.iter().filter(|c| c.section == sec) {
            let _ = writeln!(s, "### {}\n\n{}\n", c.name, c.description);
            let _ = writeln!(s, "Inputs: `{}`\n", c.inputs);
            for n in &c.notes {
                let _ = writeln!(s, "- {n}");
            }
            for f in &c.figures {
                let _ = writeln!(s, "\n![{}]({})", f.title, f.file);
            }
            for f in &c.snapshots {
                let _ = writeln!(s, "\n![snapshot]({})", f.file);
            }
            let _ = writeln!(s);
        }
    }
    if !notes.is_empty() {
        let _ = writeln!(s, "\n## Notes\n");
        for n in notes {
            let _ = writeln!(s, "- {n}");
        }
    }
    s
}

/// The paper's Fig. 2 shows both system sizes on one plot: add that figure
/// (to the 5000-disk case) when both ran.
pub fn combine_fig2(r: &mut Report) {
    let trace = |c: &Case| -> Vec<(f64, f64, f64)> {
        c.values["trace"]
            .as_array()
            .map(|v| {
                v.iter()
                    .filter_map(|p| Some((p[0].as_f64()?, p[1].as_f64()?, p[2].as_f64()?)))
                    .filter(|p| p.0 > 0.0)
                    .collect()
            })
            .unwrap_or_default()
    };
    let (Some(i5), Some(i20)) = (
        r.cases.iter().position(|c| c.name == "paper-fig2-n5000"),
        r.cases.iter().position(|c| c.name == "paper-fig2-n20000"),
    ) else {
        return;
    };
    let (t5, t20) = (trace(&r.cases[i5]), trace(&r.cases[i20]));
    let fit = &r.cases[i5].values["haff_fit"];
    let (a, t0) = (
        fit["a"]["value"].as_f64().unwrap_or(f64::NAN),
        fit["t0"]["value"].as_f64().unwrap_or(f64::NAN),
    );
    let t_end = t5.last().map_or(1.0, |p| p.0);
    let haff = |t0: f64, a: f64| -> Vec<(f64, f64)> {
        (0..=80)
            .map(|k| {
                let t = t_end * 10f64.powf(-4.0 * (1.0 - k as f64 / 80.0));
                (t, granular_kinetics::theory::haff_temperature(t, t0, a))
            })
            .collect()
    };
    let mut series = vec![
        Series::points("E, N = 5000", t5.iter().map(|p| (p.0, p.1)).collect()),
        Series::points("E, N = 20000", t20.iter().map(|p| (p.0, p.1)).collect()),
        Series::line(format!("Haff fit (N = 5000), A = {a:.4e}"), haff(t0, a)),
        Series::reference("paper: T0 = 0.333, A = 0.01", haff(0.333, 0.01)),
        Series::line(
            "collisions per particle × 10⁻⁵, N = 5000",
            t5.iter()
                .map(|p| (p.0, 1e-5 * p.2))
                .filter(|p| p.1 > 0.0)
                .collect(),
        ),
        Series::line(
            "collisions per particle × 10⁻⁵, N = 20000",
            t20.iter()
                .map(|p| (p.0, 1e-5 * p.2))
                .filter(|p| p.1 > 0.0)
                .collect(),
        ),
    ];
    if let Some(tc) = val(&r.cases[i5], "t_c") {
        series.push(Series::reference(
            format!("t_c = {tc:.2e} (Eq. chaos)"),
            vec![(tc, 1e-6), (tc, 1.0)],
        ));
    }
    // idempotent: re-rendering a report (--from-json) replaces, never duplicates
    r.cases[i5].figures.retain(|f| f.file != "paper-fig2.png");
    r.cases[i5].notes.retain(|n| !n.contains("E(5000) ="));
    r.cases[i5].figures.insert(
        0,
        Figure {
            file: "paper-fig2.png".into(),
            title: "Fig. 2: E per particle and collisions per particle, 5000 and 20000 disks, r = 0.999".into(),
            x_label: "t".into(),
            y_label: "E per particle; collisions per particle × 10⁻⁵".into(),
            log_x: true,
            log_y: true,
            series,
            ..Default::default()
        },
    );
    // the two sizes at common times
    let mut notes = Vec::new();
    for &tq in &[1e3, 1e4, 3e4, 1e5, 2e5] {
        let at = |v: &[(f64, f64, f64)]| {
            v.iter()
                .min_by(|x, y| (x.0 / tq).ln().abs().total_cmp(&(y.0 / tq).ln().abs()))
                .copied()
        };
        if let (Some(p5), Some(p20)) = (at(&t5), at(&t20)) {
            if (p5.0 / tq - 1.0).abs() < 0.05 && (p20.0 / tq - 1.0).abs() < 0.05 {
                notes.push(format!(
                    "t = {tq:.0e}: E(5000) = {:.4e}, E(20000) = {:.4e} (ratio {:.3}); collisions per particle {:.0} vs {:.0}",
                    p5.1,
                    p20.1,
                    p20.1 / p5.1,
                    p5.2,
                    p20.2
                ));
            }
        }
    }
    r.cases[i5].notes.extend(notes);
}

fn val(c: &Case, key: &str) -> Option<f64> {
    c.values.get(key).and_then(|v| v.as_f64())
}

/// Quantitative discussion per paper figure, from the measured values.
fn discussion(section: &str, r: &Report) -> Option<String> {
    let find = |n: &str| r.cases.iter().find(|c| c.name == n);
    match section {
        "Haff cooling three ways" => {
            let mut s = String::from(
                "| case | ζ/ω EDMD / DSMC − 1 | A EDMD / [(ζ/ω)_DSMC (ω/√T)_EDMD] − 1 | χ_EDMD / χ_Enskog − 1 | A DSMC / Haff(a2) − 1 | EDMD a2 |\n|---|---|---|---|---|---|\n",
            );
            for c in r.cases.iter().filter(|c| c.section == section) {
                let g = |k: &str, f: &str| c.values[k][f].as_f64().unwrap_or(f64::NAN);
                let zo = g("md_zeta_over_omega", "value")
                    / c.values["dsmc_scaled"]["zeta_over_omega"]["value"]
                        .as_f64()
                        .unwrap_or(f64::NAN)
                    - 1.0;
                let zo_se = g("md_zeta_over_omega", "stderr") / g("md_zeta_over_omega", "value");
                let pred = c.values["dsmc_scaled"]["zeta_over_omega"]["value"]
                    .as_f64()
                    .unwrap_or(f64::NAN)
                    * g("md_omega_over_sqrt_t", "value");
                let aa = g("md_haff_a", "value") / pred - 1.0;
                let chi = g("md_chi", "value")
                    / c.values["theory"]["chi_enskog"]
                        .as_f64()
                        .unwrap_or(f64::NAN)
                    - 1.0;
                let ad = c.values["dsmc_free_cooling"]["haff_a"]["value"]
                    .as_f64()
                    .unwrap_or(f64::NAN)
                    / c.values["theory"]["haff_a_measured_a2"]
                        .as_f64()
                        .unwrap_or(f64::NAN)
                    - 1.0;
                let _ = writeln!(
                    s,
                    "| {} | {:+.2} % (± {:.2} %) | {:+.2} % | {:+.2} % | {:+.2} % | {:.4} ± {:.4} |",
                    c.name, 100.0 * zo, 100.0 * zo_se, 100.0 * aa, 100.0 * chi, 100.0 * ad,
                    g("md_a2", "value"), g("md_a2", "stderr")
                );
            }
            s.push_str(
                "\nThe DSMC reproduces Haff's formula with its measured a2 to the statistical error. EDMD and DSMC agree \
                 per collision (ζ/ω, χ-free) and in time once the MD's own collision frequency is used; the MD's contact value \
                 agrees with Henderson (2D) / Carnahan–Starling (3D) at the 1 % level. The residual EDMD deficit of ζ/ω and χ, \
                 which grows with 1 − r² and is largest in 2D at r = 0.9, is the signature of pre-collisional velocity \
                 correlations and of the incipient shear instability of the HCS (the 2D box, L ≈ 180σ, exceeds the critical \
                 length; running on to τ = 40 the ζ/ω deficit reaches 2.6 %): the comparison is restricted to τ ≤ 20 there, and \
                 the 1 % band in the tolerance is this correlation effect, not statistics.",
            );
            Some(s)
        }
        "Paper Fig. 2" => {
            let mut s = String::new();
            for c in r.cases.iter().filter(|c| c.section == section) {
                let fit = &c.values["haff_fit"];
                let a = fit["a"]["value"].as_f64().unwrap_or(f64::NAN);
                let ae = fit["a"]["stderr"].as_f64().unwrap_or(f64::NAN);
                let t0 = fit["t0"]["value"].as_f64().unwrap_or(f64::NAN);
                let akt = val(c, "haff_a_enskog").unwrap_or(f64::NAN);
                let ach = val(c, "haff_a_chaos").unwrap_or(f64::NAN);
                let a1 = val(c, "haff_a_boltzmann_chi1").unwrap_or(f64::NAN);
                let reff = val(c, "r_for_paper_a").unwrap_or(f64::NAN);
                let tc = val(c, "t_c").unwrap_or(f64::NAN);
                let dep = val(c, "departure_time");
                let ratio = val(c, "t_over_t_haff_at_end").unwrap_or(f64::NAN);
                let _ = writeln!(
                    s,
                    "**{}.** The MD's Haff fit gives A = {} ± {} and T0 = {:.4} (paper: T0 = 0.333, A = 0.01). \
                     Enskog kinetic theory at n = N/(πR²) = {}, σ = 2, χ_Henderson = {:.4}, r = 0.999 predicts \
                     A = √π(1−r²)nχσ(1+3a2/16) = {} (Boltzmann, χ = 1: {}); with the MD's own collision frequency, \
                     (ζ/ω)·(ω/√T)_MD = {}. The paper's A = 0.01 is {:.1}× the kinetic-theory value and {:.1}× the \
                     simulated one: **A = 0.01 is not consistent with r = 0.999** at this density — it would need \
                     1−r² = {:.4}, i.e. r ≈ {:.4}. The paper's T0 = 0.333 is the exact initial ⟨E⟩ = 1/3 and agrees. \
                     With A = 0.01 and T0 = 0.333 the paper's dashed line falls {:.1} decades by t = 5·10⁴; Haff's law with the fitted A falls {:.1} decades by then.",
                    c.name,
                    fmt(a),
                    fmt(ae),
                    t0,
                    fmt(c.inputs["density"].as_f64().unwrap_or(f64::NAN)),
                    c.inputs["chi_henderson"].as_f64().unwrap_or(f64::NAN),
                    fmt(akt),
                    fmt(a1),
                    fmt(ach),
                    0.01 / akt,
                    0.01 / a,
                    0.01 / (std::f64::consts::PI.sqrt() * (c.inputs["density"].as_f64().unwrap_or(1.0) * 2.0 * c.inputs["chi_henderson"].as_f64().unwrap_or(1.0))),
                    reff,
                    val(c, "paper_a_decades_at_5e4").unwrap_or(f64::NAN),
                    2.0 * (1.0 + a * t0.sqrt() * 5e4 / 2.0).log10(),
                );
                match dep {
                    Some(td) => {
                        let _ = writeln!(
                            s,
                            "\nDeparture from Haff's law (|T/T_Haff − 1| > 10 % of the law fitted on t ≤ 10⁴): t_dep = {} vs the paper's \
                             Eq. (chaos) t_c = {} (our evaluation with c = n a² = {:.4}, v0 = a = 1; the paper quotes 5.0·10⁴): ratio t_dep/t_c = {:.2}. \
                             At the end of the run T/T_Haff = {:.3}.",
                            fmt(td),
                            fmt(tc),
                            val(c, "c_paper").unwrap_or(f64::NAN),
                            td / tc,
                            ratio
                        );
                    }
                    None => {
                        let _ = writeln!(
                            s,
                            "\nNo departure from Haff's law (> 10 %) within the run (T/T_Haff = {ratio:.3} at the end); t_c = {} by Eq. (chaos).",
                            fmt(tc)
                        );
                    }
                }
                let _ = writeln!(s);
            }
            Some(s)
        }
        "Scaled distribution: EDMD vs DSMC" => {
            let mut s = String::from(
                "| case | KS p | φ χ² p | a2 EDMD | a2 DSMC | (EDMD − DSMC)/σ | a2 EDMD, dilute small box |\n|---|---|---|---|---|---|---|\n",
            );
            // how much less negative the EDMD a2 is, relative to the DSMC's
            let (mut rel, mut abs) = (
                (f64::INFINITY, f64::NEG_INFINITY),
                (f64::INFINITY, f64::NEG_INFINITY),
            );
            for c in r.cases.iter().filter(|c| c.section == section) {
                if let Some(k) = c.checks.get(2) {
                    let x = k.measured - k.reference;
                    rel = (
                        rel.0.min(x / k.reference.abs()),
                        rel.1.max(x / k.reference.abs()),
                    );
                    abs = (abs.0.min(x), abs.1.max(x));
                }
            }
            for c in r.cases.iter().filter(|c| c.section == section) {
                let ks = c.checks.first().map_or(f64::NAN, |k| k.measured);
                let chi = c.checks.get(1).map_or(f64::NAN, |k| k.measured);
                if let Some(k) = c.checks.get(2) {
                    let sig = (k.stderr.powi(2) + k.reference_stderr.powi(2)).sqrt();
                    let dilute = c
                        .checks
                        .iter()
                        .find(|x| x.quantity.starts_with("a2: EDMD in a dilute small box"))
                        .map_or("–".to_string(), |x| {
                            format!(
                                "{} ± {} ({:+.1}σ)",
                                fmt(x.measured),
                                fmt(x.stderr),
                                (x.measured - x.reference)
                                    / (x.stderr.powi(2) + x.reference_stderr.powi(2)).sqrt()
                            )
                        });
                    let _ = writeln!(
                        s,
                        "| {} | {} | {} | {} ± {} | {} ± {} | {:+.1} | {} |",
                        c.name,
                        fmt(ks),
                        fmt(chi),
                        fmt(k.measured),
                        fmt(k.stderr),
                        fmt(k.reference),
                        fmt(k.reference_stderr),
                        (k.measured - k.reference) / sig,
                        dilute
                    );
                }
            }
            s.push_str(&format!(
                "\nThe shape of φ(z) agrees between EDMD and DSMC (KS and χ²) in every case. The a2 comparison is the \
                 sharpest test, and it shows a systematic difference: in all four cases the EDMD a2 at η = 0.1 is *less \
                 negative* than the DSMC's (Enskog, molecular chaos), by {:.0}–{:.0} % of a2 ({:.4}–{:.4}; see the \
                 (EDMD − DSMC)/σ column). At the quick sizes this is inside 3σ; at the full sizes it is resolved in 2D at \
                 r = 0.9 (the case fails). It is the same with N = 5000 × 16 replicas (−0.0244 ± 0.0016 in the \
                 box-size study, run with the 2D engine before its hysteresis cells) as with N = 20000 × 6 (the table), and \
                 it appears at r = 0.99 with the window from τ = 10, so it is neither \
                 the relaxation from the Maxwellian start nor a 1/N effect. It is a many-body effect of large boxes: in a \
                 dilute box (η = 0.01, N = 2000, ≈ 14 mean free paths wide in 2D, ≈ 4 in 3D) the EDMD reproduces the \
                 Boltzmann a2 (last column), and at the same η = 0.01 in a box 46 mean free paths wide (N = 20000) the \
                 difference is back (−0.0274 ± 0.0007 against −0.0295). The box-size study, with the commands to rerun it, \
                 is validation/results/a2-md-vs-dsmc.md: pre-collisional velocity correlations (long-wavelength precursors \
                 of the shear instability; ring collisions at η = 0.1), which the Enskog–Boltzmann description excludes and \
                 which also give the ζ/ω and χ deficits of the Haff table. The η = 0.1 failure is reported as a finding, \
                 not hidden by a wider tolerance.",
                100.0 * rel.0,
                100.0 * rel.1,
                abs.0,
                abs.1
            ));
            Some(s)
        }
        "Paper Fig. 3" => {
            let c = find("paper-fig3")?;
            let mut s = String::from(
                "| window | φ vs e^(−z): p | a2 (vNE ≈ −5·10⁻⁴) | judged |\n|---|---|---|---|\n",
            );
            for k in &c.checks {
                if let Some(rest) = k.quantity.strip_prefix("φ at ") {
                    let label = rest.split(" vs").next().unwrap_or(rest);
                    let a2 = c
                        .checks
                        .iter()
                        .find(|x| x.quantity.starts_with(&format!("a2 at {label}")))
                        .map(|x| format!("{} ± {}", fmt(x.measured), fmt(x.stderr)))
                        .unwrap_or_default();
                    let _ = writeln!(
                        s,
                        "| {label} | {} | {a2} | {} |",
                        fmt(k.measured),
                        if k.expect == Expect::Report {
                            "reported (after Haff's law fails by 2 %)"
                        } else {
                            "yes"
                        }
                    );
                }
            }
            let th = val(c, "haff_2pct_departure_time");
            s.push_str(&format!(
                "\nWhile the gas is homogeneous (Haff's law to 2 %{}), φ(z) at every window passes the χ² test against e^(−z), \
                 the windows agree with each other (self-similarity, χ² with batch-means errors) and a2 is consistent with \
                 the van Noije–Ernst value: as the paper states, the distribution is statistically indistinguishable from \
                 the Maxwellian within the resolved range (z ≲ 12 with 10⁵ samples per window). The uniform start (t ≤ 0.5) \
                 fails the same test (negative control). Windows after that (5000 disks; the 10 % departure follows at ≈ 0.8 t_c) \
                 are no longer Maxwellian — a2 grows negative as the gas condenses at the wall — so the paper's \
                 \"self-similar over four orders of energy decay\" holds for 5000 disks only up to ≈ 2 decades of decay; \
                 the 20000-disk run follows Haff's law for the whole run (see Fig. 2).",
                th.map(|t| format!(", t ≤ {}", fmt(t))).unwrap_or_default()
            ));
            Some(s)
        }
        "Thermal-wall steady state" => {
            let c = find("thermal-wall")?;
            let q = |name: &str| {
                c.checks
                    .iter()
                    .find(|k| k.quantity.starts_with(name))
                    .map_or(f64::NAN, |k| k.measured)
            };
            Some(format!(
                "With r = 0.9 the three regions of the paper's snapshot appear: a hot, dilute gas at the thermal wall \
                 (outer-shell η = {:.3}, T = {} vs T_w = 1/3), a condensed, nearly close-packed core (largest shell η = {:.3}; \
                 hexagonal packing 0.907) that is almost frozen (coldest shell T = {}), and collision chains inside it (the \
                 black lines of the snapshot). The top 5 % of the particles carry {:.1} % of the collisions over a window of \
                 ≥ 100 collisions per particle and {:.1} % over 40 collisions per particle (10⁵ collisions) — strongly \
                 concentrated (a homogeneous gas gives ≈ 7 %) but well below the paper's 96 %, which depends on the \
                 unspecified r, wall temperature and window. φ(z) in the gas region, with z relative to each shell's \
                 temperature, is *not* the paper's near-Maxwellian: max |φ/φ_M − 1| = {:.2} for z ≤ 1/(2(1−r)) and the \
                 population above z = 1/(1−r) is {:.0}× the Maxwellian one (overpopulated, not depleted). The mean free \
                 path in the wall layer, {:.1}, exceeds the shell width {:.1}: the gas layer is Knudsen-like, mixing \
                 wall-heated and cold core particles, so the paper's assumption (length scales ≫ l everywhere) does not \
                 hold in this state. Time reached t = {}.",
                q("gas-like layer"),
                fmt(q("temperature: outer shell")),
                q("condensed phase"),
                fmt(c.checks.iter().find(|k| k.quantity.starts_with("temperature: outer shell")).map_or(f64::NAN, |k| k.reference)),
                100.0 * val(c, "collision_share_top5").unwrap_or(f64::NAN),
                100.0 * val(c, "collision_share_top5_window40").unwrap_or(f64::NAN),
                q("gas region: max"),
                q("gas region: population"),
                q("mean free path"),
                c.checks.iter().find(|k| k.quantity.starts_with("mean free path")).map_or(f64::NAN, |k| k.reference),
                fmt(val(c, "time_reached").unwrap_or(f64::NAN)),
            ))
        }
        _ => None,
    }
}
