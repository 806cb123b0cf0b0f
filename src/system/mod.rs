//! The simulator's view of a model: states, inputs, outputs and the right-hand side, whether the
//! model was compiled in (`generated`) or loaded at run time (`codegen`'s JIT or interpreter).
//!
//! Discrete logic (events on conditions, latched trips, timers) is part of this interface: an
//! event `k` fires when its event function `g_k` crosses from negative to zero or above, and
//! applying it changes the model's discrete variables, which live inside the `System` object.
//!
//! Two adapters implement [`System`]: [`Compiled`] wraps a model that `generated` compiled in at
//! build time, and [`Loaded`] wraps a model file loaded at run time, compiled by the JIT or evaluated
//! by the interpreter ([`engine`]).
//! [`open`] picks one of them from a system name or a model file path.
//!
//! [`assign`] parses the `NAME=VALUE` and `x[3]=VALUE` assignments of the command line and the
//! `"x[3]"` keys of scenario files, with one set of rules for every command. This folder is the
//! bottom of the simulator: it depends on `codegen` and `afc-runtime` only. The compiled models are
//! not a dependency: the binary installs them ([`install_compiled`], see [`registry`]).

use std::path::Path;

pub mod assign;
mod compiled;
pub mod engine;
mod error;
mod interface;
mod loaded;
pub mod registry;
pub mod search;
mod states;

pub use assign::{assigned_key, parse_assignment, parse_key, Assignment};
pub use compiled::Compiled;
pub use engine::{set_engine, Engine};
pub use error::SystemError;
pub use interface::{ParamDesc, System};
pub use loaded::Loaded;
pub use registry::{compiled_names, install_compiled};
pub use search::model_search_path;

/// What a path that exists but is not a regular file is, for messages: "a folder", "a device or
/// another special file"; `None` when nothing is there.
pub fn non_file_kind(path: &Path) -> Option<&'static str> {
    let meta = std::fs::metadata(path).ok()?;
    if meta.is_dir() {
        Some("a folder")
    } else if meta.is_file() {
        None
    } else {
        Some("a device or another special file")
    }
}

/// The error for a model path that is not a readable file: missing, or a folder or device.
pub fn missing_model_file(path: std::path::PathBuf) -> SystemError {
    match non_file_kind(&path) {
        Some(what) => SystemError::NotAModelFile { path, what },
        None => SystemError::NoModelFile(path),
    }
}

/// True when `system` names a model file rather than a compiled model.
pub fn is_model_path(system: &str) -> bool {
    system.ends_with(".model") || system.contains('/') || system.contains('\\')
}

/// Opens a system: a model file (a name ending in `.model` or containing `/`, relative paths taken
/// from `base_dir`) is loaded at run time (JIT-compiled, or interpreted with `--engine interp`); any other name is looked up among
/// the models compiled in at build time.
pub fn open(system: &str, base_dir: &Path) -> Result<Box<dyn System>, SystemError> {
    if is_model_path(system) {
        let path = Path::new(system);
        let path = if path.is_absolute() { path.to_path_buf() } else { base_dir.join(path) };
        if !path.is_file() {
            return Err(missing_model_file(path));
        }
        return Ok(Box::new(Loaded::open(&path)?));
    }
    match Compiled::by_name(system) {
        Some(c) => Ok(Box::new(c)),
        None => {
            let known = match compiled_names() {
                [] => "none (no compiled models were installed in this program)".to_string(),
                names => names.join(", "),
            };
            Err(SystemError::UnknownModel { name: system.to_string(), known })
        }
    }
}
