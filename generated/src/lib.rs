//! Models compiled from `models/` at build time.
//!
//! `build.rs` runs the compiler (`codegen`) over every `models/*.model` file and writes one module
//! per model into `OUT_DIR`; this file includes them. Each module has a `Params` struct with the
//! model file's defaults, the state layout, `rhs`, `jacobian` with `jacobian_pattern`, `outputs` and
//! `initial_state`. Editing a model file and running `cargo build` is all it takes to change them.
//!
//! Invariant: nothing in this crate is written by hand except the metadata types in [`meta`] and the
//! [`System`] adapter; the equations come only from model files.

pub mod meta {
    //! Descriptions of a generated model's parameters, inputs, states and outputs.

    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct ParamMeta {
        pub name: &'static str,
        pub unit: &'static str,
        pub doc: &'static str,
        pub default: f64,
        /// The size parameter of an array parameter.
        pub size: Option<&'static str>,
    }

    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct InputMeta {
        pub name: &'static str,
        pub unit: &'static str,
        pub doc: &'static str,
        pub default: f64,
    }

    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct StateMeta {
        pub name: &'static str,
        pub unit: &'static str,
        pub doc: &'static str,
        /// The size parameter of an array state.
        pub size: Option<&'static str>,
    }

    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct OutputMeta {
        pub name: &'static str,
        pub unit: &'static str,
        pub doc: &'static str,
    }
}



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
    fn initial_state(&self, x: &mut [f64]);
}

include!(concat!(env!("OUT_DIR"), "/models.rs"));
