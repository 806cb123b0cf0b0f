//! Straight-line blocks outside the equations' loops: the preamble of sums and shared
//! subexpressions, and the stores of a list of values into a slice.

use std::collections::HashSet;

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use super::context::Ctx;
use super::emitter::Emitter;
use super::loops::{elem_loop, sum_term};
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

/// The locals `sumK` of every sum that `roots` need, in evaluation order: each accumulates its body
/// in increasing element order (as the interpreter does), computed once per call, before any loop
/// that uses it. Sums over the same range share one loop when neither reads the other (the chain's
/// two sprocket sums, an output's many reductions): one pass over the elements instead of one each,
/// with the parts their bodies share (an element's global position) computed once, and every
/// accumulator adding the same values in the same order as alone.
pub(super) fn sum_defs(ctx: &Ctx, model: &FlatModel, roots: &[ExprId]) -> TokenStream {
    sum_defs_of(ctx, model, &model.arena.sums_needed(roots))
}

/// [`sum_defs`] of the sums `needed`, in evaluation order (the rhs leaves out those its loops
/// accumulate: [`crate::fusion::sums_before_loops`]). A group of one sum is `let sumK: f64`, a
/// larger one a tuple of them.
pub(super) fn sum_defs_of(ctx: &Ctx, model: &FlatModel, needed: &[u32]) -> TokenStream {
    let arena = &model.arena;
    let mut out = Vec::new();
    for group in sum_groups(arena, needed) {
        let bodies: Vec<ExprId> = group.iter().map(|&k| arena.sum_info(k).body).collect();
        let size = arena.sum_info(group[0]).size;
        let accs: Vec<_> = match group.len() {
            1 => vec![format_ident!("acc")],
            n => (0..n).map(|j| format_ident!("acc{}", j)).collect(),
        };
        let names: Vec<_> = group.iter().map(|&k| format_ident!("sum{}", k as usize)).collect();
        let docs: Vec<String> =
            group.iter().map(|&k| format!("@@{}", crate::show::var_name(model, Var::Sum(k)))).collect();
        let stmt = |em: &Emitter| {
            let adds = bodies.iter().zip(&accs).map(|(&b, acc)| sum_term(em, acc, em.expr(b)));
            quote!(#(#adds)*)
        };
        let lp = elem_loop(ctx, arena, size, &bodies, &stmt, &accs);
        let (pattern, ty, value) = match (&names[..], &accs[..]) {
            ([name], [acc]) => (quote!(#name), quote!(f64), quote!(#acc)),
            _ => {
                let tys = names.iter().map(|_| quote!(f64));
                (quote!((#(#names),*)), quote!((#(#tys),*)), quote!((#(#accs),*)))
            }
        };
        out.push(quote! {
            #(#[doc = #docs])*
            let #pattern: #ty = { #(let mut #accs = 0.0f64;)* #lp #value };
        });
    }
    quote!(#(#out)*)
}

/// The sums `needed` (in evaluation order) in groups that can share a loop, the groups in an
/// evaluation order: a sum joins the first group over its range that comes after every group
/// holding a sum its body reads, directly or not.
fn sum_groups(arena: &crate::expr::Arena, needed: &[u32]) -> Vec<Vec<u32>> {
    let mut groups: Vec<Vec<u32>> = Vec::new();
    let mut group_of: std::collections::HashMap<u32, usize> = std::collections::HashMap::new();
    for &k in needed {
        let info = arena.sum_info(k);
        let after =
            arena.sums_needed(&[info.body]).iter().filter_map(|d| group_of.get(d)).map(|&g| g + 1).max();
        let from = after.unwrap_or(0);
        let g = match (from..groups.len()).find(|&g| arena.sum_info(groups[g][0]).size == info.size) {
            Some(g) => g,
            None => {
                groups.push(Vec::new());
                groups.len() - 1
            }
        };
        groups[g].push(k);
        group_of.insert(k, g);
    }
    groups
}
