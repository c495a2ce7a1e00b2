//! `granular validate`: bad input is exit code 2, `--list` names the cases.

use std::process::Command;

fn granular() -> Command {
    Command::new(env!("CARGO_BIN_EXE_granular"))
}

#[test]
fn unknown_case_is_a_usage_error() {
    let out = granular()
        .args(["validate", "--case", "no-such-case"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no-such-case") && err.contains("haff-2d-r0.9"),
        "{err}"
    );
}

#[test]
fn quick_and_full_conflict() {
    let out = granular()
        .args(["validate", "--quick", "--full"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn list_names_every_case() {
    let out = granular().args(["validate", "--list"]).output().unwrap();
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    for name in [
        "haff-2d-r0.99",
        "phi-3d-r0.9",
        "paper-fig2-n5000",
        "paper-fig2-n20000",
        "paper-fig3",
        "thermal-wall",
        "exact-imm-3d",
        "exact-white-noise",
    ] {
        assert!(s.lines().any(|l| l == name), "{name} missing from {s}");
    }
}
