//! The run-time evaluator of a flat model.
//!
//! It evaluates the same IR that [`crate::emit()`] turns into Rust, through linear [`Tape`]s, so a
//! model file that was not compiled in can still be simulated, and the tests can use it as an oracle
//! for the generated code. It is slower than generated code but allocation-free per call once the
//! scratch space has grown.
//!
//! Discrete variables live in [`ParamValues::discretes`] beside the parameters, so the right-hand
//! side keeps its signature; [`Interpreted::event_values`] and [`Interpreted::apply_event`] are the
//! event interface a simulator drives (see the generated modules' functions of the same names).

use std::cell::RefCell;

use crate::expr::{ExprId, Var};
use crate::ir::FlatModel;
use crate::sparsity::{self, resolve, Col, Structure};
use crate::table::TableData;
use crate::tape::Tape;

/// Parameter values of an interpreted model: scalars by parameter index, arrays alongside, and
/// the current values of the discrete variables.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamValues {
    pub scalars: Vec<f64>,
    /// For an array parameter, its elements; empty for scalars.
    pub arrays: Vec<Vec<f64>>,
    /// The discrete variables, in the order of `FlatModel::discretes`.
    pub discretes: Vec<f64>,
}

pub struct Interpreted {
    pub model: FlatModel,
    pub structure: Structure,
    tables: Vec<TableData>,
    scalar_rhs: Tape,
    loop_rhs: Vec<Tape>,
    scalar_jac: Tape,
    loop_jac: Vec<Tape>,
    outputs: Tape,
    /// The per-unit bases of the outputs that have one, in output order.
    bases: Tape,
    /// One tape per indexed output, relative to the running element.
    array_outputs: Vec<Tape>,
    inits: Tape,
    loop_inits: Vec<Tape>,
    /// Every event function.
    event_g: Tape,
    /// Per event: its guard (if any) first, then the assigned values.
    event_apply: Vec<Tape>,
    /// The values of the discretes set when a run starts.
    starts: Tape,
    scratch: RefCell<(Vec<f64>, Vec<f64>)>,
    /// The body of every sum of the arena, by sum id.
    sum_tapes: Vec<Tape>,
    /// The sums each group of tapes needs, in evaluation order.
    sums_rhs: Vec<u32>,
    sums_jac: Vec<u32>,
    sums_outputs: Vec<u32>,
    /// The sums each indexed output needs.
    sums_array_outputs: Vec<Vec<u32>>,
    sums_inits: Vec<u32>,
    sums_events: Vec<u32>,
    /// The dense scalar-row entries (`Col::Range`): row state, array state, and the tape of each
    /// one's value relative to the running element.
    range_jac: Vec<(u32, u32, Tape)>,
    /// The values of the sums, by sum id.
    sum_values: RefCell<Vec<f64>>,
}

struct Env<'a> {
    model: &'a FlatModel,
    offsets: &'a [usize],
    t: f64,
    x: &'a [f64],
    u: &'a [f64],
    p: &'a ParamValues,
    i: usize,
    n: usize,
    sums: &'a [f64],
}

impl Env<'_> {
    fn get(&self, v: Var) -> f64 {
        match v {
            Var::Time => self.t,
            Var::Param(k) => self.p.scalars[k as usize],
            Var::ParamElem(k, idx) => {
                let arr = &self.p.arrays[k as usize];
                if arr.is_empty() {
                    return f64::NAN;
                }
                arr[resolve(idx, self.i, arr.len())]
            }
            Var::Input(k) => self.u.get(k as usize).copied().unwrap_or(f64::NAN),
            Var::State(s) => self.x[self.offsets[s as usize]],
            Var::StateElem(s, idx) => {
                let size = self.model.states[s as usize].size.unwrap_or(0);
                let n = self.model.size_of(&self.p.scalars, size);
                self.x[self.offsets[s as usize] + resolve(idx, self.i, n)]
            }
            Var::LoopIndex => (self.i + 1) as f64,
            Var::LoopIndexAt(k) => (resolve(crate::expr::Index::Loop(k), self.i, self.n.max(1)) + 1) as f64,
            Var::Sym(_) => f64::NAN,
            Var::Discrete(d) => self.p.discretes.get(d as usize).copied().unwrap_or(f64::NAN),
            Var::Sum(k) => self.sums.get(k as usize).copied().unwrap_or(f64::NAN),
        }
    }
}

impl Interpreted {
    pub fn new(mut model: FlatModel) -> Result<Self, String> {
        let structure = sparsity::analyse(&mut model)?;
        let arena = &model.arena;
        let scalar_rhs = Tape::new(arena, &model.equations.iter().map(|e| e.rhs).collect::<Vec<_>>());
        let loop_rhs = model
            .loops
            .iter()
            .map(|l| Tape::new(arena, &l.equations.iter().map(|e| e.rhs).collect::<Vec<_>>()))
            .collect();
        let scalar_jac = Tape::new(
            arena,
            &structure
                .scalar_rows
                .iter()
                .flat_map(|r| r.entries.iter().filter(|e| !matches!(e.0, Col::Range(_))).map(|e| e.1))
                .collect::<Vec<ExprId>>(),
        );
        let range_jac: Vec<(u32, u32, Tape)> = structure
            .scalar_rows
            .iter()
            .flat_map(|r| {
                r.entries.iter().filter_map(move |e| match e.0 {
                    Col::Range(a) => Some((r.state, a, e.1)),
                    _ => None,
                })
            })
            .map(|(s, a, e)| (s, a, Tape::new(arena, &[e])))
            .collect();
        let sum_tapes =
            (0..arena.n_sums() as u32).map(|k| Tape::new(arena, &[arena.sum_info(k).body])).collect();
        let all = |roots: Vec<ExprId>| arena.sums_needed(&roots);
        let sums_rhs = all(model
            .equations
            .iter()
            .chain(model.loops.iter().flat_map(|l| l.equations.iter()))
            .map(|e| e.rhs)
            .collect());
        let sums_jac = all(structure
            .scalar_rows
            .iter()
            .chain(structure.loops.iter().flat_map(|l| l.rows.iter()))
            .flat_map(|r| r.entries.iter().map(|e| e.1))
            .collect());
        let sums_outputs = all(model.outputs.iter().map(|o| o.expr).collect());
        let sums_array_outputs = model.array_outputs.iter().map(|o| arena.sums_needed(&[o.expr])).collect();
        let sums_inits = all(model
            .inits
            .iter()
            .chain(model.loops.iter().flat_map(|l| l.inits.iter()))
            .map(|e| e.rhs)
            .collect());
        let sums_events = all(model
            .events
            .iter()
            .flat_map(|e| std::iter::once(e.g).chain(e.guard).chain(e.assigns.iter().map(|a| a.1)))
            .chain(model.starts.iter().map(|s| s.1))
            .collect());
        let loop_jac = structure
            .loops
            .iter()
            .map(|lr| {
                Tape::new(
                    arena,
                    &lr.rows.iter().flat_map(|r| r.entries.iter().map(|e| e.1)).collect::<Vec<_>>(),
                )
            })
            .collect();
        let outputs = Tape::new(arena, &model.outputs.iter().map(|o| o.expr).collect::<Vec<_>>());
        let bases = Tape::new(arena, &model.outputs.iter().filter_map(|o| o.base).collect::<Vec<_>>());
        let array_outputs = model.array_outputs.iter().map(|o| Tape::new(arena, &[o.expr])).collect();
        let inits = Tape::new(arena, &model.inits.iter().map(|o| o.rhs).collect::<Vec<_>>());
        let loop_inits = model
            .loops
            .iter()
            .map(|l| Tape::new(arena, &l.inits.iter().map(|e| e.rhs).collect::<Vec<_>>()))
            .collect();
        let tables = model.tables.iter().map(|t| t.data.clone()).collect();
        let event_g = Tape::new(arena, &model.events.iter().map(|e| e.g).collect::<Vec<_>>());
        let event_apply = model
            .events
            .iter()
            .map(|e| {
                Tape::new(
                    arena,
                    &e.guard.iter().copied().chain(e.assigns.iter().map(|a| a.1)).collect::<Vec<_>>(),
                )
            })
            .collect();
        let starts = Tape::new(arena, &model.starts.iter().map(|s| s.1).collect::<Vec<_>>());
        Ok(Interpreted {
            model,
            structure,
            tables,
            scalar_rhs,
            loop_rhs,
            scalar_jac,
            loop_jac,
            outputs,
            bases,
            array_outputs,
            inits,
            loop_inits,
            event_g,
            event_apply,
            starts,
            scratch: RefCell::new((Vec::new(), Vec::new())),
            sum_tapes,
            sums_rhs,
            sums_jac,
            sums_outputs,
            sums_array_outputs,
            sums_inits,
            sums_events,
            range_jac,
            sum_values: RefCell::new(Vec::new()),
        })
    }

    pub fn default_params(&self) -> ParamValues {
        let scalars: Vec<f64> = self.model.params.iter().map(|p| p.default).collect();
        let arrays = self
            .model
            .params
            .iter()
            .map(|p| match p.size {
                Some(s) => vec![p.default; scalars[s as usize].max(0.0) as usize],
                None => Vec::new(),
            })
            .collect();
        let discretes = self.model.discretes.iter().map(|d| d.init).collect();
        ParamValues { scalars, arrays, discretes }
    }

    /// Sets a parameter or a discrete variable by name; `index` is 1-based for an array element,
    /// `None` sets all elements.
    pub fn set_param(
        &self,
        pv: &mut ParamValues,
        name: &str,
        index: Option<usize>,
        value: f64,
    ) -> Result<(), String> {
        if let Some(d) = self.model.discretes.iter().position(|d| d.name == name) {
            if index.is_some() {
                return Err(format!("`{name}` is not an array"));
            }
            pv.discretes[d] = value;
            return Ok(());
        }
        let Some(k) = self.model.params.iter().position(|p| p.name == name) else {
            return Err(format!("`{}` has no parameter `{}`", self.model.name, name));
        };
        let info = &self.model.params[k];
        if !info.derived.is_empty() {
            let derived: Vec<&str> = info.derived.iter().map(String::as_str).collect();
            return Err(afc_runtime::structural_error(&self.model.name, name, value, &derived));
        }
        match (info.size, index) {
            (Some(_), None) => pv.arrays[k].iter_mut().for_each(|v| *v = value),
            (Some(_), Some(i)) => {
                let len = pv.arrays[k].len();
                if i < 1 || i > len {
                    return Err(format!("index {i} of `{name}` is outside 1..{len}"));
                }
                pv.arrays[k][i - 1] = value;
            }
            (None, Some(_)) => return Err(format!("`{name}` is not an array")),
            (None, None) => {
                if info.is_size {
                    afc_runtime::check_size(name, value)?;
                }
                pv.scalars[k] = value;
                for (j, p) in self.model.params.iter().enumerate() {
                    if p.size == Some(k as u32) {
                        pv.arrays[j].resize(value as usize, p.default);
                    }
                }
            }
        }
        Ok(())
    }

    /// Reads a parameter or a discrete variable by name; `index` is 1-based for an array element.
    pub fn get_param(&self, pv: &ParamValues, name: &str, index: Option<usize>) -> Option<f64> {
        if let Some(d) = self.model.discretes.iter().position(|d| d.name == name) {
            return if index.is_none() { pv.discretes.get(d).copied() } else { None };
        }
        let k = self.model.params.iter().position(|p| p.name == name)?;
        match (self.model.params[k].size, index) {
            (None, None) => pv.scalars.get(k).copied(),
            (Some(_), Some(i)) => i.checked_sub(1).and_then(|i| pv.arrays[k].get(i).copied()),
            _ => None,
        }
    }

    pub fn validate(&self, pv: &ParamValues) -> Result<(), String> {
        for (&size, &min) in &self.structure.min_size {
            let v = pv.scalars[size as usize];
            if !(v >= min as f64 && v.fract() == 0.0) {
                return Err(format!(
                    "`{}` must be an integer of at least {}, not {}",
                    self.model.params[size as usize].name, min, v
                ));
            }
        }
        for (k, p) in self.model.params.iter().enumerate() {
            let Some(range) = p.range else { continue };
            let values =
                if p.size.is_some() { &pv.arrays[k][..] } else { std::slice::from_ref(&pv.scalars[k]) };
            let origin = p.origin.to_string();
            for &v in values {
                afc_runtime::check_range(&p.name, v, range, &origin)?;
            }
        }
        Ok(())
    }

    pub fn layout(&self, pv: &ParamValues) -> (Vec<usize>, usize) {
        sparsity::layout(&self.model, &pv.scalars)
    }

    pub fn n_states(&self, pv: &ParamValues) -> usize {
        self.layout(pv).1
    }

    fn env<'a>(
        &'a self,
        offsets: &'a [usize],
        t: f64,
        x: &'a [f64],
        u: &'a [f64],
        p: &'a ParamValues,
        sums: &'a [f64],
    ) -> Env<'a> {
        Env { model: &self.model, offsets, t, x, u, p, i: 0, n: 0, sums }
    }

    /// Evaluates the sums `needed` (in that order) into `sums`, each as a loop over its range in
    /// increasing element order, as the generated code does.
    #[allow(clippy::too_many_arguments)]
    fn eval_sums(
        &self,
        needed: &[u32],
        offsets: &[usize],
        t: f64,
        x: &[f64],
        u: &[f64],
        p: &ParamValues,
        regs: &mut Vec<f64>,
        sums: &mut Vec<f64>,
    ) {
        if sums.len() < self.sum_tapes.len() {
            sums.resize(self.sum_tapes.len(), f64::NAN);
        }
        for &k in needed {
            let info = self.model.arena.sum_info(k);
            let n = self.model.size_of(&p.scalars, info.size);
            let mut acc = 0.0;
            {
                let mut env = self.env(offsets, t, x, u, p, sums);
                env.n = n;
                let mut out = [0.0];
                for i in 0..n {
                    env.i = i;
                    self.sum_tapes[k as usize].eval(&mut |v| env.get(v), &self.tables, regs, &mut out);
                    acc += out[0];
                }
            }
            sums[k as usize] = acc;
        }
    }

    pub fn rhs(&self, t: f64, x: &[f64], u: &[f64], p: &ParamValues, dx: &mut [f64]) {
        let (offsets, _) = self.layout(p);
        let mut scratch = self.scratch.borrow_mut();
        let (regs, out) = &mut *scratch;
        let mut sums = self.sum_values.borrow_mut();
        self.eval_sums(&self.sums_rhs, &offsets, t, x, u, p, regs, &mut sums);
        let mut env = self.env(&offsets, t, x, u, p, &sums);
        out.resize(self.model.equations.len(), 0.0);
        self.scalar_rhs.eval(&mut |v| env.get(v), &self.tables, regs, out);
        for (eq, v) in self.model.equations.iter().zip(out.iter()) {
            dx[offsets[eq.state as usize]] = *v;
        }
        for (lp, tape) in self.model.loops.iter().zip(&self.loop_rhs) {
            let n = self.model.size_of(&p.scalars, lp.size);
            out.resize(lp.equations.len(), 0.0);
            for i in 0..n {
                env.i = i;
                env.n = n;
                tape.eval(&mut |v| env.get(v), &self.tables, regs, out);
                for (eq, v) in lp.equations.iter().zip(out.iter()) {
                    dx[offsets[eq.state as usize] + i] = *v;
                }
            }
        }
    }

    pub fn jacobian_pattern(&self, p: &ParamValues) -> (Vec<usize>, Vec<usize>) {
        sparsity::csr(&self.model, &self.structure, &p.scalars)
    }

    /// The Jacobian's values in the CSR order of [`Self::jacobian_pattern`].
    pub fn jacobian(&self, t: f64, x: &[f64], u: &[f64], p: &ParamValues, values: &mut [f64]) {
        let (offsets, _) = self.layout(p);
        let (row_ptr, col_idx) = self.jacobian_pattern(p);
        values.iter_mut().for_each(|v| *v = 0.0);
        let place = |values: &mut [f64], row: usize, col: usize, v: f64| {
            let cols = &col_idx[row_ptr[row]..row_ptr[row + 1]];
            if let Ok(k) = cols.binary_search(&col) {
                values[row_ptr[row] + k] += v;
            }
        };
        let mut scratch = self.scratch.borrow_mut();
        let (regs, out) = &mut *scratch;
        let mut sums = self.sum_values.borrow_mut();
        self.eval_sums(&self.sums_jac, &offsets, t, x, u, p, regs, &mut sums);
        let mut env = self.env(&offsets, t, x, u, p, &sums);
        let n_entries: usize = self.structure.scalar_rows.iter().map(|r| r.entries.len()).sum();
        out.resize(n_entries, 0.0);
        self.scalar_jac.eval(&mut |v| env.get(v), &self.tables, regs, out);
        let mut k = 0;
        for r in &self.structure.scalar_rows {
            let row = offsets[r.state as usize];
            for (c, _) in &r.entries {
                if let Col::Range(_) = c {
                    continue;
                }
                let col = sparsity::col_of(&self.model, &p.scalars, &offsets, *c, 0);
                place(values, row, col, out[k]);
                k += 1;
            }
        }
        // Dense entries of scalar rows that read arrays through sums: one value per element.
        for (state, a, tape) in &self.range_jac {
            let row = offsets[*state as usize];
            let n = self.model.size_of(&p.scalars, self.model.states[*a as usize].size.unwrap_or(0));
            let mut one = [0.0];
            env.n = n;
            for i in 0..n {
                env.i = i;
                tape.eval(&mut |v| env.get(v), &self.tables, regs, &mut one);
                place(values, row, offsets[*a as usize] + i, one[0]);
            }
        }
        for (lr, tape) in self.structure.loops.iter().zip(&self.loop_jac) {
            let n = self.model.size_of(&p.scalars, lr.size);
            let n_entries: usize = lr.rows.iter().map(|r| r.entries.len()).sum();
            out.resize(n_entries, 0.0);
            for i in 0..n {
                env.i = i;
                env.n = n;
                tape.eval(&mut |v| env.get(v), &self.tables, regs, out);
                let mut k = 0;
                for r in &lr.rows {
                    let row = offsets[r.state as usize] + i;
                    for (c, _) in &r.entries {
                        let col = sparsity::col_of(&self.model, &p.scalars, &offsets, *c, i);
                        place(values, row, col, out[k]);
                        k += 1;
                    }
                }
            }
        }
    }

    pub fn outputs(&self, t: f64, x: &[f64], u: &[f64], p: &ParamValues, y: &mut [f64]) {
        let (offsets, _) = self.layout(p);
        let mut scratch = self.scratch.borrow_mut();
        let (regs, _) = &mut *scratch;
        let mut sums = self.sum_values.borrow_mut();
        self.eval_sums(&self.sums_outputs, &offsets, t, x, u, p, regs, &mut sums);
        let env = self.env(&offsets, t, x, u, p, &sums);
        self.outputs.eval(&mut |v| env.get(v), &self.tables, regs, y);
    }

    /// The per-unit base of every output at these parameters, `None` for an output without one.
    pub fn output_bases(&self, p: &ParamValues) -> Vec<Option<f64>> {
        let (offsets, n) = self.layout(p);
        let zeros = vec![0.0; n];
        let mut scratch = self.scratch.borrow_mut();
        let (regs, out) = &mut *scratch;
        let sums = self.sum_values.borrow();
        let env = self.env(&offsets, 0.0, &zeros, &[], p, &sums);
        out.resize(self.model.outputs.iter().filter(|o| o.base.is_some()).count(), 0.0);
        self.bases.eval(&mut |v| env.get(v), &self.tables, regs, out);
        let mut values = out.iter();
        self.model.outputs.iter().map(|o| o.base.and_then(|_| values.next().copied())).collect()
    }

    /// The number of elements of indexed output `k` at these parameters (its size parameter).
    /// Panics if there is no indexed output `k`.
    pub fn array_output_len(&self, k: usize, p: &ParamValues) -> usize {
        self.model.size_of(&p.scalars, self.model.array_outputs[k].size)
    }

    /// Writes every element of indexed output `k` into `y[..array_output_len(k, p)]`, element `i`
    /// (0-based) at `y[i]`, in increasing element order as the generated code does. Panics if
    /// there is no indexed output `k` or `y` is too short.
    pub fn array_output(&self, k: usize, t: f64, x: &[f64], u: &[f64], p: &ParamValues, y: &mut [f64]) {
        let n = self.array_output_len(k, p);
        assert!(
            y.len() >= n,
            "indexed output `{}` has {n} elements, but `y` has room for {}",
            self.model.array_outputs[k].name,
            y.len()
        );
        let (offsets, _) = self.layout(p);
        let mut scratch = self.scratch.borrow_mut();
        let (regs, _) = &mut *scratch;
        let mut sums = self.sum_values.borrow_mut();
        self.eval_sums(&self.sums_array_outputs[k], &offsets, t, x, u, p, regs, &mut sums);
        let mut env = self.env(&offsets, t, x, u, p, &sums);
        env.n = n;
        let mut one = [0.0];
        for (i, yi) in y.iter_mut().take(n).enumerate() {
            env.i = i;
            self.array_outputs[k].eval(&mut |v| env.get(v), &self.tables, regs, &mut one);
            *yi = one[0];
        }
    }

    pub fn initial_state(&self, p: &ParamValues, x: &mut [f64]) {
        let (offsets, _) = self.layout(p);
        x.iter_mut().for_each(|v| *v = 0.0);
        let zeros = vec![0.0; x.len()];
        let mut scratch = self.scratch.borrow_mut();
        let (regs, out) = &mut *scratch;
        let mut sums = self.sum_values.borrow_mut();
        self.eval_sums(&self.sums_inits, &offsets, 0.0, &zeros, &[], p, regs, &mut sums);
        let mut env = self.env(&offsets, 0.0, &zeros, &[], p, &sums);
        out.resize(self.model.inits.len(), 0.0);
        self.inits.eval(&mut |v| env.get(v), &self.tables, regs, out);
        for (eq, v) in self.model.inits.iter().zip(out.iter()) {
            x[offsets[eq.state as usize]] = *v;
        }
        for (lp, tape) in self.model.loops.iter().zip(&self.loop_inits) {
            let n = self.model.size_of(&p.scalars, lp.size);
            out.resize(lp.inits.len(), 0.0);
            for i in 0..n {
                env.i = i;
                env.n = n;
                tape.eval(&mut |v| env.get(v), &self.tables, regs, out);
                for (eq, v) in lp.inits.iter().zip(out.iter()) {
                    x[offsets[eq.state as usize] + i] = *v;
                }
            }
        }
    }

    /// Number of events.
    pub fn n_events(&self) -> usize {
        self.model.events.len()
    }

    /// The events' descriptions, in event order.
    pub fn events(&self) -> Vec<&str> {
        self.model.events.iter().map(|e| e.description.as_str()).collect()
    }

    /// The event functions: event `k` fires when `g[k]` crosses from below zero to zero or above.
    pub fn event_values(&self, t: f64, x: &[f64], u: &[f64], p: &ParamValues, g: &mut [f64]) {
        let (offsets, _) = self.layout(p);
        let mut scratch = self.scratch.borrow_mut();
        let (regs, _) = &mut *scratch;
        let mut sums = self.sum_values.borrow_mut();
        self.eval_sums(&self.sums_events, &offsets, t, x, u, p, regs, &mut sums);
        let env = self.env(&offsets, t, x, u, p, &sums);
        self.event_g.eval(&mut |v| env.get(v), &self.tables, regs, g);
    }

    /// Applies event `k` at `(t, x, u)`: if its guard holds, evaluates every assigned value, then
    /// assigns them to the discrete variables in `p`.
    ///
    /// Panics if there is no event `k`.
    pub fn apply_event(&self, k: usize, t: f64, x: &[f64], u: &[f64], p: &mut ParamValues) {
        let event = &self.model.events[k];
        let (offsets, _) = self.layout(p);
        let mut scratch = self.scratch.borrow_mut();
        let (regs, out) = &mut *scratch;
        let guarded = usize::from(event.guard.is_some());
        out.resize(guarded + event.assigns.len(), 0.0);
        {
            let mut sums = self.sum_values.borrow_mut();
            self.eval_sums(&self.sums_events, &offsets, t, x, u, p, regs, &mut sums);
            let env = self.env(&offsets, t, x, u, p, &sums);
            self.event_apply[k].eval(&mut |v| env.get(v), &self.tables, regs, out);
        }
        if guarded == 1 && !crate::expr::truth(out[0]) {
            return;
        }
        for ((d, _), v) in event.assigns.iter().zip(&out[guarded..]) {
            p.discretes[*d as usize] = *v;
        }
    }

    /// Sets every discrete variable to its initial value.
    pub fn reset_discretes(&self, p: &mut ParamValues) {
        p.discretes.clear();
        p.discretes.extend(self.model.discretes.iter().map(|d| d.init));
    }

    /// Starts a run at `(t, x, u)`: resets the discrete variables, then starts the timer of every
    /// `held(COND, DURATION)` whose condition already holds.
    pub fn init_events(&self, t: f64, x: &[f64], u: &[f64], p: &mut ParamValues) {
        self.reset_discretes(p);
        if self.model.starts.is_empty() {
            return;
        }
        let (offsets, _) = self.layout(p);
        let mut scratch = self.scratch.borrow_mut();
        let (regs, out) = &mut *scratch;
        out.resize(self.model.starts.len(), 0.0);
        {
            let mut sums = self.sum_values.borrow_mut();
            self.eval_sums(&self.sums_events, &offsets, t, x, u, p, regs, &mut sums);
            let env = self.env(&offsets, t, x, u, p, &sums);
            self.starts.eval(&mut |v| env.get(v), &self.tables, regs, out);
        }
        for ((d, _), v) in self.model.starts.iter().zip(out.iter()) {
            p.discretes[*d as usize] = *v;
        }
    }
}
