//! The replicas of a run in either dimension, and their checkpointable states.

use crate::{parts, StudyError};
use granular_dsmc::{Axis, Config, EngineState, Ensemble, Levels, Observer, TracerConfig};
use granular_kinetics::ParameterError;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// The replica states of a checkpoint, in either dimension.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReplicaStates {
    /// d = 2.
    D2(Vec<(EngineState<2>, f64)>),
    /// d = 3.
    D3(Vec<(EngineState<3>, f64)>),
}

/// An [`Ensemble`] of replicas in d = 2 or 3 (the dimension of `cfg`).
pub(crate) enum AnyEnsemble {
    D2(Ensemble<2>),
    D3(Ensemble<3>),
}

impl ReplicaStates {
    /// The number of replicas.
    pub fn len(&self) -> usize {
        match self {
            Self::D2(s) => s.len(),
            Self::D3(s) => s.len(),
        }
    }

    /// True if there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The smallest position of the replicas in collisions per particle
    /// (2·collisions/`particles`; all replicas are at the same point
    /// between steps).
    pub(crate) fn collisions_per_particle(&self, particles: usize) -> f64 {
        let c = match self {
            Self::D2(s) => s.iter().map(|x| x.0.clocks.collisions).min(),
            Self::D3(s) => s.iter().map(|x| x.0.clocks.collisions).min(),
        };
        2.0 * c.unwrap_or(0) as f64 / particles.max(1) as f64
    }

    /// The states of blocks of replicas (in block order, covering
    /// 0..`replicas`) joined into those of the whole run.
    pub(crate) fn join(
        blocks: impl IntoIterator<Item = (Range<usize>, ReplicaStates)>,
        replicas: usize,
    ) -> Result<Self, StudyError> {
        let mut d2 = Vec::new();
        let mut d3 = Vec::new();
        for (range, states) in blocks {
            match states {
                Self::D2(s) => d2.push((range, s)),
                Self::D3(s) => d3.push((range, s)),
            }
        }
        match (d2.is_empty(), d3.is_empty()) {
            (false, true) => Ok(Self::D2(parts::join_blocks(d2, replicas)?)),
            (true, false) => Ok(Self::D3(parts::join_blocks(d3, replicas)?)),
            _ => Err(parts::inconsistent("engine states of both dimensions")),
        }
    }

    /// The states of replicas `whole` split into `blocks` (contiguous,
    /// covering `whole`).
    pub(crate) fn split(
        self,
        whole: Range<usize>,
        blocks: &[Range<usize>],
    ) -> Result<Vec<Self>, StudyError> {
        Ok(match self {
            Self::D2(s) => parts::split_blocks(s, whole, blocks)?
                .into_iter()
                .map(Self::D2)
                .collect(),
            Self::D3(s) => parts::split_blocks(s, whole, blocks)?
                .into_iter()
                .map(Self::D3)
                .collect(),
        })
    }
}

impl AnyEnsemble {
    /// Fresh replicas `block` of a run of `cfg` (see [`Ensemble::new_block`]).
    pub(crate) fn new(
        cfg: &Config,
        block: Range<usize>,
        threads: usize,
    ) -> Result<Self, StudyError> {
        Ok(match cfg.dim() {
            2 => Self::D2(Ensemble::new_block(cfg, block, threads)?),
            _ => Self::D3(Ensemble::new_block(cfg, block, threads)?),
        })
    }

    /// Restores checkpointed replicas; the states must match `cfg`'s
    /// dimension and the replica count (of the block).
    pub(crate) fn from_states(
        cfg: &Config,
        states: ReplicaStates,
        replicas: usize,
        threads: usize,
    ) -> Result<Self, StudyError> {
        Ok(match (cfg.dim(), states) {
            (2, ReplicaStates::D2(s)) if s.len() == replicas => {
                Self::D2(Ensemble::from_states(cfg, s, threads)?)
            }
            (3, ReplicaStates::D3(s)) if s.len() == replicas => {
                Self::D3(Ensemble::from_states(cfg, s, threads)?)
            }
            _ => {
                return Err(StudyError::Parameter(ParameterError::Inconsistent(
                    "checkpoint is inconsistent: engine states do not match the study".into(),
                )))
            }
        })
    }

    /// Advances all replicas through `points`, observer k observing replica k.
    pub(crate) fn observe_points<O: Observer<2> + Observer<3> + Send>(
        &mut self,
        axis: Axis,
        points: &[f64],
        observers: &mut [O],
    ) {
        match self {
            Self::D2(e) => e.observe_points(axis, points, observers),
            Self::D3(e) => e.observe_points(axis, points, observers),
        }
    }

    /// Advances replica k from point `from[k]` through `points`, observer k
    /// observing, with at most `max_collisions` collisions each (see
    /// [`Ensemble::observe_points_at_most`]).
    pub(crate) fn observe_points_at_most<O: Observer<2> + Observer<3> + Send>(
        &mut self,
        axis: Axis,
        points: &[f64],
        from: &mut [usize],
        observers: &mut [O],
        max_collisions: u64,
    ) {
        match self {
            Self::D2(e) => e.observe_points_at_most(axis, points, from, observers, max_collisions),
            Self::D3(e) => e.observe_points_at_most(axis, points, from, observers, max_collisions),
        }
    }

    /// Advances all replicas to `until` without observing.
    pub(crate) fn advance_all(&mut self, axis: Axis, until: f64) {
        match self {
            Self::D2(e) => e.advance_all(axis, until),
            Self::D3(e) => e.advance_all(axis, until),
        }
    }

    /// Attaches tracers to every replica (each seeded from its own stream).
    pub(crate) fn attach_tracers(&mut self, cfg: &TracerConfig) -> Result<(), ParameterError> {
        match self {
            Self::D2(e) => e.attach_tracers(cfg),
            Self::D3(e) => e.attach_tracers(cfg),
        }
    }

    /// Replaces the tracers' levels in every replica.
    pub(crate) fn set_tracer_levels(&mut self, levels: &Levels) -> Result<(), ParameterError> {
        match self {
            Self::D2(e) => e.set_tracer_levels(levels),
            Self::D3(e) => e.set_tracer_levels(levels),
        }
    }

    /// The checkpointable states.
    pub(crate) fn states(&self) -> ReplicaStates {
        match self {
            Self::D2(e) => ReplicaStates::D2(e.states()),
            Self::D3(e) => ReplicaStates::D3(e.states()),
        }
    }
}

/// The work of a step (collisions per particle) as given, or 0 if it is
/// not a finite positive number.
pub(crate) fn step_work(work: f64) -> f64 {
    if work.is_finite() && work > 0.0 {
        work
    } else {
        0.0
    }
}

/// One past the last of the ascending `points[next..]` at or below `target`
/// (`next` if none is).
pub(crate) fn points_through(points: &[f64], next: usize, target: f64) -> usize {
    next + points[next..].iter().take_while(|&&p| p <= target).count()
}
