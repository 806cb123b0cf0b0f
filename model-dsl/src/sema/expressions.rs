//! Expressions: each gets a unit, or an error; calls are checked against the built-in functions.

use super::*;

/// The built-in functions and the number of arguments each takes.
pub(super) const FUNCTIONS: [(&str, Arity); 23] = [
    ("sin", Arity::Exactly(1)),
    ("cos", Arity::Exactly(1)),
    ("tan", Arity::Exactly(1)),
    ("asin", Arity::Exactly(1)),
    ("acos", Arity::Exactly(1)),
    ("atan", Arity::Exactly(1)),
    ("atan2", Arity::Exactly(2)),
    ("sinh", Arity::Exactly(1)),
    ("cosh", Arity::Exactly(1)),
    ("tanh", Arity::Exactly(1)),
    ("exp", Arity::Exactly(1)),
    ("ln", Arity::Exactly(1)),
    ("log", Arity::Exactly(1)),
    ("log10", Arity::Exactly(1)),
    ("sqrt", Arity::Exactly(1)),
    ("abs", Arity::Exactly(1)),
    ("sign", Arity::Exactly(1)),
    ("min", Arity::AtLeast(2)),
    ("max", Arity::AtLeast(2)),
    ("sat", Arity::Exactly(3)),
    ("floor", Arity::Exactly(1)),
    ("mod", Arity::Exactly(2)),
    ("delta", Arity::Exactly(1)),
];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Arity {
    Exactly(usize),
    AtLeast(usize),
}

impl Arity {
    pub(super) fn accepts(self, n: usize) -> bool {
        match self {
            Arity::Exactly(k) => n == k,
            Arity::AtLeast(k) => n >= k,
        }
    }

    pub(super) fn describe(self) -> String {
        let plural = |k: usize| if k == 1 { "argument" } else { "arguments" };
        match self {
            Arity::Exactly(k) => format!("{k} {}", plural(k)),
            Arity::AtLeast(k) => format!("at least {k} {}", plural(k)),
        }
    }
}

impl<'a> Checker<'a> {
    pub(super) fn eval(&mut self, e: &'a Expr, cx: Cx<'a>) -> Val {
        match &e.kind {
            ExprKind::Number(x) => Val::number(*x),
            ExprKind::Name(path) => self.eval_name(path, None, cx),
            ExprKind::Index(path, idx) => self.eval_name(path, Some(idx), cx),
            ExprKind::Call(f, args) => self.eval_call(f, args, e.span, cx),
            ExprKind::Unary(UnOp::Neg, a) => {
                let v = self.eval(a, cx);
                if !self.need_number(v, a.span) {
                    return Val::unknown();
                }
                Val { dim: v.dim, konst: v.konst.map(|k| -k), boolean: false }
            }
            ExprKind::Unary(UnOp::Not, a) => {
                let v = self.eval(a, cx);
                self.need_condition(v, a.span, "`not`");
                Val::condition()
            }
            ExprKind::Binary(op, a, b) => self.eval_binary(*op, a, b, cx),
            ExprKind::If(c, a, b) => {
                let vc = self.eval(c, cx);
                if !vc.boolean && vc.dim.is_some() {
                    self.error(
                        c.span,
                        "the condition of an `if` must be a comparison or a logical expression",
                        "expected a comparison like `x > 0`",
                    );
                }
                let va = self.eval(a, cx);
                let vb = self.eval(b, cx);
                if !self.need_number(va, a.span) | !self.need_number(vb, b.span) {
                    return Val::unknown();
                }
                let dim = self.same_dims(va, vb, b.span, |l, r| {
                    format!(
                        "the branches of this `if` have different units: the first is {l}, the second {r}"
                    )
                });
                Val::of(dim)
            }
            ExprKind::Sum(sum) => self.eval_sum(sum, e.span, cx),
        }
    }

    /// A reduction `sum(i in 1..n, body)`: the range as for a loop, the body checked with the index
    /// rules of a loop over it, and the unit of the body.
    pub(super) fn eval_sum(&mut self, sum: &'a SumExpr, span: Span, cx: Cx<'a>) -> Val {
        if let Some(outer) = cx.lp {
            let inner = if outer.items.is_empty() { "another `sum`" } else { "a `for` loop" };
            self.error(
                span,
                format!("a `sum` cannot be nested inside {inner}"),
                format!("nested inside {inner}"),
            );
            self.note("a sum is a scalar: define it with a `let` outside the loop and use that name here");
            return Val::unknown();
        }
        if cx.rule != Rule::Any {
            self.not_constant(span, cx.rule, "a `sum`");
            return Val::unknown();
        }
        self.check_range(&sum.range, true);
        let v = self.eval(&sum.body, Cx { lp: Some(&sum.range), ..cx });
        if !self.need_number(v, sum.body.span) {
            return Val::unknown();
        }
        Val::of(v.dim)
    }

    /// Reports a condition used as a number; returns whether `v` is a number.
    pub(super) fn need_number(&mut self, v: Val, span: Span) -> bool {
        if v.boolean {
            self.error(span, "a condition is not a number", "expected a number, found a comparison");
            self.note("use `if COND { a } else { b }` to choose a value by a condition");
            return false;
        }
        true
    }

    pub(super) fn need_condition(&mut self, v: Val, span: Span, op: &str) {
        if !v.boolean && v.dim.is_some() {
            self.error(span, format!("{op} needs a condition"), "expected a comparison like `x > 0`");
        }
    }

    /// The common dimension of two values that must agree; `0` agrees with anything. On a mismatch
    /// the right value is blamed (the left when it is a plain number other than 0).
    /// `message` gets both values described, as "in `m`" or "a plain number".
    pub(super) fn same_dims(
        &mut self,
        a: Val,
        b: Val,
        span: Span,
        message: impl FnOnce(String, String) -> String,
    ) -> Option<Dim> {
        let (da, db) = (a.dim?, b.dim?);
        if a.is_zero() {
            return Some(db);
        }
        if b.is_zero() || da == db {
            return Some(da);
        }
        self.error(span, message(describe(a), describe(b)), format!("expected {}", fmt_dim(da)));
        if b.konst.is_some() {
            self.note("a number other than 0 has no unit; multiply it by a parameter that has one");
        }
        None
    }

    pub(super) fn eval_binary(&mut self, op: BinOp, a: &'a Expr, b: &'a Expr, cx: Cx<'a>) -> Val {
        let va = self.eval(a, cx);
        let vb = self.eval(b, cx);
        match op {
            BinOp::And | BinOp::Or => {
                self.need_condition(va, a.span, &format!("`{}`", op.symbol()));
                self.need_condition(vb, b.span, &format!("`{}`", op.symbol()));
                return Val::condition();
            }
            _ => {}
        }
        if !self.need_number(va, a.span) | !self.need_number(vb, b.span) {
            return if is_comparison(op) { Val::condition() } else { Val::unknown() };
        }
        let sym = op.symbol();
        match op {
            BinOp::Add
            | BinOp::Sub
            | BinOp::Lt
            | BinOp::Le
            | BinOp::Gt
            | BinOp::Ge
            | BinOp::Eq
            | BinOp::Ne => {
                // When the left side is a plain number other than 0, it is the culprit.
                let (blame, left, right) = if va.konst.is_some() && !va.is_zero() && vb.konst.is_none() {
                    (a.span, vb, va)
                } else {
                    (b.span, va, vb)
                };
                let swapped = blame != b.span;
                let dim = self.same_dims(left, right, blame, |l, r| {
                    let (l, r) = if swapped { (r, l) } else { (l, r) };
                    format!("mismatched units in `{sym}`: the left side is {l}, the right side {r}")
                });
                if is_comparison(op) {
                    return Val::condition();
                }
                let konst = match (va.konst, vb.konst) {
                    (Some(x), Some(y)) => Some(if op == BinOp::Add { x + y } else { x - y }),
                    _ => None,
                };
                Val { dim, konst, boolean: false }
            }
            BinOp::Mul | BinOp::Div => {
                let dim = match (va.dim, vb.dim) {
                    (Some(x), Some(y)) => Some(if op == BinOp::Mul { x * y } else { x / y }),
                    _ => None,
                };
                let konst = match (va.konst, vb.konst) {
                    (Some(x), Some(y)) => Some(if op == BinOp::Mul { x * y } else { x / y }),
                    _ => None,
                };
                Val { dim, konst, boolean: false }
            }
            BinOp::Pow => self.eval_pow(va, vb, a, b),
            BinOp::And | BinOp::Or => Val::condition(),
        }
    }

    pub(super) fn eval_pow(&mut self, va: Val, vb: Val, a: &Expr, b: &Expr) -> Val {
        if let Some(d) = vb.dim {
            if !d.is_dimensionless() {
                self.error(
                    b.span,
                    format!("an exponent must be dimensionless, this one is in {}", fmt_dim(d)),
                    "expected a plain number",
                );
                return Val::unknown();
            }
        }
        let konst = match (va.konst, vb.konst) {
            (Some(x), Some(y)) => Some(x.powf(y)),
            _ => None,
        };
        let Some(base) = va.dim else { return Val::unknown() };
        if base.is_dimensionless() {
            return Val { dim: Some(Dim::ONE), konst, boolean: false };
        }
        let Some(k) = vb.konst else {
            if vb.dim.is_some() {
                self.error(
                    b.span,
                    format!("the exponent of a quantity in {} must be a constant number", fmt_dim(base)),
                    "expected a number like `2`",
                );
                self.note(format!(
                    "the unit of `{}` to this power would depend on the value of the exponent",
                    self.snippet(a.span)
                ));
            }
            return Val::unknown();
        };
        match base.powf(k) {
            Some(d) => Val { dim: Some(d), konst, boolean: false },
            None => {
                self.error(
                    b.span,
                    format!(
                        "{} to the power {} has no unit this language can express",
                        fmt_dim(base),
                        fmt_num(k)
                    ),
                    "expected an exponent that gives whole or half powers of each unit",
                );
                Val::unknown()
            }
        }
    }

    pub(super) fn eval_call(&mut self, f: &Ident, args: &'a [Expr], span: Span, cx: Cx<'a>) -> Val {
        if f.name == "held" && !self.syms.contains_key("held") {
            for a in args {
                self.eval(a, cx);
            }
            self.error(span, "`held(..)` is only allowed as the condition of `when`", "not a function");
            self.note("`when held(x > 3, 0.5) { ... }` fires when `x > 3` has held for 0.5 s");
            return Val::unknown();
        }
        if f.name == "der" {
            self.error(
                span,
                "`der(..)` is not allowed in an expression",
                "expected `der` only as an equation target",
            );
            self.note("write `der(x) = EXPR` as an item; to use the derivative of a state, use the expression it equals");
            return Val::unknown();
        }
        let inner = Cx { delta_ok: cx.delta_ok && f.name != "delta", ..cx };
        let vals: Vec<Val> = args.iter().map(|a| self.eval(a, inner)).collect();
        let builtin = FUNCTIONS.iter().find(|(n, _)| *n == f.name).map(|(_, a)| *a);
        if let Some(arity) = builtin {
            if f.name == "delta" && !cx.delta_ok {
                self.error(
                    span,
                    "`delta(..)` is only allowed in `virtual_work`",
                    "not inside `virtual_work`",
                );
                self.note(
                    "`delta(q)` is the virtual displacement of `q`, used in `virtual_work = T*delta(q)`",
                );
                return Val::unknown();
            }
            if !arity.accepts(args.len()) {
                let n = args.len();
                self.error(
                    span,
                    format!(
                        "`{}` takes {} but {n} {} given",
                        f.name,
                        arity.describe(),
                        if n == 1 { "was" } else { "were" }
                    ),
                    format!("expected {}", arity.describe()),
                );
                return Val::unknown();
            }
            for (v, a) in vals.iter().zip(args) {
                if !self.need_number(*v, a.span) {
                    return Val::unknown();
                }
            }
            return self.builtin_unit(f, args, &vals);
        }
        if let Some(sym) = self.syms.get(&f.name).cloned() {
            if sym.kind != Kind::Table {
                self.error(
                    f.span,
                    format!("`{}` is {}, not a function or table", f.name, sym.kind.describe()),
                    "cannot be called",
                );
                return Val::unknown();
            }
            if cx.rule != Rule::Any {
                self.not_constant(f.span, cx.rule, &format!("table `{}`", f.name));
                return Val::unknown();
            }
            if args.len() != 1 {
                let n = args.len();
                self.error(
                    span,
                    format!(
                        "table `{}` takes 1 argument but {n} {} given",
                        f.name,
                        if n == 1 { "was" } else { "were" }
                    ),
                    "expected 1 argument",
                );
                return Val::unknown();
            }
            if let (Some(arg_unit), Some(v), Some(a)) = (&sym.arg_unit, vals.first(), args.first()) {
                if self.need_number(*v, a.span) {
                    self.expect_unit(*v, arg_unit.dim, a.span, false, |found| {
                        format!("the argument of table `{}` is {found}", f.name)
                    });
                }
            }
            return Val::of(sym.unit.map(|u| u.dim));
        }
        let candidates: Vec<&str> = FUNCTIONS
            .iter()
            .map(|(n, _)| *n)
            .filter(|n| *n != "delta")
            .chain(self.syms.iter().filter(|(_, s)| s.kind == Kind::Table).map(|(n, _)| n.as_str()))
            .collect();
        let suggestion = suggest(&f.name, candidates.iter().copied()).map(str::to_string);
        self.error(
            f.span,
            format!("unknown function `{}`", f.name),
            "not a built-in function or a table of this model",
        );
        match suggestion {
            Some(s) => self.note(format!("did you mean `{s}`?")),
            None => {
                let names: Vec<&str> = FUNCTIONS.iter().map(|(n, _)| *n).filter(|n| *n != "delta").collect();
                self.note(format!("the built-in functions are {}", names.join(", ")));
            }
        }
        Val::unknown()
    }

    /// The unit of a built-in function's result, after checking its arguments' units. The number of
    /// arguments has been checked.
    pub(super) fn builtin_unit(&mut self, f: &Ident, args: &[Expr], vals: &[Val]) -> Val {
        let name = f.name.as_str();
        match name {
            "sin" | "cos" | "tan" | "asin" | "acos" | "atan" | "sinh" | "cosh" | "tanh" | "exp" | "ln"
            | "log" | "log10" => {
                if let (Some(v), Some(a)) = (vals.first(), args.first()) {
                    self.expect_unit(*v, Dim::ONE, a.span, false, |found| {
                        format!("`{name}` needs a dimensionless argument, but this one is {found}")
                    });
                }
                Val::of(Some(Dim::ONE))
            }
            "atan2" => {
                if let (Some(y), Some(x), Some(xa)) = (vals.first(), vals.get(1), args.get(1)) {
                    self.same_dims(*y, *x, xa.span, |l, r| {
                        format!("the arguments of `atan2` must have the same unit: the first is {l}, the second {r}")
                    });
                }
                Val::of(Some(Dim::ONE))
            }
            "sqrt" => {
                let Some(v) = vals.first() else { return Val::unknown() };
                let Some(d) = v.dim else { return Val::unknown() };
                match d.sqrt() {
                    Some(r) => Val { dim: Some(r), konst: v.konst.map(f64::sqrt), boolean: false },
                    None => {
                        let span = args.first().map_or(f.span, |a| a.span);
                        self.error(
                            span,
                            format!(
                                "the square root of {} has no unit this language can express",
                                fmt_dim(d)
                            ),
                            "expected whole powers of each unit",
                        );
                        Val::unknown()
                    }
                }
            }
            "abs" => {
                let v = vals.first().copied().unwrap_or_else(Val::unknown);
                Val { dim: v.dim, konst: v.konst.map(f64::abs), boolean: false }
            }
            "sign" => Val::of(Some(Dim::ONE)),
            "floor" => {
                if let (Some(v), Some(a)) = (vals.first(), args.first()) {
                    self.expect_unit(*v, Dim::ONE, a.span, false, |found| {
                        format!("`floor` needs a dimensionless argument, but this one is {found}")
                    });
                }
                Val {
                    dim: Some(Dim::ONE),
                    konst: vals.first().and_then(|v| v.konst).map(f64::floor),
                    boolean: false,
                }
            }
            "mod" => {
                let (Some(x), Some(y), Some(ya)) = (vals.first(), vals.get(1), args.get(1)) else {
                    return Val::unknown();
                };
                let dim = self.same_dims(*x, *y, ya.span, |l, r| {
                    format!(
                        "the arguments of `mod` must have the same unit: the first is {l}, the second {r}"
                    )
                });
                Val::of(dim)
            }
            "min" | "max" | "sat" => {
                let mut acc = vals.first().copied().unwrap_or_else(Val::unknown);
                for (v, a) in vals.iter().zip(args).skip(1) {
                    let dim = self.same_dims(acc, *v, a.span, |l, r| {
                        format!("the arguments of `{name}` must have the same unit: one is {l}, another {r}")
                    });
                    acc = Val { dim, konst: if acc.is_zero() { v.konst } else { acc.konst }, boolean: false };
                    if dim.is_none() {
                        return Val::unknown();
                    }
                }
                Val::of(acc.dim)
            }
            "delta" => {
                let v = vals.first().copied().unwrap_or_else(Val::unknown);
                Val::of(v.dim)
            }
            _ => Val::unknown(),
        }
    }

    pub(super) fn not_constant(&mut self, span: Span, rule: Rule, what: &str) {
        match rule {
            Rule::ParamDefault(_) => {
                self.error(span, "a parameter's default must be constant", format!("{what} is not constant"));
                self.note("a default may use numbers, `pi`, parameters declared before it and components' parameters");
            }
            Rule::Constant(place) => {
                self.error(span, format!("{place} must be constant"), format!("{what} is not constant"));
                self.note("a constant may use numbers, `pi`, parameters and components' parameters");
            }
            Rule::Any => {}
        }
    }

    pub(super) fn eval_name(&mut self, path: &Path, index: Option<&'a Expr>, cx: Cx<'a>) -> Val {
        if cx.rule != Rule::Any && path.parts.len() >= 2 {
            return self.eval_component_param(path, index, cx);
        }
        let (id, member) = match path.parts.as_slice() {
            [id] => (id, None),
            [comp, member] => (comp, Some(member)),
            _ => return self.eval_deep_param(path, index),
        };
        if let Some(member) = member {
            return self.eval_member(id, member, path.span, index, cx);
        }
        if let Some(f) = cx.lp {
            if f.var.name == id.name {
                if let Some(idx) = index {
                    self.error(
                        idx.span,
                        format!("the loop variable `{}` is not an array", id.name),
                        "expected no index",
                    );
                }
                return Val::of(Some(Dim::ONE));
            }
        }
        // A declared `pi` or `t` has been reported; uses of the name still mean the built-in.
        if !self.syms.contains_key(&id.name) && (id.name == "pi" || id.name == "t") {
            if let Some(idx) = index {
                self.error(idx.span, format!("`{}` is not an array", id.name), "expected no index");
            }
            if id.name == "pi" {
                return Val::number(std::f64::consts::PI);
            }
            if cx.rule != Rule::Any {
                self.not_constant(id.span, cx.rule, "the time `t`");
                return Val::unknown();
            }
            return Val::of(Some(Dim::time()));
        }
        let Some(sym) = self.syms.get(&id.name).cloned() else {
            if self.components.contains_key(&id.name) {
                self.error(
                    id.span,
                    format!("`{}` is a component, not a value", id.name),
                    format!("expected one of its names, as in `{}.x`", id.name),
                );
            } else {
                self.undefined(&id.name, id.span, cx.lp);
            }
            return Val::unknown();
        };
        match cx.rule {
            Rule::Any => {}
            Rule::ParamDefault(order) => {
                if sym.kind != Kind::Param {
                    self.not_constant(id.span, cx.rule, &format!("`{}`, {},", id.name, sym.kind.describe()));
                    return Val::unknown();
                }
                if sym.order >= order {
                    let what = if sym.order == order { "itself" } else { "a parameter declared after it" };
                    self.error(
                        id.span,
                        format!("a parameter's default cannot use {what}"),
                        format!("`{}` is not declared before this default", id.name),
                    );
                    self.note("a default may use numbers, `pi` and parameters declared before it");
                    return Val::unknown();
                }
            }
            Rule::Constant(_) => {
                if sym.kind != Kind::Param {
                    self.not_constant(id.span, cx.rule, &format!("`{}`, {},", id.name, sym.kind.describe()));
                    return Val::unknown();
                }
            }
        }
        if sym.kind == Kind::Output && sym.size.is_some() {
            self.error(
                path.span,
                format!("`{}` is an indexed output; it cannot be used in an expression", id.name),
                "an indexed output is only recorded",
            );
            self.note(format!(
                "define the value as an indexed let, `let {}_v[i] = ...`, and use it both here and in the output",
                id.name
            ));
            return Val::unknown();
        }
        if sym.kind == Kind::Table {
            self.error(
                path.span,
                format!("`{}` is a table; it must be called", id.name),
                format!("expected `{}(x)`", id.name),
            );
            return Val::unknown();
        }
        match (&sym.size, index) {
            (None, None) => {}
            (None, Some(idx)) => {
                self.error(
                    idx.span,
                    format!("`{}` is not an array; it cannot be indexed", id.name),
                    format!("expected no index: `{}` is a scalar", id.name),
                );
                return Val::unknown();
            }
            (Some(size), None) => {
                let var = cx.lp.map_or("i", |f| f.var.name.as_str());
                self.error(
                    path.span,
                    format!("`{}` is an array and must be indexed", id.name),
                    format!("expected `{}[{var}]` or another index", id.name),
                );
                self.note(format!(
                    "`{}` has the elements `{}[1]` to `{}[{}]`",
                    id.name,
                    id.name,
                    id.name,
                    size.text()
                ));
                return Val::unknown();
            }
            (Some(size), Some(idx)) => {
                let size = size.clone();
                self.check_index(&id.name, &size, idx, cx, false);
            }
        }
        Val::of(sym.unit.map(|u| u.dim))
    }

    pub(super) fn eval_member(
        &mut self,
        comp: &Ident,
        member: &Ident,
        span: Span,
        index: Option<&'a Expr>,
        cx: Cx<'a>,
    ) -> Val {
        let Some(sym) = self.member(comp, member) else { return Val::unknown() };
        let shown = format!("{}.{}", comp.name, member.name);
        if cx.rule != Rule::Any {
            self.not_constant(span, cx.rule, &format!("`{shown}`"));
            return Val::unknown();
        }
        if sym.kind == Kind::Output && sym.size.is_some() {
            self.error(span, format!("`{shown}` is an indexed output of a component"), "expected a value");
            self.note("an indexed output is only recorded; give the component a scalar output, e.g. a `sum`");
            return Val::unknown();
        }
        if sym.kind == Kind::Table {
            self.error(span, format!("`{shown}` is a table of a component"), "expected a value");
            self.note(
                "a table can only be called in the model that declares it; give the component an output",
            );
            return Val::unknown();
        }
        match (&sym.size, index) {
            (None, None) => {}
            (None, Some(idx)) => {
                self.error(
                    idx.span,
                    format!("`{shown}` is not an array; it cannot be indexed"),
                    "expected no index",
                );
                return Val::unknown();
            }
            (Some(_), None) => {
                self.error(
                    span,
                    format!("`{shown}` is an array and must be indexed"),
                    format!("expected `{shown}[1]` or another index"),
                );
                return Val::unknown();
            }
            (Some(size), Some(idx)) => {
                let size = size.clone();
                self.check_index(&shown, &size, idx, cx, true);
            }
        }
        Val::of(sym.unit.map(|u| u.dim))
    }

    /// The member of a component at a path of two or more parts (`motor.em.T_FL`), with the path as
    /// written, reporting an unknown component or member.
    fn component_member(&mut self, path: &Path) -> Option<(Sym, String)> {
        let (first, rest) = path.parts.split_first()?;
        let Some(c) = self.components.get(&first.name) else {
            self.unknown_component(first);
            return None;
        };
        let model = c.model.clone();
        self.member_at(&model, rest, std::slice::from_ref(first))
    }

    /// A component's parameter in a constant (a default, a `set` or modifier value), at any depth:
    /// `motor.em.T_FL`. Constants are computed when the model is compiled, so the path may reach
    /// further than an equation's one level; the value is the parameter's default after every
    /// `set` and modifier, and the parameter becomes structural (it cannot change at run time).
    fn eval_component_param(&mut self, path: &Path, index: Option<&'a Expr>, cx: Cx<'a>) -> Val {
        let Some((sym, shown)) = self.component_member(path) else { return Val::unknown() };
        if sym.kind != Kind::Param {
            self.not_constant(path.span, cx.rule, &format!("`{shown}`, {},", sym.kind.describe()));
            return Val::unknown();
        }
        if let Some(idx) = index {
            self.error(
                idx.span,
                format!("`{shown}` is indexed in a constant"),
                "a constant may use a component's scalar parameters",
            );
            return Val::unknown();
        }
        if sym.size.is_some() {
            self.error(
                path.span,
                format!("`{shown}` is an array parameter of a component"),
                "a constant may use a component's scalar parameters",
            );
            return Val::unknown();
        }
        Val::of(sym.unit.map(|u| u.dim))
    }

    /// A parameter of a component's component, `drive.gb.eta_gb`, in an equation, a let or an
    /// output. Parameters are the one kind of member that may be reached through more than one
    /// component: they are fixed during a run, so using one does not reach into another model's
    /// equations. Anything else deeper than one level needs an output of the component.
    fn eval_deep_param(&mut self, path: &Path, index: Option<&'a Expr>) -> Val {
        let Some((sym, shown)) = self.component_member(path) else { return Val::unknown() };
        if sym.kind != Kind::Param || sym.size.is_some() || index.is_some() {
            let what = if sym.kind == Kind::Param { "an array parameter" } else { sym.kind.describe() };
            self.error(
                path.span,
                format!("`{shown}` reaches through more than one component to {what}"),
                "expected `component.name`, or a scalar parameter deeper down",
            );
            self.note(format!(
                "only scalar parameters may be reached through more than one component; give `{}` an output for the value",
                path.parts[0].name
            ));
            return Val::unknown();
        }
        Val::of(sym.unit.map(|u| u.dim))
    }

    /// Reports an undefined name, with a suggestion when a declared name is close.
    pub(super) fn undefined(&mut self, name: &str, span: Span, lp: Option<&ForBlock>) {
        let mut candidates: Vec<&str> = self.syms.keys().map(String::as_str).collect();
        candidates.extend(["pi", "t"]);
        if let Some(f) = lp {
            candidates.push(f.var.name.as_str());
        }
        let suggestion = suggest(name, candidates.into_iter()).map(str::to_string);
        let is_loop_var = self.loop_vars.contains(name);
        self.error(span, format!("undefined name `{name}`"), "not declared in this model");
        if is_loop_var {
            self.note(format!("`{name}` is a loop variable, defined only inside its `for` block"));
        } else if let Some(s) = suggestion {
            self.note(format!("did you mean `{s}`?"));
        }
    }
}

pub(super) fn is_comparison(op: BinOp) -> bool {
    matches!(op, BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge | BinOp::Eq | BinOp::Ne)
}
