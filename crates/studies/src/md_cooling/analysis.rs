//! The analysis of a case's record: the relaxation of the elastic phase and
//! its equilibrium controls, the cooling rate on the window split into its
//! two factors, the flow-mode energy and the pre-collision correlations,
//! each with its statistical error (delete-one-group jackknife over the
//! replica groups) and, where it can be estimated, a systematic one.
//!
//! # The decomposition
//! With s = ∫√T dt and τ the collisions per particle, three exact ratios of
//! measured sums over the window (docs/CONVENTIONS.md § 5):
//! A = −Δln T/Δs, ζ/ω = −Δln T/Δτ and ω/√T = Δτ/Δs, so A = (ζ/ω)(ω/√T)
//! identically. Enskog theory (first Sonine order, the *measured* a2):
//! ω/√T = c_d nχσ^{d−1}(1 − a2/16), c_d = 2π^{(d−1)/2}/Γ(d/2), and
//! ζ/ω = (1 − r²)(1 + 3a2/16)/(d(1 − a2/16)), so
//! A/A_E = [ω/ω_E] · [(ζ/ω)/(ζ/ω)_E]: the **collision-frequency factor**
//! (Enskog's χ) times the **loss-per-collision factor** (molecular chaos).
//! By energy conservation the loss per collision is (1 − r²)⟨(g·σ̂)²⟩/4, so
//! the second factor *is* ⟨(g·σ̂)²⟩_coll/(4T) against its chaotic value
//! (1 + 3a2/16)/(1 − a2/16) (docs/CONVENTIONS.md § 2, § 5).
//! The collision-frequency factor is split once more with the χ the same
//! system has in elastic equilibrium (χ_eq = ω/(c_d nσ^{d−1}(1 − a2/16)√T)
//! of the elastic phase): χ_eq/χ_Enskog (the equation of state, finite N)
//! times the rest (what cooling changes).
//!
//! # Chaotic values of the colliding pairs
//! For two independent velocities of f = f_M(1 + a2 S2(c²)) and the
//! collision weight |g| (∫(g·σ̂)Θ dσ̂ ∝ |g|), to first order in a2, in
//! d = 2 and 3 (Gaussian moments of the centre-of-mass and relative
//! velocities; derived for this study, checked by quadrature in the tests):
//! ⟨v1·v2⟩_coll = −(T/2)(1 − a2/4), ⟨(g·σ̂)²⟩_coll = 4T(1 + 3a2/16)/(1 − a2/16),
//! ⟨g·σ̂⟩_coll = √(πT)/(1 − a2/16). In elastic equilibrium (a2 = the
//! microcanonical −2/(dN + 2)) they are exact.
//!
//! # Flow modes
//! If a fraction f of the kinetic energy is a smooth flow u(x), the gas
//! collides at the thermal temperature T(1 − f): the frequency factor
//! becomes √(1 − f), the loss factor (1 − f) (the flow is not dissipated
//! by collisions), A/A_E = (1 − f)^{3/2}, and colliding partners share u:
//! ⟨v1·v2⟩_coll/T = −(1 − f)(1 − a2/4)/2 + d f. The study measures f in the
//! band of wave numbers k ≤ band·k⊥ ([`granular_md::correlations`]); the
//! residual A/(A_E(1 − f)^{3/2}) is what the flow does not explain.

use super::run::{BinSums, CaseRecord, BIN_FIELDS};
use super::spec::{Start, RADIUS};
use crate::StudyError;
use granular_kinetics::enskog::{chi, particle_volume};
use granular_kinetics::{theory, ParameterError};
use granular_similarity::stats::jackknife;
use granular_similarity::Estimate;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A measured number with its statistical and systematic errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantity {
    /// The value.
    pub value: f64,
    /// Statistical error (jackknife over replica groups).
    pub stat: f64,
    /// Systematic error (0 where none is estimated).
    pub sys: f64,
}

impl Quantity {
    /// A value with a statistical error only.
    pub fn stat(e: Estimate) -> Self {
        Self {
            value: e.value,
            stat: e.stderr,
            sys: 0.0,
        }
    }

    /// The total error √(stat² + sys²).
    pub fn total(&self) -> f64 {
        self.stat.hypot(self.sys)
    }

    /// (value − reference)/total error.
    pub fn pull(&self, reference: f64) -> f64 {
        (self.value - reference) / self.total()
    }
}

/// The chaotic (molecular-chaos, first Sonine order) ⟨v1·v2⟩_coll/T of the
/// colliding pairs: −(1 − a2/4)/2 (module docs).
pub fn chaotic_pair_dot(a2: f64) -> f64 {
    -0.5 * (1.0 - a2 / 4.0)
}

/// The chaotic ⟨(g·σ̂)²⟩_coll/(4T): (1 + 3a2/16)/(1 − a2/16) (module docs).
pub fn chaotic_normal_speed2(a2: f64) -> f64 {
    (1.0 + 3.0 * a2 / 16.0) / (1.0 - a2 / 16.0)
}

/// The chaotic ⟨g·σ̂⟩_coll/√(πT): 1/(1 − a2/16) (module docs).
pub fn chaotic_normal_speed(a2: f64) -> f64 {
    1.0 / (1.0 - a2 / 16.0)
}

/// The Enskog theory of a case, with n and σ from the MD's box (N/L^d, σ = 2a).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CaseTheory {
    /// Number density N/L^d.
    pub density: f64,
    /// Packing fraction N v_p/L^d.
    pub packing_fraction: f64,
    /// Enskog's χ (Henderson d = 2, Carnahan–Starling d = 3).
    pub chi: f64,
    /// c_d n σ^{d−1}: the collision frequency per √T over χ(1 − a2/16).
    pub frequency_per_chi: f64,
    /// van Noije–Ernst a2 of the HCS.
    pub a2_vne: f64,
    /// The microcanonical a2 = −2/(dN + 2) of the elastic N-particle gas.
    pub a2_microcanonical: f64,
    /// Enskog A with the van Noije–Ernst a2 (what `granular md` compares with).
    pub haff_a_vne: f64,
}

impl CaseTheory {
    fn new(rec: &CaseRecord) -> Self {
        Self::of(
            rec.case.dim,
            rec.particles,
            rec.side,
            2.0 * RADIUS,
            rec.case.restitution,
        )
    }

    /// The theory of `particles` spheres (d = 3) or disks (d = 2) of
    /// diameter `sigma` in a periodic box of side `side`, restitution `r`.
    pub fn of(d: usize, particles: usize, side: f64, sigma: f64, r: f64) -> Self {
        let density = particles as f64 / side.powi(d as i32);
        let eta = density * particle_volume(d, sigma);
        let chi = chi(d, eta);
        let df = d as f64;
        // c_d = 2π^{(d−1)/2}/Γ(d/2): 2√π (d = 2), 4√π (d = 3)
        let cd = if d == 2 {
            2.0 * PI.sqrt()
        } else {
            4.0 * PI.sqrt()
        };
        let frequency_per_chi = cd * density * sigma.powi(d as i32 - 1);
        let a2_vne = theory::a2_hcs_vne(d, r);
        Self {
            density,
            packing_fraction: eta,
            chi,
            frequency_per_chi,
            a2_vne,
            a2_microcanonical: -2.0 / (df * particles as f64 + 2.0),
            haff_a_vne: (1.0 - r * r) * (1.0 + 3.0 * a2_vne / 16.0) / df * frequency_per_chi * chi,
        }
    }

    /// Enskog's ω/√T at a2.
    pub fn omega(&self, a2: f64) -> f64 {
        self.frequency_per_chi * self.chi * (1.0 - a2 / 16.0)
    }
}

/// The relaxation of the elastic phase: per window (1 bin) the χ of the
/// collision frequency, a2 and S(k) of the lowest shell; relaxed from the
/// first window on which each stays within 3σ of its reference (χ, S: their
/// mean over the second half of the phase; a2: the exact microcanonical
/// value).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Relaxation {
    /// χ measured per window.
    pub chi: Vec<Estimate>,
    /// a2 per window.
    pub a2: Vec<Estimate>,
    /// S(k) of the lowest shell per window.
    pub structure: Vec<Estimate>,
    /// Windows from which χ is constant (collisions per particle).
    pub chi_relaxed_from: f64,
    /// The same for a2.
    pub a2_relaxed_from: f64,
    /// The same for S(k).
    pub structure_relaxed_from: f64,
    /// True if all three relaxed within the first half of the phase.
    pub relaxed: bool,
    /// The criterion in words.
    pub criterion: String,
}

/// The equilibrium controls of the elastic phase (its second half): exact
/// values of hard spheres in equilibrium.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Equilibrium {
    /// χ of the collision frequency (ω/(c_d nσ^{d−1}(1 − a2/16)√T)).
    pub chi: Quantity,
    /// χ/χ_Enskog − 1 (the equation of state at this N).
    pub chi_deviation: Quantity,
    /// a2 (exact: the microcanonical value).
    pub a2: Quantity,
    /// ⟨g·σ̂⟩_coll/√(πT) from the collision counters (exact: 1/(1 − a2/16)).
    pub normal_speed: Quantity,
    /// ⟨v1·v2⟩_coll/T from the contact shell (exact: −(1 − a2/4)/2).
    pub pair_dot: Quantity,
    /// ⟨(g·σ̂)²⟩_coll/(4T) from the contact shell (exact: (1 + 3a2/16)/(1 − a2/16)).
    pub contact_normal_speed2: Quantity,
    /// Flow-mode excess fraction (exact: 0).
    pub flow: Quantity,
}

/// The cooling results on one window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cooling {
    /// The window in collisions per particle after the switch.
    pub window: (f64, f64),
    /// A = −Δln T/Δs.
    pub haff_a: Quantity,
    /// a2 (snapshots).
    pub a2: Quantity,
    /// A/A_Enskog(measured a2).
    pub ratio: Quantity,
    /// A/A_Enskog(van Noije–Ernst a2).
    pub ratio_vne: Quantity,
    /// The collision-frequency factor ω/ω_Enskog(a2).
    pub frequency: Quantity,
    /// Its static part χ_eq/χ_Enskog (None without an elastic phase).
    pub frequency_static: Option<Quantity>,
    /// Its dynamic part ω/ω_Enskog(χ_eq) (None without an elastic phase).
    pub frequency_dynamic: Option<Quantity>,
    /// The loss-per-collision factor (ζ/ω)/(ζ/ω)_Enskog(a2) =
    /// ⟨(g·σ̂)²⟩_coll/(4T) over its chaotic value.
    pub loss: Quantity,
    /// ⟨(g·σ̂)²⟩_coll/(4T) (collision counters).
    pub normal_speed2: Quantity,
    /// ⟨g·σ̂⟩_coll/√(πT) (collision counters).
    pub normal_speed: Quantity,
    /// Its chaotic value 1/(1 − a2/16).
    pub normal_speed_chaos: f64,
    /// ⟨v1·v2⟩_coll/T (contact shell; systematic from the shell's bias of
    /// ⟨(g·σ̂)²⟩ against the exact counters).
    pub pair_dot: Quantity,
    /// Its chaotic value −(1 − a2/4)/2.
    pub pair_dot_chaos: f64,
    /// Its value predicted by the measured flow, −(1 − f)(1 − a2/4)/2 + d f.
    pub pair_dot_flow: f64,
    /// ⟨(g·σ̂)²⟩_coll/(4T) from the contact shell (the shell's control).
    pub contact_normal_speed2: Quantity,
    /// Flow-mode excess energy fraction in k < k⊥.
    pub flow_unstable: Quantity,
    /// … in k⊥ ≤ k ≤ band·k⊥.
    pub flow_near: Quantity,
    /// f: the sum of both.
    pub flow: Quantity,
    /// Its transverse (shear) part.
    pub flow_transverse: Quantity,
    /// K⊥ of the lowest shell (1: no enhanced shear).
    pub lowest_transverse: Quantity,
    /// S(k) of the lowest shell (density homogeneity).
    pub structure: Quantity,
    /// The flow's prediction (1 − f)^{3/2} of A/A_E.
    pub flow_prediction: f64,
    /// A/(A_E (1 − f)^{3/2}): what the flow does not explain.
    pub residual: Quantity,
    /// The dynamic frequency factor split at contact (equilibrated start
    /// only; absent in documents written before it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact: Option<ContactSplit>,
}

/// The change of the collision frequency from the elastic phase (its
/// second half) to the cooling window, read off the approaching pairs of
/// the contact shell [σ, σ + δ) (the receding ones leave at r times their
/// approach speed and so crowd the shell of an inelastic gas; they do not
/// collide): ω ∝ (approaching pairs in the shell) × (their mean approach
/// speed), so the dynamic factor ω/ω_E(χ_eq) ≈ `density` × `flux`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactSplit {
    /// Approaching pairs in the shell per snapshot, cooling over elastic:
    /// the change of the pre-collision pair density at contact.
    pub density: Quantity,
    /// Σ w/√T per approaching pair in the shell (w = g·r̂), cooling over
    /// elastic, over the chaotic change (1 − a2_cool/16)/(1 − a2_eq/16):
    /// the approach speed at contact against molecular chaos.
    pub flux: Quantity,
}

/// One cooling bin of the time-resolved record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BinResult {
    /// Start of the bin (collisions per particle after the switch).
    pub tau: f64,
    /// A/A_Enskog(measured a2) on the bin.
    pub ratio: Estimate,
    /// Collision-frequency factor.
    pub frequency: Estimate,
    /// Loss-per-collision factor.
    pub loss: Estimate,
    /// Flow fraction f (snapshot at the bin's end).
    pub flow: Estimate,
    /// ⟨v1·v2⟩_coll/T.
    pub pair_dot: Estimate,
    /// a2.
    pub a2: Estimate,
}

/// The analysis of a case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    /// The case's name.
    pub name: String,
    /// Particles per replica.
    pub particles: usize,
    /// Box side L.
    pub side: f64,
    /// The shear mode's critical length L_c.
    pub critical_length: f64,
    /// The actual L/L_c.
    pub box_over_lc: f64,
    /// Replicas.
    pub replicas: usize,
    /// Replicas lost to inelastic collapse.
    pub collapsed: usize,
    /// Pair collisions simulated.
    pub total_collisions: u64,
    /// Theory.
    pub theory: CaseTheory,
    /// The elastic relaxation (equilibrated start only).
    pub relaxation: Option<Relaxation>,
    /// The equilibrium controls (equilibrated start only).
    pub equilibrium: Option<Equilibrium>,
    /// The window's results.
    pub cooling: Cooling,
    /// The time-resolved bins.
    pub bins: Vec<BinResult>,
}

type Blocks = Vec<Vec<f64>>;

fn blocks_of(rec: &CaseRecord, elastic: bool, b0: usize, b1: usize) -> Blocks {
    rec.groups
        .iter()
        .map(|g| {
            let list = if elastic { &g.elastic } else { &g.cooling };
            let mut s = BinSums::default();
            for b in &list[b0.min(list.len())..b1.min(list.len())] {
                s.add(b);
            }
            s.to_vec()
        })
        .collect()
}

fn jk(blocks: &Blocks, f: impl Fn(&BinSums) -> f64) -> Result<Estimate, StudyError> {
    Ok(jackknife(blocks, |s| f(&BinSums::from_slice(s)))?)
}

fn a2_of(s: &BinSums) -> f64 {
    s.a2 / s.snapshots
}
fn flow_of(s: &BinSums) -> f64 {
    (s.flow_unstable_longitudinal
        + s.flow_unstable_transverse
        + s.flow_near_longitudinal
        + s.flow_near_transverse)
        / s.snapshots
}
fn haff_of(s: &BinSums) -> f64 {
    -s.dlnt / s.ds
}

/// The estimators of one window (a function of its sums) and the theory.
struct Estimators {
    th: CaseTheory,
    d: f64,
    r: f64,
    /// χ_eq of the elastic phase (for the dynamic frequency factor).
    chi_eq: Option<f64>,
}

impl Estimators {
    fn loss_enskog(&self, a2: f64) -> f64 {
        (1.0 - self.r * self.r) * (1.0 + 3.0 * a2 / 16.0) / (self.d * (1.0 - a2 / 16.0))
    }
    fn frequency(&self, s: &BinSums) -> f64 {
        s.dtau / s.ds / self.th.omega(a2_of(s))
    }
    fn loss(&self, s: &BinSums) -> f64 {
        -s.dlnt / s.dtau / self.loss_enskog(a2_of(s))
    }
    fn ratio(&self, s: &BinSums) -> f64 {
        let a2 = a2_of(s);
        haff_of(s) / (self.loss_enskog(a2) * self.th.omega(a2))
    }
    fn pair_dot(s: &BinSums) -> f64 {
        s.contact_flux_dot / s.contact_flux
    }
    fn contact_gn2(s: &BinSums) -> f64 {
        s.contact_flux_normal2 / s.contact_flux / 4.0
    }
    fn gn2(s: &BinSums) -> f64 {
        s.normal_speed2 / s.collisions / 4.0
    }
    fn gn(s: &BinSums) -> f64 {
        s.normal_speed / s.collisions / PI.sqrt()
    }
}

fn relaxed_from(q: &[Estimate], reference: Estimate, bin: f64) -> f64 {
    let mut from = q.len();
    for w in (0..q.len()).rev() {
        let tol = 3.0 * q[w].stderr.hypot(reference.stderr);
        if (q[w].value - reference.value).abs() <= tol {
            from = w;
        } else {
            break;
        }
    }
    from as f64 * bin
}

fn relaxation(rec: &CaseRecord, th: &CaseTheory) -> Result<Relaxation, StudyError> {
    let p = &rec.protocol;
    let nw = p.elastic_bins();
    let chi_of = |s: &BinSums| s.dtau / s.ds / (th.frequency_per_chi * (1.0 - a2_of(s) / 16.0));
    let mut chis = Vec::new();
    let mut a2s = Vec::new();
    let mut ss = Vec::new();
    for w in 0..nw {
        let b = blocks_of(rec, true, w, w + 1);
        chis.push(jk(&b, chi_of)?);
        a2s.push(jk(&b, a2_of)?);
        ss.push(jk(&b, |s| s.structure / s.snapshots)?);
    }
    let late = blocks_of(rec, true, nw / 2, nw);
    let chi_ref = jk(&late, chi_of)?;
    let s_ref = jk(&late, |s| s.structure / s.snapshots)?;
    let a2_ref = Estimate::new(th.a2_microcanonical, 0.0);
    let c = relaxed_from(&chis, chi_ref, p.bin);
    let a = relaxed_from(&a2s, a2_ref, p.bin);
    let s = relaxed_from(&ss, s_ref, p.bin);
    let half = (nw / 2) as f64 * p.bin;
    Ok(Relaxation {
        chi: chis,
        a2: a2s,
        structure: ss,
        chi_relaxed_from: c,
        a2_relaxed_from: a,
        structure_relaxed_from: s,
        relaxed: c <= half && a <= half && s <= half,
        criterion: format!(
            "per window of {} collision(s) per particle: χ of the collision frequency and S(k) of \
             the lowest shell within 3σ of their mean over the second half of the elastic phase, \
             a2 within 3σ of the microcanonical −2/(dN+2), from the window given on; relaxed if \
             all three are so from τ ≤ {half} (half of the {} elastic collisions per particle)",
            p.bin, p.elastic_collisions
        ),
    })
}

fn equilibrium(rec: &CaseRecord, th: &CaseTheory) -> Result<Equilibrium, StudyError> {
    let nw = rec.protocol.elastic_bins();
    let late = blocks_of(rec, true, nw / 2, nw);
    let chi_of = |s: &BinSums| s.dtau / s.ds / (th.frequency_per_chi * (1.0 - a2_of(s) / 16.0));
    let chi = Quantity::stat(jk(&late, chi_of)?);
    let shell_bias = |s: &BinSums| {
        // the shell's ⟨w²⟩ against the exact chaotic value: its relative bias
        Estimators::contact_gn2(s) / chaotic_normal_speed2(a2_of(s)) - 1.0
    };
    let bias = jk(&late, shell_bias)?.value.abs();
    let mut dot = Quantity::stat(jk(&late, Estimators::pair_dot)?);
    dot.sys = dot.value.abs() * bias;
    Ok(Equilibrium {
        chi_deviation: Quantity::stat(jk(&late, |s| chi_of(s) / th.chi - 1.0)?),
        chi,
        a2: Quantity::stat(jk(&late, a2_of)?),
        normal_speed: Quantity::stat(jk(&late, Estimators::gn)?),
        pair_dot: dot,
        contact_normal_speed2: Quantity::stat(jk(&late, Estimators::contact_gn2)?),
        flow: Quantity::stat(jk(&late, flow_of)?),
    })
}

/// The contact split of the frequency factor ([`ContactSplit`]): the
/// jackknife over the groups of (elastic second half, cooling window)
/// together; systematic the shift with the window's later start.
fn contact_split(
    rec: &CaseRecord,
    win: &Blocks,
    late: &Blocks,
) -> Result<ContactSplit, StudyError> {
    let nw = rec.protocol.elastic_bins();
    let el = blocks_of(rec, true, nw / 2, nw);
    let joined = |w: &Blocks| -> Blocks {
        el.iter()
            .zip(w)
            .map(|(e, c)| e.iter().chain(c).copied().collect())
            .collect()
    };
    let density = |x: &[f64]| {
        let (e, c) = (
            BinSums::from_slice(&x[..BIN_FIELDS]),
            BinSums::from_slice(&x[BIN_FIELDS..]),
        );
        (c.contact_approaching / c.snapshots) / (e.contact_approaching / e.snapshots)
    };
    let flux = |x: &[f64]| {
        let (e, c) = (
            BinSums::from_slice(&x[..BIN_FIELDS]),
            BinSums::from_slice(&x[BIN_FIELDS..]),
        );
        let chaos = (1.0 - a2_of(&c) / 16.0) / (1.0 - a2_of(&e) / 16.0);
        (c.contact_flux / c.contact_approaching) / (e.contact_flux / e.contact_approaching) / chaos
    };
    let (jw, jl) = (joined(win), joined(late));
    let q = |f: &dyn Fn(&[f64]) -> f64| -> Result<Quantity, StudyError> {
        let a = jackknife(&jw, f)?;
        let b = jackknife(&jl, f)?;
        Ok(Quantity {
            value: a.value,
            stat: a.stderr,
            sys: (a.value - b.value).abs(),
        })
    };
    Ok(ContactSplit {
        density: q(&density)?,
        flux: q(&flux)?,
    })
}

/// Analyses a case's record (the window and bins of its protocol).
pub fn analyse(rec: &CaseRecord) -> Result<CaseResult, StudyError> {
    let p = &rec.protocol;
    if rec.groups.len() < 2 {
        return Err(ParameterError::Inconsistent(format!(
            "case {}: {} replica group(s), the jackknife needs 2",
            rec.case.name(),
            rec.groups.len()
        ))
        .into());
    }
    let th = CaseTheory::new(rec);
    let (relax, eq) = if rec.case.start == Start::Equilibrated && p.elastic_bins() >= 2 {
        (Some(relaxation(rec, &th)?), Some(equilibrium(rec, &th)?))
    } else {
        (None, None)
    };
    let est = Estimators {
        th,
        d: rec.case.dim as f64,
        r: rec.case.restitution,
        chi_eq: eq.as_ref().map(|e| e.chi.value),
    };
    let (b0, bl, b1) = (
        p.bin_of(p.window.0),
        p.bin_of(p.window_late_start),
        p.bin_of(p.window.1),
    );
    let win = blocks_of(rec, false, b0, b1);
    let late = blocks_of(rec, false, bl, b1);
    // a quantity on the window, its systematic the shift to the later start
    let q = |f: &dyn Fn(&BinSums) -> f64| -> Result<Quantity, StudyError> {
        let a = jk(&win, f)?;
        let b = jk(&late, f)?;
        Ok(Quantity {
            value: a.value,
            stat: a.stderr,
            sys: (a.value - b.value).abs(),
        })
    };
    let ratio = q(&|s| est.ratio(s))?;
    let a2 = q(&a2_of)?;
    let frequency = q(&|s| est.frequency(s))?;
    let flow = q(&flow_of)?;
    let dim = est.d;
    let flow_prediction = (1.0 - flow.value).powf(1.5);
    let residual = q(&|s| est.ratio(s) / (1.0 - flow_of(s)).powf(1.5))?;
    let (frequency_static, frequency_dynamic) = match (&eq, est.chi_eq) {
        (Some(e), Some(chi_eq)) => {
            let st = Quantity {
                value: chi_eq / th.chi,
                stat: e.chi.stat / th.chi,
                sys: 0.0,
            };
            let mut dy = q(&|s| est.frequency(s) * th.chi / chi_eq)?;
            // the error of χ_eq (independent replicas' elastic phase: the
            // same replicas, so correlated; added in quadrature as an upper bound)
            dy.stat = dy.stat.hypot(dy.value * e.chi.stat / chi_eq);
            (Some(st), Some(dy))
        }
        _ => (None, None),
    };
    let shell_bias = jk(&win, |s| {
        Estimators::contact_gn2(s) / Estimators::gn2(s) - 1.0
    })?
    .value
    .abs();
    let mut pair_dot = q(&Estimators::pair_dot)?;
    pair_dot.sys = pair_dot.sys.hypot(pair_dot.value.abs() * shell_bias);
    let contact = match eq {
        Some(_) => Some(contact_split(rec, &win, &late)?),
        None => None,
    };
    let cooling = Cooling {
        window: p.window,
        haff_a: q(&haff_of)?,
        ratio_vne: q(&|s| haff_of(s) / th.haff_a_vne)?,
        loss: q(&|s| est.loss(s))?,
        normal_speed2: q(&Estimators::gn2)?,
        normal_speed: q(&Estimators::gn)?,
        normal_speed_chaos: chaotic_normal_speed(a2.value),
        pair_dot_chaos: chaotic_pair_dot(a2.value),
        pair_dot_flow: -(1.0 - flow.value) * (1.0 - a2.value / 4.0) / 2.0 + dim * flow.value,
        pair_dot,
        contact_normal_speed2: q(&Estimators::contact_gn2)?,
        flow_unstable: q(&|s| {
            (s.flow_unstable_longitudinal + s.flow_unstable_transverse) / s.snapshots
        })?,
        flow_near: q(&|s| (s.flow_near_longitudinal + s.flow_near_transverse) / s.snapshots)?,
        flow_transverse: q(&|s| {
            (s.flow_unstable_transverse + s.flow_near_transverse) / s.snapshots
        })?,
        lowest_transverse: q(&|s| s.lowest_transverse / s.snapshots)?,
        structure: q(&|s| s.structure / s.snapshots)?,
        flow,
        flow_prediction,
        residual,
        frequency_static,
        frequency_dynamic,
        ratio,
        a2,
        frequency,
        contact,
    };
    let mut bins = Vec::new();
    for b in 0..p.cooling_bins() {
        let blk = blocks_of(rec, false, b, b + 1);
        if blk.iter().any(|x| x[8] == 0.0) {
            continue; // no snapshot in the bin
        }
        bins.push(BinResult {
            tau: b as f64 * p.bin,
            ratio: jk(&blk, |s| est.ratio(s))?,
            frequency: jk(&blk, |s| est.frequency(s))?,
            loss: jk(&blk, |s| est.loss(s))?,
            flow: jk(&blk, flow_of)?,
            pair_dot: jk(&blk, Estimators::pair_dot)?,
            a2: jk(&blk, a2_of)?,
        });
    }
    debug_assert_eq!(win[0].len(), BIN_FIELDS);
    Ok(CaseResult {
        name: rec.case.name(),
        particles: rec.particles,
        side: rec.side,
        critical_length: rec.critical_length,
        box_over_lc: rec.side / rec.critical_length,
        replicas: rec.replicas,
        collapsed: rec.collapsed,
        total_collisions: rec.total_collisions,
        theory: th,
        relaxation: relax,
        equilibrium: eq,
        cooling,
        bins,
    })
}

/// The measured causes of one run's A/A_Enskog on its homogeneous window
/// (what `granular md` prints): the study's decomposition
/// A/A_E = F_ω · F_loss with the *measured* a2, from the run's own Haff A
/// and collision frequency on the window and from snapshots of the
/// configuration taken in it ([`crate::md::probe::FlowProbe`]: a2, the
/// flow-mode energy, the colliding pairs of the contact shell). A single
/// run has no elastic phase, so χ_eq/χ_Enskog (the static part of F_ω) is
/// not measured here (`granular md-cooling` measures it). Errors: A's
/// from the fit; the snapshot quantities' by the delete-one-block jackknife
/// over blocks of consecutive snapshots (snapshots ≥ 1 collision per
/// particle apart; the flow modes are correlated over longer times, so
/// these errors are lower bounds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WindowCauses {
    /// Snapshots analysed in the window.
    pub snapshots: usize,
    /// Jackknife blocks (consecutive snapshots).
    pub blocks: usize,
    /// a2 measured on the snapshots.
    pub a2: Estimate,
    /// Enskog A with the measured a2.
    pub haff_a_enskog: f64,
    /// A/A_Enskog(measured a2).
    pub ratio: Estimate,
    /// The collision-frequency factor F_ω = (ω/√T)_MD/(c_d nχσ^{d−1}(1 − a2/16)),
    /// χ of Enskog (Henderson d = 2, Carnahan–Starling d = 3).
    pub frequency: Estimate,
    /// The loss-per-collision factor F_loss = (A/A_E)/F_ω: the loss per
    /// collision against molecular chaos, (1 − r²)(1 + 3a2/16)/(d(1 − a2/16)).
    pub loss: Estimate,
    /// ⟨v1·v2⟩_coll/T of the approaching pairs of the contact shell.
    pub pair_dot: Estimate,
    /// Its chaotic value −(1 − a2/4)/2.
    pub pair_dot_chaos: f64,
    /// Its value for the measured flow, −(1 − f)(1 − a2/4)/2 + d f.
    pub pair_dot_flow: f64,
    /// f: the kinetic energy of the flow band k ≤ 2k⊥ (and the lowest
    /// shell) above equipartition, as a fraction of the total.
    pub flow: Estimate,
    /// Its transverse (shear) part.
    pub flow_transverse: Estimate,
    /// K⊥ of the lowest shell over its equipartition value (1: no shear flow).
    pub lowest_transverse: Estimate,
    /// The flow's prediction (1 − f)^{3/2} of A/A_E.
    pub flow_prediction: f64,
    /// A/(A_E (1 − f)^{3/2}): what the flow does not explain.
    pub residual: Estimate,
    /// The measured cause in words.
    pub cause: String,
}

/// The measured causes ([`WindowCauses`]) of a run of `particles` in a
/// periodic box of side `side` (diameter `sigma`, dimension `d`,
/// restitution `r`) whose window has the Haff A `haff_a` (with its total
/// error) and the collision frequency `omega_over_sqrt_t`, from the
/// snapshot sums taken in the window (one [`BinSums`] per snapshot, in
/// time order). None with fewer than 2 snapshots.
#[allow(clippy::too_many_arguments)]
pub fn window_causes(
    d: usize,
    particles: usize,
    side: f64,
    sigma: f64,
    r: f64,
    haff_a: Estimate,
    omega_over_sqrt_t: f64,
    snapshots: &[BinSums],
) -> Result<Option<WindowCauses>, StudyError> {
    let n = snapshots.len();
    if n < 2 {
        return Ok(None);
    }
    let th = CaseTheory::of(d, particles, side, sigma, r);
    let est = Estimators {
        th,
        d: d as f64,
        r,
        chi_eq: None,
    };
    // blocks of consecutive snapshots: at most 8, as equal as they come
    let nb = n.min(8);
    let blocks: Blocks = (0..nb)
        .map(|k| {
            let mut s = BinSums::default();
            for b in &snapshots[k * n / nb..(k + 1) * n / nb] {
                s.add(b);
            }
            s.to_vec()
        })
        .collect();
    let a2 = jk(&blocks, a2_of)?;
    let flow = jk(&blocks, flow_of)?;
    let pair_dot = jk(&blocks, Estimators::pair_dot)?;
    let flow_transverse = jk(&blocks, |s| {
        (s.flow_unstable_transverse + s.flow_near_transverse) / s.snapshots
    })?;
    let lowest_transverse = jk(&blocks, |s| s.lowest_transverse / s.snapshots)?;
    let enskog = est.loss_enskog(a2.value) * th.omega(a2.value);
    // the errors of A (fit) and of a2 (through A_E(a2)) in quadrature
    let ratio_of = |a2: f64| haff_a.value / (est.loss_enskog(a2) * th.omega(a2));
    let da2 = (ratio_of(a2.value + a2.stderr) - ratio_of(a2.value - a2.stderr)).abs() / 2.0;
    let ratio = Estimate::new(haff_a.value / enskog, (haff_a.stderr / enskog).hypot(da2));
    let freq_of = |a2: f64| omega_over_sqrt_t / th.omega(a2);
    let frequency = Estimate::new(
        freq_of(a2.value),
        (freq_of(a2.value + a2.stderr) - freq_of(a2.value - a2.stderr)).abs() / 2.0,
    );
    let loss = Estimate::new(
        ratio.value / frequency.value,
        ratio.stderr / frequency.value,
    );
    let flow_prediction = (1.0 - flow.value).powf(1.5);
    let residual = Estimate::new(
        ratio.value / flow_prediction,
        (ratio.stderr / flow_prediction)
            .hypot(ratio.value * 1.5 * flow.stderr / (1.0 - flow.value) / flow_prediction),
    );
    let mut c = WindowCauses {
        snapshots: n,
        blocks: nb,
        a2,
        haff_a_enskog: enskog,
        ratio,
        frequency,
        loss,
        pair_dot,
        pair_dot_chaos: chaotic_pair_dot(a2.value),
        pair_dot_flow: -(1.0 - flow.value) * (1.0 - a2.value / 4.0) / 2.0 + d as f64 * flow.value,
        flow,
        flow_transverse,
        lowest_transverse,
        flow_prediction,
        residual,
        cause: String::new(),
    };
    c.cause = c.cause_in_words();
    Ok(Some(c))
}

impl WindowCauses {
    /// The deviation from Enskog named by its measured cause: none within 2
    /// errors; the flow modes if the residual after (1 − f)^{3/2} is within
    /// 2 errors of 1 while f is measured (> 2 errors of 0); otherwise
    /// what is left, with the larger factor named.
    fn cause_in_words(&self) -> String {
        let pull = |e: &Estimate, x: f64| (e.value - x) / e.stderr.max(f64::MIN_POSITIVE);
        let dev = 100.0 * (self.ratio.value - 1.0);
        let p = pull(&self.ratio, 1.0);
        if p.abs() < 2.0 {
            return format!(
                "A agrees with Enskog (measured a2) within its error ({dev:+.1} %, {p:+.1}σ): no deviation to explain"
            );
        }
        let pr = pull(&self.residual, 1.0);
        let pf = pull(&self.flow, 0.0);
        if pr.abs() < 2.0 && pf > 2.0 {
            return format!(
                "the {dev:+.1} % ({p:+.1}σ) is the kinetic energy of the long-wavelength flow modes, f = {:.1} % (the gas collides and dissipates at the thermal T(1 − f)): the residual after (1 − f)^(3/2) is {:+.1} ± {:.1} %, not a failure of molecular chaos at the scale of a collision",
                100.0 * self.flow.value,
                100.0 * (self.residual.value - 1.0),
                100.0 * self.residual.stderr,
            );
        }
        let (name, x) = if (self.frequency.value - 1.0).abs() >= (self.loss.value - 1.0).abs() {
            ("the collision frequency", self.frequency.value - 1.0)
        } else {
            ("the loss per collision", self.loss.value - 1.0)
        };
        format!(
            "the {dev:+.1} % ({p:+.1}σ) is not the flow modes' (f = {:.1} %, residual {:+.1} ± {:.1} %, {pr:+.1}σ): mostly {name} ({:+.1} %)",
            100.0 * self.flow.value,
            100.0 * (self.residual.value - 1.0),
            100.0 * self.residual.stderr,
            100.0 * x,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chaotic values of the colliding pairs to first order in a2,
    /// against a deterministic quadrature over the centre-of-mass and
    /// relative velocities (scaled c = v/v_T, Maxwellian e^{−c²}: c1 = C +
    /// γ/2, c2 = C − γ/2, weight e^{−2C²−γ²/2}|γ|, the σ̂ integral of the
    /// collision weight (γ·σ̂)Θ done in closed form: (γ·σ̂)² → k_d γ², k_d =
    /// 2/3 (d = 2), 1/2 (d = 3); γ·σ̂ → j_d|γ|, j_d = π/4, 2/3). With f =
    /// f_M(1 + a2 S), S = S2(c1²) + S2(c2²), every average is
    /// (N0 + a2 N1)/(D0 + a2 D1), so its value and slope at a2 = 0 follow from four
    /// integrals. Tolerance 10⁻³ (the midpoint rule's error is ≈ 10⁻⁵);
    /// rejects a slope of the wrong sign or a missing a2 term (slopes 1/8,
    /// 1/4, 1/16 against 0).
    fn chaotic_values_by_quadrature(d: usize) {
        let df = d as f64;
        let s2 = |x: f64| x * x / 2.0 - (df + 2.0) * x / 2.0 + df * (df + 2.0) / 8.0;
        let (kd, jd) = if d == 2 {
            (2.0 / 3.0, PI / 4.0)
        } else {
            (0.5, 2.0 / 3.0)
        };
        let t = 0.5; // T = v_T²/2
        let (nc, ng, na) = (300usize, 400usize, 96usize);
        let (cmax, gmax) = (4.0, 7.0);
        let (hc, hg) = (cmax / nc as f64, gmax / ng as f64);
        let ha = PI / na as f64;
        // [D0, D1] and per quantity [N0, N1]
        let mut den = [0.0; 2];
        let mut num = [[0.0; 2]; 3];
        for i in 0..nc {
            let c = (i as f64 + 0.5) * hc;
            for j in 0..ng {
                let g = (j as f64 + 0.5) * hg;
                let radial =
                    (-2.0 * c * c - g * g / 2.0).exp() * g * (c * g).powi(d as i32 - 1) * hc * hg;
                for k in 0..na {
                    // the angle θ ∈ [0, π] between C and γ (both halves in d = 2)
                    let th = (k as f64 + 0.5) * ha;
                    let jac = if d == 2 { 1.0 } else { th.sin() };
                    let b = c * g * th.cos();
                    let (c1, c2) = (c * c + g * g / 4.0 + b, c * c + g * g / 4.0 - b);
                    let sv = s2(c1) + s2(c2);
                    let w = radial * jac * ha;
                    let dot = c * c - g * g / 4.0;
                    let x = [dot / t, kd * g * g / (4.0 * t), jd * g / (PI * t).sqrt()];
                    den[0] += w;
                    den[1] += w * sv;
                    for q in 0..3 {
                        num[q][0] += w * x[q];
                        num[q][1] += w * sv * x[q];
                    }
                }
            }
        }
        let value = |q: usize| num[q][0] / den[0];
        let slope = |q: usize| (num[q][1] - value(q) * den[1]) / den[0];
        // the collision frequency's own factor (1 − a2/16)
        assert!(
            (den[1] / den[0] + 1.0 / 16.0).abs() < 1e-3,
            "d = {d}: ⟨|g|S⟩/⟨|g|⟩"
        );
        let eps = 1e-4;
        let formulas: [&dyn Fn(f64) -> f64; 3] = [
            &chaotic_pair_dot,
            &chaotic_normal_speed2,
            &chaotic_normal_speed,
        ];
        for (q, f) in formulas.iter().enumerate() {
            let fs = (f(eps) - f(-eps)) / (2.0 * eps);
            assert!(
                (value(q) - f(0.0)).abs() < 1e-3,
                "d = {d}, q = {q}: {} vs {}",
                value(q),
                f(0.0)
            );
            assert!(
                (slope(q) - fs).abs() < 1e-3,
                "d = {d}, q = {q}: slope {} vs {fs}",
                slope(q)
            );
            assert!(fs.abs() > 0.05, "the formula's slope is not the trivial 0");
        }
    }

    #[test]
    fn chaotic_values_d2() {
        chaotic_values_by_quadrature(2);
    }

    #[test]
    fn chaotic_values_d3() {
        chaotic_values_by_quadrature(3);
    }

    /// The causes of a single run from synthetic snapshots: F_ω · F_loss
    /// is A/A_E exactly, the residual is A/(A_E(1 − f)^{3/2}), and the
    /// words name the flow for a deficit of (1 − f)^{3/2}, "agrees" for
    /// A = A_E, and not the flow for a deficit the flow does not hold
    /// (each rejects the other two sentences).
    #[test]
    fn window_causes_name_the_measured_cause() {
        let (d, n, sigma, r) = (2, 1000, 2.0, 0.8);
        let side = (n as f64 * PI / 0.1).sqrt(); // η = 0.1
        let th = CaseTheory::of(d, n, side, sigma, r);
        let snaps = |f: f64| -> Vec<BinSums> {
            (0..10)
                .map(|i| {
                    let w = 1e-3 * (i as f64 - 4.5);
                    BinSums {
                        snapshots: 1.0,
                        a2: -0.02 + w,
                        flow_near_transverse: f + 0.1 * w,
                        contact_flux: 1.0,
                        contact_flux_dot: -0.5 + w,
                        ..Default::default()
                    }
                })
                .collect()
        };
        let a2 = -0.02;
        let loss = (1.0 - r * r) * (1.0 + 3.0 * a2 / 16.0) / (2.0 * (1.0 - a2 / 16.0));
        let a_e = loss * th.omega(a2);
        let run = |a: f64, f: f64| {
            window_causes(
                d,
                n,
                side,
                sigma,
                r,
                Estimate::new(a, 0.002 * a),
                th.omega(a2),
                &snaps(f),
            )
            .unwrap()
            .unwrap()
        };
        let flow = run(a_e * (1.0f64 - 0.04).powf(1.5), 0.04);
        assert!((flow.frequency.value * flow.loss.value / flow.ratio.value - 1.0).abs() < 1e-12);
        assert!((flow.residual.value - flow.ratio.value / flow.flow_prediction).abs() < 1e-12);
        assert!(
            (flow.residual.value - 1.0).abs() < 1e-9,
            "{}",
            flow.residual.value
        );
        assert!(flow.cause.contains("flow modes"), "{}", flow.cause);
        let none = run(a_e, 0.0);
        assert!(none.cause.starts_with("A agrees"), "{}", none.cause);
        let other = run(0.9 * a_e, 0.0);
        assert!(
            other.cause.contains("is not the flow modes'"),
            "{}",
            other.cause
        );
        assert!(
            other.cause.contains("the loss per collision"),
            "{}",
            other.cause
        );
    }

    /// The total error is the quadrature sum, the pull uses it.
    #[test]
    fn quantity_total_and_pull() {
        let q = Quantity {
            value: 1.1,
            stat: 0.03,
            sys: 0.04,
        };
        assert!((q.total() - 0.05).abs() < 1e-12);
        assert!((q.pull(1.0) - 2.0).abs() < 1e-9);
    }
}
