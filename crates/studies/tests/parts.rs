//! Runs split into blocks of replicas (what the ranks of an MPI job run,
//! `granular_studies::parts`) give the bits of the run in one piece: the
//! blocks are advanced in lockstep, the deep sampler pools its pilot data
//! through a `ReplicaPool` (here between threads, standing in for the
//! ranks), and the blocks' results and checkpoints join in replica order.
//! A checkpoint of a run split one way resumes split another way.

use granular_studies::cooling::{CoolingCheckpoint, CoolingPart, CoolingRun, CoolingStudy};
use granular_studies::cooling::{Model, Stop};
use granular_studies::deep::DeepSpec;
use granular_studies::hcs::{HcsCheckpoint, HcsDrive, HcsPart, HcsResult, HcsRun, HcsStudy};
use granular_studies::parts::{block, PilotData, PooledPilot, ReplicaPool};
use granular_studies::StudyError;
use std::ops::Range;
use std::sync::{Arc, Barrier, Mutex};

fn cooling(stop: Stop) -> CoolingStudy {
    let mut s = CoolingStudy::new(2, 0.8, Model::HardSphere).unwrap();
    s.particles = 1_000;
    s.replicas = 5;
    s.threads = 1;
    s.stop = stop;
    s.samples = 24;
    s.seed = 11;
    s
}

/// Fresh runs of `blocks` of the replicas of `s`.
fn cooling_blocks(s: &CoolingStudy, blocks: &[Range<usize>]) -> Vec<CoolingRun> {
    blocks
        .iter()
        .map(|b| CoolingRun::new_block(s, b.clone()).unwrap())
        .collect()
}

/// Steps every block with the plan of block 0 until all are done or
/// `max_steps` (on the time axis the collision bound of a step may leave
/// one block short of the end and not another: a complete block's step
/// does nothing).
fn lockstep(runs: &mut [CoolingRun], work: f64, max_steps: usize) -> bool {
    for _ in 0..max_steps {
        let plan = runs[0].plan(work);
        let done: Vec<bool> = runs
            .iter_mut()
            .map(|r| r.advance_planned(plan).unwrap())
            .collect();
        if done.iter().all(|&d| d) {
            return true;
        }
    }
    false
}

fn joined_result(runs: &[CoolingRun]) -> String {
    let part = CoolingPart::join(runs.iter().map(|r| r.part()).collect()).unwrap();
    format!("{:?} {:?}", part.result().unwrap(), part.trace())
}

#[test]
fn cooling_in_blocks_is_bit_identical_and_resumes_in_other_blocks() {
    for (stop, work) in [
        (Stop::CollisionsPerParticle(8.0), 0.3),
        (Stop::Time(4.0), 0.7),
    ] {
        let s = cooling(stop);
        let mut whole = CoolingRun::new(&s).unwrap();
        while !whole.advance(work).unwrap() {}
        let whole_trace = whole.trace();
        let one = format!("{:?} {:?}", whole.finish().unwrap(), whole_trace);
        // five replicas in blocks of 1, 2 and 2 (as 3 ranks hold them)
        let blocks: Vec<_> = (0..3).map(|i| block(5, 3, i)).collect();
        assert_eq!(blocks, vec![0..1, 1..3, 3..5]);
        let mut runs = cooling_blocks(&s, &blocks);
        assert!(lockstep(&mut runs, work, 100_000));
        assert_eq!(joined_result(&runs), one, "{stop:?}: blocks 1+2+2");
        // a part alone has no result of its own
        assert!(runs[1].result().is_err());

        // interrupted after 7 steps (between sample points, the blocks
        // perhaps at different points), checkpointed as 3 blocks, joined,
        // resumed as 2 blocks (and as one run): the same bits
        let mut runs = cooling_blocks(&s, &blocks);
        assert!(!lockstep(&mut runs, work, 7));
        let cp = CoolingCheckpoint::join(runs.iter().map(|r| r.checkpoint()).collect()).unwrap();
        let text = serde_json::to_string(&cp).unwrap();
        assert!(
            !text.contains("first_replica"),
            "a whole run's file as before"
        );
        let cp: CoolingCheckpoint = serde_json::from_str(&text).unwrap();
        let mut resumed: Vec<_> = cp
            .split(&[0..3, 3..5])
            .unwrap()
            .into_iter()
            .map(|b| CoolingRun::resume(b, 2).unwrap())
            .collect();
        assert!(lockstep(&mut resumed, work, 100_000));
        assert_eq!(joined_result(&resumed), one, "{stop:?}: resumed in 3+2");
        let mut alone = CoolingRun::resume(serde_json::from_str(&text).unwrap(), 1).unwrap();
        while !alone.advance(work).unwrap() {}
        let t = alone.trace();
        assert_eq!(format!("{:?} {:?}", alone.finish().unwrap(), t), one);
    }
}

/// One slot per block: its pilot data, or why it failed.
type Slots = Arc<Mutex<Vec<Option<Result<PilotData, String>>>>>;

/// The pool of a run whose blocks run on threads: every block puts its
/// pilot data in its slot, one of them pools, all read the pooled data.
struct ThreadPool {
    index: usize,
    replicas: usize,
    slots: Slots,
    pooled: Arc<Mutex<Option<Result<PooledPilot, String>>>>,
    barrier: Arc<Barrier>,
    calls: usize,
}

impl ReplicaPool for ThreadPool {
    fn pool(&mut self, local: Result<PilotData, StudyError>) -> Result<PooledPilot, StudyError> {
        self.calls += 1;
        self.slots.lock().unwrap()[self.index] = Some(local.map_err(|e| e.to_string()));
        self.barrier.wait();
        if self.index == 0 {
            let all: Result<Vec<PilotData>, String> = self
                .slots
                .lock()
                .unwrap()
                .iter_mut()
                .map(|s| s.take().expect("every block pooled"))
                .collect();
            let pooled =
                all.and_then(|a| PilotData::pool(a, self.replicas).map_err(|e| e.to_string()));
            *self.pooled.lock().unwrap() = Some(pooled);
        }
        self.barrier.wait();
        let r = self.pooled.lock().unwrap().clone().expect("pooled");
        self.barrier.wait();
        r.map_err(StudyError::Part)
    }
}

/// Runs `s` in `blocks` on one thread each, in steps of `work`, stopping
/// after `steps` steps (None: to the end); returns the blocks' runs and
/// how often each pooled.
fn hcs_blocks(
    s: &HcsStudy,
    runs: Vec<HcsRun>,
    work: f64,
    steps: Option<usize>,
) -> (Vec<HcsRun>, Vec<usize>) {
    let n = runs.len();
    let slots = Arc::new(Mutex::new(vec![None; n]));
    let pooled = Arc::new(Mutex::new(None));
    let barrier = Arc::new(Barrier::new(n));
    let handles: Vec<_> = runs
        .into_iter()
        .enumerate()
        .map(|(index, mut run)| {
            let mut pool = ThreadPool {
                index,
                replicas: s.replicas,
                slots: slots.clone(),
                pooled: pooled.clone(),
                barrier: barrier.clone(),
                calls: 0,
            };
            std::thread::spawn(move || {
                let mut k = 0;
                while steps.is_none_or(|m| k < m) && !run.advance_pooled(work, &mut pool).unwrap() {
                    k += 1;
                }
                (run, pool.calls)
            })
        })
        .collect();
    handles.into_iter().map(|h| h.join().unwrap()).unzip()
}

fn bits(r: &HcsResult) -> serde_json::Value {
    let mut v = serde_json::to_value(r).unwrap();
    v.as_object_mut().unwrap().remove("sampling_seconds");
    v
}

fn joined(runs: &[HcsRun]) -> serde_json::Value {
    bits(
        &HcsPart::join(runs.iter().map(|r| r.part()).collect())
            .unwrap()
            .into_result()
            .unwrap(),
    )
}

fn hcs_study(deep: bool) -> HcsStudy {
    let mut s = HcsStudy::new(3, 0.6, Model::HardSphere, HcsDrive::Scaled).unwrap();
    s.particles = 1_000;
    s.replicas = 3;
    s.threads = 1;
    s.warmup = 10.0;
    s.collisions = 24.0;
    s.blocks_per_replica = 4;
    s.seed = 4;
    if deep {
        s.deep = Some(DeepSpec {
            tracers: 40,
            depth: 1e-6,
            pilot: 5.0,
            warmup: Some(4.0),
            ..DeepSpec::default()
        });
    }
    s
}

#[test]
fn tail_in_blocks_is_bit_identical_direct_and_deep_and_resumes_in_other_blocks() {
    for deep in [false, true] {
        let s = hcs_study(deep);
        let work = 0.8;
        let mut whole = HcsRun::new(&s).unwrap();
        while !whole.advance(work).unwrap() {}
        let one = bits(&whole.finish().unwrap());
        assert_eq!(one["deep"].is_null(), !deep);

        let new = |blocks: &[Range<usize>]| -> Vec<HcsRun> {
            blocks
                .iter()
                .map(|b| HcsRun::new_block(&s, b.clone()).unwrap())
                .collect()
        };
        let (runs, calls) = hcs_blocks(&s, new(&[0..1, 1..3]), work, None);
        assert_eq!(joined(&runs), one, "deep = {deep}: blocks 1+2");
        // the deep run pools at the end of every pilot stage (bulk + ≥ 2 tracer pilots)
        assert!(calls.iter().all(|&c| c == calls[0]));
        assert_eq!(calls[0] >= 3, deep, "{calls:?}");

        // interrupted in the bulk warm-up and in the middle (the deep
        // pilots), checkpointed as 3 blocks, resumed as 2 other blocks
        for cut in [5, 20] {
            let (runs, _) = hcs_blocks(&s, new(&[0..1, 1..2, 2..3]), work, Some(cut));
            assert!(!runs[0].is_done());
            assert_eq!(runs[0].in_warmup(), cut == 5);
            let cp = HcsCheckpoint::join(runs.iter().map(|r| r.checkpoint().unwrap()).collect())
                .unwrap();
            let text = serde_json::to_string(&cp).unwrap();
            let cp: HcsCheckpoint = serde_json::from_str(&text).unwrap();
            let resumed: Vec<HcsRun> = cp
                .split(&[0..2, 2..3])
                .unwrap()
                .into_iter()
                .map(|b| HcsRun::resume(b, 1).unwrap())
                .collect();
            let (resumed, _) = hcs_blocks(&s, resumed, work, None);
            let mut alone = HcsRun::resume(serde_json::from_str(&text).unwrap(), 2).unwrap();
            while !alone.advance(work).unwrap() {}
            let alone = bits(&alone.finish().unwrap());
            assert_eq!(
                joined(&resumed),
                alone,
                "deep = {deep}, cut {cut}: resumed in 2+1"
            );
            assert_eq!(alone, one, "deep = {deep}, cut {cut}: resumed in one piece");
        }
    }
}

#[test]
fn a_part_cannot_pool_alone_and_blocks_must_fit() {
    let s = hcs_study(true);
    // a block advanced as if it were the whole run stops at the first pooling
    let mut part = HcsRun::new_block(&s, 1..3).unwrap();
    let err = loop {
        match part.advance(1.0) {
            Ok(false) => {}
            Ok(true) => panic!("a part completed without pooling"),
            Err(e) => break e,
        }
    };
    assert!(err.to_string().contains("do not fit"), "{err}");
    // blocks outside the run, empty, or that do not join
    assert!(HcsRun::new_block(&s, 2..4).is_err());
    assert!(HcsRun::new_block(&s, 1..1).is_err());
    let a = HcsRun::new_block(&s, 0..1).unwrap();
    let c = HcsRun::new_block(&s, 2..3).unwrap();
    assert!(HcsPart::join(vec![a.part(), c.part()]).is_err());
    assert!(HcsPart::join(vec![c.part(), a.part()]).is_err());
}
