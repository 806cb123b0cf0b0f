//! The module's `Model` struct and its implementation of the object-safe `crate::Model` trait,
//! which forwards to the module's functions.

use proc_macro2::TokenStream;
use quote::quote;

/// `Model` and `impl crate::Model for Model`: the same for every model.
pub(super) fn model_impl() -> TokenStream {
    quote! {
        /// The model with its parameters, behind the object-safe [`crate::Model`] trait.
        #[derive(Clone, Debug, Default)]
        pub struct Model { pub p: Params }

        impl crate::Model for Model {
            fn name(&self) -> &'static str { NAME }
            fn source(&self) -> &'static str { SOURCE }
            fn params(&self) -> &'static [crate::meta::ParamMeta] { PARAMS }
            fn inputs(&self) -> &'static [crate::meta::InputMeta] { INPUTS }
            fn states(&self) -> &'static [crate::meta::StateMeta] { STATES }
            fn outputs(&self) -> &'static [crate::meta::OutputMeta] { OUTPUTS }
            fn set(&mut self, name: &str, index: Option<usize>, value: f64) -> Result<(), String> { self.p.set(name, index, value) }
            fn get(&self, name: &str, index: Option<usize>) -> Option<f64> { self.p.get(name, index) }
            fn validate(&self) -> Result<(), String> { self.p.validate() }
            fn n_states(&self) -> usize { n_states(&self.p) }
            fn layout(&self) -> (Vec<usize>, usize) { layout(&self.p) }
            fn rhs(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) { rhs(t, x, u, &self.p, dx) }
            fn jacobian(&self, t: f64, x: &[f64], u: &[f64], values: &mut [f64]) { jacobian(t, x, u, &self.p, values) }
            fn jacobian_pattern(&self) -> (Vec<usize>, Vec<usize>) { jacobian_pattern(&self.p) }
            fn eval_outputs(&self, t: f64, x: &[f64], u: &[f64], y: &mut [f64]) { outputs(t, x, u, &self.p, y) }
            fn output_bases(&self, y: &mut [f64]) { output_bases(&self.p, y) }
            fn array_outputs(&self) -> &'static [crate::meta::ArrayOutputMeta] { ARRAY_OUTPUTS }
            fn array_output_len(&self, k: usize) -> usize { array_output_len(k, &self.p) }
            fn eval_array_output(&self, k: usize, t: f64, x: &[f64], u: &[f64], y: &mut [f64]) { array_output(k, t, x, u, &self.p, y) }
            fn initial_state(&self, x: &mut [f64]) { initial_state(&self.p, x) }
            fn discretes(&self) -> &'static [crate::meta::DiscreteMeta] { DISCRETES }
            fn discrete_values(&self, d: &mut [f64]) { discrete_values(&self.p, d) }
            fn n_events(&self) -> usize { N_EVENTS }
            fn events(&self) -> &'static [&'static str] { EVENTS }
            fn event_values(&self, t: f64, x: &[f64], u: &[f64], g: &mut [f64]) { event_values(t, x, u, &self.p, g) }
            fn apply_event(&mut self, k: usize, t: f64, x: &[f64], u: &[f64]) { apply_event(k, t, x, u, &mut self.p) }
            fn reset_discretes(&mut self) { reset_discretes(&mut self.p) }
            fn init_events(&mut self, t: f64, x: &[f64], u: &[f64]) { init_events(t, x, u, &mut self.p) }
        }
    }
}
