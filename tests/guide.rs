//! The user guide (docs/guide) and the README, tested so that they cannot rot:
//!
//! - every page of `docs/guide/src` is in `SUMMARY.md` and every entry of it
//!   exists; every relative link of the guide and the README points to a file
//!   of the repository, and a link to a heading of a guide page to a heading
//!   that exists (mdBook's anchors; a page that `{{#include}}`s a document of
//!   the repository has the document's headings), and every include's file
//!   exists (the rendered HTML's links: `scripts/check-book-links`, run by
//!   `scripts/test book`);
//! - every code block carries a language from a known set (so that no block
//!   escapes its runner): shell blocks are run here — ```` ```sh,run ```` by
//!   bash in a temporary folder with `granular` on the `PATH` (must succeed),
//!   ```` ```sh,fails ```` line by line (each `granular` line must be refused
//!   with exit code 2 and a message), plain ```` ```sh ```` (long runs, other
//!   machines) by giving each `granular` command line its flags followed by
//!   `--help`, so that a renamed or removed flag or an invalid value fails;
//! - Rust blocks are doc tests of the facade crate (`crates/granular/src/lib.rs`
//!   includes each page that has one: checked here), Python blocks are run by
//!   `python/tests/test_guide.py`.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const BIN: &str = env!("CARGO_BIN_EXE_granular");

/// The languages a block may carry, and who runs it.
const LANGS: [&str; 9] = [
    "sh",            // flags checked here
    "sh,run",        // run here
    "sh,fails",      // run here, must be refused (exit code 2)
    "text",          // output, schemas: not code
    "json",          // a document: parsed nowhere (examples with ellipses)
    "rust",          // doc test of crates/granular
    "rust,no_run",   // doc test, compiled only
    "python",        // run by python/tests/test_guide.py
    "python,no_run", // compiled by python/tests/test_guide.py
];

struct Block {
    lang: String,
    text: String,
    line: usize,
}

struct Page {
    path: PathBuf,
    text: String,
}

impl Page {
    fn name(&self) -> String {
        self.path.strip_prefix(ROOT).unwrap().display().to_string()
    }

    /// The fenced code blocks (``` fences at the start of a line).
    fn blocks(&self) -> Vec<Block> {
        let mut out = Vec::new();
        let mut open: Option<Block> = None;
        for (k, line) in self.text.lines().enumerate() {
            if let Some(rest) = line.strip_prefix("```") {
                match open.take() {
                    None => {
                        open = Some(Block {
                            lang: rest.trim().to_string(),
                            text: String::new(),
                            line: k + 1,
                        })
                    }
                    Some(b) => {
                        assert!(
                            rest.trim().is_empty(),
                            "{}:{}: a fence inside a block",
                            self.name(),
                            k + 1
                        );
                        out.push(b);
                    }
                }
            } else if let Some(b) = open.as_mut() {
                b.text.push_str(line);
                b.text.push('\n');
            }
        }
        assert!(open.is_none(), "{}: an unclosed code block", self.name());
        out
    }
}

fn guide_dir() -> PathBuf {
    Path::new(ROOT).join("docs/guide/src")
}

fn markdown_under(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            markdown_under(&p, out);
        } else if p.extension().is_some_and(|x| x == "md") {
            out.push(p);
        }
    }
}

/// The README and every page of the guide.
fn pages() -> Vec<Page> {
    let mut paths = vec![Path::new(ROOT).join("README.md")];
    markdown_under(&guide_dir(), &mut paths);
    paths.sort();
    paths
        .into_iter()
        .map(|path| Page {
            text: std::fs::read_to_string(&path).unwrap(),
            path,
        })
        .collect()
}

/// The text outside code blocks and inline code.
fn prose(text: &str) -> String {
    let mut out = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced {
            // inline code may hold brackets
            let mut inline = false;
            for ch in line.chars() {
                if ch == '`' {
                    inline = !inline;
                } else if !inline {
                    out.push(ch);
                }
            }
            out.push('\n');
        }
    }
    out
}

/// The targets of the Markdown links `[label](target)` of a text.
fn links(text: &str) -> Vec<String> {
    let prose = prose(text);
    let mut out = Vec::new();
    let b = prose.as_bytes();
    let mut i = 0;
    while let Some(k) = prose[i..].find("](") {
        let start = i + k + 2;
        let end = prose[start..]
            .find(')')
            .map(|e| start + e)
            .unwrap_or(prose.len());
        let target = &prose[start..end];
        if !target.contains(char::is_whitespace) && b.get(start).is_some() {
            out.push(target.to_string());
        }
        i = end.min(prose.len() - 1) + 1;
        if i >= prose.len() {
            break;
        }
    }
    out
}

/// mdBook's id of a heading: lower case, alphanumerics, `-` and `_` kept,
/// spaces to `-`, everything else dropped.
fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The files of the `{{#include FILE}}` directives of a page (mdBook's
/// `links` preprocessor; a `:anchor` or line range after the file dropped),
/// resolved against the page's folder.
fn includes(page: &Path, text: &str) -> Vec<PathBuf> {
    let dir = page.parent().unwrap();
    text.match_indices("{{#include ")
        .filter_map(|(i, m)| {
            let rest = &text[i + m.len()..];
            let arg = rest[..rest.find("}}")?].trim();
            Some(dir.join(arg.split(':').next().unwrap()))
        })
        .collect()
}

/// The text of a page as mdBook renders it: its includes expanded (one
/// level, as the pages use them).
fn rendered(page: &Path) -> String {
    let own = std::fs::read_to_string(page).unwrap();
    let mut text = own.clone();
    for inc in includes(page, &own) {
        text.push('\n');
        text.push_str(&std::fs::read_to_string(inc).unwrap());
    }
    text
}

fn anchors(text: &str) -> BTreeSet<String> {
    let mut fenced = false;
    let mut out = BTreeSet::new();
    for line in text.lines() {
        if line.starts_with("```") {
            fenced = !fenced;
        } else if !fenced && line.starts_with('#') {
            out.insert(anchor(line.trim_start_matches('#')));
        }
    }
    out
}

#[test]
fn every_page_is_in_the_summary_and_every_entry_exists() {
    let dir = guide_dir();
    let summary = std::fs::read_to_string(dir.join("SUMMARY.md")).unwrap();
    let listed: BTreeSet<PathBuf> = links(&summary).iter().map(|l| dir.join(l)).collect();
    for p in &listed {
        assert!(
            p.exists(),
            "SUMMARY.md lists {} which does not exist",
            p.display()
        );
    }
    let mut all = Vec::new();
    markdown_under(&dir, &mut all);
    for p in all {
        if p.ends_with("SUMMARY.md") {
            continue;
        }
        assert!(listed.contains(&p), "{} is not in SUMMARY.md", p.display());
    }
    assert!(Path::new(ROOT).join("docs/guide/book.toml").exists());
}

#[test]
fn links_resolve() {
    let mut checked = 0;
    for page in pages() {
        let dir = page.path.parent().unwrap();
        for target in links(&page.text) {
            if target.starts_with("http://")
                || target.starts_with("https://")
                || target.starts_with("mailto:")
            {
                continue;
            }
            let (file, hash) = match target.split_once('#') {
                Some((f, h)) => (f, Some(h)),
                None => (target.as_str(), None),
            };
            let path = if file.is_empty() {
                page.path.clone()
            } else {
                dir.join(file)
            };
            assert!(
                path.exists(),
                "{}: the link {target} points to {}, which does not exist",
                page.name(),
                path.display()
            );
            // the repository, not beyond it
            let canonical = path.canonicalize().unwrap();
            assert!(
                canonical.starts_with(Path::new(ROOT).canonicalize().unwrap()),
                "{}: the link {target} points outside the repository",
                page.name()
            );
            if let (Some(h), true) = (hash, path.extension().is_some_and(|x| x == "md")) {
                let text = rendered(&path);
                assert!(
                    anchors(&text).contains(h),
                    "{}: the link {target}: no heading with the anchor #{h} in {}",
                    page.name(),
                    path.display()
                );
            }
            checked += 1;
        }
        // the book's pages of the repository's documents include the file
        // itself (docs/guide/src/docs, docs/guide/src/validation): it exists
        for inc in includes(&page.path, &page.text) {
            assert!(
                inc.is_file(),
                "{}: {{{{#include}}}} of {}, which does not exist",
                page.name(),
                inc.display()
            );
            let canonical = inc.canonicalize().unwrap();
            assert!(
                canonical.starts_with(Path::new(ROOT).canonicalize().unwrap()),
                "{}: an include outside the repository",
                page.name()
            );
        }
    }
    assert!(
        checked > 50,
        "only {checked} links found: the link parser is broken"
    );
}

#[test]
fn every_block_has_a_runner() {
    let lib = std::fs::read_to_string(Path::new(ROOT).join("crates/granular/src/lib.rs")).unwrap();
    let mut counts = std::collections::BTreeMap::<String, usize>::new();
    for page in pages() {
        for b in page.blocks() {
            assert!(
                LANGS.contains(&b.lang.as_str()),
                "{}:{}: a code block with the language {:?} has no runner (use one of {LANGS:?})",
                page.name(),
                b.line,
                b.lang
            );
            *counts.entry(b.lang.clone()).or_default() += 1;
            if b.lang.starts_with("rust") {
                let rel = page.name();
                let included = format!("include_str!(\"../../../{rel}\")");
                assert!(
                    lib.contains(&included),
                    "{rel}:{}: a Rust block, but crates/granular/src/lib.rs has no {included} doc test",
                    b.line
                );
            }
        }
    }
    for lang in ["sh", "sh,run", "rust", "python"] {
        assert!(
            counts.get(lang).copied().unwrap_or(0) > 0,
            "no {lang} blocks found: {counts:?}"
        );
    }
}

/// Joins `\` continuations, drops comments and blank lines.
fn command_lines(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    for line in text.lines() {
        let line = match line.find(" #") {
            Some(k) if !line[..k].contains('\'') && !line[..k].contains('"') => &line[..k],
            _ => line,
        };
        let line = line.trim_end();
        if line.trim_start().starts_with('#') {
            continue;
        }
        if let Some(head) = line.strip_suffix('\\') {
            cur.push_str(head);
            cur.push(' ');
        } else {
            cur.push_str(line);
            if !cur.trim().is_empty() {
                out.push(cur.trim().to_string());
            }
            cur.clear();
        }
    }
    out
}

/// The arguments of the `granular` invocation of a command line, if any:
/// `granular …`, `target/release/granular …`, `cargo run --release -- …`,
/// behind `nice`, `mpirun -n K` or `srun`.
fn granular_args(line: &str) -> Option<Vec<String>> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let k = words
        .iter()
        .position(|w| *w == "granular" || w.ends_with("/granular"))
        .map(|k| k + 1)
        .or_else(|| {
            let c = words
                .windows(3)
                .position(|w| w == ["cargo", "run", "--release"])?;
            let dd = words[c..].iter().position(|w| *w == "--")?;
            Some(c + dd + 1)
        })?;
    // not `cargo install granular`, not a path argument
    if k >= 2 && (words[k - 2] == "install" || words[k - 2] == "-p") {
        return None;
    }
    Some(
        words[k..]
            .iter()
            .map(|w| {
                // shell variables become a placeholder value
                if w.starts_with('$') {
                    "placeholder".to_string()
                } else {
                    w.trim_matches('\'').to_string()
                }
            })
            .collect(),
    )
}

fn granular(args: &[String], dir: &Path) -> std::process::Output {
    Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

#[test]
fn shell_blocks_parse_their_flags() {
    let dir = tempfile::tempdir().unwrap();
    let mut checked = 0;
    for page in pages() {
        for b in page.blocks().into_iter().filter(|b| b.lang == "sh") {
            for line in command_lines(&b.text) {
                let Some(mut args) = granular_args(&line) else {
                    continue;
                };
                args.push("--help".into());
                let out = granular(&args, dir.path());
                assert!(
                    out.status.success(),
                    "{}:{}: `{line}` does not parse: {}",
                    page.name(),
                    b.line,
                    String::from_utf8_lossy(&out.stderr)
                );
                checked += 1;
            }
        }
    }
    assert!(checked >= 20, "only {checked} command lines checked");
}

#[test]
fn refused_examples_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for page in pages() {
        for b in page.blocks().into_iter().filter(|b| b.lang == "sh,fails") {
            for line in command_lines(&b.text) {
                let args = granular_args(&line).expect("a sh,fails line runs granular");
                let out = granular(&args, dir.path());
                let err = String::from_utf8_lossy(&out.stderr);
                assert_eq!(
                    out.status.code(),
                    Some(2),
                    "{}:{}: `{line}`: {err}",
                    page.name(),
                    b.line
                );
                assert!(
                    err.contains("error"),
                    "{}:{}: no message: {err}",
                    page.name(),
                    b.line
                );
            }
        }
    }
}

/// A folder with `granular` (this build) for the `PATH` of the run blocks.
fn bin_dir() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink(BIN, d.path().join("granular")).unwrap();
    d
}

#[test]
fn run_blocks_run() {
    let bin = bin_dir();
    let path = format!(
        "{}:{}",
        bin.path().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut ran = 0;
    for page in pages() {
        // the blocks of one page share a folder, in order (a tutorial's state)
        let work = tempfile::tempdir().unwrap();
        for b in page.blocks().into_iter().filter(|b| b.lang == "sh,run") {
            let out = Command::new("bash")
                .args(["-euo", "pipefail", "-c", &b.text])
                .current_dir(work.path())
                .env("PATH", &path)
                .env("MPLBACKEND", "Agg")
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{}:{}: the block failed ({:?}):\n{}\n{}",
                page.name(),
                b.line,
                out.status.code(),
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
            ran += 1;
        }
    }
    assert!(ran >= 8, "only {ran} run blocks");
}

#[test]
fn the_parsers_of_this_file_work() {
    assert_eq!(
        granular_args("nice cargo run --release -- validate --full --out x").unwrap(),
        ["validate", "--full", "--out", "x"]
    );
    assert_eq!(
        granular_args("mpirun -n 4 target/release/granular tail --replicas 16").unwrap(),
        ["tail", "--replicas", "16"]
    );
    assert!(granular_args("cargo bench --bench dsmc").is_none());
    assert_eq!(
        command_lines("granular a \\\n    --b 1   # note\n# only a comment\n\ngranular c\n"),
        ["granular a      --b 1", "granular c"]
    );
    assert_eq!(
        links("see [x](a/b.md#c) and `[y](no)` and [z](d.md)"),
        ["a/b.md#c", "d.md"]
    );
    assert_eq!(
        anchor(" JSON document (`--json FILE`; a public interface)"),
        "json-document---json-file-a-public-interface"
    );
}

/// The keys of a JSON document to `depth` levels (lists: their first element).
fn json_keys(v: &serde_json::Value, depth: usize, out: &mut BTreeSet<String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                out.insert(k.clone());
                if depth > 1 {
                    json_keys(x, depth - 1, out);
                }
            }
        }
        serde_json::Value::Array(a) => {
            if let Some(x) = a.first() {
                json_keys(x, depth, out);
            }
        }
        _ => {}
    }
}

/// The quoted names of a page's schema blocks (```text blocks that begin a
/// document, `{ "command"`, or one of its blocks, `"deep"`).
fn documented_keys(page: &str) -> BTreeSet<String> {
    let page = Page {
        path: guide_dir().join(page),
        text: std::fs::read_to_string(guide_dir().join(page)).unwrap(),
    };
    let mut out = BTreeSet::new();
    for b in page.blocks().into_iter().filter(|b| b.lang == "text") {
        let t = b.text.trim_start();
        if !(t.starts_with("{ \"command\"") || t.starts_with("\"deep\"")) {
            continue;
        }
        for part in b.text.split('"').skip(1).step_by(2) {
            out.insert(part.to_string());
        }
    }
    out
}

/// The JSON schemas of the reference are checked against the documents the
/// command writes: every key to two levels (and the deep block's) of a
/// real `cool`, `tail --deep` and `md` document is named in its page's
/// schema, so a new or renamed field fails here until it is documented.
#[test]
fn json_schemas_name_every_field() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[&str]); 3] = [
        (
            "reference/cool.md",
            &[
                "cool",
                "--particles",
                "2000",
                "--replicas",
                "2",
                "--collisions",
                "20",
            ],
        ),
        (
            "reference/tail.md",
            &[
                "tail",
                "--deep",
                "--particles",
                "2000",
                "--replicas",
                "2",
                "--collisions",
                "50",
                "--depth",
                "1e-8",
            ],
        ),
        (
            "reference/md.md",
            &[
                "md",
                "--container",
                "box",
                "--particles",
                "500",
                "--packing-fraction",
                "0.05",
                "--collisions",
                "20",
            ],
        ),
    ];
    for (page, args) in cases {
        let json = dir.path().join("doc.json");
        let mut all: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        all.extend(["--quiet", "--seed", "3", "--json"].map(String::from));
        all.push(json.display().to_string());
        let out = granular(&all, dir.path());
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let doc: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let mut keys = BTreeSet::new();
        json_keys(&doc, 2, &mut keys);
        if let Some(deep) = doc.get("deep") {
            json_keys(deep, 1, &mut keys);
        }
        let documented = documented_keys(page);
        let missing: Vec<_> = keys.difference(&documented).collect();
        assert!(
            missing.is_empty(),
            "{page}: the JSON of `granular {}` has fields its schema does not name: {missing:?}",
            args.join(" ")
        );
    }
}
