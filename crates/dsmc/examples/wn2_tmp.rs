use granular_dsmc::{run_replicas, Axis, Clock, Config, Drive, Init, Kernel, Simulation, Trace};
use granular_kinetics::{theory, GasProperties};
fn main() {
    let d = 2;
    let r = 0.1;
    let gas = GasProperties::dilute(d, 1.0, 1.0, 1.0).unwrap();
    let xi0_sq = 0.5;
    let mut rows = vec![];
    for seed in 1..=4u64 {
        let cfg = Config::new(
            gas,
            r,
            Kernel::HardSphere,
            Drive::WhiteNoise {
                xi0_sq,
                kick_interval: 0.25,
            },
            Init::Maxwell { temperature: 1.0 },
            10000,
            Clock::Mean,
            seed,
        )
        .unwrap();
        let tau = 1.0 / theory::omega0(&gas, 1.0);
        let pts: Vec<f64> = (0..=200)
            .map(|k| 50.0 * tau + 2.0 * k as f64 * tau)
            .collect();
        let out = run_replicas::<2, _, _>(&cfg, 8, 2, |_, mut sim: Simulation<2>| {
            let mut tr = Trace::default();
            sim.run(Axis::Time, &pts, &mut tr);
            let s = &tr.samples;
            let (a, b) = (&s[0], &s[s.len() - 1]);
            let t = s.iter().map(|x| x.temperature).sum::<f64>() / s.len() as f64;
            let a2 = s.iter().map(|x| x.a2).sum::<f64>() / s.len() as f64;
            let rate = (b.collisions_per_particle - a.collisions_per_particle) / (b.time - a.time);
            (t, a2, rate / theory::omega0(&gas, t))
        })
        .unwrap();
        rows.extend(out);
    }
    let m = |f: &dyn Fn(&(f64, f64, f64)) -> f64| {
        let v: Vec<f64> = rows.iter().map(|x| f(x)).collect();
        let n = v.len() as f64;
        let mu = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        format!("{:.5} ± {:.5}", mu, sd / n.sqrt())
    };
    println!(
        "T {}  a2 {}  rate/omega0(T) {}",
        m(&|x| x.0),
        m(&|x| x.1),
        m(&|x| x.2)
    );
}
