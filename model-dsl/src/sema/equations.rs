//! Equations (`der` and `init`), `for` blocks and their ranges, tables and `lagrangian` blocks.

use super::*;

impl<'a> Checker<'a> {
    pub(super) fn check_der(
        &mut self,
        target: &'a Target,
        value: &'a Expr,
        _span: Span,
        lp: Option<&'a ForBlock>,
    ) {
        let cx = Cx::any(lp);
        let v = self.eval(value, cx);
        let Some(name) = self.own_target(target, "der") else { return };
        let Some(sym) = self.syms.get(&name.name).cloned() else {
            self.undefined(&name.name, name.span, lp);
            return;
        };
        match sym.kind {
            Kind::State => {}
            Kind::Coord | Kind::Speed => {
                self.error(
                    target.span,
                    format!("`der` of {} `{}`", sym.kind.describe(), name.name),
                    "expected a state",
                );
                self.note(
                    "the equations of Lagrangian coordinates and speeds are derived by the compiler \
                     from the `lagrangian` block; remove this `der` equation",
                );
                return;
            }
            kind => {
                self.error(
                    target.span,
                    format!("`der` of {} `{}`", kind.describe(), name.name),
                    "expected a state",
                );
                self.note(format!(
                    "only states have `der` equations; declare `state {}: ...` if it changes in time",
                    name.name
                ));
                return;
            }
        }
        if let Some(first) = self.der_seen.get(&name.name).copied() {
            let line = self.line(first);
            self.error(
                target.span,
                format!("state `{}` has a second `der` equation", name.name),
                "expected one `der` equation per state",
            );
            self.note(format!("the first `der({})` is on line {line}", name.name));
            return;
        }
        // The equation counts even when its target is malformed, so that the state is not also
        // reported as having none.
        self.der_seen.insert(name.name.clone(), target.span);
        if !self.check_element_target(target, &name, &sym, lp, "der") {
            return;
        }
        if let Some(unit) = &sym.unit {
            let expected = unit.dim / Dim::time();
            let written = sym.unit_text.clone().unwrap_or_else(|| unit.to_string());
            self.expect_unit(v, expected, value.span, true, |found| {
                format!(
                    "`der({})` must be in the unit of `{}` per second (`{written}` per second), but this is {found}",
                    name.name, name.name
                )
            });
        }
    }

    /// Checks that a `der` or `init` target names one element the right way: a scalar state outside
    /// loops and unindexed, an array state by the loop variable of a loop over its size. Constant
    /// indices are allowed for `init` outside loops. Returns whether the target is fine.
    pub(super) fn check_element_target(
        &mut self,
        target: &'a Target,
        name: &Ident,
        sym: &Sym,
        lp: Option<&'a ForBlock>,
        what: &str,
    ) -> bool {
        match (&sym.size, lp, &target.index) {
            (None, None, None) => true,
            (None, _, Some(idx)) => {
                self.error(
                    idx.span,
                    format!("`{}` is not an array; it cannot be indexed", name.name),
                    format!("`{}` is a scalar", name.name),
                );
                false
            }
            (None, Some(f), None) => {
                self.error(
                    target.span,
                    format!(
                        "`{what}({})` inside a `for` block would repeat for every `{}`",
                        name.name, f.var.name
                    ),
                    "expected an element of an array",
                );
                self.note(format!("`{}` is a scalar; move this equation out of the loop", name.name));
                false
            }
            (Some(size), None, idx) => {
                if what == "init" {
                    if let Some(idx) = idx {
                        self.check_index(&name.name, size, idx, Cx::any(None), false);
                        return true;
                    }
                }
                let size = size.text();
                self.error(
                    target.span,
                    format!(
                        "`{}` is an array state; its `{what}` must be inside a `for` loop over its size",
                        name.name
                    ),
                    format!("expected `{what}({}[i])` inside `for i in 1..{size}`", name.name),
                );
                false
            }
            (Some(_), Some(f), None) => {
                self.error(
                    target.span,
                    format!("`{}` is an array; `{what}` defines one element in a loop", name.name),
                    format!("expected `{}[{}]`", name.name, f.var.name),
                );
                false
            }
            (Some(size), Some(f), Some(idx)) => {
                let is_var = matches!(&idx.kind, ExprKind::Name(p) if p.parts.len() == 1 && p.parts[0].name == f.var.name);
                if !is_var {
                    self.error(
                        idx.span,
                        format!(
                            "`{what}` in a `for` block must define element `{}` of `{}`",
                            f.var.name, name.name
                        ),
                        format!("expected `{}[{}]`", name.name, f.var.name),
                    );
                    return false;
                }
                let loop_size = self.loop_size(f);
                if loop_size != SizeRef::Unknown && *size != SizeRef::Unknown && loop_size != *size {
                    self.error(
                        idx.span,
                        format!(
                            "`{}` has size `{}`, but the loop over `{}` runs to `{}`",
                            name.name,
                            size.text(),
                            f.var.name,
                            loop_size.text()
                        ),
                        format!("expected an array of size `{}`", loop_size.text()),
                    );
                    return false;
                }
                true
            }
        }
    }

    /// The name a `der` target names in this model, after reporting component and deep paths.
    pub(super) fn own_target(&mut self, target: &Target, what: &str) -> Option<Ident> {
        match target.name.parts.as_slice() {
            [name] => Some(name.clone()),
            [comp, member] => {
                self.error(
                    target.name.span,
                    format!("`{what}` of a component's state `{}.{}`", comp.name, member.name),
                    "expected a state of this model",
                );
                self.note("a component's states get their `der` equations in the component's own model");
                None
            }
            _ => {
                self.deep_path(&target.name);
                None
            }
        }
    }

    pub(super) fn check_init(
        &mut self,
        target: &'a Target,
        value: &'a Expr,
        _span: Span,
        lp: Option<&'a ForBlock>,
    ) {
        let cx = Cx::any(lp);
        let v = self.eval(value, cx);
        let (sym, shown) = match target.name.parts.as_slice() {
            [name] => {
                let Some(sym) = self.syms.get(&name.name).cloned() else {
                    self.undefined(&name.name, name.span, lp);
                    return;
                };
                (sym, name.clone())
            }
            [comp, member] => {
                let Some(sym) = self.member(comp, member) else { return };
                let shown = Ident { name: format!("{}.{}", comp.name, member.name), span: target.name.span };
                (sym, shown)
            }
            _ => {
                self.deep_path(&target.name);
                return;
            }
        };
        if !matches!(sym.kind, Kind::State | Kind::Coord | Kind::Speed) {
            self.error(
                target.name.span,
                format!("`init` of {} `{}`", sym.kind.describe(), shown.name),
                "expected a state, coordinate or speed",
            );
            self.note("only states, coordinates and speeds have initial values");
            return;
        }
        if target.name.parts.len() == 2 {
            if sym.size.is_some() {
                self.error(
                    target.span,
                    format!("`init` of the array `{}` of a component", shown.name),
                    "expected a scalar",
                );
                self.note("set the initial values of a component's array in the component's own model");
                return;
            }
            if let Some(idx) = &target.index {
                self.error(idx.span, format!("`{}` is not an array", shown.name), "expected no index");
                return;
            }
        } else if !self.check_element_target(target, &shown, &sym, lp, "init") {
            return;
        }
        if sym.size.is_none() {
            let first = self.init_seen.get(&shown.name).copied();
            if let Some(first) = first {
                let line = self.line(first);
                self.error(
                    target.span,
                    format!("`{}` has a second initial value", shown.name),
                    "expected one initial value",
                );
                self.note(format!("the first is on line {line}"));
                return;
            }
            if sym.has_init && target.name.parts.len() == 1 {
                let line = self.line(sym.span);
                self.error(
                    target.span,
                    format!("`{}` has a second initial value", shown.name),
                    "expected one initial value",
                );
                self.note(format!("its declaration on line {line} already gives one"));
                return;
            }
            self.init_seen.insert(shown.name.clone(), target.span);
        }
        if let Some(unit) = &sym.unit {
            self.expect_unit(v, unit.dim, value.span, true, |found| {
                format!("the initial value of `{}` is {found}, not in its unit", shown.name)
            });
        }
    }

    pub(super) fn check_for(&mut self, f: &'a ForBlock) {
        self.check_range(f, false);
        for item in &f.items {
            self.check_item(item, Some(f));
        }
    }

    /// Checks the range and the index variable of a `for` loop or of a `sum`.
    pub(super) fn check_range(&mut self, f: &ForBlock, is_sum: bool) {
        let what = if is_sum { "`sum`" } else { "`for` loop" };
        let whose = if is_sum { "sum" } else { "loop" };
        match &f.lo.kind {
            ExprKind::Number(x) if *x == 1.0 => {}
            _ => {
                self.error(f.lo.span, format!("a {what} must start at 1"), "expected `1`");
                self.note("arrays are 1-based; a loop runs over a whole array, `for i in 1..n`");
            }
        }
        match &f.hi.kind {
            ExprKind::Name(p) if p.parts.len() == 1 => {
                let name = &p.parts[0];
                match self.syms.get(&name.name).map(|s| s.kind) {
                    Some(_) if self.size_params.contains(&name.name) => {}
                    Some(kind) => {
                        self.error(
                            name.span,
                            format!("the {whose} ends at `{}`, which is not an array size", name.name),
                            "expected a parameter used as an array size",
                        );
                        self.note(format!(
                            "`{}` is {}; a loop runs over an array, as `n` in `state x[n]` and `for i in 1..n`",
                            name.name,
                            kind.describe()
                        ));
                    }
                    None => self.undefined(&name.name, name.span, None),
                }
            }
            ExprKind::Number(_) if self.loop_size(f) != SizeRef::Unknown => {}
            _ => {
                self.error(
                    f.hi.span,
                    format!("a {what} must end at an array size"),
                    "expected a parameter used as an array size",
                );
                self.note("a loop runs over an array, as `n` in `state x[n]` and `for i in 1..n`");
            }
        }
        let var = &f.var;
        if var.name == "pi" || var.name == "t" {
            self.error(
                var.span,
                format!("`{}` is a built-in name", var.name),
                "choose another loop variable",
            );
        } else if let Some(sym) = self.syms.get(&var.name) {
            let (kind, line) = (sym.kind, self.line(sym.span));
            self.error(
                var.span,
                format!(
                    "the loop variable `{}` has the name of {} declared on line {line}",
                    var.name,
                    kind.describe()
                ),
                "expected a name of its own",
            );
        }
    }

    pub(super) fn check_table(&mut self, t: &'a Table) {
        if t.points.len() < 2 {
            let n = t.points.len();
            self.error(
                t.name.span,
                format!("table `{}` has {n} point{}", t.name.name, if n == 1 { "" } else { "s" }),
                "expected at least 2 points",
            );
        }
        let sym = self.syms.get(&t.name.name).filter(|s| s.span == t.name.span).cloned();
        let arg_dim = sym.as_ref().and_then(|s| s.arg_unit.as_ref()).map(|u| u.dim);
        let dim = sym.as_ref().and_then(|s| s.unit.as_ref()).map(|u| u.dim);
        let mut prev: Option<f64> = None;
        let mut increasing = true;
        for (x, y) in &t.points {
            let vx = self.eval(x, Cx::constant("a table point"));
            let vy = self.eval(y, Cx::constant("a table point"));
            if let Some(d) = arg_dim {
                let arg = t.arg.name.clone();
                self.expect_unit(vx, d, x.span, true, |found| {
                    format!("this x value of table `{}` is {found}, not in the unit of `{arg}`", t.name.name)
                });
            }
            if let Some(d) = dim {
                self.expect_unit(vy, d, y.span, true, |found| {
                    format!("this y value of table `{}` is {found}, not in the table's unit", t.name.name)
                });
            }
            if increasing {
                if let (Some(p), Some(k)) = (prev, vx.konst) {
                    if k <= p {
                        increasing = false;
                        self.error(
                            x.span,
                            format!("the x values of table `{}` must increase strictly", t.name.name),
                            format!("expected a value greater than {}", fmt_num(p)),
                        );
                    }
                }
            }
            prev = vx.konst;
        }
    }

    pub(super) fn check_lagrangian(&mut self, l: &'a Lagrangian) {
        if let Some(first) = self.lagrangian_seen {
            let line = self.line(first);
            self.error(l.span, "a model has one `lagrangian` block", "second `lagrangian` block");
            self.note(format!("the first is on line {line}; put all coordinates and terms there"));
        } else {
            self.lagrangian_seen = Some(l.span);
        }
        let terms = [
            (&l.kinetic, "kinetic energy", Dim::energy(), false),
            (&l.potential, "potential energy", Dim::energy(), false),
            (&l.dissipation, "dissipation function", Dim::power(), false),
            (&l.virtual_work, "virtual work", Dim::energy(), true),
        ];
        for (exprs, what, dim, delta_ok) in terms {
            for e in exprs.iter() {
                let v = self.eval(e, Cx { lp: None, delta_ok, rule: Rule::Any });
                let unit = if dim == Dim::power() { "W" } else { "J" };
                self.expect_unit(v, dim, e.span, true, |found| {
                    format!("the {what} must be in {unit}, but this term is {found}")
                });
            }
        }
        for (q, e) in &l.forces {
            let v = self.eval(e, Cx::any(None));
            let sym = self.syms.get(&q.name).cloned();
            match sym {
                Some(sym) if sym.kind == Kind::Coord => {
                    if let Some(unit) = &sym.unit {
                        let expected = Dim::energy() / unit.dim;
                        let written = sym.unit_text.clone().unwrap_or_else(|| unit.to_string());
                        self.expect_unit(v, expected, e.span, true, |found| {
                            format!(
                                "the generalized force on `{}` is {found}, but it must be in J per unit of `{}` \
                                 (J/{written})",
                                q.name, q.name
                            )
                        });
                    }
                }
                Some(sym) => {
                    self.error(
                        q.span,
                        format!(
                            "`force {}`: `{}` is {}, not a coordinate",
                            q.name,
                            q.name,
                            sym.kind.describe()
                        ),
                        "expected a coordinate of this model",
                    );
                    self.coords_note();
                }
                None => {
                    self.error(
                        q.span,
                        format!("`force {}`: no coordinate `{}`", q.name, q.name),
                        "expected a coordinate of this model",
                    );
                    self.coords_note();
                }
            }
        }
    }

    /// Adds a note listing this model's coordinates.
    pub(super) fn coords_note(&mut self) {
        let coords: Vec<String> =
            self.syms.iter().filter(|(_, s)| s.kind == Kind::Coord).map(|(n, _)| format!("`{n}`")).collect();
        if coords.is_empty() {
            self.note(
                "this model declares no coordinates; declare one with `coord q -> w: rad` in `lagrangian`",
            );
        } else {
            self.note(format!("the coordinates of this model are {}", coords.join(", ")));
        }
    }
}
