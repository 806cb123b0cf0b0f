//! The errors of reading a validation rows file and of writing its report.

use std::path::PathBuf;

use thiserror::Error;

/// What can go wrong in `crate::validate` before or after the rows run; a row whose run fails is
/// not an error of the command but a row with the result "error" (the others still run).
#[derive(Debug, Error)]
pub enum ValidateError {
    #[error("{}: cannot read the rows file: {source}", .path.display())]
    Read { path: PathBuf, source: std::io::Error },
    /// A rows file that is not valid TOML, or has unknown keys or values of the wrong type.
    #[error("{origin}: {message}")]
    Toml { origin: String, message: String },
    /// A row whose key has a value that cannot be validated; `why` says why.
    #[error("{origin}: row `{id}`: {key} = {value}: {why}")]
    Row { origin: String, id: String, key: String, value: String, why: String },
    /// `--only ID` naming no row of the file.
    #[error("--only {id}: no row of {origin} has this id (the rows: {known})")]
    UnknownId { id: String, origin: String, known: String },
    #[error("cannot write {}: {source}", .path.display())]
    Write { path: PathBuf, source: std::io::Error },
    #[error("cannot start the worker threads: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
}
