//! The module's constants that describe the model: its name and file, and the `meta` tables of its
//! parameters, inputs, states, outputs, discrete variables and events.

use proc_macro2::TokenStream;
use quote::quote;

use crate::expr::float_literal_tokens;
use crate::ir::FlatModel;

/// `NAME`, `SOURCE` and the tables `PARAMS` to `EVENTS`.
pub(super) fn constants(model: &FlatModel) -> TokenStream {
    let name = &model.name;
    let file = &model.origin.file;
    let meta_params = param_metas(model);
    let meta_inputs: Vec<TokenStream> = model
        .inputs
        .iter()
        .map(|p| {
            let (name, unit, doc) = (&p.name, &p.unit, &p.doc);
            let default = float_literal_tokens(p.default);
            quote!(crate::meta::InputMeta { name: #name, unit: #unit, doc: #doc, default: #default },)
        })
        .collect();
    let input_defaults: Vec<TokenStream> =
        model.inputs.iter().map(|i| float_literal_tokens(i.default)).collect();
    let n_inputs = model.inputs.len();
    let meta_states = state_metas(model);
    let meta_outputs: Vec<TokenStream> = model
        .outputs
        .iter()
        .map(|o| {
            let (name, unit, doc) = (&o.name, &o.unit, &o.doc);
            quote!(crate::meta::OutputMeta { name: #name, unit: #unit, doc: #doc },)
        })
        .collect();
    let n_outputs = model.outputs.len();
    let meta_array_outputs: Vec<TokenStream> = model
        .array_outputs
        .iter()
        .map(|o| {
            let (name, unit, doc) = (&o.name, &o.unit, &o.doc);
            let size = &model.params[o.size as usize].name;
            quote!(crate::meta::ArrayOutputMeta { name: #name, unit: #unit, doc: #doc, size: #size },)
        })
        .collect();
    let n_array_outputs = model.array_outputs.len();
    let meta_discretes: Vec<TokenStream> = model
        .discretes
        .iter()
        .map(|d| {
            let (name, unit, doc, hidden) = (&d.name, &d.unit, &d.doc, d.hidden);
            let init = float_literal_tokens(d.init);
            quote!(crate::meta::DiscreteMeta { name: #name, unit: #unit, doc: #doc, init: #init, hidden: #hidden },)
        })
        .collect();
    let n_discretes = model.discretes.len();
    let event_descriptions: Vec<&str> = model.events.iter().map(|e| e.description.as_str()).collect();
    let n_events = model.events.len();
    quote! {
        /// The model's name.
        pub const NAME: &str = #name;
        /// The model file this module was generated from.
        pub const SOURCE: &str = #file;
        /// Parameters, in declaration order.
        pub const PARAMS: &[crate::meta::ParamMeta] = &[#(#meta_params)*];
        /// Inputs, in the order of the `u` slice.
        pub const INPUTS: &[crate::meta::InputMeta] = &[#(#meta_inputs)*];
        /// The inputs' default values.
        pub const INPUT_DEFAULTS: [f64; #n_inputs] = [#(#input_defaults),*];
        /// States, in layout order (arrays are contiguous).
        pub const STATES: &[crate::meta::StateMeta] = &[#(#meta_states)*];
        /// Outputs, in the order of the `y` slice.
        pub const OUTPUTS: &[crate::meta::OutputMeta] = &[#(#meta_outputs)*];
        /// Number of outputs.
        pub const N_OUTPUTS: usize = #n_outputs;
        /// Indexed outputs (`output NAME[i]` in a loop), in declaration order; each has as many
        /// elements as its size parameter.
        pub const ARRAY_OUTPUTS: &[crate::meta::ArrayOutputMeta] = &[#(#meta_array_outputs)*];
        /// Number of indexed outputs.
        pub const N_ARRAY_OUTPUTS: usize = #n_array_outputs;
        /// Discrete variables (fields of [`Params`]), in declaration order.
        pub const DISCRETES: &[crate::meta::DiscreteMeta] = &[#(#meta_discretes)*];
        /// Number of discrete variables.
        pub const N_DISCRETES: usize = #n_discretes;
        /// Number of events (the length of `g` in [`event_values`]).
        pub const N_EVENTS: usize = #n_events;
        /// What each event is, in event order.
        pub const EVENTS: &[&str] = &[#(#event_descriptions),*];
    }
}

/// The entries of `PARAMS`: an array parameter names its size parameter.
fn param_metas(model: &FlatModel) -> Vec<TokenStream> {
    model
        .params
        .iter()
        .map(|p| {
            let (name, unit, doc) = (&p.name, &p.unit, &p.doc);
            let default = float_literal_tokens(p.default);
            let size = match p.size {
                Some(s) => {
                    let n = &model.params[s as usize].name;
                    quote!(Some(#n))
                }
                None => quote!(None),
            };
            quote!(crate::meta::ParamMeta { name: #name, unit: #unit, doc: #doc, default: #default, size: #size },)
        })
        .collect()
}

/// The entries of `STATES`: an array state names its size parameter.
fn state_metas(model: &FlatModel) -> Vec<TokenStream> {
    model
        .states
        .iter()
        .map(|s| {
            let (name, unit, doc) = (&s.name, &s.unit, &s.doc);
            let size = match s.size {
                Some(p) => {
                    let n = &model.params[p as usize].name;
                    quote!(Some(#n))
                }
                None => quote!(None),
            };
            quote!(crate::meta::StateMeta { name: #name, unit: #unit, doc: #doc, size: #size },)
        })
        .collect()
}
