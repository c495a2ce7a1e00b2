//! Golden outputs: the files and summaries of representative `granular`
//! runs (the README's examples at small sizes, every study, the figures,
//! the validation report re-rendered, and the resumption of checkpoints
//! written by an earlier build) compared byte for byte with the outputs
//! recorded in `tests/golden/` by the build before the library took over
//! the studies' specs, runs and documents (commit e4911ed). Any difference
//! fails, except in the fields that depend on the wall clock:
//!
//! - JSON: every value inside a `"timing"` object (wall seconds, rates;
//!   `timing.mpi` byte counts), and `"wall_seconds"` and `"cpu_seconds"`
//!   wherever they are (the tail survey's rows);
//! - the tail survey's README.md: its `CPU s` column;
//! - the summaries on stdout: a number followed by `s`, `s wall`,
//!   `collisions/s`, `z-values/s`, `per CPU second`, `tracer candidates/s`;
//! - checkpoint files (`*.ck`, `*.checkpoint`) and the survey's `*.cpu`
//!   files are not compared (they hold wall-clock seconds and the state at
//!   a wall-clock-dependent point; their resumption is compared instead).
//!
//! Text outputs (JSON, CSV, Markdown, stdout) are stored masked in
//! `tests/golden/CASE/`, so that a failure shows the difference; figures,
//! npz archives, SVGs and the validation report's `report.json` by size
//! and two checksums (CRC-32 and FNV-1a 64)
//! in `tests/golden/CASE/binary.txt`. Cases whose name begins with
//! `resume-` continue a checkpoint that the earlier build wrote
//! (`tests/golden/CASE/input/`). `GRANULAR_GOLDEN=record cargo test
//! --release --test golden` records the outputs (and, for the resume cases
//! without one, a checkpoint) instead of comparing, of this build or of the one named
//! by `GRANULAR_GOLDEN_BIN` (after a merge that changes results on purpose:
//! the build of the merged commit before the move). The input of
//! `validate-render` (`input/report-in.json`) is the report of a `granular
//! validate --quick` run with the thermal-wall snapshot thinned to every
//! tenth particle (to keep it small).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The command compared (or recorded): this build's, or `GRANULAR_GOLDEN_BIN`
/// (the build of an earlier commit, to record its outputs).
fn bin() -> String {
    std::env::var("GRANULAR_GOLDEN_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_granular").into())
}
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// One run: its arguments (run in an empty directory, outputs named
/// relative to it) and, for a resume case, the run that writes the
/// checkpoint it resumes (recording only).
struct Case {
    args: &'static [&'static str],
    checkpoint_from: Option<&'static [&'static str]>,
}

fn golden_dir(name: &str) -> PathBuf {
    Path::new(ROOT).join("tests/golden").join(name)
}

fn recording() -> bool {
    std::env::var("GRANULAR_GOLDEN").is_ok_and(|v| v == "record")
}

/// FNV-1a, 64 bits.
fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// A number as the summaries print it ("0.10", "4.01e6", "-3.2e-1").
fn is_number(s: &str) -> bool {
    !s.is_empty() && s.parse::<f64>().is_ok()
}

fn strip(s: &str) -> &str {
    s.trim_matches(|c: char| matches!(c, '(' | ')' | ',' | ';' | ':'))
}

/// The summary with its wall-clock numbers replaced by `#`.
fn mask_stdout(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        let words: Vec<&str> = line.split(' ').collect();
        let masked: Vec<String> = (0..words.len())
            .map(|i| {
                let w = words[i];
                let next = words.get(i + 1).map_or("", |n| strip(n));
                let next2 = words.get(i + 2).map_or("", |n| strip(n));
                let timed = matches!(next, "s" | "collisions/s" | "z-values/s")
                    || (next == "per" && next2 == "CPU")
                    || (next == "tracer" && next2.starts_with("candidates/s"));
                if timed && is_number(strip(w)) {
                    w.replace(strip(w), "#")
                } else {
                    w.to_string()
                }
            })
            .collect();
        out.push_str(&masked.join(" "));
        out.push('\n');
    }
    out
}

/// Pretty-printed JSON with the values inside `"timing"` objects and of
/// `"wall_seconds"` and `"cpu_seconds"` replaced by `"#"` (line by line: everything else stays
/// byte for byte).
fn mask_json(text: &str) -> String {
    let mut out = String::new();
    // the indentation of the open "timing" object, if inside one
    let mut timing: Option<usize> = None;
    for line in text.split_inclusive('\n') {
        let body = line.trim_end_matches('\n');
        let indent = body.len() - body.trim_start().len();
        let trimmed = body.trim_start();
        if let Some(open) = timing {
            if indent <= open {
                timing = None; // the closing brace
            } else {
                out.push_str(&mask_value(body));
                out.push('\n');
                continue;
            }
        }
        if trimmed.starts_with("\"timing\": {")
            && !trimmed.ends_with('}')
            && !trimmed.ends_with("},")
        {
            timing = Some(indent);
        }
        if trimmed.starts_with("\"cpu_seconds\": ") || trimmed.starts_with("\"wall_seconds\": ") {
            out.push_str(&mask_value(body));
            out.push('\n');
            continue;
        }
        out.push_str(line);
    }
    out
}

/// `"key": value,` → `"key": "#",` (lines that open or close an object or
/// array stay).
fn mask_value(line: &str) -> String {
    let Some(colon) = line.find("\": ") else {
        return line.to_string();
    };
    let (key, rest) = line.split_at(colon + 3);
    if rest.starts_with('{') || rest.starts_with('[') {
        return line.to_string();
    }
    let comma = if rest.ends_with(',') { "," } else { "" };
    format!("{key}\"#\"{comma}")
}

/// The survey's table with its `CPU s` column masked.
fn mask_markdown(text: &str) -> String {
    let mut out = String::new();
    let mut cpu_column: Option<usize> = None;
    for line in text.split_inclusive('\n') {
        let body = line.trim_end_matches('\n');
        if body.starts_with('|') {
            let cells: Vec<&str> = body.split('|').collect();
            if let Some(k) = cells.iter().position(|c| c.trim() == "CPU s") {
                cpu_column = Some(k);
            } else if let Some(k) = cpu_column {
                if cells.len() > k && is_number(cells[k].trim()) {
                    let mut c: Vec<String> = cells.iter().map(|s| s.to_string()).collect();
                    c[k] = " # ".into();
                    out.push_str(&c.join("|"));
                    out.push('\n');
                    continue;
                }
            }
        } else {
            cpu_column = None;
        }
        out.push_str(line);
    }
    out
}

/// Every file under `dir` (relative paths), in order.
fn files(dir: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.push(p.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

/// How an output is compared: masked text, by checksum, or not at all.
enum Kind {
    Text(fn(&str) -> String),
    Binary,
    Skip,
}

fn kind(path: &Path) -> Kind {
    // the validation report's data (its prose is report.md): by checksum
    if path.file_name().is_some_and(|n| n == "report.json") {
        return Kind::Binary;
    }
    match path.extension().and_then(|e| e.to_str()).unwrap_or("") {
        "json" => Kind::Text(mask_json),
        "md" => Kind::Text(mask_markdown),
        "csv" | "args" => Kind::Text(|s| s.to_string()),
        "ck" | "checkpoint" | "cpu" => Kind::Skip,
        _ => Kind::Binary,
    }
}

/// The outputs of a run in `dir` (its inputs excluded): text by name,
/// binaries as "size crc32 fnv64".
fn outputs(dir: &Path, inputs: &[PathBuf]) -> (BTreeMap<String, String>, BTreeMap<String, String>) {
    let (mut text, mut binary) = (BTreeMap::new(), BTreeMap::new());
    for rel in files(dir) {
        if inputs.contains(&rel) {
            continue;
        }
        let name = rel.to_string_lossy().replace('\\', "/");
        let bytes = std::fs::read(dir.join(&rel)).unwrap();
        match kind(&rel) {
            Kind::Text(mask) => {
                let s = String::from_utf8(bytes).expect("a text output");
                text.insert(name, mask(&s));
            }
            Kind::Binary => {
                let sum = format!(
                    "{} {:08x} {:016x}",
                    bytes.len(),
                    crc32fast::hash(&bytes),
                    fnv(&bytes)
                );
                binary.insert(name, sum);
            }
            Kind::Skip => {}
        }
    }
    (text, binary)
}

fn run(dir: &Path, args: &[&str]) -> (i32, String) {
    let out = Command::new(bin())
        .args(args)
        .current_dir(dir)
        .env("GRANULAR_MPI", "0")
        .output()
        .expect("run granular");
    let code = out.status.code().unwrap_or(-1);
    let stdout = String::from_utf8(out.stdout).unwrap();
    if !matches!(code, 0 | 1 | 3) {
        panic!(
            "granular {args:?} failed ({code}): {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    (code, stdout)
}

/// Writes the checkpoint of `case` (recording only): the run with a
/// checkpoint every few microseconds, its last checkpoint kept.
fn record_checkpoint(name: &str, args: &[&str]) -> PathBuf {
    let dir = tempfile::tempdir().unwrap();
    let (code, _) = run(dir.path(), args);
    assert_eq!(code, 0, "the checkpointed run of {name}");
    let ck = files(dir.path())
        .into_iter()
        .find(|p| p.extension().is_some_and(|e| e == "ck"))
        .unwrap_or_else(|| panic!("{name}: no checkpoint was written"));
    let input = golden_dir(name).join("input");
    std::fs::create_dir_all(&input).unwrap();
    std::fs::copy(dir.path().join(&ck), input.join(&ck)).unwrap();
    ck
}

fn check(name: &str, case: Case) {
    let golden = golden_dir(name);
    if recording() {
        let _ = std::fs::remove_dir_all(golden.join("expected"));
        let _ = std::fs::remove_file(golden.join("binary.txt"));
        // the checkpoints of the earlier build are kept (they must still
        // resume); new ones only where there are none
        if let Some(args) = case.checkpoint_from {
            if !golden.join("input").is_dir() {
                record_checkpoint(name, args);
            }
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let input = golden.join("input");
    let inputs = if input.is_dir() {
        files(&input)
    } else {
        Vec::new()
    };
    for rel in &inputs {
        std::fs::create_dir_all(dir.path().join(rel).parent().unwrap()).unwrap();
        std::fs::copy(input.join(rel), dir.path().join(rel)).unwrap();
    }
    let (code, stdout) = run(dir.path(), case.args);
    let (mut text, binary) = outputs(dir.path(), &inputs);
    text.insert("stdout.txt".into(), mask_stdout(&stdout));
    text.insert("exit.txt".into(), format!("{code}\n"));
    let binary_txt: String = binary.iter().map(|(k, v)| format!("{k} {v}\n")).collect();
    let expected_dir = golden.join("expected");
    if recording() {
        for (k, v) in &text {
            let p = expected_dir.join(k);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, v).unwrap();
        }
        std::fs::write(golden.join("binary.txt"), &binary_txt).unwrap();
        return;
    }
    assert!(
        expected_dir.is_dir(),
        "{name}: no golden outputs in {} (record them with GRANULAR_GOLDEN=record)",
        expected_dir.display()
    );
    let expected_names: Vec<String> = files(&expected_dir)
        .iter()
        .map(|p| p.to_string_lossy().replace('\\', "/"))
        .collect();
    let names: Vec<String> = text.keys().cloned().collect();
    assert_eq!(names, expected_names, "{name}: the text outputs");
    let mut differ = Vec::new();
    for (k, v) in &text {
        let want = std::fs::read_to_string(expected_dir.join(k)).unwrap();
        if *v != want {
            let line = v
                .lines()
                .zip(want.lines())
                .position(|(a, b)| a != b)
                .unwrap_or(v.lines().count().min(want.lines().count()));
            differ.push(format!(
                "{k} (from line {}: got {:?}, want {:?})",
                line + 1,
                v.lines().nth(line).unwrap_or("<end>"),
                want.lines().nth(line).unwrap_or("<end>")
            ));
        }
    }
    let want_binary = std::fs::read_to_string(golden.join("binary.txt")).unwrap();
    if binary_txt != want_binary {
        differ.push(format!(
            "figures/arrays: got\n{binary_txt}want\n{want_binary}"
        ));
    }
    assert!(
        differ.is_empty(),
        "{name}: outputs differ: {}",
        differ.join("; ")
    );
}

macro_rules! golden {
    ($($test:ident: $name:literal, [$($a:literal),* $(,)?] $(, from [$($c:literal),* $(,)?])?;)*) => {$(
        #[test]
        fn $test() {
            check($name, Case {
                args: &[$($a),*],
                checkpoint_from: None $(.or(Some(&[$($c),*])))?,
            });
        }
    )*};
}

golden! {
    // `granular tail` (the README's four examples, small), the deep sampler
    tail_default: "tail-default", ["tail", "--particles", "2000", "--replicas", "2",
        "--collisions", "200", "--quiet", "--json", "t.json", "--csv", "t.csv", "--npz", "t.npz",
        "--plot", "t.svg"];
    tail_disks: "tail-disks", ["tail", "--dim", "2", "--restitution", "0.1", "--particles",
        "2000", "--replicas", "2", "--collisions", "200", "--blocks", "4", "--seed", "3",
        "--quiet", "--json", "phi.json", "--csv", "phi.csv", "--plot", "phi.png"];
    tail_maxwell: "tail-maxwell", ["tail", "--model", "maxwell", "--restitution", "0.1",
        "--particles", "2000", "--replicas", "2", "--collisions", "200", "--quiet",
        "--json", "t.json", "--npz", "t.npz", "--plot", "t.png"];
    tail_white_noise: "tail-white-noise", ["tail", "--drive", "white-noise", "--restitution",
        "0.9", "--particles", "2000", "--replicas", "2", "--collisions", "200", "--quiet",
        "--json", "t.json", "--csv", "t.csv", "--plot", "t.png"];
    tail_enskog: "tail-enskog", ["tail", "--packing-fraction", "0.2", "--clock", "poisson",
        "--z-min", "2", "--z-max", "30", "--dim", "2", "--particles", "1000", "--replicas", "3",
        "--collisions", "150", "--warmup", "20", "--snapshot-interval", "0.5", "--bin-width",
        "0.2", "--seed", "9", "--quiet", "--json", "t.json"];
    tail_white_noise_xi: "tail-white-noise-xi", ["tail", "--drive", "white-noise",
        "--xi0-squared", "0.5", "--kick-interval", "0.5", "--model", "maxwell", "--dim", "2",
        "--restitution", "0.7", "--particles", "1000", "--replicas", "2", "--collisions", "100",
        "--quiet", "--json", "t.json", "--csv", "t.csv"];
    tail_deep: "tail-deep", ["tail", "--deep", "--particles", "2000", "--replicas", "2",
        "--collisions", "150", "--tracers", "100", "--depth", "1e-8", "--seed", "2", "--quiet",
        "--json", "d.json", "--npz", "d.npz", "--plot", "d.png"];
    tail_deep_maxwell: "tail-deep-maxwell", ["tail", "--deep", "--model", "maxwell",
        "--restitution", "0.5", "--particles", "2000", "--replicas", "2", "--collisions", "150",
        "--tracers", "100", "--depth", "1e-8", "--quiet", "--json", "imm.json", "--plot",
        "imm.png"];
    tail_deep_levels: "tail-deep-levels", ["tail", "--deep", "--dim", "2", "--restitution",
        "0.1", "--particles", "1500", "--replicas", "2", "--collisions", "120", "--tracers",
        "100", "--levels", "2,4,8,16", "--partner-z", "off", "--split", "3", "--deep-warmup",
        "20", "--quiet", "--json", "d.json", "--csv", "d.csv", "--npz", "d.npz"];
    tail_deep_auto: "tail-deep-auto", ["tail", "--deep", "--dim", "2", "--restitution",
        "0.3", "--particles", "1500", "--replicas", "2", "--collisions", "120", "--tracers",
        "100", "--depth", "1e-7", "--partner-z", "5", "--deep-pilot", "20", "--quiet",
        "--json", "d.json"];
    // `granular cool`
    cool_default: "cool-default", ["cool", "--particles", "5000", "--replicas", "2",
        "--collisions", "20", "--samples", "40", "--quiet", "--json", "c.json", "--csv", "c.csv",
        "--npz", "c.npz", "--plot", "c.png"];
    cool_maxwell: "cool-maxwell", ["cool", "--dim", "3", "--model", "maxwell",
        "--restitution", "0.5", "--particles", "3000", "--replicas", "3", "--t-end", "2",
        "--samples", "30", "--init", "uniform", "--v0", "1.5", "--quiet", "--json", "c.json",
        "--csv", "c.csv", "--plot", "c.svg"];
    cool_enskog: "cool-enskog", ["cool", "--dim", "3", "--packing-fraction", "0.15",
        "--particles", "4000", "--replicas", "1", "--collisions", "15", "--samples", "30",
        "--fit-start", "0.5", "--fit-end", "3", "--clock", "poisson", "--seed", "4", "--quiet",
        "--json", "c.json", "--npz", "c.npz"];
    cool_no_fit: "cool-no-fit", ["cool", "--particles", "2000", "--replicas", "2",
        "--collisions", "10", "--samples", "20", "--fit-start", "1000", "--quiet", "--json",
        "c.json", "--csv", "c.csv", "--plot", "c.png"];
    // `granular md` (the README's examples, small)
    md_circle: "md-circle", ["md", "--particles", "400", "--t-end", "300", "--quiet",
        "--json", "md.json", "--csv", "md.csv", "--npz", "md.npz", "--plot", "t.png",
        "--snapshot", "md.png"];
    md_box: "md-box", ["md", "--container", "box", "--packing-fraction", "0.1", "--particles",
        "300", "--restitution", "0.95", "--collisions", "120", "--seed", "3", "--quiet",
        "--json", "md.json", "--csv", "md.csv", "--npz", "md.npz", "--plot", "t.svg"];
    md_thermal: "md-thermal", ["md", "--wall", "thermal", "--wall-temperature", "1",
        "--restitution", "0.9", "--particles", "300", "--t-end", "100", "--quiet", "--json",
        "md.json", "--snapshot", "md.svg", "--plot", "t.png"];
    md_spheres: "md-spheres", ["md", "--dim", "3", "--container", "box",
        "--packing-fraction", "0.2", "--particles", "500", "--collisions", "50", "--init",
        "maxwell", "--temperature", "2", "--samples", "40", "--quiet", "--json", "md.json",
        "--npz", "md.npz", "--snapshot", "md.png"];
    md_capped: "md-capped", ["md", "--particles", "300", "--container-radius", "40",
        "--t-end", "1e4", "--collisions", "30", "--restitution", "0.8", "--tc", "0",
        "--fit-transient", "2", "--departure-threshold", "0.05", "--snapshot-window", "10",
        "--top-fraction", "0.1", "--profile-bins", "5", "--quiet", "--json", "md.json",
        "--csv", "md.csv"];
    // `granular phase` (the README's CI grid) and a small sweep
    phase_quick: "phase-quick", ["phase", "--quick", "--quiet", "--json", "p.json", "--csv",
        "p.csv", "--plot", "p.png"];
    phase_small: "phase-small", ["phase", "--points", "2", "--collisions", "40",
        "--bootstrap", "40", "--seed", "3", "--no-controls", "--quiet", "--json", "p.json",
        "--plot", "p.svg"];
    // `granular tail-survey`
    survey_quick: "survey-quick", ["tail-survey", "--preset", "quick", "--out", "sv",
        "--quiet"];
    survey_list: "survey-list", ["tail-survey", "--preset", "standard", "--list"];
    // `granular validate`: the report and figures re-rendered from a report
    validate_render: "validate-render", ["validate", "--from-json", "report-in.json",
        "--out", "val"];
    // checkpoints written by the earlier build, resumed
    resume_tail: "resume-tail", ["resume", "run.ck", "--quiet"], from ["tail", "--particles",
        "1000", "--replicas", "2", "--collisions", "600", "--warmup", "20", "--seed", "4",
        "--quiet", "--json", "t.json", "--csv", "t.csv", "--checkpoint", "run.ck",
        "--checkpoint-every", "0.000001"];
    resume_deep: "resume-deep", ["resume", "run.ck"], from ["tail", "--deep", "--particles",
        "1000", "--replicas", "2", "--collisions", "300", "--tracers", "100", "--depth", "1e-7",
        "--seed", "5", "--quiet", "--json", "d.json", "--npz", "d.npz", "--checkpoint", "run.ck",
        "--checkpoint-every", "0.000001"];
    resume_cool: "resume-cool", ["resume", "run.ck"], from ["cool", "--dim", "3",
        "--particles", "3000", "--replicas", "2", "--collisions", "150", "--samples", "30",
        "--seed", "3", "--quiet", "--json", "c.json", "--plot", "c.png", "--checkpoint",
        "run.ck", "--checkpoint-every", "0.000001"];
    resume_md: "resume-md", ["resume", "run.ck", "--quiet"], from ["md", "--particles", "300",
        "--container", "box", "--packing-fraction", "0.1", "--restitution", "0.95",
        "--collisions", "160", "--seed", "3", "--quiet", "--json", "md.json", "--npz", "md.npz",
        "--checkpoint", "run.ck", "--checkpoint-every", "0.000001"];
    resume_phase: "resume-phase", ["resume", "run.ck"], from ["phase", "--points", "2",
        "--collisions", "60", "--bootstrap", "40", "--seed", "4", "--quiet", "--json", "p.json",
        "--csv", "p.csv", "--checkpoint", "run.ck", "--checkpoint-every", "0.000001"];
}

/// The masks change only what they are meant to.
#[test]
fn masks_touch_only_wall_clock_fields() {
    let doc = "{\n  \"a\": 1.5,\n  \"timing\": {\n    \"wall_seconds\": 0.1,\n    \"mpi\": {\n      \"ranks\": 2\n    },\n    \"rate\": null\n  },\n  \"cpu_seconds\": 3.0,\n  \"b\": [\n    2\n  ]\n}\n";
    let m = mask_json(doc);
    assert_eq!(
        m,
        "{\n  \"a\": 1.5,\n  \"timing\": {\n    \"wall_seconds\": \"#\",\n    \"mpi\": {\n      \"ranks\": \"#\"\n    },\n    \"rate\": \"#\"\n  },\n  \"cpu_seconds\": \"#\",\n  \"b\": [\n    2\n  ]\n}\n"
    );
    assert_eq!(
        mask_stdout("  0.10 s wall, 4.01e6 collisions/s (2.4e7 per CPU second), 12 collisions (3.0 per particle)"),
        "  # s wall, # collisions/s (# per CPU second), 12 collisions (3.0 per particle)\n"
    );
    assert_eq!(
        mask_markdown("| case | x | CPU s |\n|---|---|---|\n| a | 1.5 | 0.3 |\n"),
        "| case | x | CPU s |\n|---|---|---|\n| a | 1.5 | # |\n"
    );
}
