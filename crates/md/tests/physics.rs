//! Physics checks of the EDMD engine (issue 4, "How it is checked").
//! Fixed seeds; tolerances from the measured standard errors (batch means).
//! Run in release mode: `cargo test --release -p granular-md` (in debug
//! builds the statistical tests are ignored; the others then also exercise
//! the engine's debug invariant check every 10 max(N, 1000) events).

mod common;
use common::{batch_mean, boxed, line_fit};
use granular_kinetics::vector::norm2;
use granular_kinetics::{theory, ConstantRestitution, GasProperties};
use granular_md::observe::{self, pressure_estimate, RadialProfile, RunPlan, TemperatureTrace};
use granular_md::{Container, InitialVelocities, MdConfig, MdError, Simulation, Wall};
use statrs::distribution::{Exp, Gamma};
use statrs::stats_tests::ks_test::{ks_onesample, KSOneSampleAlternativeMethod};
use statrs::stats_tests::NaNPolicy;
use std::f64::consts::PI;

fn energy_momentum<const D: usize>(n: usize, eta: f64, collisions: u64) {
    let mut sim = boxed::<D>(n, eta, 1.0, 11);
    let e0 = sim.kinetic_energy();
    let p0 = sim.momentum();
    assert!(norm2(&p0).sqrt() < 1e-12 * (2.0 * e0).sqrt());
    sim.advance_collisions(collisions).unwrap();
    let e1 = sim.kinetic_energy();
    let p1 = sim.momentum();
    let rel = (e1 / e0 - 1.0).abs();
    assert!(rel < 1e-10, "energy drift {rel:e}");
    assert!(
        norm2(&p1).sqrt() < 1e-10 * (2.0 * e0).sqrt(),
        "momentum {p1:?}"
    );
    sim.check_invariants().unwrap();
}

/// Elastic: energy conserved to 1e-10 relative over 10⁷ collisions; momentum in the box.
#[test]
#[cfg_attr(debug_assertions, ignore = "statistical: run with --release")]
fn elastic_conservation_2d_1e7() {
    energy_momentum::<2>(2000, 0.3, 10_000_000);
}

/// Elastic, 3D: energy and momentum over 2·10⁶ collisions.
#[test]
#[cfg_attr(debug_assertions, ignore = "statistical: run with --release")]
fn elastic_conservation_3d() {
    energy_momentum::<3>(2000, 0.3, 2_000_000);
}

fn no_overlaps<const D: usize>(cfg: MdConfig<D>, r: f64, collisions: u64) {
    let n = cfg.particles as u64;
    let mut sim = Simulation::new(cfg, ConstantRestitution::new(r).unwrap()).unwrap();
    sim.check_invariants().unwrap();
    let mut target = 0;
    while target < collisions {
        target += n / 2;
        sim.advance_collisions(target).unwrap();
        sim.check_invariants().unwrap();
    }
}

/// No overlaps, no escapes: dense lattice starts, inelastic, both containers and walls.
#[test]
fn no_overlaps_ever() {
    let a = 0.5;
    let c2 = |n, eta| Container::<2>::box_for_packing(n, a, eta).unwrap();
    no_overlaps(
        MdConfig::new(2000, a, c2(2000, 0.6)).with_seed(2),
        1.0,
        200_000,
    );
    no_overlaps(
        MdConfig::new(2000, a, c2(2000, 0.4))
            .with_seed(3)
            .with_tc(1e-4),
        0.7,
        200_000,
    );
    let circle = Container::<2>::sphere_for_packing(1500, a, 0.5).unwrap();
    no_overlaps(
        MdConfig::new(1500, a, circle)
            .with_wall(Wall::thermal(1.0).unwrap())
            .with_tc(1e-4),
        0.8,
        200_000,
    );
    let sphere = Container::<3>::sphere_for_packing(1500, a, 0.3).unwrap();
    no_overlaps(MdConfig::new(1500, a, sphere).with_seed(5), 0.9, 100_000);
    let cube = Container::<3>::box_for_packing(1500, a, 0.45).unwrap();
    no_overlaps(MdConfig::new(1500, a, cube).with_seed(6), 1.0, 100_000);
}

/// Equilibrium (r = 1) from the paper's uniform start: z = E/T passes a KS
/// test against the Maxwellian φ_M (Exp(1) in 2D, Gamma(3/2) in 3D).
#[test]
#[cfg_attr(debug_assertions, ignore = "statistical: run with --release")]
fn equilibrium_is_maxwellian() {
    fn ks<const D: usize>() -> f64 {
        let n = 4000;
        let cfg = MdConfig::<D>::new(n, 0.5, Container::box_for_packing(n, 0.5, 0.1).unwrap())
            .with_seed(21)
            .with_velocities(InitialVelocities::Uniform { v0: 1.0 });
        let mut sim = Simulation::new(cfg, ConstantRestitution::new(1.0).unwrap()).unwrap();
        sim.advance_collisions(30 * n as u64 / 2).unwrap();
        let z = observe::scaled_energies(&sim.velocities(), sim.temperature());
        let (_, p) = if D == 2 {
            ks_onesample(
                z,
                &Exp::new(1.0).unwrap(),
                KSOneSampleAlternativeMethod::TwoSidedAsymptotic,
                NaNPolicy::Error,
            )
        } else {
            ks_onesample(
                z,
                &Gamma::new(1.5, 1.0).unwrap(),
                KSOneSampleAlternativeMethod::TwoSidedAsymptotic,
                NaNPolicy::Error,
            )
        }
        .unwrap();
        p
    }
    let p2 = ks::<2>();
    let p3 = ks::<3>();
    assert!(p2 > 1e-3, "2D KS p = {p2}");
    assert!(p3 > 1e-3, "3D KS p = {p3}");
    // and the uniform start itself is rejected (the test has power)
    let mut rng =
        <rand_xoshiro::Xoshiro256PlusPlus as rand_xoshiro::rand_core::SeedableRng>::seed_from_u64(
            1,
        );
    let v = granular_md::init::initial_velocities::<2, _>(
        4000,
        InitialVelocities::Uniform { v0: 1.0 },
        true,
        &mut rng,
    );
    let t = v.iter().map(norm2).sum::<f64>() / 8000.0;
    let (_, p) = ks_onesample(
        observe::scaled_energies(&v, t),
        &Exp::new(1.0).unwrap(),
        KSOneSampleAlternativeMethod::TwoSidedAsymptotic,
        NaNPolicy::Error,
    )
    .unwrap();
    assert!(p < 1e-6, "uniform start not rejected, p = {p}");
}

/// Collision frequency per particle ω = 2 ΔN/(N Δt) in equilibrium against
/// Enskog ω0 = (2π^{(d−1)/2}/Γ(d/2)) nχσ^{d−1}√(T/m), and the virial
/// compressibility against Z = 1 + 2^{d−1} η χ.
fn frequency<const D: usize>(eta: f64, tol: f64) {
    let n = 2000;
    let mut sim = boxed::<D>(n, eta, 1.0, 31);
    sim.advance_collisions(20 * n as u64 / 2).unwrap();
    let gas = GasProperties::enskog(D, eta, 1.0, 1.0).unwrap();
    let temp = sim.temperature();
    let omega0 = theory::omega0(&gas, temp);
    let blocks = 20;
    let per_block = 40 * n as u64 / 2;
    let mut w = Vec::new();
    let mut z = Vec::new();
    for _ in 0..blocks {
        let (t0, c0) = (sim.time(), *sim.counters());
        sim.advance_collisions(c0.collisions + per_block).unwrap();
        let p = pressure_estimate(
            &sim.config().container,
            n,
            (t0, &c0, temp),
            (sim.time(), sim.counters(), temp),
        );
        w.push(p.collision_frequency);
        z.push(p.compressibility);
    }
    let (m, se) = batch_mean(&w, blocks);
    let rel = m / omega0 - 1.0;
    eprintln!(
        "d={D} eta={eta}: omega/omega0 - 1 = {rel:.4} ± {:.4}",
        se / omega0
    );
    assert!(rel.abs() < tol, "ω/ω0 − 1 = {rel} (± {})", se / omega0);
    assert!(se / omega0 < tol / 3.0, "too noisy to test");
    let (zm, _) = batch_mean(&z, blocks);
    let z_enskog = 1.0 + 2f64.powi(D as i32 - 1) * eta * gas.chi();
    assert!((zm / z_enskog - 1.0).abs() < tol, "Z = {zm} vs {z_enskog}");
}

/// 2D, Henderson χ: within 2 % at η = 0.05 and 5 % at η = 0.3.
#[test]
#[cfg_attr(debug_assertions, ignore = "statistical: run with --release")]
fn collision_frequency_enskog_2d() {
    frequency::<2>(0.05, 0.02);
    frequency::<2>(0.3, 0.05);
}

/// 3D, Carnahan–Starling χ: within 2 % at η = 0.05 and 5 % at η = 0.3.
#[test]
#[cfg_attr(debug_assertions, ignore = "statistical: run with --release")]
fn collision_frequency_enskog_3d() {
    frequency::<3>(0.05, 0.02);
    frequency::<3>(0.3, 0.05);
}

/// Homogeneous cooling, 2D, N = 20000, η = 0.1, r = 0.99: ln T per collision
/// has slope −ζ/ω, and T^{−1/2} is linear in t with slope A/2, A the Enskog
/// Haff constant (van Noije–Ernst a2), before clustering (τ ≤ 100).
#[test]
#[cfg_attr(debug_assertions, ignore = "statistical: run with --release")]
fn homogeneous_cooling_haff() {
    let (n, eta, r) = (20_000, 0.1, 0.99);
    let mut sim = boxed::<2>(n, eta, r, 41);
    let mut trace = TemperatureTrace::default();
    let plan = RunPlan {
        targets: observe::linear_collisions(100 * n as u64 / 2, 50),
        max_collisions: u64::MAX,
        checkpoint_every: None,
    };
    let out = observe::run(&mut sim, &plan, &mut [&mut trace]).unwrap();
    assert!(out.collapse.is_none());
    // skip the transient from the Maxwellian start (a2 relaxes in a few collisions)
    let s: Vec<_> = trace
        .samples
        .iter()
        .filter(|s| s.collisions_per_particle >= 10.0)
        .collect();
    let tau: Vec<f64> = s.iter().map(|s| s.collisions_per_particle).collect();
    let lnt: Vec<f64> = s.iter().map(|s| s.temperature.ln()).collect();
    let (_, slope, se) = line_fit(&tau, &lnt);
    let a2 = theory::a2_hcs_vne(2, r);
    let pred = theory::zeta_over_omega(2, r, a2);
    eprintln!(
        "dlnT/dtau = {slope:.6} ± {se:.1e}; -zeta/omega = {:.6}",
        -pred
    );
    assert!((-slope / pred - 1.0).abs() < 0.02);
    let t: Vec<f64> = s.iter().map(|s| s.t).collect();
    let y: Vec<f64> = s.iter().map(|s| s.temperature.powf(-0.5)).collect();
    let (_, b, seb) = line_fit(&t, &y);
    let gas = GasProperties::enskog(2, eta, 1.0, 1.0).unwrap();
    let a = theory::haff_a(&gas, r, a2);
    eprintln!(
        "Haff A = {:.6} ± {:.1e}; Enskog A = {a:.6}",
        2.0 * b,
        2.0 * seb
    );
    assert!((2.0 * b / a - 1.0).abs() < 0.03);
}

/// Thermal wall, r = 1: the gas equilibrates to the wall temperature, with a
/// flat temperature profile (2D circle and 3D sphere).
#[test]
#[cfg_attr(debug_assertions, ignore = "statistical: run with --release")]
fn thermal_wall_equilibrates() {
    fn check<const D: usize>(n: usize, tw: f64) {
        let c = Container::<D>::sphere_for_packing(n, 0.5, 0.1).unwrap();
        let cfg = MdConfig::new(n, 0.5, c)
            .with_wall(Wall::thermal(tw).unwrap())
            .with_seed(51);
        let mut sim = Simulation::new(cfg, ConstantRestitution::new(1.0).unwrap()).unwrap();
        // relax: many wall collisions per particle
        sim.advance_collisions(100 * n as u64 / 2).unwrap();
        let mut trace = TemperatureTrace::default();
        let mut prof = RadialProfile::new(4);
        let c0 = sim.counters().collisions;
        let plan = RunPlan {
            targets: observe::linear_collisions(200 * n as u64 / 2, 200)
                .into_iter()
                .map(|t| match t {
                    observe::Target::Collisions(k) => observe::Target::Collisions(c0 + k),
                    other => other,
                })
                .collect(),
            max_collisions: u64::MAX,
            checkpoint_every: None,
        };
        observe::run(&mut sim, &plan, &mut [&mut trace, &mut prof]).unwrap();
        let temps: Vec<f64> = trace.samples.iter().map(|s| s.temperature).collect();
        let (m, se) = batch_mean(&temps[1..], 10);
        eprintln!("d={D}: T/Tw = {:.4} ± {:.4}", m / tw, se / tw);
        assert!(
            (m / tw - 1.0).abs() < (4.0 * se / tw).max(0.01),
            "T = {m} ± {se}"
        );
        for b in prof.profile() {
            assert!((b.temperature / tw - 1.0).abs() < 0.1, "profile {b:?}");
        }
    }
    check::<2>(600, 2.0);
    check::<3>(600, 0.5);
}

/// Inelastic collapse (2D, η = 0.5, r = 0.5): detected and reported without
/// TC; with TC (t_c = 10⁻⁴) the same run reaches its end.
#[test]
fn collapse_detected_and_cured_by_tc() {
    let n = 1000;
    let make = |tc| {
        let cfg = MdConfig::<2>::new(n, 0.5, Container::box_for_packing(n, 0.5, 0.5).unwrap())
            .with_seed(3)
            .with_tc(tc);
        Simulation::new(cfg, ConstantRestitution::new(0.5).unwrap()).unwrap()
    };
    let target = 1000 * n as u64 / 2;
    let mut sim = make(0.0);
    let err = sim.advance_collisions(target).unwrap_err();
    assert!(matches!(err, MdError::Collapse { .. }), "{err}");
    assert!(sim.counters().collisions < target);
    assert!(sim.step().is_err(), "a collapsed system stays stopped");
    let mut sim = make(1e-4);
    sim.advance_collisions(target).unwrap();
    assert_eq!(sim.counters().collisions, target);
    assert!(sim.counters().tc_elastic > 0);
    sim.check_invariants().unwrap();
}

/// Same seed, same bits: velocities, positions and counters (circle with
/// thermal wall, inelastic, TC on; and the periodic box).
#[test]
fn bit_identical_reruns() {
    let run = || {
        let c = Container::<2>::sphere(40.0).unwrap();
        let cfg = MdConfig::new(800, 1.0, c)
            .with_wall(Wall::thermal(1.0).unwrap())
            .with_tc(1e-3)
            .with_seed(77);
        let mut sim = Simulation::new(cfg, ConstantRestitution::new(0.9).unwrap()).unwrap();
        sim.advance_to_time(50.0).unwrap();
        (sim.velocities(), sim.positions(), *sim.counters())
    };
    let (v1, x1, c1) = run();
    let (v2, x2, c2) = run();
    assert!(c1.collisions > 10_000);
    assert_eq!(c1, c2);
    let bits = |v: &[[f64; 2]]| {
        v.iter()
            .flat_map(|x| x.map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&v1), bits(&v2));
    assert_eq!(bits(&x1), bits(&x2));
    let mut a = boxed::<3>(500, 0.2, 0.8, 9);
    let mut b = boxed::<3>(500, 0.2, 0.8, 9);
    a.advance_collisions(50_000).unwrap();
    b.advance_collisions(50_000).unwrap();
    assert_eq!(a.counters(), b.counters());
    let vb = |s: &Simulation<3, ConstantRestitution>| {
        s.velocities()
            .iter()
            .flat_map(|x| x.map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(vb(&a), vb(&b));
}

/// Invalid inputs are rejected by the validating constructors.
#[test]
fn invalid_parameters() {
    let c = Container::<2>::periodic_box(100.0).unwrap();
    let r = ConstantRestitution::new(1.0).unwrap();
    assert!(Simulation::new(MdConfig::new(0, 0.5, c), r).is_err());
    assert!(Simulation::new(MdConfig::new(10, -1.0, c), r).is_err());
    assert!(Simulation::new(MdConfig::new(10, 0.5, c).with_tc(-1.0), r).is_err());
    assert!(Simulation::new(MdConfig::new(20000, 0.5, c), r).is_err()); // η ≈ 1.57
    assert!(Container::<2>::periodic_box(f64::NAN).is_err());
    assert!(Wall::thermal(0.0).is_err());
    // tiny box: fewer than 3 cells
    let tiny = Container::<2>::periodic_box(2.5).unwrap();
    assert!(Simulation::new(MdConfig::new(1, 0.5, tiny), r).is_err());
    // packing fraction of the paper's setup
    let paper = Container::<2>::sphere(130.0).unwrap();
    assert!((paper.packing_fraction(5000, 1.0) - 50.0 / 169.0).abs() < 1e-12);
    let _ = PI;
}

/// `rescale_peculiar_velocities` removes the mean velocity and scales the
/// rest: an artificial drift of 10 thermal speeds added to a gas is gone
/// (to rounding) and the peculiar temperature scales by the factor²; the
/// run goes on colliding. Rejects a rescaling that keeps the drift (the
/// stalled phase-diagram runs: the drift, amplified by each rescaling,
/// made the gas stream together).
#[test]
fn peculiar_rescaling_removes_the_drift() {
    let mut sim = boxed::<2>(200, 0.1, 1.0, 3);
    sim.advance_collisions(2000).unwrap();
    let t0 = sim.temperature();
    let v: Vec<[f64; 2]> = sim
        .velocities()
        .iter()
        .map(|v| [v[0] + 10.0 * t0.sqrt(), v[1]])
        .collect();
    let mut drifting = Simulation::from_positions_velocities(
        *sim.config(),
        *sim.restitution(),
        sim.positions(),
        v,
    )
    .unwrap();
    let mean = drifting.rescale_peculiar_velocities(2.0).unwrap();
    assert!((mean[0] / t0.sqrt() - 10.0).abs() < 1e-9, "{mean:?}");
    let p = drifting.momentum();
    assert!(norm2(&p).sqrt() < 1e-12 * 200.0 * t0.sqrt(), "{p:?}");
    let t1 = drifting.temperature();
    assert!((t1 / (4.0 * t0) - 1.0).abs() < 1e-9, "{t1} vs 4 × {t0}");
    assert!(drifting.rescale_peculiar_velocities(-1.0).is_err());
    let c = drifting.counters().collisions;
    drifting.advance_collisions(c + 1000).unwrap();
    drifting.check_invariants().unwrap();
}

/// With the TC model on, `rescale_peculiar_velocities(f)` is an exact
/// symmetry: t_c, the clock and the particles' last collision times are
/// divided by f with the velocities multiplied by f, so the rescaled run
/// makes the same collisions, elastic by TC the same ones, as the
/// unscaled one (to rounding; a short stretch, before chaos separates
/// them). Rejects a rescaling that leaves t_c in simulation units (the
/// phase diagram's TC runs were not rescaled for that reason, and
/// stalled: their momentum drift overtook the thermal speed).
#[test]
fn peculiar_rescaling_keeps_the_tc_model() {
    let tc = 0.1;
    let cfg = MdConfig::<2>::new(100, 0.5, Container::box_for_packing(100, 0.5, 0.3).unwrap())
        .with_seed(5)
        .with_tc(tc)
        .with_velocities(InitialVelocities::Maxwell { temperature: 1.0 });
    let mut a = Simulation::new(cfg, ConstantRestitution::new(0.3).unwrap()).unwrap();
    a.advance_collisions(500).unwrap();
    let mut b = a.clone();
    let f = 1000.0;
    let mean = b.rescale_peculiar_velocities(f).unwrap();
    assert_eq!(b.config().tc, tc / f);
    // the clock is in the new unit too
    assert_eq!(b.time(), a.time() / f);
    let (c0, e0, t0) = (a.counters().collisions, a.counters().tc_elastic, a.time());
    a.advance_collisions(c0 + 300).unwrap();
    b.advance_collisions(c0 + 300).unwrap();
    let elastic = a.counters().tc_elastic - e0;
    assert!(
        elastic >= 30,
        "the TC model acts: {elastic} of 300 collisions"
    );
    assert_eq!(a.counters().tc_elastic, b.counters().tc_elastic);
    let dt = (b.time() * f - t0) / (a.time() - t0) - 1.0;
    assert!(dt.abs() < 1e-9, "elapsed time ratio − 1 = {dt}");
    let scale = a.temperature().sqrt();
    for (va, vb) in a.velocities().iter().zip(b.velocities()) {
        for k in 0..2 {
            let d = (vb[k] / f + mean[k] - va[k]).abs();
            assert!(d < 1e-8 * scale, "{va:?} vs {vb:?}/f + ū");
        }
    }
}
