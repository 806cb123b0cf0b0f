//! The Jacobian's structure, found at build time.
//!
//! Every equation's derivative is taken with respect to each state variable it reads. A scalar
//! equation gives one row with fixed columns; an indexed equation gives a *stencil*: the same entries
//! relative to the running index `i` for every row of the array, so the structure and the code that
//! fills it do not grow with the array size. Rows are in state layout order, and the entries of a
//! row are in increasing column order (CSR with sorted columns): for the rows that a cyclic stencil
//! wraps round, that order differs from the stencil order and is worked out per boundary row.

use std::collections::{BTreeMap, BTreeSet};

use crate::diff::Differentiator;
use crate::expr::{Arena, ExprId, Index, Var};
use crate::ir::FlatModel;

/// A column of the Jacobian, relative to the row for indexed entries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Col {
    Scalar(u32),
    Elem(u32, Index),
    /// Every element of array state `a`, in a scalar row that reads the array through a sum: a
    /// dense block of entries whose value is an expression relative to a running index `i` over
    /// the array, evaluated at each element (column `a[i]`).
    Range(u32),
}

/// One row (or one stencil of rows): entries in their static order, with their derivatives.
#[derive(Clone, Debug)]
pub struct Row {
    pub state: u32,
    pub entries: Vec<(Col, ExprId)>,
}

#[derive(Clone, Debug)]
pub struct LoopRows {
    /// Index into `FlatModel::loops`.
    pub lp: usize,
    pub size: u32,
    pub cyclic: bool,
    /// One stencil per array equation of the loop, in state order.
    pub rows: Vec<Row>,
    /// Smallest and largest loop-relative offset read by the loop's equations (rhs and Jacobian).
    pub kmin: i32,
    pub kmax: i32,
}

#[derive(Clone, Debug)]
pub struct Structure {
    /// One row per scalar state, in layout order (rows without entries included).
    pub scalar_rows: Vec<Row>,
    pub loops: Vec<LoopRows>,
    /// The smallest admissible value of each size parameter, so that boundary rows do not overlap.
    pub min_size: BTreeMap<u32, usize>,
}

/// An error that makes the Jacobian's structure unrepresentable.
pub type StructureError = String;

fn state_vars(arena: &Arena, e: ExprId) -> Vec<Var> {
    arena.free_vars(e).into_iter().filter(|v| matches!(v, Var::State(_) | Var::StateElem(..))).collect()
}

/// The scalar states read by `e`, including those read inside the bodies of the sums it needs.
fn scalar_state_vars(arena: &Arena, e: ExprId) -> BTreeSet<Var> {
    let mut roots = vec![e];
    roots.extend(arena.sums_needed(&[e]).into_iter().map(|k| arena.sum_info(k).body));
    arena.free_vars_many(&roots).into_iter().filter(|v| matches!(v, Var::State(_))).collect()
}

/// The array states read inside the bodies of the sums `e` needs, with the indices they are read at.
fn summed_arrays(arena: &Arena, e: ExprId) -> BTreeMap<u32, BTreeSet<Index>> {
    let mut out: BTreeMap<u32, BTreeSet<Index>> = BTreeMap::new();
    for k in arena.sums_needed(&[e]) {
        for v in arena.free_vars(arena.sum_info(k).body) {
            if let Var::StateElem(a, idx) = v {
                out.entry(a).or_default().insert(idx);
            }
        }
    }
    out
}

/// `e` with every index relative to the running index moved by `k`: the value at element `i` of
/// the result is the value of `e` at element `i + k`.
pub fn shift(arena: &mut Arena, e: ExprId, k: i32) -> ExprId {
    if k == 0 {
        return e;
    }
    arena.substitute(e, &mut |a: &mut Arena, v: Var| match v {
        Var::StateElem(s, Index::Loop(o)) => Some(a.var(Var::StateElem(s, Index::Loop(o + k)))),
        Var::ParamElem(p, Index::Loop(o)) => Some(a.var(Var::ParamElem(p, Index::Loop(o + k)))),
        Var::LoopIndexAt(o) => Some(a.var(Var::LoopIndexAt(o + k))),
        Var::LoopIndex => Some(a.var(Var::LoopIndexAt(k))),
        _ => None,
    })
}

/// The derivative of the scalar expression `f` with respect to element `i` of array state `a`, as
/// an expression relative to a running index `i` over the array: the sums' bodies contribute their
/// derivative at every offset they read (shifted so that it is taken at the element that reads
/// `a[i]`), and the fixed elements `f` reads directly contribute where `i` is that element.
fn range_derivative(
    model: &mut FlatModel,
    f: ExprId,
    a: u32,
    dif: &mut Differentiator,
) -> Result<ExprId, StructureError> {
    let size = model.states[a as usize].size.unwrap_or(0);
    let arena = &mut model.arena;
    let mut terms = Vec::new();
    // Fixed elements, read directly or inside a sum's body: the derivative of a sum with respect
    // to a fixed element is the sum of its body's derivatives.
    let mut fixed: BTreeSet<Index> = BTreeSet::new();
    for v in arena.free_vars(f) {
        if let Var::StateElem(b, idx) = v {
            if b == a {
                fixed.insert(idx);
            }
        }
    }
    let sums = arena.sums_needed(&[f]);
    for &k in &sums {
        let body = arena.sum_info(k).body;
        for v in arena.free_vars(body) {
            if let Var::StateElem(b, idx) = v {
                if b == a && !matches!(idx, Index::Loop(_)) {
                    fixed.insert(idx);
                }
            }
        }
        for j in arena.sums_needed(&[body]) {
            if arena.free_vars(arena.sum_info(j).body).iter().any(|v| matches!(v, Var::StateElem(..))) {
                return Err("a sum whose body uses another sum over array states is not supported in the Jacobian yet".into());
            }
        }
    }
    let here = arena.var(Var::LoopIndexAt(0));
    for idx in fixed {
        let d = dif.diff(arena, f, Var::StateElem(a, idx));
        if arena.is_const(d, 0.0) {
            continue;
        }
        let at = match idx {
            Index::Const(c) => arena.constant(c as f64),
            Index::End(o) => {
                let n = arena.var(Var::Param(size));
                let o = arena.constant(o as f64);
                arena.add(n, o)
            }
            Index::Loop(_) => continue,
        };
        let c = arena.cmp(crate::expr::CmpOp::Eq, here, at);
        let zero = arena.zero();
        terms.push(arena.select(c, d, zero));
    }
    // Elements read relative to a sum's running index.
    for &k in &sums {
        let info = arena.sum_info(k);
        let offsets: Vec<i32> = arena
            .free_vars(info.body)
            .into_iter()
            .filter_map(|v| match v {
                Var::StateElem(b, Index::Loop(o)) if b == a => Some(o),
                _ => None,
            })
            .collect();
        if offsets.is_empty() {
            continue;
        }
        if info.size != size {
            return Err("a sum reads an array of another size than its range".into());
        }
        let outer = dif.diff(arena, f, Var::Sum(k));
        if arena.is_const(outer, 0.0) {
            continue;
        }
        for o in offsets {
            let db = dif.diff(arena, info.body, Var::StateElem(a, Index::Loop(o)));
            if arena.is_const(db, 0.0) {
                continue;
            }
            let at = shift(arena, db, -o);
            terms.push(arena.mul(outer, at));
        }
    }
    Ok(arena.add_all(terms))
}

/// The static order key of a column in a scalar row or an interior stencil row.
fn key(c: &Col) -> (u32, u8, i64) {
    match *c {
        Col::Scalar(s) => (s, 0, 0),
        Col::Elem(a, Index::Const(k)) => (a, 1, k),
        Col::Elem(a, Index::Loop(k)) => (a, 2, k as i64),
        Col::Elem(a, Index::End(o)) => (a, 3, o),
        Col::Range(a) => (a, 1, 0),
    }
}

/// Offsets read relative to the loop index anywhere in `e`.
pub fn loop_offsets(arena: &Arena, e: ExprId, acc: &mut (i32, i32)) {
    for v in arena.free_vars(e) {
        let k = match v {
            Var::StateElem(_, Index::Loop(k)) | Var::ParamElem(_, Index::Loop(k)) => k,
            Var::LoopIndexAt(k) => k,
            _ => continue,
        };
        acc.0 = acc.0.min(k);
        acc.1 = acc.1.max(k);
    }
}

pub fn analyse(model: &mut FlatModel) -> Result<Structure, StructureError> {
    let mut min_size: BTreeMap<u32, usize> = BTreeMap::new();
    let n_scalar = model.n_scalar_states();
    let mut scalar_rows: Vec<Row> = (0..n_scalar as u32).map(|s| Row { state: s, entries: vec![] }).collect();
    let equations = model.equations.clone();
    for eq in &equations {
        let summed = summed_arrays(&model.arena, eq.rhs);
        let mut vars: BTreeSet<Var> = state_vars(&model.arena, eq.rhs).into_iter().collect();
        vars.extend(scalar_state_vars(&model.arena, eq.rhs));
        let mut entries = Vec::new();
        let mut dif = Differentiator::default();
        for &a in summed.keys() {
            let d = range_derivative(model, eq.rhs, a, &mut dif)
                .map_err(|e| format!("the equation of `{}`: {e}", model.states[eq.state as usize].name))?;
            if !model.arena.is_const(d, 0.0) {
                entries.push((Col::Range(a), d));
            }
        }
        for v in vars {
            let col = match v {
                Var::StateElem(a, _) if summed.contains_key(&a) => continue,
                Var::State(s) => Col::Scalar(s),
                Var::StateElem(a, idx) => {
                    if let Index::Loop(_) = idx {
                        return Err(format!(
                            "the scalar equation of `{}` reads an array relative to a loop index",
                            model.states[eq.state as usize].name
                        ));
                    }
                    let size = model.states[a as usize].size.unwrap_or(0);
                    let need = match idx {
                        Index::Const(c) => c.max(1) as usize,
                        Index::End(o) => (1 - o).max(1) as usize,
                        Index::Loop(_) => 1,
                    };
                    let e = min_size.entry(size).or_insert(1);
                    *e = (*e).max(need);
                    Col::Elem(a, idx)
                }
                _ => continue,
            };
            let d = dif.diff(&mut model.arena, eq.rhs, v);
            if model.arena.as_const(d) == Some(0.0) {
                continue;
            }
            entries.push((col, d));
        }
        entries.sort_by_key(|(c, _)| key(c));
        // Constant and end-relative columns of one array must not meet: n > max c - min o.
        let mut per_array: BTreeMap<u32, (i64, i64)> = BTreeMap::new();
        for (c, _) in &entries {
            if let Col::Elem(a, idx) = c {
                let e = per_array.entry(*a).or_insert((0, 1));
                match idx {
                    Index::Const(k) => e.0 = e.0.max(*k),
                    Index::End(o) => e.1 = e.1.min(*o),
                    Index::Loop(_) => {}
                }
            }
        }
        for (a, (cmax, omin)) in per_array {
            if omin <= 0 && cmax > 0 {
                let size = model.states[a as usize].size.unwrap_or(0);
                let need = (cmax - omin + 1) as usize;
                let e = min_size.entry(size).or_insert(1);
                *e = (*e).max(need);
            }
        }
        scalar_rows[eq.state as usize].entries = entries;
    }

    let mut loops = Vec::new();
    for (li, lp) in model.loops.clone().iter().enumerate() {
        let mut acc = (0, 0);
        for eq in &lp.equations {
            loop_offsets(&model.arena, eq.rhs, &mut acc);
        }
        let mut rows = Vec::new();
        for eq in &lp.equations {
            if !summed_arrays(&model.arena, eq.rhs).is_empty() {
                return Err(format!(
                    "the indexed equation of `{}` reads a sum over array states; its Jacobian rows would be dense, which is not supported yet",
                    model.states[eq.state as usize].name
                ));
            }
            let mut vars: BTreeSet<Var> = state_vars(&model.arena, eq.rhs).into_iter().collect();
            vars.extend(scalar_state_vars(&model.arena, eq.rhs));
            let mut entries = Vec::new();
            let mut dif = Differentiator::default();
            for v in vars {
                let col = match v {
                    Var::State(s) => Col::Scalar(s),
                    Var::StateElem(a, Index::Loop(k)) => Col::Elem(a, Index::Loop(k)),
                    Var::StateElem(..) => {
                        return Err(format!(
                            "the indexed equation of `{}` reads a fixed array element; the Jacobian of such couplings is not supported yet",
                            model.states[eq.state as usize].name
                        ))
                    }
                    _ => continue,
                };
                let d = dif.diff(&mut model.arena, eq.rhs, v);
                if model.arena.as_const(d) == Some(0.0) {
                    continue;
                }
                entries.push((col, d));
            }
            entries.sort_by_key(|(c, _)| key(c));
            rows.push(Row { state: eq.state, entries });
        }
        rows.sort_by_key(|r| r.state);
        // Boundary rows must not overlap each other nor wrap twice.
        let need = (acc.1 - acc.0 + 1).max(1) as usize;
        let e = min_size.entry(lp.size).or_insert(1);
        *e = (*e).max(need);
        loops.push(LoopRows { lp: li, size: lp.size, cyclic: lp.cyclic, rows, kmin: acc.0, kmax: acc.1 });
    }
    // Sums and dense rows are emitted like loops, with peeled boundary elements where their offsets
    // wrap: those must not overlap either.
    let mut spans: Vec<(u32, ExprId)> = (0..model.arena.n_sums() as u32)
        .map(|k| model.arena.sum_info(k))
        .map(|info| (info.size, info.body))
        .collect();
    // Indexed outputs too.
    spans.extend(model.array_outputs.iter().map(|o| (o.size, o.expr)));
    for r in &scalar_rows {
        for (c, d) in &r.entries {
            if let Col::Range(a) = c {
                spans.push((model.states[*a as usize].size.unwrap_or(0), *d));
            }
        }
    }
    for (size, e) in spans {
        let mut acc = (0, 0);
        loop_offsets(&model.arena, e, &mut acc);
        let need = (acc.1 - acc.0 + 1).max(1) as usize;
        let m = min_size.entry(size).or_insert(1);
        *m = (*m).max(need);
    }
    Ok(Structure { scalar_rows, loops, min_size })
}

/// The state layout at given sizes: the offset of every state (arrays contiguous, after scalars).
pub fn layout(model: &FlatModel, params: &[f64]) -> (Vec<usize>, usize) {
    let mut offsets = Vec::with_capacity(model.states.len());
    let mut off = 0;
    for s in &model.states {
        offsets.push(off);
        off += match s.size {
            None => 1,
            Some(p) => model.size_of(params, p),
        };
    }
    (offsets, off)
}

/// Resolves an element index at row `i` (0-based) of an array of size `n` to a 0-based element.
pub fn resolve(idx: Index, i: usize, n: usize) -> usize {
    match idx {
        Index::Loop(k) => ((i as i64 + k as i64).rem_euclid(n as i64)) as usize,
        Index::Const(c) => (c - 1).rem_euclid(n as i64) as usize,
        Index::End(o) => (n as i64 - 1 + o).rem_euclid(n as i64) as usize,
    }
}

/// The CSR pattern at given parameter values, built by sorting the columns of every row: the
/// reference against which the emitted static ordering is tested.
pub fn csr(model: &FlatModel, st: &Structure, params: &[f64]) -> (Vec<usize>, Vec<usize>) {
    let (offsets, n_states) = layout(model, params);
    let mut rows: Vec<Vec<usize>> = vec![Vec::new(); n_states];
    for r in &st.scalar_rows {
        let row = offsets[r.state as usize];
        for (c, _) in &r.entries {
            match *c {
                Col::Range(a) => {
                    let n = model.size_of(params, model.states[a as usize].size.unwrap_or(0));
                    rows[row].extend((0..n).map(|i| offsets[a as usize] + i));
                }
                _ => rows[row].push(col_of(model, params, &offsets, *c, 0)),
            }
        }
    }
    for lr in &st.loops {
        let n = model.size_of(params, lr.size);
        for r in &lr.rows {
            for i in 0..n {
                let row = offsets[r.state as usize] + i;
                for (c, _) in &r.entries {
                    rows[row].push(col_of(model, params, &offsets, *c, i));
                }
            }
        }
    }
    let mut row_ptr = Vec::with_capacity(n_states + 1);
    let mut col_idx = Vec::new();
    row_ptr.push(0);
    for mut r in rows {
        r.sort_unstable();
        col_idx.extend(r);
        row_ptr.push(col_idx.len());
    }
    (row_ptr, col_idx)
}

pub fn col_of(model: &FlatModel, params: &[f64], offsets: &[usize], c: Col, i: usize) -> usize {
    match c {
        Col::Scalar(s) => offsets[s as usize],
        Col::Elem(a, idx) => {
            let n = model.size_of(params, model.states[a as usize].size.unwrap_or(0));
            offsets[a as usize] + resolve(idx, i, n)
        }
        Col::Range(a) => offsets[a as usize] + i,
    }
}
