//! Manual probes of the scaled-HCS study (not part of the test suite):
//!
//! ```text
//! cargo run --release -p granular-studies --example hcs_probe -- probe [KEY=VALUE ...]
//! cargo run --release -p granular-studies --example hcs_probe -- imm-numbers
//! cargo run --release -p granular-studies --example hcs_probe -- sonine-numbers
//! cargo run --release -p granular-studies --example hcs_probe -- histogram-throughput
//! ```
//!
//! `probe` runs one [`HcsStudy`] and prints every estimate; its keys (with
//! defaults) are D=3 R=0.5 MAXWELL=0 WN=0 N=20000 REPS=2 THREADS=2 C=200
//! W=50 DT=1 SEED=1 (MAXWELL=1: Maxwell model, WN=1: white-noise drive).
//! `histogram-throughput` times the φ histogram alone (values of z per
//! second on one thread), the figure quoted in the guide's reference/tail.md.
use granular_studies::cooling::Model;
use granular_studies::hcs::{HcsDrive, HcsStudy};
use std::time::Instant;

/// The value of `KEY=VALUE` among the command-line arguments, else `default`.
fn arg(name: &str, default: f64) -> f64 {
    std::env::args()
        .skip(2)
        .filter_map(|a| {
            let (k, v) = a.split_once('=')?;
            (k == name).then(|| v.parse().ok()).flatten()
        })
        .next_back()
        .unwrap_or(default)
}

fn main() {
    match std::env::args().nth(1).as_deref() {
        Some("probe") => probe(),
        Some("imm-numbers") => imm_numbers(),
        Some("sonine-numbers") => sonine_numbers(),
        Some("histogram-throughput") => histogram_throughput(),
        _ => {
            eprintln!(
                "usage: hcs_probe probe [KEY=VALUE ...] | imm-numbers | sonine-numbers | histogram-throughput"
            );
            std::process::exit(2);
        }
    }
}

fn probe() {
    let d = arg("D", 3.0) as usize;
    let r = arg("R", 0.5);
    let model = if arg("MAXWELL", 0.0) > 0.0 {
        Model::Maxwell
    } else {
        Model::HardSphere
    };
    let drive = if arg("WN", 0.0) > 0.0 {
        HcsDrive::white_noise()
    } else {
        HcsDrive::Scaled
    };
    let mut s = HcsStudy::new(d, r, model, drive).unwrap();
    s.particles = arg("N", 20000.0) as usize;
    s.replicas = arg("REPS", 2.0) as usize;
    s.threads = arg("THREADS", 2.0) as usize;
    s.collisions = arg("C", 200.0);
    s.warmup = arg("W", 50.0);
    s.snapshot_interval = arg("DT", 1.0);
    s.seed = arg("SEED", 1.0) as u64;
    let t = Instant::now();
    let res = s.run().unwrap();
    let wall = t.elapsed().as_secs_f64();
    println!("wall {wall:.2}s, collisions {} ({:.3e}/s), samples {} , sampling cpu {:.2}s ({:.3e} samples/s)",
        res.samples.collisions, res.samples.collisions as f64 / wall, res.samples.samples,
        res.sampling_seconds, res.samples.samples as f64 / res.sampling_seconds);
    println!(
        "a2 {:?} a3 {:?} theory vne {} alt {}",
        res.a2, res.a3, res.theory.a2_vne, res.theory.a2_alt
    );
    println!(
        "A {:?} theory(meas a2) {}  zeta/omega {:?} theory {}",
        res.haff_a, res.theory.haff_a, res.zeta_over_omega, res.theory.zeta_over_omega
    );
    println!(
        "T {:?} zetaT {:?} inj {:?} xi0^2 {}",
        res.temperature, res.zeta_t, res.injection, res.xi0_sq
    );
    println!(
        "tail {:?}",
        res.tail.as_ref().map(|t| (
            t.slope,
            t.exponent,
            t.slope_3_2,
            t.fit.z_min,
            t.fit.z_max,
            t.fit.chi2_per_dof
        ))
    );
    println!(
        "tail theory slope {} first {} exponent {} ; err {:?}",
        res.theory.tail_slope,
        res.theory.tail_slope_first_order,
        res.theory.tail_exponent,
        res.tail_error
    );
    println!("depth {:?}; blocks {}", res.depth, res.samples.blocks);
    if model == Model::Maxwell {
        use granular_similarity::tail::{fit_power_tail, TailWindow};
        let mut z0 = 4.0;
        while z0 < res.phi.z_max {
            let w = TailWindow {
                z_min: Some(z0),
                z_max: Some(4.0 * z0),
                ..TailWindow::default()
            };
            if let Ok(f) = fit_power_tail(&res.phi, &w) {
                println!(
                    "  power fit z in [{z0}, {}]: a = {:.3} ± {:.3} ({} pts, chi2/dof {:.2})",
                    4.0 * z0,
                    f.value.value,
                    f.value.stderr,
                    f.points,
                    f.chi2_per_dof
                );
            }
            z0 *= 2.0;
        }
        println!("  Hill {:?}", res.sonine.tail_exponent);
    }
    for ls in res.local_slopes.iter().step_by(10) {
        println!(
            "  z {:8.3} slope {:.4} ± {:.4}",
            ls.z, ls.slope.value, ls.slope.stderr
        );
    }
}

fn imm_numbers() {
    for d in [2, 3] {
        for r in [0.1, 0.5, 0.8] {
            println!(
                "d {d} r {r}: a2 {:.5} tail a {:.4}",
                granular_kinetics::theory::imm_a2(d, r),
                granular_kinetics::theory::imm_tail_exponent(d, r).unwrap()
            );
        }
    }
}

fn sonine_numbers() {
    for d in [2, 3] {
        for r in [0.1, 0.5, 0.8, 0.9] {
            let (a2, a3) = granular_kinetics::theory::a2_a3_hcs_sonine(d, r).unwrap();
            println!(
                "d {d} r {r}: vne {:.5} alt {:.5} (a2,a3) = ({a2:.5}, {a3:.5})",
                granular_kinetics::theory::a2_hcs_vne(d, r),
                granular_kinetics::theory::a2_hcs_alt(d, r)
            );
        }
    }
}

/// Benchmark figure: values of z per second into one ScaledDistribution
/// (single thread, default bins, exponential z as in a 2D Maxwellian).
fn histogram_throughput() {
    use granular_similarity::{BinSpec, ScaledDistribution};
    let n = 20_000;
    let snaps = 2_000;
    let mut x = 0x2545F4914F6CDD1Du64;
    let z: Vec<f64> = (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            -(((x >> 11) as f64 + 0.5) / (1u64 << 53) as f64).ln()
        })
        .collect();
    for w in [0.05, 0.1] {
        let mut acc =
            ScaledDistribution::new(3, BinSpec::new(w, 400.0, 40.0).unwrap(), 100).unwrap();
        let t = Instant::now();
        for _ in 0..snaps {
            acc.push_z_snapshot(&z).unwrap();
        }
        let s = t.elapsed().as_secs_f64();
        println!(
            "bin width {w}: {:.3e} z-values/s ({:.1} ns each)",
            (n * snaps) as f64 / s,
            s * 1e9 / (n * snaps) as f64
        );
    }
}
