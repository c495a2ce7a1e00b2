//! Haff's law for hard spheres, d = 2 and 3, r = 0.9 and 0.5, dilute and at
//! η = 0.3 (Enskog χ): the fitted A (replica-scatter error) agrees with
//! A = ζ/√T of docs/CONVENTIONS.md including (1 + 3a2/16 + a3/64) at the
//! measured a2, a3 within 3σ, and σ is below 0.5 % of A. Fixed seeds; run in release mode.

use granular_kinetics::GasProperties;
use granular_studies::cooling::{CoolingStudy, Model, Stop};

fn haff(d: usize, r: f64, eta: f64) {
    let mut s = CoolingStudy::new(d, r, Model::HardSphere).unwrap();
    if eta > 0.0 {
        s.gas = GasProperties::enskog(d, eta, 1.0, 1.0).unwrap();
    }
    s.particles = 20_000;
    s.replicas = 8;
    s.threads = 2;
    s.stop = Stop::CollisionsPerParticle(40.0);
    s.samples = 80;
    s.seed = 17;
    let res = s.run().unwrap();
    let a = res.fit.a;
    // the theory from the independent closed forms (docs/CONVENTIONS.md),
    // not the engine's code path: n = η/v_d (σ = 1), χ of Henderson (d = 2)
    // or Carnahan–Starling (d = 3), A = c_d (1 − r²) nχ (1 + 3a2/16 +
    // a3/64) with c_2 = √π, c_3 = 4√π/3 (m = 1)
    let (a2m, a3m) = (res.fit.a2_window.value, res.fit.a3_window.value);
    let th = independent_haff_a(d, r, eta, a2m, if a3m.is_finite() { a3m } else { 0.0 });
    assert!(
        (th / res.theory.haff_a - 1.0).abs() < 1e-12,
        "the library's A {} vs the closed form {th}",
        res.theory.haff_a
    );
    // the theory value carries the errors of the measured a2 and a3:
    // ∂A/∂a2 ≈ A·3/16, ∂A/∂a3 ≈ A/64
    let da = th * (3.0 / 16.0 * res.fit.a2_window.stderr).hypot(res.fit.a3_window.stderr / 64.0);
    let sigma = (a.stderr * a.stderr + da * da).sqrt();
    assert!(
        (a.value - th).abs() < 3.0 * sigma,
        "d = {d}, r = {r}, η = {eta}: A = {} ± {}, theory {th} (a2 = {:?})",
        a.value,
        a.stderr,
        res.fit.a2_window
    );
    assert!(
        a.stderr < 0.005 * a.value,
        "σ(A)/A = {}",
        a.stderr / a.value
    );
    // the automatic fit start cuts the a2 transient of the Maxwellian start
    // (a2 = 0 → the HCS value; 3a2/16 of A): at r = 0.5 it must fire (with
    // the former 2 % floor it never did; the fit then started at t = 0)
    if r <= 0.5 {
        assert!(
            res.fit.t_min > 0.0,
            "d = {d}, r = {r}: the fit starts at t = 0"
        );
    }
    // a deliberately wrong input must fail: the r = 0.8 theory is far outside
    let wrong = granular_kinetics::theory::haff_a(&s.gas, r - 0.1, res.fit.a2_window.value);
    assert!((a.value - wrong).abs() > 10.0 * sigma);
    if eta > 0.0 {
        // and so must the dilute χ = 1 and the other dimension's χ formula
        // at the same η (a rate with the wrong contact value)
        let chi = chi_closed_form(d, eta);
        for wrong_chi in [1.0, chi_closed_form(5 - d, eta)] {
            let wrong = th * wrong_chi / chi;
            assert!(
                (a.value - wrong).abs() > 10.0 * sigma,
                "d = {d}: χ = {wrong_chi} instead of {chi} not rejected"
            );
        }
    }
}

/// χ at contact from its closed form: Henderson (d = 2), Carnahan–Starling
/// (d = 3); 1 at η = 0 (docs/CONVENTIONS.md).
fn chi_closed_form(d: usize, eta: f64) -> f64 {
    if eta == 0.0 {
        return 1.0;
    }
    match d {
        2 => (1.0 - 7.0 * eta / 16.0) / (1.0 - eta).powi(2),
        _ => (1.0 - eta / 2.0) / (1.0 - eta).powi(3),
    }
}

/// Haff's A for σ = m = 1 at packing fraction η (0: the dilute gas at n = 1)
/// from docs/CONVENTIONS.md, with the (1 + 3a2/16 + a3/64) correction.
fn independent_haff_a(d: usize, r: f64, eta: f64, a2: f64, a3: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let n = match (d, eta) {
        (_, 0.0) => 1.0,
        (2, _) => eta / (pi / 4.0),
        _ => eta / (pi / 6.0),
    };
    let c = if d == 2 {
        pi.sqrt()
    } else {
        4.0 * pi.sqrt() / 3.0
    };
    c * (1.0 - r * r) * n * chi_closed_form(d, eta) * (1.0 + 3.0 * a2 / 16.0 + a3 / 64.0)
}

#[test]
fn haff_2d_dilute() {
    haff(2, 0.9, 0.0);
    haff(2, 0.5, 0.0);
}

#[test]
fn haff_3d_dilute() {
    haff(3, 0.9, 0.0);
    haff(3, 0.5, 0.0);
}

#[test]
fn haff_2d_enskog() {
    haff(2, 0.9, 0.3);
    haff(2, 0.5, 0.3);
}

#[test]
fn haff_3d_enskog() {
    haff(3, 0.9, 0.3);
    haff(3, 0.5, 0.3);
}

/// Inelastic Maxwell model: the fitted ln T rate equals (1 − r²)ω/(2d).
#[test]
fn maxwell_model_cooling_rate() {
    for d in [2, 3] {
        let mut s = CoolingStudy::new(d, 0.7, Model::Maxwell).unwrap();
        s.particles = 20_000;
        s.replicas = 6;
        s.threads = 2;
        s.stop = Stop::CollisionsPerParticle(20.0);
        let res = s.run().unwrap();
        let k = res.fit.cooling_rate;
        assert!(
            (k.value - res.theory.cooling_rate).abs() < 3.0 * k.stderr,
            "d = {d}: rate {k:?} vs exact {}",
            res.theory.cooling_rate
        );
    }
}
