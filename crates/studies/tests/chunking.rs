//! A run cut into steps of any size gives the bits of the same run in one
//! piece: the CLI cuts long runs into steps of a fraction of a second (so
//! that Ctrl-C acts at once at any N), and the result must not depend on
//! the machine's speed (on the time axis the steps are bounded in
//! collisions, so a step may end between two sample points). Also: a checkpoint taken in the middle of the
//! tail's warm-up (which holds the initial state) resumes to the same bits.

use granular_studies::cooling::{CoolingRun, CoolingStudy, Model, Stop};
use granular_studies::hcs::{HcsDrive, HcsResult, HcsRun, HcsStudy};

fn hcs(model: Model, drive: HcsDrive) -> HcsStudy {
    let mut s = HcsStudy::new(3, 0.6, model, drive).unwrap();
    s.particles = 1_000;
    s.replicas = 2;
    s.threads = 1;
    s.warmup = 30.0;
    s.collisions = 32.0;
    s.blocks_per_replica = 4;
    s.seed = 5;
    s
}

/// Runs `run` to the end in steps of `work` collisions per particle.
fn to_end(mut run: HcsRun, work: f64) -> HcsResult {
    while !run.advance(work).unwrap() {}
    run.finish().unwrap()
}

/// The result without its timing (CPU seconds of the histograms).
fn bits(r: &HcsResult) -> serde_json::Value {
    let mut v = serde_json::to_value(r).unwrap();
    v.as_object_mut().unwrap().remove("sampling_seconds");
    v
}

#[test]
fn tail_warmup_in_pieces_and_resumed_from_the_warmup_is_bit_identical() {
    for (model, drive) in [
        (Model::HardSphere, HcsDrive::Scaled),
        (Model::HardSphere, HcsDrive::white_noise()),
        (Model::Maxwell, HcsDrive::Scaled),
    ] {
        let s = hcs(model, drive);
        // one call does the whole warm-up, one more each snapshot point
        let whole = bits(&to_end(HcsRun::new(&s).unwrap(), 1e9));
        // the warm-up in 81 uneven pieces, then pieces of snapshot intervals
        let pieces = bits(&to_end(HcsRun::new(&s).unwrap(), 0.37));
        assert_eq!(whole, pieces, "{model:?} {drive:?}: in pieces");
        // interrupted in the warm-up: the checkpoint resumes bit for bit
        let mut run = HcsRun::new(&s).unwrap();
        for _ in 0..20 {
            run.advance(0.37).unwrap();
        }
        assert!(run.in_warmup() && run.fraction_done() > 0.0);
        let cp = serde_json::to_string(&run.checkpoint().unwrap()).unwrap();
        drop(run);
        let resumed = HcsRun::resume(serde_json::from_str(&cp).unwrap(), 2).unwrap();
        assert_eq!(
            whole,
            bits(&to_end(resumed, 0.9)),
            "{model:?} {drive:?}: resumed"
        );
    }
}

fn cooling(stop: Stop) -> CoolingStudy {
    let mut s = CoolingStudy::new(2, 0.8, Model::HardSphere).unwrap();
    s.particles = 2_000;
    s.replicas = 3;
    s.threads = 2;
    s.stop = stop;
    s.samples = 30;
    s.seed = 8;
    s
}

#[test]
fn cooling_in_pieces_is_bit_identical() {
    for stop in [Stop::CollisionsPerParticle(12.0), Stop::Time(6.0)] {
        let s = cooling(stop);
        let mut one = CoolingRun::new(&s).unwrap();
        while !one.step().unwrap() {}
        // (Debug text: exact for floats, and NaN fields compare equal)
        let one = format!("{:?}", one.finish().unwrap());
        for work in [0.013, 0.7, 5.0] {
            let mut run = CoolingRun::new(&s).unwrap();
            let mut between = false;
            let mut steps = 0;
            while !run.advance(work).unwrap() {
                between |= !run.at_sample_point();
                steps += 1;
                if steps % 7 == 3 {
                    // a checkpoint taken anywhere resumes bit for bit
                    let cp = serde_json::to_string(&run.checkpoint()).unwrap();
                    let cp = serde_json::from_str(&cp).unwrap();
                    run = CoolingRun::resume(cp, 1 + steps % 2).unwrap();
                }
            }
            // small steps stop between sample points on either axis (on the
            // time axis: bounded in collisions)
            if work < 0.1 {
                assert!(between, "{stop:?} work {work}");
            }
            assert_eq!(
                format!("{:?}", run.finish().unwrap()),
                one,
                "{stop:?} in steps of {work}"
            );
        }
    }
}

/// The deep-tail sampler: the same bits whole, in pieces, with 1 or 2
/// threads, and resumed from checkpoints taken in each phase (bulk warm-up,
/// tracer pilots, tracer warm-up, sampling) — the tracers, their weights,
/// levels and running sums are part of the state.
#[test]
fn deep_tail_in_pieces_threads_and_resumed_is_bit_identical() {
    use granular_studies::deep::DeepSpec;
    for model in [Model::HardSphere, Model::Maxwell] {
        let mut s = hcs(model, HcsDrive::Scaled);
        s.collisions = 40.0;
        s.warmup = 10.0;
        s.deep = Some(DeepSpec {
            depth: 1e-7,
            tracers: 60,
            pilot: 5.0,
            warmup: Some(6.0),
            ..DeepSpec::default()
        });
        let whole = bits(&to_end(HcsRun::new(&s).unwrap(), 1e9));
        assert!(whole["deep"].is_object(), "{model:?}: a deep result");
        let pieces = bits(&to_end(HcsRun::new(&s).unwrap(), 0.43));
        assert_eq!(whole, pieces, "{model:?}: in pieces");
        let mut two = s.clone();
        two.threads = 2;
        assert_eq!(
            whole,
            bits(&to_end(HcsRun::new(&two).unwrap(), 1.7)),
            "{model:?}: 2 threads"
        );
        // checkpoints along the run (pieces of 0.43 collisions per particle:
        // the bulk warm-up ends after ~23, the pilots after ~60, …)
        let mut run = HcsRun::new(&s).unwrap();
        let mut steps = 0;
        for stop_at in [10, 40, 70, 100, 140] {
            while steps < stop_at {
                if run.advance(0.43).unwrap() {
                    break;
                }
                steps += 1;
            }
            let cp = serde_json::to_string(&run.checkpoint().unwrap()).unwrap();
            let resumed = HcsRun::resume(serde_json::from_str(&cp).unwrap(), 2)
                .unwrap_or_else(|e| panic!("{model:?}: resume after {steps} steps: {e}"));
            assert_eq!(
                whole,
                bits(&to_end(resumed, 0.9)),
                "{model:?}: resumed after {steps} steps"
            );
        }
    }
}
