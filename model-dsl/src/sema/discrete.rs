//! Discrete logic: `when` blocks, their triggers and assignments.

use super::*;

impl<'a> Checker<'a> {
    /// Checks a `when` block: the form and units of its condition, the duration of `held`, and its
    /// assignments, which must assign this model's discrete variables in their units.
    pub(super) fn check_when(&mut self, w: &'a When) {
        let cond = w.trigger.cond();
        if let Trigger::Held { duration, .. } = &w.trigger {
            let v = self.eval(duration, Cx::any(None));
            self.expect_unit(v, Dim::time(), duration.span, true, |found| {
                format!("the duration of `held` must be a time in s, but this is {found}")
            });
        }
        self.check_when_form(cond, w.trigger.span());
        let mut seen: HashMap<String, Span> = HashMap::new();
        for a in &w.assigns {
            let v = self.eval(&a.value, Cx::any(None));
            let name = match a.target.parts.as_slice() {
                [name] => name,
                [comp, member] => {
                    self.error(
                        a.target.span,
                        format!("`when` assigns `{}.{}`, a member of a component", comp.name, member.name),
                        "expected a discrete variable of this model",
                    );
                    self.note(
                        "a `when` block assigns its own model's discrete variables; to change a \
                         component's behaviour, connect a discrete variable to one of its inputs",
                    );
                    continue;
                }
                _ => {
                    self.deep_path(&a.target);
                    continue;
                }
            };
            let Some(sym) = self.syms.get(&name.name).cloned() else {
                self.undefined(&name.name, name.span, None);
                continue;
            };
            if sym.kind != Kind::Discrete {
                self.error(
                    name.span,
                    format!(
                        "`when` assigns `{}`, which is {}, not a discrete variable",
                        name.name,
                        sym.kind.describe()
                    ),
                    "expected a discrete variable",
                );
                let hint = match sym.kind {
                    Kind::State | Kind::Coord | Kind::Speed => {
                        "states change only through their equations; a `when` block assigns \
                         variables declared with `discrete NAME: UNIT = INIT`"
                    }
                    Kind::Param => {
                        "parameters are fixed during a run; declare it with `discrete` if events \
                         change it"
                    }
                    _ => "a `when` block assigns variables declared with `discrete NAME: UNIT = INIT`",
                };
                self.note(hint);
                continue;
            }
            if let Some(first) = seen.get(&name.name).copied() {
                let line = self.line(first);
                self.error(
                    name.span,
                    format!("`{}` is assigned twice in one `when` block", name.name),
                    "expected one assignment per variable",
                );
                self.note(format!("the first assignment is on line {line}"));
                continue;
            }
            seen.insert(name.name.clone(), name.span);
            if let Some(unit) = &sym.unit {
                let written = sym.unit_text.clone().unwrap_or_else(|| unit.to_string());
                self.expect_unit(v, unit.dim, a.value.span, true, |found| {
                    format!(
                        "the value assigned to `{}` is {found}, but `{}` is declared in `{written}`",
                        name.name, name.name
                    )
                });
            }
        }
    }

    /// Reports every part of a `when` condition that is not a comparison with `<`, `<=`, `>` or
    /// `>=`, or several of them joined with `or`; checks the names and units of every part.
    pub(super) fn check_when_form(&mut self, e: &'a Expr, trigger: Span) {
        match &e.kind {
            ExprKind::Call(f, args) if f.name == "held" => {
                for a in args {
                    self.eval(a, Cx::any(None));
                }
            }
            ExprKind::Binary(BinOp::Or, ..) => {}
            _ => {
                self.eval(e, Cx::any(None));
            }
        }
        match &e.kind {
            ExprKind::Binary(BinOp::Or, a, b) => {
                self.check_when_form(a, trigger);
                self.check_when_form(b, trigger);
            }
            ExprKind::Binary(BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge, ..) => {}
            ExprKind::Binary(op @ (BinOp::Eq | BinOp::Ne), ..) => {
                self.error(
                    e.span,
                    format!("`{}` cannot trigger a `when` block", op.symbol()),
                    "expected a comparison with `<`, `<=`, `>` or `>=`",
                );
                self.note(
                    "an event fires when a quantity crosses a threshold, which equality almost \
                     never meets exactly: write `x >= c` for \"x reaches c\"",
                );
            }
            ExprKind::Binary(BinOp::And, ..) => {
                self.error(
                    e.span,
                    "`and` is not allowed in the condition of `when`",
                    "expected comparisons joined with `or`",
                );
                self.note(
                    "a `when` fires when one comparison crosses its threshold; test the other \
                     inside the assigned value, as in `d = if c > 0 { 1 } else { d }`",
                );
            }
            ExprKind::Unary(UnOp::Not, _) => {
                self.error(
                    e.span,
                    "`not` is not allowed in the condition of `when`",
                    "expected a comparison",
                );
                self.note("write the opposite comparison: `not (a > b)` is `a <= b`");
            }
            ExprKind::Call(f, _) if f.name == "held" => {
                self.error(
                    e.span,
                    "`held(..)` must be the whole condition of `when`",
                    "not allowed inside another condition",
                );
                self.note("write one `when held(COND, DURATION)` per timer");
            }
            _ => {
                let what = if trigger == e.span && !matches!(e.kind, ExprKind::If(..)) {
                    "the condition of `when` must be a comparison"
                } else {
                    "each part of a `when` condition must be a comparison"
                };
                self.error(e.span, what, "expected a comparison like `x > 0`");
                self.note(
                    "a `when` condition is a comparison with `<`, `<=`, `>` or `>=`, or several \
                     joined with `or`",
                );
            }
        }
    }
}
