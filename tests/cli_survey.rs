//! End-to-end checks of `granular tail-survey` through the binary: bad input
//! is refused with exit code 2 naming the flag; the quick preset writes the
//! table, the document and a figure per case; a second run keeps the
//! finished cases instead of running them again.

use std::process::Command;

fn granular(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_granular"))
        .args(args)
        .output()
        .expect("run granular")
}

#[test]
fn survey_rejects_bad_input() {
    let cases: &[(&[&str], &str)] = &[
        (&["--preset", "deeper"], "preset"),
        (&["--cases", "hs-d4-r0.5"], "cases"),
        (
            &["--scatter-seeds", "1", "--scatter-cases", "hs-d3-r0.5"],
            "scatter-seeds",
        ),
        (
            &["--scatter-seeds", "2", "--scatter-cases", "nope"],
            "scatter-cases",
        ),
        (&["--seed", "-1"], "seed"),
    ];
    for (args, word) in cases {
        let mut a = vec![
            "tail-survey",
            "--preset",
            "quick",
            "--out",
            "/tmp/never-written",
        ];
        a.extend_from_slice(args);
        let out = granular(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(word), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn quick_survey_writes_the_table_and_keeps_finished_cases() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("survey");
    let o = out.to_str().unwrap();
    let run = granular(&["tail-survey", "--preset", "quick", "--out", o, "--quiet"]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("survey.json")).unwrap()).unwrap();
    let rows = doc["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for r in rows {
        let name = r["name"].as_str().unwrap();
        // every row carries its value, errors, flag and theory
        for k in ["value", "stat_err", "sys_err", "theory", "sigmas"] {
            assert!(r[k].is_number(), "{name}: {k} = {}", r[k]);
        }
        assert!(r["converged"].is_boolean());
        assert!(out.join("cases").join(format!("{name}.png")).exists());
        assert!(out.join("cases").join(format!("{name}.json")).exists());
    }
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(readme.contains("| hs-d3-r0.5 |") && readme.contains("| imm-d3-r0.5 |"));
    assert!(readme.contains("granular tail-survey --preset quick"));
    assert!(out.join("survey-hard-spheres.png").exists());
    // again: the finished cases are kept (same document bytes)
    let before = std::fs::read(out.join("cases/hs-d3-r0.5.json")).unwrap();
    let again = granular(&["tail-survey", "--preset", "quick", "--out", o, "--quiet"]);
    assert!(again.status.success());
    let said = String::from_utf8_lossy(&again.stdout);
    assert_eq!(said.matches("done earlier (kept)").count(), 2, "{said}");
    assert_eq!(
        std::fs::read(out.join("cases/hs-d3-r0.5.json")).unwrap(),
        before
    );
}
