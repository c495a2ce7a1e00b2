//! Checkpoints of MD runs: a state exported at a synchronisation point and
//! restored (through JSON, as `granular md --checkpoint` does) continues
//! bit-identically with the run that only synchronised there.

use granular_kinetics::ConstantRestitution;
use granular_md::{Container, MdConfig, MdState, Simulation, Wall};

fn identical<const D: usize>(cfg: MdConfig<D>, r: f64, split: u64, total: u64) {
    let rest = ConstantRestitution::new(r).unwrap();
    let mut a = Simulation::new(cfg, rest).unwrap();
    a.advance_collisions(split).unwrap();
    // `state` synchronises: `a` goes on from exactly the exported state
    let json = serde_json::to_string(&a.state()).unwrap();
    a.advance_collisions(total).unwrap();

    let state: MdState<D> = serde_json::from_str(&json).unwrap();
    let mut c = Simulation::from_state_record(state, rest).unwrap();
    c.advance_collisions(total).unwrap();
    assert!(a.counters().collisions >= total);
    assert_eq!(a.counters(), c.counters());
    assert_eq!(a.time().to_bits(), c.time().to_bits());
    assert_eq!(a.velocities(), c.velocities());
    assert_eq!(a.positions(), c.positions());
    assert_eq!(a.particle_collisions(), c.particle_collisions());
}

#[test]
fn restored_box_run_is_bit_identical() {
    let n = 2000;
    let cfg = MdConfig::<2>::new(n, 0.5, Container::box_for_packing(n, 0.5, 0.3).unwrap())
        .with_tc(1e-4)
        .with_seed(7);
    identical(cfg, 0.9, 20_000, 60_000);
    let cfg3 = MdConfig::<3>::new(n, 0.5, Container::box_for_packing(n, 0.5, 0.2).unwrap());
    identical(cfg3, 1.0, 10_000, 40_000);
}

#[test]
fn restored_thermal_wall_run_is_bit_identical() {
    // the thermal wall draws from the random stream: it is part of the state
    let n = 1000;
    let cfg = MdConfig::<2>::new(n, 1.0, Container::sphere_for_packing(n, 1.0, 0.2).unwrap())
        .with_wall(Wall::thermal(1.0).unwrap())
        .with_seed(3);
    identical(cfg, 0.95, 15_000, 50_000);
}

#[test]
fn inconsistent_states_are_refused() {
    let n = 200;
    let cfg = MdConfig::<2>::new(n, 0.5, Container::box_for_packing(n, 0.5, 0.2).unwrap());
    let rest = ConstantRestitution::new(1.0).unwrap();
    let mut sim = Simulation::new(cfg, rest).unwrap();
    sim.advance_collisions(1000).unwrap();
    let good = sim.state();
    let mut s = good.clone();
    s.velocities.pop();
    assert!(Simulation::from_state_record(s, rest).is_err());
    let mut s = good.clone();
    s.ids[0] = s.ids[1];
    assert!(Simulation::from_state_record(s, rest).is_err());
    let mut s = good.clone();
    s.positions[3] = f64::NAN;
    assert!(Simulation::from_state_record(s, rest).is_err());
    let mut s = good.clone();
    s.cells[0] = u32::MAX;
    assert!(Simulation::from_state_record(s, rest).is_err());
    // two particles on top of each other: the invariant check refuses it
    let mut s = good.clone();
    let (x, y) = (s.positions[0], s.positions[1]);
    s.positions[2] = x;
    s.positions[3] = y;
    s.cells[2] = s.cells[0];
    s.cells[3] = s.cells[1];
    let e = Simulation::from_state_record(s, rest).unwrap_err();
    assert!(e.to_string().contains("overlap"), "{e}");
    // many particles stacked in one cell overfill it: refused, no panic
    let mut s = good.clone();
    for i in 1..70 {
        for k in 0..2 {
            s.positions[2 * i + k] = s.positions[k];
            s.cells[2 * i + k] = s.cells[k];
        }
    }
    let e = Simulation::from_state_record(s, rest).unwrap_err();
    assert!(e.to_string().contains("overlap"), "{e}");
    assert!(Simulation::from_state_record(good, rest).is_ok());
}

/// A very dilute container (packing fraction 10⁻⁹ in a box, 10⁻¹² in a
/// circle) is placed without allocating a grid of its volume: the random
/// sequential addition's grid was ≈ 10¹¹ cells of side σ (1.9 TB, an abort)
/// before it was capped at ≈ 4 cells per particle (found by
/// tests/fuzz_cli.rs: `granular md --container-radius 18446744073709551616`).
#[test]
fn dilute_containers_are_placed_without_a_huge_grid() {
    use rand::SeedableRng;
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
    let a = 1.0;
    let boxed = Container::<2>::box_for_packing(100, a, 1e-9).unwrap();
    let p = granular_md::init::random_positions(100, a, &boxed, &mut rng).unwrap();
    assert_eq!(p.len(), 100);
    let circle = Container::<3>::sphere(1e5).unwrap();
    let p = granular_md::init::random_positions(50, a, &circle, &mut rng).unwrap();
    assert_eq!(p.len(), 50);
    assert!(p
        .iter()
        .all(|x| x.iter().map(|c| c * c).sum::<f64>() <= (1e5f64 - a).powi(2)));
}
