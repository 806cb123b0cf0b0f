//! Source files and the loading of a model with the component models it names.
//!
//! This module owns the loader ([`load`], [`load_str`]), which parses a root model, follows its
//! `component NAME = MODEL` items to `MODEL.model` files, and reports missing files, model names
//! that differ from their file names, and component cycles.
//!
//! A component's file is looked up first beside the file that names it, then in the folders of a
//! [`SearchPath`] in their order ([`try_load_in`]): a user's folder of variants can name the shipped
//! components without copying them. The first file found wins, and its own components are looked up
//! by the same rule from its folder.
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

/// The folders where component files are looked up after the folder of the file that names them, in
/// order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SearchPath {
    folders: Vec<PathBuf>,
}

impl SearchPath {
    /// A search path of these folders, in this order; a folder given twice is searched once.
    pub fn new(folders: impl IntoIterator<Item = PathBuf>) -> Self {
        let mut path = SearchPath::default();
        for folder in folders {
            path.push(folder);
        }
        path
    }

    /// Adds a folder at the end, unless it is on the path already.
    pub fn push(&mut self, folder: PathBuf) {
        if !self.folders.contains(&folder) {
            self.folders.push(folder);
        }
    }

    pub fn folders(&self) -> &[PathBuf] {
        &self.folders
    }
}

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
    try_load_in(path, &SearchPath::default())
}

/// Like [`try_load`], with components that are not beside the file naming them looked up in the
/// folders of `search`.
pub fn try_load_in(path: &Path, search: &SearchPath) -> Result<Program, LoadFailure> {
    let mut loader = Loader { search: search.clone(), ..Loader::default() };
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
    try_load_str_in(path, text, dir, &SearchPath::default())
}

/// Like [`try_load_str`], with components that are not in `dir` looked up in the folders of
/// `search`.
pub fn try_load_str_in(
    path: &str,
    text: &str,
    dir: &Path,
    search: &SearchPath,
) -> Result<Program, LoadFailure> {
    let mut loader = Loader { search: search.clone(), ..Loader::default() };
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
    /// Where components are looked up after the folder of the file that names them.
    search: SearchPath,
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
        if let Some(extends) = &model.extends {
            self.load_component(file, dir, &extends.base);
            for r in &extends.redeclares {
                self.load_component(file, dir, &r.model);
            }
        }
        for item in &model.items {
            match item {
                Item::Component { model: target, .. } => self.load_component(file, dir, target),
                Item::Redeclare(r) => self.load_component(file, dir, &r.model),
                _ => {}
            }
        }
        self.stack.pop();
        self.models.push(LoadedModel { file, model });
        self.state.insert(key, State::Loaded);
    }

    /// Loads the model named by a component item of `from`, looked up in `dir`, then on the search
    /// path.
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
        let file_name = format!("{}.model", target.name);
        let beside = dir.join(&file_name);
        let mut unreadable = None;
        for candidate in std::iter::once(beside.clone())
            .chain(self.search.folders().iter().map(|folder| folder.join(&file_name)))
        {
            match fs::read_to_string(&candidate) {
                Ok(text) => {
                    let sub_dir = candidate.parent().map(Path::to_path_buf).unwrap_or_default();
                    self.load_file(candidate, text, &sub_dir, Some(&target.name));
                    return;
                }
                // A file that exists but cannot be read stops the search: a later folder's file of
                // the same name would silently stand in for the one the user meant.
                Err(err) if err.kind() != io::ErrorKind::NotFound => {
                    unreadable = Some((candidate, err));
                    break;
                }
                Err(_) => {}
            }
        }
        let diag = match unreadable {
            Some((path, err)) => {
                Diagnostic::error(from, target.span, format!("no model file `{}`", path.display()))
                    .with_label(format!("`{}` cannot be read", target.name))
                    .with_note(format!("reading it failed: {err}"))
            }
            None if self.search.folders().is_empty() => {
                Diagnostic::error(from, target.span, format!("no model file `{}`", beside.display()))
                    .with_label(format!("`{}` is not a model beside this file", target.name))
            }
            None => {
                let searched: Vec<String> =
                    self.search.folders().iter().map(|f| format!("`{}`", f.display())).collect();
                Diagnostic::error(
                    from,
                    target.span,
                    format!("no model file `{file_name}` beside this file or on the search path"),
                )
                .with_label(format!("`{}` is not a model in any of these folders", target.name))
                .with_note(format!(
                    "looked in `{}`, then {}",
                    if dir.as_os_str().is_empty() { Path::new(".") } else { dir }.display(),
                    searched.join(", ")
                ))
            }
        };
        self.diags.push(diag);
        self.state.insert(target.name.clone(), State::Failed);
    }
}
