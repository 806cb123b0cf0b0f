//! The [`System`] trait: what the integrators and the analyses ask of a model.

use super::SystemError;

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
    /// What each output is, as the model file's doc string says (`"electromagnetic torque"`),
    /// for legends and reports; empty strings where a system has none.
    fn output_docs(&self) -> Vec<String> {
        vec![String::new(); self.output_names().len()]
    }
    /// Sets a parameter; `index` is 1-based for array elements, `None` sets a whole array.
    fn set_param(&mut self, name: &str, index: Option<usize>, value: f64) -> Result<(), SystemError>;
    /// Checks that the parameters are consistent (sizes and array lengths).
    fn validate(&self) -> Result<(), SystemError>;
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

    /// The per-unit base of each output at the current parameters (`base EXPR` in the model
    /// file), `None` for an output without one. The default describes a system without bases.
    fn output_bases(&self) -> Vec<Option<f64>> {
        vec![None; self.output_names().len()]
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
