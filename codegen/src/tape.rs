//! Linear instruction tapes: fast repeated evaluation of expressions for the interpreter.
//!
//! This module owns [`Tape`]: the nodes reachable from a set of roots, flattened once into a list
//! of instructions in topological order, each writing its own register. Evaluating a tape is a
//! single pass without hashing or recursion, and allocates nothing once the scratch vector has
//! grown. The semantics are exactly those of [`crate::expr::eval`] (same operations, same operand
//! order), so the two agree bit for bit; `Select` evaluates both branches and picks one.

use crate::expr::{apply_func1, apply_func2, pow_f64, truth, Arena, CmpOp, ExprId, Func, IdMap, Node, Var};
use crate::table::TableData;

#[derive(Clone, Debug)]
enum Inst {
    Const(f64),
    /// Index into `Tape::vars`.
    Var(u32),
    Add2(u32, u32),
    /// Start and length in `Tape::args`.
    AddN(u32, u32),
    Mul2(u32, u32),
    MulN(u32, u32),
    Pow(u32, u32),
    F1(Func, u32),
    F2(Func, u32, u32),
    /// A variadic `Min` or `Max`: start and length in `Tape::args`.
    FN(Func, u32, u32),
    Table(u32, u8, u32),
    Cmp(CmpOp, u32, u32),
    And(u32, u32),
    Or(u32, u32),
    Not(u32),
    Select(u32, u32, u32),
}

/// A compiled list of instructions evaluating several expressions at once.
#[derive(Clone, Debug)]
pub struct Tape {
    insts: Vec<Inst>,
    args: Vec<u32>,
    roots: Vec<u32>,
    vars: Vec<Var>,
}

#[inline(always)]
fn b2f(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

impl Tape {
    /// Flattens the DAG reachable from `roots`; output `i` of [`Tape::eval`] is `roots[i]`.
    pub fn new(arena: &Arena, roots: &[ExprId]) -> Tape {
        let order = arena.topo_order(roots);
        let mut reg: IdMap<u32> = IdMap::with_capacity_and_hasher(order.len(), Default::default());
        let mut insts = Vec::with_capacity(order.len());
        let mut args = Vec::new();
        let mut vars = Vec::new();
        for id in order {
            let r = |c: &ExprId| reg.get(c).copied().unwrap_or(0);
            let span = |v: &[ExprId], args: &mut Vec<u32>| {
                let start = args.len() as u32;
                args.extend(v.iter().map(r));
                (start, v.len() as u32)
            };
            let inst = match arena.node(id) {
                Node::Const(b) => Inst::Const(f64::from_bits(*b)),
                Node::Var(v) => {
                    vars.push(*v);
                    Inst::Var(vars.len() as u32 - 1)
                }
                Node::Add(v) => match v.as_slice() {
                    [a, b] => Inst::Add2(r(a), r(b)),
                    _ => {
                        let (s, n) = span(v, &mut args);
                        Inst::AddN(s, n)
                    }
                },
                Node::Mul(v) => match v.as_slice() {
                    [a, b] => Inst::Mul2(r(a), r(b)),
                    _ => {
                        let (s, n) = span(v, &mut args);
                        Inst::MulN(s, n)
                    }
                },
                Node::Pow(a, b) => Inst::Pow(r(a), r(b)),
                Node::Func(f, v) => match (f, v.as_slice()) {
                    (Func::Atan2 | Func::Min | Func::Max, [a, b]) => Inst::F2(*f, r(a), r(b)),
                    (Func::Atan2, _) => Inst::Const(f64::NAN),
                    (Func::Min | Func::Max, _) => {
                        let (s, n) = span(v, &mut args);
                        Inst::FN(*f, s, n)
                    }
                    (_, [a]) => Inst::F1(*f, r(a)),
                    _ => Inst::Const(f64::NAN),
                },
                Node::Table(t, k, a) => Inst::Table(*t, *k, r(a)),
                Node::Cmp(op, a, b) => Inst::Cmp(*op, r(a), r(b)),
                Node::And(a, b) => Inst::And(r(a), r(b)),
                Node::Or(a, b) => Inst::Or(r(a), r(b)),
                Node::Not(a) => Inst::Not(r(a)),
                Node::Select(c, a, b) => Inst::Select(r(c), r(a), r(b)),
            };
            reg.insert(id, insts.len() as u32);
            insts.push(inst);
        }
        let roots = roots.iter().map(|e| reg.get(e).copied().unwrap_or(0)).collect();
        Tape { insts, args, roots, vars }
    }

    /// The number of instructions (distinct nodes).
    pub fn len(&self) -> usize {
        self.insts.len()
    }

    pub fn is_empty(&self) -> bool {
        self.insts.is_empty()
    }

    /// The number of outputs (roots).
    pub fn n_outputs(&self) -> usize {
        self.roots.len()
    }

    /// The distinct variables the tape reads, in the order [`Tape::eval_vars`] expects their values.
    pub fn vars(&self) -> &[Var] {
        &self.vars
    }

    /// Evaluates every root into `out` (extra outputs are left alone, missing ones dropped).
    /// `vars` gives each variable's value (called once per distinct variable), `tables[id]` is table
    /// `id` (NaN for a missing one), and `scratch` holds the registers between calls.
    pub fn eval(
        &self,
        vars: &mut dyn FnMut(Var) -> f64,
        tables: &[TableData],
        scratch: &mut Vec<f64>,
        out: &mut [f64],
    ) {
        self.run(&mut |k| vars(self.vars[k as usize]), tables, scratch, out);
    }

    /// [`Tape::eval`] with the variable values given in the order of [`Tape::vars`] (NaN for
    /// missing ones).
    pub fn eval_vars(&self, values: &[f64], tables: &[TableData], scratch: &mut Vec<f64>, out: &mut [f64]) {
        self.run(&mut |k| values.get(k as usize).copied().unwrap_or(f64::NAN), tables, scratch, out);
    }

    fn run(
        &self,
        var: &mut dyn FnMut(u32) -> f64,
        tables: &[TableData],
        scratch: &mut Vec<f64>,
        out: &mut [f64],
    ) {
        if scratch.len() < self.insts.len() {
            scratch.resize(self.insts.len(), 0.0);
        }
        let r = &mut scratch[..self.insts.len()];
        let args = &self.args;
        for (i, inst) in self.insts.iter().enumerate() {
            let v = match *inst {
                Inst::Const(c) => c,
                Inst::Var(k) => var(k),
                Inst::Add2(a, b) => r[a as usize] + r[b as usize],
                Inst::AddN(s, n) => {
                    let ops = &args[s as usize..(s + n) as usize];
                    match ops.split_first() {
                        Some((&f, rest)) => rest.iter().fold(r[f as usize], |acc, &x| acc + r[x as usize]),
                        None => 0.0,
                    }
                }
                Inst::Mul2(a, b) => r[a as usize] * r[b as usize],
                Inst::MulN(s, n) => {
                    let ops = &args[s as usize..(s + n) as usize];
                    match ops.split_first() {
                        Some((&f, rest)) => rest.iter().fold(r[f as usize], |acc, &x| acc * r[x as usize]),
                        None => 1.0,
                    }
                }
                Inst::Pow(a, b) => pow_f64(r[a as usize], r[b as usize]),
                Inst::F1(f, a) => apply_func1(f, r[a as usize]),
                Inst::F2(f, a, b) => apply_func2(f, r[a as usize], r[b as usize]),
                Inst::FN(f, s, n) => {
                    let ops = &args[s as usize..(s + n) as usize];
                    match ops.split_first() {
                        Some((&first, rest)) => rest.iter().fold(r[first as usize], |acc, &x| {
                            if f == Func::Min {
                                acc.min(r[x as usize])
                            } else {
                                acc.max(r[x as usize])
                            }
                        }),
                        None => f64::NAN,
                    }
                }
                Inst::Table(t, k, a) => match tables.get(t as usize) {
                    Some(data) => data.eval(k, r[a as usize]),
                    None => f64::NAN,
                },
                Inst::Cmp(op, a, b) => b2f(op.apply(r[a as usize], r[b as usize])),
                Inst::And(a, b) => b2f(truth(r[a as usize]) && truth(r[b as usize])),
                Inst::Or(a, b) => b2f(truth(r[a as usize]) || truth(r[b as usize])),
                Inst::Not(a) => b2f(!truth(r[a as usize])),
                Inst::Select(c, a, b) => {
                    if truth(r[c as usize]) {
                        r[a as usize]
                    } else {
                        r[b as usize]
                    }
                }
            };
            r[i] = v;
        }
        for (o, &k) in out.iter_mut().zip(&self.roots) {
            *o = r[k as usize];
        }
    }
}
