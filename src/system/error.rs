//! The errors of opening a system, setting its parameters and parsing `NAME=VALUE` assignments.

use std::path::PathBuf;

use thiserror::Error;

/// What can go wrong in `crate::system`; the messages are the ones the command line prints.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum SystemError {
    #[error("the model file `{}` does not exist", .0.display())]
    NoModelFile(PathBuf),
    /// A path that exists but names a folder, a device or another non-file.
    #[error("`{}` is {what}, not a model file", .path.display())]
    NotAModelFile { path: PathBuf, what: &'static str },
    #[error(
        "there is no compiled model named `{name}`; the compiled models are: {known} (or give a path to a .model file)"
    )]
    UnknownModel { name: String, known: String },
    /// The rendered diagnostics of the model compiler (`codegen`), which reports them as text.
    #[error("{0}")]
    Compile(String),
    /// A model that compiled but could not be lowered for the interpreter.
    #[error("{}: {message}", .path.display())]
    Lower { path: PathBuf, message: String },
    /// A parameter that the model refused, or parameters that are inconsistent, as the model (the
    /// `generated` crate or the interpreter, which report text) says.
    #[error("{0}")]
    Model(String),
    #[error("the name is empty")]
    EmptyName,
    #[error("`{key}` is not a name or an element like `{name}[3]` (indices start at 1)")]
    BadIndex { key: String, name: String },
    /// An assignment without `=`; `example` shows the form for the command at hand.
    #[error("--set `{text}`: expected NAME=VALUE, for example {example}")]
    NoEquals { text: String, example: &'static str },
    #[error("--set `{text}`: the value `{value}` is not a number")]
    NotANumber { text: String, value: String },
    #[error("--set `{text}`: {source}")]
    Key { text: String, source: Box<SystemError> },
    /// `NAME*=FACTOR` given to a command that sets values only (the scenario commands scale).
    #[error("--set `{text}`: this command takes NAME=VALUE; `NAME*=FACTOR` (a parameter scaled) is for the commands that run scenarios and model files (`afc run`, `simulate`, `sweep`, `timestep`)")]
    ScaleNotTaken { text: String },
}
