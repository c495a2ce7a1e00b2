//! End-to-end checks of `granular cool` through the binary: the JSON
//! document is complete and does not depend on the thread count. (Bad input
//! for every command: tests/cli_bad_input.rs.)

use std::process::Command;

fn granular(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_granular"))
        .args(args)
        .output()
        .expect("run granular")
}

fn without_timing(path: &std::path::Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("timing");
    v
}

#[test]
fn cool_json_is_thread_independent_and_complete() {
    let dir = tempfile::tempdir().unwrap();
    let mut docs = Vec::new();
    for threads in ["1", "2", "4"] {
        let p = dir.path().join(format!("t{threads}.json"));
        let out = granular(&[
            "cool",
            "--dim",
            "3",
            "--particles",
            "3000",
            "--replicas",
            "4",
            "--collisions",
            "10",
            "--samples",
            "20",
            "--seed",
            "5",
            "--threads",
            threads,
            "--json",
            p.to_str().unwrap(),
            "--csv",
            dir.path().join("t.csv").to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        docs.push(without_timing(&p));
    }
    assert_eq!(docs[0], docs[1]);
    assert_eq!(docs[0], docs[2]);
    let d = &docs[0];
    assert_eq!(d["command"], "cool");
    for key in ["haff_a", "t0_temperature"] {
        assert!(
            d["fit"][key]["value"].is_f64() && d["fit"][key]["stderr"].is_f64(),
            "{key}"
        );
    }
    assert!(d["fit"]["t_min"].is_f64() && d["fit"]["t_max"].is_f64());
    assert!(d["theory"]["haff_a"].is_f64() && d["theory"]["a2"].is_f64());
    assert_eq!(d["parameters"]["seed"], 5);
    let trace = d["trace"].as_array().unwrap();
    assert_eq!(trace.len(), 21);
    for k in ["t", "collisions_per_particle", "temperature", "a2"] {
        assert!(trace[3][k].is_f64(), "{k}");
    }
}

/// A long run: samples equally spaced in collisions put the automatic
/// window's start at t ≈ 5·10³, where T^{−1/2} ≈ 900 ≫ T0^{−1/2} ≈ 1, so the
/// intercept is not resolved. The run used to end with exit code 3 ("fitted
/// T0^(-1/2) ≤ 0: the trace does not follow Haff's law") although its A was
/// sharp; now A is reported and T0 is `null` with the intercept's error.
#[test]
fn a_long_run_reports_a_when_t0_is_not_resolved() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("c.json");
    let out = granular(&[
        "cool",
        "--particles",
        "20000",
        "--collisions",
        "300",
        "--json",
        p.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("T0 not resolved"), "{stdout}");
    let v = without_timing(&p);
    let fit = &v["fit"];
    assert!(fit["t0_temperature"]["value"].is_null(), "{fit}");
    let b0 = fit["t0_inv_sqrt"]["value"].as_f64().unwrap();
    let sb0 = fit["t0_inv_sqrt"]["stderr"].as_f64().unwrap();
    // the intercept's error is the extrapolation's, not zero; and the true
    // b0 ≈ 1 lies within it (4.5σ: Student's t at 3 dof)
    assert!(sb0 > 0.05, "b0 = {b0} ± {sb0}");
    assert!((b0 - 1.0).abs() < 4.5 * sb0, "b0 = {b0} ± {sb0}");
    // A against the first-Sonine value with the measured a2, a3 (approximate
    // theory: relative; measured +0.08 %). The tolerance of 0.5 % rejects the
    // Haff constant without the a2 correction (1 + 3a2/16 = 0.9943 at the
    // measured a2 ≈ −0.030: −0.57 %).
    let a = fit["haff_a"]["value"].as_f64().unwrap();
    let a_th = v["theory"]["haff_a"].as_f64().unwrap();
    assert!((a / a_th - 1.0).abs() < 0.005, "A = {a}, Sonine {a_th}");
}
