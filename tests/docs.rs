//! The documentation resolves: every reference to the conventions points
//! at `docs/CONVENTIONS.md` (which exists and has the sections that are
//! cited), no document points outside the repository, and the licences the
//! manifest declares are there.

use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Every .rs, .md and .toml file of the repository (not target/, not .git).
fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if p.is_dir() {
            if !name.starts_with('.') && !name.starts_with("target") {
                files(&p, out);
            }
        } else if ["rs", "md", "toml"]
            .iter()
            .any(|x| p.extension().is_some_and(|e| e == *x))
        {
            out.push(p);
        }
    }
}

#[test]
fn conventions_references_resolve() {
    let conv = std::fs::read_to_string(Path::new(ROOT).join("docs/CONVENTIONS.md")).unwrap();
    let mut all = Vec::new();
    files(Path::new(ROOT), &mut all);
    assert!(all.len() > 50, "{} files", all.len());
    let mut refs = 0;
    for p in &all {
        let text = std::fs::read_to_string(p).unwrap();
        for (i, _) in text.match_indices("CONVENTIONS") {
            // the file itself, and this test, may name it freely
            if p.ends_with("docs/CONVENTIONS.md") || p.ends_with("tests/docs.rs") {
                continue;
            }
            // `docs/CONVENTIONS.md`, or a relative link that resolves to it
            // (the guide's pages: `../../CONVENTIONS.md`)
            let start = text[..i]
                .rfind(|c: char| c == '(' || c == '`' || c == '[' || c.is_whitespace())
                .map_or(0, |k| k + 1);
            let relative = p
                .parent()
                .unwrap()
                .join(format!("{}CONVENTIONS.md", &text[start..i]))
                .canonicalize()
                .ok();
            let target = Path::new(ROOT)
                .join("docs/CONVENTIONS.md")
                .canonicalize()
                .ok();
            assert!(
                text[i..].starts_with("CONVENTIONS.md")
                    && (text[..i].ends_with("docs/") || (relative.is_some() && relative == target)),
                "{}: a reference to the conventions that is not docs/CONVENTIONS.md",
                p.display()
            );
            refs += 1;
            // a cited section (docs/CONVENTIONS.md § 14) must exist
            let after = &text[i + "CONVENTIONS.md".len()..];
            if let Some(rest) = after.strip_prefix(" § ") {
                let n: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
                assert!(
                    conv.contains(&format!("\n## {n} ")),
                    "{}: section {n} of docs/CONVENTIONS.md does not exist",
                    p.display()
                );
            }
        }
        assert!(
            !text.contains("/work/shared") || p.ends_with("tests/docs.rs"),
            "{} points outside the repository",
            p.display()
        );
    }
    assert!(refs >= 30, "{refs} references");
}

#[test]
fn declared_licences_are_present() {
    let manifest = std::fs::read_to_string(Path::new(ROOT).join("Cargo.toml")).unwrap();
    assert!(manifest.contains("license = \"MIT OR Apache-2.0\""));
    let mit = std::fs::read_to_string(Path::new(ROOT).join("LICENSE-MIT")).unwrap();
    assert!(mit.contains("Permission is hereby granted, free of charge"));
    let apache = std::fs::read_to_string(Path::new(ROOT).join("LICENSE-APACHE")).unwrap();
    assert!(apache.contains("Apache License") && apache.contains("Version 2.0"));
    assert!(apache.len() > 9_000, "the full licence text");
    let font = Path::new(ROOT).join("crates/plot/assets");
    assert!(font.join("DejaVuSans.ttf").exists());
    let fl = std::fs::read_to_string(font.join("DejaVuSans-LICENSE.txt")).unwrap();
    assert!(fl.contains("Bitstream") && fl.contains("Permission is hereby granted"));
}

/// The library a Rust user adds, the facade `granular`, depends on none of
/// the command's stack (argument parsing, progress bars, plotting) or the
/// Python binding: `cargo tree -p granular` (normal dependencies) names none.
#[test]
fn facade_has_no_command_line_dependencies() {
    let out = std::process::Command::new(env!("CARGO"))
        .args([
            "tree",
            "--locked",
            "--offline",
            "-p",
            "granular",
            "-e",
            "normal",
        ])
        .args(["--prefix", "none", "--format", "{p}"])
        .current_dir(ROOT)
        .output()
        .expect("run cargo tree");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tree = String::from_utf8(out.stdout).unwrap();
    let names: std::collections::HashSet<&str> = tree
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert!(
        names.contains("granular-studies") && names.contains("rayon"),
        "{tree}"
    );
    for banned in [
        "clap",
        "indicatif",
        "plotters",
        "granular-cli",
        "pyo3",
        "image",
    ] {
        assert!(!names.contains(banned), "the facade pulls in {banned}");
    }
}
