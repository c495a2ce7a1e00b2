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
