//! `rhs`: the derivatives of the scalar states, then one loop per indexed equation writing the array
//! states' derivatives.

use std::collections::HashSet;

use proc_macro2::TokenStream;
use quote::quote;

use super::context::Ctx;
use super::emitter::Emitter;
use super::layout::Reads;
use super::loops::loop_tokens;
use super::straight_line::preamble;
use super::{doc_attr, slice_ident};
use crate::expr::ExprId;
use crate::sparsity::Structure;

/// The function `rhs`.
pub(super) fn rhs(ctx: &Ctx, st: &Structure, reads: &Reads) -> TokenStream {
    let model = ctx.model;
    let doc = doc_attr(&format!(
        " The right-hand side `dx = f(t, x, u, p)` of `{}` ({}).",
        model.name, model.origin
    ));
    let reads = &reads.reads;
    let body = body(ctx, st);
    quote! {
        #doc
        pub fn rhs(t: f64, x: &[f64], u: &[f64], p: &Params, dx: &mut [f64]) {
            #reads
            #body
        }
    }
}

/// The body of `rhs` after the reads: the shared preamble, the scalar derivatives, the slices of the
/// array derivatives and the loops.
fn body(ctx: &Ctx, st: &Structure) -> TokenStream {
    let model = ctx.model;
    let n_scalar = model.n_scalar_states();
    let roots: Vec<ExprId> = model.equations.iter().map(|e| e.rhs).collect();
    let all: Vec<ExprId> = roots
        .iter()
        .copied()
        .chain(model.loops.iter().flat_map(|l| l.equations.iter().map(|e| e.rhs)))
        .collect();
    let (mut em, pre) = preamble(ctx, model, &all, &roots);
    let assigns: Vec<TokenStream> = model
        .equations
        .iter()
        .map(|eq| {
            let off = proc_macro2::Literal::usize_unsuffixed(eq.state as usize);
            let v = em.expr(eq.rhs);
            let c = format!("@@der({}) ({})", model.states[eq.state as usize].name, eq.origin);
            quote!(#[doc = #c] { dx[#off] = #v; })
        })
        .collect();
    let loops: Vec<TokenStream> = st
        .loops
        .iter()
        .map(|lr| {
            let lp = &model.loops[lr.lp];
            let roots: Vec<ExprId> = lp.equations.iter().map(|e| e.rhs).collect();
            let body = |em: &mut Emitter| -> TokenStream {
                let lets = em.bind_shared(&roots, &|_| true, &HashSet::new());
                let assigns: Vec<TokenStream> = lp
                    .equations
                    .iter()
                    .map(|eq| {
                        let v = em.expr(eq.rhs);
                        let d = slice_ident("ds", &model.states[eq.state as usize].name);
                        quote!(#d[i] = #v;)
                    })
                    .collect();
                quote!(#(#lets)* #(#assigns)*)
            };
            loop_tokens(ctx, &mut em, lr, &roots, body, model, true)
        })
        .collect();
    // The arrays' derivatives are written through one slice each, split off after the scalars.
    let nsl = proc_macro2::Literal::usize_unsuffixed(n_scalar);
    let splits: Vec<TokenStream> = model
        .array_states()
        .map(|(_, s)| {
            let d = slice_ident("ds", &s.name);
            let n = &ctx.size_locals[&s.size.unwrap_or(0)];
            quote!(let (#d, dx_rest) = dx_rest.split_at_mut(#n);)
        })
        .collect();
    quote! {
        #pre #(#assigns)*
        let (_, dx_rest) = dx.split_at_mut(#nsl);
        #(#splits)*
        let _ = dx_rest;
        #(#loops)*
    }
}
