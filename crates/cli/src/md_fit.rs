//! The Haff analysis of `granular md`: the homogeneous window, the regime,
//! the comparison with kinetic theory on that window only, the late regime
//! (labelled, never compared with theory).

use crate::common::{est, num};
use granular_kinetics::GasProperties;
use granular_md::observe::TemperatureTrace;
use granular_md::Wall;
use granular_similarity::Estimate;
use granular_studies::md_haff::{md_haff, MdHaff, MdHaffOptions};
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
