//! The deep-tail sampler (weighted tracers split on energy levels) against
//! exact results and the direct estimator, release mode, fixed seeds.
//!
//! Run: `cargo test --release -p granular-studies --test deep -- --nocapture`.

use granular_kinetics::theory;
use granular_similarity::tail::TailForm;
use granular_studies::cooling::Model;
use granular_studies::deep::{DeepSpec, LevelChoice, PartnerChoice};
use granular_studies::hcs::{HcsDrive, HcsResult, HcsStudy};
use std::sync::OnceLock;

/// A deep study: `n` particles × `reps` replicas, `c` sampled collisions per
/// particle, `roots` tracers per replica, levels down to Φ̄ = depth/10.
#[allow(clippy::too_many_arguments)]
fn deep_study(
    d: usize,
    r: f64,
    model: Model,
    n: usize,
    reps: usize,
    c: f64,
    roots: usize,
    depth: f64,
    seed: u64,
) -> HcsStudy {
    let mut s = HcsStudy::new(d, r, model, HcsDrive::Scaled).unwrap();
    s.particles = n;
    s.replicas = reps;
    s.collisions = c;
    s.threads = 2;
    s.seed = seed;
    s.deep = Some(DeepSpec {
        tracers: roots,
        depth,
        ..DeepSpec::default()
    });
    s
}

fn run(s: &HcsStudy) -> HcsResult {
    let t0 = std::time::Instant::now();
    let r = s.run().unwrap();
    let deep = r.deep.as_ref().unwrap();
    println!(
        "  [{:.1} s] d={} r={} {:?}: depth {:?}, {} levels, z_p {:?}, population {:.0} (cap {}), overlap {:?}, stationary {} ({:?}), max replica share {:.2}",
        t0.elapsed().as_secs_f64(),
        s.gas.dim(),
        s.restitution,
        s.model,
        deep.depth,
        deep.levels.z().len(),
        deep.partner_z,
        deep.tracers.mean_population,
        deep.tracers.cap,
        deep.overlap.map(|o| (o.chi2, o.dof, o.p_value)),
        deep.stationarity.stationary,
        deep.stationarity.test.map(|t| t.p_value),
        deep.max_replica_share
    );
    r
}

/// Hard spheres, d = 3, r = 0.5 (shared by the overlap and slope tests).
fn hs3() -> &'static HcsResult {
    static R: OnceLock<HcsResult> = OnceLock::new();
    R.get_or_init(|| {
        run(&deep_study(
            3,
            0.5,
            Model::HardSphere,
            6_000,
            4,
            250.0,
            120,
            1e-14,
            9,
        ))
    })
}

/// The Maxwell model, d = 3, r = 0.5 (shared by the overlap and exponent tests).
fn imm3() -> &'static HcsResult {
    static R: OnceLock<HcsResult> = OnceLock::new();
    R.get_or_init(|| run(&imm_study(3, 0.5)))
}

fn imm_study(d: usize, r: f64) -> HcsStudy {
    let depth = if r == 0.5 { 1e-12 } else { 1e-10 };
    deep_study(d, r, Model::Maxwell, 8_000, 8, 300.0, 250, depth, 7)
}

/// Where the direct φ is resolved to 10 %, the deep φ agrees with it
/// (χ² over those bins, p ≥ 10⁻³): hard spheres d = 2, 3 at r = 0.5 and
/// 0.9, and the Maxwell model. This rejects the sampler without the
/// post-collisional split check (copies that skip the parent's candidate
/// overpopulated z ≈ 4–10 by 20–90 %) and the removal of whole tracers
/// without implicit capture (+1.5 % at z ≈ 4–13 with 200 roots, χ²/dof
/// 3.4 there).
#[test]
fn deep_phi_overlaps_direct() {
    let check = |res: &HcsResult, what: &str| {
        let deep = res.deep.as_ref().unwrap();
        let o = deep.overlap.expect("overlap bins");
        assert!(o.dof >= 20, "{what}: too few overlap bins: {o:?}");
        assert!(
            o.p_value >= 1e-3,
            "{what}: deep and direct φ disagree, {o:?}"
        );
        // the point of the exercise: decades deeper than the direct φ
        let (_, phi_min) = deep.depth.expect("deep resolved");
        let (_, direct) = res.phi.depth(0.1).expect("direct resolved");
        assert!(
            phi_min < 1e-4 * direct,
            "{what}: deep φ only to {phi_min:e} (direct {direct:e})"
        );
    };
    check(hs3(), "hard spheres d = 3, r = 0.5");
    check(imm3(), "Maxwell model d = 3, r = 0.5");
    for (d, r) in [(2, 0.5), (3, 0.9), (2, 0.9)] {
        let s = deep_study(d, r, Model::HardSphere, 6_000, 4, 250.0, 120, 1e-12, 5);
        check(&run(&s), &format!("hard spheres d = {d}, r = {r}"));
    }
}

/// The exact power law of the inelastic Maxwell model, f̃ ~ c^{−(d+a)} with
/// a = 2s0, s0 the root of λ_s = sλ1: the asymptote of the deep φ is
/// converged, within 2 % and within 3 total (stat ⊕ sys) errors of a, at
/// r = 0.5 (d = 3) and r = 0.3, 0.1 (d = 2, 3). It rejects the finite-bath
/// answer (tracers with bulk partners only settle on the root without the
/// partner term p^{2s}Γ(s+½)Γ(d/2)/(√πΓ(s+d/2)), 1.6–7.3 % higher: 9.858
/// at d = 3, r = 0.5; 5.751 at d = 2, r = 0.3) and the direct estimator's
/// window fit (9–12 % low at r = 0.5).
#[test]
fn imm_tail_exponent_exact() {
    let check = |res: &HcsResult, d: usize, r: f64| {
        let a = res.asymptote.as_ref().expect("asymptote");
        assert_eq!(a.form, TailForm::PowerLaw);
        let exact = theory::imm_tail_exponent(d, r).unwrap();
        let n = a.number;
        let rel = (n.value - exact) / exact;
        println!(
            "  IMM d={d} r={r}: a = {:.4} ± {:.4} (stat) ± {:.4} (sys), converged {}, exact {exact:.4}: {:+.2} %, {:.2} σ",
            n.value,
            n.stat_err,
            n.sys_err,
            n.converged,
            100.0 * rel,
            n.sigmas_from(exact)
        );
        assert!(n.converged, "d={d} r={r}: not converged: {a:?}");
        assert!(
            rel.abs() < 0.02,
            "d={d} r={r}: a = {} vs exact {exact}",
            n.value
        );
        assert!(n.sigmas_from(exact) < 3.0, "d={d} r={r}: {n:?} vs {exact}");
    };
    check(imm3(), 3, 0.5);
    for (d, r) in [(3, 0.3), (3, 0.1), (2, 0.3), (2, 0.1)] {
        check(&run(&imm_study(d, r)), d, r);
    }
}

/// Hard spheres, scaled HCS, d = 3: with the deep data the local slope
/// −d ln f̃/d√z flattens (the asymptote is converged) within 3 % of the
/// asymptotic theory β = dβ1/μ2 with the measured μ2 — relative, since the
/// plateau lies 1.4–1.7 % above it at r = 0.5 and 0.1 (the approach may be
/// slower than the data reach; see the closing note of issue 11). It
/// rejects the local slope where the direct data end (z ≈ 10–15: 4.66 at
/// r = 0.5, 6 % low).
#[test]
fn hard_sphere_slope_approaches_theory() {
    let check = |res: &HcsResult, r: f64| {
        let a = res.asymptote.as_ref().expect("asymptote");
        let beta = res.theory.tail_slope;
        let n = a.number;
        println!(
            "  HS d=3 r={r}: β = {:.4} ± {:.4} ± {:.4}, converged {}, theory dβ1/μ2 {beta:.4} ({:+.2} %); windows {:?}",
            n.value,
            n.stat_err,
            n.sys_err,
            n.converged,
            100.0 * (n.value / beta - 1.0),
            a.windows
                .iter()
                .map(|w| (w.fit.z_min.round(), (1e3 * w.fit.value.value).round() / 1e3))
                .collect::<Vec<_>>()
        );
        assert!(n.converged, "r={r}: not converged");
        assert!(
            (n.value / beta - 1.0).abs() < 0.03,
            "r={r}: β {n:?} vs {beta}"
        );
    };
    check(hs3(), 0.5);
    let s = deep_study(3, 0.1, Model::HardSphere, 6_000, 4, 250.0, 120, 1e-14, 9);
    check(&run(&s), 0.1);
}

/// Controls of the weights: with splitting (and the tracer partners)
/// switched off the tracers reproduce the direct φ — they are the linear
/// process in the bulk's bath — and a deliberately wrong rule, copies that
/// keep the parent's full weight (creating weight at every split), fails
/// the overlap test by orders of magnitude.
#[test]
fn splitting_controls() {
    let mut s = deep_study(3, 0.5, Model::HardSphere, 6_000, 4, 150.0, 1500, 1e-12, 3);
    if let Some(d) = s.deep.as_mut() {
        d.levels = LevelChoice::None;
        d.partner_z = PartnerChoice::Off;
    }
    let o = run(&s).deep.unwrap().overlap.unwrap();
    assert!(
        o.p_value >= 1e-3,
        "plain tracers disagree with direct: {o:?}"
    );
    let mut s = deep_study(3, 0.5, Model::HardSphere, 6_000, 4, 40.0, 100, 1e-8, 3);
    if let Some(d) = s.deep.as_mut() {
        d.undivided_copies = true;
        d.pilot = 10.0;
        d.warmup = Some(10.0);
    }
    let o = run(&s).deep.unwrap().overlap.unwrap();
    assert!(
        o.p_value < 1e-6,
        "undivided copies passed the overlap test: {o:?}"
    );
}

/// Honest errors: over 10 seeds the deep φ scatters as its batch-means
/// errors say, at three depths (bins with φ within a factor 10 of 10⁻⁶,
/// 10⁻¹⁰ and 10⁻¹⁴; per bin the seeds' sample variance against the mean
/// squared reported error, pooled over the bins): the ratio of scatter to
/// stderr is in [0.8, 1.25] at each depth. Naive
/// per-copy (Poisson) errors would give ratios of 3–10, and blocks shorter
/// than the tracers' relaxation (an early version used 19 collisions per
/// particle) ratios of ≈ 3.
#[test]
fn deep_errors_are_honest() {
    let seeds = 10;
    let runs: Vec<HcsResult> = (0..seeds)
        .map(|k| {
            let s = deep_study(
                3,
                0.5,
                Model::HardSphere,
                5_000,
                2,
                200.0,
                100,
                1e-15,
                40 + k,
            );
            run(&s)
        })
        .collect();
    let tables: Vec<_> = runs.iter().map(|r| &r.deep.as_ref().unwrap().phi).collect();
    let nbins = tables.iter().map(|t| t.rows.len()).min().unwrap();
    for depth in [1e-6, 1e-10, 1e-14] {
        // per bin: the seeds' sample variance against the mean squared
        // reported error (both unbiased for an honest error; the ratio of
        // sums, unlike Σ((x − x̄)/σ̂)², is not inflated by the noise of σ̂)
        let (mut var, mut msq, mut dof) = (0.0, 0.0, 0usize);
        for j in 0..nbins {
            let rows: Vec<_> = tables.iter().map(|t| &t.rows[j]).collect();
            let ok = rows
                .iter()
                .all(|r| r.count >= 10 && r.phi > 0.0 && r.stderr > 0.0 && r.stderr < 0.3 * r.phi);
            let phi = rows[0].phi;
            if !ok || phi < 0.1 * depth || phi > 10.0 * depth {
                continue;
            }
            let n = rows.len() as f64;
            let mean = rows.iter().map(|r| r.phi).sum::<f64>() / n;
            // relative units: the bins of a depth window differ by decades
            var += rows
                .iter()
                .map(|r| (r.phi / mean - 1.0).powi(2))
                .sum::<f64>()
                / (n - 1.0);
            msq += rows.iter().map(|r| (r.stderr / mean).powi(2)).sum::<f64>() / n;
            dof += seeds as usize - 1;
        }
        let ratio = (var / msq).sqrt();
        println!("  depth {depth:e}: scatter/stderr = {ratio:.3} over {dof} dof");
        assert!(dof >= 40, "depth {depth:e}: only {dof} dof");
        assert!(
            (0.8..=1.25).contains(&ratio),
            "depth {depth:e}: ratio {ratio}"
        );
    }
}
