//! Random command lines against the command (issue 24, item 1): flags and
//! values drawn from the real grammar — each command's flags, whether they
//! take a value and their possible values, parsed from its `--help` — mixed
//! with edge values (0, negative, NaN, infinities, 1e308, subnormals,
//! overflowing integers, empty strings, lists, paths that cannot be
//! written) and garbage tokens. Every line must end in one of the
//! documented ways: exit code 0, 1, 2 or 3 (2 with a message), or still be
//! running after a short time (its input was accepted; it is killed) —
//! never a panic (exit code 101, "panicked" on stderr), an abort or a
//! signal. The cases are drawn by proptest from a fixed seed (the same
//! lines on every run) and shrunk to a minimal failing line on failure.
//!
//! `cargo test --release --test fuzz_cli` runs 600 lines; the long run,
//! `cargo test --release --test fuzz_cli -- --ignored`, runs 100 000
//! (`GRANULAR_FUZZ_CASES=N` for another number).

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_granular");

/// The commands and what they take.
const COMMANDS: [&str; 10] = [
    "cool",
    "tail",
    "md",
    "md-cooling",
    "phase",
    "resume",
    "tail-survey",
    "validate",
    "bench dsmc",
    "bench md",
];

/// A flag of a command: its name, whether it takes a value and the values
/// its help lists as possible.
#[derive(Debug, Clone)]
struct Flag {
    name: String,
    takes_value: bool,
    possible: Vec<String>,
}

/// The flags of `granular <command>`, parsed from its `--help`.
fn flags_of(command: &str) -> Vec<Flag> {
    let out = Command::new(BIN)
        .args(command.split(' '))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success(), "{command} --help failed");
    let text = String::from_utf8(out.stdout).unwrap();
    let mut flags: Vec<Flag> = Vec::new();
    let mut in_possible = false;
    for line in text.lines() {
        let t = line.trim_start();
        if let Some(rest) = t.strip_prefix("--") {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                .collect();
            if name == "help" || name == "version" {
                continue;
            }
            let takes_value = rest[name.len()..].trim_start().starts_with('<');
            flags.push(Flag {
                name: format!("--{name}"),
                takes_value,
                possible: Vec::new(),
            });
            in_possible = false;
        } else if t.starts_with("Possible values:") {
            in_possible = true;
        } else if in_possible {
            if let Some(v) = t.strip_prefix("- ") {
                let v: String = v.chars().take_while(|c| *c != ':').collect();
                if let Some(f) = flags.last_mut() {
                    f.possible.push(v.trim().to_string());
                }
            } else if t.is_empty() || t.starts_with('[') {
                in_possible = false;
            }
        }
        // clap's short form: `[possible values: a, b]` on the help line
        if let Some(k) = t.find("[possible values: ") {
            let list = &t[k + "[possible values: ".len()..];
            let list = &list[..list.find(']').unwrap_or(list.len())];
            if let Some(f) = flags.last_mut() {
                f.possible
                    .extend(list.split(", ").map(|v| v.trim().to_string()));
            }
        }
    }
    assert!(!flags.is_empty(), "no flags parsed from `{command} --help`");
    flags
}

/// Values that are valid somewhere, at an edge, or garbage.
const VALUES: [&str; 40] = [
    "0",
    "1",
    "2",
    "3",
    "-1",
    "0.5",
    "0.9",
    "1.5",
    "100",
    "4000",
    "1e9",
    "1e308",
    "-1e308",
    "1e-320",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "18446744073709551616",
    "-0",
    "0x10",
    "",
    " ",
    "abc",
    "é",
    "1,2",
    "0.1,0.9",
    "1,20",
    "0.5,0.99",
    "2,3,4",
    "a,b",
    ",",
    "1e-15",
    "auto",
    "x.json",
    "out/x.png",
    "/nonexistent/dir/x.json",
    ".",
    "--",
    "-x",
];

/// Tokens that are not part of the grammar.
const GARBAGE: [&str; 8] = [
    "--bogus",
    "-q",
    "positional",
    "--dim=",
    "--=",
    "\u{1b}[31m\u{7f}",
    "-",
    "--help-me",
];

/// One random command line.
fn line_strategy(grammar: &BTreeMap<&'static str, Vec<Flag>>) -> BoxedStrategy<Vec<String>> {
    let grammar = grammar.clone();
    (
        0..COMMANDS.len(),
        proptest::collection::vec(
            (any::<prop::sample::Index>(), 0..100u32, 0..VALUES.len()),
            0..6,
        ),
        proptest::option::weighted(0.15, (0..GARBAGE.len(), any::<prop::sample::Index>())),
    )
        .prop_map(move |(c, picks, garbage)| {
            let command = COMMANDS[c];
            let flags = &grammar[command];
            let mut line: Vec<String> = command.split(' ').map(String::from).collect();
            if command == "resume" {
                // its positional argument: a file that is not a checkpoint
                line.push(VALUES[picks.len() % VALUES.len()].to_string());
            }
            for (which, how, value) in picks {
                let f = which.get(flags);
                line.push(f.name.clone());
                if f.takes_value {
                    // possible values half the time, else anything
                    if !f.possible.is_empty() && how < 50 {
                        line.push(f.possible[how as usize % f.possible.len()].clone());
                    } else {
                        line.push(VALUES[value].to_string());
                    }
                }
            }
            if let Some((g, at)) = garbage {
                let k = at.index(line.len()) + 1;
                line.insert(k.min(line.len()), GARBAGE[g].to_string());
            }
            line
        })
        .boxed()
}

/// Runs one line in `dir` (the process is killed after `patience`).
fn check(line: &[String], dir: &Path, patience: Duration) -> Result<(), TestCaseError> {
    let mut child = Command::new(BIN)
        .args(line)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if start.elapsed() > patience {
            // accepted and running: the input was validated
            child.kill().ok();
            child.wait().ok();
            break None;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).ok();
    prop_assert!(
        !err.contains("panicked"),
        "`granular {}` panicked: {err}",
        line.join(" ")
    );
    if let Some(s) = status {
        let code = s.code();
        prop_assert!(
            matches!(code, Some(0..=3)),
            "`granular {}` ended with {s:?}: {err}",
            line.join(" ")
        );
        if code == Some(2) {
            prop_assert!(
                err.contains("error"),
                "`granular {}` refused without a message",
                line.join(" ")
            );
        }
    }
    Ok(())
}

fn fuzz(cases: u32, seed: u8) {
    let grammar: BTreeMap<&'static str, Vec<Flag>> =
        COMMANDS.iter().map(|c| (*c, flags_of(c))).collect();
    let dir = tempfile::tempdir().unwrap();
    let config = Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 200,
        ..Config::default()
    };
    let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]);
    let mut runner = TestRunner::new_with_rng(config, rng);
    let counts = std::cell::RefCell::new([0usize; 2]);
    let result = runner.run(&line_strategy(&grammar), |line| {
        let t = Instant::now();
        check(&line, dir.path(), Duration::from_millis(400))?;
        counts.borrow_mut()[usize::from(t.elapsed() > Duration::from_millis(400))] += 1;
        Ok(())
    });
    let [ended, running] = *counts.borrow();
    println!("{ended} lines ended, {running} accepted and still running at 0.4 s");
    if let Err(e) = result {
        panic!("{e}");
    }
    // the grammar reaches both outcomes (else the generator is broken)
    assert!(ended > 0 && running > 0, "ended {ended}, running {running}");
}

#[test]
fn random_command_lines_end_as_documented() {
    fuzz(600, 24);
}

/// The long run (10⁵ lines, ≈ 2 hours; `GRANULAR_FUZZ_CASES` for another
/// number): `-- --ignored`.
#[test]
#[ignore]
fn random_command_lines_long_run() {
    let cases = std::env::var("GRANULAR_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    fuzz(cases, 42);
}

#[test]
fn the_grammar_is_read_from_the_help() {
    let tail = flags_of("tail");
    let model = tail.iter().find(|f| f.name == "--model").unwrap();
    assert!(model.takes_value);
    assert!(model.possible.contains(&"maxwell".to_string()), "{model:?}");
    let deep = tail.iter().find(|f| f.name == "--deep").unwrap();
    assert!(!deep.takes_value);
}
