//! The adapter of a model file loaded at run time: compiled by `codegen`'s JIT, or evaluated by
//! its interpreter (see [`super::engine`]).

use std::path::{Path, PathBuf};

use codegen::interp::{Interpreted, ParamValues};
use codegen::jit::{JitError, Jitted};

use super::engine::{engine, Engine};

use super::interface::{ParamDesc, System};
use super::states::expand_states;
use super::SystemError;

/// A model file loaded at run time. The interpreter always holds the model's description and
/// parameters; the evaluations go to the JIT's machine code when it compiled the model.
pub struct Loaded {
    model: Interpreted,
    jit: Option<Jitted>,
    /// Why the JIT does not evaluate the model although it was asked to (the note printed).
    note: Option<String>,
    params: ParamValues,
    /// The model file, as given.
    path: PathBuf,
}

impl Loaded {
    /// Loads, checks and flattens the model file at `path` and prepares it for the process's
    /// engine; on failure, the rendered diagnostics.
    pub fn open(path: &Path) -> Result<Loaded, SystemError> {
        Loaded::open_with(path, engine())
    }

    /// [`Loaded::open`] with a given engine. A model the JIT cannot compile is evaluated by the
    /// interpreter, with a one-line note on stderr saying why.
    pub fn open_with(path: &Path, engine: Engine) -> Result<Loaded, SystemError> {
        Loaded::open_with_jit(path, engine, Jitted::new)
    }

    /// [`Loaded::open_with`] with the JIT's compile step `jit` (see
    /// [`super::engine::compile_with`]): when it fails, the interpreter evaluates the model, the
    /// note saying why goes to stderr and stays readable with [`Loaded::note`].
    pub fn open_with_jit(
        path: &Path,
        engine: Engine,
        jit: impl FnOnce(&Interpreted) -> Result<Jitted, JitError>,
    ) -> Result<Loaded, SystemError> {
        let c = codegen::compile_file_in(path, &super::search::model_search_path())
            .map_err(SystemError::Compile)?;
        let model = Interpreted::new(c.model)
            .map_err(|message| SystemError::Lower { path: path.to_path_buf(), message })?;
        let (jit, note) = super::engine::compile_with(&model, engine, path, jit);
        if let Some(note) = &note {
            eprintln!("{note}");
        }
        let params = model.default_params();
        Ok(Loaded { model, jit, note, params, path: path.to_path_buf() })
    }

    /// Why the JIT does not evaluate this model although it was asked to: the one-line note
    /// printed when it was loaded. `None` when the JIT compiled it or the interpreter was asked
    /// for.
    pub fn note(&self) -> Option<&str> {
        self.note.as_deref()
    }

    /// The engine that evaluates this model.
    pub fn engine(&self) -> Engine {
        if self.jit.is_some() {
            Engine::Jit
        } else {
            Engine::Interp
        }
    }

    /// The model file this system was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The interpreter and the current parameter values.
    pub fn parts(&self) -> (&Interpreted, &ParamValues) {
        (&self.model, &self.params)
    }

    fn state_layout(&self) -> (Vec<String>, Vec<String>) {
        let (offsets, n) = self.model.layout(&self.params);
        let m = &self.model.model;
        let names: Vec<(String, String)> =
            m.states.iter().map(|s| (s.name.clone(), s.unit.clone())).collect();
        let sizes: Vec<Option<usize>> =
            m.states.iter().map(|s| s.size.map(|p| m.size_of(&self.params.scalars, p))).collect();
        expand_states(&names, &sizes, &offsets, n)
    }
}

impl System for Loaded {
    fn name(&self) -> &str {
        &self.model.model.name
    }
    fn n_states(&self) -> usize {
        self.model.n_states(&self.params)
    }
    fn state_names(&self) -> Vec<String> {
        self.state_layout().0
    }
    fn state_units(&self) -> Vec<String> {
        self.state_layout().1
    }
    fn input_names(&self) -> Vec<String> {
        self.model.model.inputs.iter().map(|i| i.name.clone()).collect()
    }
    fn input_units(&self) -> Vec<String> {
        self.model.model.inputs.iter().map(|i| i.unit.clone()).collect()
    }
    fn input_defaults(&self) -> Vec<f64> {
        self.model.model.inputs.iter().map(|i| i.default).collect()
    }
    fn output_names(&self) -> Vec<String> {
        self.model.model.outputs.iter().map(|o| o.name.clone()).collect()
    }
    fn output_units(&self) -> Vec<String> {
        self.model.model.outputs.iter().map(|o| o.unit.clone()).collect()
    }
    fn output_docs(&self) -> Vec<String> {
        self.model.model.outputs.iter().map(|o| o.doc.clone()).collect()
    }
    fn params(&self) -> Vec<ParamDesc> {
        let ps = &self.model.model.params;
        ps.iter()
            .map(|p| ParamDesc {
                name: p.name.clone(),
                unit: p.unit.clone(),
                default: p.default,
                size: p.size.and_then(|s| ps.get(s as usize)).map(|s| s.name.clone()),
                is_size: p.is_size,
            })
            .chain(self.model.model.discretes.iter().filter(|d| !d.hidden).map(|d| ParamDesc {
                name: d.name.clone(),
                unit: d.unit.clone(),
                default: d.init,
                size: None,
                is_size: false,
            }))
            .collect()
    }
    fn set_param(&mut self, name: &str, index: Option<usize>, value: f64) -> Result<(), SystemError> {
        self.model.set_param(&mut self.params, name, index, value).map_err(SystemError::Model)
    }
    fn validate(&self) -> Result<(), SystemError> {
        self.model.validate(&self.params).map_err(SystemError::Model)
    }
    fn initial_state(&self, x: &mut [f64]) {
        match &self.jit {
            Some(j) => j.initial_state(&self.params, x),
            None => self.model.initial_state(&self.params, x),
        }
    }
    fn rhs(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        match &self.jit {
            Some(j) => j.rhs(t, x, u, &self.params, dx),
            None => self.model.rhs(t, x, u, &self.params, dx),
        }
    }
    fn jacobian_pattern(&self) -> (Vec<usize>, Vec<usize>) {
        self.model.jacobian_pattern(&self.params)
    }
    fn jacobian(&self, t: f64, x: &[f64], u: &[f64], values: &mut [f64]) {
        match &self.jit {
            Some(j) => j.jacobian(t, x, u, &self.params, values),
            None => self.model.jacobian(t, x, u, &self.params, values),
        }
    }
    fn outputs(&self, t: f64, x: &[f64], u: &[f64], y: &mut [f64]) {
        match &self.jit {
            Some(j) => j.outputs(t, x, u, &self.params, y),
            None => self.model.outputs(t, x, u, &self.params, y),
        }
    }
    fn output_bases(&self) -> Vec<Option<f64>> {
        self.model.output_bases(&self.params)
    }
    fn array_output_names(&self) -> Vec<String> {
        self.model.model.array_outputs.iter().map(|o| o.name.clone()).collect()
    }
    fn array_output_units(&self) -> Vec<String> {
        self.model.model.array_outputs.iter().map(|o| o.unit.clone()).collect()
    }
    fn array_output_sizes(&self) -> Vec<usize> {
        (0..self.model.model.array_outputs.len())
            .map(|k| self.model.array_output_len(k, &self.params))
            .collect()
    }
    fn array_output(&self, k: usize, t: f64, x: &[f64], u: &[f64], y: &mut [f64]) {
        match &self.jit {
            Some(j) => j.array_output(k, t, x, u, &self.params, y),
            None => self.model.array_output(k, t, x, u, &self.params, y),
        }
    }
    fn init_events(&mut self, t: f64, x: &[f64], u: &[f64]) {
        match &self.jit {
            Some(j) => j.init_events(t, x, u, &mut self.params),
            None => self.model.init_events(t, x, u, &mut self.params),
        }
    }
    fn get_param(&self, name: &str, index: Option<usize>) -> Option<f64> {
        self.model.get_param(&self.params, name, index)
    }
    fn n_events(&self) -> usize {
        self.model.n_events()
    }
    fn event_values(&self, t: f64, x: &[f64], u: &[f64], g: &mut [f64]) {
        match &self.jit {
            Some(j) => j.event_values(t, x, u, &self.params, g),
            None => self.model.event_values(t, x, u, &self.params, g),
        }
    }
    fn apply_event(&mut self, k: usize, t: f64, x: &[f64], u: &[f64]) -> String {
        match &self.jit {
            Some(j) => j.apply_event(k, t, x, u, &mut self.params),
            None => self.model.apply_event(k, t, x, u, &mut self.params),
        }
        self.model.events().get(k).map(|e| e.to_string()).unwrap_or_default()
    }
}
