//! The state layout: the locals every generated function starts with (sizes, offsets, slices of the
//! arrays), and `n_states` and `layout`.

use proc_macro2::TokenStream;
use quote::quote;

use super::context::Ctx;
use super::{rust_ident, slice_ident};

/// The statements that open a generated function.
pub(super) struct Reads {
    /// The sizes as `usize` locals, the array states' offsets and `n_states`.
    pub(super) prelude: TokenStream,
    /// The prelude, then slices of the array parameters and of the array states.
    pub(super) reads: TokenStream,
    /// The prelude, then slices of the array parameters (for functions without a state).
    pub(super) param_reads: TokenStream,
}

impl Reads {
    pub(super) fn new(ctx: &Ctx) -> Self {
        let model = ctx.model;
        let (size_locals, offset_locals) = (&ctx.size_locals, &ctx.offset_locals);
        let n_scalar = model.n_scalar_states();
        let size_decls: Vec<TokenStream> = size_locals
            .iter()
            .map(|(p, local)| {
                let f = rust_ident(&model.params[*p as usize].name);
                quote!(let #local = p.#f as usize;)
            })
            .collect();
        let mut offset_decls = Vec::new();
        {
            let mut acc = {
                let lit = proc_macro2::Literal::usize_unsuffixed(n_scalar);
                quote!(#lit)
            };
            for (i, s) in model.array_states() {
                let local = &offset_locals[&i];
                offset_decls.push(quote!(let #local = #acc;));
                let n = &size_locals[&s.size.unwrap_or(0)];
                acc = quote!(#local + #n);
            }
            offset_decls.push(quote!(let n_states = #acc;));
        }
        let prelude = quote! { #(#size_decls)* #(#offset_decls)* let _ = n_states; };
        // Slices of known length let the optimiser drop bounds checks inside the loops.
        let param_slices: Vec<TokenStream> = model
            .params
            .iter()
            .filter(|p| p.size.is_some())
            .map(|p| {
                let f = rust_ident(&p.name);
                let pa = slice_ident("pa", &p.name);
                let n = &size_locals[&p.size.unwrap_or(0)];
                quote!(let #pa: &[f64] = &p.#f[..#n];)
            })
            .collect();
        let state_slices: Vec<TokenStream> = model
            .array_states()
            .map(|(i, s)| {
                let xs = slice_ident("xs", &s.name);
                let off = &offset_locals[&i];
                let n = &size_locals[&s.size.unwrap_or(0)];
                quote!(let #xs: &[f64] = &x[#off..#off + #n];)
            })
            .collect();
        let reads = quote! { #prelude #(#param_slices)* #(#state_slices)* };
        let param_reads = quote! { #prelude #(#param_slices)* };
        Reads { prelude, reads, param_reads }
    }
}

/// `n_states` and `layout`.
pub(super) fn layout_functions(reads: &Reads) -> TokenStream {
    let prelude = &reads.prelude;
    quote! {
        /// Number of states at these parameters.
        pub fn n_states(p: &Params) -> usize {
            #prelude
            n_states
        }

        /// Offset of every state in the layout, and the state count.
        pub fn layout(p: &Params) -> (Vec<usize>, usize) {
            #prelude
            let mut offsets = Vec::with_capacity(STATES.len());
            let mut off = 0usize;
            for s in STATES {
                offsets.push(off);
                off += match s.size { None => 1, Some(n) => p.get(n, None).unwrap_or(0.0) as usize };
            }
            (offsets, off)
        }
    }
}
