//! # granular-validation
//!
//! The project's solvers held against each other and against exact results,
//! and the experiments of Esipov & Pöschel (1997) reproduced: a suite of
//! named [`Case`]s, each with its inputs, the quantities compared
//! ([`Check`]s), a tolerance with its justification, the measured values and
//! a verdict. Conventions: docs/CONVENTIONS.md (T = m⟨|v|²⟩/d, z = E/T, A of
//! dT/dt = −A T^{3/2}).
//!
//! - [`haff`]: Haff cooling three ways (DSMC free cooling, the Haff formula
//!   with the measured a2, EDMD in a periodic box; d = 2, 3, r = 0.99, 0.9) and
//!   the scaled distribution φ(z) of EDMD vs DSMC;
//! - [`paper`]: the paper's Fig. 2 (energy decay, Haff fit, departure time vs
//!   t_c), Fig. 3 (collapse of φ(z)) and the thermal-wall snapshot;
//! - [`wall_scan`]: the thermal-wall steady state against r: the collision
//!   share of the top 5 % (the paper's 96 %), chain lengths and life times;
//! - [`exact`]: inelastic Maxwell model, elastic Maxwellian, white-noise
//!   energy balance.
//!
//! Every check compares a measured value with a reference at a stated
//! tolerance, `k·σ_combined + theory band`. Negative controls
//! ([`Expect::Disagree`]) feed a deliberately wrong input (e.g. the r = 0.8
//! theory for an r = 0.9 run) and must fail; their verdict is "pass" when
//! they do — proof that the tolerance is not loose enough to admit anything.
//!
//! The cases compute and never print; their figures are data ([`Figure`],
//! [`SnapshotData`] of granular-plot). [`render`] makes the report of a run:
//! `report.md` with the discussion of every section, `report.json` and the
//! figures, written into a folder.
//!
//! ```no_run
//! use granular_validation::{run_suite, Mode};
//! let report = run_suite(Mode::Quick, None, &|_| {}).unwrap();
//! assert!(report.passed());
//! ```

#![warn(missing_docs)]

pub mod exact;
pub mod haff;
pub mod paper;
pub mod render;
pub mod wall_scan;

pub use granular_plot::{Figure, Series, SnapshotData};

use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Errors of the validation suite (a case that cannot run, not a failed check).
#[derive(Debug, thiserror::Error)]
pub enum ValidationError {
    /// No case of that name.
    #[error("unknown case {0:?} (see `granular validate --list`)")]
    UnknownCase(String),
    /// A solver or an analysis failed.
    #[error("case {case}: {message}")]
    Run {
        /// The case.
        case: String,
        /// What failed.
        message: String,
    },
    /// The report could not be written.
    #[error("{0}")]
    Output(String),
}

/// Shorthand for a case error.
pub(crate) fn run_err(case: &str, e: impl std::fmt::Display) -> ValidationError {
    ValidationError::Run {
        case: case.to_string(),
        message: e.to_string(),
    }
}

/// Quick (the CI subset: ≈ 75 CPU-seconds, 1 minute on 2 idle cores, up to 3
/// on a shared machine) or full (the paper's sizes: ≈ 20 minutes on 2 cores).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The CI subset.
    Quick,
    /// Everything at the paper's sizes.
    Full,
}

/// What a check expects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Expect {
    /// Measured and reference agree within the tolerance.
    Agree,
    /// A negative control or a refuted claim: they must disagree.
    Disagree,
    /// Reported only (no verdict), e.g. a quantity without a sharp reference.
    Report,
}

/// One comparison of a case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// What is compared.
    pub quantity: String,
    /// Measured value.
    #[serde(deserialize_with = "granular_similarity::estimate::f64_or_nan")]
    pub measured: f64,
    /// Its standard error (NaN if none).
    #[serde(deserialize_with = "granular_similarity::estimate::f64_or_nan")]
    pub stderr: f64,
    /// Reference value (theory, other solver, the paper).
    #[serde(deserialize_with = "granular_similarity::estimate::f64_or_nan")]
    pub reference: f64,
    /// Standard error of the reference (0 for exact theory).
    #[serde(deserialize_with = "granular_similarity::estimate::f64_or_nan")]
    pub reference_stderr: f64,
    /// Allowed |measured − reference|.
    #[serde(deserialize_with = "granular_similarity::estimate::f64_or_nan")]
    pub tolerance: f64,
    /// Where the tolerance comes from.
    pub justification: String,
    /// What the check expects.
    pub expect: Expect,
    /// |measured − reference| ≤ tolerance.
    pub within: bool,
    /// Verdict: within == (expect == Agree); always true for Report.
    pub pass: bool,
}

impl Check {
    /// A check with tolerance `k·√(σ_m² + σ_ref²) + band` (band absolute).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        quantity: impl Into<String>,
        measured: f64,
        stderr: f64,
        reference: f64,
        reference_stderr: f64,
        k_sigma: f64,
        band: f64,
        justification: impl Into<String>,
        expect: Expect,
    ) -> Self {
        let s = |x: f64| if x.is_finite() { x } else { 0.0 };
        let tolerance = k_sigma * (s(stderr).powi(2) + s(reference_stderr).powi(2)).sqrt() + band;
        Self::with_tolerance(
            quantity,
            measured,
            stderr,
            reference,
            reference_stderr,
            tolerance,
            justification,
            expect,
        )
    }

    /// A check with an explicit tolerance.
    #[allow(clippy::too_many_arguments)]
    pub fn with_tolerance(
        quantity: impl Into<String>,
        measured: f64,
        stderr: f64,
        reference: f64,
        reference_stderr: f64,
        tolerance: f64,
        justification: impl Into<String>,
        expect: Expect,
    ) -> Self {
        let within = (measured - reference).abs() <= tolerance;
        let pass = match expect {
            Expect::Agree => within,
            Expect::Disagree => !within && measured.is_finite(),
            Expect::Report => true,
        };
        Self {
            quantity: quantity.into(),
            measured,
            stderr,
            reference,
            reference_stderr,
            tolerance,
            justification: justification.into(),
            expect,
            within,
            pass,
        }
    }

    /// A statistical test: passes (Agree) if p ≥ alpha.
    pub fn p_value(
        quantity: impl Into<String>,
        p: f64,
        alpha: f64,
        justification: impl Into<String>,
        expect: Expect,
    ) -> Self {
        let within = p >= alpha;
        let pass = match expect {
            Expect::Agree => within,
            Expect::Disagree => !within,
            Expect::Report => true,
        };
        Self {
            quantity: quantity.into(),
            measured: p,
            stderr: f64::NAN,
            reference: alpha,
            reference_stderr: 0.0,
            tolerance: f64::NAN,
            justification: justification.into(),
            expect,
            within,
            pass,
        }
    }

    /// A reported value without verdict.
    pub fn report(
        quantity: impl Into<String>,
        measured: f64,
        stderr: f64,
        reference: f64,
        note: impl Into<String>,
    ) -> Self {
        Self::with_tolerance(
            quantity,
            measured,
            stderr,
            reference,
            0.0,
            f64::NAN,
            note,
            Expect::Report,
        )
    }
}

/// Verdict of a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// Every check passed.
    Pass,
    /// At least one check failed.
    Fail,
}

/// A validation case: inputs, checks, verdict, figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// Unique name (`--case NAME`).
    pub name: String,
    /// What the case tests.
    pub description: String,
    /// Which paper figure or issue item it belongs to (for the report's sections).
    pub section: String,
    /// The inputs.
    pub inputs: serde_json::Value,
    /// The comparisons.
    pub checks: Vec<Check>,
    /// Further measured values (free-form, for the report and JSON).
    pub values: serde_json::Value,
    /// Notes for the discussion.
    pub notes: Vec<String>,
    /// Figures.
    pub figures: Vec<Figure>,
    /// Snapshot images.
    pub snapshots: Vec<SnapshotData>,
    /// Wall-clock seconds of the case: from the previous case of its group
    /// (or the group's start) until it was complete; simulations shared by
    /// several cases of a group count for the first.
    pub seconds: f64,
    /// Pass if every check passes.
    pub verdict: Verdict,
}

impl Case {
    /// A case with no checks yet.
    pub fn new(name: &str, section: &str, description: &str, inputs: serde_json::Value) -> Self {
        Self {
            name: name.into(),
            description: description.into(),
            section: section.into(),
            inputs,
            checks: Vec::new(),
            values: serde_json::Value::Object(Default::default()),
            notes: Vec::new(),
            figures: Vec::new(),
            snapshots: Vec::new(),
            seconds: 0.0,
            verdict: Verdict::Pass,
        }
    }

    /// Sets the verdict from the checks and returns self.
    pub fn finish(mut self) -> Self {
        self.verdict = if self.checks.iter().all(|c| c.pass) {
            Verdict::Pass
        } else {
            Verdict::Fail
        };
        self
    }

    /// Sets a value in `values`.
    pub fn set(&mut self, key: &str, v: impl Serialize) {
        if let serde_json::Value::Object(m) = &mut self.values {
            m.insert(
                key.into(),
                serde_json::to_value(v).unwrap_or(serde_json::Value::Null),
            );
        }
    }
}

/// A group of cases computed together (they share simulations).
#[derive(Debug, Clone, Copy)]
pub struct Group {
    /// Names of the cases it produces.
    pub cases: &'static [&'static str],
    /// In the quick suite?
    pub quick: bool,
    /// Runs the group.
    pub run: fn(Mode) -> Result<Vec<Case>, ValidationError>,
    /// Wall-clock seconds (quick, full) the group took on the shared 2-core
    /// development machine, all groups running: the weights of the progress
    /// bar, not a promise.
    pub seconds: (f64, f64),
}

impl Group {
    /// The expected seconds of the group in `mode`.
    pub fn cost(&self, mode: Mode) -> f64 {
        match mode {
            Mode::Quick => self.seconds.0,
            Mode::Full => self.seconds.1,
        }
    }
}

/// Times the cases of a group: [`CaseClock::lap`] gives the wall-clock
/// seconds since the previous lap (or the start), so a case's seconds are
/// the time from the previous case of its group until it was complete;
/// simulations that several cases share count for the first of them.
pub(crate) struct CaseClock(Instant);

impl CaseClock {
    /// A clock started now.
    pub(crate) fn start() -> Self {
        Self(Instant::now())
    }
    /// Seconds since the last lap; restarts.
    pub(crate) fn lap(&mut self) -> f64 {
        let s = self.0.elapsed().as_secs_f64();
        self.0 = Instant::now();
        s
    }
}

/// Every group of the suite, in report order.
pub fn groups() -> Vec<Group> {
    vec![
        Group {
            cases: &["haff-2d-r0.99", "phi-2d-r0.99"],
            quick: true,
            run: |m| haff::run_group(m, 2, 0.99),
            seconds: (180.0, 1200.0),
        },
        Group {
            cases: &["haff-2d-r0.9", "phi-2d-r0.9"],
            quick: true,
            run: |m| haff::run_group(m, 2, 0.9),
            seconds: (160.0, 990.0),
        },
        Group {
            cases: &["haff-3d-r0.99", "phi-3d-r0.99"],
            quick: true,
            run: |m| haff::run_group(m, 3, 0.99),
            seconds: (100.0, 890.0),
        },
        Group {
            cases: &["haff-3d-r0.9", "phi-3d-r0.9"],
            quick: true,
            run: |m| haff::run_group(m, 3, 0.9),
            seconds: (85.0, 550.0),
        },
        Group {
            cases: &["paper-fig2-n5000", "paper-fig3"],
            quick: true,
            run: |m| paper::fig2_group(m, 5000),
            seconds: (21.0, 310.0),
        },
        Group {
            cases: &["paper-fig2-n20000"],
            quick: false,
            run: |m| paper::fig2_group(m, 20000),
            seconds: (0.0, 1130.0),
        },
        Group {
            cases: &["thermal-wall"],
            quick: true,
            run: paper::thermal_wall,
            seconds: (11.0, 230.0),
        },
        Group {
            cases: &["thermal-wall-scan"],
            quick: true,
            run: wall_scan::scan,
            seconds: (10.0, 70.0),
        },
        Group {
            cases: &["exact-imm-2d", "exact-imm-3d"],
            quick: true,
            run: exact::imm,
            seconds: (30.0, 245.0),
        },
        Group {
            cases: &["exact-elastic-maxwellian"],
            quick: true,
            run: exact::elastic,
            seconds: (16.0, 230.0),
        },
        Group {
            cases: &["exact-white-noise"],
            quick: true,
            run: exact::white_noise,
            seconds: (13.0, 230.0),
        },
    ]
}

/// All case names.
pub fn case_names() -> Vec<&'static str> {
    groups()
        .iter()
        .flat_map(|g| g.cases.iter().copied())
        .collect()
}

/// The outcome of a suite run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Quick or full.
    pub mode: Mode,
    /// The cases, in suite order.
    pub cases: Vec<Case>,
    /// Wall-clock seconds of the whole run.
    pub seconds: f64,
}

impl Report {
    /// True if every case passed.
    pub fn passed(&self) -> bool {
        self.cases.iter().all(|c| c.verdict == Verdict::Pass)
    }
}

/// Runs the suite (`only`: one case name; its group runs, the other cases of
/// the group are dropped). `progress` receives each finished group.
/// Groups run in parallel on the rayon pool; each group is deterministic.
/// A case's `seconds` are its own (see `CaseClock`), or its group's when
/// the group does not time its cases separately.
pub fn run_suite(
    mode: Mode,
    only: Option<&str>,
    progress: &(dyn Fn(&Group) + Sync),
) -> Result<Report, ValidationError> {
    use rayon::prelude::*;
    let start = Instant::now();
    let all = groups();
    let selected: Vec<Group> = match only {
        Some(name) => {
            let g = all
                .iter()
                .find(|g| g.cases.contains(&name))
                .ok_or_else(|| ValidationError::UnknownCase(name.into()))?;
            vec![*g]
        }
        None => all
            .into_iter()
            .filter(|g| mode == Mode::Full || g.quick)
            .collect(),
    };
    // Expensive groups first so that the two cores stay busy.
    let results: Vec<Result<Vec<Case>, ValidationError>> = selected
        .par_iter()
        .with_max_len(1)
        .map(|g| {
            let t0 = Instant::now();
            let mut cases = (g.run)(mode)?;
            let s = t0.elapsed().as_secs_f64();
            for c in cases.iter_mut().filter(|c| c.seconds == 0.0) {
                c.seconds = s;
            }
            progress(g);
            Ok(cases)
        })
        .collect();
    let mut cases = Vec::new();
    for r in results {
        cases.extend(r?);
    }
    if let Some(name) = only {
        cases.retain(|c| c.name == name);
    }
    Ok(Report {
        mode,
        cases,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Mean and standard error of the mean (NaN error for < 2 values).
pub(crate) fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    if x.len() < 2 {
        return (m, f64::NAN);
    }
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

/// Least-squares slope and intercept of y on x.
pub(crate) fn line(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let b = sxy / sxx;
    (b, my - b * mx)
}
