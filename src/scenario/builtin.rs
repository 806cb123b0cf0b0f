//! The built-in scenarios of `afc run NAME`: the `scenarios/` folder of the workspace.

use std::path::{Path, PathBuf};

use super::file::load;
use super::ScenarioError;
use crate::output::format::list_names;

/// The folder of the built-in scenarios: `scenarios/` of the workspace this binary was built from
/// (the parent of `sim/`, this library's manifest folder), or `./scenarios` when that is gone.
pub fn builtin_dir() -> PathBuf {
    let sim = Path::new(env!("CARGO_MANIFEST_DIR"));
    let baked = sim.parent().unwrap_or(sim).join("scenarios");
    if baked.is_dir() {
        baked
    } else {
        PathBuf::from("scenarios")
    }
}

/// The scenario file for `name_or_path`: a path when it ends in `.toml` or contains `/`, otherwise
/// `NAME.toml` in the built-in folder.
pub fn find(name_or_path: &str) -> Result<PathBuf, ScenarioError> {
    if name_or_path.ends_with(".toml") || name_or_path.contains('/') || name_or_path.contains('\\') {
        let p = PathBuf::from(name_or_path);
        if p.is_file() {
            return Ok(p);
        }
        return Err(match crate::system::non_file_kind(&p) {
            Some(what) => ScenarioError::NotAScenarioFile { path: name_or_path.to_string(), what },
            None => ScenarioError::NoScenarioFile(name_or_path.to_string()),
        });
    }
    let dir = builtin_dir();
    let p = dir.join(format!("{name_or_path}.toml"));
    if p.is_file() {
        return Ok(p);
    }
    let names: Vec<String> = builtin().into_iter().map(|b| b.name).collect();
    Err(ScenarioError::UnknownScenario { name: name_or_path.to_string(), dir, known: list_names(&names) })
}

/// A built-in scenario for `afc run --list`.
#[derive(Clone, Debug, PartialEq)]
pub struct Builtin {
    /// The file stem, which `afc run NAME` takes.
    pub name: String,
    pub description: String,
    pub path: PathBuf,
    /// Set when the file does not parse.
    pub error: Option<String>,
}

/// The scenarios in [`builtin_dir`], sorted by name.
pub fn builtin() -> Vec<Builtin> {
    let dir = builtin_dir();
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                .collect()
        })
        .unwrap_or_default();
    paths.sort();
    paths
        .into_iter()
        .map(|path| {
            let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            match load(&path) {
                Ok((f, _)) => Builtin { name, description: f.description, path, error: None },
                Err(e) => Builtin { name, description: String::new(), path, error: Some(e.to_string()) },
            }
        })
        .collect()
}
