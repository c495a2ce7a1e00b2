//! Probe of the MD cooling study: runs one case (arguments: d η r L/L_c
//! start [budget cooling window0 window1 late elastic]) and prints the
//! factors. `cargo run --release --example md_cooling_probe -- 2 0.05 0.9 0.5 eq`
use granular_studies::md_cooling::{analyse, run_case, CoolingCase, Protocol, Start};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let f = |i: usize, def: f64| a.get(i).map(|s| s.parse().unwrap()).unwrap_or(def);
    let start = match a.get(4).map(String::as_str) {
        Some("uni") => Start::Uniform,
        _ => Start::Equilibrated,
    };
    let case = CoolingCase::new(f(0, 2.0) as usize, f(1, 0.05), f(2, 0.9), f(3, 0.5), start)?;
    let p = Protocol {
        particle_budget: f(5, 2e4),
        cooling_collisions: f(6, 12.0),
        window: (f(7, 2.0), f(8, 12.0)),
        window_late_start: f(9, 4.0),
        elastic_collisions: f(10, 6.0),
        ..Protocol::default()
    };
    let t0 = std::time::Instant::now();
    let rec = run_case(&case, &p, &|_, _| {})?;
    let el = t0.elapsed().as_secs_f64();
    let r = analyse(&rec)?;
    println!("{}", serde_json::to_string_pretty(&r.cooling)?);
    if let Some(e) = &r.equilibrium {
        println!("{}", serde_json::to_string_pretty(e)?);
    }
    if let Some(x) = &r.relaxation {
        println!(
            "relaxed chi {} a2 {} S {} ok {}",
            x.chi_relaxed_from, x.a2_relaxed_from, x.structure_relaxed_from, x.relaxed
        );
    }
    println!(
        "N {} L {:.1} Lc {:.1} L/Lc {:.2} replicas {} collapsed {} collisions {} time {el:.1}s",
        r.particles,
        r.side,
        r.critical_length,
        r.box_over_lc,
        r.replicas,
        r.collapsed,
        r.total_collisions
    );
    Ok(())
}
