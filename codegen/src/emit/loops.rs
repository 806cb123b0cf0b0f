//! Loops over array elements: which nodes vary with the loop index, what is hoisted before a loop,
//! the peeled boundary rows where a cyclic offset wraps, and the values carried from one row to the
//! next.

use std::collections::HashSet;

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use super::context::{Ctx, Row};
use super::emitter::{is_leaf, Emitter};
use crate::expr::{Arena, ExprId, Index, Node, Var};
use crate::ir::FlatModel;

/// Whether a node reads anything relative to the loop index.
fn variant_nodes(arena: &Arena, roots: &[ExprId]) -> HashSet<ExprId> {
    let mut variant = HashSet::new();
    for e in arena.topo_order(roots) {
        let v = match arena.node(e) {
            Node::Var(
                Var::StateElem(_, Index::Loop(_))
                | Var::ParamElem(_, Index::Loop(_))
                | Var::LoopIndexAt(_)
                | Var::LoopIndex,
            ) => true,
            Node::Const(_) | Node::Var(_) => false,
            n => children(n).iter().any(|c| variant.contains(c)),
        };
        if v {
            variant.insert(e);
        }
    }
    variant
}

/// The operands of a node.
fn children(n: &Node) -> Vec<ExprId> {
    match n {
        Node::Const(_) | Node::Var(_) => vec![],
        Node::Add(v) | Node::Mul(v) | Node::Func(_, v) => v.clone(),
        Node::Pow(a, b) | Node::Cmp(_, a, b) | Node::And(a, b) | Node::Or(a, b) => vec![*a, *b],
        Node::Table(_, _, a) | Node::Not(a) => vec![*a],
        Node::Select(c, a, b) => vec![*c, *a, *b],
    }
}

/// Loop-invariant nodes that a loop needs: hoisted before the loop.
fn hoist_roots(arena: &Arena, roots: &[ExprId], variant: &HashSet<ExprId>) -> Vec<ExprId> {
    let mut out = Vec::new();
    let mut seen = HashSet::new();
    for e in arena.topo_order(roots) {
        if !variant.contains(&e) {
            continue;
        }
        for c in children(arena.node(e)) {
            if !variant.contains(&c) && !is_leaf(arena.node(c)) && seen.insert(c) {
                out.push(c);
            }
        }
    }
    for &r in roots {
        if !variant.contains(&r) && !is_leaf(arena.node(r)) && seen.insert(r) {
            out.push(r);
        }
    }
    out
}

/// The peeled rows of a loop whose offsets run from `kmin` to `kmax`.
fn peeled(kmin: i32, kmax: i32) -> Vec<Row> {
    let mut rows = Vec::new();
    for j in 0..(-kmin).max(0) {
        rows.push(Row::Start(j as i64));
    }
    for j in (0..kmax.max(0)).rev() {
        rows.push(Row::End(j as i64));
    }
    rows
}

/// A loop over the elements `i` (0-based) of a range of size `size`, in increasing order, running
/// the statement `stmt` makes at each: the invariant parts of `roots` hoisted before it, shared
/// parts bound per element, and the elements where a cyclic offset wraps peeled off as in
/// [`loop_tokens`]. No allocation: only locals and the slices of the arrays.
///
/// Offsets wrap whether or not the sum was written `cyclic`: a sum that is not reads offsets only
/// through lets defined in a cyclic loop, where the wrap is what the let means.
pub(super) fn elem_loop(
    ctx: &Ctx,
    arena: &Arena,
    size: u32,
    roots: &[ExprId],
    stmt: &dyn Fn(&Emitter) -> TokenStream,
) -> TokenStream {
    let mut acc = (0, 0);
    for &r in roots {
        crate::sparsity::loop_offsets(arena, r, &mut acc);
    }
    let (kmin, kmax) = (acc.0.min(0), acc.1.max(0));
    let mut em = Emitter::new(arena, ctx);
    em.loop_size = size;
    em.kmin = kmin;
    em.kmax = kmax;
    let variant = variant_nodes(arena, roots);
    let hoist = hoist_roots(arena, roots, &variant);
    let forced: HashSet<ExprId> = hoist.iter().copied().collect();
    em.row = Row::None;
    let mut hoisted = em.bind_shared(&hoist, &|e| !variant.contains(&e), &forced);
    hoisted.extend(em.group_invariants(roots, &variant));
    let outer = em.bound.clone();
    let n = &ctx.size_locals[&size];
    let mut starts = Vec::new();
    let mut ends = Vec::new();
    for row in peeled(kmin, kmax) {
        em.bound = outer.clone();
        em.row = row;
        let lets = em.bind_shared(roots, &|_| true, &HashSet::new());
        let st = stmt(&em);
        match row {
            Row::Start(j) => {
                let l = proc_macro2::Literal::usize_unsuffixed(j as usize);
                starts.push(quote!({ let i = #l; let _ = i; #(#lets)* #st }));
            }
            Row::End(j) => {
                let l = proc_macro2::Literal::usize_unsuffixed(j as usize + 1);
                ends.push(quote!({ let i = #n - #l; let _ = i; #(#lets)* #st }));
            }
            _ => {}
        }
    }
    em.bound = outer;
    em.row = Row::Interior;
    let lets = em.bind_shared(roots, &|_| true, &HashSet::new());
    let st = stmt(&em);
    let lo = proc_macro2::Literal::usize_unsuffixed((-kmin) as usize);
    let hi = proc_macro2::Literal::usize_unsuffixed(kmax as usize);
    quote! {
        #(#hoisted)*
        #(#starts)*
        for i in #lo..(#n - #hi) { #(#lets)* #st }
        #(#ends)*
    }
}

/// A loop: hoisted invariants, the peeled start rows, the interior loop, the peeled end rows.
pub(super) fn loop_tokens(
    ctx: &Ctx,
    em: &mut Emitter,
    lr: &crate::sparsity::LoopRows,
    roots: &[ExprId],
    body: impl Fn(&mut Emitter) -> TokenStream,
    model: &FlatModel,
    carry: bool,
) -> TokenStream {
    let arena = &model.arena;
    em.loop_size = lr.size;
    em.kmin = if lr.cyclic { lr.kmin.min(0) } else { 0 };
    em.kmax = if lr.cyclic { lr.kmax.max(0) } else { 0 };
    let variant = variant_nodes(arena, roots);
    let hoist = hoist_roots(arena, roots, &variant);
    let forced: HashSet<ExprId> = hoist.iter().copied().collect();
    em.row = Row::None;
    let mut hoisted = em.bind_shared(&hoist, &|e| !variant.contains(&e), &forced);
    hoisted.extend(em.group_invariants(roots, &variant));
    let outer = em.bound.clone();
    let n = &ctx.size_locals[&lr.size];
    let kmin = if lr.cyclic { lr.kmin.min(0) } else { 0 };
    let kmax = if lr.cyclic { lr.kmax.max(0) } else { 0 };
    let lo = proc_macro2::Literal::usize_unsuffixed((-kmin) as usize);
    let hi = proc_macro2::Literal::usize_unsuffixed(kmax as usize);
    let mut copies = Vec::new();
    for row in peeled(kmin, kmax) {
        em.bound = outer.clone();
        em.row = row;
        let b = body(em);
        let i = match row {
            Row::Start(j) => {
                let l = proc_macro2::Literal::usize_unsuffixed(j as usize);
                quote!(#l)
            }
            Row::End(j) => {
                let l = proc_macro2::Literal::usize_unsuffixed(j as usize + 1);
                quote!(#n - #l)
            }
            _ => quote!(0),
        };
        copies.push((row, quote!({ let i = #i; let _ = i; #b })));
    }
    em.bound = outer.clone();
    em.row = Row::Interior;
    // Values that the next row needs again (T[i] here is T[i-1] there) are carried in a local.
    let pairs = if carry && lr.cyclic { carried_pairs(arena, roots, &variant) } else { Vec::new() };
    let mut carry_init = Vec::new();
    let mut carry_names = Vec::new();
    for (k, (prev, _)) in pairs.iter().enumerate() {
        let name = format_ident!("carry{}", k);
        // The carried value at the first interior row, computed there directly.
        let value = em.expr(*prev);
        carry_init.push(quote!(let mut #name = { let i = #lo; #value };));
        carry_names.push(name);
    }
    for ((prev, next), name) in pairs.iter().zip(&carry_names) {
        em.bound.insert(*prev, name.clone());
        em.force.insert(*next);
    }
    let interior_body = body(em);
    let updates: Vec<TokenStream> = pairs
        .iter()
        .zip(&carry_names)
        .map(|((_, next), name)| {
            let v = em.expr(*next);
            quote!(#name = #v;)
        })
        .collect();
    let interior = quote!(#interior_body #(#updates)*);
    em.force.clear();
    em.groups.clear();
    em.bound = outer;
    em.row = Row::None;
    let starts = copies.iter().filter(|(r, _)| matches!(r, Row::Start(_))).map(|(_, t)| t);
    let ends = copies.iter().filter(|(r, _)| matches!(r, Row::End(_))).map(|(_, t)| t);
    let doc =
        format!("@@Loop over 1..{} ({}).", model.params[lr.size as usize].name, model.loops[lr.lp].origin);
    quote! {
        #[doc = #doc]
        {
            #(#hoisted)*
            #(#starts)*
            #(#carry_init)*
            for i in #lo..(#n - #hi) { #interior }
            #(#ends)*
        }
    }
}

/// Pairs `(e, e shifted by +1)` of loop-variant nodes that both occur in a loop body: the value of
/// the second at row `i` is the value of the first at row `i + 1`. Only the outermost such nodes are
/// kept (their parts are carried with them).
fn carried_pairs(arena: &Arena, roots: &[ExprId], variant: &HashSet<ExprId>) -> Vec<(ExprId, ExprId)> {
    let order = arena.topo_order(roots);
    let present: HashSet<ExprId> = order.iter().copied().collect();
    let mut scratch = arena.clone();
    let mut pairs = Vec::new();
    let mut covered: HashSet<ExprId> = HashSet::new();
    // Parents before children, so that an outer carried node covers its parts.
    for &e in order.iter().rev() {
        if !variant.contains(&e) || is_leaf(arena.node(e)) || covered.contains(&e) {
            continue;
        }
        let shifted = scratch.substitute(e, &mut |a: &mut Arena, v: Var| match v {
            Var::StateElem(s, Index::Loop(k)) => Some(a.var(Var::StateElem(s, Index::Loop(k + 1)))),
            Var::ParamElem(p, Index::Loop(k)) => Some(a.var(Var::ParamElem(p, Index::Loop(k + 1)))),
            Var::LoopIndexAt(k) => Some(a.var(Var::LoopIndexAt(k + 1))),
            _ => None,
        });
        if shifted != e && (shifted.0 as usize) < arena.len() && present.contains(&shifted) {
            pairs.push((e, shifted));
            for d in arena.topo_order(&[e]) {
                covered.insert(d);
            }
        }
    }
    pairs
}
