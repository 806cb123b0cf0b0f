//! Rust emission with proc-macro2 and quote.
//!
//! A [`FlatModel`] and its [`Structure`] become one Rust module: a parameter struct with the file's
//! defaults, the state layout, `rhs`, `jacobian` with its CSR pattern, `outputs` and
//! `initial_state`. Shared subexpressions are bound to locals once (common subexpression
//! elimination over the hash-consed DAG), loop-invariant ones are hoisted out of the loops, and an
//! indexed equation becomes one loop over the interior rows plus a fixed number of peeled boundary
//! rows where a cyclic stencil wraps round: the code's size does not depend on the array sizes.
//! The output is parsed back with syn and formatted with prettyplease; it is deterministic, and every
//! generated function names the model file and line it came from.
//!
//! Discrete variables are fields of `Params` beside the parameters (so `rhs` reads `p.tripped`),
//! and the events become `event_values`, `apply_event`, `reset_discretes` and `init_events`.

use std::collections::{BTreeMap, HashMap, HashSet};

use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote};

use crate::expr::{float_literal_tokens, Arena, CmpOp, ExprId, Func, Index, Node, Var};
use crate::ir::FlatModel;
use crate::sparsity::{Col, Structure};

/// The local slice holding an array state's (`xs`) or an array parameter's (`pa`) elements.
fn slice_ident(kind: &str, name: &str) -> Ident {
    format_ident!("{}_{}", kind, rust_ident(name).to_string().trim_start_matches("r#"))
}

/// A Rust identifier for a model name: dots become `__`, keywords get a raw prefix.
pub fn rust_ident(name: &str) -> Ident {
    let s: String = name.replace('.', "__");
    const STRICT: &[&str] = &["self", "Self", "super", "crate", "_"];
    const KEYWORDS: &[&str] = &[
        "as", "break", "const", "continue", "else", "enum", "extern", "false", "fn", "for", "if", "impl",
        "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return", "static", "struct",
        "trait", "true", "type", "unsafe", "use", "where", "while", "async", "await", "dyn", "abstract",
        "become", "box", "do", "final", "macro", "override", "priv", "typeof", "unsized", "virtual", "yield",
        "try", "gen",
    ];
    if STRICT.contains(&s.as_str()) {
        format_ident!("{}_", s)
    } else if KEYWORDS.contains(&s.as_str()) {
        Ident::new_raw(&s, Span::call_site())
    } else {
        Ident::new(&s, Span::call_site())
    }
}

/// Where the running index stands while emitting one copy of a loop body.
#[derive(Clone, Copy, Debug)]
enum Row {
    /// Not in a loop.
    None,
    /// Interior rows: `i + k` needs no wrap.
    Interior,
    /// Peeled row `i = j` at the start of the array.
    Start(i64),
    /// Peeled row `i = n - 1 - j` at the end.
    End(i64),
    /// Any row, wrapping at run time (cold code: initial values).
    Generic,
}

/// An element index as `coef_n * n + c` (0-based), for peeled rows.
fn affine(row: Row, k: i64) -> (i64, i64) {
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

fn usize_tokens(coef_n: i64, c: i64, n: &TokenStream) -> TokenStream {
    let lit = proc_macro2::Literal::usize_unsuffixed(c.unsigned_abs() as usize);
    match (coef_n, c) {
        (0, _) => quote!(#lit),
        (_, 0) => quote!(#n),
        (_, c) if c > 0 => quote!((#n + #lit)),
        _ => quote!((#n - #lit)),
    }
}

struct Ctx<'m> {
    model: &'m FlatModel,
    /// Size-parameter index -> the local holding the size as usize.
    size_locals: BTreeMap<u32, Ident>,
    /// Array state -> local holding its offset.
    offset_locals: BTreeMap<u32, Ident>,
    scalar_offsets: Vec<usize>,
}

impl<'m> Ctx<'m> {
    fn index(&self, idx: Index, size: u32, row: Row) -> TokenStream {
        let n = self.size_locals.get(&size).map(|i| quote!(#i)).unwrap_or_else(|| quote!(0usize));
        match idx {
            Index::Const(c) => {
                let lit = proc_macro2::Literal::usize_unsuffixed((c - 1).max(0) as usize);
                quote!(#lit)
            }
            Index::End(o) => usize_tokens(1, o - 1, &n),
            Index::Loop(k) => match row {
                Row::Interior => {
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

    fn var(&self, v: Var, row: Row, loop_size: u32) -> TokenStream {
        match v {
            Var::Time => quote!(t),
            Var::Param(p) => {
                let f = rust_ident(&self.model.params[p as usize].name);
                quote!(p.#f)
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

/// Emits expressions, binding shared nodes to locals.
struct Emitter<'a, 'm> {
    arena: &'a Arena,
    ctx: &'a Ctx<'m>,
    bound: HashMap<ExprId, Ident>,
    counter: usize,
    row: Row,
    /// Nodes that must be bound to a local wherever they are emitted (values carried to the next row).
    force: HashSet<ExprId>,
    /// The size parameter and offset range of the loop being emitted.
    loop_size: u32,
    kmin: i32,
    kmax: i32,
    /// Inside a loop: products and sums that mix loop-variant and invariant operands, with the local
    /// holding the invariant part (computed once before the loop) and the variant operands.
    groups: HashMap<ExprId, (Ident, Vec<ExprId>)>,
}

fn is_leaf(n: &Node) -> bool {
    matches!(n, Node::Const(_) | Node::Var(_))
}

impl<'a, 'm> Emitter<'a, 'm> {
    fn new(arena: &'a Arena, ctx: &'a Ctx<'m>) -> Self {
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
    fn group_invariants(&mut self, roots: &[ExprId], variant: &HashSet<ExprId>) -> Vec<TokenStream> {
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
                ops.iter().partition(|f| !variant.contains(f) && !(is_mul && minus_one(**f)));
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
    fn bind_shared(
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

    fn cond(&self, e: ExprId) -> TokenStream {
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
        if !matches!(self.row, Row::Interior) {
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

    fn expr(&self, e: ExprId) -> TokenStream {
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
                    Func::Tanh => quote!(#x.tanh()),
                    Func::Exp => quote!(#x.exp()),
                    Func::Ln => quote!(#x.ln()),
                    Func::Log10 => quote!(#x.log10()),
                    Func::Sqrt => quote!(#x.sqrt()),
                    Func::Abs => quote!(#x.abs()),
                    Func::Sign => quote!(::afc_runtime::sign(#x)),
                    Func::Floor => quote!(#x.floor()),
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
fn elem_loop(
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

/// The locals `sumK` of every sum that `roots` need, in evaluation order: each a loop accumulating
/// its body in increasing element order (as the interpreter does), computed once per call, before
/// any loop that uses it.
/// The straight-line block that stores `roots[k]` into `target[k]` for every `k` (outputs, event
/// values): the shared preamble, and one assignment each, with the doc comment `doc(k)` if any.
fn slot_assigns(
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

/// `p.d = new[j];` for the `j`-th discrete variable `d` assigned from the array `new`.
fn discrete_stores(model: &FlatModel, discretes: impl Iterator<Item = u32>) -> Vec<TokenStream> {
    discretes
        .enumerate()
        .map(|(j, d)| {
            let f = rust_ident(&model.discretes[d as usize].name);
            let lit = proc_macro2::Literal::usize_unsuffixed(j);
            quote!(p.#f = new[#lit];)
        })
        .collect()
}

/// An emitter for straight-line code, with its preamble: the sums that `sum_roots` read, then the
/// subexpressions shared under `roots` bound to locals once. The roots themselves are emitted with
/// the returned emitter after the preamble.
fn preamble<'a, 'm>(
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

fn sum_defs(ctx: &Ctx, model: &FlatModel, roots: &[ExprId]) -> TokenStream {
    let arena = &model.arena;
    let mut out = Vec::new();
    for k in arena.sums_needed(roots) {
        let info = arena.sum_info(k);
        let name = format_ident!("sum{}", k as usize);
        let body = info.body;
        let lp = elem_loop(ctx, arena, info.size, &[body], &|em: &Emitter| {
            let v = em.expr(body);
            quote!(acc += #v;)
        });
        let doc = format!("@@{}", crate::show::var_name(model, Var::Sum(k)));
        out.push(quote!(#[doc = #doc] let #name: f64 = { let mut acc = 0.0f64; #lp acc };));
    }
    quote!(#(#out)*)
}

/// The generated module of one model, as formatted Rust source.
pub fn emit_module(model: &FlatModel, st: &Structure) -> Result<String, String> {
    let tokens = module_tokens(model, st);
    let text = tokens.to_string();
    let file: syn::File = syn::parse_str(&text).map_err(|e| {
        let at = e.span().start();
        let line = text.lines().nth(at.line.saturating_sub(1)).unwrap_or("");
        let lo = at.column.saturating_sub(120);
        let snippet: String = line.chars().skip(lo).take(240).collect();
        format!(
            "internal error: the code generated for `{}` does not parse: {e}\n  near: {snippet}\n",
            model.name
        )
    })?;
    // Statement comments travel as doc attributes with a marker; they become plain comments here.
    Ok(prettyplease::unparse(&file).replace("///@@", "// "))
}

fn doc_attr(text: &str) -> TokenStream {
    quote!(#[doc = #text])
}

pub fn module_tokens(model: &FlatModel, st: &Structure) -> TokenStream {
    let arena = &model.arena;
    let mod_name = rust_ident(&model.name);
    let n_scalar = model.n_scalar_states();

    // Locals for sizes and offsets.
    let mut size_locals = BTreeMap::new();
    for s in model.states.iter().filter_map(|s| s.size).chain(model.params.iter().filter_map(|p| p.size)) {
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
    let ctx =
        Ctx { model, size_locals: size_locals.clone(), offset_locals: offset_locals.clone(), scalar_offsets };

    let size_decls: Vec<TokenStream> = size_locals
        .iter()
        .map(|(p, local)| {
            let f = rust_ident(&model.params[*p as usize].name);
            quote!(let #local = p.#f as usize;)
        })
        .collect();
    let mut offset_decls = Vec::new();
    {
        let mut acc = {
            let lit = proc_macro2::Literal::usize_unsuffixed(n_scalar);
            quote!(#lit)
        };
        for (i, s) in model.array_states() {
            let local = &offset_locals[&i];
            offset_decls.push(quote!(let #local = #acc;));
            let n = &size_locals[&s.size.unwrap_or(0)];
            acc = quote!(#local + #n);
        }
        offset_decls.push(quote!(let n_states = #acc;));
    }
    let prelude = quote! { #(#size_decls)* #(#offset_decls)* let _ = n_states; };
    // Slices of known length let the optimiser drop bounds checks inside the loops.
    let param_slices: Vec<TokenStream> = model
        .params
        .iter()
        .filter(|p| p.size.is_some())
        .map(|p| {
            let f = rust_ident(&p.name);
            let pa = slice_ident("pa", &p.name);
            let n = &size_locals[&p.size.unwrap_or(0)];
            quote!(let #pa: &[f64] = &p.#f[..#n];)
        })
        .collect();
    let state_slices: Vec<TokenStream> = model
        .array_states()
        .map(|(i, s)| {
            let xs = slice_ident("xs", &s.name);
            let off = &offset_locals[&i];
            let n = &size_locals[&s.size.unwrap_or(0)];
            quote!(let #xs: &[f64] = &x[#off..#off + #n];)
        })
        .collect();
    let reads = quote! { #prelude #(#param_slices)* #(#state_slices)* };
    let param_reads = quote! { #prelude #(#param_slices)* };

    // Parameters.
    let param_fields: Vec<TokenStream> = model
        .params
        .iter()
        .map(|p| {
            let f = rust_ident(&p.name);
            let doc = doc_attr(&format!("{} [{}] ({})", p.doc, p.unit, p.origin));
            if p.size.is_some() {
                quote!(#doc pub #f: Vec<f64>,)
            } else {
                quote!(#doc pub #f: f64,)
            }
        })
        .collect();
    let discrete_fields: Vec<TokenStream> = model
        .discretes
        .iter()
        .map(|d| {
            let f = rust_ident(&d.name);
            let doc = doc_attr(&format!("Discrete variable: {} [{}] ({})", d.doc, d.unit, d.origin));
            quote!(#doc pub #f: f64,)
        })
        .collect();
    let discrete_defaults: Vec<TokenStream> = model
        .discretes
        .iter()
        .map(|d| {
            let f = rust_ident(&d.name);
            let v = float_literal_tokens(d.init);
            quote!(#f: #v,)
        })
        .collect();
    let discrete_resets: Vec<TokenStream> = model
        .discretes
        .iter()
        .map(|d| {
            let f = rust_ident(&d.name);
            let v = float_literal_tokens(d.init);
            quote!(p.#f = #v;)
        })
        .collect();
    let discrete_set_arms: Vec<TokenStream> = model
        .discretes
        .iter()
        .map(|d| {
            let f = rust_ident(&d.name);
            let name = &d.name;
            quote! {
                #name => {
                    if index.is_some() { return Err(format!("`{}` is not an array", #name)); }
                    self.#f = value;
                    Ok(())
                }
            }
        })
        .collect();
    let discrete_get_arms: Vec<TokenStream> = model
        .discretes
        .iter()
        .map(|d| {
            let f = rust_ident(&d.name);
            let name = &d.name;
            quote!(#name => if index.is_none() { Some(self.#f) } else { None },)
        })
        .collect();
    let discrete_reads: Vec<TokenStream> = model
        .discretes
        .iter()
        .enumerate()
        .map(|(k, d)| {
            let f = rust_ident(&d.name);
            let lit = proc_macro2::Literal::usize_unsuffixed(k);
            quote!(d[#lit] = p.#f;)
        })
        .collect();
    let param_defaults: Vec<TokenStream> = model
        .params
        .iter()
        .map(|p| {
            let f = rust_ident(&p.name);
            let v = float_literal_tokens(p.default);
            match p.size {
                Some(s) => {
                    let n = float_literal_tokens(model.params[s as usize].default);
                    quote!(#f: vec![#v; #n as usize],)
                }
                None => quote!(#f: #v,),
            }
        })
        .collect();
    let set_arms: Vec<TokenStream> = model
        .params
        .iter()
        .map(|p| {
            let f = rust_ident(&p.name);
            let name = &p.name;
            match p.size {
                Some(_) => quote! {
                    #name => match index {
                        None => { for v in self.#f.iter_mut() { *v = value; } Ok(()) }
                        Some(k) if k >= 1 && k <= self.#f.len() => { self.#f[k - 1] = value; Ok(()) }
                        Some(k) => Err(format!("index {} of `{}` is outside 1..{}", k, #name, self.#f.len())),
                    },
                },
                None => {
                    let resize: Vec<TokenStream> = model
                        .params
                        .iter()
                        .filter(|q| q.size.map(|s| model.params[s as usize].name == p.name).unwrap_or(false))
                        .map(|q| {
                            let g = rust_ident(&q.name);
                            let d = float_literal_tokens(q.default);
                            quote!(self.#g.resize(value as usize, #d);)
                        })
                        .collect();
                    let check = if p.is_size {
                        quote! {
                            if !(value >= 1.0 && value.fract() == 0.0 && value <= 1.0e9) {
                                return Err(format!("`{}` is a size and must be a positive integer, not {}", #name, value));
                            }
                        }
                    } else {
                        quote!()
                    };
                    quote! {
                        #name => {
                            if index.is_some() { return Err(format!("`{}` is not an array", #name)); }
                            #check
                            self.#f = value;
                            #(#resize)*
                            Ok(())
                        }
                    }
                }
            }
        })
        .collect();
    let get_arms: Vec<TokenStream> = model
        .params
        .iter()
        .map(|p| {
            let f = rust_ident(&p.name);
            let name = &p.name;
            match p.size {
                Some(_) => quote!(#name => index.and_then(|k| k.checked_sub(1)).and_then(|k| self.#f.get(k).copied()),),
                None => quote!(#name => if index.is_none() { Some(self.#f) } else { None },),
            }
        })
        .collect();
    let validate: Vec<TokenStream> = model
        .params
        .iter()
        .enumerate()
        .filter(|(_, p)| p.is_size)
        .map(|(i, p)| {
            let f = rust_ident(&p.name);
            let name = &p.name;
            let min = st.min_size.get(&(i as u32)).copied().unwrap_or(1);
            let minf = float_literal_tokens(min as f64);
            let arrays: Vec<TokenStream> = model
                .params
                .iter()
                .filter(|q| q.size == Some(i as u32))
                .map(|q| {
                    let g = rust_ident(&q.name);
                    let qn = &q.name;
                    quote! {
                        if self.#g.len() != self.#f as usize {
                            return Err(format!("`{}` has {} elements but `{}` is {}", #qn, self.#g.len(), #name, self.#f));
                        }
                    }
                })
                .collect();
            quote! {
                if !(self.#f >= #minf && self.#f.fract() == 0.0) {
                    return Err(format!("`{}` must be an integer of at least {}, not {}", #name, #min, self.#f));
                }
                #(#arrays)*
            }
        })
        .collect();

    let meta_params: Vec<TokenStream> = model
        .params
        .iter()
        .map(|p| {
            let (name, unit, doc) = (&p.name, &p.unit, &p.doc);
            let default = float_literal_tokens(p.default);
            let size = match p.size {
                Some(s) => {
                    let n = &model.params[s as usize].name;
                    quote!(Some(#n))
                }
                None => quote!(None),
            };
            quote!(crate::meta::ParamMeta { name: #name, unit: #unit, doc: #doc, default: #default, size: #size },)
        })
        .collect();
    let meta_inputs: Vec<TokenStream> = model
        .inputs
        .iter()
        .map(|p| {
            let (name, unit, doc) = (&p.name, &p.unit, &p.doc);
            let default = float_literal_tokens(p.default);
            quote!(crate::meta::InputMeta { name: #name, unit: #unit, doc: #doc, default: #default },)
        })
        .collect();
    let meta_states: Vec<TokenStream> = model
        .states
        .iter()
        .map(|s| {
            let (name, unit, doc) = (&s.name, &s.unit, &s.doc);
            let size = match s.size {
                Some(p) => {
                    let n = &model.params[p as usize].name;
                    quote!(Some(#n))
                }
                None => quote!(None),
            };
            quote!(crate::meta::StateMeta { name: #name, unit: #unit, doc: #doc, size: #size },)
        })
        .collect();
    let meta_discretes: Vec<TokenStream> = model
        .discretes
        .iter()
        .map(|d| {
            let (name, unit, doc, hidden) = (&d.name, &d.unit, &d.doc, d.hidden);
            let init = float_literal_tokens(d.init);
            quote!(crate::meta::DiscreteMeta { name: #name, unit: #unit, doc: #doc, init: #init, hidden: #hidden },)
        })
        .collect();
    let event_descriptions: Vec<&str> = model.events.iter().map(|e| e.description.as_str()).collect();
    let n_events = model.events.len();
    let n_discretes = model.discretes.len();
    let meta_outputs: Vec<TokenStream> = model
        .outputs
        .iter()
        .map(|o| {
            let (name, unit, doc) = (&o.name, &o.unit, &o.doc);
            quote!(crate::meta::OutputMeta { name: #name, unit: #unit, doc: #doc },)
        })
        .collect();

    let meta_array_outputs: Vec<TokenStream> = model
        .array_outputs
        .iter()
        .map(|o| {
            let (name, unit, doc) = (&o.name, &o.unit, &o.doc);
            let size = &model.params[o.size as usize].name;
            quote!(crate::meta::ArrayOutputMeta { name: #name, unit: #unit, doc: #doc, size: #size },)
        })
        .collect();
    let n_array_outputs = model.array_outputs.len();

    // Tables.
    let tables: Vec<TokenStream> = model
        .tables
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let x = format_ident!("TABLE_{}_X", i);
            let y = format_ident!("TABLE_{}_Y", i);
            let d = format_ident!("TABLE_{}_D", i);
            let n = t.data.xs.len();
            let xs: Vec<TokenStream> = t.data.xs.iter().map(|&v| float_literal_tokens(v)).collect();
            let ys: Vec<TokenStream> = t.data.ys.iter().map(|&v| float_literal_tokens(v)).collect();
            let ds: Vec<TokenStream> = t.data.ds.iter().map(|&v| float_literal_tokens(v)).collect();
            let doc = doc_attr(&format!("Table `{}` ({}).", t.name, t.origin));
            quote! {
                #doc const #x: [f64; #n] = [#(#xs),*];
                const #y: [f64; #n] = [#(#ys),*];
                const #d: [f64; #n] = [#(#ds),*];
            }
        })
        .collect();

    // rhs.
    let rhs_body = {
        let roots: Vec<ExprId> = model.equations.iter().map(|e| e.rhs).collect();
        let all: Vec<ExprId> = roots
            .iter()
            .copied()
            .chain(model.loops.iter().flat_map(|l| l.equations.iter().map(|e| e.rhs)))
            .collect();
        let (mut em, pre) = preamble(&ctx, model, &all, &roots);
        let assigns: Vec<TokenStream> = model
            .equations
            .iter()
            .map(|eq| {
                let off = proc_macro2::Literal::usize_unsuffixed(eq.state as usize);
                let v = em.expr(eq.rhs);
                let c = format!("@@der({}) ({})", model.states[eq.state as usize].name, eq.origin);
                quote!(#[doc = #c] { dx[#off] = #v; })
            })
            .collect();
        let loops: Vec<TokenStream> = st
            .loops
            .iter()
            .map(|lr| {
                let lp = &model.loops[lr.lp];
                let roots: Vec<ExprId> = lp.equations.iter().map(|e| e.rhs).collect();
                let body = |em: &mut Emitter| -> TokenStream {
                    let lets = em.bind_shared(&roots, &|_| true, &HashSet::new());
                    let assigns: Vec<TokenStream> = lp
                        .equations
                        .iter()
                        .map(|eq| {
                            let v = em.expr(eq.rhs);
                            let d = slice_ident("ds", &model.states[eq.state as usize].name);
                            quote!(#d[i] = #v;)
                        })
                        .collect();
                    quote!(#(#lets)* #(#assigns)*)
                };
                loop_tokens(&ctx, &mut em, lr, &roots, body, model, true)
            })
            .collect();
        // The arrays' derivatives are written through one slice each, split off after the scalars.
        let nsl = proc_macro2::Literal::usize_unsuffixed(n_scalar);
        let splits: Vec<TokenStream> = model
            .array_states()
            .map(|(_, s)| {
                let d = slice_ident("ds", &s.name);
                let n = &ctx.size_locals[&s.size.unwrap_or(0)];
                quote!(let (#d, dx_rest) = dx_rest.split_at_mut(#n);)
            })
            .collect();
        quote! {
            #pre #(#assigns)*
            let (_, dx_rest) = dx.split_at_mut(#nsl);
            #(#splits)*
            let _ = dx_rest;
            #(#loops)*
        }
    };

    // Jacobian.
    let mut nnz_scalar = 0usize;
    let jac_body = {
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
        let (mut em, pre) = preamble(&ctx, model, &all, &roots);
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
                        let lp = elem_loop(&ctx, arena, size, &[d], &|em: &Emitter| {
                            let v = em.expr(d);
                            quote!(values[#pos + i] = #v;)
                        });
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
                loop_tokens(&ctx, &mut em, lr, &roots, body, model, false)
            })
            .collect();
        quote!(#pre #(#assigns)* #(#bases)* let _ = #acc; #(#loops)*)
    };

    // Pattern.
    let pattern_body = {
        let mut scalar_rows = Vec::new();
        for (ri, r) in st.scalar_rows.iter().enumerate() {
            let _ = ri;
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
            let interior = row_pattern(&ctx, model, r, Row::Interior);
            let kmin = lr.kmin.min(0);
            let kmax = lr.kmax.max(0);
            let lo = proc_macro2::Literal::usize_unsuffixed((-kmin) as usize);
            let hi = proc_macro2::Literal::usize_unsuffixed(kmax as usize);
            let starts: Vec<TokenStream> = (0..(-kmin))
                .map(|j| {
                    let cols = row_pattern(&ctx, model, r, Row::Start(j as i64));
                    let jl = proc_macro2::Literal::usize_unsuffixed(j as usize);
                    quote!({ let i = #jl; let _ = i; #cols })
                })
                .collect();
            let ends: Vec<TokenStream> = (0..kmax)
                .rev()
                .map(|j| {
                    let cols = row_pattern(&ctx, model, r, Row::End(j as i64));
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
    };

    // Outputs.
    let outputs_body = {
        let roots: Vec<ExprId> = model.outputs.iter().map(|o| o.expr).collect();
        let (pre, assigns) = slot_assigns(&ctx, model, &roots, "y", &|_| None);
        quote!(#pre #(#assigns)*)
    };

    // Indexed outputs: one arm per output, a loop over its elements like a sum's.
    let array_output_arms: Vec<TokenStream> = model
        .array_outputs
        .iter()
        .enumerate()
        .map(|(k, o)| {
            let expr = o.expr;
            let sums = sum_defs(&ctx, model, &[expr]);
            let n = &ctx.size_locals[&o.size];
            let lp = elem_loop(&ctx, arena, o.size, &[expr], &|em: &Emitter| {
                let v = em.expr(expr);
                quote!(y[i] = #v;)
            });
            let lit = proc_macro2::Literal::usize_unsuffixed(k);
            let c = format!("@@{}[i] ({})", o.name, o.origin);
            quote! {
                #lit => {
                    #[doc = #c]
                    let y = &mut y[..#n];
                    #sums
                    #lp
                }
            }
        })
        .collect();
    let array_output_lens: Vec<TokenStream> = model
        .array_outputs
        .iter()
        .enumerate()
        .map(|(k, o)| {
            let lit = proc_macro2::Literal::usize_unsuffixed(k);
            let f = rust_ident(&model.params[o.size as usize].name);
            quote!(#lit => p.#f as usize,)
        })
        .collect();

    // Events.
    let event_values_body = {
        let roots: Vec<ExprId> = model.events.iter().map(|e| e.g).collect();
        let (pre, assigns) =
            slot_assigns(&ctx, model, &roots, "g", &|k| Some(format!("@@{}", model.events[k].description)));
        if model.events.is_empty() {
            quote!()
        } else {
            quote!(#reads #pre #(#assigns)*)
        }
    };
    // One arm per event: the guard and the new values are computed with `p` borrowed immutably,
    // then assigned.
    let apply_arms: Vec<TokenStream> = model
        .events
        .iter()
        .enumerate()
        .map(|(k, e)| {
            let roots: Vec<ExprId> = e.guard.iter().copied().chain(e.assigns.iter().map(|a| a.1)).collect();
            let (em, pre) = preamble(&ctx, model, &roots, &roots);
            let guard = e.guard.map(|g| {
                let c = em.cond(g);
                quote!(if !#c { return; })
            });
            let values: Vec<TokenStream> = e.assigns.iter().map(|a| em.expr(a.1)).collect();
            let stores = discrete_stores(model, e.assigns.iter().map(|a| a.0));
            let n = e.assigns.len();
            let lit = proc_macro2::Literal::usize_unsuffixed(k);
            let c = format!("@@{}", e.description);
            quote! {
                #lit => {
                    #[doc = #c]
                    let new: [f64; #n] = {
                        let p: &Params = &*p;
                        #reads
                        #pre
                        #guard
                        [#(#values),*]
                    };
                    #(#stores)*
                }
            }
        })
        .collect();
    let starts_body = if model.starts.is_empty() {
        quote!()
    } else {
        let roots: Vec<ExprId> = model.starts.iter().map(|s| s.1).collect();
        let (em, pre) = preamble(&ctx, model, &roots, &roots);
        let values: Vec<TokenStream> = model.starts.iter().map(|s| em.expr(s.1)).collect();
        let stores = discrete_stores(model, model.starts.iter().map(|a| a.0));
        let n = model.starts.len();
        quote! {
            let new: [f64; #n] = {
                let p: &Params = &*p;
                #reads
                #pre
                [#(#values),*]
            };
            #(#stores)*
        }
    };

    // Initial state.
    let init_body = {
        let roots: Vec<ExprId> = model.inits.iter().map(|o| o.rhs).collect();
        let all: Vec<ExprId> = roots
            .iter()
            .copied()
            .chain(model.loops.iter().flat_map(|l| l.inits.iter().map(|e| e.rhs)))
            .collect();
        let (em, pre) = preamble(&ctx, model, &all, &roots);
        let assigns: Vec<TokenStream> = model
            .inits
            .iter()
            .map(|eq| {
                let lit = proc_macro2::Literal::usize_unsuffixed(eq.state as usize);
                let v = em.expr(eq.rhs);
                quote!(x[#lit] = #v;)
            })
            .collect();
        let loops: Vec<TokenStream> = model
            .loops
            .iter()
            .filter(|lp| !lp.inits.is_empty())
            .map(|lp| {
                let mut em = Emitter::new(arena, &ctx);
                em.row = Row::Generic;
                em.loop_size = lp.size;
                let n = &ctx.size_locals[&lp.size];
                let assigns: Vec<TokenStream> = lp
                    .inits
                    .iter()
                    .map(|eq| {
                        let v = em.expr(eq.rhs);
                        let off = &ctx.offset_locals[&eq.state];
                        quote!(x[#off + i] = #v;)
                    })
                    .collect();
                quote!(for i in 0..#n { #(#assigns)* })
            })
            .collect();
        quote!(#pre #(#assigns)* #(#loops)*)
    };

    let n_outputs = model.outputs.len();
    let n_inputs = model.inputs.len();
    let file = &model.origin.file;
    let mdoc = doc_attr(&format!(" {} (generated from {}).", model.doc, model.origin));
    let rhs_doc = doc_attr(&format!(
        " The right-hand side `dx = f(t, x, u, p)` of `{}` ({}).",
        model.name, model.origin
    ));
    let jac_doc = doc_attr(&format!(
        " The Jacobian `df/dx` of `{}` ({}) in the CSR order of [`jacobian_pattern`].",
        model.name, model.origin
    ));
    let name = &model.name;
    let input_defaults: Vec<TokenStream> =
        model.inputs.iter().map(|i| float_literal_tokens(i.default)).collect();
    quote! {
        #mdoc
        #[allow(non_snake_case, unused_variables, unused_mut, unused_parens, clippy::all)]
        pub mod #mod_name {
            /// The model's name.
            pub const NAME: &str = #name;
            /// The model file this module was generated from.
            pub const SOURCE: &str = #file;
            /// Parameters, in declaration order.
            pub const PARAMS: &[crate::meta::ParamMeta] = &[#(#meta_params)*];
            /// Inputs, in the order of the `u` slice.
            pub const INPUTS: &[crate::meta::InputMeta] = &[#(#meta_inputs)*];
            /// The inputs' default values.
            pub const INPUT_DEFAULTS: [f64; #n_inputs] = [#(#input_defaults),*];
            /// States, in layout order (arrays are contiguous).
            pub const STATES: &[crate::meta::StateMeta] = &[#(#meta_states)*];
            /// Outputs, in the order of the `y` slice.
            pub const OUTPUTS: &[crate::meta::OutputMeta] = &[#(#meta_outputs)*];
            /// Number of outputs.
            pub const N_OUTPUTS: usize = #n_outputs;
            /// Indexed outputs (`output NAME[i]` in a loop), in declaration order; each has as many
            /// elements as its size parameter.
            pub const ARRAY_OUTPUTS: &[crate::meta::ArrayOutputMeta] = &[#(#meta_array_outputs)*];
            /// Number of indexed outputs.
            pub const N_ARRAY_OUTPUTS: usize = #n_array_outputs;
            /// Discrete variables (fields of [`Params`]), in declaration order.
            pub const DISCRETES: &[crate::meta::DiscreteMeta] = &[#(#meta_discretes)*];
            /// Number of discrete variables.
            pub const N_DISCRETES: usize = #n_discretes;
            /// Number of events (the length of `g` in [`event_values`]).
            pub const N_EVENTS: usize = #n_events;
            /// What each event is, in event order.
            pub const EVENTS: &[&str] = &[#(#event_descriptions),*];

            #(#tables)*

            /// The model's parameters, with the defaults of the model file, and its discrete
            /// variables, at their initial values.
            #[derive(Clone, Debug, PartialEq)]
            pub struct Params { #(#param_fields)* #(#discrete_fields)* }

            impl Default for Params {
                fn default() -> Self { Params { #(#param_defaults)* #(#discrete_defaults)* } }
            }

            impl Params {
                /// Sets a parameter or a discrete variable by name; `index` is 1-based for array
                /// elements, `None` sets a whole array.
                pub fn set(&mut self, name: &str, index: Option<usize>, value: f64) -> Result<(), String> {
                    match name {
                        #(#set_arms)*
                        #(#discrete_set_arms)*
                        _ => Err(format!("`{}` has no parameter `{}`", NAME, name)),
                    }
                }
                /// Reads a parameter or a discrete variable by name; `index` is 1-based for array
                /// elements.
                pub fn get(&self, name: &str, index: Option<usize>) -> Option<f64> {
                    match name { #(#get_arms)* #(#discrete_get_arms)* _ => None }
                }
                /// Checks sizes: every size is an integer large enough for the boundary rows.
                pub fn validate(&self) -> Result<(), String> {
                    #(#validate)*
                    Ok(())
                }
            }

            /// Number of states at these parameters.
            pub fn n_states(p: &Params) -> usize {
                #prelude
                n_states
            }

            /// Offset of every state in the layout, and the state count.
            pub fn layout(p: &Params) -> (Vec<usize>, usize) {
                #prelude
                let mut offsets = Vec::with_capacity(STATES.len());
                let mut off = 0usize;
                for s in STATES {
                    offsets.push(off);
                    off += match s.size { None => 1, Some(n) => p.get(n, None).unwrap_or(0.0) as usize };
                }
                (offsets, off)
            }

            #rhs_doc
            pub fn rhs(t: f64, x: &[f64], u: &[f64], p: &Params, dx: &mut [f64]) {
                #reads
                #rhs_body
            }

            #jac_doc
            pub fn jacobian(t: f64, x: &[f64], u: &[f64], p: &Params, values: &mut [f64]) {
                #reads
                #jac_body
            }

            /// The Jacobian's sparsity in CSR form (row pointers, sorted column indices).
            pub fn jacobian_pattern(p: &Params) -> (Vec<usize>, Vec<usize>) {
                #prelude
                #pattern_body
            }

            /// The outputs at a state.
            pub fn outputs(t: f64, x: &[f64], u: &[f64], p: &Params, y: &mut [f64]) {
                #reads
                #outputs_body
            }

            /// The number of elements of indexed output `k` at these parameters. Panics if
            /// `k >= N_ARRAY_OUTPUTS`.
            pub fn array_output_len(k: usize, p: &Params) -> usize {
                match k {
                    #(#array_output_lens)*
                    _ => panic!("`{}` has {} indexed outputs; there is no output {}", NAME, N_ARRAY_OUTPUTS, k),
                }
            }

            /// Writes every element of indexed output `k` (`ARRAY_OUTPUTS[k]`) into
            /// `y[..array_output_len(k, p)]`, element `i` (0-based) at `y[i]`. Panics if
            /// `k >= N_ARRAY_OUTPUTS` or `y` is too short.
            pub fn array_output(k: usize, t: f64, x: &[f64], u: &[f64], p: &Params, y: &mut [f64]) {
                #reads
                match k {
                    #(#array_output_arms)*
                    _ => panic!("`{}` has {} indexed outputs; there is no output {}", NAME, N_ARRAY_OUTPUTS, k),
                }
            }

            /// The event functions: event `k` fires when `g[k]` crosses from below zero to zero or
            /// above (`g.len() == N_EVENTS`).
            pub fn event_values(t: f64, x: &[f64], u: &[f64], p: &Params, g: &mut [f64]) {
                #event_values_body
            }

            /// Applies event `k` at `(t, x, u)`: evaluates every assigned value, then assigns them
            /// to the discrete variables in `p` (nothing happens when the event's guard is false).
            /// Panics if `k >= N_EVENTS`.
            pub fn apply_event(k: usize, t: f64, x: &[f64], u: &[f64], p: &mut Params) {
                match k {
                    #(#apply_arms)*
                    _ => panic!("`{}` has {} events; there is no event {}", NAME, N_EVENTS, k),
                }
            }

            /// Sets every discrete variable to its initial value.
            pub fn reset_discretes(p: &mut Params) {
                #(#discrete_resets)*
            }

            /// Starts a run at `(t, x, u)`: resets the discrete variables, then starts the timer of
            /// every `held(COND, DURATION)` whose condition already holds.
            pub fn init_events(t: f64, x: &[f64], u: &[f64], p: &mut Params) {
                reset_discretes(p);
                #starts_body
            }

            /// The discrete variables' values in `DISCRETES` order.
            pub fn discrete_values(p: &Params, d: &mut [f64]) {
                #(#discrete_reads)*
            }

            /// The model with its parameters, behind the object-safe [`crate::Model`] trait.
            #[derive(Clone, Debug, Default)]
            pub struct Model { pub p: Params }

            impl crate::Model for Model {
                fn name(&self) -> &'static str { NAME }
                fn source(&self) -> &'static str { SOURCE }
                fn params(&self) -> &'static [crate::meta::ParamMeta] { PARAMS }
                fn inputs(&self) -> &'static [crate::meta::InputMeta] { INPUTS }
                fn states(&self) -> &'static [crate::meta::StateMeta] { STATES }
                fn outputs(&self) -> &'static [crate::meta::OutputMeta] { OUTPUTS }
                fn set(&mut self, name: &str, index: Option<usize>, value: f64) -> Result<(), String> { self.p.set(name, index, value) }
                fn get(&self, name: &str, index: Option<usize>) -> Option<f64> { self.p.get(name, index) }
                fn validate(&self) -> Result<(), String> { self.p.validate() }
                fn n_states(&self) -> usize { n_states(&self.p) }
                fn layout(&self) -> (Vec<usize>, usize) { layout(&self.p) }
                fn rhs(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) { rhs(t, x, u, &self.p, dx) }
                fn jacobian(&self, t: f64, x: &[f64], u: &[f64], values: &mut [f64]) { jacobian(t, x, u, &self.p, values) }
                fn jacobian_pattern(&self) -> (Vec<usize>, Vec<usize>) { jacobian_pattern(&self.p) }
                fn eval_outputs(&self, t: f64, x: &[f64], u: &[f64], y: &mut [f64]) { outputs(t, x, u, &self.p, y) }
                fn array_outputs(&self) -> &'static [crate::meta::ArrayOutputMeta] { ARRAY_OUTPUTS }
                fn array_output_len(&self, k: usize) -> usize { array_output_len(k, &self.p) }
                fn eval_array_output(&self, k: usize, t: f64, x: &[f64], u: &[f64], y: &mut [f64]) { array_output(k, t, x, u, &self.p, y) }
                fn initial_state(&self, x: &mut [f64]) { initial_state(&self.p, x) }
                fn discretes(&self) -> &'static [crate::meta::DiscreteMeta] { DISCRETES }
                fn discrete_values(&self, d: &mut [f64]) { discrete_values(&self.p, d) }
                fn n_events(&self) -> usize { N_EVENTS }
                fn events(&self) -> &'static [&'static str] { EVENTS }
                fn event_values(&self, t: f64, x: &[f64], u: &[f64], g: &mut [f64]) { event_values(t, x, u, &self.p, g) }
                fn apply_event(&mut self, k: usize, t: f64, x: &[f64], u: &[f64]) { apply_event(k, t, x, u, &mut self.p) }
                fn reset_discretes(&mut self) { reset_discretes(&mut self.p) }
                fn init_events(&mut self, t: f64, x: &[f64], u: &[f64]) { init_events(t, x, u, &mut self.p) }
            }

            /// The initial state of the model file (states without an initial value start at zero).
            pub fn initial_state(p: &Params, x: &mut [f64]) {
                #param_reads
                for v in x.iter_mut() { *v = 0.0; }
                let t = 0.0f64;
                #init_body
            }
        }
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

/// A loop: hoisted invariants, the peeled start rows, the interior loop, the peeled end rows.
fn loop_tokens(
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

/// The registry of a set of generated modules: `by_name` and `names`.
pub fn registry(names: &[String]) -> String {
    let idents: Vec<Ident> = names.iter().map(|n| rust_ident(n)).collect();
    let tokens = quote! {
        /// The names of every compiled model, in file order.
        pub const NAMES: &[&str] = &[#(#names),*];

        /// A compiled model with its default parameters, by model name.
        pub fn by_name(name: &str) -> Option<Box<dyn Model>> {
            match name {
                #(#names => Some(Box::new(#idents::Model::default())),)*
                _ => None,
            }
        }
    };
    match syn::parse2::<syn::File>(tokens) {
        Ok(f) => prettyplease::unparse(&f),
        Err(e) => format!("compile_error!(\"internal: registry does not parse: {e}\");"),
    }
}
