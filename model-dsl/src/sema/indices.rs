//! Indices: classified by form, then checked against the array's size.

use super::*;

/// An index expression by its form.
pub(super) enum IndexForm {
    /// The loop variable plus a constant offset: `i`, `i + 1`, `i - 1`.
    Loop(i64),
    /// An integer constant: a literal plus multiples of size parameters.
    Const(Linear),
    /// Anything else.
    Bad,
}

/// An integer `c + sum(k * p)` over size parameters `p`.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct Linear {
    c: i64,
    terms: BTreeMap<String, i64>,
}

impl Linear {
    pub(super) fn add(mut self, other: Linear, sign: i64) -> Linear {
        self.c = self.c.saturating_add(other.c.saturating_mul(sign));
        for (p, k) in other.terms {
            let entry = self.terms.entry(p).or_insert(0);
            *entry = entry.saturating_add(k.saturating_mul(sign));
        }
        self.terms.retain(|_, k| *k != 0);
        self
    }

    pub(super) fn scale(mut self, f: i64) -> Linear {
        self.c = self.c.saturating_mul(f);
        for k in self.terms.values_mut() {
            *k = k.saturating_mul(f);
        }
        self.terms.retain(|_, k| *k != 0);
        self
    }
}

impl<'a> Checker<'a> {
    /// Classifies an index expression by its form.
    pub(super) fn classify_index(&self, e: &Expr, cx: Cx<'a>) -> IndexForm {
        let var = cx.lp.map(|f| f.var.name.as_str());
        let is_var = |e: &Expr| matches!(&e.kind, ExprKind::Name(p) if p.parts.len() == 1 && Some(p.parts[0].name.as_str()) == var);
        if is_var(e) {
            return IndexForm::Loop(0);
        }
        if let ExprKind::Binary(op @ (BinOp::Add | BinOp::Sub), a, b) = &e.kind {
            if is_var(a) {
                if let Some(k) = int_literal(b) {
                    return IndexForm::Loop(if *op == BinOp::Add { k } else { k.saturating_neg() });
                }
            }
            if *op == BinOp::Add && is_var(b) {
                if let Some(k) = int_literal(a) {
                    return IndexForm::Loop(k);
                }
            }
        }
        match self.linear(e, var) {
            Some(lin) => IndexForm::Const(lin),
            None => IndexForm::Bad,
        }
    }

    /// An integer constant expression of literals and size parameters, as a linear form.
    pub(super) fn linear(&self, e: &Expr, var: Option<&str>) -> Option<Linear> {
        match &e.kind {
            ExprKind::Number(_) => Some(Linear { c: int_literal(e)?, terms: BTreeMap::new() }),
            ExprKind::Name(p) if p.parts.len() == 1 => {
                let name = &p.parts[0].name;
                if Some(name.as_str()) == var || !self.size_params.contains(name) {
                    return None;
                }
                Some(Linear { c: 0, terms: BTreeMap::from([(name.clone(), 1)]) })
            }
            ExprKind::Unary(UnOp::Neg, a) => Some(self.linear(a, var)?.scale(-1)),
            ExprKind::Binary(BinOp::Add, a, b) => Some(self.linear(a, var)?.add(self.linear(b, var)?, 1)),
            ExprKind::Binary(BinOp::Sub, a, b) => Some(self.linear(a, var)?.add(self.linear(b, var)?, -1)),
            ExprKind::Binary(BinOp::Mul, a, b) => {
                if let Some(k) = int_literal(a) {
                    Some(self.linear(b, var)?.scale(k))
                } else {
                    Some(self.linear(a, var)?.scale(int_literal(b)?))
                }
            }
            _ => None,
        }
    }

    /// Checks an index of the array `name` of the given size. `foreign` marks a component's array,
    /// whose size parameters belong to another model.
    pub(super) fn check_index(
        &mut self,
        name: &str,
        size: &SizeRef,
        idx: &'a Expr,
        cx: Cx<'a>,
        foreign: bool,
    ) {
        match self.classify_index(idx, cx) {
            IndexForm::Loop(k) => {
                let Some(f) = cx.lp else { return };
                let loop_size = self.loop_size(f);
                let var = &f.var.name;
                if foreign && !matches!(size, SizeRef::Literal(_)) {
                    self.error(
                        idx.span,
                        format!("`{name}` is a component's array; its size is not this loop's size"),
                        "expected a constant index",
                    );
                    return;
                }
                if loop_size != SizeRef::Unknown && *size != SizeRef::Unknown && loop_size != *size {
                    self.error(
                        idx.span,
                        format!(
                            "`{name}` has size `{}`, but the loop over `{var}` runs to `{}`",
                            size.text(),
                            loop_size.text()
                        ),
                        format!("expected an array of size `{}`", loop_size.text()),
                    );
                    return;
                }
                if k != 0 && !f.cyclic {
                    let n = loop_size.text();
                    let reach = if k > 0 {
                        format!("reaches `{}` when `{var}` is `{n}`", offset_text(&n, k))
                    } else {
                        format!("reaches `{}` when `{var}` is `1`", 1 + k)
                    };
                    self.error(
                        idx.span,
                        format!(
                            "index `{}` of `{name}` is out of range in this loop",
                            self.snippet(idx.span)
                        ),
                        reach,
                    );
                    self.note(format!(
                        "`{name}` has the indices 1 to {n}; only a `cyclic` loop wraps an index around"
                    ));
                }
            }
            IndexForm::Const(lin) => self.check_const_index(name, size, idx, &lin, foreign),
            IndexForm::Bad => {
                let before = self.diags.len();
                // Names in a malformed index are still resolved, so that a typo is reported as one.
                let v = self.eval(idx, Cx { rule: Rule::Any, ..cx });
                if self.diags.len() > before || v.dim.is_none() && !v.boolean {
                    return;
                }
                let var = cx.lp.map_or("i".to_string(), |f| f.var.name.clone());
                self.error(
                    idx.span,
                    format!("`{}` is not a valid index", self.snippet(idx.span)),
                    "expected an integer index",
                );
                if cx.lp.is_some() {
                    self.note(format!(
                        "an index is `{var}`, `{var} + K` or `{var} - K` with K a whole number, or a constant like `1`, `n` or `n - 1` made of whole numbers and array sizes"
                    ));
                } else {
                    self.note("an index outside a `for` block is a constant like `1`, `n` or `n - 1` made of whole numbers and array sizes");
                }
            }
        }
    }

    pub(super) fn check_const_index(
        &mut self,
        name: &str,
        size: &SizeRef,
        idx: &Expr,
        lin: &Linear,
        foreign: bool,
    ) {
        let shown = self.snippet(idx.span);
        let range = format!("`{name}` has the indices 1 to {}", size.text());
        if lin.terms.is_empty() {
            if lin.c < 1 {
                self.error(
                    idx.span,
                    format!("index `{shown}` of `{name}` is out of range"),
                    "expected an index of at least 1",
                );
                self.note(format!("arrays are 1-based: {range}"));
            } else if let SizeRef::Literal(n) = size {
                if lin.c > *n {
                    self.error(
                        idx.span,
                        format!("index `{shown}` of `{name}` is out of range"),
                        format!("expected at most {n}"),
                    );
                    self.note(range);
                }
            }
            return;
        }
        if foreign {
            self.error(
                idx.span,
                format!("`{name}` is a component's array; it cannot be indexed with this model's sizes"),
                "expected a whole number",
            );
            return;
        }
        if let SizeRef::Param(p) = size {
            let only_size = lin.terms.len() == 1 && lin.terms.get(p) == Some(&1);
            if only_size && lin.c > 0 {
                self.error(
                    idx.span,
                    format!("index `{shown}` of `{name}` is out of range"),
                    format!("expected at most `{p}`"),
                );
                self.note(range);
            } else if lin.terms.get(p).is_some_and(|k| *k < 0) || lin.terms.get(p).is_some_and(|k| *k > 1) {
                self.error(
                    idx.span,
                    format!("index `{shown}` of `{name}` is out of range for some `{p}`"),
                    format!("expected an index from 1 to `{p}`"),
                );
                self.note(range);
            }
        }
    }
}

/// The value of a whole-number literal.
pub(super) fn int_literal(e: &Expr) -> Option<i64> {
    match &e.kind {
        ExprKind::Number(x) if x.fract() == 0.0 && x.abs() < 1e15 => Some(*x as i64),
        _ => None,
    }
}

/// `n+1`, `n-2`, or `n` for an offset from a size written as text.
pub(super) fn offset_text(n: &str, k: i64) -> String {
    match (n.parse::<i64>(), k) {
        (Ok(v), _) => v.saturating_add(k).to_string(),
        (Err(_), 0) => n.to_string(),
        (Err(_), k) if k > 0 => format!("{n}+{k}"),
        (Err(_), k) => format!("{n}{k}"),
    }
}
