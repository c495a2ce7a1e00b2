//! Long runs lose nothing: a `cool` run killed with SIGKILL or interrupted
//! with SIGINT and resumed from its checkpoint ends with exactly the JSON of
//! the uninterrupted run (timing aside); damaged checkpoints are refused.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_granular");

fn args(json: &Path) -> Vec<String> {
    [
        "cool",
        "--dim",
        "3",
        "--particles",
        "40000",
        "--replicas",
        "2",
        "--collisions",
        "60",
        "--samples",
        "60",
        "--quiet",
        "--threads",
        "1",
        "--seed",
        "3",
        "--json",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([json.to_str().unwrap().to_string()])
    .collect()
}

fn doc(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("timing");
    v
}

fn spawn_with_checkpoint(json: &Path, ck: &Path) -> Child {
    spawn_args_with_checkpoint(args(json), ck)
}

fn spawn_args_with_checkpoint(args: Vec<String>, ck: &Path) -> Child {
    Command::new(BIN)
        .args(args)
        .args([
            "--checkpoint",
            ck.to_str().unwrap(),
            "--checkpoint-every",
            "0.05",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until the checkpoint file exists (the run is under way).
fn wait_for(ck: &Path, child: &mut Child) -> bool {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(60) {
        if ck.exists() {
            return true;
        }
        if child.try_wait().unwrap().is_some() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

fn reference(dir: &Path) -> serde_json::Value {
    let full = dir.join("full.json");
    let out = Command::new(BIN).args(args(&full)).output().unwrap();
    assert!(out.status.success());
    doc(&full)
}

#[test]
fn sigkill_then_resume_is_identical() {
    let dir = tempfile::tempdir().unwrap();
    let expected = reference(dir.path());
    let (json, ck) = (dir.path().join("run.json"), dir.path().join("run.ck"));
    let mut child = spawn_with_checkpoint(&json, &ck);
    let started = wait_for(&ck, &mut child);
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(started, "the run finished before a checkpoint was written");
    assert!(!json.exists(), "killed before the end: no final JSON yet");
    let out = Command::new(BIN)
        .args(["resume", ck.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(doc(&json), expected);
}

#[test]
fn sigint_writes_checkpoint_and_partial_results() {
    let dir = tempfile::tempdir().unwrap();
    let expected = reference(dir.path());
    let (json, ck) = (dir.path().join("run.json"), dir.path().join("run.ck"));
    let mut child = spawn_with_checkpoint(&json, &ck);
    assert!(wait_for(&ck, &mut child));
    std::thread::sleep(Duration::from_millis(50));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(0) {
        // finished before the signal arrived: nothing to check
        return;
    }
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("resume"), "{err}");
    let partial = doc(&json);
    assert_eq!(partial["partial"], true);
    let out = Command::new(BIN)
        .args(["resume", ck.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let done = doc(&json);
    assert_eq!(done["partial"], false);
    assert_eq!(done, expected);
}

#[test]
fn damaged_checkpoints_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("c.json");
    let ck = dir.path().join("c.ck");
    let out = Command::new(BIN)
        .args([
            "cool",
            "--particles",
            "500",
            "--replicas",
            "2",
            "--collisions",
            "5",
            "--samples",
            "5",
            "--json",
            json.to_str().unwrap(),
            "--checkpoint",
            ck.to_str().unwrap(),
            "--checkpoint-every",
            "1e-9",
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let good = std::fs::read(&ck).unwrap();
    let mut flipped = good.clone();
    let k = flipped.len() - 10;
    flipped[k] ^= 0x01;
    let cases: Vec<(Vec<u8>, &str)> = vec![
        (flipped, "checksum"),
        (good[..good.len() - 100].to_vec(), "truncated"),
        (b"hello world\n{}".to_vec(), "not a granular checkpoint"),
        (Vec::new(), "not a granular checkpoint"),
        (
            String::from_utf8_lossy(&good)
                .replacen("\"format_version\":1", "\"format_version\":99", 1)
                .into_bytes(),
            "format version",
        ),
    ];
    for (bytes, word) in cases {
        let p = dir.path().join("bad.ck");
        std::fs::write(&p, bytes).unwrap();
        let out = Command::new(BIN)
            .args(["resume", p.to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{word}: {err}");
        assert!(err.contains(word), "{word}: {err}");
    }
    let out = Command::new(BIN)
        .args(["resume", "/no/such/file"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

fn tail_args(json: &Path) -> Vec<String> {
    [
        "tail",
        "--particles",
        "20000",
        "--replicas",
        "2",
        "--collisions",
        "400",
        "--warmup",
        "10",
        "--quiet",
        "--threads",
        "1",
        "--seed",
        "4",
        "--json",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([json.to_str().unwrap().to_string()])
    .collect()
}

/// The same for `tail`: its accumulators (φ histogram blocks, cooling-rate
/// blocks) are part of the checkpoint.
#[test]
fn tail_sigkill_then_resume_is_identical() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.json");
    let out = Command::new(BIN).args(tail_args(&full)).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let expected = doc(&full);
    let (json, ck) = (dir.path().join("run.json"), dir.path().join("run.ck"));
    let mut child = spawn_args_with_checkpoint(tail_args(&json), &ck);
    let started = wait_for(&ck, &mut child);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(started, "the run finished before a checkpoint was written");
    let out = Command::new(BIN)
        .args(["resume", ck.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(doc(&json), expected);
}
