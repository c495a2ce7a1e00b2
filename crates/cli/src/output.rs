//! Output files: atomic writes (the library's) and up-front checks of
//! output paths.

use crate::error::usage;
use std::path::Path;

/// Writes `bytes` to `path` atomically ([`granular_studies::files::write_atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    Ok(granular_studies::files::write_atomic(path, bytes)?)
}

/// Checks before a long run that `path` can be written: its directory exists
/// and is writable ([`granular_studies::files::check_writable`]). `flag`
/// names the option for the error message.
pub fn check_writable(flag: &str, path: &Path) -> anyhow::Result<()> {
    granular_studies::files::check_writable(&format!("--{flag}"), path).map_err(usage)
}

/// Serialises `value` as pretty JSON and writes it atomically.
pub fn write_json(path: &Path, value: &serde_json::Value) -> anyhow::Result<()> {
    Ok(granular_studies::files::write_json(path, value)?)
}

/// Checks a figure path up front: extension .png or .svg, writable
/// directory. `flag` names the option for the message.
pub fn check_figure_path(flag: &str, path: &Path) -> anyhow::Result<()> {
    if granular_plot::format_of(path).is_none() {
        return Err(usage(format!(
            "invalid {flag} = {}: the file name must end in .png or .svg",
            path.display()
        )));
    }
    check_writable(flag, path)
}

/// Checks the `--plot` path up front: extension .png or .svg, writable directory.
pub fn check_path(path: &Path) -> anyhow::Result<()> {
    check_figure_path("plot", path)
}
