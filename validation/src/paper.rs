//! The experiments of Esipov & Pöschel (1997): Fig. 2 (energy decay of 5000 /
//! 20000 disks of radius 1 in elastic circles of radius 130 / 260, r = 0.999,
//! uniform start in [−1, 1]²), Fig. 3 (the scaled energy distribution at
//! several times) and the thermal-wall snapshot.
//!
//! The paper's T is the mean kinetic energy per particle, which in d = 2 is
//! our T = m⟨|v|²⟩/d; its A is that of dT/dt = −A T^{3/2} — the same as ours,
//! so its quoted fit (T0 = 0.333, A = 0.01) is compared directly with the
//! Enskog value A = √π(1−r²)nχσ(1+3a2/16) at n = N/(πR²), σ = 2.

use crate::ValidationError;
use crate::{line, run_err, Case, Check, Expect, Figure, Mode, Series, SnapshotData};
use granular_kinetics::{theory, ConstantRestitution, GasProperties};
use granular_md::observe::{
    self, collision_concentration, CollisionWindow, ObservationKind, Observer, RunPlan, Target,
    View,
};
use granular_md::{Container, InitialVelocities, MdConfig, Simulation, Wall};
use granular_similarity::selfsim::compare_phi;
use granular_similarity::tail::chi2_vs_maxwellian;
use granular_similarity::{sonine::sonine, BinSpec};
use granular_similarity::{PhiTable, ScaledDistribution};
use granular_studies::md::haff::{haff_regime, MdHaffOptions};
use serde_json::json;

/// The paper's quoted Haff fit.
pub const PAPER_T0: f64 = 0.333;
/// The paper's quoted Haff constant.
pub const PAPER_A: f64 = 0.01;
/// Restitution of Fig. 2.
pub const R_FIG2: f64 = 0.999;

/// The paper's Eq. (chaos): t_c = (a/v0) c^{(d−3)/2} (1−r)^{−(4+d)/4} ln^{−d/4}(c/(1−r)),
/// c = n a^d the "volume fraction" of the paper (n a² = N/(πR²) for radius-1 disks).
pub fn t_c(d: usize, a: f64, v0: f64, c: f64, r: f64) -> f64 {
    let d = d as f64;
    a / v0
        * c.powf((d - 3.0) / 2.0)
        * (1.0 - r).powf(-(4.0 + d) / 4.0)
        * (c / (1.0 - r)).ln().powf(-d / 4.0)
}

/// The Enskog gas of the paper's circle: η = N a²/R², σ = 2a.
pub fn paper_gas(n: usize, radius: f64, a: f64) -> GasProperties {
    let eta = n as f64 * a * a / (radius * radius);
    GasProperties::enskog(2, eta, 2.0 * a, 1.0).expect("valid paper gas")
}

/// The restitution that would make the Enskog A equal to `a_target`.
pub fn r_for_a(gas: &GasProperties, a_target: f64) -> f64 {
    // A = √π (1−r²) nχσ (1 + 3a2/16), a2 ≈ 0 near r = 1
    let one_minus_r2 = a_target / (std::f64::consts::PI.sqrt() * gas.rate_prefactor());
    (1.0 - one_minus_r2).sqrt()
}

struct Fig2Obs {
    t: Vec<f64>,
    temp: Vec<f64>,
    tau: Vec<f64>,
    windows: Vec<(f64, f64)>,
    accs: Vec<ScaledDistribution>,
}

impl Observer<2> for Fig2Obs {
    fn observe(&mut self, v: &View<'_, 2>) {
        if v.kind != ObservationKind::Sample {
            return;
        }
        self.t.push(v.time);
        self.temp.push(v.temperature);
        self.tau.push(v.collisions_per_particle);
        for (k, w) in self.windows.iter().enumerate() {
            if v.time >= w.0 && v.time <= w.1 {
                let z = observe::scaled_energies(v.velocities, v.temperature);
                let _ = self.accs[k].push_z_snapshot(&z);
            }
        }
    }
}

fn phi_points(p: &PhiTable) -> Vec<(f64, f64)> {
    p.rows
        .iter()
        .filter(|r| r.count >= 5)
        .map(|r| (r.z, r.phi))
        .collect()
}

/// The Fig. 2 group for `n` = 5000 (cases paper-fig2-n5000 and paper-fig3)
/// or 20000 (paper-fig2-n20000).
pub fn fig2_group(mode: Mode, n: usize) -> Result<Vec<Case>, ValidationError> {
    let mut clock = crate::CaseClock::start();
    let name = format!("paper-fig2-n{n}");
    let e = |x: String| run_err(&name, x);
    let radius = if n == 5000 { 130.0 } else { 260.0 };
    let a = 1.0;
    let t_end = match mode {
        Mode::Quick => 1.0e4,
        Mode::Full => 2.0e5,
    };
    let gas = paper_gas(n, radius, a);
    // the paper's c = n a^d with n = N/(πR²)
    let c_paper = n as f64 * a * a / (std::f64::consts::PI * radius * radius);
    let tc = t_c(2, a, 1.0, c_paper, R_FIG2);

    // sample times: log-spaced trace + Fig. 3 windows of 20 snapshots
    let mut times: Vec<f64> = observe::log_times(t_end, 160, 4.0)
        .into_iter()
        .map(|t| match t {
            Target::Time(x) => x,
            Target::Collisions(_) => 0.0,
        })
        .collect();
    let fig3 = n == 5000;
    let mut windows = Vec::new();
    if fig3 {
        windows.push((0.0, 0.5));
        // 20 snapshots ≥ 5 collisions per particle apart (Haff's law with the
        // Enskog A for ω(t)), so that the snapshot blocks are independent
        let a_kt0 = theory::haff_a(&gas, R_FIG2, 0.0);
        let w0 = theory::omega0(&gas, 1.0 / 3.0);
        for &tk in &[300.0, 1000.0, 3000.0, 1.0e4, 3.0e4, 1.0e5] {
            let w = w0 / (1.0 + 0.5 * a_kt0 * (1.0f64 / 3.0).sqrt() * tk);
            let t1 = tk + 19.0 * 5.0 / w;
            if t1 <= t_end {
                windows.push((tk, t1));
            }
        }
        for w in &windows {
            for j in 0..20 {
                times.push(w.0 + (w.1 - w.0) * j as f64 / 19.0);
            }
        }
    }
    times.sort_by(f64::total_cmp);
    times.dedup();
    let spec = BinSpec::new(0.1, 400.0, 20.0).map_err(|x| e(x.to_string()))?;
    let mut obs = Fig2Obs {
        t: vec![],
        temp: vec![],
        tau: vec![],
        windows: windows.clone(),
        accs: windows
            .iter()
            .map(|_| ScaledDistribution::new(2, spec, 1))
            .collect::<Result<_, _>>()
            .map_err(|x| e(x.to_string()))?,
    };
    let cfg = MdConfig::<2>::new(
        n,
        a,
        Container::sphere(radius).map_err(|x| e(x.to_string()))?,
    )
    .with_wall(Wall::Elastic)
    .with_tc(1e-5)
    .with_velocities(InitialVelocities::Uniform { v0: 1.0 })
    .with_seed(1);
    let mut sim = Simulation::new(cfg, ConstantRestitution::new(R_FIG2).unwrap())
        .map_err(|x| e(x.to_string()))?;
    let plan = RunPlan {
        targets: times.iter().map(|&t| Target::Time(t)).collect(),
        max_collisions: u64::MAX,
        checkpoint_every: None,
    };
    let out = observe::run(&mut sim, &plan, &mut [&mut obs]).map_err(|x| e(x.to_string()))?;

    // Haff's law on the homogeneous window — the criterion shared with
    // `granular md` and the phase classifier (granular_studies::md::haff):
    // after 5 collisions per particle, up to the first sample that no single
    // Haff law fits to 2 %. The 2 % departure also bounds the Fig. 3 windows
    // judged as homogeneous; the 10 % departure is compared with t_c.
    let regime = |threshold: f64| {
        haff_regime(
            &obs.t,
            &obs.temp,
            &obs.tau,
            &MdHaffOptions {
                transient: 5.0,
                threshold,
                ..Default::default()
            },
        )
        .map_err(|x| e(x.to_string()))
    };
    let haff2 = regime(0.02)?;
    let fit = haff2.homogeneous.fit.clone();
    let a_tot = haff2.homogeneous.a_total();
    let a2_th = theory::a2_hcs_vne(2, R_FIG2);
    let a_kt = theory::haff_a(&gas, R_FIG2, a2_th);
    // MD's own collision frequency over the fit window: ω/√T = Δτ/∫√T dt
    let w_md = haff2.omega_over_sqrt_t;
    let a_chaos = haff2.chaos_a(2, R_FIG2);
    let w_enskog = theory::omega0(&gas, 1.0) * (1.0 - a2_th / 16.0);
    let dep = regime(0.1)?.homogeneous.departure_time;
    let t_h = haff2.homogeneous.departure_time.unwrap_or(f64::INFINITY);
    let last = obs.t.len() - 1;
    let ratio_end = obs.temp[last] / fit.temperature_at(obs.t[last]);

    let mut c = Case::new(
        &name,
        "Paper Fig. 2",
        &format!(
            "{n} disks of radius 1 in an elastic circle of radius {radius}, r = 0.999, uniform start in [−1,1]²: E per particle and collisions per particle vs t; Haff fit on the homogeneous window (after 5 collisions per particle, until no Haff law fits T to 2 %) vs the paper (T0 = 0.333, A = 0.01) and kinetic theory; departure from Haff's law (10 %) vs t_c"
        ),
        json!({"particles": n, "particle_radius": a, "container_radius": radius, "wall": "elastic",
               "restitution": R_FIG2, "tc_model": 1e-5, "init": "uniform [-1,1]^2", "t_end": t_end,
               "packing_fraction": gas.packing_fraction(), "density": gas.density(), "diameter": 2.0,
               "chi_henderson": gas.chi(), "fit_window": "homogeneous window, transient 5 collisions per particle, threshold 2 %"}),
    );
    c.checks.push(Check::new(
        "A: MD Haff fit vs (ζ/ω)_theory × (ω/√T)_MD (molecular chaos with the MD's own collision frequency)",
        a_tot.value,
        a_tot.stderr,
        a_chaos,
        0.0,
        3.0,
        0.005 * a_chaos,
        "3σ (increments, block jackknife, ⊕ the window-end systematic |A(2 %) − A(1 %)|) + 0.5 % (ζ/ω at r = 0.999 is (1−r²)/2 to 10⁻⁴)",
        Expect::Agree,
    ));
    c.checks.push(Check::new(
        "A: MD Haff fit vs Enskog kinetic theory √π(1−r²)nχσ(1+3a2/16), n = N/(πR²), σ = 2",
        a_tot.value,
        a_tot.stderr,
        a_kt,
        0.0,
        3.0,
        0.05 * a_kt,
        "3σ + 5 % (Henderson χ at η = 0.296 ±2 %; the wall: excluded shell and layering change the bulk density by ≈ 1–3 %)",
        Expect::Agree,
    ));
    c.checks.push(Check::new(
        "paper's A = 0.01 vs the MD fit (refuted: must disagree)",
        a_tot.value,
        a_tot.stderr,
        PAPER_A,
        0.0,
        3.0,
        0.05 * fit.a.value,
        "same tolerance as the kinetic-theory comparison",
        Expect::Disagree,
    ));
    c.checks.push(Check::new(
        "T0 of the Haff fit vs the paper's T0 = 0.333 (exact initial ⟨E⟩ = 1/3)",
        fit.t0.value,
        fit.t0.stderr,
        PAPER_T0,
        0.0,
        3.0,
        0.03 * PAPER_T0,
        "3σ + 3 % (the uniform start has a2 = −0.3: it cools ≈ 5 % slower for the first few collisions, shifting the fitted T0)",
        Expect::Agree,
    ));
    c.checks.push(Check::report(
        "collision frequency ω/√T: MD vs Enskog 2√π nχσ (1 − a2/16)",
        w_md,
        f64::NAN,
        w_enskog,
        "ratio = effective χ_MD/χ_Henderson",
    ));
    if let Some(td) = dep {
        c.checks.push(Check::with_tolerance(
            "log10 of the departure time from Haff's law (|T/T_Haff − 1| > 10 %) vs log10 t_c (paper's Eq. chaos)",
            td.log10(),
            f64::NAN,
            tc.log10(),
            0.0,
            1.0,
            "one decade: Eq. (chaos) holds with logarithmic precision and an unknown O(1) prefactor",
            Expect::Agree,
        ));
        let tcw = t_c(2, a, 1.0, c_paper, 0.99);
        c.checks.push(Check::with_tolerance(
            "negative control: log10 departure time vs t_c evaluated at r = 0.99 (must fail)",
            td.log10(),
            f64::NAN,
            tcw.log10(),
            0.0,
            1.0,
            "same tolerance",
            Expect::Disagree,
        ));
    } else {
        c.notes.push(format!(
            "no departure from Haff's law (> 10 %) by t_end = {t_end:.0} (T/T_Haff = {ratio_end:.3} at the end); t_c = {tc:.3e} is beyond the run"
        ));
    }
    c.set("haff_fit", &fit);
    c.set("haff_regime", &haff2);
    c.set("haff_a_enskog", a_kt);
    c.set("haff_a_chaos", a_chaos);
    c.set("omega_over_sqrt_t_md", w_md);
    c.set("omega_over_sqrt_t_enskog", w_enskog);
    c.set("t_c", tc);
    c.set("departure_time", dep);
    c.set("t_over_t_haff_at_end", ratio_end);
    c.set("r_for_paper_a", r_for_a(&gas, PAPER_A));
    c.set(
        "haff_a_boltzmann_chi1",
        theory::haff_a(
            &GasProperties::dilute(2, gas.density(), 2.0, 1.0).unwrap(),
            R_FIG2,
            a2_th,
        ),
    );
    c.set("collapse", out.collapse.as_ref().map(|x| x.to_string()));
    c.set("collisions", sim.counters().collisions);
    c.set("time_reached", sim.time());
    c.set(
        "trace",
        obs.t
            .iter()
            .zip(&obs.temp)
            .zip(&obs.tau)
            .map(|((t, x), u)| json!([t, x, u]))
            .collect::<Vec<_>>(),
    );
    // figures
    let trace_pts: Vec<(f64, f64)> = obs
        .t
        .iter()
        .zip(&obs.temp)
        .filter(|(t, _)| **t > 0.0)
        .map(|(t, x)| (*t, *x))
        .collect();
    let tline = |t0: f64, aa: f64| -> Vec<(f64, f64)> {
        (0..=80)
            .map(|k| {
                let t = t_end * 10f64.powf(-4.0 * (1.0 - k as f64 / 80.0));
                (t, theory::haff_temperature(t, t0, aa))
            })
            .collect()
    };
    c.figures.push(Figure {
        file: format!("{name}-energy.png"),
        title: format!("Fig. 2: E per particle, {n} disks, r = 0.999"),
        x_label: "t".into(),
        y_label: "E = T".into(),
        log_x: true,
        log_y: true,
        series: vec![
            Series::points(format!("MD N = {n}"), trace_pts),
            Series::line(
                format!("Haff fit T0 = {:.4}, A = {:.4e}", fit.t0.value, fit.a.value),
                tline(fit.t0.value, fit.a.value),
            ),
            Series::reference(
                format!("kinetic theory A = {a_kt:.4e}"),
                tline(1.0 / 3.0, a_kt),
            ),
            Series::reference("paper: T0 = 0.333, A = 0.01", tline(PAPER_T0, PAPER_A)),
        ],
        ..Default::default()
    });
    if tc <= t_end {
        c.figures[0].series.push(Series::reference(
            format!("t_c = {tc:.2e} (Eq. chaos)"),
            vec![(tc, 1e-5), (tc, 1.0)],
        ));
    }
    if let Some(td) = dep {
        c.figures[0].series.push(Series::line(
            format!("departure from Haff's law (10 %): t = {td:.2e}"),
            vec![(td, 1e-5), (td, 1.0)],
        ));
    }
    c.set(
        "paper_a_decades_at_5e4",
        2.0 * (1.0 + PAPER_A * PAPER_T0.sqrt() * 5e4 / 2.0).log10(),
    );
    c.set("c_paper", c_paper);
    c.figures.push(Figure {
        file: format!("{name}-collisions.png"),
        title: format!("Fig. 2: cumulative collisions per particle, {n} disks"),
        x_label: "t".into(),
        y_label: "collisions per particle".into(),
        log_x: true,
        log_y: true,
        series: vec![
            Series::points(
                format!("MD N = {n}"),
                obs.t
                    .iter()
                    .zip(&obs.tau)
                    .filter(|(t, u)| **t > 0.0 && **u > 0.0)
                    .map(|(t, u)| (*t, *u))
                    .collect(),
            ),
            Series::line(
                "Haff: (2/A√T0)·(ω/√T)·ln(1 + A√T0 t/2) (fit A, MD ω)",
                (1..=80)
                    .map(|k| {
                        let t = t_end * 10f64.powf(-4.0 * (1.0 - k as f64 / 80.0));
                        let s0 = fit.t0.value.sqrt();
                        (
                            t,
                            2.0 / (fit.a.value * s0)
                                * w_md
                                * s0
                                * (1.0 + fit.a.value * s0 * t / 2.0).ln(),
                        )
                    })
                    .collect(),
            ),
        ],
        ..Default::default()
    });
    c.seconds = clock.lap();
    let mut cases = vec![c.finish()];

    if fig3 {
        let mut f3 = Case::new(
            "paper-fig3",
            "Paper Fig. 3",
            "φ(z) of the Fig. 2 run (5000 disks) at several times, 20 snapshots per window: self-similarity (each window vs the last, χ² with batch-means errors) and vs the Maxwellian e^{−z}; the t ≈ 0 window (uniform start) is the negative control",
            json!({"windows": windows, "snapshots_per_window": 20, "run": name}),
        );
        let phis: Vec<PhiTable> = obs
            .accs
            .iter()
            .map(|acc| acc.phi())
            .collect::<Result<_, _>>()
            .map_err(|x| run_err("paper-fig3", x))?;
        // the last window inside the homogeneous regime is the reference
        let homogeneous = |k: usize| windows[k].1 <= t_h;
        let lastw = (1..phis.len())
            .rev()
            .find(|&k| homogeneous(k))
            .unwrap_or(phis.len() - 1);
        f3.set("haff_2pct_departure_time", t_h);
        if t_h.is_finite() {
            f3.notes.push(format!(
                "Haff's law holds to 2 % until t = {t_h:.3e}; windows after it are reported, not judged (the gas is no longer homogeneous)"
            ));
        }
        let mut fig = Figure {
            file: "paper-fig3-phi.png".into(),
            title: "Fig. 3: scaled energy distribution φ(z), 5000 disks, r = 0.999".into(),
            x_label: "z = E/⟨E⟩".into(),
            y_label: "φ(z)".into(),
            log_x: false,
            log_y: true,
            series: vec![],
            ..Default::default()
        };
        for k in 0..phis.len() {
            let (w0, w1) = windows[k];
            let label = format!("t ∈ [{w0:.0}, {w1:.0}]");
            let chi_m = chi2_vs_maxwellian(&phis[k], 20.0).map_err(|x| run_err("paper-fig3", x))?;
            if k == 0 {
                f3.checks.push(Check::p_value(
                    format!(
                        "negative control: φ at {label} (uniform start) vs Maxwellian (must fail)"
                    ),
                    chi_m.p_value,
                    1e-3,
                    format!("χ²/dof = {:.1}", chi_m.chi2 / chi_m.dof as f64),
                    Expect::Disagree,
                ));
                continue;
            }
            let (expect, tag) = if homogeneous(k) {
                (Expect::Agree, "")
            } else {
                (Expect::Report, " [after Haff's law fails by 2 %: reported]")
            };
            f3.checks.push(Check::p_value(
                format!("φ at {label} vs Maxwellian e^(−z) (χ², bins with ≥ 20 expected){tag}"),
                chi_m.p_value,
                1e-3,
                format!(
                    "level 10⁻³; χ²/dof = {:.2}, dof = {}, z_max = {:.1}",
                    chi_m.chi2 / chi_m.dof as f64,
                    chi_m.dof,
                    phis[k].z_max
                ),
                expect,
            ));
            if k < lastw && homogeneous(k) {
                let cmp = compare_phi(&phis[k], &phis[lastw], 20)
                    .map_err(|x| run_err("paper-fig3", x))?;
                f3.checks.push(Check::p_value(
                    format!(
                    "self-similarity: φ at {label} vs φ at the last homogeneous window [{:.0}, {:.0}]",
                    windows[lastw].0, windows[lastw].1
                ),
                    cmp.p_value,
                    1e-3,
                    format!(
                        "level 10⁻³ (20 blocks); χ²/dof = {:.2}",
                        cmp.chi2 / cmp.dof as f64
                    ),
                    Expect::Agree,
                ));
            }
            let s = sonine(&obs.accs[k]).map_err(|x| run_err("paper-fig3", x))?;
            f3.checks.push(Check::new(
                format!("a2 at {label} vs van Noije–Ernst ({a2_th:.1e}){tag}"),
                s.a2.value,
                s.a2.stderr,
                a2_th,
                0.0,
                3.0,
                0.0,
                "3σ (snapshot jackknife)",
                expect,
            ));
        }
        for (k, p) in phis.iter().enumerate() {
            let (w0, w1) = windows[k];
            fig.series.push(Series::points(
                format!("t ∈ [{w0:.0}, {w1:.0}]"),
                phi_points(p),
            ));
        }
        fig.series.push(Series::line(
            "Maxwellian e^(−z)",
            (0..=100)
                .map(|k| 0.15 * k as f64)
                .map(|z| (z, (-z).exp()))
                .collect(),
        ));
        f3.figures.push(fig);
        f3.seconds = clock.lap();
        cases.push(f3.finish());
    }
    Ok(cases)
}

/// Collects shell profiles and z relative to the shell temperature.
struct WallObs {
    shells: usize,
    rmax: f64,
    from: u64,
    samples: usize,
    count: Vec<f64>,
    v2: Vec<f64>,
    accs: Vec<ScaledDistribution>,
    t: Vec<f64>,
    temp: Vec<f64>,
}

impl Observer<2> for WallObs {
    fn observe(&mut self, v: &View<'_, 2>) {
        if v.kind != ObservationKind::Sample {
            return;
        }
        self.t.push(v.time);
        self.temp.push(v.temperature);
        if v.counters.collisions < self.from {
            return;
        }
        self.samples += 1;
        let mut cnt = vec![0.0; self.shells];
        let mut v2 = vec![0.0; self.shells];
        let shell: Vec<usize> = v
            .positions
            .iter()
            .map(|x| {
                let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
                ((r / self.rmax * self.shells as f64) as usize).min(self.shells - 1)
            })
            .collect();
        for (b, u) in shell.iter().zip(v.velocities) {
            cnt[*b] += 1.0;
            v2[*b] += u[0] * u[0] + u[1] * u[1];
        }
        for b in 0..self.shells {
            self.count[b] += cnt[b];
            self.v2[b] += v2[b];
        }
        let mut z: Vec<Vec<f64>> = vec![Vec::new(); self.shells];
        for (b, u) in shell.iter().zip(v.velocities) {
            let tb = v2[*b] / (2.0 * cnt[*b]);
            if tb > 0.0 {
                z[*b].push(0.5 * (u[0] * u[0] + u[1] * u[1]) / tb);
            }
        }
        for (acc, zb) in self.accs.iter_mut().zip(&z) {
            let _ = acc.push_z_snapshot(zb);
        }
    }
}

/// The thermal-wall steady state (the paper's snapshot figure).
pub fn thermal_wall(mode: Mode) -> Result<Vec<Case>, ValidationError> {
    let name = "thermal-wall";
    let e = |x: String| run_err(name, x);
    let (n, radius, a, r, tw) = (5000usize, 130.0, 1.0, 0.9, 1.0 / 3.0);
    let cap: u64 = match mode {
        Mode::Quick => 6_000_000,
        Mode::Full => 60_000_000,
    };
    let shells = 13;
    let spec = BinSpec::new(0.1, 400.0, 20.0).map_err(|x| e(x.to_string()))?;
    let mut obs = WallObs {
        shells,
        rmax: radius - a,
        from: cap / 2,
        samples: 0,
        count: vec![0.0; shells],
        v2: vec![0.0; shells],
        accs: (0..shells)
            .map(|_| ScaledDistribution::new(2, spec, 1))
            .collect::<Result<_, _>>()
            .map_err(|x| e(x.to_string()))?,
        t: vec![],
        temp: vec![],
    };
    let window = 100.0;
    let mut cw = CollisionWindow::new(window);
    // the paper: "the previous 10⁵ time steps"; read as 10⁵ collisions = 40 per particle
    let mut cw40 = CollisionWindow::new(40.0);
    let cfg = MdConfig::<2>::new(
        n,
        a,
        Container::sphere(radius).map_err(|x| e(x.to_string()))?,
    )
    .with_wall(Wall::thermal(tw).map_err(|x| e(x.to_string()))?)
    .with_tc(1e-5)
    .with_velocities(InitialVelocities::Uniform { v0: 1.0 })
    .with_seed(3);
    let mut sim =
        Simulation::new(cfg, ConstantRestitution::new(r).unwrap()).map_err(|x| e(x.to_string()))?;
    let plan = RunPlan {
        targets: observe::linear_collisions(cap, 100),
        max_collisions: cap,
        checkpoint_every: Some(window / 8.0),
    };
    let out = observe::run(&mut sim, &plan, &mut [&mut obs, &mut cw, &mut cw40])
        .map_err(|x| e(x.to_string()))?;
    let (counts, span) = cw
        .window_counts()
        .ok_or_else(|| e("no collision window".into()))?;
    let share = collision_concentration(&counts, 0.05);
    let share40 = cw40
        .window_counts()
        .map(|(c, _)| collision_concentration(&c, 0.05))
        .unwrap_or(f64::NAN);
    // radial profile
    let dr = obs.rmax / shells as f64;
    let prof: Vec<(f64, f64, f64)> = (0..shells)
        .map(|b| {
            let (r0, r1) = (b as f64 * dr, (b + 1) as f64 * dr);
            let area = std::f64::consts::PI * (r1 * r1 - r0 * r0);
            let nb = obs.count[b] / obs.samples.max(1) as f64;
            let eta = nb * std::f64::consts::PI * a * a / area;
            let temp = obs.v2[b] / (2.0 * obs.count[b]);
            (0.5 * (r0 + r1), eta, temp)
        })
        .collect();
    let eta_mean = n as f64 * a * a / (radius * radius);
    let eta_wall = prof[shells - 1].1;
    let eta_max = prof.iter().map(|p| p.1).fold(0.0, f64::max);
    let t_wall_shell = prof[shells - 1].2;
    let t_min_shell = prof.iter().map(|p| p.2).fold(f64::INFINITY, f64::min);
    // gas region: shells with η below the mean; dense: η ≥ 0.6
    let mut gas_acc: Option<ScaledDistribution> = None;
    let mut dense_acc: Option<ScaledDistribution> = None;
    for (b, p) in prof.iter().enumerate() {
        let target = if p.1 < 0.5 * eta_mean {
            &mut gas_acc
        } else if p.1 >= 0.6 {
            &mut dense_acc
        } else {
            continue;
        };
        match target {
            Some(acc) => acc
                .merge(obs.accs[b].clone())
                .map_err(|x| e(x.to_string()))?,
            None => *target = Some(obs.accs[b].clone()),
        }
    }
    let mut c = Case::new(
        name,
        "Thermal-wall steady state",
        &format!("{n} disks of radius 1 in a circle of radius {radius} with a thermal wall at T_w = 1/3, r = {r} (collision chains need 1−r ≳ (ρLa)⁻¹ ≈ 0.04 by the paper's phase diagram), TC model t_c = 10⁻⁵; {cap} collisions, profiles and φ over the second half"),
        json!({"particles": n, "container_radius": radius, "restitution": r, "wall_temperature": tw,
               "collisions": cap, "collision_window_per_particle": window, "shells": shells}),
    );
    c.checks.push(Check::report(
        "share of collisions by the top 5 % of particles (window of ≥ 100 collisions per particle)",
        share,
        f64::NAN,
        0.96,
        format!("paper: 96 %; a homogeneous gas gives ≈ 7 %; window = {span:.0} collisions per particle"),
    ));
    c.checks.push(Check::report(
        "share of collisions by the top 5 % of particles, window 40 collisions per particle (10⁵ collisions)",
        share40,
        f64::NAN,
        0.96,
        "paper: 96 % over \"the previous 10⁵ time steps\"",
    ));
    c.checks.push(Check::with_tolerance(
        "collision concentration: top-5 % share vs the homogeneous-gas value ≈ 0.07",
        share,
        f64::NAN,
        0.07,
        0.0,
        0.1,
        "a share above 0.17 (0.07 + 0.1) is far outside the Poisson scatter of a homogeneous gas (σ ≈ 0.003): must disagree",
        Expect::Disagree,
    ));
    c.checks.push(Check::with_tolerance(
        "gas-like layer at the wall: η of the outer shell vs the mean η",
        eta_wall,
        f64::NAN,
        eta_mean,
        0.0,
        0.5 * eta_mean,
        "a depleted wall layer has η below half the mean: must disagree with the mean",
        Expect::Disagree,
    ));
    c.checks.push(Check::report(
        "condensed phase: largest shell packing fraction",
        eta_max,
        f64::NAN,
        0.9069,
        "hexagonal close packing 0.9069",
    ));
    c.checks.push(Check::report(
        "temperature: outer shell vs coldest shell",
        t_wall_shell,
        f64::NAN,
        t_min_shell,
        "reference = the coldest shell",
    ));
    // Knudsen number of the wall layer: l = 1/(2√2 nχσ) (d = 2)
    let eta_w = eta_wall.max(1e-6);
    let n_w = eta_w / (std::f64::consts::PI * a * a);
    let chi_w = granular_kinetics::enskog::chi(2, eta_w);
    let l_wall = 1.0 / (2.0 * 2f64.sqrt() * n_w * chi_w * 2.0 * a);
    c.checks.push(Check::report(
        "mean free path l = 1/(2√2 nχσ) in the outer shell vs the shell width",
        l_wall,
        f64::NAN,
        dr,
        "the paper's steady-state argument assumes length scales ≫ l",
    ));
    c.set("collision_share_top5_window40", share40);
    c.set("mean_free_path_wall_shell", l_wall);
    let zc = 1.0 / (1.0 - r);
    if let Some(acc) = &gas_acc {
        if let Ok(phi) = acc.phi() {
            let lo: Vec<_> = phi
                .rows
                .iter()
                .filter(|x| x.z_hi <= 0.5 * zc && x.count >= 20)
                .collect();
            let dev = lo
                .iter()
                .map(|x| (x.ratio_to_maxwell - 1.0).abs())
                .fold(0.0, f64::max);
            c.checks.push(Check::report(
                "gas region: max |φ/φ_M − 1| for z ≤ 1/(2(1−r)) (bins ≥ 20 counts)",
                dev,
                f64::NAN,
                0.0,
                "the paper: φ ≈ e^(−z) for z ≪ 1/(1−r)",
            ));
            if let Ok(ch) = chi2_vs_maxwellian(&phi, 20.0) {
                c.checks.push(Check::p_value(
                    "gas region: φ vs Maxwellian, χ² (z relative to the shell temperature)",
                    ch.p_value,
                    1e-3,
                    format!(
                        "reported: χ²/dof = {:.2}, dof = {}",
                        ch.chi2 / ch.dof as f64,
                        ch.dof
                    ),
                    Expect::Report,
                ));
            }
            let hi: Vec<_> = phi
                .rows
                .iter()
                .filter(|x| x.z_lo >= zc && x.count > 0)
                .collect();
            let (obs_hi, exp_hi): (f64, f64) = hi.iter().fold((0.0, 0.0), |s, x| {
                (
                    s.0 + x.phi * (x.z_hi - x.z_lo),
                    s.1 + x.maxwell * (x.z_hi - x.z_lo),
                )
            });
            c.checks.push(Check::report(
                "gas region: population above z = 1/(1−r), observed / Maxwellian",
                if exp_hi > 0.0 { obs_hi / exp_hi } else { f64::NAN },
                f64::NAN,
                1.0,
                format!("the paper: depleted (≪ 1) above z ~ 1/(1−r) = {zc:.0}; Maxwellian fraction e^(−{zc:.0})"),
            ));
            c.set("gas_a2", sonine(acc).ok().map(|s| s.a2));
            c.figures.push(Figure {
                file: "thermal-wall-phi.png".into(),
                title: format!("Thermal wall, r = {r}: φ(z) in the gas region (z = E/T_shell)"),
                x_label: "z".into(),
                y_label: "φ(z)".into(),
                log_x: false,
                log_y: true,
                series: {
                    let mut v = vec![Series::points("gas region", phi_points(&phi))];
                    if let Some(d) = dense_acc.as_ref().and_then(|d| d.phi().ok()) {
                        v.push(Series::points("dense region (η ≥ 0.6)", phi_points(&d)));
                    }
                    v.push(Series::reference(
                        "Maxwellian e^(−z)",
                        (0..=100)
                            .map(|k| 0.2 * k as f64)
                            .map(|z| (z, (-z).exp()))
                            .collect(),
                    ));
                    v
                },
                ..Default::default()
            });
        }
    }
    c.figures.push(Figure {
        file: "thermal-wall-profile.png".into(),
        title: "Thermal wall: radial profiles (second half)".into(),
        x_label: "distance from the centre".into(),
        y_label: "η (points), T/T_w (line)".into(),
        log_x: false,
        log_y: false,
        series: vec![
            Series::points(
                "packing fraction η",
                prof.iter().map(|p| (p.0, p.1)).collect(),
            ),
            Series::line("T / T_w", prof.iter().map(|p| (p.0, p.2 / tw)).collect()),
        ],
        ..Default::default()
    });
    let (sl, _) = {
        let k = obs.t.len();
        let xs: Vec<f64> = obs.t[k / 2..].to_vec();
        let ys: Vec<f64> = obs.temp[k / 2..].to_vec();
        line(&xs, &ys)
    };
    c.set(
        "profile",
        prof.iter()
            .map(|p| json!({"r": p.0, "packing_fraction": p.1, "temperature": p.2}))
            .collect::<Vec<_>>(),
    );
    c.set("collision_share_top5", share);
    c.set("window_collisions_per_particle", span);
    c.set("time_reached", sim.time());
    c.set("temperature_end", sim.temperature());
    c.set("temperature_slope_second_half", sl);
    c.set("collapse", out.collapse.as_ref().map(|x| x.to_string()));
    c.snapshots.push(SnapshotData {
        file: "thermal-wall-snapshot.png".into(),
        positions: sim.positions(),
        weights: counts.iter().map(|&x| x as f64).collect(),
        container_radius: radius,
        radius: a,
        title: format!(
            "thermal wall: t = {:.4e}, N = {n}, r = {r}, R = {radius}, T_w = 1/3, window of {span:.1} collisions per particle",
            sim.time()
        ),
        scale_label: format!("collisions of each particle in the last {span:.1} collisions per particle"),
    });
    Ok(vec![c.finish()])
}
