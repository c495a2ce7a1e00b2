//! The bundled analysis and JSON round trips.

mod common;
use common::*;
use granular_similarity::cooling::CoolingAccumulator;
use granular_similarity::report::{analyse, AnalysisSpec, Drive, Model, ScaledStateAnalysis};
use granular_similarity::sonine::SonineMethod;
use granular_similarity::{BinSpec, PhiTable, ScaledDistribution, SimilarityError};
use rand::RngExt;
use rand_distr::Exp1;

#[test]
fn hcs_analysis_with_cooling_rate_and_theory() {
    let (d, r) = (3usize, 0.8);
    let mut g = rng(12);
    let mut acc = ScaledDistribution::new(d, BinSpec::default(), 2).unwrap();
    for _ in 0..60 {
        acc.push_z_iter(sonine_z(&mut g, d, 0.0, 3000)).unwrap();
    }
    // cooling: ζ/ω = (1−r²)/d exactly (see tail_selfsim_cooling.rs)
    let n = 1000;
    let mut c = CoolingAccumulator::new(d, n, 10_000).unwrap();
    let kappa = 2.0 * (1.0 - r * r) / (n * d) as f64;
    let nu = 2000.0;
    for _ in 0..100_000 {
        let x: f64 = g.sample(Exp1);
        let y: f64 = g.sample(Exp1);
        c.record(-kappa * x, y / nu, 1).unwrap();
    }
    let cr = c.estimate().unwrap();
    let spec = AnalysisSpec::new(d, r, Model::HardSphere, Drive::None).unwrap();
    let a = analyse(&acc, Some(&cr), None, &spec).unwrap();
    assert!(a.a2.sigmas_from(0.0) < 3.0);
    assert_eq!(a.sonine_method, SonineMethod::Moments);
    assert!(a.zeta_over_omega.unwrap().sigmas_from((1.0 - r * r) / 3.0) < 3.0);
    let th = a.theory;
    assert!((th.a2_vne.unwrap() - granular_kinetics::theory::a2_hcs_vne(3, r)).abs() < 1e-15);
    assert!(th.a2.unwrap() < 0.0 && th.a3.is_some());
    assert!(th.tail_slope.unwrap() > 0.0 && th.haff_a.unwrap() > 0.0);
    assert!(a.tail.is_some(), "{:?}", a.tail_error);
    assert!(!a.phi.is_empty() && !a.local_slope.is_empty());
    // JSON round trip, including NaN fields written as null
    let js = serde_json::to_string(&a).unwrap();
    let back: ScaledStateAnalysis = serde_json::from_str(&js).unwrap();
    assert_eq!(back.phi.len(), a.phi.len());
    assert_eq!(back.a2, a.a2);
}

#[test]
fn maxwell_model_analysis_uses_power_tail_and_robust_sonine() {
    // d = 2, r = 0.5: exact a ≈ 7.04 ≤ 8 → robust estimator by default.
    let mut g = rng(2);
    let mut acc = ScaledDistribution::new(2, BinSpec::default(), 1).unwrap();
    for _ in 0..40 {
        acc.push_z_snapshot(&power_tail_z(&mut g, 7.0, 5000))
            .unwrap();
    }
    let spec = AnalysisSpec::new(2, 0.5, Model::Maxwell, Drive::None).unwrap();
    let a = analyse(&acc, None, None, &spec).unwrap();
    assert!(matches!(a.sonine_method, SonineMethod::HillTail { .. }));
    let t = a.tail.expect("tail fit");
    assert!(t.slope.is_none());
    let e = t.exponent.unwrap();
    assert!(e.sigmas_from(7.0) < 3.0, "{e:?}");
    let exact = a.theory.tail_exponent.unwrap();
    assert!((exact - 7.043).abs() < 1e-2);
    assert!((a.theory.zeta_over_omega.unwrap() - 0.75 / 4.0).abs() < 1e-15);
    assert!((a.theory.a2.unwrap() - granular_kinetics::theory::imm_a2(2, 0.5)).abs() < 1e-15);
}

#[test]
fn white_noise_analysis_and_bad_specs() {
    let mut g = rng(5);
    let mut acc = ScaledDistribution::new(3, BinSpec::default(), 1).unwrap();
    for _ in 0..20 {
        acc.push_z_snapshot(&sonine_z(&mut g, 3, 0.0, 2000))
            .unwrap();
    }
    let spec = AnalysisSpec::new(3, 0.5, Model::HardSphere, Drive::WhiteNoise).unwrap();
    let t = granular_similarity::Estimate::new(1.0, 0.01);
    let a = analyse(&acc, None, Some(t), &spec).unwrap();
    assert_eq!(a.temperature, Some(t));
    assert!(a.theory.tail_slope.unwrap() > 0.0);
    assert!(AnalysisSpec::new(4, 0.5, Model::HardSphere, Drive::None).is_err());
    assert!(AnalysisSpec::new(3, 0.0, Model::HardSphere, Drive::None).is_err());
    assert!(AnalysisSpec::new(3, 1.5, Model::Maxwell, Drive::None).is_err());
    let spec2 = AnalysisSpec::new(2, 0.5, Model::HardSphere, Drive::None).unwrap();
    assert!(matches!(
        analyse(&acc, None, None, &spec2),
        Err(SimilarityError::Incompatible(_))
    ));
}

#[test]
fn phi_table_with_far_tail_round_trips() {
    // A sample at z = 10⁴ makes φ_M underflow to 0 there: φ/φ_M is NaN → null.
    let mut acc = ScaledDistribution::new(3, BinSpec::default(), 1).unwrap();
    acc.push_z_snapshot(&[0.5, 1.0, 1.5, 1e4]).unwrap();
    acc.push_z_snapshot(&[0.7, 1.2, 2.0, 3.0]).unwrap();
    let t = acc.phi().unwrap();
    assert!(t.rows.last().unwrap().ratio_to_maxwell.is_nan());
    let js = serde_json::to_string(&t).unwrap();
    let back: PhiTable = serde_json::from_str(&js).unwrap();
    assert!(back.rows.last().unwrap().ratio_to_maxwell.is_nan());
    assert_eq!(back.rows.len(), t.rows.len());
}
