//! Flags and helpers shared by several subcommands.

use clap::{Args, ValueEnum};
use granular_kinetics::GasProperties;
use std::path::PathBuf;

/// Collision model flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModelArg {
    /// Inelastic hard spheres.
    HardSphere,
    /// Inelastic Maxwell model.
    Maxwell,
}

/// Initial state flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum InitArg {
    /// Uniform in [−v0, v0]^d (the paper's start).
    Uniform,
    /// Maxwellian at --temperature.
    Maxwell,
}

/// Clock flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ClockArg {
    /// Mean waiting time per candidate (default).
    Mean,
    /// Exponential waiting times.
    Poisson,
}

impl From<ClockArg> for granular_dsmc::Clock {
    fn from(c: ClockArg) -> Self {
        match c {
            ClockArg::Mean => granular_dsmc::Clock::Mean,
            ClockArg::Poisson => granular_dsmc::Clock::Poisson,
        }
    }
}

/// The gas: dimension, density or packing fraction, diameter, mass.
#[derive(Debug, Clone, Args)]
pub struct GasArgs {
    /// Spatial dimension (2 = disks, 3 = spheres).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub dim: u8,
    /// Packing fraction η; 0 = dilute (χ = 1). With η > 0 the density follows from η and the Enskog χ is used.
    #[arg(long = "packing-fraction", default_value_t = 0.0)]
    pub packing_fraction: f64,
    /// Number density n (ignored when --packing-fraction > 0).
    #[arg(long, default_value_t = 1.0)]
    pub density: f64,
    /// Particle diameter σ.
    #[arg(long, default_value_t = 1.0)]
    pub diameter: f64,
    /// Particle mass m.
    #[arg(long, default_value_t = 1.0)]
    pub mass: f64,
}

impl GasArgs {
    /// Validated gas properties.
    pub fn gas(&self) -> anyhow::Result<GasProperties> {
        Ok(GasProperties::from_inputs(
            self.dim as usize,
            self.density,
            self.packing_fraction,
            self.diameter,
            self.mass,
        )?)
    }
}

/// Output flags.
#[derive(Debug, Clone, Args, serde::Serialize, serde::Deserialize)]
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

/// The number of worker threads: the flag, or all available cores.
pub fn threads(flag: Option<usize>) -> anyhow::Result<usize> {
    match flag {
        Some(0) => Err(crate::usage("invalid threads = 0: must be >= 1")),
        Some(k) => Ok(k),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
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
