//! The Haff analysis of `granular md`: the homogeneous window, the regime,
//! the comparison with kinetic theory on that window only, the late regime
//! (labelled, never compared with theory), and the T(t) figure with the
//! departure marked.

use crate::common::{est, num};
use granular_kinetics::GasProperties;
use granular_md::observe::TemperatureTrace;
use granular_md::Wall;
use granular_similarity::Estimate;
use granular_studies::md_haff::{md_haff, MdHaff, MdHaffOptions};
use granular_validation::{Figure, Series};
use serde_json::{json, Value};

/// What the fit needs to know about the run.
pub(crate) struct FitInputs<'a> {
    pub trace: &'a TemperatureTrace,
    pub wall: Wall,
    pub dim: usize,
    pub restitution: f64,
    pub options: MdHaffOptions,
    /// The Enskog gas of the mean packing fraction (None if χ is undefined).
    pub gas: Option<GasProperties>,
    /// Enskog A with the van Noije–Ernst a2.
    pub enskog_a: Option<f64>,
    /// The side of the periodic box (None: the circle).
    pub box_side: Option<f64>,
}

/// Runs the analysis (an error message for the thermal wall or a trace
/// that is too short).
pub(crate) fn analyse(inp: &FitInputs<'_>) -> Result<MdHaff, String> {
    if matches!(inp.wall, Wall::Thermal { .. }) {
        return Err("thermal wall: driven, Haff's law does not apply".into());
    }
    md_haff(inp.trace, &inp.options).map_err(|e| e.to_string())
}

fn deviation(a: Estimate, reference: f64) -> Value {
    json!({
        "relative": num(a.value / reference - 1.0),
        "sigmas": num((a.value - reference) / a.stderr),
    })
}

/// The two factors of A_MD/A_Enskog (both with the van Noije–Ernst a2,
/// issue 23): the collision frequency ω_MD/ω_E, ω_E/√T = c_d nχσ^{d−1}(1 −
/// a2/16) (docs/CONVENTIONS.md, `theory::omega0`), and the loss per
/// collision A_MD/((ζ/ω)_E ω_MD); their product is A_MD/A_E exactly.
fn factors_json(
    inp: &FitInputs<'_>,
    g: &GasProperties,
    r: &MdHaff,
    total: Estimate,
    enskog_a: f64,
    chaos: f64,
) -> Value {
    let a2 = granular_kinetics::theory::a2_hcs_vne(inp.dim, inp.restitution);
    let omega_e = granular_kinetics::theory::omega0(g, 1.0) * (1.0 - a2 / 16.0);
    let freq = r.omega_over_sqrt_t / omega_e;
    let loss = total.value / chaos;
    json!({
        "collision_frequency": num(freq - 1.0),
        "loss_per_collision": num(loss - 1.0),
        "loss_per_collision_stderr": num(total.stderr / chaos),
        "product_check": num(freq * loss / (total.value / enskog_a) - 1.0),
        "note": "A_MD/A_E = (ω_MD/ω_E)·(A_MD/((ζ/ω)_E ω_MD)), ω_E/√T = c_d nχσ^(d−1)(1 − a2/16), a2 van Noije–Ernst; the causes (the measured a2, the pre-collision correlations of the colliding pairs, the energy in long-wavelength flow modes) are measured by `granular md-cooling`",
    })
}

/// The `fit` object of the md document.
pub(crate) fn fit_json(inp: &FitInputs<'_>, res: &Result<MdHaff, String>) -> Value {
    let note = "Enskog A = √π(1−r²)nχσ(1+3a2/16) (d = 2), (4√π/3)(1−r²)nχσ²(1+3a2/16) (d = 3), a2 van Noije–Ernst; n, χ of the mean packing fraction; compared with the homogeneous window only";
    let mut theory = json!({
        "haff_a_enskog": inp.enskog_a.map(num),
        "rate_prefactor": inp.gas.map(|g| g.rate_prefactor()),
        "note": note,
    });
    let r = match res {
        Ok(r) => r,
        Err(e) => {
            return json!({ "haff_a": Value::Null, "regime": Value::Null, "error": e, "theory": theory })
        }
    };
    let h = &r.homogeneous;
    let f = &h.fit;
    let total = h.a_total();
    let chaos = r.chaos_a(inp.dim, inp.restitution);
    theory["haff_a_md_collision_frequency"] = num(chaos);
    theory["omega_over_sqrt_t_md"] = num(r.omega_over_sqrt_t);
    theory["chaos_note"] = json!("(ζ/ω)·(ω/√T)_MD: first-Sonine ζ/ω with the van Noije–Ernst a2 times the MD's own collision frequency on the window (molecular chaos without the Enskog χ)");
    if h.window_limited {
        theory["comparison"] = json!("none: the gas departs within the first samples after the transient, so the window is not a homogeneous state");
    } else {
        theory["deviation_enskog"] = inp
            .enskog_a
            .map(|a| deviation(total, a))
            .unwrap_or(Value::Null);
        theory["deviation_md_collision_frequency"] = deviation(total, chaos);
        if let (Some(g), Some(a)) = (inp.gas, inp.enskog_a) {
            theory["factors"] = factors_json(inp, &g, r, total, a, chaos);
        }
    }
    if let (Some(g), Some(side)) = (inp.gas, inp.box_side) {
        if inp.restitution < 1.0 {
            let a2 = granular_kinetics::theory::a2_hcs_vne(inp.dim, inp.restitution);
            let lc = granular_kinetics::theory::shear_critical_length(&g, inp.restitution, a2);
            theory["shear_critical_length"] = num(lc);
            theory["box_over_critical_length"] = num(side / lc);
            theory["critical_length_note"] = json!("L_c = 2π/k⊥ of the shear mode from the linear stability of the homogeneous cooling state (granular_kinetics::theory::shear_critical_length: Brey–Dufty–Kim–Santos transport, van Noije–Ernst a2, kinetic viscosity only); a box larger than L_c holds growing shear modes");
        }
    }
    json!({
        "regime": h.regime.as_str(),
        "departure_time": h.departure_time,
        "departure_collisions_per_particle": r.departure_collisions,
        "criterion": {
            "kind": "haff-deviation",
            "threshold": h.threshold,
            "transient_collisions_per_particle": inp.options.transient,
            "min_points": inp.options.min_points,
            "description": h.criterion(),
        },
        "window_limited": h.window_limited,
        "haff_a": est(f.a),
        "haff_a_total": est(total),
        "window_systematic": num(h.window_systematic),
        "t0": est(f.t0),
        "haff_a_reduced": inp.gas.map(|g| est(Estimate::new(
            f.a.value / g.rate_prefactor(), total.stderr / g.rate_prefactor()))),
        "t_min": f.t_min,
        "t_max": f.t_max,
        "collisions_per_particle_min": r.window_collisions.0,
        "collisions_per_particle_max": r.window_collisions.1,
        "points": f.points,
        "error_kind": f.error_kind,
        "noise_rms": num(h.noise_rms),
        "late_fit": r.late.as_ref().map(|l| json!({
            "t_min": l.t_min,
            "t_max": l.t_max,
            "points": l.points,
            "temperature_exponent": est(l.exponent),
            "note": "T ∝ t^(−p) after the departure: not the homogeneous cooling state, not compared with kinetic theory (Haff: p = 2)",
        })),
        "theory": theory,
    })
}

/// The summary lines of the fit (printed by `granular md`).
pub(crate) fn summary(doc: &Value) -> Vec<String> {
    let f = &doc["fit"];
    let g = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let mut out = Vec::new();
    let Some(a) = f["haff_a"]["value"].as_f64() else {
        if let Some(e) = f["error"].as_str() {
            out.push(format!("  no Haff fit: {e}"));
        }
        return out;
    };
    let eps = 100.0 * g(&f["criterion"]["threshold"]);
    let window = format!(
        "t ∈ [{:.4e}, {:.4e}], τ ∈ [{:.1}, {:.1}], {} samples",
        g(&f["t_min"]),
        g(&f["t_max"]),
        g(&f["collisions_per_particle_min"]),
        g(&f["collisions_per_particle_max"]),
        f["points"]
    );
    if f["regime"] == "departed" {
        out.push(format!(
            "  regime: departed from Haff's law at t = {:.4e} (τ = {:.1}): no Haff law fits T to {eps:.1} % beyond it",
            g(&f["departure_time"]),
            g(&f["departure_collisions_per_particle"]),
        ));
    } else {
        out.push(format!(
            "  regime: homogeneous (Haff's law fits T to {eps:.1} % from τ = {:.1} to the end of the run)",
            g(&f["collisions_per_particle_min"]),
        ));
    }
    out.push(format!(
        "  Haff fit on the homogeneous window ({window}): A = {a:.5e} ± {:.1e} (stat.) ± {:.1e} (window), T0 = {:.4}",
        g(&f["haff_a"]["stderr"]),
        g(&f["window_systematic"]),
        g(&f["t0"]["value"]),
    ));
    let noise = g(&f["noise_rms"]);
    if noise > g(&f["criterion"]["threshold"]) / 3.0 {
        out.push(format!(
            "  note: T scatters about the fitted law by {:.2} % (rms), more than a third of the threshold: the departure time is uncertain; raise --departure-threshold or use more particles",
            100.0 * noise
        ));
    }
    let th = &f["theory"];
    if g(&th["haff_a_enskog"]) == 0.0 {
        out.push("  r = 1: no cooling, nothing to compare with Haff's law".into());
    } else if f["window_limited"] == true {
        out.push(
            "  not compared with kinetic theory: the gas departs within the first samples after the transient".into(),
        );
    } else {
        let cmp = |name: &str, v: &Value, dev: &Value| -> String {
            format!(
                "{name} {:.5e} ({:+.1} %)",
                g(v),
                100.0 * g(&dev["relative"]),
            )
        };
        out.push(format!(
            "    vs approximate theory (first Sonine order): {}; {}",
            cmp("Enskog", &th["haff_a_enskog"], &th["deviation_enskog"]),
            cmp(
                "(ζ/ω)·ω_MD",
                &th["haff_a_md_collision_frequency"],
                &th["deviation_md_collision_frequency"]
            ),
        ));
        if let Some(fa) = th["factors"].as_object() {
            out.push(format!(
                "    the two factors: collision frequency {:+.1} % (against Enskog's χ), loss per collision {:+.1} ± {:.1} % (against molecular chaos, van Noije–Ernst a2); `granular md-cooling` measures their causes",
                100.0 * g(&fa["collision_frequency"]),
                100.0 * g(&fa["loss_per_collision"]),
                100.0 * g(&fa["loss_per_collision_stderr"]),
            ));
        }
    }
    if let Some(x) = th["box_over_critical_length"].as_f64() {
        let lc = g(&th["shear_critical_length"]);
        if x > 1.0 {
            out.push(format!(
                "  warning: the box is {x:.1} × L_c (L_c = {lc:.1} from the shear mode's linear stability): shear modes grow, the homogeneous window is short and the flow-mode energy lowers A below Enskog (a box below L_c: fewer particles or a higher r)"
            ));
        } else {
            out.push(format!(
                "  box L = {x:.2} × L_c (L_c = {lc:.1} from the shear mode's linear stability): no growing shear mode"
            ));
        }
    }
    if let Some(l) = f["late_fit"].as_object() {
        out.push(format!(
            "  late regime (t ∈ [{:.4e}, {:.4e}], not the homogeneous cooling state, not compared with theory): T ∝ t^-p, p = {:.3} ± {:.3}",
            g(&l["t_min"]),
            g(&l["t_max"]),
            g(&l["temperature_exponent"]["value"]),
            g(&l["temperature_exponent"]["stderr"]),
        ));
    }
    out
}

/// The T(t) figure: the trace, the Haff fit on the homogeneous window (and
/// its extrapolation), Enskog theory through the fitted T0, and the
/// departure time as a vertical line.
pub(crate) fn figure(inp: &FitInputs<'_>, res: &Result<MdHaff, String>, title: &str) -> Figure {
    let pts: Vec<(f64, f64)> = inp
        .trace
        .samples
        .iter()
        .filter(|s| s.t > 0.0 && s.temperature > 0.0)
        .map(|s| (s.t, s.temperature))
        .collect();
    let mut series = vec![Series::points("MD T(t)", pts.clone())];
    if let Ok(r) = res {
        let f = &r.homogeneous.fit;
        let (t_lo, t_hi) = (
            pts.first().map_or(1.0, |p| p.0),
            pts.last().map_or(1.0, |p| p.0),
        );
        let curve = |a: f64, lo: f64, hi: f64| -> Vec<(f64, f64)> {
            (0..=120)
                .map(|k| {
                    let t = lo * (hi / lo).powf(k as f64 / 120.0);
                    (
                        t,
                        granular_kinetics::theory::haff_temperature(t, f.t0.value, a),
                    )
                })
                .collect()
        };
        series.push(Series::line(
            format!("Haff fit on the homogeneous window, A = {:.4e}", f.a.value),
            curve(f.a.value, f.t_min.max(t_lo), f.t_max),
        ));
        if r.homogeneous.departure_time.is_some() {
            series.push(Series::line(
                "the same law extrapolated",
                curve(f.a.value, f.t_max, t_hi),
            ));
        }
        if let Some(a) = inp.enskog_a {
            series.push(Series::line(
                format!("Enskog theory A = {a:.4e} (same T0)"),
                curve(a, t_lo, t_hi),
            ));
        }
        if let Some(td) = r.homogeneous.departure_time {
            let (lo, hi) = pts.iter().fold((f64::INFINITY, 0.0f64), |(l, h), p| {
                (l.min(p.1), h.max(p.1))
            });
            series.push(Series::line(
                format!(
                    "departure t = {td:.3e} (|T/T_Haff − 1| > {})",
                    r.homogeneous.threshold
                ),
                vec![(td, lo), (td, hi)],
            ));
        }
    }
    // the residual panel: T/T_Haff − 1 of the homogeneous-window law
    let residuals = match res {
        Ok(r) => {
            let f = &r.homogeneous.fit;
            vec![Series::points(
                "T/T_Haff − 1",
                pts.iter()
                    .map(|&(t, temp)| {
                        let th =
                            granular_kinetics::theory::haff_temperature(t, f.t0.value, f.a.value);
                        (t, temp / th - 1.0)
                    })
                    .collect(),
            )]
        }
        Err(_) => Vec::new(),
    };
    Figure {
        file: String::new(),
        title: title.into(),
        x_label: "t".into(),
        y_label: "T".into(),
        log_x: true,
        log_y: true,
        series,
        residuals,
        residual_label: "T/T_Haff − 1".into(),
    }
}
