//! Up-front resource checks ([`granular_studies::exec::resources`]).

/// Refuses a run whose estimated memory exceeds what the machine has, with
/// `remedy`, what the user can lower
/// ([`granular_studies::exec::resources::check_memory`]).
pub fn check_memory(bytes: f64, remedy: &str) -> anyhow::Result<()> {
    Ok(granular_studies::exec::resources::check_memory(
        bytes, remedy,
    )?)
}
