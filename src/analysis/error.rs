//! The errors of the analyses: spectra, modes, identification and motor curves.

use std::path::PathBuf;

use thiserror::Error;

use crate::output::OutputError;
use crate::solve::SolveError;
use crate::system::SystemError;

/// What can go wrong in `crate::analysis`; the messages are the ones the command line prints.
#[derive(Debug, Error)]
pub enum AnalysisError {
    #[error(transparent)]
    System(#[from] SystemError),
    #[error(transparent)]
    Solve(#[from] SolveError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("cannot read `{}`: {source}", .path.display())]
    Read { path: PathBuf, source: std::io::Error },
    /// A data file that is not valid TOML or does not have the expected tables.
    #[error("{origin}: {message}")]
    Toml { origin: String, message: String },
    /// An error at a place, e.g. the data file.
    #[error("{at}: {source}")]
    At { at: String, source: Box<AnalysisError> },
    /// A `--set` that the system refused.
    #[error("--set `{text}`: {source}")]
    Set { text: String, source: SystemError },
    #[error("the motor model has no parameter `{0}`")]
    NoMotorParameter(String),
    #[error("the motor model has no output `{0}`")]
    NoMotorOutput(&'static str),
    #[error("cannot write {name}: {source}")]
    WriteNamed { name: String, source: std::io::Error },
    #[error(transparent)]
    Io(std::io::Error),
    /// A value or a combination of values that the analysis cannot work with; the text says which
    /// and why.
    #[error("{0}")]
    Invalid(String),
}

impl From<serde_json::Error> for AnalysisError {
    fn from(e: serde_json::Error) -> AnalysisError {
        AnalysisError::Output(OutputError::Json(e))
    }
}
