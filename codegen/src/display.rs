//! Readable infix text of expressions, for `afc model show`, derivation notes and snapshot tests.
//!
//! This module owns the textual form: the model language's operators and precedence, with as few
//! parentheses as that precedence needs. A product with a negative coefficient in a sum is shown
//! as a subtraction (`a - b`, not `a + -1*b`), negative integer powers as division (`a/b`,
//! `a/(b*c^2)`), functions by name, `Select` as `if c { a } else { b }`, logic as `and`, `or`,
//! `not`, and constants with the shortest digits that round-trip (`2`, `0.1`, `1e-300`). In a
//! sum, terms with a positive sign come first, then those with a negative sign, then the
//! constant (which leads instead when it is positive and every other term negative: `1 - x`);
//! otherwise operands appear in the arena's canonical order, so the text is deterministic.
//!
//! The text is a tree: a DAG with much sharing prints every shared part each time it is used.

use crate::expr::{Arena, ExprId, Index, Node, Var};

const OR: u8 = 1;
const AND: u8 = 2;
const NOT: u8 = 3;
const CMP: u8 = 4;
const ADD: u8 = 5;
const MUL: u8 = 6;
const NEG: u8 = 7;
const POW: u8 = 8;
const ATOM: u8 = 9;

/// The text of `e`, with variables named by `name`; tables are named `table0`, `table1`, ...
pub fn display(arena: &Arena, e: ExprId, name: &dyn Fn(Var) -> String) -> String {
    let mut var = |v: Var| name(v);
    let mut table = |t: u32| format!("table{t}");
    display_with(arena, e, &mut var, &mut table)
}

/// [`display`] with a naming function that may keep state.
pub fn display_mut(arena: &Arena, e: ExprId, name: &mut dyn FnMut(Var) -> String) -> String {
    let mut table = |t: u32| format!("table{t}");
    display_with(arena, e, name, &mut table)
}

/// [`display`] with names for the tables too. A derivative of a table is shown with primes:
/// `T'(x)`, `T''(x)`.
pub fn display_with(
    arena: &Arena,
    e: ExprId,
    var: &mut dyn FnMut(Var) -> String,
    table: &mut dyn FnMut(u32) -> String,
) -> String {
    let mut p = Printer { arena, var, table };
    p.expr(e).0
}

/// A plain name for a variable when no model is at hand: `t`, `p0`, `p1[i+1]`, `u0`, `x2`,
/// `x3[n-1]`, `i`, `s4`.
pub fn default_var_name(v: Var) -> String {
    match v {
        Var::Time => "t".into(),
        Var::Param(k) => format!("p{k}"),
        Var::ParamElem(k, idx) => format!("p{k}[{}]", index_text(idx)),
        Var::Input(k) => format!("u{k}"),
        Var::State(k) => format!("x{k}"),
        Var::StateElem(k, idx) => format!("x{k}[{}]", index_text(idx)),
        Var::LoopIndex => "i".into(),
        Var::LoopIndexAt(0) => "i".into(),
        Var::LoopIndexAt(k) => format!("(i{k:+})"),
        Var::Sym(k) => format!("s{k}"),
        Var::Discrete(k) => format!("d{k}"),
        Var::Sum(k) => format!("sum{k}"),
    }
}

/// An index as written in the model language, with `n` for the array size.
pub fn index_text(idx: Index) -> String {
    match idx {
        Index::Loop(0) => "i".into(),
        Index::Loop(k) => format!("i{k:+}"),
        Index::Const(c) => c.to_string(),
        Index::End(0) => "n".into(),
        Index::End(o) => format!("n{o:+}"),
    }
}

/// The shortest text that reads back as `v`: `2`, `-0.5`, `0.1`, `1e-300`, `inf`, `NaN`.
pub fn number_text(v: f64) -> String {
    if v.is_nan() {
        return "NaN".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let s = format!("{v:?}");
    match s.strip_suffix(".0") {
        Some(t) => t.to_string(),
        None => s,
    }
}

fn wrap(s: String, prec: u8, min: u8) -> String {
    if prec < min {
        format!("({s})")
    } else {
        s
    }
}

/// A negative integer power `b^k`, `k < 0`: its base and `-k`.
fn neg_int_power(arena: &Arena, e: ExprId) -> Option<(ExprId, f64)> {
    if let Node::Pow(b, x) = arena.node(e) {
        if let Some(k) = arena.as_const(*x) {
            if k < 0.0 && k.fract() == 0.0 && k.is_finite() {
                return Some((*b, -k));
            }
        }
    }
    None
}

struct Printer<'a> {
    arena: &'a Arena,
    var: &'a mut dyn FnMut(Var) -> String,
    table: &'a mut dyn FnMut(u32) -> String,
}

impl Printer<'_> {
    /// The text of a node and the precedence of its outermost operator.
    fn expr(&mut self, e: ExprId) -> (String, u8) {
        let arena = self.arena;
        match arena.node(e) {
            Node::Const(b) => {
                let v = f64::from_bits(*b);
                (number_text(v), if v < 0.0 { NEG } else { ATOM })
            }
            Node::Var(v) => ((self.var)(*v), ATOM),
            Node::Add(ts) => self.sum(ts),
            Node::Mul(fs) => {
                let (c, rest) = match fs.split_first() {
                    Some((&f, rest)) if arena.as_const(f).is_some() => {
                        (arena.as_const(f).unwrap_or(1.0), rest)
                    }
                    _ => (1.0, &fs[..]),
                };
                if c < 0.0 {
                    let (s, p) = self.product(-c, rest);
                    (format!("-{}", wrap(s, p, MUL)), NEG)
                } else {
                    self.product(c, rest)
                }
            }
            Node::Pow(b, x) => {
                if neg_int_power(arena, e).is_some() {
                    return self.product(1.0, &[e]);
                }
                let (xs, xp) = self.expr(*x);
                self.power(*b, wrap(xs, xp, ATOM))
            }
            Node::Func(f, args) => {
                let parts: Vec<String> = args.iter().map(|&a| self.expr(a).0).collect();
                (format!("{}({})", f.name(), parts.join(", ")), ATOM)
            }
            Node::Table(t, k, a) => {
                let name = (self.table)(*t);
                let primes = "'".repeat(*k as usize);
                let (s, _) = self.expr(*a);
                (format!("{name}{primes}({s})"), ATOM)
            }
            Node::Cmp(op, a, b) => {
                let (sa, pa) = self.expr(*a);
                let (sb, pb) = self.expr(*b);
                (format!("{} {} {}", wrap(sa, pa, CMP + 1), op.symbol(), wrap(sb, pb, CMP + 1)), CMP)
            }
            Node::And(a, b) => {
                let (sa, pa) = self.expr(*a);
                let (sb, pb) = self.expr(*b);
                (format!("{} and {}", wrap(sa, pa, AND), wrap(sb, pb, AND)), AND)
            }
            Node::Or(a, b) => {
                let (sa, pa) = self.expr(*a);
                let (sb, pb) = self.expr(*b);
                (format!("{} or {}", wrap(sa, pa, OR), wrap(sb, pb, OR)), OR)
            }
            Node::Not(a) => {
                let (s, p) = self.expr(*a);
                (format!("not {}", wrap(s, p, ADD)), NOT)
            }
            Node::Select(c, a, b) => {
                let (sc, pc) = self.expr(*c);
                let (sa, _) = self.expr(*a);
                let (sb, _) = self.expr(*b);
                let else_part =
                    if matches!(arena.node(*b), Node::Select(..)) { sb } else { format!("{{ {sb} }}") };
                (format!("if {} {{ {sa} }} else {else_part}", wrap(sc, pc, OR)), 0)
            }
        }
    }

    /// A sum: positive terms, then negative ones, then the constant.
    fn sum(&mut self, ts: &[ExprId]) -> (String, u8) {
        let arena = self.arena;
        let mut pos: Vec<(String, u8)> = Vec::new();
        let mut neg: Vec<(String, u8)> = Vec::new();
        let mut constant: Option<f64> = None;
        for &t in ts {
            if let Some(v) = arena.as_const(t) {
                constant = Some(v);
                continue;
            }
            match arena.node(t) {
                Node::Mul(fs) if fs.first().and_then(|&f| arena.as_const(f)).is_some_and(|c| c < 0.0) => {
                    let c = fs.first().and_then(|&f| arena.as_const(f)).unwrap_or(-1.0);
                    neg.push(self.product(-c, &fs[1..]));
                }
                _ => pos.push(self.expr(t)),
            }
        }
        let mut items: Vec<(bool, String, u8)> = Vec::with_capacity(ts.len());
        // A positive constant leads when every other term is negative: `1 - x`, not `-x + 1`.
        let lead_constant = pos.is_empty() && constant.is_some_and(|v| v > 0.0);
        if lead_constant {
            items.push((false, number_text(constant.unwrap_or(0.0)), ATOM));
        }
        items.extend(pos.into_iter().map(|(s, p)| (false, s, p)));
        items.extend(neg.into_iter().map(|(s, p)| (true, s, p)));
        match constant {
            Some(v) if !lead_constant => items.push((v < 0.0, number_text(v.abs()), ATOM)),
            _ => {}
        }
        let mut out = String::new();
        for (i, (negative, s, p)) in items.into_iter().enumerate() {
            match (i, negative) {
                (0, false) => {}
                (0, true) => out.push('-'),
                (_, false) => out.push_str(" + "),
                (_, true) => out.push_str(" - "),
            }
            out.push_str(&wrap(s, p, MUL));
        }
        (out, ADD)
    }

    /// `coeff` (positive) times the factors, negative integer powers moved below a `/`.
    fn product(&mut self, coeff: f64, factors: &[ExprId]) -> (String, u8) {
        let arena = self.arena;
        let mut num: Vec<(String, u8)> = Vec::new();
        let mut den: Vec<(String, u8)> = Vec::new();
        if coeff != 1.0 {
            num.push((number_text(coeff), if coeff < 0.0 { NEG } else { ATOM }));
        }
        for &f in factors {
            match neg_int_power(arena, f) {
                Some((b, 1.0)) => den.push(self.expr(b)),
                Some((b, k)) => den.push(self.power(b, number_text(k))),
                None => num.push(self.expr(f)),
            }
        }
        let join =
            |v: Vec<(String, u8)>| v.into_iter().map(|(s, p)| wrap(s, p, POW)).collect::<Vec<_>>().join("*");
        let (num_text, num_prec) = match num.len() {
            0 => ("1".to_string(), ATOM),
            1 => num.pop().unwrap_or_default(),
            _ => (join(num), MUL),
        };
        if den.is_empty() {
            return (num_text, num_prec);
        }
        let num_text = wrap(num_text, num_prec, MUL);
        let den_text = if den.len() == 1 {
            let (s, p) = den.pop().unwrap_or_default();
            wrap(s, p, POW)
        } else {
            format!("({})", join(den))
        };
        (format!("{num_text}/{den_text}"), MUL)
    }

    /// `b^exponent` with the exponent already as text.
    fn power(&mut self, b: ExprId, exponent: String) -> (String, u8) {
        let (s, p) = self.expr(b);
        (format!("{}^{exponent}", wrap(s, p, ATOM)), POW)
    }
}
