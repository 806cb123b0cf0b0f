//! The errors of reading, checking and running a sweep file.

use std::path::PathBuf;

use thiserror::Error;

use crate::output::OutputError;
use crate::run::RunError;
use crate::scenario::ScenarioError;

/// What can go wrong in `crate::sweep`; the messages are the ones the command line prints.
#[derive(Debug, Error)]
pub enum SweepError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("{}: cannot read the sweep file: {source}", .path.display())]
    Read { path: PathBuf, source: std::io::Error },
    /// A sweep file that is not valid TOML (or a sweep given as JSON that is not valid) or has unknown keys or wrong types.
    #[error("{origin}: {message}")]
    Toml { origin: String, message: String },
    /// The sweep's scenario (`scenario = "..."`) could not be found.
    #[error("{origin}: scenario = \"{scenario}\": {source}")]
    FindScenario { origin: String, scenario: String, source: Box<ScenarioError> },
    /// Run `run` (1-based, with its values `values`) did not pass the checks before the sweep.
    #[error("{origin}: run {run} ({values}): {source}")]
    Check { origin: String, run: usize, values: String, source: Box<ScenarioError> },
    /// Run `run` (1-based, with its values `values`) failed.
    #[error("run {run} ({values}): {source}")]
    Run { run: usize, values: String, source: Box<RunError> },
    /// A run of `afc timestep` (its method and step or tolerance in `setting`) that failed for
    /// another reason than its integration (writing its folder, say).
    #[error("{setting}: {source}")]
    TimestepRun { setting: String, source: Box<RunError> },
    /// `jobs = 0` in the file (`key` = "jobs") or `--jobs 0` (`key` = "--jobs").
    #[error(
        "{origin}: {key} = 0: the number of runs at once must be at least 1 (leave it out to use every core)"
    )]
    NoWorkers { origin: String, key: String },
    #[error("cannot start {jobs} worker threads: {source}")]
    Threads { jobs: usize, source: rayon::ThreadPoolBuildError },
    /// A `--shard K/N` that is not a shard of the sweep; `why` says which part is wrong.
    #[error("--shard {text}: {why}")]
    Shard { text: String, why: String },
    /// A folder given to `afc sweep --merge` that cannot be merged; `why` says why.
    #[error("afc sweep --merge: {}: {why}", .dir.display())]
    Merge { dir: PathBuf, why: String },
    /// A key of the sweep file with a value that cannot be swept; the text says which and why.
    #[error("{0}")]
    Invalid(String),
}

impl From<serde_json::Error> for SweepError {
    fn from(e: serde_json::Error) -> SweepError {
        SweepError::Output(OutputError::Json(e))
    }
}
