//! Files written atomically: a temporary file in the same directory is
//! written, flushed to disk and renamed over the target, so that a crash
//! never leaves a truncated file and an existing file is replaced only by a
//! complete one. Every output of the workspace (documents, tables, arrays,
//! figures, checkpoints) is written this way, readable by all (0644).

use std::io::Write;
use std::path::{Path, PathBuf};

/// A file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {message}", path.display())]
pub struct WriteError {
    /// The file.
    pub path: PathBuf,
    /// Why.
    pub message: String,
}

impl WriteError {
    fn new(path: &Path, e: impl std::fmt::Display) -> Self {
        Self {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
}

/// Writes `bytes` to `path` atomically (see the module docs).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".granular-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|e| WriteError::new(path, e))?;
    tmp.write_all(bytes)
        .and_then(|_| tmp.as_file().sync_all())
        .map_err(|e| WriteError::new(path, e))?;
    // the temporary file is created private (0600); outputs are 0644
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = tmp
            .as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644));
    }
    tmp.persist(path)
        .map_err(|e| WriteError::new(path, e.error))?;
    Ok(())
}

/// Writes `value` as pretty JSON with a final newline, atomically.
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<(), WriteError> {
    let mut s = serde_json::to_string_pretty(value).map_err(|e| WriteError::new(path, e))?;
    s.push('\n');
    write_atomic(path, s.as_bytes())
}

/// Checks before a long run that `path` can be written: it is not a
/// directory, its directory exists and a file can be created there. The
/// message of a refusal begins with `what` (the option as the front end
/// spells it, e.g. `--checkpoint` or `checkpoint`) and the path.
pub fn check_writable(what: &str, path: &Path) -> Result<(), String> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if path.is_dir() {
        return Err(format!("{what} {}: is a directory", path.display()));
    }
    if !dir.is_dir() {
        return Err(format!(
            "{what} {}: directory {} does not exist",
            path.display(),
            dir.display()
        ));
    }
    tempfile::Builder::new()
        .prefix(".granular-check-")
        .tempfile_in(dir)
        .map(drop)
        .map_err(|e| format!("{what} {}: not writable ({e})", path.display()))
}

#[cfg(test)]
mod tests {
    use super::check_writable;

    #[test]
    fn unwritable_paths_are_named() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(check_writable("--json", &dir.path().join("x.json")), Ok(()));
        let missing = dir.path().join("no").join("x.json");
        let e = check_writable("checkpoint", &missing).unwrap_err();
        assert!(
            e.starts_with("checkpoint ") && e.ends_with("does not exist"),
            "{e}"
        );
        let e = check_writable("--csv", dir.path()).unwrap_err();
        assert!(
            e.starts_with("--csv ") && e.ends_with("is a directory"),
            "{e}"
        );
    }
}
