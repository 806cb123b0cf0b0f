//! Where model files find their components: beside the file that names them, then the search path
//! of this module, in this order:
//!
//! 1. the folders given with `--models DIR` (in the order given),
//! 2. the folders of the environment variable [`MODEL_PATH_VAR`] (separated as `PATH` is),
//! 3. the shipped `models/` folder of this checkout, when it exists.
//!
//! The command line sets the first part once, at its start ([`set_command_line_folders`]); that and
//! the installed compiled models ([`registry`](super::registry)) are the only process-wide state of
//! the simulator, kept here so that every way of loading a model file (`afc simulate`, `afc run` with
//! a model path, `afc model ...`) uses the same path.

use std::path::PathBuf;
use std::sync::OnceLock;

use model_dsl::source::SearchPath;

/// The environment variable with more folders of model files.
pub const MODEL_PATH_VAR: &str = "AFC_MODEL_PATH";

/// The shipped model files, as the build saw them: `models/` of the workspace whose `sim/` holds
/// this library's manifest.
fn shipped_models() -> PathBuf {
    let sim = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    sim.parent().unwrap_or(sim).join("models")
}

static COMMAND_LINE_FOLDERS: OnceLock<Vec<PathBuf>> = OnceLock::new();

/// Records the `--models` folders; only the first call counts.
pub fn set_command_line_folders(folders: Vec<PathBuf>) {
    let _ = COMMAND_LINE_FOLDERS.set(folders);
}

/// The search path now: the `--models` folders, the environment's, then the shipped models.
pub fn model_search_path() -> SearchPath {
    let mut path = SearchPath::default();
    for folder in COMMAND_LINE_FOLDERS.get().into_iter().flatten() {
        path.push(folder.clone());
    }
    if let Some(var) = std::env::var_os(MODEL_PATH_VAR) {
        for folder in std::env::split_paths(&var).filter(|f| !f.as_os_str().is_empty()) {
            path.push(folder);
        }
    }
    let shipped = shipped_models();
    if shipped.is_dir() {
        path.push(shipped);
    }
    path
}
