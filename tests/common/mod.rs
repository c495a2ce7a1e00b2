//! Helpers shared by the end-to-end tests of the `granular` binary.

#![allow(dead_code)]

use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

/// Runs the binary with `args`.
pub fn granular(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_granular"))
        .args(args)
        .output()
        .expect("run granular")
}

/// Every case (extra flags after `prefix`) is refused with exit code 2 and a
/// message containing its word, never a panic.
pub fn assert_rejected(prefix: &[&str], cases: &[(&[&str], &str)]) {
    for (args, word) in cases {
        let mut a = prefix.to_vec();
        a.extend_from_slice(args);
        let out = granular(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{a:?}: {err}");
        assert!(err.contains(word), "{a:?}: message {err:?} lacks {word:?}");
        assert!(!err.contains("panicked"), "{a:?}: {err}");
    }
}

/// Runs the binary with `args` plus `--quiet --json` (a temporary file),
/// asserts success and returns the document.
pub fn run_json(args: &[&str]) -> serde_json::Value {
    let mut a = args.to_vec();
    a.push("--quiet");
    run_json_loud(&a).0
}

/// Runs the binary with `args` plus `--json` (a temporary file), asserts
/// success and returns the document and the standard output.
pub fn run_json_loud(args: &[&str]) -> (serde_json::Value, String) {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("run.json");
    let mut a = args.to_vec();
    a.extend(["--json", json.to_str().unwrap()]);
    let out = granular(&a);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    (doc, String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Waits for `child` (its stderr piped) at most `limit`: its exit code and
/// stderr, or None (and killed) if it was still running.
pub fn wait_at_most(mut child: Child, limit: Duration) -> Option<(Option<i32>, String)> {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            use std::io::Read;
            if let Some(mut e) = child.stderr.take() {
                e.read_to_string(&mut err).unwrap();
            }
            return Some((status.code(), err));
        }
        if start.elapsed() > limit {
            child.kill().unwrap();
            child.wait().unwrap();
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}
