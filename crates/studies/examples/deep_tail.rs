//! The deep high-energy tail of the scaled HCS by rare-event sampling:
//! `cargo run --release -p granular-studies --example deep_tail -- [d r model N reps coll roots seed]`
//! (defaults: 3 0.5 hs 20000 4 500 500 1). Prints the deep φ every few bins,
//! the local slope, the asymptote with its total error and the checks.
use granular_studies::cooling::Model;
use granular_studies::deep::DeepSpec;
use granular_studies::hcs::{HcsDrive, HcsStudy};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: &str| a.get(i).cloned().unwrap_or_else(|| d.to_string());
    let d: usize = arg(0, "3").parse()?;
    let r: f64 = arg(1, "0.5").parse()?;
    let model = if arg(2, "hs") == "maxwell" {
        Model::Maxwell
    } else {
        Model::HardSphere
    };
    let mut s = HcsStudy::new(d, r, model, HcsDrive::Scaled)?;
    s.particles = arg(3, "20000").parse()?;
    s.replicas = arg(4, "4").parse()?;
    s.collisions = arg(5, "500").parse()?;
    s.threads = 2;
    s.seed = arg(7, "1").parse()?;
    s.deep = Some(DeepSpec {
        tracers: arg(6, "500").parse()?,
        depth: arg(8, "1e-15").parse()?,
        partner_z: if std::env::var("NOPARTNER").is_ok() {
            granular_studies::deep::PartnerChoice::Off
        } else {
            granular_studies::deep::PartnerChoice::Auto
        },
        ..DeepSpec::default()
    });
    let t0 = std::time::Instant::now();
    let res = s.run()?;
    let deep = res.deep.as_ref().expect("deep result");
    println!("wall {:.1} s", t0.elapsed().as_secs_f64());
    if std::env::var("PULLS").is_ok() {
        pulls(&res);
    }
    println!(
        "levels {} (z {:.2} … {:.2}), partner z {:?}, tracer warm-up {:.0}, population mean {:.0} max {} cap {}",
        deep.levels.z().len(),
        deep.levels.z().first().unwrap_or(&f64::NAN),
        deep.levels.z().last().unwrap_or(&f64::NAN),
        deep.partner_z,
        deep.warmup,
        deep.tracers.mean_population,
        deep.tracers.max_population,
        deep.tracers.cap
    );
    println!("counters {:?}", deep.tracers.counters);
    println!(
        "depth {:?}, z_max resolved {:.1}; stationary {} {:?}; overlap {:?}; max replica share {:.2}",
        deep.depth, deep.z_max_resolved, deep.stationarity.stationary, deep.stationarity.test, deep.overlap, deep.max_replica_share
    );
    for (k, row) in deep.phi.rows.iter().enumerate() {
        if row.count > 0 && k % 6 == 0 {
            let direct = res.phi.rows.get(k).map_or(0.0, |x| x.phi);
            println!(
                "  z {:10.3}  φ {:11.4e} ± {:5.1} %  ({:9} samples)  direct {:11.4e}",
                row.z,
                row.phi,
                100.0 * row.stderr / row.phi,
                row.count,
                direct
            );
        }
    }
    for l in res.local_slopes.iter().step_by(10) {
        println!(
            "  local slope at z {:8.2}: {:.4} ± {:.4}",
            l.z, l.slope.value, l.slope.stderr
        );
    }
    match &res.asymptote {
        Some(a) => {
            println!("asymptote {:?}: {}", a.form, a.describe("q"));
            for w in &a.windows {
                println!(
                    "    window z {:9.2} … {:9.2} (1/c {:.4}): {:.4} ± {:.4}",
                    w.fit.z_min, w.fit.z_max, w.g1, w.fit.value.value, w.fit.value.stderr
                );
            }
        }
        None => println!("asymptote: none ({:?})", res.asymptote_error),
    }
    println!(
        "theory: β {:.4} (measured μ2), exponent {:.4}; a2 {:?}",
        res.theory.tail_slope, res.theory.tail_exponent, res.a2
    );
    Ok(())
}

/// Pulls of deep against direct φ where the direct one is resolved to 10 %.
#[allow(dead_code)]
fn pulls(res: &granular_studies::hcs::HcsResult) {
    let deep = res.deep.as_ref().unwrap();
    for (a, b) in deep.phi.rows.iter().zip(&res.phi.rows) {
        if b.count >= 10
            && a.count >= 10
            && b.stderr > 0.0
            && b.stderr <= 0.1 * b.phi
            && a.stderr <= 0.3 * a.phi
        {
            println!(
                "  pull z {:8.3}: deep {:.4e} ± {:.1} %, direct {:.4e} ± {:.1} %: {:+.2}",
                a.z,
                a.phi,
                100.0 * a.stderr / a.phi,
                b.phi,
                100.0 * b.stderr / b.phi,
                (a.phi - b.phi) / a.stderr.hypot(b.stderr)
            );
        }
    }
}
