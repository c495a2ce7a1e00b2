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
/// (χ² over windows of 8 of those bins with jackknife errors, p ≥ 10⁻³): hard spheres d = 2, 3 at r = 0.5 and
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
        // windows of 8 bins (≥ 32 bins)
        assert!(o.dof >= 4, "{what}: too few overlap windows: {o:?}");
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
    // d = 2 with 600 roots: there partners up to twice as fast as the
    // tracer still remove it at random (no closed-form capture), which
    // biases the normalised φ at order 1/M — measured +1.8 % at z = 2–8 with
    // 120 roots (rejected by this test, p = 2·10⁻⁴), +0.4 % with 600, ≈ 0.2 %
    // at the default 1000
    for (d, r, roots) in [(2, 0.5, 600), (3, 0.9, 600), (2, 0.9, 600)] {
        let s = deep_study(d, r, Model::HardSphere, 6_000, 4, 250.0, roots, 1e-12, 5);
        check(&run(&s), &format!("hard spheres d = {d}, r = {r}"));
    }
}

/// The exact power law of the inelastic Maxwell model, f̃ ~ c^{−(d+a)} with
/// a = 2s0, s0 the root of λ_s = sλ1, at r = 0.5 (d = 3) and r = 0.3, 0.1
/// (d = 2, 3): every asymptote holds a within 3 total (stat ⊕ sys) errors;
/// the converged ones also within 2 %, and at least one of the five
/// converges (the flag must be able to say yes; at these test sizes a noisy
/// deepest window or the next order may make it say no — with the
/// population cap at 16 one of the five converged, all five within 0.8 σ
/// of the exact a; with the cap at 4 three "converged", but capped runs
/// can sit 3–5 errors high, see the guide's reference/tail.md). It rejects the
/// finite-bath answer (tracers with bulk partners only settle on the root
/// without the partner term p^{2s}Γ(s+½)Γ(d/2)/(√πΓ(s+d/2)), 1.6–7.3 %
/// higher: 9.858 at d = 3, r = 0.5; 5.751 at d = 2, r = 0.3) and the direct
/// estimator's window fit (9–12 % low at r = 0.5).
#[test]
fn imm_tail_exponent_exact() {
    let check = |res: &HcsResult, d: usize, r: f64| -> bool {
        let a = res.asymptote.as_ref().expect("asymptote");
        assert_eq!(a.form, TailForm::PowerLaw);
        let exact = theory::imm_tail_exponent(d, r).unwrap();
        let n = a.number;
        let rel = (n.value - exact) / exact;
        println!(
            "  IMM d={d} r={r}: {}; exact {exact:.4}: {:+.2} %, {:.2} σ",
            a.describe("a"),
            100.0 * rel,
            n.sigmas_from(exact)
        );
        assert!(n.sigmas_from(exact) < 3.0, "d={d} r={r}: {n:?} vs {exact}");
        if n.converged {
            assert!(
                rel.abs() < 0.02,
                "d={d} r={r}: converged a = {} vs exact {exact}",
                n.value
            );
        }
        n.converged
    };
    let mut converged = usize::from(check(imm3(), 3, 0.5));
    for (d, r) in [(3, 0.3), (3, 0.1), (2, 0.3), (2, 0.1)] {
        converged += usize::from(check(&run(&imm_study(d, r)), d, r));
    }
    assert!(converged >= 1, "none of 5 converged");
}

/// Hard spheres, scaled HCS, d = 3: the asymptote β∞ is either not
/// converged, or holds A∞ = dβ1/μ2 (exact given the measured μ2, μ2's error
/// included) within 3 total errors — and whatever it says, its total error
/// holds A∞ within 3: never a precise wrong number. This rejects the plateau
/// rule of version 0.3.0, which called the window slopes of such runs
/// converged 1.4–1.7 % above A∞ with sys_err = 0 (21 total errors away at
/// the default size), and the local slope where the direct data end (z ≈
/// 10–15: 4.66 at r = 0.5, 6 % low).
#[test]
fn hard_sphere_asymptote_is_honest() {
    let check = |res: &HcsResult, r: f64| {
        let a = res.asymptote.as_ref().expect("asymptote");
        let t = &res.theory;
        let exact = granular_similarity::Estimate::new(t.tail_slope, t.tail_slope_stderr);
        let n = a.number;
        let sig = n.sigmas_from_estimate(exact);
        println!(
            "  HS d=3 r={r}: {}; A∞ = {:.4} ± {:.4}: {sig:.2} σ",
            a.describe("β"),
            exact.value,
            exact.stderr
        );
        assert!(sig < 3.0, "r={r}: {n:?} vs A∞ {exact:?}");
        assert!(
            !(n.converged && n.sys_err == 0.0),
            "r={r}: converged with sys_err 0"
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
    // the local slope of a window (what the asymptote is made of): its
    // delete-one-block jackknife error is honest over the seeds, while the
    // least-squares error from the per-bin errors — the bins of one window
    // are correlated through the tracer families — overstates the scatter
    // (measured ratio ≈ 0.5–0.7, rejected by the lower bound)
    let opts = granular_similarity::tail::AsymptoteOptions {
        max_rel: 0.3,
        ..Default::default()
    };
    for (z0, z1) in [(30.0, 45.0), (60.0, 80.0)] {
        let fits: Vec<(f64, f64, f64)> = runs
            .iter()
            .map(|r| {
                let d = r.deep.as_ref().unwrap();
                let jk = granular_similarity::tail::window_over(
                    &d.phi,
                    Some(&d.jackknife),
                    TailForm::Exponential,
                    z0,
                    z1,
                    &opts,
                )
                .unwrap();
                let plain = granular_similarity::tail::window_over(
                    &d.phi,
                    None,
                    TailForm::Exponential,
                    z0,
                    z1,
                    &opts,
                )
                .unwrap();
                (
                    jk.fit.value.value,
                    jk.fit.value.stderr,
                    plain.fit.value.stderr,
                )
            })
            .collect();
        let n = fits.len() as f64;
        let mean = fits.iter().map(|f| f.0).sum::<f64>() / n;
        let var = fits.iter().map(|f| (f.0 - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let rms = |k: usize| {
            (fits
                .iter()
                .map(|f| if k == 1 { f.1 * f.1 } else { f.2 * f.2 })
                .sum::<f64>()
                / n)
                .sqrt()
        };
        let (jk, plain) = (var.sqrt() / rms(1), var.sqrt() / rms(2));
        println!(
            "  window z {z0}–{z1}: slope {mean:.4}, scatter {:.4}; scatter/jackknife = {jk:.3}, scatter/least-squares = {plain:.3}",
            var.sqrt()
        );
        // 10 seeds: the ratio of standard deviations has a relative
        // error ≈ 1/√(2·9) ≈ 0.24
        assert!(
            (0.65..=1.5).contains(&jk),
            "window {z0}–{z1}: jackknife ratio {jk}"
        );
    }
}
