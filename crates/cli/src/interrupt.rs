//! SIGINT/SIGTERM: before a run is driven (arguments, setting up the
//! system) the process ends at once — writing the given partial document,
//! if any, since nothing has been simulated yet — and while it is driven
//! the executor acts on it ([`interrupts`], read by the command's monitor).

use crate::output::write_json;
use granular_studies::exec::INTERRUPTED_EXIT;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

static INTERRUPTS: AtomicUsize = AtomicUsize::new(0);

/// The rank of this process in its MPI job (0 without MPI): the rank that
/// reports.
static RANK: AtomicUsize = AtomicUsize::new(0);

/// What a Ctrl-C does now.
enum Phase {
    /// The process ends, writing the document (if any) first.
    Setup(Option<(PathBuf, serde_json::Value)>),
    /// The executor acts on it.
    Running,
}

static PHASE: Mutex<Phase> = Mutex::new(Phase::Setup(None));

/// Records this process's rank (set once the MPI job is joined).
pub fn set_rank(rank: usize) {
    RANK.store(rank, Ordering::Relaxed);
}

/// Installs the SIGINT/SIGTERM handler (once per process).
pub fn install_handler() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            let phase = PHASE.lock().unwrap_or_else(|e| e.into_inner());
            match &*phase {
                Phase::Running => {
                    INTERRUPTS.fetch_add(1, Ordering::SeqCst);
                }
                Phase::Setup(_) if RANK.load(Ordering::Relaxed) != 0 => {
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

/// From now on a Ctrl-C is the executor's to act on.
pub fn running() {
    *PHASE.lock().unwrap_or_else(|e| e.into_inner()) = Phase::Running;
}

/// The number of SIGINT/SIGTERM signals received while running.
pub fn interrupts() -> usize {
    INTERRUPTS.load(Ordering::SeqCst)
}
