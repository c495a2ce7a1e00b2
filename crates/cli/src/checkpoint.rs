//! Checkpoint files: versioned, checksummed, written atomically; and the
//! interruption flag set by SIGINT/SIGTERM (the driver that uses both is
//! [`crate::driver`]).
//!
//! Layout: one JSON header line
//! `{"format": "granular-checkpoint", "format_version": 2, "version": "...",
//!   "command": "cool", "payload_bytes": n, "crc32": c}`
//! followed by the payload (JSON, exactly `payload_bytes` bytes, CRC-32 `c`).
//! A truncated, corrupted, foreign or incompatible file is refused with a
//! message saying which.

use crate::output::{write_atomic, write_json};
use crate::usage;
use serde::{de::DeserializeOwned, Serialize};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The checkpoint format version this build reads and writes: 2 since the
/// DSMC engine's two-stage thinning (speed levels, a new candidate stream;
/// a version-1 checkpoint could not continue bit for bit).
pub const FORMAT_VERSION: u64 = 2;

/// Writes a checkpoint of `command` with `payload` to `path` atomically
/// (an existing good checkpoint is replaced only by a complete one).
pub fn write<T: Serialize>(path: &Path, command: &str, payload: &T) -> anyhow::Result<()> {
    let body = serde_json::to_vec(payload)?;
    let header = json!({
        "format": "granular-checkpoint",
        "format_version": FORMAT_VERSION,
        "version": env!("CARGO_PKG_VERSION"),
        "command": command,
        "payload_bytes": body.len(),
        "crc32": crc32fast::hash(&body),
    });
    let mut bytes = serde_json::to_vec(&header)?;
    bytes.push(b'\n');
    bytes.extend_from_slice(&body);
    write_atomic(path, &bytes)
}

/// Reads the header of a checkpoint: returns its command and the raw payload.
pub fn read_raw(path: &Path) -> anyhow::Result<(String, Vec<u8>)> {
    let bytes = std::fs::read(path)
        .map_err(|e| usage(format!("cannot read checkpoint {}: {e}", path.display())))?;
    let bad = |why: &str| usage(format!("checkpoint {} refused: {why}", path.display()));
    let nl = bytes
        .iter()
        .position(|&b| b == b'\n')
        .ok_or_else(|| bad("not a granular checkpoint (no header)"))?;
    let header: serde_json::Value = serde_json::from_slice(&bytes[..nl])
        .map_err(|_| bad("not a granular checkpoint (unreadable header)"))?;
    if header["format"] != "granular-checkpoint" {
        return Err(bad("not a granular checkpoint"));
    }
    if header["format_version"].as_u64() != Some(FORMAT_VERSION) {
        return Err(bad(&format!(
            "format version {} is not supported (this build reads {FORMAT_VERSION}; \
             a checkpoint of another build cannot resume here: start the run anew)",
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
    Ok((command, body.to_vec()))
}

/// Decodes a payload read by [`read_raw`].
pub fn decode<T: DeserializeOwned>(path: &Path, body: &[u8]) -> anyhow::Result<T> {
    serde_json::from_slice(body).map_err(|e| {
        usage(format!(
            "checkpoint {} refused: payload does not decode ({e})",
            path.display()
        ))
    })
}

static INTERRUPTS: AtomicUsize = AtomicUsize::new(0);

/// What a Ctrl-C does: before a run is driven (arguments, setting up the
/// system) the process ends at once — writing the given partial document,
/// if any, since nothing has been simulated yet — and while it is driven the
/// driver acts on it ([`interrupted`]).
enum Phase {
    Setup(Option<(PathBuf, serde_json::Value)>),
    Running,
}

static PHASE: Mutex<Phase> = Mutex::new(Phase::Setup(None));

/// Installs the SIGINT/SIGTERM handler (once per process).
pub fn install_interrupt_handler() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            let phase = PHASE.lock().unwrap_or_else(|e| e.into_inner());
            match &*phase {
                Phase::Running => {
                    INTERRUPTS.fetch_add(1, Ordering::SeqCst);
                }
                Phase::Setup(_) if crate::ranks::this_rank() != 0 => {
                    // rank 0 of the MPI job reports
                    std::process::exit(INTERRUPTED_EXIT.into());
                }
                Phase::Setup(doc) => {
                    let mut msg =
                        "interrupted before the run started: nothing was simulated, no checkpoint"
                            .to_string();
                    if let Some((path, doc)) = doc {
                        if write_json(path, doc).is_ok() {
                            msg.push_str(&format!("; partial results in {}", path.display()));
                        }
                    }
                    eprintln!("{msg}");
                    std::process::exit(INTERRUPTED_EXIT.into());
                }
            }
        });
    });
}

/// The partial document a Ctrl-C writes to `path` while the run is being
/// set up (None: no JSON output).
pub fn setup_document(path: Option<&Path>, doc: impl FnOnce() -> serde_json::Value) {
    if let Some(p) = path {
        let d = doc();
        *PHASE.lock().unwrap_or_else(|e| e.into_inner()) = Phase::Setup(Some((p.to_path_buf(), d)));
    }
}

/// From now on a Ctrl-C is the driver's to act on.
pub fn running() {
    *PHASE.lock().unwrap_or_else(|e| e.into_inner()) = Phase::Running;
}

/// True after SIGINT/SIGTERM.
pub fn interrupted() -> bool {
    interrupts() > 0
}

/// The number of SIGINT/SIGTERM signals received so far.
pub fn interrupts() -> usize {
    INTERRUPTS.load(Ordering::SeqCst)
}

/// When to write the next periodic checkpoint.
pub struct Schedule {
    every: Duration,
    last: Instant,
}

impl Schedule {
    /// Every `seconds` of wall-clock time.
    pub fn every(seconds: f64) -> Self {
        Self {
            every: Duration::from_secs_f64(seconds),
            last: Instant::now(),
        }
    }
    /// True (and resets) when a checkpoint is due.
    pub fn due(&mut self) -> bool {
        if self.last.elapsed() >= self.every {
            self.last = Instant::now();
            true
        } else {
            false
        }
    }
}

/// Exit code of an interrupted run (after its final checkpoint).
pub const INTERRUPTED_EXIT: u8 = 130;

/// The error that ends an interrupted run: exit code 130.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

/// The checkpoint flags' period: `--checkpoint-every` (needs `--checkpoint`),
/// default 300 s.
pub fn period(checkpoint: Option<&Path>, every: Option<f64>) -> anyhow::Result<f64> {
    match (checkpoint.is_some(), every) {
        (_, Some(x)) if !(x.is_finite() && x > 0.0) => Err(usage(format!(
            "invalid checkpoint-every = {x}: must be finite and > 0 seconds"
        ))),
        (false, Some(_)) => Err(usage("--checkpoint-every needs --checkpoint FILE")),
        (_, Some(x)) => Ok(x),
        (_, None) => Ok(300.0),
    }
}
