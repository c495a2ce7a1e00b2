//! Probe: one phase-diagram run traced along its course, to find why runs
//! with the TC model on stop colliding (issue 25).
//!
//! `cargo run --release -p granular-studies --example stall_probe -- R N SEED TC TAU MODE [EVERY]`
//!
//! MODE: `none` (no rescaling, the loop of `phase::run` with TC on before
//! the fix), `peculiar` (rescale v → f(v − ū) at T < 10⁻⁶ with
//! `Simulation::rescale_peculiar_velocities`, which now rescales t_c by
//! 1/f: the loop of `phase::run` after the fix), `drift` (remove ū at
//! T < 10⁻⁶ without scaling: the physics of `peculiar`, unscaled numbers). Prints every EVERY collisions per particle
//! (default 10): τ, T_sim, T_phys, u²/T, events per collision and the
//! TC-elastic fraction of the segment, the simulation time, the largest
//! cluster (contacts within 1.1σ) and the smallest gap.
use granular_kinetics::vector::norm2;
use granular_kinetics::ConstantRestitution;
use granular_md::{Container, InitialVelocities, MdConfig, Simulation};

fn largest_cluster_and_gap(sim: &Simulation<2, ConstantRestitution>, side: f64) -> (usize, f64) {
    let x = sim.positions();
    let n = x.len();
    let s = sim.sigma();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let mut gap = f64::INFINITY;
    for i in 0..n {
        for j in i + 1..n {
            let mut d2 = 0.0;
            for (a, b) in x[j].iter().zip(&x[i]) {
                let mut d = a - b;
                d -= side * (d / side).round();
                d2 += d * d;
            }
            let d = d2.sqrt();
            gap = gap.min(d / s - 1.0);
            if d < 1.1 * s {
                let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                parent[a] = b;
            }
        }
    }
    let mut size = vec![0usize; n];
    for i in 0..n {
        let r = find(&mut parent, i);
        size[r] += 1;
    }
    (size.into_iter().max().unwrap_or(0), gap)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 7 {
        eprintln!("usage: stall_probe R N SEED TC TAU MODE [EVERY]");
        std::process::exit(2);
    }
    let r: f64 = a[1].parse().unwrap();
    let n: usize = a[2].parse().unwrap();
    let seed: u64 = a[3].parse().unwrap();
    let tc: f64 = a[4].parse().unwrap();
    let tau_end: f64 = a[5].parse().unwrap();
    let mode = a[6].as_str();
    let every: f64 = a.get(7).map_or(10.0, |x| x.parse().unwrap());
    let container = Container::<2>::box_for_packing(n, 0.5, 0.1).unwrap();
    let side = match container {
        Container::PeriodicBox { side } => side,
        _ => unreachable!(),
    };
    let cfg = MdConfig::<2>::new(n, 0.5, container)
        .with_tc(tc)
        .with_velocities(InitialVelocities::Maxwell { temperature: 1.0 })
        .with_seed(seed);
    let mut sim = Simulation::new(cfg, ConstantRestitution::new(r).unwrap()).unwrap();
    let step = 0.5; // samples_per_collision = 2, as in the phase sweeps
    let mut scale = 1.0f64;
    let mut k = 1usize;
    let mut last_print = 0.0;
    let (mut ev0, mut c0, mut el0) = (0u64, 0u64, 0u64);
    println!("tau T_sim log10_T_phys u2_over_T events_per_coll tc_elastic_frac t_sim largest_cluster min_gap tc_engine");
    loop {
        let target_tau = (k as f64 * step).min(tau_end);
        let target = (target_tau * n as f64 / 2.0).round() as u64;
        let cnt = *sim.counters();
        let cap = cnt.events + 200 * target.saturating_sub(cnt.collisions) + 10 * n as u64;
        let mut stalled = false;
        while sim.counters().collisions < target {
            if sim.counters().events >= cap {
                stalled = true;
                break;
            }
            match sim.step() {
                Ok(true) => {}
                Ok(false) => {
                    stalled = true;
                    break;
                }
                Err(e) => {
                    println!("# error: {e}");
                    return;
                }
            }
        }
        let tau = sim.collisions_per_particle();
        if stalled || tau - last_print >= every - 1e-9 || target_tau >= tau_end {
            last_print = tau;
            let c = *sim.counters();
            let u = sim.momentum().map(|m| m / n as f64);
            let t = sim.temperature();
            let (big, gap) = largest_cluster_and_gap(&sim, side);
            let dc = (c.collisions - c0).max(1);
            println!(
                "{tau:.1} {t:.3e} {:.2} {:.3e} {:.1} {:.3} {:.4e} {big} {gap:.3e} {:.3e}",
                (t / (scale * scale)).log10(),
                norm2(&u) / t,
                (c.events - ev0) as f64 / dc as f64,
                (c.tc_elastic - el0) as f64 / dc as f64,
                sim.time(),
                sim.config().tc,
            );
            ev0 = c.events;
            c0 = c.collisions;
            el0 = c.tc_elastic;
        }
        if stalled {
            println!("# stalled at tau = {tau:.1}");
            return;
        }
        if target_tau >= tau_end {
            return;
        }
        let tsim = sim.temperature();
        if tsim > 0.0 && tsim < 1e-6 {
            let f = tsim.sqrt().recip();
            match mode {
                "peculiar" => {
                    sim.rescale_peculiar_velocities(f).unwrap();
                    scale *= f;
                }
                "drift" => {
                    sim.rescale_peculiar_velocities(1.0).unwrap();
                }
                _ => {}
            }
        }
        k += 1;
    }
}
