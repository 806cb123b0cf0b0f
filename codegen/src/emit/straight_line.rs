//! Straight-line blocks outside the equations' loops: the preamble of sums and shared
//! subexpressions, and the stores of a list of values into a slice.

use std::collections::HashSet;

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use super::context::Ctx;
use super::emitter::Emitter;
use super::loops::elem_loop;
use crate::expr::{ExprId, Var};
use crate::ir::FlatModel;

/// The straight-line block that stores `roots[k]` into `target[k]` for every `k` (outputs, event
/// values): the shared preamble, and one assignment each, with the doc comment `doc(k)` if any.
pub(super) fn slot_assigns(
    ctx: &Ctx,
    model: &FlatModel,
    roots: &[ExprId],
    target: &str,
    doc: &dyn Fn(usize) -> Option<String>,
) -> (TokenStream, Vec<TokenStream>) {
    let (em, pre) = preamble(ctx, model, roots, roots);
    let target = format_ident!("{}", target);
    let assigns = roots
        .iter()
        .enumerate()
        .map(|(k, &r)| {
            let lit = proc_macro2::Literal::usize_unsuffixed(k);
            let v = em.expr(r);
            match doc(k) {
                Some(c) => quote!(#[doc = #c] { #target[#lit] = #v; }),
                None => quote!(#target[#lit] = #v;),
            }
        })
        .collect();
    (pre, assigns)
}

/// An emitter for straight-line code, with its preamble: the sums that `sum_roots` read, then the
/// subexpressions shared under `roots` bound to locals once. The roots themselves are emitted with
/// the returned emitter after the preamble.
pub(super) fn preamble<'a, 'm>(
    ctx: &'a Ctx<'m>,
    model: &'a FlatModel,
    sum_roots: &[ExprId],
    roots: &[ExprId],
) -> (Emitter<'a, 'm>, TokenStream) {
    let mut em = Emitter::new(&model.arena, ctx);
    let sums = sum_defs(ctx, model, sum_roots);
    let lets = em.bind_shared(roots, &|_| true, &HashSet::new());
    (em, quote!(#sums #(#lets)*))
}

/// The locals `sumK` of every sum that `roots` need, in evaluation order: each a loop accumulating
/// its body in increasing element order (as the interpreter does), computed once per call, before
/// any loop that uses it.
pub(super) fn sum_defs(ctx: &Ctx, model: &FlatModel, roots: &[ExprId]) -> TokenStream {
    let arena = &model.arena;
    let mut out = Vec::new();
    for k in arena.sums_needed(roots) {
        let info = arena.sum_info(k);
        let name = format_ident!("sum{}", k as usize);
        let body = info.body;
        let lp = elem_loop(ctx, arena, info.size, &[body], &|em: &Emitter| {
            let v = em.expr(body);
            quote!(acc += #v;)
        });
        let doc = format!("@@{}", crate::show::var_name(model, Var::Sum(k)));
        out.push(quote!(#[doc = #doc] let #name: f64 = { let mut acc = 0.0f64; #lp acc };));
    }
    quote!(#(#out)*)
}
