//! Bad input, for every command, in one table: each case must exit with
//! code 2 and a message naming the parameter (or the file), never panic
//! (exit 101), never hang. Plus a property test over numeric arguments.

use proptest::prelude::*;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Runs the binary with a time limit; returns (exit code, stderr).
fn run(args: &[&str]) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_granular"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run granular");
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            use std::io::Read;
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut err)
                .unwrap();
            return (status.code(), err);
        }
        if start.elapsed() > Duration::from_secs(30) {
            child.kill().unwrap();
            panic!("{args:?}: still running after 30 s (bad input must be refused up front)");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn every_command_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/dir/out.json");
    let missing = missing.to_str().unwrap().to_string();
    let garbage = dir.path().join("garbage.ck");
    std::fs::write(&garbage, b"{\"format\": \"something else\"}\n{}").unwrap();
    let garbage = garbage.to_str().unwrap().to_string();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    // (command line, a word the error message must contain)
    let cases: Vec<(Vec<String>, &str)> = vec![
        // ---- cool
        (s(&["cool", "--restitution", "0"]), "restitution"),
        (s(&["cool", "--restitution", "-0.5"]), "restitution"),
        (s(&["cool", "--restitution", "1.5"]), "restitution"),
        (s(&["cool", "--restitution", "nan"]), "restitution"),
        (s(&["cool", "--restitution", "inf"]), "restitution"),
        (s(&["cool", "--restitution", ""]), "restitution"),
        (s(&["cool", "--particles", "1"]), "particles"),
        (s(&["cool", "--particles", "0"]), "particles"),
        (s(&["cool", "--particles", "-3"]), "particles"),
        (s(&["cool", "--particles", "abc"]), "particles"),
        (
            s(&["cool", "--particles", "99999999999999999999999"]),
            "particles",
        ),
        (
            s(&["cool", "--packing-fraction", "0.95"]),
            "packing-fraction",
        ),
        (
            s(&["cool", "--dim", "3", "--packing-fraction", "0.75"]),
            "packing-fraction",
        ),
        (
            s(&["cool", "--packing-fraction", "-0.1"]),
            "packing-fraction",
        ),
        (
            s(&["cool", "--packing-fraction", "nan"]),
            "packing-fraction",
        ),
        (s(&["cool", "--dim", "4"]), "dim"),
        (s(&["cool", "--dim", "1"]), "dim"),
        (s(&["cool", "--density", "0"]), "density"),
        (s(&["cool", "--density", "nan"]), "density"),
        (s(&["cool", "--diameter", "-1"]), "diameter"),
        (s(&["cool", "--mass", "0"]), "mass"),
        (s(&["cool", "--t-end", "-1"]), "t-end"),
        (s(&["cool", "--t-end", "nan"]), "t-end"),
        (s(&["cool", "--collisions", "-5"]), "collisions"),
        (s(&["cool", "--collisions", "0"]), "collisions"),
        (s(&["cool", "--collisions", "1e300"]), "collisions"),
        (
            s(&["cool", "--t-end", "1", "--collisions", "2"]),
            "collisions",
        ),
        (s(&["cool", "--samples", "0"]), "samples"),
        (s(&["cool", "--replicas", "0"]), "replicas"),
        (s(&["cool", "--threads", "0"]), "threads"),
        (s(&["cool", "--v0", "0", "--init", "uniform"]), "v0"),
        (s(&["cool", "--temperature", "-1"]), "temperature"),
        (
            s(&["cool", "--fit-start", "2", "--fit-end", "1"]),
            "fit-end",
        ),
        (s(&["cool", "--fit-start", "-2"]), "fit-start"),
        (s(&["cool", "--model", "soft"]), "model"),
        (s(&["cool", "--init", "gaussian"]), "init"),
        (s(&["cool", "--clock", "sundial"]), "clock"),
        (s(&["cool", "--no-such-flag"]), "no-such-flag"),
        (s(&["cool", "--json", &missing]), "json"),
        (s(&["cool", "--csv", "/"]), "csv"),
        (s(&["cool", "--checkpoint", &missing]), "checkpoint"),
        (s(&["cool", "--checkpoint-every", "5"]), "checkpoint"),
        (
            s(&[
                "cool",
                "--checkpoint",
                "/tmp/x.ck",
                "--checkpoint-every",
                "-1",
            ]),
            "checkpoint-every",
        ),
        (
            s(&[
                "cool",
                "--particles",
                "1000000000",
                "--replicas",
                "64",
                "--threads",
                "64",
            ]),
            "memory",
        ),
        // ---- tail
        (s(&["tail", "--restitution", "0"]), "restitution"),
        (s(&["tail", "--restitution", "2"]), "restitution"),
        (s(&["tail", "--restitution", "nan"]), "restitution"),
        (s(&["tail", "--dim", "5"]), "dim"),
        (s(&["tail", "--particles", "1"]), "particles"),
        (s(&["tail", "--collisions", "0"]), "collisions"),
        (s(&["tail", "--collisions", "-1"]), "collisions"),
        (s(&["tail", "--warmup", "-1"]), "warmup"),
        (s(&["tail", "--warmup", "inf"]), "warmup"),
        (
            s(&["tail", "--drive", "white-noise", "--xi0-squared", "-1"]),
            "xi0-squared",
        ),
        (
            s(&["tail", "--drive", "white-noise", "--kick-interval", "0"]),
            "kick-interval",
        ),
        (s(&["tail", "--drive", "shaking"]), "drive"),
        (s(&["tail", "--model", "soft"]), "model"),
        (s(&["tail", "--z-min", "5", "--z-max", "1"]), "z-max"),
        (s(&["tail", "--z-min", "-1"]), "z-min"),
        (s(&["tail", "--bin-width", "0"]), "bin-width"),
        (s(&["tail", "--blocks", "1"]), "blocks"),
        (
            s(&["tail", "--snapshot-interval", "0"]),
            "snapshot-interval",
        ),
        (s(&["tail", "--replicas", "0"]), "replicas"),
        (s(&["tail", "--threads", "0"]), "threads"),
        (
            s(&["tail", "--packing-fraction", "0.8"]),
            "packing-fraction",
        ),
        (s(&["tail", "--density", "-1"]), "density"),
        (s(&["tail", "--temperature", "0"]), "temperature"),
        (s(&["tail", "--plot", "/tmp/x.txt"]), "plot"),
        (
            s(&["tail", "--plot", &missing.replace(".json", ".png")]),
            "plot",
        ),
        (s(&["tail", "--json", &missing]), "json"),
        (s(&["tail", "--csv", "/"]), "csv"),
        (s(&["tail", "--seed", "-1"]), "seed"),
        (s(&["tail", "--whatever"]), "whatever"),
        (
            s(&[
                "tail",
                "--particles",
                "1000000000",
                "--replicas",
                "64",
                "--threads",
                "64",
            ]),
            "memory",
        ),
        // ---- md
        (s(&["md", "--restitution", "0"]), "restitution"),
        (s(&["md", "--restitution", "1.01"]), "restitution"),
        (s(&["md", "--dim", "7"]), "dim"),
        (s(&["md", "--particles", "0"]), "particles"),
        (s(&["md", "--particles", "1"]), "particles"),
        (s(&["md", "--radius", "0"]), "radius"),
        (s(&["md", "--radius", "nan"]), "radius"),
        (s(&["md", "--container-radius", "-5"]), "container-radius"),
        (s(&["md", "--packing-fraction", "0.95"]), "packing-fraction"),
        (
            s(&["md", "--particles", "100000", "--container-radius", "10"]),
            "packing-fraction",
        ),
        (
            s(&["md", "--container", "box", "--wall", "thermal"]),
            "wall",
        ),
        (s(&["md", "--container", "torus"]), "container"),
        (s(&["md", "--wall", "sticky"]), "wall"),
        (
            s(&["md", "--wall", "thermal", "--wall-temperature", "-1"]),
            "wall-temperature",
        ),
        (s(&["md", "--tc", "-1"]), "tc"),
        (s(&["md", "--tc", "nan"]), "tc"),
        (s(&["md", "--t-end", "-1"]), "t-end"),
        (s(&["md", "--collisions", "0"]), "collisions"),
        (s(&["md", "--samples", "0"]), "samples"),
        (s(&["md", "--init", "hot"]), "init"),
        (s(&["md", "--temperature", "0"]), "temperature"),
        (s(&["md", "--snapshot", "/tmp/x.gif"]), "snapshot"),
        (s(&["md", "--snapshot-window", "0"]), "snapshot-window"),
        (s(&["md", "--top-fraction", "1.5"]), "top-fraction"),
        (s(&["md", "--profile-bins", "0"]), "profile-bins"),
        (
            s(&["md", "--collapse-threshold", "0"]),
            "collapse-threshold",
        ),
        (s(&["md", "--json", &missing]), "json"),
        (s(&["md", "--csv", "/"]), "csv"),
        (s(&["md", "--bogus"]), "bogus"),
        // ---- bench
        (s(&["bench", "dsmc", "--particles", "1"]), "particles"),
        (s(&["bench", "dsmc", "--threads", "0"]), "threads"),
        (s(&["bench", "dsmc", "--dim", "4"]), "dim"),
        (s(&["bench", "dsmc", "--restitution", "0"]), "restitution"),
        (
            s(&["bench", "dsmc", "--collisions-total", "0"]),
            "collisions-total",
        ),
        (s(&["bench", "dsmc", "--json", &missing]), "json"),
        (s(&["bench", "md", "--restitution", "-1"]), "restitution"),
        (s(&["bench", "md", "--dim", "1"]), "dim"),
        (
            s(&["bench", "md", "--packing-fraction", "0.99"]),
            "packing-fraction",
        ),
        (s(&["bench", "md", "--json", &missing]), "json"),
        (s(&["bench", "warp"]), "warp"),
        // ---- resume
        (s(&["resume", "/no/such/checkpoint"]), "checkpoint"),
        (s(&["resume", &garbage]), "not a granular checkpoint"),
        (s(&["resume"]), "FILE"),
        (s(&["resume", &garbage, "--threads", "0"]), "threads"),
        // ---- top level
        (s(&["frobnicate"]), "frobnicate"),
    ];
    let mut failures = Vec::new();
    for (args, word) in &cases {
        let a: Vec<&str> = args.iter().map(|x| x.as_str()).collect();
        let (code, err) = run(&a);
        if code != Some(2)
            || !err.to_lowercase().contains(&word.to_lowercase())
            || err.contains("panicked")
        {
            failures.push(format!(
                "{args:?}: exit {code:?}, expected 2 naming `{word}`: {}",
                err.trim()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
    /// Arbitrary numbers in the physics flags of `cool` (finite, infinite,
    /// NaN, huge, tiny, negative) never panic: the run either succeeds
    /// (exit 0) or is refused as bad input (exit 2).
    #[test]
    fn cool_numeric_arguments_never_panic(
        r in prop_oneof![any::<f64>(), -2.0..2.0f64],
        eta in prop_oneof![any::<f64>(), 0.0..1.0f64],
        density in prop_oneof![any::<f64>(), 0.0..10.0f64],
        t0 in prop_oneof![any::<f64>(), 0.0..10.0f64],
        dim in 1u8..5,
    ) {
        let args = [
            "cool".to_string(), "--particles".into(), "200".into(), "--replicas".into(), "2".into(),
            "--collisions".into(), "2".into(), "--samples".into(), "12".into(), "--quiet".into(),
            format!("--dim={dim}"), format!("--restitution={r}"), format!("--packing-fraction={eta}"),
            format!("--density={density}"), format!("--temperature={t0}"),
        ];
        let a: Vec<&str> = args.iter().map(|x| x.as_str()).collect();
        let (code, err) = run(&a);
        prop_assert!(code == Some(0) || code == Some(2), "{args:?}: exit {code:?}: {err}");
        prop_assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
