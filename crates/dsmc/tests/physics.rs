//! Physics checks of the DSMC engine against exact results and kinetic theory.
//! Fixed seeds; tolerances from the measured standard errors. Run in release mode.

use granular_dsmc::{
    run_replicas, Axis, Clock, Config, Drive, Init, Kernel, Sample, Simulation, Snapshot, Trace,
};
use granular_kinetics::{theory, GasProperties};
use statrs::distribution::Gamma;
use statrs::stats_tests::ks_test::{ks_onesample, KSOneSampleAlternativeMethod};
use statrs::stats_tests::NaNPolicy;

fn mean_err(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

fn cfg(d: usize, r: f64, kernel: Kernel, drive: Drive, init: Init, n: usize, seed: u64) -> Config {
    let gas = GasProperties::dilute(d, 1.0, 1.0, 1.0).unwrap();
    Config::new(gas, r, kernel, drive, init, n, Clock::Mean, seed).unwrap()
}

/// Elastic r = 1 from the uniform cube relaxes to the Maxwellian: a2 → 0
/// within 3σ (σ from independent replicas) and a KS test of z = E/T against
/// the exact Gamma(d/2, 1) law of a Maxwellian passes.
fn elastic_relaxation<const D: usize>() {
    let c = cfg(
        D,
        1.0,
        Kernel::HardSphere,
        Drive::Free,
        Init::Uniform { v0: 1.0 },
        20_000,
        11,
    );
    // uniform-cube start has a2 = d/(d+2)·⟨v⁴⟩/⟨v²⟩² − 1 = −0.4·… ≠ 0
    let points: Vec<f64> = (0..=10).map(|k| 10.0 + 2.0 * k as f64).collect();
    let out = run_replicas::<D, _, _>(&c, 8, 2, |_, mut sim: Simulation<D>| {
        let mut a2s = Vec::new();
        let mut zs = Vec::new();
        let mut first = Trace::default();
        sim.run(Axis::CollisionsPerParticle, &[0.0], &mut first);
        let mut obs = |s: &Sample, snap: &Snapshot<'_, D>| {
            a2s.push(s.a2);
            if zs.is_empty() {
                zs = snap.z_values().collect::<Vec<f64>>();
            }
        };
        sim.run(Axis::CollisionsPerParticle, &points, &mut obs);
        (first.samples[0].a2, mean_err(&a2s).0, zs)
    })
    .unwrap();
    let initial_a2: Vec<f64> = out.iter().map(|o| o.0).collect();
    assert!(
        mean_err(&initial_a2).0 < -0.2,
        "the uniform start is far from Maxwellian"
    );
    let per_replica: Vec<f64> = out.iter().map(|o| o.1).collect();
    let (a2, err) = mean_err(&per_replica);
    assert!(a2.abs() < 3.0 * err, "d = {D}: a2 = {a2} ± {err}");
    let gamma = Gamma::new(D as f64 / 2.0, 1.0).unwrap();
    for o in &out {
        let (stat, p) = ks_onesample(
            o.2.clone(),
            &gamma,
            KSOneSampleAlternativeMethod::TwoSidedAsymptotic,
            NaNPolicy::Error,
        )
        .unwrap();
        assert!(p > 1e-3, "d = {D}: KS statistic {stat}, p = {p}");
    }
}

#[test]
fn elastic_relaxes_to_maxwellian_2d() {
    elastic_relaxation::<2>();
}

#[test]
fn elastic_relaxes_to_maxwellian_3d() {
    elastic_relaxation::<3>();
}

/// Scaled HCS, hard spheres: −d ln T/dτ = ζ/ω, compared with
/// (1−r²)(1+3a2/16)/(d(1−a2/16)) at the measured a2; A = −d ln T/ds with
/// ζ/√T of docs/CONVENTIONS.md. Tolerance: 3σ (replica scatter, a2 error
/// propagated) plus 0.1 % for the first-Sonine truncation of the formula.
fn scaled_hcs<const D: usize>(r: f64) {
    let c = cfg(
        D,
        r,
        Kernel::HardSphere,
        Drive::Scaled,
        Init::Maxwell { temperature: 1.0 },
        20_000,
        5,
    );
    let points: Vec<f64> = (0..=40).map(|k| 10.0 + k as f64).collect();
    let out = run_replicas::<D, _, _>(&c, 8, 2, |_, mut sim: Simulation<D>| {
        let mut tr = Trace::default();
        sim.run(Axis::CollisionsPerParticle, &points, &mut tr);
        let s = &tr.samples;
        let (a, b) = (&s[0], &s[s.len() - 1]);
        let zo = -(b.ln_temperature - a.ln_temperature)
            / (b.collisions_per_particle - a.collisions_per_particle);
        let haff = -(b.ln_temperature - a.ln_temperature) / (b.reduced_time - a.reduced_time);
        let a2 = s.iter().map(|x| x.a2).sum::<f64>() / s.len() as f64;
        // the held temperature stays the initial one
        assert!(s.iter().all(|x| x.temperature == a.temperature));
        (zo, haff, a2)
    })
    .unwrap();
    let (zo, zo_err) = mean_err(&out.iter().map(|o| o.0).collect::<Vec<_>>());
    let (haff, haff_err) = mean_err(&out.iter().map(|o| o.1).collect::<Vec<_>>());
    let (a2, a2_err) = mean_err(&out.iter().map(|o| o.2).collect::<Vec<_>>());
    let zo_th = theory::zeta_over_omega(D, r, a2);
    let dzo = zo_th * 0.25 * a2_err; // ∂(ζ/ω)/∂a2 ≈ (ζ/ω)/4
    let tol = 3.0 * (zo_err * zo_err + dzo * dzo).sqrt() + 1e-3 * zo_th;
    assert!(
        (zo - zo_th).abs() < tol,
        "d = {D}, r = {r}: ζ/ω = {zo} ± {zo_err}, theory {zo_th} (a2 = {a2} ± {a2_err})"
    );
    let gas = GasProperties::dilute(D, 1.0, 1.0, 1.0).unwrap();
    let a_th = theory::haff_a(&gas, r, a2);
    let da = a_th * (3.0 / 16.0) * a2_err;
    let tol = 3.0 * (haff_err * haff_err + da * da).sqrt() + 1e-3 * a_th;
    assert!(
        (haff - a_th).abs() < tol,
        "d = {D}, r = {r}: A = {haff} ± {haff_err}, theory {a_th}"
    );
    // a2 against the (a2, a3) Sonine solution: within 12 % + 3σ (it is 0.1–10 %
    // from the measured a2 here: d = 2, r = 0.5 the worst, 0.0655 against
    // 0.0724); this rejects van Noije–Ernst at d = 2, r = 0.5 (0.0829), and
    // the value of a biased batch scheme at d = 3, r = 0.5 (0.041) is
    // rejected explicitly. (Resolving vNE at r = 0.9 needs more samples:
    // studies/tests/hcs.rs does it with 40 seeds.)
    let (a2s3, _) = theory::a2_a3_hcs_sonine(D, r).unwrap();
    assert!(
        (a2 - a2s3).abs() < 0.12 * a2s3.abs() + 3.0 * a2_err,
        "d = {D}, r = {r}: a2 = {a2} ± {a2_err}, (a2, a3) solution {a2s3}"
    );
    if D == 3 && r == 0.5 {
        assert!((a2 - 0.041).abs() > 5.0 * a2_err, "a2 = {a2} ± {a2_err}");
    }
    if D == 2 && r == 0.5 {
        let vne = theory::a2_hcs_vne(D, r);
        assert!((vne - a2s3).abs() > 0.12 * a2s3.abs() + 3.0 * a2_err);
    }
}

#[test]
fn scaled_hcs_per_collision_decay_3d() {
    scaled_hcs::<3>(0.9);
    scaled_hcs::<3>(0.5);
}

#[test]
fn scaled_hcs_per_collision_decay_2d() {
    scaled_hcs::<2>(0.9);
    scaled_hcs::<2>(0.5);
}

/// Inelastic Maxwell model: T(t) = T0 exp(−(1−r²)ωt/(2d)) exactly, and the
/// scaling-state a2 = 6(1−r)²/[4d − 7 + 3r(2 − r)] exactly.
fn maxwell_model<const D: usize>(r: f64) {
    let omega = 1.3;
    // cooling: ln T(t)/T0 after t = 3 mean free times per replica; exact mean
    let c = cfg(
        D,
        r,
        Kernel::Maxwell { frequency: omega },
        Drive::Free,
        Init::Maxwell { temperature: 2.0 },
        20_000,
        3,
    );
    let t_end = 30.0 / omega;
    let out = run_replicas::<D, _, _>(&c, 8, 2, |_, mut sim: Simulation<D>| {
        let mut tr = Trace::default();
        sim.run(Axis::Time, &[0.0, t_end], &mut tr);
        (tr.samples[1].temperature / tr.samples[0].temperature).ln() / t_end
    })
    .unwrap();
    let (rate, err) = mean_err(&out);
    let exact = -(1.0 - r * r) * omega / (2.0 * D as f64);
    assert!(
        (rate - exact).abs() < 3.0 * err,
        "d = {D}, r = {r}: rate {rate} ± {err}, exact {exact}"
    );
    assert!(err < 0.01 * exact.abs());
    // scaling state: a2 averaged over snapshots after a warm-up
    let c = cfg(
        D,
        r,
        Kernel::Maxwell { frequency: omega },
        Drive::Scaled,
        Init::Maxwell { temperature: 1.0 },
        20_000,
        4,
    );
    let points: Vec<f64> = (0..=60).map(|k| 20.0 + k as f64).collect();
    let out = run_replicas::<D, _, _>(&c, 8, 2, |_, mut sim: Simulation<D>| {
        let mut tr = Trace::default();
        sim.run(Axis::CollisionsPerParticle, &points, &mut tr);
        tr.samples.iter().map(|s| s.a2).sum::<f64>() / tr.samples.len() as f64
    })
    .unwrap();
    let (a2, err) = mean_err(&out);
    let exact = theory::imm_a2(D, r);
    assert!(
        (a2 - exact).abs() < 3.0 * err,
        "d = {D}, r = {r}: IMM a2 {a2} ± {err}, exact {exact}"
    );
}

#[test]
fn maxwell_model_exact_2d() {
    maxwell_model::<2>(0.8);
}

#[test]
fn maxwell_model_exact_3d() {
    maxwell_model::<3>(0.8);
}

/// White-noise thermostat, d = 3, r = 0.9: energy balance in the steady state
/// (dissipation rate = (d/2) m ξ0², i.e. m ξ0² = ζT) and a2 near the
/// (a2, a3) Sonine solution of the driven state.
#[test]
fn white_noise_steady_state() {
    const D: usize = 3;
    let r = 0.9;
    let xi0_sq = 0.5;
    let c = cfg(
        D,
        r,
        Kernel::HardSphere,
        Drive::WhiteNoise {
            xi0_sq,
            kick_interval: 0.02,
        },
        Init::Maxwell { temperature: 1.0 },
        10_000,
        8,
    );
    let gas = GasProperties::dilute(D, 1.0, 1.0, 1.0).unwrap();
    let t_th = theory::white_noise_temperature(&gas, r, xi0_sq, theory::a2_white_noise_vne(D, r));
    let tau = 1.0 / theory::omega0(&gas, t_th);
    let points: Vec<f64> = (0..=40)
        .map(|k| 40.0 * tau + 2.0 * k as f64 * tau)
        .collect();
    // 32 replicas: the last check needs a2's error below ≈ 4·10⁻⁴ to tell
    // the driven state from the HCS; a replica's a2 (41 samples over 80 τ)
    // scatters by ≈ 1.2–1.7·10⁻³, so 8 replicas passed or failed by the luck
    // of the seed
    let out = run_replicas::<D, _, _>(&c, 32, 2, |_, mut sim: Simulation<D>| {
        let mut tr = Trace::default();
        sim.run(Axis::Time, &points, &mut tr);
        let s = &tr.samples;
        let (a, b) = (&s[0], &s[s.len() - 1]);
        let diss = (b.energy_dissipated - a.energy_dissipated) / (b.time - a.time);
        let temp = s.iter().map(|x| x.temperature).sum::<f64>() / s.len() as f64;
        let a2 = s.iter().map(|x| x.a2).sum::<f64>() / s.len() as f64;
        (diss, temp, a2)
    })
    .unwrap();
    let (diss, diss_err) = mean_err(&out.iter().map(|o| o.0).collect::<Vec<_>>());
    let (temp, temp_err) = mean_err(&out.iter().map(|o| o.1).collect::<Vec<_>>());
    let (a2, a2_err) = mean_err(&out.iter().map(|o| o.2).collect::<Vec<_>>());
    let injected = 0.5 * D as f64 * xi0_sq; // (d/2) m ξ0² per particle per unit time
    assert!(
        (diss - injected).abs() < 3.0 * diss_err + 1e-3 * injected,
        "dissipation {diss} ± {diss_err} vs injection {injected}"
    );
    // ζT = m ξ0² with ζ from the measured steady state
    let t_pred = theory::white_noise_temperature(&gas, r, xi0_sq, a2);
    assert!(
        (temp - t_pred).abs() < 3.0 * temp_err + 0.01 * t_pred,
        "T = {temp} ± {temp_err}, m ξ0² = ζT predicts {t_pred}"
    );
    // the (a2, a3) Sonine solution of the driven state (approximate: 5 %);
    // rejects the HCS a2 of the same r (a drive that does not act on the
    // shape, −0.0157) and the Maxwellian a2 = 0
    let (sonine, _) = theory::a2_a3_white_noise_sonine(D, r).unwrap();
    let hcs = theory::a2_a3_hcs_sonine(D, r).unwrap().0;
    let band = 3.0 * a2_err + 0.05 * sonine.abs();
    assert!(
        (a2 - sonine).abs() < band && (hcs - sonine).abs() > band + 3.0 * a2_err,
        "a2 = {a2} ± {a2_err}, (a2, a3) solution {sonine}, HCS {hcs}"
    );
}

/// Same seed → same bits, whatever the number of threads.
#[test]
fn replicas_independent_of_thread_count() {
    let c = cfg(
        3,
        0.7,
        Kernel::HardSphere,
        Drive::Free,
        Init::Uniform { v0: 1.0 },
        2_000,
        99,
    );
    let job = |_, mut sim: Simulation<3>| {
        let mut tr = Trace::default();
        sim.run(Axis::CollisionsPerParticle, &[0.0, 1.0, 5.0], &mut tr);
        tr
    };
    let a = run_replicas::<3, _, _>(&c, 4, 1, job).unwrap();
    let b = run_replicas::<3, _, _>(&c, 4, 2, job).unwrap();
    assert_eq!(a, b);
    assert_ne!(a[0], a[1], "replicas must use different streams");
}

/// A long scaled-HCS run (T of the unscaled gas falls by e⁻⁵⁰⁰): the
/// residual mean flow from rounding must not grow relative to the thermal
/// speeds (it is removed at every power-of-two rescaling), so the acceptance
/// stays at its Maxwellian-like value and the cooling rate stays right.
#[test]
fn long_scaled_run_stays_healthy() {
    let c = cfg(
        3,
        0.5,
        Kernel::HardSphere,
        Drive::Scaled,
        Init::Maxwell { temperature: 1.0 },
        1_000,
        21,
    );
    let mut sim = Simulation::<3>::new(&c, 0).unwrap();
    let mut tr = Trace::default();
    sim.run(Axis::CollisionsPerParticle, &[2900.0, 3000.0], &mut tr);
    let (a, b) = (&tr.samples[0], &tr.samples[1]);
    assert!(b.ln_temperature < -500.0, "ln T = {}", b.ln_temperature);
    let acc = (b.collisions - a.collisions) as f64 / (b.candidates - a.candidates) as f64;
    assert!(acc > 0.1, "acceptance collapsed to {acc}");
    let zo = -(b.ln_temperature - a.ln_temperature)
        / (b.collisions_per_particle - a.collisions_per_particle);
    let th = theory::zeta_over_omega(3, 0.5, b.a2);
    assert!((zo / th - 1.0).abs() < 0.05, "ζ/ω = {zo}, theory {th}");
}
