//! Checkpoint files: versioned, checksummed, written atomically — the
//! library's simulation archive (REBOUND's pattern): a run restored from
//! one continues bit for bit.
//!
//! Layout: one JSON header line
//! `{"format": "granular-checkpoint", "format_version": 3, "version": "...",
//!   "command": "cool", "payload_bytes": n, "crc32": c}`
//! followed by the payload (JSON, exactly `payload_bytes` bytes, CRC-32 `c`).
//! A truncated, corrupted, foreign or incompatible file is refused with a
//! message saying which.
//!
//! The payload is the study's (its run's state) with the front end's data
//! (`outputs`: where the command writes; `null` from Python). Format 2
//! stores every study's inputs as its spec; format 1 (granular 0.3.0 before
//! the studies' specs moved into this library) stored `md` and `phase`
//! inputs as the command's flags, which [`FormatVersion::V1`] payloads are
//! read as (`cool` and `tail` payloads are the same in both). Format 3 is
//! format 2 after the DSMC engine's two-stage thinning (speed levels, a new
//! candidate stream, tracer picks drawn ahead): `cool` and `tail`
//! checkpoints of formats 1 and 2 cannot continue bit for bit and are
//! refused; `md` and `phase` payloads are read as before.

use super::ExecError;
use crate::files::write_atomic;
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use serde_json::{json, Value};
use std::path::Path;

/// The checkpoint format version this build writes.
pub const FORMAT_VERSION: u64 = 3;

/// The format versions this build reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FormatVersion {
    /// Format 1: `md` and `phase` payloads hold the command's flags.
    V1,
    /// Formats 2 and 3: every payload holds the study's spec.
    V2,
}

/// The payload of a replica run's checkpoint (`cool`, `tail`): where the
/// front end writes and the state of the run's replicas.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunCheckpoint<R> {
    /// The front end's data (the command's output files; `null` when the
    /// run was started from Python).
    #[serde(default)]
    pub outputs: Value,
    /// The run's replicas.
    pub run: R,
}

/// A checkpoint file read and checked: its command, format and payload.
#[derive(Debug, Clone)]
pub struct Read {
    /// The command that wrote it (`cool`, `tail`, `md`, `phase`).
    pub command: String,
    /// Its format.
    pub format: FormatVersion,
    /// The payload (JSON bytes).
    pub payload: Vec<u8>,
}

/// Writes a checkpoint of `command` with `payload` to `path` atomically
/// (an existing good checkpoint is replaced only by a complete one).
pub fn write<T: Serialize>(path: &Path, command: &str, payload: &T) -> Result<(), ExecError> {
    let body = serde_json::to_vec(payload)
        .map_err(|e| ExecError::Failed(format!("checkpoint payload: {e}")))?;
    let header = json!({
        "format": "granular-checkpoint",
        "format_version": FORMAT_VERSION,
        "version": env!("CARGO_PKG_VERSION"),
        "command": command,
        "payload_bytes": body.len(),
        "crc32": crc32fast::hash(&body),
    });
    let mut bytes = serde_json::to_vec(&header).expect("a JSON header");
    bytes.push(b'\n');
    bytes.extend_from_slice(&body);
    Ok(write_atomic(path, &bytes)?)
}

/// Reads and checks the checkpoint at `path`: its header (format, version,
/// length, checksum) and command.
pub fn read(path: &Path) -> Result<Read, ExecError> {
    let bytes = std::fs::read(path).map_err(|e| {
        ExecError::Refused(format!("cannot read checkpoint {}: {e}", path.display()))
    })?;
    let bad =
        |why: &str| ExecError::Refused(format!("checkpoint {} refused: {why}", path.display()));
    let nl = bytes
        .iter()
        .position(|&b| b == b'\n')
        .ok_or_else(|| bad("not a granular checkpoint (no header)"))?;
    let header: Value = serde_json::from_slice(&bytes[..nl])
        .map_err(|_| bad("not a granular checkpoint (unreadable header)"))?;
    if header["format"] != "granular-checkpoint" {
        return Err(bad("not a granular checkpoint"));
    }
    let format = match header["format_version"].as_u64() {
        Some(1) => FormatVersion::V1,
        Some(2 | 3) => FormatVersion::V2,
        _ => {
            return Err(bad(&format!(
                "format version {} is not supported (this build reads 1 to {FORMAT_VERSION})",
                header["format_version"]
            )))
        }
    };
    let dsmc = matches!(header["command"].as_str(), Some("cool" | "tail"));
    if dsmc && header["format_version"].as_u64() != Some(FORMAT_VERSION) {
        return Err(bad(&format!(
            "format version {} of a DSMC run cannot resume here (this build's DSMC engine \
             reads {FORMAT_VERSION}; a checkpoint of another build: start the run anew)",
            header["format_version"]
        )));
    }
    if header["version"] != env!("CARGO_PKG_VERSION") {
        return Err(bad(&format!(
            "written by granular {} but this is {}: results would not be bit-identical",
            header["version"],
            env!("CARGO_PKG_VERSION")
        )));
    }
    let body = &bytes[nl + 1..];
    if header["payload_bytes"].as_u64() != Some(body.len() as u64) {
        return Err(bad("truncated or padded (payload length does not match)"));
    }
    if header["crc32"].as_u64() != Some(crc32fast::hash(body) as u64) {
        return Err(bad("corrupted (checksum mismatch)"));
    }
    let command = header["command"]
        .as_str()
        .ok_or_else(|| bad("no command in header"))?
        .to_string();
    Ok(Read {
        command,
        format,
        payload: body.to_vec(),
    })
}

/// Decodes a payload read from `path` (for the message).
pub fn decode<T: DeserializeOwned>(path: &Path, body: &[u8]) -> Result<T, ExecError> {
    serde_json::from_slice(body).map_err(|e| {
        ExecError::Refused(format!(
            "checkpoint {} refused: payload does not decode ({e})",
            path.display()
        ))
    })
}
