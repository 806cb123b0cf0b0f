//! The errors of the commands, rendered once, in [`super::main`].

use thiserror::Error;

use crate::analysis::AnalysisError;
use crate::export::ExportError;
use crate::run::RunError;
use crate::scenario::ScenarioError;
use crate::sweep::SweepError;
use crate::system::SystemError;
use crate::validate::ValidateError;

/// What a command can fail with; the message is what the command line prints.
#[derive(Debug, Error)]
pub enum CliError {
    #[error(transparent)]
    Run(#[from] RunError),
    #[error(transparent)]
    Sweep(#[from] SweepError),
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    System(#[from] SystemError),
    #[error(transparent)]
    Validate(#[from] ValidateError),
    #[error(transparent)]
    Export(#[from] ExportError),
    /// What the model compiler (`codegen`) reports, as its rendered text: diagnostics, a model
    /// that cannot be lowered or emitted, or inconsistent parameters.
    #[error("{0}")]
    Codegen(String),
    /// A `--set` of `afc model eval` whose index is not a number.
    #[error("--set `{text}`: expected an index like `{name}[3]`")]
    Index { text: String, name: String },
    /// A parameter value that the interpreter refused, with its reason.
    #[error("--set {name}: {message}")]
    SetRejected { name: String, message: String },
    #[error("--set {0}: the input `{0}` is not an array")]
    InputNotArray(String),
    #[error("--set {name}[{index}]: the index is outside 1..{len}")]
    IndexOutside { name: String, index: usize, len: usize },
    #[error("--set {0}: `{0}` is an array; give an element like `{0}[1]`")]
    StateIsArray(String),
    #[error("--set {0}: the state `{0}` is not an array")]
    StateNotArray(String),
    #[error("--set {name}: `{model}` has no parameter, discrete variable, input or state named `{name}`")]
    UnknownName { name: String, model: String },
}
