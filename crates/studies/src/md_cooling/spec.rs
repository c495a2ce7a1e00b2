//! The inputs of the MD cooling study: the cases (dimension, packing
//! fraction, restitution, box side in units of the shear mode's critical
//! length, start), the run protocol with its defaults, and the presets;
//! every value validated with a message that names it.

use granular_kinetics::error::{check, check_dim};
use granular_kinetics::{theory, GasProperties, ParameterError};
use serde::{Deserialize, Serialize};
use std::str::FromStr;

/// Particle radius a of the study (σ = 2a = 2, the MD's convention; m = 1).
pub const RADIUS: f64 = 1.0;

/// How a replica starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Start {
    /// Random sequential addition and Maxwellian velocities, then elastic
    /// dynamics for [`Protocol::elastic_collisions`] collisions per
    /// particle (the fluid's pair correlation and velocities relax; the
    /// relaxation is measured), then dissipation on.
    Equilibrated,
    /// The protocol of `granular md`: random sequential addition and
    /// velocities uniform in [−1, 1]^d, dissipation on from t = 0.
    Uniform,
}

impl Start {
    /// The start's short name in case names (`eq`, `uni`).
    pub fn tag(&self) -> &'static str {
        match self {
            Self::Equilibrated => "eq",
            Self::Uniform => "uni",
        }
    }
}

/// One case of the study.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoolingCase {
    /// Spatial dimension (2 or 3).
    pub dim: usize,
    /// Packing fraction η.
    pub packing_fraction: f64,
    /// Restitution coefficient r in (0, 1).
    pub restitution: f64,
    /// The box side aimed at, in units of the critical length L_c of the
    /// shear mode ([`CoolingCase::critical_length`]); the particle number is
    /// rounded (and clamped to the protocol's range), the actual L/L_c is
    /// reported.
    pub box_over_lc: f64,
    /// The start.
    pub start: Start,
}

impl CoolingCase {
    /// A validated case.
    pub fn new(
        dim: usize,
        packing_fraction: f64,
        restitution: f64,
        box_over_lc: f64,
        start: Start,
    ) -> Result<Self, ParameterError> {
        let c = Self {
            dim,
            packing_fraction,
            restitution,
            box_over_lc,
            start,
        };
        c.validate()?;
        Ok(c)
    }

    /// Checks every field (η below the MD's start limit: 0.5 in d = 2, 0.35
    /// in d = 3; r in (0, 1); L/L_c in (0, 100]).
    pub fn validate(&self) -> Result<(), ParameterError> {
        let d = check_dim(self.dim)?;
        let limit = if d == 2 { 0.5 } else { 0.35 };
        check(
            "packing-fraction",
            self.packing_fraction,
            |x| x > 0.0 && x <= limit,
            &format!("in (0, {limit}] (d = {d})"),
        )?;
        check(
            "restitution",
            self.restitution,
            |x| x > 0.0 && x < 1.0,
            "in (0, 1): the study needs dissipation",
        )?;
        check(
            "box-over-lc",
            self.box_over_lc,
            |x| x > 0.0 && x <= 100.0,
            "in (0, 100]",
        )?;
        Ok(())
    }

    /// The case's name, e.g. `d2-eta0.1-r0.8-L10-eq`.
    pub fn name(&self) -> String {
        format!(
            "d{}-eta{}-r{}-L{}-{}",
            self.dim,
            self.packing_fraction,
            self.restitution,
            self.box_over_lc,
            self.start.tag()
        )
    }

    /// The Enskog gas of the case: η, σ = 2a, m = 1, χ of Henderson (d = 2)
    /// or Carnahan–Starling (d = 3).
    pub fn gas(&self) -> Result<GasProperties, ParameterError> {
        GasProperties::enskog(self.dim, self.packing_fraction, 2.0 * RADIUS, 1.0)
    }

    /// The critical box side L_c = 2π/k⊥ of the shear mode from the linear
    /// stability of the homogeneous cooling state
    /// ([`theory::shear_critical_length`], van Noije–Ernst a2): boxes
    /// larger than L_c hold growing shear modes.
    pub fn critical_length(&self) -> Result<f64, ParameterError> {
        let a2 = theory::a2_hcs_vne(self.dim, self.restitution);
        Ok(theory::shear_critical_length(
            &self.gas()?,
            self.restitution,
            a2,
        ))
    }

    /// The particle number of the case: η (L/L_c · L_c)^d / v_p rounded,
    /// clamped to [`Protocol::min_particles`, `Protocol::max_particles`].
    pub fn particles(&self, p: &Protocol) -> Result<usize, ParameterError> {
        let lc = self.critical_length()?;
        let vp = granular_kinetics::enskog::particle_volume(self.dim, 2.0 * RADIUS);
        let n = self.packing_fraction * (self.box_over_lc * lc).powi(self.dim as i32) / vp;
        Ok((n.round() as usize).clamp(p.min_particles, p.max_particles))
    }

    /// The side of the periodic box holding `n` particles at η.
    pub fn side(&self, n: usize) -> f64 {
        let vp = granular_kinetics::enskog::particle_volume(self.dim, 2.0 * RADIUS);
        (n as f64 * vp / self.packing_fraction).powf(1.0 / self.dim as f64)
    }
}

/// The run protocol and the analysis windows (all lengths in collisions per
/// particle, τ = 2 N_coll/N, counted from the moment dissipation is
/// switched on).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Protocol {
    /// Collisions per particle of elastic dynamics before dissipation is
    /// switched on ([`Start::Equilibrated`]).
    pub elastic_collisions: f64,
    /// Collisions per particle of cooling.
    pub cooling_collisions: f64,
    /// Width of a bin of the record (and of an elastic window).
    pub bin: f64,
    /// The window of the table: τ from `window.0` to `window.1` (bin edges).
    pub window: (f64, f64),
    /// The later start of the same window that measures the start's
    /// systematic error (the a2 transient).
    pub window_late_start: f64,
    /// Snapshot analyses (flow modes, pairs at contact, a2) every so many bins.
    pub snapshot_every: usize,
    /// Width δ of the contact shell, in units of σ.
    pub contact_width: f64,
    /// The flow band: modes with k ≤ `flow_band` · k⊥ (k⊥ = 2π/L_c), and
    /// always the lowest shell k = 2π/L (a box below L_c/`flow_band`).
    pub flow_band: f64,
    /// Particles × replicas aimed at per case (the replicas are
    /// ⌈budget/N⌉, clamped to [`Protocol::min_replicas`, `Protocol::max_replicas`]).
    pub particle_budget: f64,
    /// Fewest replicas of a case.
    pub min_replicas: usize,
    /// Most replicas of a case.
    pub max_replicas: usize,
    /// Jackknife groups (replica i is in group i mod groups).
    pub groups: usize,
    /// Fewest particles of a case.
    pub min_particles: usize,
    /// Most particles of a case (a larger box is cut to this: it stays
    /// below L_c if it was).
    pub max_particles: usize,
    /// Seed of the study (each replica's seed follows from it, the case's
    /// name and the replica index).
    pub seed: u64,
}

impl Default for Protocol {
    /// 10 elastic + 20 cooling collisions per particle in bins of 1, the
    /// window τ ∈ [2, 12] (systematic from [4, 12]), snapshots every bin,
    /// δ = 0.05σ, flow band k ≤ 2k⊥, 10⁶ particles × replicas, 8–20000
    /// replicas in 16 groups, 100–60000 particles, seed 1.
    fn default() -> Self {
        Self {
            elastic_collisions: 10.0,
            cooling_collisions: 20.0,
            bin: 1.0,
            window: (2.0, 12.0),
            window_late_start: 4.0,
            snapshot_every: 1,
            contact_width: 0.05,
            flow_band: 2.0,
            particle_budget: 1e6,
            min_replicas: 8,
            max_replicas: 20000,
            groups: 16,
            min_particles: 100,
            max_particles: 60000,
            seed: 1,
        }
    }
}

impl Protocol {
    /// Checks every field; errors name it.
    pub fn validate(&self) -> Result<(), ParameterError> {
        let pos = |name: &'static str, x: f64| check(name, x, |x| x > 0.0, "finite and > 0");
        check(
            "elastic-collisions",
            self.elastic_collisions,
            |x| x >= 0.0,
            "finite and >= 0",
        )?;
        pos("cooling-collisions", self.cooling_collisions)?;
        pos("bin", self.bin)?;
        let whole = |x: f64| (x / self.bin - (x / self.bin).round()).abs() < 1e-9;
        if !whole(self.elastic_collisions) || !whole(self.cooling_collisions) {
            return Err(ParameterError::Inconsistent(format!(
                "elastic-collisions {} and cooling-collisions {} must be whole numbers of bins of {}",
                self.elastic_collisions, self.cooling_collisions, self.bin
            )));
        }
        let (w0, w1) = self.window;
        if !(w0 >= 0.0
            && w0 < self.window_late_start
            && self.window_late_start < w1
            && w1 <= self.cooling_collisions
            && whole(w0)
            && whole(w1)
            && whole(self.window_late_start))
        {
            return Err(ParameterError::Inconsistent(format!(
                "window [{w0}, {w1}] with late start {}: need 0 <= start < late start < end <= \
                 cooling-collisions {}, all on bin edges of {}",
                self.window_late_start, self.cooling_collisions, self.bin
            )));
        }
        if self.snapshot_every == 0 {
            return Err(ParameterError::out_of_range("snapshot-every", 0, ">= 1"));
        }
        check(
            "contact-width",
            self.contact_width,
            |x| x > 0.0 && x <= 0.5,
            "in (0, 0.5] (units of σ)",
        )?;
        pos("flow-band", self.flow_band)?;
        pos("particle-budget", self.particle_budget)?;
        if self.min_replicas < 2 || self.max_replicas < self.min_replicas {
            return Err(ParameterError::Inconsistent(format!(
                "replicas in [{}, {}]: need 2 <= min <= max",
                self.min_replicas, self.max_replicas
            )));
        }
        if self.groups < 2 {
            return Err(ParameterError::out_of_range("groups", self.groups, ">= 2"));
        }
        if self.min_particles < 8 || self.max_particles < self.min_particles {
            return Err(ParameterError::Inconsistent(format!(
                "particles in [{}, {}]: need 8 <= min <= max",
                self.min_particles, self.max_particles
            )));
        }
        Ok(())
    }

    /// The replicas of a case of `n` particles.
    pub fn replicas(&self, n: usize) -> usize {
        ((self.particle_budget / n as f64).ceil() as usize)
            .clamp(self.min_replicas, self.max_replicas)
    }

    /// Number of elastic windows.
    pub fn elastic_bins(&self) -> usize {
        (self.elastic_collisions / self.bin).round() as usize
    }

    /// Number of cooling bins.
    pub fn cooling_bins(&self) -> usize {
        (self.cooling_collisions / self.bin).round() as usize
    }

    /// The bin index of τ (a bin edge).
    pub fn bin_of(&self, tau: f64) -> usize {
        (tau / self.bin).round() as usize
    }
}

/// The study's presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// Three small cases at a small budget (tests, seconds).
    Quick,
    /// The reduced grid committed in validation/results/md-haff (d = 2
    /// grid, the d = 2 box scan, a few d = 3 cases; 3·10⁵ particles ×
    /// replicas per case, 14 cooling collisions per particle).
    Reduced,
    /// The full study of issue 23: the box-size scans, the density ×
    /// restitution grid in d = 2 and 3, the starts (10⁶ particles ×
    /// replicas per case).
    Full,
}

impl Preset {
    /// What the preset covers, against the full grid of issue 23 (a
    /// sentence for the document's head).
    pub fn scope(&self) -> &'static str {
        match self {
            Self::Quick => "Quick preset: three small cases for tests, not a result.",
            Self::Reduced => {
                "Reduced grid, not the full study of issue 23: d = 2 at η ∈ {0.01, 0.05, 0.1, \
                 0.2, 0.3} × r ∈ {0.99, 0.9, 0.8, 0.6} in boxes of L_c/2 (N ≥ 100: the dense \
                 inelastic boxes are above L_c, see L/L_c), the box scan L/L_c = 0.5–10 at \
                 η = 0.1, r = 0.8 only, d = 3 at five cases; 3·10⁵ particles × replicas per case \
                 (the full preset: 10⁶, d = 3 over the whole grid, box scans at d = 3 and at \
                 η = 0.3). The full preset (≈ 1.6·10⁹ particle-collisions, 7× this one's: \
                 ≈ 2 h on two free cores) has not been run as one; its d = 3 grid and d = 3 \
                 box scan (L/L_c = 1, 2, 3) are run at its size in [d3-full/](d3-full/README.md) \
                 (22 cases, 24 min on two shared cores), and with its d = 2 box scan at \
                 η = 0.3 at this preset's size in [d3-grid/](d3-grid/README.md); missing at the \
                 full size are the d = 2 cases (grid, both box scans, the uniform starts). `granular md` against this study \
                 and the d = 3, η = 0.05, r = 0.9 case: [investigations.md](investigations.md)."
            }
            Self::Full => "Full grid of issue 23.",
        }
    }
}

impl FromStr for CoolingCase {
    type Err = ParameterError;
    /// A case from its name ([`CoolingCase::name`]), e.g.
    /// `d3-eta0.05-r0.9-L0.8-eq`: a case outside the presets (the
    /// command's `--cases` takes it with the preset's protocol).
    fn from_str(s: &str) -> Result<Self, ParameterError> {
        let bad = || {
            ParameterError::out_of_range(
                "case",
                s,
                "a name d{2|3}-eta{η}-r{r}-L{L/L_c}-{eq|uni}, e.g. d3-eta0.05-r0.9-L0.8-eq",
            )
        };
        let parts: Vec<&str> = s.split('-').collect();
        let [d, eta, r, x, start] = parts[..] else {
            return Err(bad());
        };
        let num = |p: &str, tag: &str| -> Result<f64, ParameterError> {
            p.strip_prefix(tag)
                .and_then(|v| v.parse::<f64>().ok())
                .ok_or_else(bad)
        };
        let dim = match d {
            "d2" => 2,
            "d3" => 3,
            _ => return Err(bad()),
        };
        let start = match start {
            "eq" => Start::Equilibrated,
            "uni" => Start::Uniform,
            _ => return Err(bad()),
        };
        Self::new(dim, num(eta, "eta")?, num(r, "r")?, num(x, "L")?, start)
    }
}

impl FromStr for Preset {
    type Err = ParameterError;
    fn from_str(s: &str) -> Result<Self, ParameterError> {
        match s {
            "quick" => Ok(Self::Quick),
            "reduced" => Ok(Self::Reduced),
            "full" => Ok(Self::Full),
            _ => Err(ParameterError::out_of_range(
                "preset",
                s,
                "quick, reduced or full",
            )),
        }
    }
}

/// A study: its cases and the protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MdCoolingSpec {
    /// The cases, in the order of the table.
    pub cases: Vec<CoolingCase>,
    /// The protocol (shared by all cases).
    pub protocol: Protocol,
}

impl MdCoolingSpec {
    /// The cases and protocol of a preset.
    ///
    /// `Full` (the committed study), in four parts:
    /// - **box scan** d = 2, η = 0.1, r = 0.8 (the case of issue 23):
    ///   L/L_c = 0.5, 1, 2, 3, 5, 10 equilibrated, and L/L_c = 10, 5 from the
    ///   uniform start of `granular md`;
    /// - **grid** in boxes of L = L_c/2 (clamped to 100 ≤ N ≤ 60000):
    ///   d = 2, η ∈ {0.01, 0.05, 0.1, 0.2, 0.3} × r ∈ {0.99, 0.9, 0.8, 0.6};
    ///   d = 3, η ∈ {0.05, 0.1, 0.2, 0.3} × the same r, and η = 0.01 at
    ///   r ≤ 0.9;
    /// - **box scan** d = 3, η = 0.1, r = 0.8: L/L_c = 1, 2, 3;
    /// - **box scan** d = 2, η = 0.3, r = 0.9 (dense): L/L_c = 2, 5, 10.
    ///
    /// `Reduced`, in this order: the box scan d = 2, η = 0.1, r = 0.8 at
    /// L/L_c = 0.5, 1, 2, 3, 5, 10 equilibrated and 10 from the uniform
    /// start; d = 2, η ∈ {0.05, 0.1, 0.2, 0.3} × r ∈ {0.99, 0.9, 0.8, 0.6}
    /// at L = L_c/2 (clamped to N ≥ 100); d = 3, η ∈ {0.05, 0.1} × r ∈ {0.9, 0.8} at L_c/2
    /// and η = 0.1, r = 0.8 at 2 L_c; d = 2, η = 0.01 × the four r at L_c/2;
    /// the default protocol with 3·10⁵ particles × replicas and 14 cooling
    /// collisions per particle.
    ///
    /// `Quick`: d = 2, η = 0.05, r = 0.9 at L_c/2; d = 2, η = 0.1, r = 0.8 at
    /// 3 L_c; d = 3, η = 0.1, r = 0.8 at L_c/2, with 2·10⁴ particles ×
    /// replicas and 6 cooling collisions per particle (window [1, 5]).
    pub fn preset(p: Preset) -> Self {
        use Start::*;
        let case = |d, eta, r, x, s| CoolingCase {
            dim: d,
            packing_fraction: eta,
            restitution: r,
            box_over_lc: x,
            start: s,
        };
        match p {
            Preset::Quick => Self {
                cases: vec![
                    case(2, 0.05, 0.9, 0.5, Equilibrated),
                    case(2, 0.1, 0.8, 3.0, Uniform),
                    case(3, 0.1, 0.8, 0.5, Equilibrated),
                ],
                protocol: Protocol {
                    elastic_collisions: 4.0,
                    cooling_collisions: 6.0,
                    window: (1.0, 5.0),
                    window_late_start: 2.0,
                    particle_budget: 2e4,
                    groups: 8,
                    ..Protocol::default()
                },
            },
            Preset::Reduced => {
                // the most telling first (a partial run keeps them): the box
                // scan, the d = 2 grid, d = 3, the most dilute row last
                let mut cases = Vec::new();
                for x in [0.5, 1.0, 2.0, 3.0, 5.0, 10.0] {
                    cases.push(case(2, 0.1, 0.8, x, Equilibrated));
                }
                cases.push(case(2, 0.1, 0.8, 10.0, Uniform));
                for eta in [0.05, 0.1, 0.2, 0.3] {
                    for r in [0.99, 0.9, 0.8, 0.6] {
                        if !(eta == 0.1 && r == 0.8) {
                            cases.push(case(2, eta, r, 0.5, Equilibrated));
                        }
                    }
                }
                for eta in [0.05, 0.1] {
                    for r in [0.9, 0.8] {
                        cases.push(case(3, eta, r, 0.5, Equilibrated));
                    }
                }
                cases.push(case(3, 0.1, 0.8, 2.0, Equilibrated));
                for r in [0.99, 0.9, 0.8, 0.6] {
                    cases.push(case(2, 0.01, r, 0.5, Equilibrated));
                }
                Self {
                    cases,
                    protocol: Protocol {
                        cooling_collisions: 14.0,
                        particle_budget: 3e5,
                        ..Protocol::default()
                    },
                }
            }
            Preset::Full => {
                let mut cases = Vec::new();
                for x in [0.5, 1.0, 2.0, 3.0, 5.0, 10.0] {
                    cases.push(case(2, 0.1, 0.8, x, Equilibrated));
                }
                cases.push(case(2, 0.1, 0.8, 10.0, Uniform));
                cases.push(case(2, 0.1, 0.8, 5.0, Uniform));
                for d in [2, 3] {
                    for eta in [0.01, 0.05, 0.1, 0.2, 0.3] {
                        for r in [0.99, 0.9, 0.8, 0.6] {
                            if d == 3 && eta == 0.01 && r > 0.9 {
                                continue;
                            }
                            if d == 2 && eta == 0.1 && r == 0.8 {
                                continue; // in the box scan
                            }
                            cases.push(case(d, eta, r, 0.5, Equilibrated));
                        }
                    }
                }
                for x in [1.0, 2.0, 3.0] {
                    cases.push(case(3, 0.1, 0.8, x, Equilibrated));
                }
                for x in [2.0, 5.0, 10.0] {
                    cases.push(case(2, 0.3, 0.9, x, Equilibrated));
                }
                Self {
                    cases,
                    protocol: Protocol::default(),
                }
            }
        }
    }

    /// Checks the protocol and every case (names unique).
    pub fn validate(&self) -> Result<(), ParameterError> {
        self.protocol.validate()?;
        let mut names = std::collections::HashSet::new();
        for c in &self.cases {
            c.validate()?;
            if !names.insert(c.name()) {
                return Err(ParameterError::Inconsistent(format!(
                    "case {} appears twice",
                    c.name()
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A case's name parses back to the case; a malformed name is refused
    /// naming the form (not taken as another case).
    #[test]
    fn case_names_round_trip() {
        for c in MdCoolingSpec::preset(Preset::Full).cases {
            assert_eq!(c.name().parse::<CoolingCase>().unwrap(), c);
        }
        let c: CoolingCase = "d3-eta0.05-r0.9-L0.8-eq".parse().unwrap();
        assert_eq!(
            (c.dim, c.box_over_lc, c.start),
            (3, 0.8, Start::Equilibrated)
        );
        for bad in [
            "d4-eta0.1-r0.8-L1-eq",
            "d2-eta0.1-r0.8-L1",
            "d2-eta0.1-r1.2-L1-eq",
            "x",
        ] {
            assert!(bad.parse::<CoolingCase>().is_err(), "{bad}");
        }
    }

    /// Bad input is a named error, never a panic: each field's name is in
    /// the message.
    #[test]
    fn bad_input_names_the_field() {
        let named = |r: Result<CoolingCase, ParameterError>, name: &str| {
            let e = r.expect_err(name).to_string();
            assert!(e.contains(name), "{e} does not name {name}");
        };
        named(
            CoolingCase::new(4, 0.1, 0.8, 1.0, Start::Equilibrated),
            "dim",
        );
        named(
            CoolingCase::new(2, 0.6, 0.8, 1.0, Start::Equilibrated),
            "packing-fraction",
        );
        named(
            CoolingCase::new(3, 0.4, 0.8, 1.0, Start::Equilibrated),
            "packing-fraction",
        );
        named(
            CoolingCase::new(2, 0.1, 1.0, 1.0, Start::Equilibrated),
            "restitution",
        );
        named(
            CoolingCase::new(2, 0.1, f64::NAN, 1.0, Start::Equilibrated),
            "restitution",
        );
        named(
            CoolingCase::new(2, 0.1, 0.8, 0.0, Start::Equilibrated),
            "box-over-lc",
        );
        let bad_window = Protocol {
            window: (5.0, 4.0),
            ..Protocol::default()
        };
        assert!(bad_window
            .validate()
            .unwrap_err()
            .to_string()
            .contains("window"));
        let bad_bins = Protocol {
            elastic_collisions: 2.5,
            ..Protocol::default()
        };
        assert!(bad_bins
            .validate()
            .unwrap_err()
            .to_string()
            .contains("elastic-collisions"));
        let bad_width = Protocol {
            contact_width: 0.0,
            ..Protocol::default()
        };
        assert!(bad_width
            .validate()
            .unwrap_err()
            .to_string()
            .contains("contact-width"));
        assert!("bogus"
            .parse::<Preset>()
            .unwrap_err()
            .to_string()
            .contains("preset"));
        let mut twice = MdCoolingSpec::preset(Preset::Quick);
        twice.cases.push(twice.cases[0]);
        assert!(twice.validate().unwrap_err().to_string().contains("twice"));
    }

    /// Every preset validates; L/L_c aimed at is met when N is not clamped
    /// (N from η (xL_c)^d/v_p), and L_c is the shear mode's (a box at L_c/2
    /// holds no growing mode).
    #[test]
    fn presets_validate_and_meet_their_box() {
        for p in [Preset::Quick, Preset::Reduced, Preset::Full] {
            let s = MdCoolingSpec::preset(p);
            s.validate().unwrap();
            for c in &s.cases {
                let n = c.particles(&s.protocol).unwrap();
                let x = c.side(n) / c.critical_length().unwrap();
                if n > s.protocol.min_particles && n < s.protocol.max_particles {
                    assert!((x / c.box_over_lc - 1.0).abs() < 0.01, "{}: {x}", c.name());
                }
            }
        }
    }
}
