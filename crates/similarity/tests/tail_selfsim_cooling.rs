//! Tail fits, self-similarity and the cooling-rate accumulator on synthetic
//! data with known answers.

mod common;
use common::*;
use granular_similarity::cooling::{mu2_from_reduced_haff_a, CoolingAccumulator};
use granular_similarity::selfsim::{compare_phi, ks_two_sample, self_similarity};
use granular_similarity::tail::{
    compare_hcs_theory, fit_exponential_tail, fit_power_tail, local_slope, TailWindow,
};
use granular_similarity::{BinSpec, Estimate, PhiTable, ScaledDistribution, SimilarityError};
use rand::RngExt;
use rand_distr::Exp1;

fn table(d: usize, snapshots: usize, mut gen: impl FnMut() -> Vec<f64>) -> PhiTable {
    let mut acc = ScaledDistribution::new(d, BinSpec::default(), 1).unwrap();
    for _ in 0..snapshots {
        acc.push_z_snapshot(&gen()).unwrap();
    }
    acc.phi().unwrap()
}

#[test]
fn exponential_tail_slope_is_recovered_with_honest_errors() {
    let beta = 2.5;
    let (mut v, mut se) = (vec![], vec![]);
    for seed in 0..20 {
        let mut r = rng(10 + seed);
        let t = table(3, 40, || exp_tail_z(&mut r, 3, beta, 5000));
        let f = fit_exponential_tail(&t, &TailWindow::default()).unwrap();
        assert!(f.points >= 10 && f.z_max > 10.0, "{f:?}");
        v.push(f.value.value);
        se.push(f.value.stderr);
        if seed == 0 {
            assert!(f.value.sigmas_from(beta) < 3.0, "{f:?}");
            // explicit window
            let g = fit_exponential_tail(&t, &TailWindow::between(1.0, 16.0).unwrap()).unwrap();
            assert!(g.value.sigmas_from(beta) < 3.0 && g.z_max <= 16.0, "{g:?}");
            // the local slope is β everywhere for this pure exponential
            let ls = local_slope(&t, 0.5, &TailWindow::default()).unwrap();
            assert!(ls.len() > 20);
            let bad = ls
                .iter()
                .filter(|l| l.slope.sigmas_from(beta) > 3.5)
                .count();
            assert!(
                bad <= ls.len() / 20 + 1,
                "{bad} of {} local slopes off",
                ls.len()
            );
            // comparison with a theory β = dβ1/μ2 for the μ2 giving β
            let mu2 = 3.0 * std::f64::consts::PI / beta;
            let c = compare_hcs_theory(3, f.value, Estimate::new(mu2, 0.0));
            assert!((c.theory.value - beta).abs() < 1e-12 && c.sigmas < 3.0);
        }
    }
    let (m, s) = mean_sd(&v);
    assert!((m - beta).abs() < 3.0 * s / 20f64.sqrt(), "mean β {m}");
    let ratio = s / rms(&se);
    assert!((0.6..1.6).contains(&ratio), "scatter/reported {ratio}");
}

#[test]
fn maxwellian_local_slope_is_two_sqrt_z() {
    // d = 3 Maxwellian: ln f̃ = −z, so −d ln f̃/d√z = 2√z.
    let mut r = rng(4);
    let t = table(3, 50, || {
        maxwell_velocities::<3>(&mut r, 4000)
            .iter()
            .map(|v| 0.5 * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))
            .collect()
    });
    let ls = local_slope(&t, 0.3, &TailWindow::default()).unwrap();
    let at = ls.iter().find(|l| l.z > 4.0).unwrap();
    assert!(at.slope.sigmas_from(2.0 * at.z.sqrt()) < 3.5, "{at:?}");
}

#[test]
fn power_law_exponent_is_recovered() {
    let a = 5.0;
    let (mut v, mut se) = (vec![], vec![]);
    for seed in 0..10 {
        let mut r = rng(77 + seed);
        let t = table(2, 40, || power_tail_z(&mut r, a, 5000));
        let f = fit_power_tail(&t, &TailWindow::default()).unwrap();
        v.push(f.value.value);
        se.push(f.value.stderr);
        if seed == 0 {
            assert!(f.value.sigmas_from(a) < 3.0, "{f:?}");
            let g = fit_power_tail(&t, &TailWindow::between(1.5, 100.0).unwrap()).unwrap();
            assert!(g.value.sigmas_from(a) < 3.0, "{g:?}");
        }
    }
    let (m, s) = mean_sd(&v);
    assert!((m - a).abs() / a < 0.05, "mean a {m}");
    assert!(
        (0.5..1.8).contains(&(s / rms(&se))),
        "scatter/reported {}",
        s / rms(&se)
    );
}

#[test]
fn tail_windows_are_validated() {
    assert!(TailWindow::between(5.0, 1.0).is_err());
    assert!(TailWindow::between(-1.0, 1.0).is_err());
    assert!(TailWindow::between(1.0, f64::INFINITY).is_err());
    let mut r = rng(1);
    let t = table(3, 10, || exp_tail_z(&mut r, 3, 2.0, 200));
    let w = TailWindow {
        max_rel: 0.0,
        ..TailWindow::default()
    };
    assert!(matches!(
        fit_exponential_tail(&t, &w),
        Err(SimilarityError::InvalidInput(_))
    ));
    let w = TailWindow::between(1e4, 1e5).unwrap();
    assert!(matches!(
        fit_exponential_tail(&t, &w),
        Err(SimilarityError::InsufficientData(_))
    ));
    assert!(local_slope(&t, 0.0, &TailWindow::default()).is_err());
}

#[test]
fn self_similarity_accepts_same_and_rejects_different() {
    let mut r = rng(21);
    let a = table(3, 50, || sonine_z(&mut r, 3, 0.0, 4000));
    let b = table(3, 50, || sonine_z(&mut r, 3, 0.0, 4000));
    let c = table(3, 50, || sonine_z(&mut r, 3, 0.1, 4000));
    let same = compare_phi(&a, &b, 10).unwrap();
    let diff = compare_phi(&a, &c, 10).unwrap();
    eprintln!("same p {}, different p {}", same.p_value, diff.p_value);
    assert!(same.p_value > 1e-3, "{same:?}");
    assert!(diff.p_value < 1e-8, "{diff:?}");
    // KS on raw samples
    let z1 = sonine_z(&mut r, 3, 0.0, 20_000);
    let z2 = sonine_z(&mut r, 3, 0.0, 20_000);
    let z3 = sonine_z(&mut r, 3, 0.1, 20_000);
    let ks_same = ks_two_sample(&z1, &z2, None).unwrap();
    let ks_diff = ks_two_sample(&z1, &z3, None).unwrap();
    assert!(ks_same.p_value > 1e-3 && ks_diff.p_value < 1e-6);
    // effective sizes equal to the actual ones reproduce the nominal p-value
    let eff = ks_two_sample(&z1, &z2, Some((20_000.0, 20_000.0))).unwrap();
    assert!(
        (eff.p_value - ks_same.p_value).abs() < 0.02,
        "{eff:?} {ks_same:?}"
    );
    // fewer effective samples: weaker evidence
    let eff = ks_two_sample(&z1, &z3, Some((200.0, 200.0))).unwrap();
    assert!(eff.p_value > ks_diff.p_value);
    // incompatible tables
    let d2 = table(2, 5, || sonine_z(&mut r, 2, 0.0, 100));
    assert!(compare_phi(&a, &d2, 10).is_err());
}

#[test]
fn self_similarity_finds_the_end_of_a_transient() {
    // A "cooling run": a2 relaxes from 0.3 like e^{−k}, then stays at 0.02.
    let mut r = rng(31);
    let windows: Vec<PhiTable> = (0..9)
        .map(|k| {
            let a2 = 0.02 + 0.3 * (-(k as f64)).exp();
            table(3, 40, || sonine_z(&mut r, 3, a2, 5000))
        })
        .collect();
    let s = self_similarity(&windows, 0.01, 10).unwrap();
    eprintln!(
        "{:?}",
        s.tests.iter().map(|t| t.p_value).collect::<Vec<_>>()
    );
    let from = s.self_similar_from.expect("becomes self-similar");
    assert!((2..=6).contains(&from), "from {from}: {:?}", s.tests);
    assert!(s.tests[0].p_value < 1e-8);
    assert!(self_similarity(&windows[..1], 0.01, 10).is_err());
    assert!(self_similarity(&windows, 1.5, 10).is_err());
}

#[test]
fn cooling_rate_without_fit() {
    // N particles, d = 3, r: per collision Δln T = −κX, X ~ Exp(1), with
    // κ = 2(1−r²)/(N d): exactly ζ/ω = (1−r²)/d; √T Δt = Y/ν, Y ~ Exp(1),
    // so ω/√T = (2/N) ν and A = (1−r²)/d · 2ν/N.
    let (n, d, r, nu) = (1000usize, 3usize, 0.6f64, 500.0);
    let zo = (1.0 - r * r) / d as f64;
    let a_exact = zo * 2.0 * nu / n as f64;
    let kappa = 2.0 * (1.0 - r * r) / (n * d) as f64;
    let (mut v, mut se) = (vec![], vec![]);
    for seed in 0..30 {
        let mut g = rng(400 + seed);
        let mut acc = CoolingAccumulator::new(d, n, 5 * n as u64).unwrap();
        for _ in 0..100_000 {
            let x: f64 = g.sample(Exp1);
            let y: f64 = g.sample(Exp1);
            acc.record(-kappa * x, y / nu, 1).unwrap();
        }
        let e = acc.estimate().unwrap();
        assert_eq!(e.blocks, 20);
        assert!((e.collisions_per_particle - 200.0).abs() < 1e-9);
        v.push(e.zeta_over_omega.value);
        se.push(e.zeta_over_omega.stderr);
        if seed == 0 {
            assert!(e.zeta_over_omega.sigmas_from(zo) < 3.0, "{e:?}");
            assert!(e.haff_a.sigmas_from(a_exact) < 3.0, "{e:?}");
            assert!(e.energy_loss_per_collision.sigmas_from(1.0 - r * r) < 3.0);
            let js = serde_json::to_value(&e).unwrap();
            assert!(js["haff_a"]["stderr"].is_number());
        }
    }
    let (m, s) = mean_sd(&v);
    assert!((m - zo).abs() < 3.0 * s / 30f64.sqrt());
    assert!((0.7..1.4).contains(&(s / rms(&se))), "{}", s / rms(&se));
    // μ2 from Â: d Â/(2√2)
    let mu = mu2_from_reduced_haff_a(3, Estimate::new(1.0, 0.1));
    assert!((mu.value - 3.0 / (2.0 * 2f64.sqrt())).abs() < 1e-15);
}

#[test]
fn cooling_accumulator_energy_path_merge_and_errors() {
    let n = 100;
    let mut a = CoolingAccumulator::new(2, n, 50).unwrap();
    let mut b = CoolingAccumulator::new(2, n, 50).unwrap();
    let mut g = rng(8);
    let mut e_tot = 100.0; // N d T/2 with T = 1
    for i in 0..1000 {
        let de = 0.01 * g.random::<f64>();
        let acc = if i % 2 == 0 { &mut a } else { &mut b };
        acc.record_energy_loss(de, e_tot, 0.01, 1.0, 1).unwrap();
        e_tot = 100.0; // rescaled back (scaled HCS)
    }
    a.merge(b).unwrap();
    let e = a.estimate().unwrap();
    // mean ΔE = 0.005 per collision, T = 1: d ζ/ω ≈ ΔE/T
    assert!(
        (e.energy_loss_per_collision.value - 0.005).abs()
            < 4.0 * e.energy_loss_per_collision.stderr + 1e-5
    );
    assert!(CoolingAccumulator::new(4, n, 10).is_err());
    assert!(CoolingAccumulator::new(3, 1, 10).is_err());
    assert!(CoolingAccumulator::new(3, n, 0).is_err());
    let mut c = CoolingAccumulator::new(3, n, 10).unwrap();
    assert!(c.record(f64::NAN, 1.0, 1).is_err());
    assert!(c.record(-0.1, -1.0, 1).is_err());
    assert!(c.record_energy_loss(2.0, 1.0, 0.1, 1.0, 1).is_err());
    assert!(c.record_energy_loss(0.1, 1.0, 0.1, 0.0, 1).is_err());
    assert!(matches!(
        c.estimate(),
        Err(SimilarityError::InsufficientData(_))
    ));
    let other = CoolingAccumulator::new(3, n + 1, 10).unwrap();
    assert!(matches!(
        c.merge(other),
        Err(SimilarityError::Incompatible(_))
    ));
}
