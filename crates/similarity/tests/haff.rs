//! Haff fits on synthetic traces with known answers; honesty of the errors.

use granular_kinetics::theory::haff_temperature;
use granular_similarity::haff::{
    fit_haff, fit_haff_replicas, FitStart, HaffErrorKind, HaffErrors, HaffOptions, HaffTrace,
    Weighting,
};
use granular_similarity::SimilarityError;
use rand::RngExt;
use rand_distr::StandardNormal;
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

const A: f64 = 0.45;
const T0: f64 = 2.0;

/// Haff trace with relative noise: independent (rho = 0) or AR(1) with lag-1
/// correlation rho and the same marginal variance eps².
fn trace(seed: u64, n: usize, eps: f64, rho: f64, transient: f64) -> HaffTrace {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut xi: f64 = rng.sample(StandardNormal);
    let (mut t, mut temp) = (Vec::new(), Vec::new());
    for i in 0..n {
        let ti = 20.0 * i as f64 / (n - 1) as f64;
        let g: f64 = rng.sample(StandardNormal);
        xi = rho * xi + (1.0 - rho * rho).sqrt() * g;
        let bump = 1.0 + transient * (-ti / 1.0).exp();
        t.push(ti);
        temp.push(haff_temperature(ti, T0, A) * bump * (1.0 + eps * xi));
    }
    HaffTrace::new(t, temp).unwrap()
}

fn scatter(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let s = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
    (m, s)
}

#[test]
fn exact_trace_is_recovered() {
    let tr = trace(1, 50, 0.0, 0.0, 0.0);
    let f = fit_haff(&tr, &HaffOptions::default()).unwrap();
    assert!((f.a.value - A).abs() < 1e-12, "{:?}", f.a);
    assert!((f.t0.value - T0).abs() < 1e-12);
    assert_eq!(f.weighting, Weighting::ConstantRelative);
    assert!((f.temperature_at(7.0) - haff_temperature(7.0, T0, A)).abs() < 1e-12);
    // pairs constructor and explicit window
    let pairs: Vec<(f64, f64)> = tr
        .time()
        .iter()
        .zip(tr.temperature())
        .map(|(a, b)| (*a, *b))
        .collect();
    let tr2 = HaffTrace::from_pairs(&pairs).unwrap();
    let o = HaffOptions {
        start: FitStart::At(5.0),
        t_max: Some(15.0),
        ..Default::default()
    };
    let f2 = fit_haff(&tr2, &o).unwrap();
    assert!(f2.t_min >= 5.0 && f2.t_max <= 15.0);
    assert!((f2.a.value - A).abs() < 1e-12);
}

#[test]
fn independent_noise_errors_are_honest_over_50_seeds() {
    // Residual-scaled (no σ given) and nominal (σ given) errors.
    let eps = 0.01;
    for with_errors in [false, true] {
        let mut a = Vec::new();
        let mut se = Vec::new();
        let mut chi = Vec::new();
        for seed in 0..50 {
            let mut tr = trace(100 + seed, 200, eps, 0.0, 0.0);
            if with_errors {
                let s: Vec<f64> = tr
                    .time()
                    .iter()
                    .map(|&t| eps * haff_temperature(t, T0, A))
                    .collect();
                tr = tr.with_errors(s).unwrap();
            }
            let o = HaffOptions {
                start: FitStart::At(0.0),
                ..Default::default()
            };
            let f = fit_haff(&tr, &o).unwrap();
            a.push(f.a.value);
            se.push(f.a.stderr);
            chi.push(f.chi2_per_dof);
            let kind = if with_errors {
                HaffErrorKind::NominalLeastSquares
            } else {
                HaffErrorKind::ResidualScaled
            };
            assert_eq!(f.error_kind, kind);
        }
        let (m, s) = scatter(&a);
        let reported = (se.iter().map(|x| x * x).sum::<f64>() / se.len() as f64).sqrt();
        assert!((m - A).abs() < 3.0 * s / 50f64.sqrt(), "mean {m} vs {A}");
        let ratio = s / reported;
        eprintln!("with_errors={with_errors}: scatter/reported = {ratio:.3}");
        // 50 seeds: the sample sd is known to ±10 %; band 0.7–1.4.
        assert!((0.7..1.4).contains(&ratio), "scatter/reported = {ratio}");
        if with_errors {
            let (mc, _) = scatter(&chi);
            assert!((mc - 1.0).abs() < 0.1, "mean chi2/dof = {mc}");
        }
    }
}

#[test]
fn correlated_noise_block_bootstrap_is_honest_least_squares_is_not() {
    let (mut a, mut ls, mut bb) = (Vec::new(), Vec::new(), Vec::new());
    for seed in 0..50 {
        let tr = trace(1000 + seed, 400, 0.01, 0.8, 0.0);
        let o = HaffOptions {
            start: FitStart::At(0.0),
            ..Default::default()
        };
        let f = fit_haff(&tr, &o).unwrap();
        let ob = HaffOptions {
            errors: HaffErrors::BlockBootstrap {
                block_len: None,
                resamples: 200,
                seed,
            },
            ..o
        };
        let g = fit_haff(&tr, &ob).unwrap();
        assert_eq!(g.error_kind, HaffErrorKind::BlockBootstrap);
        assert_eq!(g.a.value, f.a.value);
        a.push(f.a.value);
        ls.push(f.a.stderr);
        bb.push(g.a.stderr);
    }
    let (_, s) = scatter(&a);
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let naive = s / rms(&ls);
    let boot = s / rms(&bb);
    eprintln!("AR(1): naive {naive:.3}, bootstrap {boot:.3}");
    // AR(1) with ρ = 0.8: variance inflation (1+ρ)/(1−ρ) = 9, i.e. factor 3 in σ.
    assert!(
        naive > 2.0,
        "naive least squares should be too small: {naive}"
    );
    assert!(
        (0.7..1.5).contains(&boot),
        "bootstrap scatter/reported = {boot}"
    );
}

#[test]
fn replicas_give_honest_errors_and_detect_correlation() {
    let traces: Vec<HaffTrace> = (0..8)
        .map(|s| trace(5000 + s, 400, 0.01, 0.8, 0.0))
        .collect();
    let f = fit_haff_replicas(&traces, &HaffOptions::default()).unwrap();
    assert!(f.a.sigmas_from(A) < 3.0, "{:?}", f.a);
    assert!(f.scatter_over_nominal > 1.8, "{}", f.scatter_over_nominal);
    assert_eq!(f.replicas.len(), 8);
    assert!(f.replicas.iter().all(|r| r.t_min == f.t_min));
    assert!(fit_haff_replicas(&traces[..1], &HaffOptions::default()).is_err());
}

#[test]
fn automatic_start_removes_a_transient() {
    // 30 % excess temperature decaying on a time scale 1 (of 20).
    let tr = trace(7, 400, 0.002, 0.0, 0.3);
    let naive = fit_haff(
        &tr,
        &HaffOptions {
            start: FitStart::At(0.0),
            ..Default::default()
        },
    )
    .unwrap();
    let auto = fit_haff(&tr, &HaffOptions::default()).unwrap();
    eprintln!(
        "transient: naive {:?}, auto {:?} from t = {}",
        naive.a, auto.a, auto.t_min
    );
    assert!(
        naive.a.sigmas_from(A) > 10.0,
        "naive fit is biased: {:?}",
        naive.a
    );
    assert!(
        auto.t_min > 2.0,
        "transient not removed: t_min = {}",
        auto.t_min
    );
    assert!(auto.a.sigmas_from(A) < 3.5, "{:?}", auto.a);
}

#[test]
fn bad_input_is_a_typed_error() {
    let inv = |r: Result<HaffTrace, SimilarityError>| {
        assert!(matches!(r, Err(SimilarityError::InvalidInput(_))), "{r:?}")
    };
    inv(HaffTrace::new(vec![0.0, 1.0, 2.0], vec![1.0, 1.0]));
    inv(HaffTrace::new(vec![0.0, 1.0, 1.0], vec![1.0, 1.0, 1.0]));
    inv(HaffTrace::new(vec![0.0, 1.0, 2.0], vec![1.0, -1.0, 1.0]));
    inv(HaffTrace::new(
        vec![0.0, f64::NAN, 2.0],
        vec![1.0, 1.0, 1.0],
    ));
    let tr = trace(1, 20, 0.0, 0.0, 0.0);
    inv(tr.clone().with_errors(vec![0.0; 20]));
    assert!(matches!(
        HaffTrace::new(vec![0.0, 1.0], vec![1.0, 1.0]),
        Err(SimilarityError::InsufficientData(_))
    ));
    let bad = |o: HaffOptions| assert!(fit_haff(&tr, &o).is_err(), "{o:?}");
    bad(HaffOptions {
        start: FitStart::At(30.0),
        ..Default::default()
    });
    bad(HaffOptions {
        weighting: Weighting::Errors,
        ..Default::default()
    });
    bad(HaffOptions {
        start: FitStart::Auto {
            segments: 2,
            rel_tol: 0.01,
        },
        ..Default::default()
    });
    bad(HaffOptions {
        errors: HaffErrors::BlockBootstrap {
            block_len: Some(0),
            resamples: 100,
            seed: 1,
        },
        ..Default::default()
    });
}

#[test]
fn fit_serialises_to_json() {
    let f = fit_haff(&trace(3, 100, 0.01, 0.0, 0.0), &HaffOptions::default()).unwrap();
    let s = serde_json::to_string(&f).unwrap();
    assert!(s.contains("\"a\":{\"value\":"));
    let back: granular_similarity::HaffFit = serde_json::from_str(&s).unwrap();
    assert_eq!(back, f);
}

/// Haff trace whose T^{−1/2} performs a random walk about the straight line
/// (as in a free-cooling DSMC run): y_i = y_{i−1} + (A/2)Δt + s√Δt ξ.
fn random_walk_trace(seed: u64, n: usize, s: f64) -> HaffTrace {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let dt = 20.0 / (n - 1) as f64;
    let mut y = 1.0 / T0.sqrt();
    let (mut t, mut temp) = (vec![0.0], vec![1.0 / (y * y)]);
    for i in 1..n {
        let g: f64 = rng.sample(StandardNormal);
        y += 0.5 * A * dt + s * dt.sqrt() * g;
        t.push(i as f64 * dt);
        temp.push(1.0 / (y * y));
    }
    HaffTrace::new(t, temp).unwrap()
}

#[test]
fn random_walk_noise_increments_estimator_is_honest() {
    let (mut a_ls, mut se_ls, mut a_inc, mut se_inc) = (vec![], vec![], vec![], vec![]);
    for seed in 0..50 {
        let tr = random_walk_trace(20_000 + seed, 500, 0.002);
        let o = HaffOptions {
            start: FitStart::At(0.0),
            weighting: Weighting::Uniform,
            ..Default::default()
        };
        let f = fit_haff(&tr, &o).unwrap();
        let g = fit_haff(
            &tr,
            &HaffOptions {
                errors: HaffErrors::Increments { blocks: 25 },
                ..o
            },
        )
        .unwrap();
        assert_eq!(g.error_kind, HaffErrorKind::Increments);
        a_ls.push(f.a.value);
        se_ls.push(f.a.stderr);
        a_inc.push(g.a.value);
        se_inc.push(g.a.stderr);
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let (m, s) = scatter(&a_inc);
    let (_, s_ls) = scatter(&a_ls);
    let honest = s / rms(&se_inc);
    let naive = s_ls / rms(&se_ls);
    eprintln!("random walk: increments scatter/reported {honest:.2}, least squares {naive:.2}");
    assert!((m - A).abs() < 3.0 * s / 50f64.sqrt(), "mean {m}");
    assert!((0.7..1.4).contains(&honest), "increments errors: {honest}");
    assert!(
        naive > 2.0,
        "least-squares errors should be too small: {naive}"
    );
    assert!(fit_haff(
        &random_walk_trace(1, 50, 0.002),
        &HaffOptions {
            errors: HaffErrors::Increments { blocks: 1 },
            ..Default::default()
        }
    )
    .is_err());
}

#[test]
fn exponential_cooling_with_random_walk_noise() {
    use granular_similarity::haff::fit_exponential_cooling;
    let gamma = 0.3;
    let (mut ls, mut ls_se, mut inc, mut inc_se) = (vec![], vec![], vec![], vec![]);
    for seed in 0..50 {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(30_000 + seed);
        let n = 400;
        let dt: f64 = 0.05;
        let mut lnt = 0.0f64;
        let (mut t, mut temp) = (vec![], vec![]);
        for i in 0..n {
            if i > 0 {
                let g: f64 = rng.sample(StandardNormal);
                lnt += -gamma * dt + 0.01 * dt.sqrt() * g;
            }
            t.push(i as f64 * dt);
            temp.push(lnt.exp());
        }
        let tr = HaffTrace::new(t, temp).unwrap();
        let f = fit_exponential_cooling(&tr, None, None, None).unwrap();
        let g = fit_exponential_cooling(&tr, Some(0.0), None, Some(20)).unwrap();
        assert_eq!(g.error_kind, HaffErrorKind::Increments);
        ls.push(f.rate.value);
        ls_se.push(f.rate.stderr);
        inc.push(g.rate.value);
        inc_se.push(g.rate.stderr);
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let (m, s) = scatter(&inc);
    let (_, sl) = scatter(&ls);
    assert!((m - gamma).abs() < 3.0 * s / 50f64.sqrt());
    assert!(
        (0.7..1.4).contains(&(s / rms(&inc_se))),
        "{}",
        s / rms(&inc_se)
    );
    assert!(sl / rms(&ls_se) > 2.0);
    let tr = trace(1, 20, 0.0, 0.0, 0.0);
    assert!(fit_exponential_cooling(&tr, Some(5.0), Some(1.0), None).is_err());
    assert!(fit_exponential_cooling(&tr, None, None, Some(1)).is_err());
}

/// A long free-cooling run's trace: samples equally spaced in collisions
/// τ, so that t grows exponentially with τ (here t = e^τ − 1), and the noise
/// of a cooling gas: ln T random-walks in τ, and the gas cools on by Haff's
/// law from wherever it is, y_{i+1} = y_i + (A/2)Δt + (ε/2)·y_i·√Δτ·ξ with
/// y = T^{−1/2} (a fluctuation shifts the line, it does not bend it).
fn log_spaced_trace(seed: u64, n: usize, tau_end: f64, eps: f64) -> HaffTrace {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let dtau = tau_end / (n - 1) as f64;
    let mut y = 1.0 / T0.sqrt();
    let (mut t, mut temp) = (vec![0.0], vec![T0]);
    for i in 1..n {
        let g: f64 = rng.sample(StandardNormal);
        let ti = (i as f64 * dtau).exp() - 1.0;
        y += 0.5 * A * (ti - t[i - 1]) + 0.5 * eps * y * dtau.sqrt() * g;
        t.push(ti);
        temp.push(1.0 / (y * y));
    }
    HaffTrace::new(t, temp).unwrap()
}

#[test]
fn a_late_window_gives_a_but_not_t0() {
    // τ from 0 to 12 (t to 1.6e5) and the window from t = 2·10^4, where
    // T^{-1/2} ≈ 4500 and b0 = 0.707: the intercept is extrapolated over
    // 6000 times its own size (as in `granular cool --collisions 300`). The
    // old rule refused the whole fit whenever a replica's intercept was ≤ 0.
    let b0_true = 1.0 / T0.sqrt();
    let opts = HaffOptions {
        start: FitStart::At(20000.0),
        ..Default::default()
    };
    let (mut a_z, mut b_z) = (vec![], vec![]);
    for set in 0..20u64 {
        let traces: Vec<HaffTrace> = (0..4)
            .map(|k| log_spaced_trace(40_000 + 4 * set + k, 200, 12.0, 0.003))
            .collect();
        let f = fit_haff_replicas(&traces, &opts).unwrap();
        a_z.push(f.a.sigmas_from(A));
        b_z.push(f.t0_inv_sqrt.sigmas_from(b0_true));
        assert!(f.cov_a_t0.is_nan());
        // the intercept's error is the extrapolation's: above b0 itself
        assert!(f.t0_inv_sqrt.stderr > b0_true, "{:?}", f.t0_inv_sqrt);
        // T0 = b0^-2 from an intercept of ± several b0 is meaningless: with
        // a normal 3σ rule on the 4-replica scatter, one set of an earlier
        // version of this trace gave b0 = 15.5 ± 3.7, i.e. "T0 = 0.0074"
        // against the true 2 (Student's t at p = 0.01 asks for 4.5σ)
        assert!(
            f.t0.value.is_nan(),
            "set {set}: T0 = {:?}, b0 = {:?}",
            f.t0,
            f.t0_inv_sqrt
        );
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    eprintln!(
        "late window: rms z of A {:.2}, of b0 {:.2}",
        rms(&a_z),
        rms(&b_z)
    );
    // honest errors: z-scores of unit size (the 4-replica scatter has 3
    // degrees of freedom, so rms z ≈ √3 ≈ 1.7 is expected; 3 rejects
    // errors too small by 2)
    assert!(rms(&a_z) < 3.0, "A: rms z {}", rms(&a_z));
    assert!(rms(&b_z) < 3.0, "b0: rms z {}", rms(&b_z));

    // the same traces from t = 0: T0 resolved and right
    let traces: Vec<HaffTrace> = (0..4)
        .map(|k| log_spaced_trace(40_000 + k, 200, 12.0, 0.003))
        .collect();
    let early = fit_haff_replicas(
        &traces,
        &HaffOptions {
            start: FitStart::At(0.0),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(early.t0.value.is_finite(), "{:?}", early.t0_inv_sqrt);
    assert!(early.t0.sigmas_from(T0) < 4.0, "{:?}", early.t0);
    // a single late trace (increments estimator): A, no T0
    let one = fit_haff(
        &traces[0],
        &HaffOptions {
            errors: HaffErrors::Increments { blocks: 20 },
            ..opts
        },
    )
    .unwrap();
    assert!(one.a.sigmas_from(A) < 4.0, "{:?}", one.a);
    assert!(!one.t0_resolved());
    // the increments errors of one such trace are honest: the scatter of A
    // over 40 traces against the reported error
    let (mut a1, mut se1, mut a_u, mut se_u) = (vec![], vec![], vec![], vec![]);
    for seed in 0..40u64 {
        let tr = log_spaced_trace(41_000 + seed, 200, 12.0, 0.003);
        let inc = HaffErrors::Increments { blocks: 20 };
        let f = fit_haff(
            &tr,
            &HaffOptions {
                errors: inc,
                ..opts
            },
        )
        .unwrap();
        a1.push(f.a.value);
        se1.push(f.a.stderr);
        let u = fit_haff(
            &tr,
            &HaffOptions {
                errors: inc,
                weighting: Weighting::Uniform,
                ..opts
            },
        )
        .unwrap();
        a_u.push(u.a.value);
        se_u.push(u.a.stderr);
    }
    let (m1, s1) = scatter(&a1);
    let (_, su) = scatter(&a_u);
    let (honest, unweighted) = (s1 / rms(&se1), su / rms(&se_u));
    eprintln!("late single traces: scatter/reported {honest:.2} (unweighted increments {unweighted:.2}); scatter {s1:.2e} vs {su:.2e}");
    assert!((m1 - A).abs() < 3.0 * s1 / 40f64.sqrt(), "mean A {m1}");
    assert!((0.7..1.4).contains(&honest), "increments errors: {honest}");
    // the fitted curve is defined over the window without T0
    let tw = 1.0e4;
    let rel = one.temperature_at(tw) / haff_temperature(tw, T0, A) - 1.0;
    assert!(rel.abs() < 0.05, "T_fit/T_Haff − 1 = {rel} at t = {tw}");
}

#[test]
fn a_significantly_negative_intercept_is_refused() {
    // exponential cooling T = e^{-t}: T^{-1/2} = e^{t/2} is convex, so its
    // straight-line fit on [2, 10] has an intercept far below zero: this is
    // not Haff's law, and the fit says so instead of reporting an A
    let t: Vec<f64> = (0..100).map(|i| 2.0 + 0.08 * i as f64).collect();
    let temp: Vec<f64> = t.iter().map(|x| (-x).exp()).collect();
    let tr = HaffTrace::new(t, temp).unwrap();
    let opts = HaffOptions {
        start: FitStart::At(0.0),
        ..Default::default()
    };
    let e = fit_haff(&tr, &opts).unwrap_err();
    assert!(
        matches!(&e, SimilarityError::InvalidInput(m) if m.contains("does not follow Haff's law")),
        "{e}"
    );
    let e = fit_haff_replicas(&[tr.clone(), tr], &opts).unwrap_err();
    assert!(e.to_string().contains("does not follow Haff's law"), "{e}");
}
