//! The per-replica observer of a steady-state run: what each replica
//! records at the current phase (pilot histograms, the sampling's
//! histogram, cooling rate and block sums, the deep tracers).

use super::{HcsDrive, HcsStudy, SampleCounts};
use crate::deep::DeepAcc;
use granular_dsmc::{Observer, Sample, Snapshot};
use granular_similarity::{
    CoolingAccumulator, ScaledDistribution, SimilarityError, WeightedDistribution,
};
use serde::{Deserialize, Serialize};
use std::time::Instant;

pub(super) struct ReplicaData {
    pub(super) hist: ScaledDistribution,
    pub(super) cool: CoolingAccumulator,
    /// [snapshots, ΣT, Δt, E_diss, E_inj] per block.
    pub(super) blocks: Vec<[f64; 5]>,
    pub(super) counts: SampleCounts,
    pub(super) seconds: f64,
}

/// What a replica's observer records at the current phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub(super) enum Stage {
    /// Nothing (deep warm-up).
    Idle,
    /// The bulk's z into the pilot histogram.
    BulkPilot,
    /// The tracers' (z, w) into the pilot histogram.
    TracerPilot,
    /// The sampling proper.
    #[default]
    Sampling,
}

/// The per-replica observer state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct ReplicaAcc {
    pub(super) dim: usize,
    pub(super) scaled: bool,
    pub(super) hist: ScaledDistribution,
    pub(super) cool: CoolingAccumulator,
    pub(super) blocks: Vec<[f64; 5]>,
    pub(super) current: [f64; 5],
    pub(super) snaps_per_block: usize,
    pub(super) prev: Option<Sample>,
    pub(super) first: Option<Sample>,
    #[serde(skip)]
    pub(super) err: Option<SimilarityError>,
    pub(super) seconds: f64,
    pub(super) particles: usize,
    pub(super) stage: Stage,
    pub(super) pilot: Option<WeightedDistribution>,
    pub(super) deep: Option<DeepAcc>,
    /// Snapshots of the sampling so far, and where its second half starts.
    pub(super) sampled: u64,
    pub(super) half_at: u64,
}

impl<const D: usize> Observer<D> for ReplicaAcc {
    fn observe(&mut self, sample: &Sample, snapshot: &Snapshot<'_, D>) {
        match self.stage {
            Stage::Idle => {}
            Stage::BulkPilot => {
                if let Some(p) = self.pilot.as_mut() {
                    for z in snapshot.z_values() {
                        let _ = p.add(z, 1.0);
                    }
                    p.end_snapshot();
                }
            }
            Stage::TracerPilot => {
                if let (Some(p), Some(t)) = (self.pilot.as_mut(), snapshot.tracer_z_weights()) {
                    for (z, w) in t {
                        let _ = p.add(z, w);
                    }
                    p.end_snapshot();
                }
            }
            Stage::Sampling => {
                if let (Some(d), Some(t)) = (self.deep.as_mut(), snapshot.tracers()) {
                    let h = usize::from(self.sampled >= self.half_at);
                    let t0 = Instant::now();
                    for (z, w) in snapshot.tracer_z_weights().into_iter().flatten() {
                        if let Err(e) = d.halves[h].add(z, w) {
                            self.err = Some(e);
                        }
                    }
                    d.halves[h].end_snapshot();
                    d.population += t.len() as f64;
                    d.snapshots += 1;
                    d.max_population = d.max_population.max(t.len() as u64);
                    d.counters = *t.counters();
                    self.seconds += t0.elapsed().as_secs_f64();
                }
                self.sampled += 1;
                self.record(sample, snapshot.z_values());
            }
        }
    }
}

impl ReplicaAcc {
    /// Checks an accumulator read from a checkpoint against its study:
    /// dimension, drive, particles and bins the study's, and the
    /// invariants of its histograms and cooling blocks
    /// ([`ScaledDistribution::check`], [`CoolingAccumulator::check`]).
    pub(super) fn check(&self, s: &HcsStudy) -> Result<(), String> {
        if self.dim != s.gas.dim()
            || self.scaled != (s.drive == HcsDrive::Scaled)
            || self.particles != s.particles
            || self.snaps_per_block == 0
            || self.sampled > s.snapshots_per_replica() as u64
        {
            return Err(
                "dimension, drive, particles, block length or snapshots not the study's".into(),
            );
        }
        let bins = std::iter::once(self.hist.spec())
            .chain(self.pilot.iter().map(|p| p.spec()))
            .chain(
                self.deep
                    .iter()
                    .flat_map(|d| d.halves.iter().map(|h| h.spec())),
            );
        if bins.into_iter().any(|b| *b != s.bins) {
            return Err("histogram bins not the study's".into());
        }
        // the first and the last sample of the sampling come together, the
        // first not after the last (a first sample dropped: "no snapshots
        // were taken" with exit code 1 at the end, found by the long
        // checkpoint fuzz; a first ahead: an overflow)
        match (&self.first, &self.prev) {
            (None, None) => {}
            (Some(a), Some(b)) if a.collisions <= b.collisions && a.candidates <= b.candidates => {}
            _ => return Err("first and last samples of the sampling not in order".into()),
        }
        let d = s.gas.dim();
        let histograms = self
            .pilot
            .iter()
            .chain(self.deep.iter().flat_map(|x| x.halves.iter()))
            .map(|h| h.check(d));
        std::iter::once(self.hist.check(d))
            .chain(std::iter::once(self.cool.check(d, s.particles)))
            .chain(histograms)
            .collect::<Result<Vec<()>, _>>()
            .map(|_| ())
            .map_err(|e| e.to_string())
    }

    pub(super) fn new(s: &HcsStudy, snaps_per_block: usize) -> Result<Self, SimilarityError> {
        let d = s.gas.dim();
        let coll_per_block = ((snaps_per_block as f64 * s.snapshot_interval * s.particles as f64
            / 2.0)
            .round() as u64)
            .max(1);
        Ok(Self {
            dim: d,
            scaled: s.drive == HcsDrive::Scaled,
            hist: ScaledDistribution::new(d, s.bins, snaps_per_block)?,
            cool: CoolingAccumulator::new(d, s.particles, coll_per_block)?,
            blocks: Vec::new(),
            current: [0.0; 5],
            snaps_per_block,
            prev: None,
            first: None,
            err: None,
            seconds: 0.0,
            particles: s.particles,
            stage: Stage::Sampling,
            pilot: None,
            deep: None,
            sampled: 0,
            half_at: u64::MAX,
        })
    }

    fn record(&mut self, s: &Sample, z: impl Iterator<Item = f64>) {
        if self.err.is_some() {
            return;
        }
        let t0 = Instant::now();
        if let Err(e) = self.observe_inner(s, z) {
            self.err = Some(e);
        }
        self.seconds += t0.elapsed().as_secs_f64();
    }

    fn observe_inner(
        &mut self,
        s: &Sample,
        z: impl Iterator<Item = f64>,
    ) -> Result<(), SimilarityError> {
        for x in z {
            self.hist.add_z(x)?;
        }
        self.hist.end_snapshot();
        if let Some(p) = self.prev {
            // (a previous sample ahead of this one: an inconsistent checkpoint)
            let dc = s.collisions.checked_sub(p.collisions).ok_or_else(|| {
                SimilarityError::InvalidInput(
                    "checkpoint is inconsistent: its previous sample is ahead of the run".into(),
                )
            })?;
            let dt = s.time - p.time;
            if self.scaled {
                self.cool.record_interval(
                    s.ln_temperature - p.ln_temperature,
                    s.reduced_time - p.reduced_time,
                    dt,
                    dc,
                )?;
            } else {
                let tbar = 0.5 * (s.temperature + p.temperature);
                let de = s.energy_dissipated - p.energy_dissipated;
                self.cool.record_interval(
                    -de / (0.5 * self.dim as f64 * tbar),
                    tbar.sqrt() * dt,
                    dt,
                    dc,
                )?;
            }
            self.current[2] += dt;
            self.current[3] += s.energy_dissipated - p.energy_dissipated;
            self.current[4] += s.energy_injected - p.energy_injected;
        } else {
            self.first = Some(*s);
        }
        self.current[0] += 1.0;
        self.current[1] += s.temperature;
        if self.current[0] as usize >= self.snaps_per_block {
            self.blocks.push(std::mem::take(&mut self.current));
        }
        self.prev = Some(*s);
        Ok(())
    }

    pub(super) fn finish(mut self) -> Result<ReplicaData, SimilarityError> {
        if let Some(e) = self.err {
            return Err(e);
        }
        if self.current[0] > 0.0 && self.current[2] > 0.0 {
            self.blocks.push(self.current);
        }
        let (first, last) = match (self.first, self.prev) {
            (Some(a), Some(b)) => (a, b),
            _ => {
                return Err(SimilarityError::InsufficientData(
                    "no snapshots were taken".into(),
                ))
            }
        };
        let collisions = last.collisions - first.collisions;
        Ok(ReplicaData {
            hist: self.hist,
            cool: self.cool,
            blocks: self.blocks,
            counts: SampleCounts {
                collisions,
                collisions_per_particle: 2.0 * collisions as f64 / self.particles as f64,
                snapshots: 0,
                samples: 0,
                candidates: last.candidates - first.candidates,
                blocks: 0,
            },
            seconds: self.seconds,
        })
    }
}
