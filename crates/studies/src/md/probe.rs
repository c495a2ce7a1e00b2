//! Snapshots of an MD cooling run in the periodic box for the measured
//! causes of its cooling rate ([`crate::md_cooling::WindowCauses`]): at
//! samples from the end of the fit's transient on, spaced by
//! max(1, τ/8) collisions per particle (so a run of C collisions per
//! particle takes ≈ 8 + 8 ln(C/8) of them, each O(N · modes of the flow
//! band)), the md-cooling study's snapshot analysis
//! ([`crate::md_cooling::run::snapshot_sums`]: a2, the flow-mode energies,
//! the colliding pairs of the contact shell). Read-only: the run's
//! trajectory does not depend on it.

use super::MdSpec;
use crate::md_cooling::run::{snapshot_sums, BinSums, SnapshotSetup};
use crate::md_cooling::Protocol;
use granular_kinetics::{theory, GasProperties};
use granular_md::observe::{ObservationKind, Observer, View};
use granular_md::{Container, MdConfig};
use serde::{Deserialize, Serialize};

/// The snapshots of a run (see the module docs); disabled (no setup) in
/// the circle, for r = 1 and in checkpoints written before it existed.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FlowProbe {
    /// The box, contact shell and flow band (None: disabled).
    setup: Option<SnapshotSetup>,
    /// Collisions per particle of the next snapshot.
    next: f64,
    /// (collisions per particle, the snapshot's sums) of each snapshot.
    snapshots: Vec<(f64, BinSums)>,
}

impl FlowProbe {
    /// The probe of a run of `spec` with configuration `cfg`, its first
    /// snapshot at τ ≥ `from` (the fit's transient for a new run, the
    /// current τ for a resumed one).
    pub fn new<const D: usize>(spec: &MdSpec, cfg: &MdConfig<D>, from: f64) -> Self {
        let Container::PeriodicBox { side } = cfg.container else {
            return Self::default();
        };
        if spec.restitution >= 1.0 {
            return Self::default();
        }
        let sigma = 2.0 * cfg.radius;
        let eta = cfg.container.packing_fraction(cfg.particles, cfg.radius);
        let Ok(gas) = GasProperties::enskog(D, eta, sigma, 1.0) else {
            return Self::default();
        };
        let a2 = theory::a2_hcs_vne(D, spec.restitution);
        let lc = theory::shear_critical_length(&gas, spec.restitution, a2);
        if !(lc.is_finite() && lc > 0.0) {
            return Self::default();
        }
        Self {
            setup: Some(SnapshotSetup::new(side, sigma, lc, &Protocol::default())),
            next: from,
            snapshots: Vec::new(),
        }
    }

    /// The probe of a run restored from a checkpoint at `tau` collisions
    /// per particle: the setup always from `spec` and `cfg` (a stored one is
    /// not trusted: a mutated band would make a snapshot endless), the
    /// stored snapshots up to `tau` and the next snapshot time if they are
    /// finite (a checkpoint without a probe: snapshots from `tau` on).
    pub fn restored<const D: usize>(
        stored: &FlowProbe,
        spec: &MdSpec,
        cfg: &MdConfig<D>,
        tau: f64,
    ) -> Self {
        let mut p = Self::new(spec, cfg, tau);
        if p.enabled() && stored.enabled() {
            p.snapshots = stored
                .snapshots
                .iter()
                .filter(|(t, _)| t.is_finite() && *t <= tau)
                .copied()
                .collect();
            if stored.next.is_finite() && stored.next >= 0.0 {
                p.next = stored.next;
            }
        }
        p
    }

    /// True if the probe takes snapshots.
    pub fn enabled(&self) -> bool {
        self.setup.is_some()
    }

    /// The sums of the snapshots with τ in [`from`, `to`], in time order.
    pub fn between(&self, from: f64, to: f64) -> Vec<BinSums> {
        let eps = 1e-9 * to.abs().max(1.0);
        self.snapshots
            .iter()
            .filter(|(t, _)| *t >= from - eps && *t <= to + eps)
            .map(|(_, b)| *b)
            .collect()
    }

    /// The spacing after a snapshot at `tau`.
    fn spacing(tau: f64) -> f64 {
        (tau / 8.0).max(1.0)
    }
}

impl<const D: usize> Observer<D> for FlowProbe {
    fn observe(&mut self, v: &View<'_, D>) {
        let Some(setup) = &self.setup else { return };
        let tau = v.collisions_per_particle;
        if v.kind != ObservationKind::Sample || tau < self.next || v.temperature <= 0.0 {
            return;
        }
        let mut b = BinSums::default();
        if snapshot_sums(v.positions, v.velocities, v.temperature, setup, &mut b).is_ok() {
            self.snapshots.push((tau, b));
        }
        self.next = tau + Self::spacing(tau);
    }
}
