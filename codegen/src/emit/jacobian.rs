//! `jacobian` and `jacobian_pattern`: the values of `df/dx` in CSR order, the scalar rows first
//! (a scalar row reading an array through a sum has a dense block, a loop of its own), then the
//! array states' rows, one loop per indexed equation; and the matching pattern.

use std::collections::{BTreeMap, HashSet};

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use super::context::{affine, Ctx, Row};
use super::doc_attr;
use super::emitter::Emitter;
use super::layout::Reads;
use super::loops::{elem_loop, loop_tokens, Form};
use super::straight_line::preamble;
use crate::expr::{ExprId, Index};
use crate::ir::FlatModel;
use crate::sparsity::{Col, Structure};

/// The functions `jacobian` and `jacobian_pattern`.
pub(super) fn jacobian(ctx: &Ctx, st: &Structure, reads: &Reads) -> TokenStream {
    let model = ctx.model;
    let doc = doc_attr(&format!(
        " The Jacobian `df/dx` of `{}` ({}) in the CSR order of [`jacobian_pattern`].",
        model.name, model.origin
    ));
    let (prelude, reads) = (&reads.prelude, &reads.reads);
    let values = values_body(ctx, st);
    let pattern = pattern_body(ctx, st);
    quote! {
        #doc
        pub fn jacobian(t: f64, x: &[f64], u: &[f64], p: &Params, values: &mut [f64]) {
            #reads
            #values
        }

        /// The Jacobian's sparsity in CSR form (row pointers, sorted column indices).
        pub fn jacobian_pattern(p: &Params) -> (Vec<usize>, Vec<usize>) {
            #prelude
            #pattern
        }
    }
}

/// The body of `jacobian` after the reads.
fn values_body(ctx: &Ctx, st: &Structure) -> TokenStream {
    let model = ctx.model;
    let arena = &model.arena;
    let mut nnz_scalar = 0usize;
    let all: Vec<ExprId> = st
        .scalar_rows
        .iter()
        .chain(st.loops.iter().flat_map(|l| l.rows.iter()))
        .flat_map(|r| r.entries.iter().map(|e| e.1))
        .collect();
    // Dense entries (a scalar row reading an array through a sum) are loops of their own.
    let roots: Vec<ExprId> = st
        .scalar_rows
        .iter()
        .flat_map(|r| r.entries.iter().filter(|e| !matches!(e.0, Col::Range(_))).map(|e| e.1))
        .collect();
    let (mut em, pre) = preamble(ctx, model, &all, &roots);
    let mut assigns = Vec::new();
    // The position of the next value: a constant plus the sizes of the dense blocks before it.
    let mut dense: Vec<TokenStream> = Vec::new();
    let position = |k: usize, dense: &[TokenStream]| {
        let lit = proc_macro2::Literal::usize_unsuffixed(k);
        if dense.is_empty() {
            quote!(#lit)
        } else {
            quote!((#lit #(+ #dense)*))
        }
    };
    for r in &st.scalar_rows {
        for (c, d) in &r.entries {
            let pos = position(nnz_scalar, &dense);
            match *c {
                Col::Range(a) => {
                    let size = model.states[a as usize].size.unwrap_or(0);
                    let d = *d;
                    let lp = elem_loop(
                        ctx,
                        arena,
                        size,
                        &[d],
                        &|em: &Emitter| {
                            let v = em.expr(d);
                            quote!(values[#pos + i] = #v;)
                        },
                        &[],
                    );
                    let c = format!(
                        "@@d der({}) / d {}[i]",
                        model.states[r.state as usize].name, model.states[a as usize].name
                    );
                    assigns.push(quote!(#[doc = #c] { #lp }));
                    let n = &ctx.size_locals[&size];
                    dense.push(quote!(#n));
                }
                _ => {
                    let v = em.expr(*d);
                    assigns.push(quote!(values[#pos] = #v;));
                    nnz_scalar += 1;
                }
            }
        }
    }
    // Array rows: base of each array state's rows.
    let mut bases = Vec::new();
    let mut acc = position(nnz_scalar, &dense);
    let mut per_state_k: BTreeMap<u32, usize> = BTreeMap::new();
    for lr in &st.loops {
        for r in &lr.rows {
            per_state_k.insert(r.state, r.entries.len());
        }
    }
    for (i, s) in model.array_states() {
        let k = per_state_k.get(&i).copied().unwrap_or(0);
        let base = format_ident!("base_{}", i as usize);
        bases.push(quote!(let #base = #acc;));
        let n = &ctx.size_locals[&s.size.unwrap_or(0)];
        let kl = proc_macro2::Literal::usize_unsuffixed(k);
        acc = quote!(#base + #n * #kl);
    }
    let loops: Vec<TokenStream> = st
        .loops
        .iter()
        .map(|lr| {
            let roots: Vec<ExprId> = lr.rows.iter().flat_map(|r| r.entries.iter().map(|e| e.1)).collect();
            let body = |em: &mut Emitter| -> TokenStream {
                let lets = em.bind_shared(&roots, &|_| true, &HashSet::new());
                let mut assigns = Vec::new();
                for r in &lr.rows {
                    let base = format_ident!("base_{}", r.state as usize);
                    let k = proc_macro2::Literal::usize_unsuffixed(r.entries.len());
                    let order = row_order(em.row, &r.entries);
                    for (pos, (_, d)) in order.iter().zip(r.entries.iter()) {
                        let pl = proc_macro2::Literal::usize_unsuffixed(*pos);
                        let v = em.expr(*d);
                        assigns.push(quote!(values[#base + i * #k + #pl] = #v;));
                    }
                }
                quote!(#(#lets)* #(#assigns)*)
            };
            loop_tokens(ctx, &mut em, lr, &roots, body, model, Form::Plain)
        })
        .collect();
    quote!(#pre #(#assigns)* #(#bases)* let _ = #acc; #(#loops)*)
}

/// The body of `jacobian_pattern` after the prelude.
fn pattern_body(ctx: &Ctx, st: &Structure) -> TokenStream {
    let model = ctx.model;
    let mut scalar_rows = Vec::new();
    for r in &st.scalar_rows {
        let cols: Vec<TokenStream> = r
            .entries
            .iter()
            .map(|(c, _)| match *c {
                Col::Scalar(s) => {
                    let l = proc_macro2::Literal::usize_unsuffixed(s as usize);
                    quote!(col_idx.push(#l);)
                }
                Col::Elem(a, idx) => {
                    let off = &ctx.offset_locals[&a];
                    let ix = ctx.index(idx, model.states[a as usize].size.unwrap_or(0), Row::None);
                    quote!(col_idx.push(#off + #ix);)
                }
                Col::Range(a) => {
                    let off = &ctx.offset_locals[&a];
                    let n = &ctx.size_locals[&model.states[a as usize].size.unwrap_or(0)];
                    quote!(for i in 0..#n { col_idx.push(#off + i); })
                }
            })
            .collect();
        scalar_rows.push(quote!( #(#cols)* row_ptr.push(col_idx.len()); ));
    }
    let mut array_rows = Vec::new();
    for (i, _s) in model.array_states() {
        let Some((lr, r)) =
            st.loops.iter().find_map(|lr| lr.rows.iter().find(|r| r.state == i).map(|r| (lr, r)))
        else {
            continue;
        };
        let n = &ctx.size_locals[&lr.size];
        let interior = row_pattern(ctx, model, r, Row::Interior);
        let kmin = lr.kmin.min(0);
        let kmax = lr.kmax.max(0);
        let lo = proc_macro2::Literal::usize_unsuffixed((-kmin) as usize);
        let hi = proc_macro2::Literal::usize_unsuffixed(kmax as usize);
        let starts: Vec<TokenStream> = (0..(-kmin))
            .map(|j| {
                let cols = row_pattern(ctx, model, r, Row::Start(j as i64));
                let jl = proc_macro2::Literal::usize_unsuffixed(j as usize);
                quote!({ let i = #jl; let _ = i; #cols })
            })
            .collect();
        let ends: Vec<TokenStream> = (0..kmax)
            .rev()
            .map(|j| {
                let cols = row_pattern(ctx, model, r, Row::End(j as i64));
                let jl = proc_macro2::Literal::usize_unsuffixed(j as usize + 1);
                quote!({ let i = #n - #jl; let _ = i; #cols })
            })
            .collect();
        array_rows.push(quote! {
            #(#starts)*
            for i in #lo..(#n - #hi) { #interior }
            #(#ends)*
        });
    }
    quote! {
        let mut row_ptr = Vec::with_capacity(n_states + 1);
        let mut col_idx = Vec::new();
        row_ptr.push(0);
        #(#scalar_rows)*
        #(#array_rows)*
        (row_ptr, col_idx)
    }
}

/// Positions, within the row, of the entries of a stencil row at a peeled row (entries are stored in
/// the interior order; the peeled order is by actual column).
fn row_order(row: Row, entries: &[(Col, ExprId)]) -> Vec<usize> {
    let keys: Vec<(u32, i64, i64)> = entries
        .iter()
        .map(|(c, _)| match *c {
            Col::Scalar(s) => (s, -1, 0),
            Col::Elem(a, Index::Loop(k)) => {
                let (cn, cc) = match row {
                    Row::Start(_) | Row::End(_) => affine(row, k as i64),
                    _ => (0, k as i64),
                };
                (a, cn, cc)
            }
            Col::Elem(a, Index::Const(c)) => (a, 0, c - 1),
            Col::Elem(a, Index::End(o)) => (a, 1, o - 1),
            // Dense blocks occur only in scalar rows.
            Col::Range(a) => (a, 0, 0),
        })
        .collect();
    let mut idx: Vec<usize> = (0..entries.len()).collect();
    idx.sort_by_key(|&i| keys[i]);
    let mut pos = vec![0; entries.len()];
    for (p, &i) in idx.iter().enumerate() {
        pos[i] = p;
    }
    pos
}

/// The `col_idx` pushes of one stencil row at `row`, in column order, and its `row_ptr` push.
fn row_pattern(ctx: &Ctx, model: &FlatModel, r: &crate::sparsity::Row, row: Row) -> TokenStream {
    let order = row_order(row, &r.entries);
    let mut sorted: Vec<(usize, TokenStream)> = r
        .entries
        .iter()
        .zip(order)
        .map(|((c, _), pos)| {
            let t = match *c {
                Col::Scalar(s) => {
                    let l = proc_macro2::Literal::usize_unsuffixed(s as usize);
                    quote!(#l)
                }
                Col::Elem(a, idx) => {
                    let off = &ctx.offset_locals[&a];
                    let ix = ctx.index(idx, model.states[a as usize].size.unwrap_or(0), row);
                    quote!(#off + #ix)
                }
                Col::Range(_) => quote!(compile_error!("internal: a dense block in a stencil row")),
            };
            (pos, t)
        })
        .collect();
    sorted.sort_by_key(|(p, _)| *p);
    let cols = sorted.into_iter().map(|(_, t)| t);
    quote!( #(col_idx.push(#cols);)* row_ptr.push(col_idx.len()); )
}
