//! Mutated JSON inputs against the commands that read them (issue 24,
//! item 1): `granular validate --from-json REPORT` (a validation report:
//! `tests/golden/validate-render/input/report-in.json`) and
//! `granular md-cooling --render` (`OUT/md-haff.json`, made by a quick
//! study at test time). Each case mutates the real file — a JSON value
//! replaced by an edge value (null, booleans, 0, −1, ±10³⁰⁸, subnormals,
//! overflowing integers, strings, lists, objects), a key dropped, an array
//! emptied, shortened or lengthened, two values swapped, the text truncated,
//! bits flipped, bytes set, or garbage — and runs the command on it. Every
//! case must end in
//!
//! - exit code 0 (the input is still valid and was rendered), or
//! - exit code 2 with a message that names the file, or
//! - for `validate`, exit code 1 with "validation failed" (a report whose
//!   cases failed is rendered and failed, as documented),
//!
//! never a panic (101), exit code 1 for bad input, a signal or a hang (a
//! 30 s timeout). (Python's `granular.resume` reads checkpoints only: the
//! checkpoint fuzz, tests/fuzz_checkpoint.rs, covers it; `tail-survey`
//! reads back only the case documents it wrote, and reruns a case whose
//! document is not a complete `tail` one.) The cases are drawn by proptest
//! from a fixed seed (the same files on every run).
//!
//! `cargo test --release --test fuzz_inputs` runs 100 reports and 300
//! md-cooling documents; `-- --ignored` runs 5000 of each
//! (`GRANULAR_FUZZ_CASES=N` for another number).

mod common;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use rand::{Rng, RngExt};
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_granular");

/// The validation report of the golden test.
fn report() -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/golden/validate-render/input/report-in.json"),
    )
    .unwrap()
}

/// The md-haff.json of a quick md-cooling study (made once).
fn md_haff() -> &'static [u8] {
    static DOC: OnceLock<Vec<u8>> = OnceLock::new();
    DOC.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = Command::new(BIN)
            .args([
                "md-cooling",
                "--preset",
                "quick",
                "--quiet",
                "--threads",
                "1",
            ])
            .arg("--out")
            .arg(dir.path())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::read(dir.path().join("md-haff.json")).unwrap()
    })
}

/// Edge values a JSON node is replaced with.
fn edge(rng: &mut Xoshiro256PlusPlus) -> Value {
    let pick = [
        json!(null),
        json!(true),
        json!(0),
        json!(-1),
        json!(1),
        json!(1e308),
        json!(-1e308),
        json!(5e-324),
        json!(u64::MAX),
        json!(i64::MIN),
        json!(1e20),
        json!(0.5),
        json!(""),
        json!("x"),
        json!("a".repeat(5000)),
        json!([]),
        json!({}),
        json!([1, 2, 3]),
        json!([[0.0, 1.0]]),
        json!({"value": 1.0}),
    ];
    pick[rng.random_range(0..pick.len())].clone()
}

/// Every node's path (object keys and array indices).
fn paths(v: &Value, at: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    out.push(at.clone());
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                at.push(Step::Key(k.clone()));
                paths(x, at, out);
                at.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                at.push(Step::Index(i));
                paths(x, at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

fn node<'a>(v: &'a mut Value, path: &[Step]) -> &'a mut Value {
    path.iter().fold(v, |v, s| match s {
        Step::Key(k) => &mut v[k.as_str()],
        Step::Index(i) => &mut v[*i],
    })
}

/// One random mutation of `base` (a JSON text), from the words of `seed`;
/// the bytes and what was done.
fn mutate(base: &[u8], seed: u64) -> (Vec<u8>, String) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let tree: Value = serde_json::from_slice(base).unwrap();
    let mut all = Vec::new();
    paths(&tree, &mut Vec::new(), &mut all);
    let mut t = tree.clone();
    let kind = rng.random_range(0..12);
    let p = all[rng.random_range(0..all.len())].clone();
    let what = match kind {
        // (most cases change the tree: they reach past the parser)
        0..=3 => {
            let e = edge(&mut rng);
            let w = format!("{p:?} = {}", short(&e));
            *node(&mut t, &p) = e;
            w
        }
        4 => match p.split_last() {
            Some((Step::Key(k), parent)) => {
                node(&mut t, parent)
                    .as_object_mut()
                    .unwrap()
                    .shift_remove(k);
                format!("{p:?} dropped")
            }
            _ => {
                t = json!({});
                "the whole document {}".into()
            }
        },
        5 => {
            // an array emptied, shortened or lengthened
            let arrays: Vec<&Vec<Step>> = all
                .iter()
                .filter(|q| {
                    q.iter()
                        .fold(&tree, |v, s| match s {
                            Step::Key(k) => &v[k.as_str()],
                            Step::Index(i) => &v[*i],
                        })
                        .is_array()
                })
                .collect();
            let q = arrays[rng.random_range(0..arrays.len())].clone();
            let a = node(&mut t, &q).as_array_mut().unwrap();
            match rng.random_range(0..3) {
                0 => {
                    a.clear();
                    format!("{q:?} emptied")
                }
                1 => {
                    a.truncate(a.len() / 2);
                    format!("{q:?} halved")
                }
                _ => {
                    let copy = a.clone();
                    a.extend(copy);
                    format!("{q:?} doubled")
                }
            }
        }
        6 => {
            let q = all[rng.random_range(0..all.len())].clone();
            let (a, b) = (node(&mut t, &p).clone(), node(&mut t, &q).clone());
            if !q.is_empty() && !p.is_empty() {
                *node(&mut t, &p) = b;
                *node(&mut t, &q) = a;
            }
            format!("{p:?} swapped with {q:?}")
        }
        7 => {
            // a number set to a random value of any magnitude and sign
            let x = f64::from_bits(rng.next_u64());
            let x = if x.is_finite() { x } else { -3.5 };
            *node(&mut t, &p) = json!(x);
            format!("{p:?} = {x}")
        }
        _ => String::new(),
    };
    if kind <= 7 {
        return (serde_json::to_vec(&t).unwrap(), what);
    }
    let mut b = base.to_vec();
    let what = match kind {
        8 => {
            let k = rng.random_range(0..b.len());
            b.truncate(k);
            format!("truncated at {k}")
        }
        9 => {
            for _ in 0..rng.random_range(1..8) {
                let i = rng.random_range(0..b.len());
                b[i] ^= 1 << rng.random_range(0..8);
            }
            "bits flipped".into()
        }
        10 => {
            let i = rng.random_range(0..b.len());
            let n = rng.random_range(1..16).min(b.len() - i);
            rng.fill_bytes(&mut b[i..i + n]);
            format!("{n} bytes set at {i}")
        }
        _ => {
            let garbage: [&[u8]; 7] = [
                b"",
                b"null",
                b"[]",
                b"{}",
                b"\xff\xfe\x00",
                b"{\"document\":",
                b"1e999",
            ];
            let g = garbage[rng.random_range(0..garbage.len())];
            b = g.to_vec();
            format!("garbage {:?}", String::from_utf8_lossy(g))
        }
    };
    (b, what)
}

fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 40 {
        format!("{}…", &s[..40])
    } else {
        s
    }
}

/// Runs `args` in `dir` with a timeout: the exit code (None: a signal)
/// and stderr, or Err on a hang.
fn run(args: &[&str], dir: &Path) -> Result<(Option<i32>, String), String> {
    let child = Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    common::wait_at_most(child, Duration::from_secs(30)).ok_or_else(|| "no end within 30 s".into())
}

/// The command on one mutated input: the outcome's class, or the defect.
fn check(which: Input, bytes: &[u8], what: &str) -> Result<&'static str, TestCaseError> {
    let dir = tempfile::tempdir().unwrap();
    let (args, file): (Vec<&str>, PathBuf) = match which {
        Input::Report => (
            vec!["validate", "--from-json", "in.json", "--out", "out"],
            dir.path().join("in.json"),
        ),
        Input::MdCooling => {
            std::fs::create_dir(dir.path().join("out")).unwrap();
            (
                vec!["md-cooling", "--render", "--quiet", "--out", "out"],
                dir.path().join("out/md-haff.json"),
            )
        }
    };
    std::fs::write(&file, bytes).unwrap();
    let name = file.strip_prefix(dir.path()).unwrap().display().to_string();
    let (code, err) =
        run(&args, dir.path()).map_err(|e| TestCaseError::fail(format!("{what}: {e}")))?;
    let fail = |why: &str| {
        let keep = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz_inputs");
        std::fs::create_dir_all(&keep).unwrap();
        let kept = keep.join(format!("{}-{}.json", which.name(), crc32fast::hash(bytes)));
        std::fs::write(&kept, bytes).unwrap();
        TestCaseError::fail(format!(
            "{} ({what}) [{}]: {why}: {err}",
            which.name(),
            kept.display()
        ))
    };
    match code {
        Some(0) => Ok("accepted"),
        Some(2) if err.contains(&name) => Ok("refused (exit 2)"),
        Some(2) => Err(fail("exit code 2 without naming the file")),
        Some(1) if matches!(which, Input::Report) && err.contains("validation failed") => {
            Ok("rendered, validation failed (exit 1)")
        }
        Some(c) => Err(fail(&format!("exit code {c}"))),
        None => Err(fail("killed by a signal")),
    }
}

#[derive(Clone, Copy)]
enum Input {
    Report,
    MdCooling,
}

impl Input {
    fn name(self) -> &'static str {
        match self {
            Input::Report => "validate-report",
            Input::MdCooling => "md-haff",
        }
    }
}

fn fuzz(which: Input, cases: u32, seed: u8) {
    let base = match which {
        Input::Report => report(),
        Input::MdCooling => md_haff().to_vec(),
    };
    // the input itself renders
    assert_eq!(check(which, &base, "unchanged").unwrap(), "accepted");
    let config = Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 20,
        ..Config::default()
    };
    let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]);
    let mut runner = TestRunner::new_with_rng(config, rng);
    let tally = std::cell::RefCell::new(std::collections::BTreeMap::<&str, usize>::new());
    let bytes = std::cell::Cell::new(0usize);
    let slowest = std::cell::RefCell::new((Duration::ZERO, String::new()));
    let start = std::time::Instant::now();
    let result = runner.run(&any::<u64>(), |s| {
        let (b, what) = mutate(&base, s);
        bytes.set(bytes.get() + b.len());
        let t = std::time::Instant::now();
        let class = check(which, &b, &what)?;
        if t.elapsed() > slowest.borrow().0 {
            *slowest.borrow_mut() = (t.elapsed(), what);
        }
        *tally.borrow_mut().entry(class).or_default() += 1;
        Ok(())
    });
    let slowest = slowest.borrow();
    println!(
        "{}: {cases} cases in {:.1} s, {} bytes fuzzed: {:?}; slowest {:.2} s: {}",
        which.name(),
        start.elapsed().as_secs_f64(),
        bytes.get(),
        tally.borrow(),
        slowest.0.as_secs_f64(),
        slowest.1
    );
    if let Err(e) = result {
        panic!("{e}");
    }
}

fn cases(default: u32) -> u32 {
    std::env::var("GRANULAR_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

#[test]
fn mutated_validation_reports_end_as_documented() {
    fuzz(Input::Report, 100, 24);
}

#[test]
fn mutated_md_cooling_documents_end_as_documented() {
    fuzz(Input::MdCooling, 300, 24);
}

#[test]
#[ignore = "long: 5000 cases (GRANULAR_FUZZ_CASES=N for another number)"]
fn mutated_inputs_long() {
    fuzz(Input::MdCooling, cases(5000), 42);
    fuzz(Input::Report, cases(5000), 42);
}
