//! The simulator's view of a model: states, inputs, outputs and the right-hand side, whether the
//! model was compiled in (`generated`) or loaded at run time (`codegen`'s interpreter).
//!
//! Discrete logic (events on conditions, latched trips, timers) is part of this interface: an
//! event `k` fires when its event function `g_k` crosses from negative to zero or above, and
//! applying it changes the model's discrete variables, which live inside the `System` object.
//!
//! Two adapters implement [`System`]: [`Compiled`] wraps a model that `generated` compiled in at
//! build time, and [`Loaded`] wraps a model file loaded at run time through the interpreter.
//! [`open`] picks one of them from a system name or a model file path.

use std::path::{Path, PathBuf};

use codegen::interp::{Interpreted, ParamValues};

/// A description of one parameter, for validation messages and listings.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamDesc {
    pub name: String,
    pub unit: String,
    pub default: f64,
    /// The size parameter of an array parameter.
    pub size: Option<String>,
    /// True when some array is sized by this parameter; such parameters are set before the others.
    pub is_size: bool,
}

/// A model ready to simulate, with its parameter values.
pub trait System {
    fn name(&self) -> &str;
    /// Number of states at the current parameters.
    fn n_states(&self) -> usize;
    /// One name per state, arrays expanded as `x[1]`, `x[2]`, ...
    fn state_names(&self) -> Vec<String>;
    fn input_names(&self) -> Vec<String>;
    fn input_units(&self) -> Vec<String>;
    fn input_defaults(&self) -> Vec<f64>;
    fn output_names(&self) -> Vec<String>;
    fn output_units(&self) -> Vec<String>;
    /// Sets a parameter; `index` is 1-based for array elements, `None` sets a whole array.
    fn set_param(&mut self, name: &str, index: Option<usize>, value: f64) -> Result<(), String>;
    /// Checks that the parameters are consistent (sizes and array lengths).
    fn validate(&self) -> Result<(), String>;
    fn initial_state(&self, x: &mut [f64]);
    fn rhs(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]);
    /// The Jacobian's CSR pattern: row pointers and sorted column indices.
    fn jacobian_pattern(&self) -> (Vec<usize>, Vec<usize>);
    fn jacobian(&self, t: f64, x: &[f64], u: &[f64], values: &mut [f64]);
    fn outputs(&self, t: f64, x: &[f64], u: &[f64], y: &mut [f64]);

    /// The parameters, in declaration order. The default is empty, which only means that parameter
    /// names are checked by [`System::set_param`] alone.
    fn params(&self) -> Vec<ParamDesc> {
        Vec::new()
    }
    /// One unit per state, in the order of [`System::state_names`]. The default leaves them empty.
    fn state_units(&self) -> Vec<String> {
        vec![String::new(); self.n_states()]
    }

    /// Starts a run at `(t, x, u)`, after [`System::initial_state`]: resets the discrete variables
    /// and starts any timer whose condition already holds. The integrators call it once per run,
    /// before the first event values are taken.
    fn init_events(&mut self, _t: f64, _x: &[f64], _u: &[f64]) {}
    /// The current value of a parameter or discrete variable; `index` is 1-based for array elements.
    fn get_param(&self, _name: &str, _index: Option<usize>) -> Option<f64> {
        None
    }

    /// The indexed outputs (`output NAME[i]` inside a model loop), one array of values each. The
    /// defaults describe a system without any.
    fn array_output_names(&self) -> Vec<String> {
        Vec::new()
    }
    /// One unit per indexed output, in the order of [`System::array_output_names`].
    fn array_output_units(&self) -> Vec<String> {
        Vec::new()
    }
    /// The number of elements of each indexed output at the current parameters.
    fn array_output_sizes(&self) -> Vec<usize> {
        Vec::new()
    }
    /// Writes every element of indexed output `k` into `y[..array_output_sizes()[k]]`. Panics if
    /// there is no indexed output `k` or `y` is too short.
    fn array_output(&self, k: usize, _t: f64, _x: &[f64], _u: &[f64], _y: &mut [f64]) {
        panic!("`{}` has no indexed output {k}", self.name())
    }

    /// Number of event functions.
    fn n_events(&self) -> usize {
        0
    }
    /// Event function values; event `k` fires when `g[k]` crosses from below zero to zero or above.
    fn event_values(&self, _t: f64, _x: &[f64], _u: &[f64], _g: &mut [f64]) {}
    /// Applies event `k` at time `t`: updates the discrete variables. Returns a description of what
    /// changed, for the run's event log.
    fn apply_event(&mut self, _k: usize, _t: f64, _x: &[f64], _u: &[f64]) -> String {
        String::new()
    }
}

/// Expands per-state names over array sizes into one name per state slot, placed at the layout's
/// offsets. `sizes[s]` is `None` for a scalar state and the array length otherwise.
fn expand_states(
    names: &[(String, String)],
    sizes: &[Option<usize>],
    offsets: &[usize],
    n: usize,
) -> (Vec<String>, Vec<String>) {
    let mut out_names = vec![String::new(); n];
    let mut out_units = vec![String::new(); n];
    for (s, ((name, unit), size)) in names.iter().zip(sizes).enumerate() {
        let base = offsets.get(s).copied().unwrap_or(0);
        match size {
            None => {
                if base < n {
                    out_names[base] = name.clone();
                    out_units[base] = unit.clone();
                }
            }
            Some(len) => {
                for k in 0..*len {
                    if base + k < n {
                        out_names[base + k] = format!("{name}[{}]", k + 1);
                        out_units[base + k] = unit.clone();
                    }
                }
            }
        }
    }
    (out_names, out_units)
}

/// A model compiled in at build time by the `generated` crate.
pub struct Compiled(pub Box<dyn generated::Model>);

impl Compiled {
    /// The compiled model named `name`, with its default parameters.
    pub fn by_name(name: &str) -> Option<Compiled> {
        generated::by_name(name).map(Compiled)
    }

    fn state_layout(&self) -> (Vec<String>, Vec<String>) {
        let (offsets, n) = self.0.layout();
        let names: Vec<(String, String)> =
            self.0.states().iter().map(|s| (s.name.to_string(), s.unit.to_string())).collect();
        let sizes: Vec<Option<usize>> = self
            .0
            .states()
            .iter()
            .map(|s| s.size.map(|p| self.0.get(p, None).unwrap_or(0.0).max(0.0) as usize))
            .collect();
        expand_states(&names, &sizes, &offsets, n)
    }
}

impl System for Compiled {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn n_states(&self) -> usize {
        self.0.n_states()
    }
    fn state_names(&self) -> Vec<String> {
        self.state_layout().0
    }
    fn state_units(&self) -> Vec<String> {
        self.state_layout().1
    }
    fn input_names(&self) -> Vec<String> {
        self.0.inputs().iter().map(|i| i.name.to_string()).collect()
    }
    fn input_units(&self) -> Vec<String> {
        self.0.inputs().iter().map(|i| i.unit.to_string()).collect()
    }
    fn input_defaults(&self) -> Vec<f64> {
        self.0.inputs().iter().map(|i| i.default).collect()
    }
    fn output_names(&self) -> Vec<String> {
        self.0.outputs().iter().map(|o| o.name.to_string()).collect()
    }
    fn output_units(&self) -> Vec<String> {
        self.0.outputs().iter().map(|o| o.unit.to_string()).collect()
    }
    fn params(&self) -> Vec<ParamDesc> {
        let all = self.0.params();
        all.iter()
            .map(|p| ParamDesc {
                name: p.name.to_string(),
                unit: p.unit.to_string(),
                default: p.default,
                size: p.size.map(str::to_string),
                is_size: all.iter().any(|q| q.size == Some(p.name)),
            })
            .chain(self.0.discretes().iter().filter(|d| !d.hidden).map(|d| ParamDesc {
                // Discrete variables are settable like parameters: their value at the start.
                name: d.name.to_string(),
                unit: d.unit.to_string(),
                default: d.init,
                size: None,
                is_size: false,
            }))
            .collect()
    }
    fn set_param(&mut self, name: &str, index: Option<usize>, value: f64) -> Result<(), String> {
        self.0.set(name, index, value)
    }
    fn validate(&self) -> Result<(), String> {
        self.0.validate()
    }
    fn initial_state(&self, x: &mut [f64]) {
        self.0.initial_state(x)
    }
    fn rhs(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.0.rhs(t, x, u, dx)
    }
    fn jacobian_pattern(&self) -> (Vec<usize>, Vec<usize>) {
        self.0.jacobian_pattern()
    }
    fn jacobian(&self, t: f64, x: &[f64], u: &[f64], values: &mut [f64]) {
        self.0.jacobian(t, x, u, values)
    }
    fn outputs(&self, t: f64, x: &[f64], u: &[f64], y: &mut [f64]) {
        self.0.eval_outputs(t, x, u, y)
    }
    fn array_output_names(&self) -> Vec<String> {
        self.0.array_outputs().iter().map(|o| o.name.to_string()).collect()
    }
    fn array_output_units(&self) -> Vec<String> {
        self.0.array_outputs().iter().map(|o| o.unit.to_string()).collect()
    }
    fn array_output_sizes(&self) -> Vec<usize> {
        (0..self.0.array_outputs().len()).map(|k| self.0.array_output_len(k)).collect()
    }
    fn array_output(&self, k: usize, t: f64, x: &[f64], u: &[f64], y: &mut [f64]) {
        self.0.eval_array_output(k, t, x, u, y)
    }
    fn init_events(&mut self, t: f64, x: &[f64], u: &[f64]) {
        self.0.init_events(t, x, u)
    }
    fn get_param(&self, name: &str, index: Option<usize>) -> Option<f64> {
        self.0.get(name, index)
    }
    fn n_events(&self) -> usize {
        self.0.n_events()
    }
    fn event_values(&self, t: f64, x: &[f64], u: &[f64], g: &mut [f64]) {
        self.0.event_values(t, x, u, g)
    }
    fn apply_event(&mut self, k: usize, t: f64, x: &[f64], u: &[f64]) -> String {
        self.0.apply_event(k, t, x, u);
        self.0.events().get(k).map(|e| e.to_string()).unwrap_or_default()
    }
}

/// A model file loaded at run time and evaluated by `codegen`'s interpreter.
pub struct Loaded {
    model: Interpreted,
    params: ParamValues,
    /// The model file, as given.
    path: PathBuf,
}

impl Loaded {
    /// Loads, checks and lowers the model file at `path`; on failure, the rendered diagnostics.
    pub fn open(path: &Path) -> Result<Loaded, String> {
        let c = codegen::compile_file(path)?;
        let model = Interpreted::new(c.model).map_err(|e| format!("{}: {e}", path.display()))?;
        let params = model.default_params();
        Ok(Loaded { model, params, path: path.to_path_buf() })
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
    fn set_param(&mut self, name: &str, index: Option<usize>, value: f64) -> Result<(), String> {
        self.model.set_param(&mut self.params, name, index, value)
    }
    fn validate(&self) -> Result<(), String> {
        self.model.validate(&self.params)
    }
    fn initial_state(&self, x: &mut [f64]) {
        self.model.initial_state(&self.params, x)
    }
    fn rhs(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.model.rhs(t, x, u, &self.params, dx)
    }
    fn jacobian_pattern(&self) -> (Vec<usize>, Vec<usize>) {
        self.model.jacobian_pattern(&self.params)
    }
    fn jacobian(&self, t: f64, x: &[f64], u: &[f64], values: &mut [f64]) {
        self.model.jacobian(t, x, u, &self.params, values)
    }
    fn outputs(&self, t: f64, x: &[f64], u: &[f64], y: &mut [f64]) {
        self.model.outputs(t, x, u, &self.params, y)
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
        self.model.array_output(k, t, x, u, &self.params, y)
    }
    fn init_events(&mut self, t: f64, x: &[f64], u: &[f64]) {
        self.model.init_events(t, x, u, &mut self.params)
    }
    fn get_param(&self, name: &str, index: Option<usize>) -> Option<f64> {
        self.model.get_param(&self.params, name, index)
    }
    fn n_events(&self) -> usize {
        self.model.n_events()
    }
    fn event_values(&self, t: f64, x: &[f64], u: &[f64], g: &mut [f64]) {
        self.model.event_values(t, x, u, &self.params, g)
    }
    fn apply_event(&mut self, k: usize, t: f64, x: &[f64], u: &[f64]) -> String {
        self.model.apply_event(k, t, x, u, &mut self.params);
        self.model.events().get(k).map(|e| e.to_string()).unwrap_or_default()
    }
}

/// True when `system` names a model file rather than a compiled model.
pub fn is_model_path(system: &str) -> bool {
    system.ends_with(".model") || system.contains('/') || system.contains('\\')
}

/// Opens a system: a model file (a name ending in `.model` or containing `/`, relative paths taken
/// from `base_dir`) is loaded at run time through the interpreter; any other name is looked up among
/// the models compiled in at build time.
pub fn open(system: &str, base_dir: &Path) -> Result<Box<dyn System>, String> {
    if is_model_path(system) {
        let path = Path::new(system);
        let path = if path.is_absolute() { path.to_path_buf() } else { base_dir.join(path) };
        if !path.is_file() {
            return Err(format!("the model file `{}` does not exist", path.display()));
        }
        return Ok(Box::new(Loaded::open(&path)?));
    }
    match Compiled::by_name(system) {
        Some(c) => Ok(Box::new(c)),
        None => Err(format!(
            "there is no compiled model named `{system}`; the compiled models are: {} (or give a path to a .model file)",
            generated::NAMES.join(", ")
        )),
    }
}
