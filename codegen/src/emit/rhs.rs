//! `rhs`: the derivatives of the scalar states and one loop per indexed equation writing the array
//! states' derivatives; the loops first when they accumulate sums that the scalar derivatives read
//! ([`crate::fusion`]).

use std::collections::HashSet;

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use super::context::Ctx;
use super::context::Row;
use super::emitter::Emitter;
use super::layout::Reads;
use super::loops::{loop_tokens, sum_term, window_ident, Form};
use super::straight_line::{preamble, sum_defs_of};
use super::{doc_attr, multiversioned, slice_ident};
use crate::expr::{ExprId, Var};
use crate::ir::FlatModel;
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
    multiversioned(ctx, doc, "rhs", "dx", quote!(#reads #body))
}

/// The body of `rhs` after the reads. A sum that only the scalar derivatives read, over a loop's
/// range (the sprocket torques: sums of the tooth forces that the chain's loop computes anyway), is
/// accumulated in that loop ([`crate::fusion`], [`fused_body`]). Without one: the shared preamble,
/// the scalar derivatives, the slices of the array derivatives and the loops.
fn body(ctx: &Ctx, st: &Structure) -> TokenStream {
    let model = ctx.model;
    let roots: Vec<ExprId> = model.equations.iter().map(|e| e.rhs).collect();
    let fused = crate::fusion::rhs_fusion(model, st);
    if fused.iter().any(|f| !f.is_empty()) {
        return fused_body(ctx, st, &roots, &fused);
    }
    let all: Vec<ExprId> = roots
        .iter()
        .copied()
        .chain(model.loops.iter().flat_map(|l| l.equations.iter().map(|e| e.rhs)))
        .collect();
    let (mut em, pre) = preamble(ctx, model, &all, &roots);
    let assigns = scalar_assigns(model, &em);
    let loops: Vec<TokenStream> =
        st.loops.iter().map(|lr| equation_loop(ctx, &mut em, lr, &[], model)).collect();
    let splits = splits(ctx);
    quote! {
        #pre #(#assigns)*
        #splits
        #(#loops)*
    }
}

/// The body with sums fused into loops (`fused[l]` for loop `l`): the other sums, the slices of the
/// array derivatives, the loops accumulating their sums, then the scalar derivatives, which read
/// them. Each accumulator adds the same values in the same order as its own pass would.
fn fused_body(ctx: &Ctx, st: &Structure, roots: &[ExprId], fused: &[Vec<u32>]) -> TokenStream {
    let model = ctx.model;
    let arena = &model.arena;
    let sums = sum_defs_of(ctx, model, &crate::fusion::sums_before_loops(model, fused));
    let mut em = Emitter::new(arena, ctx);
    let mut loops = Vec::new();
    for (lr, sums) in st.loops.iter().zip(fused) {
        let before = em.bound.clone();
        let inits = sums.iter().map(|&k| {
            let name = format_ident!("sum{}", k as usize);
            let doc = format!("@@{}", crate::show::var_name(model, Var::Sum(k)));
            quote!(#[doc = #doc] let mut #name = 0.0f64;)
        });
        let lp = equation_loop(ctx, &mut em, lr, sums, model);
        loops.push(quote!(#(#inits)* #lp));
        // The loop's hoisted locals live in its block.
        em.bound = before;
    }
    let lets = em.bind_shared(roots, &|_| true, &HashSet::new());
    let assigns = scalar_assigns(model, &em);
    let splits = splits(ctx);
    quote! {
        #sums
        #splits
        #(#loops)*
        #(#lets)*
        #(#assigns)*
    }
}

/// The stores of the scalar states' derivatives.
fn scalar_assigns(model: &FlatModel, em: &Emitter) -> Vec<TokenStream> {
    model
        .equations
        .iter()
        .map(|eq| {
            let off = proc_macro2::Literal::usize_unsuffixed(eq.state as usize);
            let v = em.expr(eq.rhs);
            let c = format!("@@der({}) ({})", model.states[eq.state as usize].name, eq.origin);
            quote!(#[doc = #c] { dx[#off] = #v; })
        })
        .collect()
}

/// One loop of array equations, adding the bodies of the sums `sums` to their locals at each row.
fn equation_loop(
    ctx: &Ctx,
    em: &mut Emitter,
    lr: &crate::sparsity::LoopRows,
    sums: &[u32],
    model: &FlatModel,
) -> TokenStream {
    let lp = &model.loops[lr.lp];
    let arena = &model.arena;
    let mut roots: Vec<ExprId> = lp.equations.iter().map(|e| e.rhs).collect();
    roots.extend(sums.iter().map(|&k| arena.sum_info(k).body));
    let stores: Vec<_> =
        lp.equations.iter().map(|eq| slice_ident("ds", &model.states[eq.state as usize].name)).collect();
    let sum_names: Vec<_> = sums.iter().map(|&k| format_ident!("sum{}", k as usize)).collect();
    // In a block the row writes its window of each derivative and its sums' terms at `j`.
    let body = |em: &mut Emitter| -> TokenStream {
        let block = matches!(em.row, Row::Block);
        let lets = em.bind_shared(&roots, &|_| true, &HashSet::new());
        let assigns = lp.equations.iter().zip(&stores).map(|(eq, d)| {
            let v = em.expr(eq.rhs);
            if block {
                let w = window_ident(d, 0);
                quote!(#w[j] = #v;)
            } else {
                quote!(#d[i] = #v;)
            }
        });
        let adds =
            sums.iter().zip(&sum_names).map(|(&k, name)| sum_term(em, name, em.expr(arena.sum_info(k).body)));
        quote!(#(#lets)* #(#assigns)* #(#adds)*)
    };
    let form =
        if ctx.vector_loops { Form::Blocked { stores: &stores, sums: &sum_names } } else { Form::Plain };
    loop_tokens(ctx, em, lr, &roots, body, model, form)
}

/// The arrays' derivatives are written through one slice each, split off after the scalars.
fn splits(ctx: &Ctx) -> TokenStream {
    let model = ctx.model;
    let nsl = proc_macro2::Literal::usize_unsuffixed(model.n_scalar_states());
    let splits: Vec<TokenStream> = model
        .array_states()
        .map(|(_, s)| {
            let d = slice_ident("ds", &s.name);
            let n = &ctx.size_locals[&s.size.unwrap_or(0)];
            quote!(let (#d, dx_rest) = dx_rest.split_at_mut(#n);)
        })
        .collect();
    quote! {
        let (_, dx_rest) = dx.split_at_mut(#nsl);
        #(#splits)*
        let _ = dx_rest;
    }
}
