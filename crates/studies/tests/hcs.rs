//! DSMC checks of the steady-state study (issue 3), release mode, fixed seeds;
//! tolerances from the reported standard errors.
//!
//! Run: `cargo test --release -p granular-studies --test hcs`.

use granular_kinetics::theory;
use granular_similarity::tail::chi2_vs_maxwellian;
use granular_similarity::Estimate;
use granular_studies::cooling::Model;
use granular_studies::hcs::{estimate, HcsDrive, HcsResult, HcsStudy, Precision};

fn study(
    d: usize,
    r: f64,
    model: Model,
    drive: HcsDrive,
    n: usize,
    reps: usize,
    c: f64,
) -> HcsStudy {
    let mut s = HcsStudy::new(d, r, model, drive).unwrap();
    s.particles = n;
    s.replicas = reps;
    s.collisions = c;
    s.threads = 2;
    s
}

fn run(s: &HcsStudy) -> HcsResult {
    s.run().unwrap()
}

/// Elastic gas: the scaled state is the Maxwellian. a2, a3 within 3σ of 0,
/// φ passes a χ² test against φ_M.
#[test]
fn elastic_is_maxwellian() {
    for d in [2, 3] {
        let mut s = study(
            d,
            1.0,
            Model::HardSphere,
            HcsDrive::Scaled,
            10_000,
            4,
            150.0,
        );
        s.seed = 11;
        s.warmup = 10.0;
        let r = run(&s);
        println!(
            "d={d} elastic: a2 {:?} ({:.2}σ), a3 {:?} ({:.2}σ), ζ/ω {:?}",
            r.a2,
            r.a2.sigmas_from(0.0),
            r.a3,
            r.a3.sigmas_from(0.0),
            r.zeta_over_omega
        );
        assert!(r.a2.sigmas_from(0.0) < 3.0);
        assert!(r.a3.sigmas_from(0.0) < 3.0);
        assert!(r.zeta_over_omega.value.abs() < 1e-12);
        let chi = chi2_vs_maxwellian(&r.phi, 20.0).unwrap();
        println!(
            "  χ²/dof = {:.3} ({} bins), p = {:.3}",
            chi.chi2_per_dof(),
            chi.dof,
            chi.p_value
        );
        assert!(chi.p_value > 1e-3, "χ² test against φ_M failed: {chi:?}");
    }
}

/// Inelastic Maxwell model, d = 2, 3, r = 0.5, 0.8: a2 equals the exact value
/// within 3σ (robust Hill-tail estimator, block-jackknife errors).
#[test]
fn imm_a2_exact() {
    for d in [2, 3] {
        for r in [0.5, 0.8] {
            let mut s = study(d, r, Model::Maxwell, HcsDrive::Scaled, 10_000, 4, 300.0);
            s.seed = 21;
            s.warmup = 100.0;
            let res = run(&s);
            let exact = theory::imm_a2(d, r);
            println!(
                "IMM d={d} r={r}: a2 {:?} (plain {:?}) exact {exact:.5}: {:.2}σ; tail index {:?}",
                res.a2,
                res.a2_moments,
                res.a2.sigmas_from(exact),
                res.sonine.tail_exponent
            );
            assert!(res.a2.sigmas_from(exact) < 3.0);
            // the robust error is a real error bar, not a vanishing one
            assert!(res.a2.stderr > 0.0 && res.a2.stderr < 0.1 * exact.abs());
            // the Maxwell model collides at the fixed ω0(T0): no ω/√T
            assert!(res.cooling.omega_over_sqrt_t.value.is_nan());
            // exact cooling per collision (1−r²)/(2d)
            let zo = (1.0 - r * r) / (2.0 * d as f64);
            assert!(
                res.zeta_over_omega.sigmas_from(zo) < 4.0,
                "ζ/ω {:?} vs {zo}",
                res.zeta_over_omega
            );
        }
    }
}

/// IMM at r = 0.1 (d = 3 and 2): the power-law exponent a of
/// f̃ ~ c^{−(d+a)}, fitted on a log–log scale for z ≥ 32, is within 5 % of the
/// root of λ_s = sλ1. The local exponent rises towards the asymptote
/// (d = 3: 4.2, 5.0, 5.39, 5.54, 5.57 over the windows [4,16], [8,32],
/// [16,64], [32,128], [64,256], exact 5.763; d = 2: 3.72, 4.14, 4.34, 4.50,
/// 4.55, exact 4.544), so the window must start deep enough.
#[test]
fn imm_tail_exponent_r01() {
    imm_tail_exponent(3, 0.1, 32.0, 1000.0);
    imm_tail_exponent(2, 0.1, 32.0, 1000.0);
}

/// IMM at r = 0.5 (d = 3): exact a = 9.733. NOT reached at a depth a test can
/// afford: the local log–log exponent is still rising where the data end
/// (a = 7.85 ± 0.05 on [8, 32], 8.87 ± 0.04 on [16, 64], 8.6 ± 0.3 on
/// [32, 128] with 1.6·10⁸ samples; the Hill estimate 9.28 ± 0.25), i.e.
/// 9–12 % low: the power law f̃ ~ c^{−12.7} (φ ~ z^{−5.9}) sets in where φ
/// is below 10⁻¹⁰. Ignored: it cannot pass honestly at this depth.
#[test]
#[ignore = "asymptote not reached at an affordable depth (fit 9-12 % below the exact a = 9.73)"]
fn imm_tail_exponent_r05() {
    imm_tail_exponent(3, 0.5, 16.0, 4000.0);
}

fn imm_tail_exponent(d: usize, r: f64, z_min: f64, collisions: f64) {
    {
        let mut s = study(
            d,
            r,
            Model::Maxwell,
            HcsDrive::Scaled,
            20_000,
            4,
            collisions,
        );
        s.seed = 31;
        s.warmup = 100.0;
        s.z_min = Some(z_min);
        let res = run(&s);
        let exact = theory::imm_tail_exponent(d, r).unwrap();
        let t = res.tail.as_ref().expect("tail fit");
        let rel = (t.exponent.value - exact).abs() / exact;
        println!(
            "IMM d={d} r={r}: a = {:?} over z ∈ [{:.1}, {:.1}], exact {exact:.4}, rel {:.3}; Hill {:?}",
            t.exponent, t.fit.z_min, t.fit.z_max, rel, res.sonine.tail_exponent
        );
        assert!(rel < 0.05);
    }
}

/// Hard spheres, scaled HCS, r = 0.9 and 0.8, d = 2 and 3: a2 within 5 %
/// of the (a2, a3) Sonine solution and resolved from van Noije–Ernst; ζ/ω
/// equals (1−r²)(1+3a2/16)/(d(1−a2/16)) with the measured a2 to 0.1 %; A equals the theory formula with the
/// measured a2; and the error bar of a2 is honest: 40 seeds scatter as the
/// reported stderr says — the pooled ratio of the seed scatter to the rms
/// reported error (156 dof, relative uncertainty ≈ 6 %) lies in
/// [0.85, 1.15], which rejects errors 20 % too small (ratio 1.2: what
/// blocks of 12.5 collisions per particle gave before blocks had a
/// minimum length) and 20 % too large.
#[test]
fn hard_sphere_hcs_sonine_band_and_honest_errors() {
    let seeds = 40;
    let (mut scatter2, mut err2, mut dof) = (0.0, 0.0, 0usize);
    for d in [2, 3] {
        for r in [0.9, 0.8] {
            let mut a2s = Vec::new();
            let mut errs = Vec::new();
            let mut zo_rel = Vec::new();
            let mut a_sig = Vec::new();
            for seed in 0..seeds {
                let mut s = study(d, r, Model::HardSphere, HcsDrive::Scaled, 2_000, 2, 400.0);
                s.seed = 100 + seed;
                s.warmup = 20.0;
                let res = run(&s);
                a2s.push(res.a2.value);
                errs.push(res.a2.stderr);
                let zo = theory::zeta_over_omega(d, r, res.a2.value);
                zo_rel.push((res.zeta_over_omega.value - zo) / zo);
                // each seed: within 4σ plus the first-Sonine formula's 0.1 %
                assert!(
                    (res.zeta_over_omega.value - zo).abs()
                        < 4.0 * res.zeta_over_omega.stderr + 1e-3 * zo,
                    "ζ/ω {:?} vs {zo}",
                    res.zeta_over_omega
                );
                a_sig.push((res.haff_a.value - res.theory.haff_a) / res.haff_a.stderr);
            }
            let n = seeds as f64;
            let mean = a2s.iter().sum::<f64>() / n;
            let sd = (a2s.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let rms_err = (errs.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
            // pooled: Σ(a2 − mean)² over the seeds against Σ stderr²·(n−1)/n
            scatter2 += a2s.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
            err2 += errs.iter().map(|e| e * e).sum::<f64>() * (n - 1.0) / n;
            dof += seeds as usize - 1;
            let mean_err = rms_err / n.sqrt();
            // a2 against the (a2, a3) Sonine solution, the best available
            // approximation: within 5 % + 3σ (measured: it is 1.3–4.3 % below
            // |a2| at these r), and the first-order van Noije–Ernst value is
            // rejected (it is 7–18 % off: measured a2 > 5σ from it)
            let vne = theory::a2_hcs_vne(d, r);
            let alt = theory::a2_hcs_alt(d, r);
            let (a2s3, _) = theory::a2_a3_hcs_sonine(d, r).unwrap();
            let slack = 0.05 * a2s3.abs() + 3.0 * mean_err;
            let zo_mean = zo_rel.iter().sum::<f64>() / n;
            println!(
                "HS d={d} r={r}: a2 = {mean:.5} ± {mean_err:.5} (40 seeds), scatter sd {sd:.5} vs rms stderr {rms_err:.5} (ratio {:.2}); vNE {vne:.5}, alt {alt:.5}, (a2,a3) {a2s3:.5}; ζ/ω rel dev {:.2e}; A dev (σ) {:?}",
                sd / rms_err,
                zo_mean,
                a_sig.iter().map(|x| format!("{x:+.1}")).collect::<Vec<_>>()
            );
            assert!(
                (mean - a2s3).abs() < slack,
                "a2 = {mean} ± {mean_err} vs the (a2, a3) solution {a2s3} ± {slack}"
            );
            assert!(
                (mean - vne).abs() > 5.0 * mean_err,
                "a2 = {mean} ± {mean_err} does not resolve the first-order error of vNE {vne}"
            );
            assert!(zo_mean.abs() < 1e-3, "ζ/ω deviates by {zo_mean:.2e}");
            for x in &a_sig {
                assert!(x.abs() < 4.0, "A deviates from theory by {x} σ");
            }
        }
    }
    let ratio = (scatter2 / err2).sqrt();
    println!("pooled seed scatter / rms stderr of a2: {ratio:.3} over {dof} dof");
    assert!(
        (0.85..=1.15).contains(&ratio),
        "reported a2 errors are not honest: scatter/stderr = {ratio:.3} over {dof} dof"
    );
}

/// HCS at r = 0.1, d = 3: the local slope −d ln f̃/d√z approaches the
/// theory β = dβ1/μ2 (measured μ2) at large z.
#[test]
fn hcs_tail_local_slope_approaches_theory() {
    let mut s = study(
        3,
        0.1,
        Model::HardSphere,
        HcsDrive::Scaled,
        20_000,
        4,
        400.0,
    );
    s.seed = 41;
    let res = run(&s);
    let beta = res.theory.tail_slope;
    let slopes: Vec<_> = res
        .local_slopes
        .iter()
        .filter(|l| l.slope.stderr < 0.05 * beta)
        .collect();
    for l in slopes.iter().step_by(8) {
        println!(
            "  z {:7.2}: {:.3} ± {:.3}",
            l.z, l.slope.value, l.slope.stderr
        );
    }
    let early = slopes.iter().find(|l| l.z >= 1.0).unwrap();
    let late = slopes.last().unwrap();
    println!(
        "r=0.1: β theory {beta:.3} (first order {:.3}); local slope {:.3} at z={:.1} → {:.3} ± {:.3} at z={:.1}; fit {:?}",
        res.theory.tail_slope_first_order,
        early.slope.value,
        early.z,
        late.slope.value,
        late.slope.stderr,
        late.z,
        res.tail.as_ref().map(|t| t.slope)
    );
    // the automatic window (where ln f̃ is straight in √z) gives β to 2 %
    let fit = res.tail.as_ref().expect("tail fit").slope;
    assert!(
        (fit.value - beta).abs() < 0.02 * beta,
        "fitted β {fit:?} vs {beta}"
    );
    assert!(late.z > 10.0);
    assert!((late.slope.value - beta).abs() < (early.slope.value - beta).abs());
    assert!(
        (late.slope.value - beta).abs() < 0.1 * beta + 3.0 * late.slope.stderr,
        "local slope {} at z = {} vs β = {beta}",
        late.slope.value,
        late.z
    );
}

/// A shallow direct run (`granular tail --particles 4000 --replicas 2
/// --collisions 5000 --warmup 10 --seed 2`: φ resolved to ≈ 4·10⁻⁶, z ≤ 22,
/// where the local slope still rises steeply): the asymptote is not
/// converged, and its total error holds A∞ = dβ1/μ2 within 3. The plateau
/// rule of version 0.3.0 called it "β = 4.8781 ± 0.0574 (stat) ± 0.0000
/// (sys), converged (plateau of 2 windows)", 1.6 total errors below A∞ with
/// no hint that the approach had not even turned.
#[test]
fn a_shallow_direct_tail_is_not_converged() {
    let mut s = study(
        3,
        0.5,
        Model::HardSphere,
        HcsDrive::Scaled,
        4_000,
        2,
        5000.0,
    );
    s.warmup = 10.0;
    s.seed = 2;
    let res = run(&s);
    let a = res.asymptote.as_ref().expect("an asymptote");
    let t = &res.theory;
    let exact = granular_similarity::Estimate::new(t.tail_slope, t.tail_slope_stderr);
    println!("  {}; A∞ {exact:?}", a.describe("β"));
    assert!(!a.number.converged, "{a:?}");
    assert!(
        a.number.sigmas_from_estimate(exact) < 3.0,
        "{:?} vs {exact:?}",
        a.number
    );
}

/// A white-noise run of 10⁴ particles × 4 replicas, 200 sampled
/// collisions per particle after a warm-up of 20.
fn white_noise_run(d: usize, r: f64, model: Model, seed: u64) -> HcsResult {
    let mut s = study(d, r, model, HcsDrive::white_noise(), 10_000, 4, 200.0);
    s.seed = seed;
    s.warmup = 20.0;
    run(&s)
}

/// White noise at r = 0.9, d = 3: the energy balance m ξ0² = ζT holds with
/// the measured dissipation (exact), and a2 is the (a2, a3) Sonine
/// solution's within 5 % + 3σ (see `white_noise_a2_against_the_sonine_solutions`).
#[test]
fn white_noise_energy_balance_and_a2() {
    let res = white_noise_run(3, 0.9, Model::HardSphere, 51);
    let xi = res.xi0_sq;
    let vne = theory::a2_white_noise_vne(3, 0.9);
    println!(
        "white noise r=0.9: T {:?} (theory {:.4}), ζT {:?} vs m ξ0² {xi:.5} ({:.2}σ), injection {:?}; a2 {:?} vs vNE {vne:.5}",
        res.temperature,
        res.theory.temperature,
        res.zeta_t,
        res.zeta_t.sigmas_from(xi),
        res.injection,
        res.a2
    );
    assert!(res.zeta_t.sigmas_from(xi) < 3.0);
    assert!((res.temperature.value - 1.0).abs() < 0.05);
    let (sonine, _) = theory::a2_a3_white_noise_sonine(3, 0.9).unwrap();
    assert!((res.a2.value - sonine).abs() < 0.05 * sonine.abs() + 3.0 * res.a2.stderr);
}

/// The energy balance of the white-noise steady state holds for any kernel:
/// ζT from the measured dissipation equals the injection m ξ0² within 3σ
/// for the inelastic Maxwell model too (d = 2, 3; r = 0.5), and rejects a
/// dissipation counted with the wrong loss per collision, (1 − r)/2 of
/// m g_n² instead of (1 − r²)/4 — 2/(1 + r) = 4/3 times the measured ζT.
#[test]
fn white_noise_energy_balance_any_kernel() {
    for d in [2, 3] {
        let res = white_noise_run(d, 0.5, Model::Maxwell, 53);
        let xi = res.xi0_sq;
        println!(
            "white noise, Maxwell model d = {d}: ζT {:?} vs m ξ0² {xi:.5} ({:.2}σ)",
            res.zeta_t,
            res.zeta_t.sigmas_from(xi)
        );
        assert!(res.zeta_t.sigmas_from(xi) < 3.0, "d = {d}");
        let wrong = Estimate::new(res.zeta_t.value * 2.0 / 1.5, res.zeta_t.stderr * 2.0 / 1.5);
        assert!(wrong.sigmas_from(xi) > 5.0, "d = {d}: {wrong:?}");
    }
}

/// The white-noise a2 against the (a2, a3) Sonine solution of the driven
/// state (`theory::a2_a3_white_noise_sonine`, an approximation: compared in
/// relative terms, within 5 % + 3σ) and, in d = 2 where the two differ by
/// 3–7 %, more than 4σ away from van Noije & Ernst's first-order a2 (the
/// a3-free value, which this test rejects). Measured here (seed 61,
/// 10⁴ × 8, 1000 collisions per particle):
/// d = 2, r = 0.1: 0.08186 ± 0.00021 against (a2, a3) 0.08020 (+2.1 %),
/// vNE 0.08303 (5.4σ); d = 2, r = 0.9: −0.02150 ± 0.00019 against −0.02132
/// (+0.9 %), vNE −0.01995 (8.3σ); d = 3, r = 0.1: 0.06203 ± 0.00016 against
/// 0.06154 (+0.8 %), vNE 0.06312 (7.0σ, not asserted). 8 replicas: with 4
/// the d = 2, r = 0.1 case sits ≈ 5σ from vNE, so a 1–2σ fluctuation of a
/// seed fails the 4σ rejection (seed 61 of the random stream of issue 21
/// gave 0.08205 ± 0.00033, 3.0σ); twelve seeds of the previous and of this
/// engine gave the same mean, 0.08143 and 0.08138 (± 0.0001).
#[test]
fn white_noise_a2_against_the_sonine_solutions() {
    for (d, r, reject_vne) in [(2, 0.1, true), (2, 0.9, true), (3, 0.1, false)] {
        let mut s = study(
            d,
            r,
            Model::HardSphere,
            HcsDrive::white_noise(),
            10_000,
            8,
            1000.0,
        );
        s.seed = 61;
        s.warmup = 20.0;
        let res = run(&s);
        let (sonine, a3) = theory::a2_a3_white_noise_sonine(d, r).unwrap();
        let vne = theory::a2_white_noise_vne(d, r);
        println!(
            "white noise d = {d}, r = {r}: a2 {:?} vs (a2, a3) solution {sonine:.5} ({:+.2} %), \
             vNE {vne:.5} ({:.1}σ); a3 {:?} vs {a3:.5}",
            res.a2,
            100.0 * (res.a2.value / sonine - 1.0),
            res.a2.sigmas_from(vne),
            res.a3
        );
        assert!(
            (res.a2.value - sonine).abs() < 0.05 * sonine.abs() + 3.0 * res.a2.stderr,
            "d = {d}, r = {r}"
        );
        if reject_vne {
            assert!(res.a2.sigmas_from(vne) > 4.0, "d = {d}, r = {r}");
        }
    }
}

/// The library API: documented one-call estimate; results independent of
/// the number of threads (bit-identical).
#[test]
fn estimate_api_and_thread_independence() {
    let p = Precision::Custom {
        particles: 2_000,
        replicas: 3,
        collisions: 64.0,
    };
    let a = estimate(2, 0.7, Model::HardSphere, HcsDrive::Scaled, p).unwrap();
    assert!(a.haff_a.stderr > 0.0 && a.a2.stderr > 0.0 && !a.phi.rows.is_empty());
    let mut s = study(2, 0.7, Model::HardSphere, HcsDrive::Scaled, 2_000, 3, 64.0);
    let mut one = s.clone();
    one.threads = 1;
    s.threads = 3;
    let (x, y) = (run(&one), run(&s));
    assert_eq!(x.a2, y.a2);
    assert_eq!(x.a3, y.a3);
    assert_eq!(x.haff_a, y.haff_a);
    assert_eq!(x.phi, y.phi);
    assert_eq!(x.local_slopes, y.local_slopes);
    assert_eq!(
        x.a2, a.a2,
        "estimate() = HcsStudy with the same sizes and seed"
    );
}

/// Invalid inputs are typed parameter errors naming the parameter.
#[test]
fn invalid_inputs_name_the_parameter() {
    let base = HcsStudy::new(3, 0.5, Model::HardSphere, HcsDrive::Scaled).unwrap();
    assert!(HcsStudy::new(3, 1.5, Model::HardSphere, HcsDrive::Scaled)
        .unwrap_err()
        .to_string()
        .contains("restitution"));
    assert!(HcsStudy::new(4, 0.5, Model::HardSphere, HcsDrive::Scaled)
        .unwrap_err()
        .to_string()
        .contains("dim"));
    type Edit = Box<dyn Fn(&mut HcsStudy)>;
    let cases: Vec<(&str, Edit)> = vec![
        ("particles", Box::new(|s| s.particles = 10)),
        ("replicas", Box::new(|s| s.replicas = 0)),
        ("threads", Box::new(|s| s.threads = 0)),
        ("warmup", Box::new(|s| s.warmup = -1.0)),
        ("collisions", Box::new(|s| s.collisions = f64::NAN)),
        ("snapshot-interval", Box::new(|s| s.snapshot_interval = 0.0)),
        ("blocks", Box::new(|s| s.blocks_per_replica = 1)),
        ("z-min", Box::new(|s| s.z_min = Some(-1.0))),
        (
            "z-max",
            Box::new(|s| {
                s.z_min = Some(5.0);
                s.z_max = Some(2.0)
            }),
        ),
        (
            "xi0-squared",
            Box::new(|s| {
                s.drive = HcsDrive::WhiteNoise {
                    xi0_sq: Some(-1.0),
                    kick_interval: 0.25,
                }
            }),
        ),
        (
            "kick-interval",
            Box::new(|s| {
                s.drive = HcsDrive::WhiteNoise {
                    xi0_sq: None,
                    kick_interval: 2.0,
                }
            }),
        ),
        ("temperature", Box::new(|s| s.temperature = 0.0)),
    ];
    for (name, f) in cases {
        let mut s = base.clone();
        f(&mut s);
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains(name), "{name}: {e}");
        assert!(matches!(
            s.run(),
            Err(granular_studies::StudyError::Parameter(_))
        ));
    }
}

/// Self-similarity (DSMC free cooling, d = 3, r = 0.5, from the uniform
/// cube): φ(z) of the transient window is rejected, later windows are
/// recognised as the same function; φ at r = 0.5 and at r = 0.9 are told
/// apart.
#[test]
fn self_similarity_of_free_cooling() {
    use granular_dsmc::{run_replicas, Axis, Clock, Config, Drive, Init, Kernel, Sample, Snapshot};
    use granular_kinetics::GasProperties;
    use granular_similarity::selfsim::{compare_phi, self_similarity};
    use granular_similarity::{BinSpec, ScaledDistribution};

    let edges: [f64; 6] = [0.0, 2.0, 8.0, 20.0, 35.0, 50.0];
    let dt = 0.25;
    let windows = |r: f64, seed: u64| -> Vec<granular_similarity::PhiTable> {
        let gas = GasProperties::dilute(3, 1.0, 1.0, 1.0).unwrap();
        let cfg = Config::new(
            gas,
            r,
            Kernel::HardSphere,
            Drive::Free,
            Init::Uniform { v0: 1.0 },
            10_000,
            Clock::Mean,
            seed,
        )
        .unwrap();
        let per_rep = run_replicas::<3, _, _>(&cfg, 4, 2, |_, mut sim| {
            let mut accs = Vec::new();
            for w in 0..edges.len() - 1 {
                let snaps = ((edges[w + 1] - edges[w]) / dt).round() as usize;
                let mut acc =
                    ScaledDistribution::new(3, BinSpec::default(), (snaps / 8).max(1)).unwrap();
                let points: Vec<f64> = (0..snaps).map(|k| edges[w] + k as f64 * dt).collect();
                let mut obs = |_: &Sample, s: &Snapshot<'_, 3>| {
                    for z in s.z_values() {
                        acc.add_z(z).unwrap();
                    }
                    acc.end_snapshot();
                };
                sim.run(Axis::CollisionsPerParticle, &points, &mut obs);
                accs.push(acc);
            }
            accs
        })
        .unwrap();
        let mut merged: Vec<ScaledDistribution> = Vec::new();
        for rep in per_rep {
            for (w, acc) in rep.into_iter().enumerate() {
                if merged.len() <= w {
                    merged.push(acc);
                } else {
                    merged[w].merge(acc).unwrap();
                }
            }
        }
        merged.iter().map(|a| a.phi().unwrap()).collect()
    };
    let w05 = windows(0.5, 61);
    let verdict = self_similarity(&w05, 0.01, 50).unwrap();
    for (k, t) in verdict.tests.iter().enumerate() {
        println!(
            "window [{}, {}) vs last: χ²/dof = {:.2} ({} bins), p = {:.3e}",
            edges[k],
            edges[k + 1],
            t.chi2_per_dof(),
            t.dof,
            t.p_value
        );
    }
    println!("self-similar from window {:?}", verdict.self_similar_from);
    assert!(verdict.tests[0].p_value < 1e-6, "transient not rejected");
    let from = verdict
        .self_similar_from
        .expect("self-similar at late times");
    assert!((1..=2).contains(&from), "self-similar from window {from}");
    let w09 = windows(0.9, 62);
    let t = compare_phi(w05.last().unwrap(), w09.last().unwrap(), 50).unwrap();
    println!(
        "r = 0.5 vs r = 0.9: χ²/dof = {:.1}, p = {:.3e}",
        t.chi2_per_dof(),
        t.p_value
    );
    assert!(t.p_value < 1e-6);
}
