//! End-to-end checks of `granular cool` through the binary: bad input is
//! refused with exit code 2 and a message naming the parameter (never a
//! panic), and the JSON document does not depend on the thread count.

use std::process::Command;

fn granular(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_granular"))
        .args(args)
        .output()
        .expect("run granular")
}

#[test]
fn cool_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/dir/out.json");
    let missing = missing.to_str().unwrap();
    // (arguments, a word the error message must contain)
    let cases: &[(&[&str], &str)] = &[
        (&["--restitution", "0"], "restitution"),
        (&["--restitution", "-0.5"], "restitution"),
        (&["--restitution", "1.5"], "restitution"),
        (&["--restitution", "nan"], "restitution"),
        (&["--restitution", "inf"], "restitution"),
        (&["--particles", "1"], "particles"),
        (&["--particles", "0"], "particles"),
        (&["--packing-fraction", "0.95"], "packing-fraction"),
        (
            &["--dim", "3", "--packing-fraction", "0.75"],
            "packing-fraction",
        ),
        (&["--packing-fraction", "-0.1"], "packing-fraction"),
        (&["--packing-fraction", "nan"], "packing-fraction"),
        (&["--dim", "4"], "dim"),
        (&["--dim", "1"], "dim"),
        (&["--density", "0"], "density"),
        (&["--density", "nan"], "density"),
        (&["--diameter", "-1"], "diameter"),
        (&["--mass", "0"], "mass"),
        (&["--t-end", "-1"], "t-end"),
        (&["--t-end", "nan"], "t-end"),
        (&["--collisions", "-5"], "collisions"),
        (&["--collisions", "0"], "collisions"),
        (&["--t-end", "1", "--collisions", "2"], "collisions"),
        (&["--samples", "0"], "samples"),
        (&["--replicas", "0"], "replicas"),
        (&["--threads", "0"], "threads"),
        (&["--v0", "0", "--init", "uniform"], "v0"),
        (&["--temperature", "-1"], "temperature"),
        (&["--fit-start", "2", "--fit-end", "1"], "fit-end"),
        (&["--model", "soft"], "model"),
        (&["--init", "gaussian"], "init"),
        (&["--no-such-flag"], "no-such-flag"),
        (&["--particles", "abc"], "particles"),
        (&["--json", missing], "json"),
        (&["--csv", "/"], "csv"),
        (
            &[
                "--particles",
                "1000000000",
                "--replicas",
                "64",
                "--threads",
                "64",
            ],
            "memory",
        ),
    ];
    for (args, word) in cases {
        let mut all = vec!["cool"];
        all.extend_from_slice(args);
        let out = granular(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: exit {:?}, stderr {err}",
            out.status.code()
        );
        assert!(
            err.contains(word),
            "{args:?}: message does not name {word}: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: panic: {err}");
    }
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
