//! The tail survey: the asymptote of the high-energy tail of the scaled
//! homogeneous cooling state across the collision model, the dimension and
//! the restitution coefficient, each case a deep `granular tail` run,
//! compared with its exact theory — the hard-sphere A∞ = dβ1/μ2 (exact given
//! the μ2 the run measures, docs/TAILS.md) with its prefactor exponent κ,
//! and the Maxwell model's exponent a = 2s0 (the root of λ_s = sλ1).
//!
//! The cases, their command lines, the rows of the table (from each case's
//! JSON document, the command's public interface) and the survey's own
//! document live here; `granular tail-survey` runs the cases, checkpoints,
//! and writes the files.

pub mod spec;

pub use spec::{SurveyPlan, SurveySpec};

use crate::cooling::Model;
use crate::json::num;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::str::FromStr;

/// How deep and long each case runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SurveyPreset {
    /// Two small cases (tests: seconds).
    Quick,
    /// Every case at the `granular tail --deep` defaults (φ ≈ 10⁻²⁰).
    Standard,
    /// Every case deep: hard spheres `--depth 1e-50` (c = √z ≈ 25), the
    /// Maxwell model `--depth 1e-30`, 2000 sampled collisions per particle.
    Deep,
}

impl FromStr for SurveyPreset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "quick" => Ok(Self::Quick),
            "standard" => Ok(Self::Standard),
            "deep" => Ok(Self::Deep),
            _ => Err(format!(
                "invalid preset = {s}: must be quick, standard or deep"
            )),
        }
    }
}

impl SurveyPreset {
    /// The preset's name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Quick => "quick",
            Self::Standard => "standard",
            Self::Deep => "deep",
        }
    }
}

/// One case: model, dimension, restitution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SurveyCase {
    /// Hard spheres or the Maxwell model.
    pub model: Model,
    /// Spatial dimension.
    pub dim: usize,
    /// Restitution coefficient.
    pub restitution: f64,
}

impl SurveyCase {
    /// The case's name, e.g. `hs-d3-r0.5`, `imm-d2-r0.3`.
    pub fn name(&self) -> String {
        let m = match self.model {
            Model::HardSphere => "hs",
            Model::Maxwell => "imm",
        };
        format!("{m}-d{}-r{}", self.dim, self.restitution)
    }

    /// The flags of the case's `granular tail` run (without the outputs),
    /// reproducible by hand.
    pub fn tail_flags(&self, preset: SurveyPreset, seed: u64) -> Vec<String> {
        let mut f: Vec<String> = vec![
            "--deep".into(),
            "--dim".into(),
            self.dim.to_string(),
            "--restitution".into(),
            self.restitution.to_string(),
            "--model".into(),
            match self.model {
                Model::HardSphere => "hard-sphere".into(),
                Model::Maxwell => "maxwell".into(),
            },
            "--seed".into(),
            seed.to_string(),
        ];
        let extra: &[&str] = match (preset, self.model) {
            (SurveyPreset::Quick, _) => &[
                "--particles",
                "3000",
                "--replicas",
                "2",
                "--collisions",
                "150",
                "--tracers",
                "100",
                "--depth",
                "1e-10",
            ],
            (SurveyPreset::Standard, _) => &[],
            (SurveyPreset::Deep, Model::HardSphere) => {
                &["--depth", "1e-50", "--collisions", "2000"]
            }
            (SurveyPreset::Deep, Model::Maxwell) => &["--depth", "1e-30", "--collisions", "2000"],
        };
        f.extend(extra.iter().map(|s| s.to_string()));
        f
    }
}

/// The cases of a preset: hard spheres d = 2, 3 × r ∈ {0.1, 0.3, 0.5, 0.7,
/// 0.9}, the Maxwell model d = 2, 3 × r ∈ {0.1, 0.3, 0.5, 0.7} (quick: hard
/// spheres and the Maxwell model at d = 3, r = 0.5).
pub fn cases(preset: SurveyPreset) -> Vec<SurveyCase> {
    let c = |model, dim, restitution| SurveyCase {
        model,
        dim,
        restitution,
    };
    if preset == SurveyPreset::Quick {
        return vec![c(Model::HardSphere, 3, 0.5), c(Model::Maxwell, 3, 0.5)];
    }
    let mut v = Vec::new();
    for dim in [2, 3] {
        for r in [0.1, 0.3, 0.5, 0.7, 0.9] {
            v.push(c(Model::HardSphere, dim, r));
        }
    }
    for dim in [2, 3] {
        for r in [0.1, 0.3, 0.5, 0.7] {
            v.push(c(Model::Maxwell, dim, r));
        }
    }
    v
}

/// One row of the table, read from a case's `granular tail` document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurveyRow {
    /// The case.
    pub case: SurveyCase,
    /// The case's name.
    pub name: String,
    /// "beta" (hard spheres) or "a" (Maxwell model).
    pub quantity: String,
    /// The asymptote: value, statistical and systematic error.
    pub value: f64,
    /// Statistical error.
    pub stat_err: f64,
    /// Systematic error.
    pub sys_err: f64,
    /// The `converged` flag.
    pub converged: bool,
    /// The one-line verdict of the asymptote.
    pub summary: String,
    /// The exact theory value (A∞ with the measured μ2; the Maxwell model's
    /// exponent).
    pub theory: f64,
    /// The theory's own error (μ2's; 0 for the Maxwell model).
    pub theory_err: f64,
    /// (value − theory) in units of the total error combined with the
    /// theory's.
    pub sigmas: f64,
    /// value/theory − 1.
    pub relative: f64,
    /// Hard spheres: the measured prefactor exponent κ = −b1 (NaN otherwise).
    pub kappa: f64,
    /// Its error.
    pub kappa_err: f64,
    /// The leading-order theory of κ (docs/TAILS.md).
    pub kappa_theory: f64,
    /// c of the located turning point (NaN if none: then the approach was
    /// not resolved and κ says little).
    pub turning_point_c: f64,
    /// The smallest φ resolved to 10 % and its z.
    pub depth_phi: f64,
    /// z of `depth_phi`.
    pub depth_z: f64,
    /// Largest share of one replica in the deepest resolved decade.
    pub max_replica_share: f64,
    /// Wall-clock seconds of the run.
    pub wall_seconds: f64,
    /// CPU seconds of the run (process user + system time, measured by the
    /// survey; NaN if not measured).
    pub cpu_seconds: f64,
    /// Tracer candidates of the run.
    pub tracer_candidates: f64,
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

impl SurveyRow {
    /// The row of `case` from its `granular tail` document `doc` (None if
    /// the document has no asymptote).
    pub fn from_document(case: SurveyCase, doc: &Value, cpu_seconds: f64) -> Option<Self> {
        let a = &doc["tail"]["asymptote"];
        a.get("value")?;
        let th = &a["theory"];
        let pe = &a["prefactor_exponent"];
        Some(Self {
            case,
            name: case.name(),
            quantity: a["quantity"].as_str().unwrap_or("").into(),
            value: f(&a["value"]),
            stat_err: f(&a["stat_err"]),
            sys_err: f(&a["sys_err"]),
            converged: a["converged"].as_bool().unwrap_or(false),
            summary: a["summary"].as_str().unwrap_or("").into(),
            theory: f(&th["value"]),
            theory_err: f(&th["stderr"]),
            sigmas: f(&th["sigmas"]),
            relative: f(&th["relative"]),
            kappa: f(&pe["measured"]["value"]),
            kappa_err: f(&pe["measured"]["stderr"]),
            kappa_theory: f(&pe["theory"]),
            turning_point_c: f(&a["turning_point_c"]),
            depth_phi: f(&doc["deep"]["min_resolved_phi"]),
            depth_z: f(&doc["deep"]["z_at_min_resolved_phi"]),
            max_replica_share: f(&doc["deep"]["max_replica_share"]),
            wall_seconds: f(&doc["timing"]["wall_seconds"]),
            cpu_seconds,
            tracer_candidates: f(&doc["deep"]["tracers"]["counters"]["candidates"]),
        })
    }

    /// Total error √(stat² + sys²).
    pub fn total_err(&self) -> f64 {
        self.stat_err.hypot(self.sys_err)
    }
}

/// The seed-scatter check of one case's error bar: the asymptote of
/// `seeds` independent runs scatters as their errors say if the ratio of
/// the sample standard deviation to the root-mean-square statistical
/// error is ≈ 1 (its own relative error ≈ 1/√(2(n − 1))).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScatterCheck {
    /// The case's name.
    pub name: String,
    /// The seeds' asymptote values.
    pub values: Vec<f64>,
    /// Their statistical errors.
    pub stat_errs: Vec<f64>,
    /// How many of them were converged.
    pub converged: usize,
    /// The mean value.
    pub mean: f64,
    /// The sample standard deviation.
    pub scatter: f64,
    /// √(mean of stat_err²).
    pub rms_stat_err: f64,
    /// scatter/rms_stat_err.
    pub ratio: f64,
    /// The ratio's own standard error, ratio/√(2(n − 1)).
    pub ratio_err: f64,
    /// √(mean of total_err²) (statistical ⊕ systematic: the error bar).
    pub rms_total_err: f64,
    /// The root mean square of the pulls (value − theory)/(total error ⊕
    /// theory error): ≈ 1 for honest error bars, below 1 for conservative
    /// ones; the exact theory is the truth here.
    pub pull_rms: f64,
}

impl ScatterCheck {
    /// The check of the rows `rows` of one case (≥ 2).
    pub fn new(name: &str, rows: &[SurveyRow]) -> Option<Self> {
        let n = rows.len();
        if n < 2 {
            return None;
        }
        let values: Vec<f64> = rows.iter().map(|r| r.value).collect();
        let stat_errs: Vec<f64> = rows.iter().map(|r| r.stat_err).collect();
        let mean = values.iter().sum::<f64>() / n as f64;
        let scatter =
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        let rms = (stat_errs.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt();
        let ratio = scatter / rms;
        let rms_total = (rows.iter().map(|r| r.total_err().powi(2)).sum::<f64>() / n as f64).sqrt();
        let pull_rms = (rows
            .iter()
            .map(|r| ((r.value - r.theory) / r.total_err().hypot(r.theory_err)).powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt();
        Some(Self {
            rms_total_err: rms_total,
            pull_rms,
            name: name.into(),
            converged: rows.iter().filter(|r| r.converged).count(),
            values,
            stat_errs,
            mean,
            scatter,
            rms_stat_err: rms,
            ratio,
            ratio_err: ratio / (2.0 * (n - 1) as f64).sqrt(),
        })
    }
}

/// The survey's JSON document.
pub fn document(
    preset: SurveyPreset,
    seed: u64,
    rows: &[SurveyRow],
    scatter: &[ScatterCheck],
) -> Value {
    json!({
        "command": "tail-survey",
        "version": env!("CARGO_PKG_VERSION"),
        "preset": preset.name(),
        "seed": seed,
        "rows": rows,
        "seed_scatter": scatter,
        "converged": rows.iter().filter(|r| r.converged).count(),
        "within_3_total_errors": rows.iter().filter(|r| r.sigmas.abs() < 3.0).count(),
        "cases": rows.len(),
        "cpu_seconds": num(rows.iter().map(|r| r.cpu_seconds).filter(|x| x.is_finite()).sum()),
    })
}

/// A number with its error to the error's second significant digit.
fn pm(v: f64, e: f64) -> String {
    if !(v.is_finite() && e.is_finite() && e > 0.0) {
        return if v.is_finite() {
            format!("{v:.4}")
        } else {
            "–".into()
        };
    }
    let digits = (2 - e.log10().floor() as i32 - 1).clamp(0, 6) as usize;
    format!("{v:.digits$} ± {e:.digits$}")
}

/// The survey's table and findings as Markdown (the README of the output
/// folder): one line per case, the seed-scatter checks, and how to rerun.
pub fn markdown(
    preset: SurveyPreset,
    seed: u64,
    rows: &[SurveyRow],
    scatter: &[ScatterCheck],
    command: &str,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# The tail survey ({} preset)\n", preset.name());
    let _ = writeln!(
        s,
        "The asymptote of the high-energy tail of the scaled homogeneous cooling state, from deep \
         `granular tail` runs (weighted tracers split on energy levels), against exact theory: \
         for hard spheres the local slope −d ln f̃/dc is extrapolated in 1/c beyond its turning \
         point to β∞ and compared with A∞ = dβ1/μ2 (exact given the μ2 the run measures; its \
         error is μ2's), with the prefactor exponent κ of f̃ ≈ B c^κ e^(−A c) (κ = −b of the \
         extrapolation β∞ + b/c; theory: the leading-order grazing gain, docs/TAILS.md); for \
         the inelastic Maxwell model the local exponent is extrapolated in 1/c² to a∞ and \
         compared with the exact root a = 2s0 of λ_s = sλ1. σ is the total error (statistical, \
         from the delete-one-block jackknife, ⊕ systematic: the next order, the range and, if \
         not converged, the distance to the deepest window) combined with the theory's. \
         Regenerate with `{command}`; each case's command line, JSON and figure are in `cases/`.\n"
    );
    let _ = writeln!(
        s,
        "| case | q∞ ± stat ± sys | converged | theory | deviation | κ measured | κ theory | depth φ (z) | max replica share | CPU s |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let q = if r.quantity == "a" { "a" } else { "β" };
        let _ = writeln!(
            s,
            "| {} | {q} = {:.4} ± {:.4} ± {:.4} | {} | {} | {:+.2} σ ({:+.2} %) | {} | {} | {:.1e} ({:.0}) | {:.2} | {:.1} |",
            r.name,
            r.value,
            r.stat_err,
            r.sys_err,
            if r.converged { "yes" } else { "no" },
            pm(r.theory, r.theory_err),
            r.sigmas,
            100.0 * r.relative,
            if r.kappa.is_finite() { pm(r.kappa, r.kappa_err) } else { "–".into() },
            if r.kappa_theory.is_finite() { format!("{:.3}", r.kappa_theory) } else { "–".into() },
            r.depth_phi,
            r.depth_z,
            r.max_replica_share,
            r.cpu_seconds
        );
    }
    let conv = rows.iter().filter(|r| r.converged).count();
    let within = rows.iter().filter(|r| r.sigmas.abs() < 3.0).count();
    let conv_within = rows
        .iter()
        .filter(|r| r.converged && r.sigmas.abs() < 3.0)
        .count();
    let _ = writeln!(
        s,
        "\n{conv} of {} cases converged ({conv_within} of them within 3 total errors of the \
         theory); {within} of {} within 3 total errors whatever the flag says.",
        rows.len(),
        rows.len()
    );
    let off: Vec<&SurveyRow> = rows.iter().filter(|r| r.sigmas.abs() >= 3.0).collect();
    if !off.is_empty() {
        let _ = writeln!(s, "\nMore than 3 total errors from the theory:");
        for r in off {
            let _ = writeln!(s, "- {}: {}", r.name, r.summary);
        }
    }
    if !scatter.is_empty() {
        let _ = writeln!(s, "\n## Seed scatter of the error bars\n");
        let _ = writeln!(
            s,
            "Independent runs of one case (seeds after the survey's): the sample standard \
             deviation of q∞ against the root-mean-square statistical error (1 for honest \
             statistical errors; the ratio's own error ≈ 1/√(2(n − 1))), and the root mean \
             square of the pulls (q∞ − theory)/(total error ⊕ theory error) against the exact \
             theory (≈ 1 for honest error bars, < 1 for conservative ones).\n"
        );
        let _ = writeln!(
            s,
            "| case | seeds | converged | mean q∞ | scatter | rms stat error | scatter/stat | rms total error | rms pull |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
        for c in scatter {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.4} | {:.4} | {:.4} | {:.2} ± {:.2} | {:.4} | {:.2} |",
                c.name,
                c.values.len(),
                c.converged,
                c.mean,
                c.scatter,
                c.rms_stat_err,
                c.ratio,
                c.ratio_err,
                c.rms_total_err,
                c.pull_rms
            );
        }
    }
    let _ = writeln!(s, "\n## Cases\n");
    for r in rows {
        let _ = writeln!(
            s,
            "- **{}** (`granular tail {}`): {}",
            r.name,
            r.case.tail_flags(preset, seed).join(" "),
            r.summary
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cases_and_names() {
        let c = cases(SurveyPreset::Standard);
        assert_eq!(c.len(), 18);
        assert_eq!(c[2].name(), "hs-d2-r0.5");
        assert_eq!(c[17].name(), "imm-d3-r0.7");
        assert!("deeper"
            .parse::<SurveyPreset>()
            .unwrap_err()
            .contains("preset"));
        let flags = c[2].tail_flags(SurveyPreset::Deep, 5).join(" ");
        assert!(flags.contains("--depth 1e-50"), "{flags}");
    }
}
