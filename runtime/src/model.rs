//! The object-safe face of a generated model module.

use crate::meta;

/// A compiled model that owns its parameters: the object-safe face of every generated module.
pub trait Model: Send + Sync + std::fmt::Debug {
    fn name(&self) -> &'static str;
    fn source(&self) -> &'static str;
    fn params(&self) -> &'static [meta::ParamMeta];
    fn inputs(&self) -> &'static [meta::InputMeta];
    fn states(&self) -> &'static [meta::StateMeta];
    fn outputs(&self) -> &'static [meta::OutputMeta];
    /// Sets a parameter; `index` is 1-based for array elements, `None` sets a whole array.
    fn set(&mut self, name: &str, index: Option<usize>, value: f64) -> Result<(), String>;
    fn get(&self, name: &str, index: Option<usize>) -> Option<f64>;
    fn validate(&self) -> Result<(), String>;
    fn n_states(&self) -> usize;
    fn layout(&self) -> (Vec<usize>, usize);
    fn rhs(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]);
    fn jacobian(&self, t: f64, x: &[f64], u: &[f64], values: &mut [f64]);
    fn jacobian_pattern(&self) -> (Vec<usize>, Vec<usize>);
    fn eval_outputs(&self, t: f64, x: &[f64], u: &[f64], y: &mut [f64]);
    /// The per-unit base of each output at the current parameters (NaN for an output without one).
    fn output_bases(&self, y: &mut [f64]);
    fn initial_state(&self, x: &mut [f64]);

    // Indexed outputs.

    /// The indexed outputs (`output NAME[i]` inside a loop), in declaration order.
    fn array_outputs(&self) -> &'static [meta::ArrayOutputMeta];
    /// The number of elements of indexed output `k` at the current parameters (the value of its
    /// size parameter). Panics if `k >= array_outputs().len()`.
    fn array_output_len(&self, k: usize) -> usize;
    /// Writes every element of indexed output `k` into `y[..array_output_len(k)]` (element `i`,
    /// 0-based, at `y[i]`); no allocation. Panics if `k` is out of range or `y` is too short.
    fn eval_array_output(&self, k: usize, t: f64, x: &[f64], u: &[f64], y: &mut [f64]);

    // Discrete logic. The discrete variables live in the model object beside the parameters;
    // `set` and `get` accept their names too.

    /// The discrete variables, in the order of [`Model::discrete_values`].
    fn discretes(&self) -> &'static [meta::DiscreteMeta];
    /// The current values of the discrete variables (`d.len() == discretes().len()`).
    fn discrete_values(&self, d: &mut [f64]);
    /// Number of events.
    fn n_events(&self) -> usize;
    /// What each event is, for logs: "when w_ref - w_o > dw_crit (models/x.model:41)".
    fn events(&self) -> &'static [&'static str];
    /// The event functions (`g.len() == n_events()`): event `k` fires when `g[k]` crosses from
    /// below zero to zero or above.
    fn event_values(&self, t: f64, x: &[f64], u: &[f64], g: &mut [f64]);
    /// Applies event `k` at the event point: updates the discrete variables. Panics if
    /// `k >= n_events()`.
    fn apply_event(&mut self, k: usize, t: f64, x: &[f64], u: &[f64]);
    /// Sets every discrete variable to its initial value.
    fn reset_discretes(&mut self);
    /// Starts a run at `(t, x, u)`: resets the discrete variables, then starts the timer of every
    /// `held(COND, DURATION)` whose condition already holds. Call it once, after `initial_state`.
    fn init_events(&mut self, t: f64, x: &[f64], u: &[f64]);
}
