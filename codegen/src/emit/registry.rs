//! The registry that follows the modules of a set of models: `NAMES` and `by_name`.

use proc_macro2::Ident;
use quote::quote;

use super::rust_ident;

/// The registry of a set of generated modules: `by_name` and `names`.
pub fn registry(names: &[String]) -> String {
    let idents: Vec<Ident> = names.iter().map(|n| rust_ident(n)).collect();
    let tokens = quote! {
        /// The names of every compiled model, in file order.
        pub const NAMES: &[&str] = &[#(#names),*];

        /// A compiled model with its default parameters, by model name.
        pub fn by_name(name: &str) -> Option<Box<dyn Model>> {
            match name {
                #(#names => Some(Box::new(#idents::Model::default())),)*
                _ => None,
            }
        }
    };
    match syn::parse2::<syn::File>(tokens) {
        Ok(f) => prettyplease::unparse(&f),
        Err(e) => format!("compile_error!(\"internal: registry does not parse: {e}\");"),
    }
}
