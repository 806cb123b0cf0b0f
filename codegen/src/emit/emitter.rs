//! The emission of expressions: [`Emitter`] turns DAG nodes into Rust expressions at one row of a
//! loop (or outside loops), binding shared nodes to locals.

use std::collections::{HashMap, HashSet};

use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote};

use super::context::{Ctx, Row};
use crate::expr::{float_literal_tokens, Arena, CmpOp, ExprId, Func, Node, Var};

/// Emits expressions, binding shared nodes to locals.
pub(super) struct Emitter<'a, 'm> {
    arena: &'a Arena,
    ctx: &'a Ctx<'m>,
    /// Nodes already bound to a local, and the local.
    pub(super) bound: HashMap<ExprId, Ident>,
    counter: usize,
    pub(super) row: Row,
    /// Nodes that must be bound to a local wherever they are emitted (values carried to the next row).
    pub(super) force: HashSet<ExprId>,
    /// The size parameter and offset range of the loop being emitted.
    pub(super) loop_size: u32,
    pub(super) kmin: i32,
    pub(super) kmax: i32,
    /// Inside a loop: products and sums that mix loop-variant and invariant operands, with the local
    /// holding the invariant part (computed once before the loop) and the variant operands.
    pub(super) groups: HashMap<ExprId, (Ident, Vec<ExprId>)>,
}

/// Constants and variables: never bound to a local.
pub(super) fn is_leaf(n: &Node) -> bool {
    matches!(n, Node::Const(_) | Node::Var(_))
}

impl<'a, 'm> Emitter<'a, 'm> {
    pub(super) fn new(arena: &'a Arena, ctx: &'a Ctx<'m>) -> Self {
        Emitter {
            arena,
            ctx,
            bound: HashMap::new(),
            counter: 0,
            row: Row::None,
            force: HashSet::new(),
            loop_size: 0,
            kmin: 0,
            kmax: 0,
            groups: HashMap::new(),
        }
    }

    /// Splits every product and sum under `roots` that mixes loop-variant operands with two or more
    /// invariant ones (or with an invariant divisor) into a local for the invariant part, computed
    /// before the loop, and the variant rest: `g*grad*M[i]*d[i]/sqrt(1 + grad^2)` becomes
    /// `h*M[i]*d[i]` with `h` hoisted. The simplifier flattens products, so without this the
    /// invariant factors would be multiplied (and divided) again at every element. The value changes
    /// only by rounding (the operands are regrouped). Returns the `let`s of the invariant parts.
    pub(super) fn group_invariants(
        &mut self,
        roots: &[ExprId],
        variant: &HashSet<ExprId>,
    ) -> Vec<TokenStream> {
        let mut out = Vec::new();
        let mut made: HashMap<(bool, Vec<ExprId>), Ident> = HashMap::new();
        for e in self.arena.topo_order(roots) {
            if !variant.contains(&e) || self.bound.contains_key(&e) {
                continue;
            }
            let (is_mul, ops) = match self.arena.node(e) {
                Node::Mul(v) => (true, v.clone()),
                Node::Add(v) => (false, v.clone()),
                _ => continue,
            };
            let minus_one = |f: ExprId| self.arena.as_const(f) == Some(-1.0);
            let (inv, var): (Vec<ExprId>, Vec<ExprId>) =
                ops.iter().partition(|f| !(variant.contains(f) || is_mul && minus_one(**f)));
            let divides = is_mul
                && inv.iter().any(|&f| matches!(self.arena.node(f), Node::Pow(_, ex) if self.arena.as_const(*ex).is_some_and(|k| k < 0.0)));
            if var.is_empty() || !(inv.len() >= 2 || divides) {
                continue;
            }
            let key = (is_mul, inv.clone());
            let name = match made.get(&key) {
                Some(n) => n.clone(),
                None => {
                    let name = format_ident!("h{}", self.counter);
                    self.counter += 1;
                    let value = if is_mul { self.product(None, &inv) } else { self.sum(None, &inv) };
                    out.push(quote!(let #name = #value;));
                    made.insert(key, name.clone());
                    name
                }
            };
            self.groups.insert(e, (name, var));
        }
        out
    }

    /// A product of `factors` (negative integer powers as divisors), times the local `lead` if given.
    fn product(&self, lead: Option<&Ident>, factors: &[ExprId]) -> TokenStream {
        let mut num: Vec<TokenStream> = lead.iter().map(|n| quote!(#n)).collect();
        let mut den = Vec::new();
        let mut sign = false;
        for &f in factors {
            match self.arena.node(f) {
                Node::Const(b) if f64::from_bits(*b) == -1.0 => sign = !sign,
                Node::Pow(base, ex)
                    if !self.bound.contains_key(&f)
                        && self.arena.as_const(*ex).is_some_and(|k| k < 0.0 && k.fract() == 0.0) =>
                {
                    let k = -self.arena.as_const(*ex).unwrap_or(-1.0);
                    den.push(self.power(*base, k));
                }
                _ => num.push(self.expr(f)),
            }
        }
        let n = match num.len() {
            0 => quote!(1.0),
            _ => {
                let first = num.remove(0);
                quote!(#first #(* #num)*)
            }
        };
        let body = if den.is_empty() {
            quote!((#n))
        } else {
            let first = den.remove(0);
            quote!((#n / (#first #(* #den)*)))
        };
        if sign {
            quote!((-#body))
        } else {
            body
        }
    }

    /// A sum of `terms` (negated terms subtracted), plus the local `lead` if given.
    fn sum(&self, lead: Option<&Ident>, terms: &[ExprId]) -> TokenStream {
        let mut pos: Vec<TokenStream> = lead.iter().map(|n| quote!(#n)).collect();
        let mut neg = Vec::new();
        for &t in terms {
            match self.negated(t) {
                Some(inner) => neg.push(inner),
                None => pos.push(self.expr(t)),
            }
        }
        let first = if pos.is_empty() { quote!(0.0) } else { pos.remove(0) };
        quote!((#first #(+ #pos)* #(- #neg)*))
    }

    /// Binds every non-leaf node used more than once under `roots` (and not yet bound) to a local,
    /// in dependency order; `keep` selects which nodes may be bound here.
    pub(super) fn bind_shared(
        &mut self,
        roots: &[ExprId],
        keep: &dyn Fn(ExprId) -> bool,
        force: &HashSet<ExprId>,
    ) -> Vec<TokenStream> {
        let order = self.arena.topo_order(roots);
        let counts = self.arena.use_counts(roots);
        let mut out = Vec::new();
        for e in order {
            if self.bound.contains_key(&e) || is_leaf(self.arena.node(e)) || !keep(e) {
                continue;
            }
            let uses = counts.get(&e).copied().unwrap_or(0);
            if uses > 1 || force.contains(&e) || self.force.contains(&e) {
                let name = format_ident!("t{}", self.counter);
                self.counter += 1;
                let value = self.expr(e);
                out.push(quote!(let #name = #value;));
                self.bound.insert(e, name);
            }
        }
        out
    }

    /// The Rust `bool` expression of the condition `e`.
    pub(super) fn cond(&self, e: ExprId) -> TokenStream {
        if let Some(n) = self.bound.get(&e) {
            return quote!((#n != 0.0));
        }
        match self.arena.node(e) {
            Node::Cmp(op, a, b) if self.interior_cmp(*op, *a, *b).is_some() => {
                let v = self.interior_cmp(*op, *a, *b).unwrap_or(false);
                quote!(#v)
            }
            Node::Cmp(op, a, b) => {
                let (a, b) = (self.expr(*a), self.expr(*b));
                match op {
                    CmpOp::Lt => quote!((#a < #b)),
                    CmpOp::Le => quote!((#a <= #b)),
                    CmpOp::Gt => quote!((#a > #b)),
                    CmpOp::Ge => quote!((#a >= #b)),
                    CmpOp::Eq => quote!((#a == #b)),
                    CmpOp::Ne => quote!((#a != #b)),
                }
            }
            Node::And(a, b) => {
                let (a, b) = (self.cond(*a), self.cond(*b));
                quote!((#a && #b))
            }
            Node::Or(a, b) => {
                let (a, b) = (self.cond(*a), self.cond(*b));
                quote!((#a || #b))
            }
            Node::Not(a) => {
                let a = self.cond(*a);
                quote!((!#a))
            }
            _ => {
                let v = self.expr(e);
                quote!((#v != 0.0))
            }
        }
    }

    /// On interior rows the running element number `i + k + 1` lies in `[k - kmin + 1, n - kmax + k]`,
    /// so a comparison of it with the loop size or a constant may be decided at build time: this is
    /// what removes the loop-closure test `i == n` from the interior of a cyclic loop.
    fn interior_cmp(&self, op: CmpOp, a: ExprId, b: ExprId) -> Option<bool> {
        if !matches!(self.row, Row::Interior | Row::Block) {
            return None;
        }
        let (k, other, op) = match (self.arena.node(a), self.arena.node(b)) {
            (Node::Var(Var::LoopIndexAt(k)), _) => (*k, b, op),
            (_, Node::Var(Var::LoopIndexAt(k))) => (*k, a, op.swap()),
            _ => return None,
        };
        let lo = (k - self.kmin + 1) as i64;
        // The interval as offsets from n (upper) or as constants (lower).
        match self.arena.node(other) {
            Node::Var(Var::Param(p)) if *p == self.loop_size => {
                // v - n lies in [lo - n, -(kmax - k)]; only the upper end is known without n.
                let gap = (self.kmax - k) as i64;
                if gap <= 0 {
                    return None;
                }
                Some(match op {
                    CmpOp::Eq | CmpOp::Gt | CmpOp::Ge => false,
                    CmpOp::Ne | CmpOp::Lt | CmpOp::Le => true,
                })
            }
            Node::Const(bits) => {
                let c = f64::from_bits(*bits);
                if c < lo as f64 {
                    Some(match op {
                        CmpOp::Eq | CmpOp::Lt | CmpOp::Le => false,
                        CmpOp::Ne | CmpOp::Gt | CmpOp::Ge => true,
                    })
                } else {
                    None
                }
            }
            _ => None,
        }
    }

    /// The Rust `f64` expression of `e` at the current row.
    pub(super) fn expr(&self, e: ExprId) -> TokenStream {
        if let Some(n) = self.bound.get(&e) {
            return quote!(#n);
        }
        match self.arena.node(e) {
            Node::Const(bits) => float_literal_tokens(f64::from_bits(*bits)),
            Node::Var(v) => self.ctx.var(*v, self.row, self.loop_size),
            Node::Add(terms) => match self.groups.get(&e) {
                Some((h, rest)) => self.sum(Some(h), rest),
                None => self.sum(None, terms),
            },
            Node::Mul(factors) => match self.groups.get(&e) {
                Some((h, rest)) => self.product(Some(h), rest),
                None => self.product(None, factors),
            },
            Node::Pow(b, ex) => match self.arena.as_const(*ex) {
                Some(k) => self.power(*b, k),
                None => {
                    let (b, ex) = (self.expr(*b), self.expr(*ex));
                    quote!(#b.powf(#ex))
                }
            },
            Node::Func(f, args) => {
                let a: Vec<TokenStream> = args.iter().map(|&x| self.expr(x)).collect();
                let x = &a[0];
                match f {
                    Func::Sin => quote!(#x.sin()),
                    Func::Cos => quote!(#x.cos()),
                    Func::Tan => quote!(#x.tan()),
                    Func::Asin => quote!(#x.asin()),
                    Func::Acos => quote!(#x.acos()),
                    Func::Atan => quote!(#x.atan()),
                    Func::Atan2 => {
                        let y = &a[1];
                        quote!(#x.atan2(#y))
                    }
                    Func::Sinh => quote!(#x.sinh()),
                    Func::Cosh => quote!(#x.cosh()),
                    Func::Tanh => quote!(::afc_runtime::tanh(#x)),
                    Func::Exp => quote!(#x.exp()),
                    Func::Ln => quote!(#x.ln()),
                    Func::Log10 => quote!(#x.log10()),
                    Func::Sqrt => quote!(#x.sqrt()),
                    Func::Abs => quote!(#x.abs()),
                    Func::Sign => quote!(::afc_runtime::sign(#x)),
                    Func::Floor => quote!(::afc_runtime::floor(#x)),
                    // Variadic after simplification (`max(max(a, b), c)` is `max(a, b, c)`): a
                    // left fold, as every evaluator computes it.
                    Func::Min => {
                        let rest = &a[1..];
                        quote!(#x #(.min(#rest))*)
                    }
                    Func::Max => {
                        let rest = &a[1..];
                        quote!(#x #(.max(#rest))*)
                    }
                }
            }
            Node::Table(id, order, arg) => {
                let x = format_ident!("TABLE_{}_X", *id as usize);
                let y = format_ident!("TABLE_{}_Y", *id as usize);
                let d = format_ident!("TABLE_{}_D", *id as usize);
                let pchip =
                    matches!(self.ctx.model.tables[*id as usize].data.interp, crate::table::Interp::Pchip);
                let order = proc_macro2::Literal::u8_unsuffixed(*order);
                let a = self.expr(*arg);
                quote!(::afc_runtime::eval_table(&#x, &#y, &#d, #pchip, #order, #a))
            }
            Node::Cmp(..) | Node::And(..) | Node::Or(..) | Node::Not(..) => {
                let c = self.cond(e);
                quote!((if #c { 1.0 } else { 0.0 }))
            }
            Node::Select(c, a, b) => {
                let (c, a, b) = (self.cond(*c), self.expr(*a), self.expr(*b));
                quote!((if #c { #a } else { #b }))
            }
        }
    }

    /// If `e` is `-1 * rest` (or a negative constant times rest), the tokens of `rest`.
    fn negated(&self, e: ExprId) -> Option<TokenStream> {
        if self.bound.contains_key(&e) || self.groups.contains_key(&e) {
            return None;
        }
        if let Node::Mul(fs) = self.arena.node(e) {
            if let Some(k) = fs.first().and_then(|&f| self.arena.as_const(f)) {
                if k < 0.0 {
                    let rest: Vec<TokenStream> = fs[1..].iter().map(|&f| self.expr(f)).collect();
                    let lit = float_literal_tokens(-k);
                    if k == -1.0 {
                        let mut rest = rest.into_iter();
                        let first = rest.next().unwrap_or_else(|| quote!(1.0));
                        return Some(quote!((#first #(* #rest)*)));
                    }
                    return Some(quote!((#lit #(* #rest)*)));
                }
            }
        }
        if let Some(k) = self.arena.as_const(e) {
            if k < 0.0 {
                return Some(float_literal_tokens(-k));
            }
        }
        None
    }

    /// `b` to the constant power `k`: `sqrt`, a reciprocal, a square or `powi` where `k` allows, else `powf`.
    fn power(&self, b: ExprId, k: f64) -> TokenStream {
        let base = self.expr(b);
        if k == 0.5 {
            quote!(#base.sqrt())
        } else if k == -0.5 {
            quote!((1.0 / #base.sqrt()))
        } else if k == 1.0 {
            base
        } else if k == -1.0 {
            quote!((1.0 / #base))
        } else if k == 2.0 {
            quote!((#base * #base))
        } else if k.fract() == 0.0 && k.abs() < 1e6 {
            let ki = proc_macro2::Literal::i32_unsuffixed(k as i32);
            quote!(#base.powi(#ki))
        } else {
            let kl = float_literal_tokens(k);
            quote!(#base.powf(#kl))
        }
    }
}
