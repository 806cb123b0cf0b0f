//! The adapter of a model compiled in at build time (`generated`, installed by the binary).

use super::interface::{ParamDesc, System};
use super::registry::compiled_by_name;
use super::states::expand_states;
use super::SystemError;

/// A model compiled in at build time by the `generated` crate.
pub struct Compiled(pub Box<dyn afc_runtime::Model>);

impl Compiled {
    /// The compiled model named `name`, with its default parameters; `None` when no model of that
    /// name was installed ([`install_compiled`](super::install_compiled)).
    pub fn by_name(name: &str) -> Option<Compiled> {
        compiled_by_name(name).map(Compiled)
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
    fn output_docs(&self) -> Vec<String> {
        self.0.outputs().iter().map(|o| o.doc.to_string()).collect()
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
    fn set_param(&mut self, name: &str, index: Option<usize>, value: f64) -> Result<(), SystemError> {
        self.0.set(name, index, value).map_err(SystemError::Model)
    }
    fn validate(&self) -> Result<(), SystemError> {
        self.0.validate().map_err(SystemError::Model)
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
    fn output_bases(&self) -> Vec<Option<f64>> {
        let mut y = vec![f64::NAN; self.0.outputs().len()];
        self.0.output_bases(&mut y);
        y.into_iter().map(|b| Some(b).filter(|b| !b.is_nan())).collect()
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
