//! Flags and helpers shared by several subcommands.

use clap::{Args, ValueEnum};
use granular_kinetics::GasProperties;
use granular_studies::words::Word;
use std::path::PathBuf;

/// A clap parser of a library word type ([`Word`]): its words are the
/// flag's possible values, parsed by the library.
pub fn word<T: Word + Send + Sync>() -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(T::WORDS.iter().copied())
        .map(|s| granular_studies::words::parse::<T>(&s).expect("one of the possible values"))
}

/// The worker threads of a run: the flag (≥ 1), or all available cores
/// ([`granular_studies::exec::resources::threads`]).
pub fn threads(flag: Option<usize>) -> anyhow::Result<usize> {
    Ok(granular_studies::exec::resources::threads(flag)?)
}

/// Collision model flag (of `granular bench dsmc`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModelArg {
    /// Inelastic hard spheres.
    HardSphere,
    /// Inelastic Maxwell model.
    Maxwell,
}

/// Output flags.
#[derive(Debug, Clone, Default, Args, serde::Serialize, serde::Deserialize)]
pub struct OutputArgs {
    /// Write the JSON document to FILE (atomically).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Write the table to FILE as CSV (atomically; `#` lines with the command, version and parameters first).
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Write the arrays (φ tables, traces, MD states) to FILE as numpy .npz (atomically; numpy.load reads it).
    #[arg(long, value_name = "FILE")]
    #[serde(default)]
    pub npz: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl OutputArgs {
    /// Checks up front that the output paths are writable.
    pub fn check(&self) -> anyhow::Result<()> {
        if let Some(p) = &self.json {
            crate::output::check_writable("json", p)?;
        }
        if let Some(p) = &self.csv {
            crate::output::check_writable("csv", p)?;
        }
        if let Some(p) = &self.npz {
            crate::output::check_writable("npz", p)?;
        }
        Ok(())
    }
}

pub use granular_studies::json::{est, num};

/// A progress bar on stderr (hidden when stderr is not a terminal or `quiet`).
pub fn progress_bar(quiet: bool, what: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(1000);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:40}] {percent:>3}% elapsed {elapsed_precise} eta {eta_precise}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// One-line description of the gas for the summaries: the dilute Boltzmann
/// limit (χ = 1) or the Enskog gas at packing fraction η.
pub fn gas_summary(gas: &GasProperties) -> String {
    if gas.chi() == 1.0 {
        format!(
            "dilute (Boltzmann limit, χ = 1), n = {:.4}, σ = {}, m = {}",
            gas.density(),
            gas.diameter(),
            gas.mass()
        )
    } else {
        format!(
            "Enskog gas at η = {:.4} (χ = {:.4}), n = {:.4}, σ = {}, m = {}",
            gas.packing_fraction(),
            gas.chi(),
            gas.density(),
            gas.diameter(),
            gas.mass()
        )
    }
}

/// The deviation of a measured value from an *approximate* theory, as a
/// relative difference ("+0.35 % from approximate theory"); σ would
/// mislead, the theory's own error being unknown (docs/CONVENTIONS.md § 12).
pub fn rel_dev(measured: f64, theory: f64) -> String {
    if measured.is_finite() && theory.is_finite() && theory != 0.0 {
        let d = measured / theory - 1.0;
        if d.abs() < 1e-4 {
            format!("{:+.4} %", 100.0 * d)
        } else {
            format!("{:+.2} %", 100.0 * d)
        }
    } else {
        "–".into()
    }
}

/// The deviation of a measured value from an *exact* result in units of
/// its standard error ("+0.35 σ").
pub fn sigma_dev(measured: granular_similarity::Estimate, exact: f64) -> String {
    if exact.is_finite() && measured.stderr > 0.0 && measured.value.is_finite() {
        format!("{:+.2} σ", (measured.value - exact) / measured.stderr)
    } else {
        "–".into()
    }
}

/// What the particles are called in a summary: "hard disks" (d = 2), "hard
/// spheres" (d = 3), or the Maxwell model ([`granular_studies::cooling::Model::particles`]).
pub fn particles_name(dim: usize, maxwell: bool) -> &'static str {
    use granular_studies::cooling::Model;
    if maxwell {
        Model::Maxwell
    } else {
        Model::HardSphere
    }
    .particles(dim)
}
