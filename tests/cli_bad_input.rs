//! Bad input, for every command, in one table: each case must exit with
//! code 2 and a message naming the parameter (or the file), never panic
//! (exit 101), never hang. Plus a property test over numeric arguments.

mod common;

use proptest::prelude::*;
use std::process::{Command, Stdio};
use std::time::Duration;

/// Runs the binary with a time limit; returns (exit code, stderr).
fn run(args: &[&str]) -> (Option<i32>, String) {
    let child = Command::new(env!("CARGO_BIN_EXE_granular"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run granular");
    common::wait_at_most(child, Duration::from_secs(30)).unwrap_or_else(|| {
        panic!("{args:?}: still running after 30 s (bad input must be refused up front)")
    })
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
    let a = |line: &str| {
        line.split_whitespace()
            .map(String::from)
            .collect::<Vec<_>>()
    };
    // (command line, a word the error message must contain)
    let cases: Vec<(Vec<String>, &str)> = vec![
        // ---- cool
        (a("cool --restitution 0"), "restitution"),
        (a("cool --restitution -0.5"), "restitution"),
        (a("cool --restitution 1.5"), "restitution"),
        (a("cool --restitution nan"), "restitution"),
        (a("cool --restitution inf"), "restitution"),
        (s(&["cool", "--restitution", ""]), "restitution"),
        (a("cool --particles 1"), "particles"),
        (a("cool --particles 0"), "particles"),
        (a("cool --particles -3"), "particles"),
        (a("cool --particles abc"), "particles"),
        (a("cool --particles 99999999999999999999999"), "particles"),
        (a("cool --packing-fraction 0.95"), "packing-fraction"),
        (
            a("cool --dim 3 --packing-fraction 0.75"),
            "packing-fraction",
        ),
        (a("cool --packing-fraction -0.1"), "packing-fraction"),
        (a("cool --packing-fraction nan"), "packing-fraction"),
        (a("cool --dim 4"), "dim"),
        (a("cool --dim 1"), "dim"),
        (a("cool --density 0"), "density"),
        (a("cool --density nan"), "density"),
        (a("cool --diameter -1"), "diameter"),
        (a("cool --mass 0"), "mass"),
        (a("cool --t-end -1"), "t-end"),
        (a("cool --t-end nan"), "t-end"),
        (a("cool --collisions -5"), "collisions"),
        (a("cool --collisions 0"), "collisions"),
        (a("cool --collisions 1e300"), "collisions"),
        (a("cool --t-end 1 --collisions 2"), "collisions"),
        (a("cool --samples 0"), "samples"),
        (a("cool --replicas 0"), "replicas"),
        (a("cool --threads 0"), "threads"),
        (a("cool --v0 0 --init uniform"), "v0"),
        (a("cool --temperature -1"), "temperature"),
        (a("cool --fit-start 2 --fit-end 1"), "fit-end"),
        (a("cool --fit-start -2"), "fit-start"),
        (a("cool --model soft"), "model"),
        (a("cool --init gaussian"), "init"),
        (a("cool --clock sundial"), "clock"),
        (a("cool --no-such-flag"), "no-such-flag"),
        (s(&["cool", "--json", &missing]), "json"),
        (a("cool --csv /"), "csv"),
        (s(&["cool", "--checkpoint", &missing]), "checkpoint"),
        (a("cool --checkpoint-every 5"), "checkpoint"),
        (
            a("cool --checkpoint /tmp/x.ck --checkpoint-every -1"),
            "checkpoint-every",
        ),
        (
            a("cool --particles 1000000000 --replicas 64 --threads 64"),
            "memory",
        ),
        // the sample buffers count too (10^6 points per replica, their
        // checkpoint copies and text: 508 GiB for 1000 replicas of 10
        // particles), naming --samples
        (
            a("cool --samples 1000000 --replicas 1000 --particles 10 --collisions 1"),
            "--samples",
        ),
        // ---- tail
        (a("tail --restitution 0"), "restitution"),
        (a("tail --restitution 2"), "restitution"),
        (a("tail --restitution nan"), "restitution"),
        (a("tail --dim 5"), "dim"),
        (a("tail --particles 1"), "particles"),
        (a("tail --collisions 0"), "collisions"),
        (a("tail --collisions -1"), "collisions"),
        (a("tail --warmup -1"), "warmup"),
        (a("tail --warmup inf"), "warmup"),
        (
            a("tail --drive white-noise --xi0-squared -1"),
            "xi0-squared",
        ),
        (
            a("tail --drive white-noise --kick-interval 0"),
            "kick-interval",
        ),
        (a("tail --drive shaking"), "drive"),
        (a("tail --model soft"), "model"),
        (a("tail --z-min 5 --z-max 1"), "z-max"),
        (a("tail --z-min -1"), "z-min"),
        (a("tail --bin-width 0"), "bin-width"),
        (a("tail --blocks 1"), "blocks"),
        (a("tail --snapshot-interval 0"), "snapshot-interval"),
        (a("tail --replicas 0"), "replicas"),
        (a("tail --threads 0"), "threads"),
        (a("tail --packing-fraction 0.8"), "packing-fraction"),
        (a("tail --density -1"), "density"),
        (a("tail --temperature 0"), "temperature"),
        (a("tail --plot /tmp/x.txt"), "plot"),
        (
            s(&["tail", "--plot", &missing.replace(".json", ".png")]),
            "plot",
        ),
        (s(&["tail", "--json", &missing]), "json"),
        (a("tail --csv /"), "csv"),
        (a("tail --seed -1"), "seed"),
        (a("tail --whatever"), "whatever"),
        (
            a("tail --particles 1000000000 --replicas 64 --threads 64"),
            "memory",
        ),
        // the deep tail's tracer populations count too: at depth 1e-300
        // split by 2 (1000 levels) the cap is 10^8 tracers per replica
        // (27 GB each in d = 3), refused before the bulk starts
        (
            a("tail --deep --depth 1e-300 --split 2 --max-population 1000 --replicas 4 --particles 10000"),
            "max-population",
        ),
        // ---- phase: its largest runs in flight (72 GiB at X = 3500, η = 0.5)
        (
            a("phase --packing-fraction 0.5 --control-range 2,3500 --points 2"),
            "memory",
        ),
        // and the cells of its runs: 64 dilute boxes in flight, 1.7·10^5
        // particles (83 MB) but 2.5·10^8 cells (7 GB) each — 462 GiB,
        // where the particles alone made 5 GiB
        (
            a("phase --dim 3 --packing-fraction 0.00035 --control-range 0.1,0.105 --points 8 --threads 64"),
            "memory",
        ),
        // ---- md
        (a("md --restitution 0"), "restitution"),
        (a("md --restitution 1.01"), "restitution"),
        (a("md --dim 7"), "dim"),
        (a("md --particles 0"), "particles"),
        (a("md --particles 1"), "particles"),
        // a run larger than the machine is refused up front with its
        // estimate (never swapping): md, and the phase sweep's runs — here
        // within the engine's 2^28 cells (107 and 47 GiB); 10^9 particles
        // are refused before by the cell limit, naming the container
        (
            a("md --particles 230000000 --packing-fraction 0.7"),
            "memory",
        ),
        (
            a("md --dim 3 --particles 100000000 --packing-fraction 0.45 --container box"),
            "memory",
        ),
        (a("md --particles 1000000000"), "container"),
        (
            a("md --dim 3 --particles 1000000000 --container box"),
            "container",
        ),
        (a("md --radius 0"), "radius"),
        (a("md --radius nan"), "radius"),
        (a("md --container-radius -5"), "container-radius"),
        (a("md --packing-fraction 0.95"), "packing-fraction"),
        (
            a("md --particles 100000 --container-radius 10"),
            "packing-fraction",
        ),
        (a("md --container box --wall thermal"), "wall"),
        (a("md --container torus"), "container"),
        (a("md --wall sticky"), "wall"),
        (
            a("md --wall thermal --wall-temperature -1"),
            "wall-temperature",
        ),
        (a("md --tc -1"), "tc"),
        (a("md --tc nan"), "tc"),
        (a("md --t-end -1"), "t-end"),
        (a("md --collisions 0"), "collisions"),
        (a("md --samples 0"), "samples"),
        (a("md --init hot"), "init"),
        (a("md --temperature 0"), "temperature"),
        (a("md --snapshot /tmp/x.gif"), "snapshot"),
        (a("md --snapshot-window 0"), "snapshot-window"),
        (a("md --top-fraction 1.5"), "top-fraction"),
        (a("md --profile-bins 0"), "profile-bins"),
        (a("md --collapse-threshold 0"), "collapse-threshold"),
        (s(&["md", "--json", &missing]), "json"),
        (a("md --csv /"), "csv"),
        (a("md --bogus"), "bogus"),
        (a("md --checkpoint-every 5"), "checkpoint"),
        (s(&["md", "--checkpoint", &missing]), "checkpoint"),
        (
            a("md --checkpoint /tmp/x.ck --checkpoint-every nan"),
            "checkpoint-every",
        ),
        // ---- bench
        (a("bench dsmc --particles 1"), "particles"),
        (a("bench dsmc --threads 0"), "threads"),
        (a("bench dsmc --dim 4"), "dim"),
        (a("bench dsmc --restitution 0"), "restitution"),
        (a("bench dsmc --collisions-total 0"), "collisions-total"),
        (s(&["bench", "dsmc", "--json", &missing]), "json"),
        (a("bench md --restitution -1"), "restitution"),
        (a("bench md --dim 1"), "dim"),
        (a("bench md --repeat 0"), "repeat"),
        (a("bench md --packing-fraction 0.99"), "packing-fraction"),
        (s(&["bench", "md", "--json", &missing]), "json"),
        (a("bench warp"), "warp"),
        // ---- resume
        (a("resume /no/such/checkpoint"), "checkpoint"),
        (s(&["resume", &garbage]), "not a granular checkpoint"),
        (a("resume"), "FILE"),
        (s(&["resume", &garbage, "--threads", "0"]), "threads"),
        // ---- top level
        (a("frobnicate"), "frobnicate"),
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
    #![proptest_config(ProptestConfig { cases: 48, rng_seed: proptest::test_runner::RngSeed::Fixed(20), ..ProptestConfig::default() })]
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
