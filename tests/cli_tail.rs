//! End-to-end checks of `granular tail` through the binary: bad input is
//! refused with exit code 2 and a message naming the parameter (never a
//! panic, exit 101), the JSON document has the documented shape and does not
//! depend on the thread count, and the plot is written.

use std::process::Command;

fn granular(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_granular"))
        .args(args)
        .output()
        .expect("run granular")
}

#[test]
fn tail_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/dir/out.json");
    let missing = missing.to_str().unwrap();
    let pdf = dir.path().join("phi.pdf");
    let pdf = pdf.to_str().unwrap();
    let missing_png = dir.path().join("no/such/dir/phi.png");
    let missing_png = missing_png.to_str().unwrap();
    // (arguments, a word the error message must contain)
    let cases: &[(&[&str], &str)] = &[
        (&["--restitution", "0"], "restitution"),
        (&["--restitution", "-0.5"], "restitution"),
        (&["--restitution", "1.5"], "restitution"),
        (&["--restitution", "nan"], "restitution"),
        (&["--restitution", "abc"], "restitution"),
        (&["--dim", "4"], "dim"),
        (&["--dim", "1"], "dim"),
        (&["--dim", "-3"], "dim"),
        (&["--model", "soft"], "model"),
        (&["--drive", "shaken"], "drive"),
        (&["--particles", "10"], "particles"),
        (&["--particles", "-5"], "particles"),
        (&["--replicas", "0"], "replicas"),
        (&["--threads", "0"], "threads"),
        (&["--collisions", "0"], "collisions"),
        (&["--collisions", "-5"], "collisions"),
        (&["--collisions", "nan"], "collisions"),
        (&["--collisions", "10"], "collisions"),
        (&["--warmup", "-1"], "warmup"),
        (&["--warmup", "inf"], "warmup"),
        (&["--snapshot-interval", "0"], "snapshot-interval"),
        (&["--blocks", "1"], "blocks"),
        // the deep-tail sampler's flags
        (&["--deep", "--depth", "2"], "depth"),
        (&["--deep", "--depth", "nan"], "depth"),
        (&["--deep", "--tracers", "0"], "tracers"),
        (&["--deep", "--levels", "5,3"], "levels"),
        (&["--deep", "--levels", "x"], "levels"),
        (&["--deep", "--split", "1"], "split"),
        (&["--deep", "--partner-z", "-1"], "partner-z"),
        (&["--deep", "--deep-pilot", "-1"], "deep-pilot"),
        (&["--deep", "--deep-warmup", "-1"], "deep-warmup"),
        (&["--depth", "1e-10"], "--deep"),
        (
            &["--model", "maxwell", "--deep", "--tracers", "100000"],
            "tracers",
        ),
        (&["--bin-width", "0"], "bin-width"),
        (&["--bin-width", "nan"], "bin-width"),
        (&["--z-min", "-1"], "z-min"),
        (&["--z-max", "nan"], "z-max"),
        (&["--z-min", "5", "--z-max", "2"], "z-max"),
        (&["--xi0-squared", "1"], "xi0-squared"),
        (
            &["--drive", "white-noise", "--xi0-squared", "-1"],
            "xi0-squared",
        ),
        (
            &["--drive", "white-noise", "--xi0-squared", "0"],
            "xi0-squared",
        ),
        (
            &["--drive", "white-noise", "--kick-interval", "2"],
            "kick-interval",
        ),
        (
            &["--drive", "white-noise", "--kick-interval", "0"],
            "kick-interval",
        ),
        (&["--packing-fraction", "0.9"], "packing-fraction"),
        (&["--packing-fraction", "-0.1"], "packing-fraction"),
        (&["--density", "0"], "density"),
        (&["--diameter", "-1"], "diameter"),
        (&["--mass", "0"], "mass"),
        (&["--temperature", "0"], "temperature"),
        (&["--seed", "-1"], "seed"),
        (&["--no-such-flag"], "no-such-flag"),
        (&["--json", missing], "json"),
        (&["--csv", "/"], "csv"),
        (&["--plot", pdf], "plot"),
        (&["--plot", missing_png], "plot"),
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
        let mut all = vec!["tail"];
        all.extend_from_slice(args);
        let out = granular(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_ne!(out.status.code(), Some(101), "{args:?}: panic: {err}");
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
fn tail_json_is_thread_independent_and_complete() {
    let dir = tempfile::tempdir().unwrap();
    let mut docs = Vec::new();
    for threads in ["1", "2", "4"] {
        let p = dir.path().join(format!("t{threads}.json"));
        let mut args = vec![
            "tail",
            "--particles",
            "3000",
            "--replicas",
            "3",
            "--collisions",
            "100",
            "--warmup",
            "10",
            "--seed",
            "5",
            "--quiet",
            "--threads",
            threads,
            "--json",
            p.to_str().unwrap(),
        ];
        let csv = dir.path().join("phi.csv");
        let png = dir.path().join("phi.png");
        let svg = dir.path().join("phi.svg");
        if threads == "1" {
            args.extend_from_slice(&["--csv", csv.to_str().unwrap()]);
            args.extend_from_slice(&["--plot", png.to_str().unwrap()]);
        } else {
            args.extend_from_slice(&["--plot", svg.to_str().unwrap()]);
        }
        let out = granular(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        if threads == "1" {
            let c = std::fs::read_to_string(&csv).unwrap();
            // after the three `#` provenance lines, the column names
            assert!(c.lines().take(3).all(|l| l.starts_with("# ")), "{c}");
            assert!(c
                .lines()
                .nth(3)
                .unwrap()
                .starts_with("z_lo,z_hi,z,count,phi,stderr"));
            assert!(c.lines().count() > 20);
            let b = std::fs::read(&png).unwrap();
            assert_eq!(&b[1..4], b"PNG");
        } else {
            let s = std::fs::read_to_string(&svg).unwrap();
            assert!(s.contains("<svg"));
        }
        docs.push(without_timing(&p));
    }
    assert_eq!(docs[0], docs[1]);
    assert_eq!(docs[0], docs[2]);
    let d = &docs[0];
    assert_eq!(d["command"], "tail");
    assert!(d["version"].is_string());
    assert_eq!(d["parameters"]["seed"], 5);
    assert_eq!(d["parameters"]["dim"], 3);
    assert_eq!(d["parameters"]["restitution"], 0.5);
    assert_eq!(d["parameters"]["model"], "hard-sphere");
    assert_eq!(d["parameters"]["drive"], "none");
    for k in ["collisions", "collisions_per_particle", "snapshots"] {
        assert!(d["samples"][k].is_number(), "samples.{k}");
    }
    assert_eq!(d["samples"]["snapshots"], 3 * 101);
    for key in ["a2", "a3", "haff_a", "zeta_over_omega", "temperature"] {
        assert!(
            d[key]["value"].is_f64() && d[key]["stderr"].is_f64(),
            "{key}"
        );
    }
    let t = &d["tail"];
    assert!(t["z_min"].is_f64() && t["z_max"].is_f64());
    assert!(t["slope"]["value"].is_f64() && t["slope"]["stderr"].is_f64());
    assert!(t["exponent"]["value"].is_null()); // hard spheres: no power law
    let phi = d["phi"].as_array().unwrap();
    assert!(phi.len() > 20);
    for k in ["z", "phi", "stderr"] {
        assert!(phi[10][k].is_f64(), "phi.{k}");
    }
    for k in ["a2_vne", "a2", "haff_a", "tail_slope"] {
        assert!(d["theory"][k].is_f64(), "theory.{k}");
    }
    assert!(d["theory"]["tail_exponent"].is_null());
    // A agrees with the theory formula at the measured a2 (4σ, tiny run)
    let a = d["haff_a"]["value"].as_f64().unwrap();
    let s = d["haff_a"]["stderr"].as_f64().unwrap();
    let th = d["theory"]["haff_a"].as_f64().unwrap();
    assert!((a - th).abs() < 4.0 * s + 1e-3, "A = {a} ± {s} vs {th}");
}

#[test]
fn tail_maxwell_and_white_noise_run() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.json");
    let out = granular(&[
        "tail",
        "--model",
        "maxwell",
        "--restitution",
        "0.3",
        "--particles",
        "4000",
        "--replicas",
        "2",
        "--collisions",
        "200",
        "--quiet",
        "--json",
        p.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let d: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    assert!(d["tail"]["exponent"]["value"].is_f64());
    assert!(d["theory"]["tail_exponent"].is_f64());
    assert!(d["haff_a"]["value"].is_null());
    let out = granular(&[
        "tail",
        "--drive",
        "white-noise",
        "--restitution",
        "0.8",
        "--particles",
        "4000",
        "--replicas",
        "2",
        "--collisions",
        "100",
        "--quiet",
        "--json",
        p.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let d: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    let t = d["temperature"]["value"].as_f64().unwrap();
    assert!((t - 1.0).abs() < 0.05, "steady T = {t}");
    assert!(d["zeta_t"]["value"].is_f64());
    assert_eq!(d["parameters"]["drive"], "white-noise");
}

/// The throughput of a deep run names the tracers' work: the candidates per
/// second of wall-clock time are the counters' total over the run's wall
/// time (an identity of the document), and null without `--deep`.
#[test]
fn deep_timing_counts_the_tracer_candidates() {
    let dir = tempfile::tempdir().unwrap();
    let read = |name: &str, extra: &[&str]| -> serde_json::Value {
        let json = dir.path().join(name);
        let mut args = vec![
            "tail",
            "--particles",
            "3000",
            "--replicas",
            "2",
            "--collisions",
            "60",
            "--warmup",
            "10",
            "--quiet",
            "--json",
            json.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let out = granular(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
    };
    let deep = read(
        "deep.json",
        &[
            "--deep",
            "--depth",
            "1e-8",
            "--tracers",
            "100",
            "--deep-pilot",
            "5",
        ],
    );
    let t = &deep["timing"];
    let candidates = deep["deep"]["tracers"]["counters"]["candidates"]
        .as_f64()
        .unwrap();
    let rate = t["tracer_candidates_per_second"].as_f64().unwrap();
    assert!(candidates > 0.0);
    assert!(
        (rate * t["wall_seconds"].as_f64().unwrap() / candidates - 1.0).abs() < 1e-12,
        "{t}"
    );
    let direct = read("direct.json", &[]);
    assert!(direct["timing"]["tracer_candidates_per_second"].is_null());
}
