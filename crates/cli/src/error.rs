//! The command's errors and exit codes: 0 success; 1 any other failure
//! (also a failed validation case); 2 bad input ([`UsageError`], a
//! library's parameter error, a refused checkpoint …), refused before a
//! run starts where it can be seen then; 3 the run completed and its
//! trace was written, but its analysis failed ([`AnalysisFailed`]); 130
//! interrupted (SIGINT/SIGTERM) after the partial results and a checkpoint
//! were written.

use granular_studies::exec::{ExecError, ANALYSIS_FAILED_EXIT};

/// An invalid command-line input: reported with exit code 2.
///
/// Commands return it (inside `anyhow::Error`) for bad input that clap cannot
/// see, e.g. inconsistent flag combinations or an unwritable output path.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// A run that completed, with its trace written, whose analysis failed:
/// reported with exit code [`ANALYSIS_FAILED_EXIT`].
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct AnalysisFailed(pub String);

/// Returns a [`UsageError`] as an `anyhow::Error`.
pub fn usage(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(UsageError(msg.into()))
}

/// True if the error is the user's input (exit code 2).
pub fn is_usage_error(err: &anyhow::Error) -> bool {
    use granular_similarity::SimilarityError;
    use granular_studies::StudyError;
    err.chain().any(|e| {
        e.is::<UsageError>()
            || e.is::<granular_kinetics::ParameterError>()
            || e.is::<granular_studies::words::WordError>()
            || matches!(
                e.downcast_ref::<granular_plot::PlotError>(),
                Some(granular_plot::PlotError::Format(_))
            )
            || matches!(
                e.downcast_ref::<SimilarityError>(),
                Some(SimilarityError::Parameter(_)) | Some(SimilarityError::InvalidInput(_))
            )
            || e.downcast_ref::<StudyError>()
                .is_some_and(StudyError::is_bad_input)
            || e.downcast_ref::<ExecError>()
                .is_some_and(|x| x.exit_code() == 2)
    })
}

/// The exit code of an error (see the module docs).
pub fn exit_code(err: &anyhow::Error) -> u8 {
    if let Some(e) = err.downcast_ref::<ExecError>() {
        return e.exit_code();
    }
    if err.downcast_ref::<AnalysisFailed>().is_some() {
        return ANALYSIS_FAILED_EXIT;
    }
    if is_usage_error(err) {
        2
    } else {
        1
    }
}

/// The command's error as the executor carries it (between the ranks of an
/// MPI job): its exit code and message.
pub fn to_exec(err: anyhow::Error) -> ExecError {
    match err.downcast::<ExecError>() {
        Ok(e) => e,
        Err(err) => ExecError::Front {
            code: exit_code(&err),
            message: format!("{err:#}"),
        },
    }
}

/// [`to_exec`] of a result.
pub fn exec<T>(r: anyhow::Result<T>) -> Result<T, ExecError> {
    r.map_err(to_exec)
}

/// The refusal of a command that does not split over MPI ranks.
pub fn not_distributed(what: &str) -> anyhow::Error {
    usage(format!(
        "{what} is not distributed over MPI ranks (only cool, tail, phase and their resume are): \
         start it as one process"
    ))
}
