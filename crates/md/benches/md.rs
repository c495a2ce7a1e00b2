//! Criterion benches of the EDMD engine: elastic hard disks/spheres in the
//! periodic box, groups per size so that the cost per collision vs N shows.
//! One iteration = 10⁵ pair collisions of a melted, equilibrated system.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use granular_kinetics::ConstantRestitution;
use granular_md::{Container, InitialVelocities, MdConfig, Simulation};
use std::hint::black_box;

const BATCH: u64 = 100_000;

fn system<const D: usize>(n: usize, eta: f64, r: f64) -> Simulation<D, ConstantRestitution> {
    let cfg = MdConfig::<D>::new(n, 0.5, Container::box_for_packing(n, 0.5, eta).unwrap())
        .with_velocities(InitialVelocities::Maxwell { temperature: 1.0 })
        .with_tc(if r < 1.0 { 1e-6 } else { 0.0 });
    let mut sim = Simulation::new(cfg, ConstantRestitution::new(r).unwrap()).unwrap();
    sim.advance_collisions(5 * n as u64 / 2).unwrap();
    sim
}

fn bench_dim<const D: usize>(c: &mut Criterion, eta: f64, sizes: &[usize], r: f64) {
    let mut g = c.benchmark_group(format!("md{D}d/eta={eta:.3}/r={r}"));
    g.throughput(Throughput::Elements(BATCH));
    g.sample_size(10);
    for &n in sizes {
        let mut sim = system::<D>(n, eta, r);
        g.bench_with_input(
            BenchmarkId::new("collisions", format!("N={n}")),
            &n,
            |b, _| {
                b.iter(|| {
                    if r < 1.0 {
                        let t = sim.temperature();
                        sim.rescale_velocities((1.0 / t).sqrt()).unwrap();
                    }
                    let c = sim.counters().collisions;
                    sim.advance_collisions(c + BATCH).unwrap();
                    black_box(sim.counters().events)
                })
            },
        );
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    bench_dim::<2>(c, 50.0 / 169.0, &[5000, 20000, 80000], 1.0);
    bench_dim::<2>(c, 50.0 / 169.0, &[20000], 0.9);
    bench_dim::<3>(c, 0.3, &[4000, 32000, 256000], 1.0);
}

criterion_group!(md, benches);
criterion_main!(md);
