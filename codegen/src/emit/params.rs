//! The `Params` struct: the model's parameters with the file's defaults, and its discrete variables
//! at their initial values, with `set`, `get` and `validate` by name.

use proc_macro2::TokenStream;
use quote::quote;

use super::{doc_attr, rust_ident};
use crate::expr::float_literal_tokens;
use crate::ir::FlatModel;
use crate::sparsity::Structure;

/// `Params`, its `Default` and its methods.
pub(super) fn params(model: &FlatModel, st: &Structure) -> TokenStream {
    let (param_fields, discrete_fields) = fields(model);
    let (param_defaults, discrete_defaults) = defaults(model);
    let (set_arms, discrete_set_arms) = set_arms(model);
    let (get_arms, discrete_get_arms) = get_arms(model);
    let validate = validate(model, st);
    quote! {
        /// The model's parameters, with the defaults of the model file, and its discrete
        /// variables, at their initial values.
        #[derive(Clone, Debug, PartialEq)]
        pub struct Params { #(#param_fields)* #(#discrete_fields)* }

        impl Default for Params {
            fn default() -> Self { Params { #(#param_defaults)* #(#discrete_defaults)* } }
        }

        impl Params {
            /// Sets a parameter or a discrete variable by name; `index` is 1-based for array
            /// elements, `None` sets a whole array.
            pub fn set(&mut self, name: &str, index: Option<usize>, value: f64) -> Result<(), String> {
                match name {
                    #(#set_arms)*
                    #(#discrete_set_arms)*
                    _ => Err(format!("`{}` has no parameter `{}`", NAME, name)),
                }
            }
            /// Reads a parameter or a discrete variable by name; `index` is 1-based for array
            /// elements.
            pub fn get(&self, name: &str, index: Option<usize>) -> Option<f64> {
                match name { #(#get_arms)* #(#discrete_get_arms)* _ => None }
            }
            /// Checks sizes (every size an integer large enough for the boundary rows) and the
            /// declared ranges of the parameters.
            pub fn validate(&self) -> Result<(), String> {
                #(#validate)*
                Ok(())
            }
        }
    }
}

/// The fields of the parameters (an array is a `Vec`), then of the discrete variables.
fn fields(model: &FlatModel) -> (Vec<TokenStream>, Vec<TokenStream>) {
    let param_fields = model
        .params
        .iter()
        .map(|p| {
            let f = rust_ident(&p.name);
            let doc = doc_attr(&format!("{} [{}] ({})", p.doc, p.unit, p.origin));
            if p.size.is_some() {
                quote!(#doc pub #f: Vec<f64>,)
            } else {
                quote!(#doc pub #f: f64,)
            }
        })
        .collect();
    let discrete_fields = model
        .discretes
        .iter()
        .map(|d| {
            let f = rust_ident(&d.name);
            let doc = doc_attr(&format!("Discrete variable: {} [{}] ({})", d.doc, d.unit, d.origin));
            quote!(#doc pub #f: f64,)
        })
        .collect();
    (param_fields, discrete_fields)
}

/// The field initialisers of `Default`: an array parameter has as many elements as its size's
/// default.
fn defaults(model: &FlatModel) -> (Vec<TokenStream>, Vec<TokenStream>) {
    let param_defaults = model
        .params
        .iter()
        .map(|p| {
            let f = rust_ident(&p.name);
            let v = float_literal_tokens(p.default);
            match p.size {
                Some(s) => {
                    let n = float_literal_tokens(model.params[s as usize].default);
                    quote!(#f: vec![#v; #n as usize],)
                }
                None => quote!(#f: #v,),
            }
        })
        .collect();
    let discrete_defaults = model
        .discretes
        .iter()
        .map(|d| {
            let f = rust_ident(&d.name);
            let v = float_literal_tokens(d.init);
            quote!(#f: #v,)
        })
        .collect();
    (param_defaults, discrete_defaults)
}

/// The arms of `set`: setting a size checks it and resizes the arrays it sizes.
fn set_arms(model: &FlatModel) -> (Vec<TokenStream>, Vec<TokenStream>) {
    let set_arms = model
        .params
        .iter()
        .map(|p| {
            let f = rust_ident(&p.name);
            let name = &p.name;
            if !p.derived.is_empty() {
                let derived = &p.derived;
                return quote! {
                    #name => Err(::afc_runtime::structural_error(NAME, #name, value, &[#(#derived),*])),
                };
            }
            match p.size {
                Some(_) => quote! {
                    #name => match index {
                        None => { for v in self.#f.iter_mut() { *v = value; } Ok(()) }
                        Some(k) if k >= 1 && k <= self.#f.len() => { self.#f[k - 1] = value; Ok(()) }
                        Some(k) => Err(format!("index {} of `{}` is outside 1..{}", k, #name, self.#f.len())),
                    },
                },
                None => {
                    let resize: Vec<TokenStream> = model
                        .params
                        .iter()
                        .filter(|q| q.size.map(|s| model.params[s as usize].name == p.name).unwrap_or(false))
                        .map(|q| {
                            let g = rust_ident(&q.name);
                            let d = float_literal_tokens(q.default);
                            quote!(self.#g.resize(value as usize, #d);)
                        })
                        .collect();
                    let check = if p.is_size {
                        quote! {
                            ::afc_runtime::check_size(#name, value)?;
                        }
                    } else {
                        quote!()
                    };
                    quote! {
                        #name => {
                            if index.is_some() { return Err(format!("`{}` is not an array", #name)); }
                            #check
                            self.#f = value;
                            #(#resize)*
                            Ok(())
                        }
                    }
                }
            }
        })
        .collect();
    let discrete_set_arms = model
        .discretes
        .iter()
        .map(|d| {
            let f = rust_ident(&d.name);
            let name = &d.name;
            quote! {
                #name => {
                    if index.is_some() { return Err(format!("`{}` is not an array", #name)); }
                    self.#f = value;
                    Ok(())
                }
            }
        })
        .collect();
    (set_arms, discrete_set_arms)
}

/// The arms of `get`.
fn get_arms(model: &FlatModel) -> (Vec<TokenStream>, Vec<TokenStream>) {
    let get_arms = model
        .params
        .iter()
        .map(|p| {
            let f = rust_ident(&p.name);
            let name = &p.name;
            match p.size {
                Some(_) => quote!(#name => index.and_then(|k| k.checked_sub(1)).and_then(|k| self.#f.get(k).copied()),),
                None => quote!(#name => if index.is_none() { Some(self.#f) } else { None },),
            }
        })
        .collect();
    let discrete_get_arms = model
        .discretes
        .iter()
        .map(|d| {
            let f = rust_ident(&d.name);
            let name = &d.name;
            quote!(#name => if index.is_none() { Some(self.#f) } else { None },)
        })
        .collect();
    (get_arms, discrete_get_arms)
}

/// The checks of `validate`: every size is an integer of at least the rows the stencils peel, and
/// every array it sizes has that many elements.
fn validate(model: &FlatModel, st: &Structure) -> Vec<TokenStream> {
    let mut checks = sizes(model, st);
    checks.extend(ranges(model));
    checks
}

/// The declared ranges (`in (0, 1]`), element by element for arrays, after the sizes.
fn ranges(model: &FlatModel) -> Vec<TokenStream> {
    model
        .params
        .iter()
        .filter_map(|p| {
            let r = p.range?;
            let (f, name, origin) = (rust_ident(&p.name), &p.name, p.origin.to_string());
            let (lo, hi) = (float_literal_tokens(r.lo), float_literal_tokens(r.hi));
            let (lc, hc) = (r.lo_closed, r.hi_closed);
            let range =
                quote!(::afc_runtime::ParamRange { lo: #lo, lo_closed: #lc, hi: #hi, hi_closed: #hc });
            Some(if p.size.is_some() {
                quote! { for v in &self.#f { ::afc_runtime::check_range(#name, *v, #range, #origin)?; } }
            } else {
                quote! { ::afc_runtime::check_range(#name, self.#f, #range, #origin)?; }
            })
        })
        .collect()
}

/// Every size is an integer large enough for the boundary rows, and every array has its size.
fn sizes(model: &FlatModel, st: &Structure) -> Vec<TokenStream> {
    model
        .params
        .iter()
        .enumerate()
        .filter(|(_, p)| p.is_size)
        .map(|(i, p)| {
            let f = rust_ident(&p.name);
            let name = &p.name;
            let min = st.min_size.get(&(i as u32)).copied().unwrap_or(1);
            let minf = float_literal_tokens(min as f64);
            let arrays: Vec<TokenStream> = model
                .params
                .iter()
                .filter(|q| q.size == Some(i as u32))
                .map(|q| {
                    let g = rust_ident(&q.name);
                    let qn = &q.name;
                    quote! {
                        if self.#g.len() != self.#f as usize {
                            return Err(format!("`{}` has {} elements but `{}` is {}", #qn, self.#g.len(), #name, self.#f));
                        }
                    }
                })
                .collect();
            quote! {
                if !(self.#f >= #minf && self.#f.fract() == 0.0) {
                    return Err(format!("`{}` must be an integer of at least {}, not {}", #name, #min, self.#f));
                }
                #(#arrays)*
            }
        })
        .collect()
}
