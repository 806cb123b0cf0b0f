//! Loops over array elements: which nodes vary with the loop index, what is hoisted before a loop,
//! the peeled boundary rows where a cyclic offset wraps, and the interior rows, either one per
//! iteration with the values carried from one row to the next ([`Form::Plain`]) or in blocks of
//! passes that a compiler vectorises ([`Form::Blocked`]).

use std::collections::HashSet;

use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote};

use super::context::{Ctx, Row};
use super::emitter::{is_leaf, Emitter};
use crate::expr::{Arena, ExprId, Func, Index, Node, Var};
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
/// With accumulators `sums` (the loop of a group of sums), the interior rows take the blocked form
/// ([`Form::Blocked`]) where the model is emitted for vectors: `stmt` writes each term with
/// [`sum_term`], which at a [`Row::Block`] row stores it into the block's buffer of terms.
///
/// Offsets wrap whether or not the sum was written `cyclic`: a sum that is not reads offsets only
/// through lets defined in a cyclic loop, where the wrap is what the let means.
pub(super) fn elem_loop(
    ctx: &Ctx,
    arena: &Arena,
    size: u32,
    roots: &[ExprId],
    stmt: &dyn Fn(&Emitter) -> TokenStream,
    sums: &[Ident],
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
    let lo = proc_macro2::Literal::usize_unsuffixed((-kmin) as usize);
    let hi = proc_macro2::Literal::usize_unsuffixed(kmax as usize);
    if ctx.vector_loops && !sums.is_empty() {
        em.row = Row::Block;
        let rows = Interior { arena, roots, variant: &variant, lo: quote!(#lo), end: quote!(#n - #hi) };
        let body = |em: &mut Emitter| {
            let lets = em.bind_shared(roots, &|_| true, &HashSet::new());
            let st = stmt(em);
            quote!(#(#lets)* #st)
        };
        let interior = blocked_interior(ctx, &mut em, &rows, body, &[], sums);
        return quote! {
            #(#hoisted)*
            #(#starts)*
            { #interior }
            #(#ends)*
        };
    }
    em.row = Row::Interior;
    let lets = em.bind_shared(roots, &|_| true, &HashSet::new());
    let st = stmt(&em);
    quote! {
        #(#hoisted)*
        #(#starts)*
        for i in #lo..(#n - #hi) { #(#lets)* #st }
        #(#ends)*
    }
}

/// How a loop's interior rows are emitted.
pub(super) enum Form<'s> {
    /// One row per iteration, values the next row needs again carried in a local (the Jacobian).
    Plain,
    /// In blocks of [`BLOCK_ROWS`] rows, each block in passes that a compiler vectorises (the rhs):
    /// the library calls (`tanh`, `exp`, ...) first, into a buffer; then the rows, without a call,
    /// a carried value or a bounds check, storing into the windows of `stores` (the derivative
    /// slices) and the rows' terms of the sums `sums` into buffers; then those terms added to the
    /// sums in row order. Every value is computed by the same operations in the same order as in
    /// the plain form, so the two agree to the bit.
    Blocked { stores: &'s [Ident], sums: &'s [Ident] },
}

/// Rows per block of the blocked form: enough for a vector loop to run at full width, few enough
/// that a block's buffers stay in the first-level cache (8 bytes a row per call and per sum).
const BLOCK_ROWS: usize = 64;

/// The local holding the rows `i + k` of the block of the slice `slice` (`xs_x_p1` for `x[i+1]`).
pub(super) fn window_ident(slice: &Ident, k: i32) -> Ident {
    match k {
        0 => format_ident!("{}_0", slice),
        k if k > 0 => format_ident!("{}_p{}", slice, k as u32),
        k => format_ident!("{}_m{}", slice, k.unsigned_abs()),
    }
}

/// The buffer of a sum's terms in a block.
fn sum_rows_ident(sum: &Ident) -> Ident {
    format_ident!("rows_{}", sum)
}

/// A row's term `v` of the sum accumulated in `sum`: added to it, or at a [`Row::Block`] row stored
/// into the block's buffer of terms, which the block adds in row order after its rows.
pub(super) fn sum_term(em: &Emitter, sum: &Ident, v: TokenStream) -> TokenStream {
    if matches!(em.row, Row::Block) {
        let w = window_ident(&sum_rows_ident(sum), 0);
        quote!(#w[j] = #v;)
    } else {
        quote!(#sum += #v;)
    }
}

/// A loop: hoisted invariants, the peeled start rows, the interior rows (in the given [`Form`]), the
/// peeled end rows.
pub(super) fn loop_tokens(
    ctx: &Ctx,
    em: &mut Emitter,
    lr: &crate::sparsity::LoopRows,
    roots: &[ExprId],
    body: impl Fn(&mut Emitter) -> TokenStream,
    model: &FlatModel,
    form: Form,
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
    let rows = Interior { arena, roots, variant: &variant, lo: quote!(#lo), end: quote!(#n - #hi) };
    let interior = match form {
        Form::Plain => {
            em.row = Row::Interior;
            plain_interior(em, &rows, lr.cyclic, body)
        }
        Form::Blocked { stores, sums } => {
            em.row = Row::Block;
            blocked_interior(ctx, em, &rows, body, stores, sums)
        }
    };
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
            #interior
            #(#ends)*
        }
    }
}

/// A loop's interior rows `lo..end` and what their bodies compute (`roots`, of which `variant`
/// vary with the row).
struct Interior<'r> {
    arena: &'r Arena,
    roots: &'r [ExprId],
    variant: &'r HashSet<ExprId>,
    lo: TokenStream,
    end: TokenStream,
}

/// The plain interior: `for i in lo..end`, the values that the next row needs again (T[i] here is
/// T[i-1] there) carried in a local when the loop is cyclic.
fn plain_interior(
    em: &mut Emitter,
    rows: &Interior,
    cyclic: bool,
    body: impl Fn(&mut Emitter) -> TokenStream,
) -> TokenStream {
    let Interior { arena, roots, variant, lo, end } = rows;
    let pairs = if cyclic { carried_pairs(arena, roots, variant) } else { Vec::new() };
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
    quote! {
        #(#carry_init)*
        for i in #lo..(#end) { #interior_body #(#updates)* }
    }
}

/// The blocked interior ([`Form::Blocked`]) over the rows `lo..end`. Its passes over a block:
/// the calls into `call{k}` (a call's operand may read another call's local), the rows, the sums.
/// Every loop-relative read goes through a window of the block's rows, so that the row pass indexes
/// slices of length `len` by `j < len` and needs no bounds check.
fn blocked_interior(
    ctx: &Ctx,
    em: &mut Emitter,
    rows: &Interior,
    body: impl Fn(&mut Emitter) -> TokenStream,
    stores: &[Ident],
    sums: &[Ident],
) -> TokenStream {
    let Interior { arena, roots, variant, lo, end } = rows;
    let order = arena.topo_order(roots);
    // The scalars the rows read (parameters, inputs, scalar states) as locals: read inside the loop,
    // `if c { p.mu_coal } else { p.mu_cb }` would become a load from a selected address, which a
    // vector loop can only do as a gather.
    let mut scalars = Vec::new();
    for &e in &order {
        if let Node::Var(Var::Param(_) | Var::Input(_) | Var::State(_) | Var::Discrete(_)) = arena.node(e) {
            if !em.bound.contains_key(&e) {
                let name = format_ident!("s{}", scalars.len());
                let value = em.expr(e);
                scalars.push(quote!(let #name = #value;));
                em.bound.insert(e, name);
            }
        }
    }
    let calls: Vec<ExprId> =
        order.iter().copied().filter(|e| variant.contains(e) && is_call(arena, *e)).collect();
    let mut windows = Vec::new();
    let mut seen = HashSet::new();
    for &e in &order {
        let (slice, k) = match arena.node(e) {
            Node::Var(v @ (Var::StateElem(_, Index::Loop(k)) | Var::ParamElem(_, Index::Loop(k)))) => {
                (ctx.slice_of(*v), *k)
            }
            _ => continue,
        };
        if seen.insert((slice.to_string(), k)) {
            let w = window_ident(&slice, k);
            let at = proc_macro2::Literal::usize_unsuffixed(k.unsigned_abs() as usize);
            let first = match k {
                0 => quote!(i0),
                k if k > 0 => quote!(i0 + #at),
                _ => quote!(i0 - #at),
            };
            windows.push(quote!(let #w = &#slice[#first..#first + len];));
        }
    }
    for s in stores {
        let w = window_ident(s, 0);
        windows.push(quote!(let #w = &mut #s[i0..i0 + len];));
    }
    // The call pass: each call bound to a local, which later calls read.
    let mut call_stores = Vec::new();
    let mut buffers = Vec::new();
    let mut buffer_windows = Vec::new();
    let mut call_reads = Vec::new();
    for (k, &c) in calls.iter().enumerate() {
        let (buf, local) = (format_ident!("call{}", k), format_ident!("tc{}", k));
        let w = window_ident(&buf, 0);
        let value = em.expr(c);
        call_stores.push(quote!(let #local = #value; #w[j] = #local;));
        em.bound.insert(c, local.clone());
        buffers.push(quote!(let mut #buf = [0.0f64; BLOCK_ROWS];));
        buffer_windows.push(quote!(let #w = &mut #buf[..len];));
        call_reads.push(quote!(let #local = #w[j];));
    }
    let row_body = body(em);
    let mut sum_adds = Vec::new();
    for s in sums {
        let terms = sum_rows_ident(s);
        let w = window_ident(&terms, 0);
        buffers.push(quote!(let mut #terms = [0.0f64; BLOCK_ROWS];));
        buffer_windows.push(quote!(let #w = &mut #terms[..len];));
        sum_adds.push(quote!(#s += #w[j];));
    }
    let block_rows = proc_macro2::Literal::usize_unsuffixed(BLOCK_ROWS);
    let call_pass = if calls.is_empty() {
        quote!()
    } else {
        quote!(for j in 0..len { let i = i0 + j; let _ = i; #(#call_stores)* })
    };
    let sum_pass = if sums.is_empty() { quote!() } else { quote!(for j in 0..len { #(#sum_adds)* }) };
    quote! {
        const BLOCK_ROWS: usize = #block_rows;
        #(#scalars)*
        #(#buffers)*
        let end = #end;
        let mut i0 = #lo;
        while i0 < end {
            let len = BLOCK_ROWS.min(end - i0);
            #(#windows)*
            #(#buffer_windows)*
            #call_pass
            for j in 0..len { let i = i0 + j; let _ = i; #(#call_reads)* #row_body }
            #sum_pass
            i0 += len;
        }
    }
}

/// Whether a node is emitted as a library call, which keeps a loop from being vectorised: the
/// transcendental functions, a table, and a power other than the ones [`Emitter`] writes as a root,
/// a reciprocal or a square.
fn is_call(arena: &Arena, e: ExprId) -> bool {
    match arena.node(e) {
        Node::Func(f, _) => {
            !matches!(f, Func::Sqrt | Func::Abs | Func::Sign | Func::Min | Func::Max | Func::Floor)
        }
        Node::Table(..) => true,
        Node::Pow(_, ex) => !arena.as_const(*ex).is_some_and(|k| [0.5, -0.5, 1.0, -1.0, 2.0].contains(&k)),
        _ => false,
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
