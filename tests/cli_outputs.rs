//! What a run leaves behind and what it says: every output file (JSON, CSV,
//! PNG and SVG figures, checkpoints) is an ordinary file of mode 0644 written
//! by the one atomic writer; a fit problem found after the run keeps the
//! trace (exit code 3); `resume --quiet` is accepted; the summaries compare
//! with approximate theory in relative terms (σ only against exact results),
//! call disks disks, and quote no Rust debug strings.

use std::path::Path;
use std::process::{Command, Output};

fn granular(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_granular"))
        .args(args)
        .output()
        .expect("run granular")
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// True if the line gives a deviation in units of σ ("+0.35 σ"), as
/// opposed to the diameter σ in a formula.
fn in_sigmas(line: &str) -> bool {
    line.split_whitespace()
        .any(|w| w.trim_end_matches([')', ';', ',']) == "σ")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[cfg(unix)]
fn mode(p: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p).unwrap().permissions().mode() & 0o777
}

/// A PNG file: the signature, and a size that means something was drawn.
fn is_png(p: &Path) -> bool {
    let b = std::fs::read(p).unwrap();
    b.len() > 5_000 && b.starts_with(b"\x89PNG\r\n\x1a\n")
}

#[test]
#[cfg(unix)]
fn every_output_is_an_ordinary_0644_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let f = |n: &str| d.join(n);
    let (cj, cc) = (f("c.json"), f("c.csv"));
    ok(&granular(&cool_args(
        s(&cj),
        s(&cc),
        &[
            "--plot",
            s(&f("c.png")),
            "--checkpoint",
            s(&f("c.ck")),
            "--checkpoint-every",
            "1e-9",
        ],
    )));
    for plot in ["t.png", "t.svg"] {
        ok(&granular(&[
            "tail",
            "--particles",
            "2000",
            "--replicas",
            "2",
            "--collisions",
            "100",
            "--warmup",
            "5",
            "--quiet",
            "--plot",
            s(&f(plot)),
        ]));
    }
    ok(&granular(&[
        "md",
        "--particles",
        "500",
        "--container-radius",
        "40",
        "--collisions",
        "20",
        "--snapshot-window",
        "5",
        "--quiet",
        "--snapshot",
        s(&f("m.png")),
        "--json",
        s(&f("m.json")),
    ]));
    for n in [
        "c.json", "c.csv", "c.png", "c.ck", "t.png", "t.svg", "m.png", "m.json",
    ] {
        assert_eq!(mode(&f(n)), 0o644, "{n}");
    }
    for n in ["c.png", "t.png", "m.png"] {
        assert!(is_png(&f(n)), "{n} is not a drawn PNG");
    }
    assert!(std::fs::read_to_string(f("t.svg"))
        .unwrap()
        .contains("<svg"));
    // no temporary file left behind
    let left: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

/// The validation figures and the thermal-wall snapshot, re-rendered from
/// the committed report: PNGs of mode 0644, and the report says what it
/// rendered.
#[test]
#[cfg(unix)]
fn validation_figures_are_0644_pngs() {
    let dir = tempfile::tempdir().unwrap();
    let report = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/validation/results/report.json"
    );
    let out = granular(&["validate", "--from-json", report, "--out", s(dir.path())]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    // (the committed full report has one failing case: exit code 1)
    assert!(matches!(out.status.code(), Some(0 | 1)), "{stdout}");
    assert!(
        stdout.contains("rendering the full report") && stdout.contains("no simulation"),
        "{stdout}"
    );
    let mut pngs = 0;
    for e in std::fs::read_dir(dir.path()).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "png") {
            assert_eq!(mode(&p), 0o644, "{}", p.display());
            assert!(is_png(&p), "{}", p.display());
            pngs += 1;
        }
    }
    assert!(pngs >= 20, "{pngs} figures");
    assert_eq!(mode(&dir.path().join("report.md")), 0o644);
}

fn cool_args<'a>(json: &'a str, csv: &'a str, more: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
        "cool",
        "--particles",
        "2000",
        "--replicas",
        "2",
        "--collisions",
        "10",
        "--samples",
        "20",
        "--quiet",
        "--json",
        json,
        "--csv",
        csv,
    ];
    v.extend_from_slice(more);
    v
}

/// A fit window found empty after the run: the trace is written (JSON with
/// `fit: null` and the reason, CSV), the reason is printed, exit code 3.
/// What can be seen before the run (time axis) is refused before it.
#[test]
fn empty_fit_window_keeps_the_trace() {
    let dir = tempfile::tempdir().unwrap();
    let (json, csv) = (dir.path().join("fs.json"), dir.path().join("fs.csv"));
    let out = granular(&cool_args(s(&json), s(&csv), &["--fit-start", "1000"]));
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(stderr.contains("fit window") && stderr.contains("trace was written"));
    assert!(stdout.contains("no fit:"), "{stdout}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(doc["fit"].is_null());
    assert!(doc["fit_error"].as_str().unwrap().contains("fit window"));
    assert_eq!(doc["trace"].as_array().unwrap().len(), 21);
    assert!(doc["theory"]["a2"].is_f64());
    // three `#` provenance lines, the column names, 21 rows
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 25);
    // the time axis: the window is known before the run, refused at once
    let (json2, csv2) = (dir.path().join("t.json"), dir.path().join("t.csv"));
    let out = granular(&[
        "cool",
        "--t-end",
        "5",
        "--fit-start",
        "6",
        "--quiet",
        "--json",
        s(&json2),
        "--csv",
        s(&csv2),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("fit window") && stderr.contains("fit-start"),
        "{stderr}"
    );
    assert!(!json2.exists() && !csv2.exists());
}

/// `granular resume FILE --quiet` is accepted like every long command's
/// `--quiet`, and the resumed run ends as the uninterrupted one.
#[test]
fn resume_accepts_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let (json, csv, ck) = (
        dir.path().join("r.json"),
        dir.path().join("r.csv"),
        dir.path().join("r.ck"),
    );
    ok(&granular(&cool_args(
        s(&json),
        s(&csv),
        &["--checkpoint", s(&ck), "--checkpoint-every", "1e-9"],
    )));
    let first = std::fs::read_to_string(&json).unwrap();
    let out = granular(&["resume", s(&ck), "--quiet", "--threads", "1"]);
    ok(&out);
    let strip = |t: &str| {
        let mut v: serde_json::Value = serde_json::from_str(t).unwrap();
        v.as_object_mut().unwrap().remove("timing");
        v
    };
    assert_eq!(
        strip(&first),
        strip(&std::fs::read_to_string(&json).unwrap())
    );
}

/// Comparisons with approximate theory are relative, with exact results in
/// σ; "hard disks" in d = 2; t_max within the trace.
#[test]
fn summaries_say_what_they_mean() {
    let dir = tempfile::tempdir().unwrap();
    let (json, csv) = (dir.path().join("c.json"), dir.path().join("c.csv"));
    let out = ok(&granular(&cool_args(s(&json), s(&csv), &[])));
    assert!(
        out.contains("hard disks") && !out.contains("hard spheres"),
        "{out}"
    );
    let line = out
        .lines()
        .find(|l| l.contains("approximate theory"))
        .unwrap();
    assert!(line.contains('%') && !in_sigmas(line), "{line}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let last_t = doc["trace"].as_array().unwrap().last().unwrap()["t"]
        .as_f64()
        .unwrap();
    assert!(doc["fit"]["t_max"].as_f64().unwrap() <= last_t);

    // tail, hard spheres: every theory comparison is approximate; the
    // Maxwell model: exact results, in σ
    let tail = |model: &str| {
        ok(&granular(&[
            "tail",
            "--model",
            model,
            "--particles",
            "2000",
            "--replicas",
            "2",
            "--collisions",
            "200",
            "--warmup",
            "10",
            "--quiet",
        ]))
    };
    let out = tail("hard-sphere");
    for key in ["a2 =", "ζ/ω =", "A = ζ/√T"] {
        let l = out
            .lines()
            .find(|l| l.trim_start().starts_with(key))
            .unwrap();
        assert!(l.contains("approximate theory") && !in_sigmas(l), "{l}");
    }
    assert!(out.contains("hard spheres"));
    // the local slope: the deepest bin resolved to 10 %
    assert!(out.contains("deepest bin resolved to 10 %") || out.contains("no bin resolved"));
    let out = tail("maxwell");
    let l = out
        .lines()
        .find(|l| l.trim_start().starts_with("a2 ="))
        .unwrap();
    assert!(l.contains("exact") && in_sigmas(l), "{l}");

    // md: no Rust debug quoting, disks
    let out = ok(&granular(&[
        "md",
        "--particles",
        "300",
        "--container-radius",
        "30",
        "--collisions",
        "10",
        "--quiet",
    ]));
    assert!(!out.contains('"'), "{out}");
    assert!(
        out.contains("hard disks") && out.contains("circle (elastic wall)"),
        "{out}"
    );

    // bench: the model in words, in the table and the JSON
    let bj = dir.path().join("b.json");
    let out = ok(&granular(&[
        "bench",
        "dsmc",
        "--particles",
        "1000",
        "--threads",
        "1",
        "--collisions-total",
        "20000",
        "--json",
        s(&bj),
    ]));
    assert!(
        out.contains("hard spheres") && !out.contains("HardSphere"),
        "{out}"
    );
    let b: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&bj).unwrap()).unwrap();
    assert_eq!(b["results"][0]["model"], "hard-sphere");
    let help = ok(&granular(&["bench", "--help"]));
    assert!(!help.contains("granular bench --help"), "{help}");
}

/// `--npz` writes numpy's zip of `.npy` arrays with the CSV's columns, and
/// every CSV begins with the three `#` lines (command and version, command
/// line, parameters) before the column names.
#[test]
fn npz_arrays_and_csv_provenance() {
    use ndarray_npy::NpzReader;
    let dir = tempfile::tempdir().unwrap();
    let (json, csv, npz) = (
        dir.path().join("c.json"),
        dir.path().join("c.csv"),
        dir.path().join("c.npz"),
    );
    ok(&granular(&cool_args(
        s(&json),
        s(&csv),
        &["--npz", s(&npz), "--seed", "4"],
    )));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        format!("# granular {}: cool", env!("CARGO_PKG_VERSION"))
    );
    assert!(
        lines[1].starts_with("# command line: granular cool "),
        "{}",
        lines[1]
    );
    let params: serde_json::Value =
        serde_json::from_str(lines[2].strip_prefix("# parameters: ").unwrap()).unwrap();
    assert_eq!(params, doc["parameters"]);
    assert!(lines[3].starts_with("t,collisions_per_particle,temperature"));
    let mut z = NpzReader::new(std::fs::File::open(&npz).unwrap()).unwrap();
    let names = z.names().unwrap();
    for n in [
        "t",
        "collisions_per_particle",
        "temperature",
        "temperature_stderr",
        "a2",
        "a2_stderr",
    ] {
        assert!(
            names.iter().any(|x| x == n || x == &format!("{n}.npy")),
            "{n} in {names:?}"
        );
    }
    let t: ndarray::Array1<f64> = z.by_name("temperature").unwrap();
    let trace = doc["trace"].as_array().unwrap();
    assert_eq!(t.len(), trace.len());
    for (a, p) in t.iter().zip(trace) {
        assert_eq!(*a, p["temperature"].as_f64().unwrap());
    }
}

/// A standard output closed by its reader (`granular tail … | head -1`)
/// loses the summary lines, not the run: exit code 0, no panic, and the
/// JSON is written (before, `println!` panicked on the broken pipe and the
/// files after the summary were never written).
#[test]
fn a_closed_stdout_loses_only_the_summary() {
    use std::process::Stdio;
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("tail.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_granular"))
        .args([
            "tail",
            "--particles",
            "500",
            "--collisions",
            "40",
            "--warmup",
            "5",
            "--quiet",
            "--json",
            s(&json),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // the reader goes away before the first line
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{:?}: {err}", out.status);
    assert!(!err.contains("panicked"), "{err}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(doc["command"], "tail");
}
