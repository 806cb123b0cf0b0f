//! Source files and the loading of a model with the component models it names.
//!
//! This module owns the loader ([`load`], [`load_str`]), which parses a root model, follows its
//! `component NAME = MODEL` items to `MODEL.model` files beside the file that names them, and reports missing files, model names that differ from their
//! file names, and component cycles.
//!
//! Paths are kept exactly as the caller gave them (joined with component file names), never made
//! absolute, so that rendered diagnostics are the same on every machine.

use std::collections::HashMap;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use crate::ast::{Ident, Item, Model, Span};
use crate::diagnostic::{render_all, Diagnostic};
use crate::files::{FileId, SourceMap};
use crate::parse;

/// A parsed model and the file it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedModel {
    pub file: FileId,
    pub model: Model,
}

/// A root model with every model it names as a component, directly or through other components.
#[derive(Clone, Debug)]
pub struct Program {
    pub sources: SourceMap,
    /// Each model once, in dependency order: a model comes after every model it names as a
    /// component, so the root is last.
    pub models: Vec<LoadedModel>,
    /// The index of the root model in `models`.
    pub root: usize,
}

impl Program {
    /// The model with the given name.
    pub fn model_by_name(&self, name: &str) -> Option<&LoadedModel> {
        self.models.iter().find(|m| m.model.name.name == name)
    }

    /// The model that was loaded first, whose components are the others.
    ///
    /// Panics only if `models` is empty, which a program built by the loader never is.
    pub fn root_model(&self) -> &LoadedModel {
        // An out-of-range `root` in a hand-built program falls back to the last model.
        &self.models[self.root.min(self.models.len().saturating_sub(1))]
    }
}

/// A failed load: the diagnostics, with the sources they point into so that they can be rendered.
#[derive(Clone, Debug)]
pub struct LoadFailure {
    pub sources: SourceMap,
    pub diagnostics: Vec<Diagnostic>,
}

impl LoadFailure {
    /// Renders all diagnostics, separated by blank lines.
    pub fn render(&self) -> String {
        render_all(&self.diagnostics, &self.sources)
    }
}

/// Loads the model file at `path` and every component model it names.
///
/// The diagnostics of a failure point into files that the caller cannot see; use [`try_load`] to
/// get the sources with them, for rendering.
pub fn load(path: &Path) -> Result<Program, Vec<Diagnostic>> {
    try_load(path).map_err(|failure| failure.diagnostics)
}

/// Loads a root model from `text`, shown as `path`, with its components looked up in `dir`.
/// The root model's name is not compared with `path`, which need not name a file.
pub fn load_str(path: &str, text: &str, dir: &Path) -> Result<Program, Vec<Diagnostic>> {
    try_load_str(path, text, dir).map_err(|failure| failure.diagnostics)
}

/// Like [`load`], but a failure keeps the sources so that its diagnostics can be rendered.
pub fn try_load(path: &Path) -> Result<Program, LoadFailure> {
    let mut loader = Loader::default();
    match fs::read_to_string(path) {
        Ok(text) => {
            let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
            let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
            loader.load_file(path.to_path_buf(), text, &dir, stem.as_deref());
        }
        Err(err) => {
            // The file is registered empty so that the diagnostic can name it.
            let file = loader.sources.add(path, String::new());
            loader.diags.push(
                Diagnostic::error(
                    file,
                    Span::default(),
                    format!("cannot read model file `{}`: {err}", path.display()),
                )
                .with_label("unreadable"),
            );
        }
    }
    loader.finish()
}

/// Like [`load_str`], but a failure keeps the sources so that its diagnostics can be rendered.
pub fn try_load_str(path: &str, text: &str, dir: &Path) -> Result<Program, LoadFailure> {
    let mut loader = Loader::default();
    loader.load_file(PathBuf::from(path), text.to_string(), dir, None);
    loader.finish()
}

/// How far a model name has got in loading.
#[derive(Clone, Copy, Debug)]
enum State {
    /// Its file is being loaded: it is on the stack of the depth-first walk.
    Loading,
    Loaded,
    /// It could not be loaded; the reason has been reported once.
    Failed,
}

#[derive(Default)]
struct Loader {
    sources: SourceMap,
    models: Vec<LoadedModel>,
    state: HashMap<String, State>,
    /// The names being loaded, outermost first, to describe a cycle.
    stack: Vec<String>,
    diags: Vec<Diagnostic>,
}

impl Loader {
    fn finish(self) -> Result<Program, LoadFailure> {
        if self.diags.is_empty() && !self.models.is_empty() {
            let root = self.models.len() - 1;
            Ok(Program { sources: self.sources, models: self.models, root })
        } else {
            Err(LoadFailure { sources: self.sources, diagnostics: self.diags })
        }
    }

    /// Parses one file and, depth first, the models its components name; then adds its model.
    /// `expected` is the name the file must hold (its file stem), if it is known.
    fn load_file(&mut self, path: PathBuf, text: String, dir: &Path, expected: Option<&str>) {
        let file = self.sources.add(path.clone(), text);
        let parsed = parse::parse(file, self.sources.text(file));
        let model = match parsed {
            Ok(parsed) => parsed.model,
            Err(diag) => {
                self.diags.push(diag);
                if let Some(name) = expected {
                    self.state.insert(name.to_string(), State::Failed);
                }
                return;
            }
        };
        if let Some(stem) = expected {
            if model.name.name != stem {
                self.diags.push(
                    Diagnostic::error(
                        file,
                        model.name.span,
                        format!(
                            "the model in `{}` is named `{}`, not `{stem}`",
                            path.display(),
                            model.name.name
                        ),
                    )
                    .with_label(format!("expected `{stem}`"))
                    .with_note(
                        "a model's name must be its file's name without `.model`, so that \
                         components can find it",
                    ),
                );
            }
        }
        let key = expected.map_or_else(|| model.name.name.clone(), str::to_string);
        self.state.insert(key.clone(), State::Loading);
        self.stack.push(key.clone());
        for item in &model.items {
            if let Item::Component { model: target, .. } = item {
                self.load_component(file, dir, target);
            }
        }
        self.stack.pop();
        self.models.push(LoadedModel { file, model });
        self.state.insert(key, State::Loaded);
    }

    /// Loads the model named by a component item of `from`, looked up in `dir`.
    fn load_component(&mut self, from: FileId, dir: &Path, target: &Ident) {
        match self.state.get(&target.name) {
            Some(State::Loaded) | Some(State::Failed) => return,
            Some(State::Loading) => {
                let first = self.stack.iter().position(|n| *n == target.name).unwrap_or(0);
                let chain: Vec<String> = self.stack[first..]
                    .iter()
                    .chain(std::iter::once(&target.name))
                    .map(|n| format!("`{n}`"))
                    .collect();
                self.diags.push(
                    Diagnostic::error(
                        from,
                        target.span,
                        format!("component cycle: {}", chain.join(" uses ")),
                    )
                    .with_label(format!("`{}` is already being loaded", target.name))
                    .with_note("a model cannot contain itself, directly or through its components"),
                );
                return;
            }
            None => {}
        }
        let path = dir.join(format!("{}.model", target.name));
        match fs::read_to_string(&path) {
            Ok(text) => {
                let sub_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
                self.load_file(path, text, &sub_dir, Some(&target.name));
            }
            Err(err) => {
                let mut diag =
                    Diagnostic::error(from, target.span, format!("no model file `{}`", path.display()))
                        .with_label(format!("`{}` is not a model beside this file", target.name));
                if err.kind() != io::ErrorKind::NotFound {
                    diag = diag.with_note(format!("reading it failed: {err}"));
                }
                self.diags.push(diag);
                self.state.insert(target.name.clone(), State::Failed);
            }
        }
    }
}
