//! Tests of the tracers (splitting, merging, the reservoir).

use super::reservoir::disk_coefficients;
use super::*;
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

#[test]
fn levels_validate_and_find_bands() {
    let l = Levels::geometric(vec![2.0, 5.0, 9.0], 4.0).unwrap();
    assert_eq!(l.targets(), &[1.0, 0.25, 0.0625, 0.015625]);
    assert_eq!(l.band(0.5), 0);
    assert_eq!(l.band(2.0), 1);
    assert_eq!(l.band(8.9), 2);
    assert_eq!(l.band(100.0), 3);
    assert!(Levels::new(vec![3.0, 2.0], vec![1.0, 0.5, 0.25]).is_err());
    assert!(Levels::new(vec![2.0], vec![0.5, 0.25]).is_err());
    assert!(Levels::new(vec![2.0], vec![1.0, 2.0]).is_err());
    assert!(Levels::geometric(vec![1.0], f64::NAN).is_err());
    assert!(TracerConfig::new(0, Levels::none(), 10, None).is_err());
    assert!(TracerConfig::new(10, Levels::none(), 5, None).is_err());
    assert!(TracerConfig::new(10, Levels::none(), 50, Some(-1.0)).is_err());
}

/// Splitting and merging conserve the total weight exactly (to rounding)
/// and put every tracer into its band's weight window.
#[test]
fn split_and_merge_conserve_weight() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let levels = Levels::geometric(vec![1.0, 4.0, 9.0], 3.0).unwrap();
    let cfg = TracerConfig::new(200, levels, 100_000, None).unwrap();
    let seeds: Vec<[f64; 3]> = (0..200).map(|i| [0.02 * i as f64, 0.0, 0.0]).collect();
    let mut t = Tracers::new(cfg, seeds, 1.0);
    for i in 0..t.len() {
        t.check_split(i, 1.0);
    }
    assert!((t.total_weight() - 200.0).abs() < 1e-9);
    // the tracers of band ℓ now carry weight 3^{-ℓ}
    for tr in &t.tr {
        let b = t.cfg.levels.band(norm2(&tr.v));
        assert!((tr.weight / t.cfg.levels.target[b] - 1.0).abs() < 1e-12);
    }
    // move everybody to band 0: all become light and are merged
    for tr in t.tr.iter_mut() {
        tr.v = [0.1, 0.0, 0.0];
        tr.speed = 0.1;
    }
    let before = t.len();
    t.control(1.0, &mut rng);
    assert!(t.len() < before);
    assert!((t.total_weight() - 200.0).abs() < 1e-9);
    assert!(t.tr.iter().all(|tr| tr.weight >= 0.5));
}

/// Merging is unbiased: over many random merges of a fixed population,
/// E[Σ w g(v)] equals its value before, for g(v) = v_x and v_x² (within
/// four Monte Carlo standard errors).
#[test]
fn merging_is_unbiased() {
    let levels = Levels::geometric(vec![1.0, 2.0, 3.0], 4.0).unwrap();
    let cfg = TracerConfig::new(10, levels, 1000, None).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let seeds: Vec<[f64; 3]> = (0..100)
        .map(|i| [((i * 37) % 100) as f64 * 0.02, 0.0, 0.0])
        .collect();
    let mut base = Tracers::new(cfg, seeds, 1.0);
    for (i, tr) in base.tr.iter_mut().enumerate() {
        tr.weight = 0.01 + 0.001 * (i % 7) as f64;
    }
    let moments = |t: &Tracers<3>| -> (f64, f64) {
        t.tr.iter().fold((0.0, 0.0), |(a, b), tr| {
            (a + tr.weight * tr.v[0], b + tr.weight * tr.v[0] * tr.v[0])
        })
    };
    let (a0, b0) = moments(&base);
    let n = 4000;
    let (mut sa, mut sa2, mut sb, mut sb2) = (0.0, 0.0, 0.0, 0.0);
    for _ in 0..n {
        let mut t = base.clone();
        // no renormalisation: the roots' total differs from this population's
        t.merge_light(1.0, &mut rng);
        assert!(t.len() < base.len());
        let (a, b) = moments(&t);
        sa += a;
        sa2 += a * a;
        sb += b;
        sb2 += b * b;
    }
    let nf = n as f64;
    for (s1, s2, exact) in [(sa, sa2, a0), (sb, sb2, b0)] {
        let mean = s1 / nf;
        let se = ((s2 / nf - mean * mean) / nf).sqrt();
        assert!((mean - exact).abs() < 4.0 * se, "{mean} ± {se} vs {exact}");
    }
}

/// The isotropic means of |v − u| behind the implicit capture, against
/// numerical quadrature over the angle: d = 3, |u| + |v|²/(3|u|) for
/// |u| ≥ |v|; d = 2, the series of ₂F₁(−½, −½; 1; t²) for t = |v|/|u| ≤ ½.
#[test]
fn isotropic_mean_relative_speed() {
    let quad = |f: &dyn Fn(f64) -> f64, a: f64, b: f64| -> f64 {
        let n = 20_000;
        let h = (b - a) / n as f64;
        (0..n).map(|k| f(a + (k as f64 + 0.5) * h)).sum::<f64>() * h
    };
    for &(u, v) in &[(3.0, 1.0), (5.0, 2.4), (2.0, 0.1)] {
        let d3 = 0.5
            * quad(
                &|mu: f64| (u * u + v * v - 2.0 * u * v * mu).sqrt(),
                -1.0,
                1.0,
            );
        assert!((d3 - (u + v * v / (3.0 * u))).abs() < 1e-6 * u);
        let d2 = quad(
            &|th: f64| (u * u + v * v - 2.0 * u * v * th.cos()).sqrt(),
            0.0,
            std::f64::consts::PI,
        ) / std::f64::consts::PI;
        let a = disk_coefficients();
        let t2 = (v / u) * (v / u);
        let series: f64 = a
            .iter()
            .enumerate()
            .map(|(n, c)| c * t2.powi(n as i32))
            .sum();
        assert!((d2 - u * series).abs() < 1e-6 * u, "{d2} vs {}", u * series);
    }
    // the reservoir's far sum is the same series over its members
    let res = Reservoir::new(vec![(3.0, 0.5), (5.0, 0.25), (1.5, 0.25)], 1.0, true);
    let x = 1.2;
    let direct: f64 = [(3.0, 0.5), (5.0, 0.25)]
        .iter()
        .map(|&(c, w): &(f64, f64)| {
            let t2 = (x / c) * (x / c);
            w * c
                * disk_coefficients()
                    .iter()
                    .enumerate()
                    .map(|(n, a)| a * t2.powi(n as i32))
                    .sum::<f64>()
        })
        .sum();
    assert!((res.disk_mean_far(x, NO_HINT).0 - direct).abs() < 1e-12);
}

/// The reservoir's index grid, the walk from a hint and the capture table
/// find exactly what a binary search finds.
#[test]
fn reservoir_grid_matches_binary_search() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let members: Vec<(f64, f64)> = (0..500)
        .map(|_| (2.0 + 10.0 * rng.random::<f64>().powi(3), 1.0))
        .collect();
    let res = Reservoir::new(members, 500.0, true);
    let mut hint = NO_HINT;
    for k in 0..20_000 {
        let x = 14.0 * k as f64 / 20_000.0;
        let exact = res.members.partition_point(|m| m.0 <= x);
        assert_eq!(res.first_above(x), exact, "x = {x}");
        assert_eq!(res.first_above_from(x, hint), exact, "x = {x}");
        // hints from a neighbour below, above, far away and out of range
        for h in [exact.saturating_sub(3), exact + 2, 0, 500, 10_000] {
            assert_eq!(
                res.first_above_from(x, h as u32),
                exact,
                "x = {x}, hint {h}"
            );
        }
        hint = exact as u32;
    }
    // the capture table holds the sums above each edge, as a binary search
    // finds them; a reservoir without the disk parts has the same table
    let d3 = Reservoir::new(res.members.clone(), 500.0, false);
    for (e, f) in res.cap.iter().zip(&d3.cap) {
        let i = res.members.partition_point(|m| m.0 <= e.c);
        assert_eq!(e.above, res.entries[i].above, "edge {}", e.c);
        assert_eq!((e.c, e.above), (f.c, f.above));
    }
    assert_eq!(res.cap.len(), d3.cap.len());
    assert!(d3.grid.is_empty() && d3.above_disk.is_empty());
}
