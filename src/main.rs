//! The `granular` binary: see `granular --help` and the README.
fn main() -> std::process::ExitCode {
    granular_cli::main_entry()
}
