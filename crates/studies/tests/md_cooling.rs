//! The decisive checks of the MD cooling study (issue 23), in release
//! builds well under a minute each on two cores: in a box below the shear
//! mode's critical length, dilute and nearly elastic, the MD's Haff
//! constant is Enskog's with the measured a2 (within 1 % and its total
//! error); in a box of 3 L_c the deficit is real (many total errors), sits
//! in the loss per collision, and is the energy of the measured flow modes,
//! seen independently in the pre-collision correlation of the colliding
//! pairs. Fixed seeds; tolerances from the measured errors.

use granular_studies::md_cooling::{analyse, run_case, CaseResult, CoolingCase, Protocol, Start};

fn protocol(budget: f64) -> Protocol {
    Protocol {
        elastic_collisions: 6.0,
        cooling_collisions: 12.0,
        window: (2.0, 12.0),
        window_late_start: 4.0,
        particle_budget: budget,
        seed: 23,
        ..Protocol::default()
    }
}

fn run_with(d: usize, eta: f64, r: f64, x: f64, p: &Protocol) -> CaseResult {
    let case = CoolingCase::new(d, eta, r, x, Start::Equilibrated).unwrap();
    analyse(&run_case(&case, p, &|_, _| {}).unwrap()).unwrap()
}

fn run(d: usize, eta: f64, r: f64, x: f64, budget: f64) -> CaseResult {
    run_with(d, eta, r, x, &protocol(budget))
}

/// η = 0.05, r = 0.99, L = L_c/2 (N ≈ 2100): A/A_E(measured a2) within 1 %
/// and 3 total errors of 1, both factors within 3 total errors of 1 (χ of
/// Henderson; molecular chaos). Rejects the Boltzmann rate χ = 1 (A/A_E
/// would be χ = 1.083: many total errors off) and an a2 of the wrong sign
/// in the loss factor is below the resolution here (|a2| ≈ 0.003), so the
/// case checks χ and the start, not a2. The relaxation criterion must hold.
#[test]
fn small_box_dilute_nearly_elastic_is_enskog() {
    let c = run(2, 0.05, 0.99, 0.5, 1.5e5);
    let k = &c.cooling;
    assert!(c.box_over_lc < 0.6, "L/L_c = {}", c.box_over_lc);
    assert!(c.relaxation.as_ref().unwrap().relaxed);
    let dev = k.ratio.value - 1.0;
    assert!(dev.abs() < 0.01, "A/A_E = {:?}", k.ratio);
    assert!(dev.abs() < 3.0 * k.ratio.total(), "A/A_E = {:?}", k.ratio);
    assert!(k.frequency.pull(1.0).abs() < 3.0, "F_ω = {:?}", k.frequency);
    assert!(k.loss.pull(1.0).abs() < 3.0, "F_loss = {:?}", k.loss);
    // the Boltzmann rate (χ = 1) is rejected
    let chi = c.theory.chi;
    assert!(chi > 1.08);
    assert!((k.ratio.value * chi - 1.0).abs() > 10.0 * k.ratio.total());
}

/// η = 0.05, r = 0.9, L = L_c/2 (N = 228): A/A_E within 1 %; the lowest
/// shell's shear energy is enhanced above equipartition (K⊥ > 1 by many
/// errors — the hydrodynamic fluctuations of the cooling state even below
/// L_c), and with its energy f the residual A/(A_E(1 − f)^{3/2}) is 1
/// within 3 total errors. Rejects the van Noije–Ernst a2 taken as the
/// measured one when they differ (they agree to 10 % here: a weak check)
/// and, decisively, K⊥ = 1 (molecular chaos of the positions and velocities).
#[test]
fn small_box_moderate_r_is_enskog_with_its_flow() {
    let c = run(2, 0.05, 0.9, 0.5, 2e5);
    let k = &c.cooling;
    assert!((k.ratio.value - 1.0).abs() < 0.01, "A/A_E = {:?}", k.ratio);
    assert!(
        k.residual.pull(1.0).abs() < 3.0,
        "residual {:?}",
        k.residual
    );
    assert!(
        k.lowest_transverse.pull(1.0) > 5.0,
        "K⊥ = {:?}",
        k.lowest_transverse
    );
    assert!(k.a2.value < 0.0 && (k.a2.value - c.theory.a2_vne).abs() < 0.2 * c.theory.a2_vne.abs());
}

/// η = 0.1, r = 0.8 at L = 3 L_c (N ≈ 1900) against the same gas at L ≈
/// 0.7 L_c (N = 100): the deficit 1 − A/A_E at 3 L_c is many total errors
/// (a fitting artefact would vanish: A here is a ratio of exact sums, no
/// fit) and larger than the small box's by more than 3 combined errors;
/// it sits in the loss per collision (F_loss < 1 by > 5 total errors, while
/// F_ω is within 2 %); the colliding pairs are positively correlated
/// (⟨v1·v2⟩_coll above its chaotic value by > 3 total errors) by the
/// amount the measured flow energy predicts (within 3 total errors), and
/// the flow's (1 − f)^{3/2} leaves a residual within 1 % of 1. Rejects
/// molecular chaos (A/A_E = 1, ⟨v1·v2⟩_coll = chaotic) in the large box.
#[test]
fn large_box_deficit_is_the_flow_modes() {
    // a contact shell of 0.1σ (twice the pairs of the default; its bias
    // against the exact collision counters is in the systematic error)
    let wide = Protocol {
        contact_width: 0.1,
        ..protocol(2.5e5)
    };
    let big = run_with(2, 0.1, 0.8, 3.0, &wide);
    let small = run(2, 0.1, 0.8, 0.5, 1e5);
    let (b, s) = (&big.cooling, &small.cooling);
    assert!(big.box_over_lc > 2.9 && small.box_over_lc < 1.0);
    let deficit = 1.0 - b.ratio.value;
    assert!(deficit > 5.0 * b.ratio.total(), "A/A_E = {:?}", b.ratio);
    let gap = s.ratio.value - b.ratio.value;
    assert!(
        gap > 3.0 * b.ratio.total().hypot(s.ratio.total()),
        "small {:?} big {:?}",
        s.ratio,
        b.ratio
    );
    assert!(b.loss.pull(1.0) < -5.0, "F_loss = {:?}", b.loss);
    assert!(
        (b.frequency.value - 1.0).abs() < 0.02,
        "F_ω = {:?}",
        b.frequency
    );
    let excess = b.pair_dot.value - b.pair_dot_chaos;
    assert!(
        excess > 3.0 * b.pair_dot.total(),
        "⟨v1·v2⟩ {:?}",
        b.pair_dot
    );
    assert!(
        (b.pair_dot.value - b.pair_dot_flow).abs() < 3.0 * b.pair_dot.total(),
        "⟨v1·v2⟩ {:?} vs flow {}",
        b.pair_dot,
        b.pair_dot_flow
    );
    assert!(b.flow.pull(0.0) > 5.0, "f = {:?}", b.flow);
    assert!(
        (b.residual.value - 1.0).abs() < 0.01,
        "residual {:?}",
        b.residual
    );
}

/// The deficit grows with inelasticity and with density, in boxes of
/// L_c/2 (N clamped to ≥ 100, so the dense or inelastic boxes reach
/// 0.6–0.7 L_c): at η = 0.05, 1 − A/A_E at r = 0.6 exceeds that at r = 0.9
/// by more than 3 combined total errors; at r = 0.8, that at η = 0.1
/// exceeds that at η = 0.01. Rejects a deficit independent of r and η (a
/// χ or fitting artefact would not follow the inelasticity), and its sign:
/// the inelastic and the dense deficits are both > 0 by 3 total errors.
#[test]
fn deficit_grows_with_inelasticity_and_density() {
    let deficit = |c: &CaseResult| (1.0 - c.cooling.ratio.value, c.cooling.ratio.total());
    let grows = |lo: &CaseResult, hi: &CaseResult| {
        let ((a, ea), (b, eb)) = (deficit(lo), deficit(hi));
        assert!(b > 3.0 * eb, "{}: deficit {b} ± {eb}", hi.name);
        assert!(
            b - a > 3.0 * ea.hypot(eb),
            "{} {a} ± {ea} vs {} {b} ± {eb}",
            lo.name,
            hi.name
        );
    };
    grows(&run(2, 0.05, 0.9, 0.5, 3e5), &run(2, 0.05, 0.6, 0.5, 3e5));
    grows(&run(2, 0.01, 0.8, 0.5, 2e5), &run(2, 0.1, 0.8, 0.5, 3e5));
}
