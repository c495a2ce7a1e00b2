//! The deep high-energy tail of φ(z) by rare-event sampling: weighted
//! tracers in the bath of the bulk DSMC gas, split and merged on energy
//! levels (the sampler is [`granular_dsmc::tracers`]; this module chooses
//! its levels, warm-up and partner threshold, and analyses what it samples).
//!
//! # What a deep run does (per replica, after the bulk warm-up)
//! 1. **Pilot 0** (bulk only): `pilot / 4` snapshots of the bulk's z give
//!    Φ̄(z) = P(z' > z) to ~10⁻⁴; provisional levels are placed where Φ̄
//!    falls by the factor `split`, extrapolated beyond the data along the
//!    tail's straight-line variable x(z) (√z, z^{3/4} or ln z) with the
//!    data's slope where they end.
//! 2. `roots` tracers are attached (copies of bulk particles, weight 1).
//! 3. **Tracer pilots** (`pilot` collisions per particle each; at least
//!    two, then until the pilot resolves Φ̄ to 10 × depth/10, at most four):
//!    the weighted tracer histogram, pooled over the replicas in replica
//!    order, re-estimates Φ̄ deeper and the levels are placed anew, down to
//!    Φ̄ = depth/10, with targets W_ℓ = split^{−ℓ} — so the population is
//!    about flat in ln φ. The same levels serve every replica.
//! 4. **Deep warm-up** until the tail is stationary down to the deepest
//!    level (the pilots count towards it): for the inelastic Maxwell model
//!    the tail relaxes as a front in ln z with the exact speed
//!    κ = −d(λ_s − sλ1)/ds at s0 ([`granular_kinetics::theory::imm_front_speed`]),
//!    so τ = 3 ln(z_L/z_1)/κ collisions per particle; for hard spheres a
//!    particle that does not collide gains ln z at the rate ζ/ω, the
//!    slowest way up, so τ = 3 ln(z_L/z_1)/(ζ/ω) with the first-order ζ/ω;
//!    white noise: 100 collisions per particle. The drift test below checks it.
//! 5. **Sampling**: at every snapshot the weighted histogram of the tracers
//!    (z relative to the bath's temperature at that instant: a time
//!    average, as the stationary law is) in two halves of the run.
//!
//! # Partners above z_p
//! With `partner_z` the bath above z_p is the tracer population itself
//! (see [`granular_dsmc::tracers`]: collisions with it remove the tracer,
//! collisions of tracers above z_p emit the partner's outgoing velocity):
//! the gain from partners faster than any bulk particle, missing in an
//! N-particle bath beyond z ~ ln N, is then sampled from the deep tracers.
//! The automatic z_p is where the bulk still has 200 particles above it
//! (Φ̄(z_p) = 200/N), so that below z_p the bulk represents φ well.
//!
//! # Errors and checks
//! Errors are batch means over blocks of independent replicas
//! (`replicas × blocks_per_replica` blocks, each far longer than a tracer
//! family lives); the seed-scatter tests check them. A χ² test of the first
//! against the second half over the deepest resolved decades (windows of 8
//! bins with jackknife errors: the bins are correlated) reports
//! `stationary`; the largest share of one replica in a deep bin flags a
//! population burst; and the deep and direct φ are compared where the
//! direct one is resolved to 10 %.
//!
//! # Library use
//! A deep run is an [`HcsStudy`](crate::hcs::HcsStudy) with `deep` set; its
//! result carries the [`DeepTail`] (and its `tail`/`asymptote` use the deep φ).
//! ```
//! use granular_studies::cooling::Model;
//! use granular_studies::deep::DeepSpec;
//! use granular_studies::hcs::{HcsDrive, HcsStudy};
//! let mut s = HcsStudy::new(3, 0.5, Model::HardSphere, HcsDrive::Scaled)?;
//! // a tiny run (the command's defaults: 20 000 particles, 4 replicas,
//! // 1000 collisions per particle, 1000 roots, depth 1e-15)
//! s.particles = 2_000;
//! s.replicas = 2;
//! s.warmup = 20.0;
//! s.collisions = 60.0;
//! s.deep = Some(DeepSpec { depth: 1e-8, tracers: 100, pilot: 10.0, ..DeepSpec::default() });
//! let res = s.run()?;
//! let deep = res.deep.expect("a deep run has a deep tail");
//! // direct sampling of 2000 particles × 2 × 60 snapshots cannot see φ < 1e-6
//! assert!(deep.phi.rows.iter().any(|p| p.count > 0 && p.phi < 1e-6));
//! if let Some((z, phi)) = deep.depth {
//!     println!("resolved to 10 % down to φ({z:.1}) = {phi:.2e}");
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use granular_dsmc::{Levels, TracerConfig, TracerCounters};
use granular_kinetics::error::check;
use granular_kinetics::ParameterError;
use granular_similarity::histogram::PhiTable;
use granular_similarity::tail::{Chi2Test, TailForm};
use granular_similarity::{JackknifePhi, SimilarityError, WeightedDistribution};
use serde::{Deserialize, Serialize};

/// How the splitting levels are chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind", content = "z")]
pub enum LevelChoice {
    /// From the pilot stages (see the module docs).
    Auto,
    /// No levels: plain weighted tracers, never split or merged (a control:
    /// the tracers then sample φ only as deep as the bulk does).
    None,
    /// These levels z_1 < z_2 < … (targets split^{−ℓ}); no level pilots.
    Given(Vec<f64>),
}

/// The partner threshold z_p.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind", content = "z")]
pub enum PartnerChoice {
    /// Φ̄(z_p) = 200/N from the bulk pilot.
    Auto,
    /// Bulk partners only (the deep gain from faster partners is missing).
    Off,
    /// This z_p.
    At(f64),
}

/// The parameters of the deep-tail sampler.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeepSpec {
    /// Target depth: levels are placed down to Φ̄ = depth/10, so that φ is
    /// resolved at least to `depth` (in (0, 0.01]).
    pub depth: f64,
    /// Root tracers per replica (≤ particles).
    pub tracers: usize,
    /// Levels.
    pub levels: LevelChoice,
    /// Target weight ratio between neighbouring levels (the population is
    /// split by about this factor at each level), in [2, 100].
    pub split: f64,
    /// The partner threshold.
    pub partner_z: PartnerChoice,
    /// Collisions per particle of each tracer pilot stage (≥ 5).
    pub pilot: f64,
    /// Deep warm-up after the pilots in collisions per particle (None: automatic).
    pub warmup: Option<f64>,
    /// Cap on the tracers per replica, as a multiple of `tracers` × (levels + 1).
    pub max_population: f64,
    /// Negative control for tests only: split copies keep the full weight.
    #[doc(hidden)]
    #[serde(default)]
    pub undivided_copies: bool,
}

impl Default for DeepSpec {
    /// Depth 10⁻¹⁵, 1000 roots per replica, automatic levels splitting by 4,
    /// automatic partner threshold, pilots of 40 collisions per particle,
    /// automatic warm-up, population cap 16 × roots × (levels + 1).
    fn default() -> Self {
        Self {
            depth: 1e-15,
            tracers: 1000,
            levels: LevelChoice::Auto,
            split: 4.0,
            partner_z: PartnerChoice::Auto,
            pilot: 40.0,
            warmup: None,
            // 16, not 4: at 4 the inelastic Maxwell model's power-law tail
            // (d = 3, r = 0.1, 250 roots × 4 replicas × 300 collisions, 1e-15)
            // filled the cap and refused up to 2.7 splits per split made;
            // the refused tracers stay heavy in their deep bands and the
            // asymptote came out 1.5 % high, 3–5 of its errors, in 6 of 12
            // seeds; at 16 three of those seeds gave pulls +0.8, +0.9, −0.3
            // (hard spheres never reach the cap of 4: unchanged)
            max_population: 16.0,
            undivided_copies: false,
        }
    }
}

impl DeepSpec {
    /// Checks every input; errors name the parameter and the range.
    pub fn validate(&self, particles: usize) -> Result<(), ParameterError> {
        check(
            "depth",
            self.depth,
            |x| x > 0.0 && x <= 1e-2,
            "in (0, 0.01]",
        )?;
        if self.depth < 1e-300 {
            return Err(ParameterError::out_of_range(
                "depth",
                self.depth,
                ">= 1e-300",
            ));
        }
        if self.tracers < 10 || self.tracers > particles {
            return Err(ParameterError::out_of_range(
                "tracers",
                self.tracers,
                format!("in [10, particles = {particles}]"),
            ));
        }
        check(
            "split",
            self.split,
            |x| (2.0..=100.0).contains(&x),
            "in [2, 100]",
        )?;
        if let LevelChoice::Given(z) = &self.levels {
            Levels::geometric(z.clone(), self.split)?;
            if z.is_empty() {
                return Err(ParameterError::Inconsistent(
                    "levels: give at least one level (or auto)".into(),
                ));
            }
        }
        if let PartnerChoice::At(z) = self.partner_z {
            check("partner-z", z, |x| x > 0.0, "finite and > 0")?;
        }
        check(
            "deep-pilot",
            self.pilot,
            |x| (5.0..=1e6).contains(&x),
            "in [5, 1e6] collisions per particle",
        )?;
        if let Some(w) = self.warmup {
            check(
                "deep-warmup",
                w,
                |x| (0.0..=1e9).contains(&x),
                "in [0, 1e9] collisions per particle",
            )?;
        }
        check(
            "max-population",
            self.max_population,
            |x| (1.0..=1000.0).contains(&x),
            "in [1, 1000] × tracers × (levels + 1)",
        )?;
        Ok(())
    }

    /// Bulk snapshots of pilot 0.
    pub(crate) fn bulk_pilot_points(&self) -> usize {
        ((self.pilot / 4.0).ceil() as usize).max(2)
    }

    /// The most levels the run can place: the given ones, or the
    /// automatic ones down to Φ̄ = depth/10 (targets split^−ℓ ≥ depth/10,
    /// at most 1000; as the automatic placement caps them).
    pub fn max_levels(&self) -> usize {
        match &self.levels {
            LevelChoice::Given(z) => z.len(),
            LevelChoice::None => 0,
            LevelChoice::Auto => {
                let l = (10.0 / self.depth).ln() / self.split.ln();
                (l.floor().max(0.0) as usize).min(1000)
            }
        }
    }

    /// The population cap of a replica with the most levels
    /// ([`Self::max_levels`]): the most that the run's tracer configuration sets.
    pub fn max_population_per_replica(&self) -> usize {
        let cap = (self.max_population * self.tracers as f64 * (self.max_levels() + 1) as f64)
            .min(1e8) as usize;
        cap.max(self.tracers)
    }

    /// The tracer configuration for `levels` and the partner threshold `zp`.
    pub(crate) fn tracer_config(
        &self,
        levels: Levels,
        zp: Option<f64>,
    ) -> Result<TracerConfig, ParameterError> {
        let cap = (self.max_population * self.tracers as f64 * (levels.z().len() + 1) as f64)
            .min(1e8) as usize;
        let mut c = TracerConfig::new(self.tracers, levels, cap.max(self.tracers), zp)?;
        c.undivided_copies = self.undivided_copies;
        Ok(c)
    }
}

/// The tail mass Φ̄(z) = P(z' > z) at the upper edge of every bin with its
/// relative error, from a φ table: (z_hi, Φ̄, rel. error, raw samples above).
fn tail_mass(phi: &PhiTable) -> Vec<(f64, f64, f64, u64)> {
    let mut out = Vec::with_capacity(phi.rows.len());
    let (mut m, mut var, mut n) = (0.0f64, 0.0f64, 0u64);
    for r in phi.rows.iter().rev() {
        out.push((
            r.z_hi,
            m,
            if m > 0.0 {
                var.sqrt() / m
            } else {
                f64::INFINITY
            },
            n,
        ));
        let dz = r.z_hi - r.z_lo;
        m += r.phi * dz;
        var += (r.stderr * dz).powi(2);
        n += r.count;
    }
    out.reverse();
    out
}

/// Levels where the tail mass of `phi` falls by `split` per level, down to
/// Φ̄ = `floor`: interpolated in (x, ln Φ̄) where Φ̄ is resolved (≥ 20
/// samples above, ≤ 20 % error), extrapolated beyond along x with the
/// slope over the deepest two resolved decades (or, without one,
/// `theory_slope`, d ln Φ̄/dx of the asymptote). Where the true tail falls
/// faster than the extrapolation the deep levels hold fewer tracers, and
/// the next pilot, which resolves deeper, corrects them; the reverse (a
/// steeper assumed slope, e.g. the asymptote of a near-elastic gas that is
/// reached only at astronomically small φ) would crowd the levels.
pub(crate) fn levels_from(
    phi: &PhiTable,
    form: TailForm,
    split: f64,
    floor: f64,
    theory_slope: f64,
) -> Result<Levels, SimilarityError> {
    let pts: Vec<(f64, f64)> = tail_mass(phi)
        .into_iter()
        .filter(|&(z, m, rel, n)| z > 0.0 && m > 0.0 && rel <= 0.2 && n >= 20)
        .map(|(z, m, _, _)| (form.x(z), m.ln()))
        .collect();
    if pts.len() < 3 {
        return Err(SimilarityError::InsufficientData(
            "the pilot resolved too little of the tail to place levels".into(),
        ));
    }
    let (x_end, y_end) = pts[pts.len() - 1];
    let far = pts
        .iter()
        .rev()
        .find(|p| p.1 >= y_end + (100f64).ln())
        .copied()
        .unwrap_or(pts[0]);
    let data_slope = if x_end > far.0 {
        (y_end - far.1) / (x_end - far.0)
    } else {
        f64::NAN
    };
    // the data's own slope where it ends (the next pilot corrects it); the
    // theory's asymptotic slope only when the data have none
    let slope = if data_slope.is_finite() && data_slope < 0.0 {
        data_slope
    } else if theory_slope.is_finite() && theory_slope < 0.0 {
        theory_slope
    } else {
        return Err(SimilarityError::InsufficientData(
            "no decreasing tail to extrapolate the levels".into(),
        ));
    };
    let mut z = Vec::new();
    let mut l = 1;
    loop {
        let target = split.powi(-l);
        if target < floor || l > 1000 {
            break;
        }
        let y = target.ln();
        let x = match pts.windows(2).find(|w| w[0].1 >= y && w[1].1 < y) {
            Some(w) => w[0].0 + (y - w[0].1) * (w[1].0 - w[0].0) / (w[1].1 - w[0].1),
            None if y >= pts[0].1 => pts[0].0,
            None => x_end + (y - y_end) / slope,
        };
        let zl = form.z_of_x(x);
        if zl > z.last().copied().unwrap_or(0.0) * (1.0 + 1e-9) && zl.is_finite() {
            z.push(zl);
        }
        l += 1;
    }
    Levels::geometric(z, split).map_err(SimilarityError::Parameter)
}

/// The smallest tail mass Φ̄ that `phi` resolves (≥ 20 samples above, ≤ 20 %
/// error; 1 if none).
pub(crate) fn resolved_tail_mass(phi: &PhiTable) -> f64 {
    tail_mass(phi)
        .into_iter()
        .filter(|&(_, m, rel, n)| m > 0.0 && rel <= 0.2 && n >= 20)
        .map(|(_, m, _, _)| m)
        .fold(1.0, f64::min)
}

/// The z where the tail mass of `phi` falls to `mass` (None if not resolved).
pub(crate) fn z_at_tail_mass(phi: &PhiTable, mass: f64) -> Option<f64> {
    tail_mass(phi)
        .into_iter()
        .find(|&(_, m, _, _)| m <= mass)
        .map(|(z, _, _, _)| z)
}

/// What the tracers did, summed over replicas.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeepCounts {
    /// Root tracers per replica.
    pub roots: usize,
    /// Replicas.
    pub replicas: usize,
    /// Mean tracers per replica at the snapshots.
    pub mean_population: f64,
    /// Largest population of one replica.
    pub max_population: u64,
    /// The population cap per replica.
    pub cap: usize,
    /// The samplers' counters, summed over replicas.
    pub counters: TracerCounters,
}

/// The drift test between the two halves of the sampling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stationarity {
    /// True if the halves agree (p ≥ 10⁻³) over the deep bins.
    pub stationary: bool,
    /// The χ² test of first half against second half.
    pub test: Option<Chi2Test>,
    /// The lowest z of the bins tested.
    #[serde(deserialize_with = "granular_similarity::estimate::f64_or_nan")]
    pub z_from: f64,
}

/// The deep-tail estimate of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeepTail {
    /// φ(z) from the weighted tracers with batch-means errors (`count` is
    /// the raw number of weighted samples).
    pub phi: PhiTable,
    /// (z, φ) of the smallest φ resolved to ≤ 10 %.
    pub depth: Option<(f64, f64)>,
    /// The largest z of a bin resolved to ≤ 10 %.
    #[serde(deserialize_with = "granular_similarity::estimate::f64_or_nan")]
    pub z_max_resolved: f64,
    /// The splitting levels used for the sampling.
    pub levels: Levels,
    /// The partner threshold z_p (None: bulk partners only).
    pub partner_z: Option<f64>,
    /// Tracer collisions per particle before the sampling (pilots + warm-up).
    pub warmup: f64,
    /// Counts.
    pub tracers: DeepCounts,
    /// The drift test.
    pub stationarity: Stationarity,
    /// χ² of deep against direct φ where the direct one is resolved to 10 %,
    /// over windows of 8 bins with jackknife errors (None if there are no
    /// such bins).
    pub overlap: Option<Chi2Test>,
    /// The largest share of one replica in the summed weight of a bin of
    /// the deepest resolved decade (1/replicas for equal shares; a burst of
    /// one replica's population shows as a share near 1).
    #[serde(deserialize_with = "granular_similarity::estimate::f64_or_nan")]
    pub max_replica_share: f64,
    /// True if the sampling was too short for blocks of four relaxation
    /// times of the deep tail: the errors may then be underestimated
    /// (measured: by 15–25 % with blocks of 2.7 relaxation times).
    #[serde(default)]
    pub short_blocks: bool,
    /// The delete-one-block estimates of `phi` (the errors of the
    /// asymptote; not serialised).
    #[serde(skip)]
    pub jackknife: JackknifePhi,
}

/// The per-replica deep accumulators (two halves of the sampling).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct DeepAcc {
    pub(crate) halves: [WeightedDistribution; 2],
    pub(crate) population: f64,
    pub(crate) snapshots: u64,
    pub(crate) max_population: u64,
    pub(crate) counters: TracerCounters,
}

/// Indices of the bins of `a` and `b` both resolved to ≤ `max_rel` (and
/// ≥ 10 samples), from z ≥ `z_from`.
fn paired(a: &PhiTable, b: &PhiTable, z_from: f64, max_rel: (f64, f64)) -> Vec<usize> {
    a.rows
        .iter()
        .zip(&b.rows)
        .enumerate()
        .filter(|(_, (x, y))| {
            x.z >= z_from
                && x.count >= 10
                && y.count >= 10
                && x.phi > 0.0
                && y.phi > 0.0
                && x.stderr > 0.0
                && y.stderr > 0.0
                && x.stderr <= max_rel.0 * x.phi
                && y.stderr <= max_rel.1 * y.phi
        })
        .map(|(j, _)| j)
        .collect()
}

/// Bins per window of [`window_chi2`].
const WINDOW_BINS: usize = 8;

/// χ² of the difference of two independent φ estimates `a` and `b` (with
/// their delete-one-block estimates) over windows of [`WINDOW_BINS`]
/// consecutive bins of `bins` (a remainder of fewer than half joins the
/// last window): each window's mass Σ_j φ_jΔz_j with its jackknife error,
/// which holds every correlation between the window's bins. Bin by bin
/// with the per-bin errors the χ² is not χ²-distributed here — the bins of
/// the deep tail are strongly correlated (one family of tracer copies
/// feeds many neighbouring bins of a block) — and its p-values fell below
/// 10⁻⁴ for unbiased runs.
fn window_chi2(
    a: &PhiTable,
    ja: &JackknifePhi,
    b: &PhiTable,
    jb: &JackknifePhi,
    bins: &[usize],
) -> Option<Chi2Test> {
    let mut windows: Vec<&[usize]> = bins.chunks(WINDOW_BINS).collect();
    if windows.len() >= 2 && windows[windows.len() - 1].len() < WINDOW_BINS / 2 {
        let n = windows.len();
        let start = bins.len() - windows[n - 1].len() - windows[n - 2].len();
        windows.truncate(n - 2);
        windows.push(&bins[start..]);
    }
    let mass = |t: &PhiTable, w: &[usize]| -> f64 {
        w.iter()
            .map(|&j| t.rows[j].phi * (t.rows[j].z_hi - t.rows[j].z_lo))
            .sum()
    };
    let var = |t: &PhiTable, jk: &JackknifePhi, w: &[usize]| -> f64 {
        let d: Vec<f64> = jk
            .phi
            .iter()
            .map(|p| {
                w.iter()
                    .map(|&j| p[j] * (t.rows[j].z_hi - t.rows[j].z_lo))
                    .sum::<f64>()
            })
            .collect();
        JackknifePhi::covariance(&d, &d)
    };
    let mut chi2 = 0.0;
    let mut dof = 0;
    for w in windows {
        let v = var(a, ja, w) + var(b, jb, w);
        if !(v > 0.0 && v.is_finite()) {
            continue;
        }
        chi2 += (mass(a, w) - mass(b, w)).powi(2) / v;
        dof += 1;
    }
    Chi2Test::new(chi2, dof).ok()
}

/// How a deep run was set up (reported with its result).
pub(crate) struct DeepSetup {
    /// The final levels.
    pub levels: Levels,
    /// The partner threshold.
    pub partner_z: Option<f64>,
    /// The deep warm-up (collisions per particle).
    pub warmup: f64,
    /// Root tracers per replica.
    pub roots: usize,
    /// The population cap per replica.
    pub cap: usize,
    /// True if the deep blocks were shorter than four relaxation times.
    pub short_blocks: bool,
}

/// The analysis of the per-replica deep accumulators (merged in replica
/// order) against the direct φ.
pub(crate) fn analyse(
    accs: Vec<DeepAcc>,
    direct: &PhiTable,
    direct_jackknife: &JackknifePhi,
    setup: DeepSetup,
) -> Result<DeepTail, SimilarityError> {
    let DeepSetup {
        levels,
        partner_z,
        warmup,
        roots,
        cap,
        short_blocks,
    } = setup;
    let replicas = accs.len();
    let mut per_replica = Vec::with_capacity(replicas);
    let mut halves: Option<[WeightedDistribution; 2]> = None;
    let mut counters = TracerCounters::default();
    let (mut pop, mut snaps, mut maxp) = (0.0, 0u64, 0u64);
    for a in accs {
        pop += a.population;
        snaps += a.snapshots;
        maxp = maxp.max(a.max_population);
        add_counters(&mut counters, &a.counters);
        let [h0, h1] = a.halves;
        let mut whole = h0.clone();
        whole.merge(h1.clone())?;
        per_replica.push(whole.phi().ok());
        halves = Some(match halves {
            None => [h0, h1],
            Some([mut x, mut y]) => {
                x.merge(h0)?;
                y.merge(h1)?;
                [x, y]
            }
        });
    }
    let [first, second] = halves.ok_or_else(|| {
        SimilarityError::InsufficientData("no replicas in the deep sampling".into())
    })?;
    let mut whole = first.clone();
    whole.merge(second.clone())?;
    let phi = whole.phi()?;
    let jackknife = whole.jackknife_phi()?;
    let depth = phi.depth(0.1);
    let z_max_resolved = phi
        .rows
        .iter()
        .filter(|r| r.count >= 2 && r.phi > 0.0 && r.stderr > 0.0 && r.stderr <= 0.1 * r.phi)
        .map(|r| r.z)
        .fold(f64::NAN, f64::max);
    // drift test over the deepest three resolved decades
    let (p1, p2) = (first.phi()?, second.phi()?);
    let z_from = depth
        .map(|(_, phi_min)| {
            phi.rows
                .iter()
                .find(|r| r.phi > 0.0 && r.phi <= 1e3 * phi_min && r.z > 1.0)
                .map_or(f64::NAN, |r| r.z)
        })
        .unwrap_or(f64::NAN);
    let test = if z_from.is_finite() {
        let (j1, j2) = (first.jackknife_phi()?, second.jackknife_phi()?);
        window_chi2(&p1, &j1, &p2, &j2, &paired(&p1, &p2, z_from, (0.3, 0.3)))
    } else {
        None
    };
    let stationarity = Stationarity {
        stationary: test.is_some_and(|t| t.p_value >= 1e-3),
        test,
        z_from,
    };
    let overlap = window_chi2(
        &phi,
        &jackknife,
        direct,
        direct_jackknife,
        &paired(&phi, direct, 0.0, (0.3, 0.1)),
    );
    // the largest share of one replica in the deepest resolved decade
    let max_replica_share = match depth {
        Some((_, phi_min)) if replicas > 1 => {
            let mut share: f64 = 0.0;
            for (j, r) in phi.rows.iter().enumerate() {
                if !(r.phi > 0.0 && r.phi <= 10.0 * phi_min && r.stderr <= 0.3 * r.phi) {
                    continue;
                }
                let vals: Vec<f64> = per_replica
                    .iter()
                    .map(|t| {
                        t.as_ref()
                            .and_then(|t| t.rows.get(j))
                            .map_or(0.0, |x| x.phi)
                    })
                    .collect();
                let sum: f64 = vals.iter().sum();
                if sum > 0.0 {
                    share = share.max(vals.iter().copied().fold(0.0, f64::max) / sum);
                }
            }
            share
        }
        _ => f64::NAN,
    };
    Ok(DeepTail {
        phi,
        depth,
        z_max_resolved,
        levels,
        partner_z,
        warmup,
        tracers: DeepCounts {
            roots,
            replicas,
            mean_population: if snaps > 0 {
                pop / snaps as f64
            } else {
                f64::NAN
            },
            max_population: maxp,
            cap,
            counters,
        },
        stationarity,
        overlap,
        max_replica_share,
        short_blocks,
        jackknife,
    })
}

/// Adds the counters `b` to `a`.
pub(crate) fn add_counters(a: &mut TracerCounters, b: &TracerCounters) {
    a.candidates += b.candidates;
    a.collisions += b.collisions;
    a.reservoir_collisions += b.reservoir_collisions;
    a.removals += b.removals;
    a.emissions += b.emissions;
    a.splits += b.splits;
    a.copies += b.copies;
    a.merges += b.merges;
    a.merged_away += b.merged_away;
    a.capped += b.capped;
    a.max_population = a.max_population.max(b.max_population);
}
