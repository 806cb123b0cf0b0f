//! What every section's code is emitted against: where the running index stands ([`Row`]), and the
//! locals that hold the sizes and offsets ([`Ctx`]), with the tokens of an index and of a variable.

use std::collections::BTreeMap;

use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote};

use super::{rust_ident, slice_ident};
use crate::expr::{Index, Var};
use crate::ir::FlatModel;

/// Where the running index stands while emitting one copy of a loop body.
#[derive(Clone, Copy, Debug)]
pub(super) enum Row {
    /// Not in a loop.
    None,
    /// Interior rows: `i + k` needs no wrap.
    Interior,
    /// Interior rows of a block (`i = i0 + j`): `i + k` needs no wrap, and an array is read through
    /// the block's window of it at `j` (`loops::Form::Blocked`).
    Block,
    /// Peeled row `i = j` at the start of the array.
    Start(i64),
    /// Peeled row `i = n - 1 - j` at the end.
    End(i64),
    /// Any row, wrapping at run time (cold code: initial values).
    Generic,
}

/// An element index as `coef_n * n + c` (0-based), for peeled rows.
pub(super) fn affine(row: Row, k: i64) -> (i64, i64) {
    match row {
        Row::Start(j) => {
            if j + k < 0 {
                (1, j + k)
            } else {
                (0, j + k)
            }
        }
        Row::End(j) => {
            let c = -1 - j + k;
            if c >= 0 {
                (0, c)
            } else {
                (1, c)
            }
        }
        _ => (0, k),
    }
}

/// `coef_n * n + c` as a `usize` expression, with `n` the size local `n` (`coef_n` is 0 or 1).
fn usize_tokens(coef_n: i64, c: i64, n: &TokenStream) -> TokenStream {
    let lit = proc_macro2::Literal::usize_unsuffixed(c.unsigned_abs() as usize);
    match (coef_n, c) {
        (0, _) => quote!(#lit),
        (_, 0) => quote!(#n),
        (_, c) if c > 0 => quote!((#n + #lit)),
        _ => quote!((#n - #lit)),
    }
}

/// The model being emitted and the names of the locals that every generated function declares.
pub(super) struct Ctx<'m> {
    pub(super) model: &'m FlatModel,
    /// Size-parameter index -> the local holding the size as usize.
    pub(super) size_locals: BTreeMap<u32, Ident>,
    /// Array state -> local holding its offset.
    pub(super) offset_locals: BTreeMap<u32, Ident>,
    scalar_offsets: Vec<usize>,
    /// Whether the rhs is emitted for vectors (`super::Options::vector_loops`).
    pub(super) vector_loops: bool,
}

impl<'m> Ctx<'m> {
    /// The locals `n_SIZE` of every size parameter that sizes a state or a parameter, and `off_X` of
    /// every array state.
    pub(super) fn new(model: &'m FlatModel) -> Self {
        let mut size_locals = BTreeMap::new();
        for s in model.states.iter().filter_map(|s| s.size).chain(model.params.iter().filter_map(|p| p.size))
        {
            size_locals.entry(s).or_insert_with(|| {
                format_ident!(
                    "n_{}",
                    rust_ident(&model.params[s as usize].name).to_string().trim_start_matches("r#")
                )
            });
        }
        let mut offset_locals = BTreeMap::new();
        for (i, s) in model.array_states() {
            offset_locals
                .insert(i, format_ident!("off_{}", rust_ident(&s.name).to_string().trim_start_matches("r#")));
        }
        let scalar_offsets: Vec<usize> = (0..model.states.len()).collect();
        Ctx { model, size_locals, offset_locals, scalar_offsets, vector_loops: true }
    }

    /// The 0-based element index `idx` of an array of size parameter `size`, at row `row`.
    pub(super) fn index(&self, idx: Index, size: u32, row: Row) -> TokenStream {
        let n = self.size_locals.get(&size).map(|i| quote!(#i)).unwrap_or_else(|| quote!(0usize));
        match idx {
            Index::Const(c) => {
                let lit = proc_macro2::Literal::usize_unsuffixed((c - 1).max(0) as usize);
                quote!(#lit)
            }
            Index::End(o) => usize_tokens(1, o - 1, &n),
            Index::Loop(k) => match row {
                Row::Interior | Row::Block => {
                    let lit = proc_macro2::Literal::usize_unsuffixed(k.unsigned_abs() as usize);
                    if k == 0 {
                        quote!(i)
                    } else if k > 0 {
                        quote!((i + #lit))
                    } else {
                        quote!((i - #lit))
                    }
                }
                Row::Start(_) | Row::End(_) => {
                    let (a, c) = affine(row, k as i64);
                    usize_tokens(a, c, &n)
                }
                Row::Generic | Row::None => {
                    let k = proc_macro2::Literal::i64_unsuffixed(k as i64);
                    quote!(((i as i64 + #k).rem_euclid(#n as i64) as usize))
                }
            },
        }
    }

    /// The local slice of an array state's or array parameter's elements (`xs_x`, `pa_jam`).
    pub(super) fn slice_of(&self, v: Var) -> Ident {
        match v {
            Var::ParamElem(p, _) => slice_ident("pa", &self.model.params[p as usize].name),
            Var::StateElem(s, _) => slice_ident("xs", &self.model.states[s as usize].name),
            _ => format_ident!("not_an_array"),
        }
    }

    /// The tokens that read variable `v` at row `row`, in a loop of size parameter `loop_size`.
    pub(super) fn var(&self, v: Var, row: Row, loop_size: u32) -> TokenStream {
        match v {
            Var::Time => quote!(t),
            Var::Param(p) => {
                let f = rust_ident(&self.model.params[p as usize].name);
                quote!(p.#f)
            }
            Var::ParamElem(_, Index::Loop(k)) | Var::StateElem(_, Index::Loop(k))
                if matches!(row, Row::Block) =>
            {
                let w = super::loops::window_ident(&self.slice_of(v), k);
                quote!(#w[j])
            }
            Var::ParamElem(p, idx) => {
                let info = &self.model.params[p as usize];
                let f = slice_ident("pa", &info.name);
                let ix = self.index(idx, info.size.unwrap_or(0), row);
                quote!(#f[#ix])
            }
            Var::Input(i) => {
                let lit = proc_macro2::Literal::usize_unsuffixed(i as usize);
                quote!(u[#lit])
            }
            Var::State(s) => {
                let lit = proc_macro2::Literal::usize_unsuffixed(self.scalar_offsets[s as usize]);
                quote!(x[#lit])
            }
            Var::StateElem(s, idx) => {
                let info = &self.model.states[s as usize];
                let xs = slice_ident("xs", &info.name);
                let ix = self.index(idx, info.size.unwrap_or(0), row);
                quote!(#xs[#ix])
            }
            Var::LoopIndex | Var::LoopIndexAt(_) => {
                let k = if let Var::LoopIndexAt(k) = v { k } else { 0 };
                let ix = self.index(Index::Loop(k), loop_size, row);
                quote!(((#ix + 1) as f64))
            }
            Var::Sym(_) => quote!(compile_error!("internal: a free symbol reached emission")),
            Var::Sum(k) => {
                let id = format_ident!("sum{}", k as usize);
                quote!(#id)
            }
            Var::Discrete(d) => {
                let f = rust_ident(&self.model.discretes[d as usize].name);
                quote!(p.#f)
            }
        }
    }
}
