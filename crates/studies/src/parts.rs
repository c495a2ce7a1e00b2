//! Runs split into parts: blocks of consecutive replicas run apart (by the
//! ranks of an MPI job, say) and merged in replica order, with the bits of
//! the run in one piece.
//!
//! # Why this is exact
//! Replica k of a run uses the random stream
//! [`granular_dsmc::replica_rng`]`(seed, k)` wherever it runs, its engine
//! and observers never look at another replica, and every merge of the
//! replicas' accumulators (φ histograms, cooling-rate blocks, traces) runs
//! in replica order. A part is therefore a *block* k0..k1 of replicas
//! ([`CoolingRun::new_block`](crate::cooling::CoolingRun::new_block),
//! [`HcsRun::new_block`](crate::hcs::HcsRun::new_block)); its results
//! ([`CoolingPart`](crate::cooling::CoolingPart),
//! [`HcsPart`](crate::hcs::HcsPart)) and checkpoints are serialisable, and
//! joined in block order they are exactly those of the whole run.
//!
//! # The one collective step of a run in progress
//! A part advances on its own except where the replicas share something:
//! the deep-tail sampler pools the pilot histograms of *all* replicas to
//! place the splitting levels that every replica then uses (see
//! [`crate::deep`]). That is the [`ReplicaPool`] hook: at the end of every
//! pilot stage each part hands its [`PilotData`] to the pool, and every
//! part gets back the same [`PooledPilot`], merged in replica order. A run
//! that holds all its replicas pools with [`WholeRun`]; a transport (the
//! CLI's MPI one) implements the trait by gathering the parts' data to one
//! process, calling [`PilotData::pool`] there and broadcasting the result.
//! What is pooled is this module's business, how it travels the
//! transport's: a change of the pilot data changes [`PilotData`] and
//! [`PilotData::pool`], not the transport.
//!
//! # Static blocks
//! [`block`] assigns replica blocks of equal size (±1). Replicas of one run
//! cost the same (same N, same number of collisions), so equal blocks
//! balance the work without a scheduler, and contiguous blocks make "in
//! rank order" the same as "in replica order".
//!
//! # Jobs of unequal cost
//! The runs of a phase-diagram sweep differ in cost by orders of
//! magnitude (N grows with X^d), so equal blocks would leave most parts
//! idle. [`balanced`] assigns them by the longest-processing-time rule
//! (Graham, *Bounds on multiprocessing timing anomalies*, SIAM J. Appl.
//! Math. 17, 416 (1969): the makespan is at most 4/3 − 1/(3P) of the
//! optimum). Each job's result is a function of its own seed, and the
//! results are put back in job order, so the assignment changes nothing
//! but the wall-clock time.

use crate::StudyError;
use granular_kinetics::ParameterError;
use granular_similarity::WeightedDistribution;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// Replica block `index` of `parts` (0 ≤ index < parts) of a run of
/// `replicas` replicas: replicas ⌊index·K/P⌋ .. ⌊(index + 1)·K/P⌋, so the
/// blocks are contiguous, in order, cover 0..K and differ in size by at
/// most one. Empty if `parts > replicas` for some indices.
pub fn block(replicas: usize, parts: usize, index: usize) -> Range<usize> {
    let parts = parts.max(1);
    let at = |i: usize| (i as u128 * replicas as u128 / parts as u128) as usize;
    at(index.min(parts))..at((index + 1).min(parts))
}

/// The part (0 … `parts` − 1) of every job of cost `costs[i]`, by the
/// longest-processing-time rule: the jobs by decreasing cost (ties: the
/// lower index first) each go to the part with the least cost so far
/// (ties: the lower part). Deterministic, so every rank of a job computes
/// the same assignment; `parts` = 0 is taken as 1, and a cost that is not
/// a finite positive number counts as 0.
pub fn balanced(costs: &[f64], parts: usize) -> Vec<usize> {
    let parts = parts.max(1);
    let cost = |i: usize| {
        let c = costs[i];
        if c.is_finite() && c > 0.0 {
            c
        } else {
            0.0
        }
    };
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by(|&a, &b| cost(b).total_cmp(&cost(a)).then(a.cmp(&b)));
    let mut load = vec![0.0_f64; parts];
    let mut part = vec![0; costs.len()];
    for i in order {
        let (least, _) = load
            .iter()
            .enumerate()
            .min_by(|(a, x), (b, y)| x.total_cmp(y).then(a.cmp(b)))
            .expect("at least one part");
        part[i] = least;
        load[least] += cost(i);
    }
    part
}

/// An inconsistency between parts (a bug or a foreign file, never bad
/// luck): a parameter error naming what does not fit.
pub(crate) fn inconsistent(what: impl std::fmt::Display) -> StudyError {
    StudyError::Parameter(ParameterError::Inconsistent(format!(
        "parts of a run do not fit together: {what}"
    )))
}

/// The first of the `parts` of a run to be joined, if there is one and all
/// are of the same run (`same(part, first)`); else an inconsistency naming
/// what differs (`what`).
pub(crate) fn first_of_same_run<'a, T>(
    parts: &'a [T],
    same: impl Fn(&T, &T) -> bool,
    what: &str,
) -> Result<&'a T, StudyError> {
    let first = parts.first().ok_or_else(|| inconsistent("no parts"))?;
    if parts.iter().any(|p| !same(p, first)) {
        return Err(inconsistent(what));
    }
    Ok(first)
}

/// Joins the items of blocks of replicas, given in block order, into the
/// items of replicas 0..`replicas`: the blocks must be contiguous and cover
/// exactly 0..`replicas`.
pub(crate) fn join_blocks<T>(
    blocks: impl IntoIterator<Item = (Range<usize>, Vec<T>)>,
    replicas: usize,
) -> Result<Vec<T>, StudyError> {
    let mut all = Vec::with_capacity(replicas);
    for (range, items) in blocks {
        if range.start != all.len() || range.len() != items.len() {
            return Err(inconsistent(format!(
                "block {range:?} with {} items after {} replicas",
                items.len(),
                all.len()
            )));
        }
        all.extend(items);
    }
    if all.len() != replicas {
        return Err(inconsistent(format!(
            "the blocks hold {} of {replicas} replicas",
            all.len()
        )));
    }
    Ok(all)
}

/// The items of replicas `whole` (consecutive) split into `blocks`, which
/// must be contiguous and cover `whole`: a joined state shared out again.
pub(crate) fn split_blocks<T>(
    items: Vec<T>,
    whole: Range<usize>,
    blocks: &[Range<usize>],
) -> Result<Vec<Vec<T>>, StudyError> {
    let covers = blocks.first().is_some_and(|b| b.start == whole.start)
        && blocks.last().is_some_and(|b| b.end == whole.end)
        && blocks.windows(2).all(|w| w[0].end == w[1].start)
        && blocks.iter().all(|b| !b.is_empty());
    if !covers || whole.len() != items.len() {
        return Err(inconsistent(format!(
            "blocks {blocks:?} do not cover replicas {whole:?} ({} items)",
            items.len()
        )));
    }
    let mut it = items.into_iter();
    Ok(blocks
        .iter()
        .map(|b| it.by_ref().take(b.len()).collect())
        .collect())
}

/// Checks that `range` is a non-empty block of 0..`replicas`.
pub(crate) fn check_block(range: &Range<usize>, replicas: usize) -> Result<(), StudyError> {
    if range.is_empty() || range.end > replicas {
        return Err(StudyError::Parameter(ParameterError::Inconsistent(
            format!(
                "replica block {range:?} is not a non-empty block of the {replicas} replicas of the run"
            ),
        )));
    }
    Ok(())
}

/// What one part contributes to the pooling at the end of a deep pilot
/// stage: the pilot histograms of its replicas, in replica order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PilotData {
    /// The part's replicas.
    pub replicas: Range<usize>,
    /// Their pilot histograms (None where a replica has none).
    pub(crate) pilots: Vec<Option<WeightedDistribution>>,
}

/// What every part gets back from the pooling: the pilot histograms of all
/// replicas merged in replica order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PooledPilot(pub(crate) WeightedDistribution);

impl PilotData {
    /// Pools the data of all parts of a run of `replicas` replicas (given
    /// in block order, covering 0..`replicas`): the merge in replica order
    /// that every part then uses.
    pub fn pool(parts: Vec<PilotData>, replicas: usize) -> Result<PooledPilot, StudyError> {
        let all = join_blocks(parts.into_iter().map(|p| (p.replicas, p.pilots)), replicas)?;
        let mut it = all.into_iter().flatten();
        let mut acc = it.next().ok_or_else(|| {
            StudyError::Analysis(granular_similarity::SimilarityError::InsufficientData(
                "no pilot data".into(),
            ))
        })?;
        for other in it {
            acc.merge(other)?;
        }
        Ok(PooledPilot(acc))
    }
}

/// The collective step of a run split into parts (see the module docs).
pub trait ReplicaPool {
    /// Called by every part at the end of every deep pilot stage with its
    /// pilot data, or with the error that stopped it there (so that the
    /// other parts are told instead of waiting). Returns the pilot data of
    /// all replicas pooled in replica order ([`PilotData::pool`]),
    /// identical on every part, or an error if any part failed.
    fn pool(&mut self, local: Result<PilotData, StudyError>) -> Result<PooledPilot, StudyError>;
}

/// The pool of a run that holds all its replicas: pools its own data.
#[derive(Debug, Clone, Copy, Default)]
pub struct WholeRun {
    /// The run's replica count.
    pub replicas: usize,
}

impl ReplicaPool for WholeRun {
    fn pool(&mut self, local: Result<PilotData, StudyError>) -> Result<PooledPilot, StudyError> {
        PilotData::pool(vec![local?], self.replicas)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_cover_the_replicas_in_order() {
        for k in 1..20 {
            for p in 1..=k {
                let b: Vec<_> = (0..p).map(|i| block(k, p, i)).collect();
                assert_eq!(b[0].start, 0);
                assert_eq!(b[p - 1].end, k);
                for w in b.windows(2) {
                    assert_eq!(w[0].end, w[1].start);
                }
                let (lo, hi) = (
                    b.iter().map(|r| r.len()).min().unwrap(),
                    b.iter().map(|r| r.len()).max().unwrap(),
                );
                assert!(lo >= 1 && hi - lo <= 1, "K = {k}, P = {p}: {b:?}");
            }
        }
        assert!(
            block(2, 3, 0).is_empty() || block(2, 3, 1).is_empty() || block(2, 3, 2).is_empty()
        );
    }

    /// The longest-processing-time rule on hand-checked cases, and the
    /// bound of any greedy list schedule (makespan ≤ total/P + largest
    /// job) on a sweep-like spread of costs; an assignment in index order
    /// (blocks) fails that bound here.
    #[test]
    fn balanced_assignment_follows_the_lpt_rule() {
        // Graham's example: LPT gives 7 (3+2+2 | 3+2) where 6 is optimal
        let part = balanced(&[3.0, 3.0, 2.0, 2.0, 2.0], 2);
        assert_eq!(part, vec![0, 1, 0, 1, 0]);
        // equal costs: round robin; a non-finite cost counts as 0
        assert_eq!(balanced(&[1.0; 5], 3), vec![0, 1, 2, 0, 1]);
        assert_eq!(balanced(&[f64::NAN, 1.0], 2), vec![1, 0]);
        assert_eq!(balanced(&[1.0, 2.0], 0), vec![0, 0]);
        assert!(balanced(&[], 4).is_empty());
        // costs ∝ X² over a log-spaced X (a phase sweep), 3 replicas each
        let costs: Vec<f64> = (0..8)
            .flat_map(|i| [30f64.powf(i as f64 / 7.0).powi(2); 3])
            .collect();
        let total: f64 = costs.iter().sum();
        let largest = costs.iter().cloned().fold(0.0, f64::max);
        for parts in 1..=5 {
            let part = balanced(&costs, parts);
            let makespan = (0..parts)
                .map(|p| {
                    (0..costs.len())
                        .filter(|&i| part[i] == p)
                        .map(|i| costs[i])
                        .sum::<f64>()
                })
                .fold(0.0, f64::max);
            assert!(makespan <= total / parts as f64 + largest + 1e-9);
            if parts == 2 {
                // blocks in index order: the last third of the jobs holds most of the cost
                let blocks: f64 = costs[costs.len() / 2..].iter().sum();
                assert!(blocks > total / 2.0 + largest, "{blocks} {total}");
                assert!(
                    makespan < 0.51 * total + largest / 2.0,
                    "{makespan} {total}"
                );
            }
        }
    }

    #[test]
    fn join_and_split_refuse_blocks_that_do_not_fit() {
        let ok = join_blocks([(0..2, vec![0, 1]), (2..3, vec![2])], 3).unwrap();
        assert_eq!(ok, vec![0, 1, 2]);
        assert!(join_blocks([(0..2, vec![0, 1]), (3..4, vec![3])], 4).is_err()); // gap
        assert!(join_blocks([(1..2, vec![1]), (0..1, vec![0])], 2).is_err()); // order
        assert!(join_blocks([(0..2, vec![0])], 2).is_err()); // length
        assert!(join_blocks([(0..2, vec![0, 1])], 3).is_err()); // short
        let split = split_blocks(vec![0, 1, 2, 3], 0..4, &[0..1, 1..4]).unwrap();
        assert_eq!(split, vec![vec![0], vec![1, 2, 3]]);
        assert_eq!(
            split_blocks(vec![2, 3], 2..4, &[2..3, 3..4]).unwrap(),
            vec![vec![2], vec![3]]
        );
        assert!(split_blocks(vec![2, 3], 2..4, &[1..3, 3..4]).is_err()); // outside
        assert!(split_blocks(vec![2, 3], 2..4, std::slice::from_ref(&(2..3))).is_err()); // short
        assert!(split_blocks(vec![2, 3], 2..4, &[2..2, 2..4]).is_err()); // empty
        assert!(split_blocks(vec![2, 3], 2..4, &[2..3, 2..4]).is_err()); // overlap
    }
}
