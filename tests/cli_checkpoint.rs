//! Long runs lose nothing: a `cool`, `tail`, `md` or `phase` run killed with SIGKILL
//! or interrupted with SIGINT and resumed from its checkpoint ends with
//! exactly the JSON of the uninterrupted run (timing aside); damaged
//! checkpoints are refused.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_granular");

fn strings(args: &[&str], json: &Path) -> Vec<String> {
    args.iter()
        .map(|s| s.to_string())
        .chain(["--json".to_string(), json.to_str().unwrap().to_string()])
        .collect()
}

fn args(json: &Path) -> Vec<String> {
    strings(
        &[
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
        ],
        json,
    )
}

fn tail_args(json: &Path) -> Vec<String> {
    strings(
        &[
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
        ],
        json,
    )
}

/// The paper's circle, smaller: its thermal wall draws random numbers, so the
/// random stream is part of the checkpoint; the collision window and radial
/// profile observers too.
fn md_args(json: &Path) -> Vec<String> {
    strings(
        &[
            "md",
            "--particles",
            "3000",
            "--container-radius",
            "100",
            "--wall",
            "thermal",
            "--restitution",
            "0.99",
            "--t-end",
            "2500",
            "--snapshot-window",
            "20",
            "--quiet",
            "--seed",
            "5",
        ],
        json,
    )
}

/// A small phase-diagram sweep on one thread (a few seconds; the standard
/// preset's grid with one adaptive round of single replicas, so that a
/// kill can land before or after the round's points are placed): finished
/// runs are kept in the checkpoint, the others rerun from their seeds.
fn phase_args(json: &Path) -> Vec<String> {
    strings(
        &[
            "phase",
            "--points",
            "3",
            "--replicas",
            "2",
            "--control-range",
            "2,8",
            "--windows",
            "25,200",
            "--bootstrap",
            "50",
            "--adaptive-rounds",
            "1",
            "--adaptive-replicas",
            "1",
            "--no-controls",
            "--quiet",
            "--threads",
            "1",
            "--seed",
            "6",
        ],
        json,
    )
}

/// The JSON document at `path` without its timing block.
fn doc(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("timing");
    v
}

fn spawn_with_checkpoint(args: Vec<String>, ck: &Path) -> Child {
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

/// The uninterrupted run's document.
fn reference(dir: &Path, args: fn(&Path) -> Vec<String>) -> serde_json::Value {
    let full = dir.join("full.json");
    let out = Command::new(BIN).args(args(&full)).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    doc(&full)
}

fn resume(ck: &Path) {
    let out = Command::new(BIN)
        .args(["resume", ck.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `granular resume ck` in the background (stderr piped, for the
/// interrupt's message).
fn spawn_resume(ck: &Path) -> Child {
    Command::new(BIN)
        .args(["resume", ck.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Kills the run with SIGKILL after its first checkpoint, resumes it, and
/// checks that the result is the uninterrupted run's.
fn sigkill_then_resume(args: fn(&Path) -> Vec<String>) {
    let dir = tempfile::tempdir().unwrap();
    let expected = reference(dir.path(), args);
    let (json, ck) = (dir.path().join("run.json"), dir.path().join("run.ck"));
    let mut child = spawn_with_checkpoint(args(&json), &ck);
    let started = wait_for(&ck, &mut child);
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(started, "the run finished before a checkpoint was written");
    assert!(!json.exists(), "killed before the end: no final JSON yet");
    resume(&ck);
    assert_eq!(doc(&json), expected);
}

/// Sends SIGINT to `child` and waits for it: its output, and the time from
/// the signal to its exit.
fn interrupt(child: Child) -> (std::process::Output, Duration) {
    let sent = Instant::now();
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    (out, sent.elapsed())
}

/// [`interrupt`], which must end the run with exit code 130 within `limit`;
/// the output.
fn interrupted_within(child: Child, limit: Duration) -> std::process::Output {
    let (out, took) = interrupt(child);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(took < limit, "took {took:?} to act on SIGINT");
    out
}

/// Interrupts the run with SIGINT: exit code 130, a final checkpoint and
/// partial results marked as such; the resumed run ends as the uninterrupted one.
fn sigint_then_resume(args: fn(&Path) -> Vec<String>) {
    let dir = tempfile::tempdir().unwrap();
    let expected = reference(dir.path(), args);
    let (json, ck) = (dir.path().join("run.json"), dir.path().join("run.ck"));
    let mut child = spawn_with_checkpoint(args(&json), &ck);
    assert!(wait_for(&ck, &mut child));
    std::thread::sleep(Duration::from_millis(50));
    let (out, _) = interrupt(child);
    let err = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(0) {
        // finished before the signal arrived: nothing to check
        return;
    }
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("resume"), "{err}");
    partial_then_resumed(&json, &ck, &expected);
}

/// The partial document at `json` (checked as such), after which the run
/// resumed from `ck` ends with `expected`.
fn partial_then_resumed(json: &Path, ck: &Path, expected: &serde_json::Value) -> serde_json::Value {
    let partial = doc(json);
    assert_eq!(partial["partial"], true);
    resume(ck);
    let done = doc(json);
    assert_eq!(done["partial"], false);
    assert_eq!(&done, expected);
    partial
}

#[test]
fn sigkill_then_resume_is_identical() {
    sigkill_then_resume(args);
}

#[test]
fn sigint_writes_checkpoint_and_partial_results() {
    sigint_then_resume(args);
}

/// A `cool` run on the time axis with few, long sample intervals (≈ 1 s of
/// wall-clock time each): its steps are bounded in collisions, so its checkpoints (and SIGINT) fall
/// between two sample points, and resume bit for bit.
fn cool_time_args(json: &Path) -> Vec<String> {
    strings(
        &[
            "cool",
            "--model",
            "maxwell",
            "--particles",
            "20000",
            "--replicas",
            "2",
            "--t-end",
            "1200",
            "--samples",
            "4",
            "--quiet",
            "--threads",
            "1",
            "--seed",
            "13",
        ],
        json,
    )
}

#[test]
fn cool_time_axis_sigkill_and_sigint_between_sample_points_resume_identically() {
    sigkill_then_resume(cool_time_args);
    sigint_then_resume(cool_time_args);
}

/// A valid but far stop (`--t-end 4.3e9` of the Maxwell model: hours of
/// one sample interval) is interrupted at once: the steps are bounded in
/// collisions, so SIGINT ends the run with code 130 (not hours later), a
/// partial JSON and a checkpoint between two sample points, which resumes
/// (and is interrupted at once again).
#[test]
fn cool_far_stop_acts_on_sigint_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let (json, ck) = (dir.path().join("far.json"), dir.path().join("far.ck"));
    let args = strings(
        &[
            "cool",
            "--model",
            "maxwell",
            "--particles",
            "2000",
            "--replicas",
            "2",
            "--t-end",
            "4.3e9",
            "--samples",
            "10",
            "--quiet",
            "--threads",
            "1",
        ],
        &json,
    );
    let mut child = spawn_with_checkpoint(args, &ck);
    assert!(wait_for(&ck, &mut child), "no checkpoint");
    std::thread::sleep(Duration::from_millis(100));
    // hours before the steps were bounded; a fraction of a second now (a
    // wide margin for a loaded machine)
    interrupted_within(child, Duration::from_secs(10));
    let partial = doc(&json);
    assert_eq!(partial["partial"], true, "{partial}");
    assert_eq!(partial["parameters"]["stop"]["value"], 4.3e9, "{partial}");
    // the checkpoint (between the first two sample points) resumes, and
    // the resumed run is interrupted at once too
    let before = std::fs::read(&ck).unwrap();
    let mut child = spawn_resume(&ck);
    let start = Instant::now();
    while std::fs::read(&ck).unwrap() == before && start.elapsed() < Duration::from_secs(60) {
        assert!(child.try_wait().unwrap().is_none(), "the resumed run ended");
        std::thread::sleep(Duration::from_millis(20));
    }
    interrupted_within(child, Duration::from_secs(10));
    assert_eq!(doc(&json)["partial"], true);
}

/// A `phase` sweep whose runs take minutes each (4 runs of ≈ 1.4·10⁵ disks to
/// 400 collisions per particle, ≈ 10 min each on one core) acts on SIGINT
/// within its batch: exit code 130 at once with a partial document and a
/// checkpoint (without a run finished) that resumes and is interrupted at
/// once too. Before the runs asked for interrupts every 2¹⁶ events the
/// sweep went on to the end of its batch (minutes here, hours for runs of
/// 10⁶ particles and more).
#[test]
fn phase_acts_on_sigint_inside_a_batch() {
    let dir = tempfile::tempdir().unwrap();
    let (json, ck) = (dir.path().join("big.json"), dir.path().join("big.ck"));
    let args = strings(
        &[
            "phase",
            "--points",
            "2",
            "--replicas",
            "1",
            "--control-range",
            "30,31",
            "--packing-fraction",
            "0.02",
            "--restitution-range",
            "0.99,0.995",
            "--windows",
            "25,400",
            "--adaptive-rounds",
            "0",
            "--no-controls",
            "--quiet",
            "--threads",
            "1",
        ],
        &json,
    );
    let child = spawn_with_checkpoint(args, &ck);
    std::thread::sleep(Duration::from_millis(1500));
    interrupted_within(child, Duration::from_secs(10));
    let partial = doc(&json);
    assert_eq!(partial["partial"], true, "{partial}");
    let child = spawn_resume(&ck);
    std::thread::sleep(Duration::from_millis(1500));
    interrupted_within(child, Duration::from_secs(10));
    assert_eq!(doc(&json)["partial"], true);
}

/// The same for `tail`: its accumulators (φ histogram blocks, cooling-rate
/// blocks) are part of the checkpoint.
#[test]
fn tail_sigkill_then_resume_is_identical() {
    sigkill_then_resume(tail_args);
}

/// A deep-tail run (`tail --deep`, small): the tracers, weights and levels
/// are part of the checkpoint; SIGKILL then resume, and SIGINT (partial
/// JSON, checkpoint, resume) end with the uninterrupted run's document.
fn deep_args(json: &Path) -> Vec<String> {
    strings(
        &[
            "tail",
            "--deep",
            "--depth",
            "1e-8",
            "--tracers",
            "100",
            "--deep-pilot",
            "5",
            "--particles",
            "5000",
            "--replicas",
            "2",
            "--collisions",
            "600",
            "--warmup",
            "10",
            "--quiet",
            "--threads",
            "1",
            "--seed",
            "4",
        ],
        json,
    )
}

/// (600 collisions per particle, ≈ 1 s of one thread: at 60 the run ended in
/// 0.2 s on an idle CI machine, before its first checkpoint)
#[test]
fn deep_tail_sigkill_then_resume_is_identical() {
    sigkill_then_resume(deep_args);
}

#[test]
fn deep_tail_sigint_writes_checkpoint_and_partial_results() {
    sigint_then_resume(deep_args);
}

/// `tail --deep` does not depend on the number of threads.
#[test]
fn deep_tail_is_independent_of_threads() {
    let doc = independent_of_threads(deep_args);
    assert!(doc["deep"]["min_resolved_phi"].as_f64().is_some());
}

/// The same for `md`: the engine is resumed from its canonical
/// (synchronised) state, the observers from their records.
#[test]
fn md_sigkill_then_resume_is_identical() {
    sigkill_then_resume(md_args);
}

#[test]
fn md_sigint_writes_checkpoint_and_partial_results() {
    sigint_then_resume(md_args);
}

/// The same for `phase`: the resumed sweep reruns the unfinished points
/// from their seeds and ends with the uninterrupted sweep's document.
#[test]
fn phase_sigkill_then_resume_is_identical() {
    sigkill_then_resume(phase_args);
}

/// Runs `args` with `--threads 1` and `--threads 2`: the documents must
/// be identical; returns the document.
fn independent_of_threads(args: fn(&Path) -> Vec<String>) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let one = reference(dir.path(), args);
    let json = dir.path().join("two.json");
    let mut a = args(&json);
    let k = a.iter().position(|x| x == "--threads").unwrap();
    a[k + 1] = "2".into();
    let out = Command::new(BIN).args(a).output().unwrap();
    assert!(out.status.success());
    assert_eq!(doc(&json), one);
    one
}

/// The phase sweep does not depend on the number of threads.
#[test]
fn phase_is_independent_of_threads() {
    independent_of_threads(phase_args);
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
            "5000",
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
                .replacen("\"format_version\":3", "\"format_version\":99", 1)
                .into_bytes(),
            "format version",
        ),
        // a DSMC checkpoint of format 2 (before the DSMC engine's new
        // candidate stream) cannot continue bit for bit
        (
            String::from_utf8_lossy(&good)
                .replacen("\"format_version\":3", "\"format_version\":2", 1)
                .into_bytes(),
            "cannot resume here",
        ),
    ];
    for (bytes, word) in cases {
        let p = dir.path().join("bad.ck");
        std::fs::write(&p, bytes).unwrap();
        refused(&p, word);
    }
    let out = Command::new(BIN)
        .args(["resume", "/no/such/file"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// `granular resume` refuses the checkpoint at `path` with exit code 2 and a
/// message containing `word`.
fn refused(path: &Path, word: &str) {
    let out = Command::new(BIN)
        .args(["resume", path.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{word}: {err}");
    assert!(err.contains(word), "{word}: {err}");
}

/// Writes a checkpoint of `command` with `payload` and a valid header and
/// checksum (what a damaged-but-checksummed file, or another build, gives),
/// in the current format (3).
fn forge(path: &Path, command: &str, payload: &[u8]) {
    let header = serde_json::json!({
        "format": "granular-checkpoint",
        "format_version": 3,
        "version": env!("CARGO_PKG_VERSION"),
        "command": command,
        "payload_bytes": payload.len(),
        "crc32": crc32fast::hash(payload),
    });
    let mut bytes = serde_json::to_vec(&header).unwrap();
    bytes.push(b'\n');
    bytes.extend_from_slice(payload);
    std::fs::write(path, bytes).unwrap();
}

/// An `md` checkpoint whose checksum is right but whose state is not (two
/// particles with the same id, a particle on top of another, a wrong
/// dimension, a payload of another shape) is refused with exit code 2.
#[test]
fn inconsistent_md_checkpoints_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("md.ck");
    let out = Command::new(BIN)
        .args([
            "md",
            "--particles",
            "300",
            "--container",
            "box",
            "--collisions",
            "200",
            "--quiet",
            "--checkpoint",
            ck.to_str().unwrap(),
            "--checkpoint-every",
            "1e-9",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let bytes = std::fs::read(&ck).unwrap();
    let nl = bytes.iter().position(|&b| b == b'\n').unwrap();
    let payload: serde_json::Value = serde_json::from_slice(&bytes[nl + 1..]).unwrap();
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut p = payload.clone();
        f(&mut p);
        serde_json::to_vec(&p).unwrap()
    };
    let cases: Vec<(Vec<u8>, &str)> = vec![
        (
            edit(&|p| p["sim"]["ids"][0] = p["sim"]["ids"][1].clone()),
            "permutation",
        ),
        (
            edit(&|p| {
                for k in 0..2 {
                    p["sim"]["positions"][2 + k] = p["sim"]["positions"][k].clone();
                    p["sim"]["cells"][2 + k] = p["sim"]["cells"][k].clone();
                }
            }),
            "overlap",
        ),
        (edit(&|p| p["dim"] = 5.into()), "dimension"),
        (
            edit(&|p| p["sim"]["velocities"] = serde_json::json!([1.0])),
            "lengths",
        ),
        (b"{\"dim\": 2}".to_vec(), "does not decode"),
    ];
    for (payload, word) in cases {
        let p = dir.path().join("bad.ck");
        forge(&p, "md", &payload);
        refused(&p, word);
    }
}

/// A run whose warm-up takes a few seconds (2 × 50000 spheres, 100
/// collisions per particle), interrupted early in it.
fn tail_warmup_args(json: &Path) -> Vec<String> {
    strings(
        &[
            "tail",
            "--particles",
            "50000",
            "--replicas",
            "2",
            "--warmup",
            "1000",
            "--collisions",
            "20",
            "--blocks",
            "4",
            "--quiet",
            "--threads",
            "2",
            "--seed",
            "6",
        ],
        json,
    )
}

/// The md run of [`md_args`] interrupted before its first synchronisation
/// point (50 collisions per particle).
fn md_early_args(json: &Path) -> Vec<String> {
    strings(
        &[
            "md",
            "--dim",
            "3",
            "--particles",
            "40000",
            "--container",
            "box",
            "--packing-fraction",
            "0.2",
            "--restitution",
            "0.95",
            "--init",
            "maxwell",
            "--temperature",
            "1",
            "--collisions",
            "60",
            "--quiet",
            "--seed",
            "7",
        ],
        json,
    )
}

/// SIGINT `after` the first checkpoint: the run must exit within 2 s with code 130,
/// write the partial JSON (even with no samples yet) and a checkpoint from
/// which the resumed run ends with the uninterrupted run's JSON. Returns the
/// partial document.
fn early_sigint(args: fn(&Path) -> Vec<String>, after: Duration) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let expected = reference(dir.path(), args);
    let (json, ck) = (dir.path().join("run.json"), dir.path().join("run.ck"));
    // the first periodic checkpoint says that the run is being driven
    let mut child = spawn_with_checkpoint(args(&json), &ck);
    assert!(wait_for(&ck, &mut child), "no checkpoint");
    std::thread::sleep(after);
    interrupted_within(child, Duration::from_secs(2));
    partial_then_resumed(&json, &ck, &expected)
}

/// Ctrl-C in the warm-up of `tail`: acted on within 2 s, a partial JSON
/// that says so (no samples yet), and an exact resume (the checkpoint holds
/// the initial state; the warm-up is repeated).
#[test]
fn tail_sigint_in_the_warmup_acts_at_once() {
    // The warm-up (1000 collisions per particle, ≈ 1.5 s of 2 threads here)
    // is long against the first checkpoint (0.05 s) plus the wait, so that a
    // quiet, fast machine is still in the warm-up when the signal arrives
    // (100 collisions per particle were done in 0.2 s on CI and failed).
    let partial = early_sigint(tail_warmup_args, Duration::from_millis(20));
    assert_eq!(partial["progress"]["in_warmup"], true, "{partial}");
    assert!(partial["error"].as_str().unwrap().contains("warm-up"));
    assert_eq!(partial["parameters"]["warmup"], 1000.0);
}

/// Ctrl-C on `md` early, before its first synchronisation point on this
/// machine (≈ 1 s of 3D events): acted on within 2 s; the checkpoint is the
/// start of the run (or the last synchronisation point), the resumed run
/// exact.
#[test]
fn md_sigint_before_the_first_synchronisation_acts_at_once() {
    let partial = early_sigint(md_early_args, Duration::from_millis(100));
    let reached = partial["collisions_per_particle"].as_f64().unwrap();
    assert!(reached > 0.0 && reached < 60.0, "{partial}");
}

/// Ctrl-C while a large run is still being set up (placing 300000 spheres):
/// the process ends at once with code 130 and a partial JSON that says that
/// nothing was simulated; there is nothing to checkpoint.
#[test]
fn sigint_during_the_setup_ends_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("setup.json");
    let child = Command::new(BIN)
        .args(strings(
            &[
                "md",
                "--dim",
                "3",
                "--particles",
                "300000",
                "--container",
                "box",
                "--packing-fraction",
                "0.3",
                "--collisions",
                "10",
                "--quiet",
            ],
            &json,
        ))
        .current_dir(dir.path())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(150));
    let out = interrupted_within(child, Duration::from_secs(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("nothing was simulated"), "{err}");
    let partial = doc(&json);
    assert_eq!(partial["partial"], true);
    assert_eq!(partial["parameters"]["particles"], 300000);
    assert!(partial["error"].as_str().unwrap().contains("set up"));
    assert!(!dir.path().join("granular-md.checkpoint").exists());
}

/// A periodic checkpoint that cannot be written (its folder replaced by a
/// file while the run goes on: "Not a directory", as a full disk gives "No
/// space left") is a warning: the run continues, warns at each period, and
/// ends with its results — the uninterrupted run's, bit for bit — written
/// where they can be (issue 24: the whole run was lost before).
#[test]
fn a_checkpoint_that_cannot_be_written_is_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let expected = reference(dir.path(), tail_args);
    let (json, folder) = (dir.path().join("run.json"), dir.path().join("cks"));
    std::fs::create_dir(&folder).unwrap();
    let ck = folder.join("run.ck");
    let mut child = spawn_with_checkpoint(tail_args(&json), &ck);
    assert!(wait_for(&ck, &mut child), "no first checkpoint");
    std::fs::remove_dir_all(&folder).unwrap();
    std::fs::write(&folder, b"not a folder").unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("warning: periodic checkpoint not written") && err.contains("run.ck"),
        "{err}"
    );
    assert_eq!(doc(&json), expected);
}

/// A checkpoint moved away from its folder (gone, here a file) resumes from
/// its new place: later checkpoints go to the file resumed from, outputs
/// the checkpoint names but cannot be written are refused up front (exit
/// code 2, naming the output and the override), and `--json` writes the
/// result elsewhere — the uninterrupted run's.
#[test]
fn a_moved_checkpoint_resumes_from_its_new_place() {
    let dir = tempfile::tempdir().unwrap();
    let expected = reference(dir.path(), tail_args);
    let (old, new) = (dir.path().join("old"), dir.path().join("new"));
    std::fs::create_dir(&old).unwrap();
    std::fs::create_dir(&new).unwrap();
    let mut child = spawn_with_checkpoint(tail_args(&old.join("run.json")), &old.join("run.ck"));
    assert!(wait_for(&old.join("run.ck"), &mut child), "no checkpoint");
    let (out, _) = interrupt(child);
    assert_eq!(out.status.code(), Some(130));
    let moved = new.join("moved.ck");
    std::fs::copy(old.join("run.ck"), &moved).unwrap();
    std::fs::remove_dir_all(&old).unwrap();
    std::fs::write(&old, b"not a folder").unwrap();
    let refused = Command::new(BIN)
        .args(["resume", moved.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{err}");
    assert!(err.contains("--json") && err.contains("run.json"), "{err}");
    let json = new.join("run.json");
    let before = std::fs::metadata(&moved).unwrap().modified().unwrap();
    let out = Command::new(BIN)
        .args([
            "resume",
            moved.to_str().unwrap(),
            "--quiet",
            "--checkpoint-every",
            "0.05",
        ])
        .args(["--json", json.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(doc(&json), expected);
    let after = std::fs::metadata(&moved).unwrap().modified().unwrap();
    assert!(
        after > before,
        "the resumed run did not checkpoint to the file it was resumed from"
    );
}

/// Every output is attempted whatever became of the others (issue 24): a
/// CSV whose folder is gone by the end of the run fails the run (exit code
/// 1, naming the file), but the JSON, on a healthy disk, is written — the
/// uninterrupted run's.
#[test]
fn an_output_that_cannot_be_written_does_not_lose_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let expected = reference(dir.path(), tail_args);
    let (json, folder) = (dir.path().join("run.json"), dir.path().join("tables"));
    std::fs::create_dir(&folder).unwrap();
    let ck = dir.path().join("run.ck");
    let mut a = tail_args(&json);
    a.extend(["--csv".into(), folder.join("run.csv").display().to_string()]);
    let mut child = spawn_with_checkpoint(a, &ck);
    assert!(wait_for(&ck, &mut child), "no first checkpoint");
    std::fs::remove_dir_all(&folder).unwrap();
    std::fs::write(&folder, b"not a folder").unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("run.csv"), "{err}");
    assert_eq!(doc(&json), expected);
}
