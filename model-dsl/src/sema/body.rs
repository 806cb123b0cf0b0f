//! The second pass over a model's items: each item is sent to the check of its kind.

use super::*;

impl<'a> Checker<'a> {
    pub(super) fn check_body(&mut self) {
        let model = self.model;
        if model.extends.is_some() {
            // A variant's names are its base's, checked with the base.
            return;
        }
        self.check_definitions();
        for item in &model.items {
            self.check_item(item, None);
        }
        let missing: Vec<(String, Span, bool)> = self
            .syms
            .iter()
            .filter(|(name, sym)| sym.kind == Kind::State && !self.der_seen.contains_key(*name))
            .map(|(name, sym)| (name.clone(), sym.span, sym.size.is_some()))
            .collect();
        for (name, span, is_array) in missing {
            self.error(
                span,
                format!("state `{name}` has no `der` equation"),
                "this state has no `der` equation",
            );
            if is_array {
                self.note(format!("add `der({name}[i]) = ...` inside a `for i` loop over its size"));
            } else {
                self.note(format!("add `der({name}) = ...`, or make `{name}` a parameter if it is constant"));
            }
        }
    }

    pub(super) fn check_item(&mut self, item: &'a Item, lp: Option<&'a ForBlock>) {
        match item {
            Item::Param { decl, default, range } => {
                let order = self.syms.get(&decl.name.name).map_or(usize::MAX, |s| s.order);
                let order = if self.is_primary(&decl.name) { order } else { usize::MAX };
                let cx = Cx { lp: None, delta_ok: false, rule: Rule::ParamDefault(order) };
                let v = self.eval(default, cx);
                self.expect_declared(&decl.name, default, v, "default");
                // A range's bounds are constants in the parameter's unit, like its default.
                for bound in range.iter().flat_map(|r| [&r.lo, &r.hi]).flatten() {
                    let b = self.eval(bound, cx);
                    self.expect_declared(&decl.name, bound, b, "range bound");
                }
                if let Some(k) = v.konst {
                    let whole = k.fract() == 0.0 && k >= 1.0;
                    if self.size_params.contains(&decl.name.name) && !whole {
                        self.error(
                            default.span,
                            format!(
                                "`{}` is an array size, but its default is {}",
                                decl.name.name,
                                fmt_num(k)
                            ),
                            "expected a whole number of at least 1",
                        );
                    }
                }
            }
            Item::Input { decl, default } => {
                let v = self.eval(default, Cx::constant("an input's default"));
                self.expect_declared(&decl.name, default, v, "default");
            }
            Item::State { decl, init } => {
                if let Some(init) = init {
                    let v = self.eval(init, Cx::any(None));
                    self.expect_declared(&decl.name, init, v, "initial value");
                }
            }
            // Lets and outputs are checked by `check_definitions`.
            Item::Output { decl, base: Some(base), .. } => self.check_output_base(decl, base, lp),
            Item::Output { .. } | Item::Let { .. } => {}
            Item::Der { target, value, span } => self.check_der(target, value, *span, lp),
            Item::Init { target, value, span } => self.check_init(target, value, *span, lp),
            Item::For(f) => self.check_for(f),
            Item::Table(t) => self.check_table(t),
            Item::Lagrangian(l) => self.check_lagrangian(l),
            Item::Component { .. } | Item::Redeclare(_) => {}
            Item::Set { target, value, .. } => self.check_set(target, value),
            Item::Connect { from, to, .. } => self.check_connect(from, to),
            Item::Rigid { coords, .. } => self.check_rigid(coords),
            Item::Discrete { decl, init } => {
                let v = self.eval(init, Cx::constant("a discrete variable's initial value"));
                self.expect_declared(&decl.name, init, v, "initial value");
            }
            Item::When(w) => self.check_when(w),
        }
    }

    /// Whether the declaration with this name ident is the one the name resolves to.
    pub(super) fn is_primary(&self, name: &Ident) -> bool {
        self.syms.get(&name.name).is_some_and(|s| s.span == name.span)
    }

    /// Checks a value against the unit declared for `name`.
    pub(super) fn expect_declared(&mut self, name: &Ident, value: &Expr, v: Val, what: &str) {
        if !self.is_primary(name) {
            return;
        }
        let Some(sym) = self.syms.get(&name.name) else { return };
        let Some(unit) = sym.unit.clone() else { return };
        let written = sym.unit_text.clone().unwrap_or_else(|| unit.to_string());
        self.expect_unit(v, unit.dim, value.span, true, |found| {
            format!(
                "the {what} of `{}` is {found}, but `{}` is declared in `{written}`",
                name.name, name.name
            )
        });
    }

    /// Reports a value whose dimension is not `expected`. A value computed from numbers alone is
    /// accepted when `literal_ok`; `0` always is. `message` gets what was found, as "in `m`" or
    /// "a plain number".
    pub(super) fn expect_unit(
        &mut self,
        v: Val,
        expected: Dim,
        span: Span,
        literal_ok: bool,
        message: impl FnOnce(String) -> String,
    ) {
        if v.boolean {
            self.error(span, "a condition is not a number", "expected a number, found a comparison");
            return;
        }
        let Some(dim) = v.dim else { return };
        if dim == expected || v.is_zero() || (literal_ok && v.konst.is_some()) {
            return;
        }
        let found =
            if v.konst.is_some() { "a plain number".to_string() } else { format!("in {}", fmt_dim(dim)) };
        self.error(span, message(found), format!("expected {}", fmt_dim(expected)));
        if v.konst.is_some() {
            self.note("a number other than 0 has no unit; multiply it by a parameter that has one");
        }
    }
}

impl<'a> Checker<'a> {
    /// `output NAME: UNIT = EXPR base BASE`: the base is a constant of parameters (the model's own
    /// and its components', at any depth) in the output's unit, and only a scalar output has one.
    fn check_output_base(&mut self, decl: &'a Decl, base: &'a Expr, lp: Option<&'a ForBlock>) {
        if lp.is_some() {
            self.error(
                base.span,
                format!("the indexed output `{}` has a per-unit base", decl.name.name),
                "a `base` is for scalar outputs",
            );
            self.note("record the profile in SI units; a scalar output of it may have a base");
            return;
        }
        let v = self.eval(base, Cx::constant("an output's base"));
        let Some(unit) = self.syms.get(&decl.name.name).and_then(|s| s.unit.clone()) else { return };
        let name = decl.name.name.clone();
        self.expect_unit(v, unit.dim, base.span, true, |found| {
            format!("the base of output `{name}` is {found}, not in the output's unit")
        });
    }
}
