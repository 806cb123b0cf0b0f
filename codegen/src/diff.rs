//! Symbolic differentiation of expressions with respect to one variable.
//!
//! This module owns the derivative rules. Differentiation walks the DAG in topological order and
//! memoises the derivative of every node, so shared subexpressions are differentiated once and the
//! cost is linear in the size of the DAG (never in the size of the expanded tree). A
//! [`Differentiator`] keeps its memo across calls, which a Jacobian needs: every row shares nodes
//! with the others.
//!
//! Variables are compared structurally: `StateElem(x, Loop(0))` and `StateElem(x, Const(3))` are
//! different variables, so the caller resolves indices before differentiating. Piecewise
//! constant nodes (`Sign`, comparisons, logic, the condition of a `Select`) have derivative 0, and
//! the derivative of a `Select` selects the derivatives of its branches. `Min` and `Max` become a
//! `Select` on the comparison of their operands (the first operand wins ties).

use std::collections::HashMap;

use crate::expr::{Arena, CmpOp, ExprId, Func, IdMap, IdSet, Node, Var};

/// A differentiator that memoises derivatives across calls, per variable.
///
/// The memo refers to nodes of one arena: use a differentiator with a single arena only.
#[derive(Clone, Debug, Default)]
pub struct Differentiator {
    memos: HashMap<Var, IdMap<ExprId>>,
}

/// The derivative of `e` with respect to `wrt`.
pub fn diff(arena: &mut Arena, e: ExprId, wrt: Var) -> ExprId {
    Differentiator::new().diff(arena, e, wrt)
}

/// The gradient of `e`: its derivative with respect to each variable in `wrts`.
pub fn gradient(arena: &mut Arena, e: ExprId, wrts: &[Var]) -> Vec<ExprId> {
    let mut d = Differentiator::new();
    wrts.iter().map(|&v| d.diff(arena, e, v)).collect()
}

impl Differentiator {
    pub fn new() -> Self {
        Differentiator::default()
    }

    /// Forgets every memoised derivative.
    pub fn clear(&mut self) {
        self.memos.clear();
    }

    /// The derivative of `e` with respect to `wrt`, reusing what earlier calls with the same `wrt`
    /// computed.
    pub fn diff(&mut self, arena: &mut Arena, e: ExprId, wrt: Var) -> ExprId {
        let memo = self.memos.entry(wrt).or_default();
        if let Some(&d) = memo.get(&e) {
            return d;
        }
        let mut seen = IdSet::default();
        let mut order = Vec::new();
        arena.topo_into(&[e], &mut seen, &mut order, &|id| memo.contains_key(&id));
        let zero = arena.constant(0.0);
        for id in order {
            let d = match *arena.node(id) {
                Node::Var(Var::Sum(k)) => self.sum_rule(arena, k, wrt),
                _ => rule(arena, self.memos.entry(wrt).or_default(), id, wrt, zero),
            };
            self.memos.entry(wrt).or_default().insert(id, d);
        }
        self.memos.get(&wrt).and_then(|m| m.get(&e)).copied().unwrap_or(zero)
    }

    /// The derivative of reduction `k`: the reduction of the body's derivative. A variable bound to
    /// a running index means something else inside the body than outside, so the derivative with
    /// respect to one is 0 here; the Jacobian's analysis handles array elements read by sums
    /// itself ([`crate::sparsity`]).
    fn sum_rule(&mut self, arena: &mut Arena, k: u32, wrt: Var) -> ExprId {
        if wrt == Var::Sum(k) {
            return arena.constant(1.0);
        }
        if crate::expr::is_loop_relative(wrt) {
            return arena.constant(0.0);
        }
        let info = arena.sum_info(k);
        let db = self.diff(arena, info.body, wrt);
        arena.sum(info.size, info.cyclic, db)
    }
}

/// The derivative of node `id`, given the derivatives of its operands in `memo`.
fn rule(arena: &mut Arena, memo: &IdMap<ExprId>, id: ExprId, wrt: Var, zero: ExprId) -> ExprId {
    let d = |c: ExprId| memo.get(&c).copied().unwrap_or(zero);
    let node = arena.node(id);
    match node {
        Node::Const(_) => return zero,
        Node::Var(v) => return if *v == wrt { arena.constant(1.0) } else { zero },
        Node::Cmp(..) | Node::And(..) | Node::Or(..) | Node::Not(_) => return zero,
        _ => {}
    }
    // A node none of whose operands depends on `wrt` is constant.
    if node.children().all(|c| d(c) == zero) {
        return zero;
    }
    match node.clone() {
        Node::Const(_) | Node::Var(_) | Node::Cmp(..) | Node::And(..) | Node::Or(..) | Node::Not(_) => zero,
        Node::Add(ts) => {
            let ds: Vec<ExprId> = ts.iter().map(|&t| d(t)).filter(|&x| x != zero).collect();
            arena.add_all(ds)
        }
        Node::Mul(fs) => {
            let mut terms = Vec::new();
            for (i, &f) in fs.iter().enumerate() {
                let df = d(f);
                if df == zero {
                    continue;
                }
                let mut parts: Vec<ExprId> = Vec::with_capacity(fs.len());
                parts.extend(fs.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, &g)| g));
                parts.push(df);
                terms.push(arena.mul_all(parts));
            }
            arena.add_all(terms)
        }
        Node::Pow(u, v) => {
            let (du, dv) = (d(u), d(v));
            let mut terms = Vec::with_capacity(2);
            if du != zero {
                // The term of the base: v*u^(v-1)*u'.
                let m1 = arena.constant(-1.0);
                let vm1 = arena.add(v, m1);
                let p = arena.pow(u, vm1);
                terms.push(arena.mul_all([v, p, du]));
            }
            if dv != zero {
                // The term of the exponent: u^v*ln(u)*v'.
                let l = arena.ln(u);
                terms.push(arena.mul_all([id, l, dv]));
            }
            arena.add_all(terms)
        }
        Node::Func(f, args) => func_rule(arena, &d, id, f, &args, zero),
        Node::Table(t, k, u) => {
            let du = d(u);
            if du == zero || k == u8::MAX {
                return zero;
            }
            let tk = arena.table(t, k + 1, u);
            arena.mul(tk, du)
        }
        Node::Select(c, a, b) => {
            let (da, db) = (d(a), d(b));
            arena.select(c, da, db)
        }
    }
}

fn func_rule(
    arena: &mut Arena,
    d: &dyn Fn(ExprId) -> ExprId,
    id: ExprId,
    f: Func,
    args: &[ExprId],
    zero: ExprId,
) -> ExprId {
    if matches!(f, Func::Min | Func::Max) {
        return min_max_rule(arena, d, f, args, zero);
    }
    if f == Func::Atan2 {
        let (Some(&y), Some(&x)) = (args.first(), args.get(1)) else {
            return zero;
        };
        // The derivative of atan2(y, x) is (x*y' - y*x')/(x^2 + y^2).
        let (dy, dx) = (d(y), d(x));
        let a = arena.mul(x, dy);
        let b = arena.mul(y, dx);
        let num = arena.sub(a, b);
        let x2 = arena.powi(x, 2);
        let y2 = arena.powi(y, 2);
        let den = arena.add(x2, y2);
        return arena.div(num, den);
    }
    let Some(&u) = args.first() else {
        return zero;
    };
    let du = d(u);
    if du == zero {
        return zero;
    }
    let one = arena.constant(1.0);
    // The derivative of f at u; the chain rule multiplies by u' below.
    let outer = match f {
        Func::Sin => arena.cos(u),
        Func::Cos => {
            let s = arena.sin(u);
            arena.neg(s)
        }
        Func::Tan => {
            // The derivative of tan is 1 + tan^2.
            let t2 = arena.powi(id, 2);
            arena.add(one, t2)
        }
        Func::Asin | Func::Acos => {
            // The derivative of asin is 1/sqrt(1 - u^2), that of acos its negative.
            let u2 = arena.powi(u, 2);
            let r = arena.sub(one, u2);
            let s = arena.sqrt(r);
            let inv = arena.powi(s, -1);
            if f == Func::Acos {
                arena.neg(inv)
            } else {
                inv
            }
        }
        Func::Atan => {
            let u2 = arena.powi(u, 2);
            let r = arena.add(one, u2);
            arena.powi(r, -1)
        }
        Func::Sinh => arena.func1(Func::Cosh, u),
        Func::Cosh => arena.func1(Func::Sinh, u),
        Func::Tanh => {
            // The derivative of tanh is 1 - tanh^2.
            let t2 = arena.powi(id, 2);
            arena.sub(one, t2)
        }
        Func::Exp => id,
        Func::Ln => arena.powi(u, -1),
        Func::Log10 => {
            let inv = arena.powi(u, -1);
            let c = arena.constant(1.0 / std::f64::consts::LN_10);
            arena.mul(c, inv)
        }
        Func::Sqrt => {
            // The derivative of sqrt is 1/(2*sqrt(u)).
            let inv = arena.powi(id, -1);
            let h = arena.constant(0.5);
            arena.mul(h, inv)
        }
        Func::Abs => arena.sign(u),
        Func::Sign | Func::Floor => return zero,
        Func::Atan2 | Func::Min | Func::Max => return zero,
    };
    arena.mul(outer, du)
}

/// `min(a1, ..., an)' = if a1 <= min(a2..an) { a1' } else { min(a2..an)' }`, and likewise for
/// `max` with `>=`.
fn min_max_rule(
    arena: &mut Arena,
    d: &dyn Fn(ExprId) -> ExprId,
    f: Func,
    args: &[ExprId],
    zero: ExprId,
) -> ExprId {
    let Some((&last, init)) = args.split_last() else {
        return zero;
    };
    let op = if f == Func::Min { CmpOp::Le } else { CmpOp::Ge };
    let mut m = last;
    let mut dm = d(last);
    for &a in init.iter().rev() {
        let c = arena.cmp(op, a, m);
        let da = d(a);
        dm = arena.select(c, da, dm);
        m = arena.func(f, vec![a, m]);
    }
    dm
}
