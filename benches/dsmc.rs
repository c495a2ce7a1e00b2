//! Criterion benchmark of DSMC collision throughput: accepted collisions of
//! the scaled HCS (hard spheres, r = 0.9), grouped by dimension and N so that
//! the scaling with N shows. Throughput is reported per collision.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use granular::dsmc::{Axis, Clock, Config, Drive, Init, Kernel, Simulation};
use granular::kinetics::GasProperties;
use std::hint::black_box;

fn bench_dim<const D: usize>(c: &mut Criterion) {
    let mut group = c.benchmark_group(format!("dsmc/hard-sphere/d={D}"));
    group.sample_size(10);
    for &n in &[10_000usize, 100_000, 1_000_000] {
        let gas = GasProperties::dilute(D, 1.0, 1.0, 1.0).unwrap();
        let cfg = Config::new(
            gas,
            0.9,
            Kernel::HardSphere,
            Drive::Scaled,
            Init::Maxwell { temperature: 1.0 },
            n,
            Clock::Mean,
            1,
        )
        .unwrap();
        let mut sim = Simulation::<D>::new(&cfg, 0).unwrap();
        sim.advance(Axis::CollisionsPerParticle, 1.0);
        // one iteration = 10⁶ collisions
        let step = 2.0e6 / n as f64;
        group.throughput(Throughput::Elements(1_000_000));
        group.bench_with_input(BenchmarkId::new("collide", format!("N={n}")), &n, |b, _| {
            b.iter(|| {
                let to = sim.collisions_per_particle() + step;
                sim.advance(Axis::CollisionsPerParticle, black_box(to));
            })
        });
    }
    group.finish();
}

fn benches(c: &mut Criterion) {
    bench_dim::<3>(c);
    bench_dim::<2>(c);
}

criterion_group!(dsmc, benches);
criterion_main!(dsmc);
