//! The `granular` binary: see `granular --help` and the user guide (docs/guide).
fn main() -> std::process::ExitCode {
    granular_cli::main_entry()
}
