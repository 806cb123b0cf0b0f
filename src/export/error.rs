//! What an export can fail with.

use std::path::PathBuf;

use thiserror::Error;

use crate::system::SystemError;

#[derive(Debug, Error)]
pub enum ExportError {
    #[error(transparent)]
    System(#[from] SystemError),
    /// What the model compiler reports, as its rendered text.
    #[error("{0}")]
    Codegen(String),
    #[error("no model file `{name}.model` in the model search path ({folders}); give a path to a .model file or add its folder with --models")]
    NotFound { name: String, folders: String },
    #[error("--set {name}: {message}")]
    SetRejected { name: String, message: String },
    #[error("the parameters after --set: {0}")]
    Invalid(String),
    #[error("--out {path}: {why}")]
    Out { path: PathBuf, why: String },
    #[error("{what} {path}: {source}")]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the FMU's shared library is built with cargo, which could not be started ({program}: {source}); install Rust with rustup or put cargo on PATH")]
    NoCargo {
        program: String,
        #[source]
        source: std::io::Error,
    },
    #[error("cargo could not build the FMU's shared library (build folder {dir}):\n{log}")]
    Build { dir: PathBuf, log: String },
    #[error("the exported model refused its parameters:\n{0}")]
    Describe(String),
    #[error("writing the FMU archive {path}: {message}")]
    Zip { path: PathBuf, message: String },
}
