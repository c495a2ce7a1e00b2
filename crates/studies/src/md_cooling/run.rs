//! The runs of a case: replicas of the MD in a periodic box, each an
//! elastic phase (if equilibrated) and a cooling phase, recorded in bins of
//! collisions per particle as additive sums, summed over groups of replicas
//! (the jackknife blocks of the analysis).
//!
//! The bookkeeping is exact: the engine is advanced one pair collision at a
//! time; between collisions T is constant, so s = ∫√T dt and t are summed
//! exactly, and each collision's normal relative speed g·σ̂ is read from
//! the engine's virial counter (Σ σ|Δp| = σ(1 + r)/2 · Σ g·σ̂, m = 1), its
//! energy loss from the energy-loss counter, which also updates T.

use super::spec::{CoolingCase, Protocol, Start, RADIUS};
use crate::StudyError;
use granular_kinetics::vector::{norm2, Vector};
use granular_kinetics::{ConstantRestitution, ParameterError};
use granular_md::correlations::{contact_pairs, mode_energies, ContactSums};
use granular_md::order::fourier_modes;
use granular_md::{Container, InitialVelocities, MdConfig, MdError, Simulation};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The additive record of one bin (an elastic window or a cooling bin) of
/// one replica or summed over replicas. Speeds are in units of √T of the
/// moment (dimensionless), so that bins of a cooling run can be pooled.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BinSums {
    /// Replicas summed.
    pub replicas: f64,
    /// Collisions per particle Δτ = 2ΔN/N.
    pub dtau: f64,
    /// Δs = ∫√T dt (exact: T is constant between collisions).
    pub ds: f64,
    /// Δt.
    pub dt: f64,
    /// Δ ln T over the bin.
    pub dlnt: f64,
    /// Pair collisions ΔN.
    pub collisions: f64,
    /// Σ over the collisions of (g·σ̂)/√T.
    pub normal_speed: f64,
    /// Σ over the collisions of (g·σ̂)²/T.
    pub normal_speed2: f64,
    /// Snapshots (at bin ends) analysed.
    pub snapshots: f64,
    /// Σ over the snapshots of a2 = d/(d+2) ⟨v⁴⟩/⟨v²⟩² − 1.
    pub a2: f64,
    /// Σ over the snapshots of the longitudinal excess energy of the modes
    /// with k < k⊥, as a fraction of the kinetic energy.
    pub flow_unstable_longitudinal: f64,
    /// The same, transverse (shear).
    pub flow_unstable_transverse: f64,
    /// Σ of the longitudinal excess fraction of the modes k⊥ ≤ k ≤ band·k⊥
    /// (and always the lowest shell |n| = 1, also when 2π/L > band·k⊥).
    pub flow_near_longitudinal: f64,
    /// The same, transverse.
    pub flow_near_transverse: f64,
    /// Σ of K⊥ of the lowest shell (|n| = 1): its transverse energy per mode
    /// over (d − 1)T (1 for velocities independent of positions).
    pub lowest_transverse: f64,
    /// Σ of the structure factor S(k) of the lowest shell (mean over its modes).
    pub structure: f64,
    /// Pairs in the contact shell.
    pub contact_pairs: f64,
    /// Approaching pairs in the contact shell.
    pub contact_approaching: f64,
    /// Σ w/√T over the approaching pairs (w = g·r̂).
    pub contact_flux: f64,
    /// Σ w v1·v2/T^{3/2}.
    pub contact_flux_dot: f64,
    /// Σ w³/T^{3/2}.
    pub contact_flux_normal2: f64,
}

/// The number of fields of [`BinSums`] (the length of [`BinSums::to_vec`]).
pub const BIN_FIELDS: usize = 21;

impl BinSums {
    /// The fields in declaration order (a jackknife block).
    pub fn to_vec(&self) -> Vec<f64> {
        vec![
            self.replicas,
            self.dtau,
            self.ds,
            self.dt,
            self.dlnt,
            self.collisions,
            self.normal_speed,
            self.normal_speed2,
            self.snapshots,
            self.a2,
            self.flow_unstable_longitudinal,
            self.flow_unstable_transverse,
            self.flow_near_longitudinal,
            self.flow_near_transverse,
            self.lowest_transverse,
            self.structure,
            self.contact_pairs,
            self.contact_approaching,
            self.contact_flux,
            self.contact_flux_dot,
            self.contact_flux_normal2,
        ]
    }

    /// The inverse of [`BinSums::to_vec`].
    pub fn from_slice(x: &[f64]) -> Self {
        assert_eq!(x.len(), BIN_FIELDS, "BinSums::from_slice");
        Self {
            replicas: x[0],
            dtau: x[1],
            ds: x[2],
            dt: x[3],
            dlnt: x[4],
            collisions: x[5],
            normal_speed: x[6],
            normal_speed2: x[7],
            snapshots: x[8],
            a2: x[9],
            flow_unstable_longitudinal: x[10],
            flow_unstable_transverse: x[11],
            flow_near_longitudinal: x[12],
            flow_near_transverse: x[13],
            lowest_transverse: x[14],
            structure: x[15],
            contact_pairs: x[16],
            contact_approaching: x[17],
            contact_flux: x[18],
            contact_flux_dot: x[19],
            contact_flux_normal2: x[20],
        }
    }

    /// Adds another record field by field.
    pub fn add(&mut self, o: &BinSums) {
        let s: Vec<f64> = self
            .to_vec()
            .iter()
            .zip(o.to_vec())
            .map(|(a, b)| a + b)
            .collect();
        *self = Self::from_slice(&s);
    }
}

/// The records of one replica (or a sum over replicas).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseRecord {
    /// The elastic windows (empty for the uniform start).
    pub elastic: Vec<BinSums>,
    /// The cooling bins, from the moment dissipation is on.
    pub cooling: Vec<BinSums>,
}

impl PhaseRecord {
    fn add(&mut self, o: &PhaseRecord) {
        for (list, other) in [
            (&mut self.elastic, &o.elastic),
            (&mut self.cooling, &o.cooling),
        ] {
            if list.is_empty() {
                *list = vec![BinSums::default(); other.len()];
            }
            for (a, b) in list.iter_mut().zip(other) {
                a.add(b);
            }
        }
    }
}

/// Everything a case's runs produced: the per-group sums and the
/// bookkeeping (the run file of the study).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseRecord {
    /// The case.
    pub case: CoolingCase,
    /// The protocol it ran with.
    pub protocol: Protocol,
    /// Particles per replica.
    pub particles: usize,
    /// Box side L (a = 1, σ = 2).
    pub side: f64,
    /// The shear mode's critical length L_c.
    pub critical_length: f64,
    /// Replicas run.
    pub replicas: usize,
    /// Replicas that ended in inelastic collapse (left out of the sums).
    pub collapsed: usize,
    /// The sums of each jackknife group (replica i in group i mod G).
    pub groups: Vec<PhaseRecord>,
    /// Pair collisions simulated (all replicas, both phases).
    pub total_collisions: u64,
}

/// The seed of replica `i` of `case`: a hash of the case's name mixed with
/// the study's seed (the same case gives the same runs in any study).
pub fn replica_seed(case: &CoolingCase, study_seed: u64, i: usize) -> u64 {
    // FNV-1a of the name
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in case.name().bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h ^ study_seed.wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ (i as u64).wrapping_mul(0xbf58_476d_1ce4_e5b9)
}

/// What a snapshot needs besides the configuration: the box, the contact
/// shell and the flow band (the study's and `granular md`'s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SnapshotSetup {
    /// Box side L.
    pub side: f64,
    /// Particle diameter σ.
    pub sigma: f64,
    /// Width δ of the contact shell in units of σ.
    pub width: f64,
    /// k⊥ = 2π/L_c.
    pub k_crit: f64,
    /// The largest |n|² of the flow band k ≤ band·k⊥ (at least 1: the
    /// lowest shell).
    pub max_n2: i64,
}

impl SnapshotSetup {
    /// The setup of a box of side `side` (particles of diameter `sigma`)
    /// whose shear mode has the critical length `critical_length`, with the
    /// contact shell and flow band of `p`.
    pub fn new(side: f64, sigma: f64, critical_length: f64, p: &Protocol) -> Self {
        let band_n = p.flow_band * side / critical_length;
        Self {
            side,
            sigma,
            width: p.contact_width,
            k_crit: 2.0 * std::f64::consts::PI / critical_length,
            // the band k ≤ band·k⊥, at least the lowest shell
            max_n2: ((band_n * band_n * (1.0 + 1e-12)).floor() as i64).max(1),
        }
    }
}

/// a2 = d/(d+2) ⟨v⁴⟩/⟨v²⟩² − 1 of peculiar velocities (docs/CONVENTIONS.md § 4).
pub fn a2_of<const D: usize>(v: &[Vector<D>]) -> f64 {
    let n = v.len() as f64;
    let mut mean = [0.0; D];
    for x in v {
        for k in 0..D {
            mean[k] += x[k] / n;
        }
    }
    let (mut m2, mut m4) = (0.0, 0.0);
    for x in v {
        let mut c = *x;
        for k in 0..D {
            c[k] -= mean[k];
        }
        let q = norm2(&c);
        m2 += q / n;
        m4 += q * q / n;
    }
    D as f64 / (D as f64 + 2.0) * m4 / (m2 * m2) - 1.0
}

/// Adds the snapshot analyses of one configuration (positions `pos`,
/// velocities `vel` at temperature `temp`) to `b`: a2, the flow-mode
/// energies of the band, K⊥ and S(k) of the lowest shell, the contact
/// shell's collision-flux sums (the fields of [`BinSums`] after
/// `snapshots`).
pub fn snapshot_sums<const D: usize>(
    pos: &[Vector<D>],
    vel: &[Vector<D>],
    temp: f64,
    s: &SnapshotSetup,
    b: &mut BinSums,
) -> Result<(), ParameterError> {
    let n = pos.len() as f64;
    let d = D as f64;
    b.snapshots += 1.0;
    b.a2 += a2_of(vel);
    let energy = n * d * temp / 2.0;
    for shell in mode_energies(pos, vel, s.side, s.max_n2)? {
        let k = shell.wavenumber(s.side) / s.k_crit;
        // the excess over equipartition, split as the parts' baselines T
        // (longitudinal) and (d − 1)T (transverse) per mode
        let m = shell.modes as f64;
        let lon = (shell.longitudinal - m * temp) / energy;
        let tra = (shell.transverse - m * (d - 1.0) * temp) / energy;
        if shell.n2 == 1 {
            b.lowest_transverse += shell.transverse / (m * (d - 1.0) * temp);
        }
        if k < 1.0 {
            b.flow_unstable_longitudinal += lon;
            b.flow_unstable_transverse += tra;
        } else {
            // (every shell returned is in the band: max_n2 below)
            b.flow_near_longitudinal += lon;
            b.flow_near_transverse += tra;
        }
    }
    b.structure += fourier_modes(pos, vel, s.side, temp, 1).structure_mean();
    let c: ContactSums = contact_pairs(pos, vel, s.side, s.sigma, s.width * s.sigma)?.scaled(temp);
    b.contact_pairs += c.pairs as f64;
    b.contact_approaching += c.approaching as f64;
    b.contact_flux += c.flux;
    b.contact_flux_dot += c.flux_dot;
    b.contact_flux_normal2 += c.flux_normal2;
    Ok(())
}

fn snapshot<const D: usize>(
    sim: &Simulation<D, ConstantRestitution>,
    s: &SnapshotSetup,
    b: &mut BinSums,
) -> Result<(), ParameterError> {
    snapshot_sums(&sim.positions(), &sim.velocities(), sim.temperature(), s, b)
}

/// Advances `sim` by `collisions` pair collisions, one at a time, and
/// returns the bin's sums (without snapshot parts); `r` the restitution of
/// the running model.
fn advance_bin<const D: usize>(
    sim: &mut Simulation<D, ConstantRestitution>,
    collisions: u64,
    r: f64,
) -> Result<BinSums, MdError> {
    let n = sim.len() as f64;
    let d = D as f64;
    let half_impulse = sim.sigma() * 0.5 * (1.0 + r);
    let mut b = BinSums {
        replicas: 1.0,
        ..Default::default()
    };
    let mut energy = sim.kinetic_energy();
    let t_start = 2.0 * energy / (d * n);
    let mut temp = t_start;
    let c0 = sim.counters().collisions;
    let target = c0 + collisions;
    while sim.counters().collisions < target {
        let before = *sim.counters();
        let t_prev = sim.time();
        sim.advance_collisions(before.collisions + 1)?;
        let after = *sim.counters();
        if after.collisions == before.collisions {
            break; // no events left (all particles at rest)
        }
        let dt = sim.time() - t_prev;
        b.ds += temp.sqrt() * dt;
        b.dt += dt;
        let gn = (after.virial - before.virial) / half_impulse;
        b.normal_speed += gn / temp.sqrt();
        b.normal_speed2 += gn * gn / temp;
        energy -= after.energy_loss - before.energy_loss;
        temp = 2.0 * energy / (d * n);
    }
    // the exact energy at the end (the running sum only accumulates rounding)
    let t_end = sim.temperature();
    b.collisions = (sim.counters().collisions - c0) as f64;
    b.dtau = 2.0 * b.collisions / n;
    b.dlnt = (t_end / t_start).ln();
    Ok(b)
}

/// The outcome of one replica.
enum Replica {
    Done(PhaseRecord, u64),
    Collapsed(u64),
}

fn run_replica<const D: usize>(
    case: &CoolingCase,
    p: &Protocol,
    n: usize,
    side: f64,
    seed: u64,
    setup: &SnapshotSetup,
) -> Result<Replica, StudyError> {
    let velocities = match case.start {
        Start::Equilibrated => InitialVelocities::Maxwell { temperature: 1.0 },
        Start::Uniform => InitialVelocities::Uniform { v0: 1.0 },
    };
    let cfg = MdConfig::<D>::new(n, RADIUS, Container::periodic_box(side)?)
        .with_tc(0.0)
        .with_velocities(velocities)
        .with_seed(seed);
    let per_bin = ((p.bin * n as f64 / 2.0).round() as u64).max(1);
    let mut rec = PhaseRecord::default();
    let r = case.restitution;
    let mut sim = match case.start {
        Start::Equilibrated => {
            let mut el = Simulation::new(cfg, ConstantRestitution::new(1.0)?)?;
            for k in 0..p.elastic_bins() {
                let mut b = advance_bin(&mut el, per_bin, 1.0)?;
                b.dlnt = 0.0; // (elastic: rounding only)
                if (k + 1) % p.snapshot_every == 0 {
                    snapshot(&el, setup, &mut b)?;
                }
                rec.elastic.push(b);
            }
            // dissipation on: the same state, another collision rule
            Simulation::from_state_record(el.state(), ConstantRestitution::new(r)?)?
        }
        Start::Uniform => Simulation::new(cfg, ConstantRestitution::new(r)?)?,
    };
    for k in 0..p.cooling_bins() {
        let mut b = match advance_bin(&mut sim, per_bin, r) {
            Ok(b) => b,
            Err(MdError::Collapse { .. }) => {
                return Ok(Replica::Collapsed(sim.counters().collisions));
            }
            Err(e) => return Err(e.into()),
        };
        if (k + 1) % p.snapshot_every == 0 {
            snapshot(&sim, setup, &mut b)?;
        }
        rec.cooling.push(b);
    }
    Ok(Replica::Done(rec, sim.counters().collisions))
}

fn run_case_d<const D: usize>(
    case: &CoolingCase,
    p: &Protocol,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<CaseRecord, StudyError> {
    p.validate()?;
    case.validate()?;
    let n = case.particles(p)?;
    let side = case.side(n);
    let lc = case.critical_length()?;
    let setup = SnapshotSetup::new(side, 2.0 * RADIUS, lc, p);
    let k = p.replicas(n);
    let g = p.groups.min(k);
    let mut groups = vec![PhaseRecord::default(); g];
    let (mut collapsed, mut total) = (0usize, 0u64);
    // chunks in parallel, folded in replica order (deterministic sums)
    let chunk = 4 * rayon::current_num_threads().max(1);
    let mut done = 0;
    while done < k {
        let hi = (done + chunk).min(k);
        let out: Vec<Result<Replica, StudyError>> = (done..hi)
            .into_par_iter()
            .map(|i| run_replica::<D>(case, p, n, side, replica_seed(case, p.seed, i), &setup))
            .collect();
        for (i, o) in (done..hi).zip(out) {
            match o? {
                Replica::Done(rec, c) => {
                    groups[i % g].add(&rec);
                    total += c;
                }
                Replica::Collapsed(c) => {
                    collapsed += 1;
                    total += c;
                }
            }
        }
        done = hi;
        progress(done, k);
    }
    Ok(CaseRecord {
        case: *case,
        protocol: *p,
        particles: n,
        side,
        critical_length: lc,
        replicas: k,
        collapsed,
        groups,
        total_collisions: total,
    })
}

/// Runs all replicas of `case` (in parallel on the current rayon pool; the
/// result does not depend on the number of threads), calling `progress`
/// with (replicas done, replicas) after each chunk.
pub fn run_case(
    case: &CoolingCase,
    p: &Protocol,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<CaseRecord, StudyError> {
    match case.dim {
        2 => run_case_d::<2>(case, p, progress),
        3 => run_case_d::<3>(case, p, progress),
        d => Err(ParameterError::out_of_range("dim", d, "2 or 3").into()),
    }
}
