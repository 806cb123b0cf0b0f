//! The errors of running a scenario and writing its result folder.

use std::path::PathBuf;

use thiserror::Error;

use crate::analysis::AnalysisError;
use crate::output::OutputError;
use crate::scenario::ScenarioError;
use crate::solve::SolveError;
use crate::system::SystemError;

/// What can go wrong in `crate::run`; the messages are the ones the command line prints.
#[derive(Debug, Error)]
pub enum RunError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error(transparent)]
    System(#[from] SystemError),
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// The integration of the scenario `origin` stopped.
    #[error("{origin}: the simulation failed: {source}")]
    Failed { origin: String, source: SolveError },
    /// The spectrum of a `[[psd]]` table of the scenario `origin`.
    #[error("{origin}: [[psd]] \"{name}\": {source}")]
    Psd { origin: String, name: String, source: Box<AnalysisError> },
    /// The same input given a schedule twice on the command line.
    #[error(
        "--input `{text}`: `{name}` already has a schedule from an earlier --input; give each input once"
    )]
    InputTwice { text: String, name: String },
    /// `--set` and `--input` for the same input.
    #[error("--set `{set}` and --input `{input}` both give that input; give it once (--input takes a schedule, --set a constant)")]
    SetAndInput { set: String, input: String },
    /// An integrator flag that the chosen method ignores.
    #[error("{flag} {value}: the {method} method does not use {flag} (it applies to {applies_to}); remove it or choose another --method")]
    FlagIgnored { flag: &'static str, value: f64, method: &'static str, applies_to: &'static str },
    #[error("cannot write the scenario as TOML: {0}")]
    ScenarioToml(#[from] toml::ser::Error),
    #[error("cannot write summary.json: {0}")]
    Summary(#[from] serde_json::Error),
    #[error("{}: {source}", .path.display())]
    Canonicalize { path: PathBuf, source: std::io::Error },
    #[error("--input `{0}`: expected NAME=t0:v0,t1:v1,... or NAME=VALUE")]
    InputForm(String),
    #[error("--input `{text}`: {source}")]
    Input { text: String, source: SolveError },
}
