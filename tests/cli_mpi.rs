//! MPI jobs (feature `mpi`): `cool`, `tail` and `phase` started by `mpirun -n 1/2/3`
//! write the JSON of the single-process run (timing aside); a job killed
//! with SIGKILL at 2 ranks and resumed at 3, or stopped with SIGTERM at 3
//! and resumed as one process, ends identical; bad input, an unwritable
//! output, a rank with other arguments or a killed rank end the whole job
//! with a non-zero exit code (2 for the user's input) within a time limit;
//! where a Slurm cluster answers, the same under `srun --mpi=pmix`.
//!
//! Built without the feature (the default test command), only the refusal
//! of a binary without MPI support that finds itself under an MPI launcher
//! is tested; the MPI tests run with
//! `cargo test --release -p granular-cmd --features mpi --test cli_mpi`
//! (`.ci/run` does; it needs an MPI library and `mpirun`).

use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_granular");

/// Waits for `child` at most `limit`; on time-out kills its process group
/// and fails the test (a job must never hang).
fn wait_limited(mut child: std::process::Child, limit: Duration, what: &str) -> Output {
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > limit {
            let _ = Command::new("kill")
                .args(["-KILL", "--", &format!("-{}", child.id())])
                .status();
            let _ = child.wait();
            panic!("{what}: still running after {limit:?} (hang)");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The granular binary without MPI support refuses to be one of several
/// processes of an MPI launcher (each would run the whole job and write
/// the same files), with exit code 2 and how to build it with MPI.
#[cfg(not(feature = "mpi"))]
#[test]
fn without_the_feature_a_launched_process_is_refused() {
    let child = Command::new(BIN)
        .args(["cool", "--particles", "100", "--replicas", "2", "--quiet"])
        .env("OMPI_COMM_WORLD_SIZE", "2")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = wait_limited(child, Duration::from_secs(30), "refusal");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--features mpi"), "{err}");
    eprintln!(
        "note: the MPI tests of this file were skipped (feature `mpi` not enabled); run them with \
         `cargo test --release -p granular-cmd --features mpi --test cli_mpi`"
    );
}

#[cfg(feature = "mpi")]
mod with_mpi {
    use super::*;
    use serde_json::Value;
    use std::os::unix::process::CommandExt;
    use std::path::Path;

    /// The time limit of one job (the jobs here take about a second).
    const LIMIT: Duration = Duration::from_secs(120);

    /// True if `mpirun` is Open MPI's (which needs `--oversubscribe` for 3
    /// ranks on 2 cores, and an explicit consent to run as root).
    fn open_mpi() -> bool {
        let out = Command::new("mpirun")
            .arg("--version")
            .output()
            .expect("mpirun not found: install an MPI launcher (see .ci/run)");
        let text = String::from_utf8_lossy(&out.stdout).to_lowercase();
        text.contains("open mpi") || text.contains("open-mpi") || text.contains("openrte")
    }

    /// `mpirun -n ranks` of the binary with `args`, in a process group of
    /// its own (so that the whole job can be killed), loopback only.
    fn mpirun(ranks: usize, args: &[String]) -> Command {
        let mut c = Command::new("mpirun");
        c.args(["-n", &ranks.to_string()]);
        if open_mpi() {
            c.arg("--oversubscribe");
            c.env("OMPI_ALLOW_RUN_AS_ROOT", "1")
                .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
                .env("OMPI_MCA_btl_tcp_if_include", "lo")
                .env("OMPI_MCA_oob_tcp_if_include", "lo");
        }
        c.arg(BIN).args(args).process_group(0);
        // (no terminal: mpirun forwards its input to rank 0, and in a
        // process group of its own a read from the terminal would stop it)
        c.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        c
    }

    /// The process ids of the `n` ranks of the job `child` (the launcher's
    /// children, of any of its threads, that run the binary).
    fn rank_pids(child: &mut std::process::Child, n: usize) -> Vec<String> {
        let start = Instant::now();
        loop {
            let ranks: Vec<String> = std::fs::read_dir(format!("/proc/{}/task", child.id()))
                .map(|d| d.flatten().collect::<Vec<_>>())
                .unwrap_or_default()
                .iter()
                .filter_map(|t| std::fs::read_to_string(t.path().join("children")).ok())
                .flat_map(|c| c.split_whitespace().map(String::from).collect::<Vec<_>>())
                .filter(|pid| {
                    std::fs::read(format!("/proc/{pid}/cmdline"))
                        .is_ok_and(|c| String::from_utf8_lossy(&c).contains(BIN))
                })
                .collect();
            if ranks.len() == n {
                return ranks;
            }
            assert!(start.elapsed() < LIMIT, "the ranks did not start");
            assert!(child.try_wait().unwrap().is_none(), "the job ended early");
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Runs `cmd` to its end within [`LIMIT`].
    fn finish(mut cmd: Command, what: &str) -> Output {
        let t0 = Instant::now();
        let out = wait_limited(cmd.spawn().unwrap(), LIMIT, what);
        eprintln!("{what}: {:.1} s", t0.elapsed().as_secs_f64());
        out
    }

    fn ok(out: &Output, what: &str) {
        assert!(
            out.status.success(),
            "{what}: {:?}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }

    /// The document at `path` and its timing block, apart.
    fn doc(path: &Path) -> (Value, Value) {
        let mut v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let timing = v.as_object_mut().unwrap().remove("timing").unwrap();
        (v, timing)
    }

    fn strings(line: &str, json: &Path) -> Vec<String> {
        line.split_whitespace()
            .map(String::from)
            .chain(["--json".into(), json.to_str().unwrap().into()])
            .collect()
    }

    /// The single-process run's document, then `mpirun -n 1, 2, 3`'s: the
    /// same but for the timing block, which names the ranks and the bytes
    /// they received (none for one rank: its document is the single-process
    /// one exactly). Returns the bytes of the results per rank count.
    fn identical_for_1_2_3_ranks(line: &str) -> Vec<u64> {
        let dir = tempfile::tempdir().unwrap();
        let solo = dir.path().join("solo.json");
        let mut one = Command::new(BIN);
        one.args(strings(line, &solo))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        ok(&finish(one, "single process"), "single process");
        let (expected, timing) = doc(&solo);
        assert!(timing.get("mpi").is_none());
        let mut results = Vec::new();
        for n in 1..=3 {
            let json = dir.path().join(format!("n{n}.json"));
            let out = finish(mpirun(n, &strings(line, &json)), "mpirun");
            ok(&out, &format!("mpirun -n {n}"));
            let (got, timing) = doc(&json);
            assert_eq!(got, expected, "mpirun -n {n}: {line}");
            if n == 1 {
                assert!(timing.get("mpi").is_none(), "{timing}");
            } else {
                assert_eq!(timing["mpi"]["ranks"], n, "{timing}");
                let bytes = &timing["mpi"]["bytes_received"];
                results.push(bytes["results"].as_u64().unwrap());
                assert!(bytes["results"].as_u64().unwrap() > 0, "{timing}");
                assert_eq!(
                    bytes["checkpoints"], 0,
                    "no checkpoint was written: {timing}"
                );
            }
            // only rank 0 prints: the summary appears once
            let stdout = String::from_utf8_lossy(&out.stdout);
            let first = stdout.lines().next().unwrap_or_default();
            assert_eq!(stdout.matches(first).count(), 1, "mpirun -n {n}: {stdout}");
        }
        results
    }

    #[test]
    fn tail_json_is_identical_for_1_2_3_ranks() {
        let line = "tail --particles 2000 --replicas 3 --collisions 150 --warmup 10 --quiet \
                    --threads 1 --seed 7";
        identical_for_1_2_3_ranks(line);
    }

    /// The deep-tail sampler pools its pilot data over the ranks (the
    /// levels are the same for every replica): the JSON is still the
    /// single-process one.
    #[test]
    fn deep_tail_json_is_identical_for_1_2_3_ranks() {
        let line = "tail --deep --depth 1e-8 --tracers 100 --deep-pilot 5 --particles 3000 \
                    --replicas 3 --collisions 60 --warmup 10 --quiet --threads 1 --seed 9";
        identical_for_1_2_3_ranks(line);
    }

    #[test]
    fn cool_json_is_identical_for_1_2_3_ranks() {
        // 4 replicas in blocks 2+2 and 2+1+1 (unequal blocks)
        let line = "cool --particles 2000 --replicas 4 --collisions 20 --samples 20 --quiet \
                    --threads 1 --seed 8";
        identical_for_1_2_3_ranks(line);
    }

    /// On the time axis the steps are bounded in collisions per replica, so
    /// the ranks' blocks may stand at different sample points after a step
    /// and end at different steps (the ranks agree on the completion): the
    /// JSON is still the single-process one.
    #[test]
    fn cool_time_axis_json_is_identical_for_1_2_3_ranks() {
        let line = "cool --model maxwell --particles 2000 --replicas 4 --t-end 40 --samples 10 \
                    --quiet --threads 1 --seed 8";
        identical_for_1_2_3_ranks(line);
    }

    /// The runs of a phase sweep are spread over the ranks by cost (not in
    /// blocks) and gathered in job order: the document, boundary fits and
    /// bootstrap included, is the single-process one.
    #[test]
    fn phase_json_is_identical_for_1_2_3_ranks() {
        let line = "phase --quick --points 3 --collisions 40 --bootstrap 40 --quiet --threads 1 \
                    --seed 5";
        identical_for_1_2_3_ranks(line);
    }

    /// The run's command line with a checkpoint every 0.05 s.
    fn with_checkpoint(line: &str, json: &Path, ck: &Path) -> Vec<String> {
        let mut a = strings(line, json);
        a.extend([
            "--checkpoint".into(),
            ck.to_str().unwrap().into(),
            "--checkpoint-every".into(),
            "0.05".into(),
        ]);
        a
    }

    /// Waits until `ck` exists and was rewritten once (a checkpoint in the
    /// middle of the run, not only the warm-up's); false if the job ended.
    fn wait_for_checkpoints(ck: &Path, child: &mut std::process::Child) -> bool {
        let start = Instant::now();
        let mut first = None;
        while start.elapsed() < LIMIT {
            if let Ok(m) = std::fs::metadata(ck).and_then(|m| m.modified()) {
                match first {
                    None => first = Some(m),
                    Some(f) if m != f => return true,
                    _ => {}
                }
            }
            if child.try_wait().unwrap().is_some() {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }

    fn resume(ranks: Option<usize>, ck: &Path) -> Output {
        let args = vec!["resume".to_string(), ck.to_str().unwrap().to_string()];
        let cmd = match ranks {
            Some(n) => mpirun(n, &args),
            None => {
                let mut c = Command::new(BIN);
                c.args(&args).stdout(Stdio::piped()).stderr(Stdio::piped());
                c
            }
        };
        finish(cmd, "resume")
    }

    // (long enough that the ranks checkpoint before the end: 800 collisions
    // per particle took 0.3 s with the faster DSMC engine, and the job ended
    // before its first checkpoint)
    const LONG_TAIL: &str = "tail --particles 3000 --replicas 3 --collisions 4000 --warmup 10 \
                             --quiet --threads 1 --seed 4";

    fn reference(dir: &Path, line: &str) -> Value {
        let full = dir.join("full.json");
        let mut one = Command::new(BIN);
        one.args(strings(line, &full))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        ok(&finish(one, "reference"), "reference");
        doc(&full).0
    }

    /// A job of 2 ranks killed with SIGKILL (all its processes) after a
    /// checkpoint in the middle of the run, resumed with 3 ranks, ends with
    /// the uninterrupted single-process document.
    #[test]
    fn sigkilled_2_ranks_resumed_with_3_is_identical() {
        killed_at_2_ranks_resumed_with_3(LONG_TAIL);
    }

    /// The same for a phase sweep: the checkpoint holds the finished runs
    /// of both ranks, and the runs left are assigned anew over 3.
    #[test]
    fn sigkilled_phase_at_2_ranks_resumed_with_3_is_identical() {
        killed_at_2_ranks_resumed_with_3(
            "phase --quick --points 3 --collisions 200 --bootstrap 40 --quiet --threads 1 \
             --seed 6",
        );
    }

    fn killed_at_2_ranks_resumed_with_3(line: &str) {
        let dir = tempfile::tempdir().unwrap();
        let expected = reference(dir.path(), line);
        let (json, ck) = (dir.path().join("run.json"), dir.path().join("run.ck"));
        let mut child = mpirun(2, &with_checkpoint(line, &json, &ck))
            .spawn()
            .unwrap();
        let started = wait_for_checkpoints(&ck, &mut child);
        let _ = Command::new("kill")
            .args(["-KILL", "--", &format!("-{}", child.id())])
            .status();
        let _ = child.wait();
        assert!(started, "the job ended before a checkpoint in the middle");
        assert!(!json.exists(), "killed before the end: no final JSON yet");
        let out = resume(Some(3), &ck);
        ok(&out, "resume -n 3");
        let (got, timing) = doc(&json);
        assert_eq!(got, expected);
        assert!(
            timing["mpi"]["bytes_received"]["checkpoints"]
                .as_u64()
                .unwrap()
                > 0
        );
    }

    /// SIGTERM to the ranks (as a scheduler sends it): partial results and
    /// a checkpoint are written, every rank exits with 130; resumed as one
    /// process, the run ends identical.
    #[test]
    fn sigterm_writes_the_checkpoint_and_resumes_in_one_process() {
        let dir = tempfile::tempdir().unwrap();
        let expected = reference(dir.path(), LONG_TAIL);
        let (json, ck) = (dir.path().join("run.json"), dir.path().join("run.ck"));
        let mut child = mpirun(3, &with_checkpoint(LONG_TAIL, &json, &ck))
            .spawn()
            .unwrap();
        assert!(
            wait_for_checkpoints(&ck, &mut child),
            "the job ended before a checkpoint in the middle"
        );
        // as a scheduler does (Slurm signals every task of the step)
        for pid in rank_pids(&mut child, 3) {
            Command::new("kill").args(["-TERM", &pid]).status().unwrap();
        }
        let out = wait_limited(child, LIMIT, "SIGTERM");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success(),
            "ended before the signal arrived: {err}"
        );
        assert!(err.contains("partial results written"), "{err}");
        assert!(err.contains("checkpoint written"), "{err}");
        assert_eq!(doc(&json).0["partial"], true, "{err}");
        ok(&resume(None, &ck), "resume");
        assert_eq!(doc(&json).0, expected);
    }

    /// Exit code and stderr of a job that must fail.
    fn fails(cmd: Command, what: &str) -> (Option<i32>, String) {
        let out = finish(cmd, what);
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    }

    fn a(line: &str) -> Vec<String> {
        line.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn bad_input_and_failing_ranks_end_the_job_with_exit_2() {
        let dir = tempfile::tempdir().unwrap();
        let unwritable = dir.path().join("no/such/dir/out.json");
        let small = |more: &str| a(&format!("tail --collisions 40 --warmup 5 --quiet {more}"));
        let cases: Vec<(Vec<String>, usize, &str)> = vec![
            (small("--replicas 3 --restitution 2"), 2, "restitution"),
            (small("--replicas 3 --restitution 2"), 3, "restitution"),
            (
                strings("cool --particles 500 --replicas 2 --quiet", &unwritable),
                2,
                "no/such/dir",
            ),
            (a("tail --particles 5 --replicas 3 --quiet"), 3, "particles"),
            // more ranks than replicas
            (small("--particles 500 --replicas 2"), 3, "replicas"),
            (
                a("phase --quick --restitution-range 0.9,0.5"),
                2,
                "restitution-range",
            ),
            // commands that do not split over ranks
            (a("md --particles 100 --quiet"), 2, "not distributed"),
        ];
        for (args, n, word) in cases {
            let (code, err) = fails(mpirun(n, &args), "bad input");
            assert_eq!(code, Some(2), "-n {n} {args:?}: {err}");
            assert!(
                err.contains("rank 0") || err.contains("ranks 0"),
                "-n {n} {args:?}: {err}"
            );
            assert!(err.contains(word), "-n {n} {args:?}: {word}: {err}");
        }
        // a checkpoint that does not exist (read by rank 0)
        let missing = dir.path().join("missing.ck");
        let (code, err) = fails(
            mpirun(2, &a(&format!("resume {}", missing.display()))),
            "resume",
        );
        assert_eq!(code, Some(2), "{err}");
        assert!(err.contains("missing.ck"), "{err}");
        // rank 1 started with another command line (MPMD launch): named
        if open_mpi() {
            let mut c = mpirun(1, &small("--particles 500 --replicas 3"));
            c.args([":", "-n", "1", BIN])
                .args(small("--particles 500 --replicas 3 --seed 9"));
            let (code, err) = fails(c, "other arguments");
            assert_eq!(code, Some(2), "{err}");
            assert!(err.contains("rank 1"), "{err}");
            assert!(err.contains("same command line"), "{err}");
        }
    }

    /// True if a Slurm cluster answers here (`sinfo` lists an idle or
    /// mixed node) and `srun` has the PMIx plugin that Open MPI uses.
    fn slurm() -> bool {
        let answers = |cmd: &mut Command| {
            cmd.stdin(Stdio::null())
                .stderr(Stdio::null())
                .output()
                .is_ok_and(|o| o.status.success() && !o.stdout.is_empty())
        };
        answers(Command::new("timeout").args(["10", "sinfo", "-h", "-t", "idle,mix"]))
            && Command::new("srun")
                .arg("--mpi=list")
                .output()
                .is_ok_and(|o| {
                    String::from_utf8_lossy(&o.stdout).contains("pmix")
                        || String::from_utf8_lossy(&o.stderr).contains("pmix")
                })
    }

    /// Under Slurm's `srun --mpi=pmix` (the launcher of clusters; found by
    /// its PMIx environment): the same JSON as one process, and bad input
    /// ends every task with exit code 2. Skipped, with a note, where no
    /// Slurm cluster answers (the CI machine has none).
    #[test]
    fn under_srun_the_json_is_identical_and_bad_input_exits_2() {
        if !slurm() {
            eprintln!("note: skipped: no Slurm cluster with srun --mpi=pmix answers here");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let line = "tail --particles 2000 --replicas 3 --collisions 150 --warmup 10 --quiet \
                    --threads 1 --seed 7";
        let expected = reference(dir.path(), line);
        let json = dir.path().join("srun.json");
        let srun = |n: usize, args: &[String]| {
            let mut c = Command::new("srun");
            c.args(["--mpi=pmix", "--overcommit", "-n", &n.to_string(), BIN])
                .args(args)
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .process_group(0);
            c
        };
        let out = finish(srun(3, &strings(line, &json)), "srun -n 3");
        ok(&out, "srun -n 3");
        let (got, timing) = doc(&json);
        assert_eq!(got, expected);
        assert_eq!(timing["mpi"]["ranks"], 3, "{timing}");
        let (code, err) = fails(
            srun(2, &a("tail --restitution 2 --quiet")),
            "srun bad input",
        );
        assert_eq!(code, Some(2), "{err}");
        assert!(
            err.contains("rank 0") && err.contains("restitution"),
            "{err}"
        );
    }

    /// A rank killed from outside ends the job (non-zero, no hang).
    #[test]
    fn a_killed_rank_ends_the_job() {
        let dir = tempfile::tempdir().unwrap();
        let json = dir.path().join("run.json");
        let mut child = mpirun(2, &strings(LONG_TAIL, &json)).spawn().unwrap();
        let rank = rank_pids(&mut child, 2).pop().unwrap();
        std::thread::sleep(Duration::from_millis(300));
        Command::new("kill")
            .args(["-KILL", &rank])
            .status()
            .unwrap();
        let out = wait_limited(child, LIMIT, "killed rank");
        assert!(!out.status.success(), "{:?}", out.status);
        assert!(!json.exists(), "no result from a job that lost a rank");
    }
}
