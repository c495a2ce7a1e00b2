//! End-to-end checks of `granular md` and `granular bench md` through the
//! binary: bad input exits with code 2 naming the flag; a small run writes
//! the JSON document (schema of the guide's reference/md.md), the CSV trace and snapshots;
//! same seed, same document.

mod common;
use common::{assert_rejected, granular, run_json};

#[test]
fn md_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/dir/out.json");
    let missing = missing.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--restitution", "0"], "restitution"),
        (&["--restitution", "-0.5"], "restitution"),
        (&["--restitution", "1.5"], "restitution"),
        (&["--restitution", "nan"], "restitution"),
        (&["--particles", "0"], "particles"),
        (&["--packing-fraction", "0.9"], "packing-fraction"),
        (&["--packing-fraction", "-0.1"], "packing-fraction"),
        (&["--container-radius", "-3"], "container-radius"),
        (
            &["--container", "box", "--container-radius", "30"],
            "container-radius",
        ),
        (&["--radius", "0"], "radius"),
        // once refused as the derived `box-side = inf`
        (&["--radius", "1e200"], "radius"),
        (&["--tc", "-1"], "tc"),
        (
            &["--wall", "thermal", "--wall-temperature", "0"],
            "wall-temperature",
        ),
        (&["--t-end", "-1"], "t-end"),
        (&["--collisions", "0"], "collisions"),
        (&["--samples", "0"], "samples"),
        // once allocated up front (16 TB: an abort)
        (&["--samples", "1000000000000"], "samples"),
        (&["--dim", "4"], "dim"),
        (&["--snapshot", "x.gif"], "snapshot"),
        (&["--top-fraction", "2"], "top-fraction"),
        (&["--json", missing], "json"),
        (&["--departure-threshold", "0"], "departure-threshold"),
        (&["--departure-threshold", "1.5"], "departure-threshold"),
        (&["--fit-transient", "-1"], "fit-transient"),
        (&["--plot", "t.gif"], "plot"),
    ];
    assert_rejected(&["md", "--particles", "200"], cases);
}

#[test]
fn md_writes_documents() {
    let dir = tempfile::tempdir().unwrap();
    let p = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    let (json, csv, png, svg) = (p("md.json"), p("md.csv"), p("md.png"), p("md.svg"));
    let args = [
        "md",
        "--particles",
        "500",
        "--container-radius",
        "45",
        "--restitution",
        "0.9",
        "--collisions",
        "20",
        "--samples",
        "20",
        "--snapshot-window",
        "5",
        "--seed",
        "3",
    ];
    let mut a = args.to_vec();
    a.extend(["--json", &json, "--csv", &csv, "--snapshot", &png]);
    let out = granular(&a);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(doc["command"], "md");
    assert_eq!(doc["parameters"]["particles"], 500);
    assert_eq!(doc["trace"].as_array().unwrap().len(), 21);
    assert!(doc["fit"]["haff_a"]["value"].as_f64().unwrap() > 0.0);
    assert_eq!(doc["collision_concentration"]["top_fraction"], 0.05);
    let share = doc["collision_concentration"]["share"].as_f64().unwrap();
    assert!(share > 0.05 && share < 1.0);
    assert_eq!(doc["collapse"]["detected"], false);
    assert_eq!(doc["radial_profile"].as_array().unwrap().len(), 20);
    assert!(std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .nth(3)
        .unwrap()
        .starts_with("t,temperature"));
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    // same seed, same physics (apart from timing); SVG snapshot
    let json2 = p("md2.json");
    let mut a = args.to_vec();
    a.extend(["--json", &json2, "--snapshot", &svg]);
    assert!(granular(&a).status.success());
    let doc2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json2).unwrap()).unwrap();
    for k in [
        "trace",
        "fit",
        "collisions",
        "events",
        "counters",
        "collision_concentration",
    ] {
        assert_eq!(doc[k], doc2[k], "{k}");
    }
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
}

/// The clustering run of issue 16 (seed 1): N = 20000 disks, η = 0.1,
/// r = 0.8, 500 collisions per particle, a box ≈ 10 critical shear lengths
/// wide. The run leaves the homogeneous cooling state after ≈ 19 collisions
/// per particle; the Haff fit must use the homogeneous window only, and the
/// late regime must carry no comparison with theory.
#[test]
fn md_clustering_run_fits_the_homogeneous_window_only() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("t.png");
    let doc = run_json(&[
        "md",
        "--container",
        "box",
        "--particles",
        "20000",
        "--packing-fraction",
        "0.1",
        "--restitution",
        "0.8",
        "--collisions",
        "500",
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    let f = &doc["fit"];
    assert_eq!(f["regime"], "departed");
    assert_eq!(f["window_limited"], false);
    let td = f["departure_time"].as_f64().unwrap();
    let tau_d = f["departure_collisions_per_particle"].as_f64().unwrap();
    assert!((10.0..40.0).contains(&tau_d), "departure at τ = {tau_d}");
    assert!(f["t_max"].as_f64().unwrap() < td);
    assert_eq!(f["criterion"]["threshold"], 0.02);
    assert!(f["criterion"]["description"]
        .as_str()
        .unwrap()
        .contains("0.02"));
    // the window ends before the departure; the A of the window is within
    // 10 % of Enskog theory (it is 7.7 % below: the box is ≈ 10 L_c wide and
    // the shear modes lower the cooling rate from the start), whereas a fit
    // over the rest of the run — what `md` did before — is 85 % below
    let enskog = f["theory"]["haff_a_enskog"].as_f64().unwrap();
    let a = f["haff_a"]["value"].as_f64().unwrap();
    assert!((a / enskog - 1.0).abs() < 0.10, "A = {a}, Enskog {enskog}");
    let (t, temp): (Vec<f64>, Vec<f64>) = doc["trace"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["collisions_per_particle"].as_f64().unwrap() >= 5.0)
        .map(|s| (s["t"].as_f64().unwrap(), s["temperature"].as_f64().unwrap()))
        .unzip();
    let whole = granular::similarity::fit_haff(
        &granular::similarity::HaffTrace::new(t, temp).unwrap(),
        &granular::similarity::HaffOptions {
            start: granular::similarity::haff::FitStart::At(0.0),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        (whole.a.value / enskog - 1.0).abs() > 0.5,
        "control: a whole-run fit {} would be close to theory",
        whole.a.value
    );
    // the comparison is stated on the window: deviations in % and σ
    let dev = &f["theory"]["deviation_enskog"];
    assert!((dev["relative"].as_f64().unwrap() - (a / enskog - 1.0)).abs() < 1e-9);
    assert!(
        f["haff_a_total"]["stderr"].as_f64().unwrap() >= f["haff_a"]["stderr"].as_f64().unwrap()
    );
    // the measured cause (issue 23): on the window the flow modes hold
    // f = 4.8 ± 0.8 % of the energy (seed 1), more than 3σ above 0 — which
    // rejects "no flow: the deficit is a failure of molecular chaos or of
    // the fit" —, A/A_E(measured a2) = 0.923 ± 0.014 is more than 3σ below 1
    // while the residual after (1 − f)^(3/2) is within 3σ of 1, and the
    // summary's sentence names the flow modes
    let c = &f["theory"]["causes"];
    let v = |x: &serde_json::Value| (x["value"].as_f64().unwrap(), x["stderr"].as_f64().unwrap());
    let (flow, flow_se) = v(&c["flow"]);
    assert!(
        flow > 3.0 * flow_se,
        "f = {flow} ± {flow_se}: no flow measured"
    );
    let (ratio, ratio_se) = v(&c["ratio"]);
    assert!(1.0 - ratio > 3.0 * ratio_se, "A/A_E = {ratio} ± {ratio_se}");
    let (res, res_se) = v(&c["residual"]);
    assert!(
        (res - 1.0).abs() < 3.0 * res_se,
        "residual {res} ± {res_se}"
    );
    let (fw, fl) = (v(&c["frequency"]).0, v(&c["loss"]).0);
    assert!((fw * fl / ratio - 1.0).abs() < 1e-12, "F_ω·F_loss ≠ A/A_E");
    assert!(c["cause"].as_str().unwrap().contains("flow modes"));
    // the late regime: labelled, own window after the departure, no theory
    let late = f["late_fit"].as_object().unwrap();
    assert!(late["t_min"].as_f64().unwrap() >= td);
    let p = late["temperature_exponent"]["value"].as_f64().unwrap();
    assert!(
        p > 0.5 && p < 1.9,
        "late T ∝ t^-{p}: slower than Haff's t^-2"
    );
    assert!(!late
        .keys()
        .any(|k| k.contains("theory") || k.contains("enskog")));
}

/// A homogeneous run (N = 2000, r = 0.99, box ≈ 0.7 L_c): no departure,
/// and the A of the whole window agrees with Enskog theory within
/// 3σ (total error) + 1 % (Henderson χ and velocity correlations at η = 0.1);
/// the r = 0.988 theory (A 20 % higher) is rejected by the same tolerance.
#[test]
fn md_homogeneous_run_agrees_with_enskog() {
    let doc = run_json(&[
        "md",
        "--container",
        "box",
        "--particles",
        "2000",
        "--packing-fraction",
        "0.1",
        "--restitution",
        "0.99",
        "--init",
        "maxwell",
        "--temperature",
        "1",
        "--collisions",
        "100",
    ]);
    let f = &doc["fit"];
    assert_eq!(f["regime"], "homogeneous");
    assert!(f["departure_time"].is_null());
    assert!(f["late_fit"].is_null());
    assert_eq!(f["window_systematic"], 0.0);
    let a = f["haff_a_total"]["value"].as_f64().unwrap();
    let se = f["haff_a_total"]["stderr"].as_f64().unwrap();
    let enskog = f["theory"]["haff_a_enskog"].as_f64().unwrap();
    let tol = 3.0 * se + 0.01 * enskog;
    assert!((a - enskog).abs() <= tol, "A = {a} ± {se}, Enskog {enskog}");
    let wrong = enskog * (1.0 - 0.988f64.powi(2)) / (1.0 - 0.99f64.powi(2));
    assert!((a - wrong).abs() > tol, "r = 0.988 theory admitted");
    let chaos = f["theory"]["haff_a_md_collision_frequency"]
        .as_f64()
        .unwrap();
    assert!((a - chaos).abs() <= tol, "A = {a}, (ζ/ω)ω_MD = {chaos}");
    // below L_c the measured cause is none: A/A_E(measured a2) = 0.996 ±
    // 0.004 and f = 0.1 ± 0.1 % (within 3σ + 0.2 % of 0; rejects the 4.8 %
    // of the box of 10 L_c above)
    let c = &f["theory"]["causes"];
    assert!(c["cause"]
        .as_str()
        .unwrap()
        .starts_with("A agrees with Enskog"));
    let flow = c["flow"]["value"].as_f64().unwrap();
    let flow_se = c["flow"]["stderr"].as_f64().unwrap();
    assert!(
        flow.abs() < 3.0 * flow_se + 0.002,
        "f = {flow} ± {flow_se} below L_c"
    );
}

#[test]
fn md_reports_collapse() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("c.json");
    let out = granular(&[
        "md",
        "--container",
        "box",
        "--particles",
        "1000",
        "--packing-fraction",
        "0.5",
        "--radius",
        "0.5",
        "--restitution",
        "0.5",
        "--tc",
        "0",
        "--collisions",
        "1000",
        "--seed",
        "3",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(doc["collapse"]["detected"], true);
    assert!(String::from_utf8_lossy(&out.stderr).contains("collapse"));
}

#[test]
fn bench_md_json() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("b.json");
    let out = granular(&[
        "bench",
        "md",
        "--dim",
        "2",
        "--particles",
        "1000",
        "--collisions",
        "100000",
        "--repeat",
        "2",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(doc["command"], "bench md");
    for k in [
        "collisions_per_second",
        "events_per_second",
        "bytes_per_particle",
    ] {
        assert!(doc[k].as_f64().unwrap() > 0.0, "{k}");
    }
    // the median of the segments' rates lies within their range
    let rates: Vec<f64> = doc["segment_rates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(rates.len(), 2);
    let m = doc["median_rate"].as_f64().unwrap();
    assert!(rates.iter().all(|&x| x > 0.0));
    assert!((m - 0.5 * (rates[0] + rates[1])).abs() <= 1e-9 * m);
}
