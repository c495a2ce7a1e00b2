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
