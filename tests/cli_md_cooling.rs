//! `granular md` names the two factors of its Haff deficit and their
//! measured cause and warns when
//! the box is wider than L_c; `granular md-cooling` writes its table and
//! refuses bad input with a named error (issue 23).

mod common;
use common::{assert_rejected, granular};

/// A box of 3 L_c (N = 2000, η = 0.1, r = 0.8): the summary prints both
/// factors (with the measured a2), the measured cause and the warning; in the JSON their product is A/A_Enskog to
/// rounding, and L/L_c ≈ 3.1 (L_c of the shear mode). A box of 0.7 L_c
/// (r = 0.99) prints no warning. Rejects a product check that would hold
/// for one factor alone (the loss factor is ≈ −8 %, far from 0).
#[test]
fn md_prints_the_factors_and_the_box_warning() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("md.json");
    let out = granular(&[
        "md",
        "--container",
        "box",
        "--particles",
        "2000",
        "--packing-fraction",
        "0.1",
        "--restitution",
        "0.8",
        "--collisions",
        "40",
        "--seed",
        "2",
        "--quiet",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    // the factors with the measured a2 and the measured cause (issue 23)
    assert!(text.contains("measured (a2 = "), "{text}");
    assert!(text.contains(": collision frequency "), "{text}");
    assert!(text.contains("    cause: "), "{text}");
    assert!(text.contains("warning: the box is 3.1 × L_c"), "{text}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let th = &doc["fit"]["theory"];
    let fa = &th["factors"];
    let (f, l) = (
        fa["collision_frequency"].as_f64().unwrap(),
        fa["loss_per_collision"].as_f64().unwrap(),
    );
    let ratio = 1.0 + th["deviation_enskog"]["relative"].as_f64().unwrap();
    // the fit's A is the window's; the total error's A is the same value
    assert!(((1.0 + f) * (1.0 + l) / ratio - 1.0).abs() < 1e-9);
    assert!(l < -0.03, "loss factor {l}");
    let x = th["box_over_critical_length"].as_f64().unwrap();
    assert!((x - 3.09).abs() < 0.05, "L/L_c = {x}");

    let small = granular(&[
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
        "30",
        "--quiet",
    ]);
    assert!(small.status.success());
    let t = String::from_utf8_lossy(&small.stdout);
    assert!(!t.contains("warning: the box"), "{t}");
    assert!(t.contains("no growing shear mode"), "{t}");
}

/// The quick preset writes README.md and md-haff.json with the factors;
/// bad flags are usage errors naming the flag.
#[test]
fn md_cooling_quick_writes_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = granular(&[
        "md-cooling",
        "--preset",
        "quick",
        "--quiet",
        "--threads",
        "2",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let readme = std::fs::read_to_string(dir.path().join("README.md")).unwrap();
    assert!(readme.contains("| case | N | L/L_c |"));
    assert!(readme.contains("d2-eta0.05-r0.9-L0.5-eq"));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("md-haff.json")).unwrap())
            .unwrap();
    assert_eq!(doc["cases_done"], 3);
    let c = &doc["document"]["cases"][0]["cooling"];
    let prod = c["frequency"]["value"].as_f64().unwrap() * c["loss"]["value"].as_f64().unwrap();
    assert!((prod / c["ratio"]["value"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    assert_rejected(
        &["md-cooling", "--quiet"],
        &[
            (&["--preset", "huge"], "preset"),
            (&["--cases", "d9-nothing"], "--cases"),
            (&["--threads", "0"], "--threads"),
        ],
    );
}
