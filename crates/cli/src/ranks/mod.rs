//! The processes of a run: this one alone, or the ranks of an MPI job
//! (feature `mpi`: `mpi::MpiGroup`, the transport of the library's
//! [`Group`]). How a distributed run proceeds, what travels and how
//! failures reach every rank is [`granular_studies::exec::group`]'s.

use granular_studies::exec::group::{Group, Solo};

#[cfg(feature = "mpi")]
pub mod mpi;

/// The launcher's process count, if this process was started by an MPI
/// launcher, from its environment variables (`OMPI_COMM_WORLD_SIZE`: Open
/// MPI's `mpirun`; `PMI_SIZE`: MPICH/Hydra, Slurm's `srun --mpi=pmi2`;
/// `PMIX_RANK`: PMIx launchers such as `srun --mpi=pmix`, size unknown: 1);
/// `GRANULAR_MPI=0` says no, whatever the environment.
pub fn launcher_size() -> Option<usize> {
    if std::env::var("GRANULAR_MPI").is_ok_and(|v| v == "0") {
        return None;
    }
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"]
        .iter()
        .find_map(|v| std::env::var(v).ok()?.parse().ok())
        .or_else(|| std::env::var("PMIX_RANK").is_ok().then_some(1))
}

/// The group of this process: the MPI job it was launched in (feature
/// `mpi`), else this process alone. Without the feature, a process that is
/// one of several started by an MPI launcher is refused (every one would
/// run the whole job and write the same files).
pub fn join() -> anyhow::Result<Box<dyn Group>> {
    #[cfg(feature = "mpi")]
    if launcher_size().is_some() || std::env::var("GRANULAR_MPI").is_ok_and(|v| v == "1") {
        let g = mpi::MpiGroup::init()?;
        crate::interrupt::set_rank(g.rank());
        return Ok(Box::new(g));
    }
    #[cfg(not(feature = "mpi"))]
    if let Some(n) = launcher_size().filter(|&n| n > 1) {
        return Err(crate::error::usage(format!(
            "this granular was built without MPI support but runs as one of {n} processes of an \
             MPI launcher: each would run the whole job and write the same files; build it with \
             `cargo build --release --features mpi`, or start one process"
        )));
    }
    Ok(Box::new(Solo))
}

/// [`granular_studies::exec::group::share`] of a value the command computed
/// on rank 0 (its error reaches every rank with its exit code).
pub fn share<T: serde::Serialize + serde::de::DeserializeOwned>(
    g: &dyn Group,
    value: Option<anyhow::Result<T>>,
    ch: granular_studies::exec::group::Channel,
) -> anyhow::Result<T> {
    if g.size() == 1 {
        return value.unwrap_or_else(|| Err(anyhow::anyhow!("nothing to share")));
    }
    Ok(granular_studies::exec::group::share(
        g,
        value.map(crate::error::exec),
        ch,
    )?)
}

/// [`granular_studies::exec::group::agree`] of a step the command took
/// alone on each rank (one process: the result as it is).
pub fn agree<T>(g: &dyn Group, local: anyhow::Result<T>) -> anyhow::Result<T> {
    if g.size() == 1 {
        return local;
    }
    Ok(granular_studies::exec::group::agree(
        g,
        crate::error::exec(local),
    )?)
}
