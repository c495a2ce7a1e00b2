//! End-to-end checks of `granular bench dsmc` (the exactness check it
//! reports) and `granular bench compare` (references found, skipped, and
//! the ratio computed from what they print). No timings are asserted.

mod common;
use common::run_json_loud;

/// The DSMC benchmark reports the acceptance and the majorant violations
/// (none) besides the rates compare.py reads.
#[test]
fn bench_dsmc_reports_its_exactness_check() {
    let (doc, _) = run_json_loud(&[
        "bench",
        "dsmc",
        "--particles",
        "3000",
        "--threads",
        "1",
        "--collisions-total",
        "30000",
    ]);
    let r = &doc["results"][0];
    assert_eq!(r["majorant_violations"], 0);
    let acc = r["acceptance"].as_f64().unwrap();
    assert!((0.1..0.5).contains(&acc), "{acc}");
    assert!(r["collisions_per_second"].as_f64().unwrap() > 0.0);
    // (CPU time: a number, or null if the run was too short to be seen)
    assert!(r["collisions_per_cpu_second"].is_number() || r["collisions_per_cpu_second"].is_null());
}

/// `bench compare` runs a reference it finds (here a stand-in that prints
/// a rate), computes the per-round ratios, and skips a missing one with a
/// note while still measuring the engine.
#[cfg(unix)]
#[test]
fn bench_compare_finds_or_skips_references() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let refs = dir.path().join("anchors");
    let prog = refs.join("edmd/bench/Cell/md");
    std::fs::create_dir_all(prog.parent().unwrap()).unwrap();
    std::fs::write(
        &prog,
        "#!/bin/sh\necho 'timed: stand-in'\necho 'coll_per_cpu_s 250000'\n",
    )
    .unwrap();
    std::fs::set_permissions(&prog, std::fs::Permissions::from_mode(0o755)).unwrap();
    let (doc, text) = run_json_loud(&[
        "bench",
        "compare",
        "--references",
        refs.to_str().unwrap(),
        "--cases",
        "md3d,md2d",
        "--rounds",
        "1",
    ]);
    assert!(
        text.contains("reference skipped") && text.contains("spheres not built"),
        "{text}"
    );
    let (md3, md2) = (&doc["results"][0], &doc["results"][1]);
    let g = md3["granular"][0].as_f64().unwrap();
    assert_eq!(md3["reference"][0], 250000.0);
    assert!((md3["ratio"][0].as_f64().unwrap() - g / 250000.0).abs() < 1e-9 * g);
    assert!(md2["ratio"].as_array().unwrap().is_empty() && md2["note"].is_string());
    assert!(md2["granular"][0].as_f64().unwrap() > 0.0);
}
