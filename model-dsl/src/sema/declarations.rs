//! The first pass: every declaration of a model with its unit and array size, and the components.

use super::*;

impl<'a> Checker<'a> {
    /// Collects every declaration of the model, resolving units and array sizes.
    pub(super) fn declare(&mut self) {
        let model = self.model;
        if let Some(extends) = &model.extends {
            self.declare_variant(extends);
            return;
        }
        let mut pending: Vec<Pending<'a>> = Vec::new();
        collect_decls(&model.items, None, &mut pending);

        // The names and kinds first, so that sizes and per-unit bases can name any declaration.
        let mut primary = Vec::with_capacity(pending.len());
        for (order, p) in pending.iter().enumerate() {
            primary.push(self.declare_name(p, order));
        }
        for p in &pending {
            if let Some(Size::Param(id)) = p.size {
                self.size_params.insert(id.name.clone());
            }
        }
        collect_loop_vars(&model.items, &mut self.loop_vars);

        for (p, is_primary) in pending.iter().zip(primary) {
            let unit = p.unit.and_then(|u| self.resolve(u));
            let unit = match p.kind {
                Kind::Speed => {
                    Some(unit.map_or_else(|| Unit::of(Dim::ONE), |u| Unit::of(u.dim / Dim::time())))
                }
                Kind::Coord if p.unit.is_none() => Some(Unit::of(Dim::ONE)),
                _ => unit,
            };
            let arg_unit = p.arg_unit.and_then(|u| self.resolve(u));
            let size = match (p.size, p.lp) {
                (Some(size), _) => Some(self.check_size(size)),
                (None, Some(f)) if p.indexed => Some(self.loop_size(f)),
                _ => None,
            };
            if !is_primary {
                continue;
            }
            let unit_text = p.unit.map(|u| {
                let text = self.snippet(u.span());
                if p.kind == Kind::Speed {
                    if matches!(u, UnitExpr::Named(_) | UnitExpr::One(_)) {
                        format!("{text}/s")
                    } else {
                        format!("({text})/s")
                    }
                } else {
                    text
                }
            });
            if let Some(sym) = self.syms.get_mut(&p.name.name) {
                sym.unit = unit;
                sym.unit_text = unit_text;
                sym.size = size;
                sym.arg_unit = arg_unit;
            }
        }

        // A size parameter must be a dimensionless scalar parameter.
        for p in &pending {
            if let Some(Size::Param(id)) = p.size {
                if let Some(sym) = self.syms.get(&id.name) {
                    if sym.kind == Kind::Param && sym.size.is_none() {
                        if let Some(u) = &sym.unit {
                            if !u.dim.is_dimensionless() {
                                let found = fmt_dim(u.dim);
                                self.error(
                                    id.span,
                                    format!("the array size `{}` has unit {found}", id.name),
                                    "expected a dimensionless parameter",
                                );
                                self.note("an array size is a count, declared like `param n: 1 = 10`");
                            }
                        }
                    }
                }
            }
        }

        for item in &model.items {
            if let Item::Component { name, model: target, span } = item {
                self.declare_component(name, target, *span);
            }
        }
        // After every component, so that a replacement's path can be checked; before the body,
        // whose `set`s and expressions look names up in the replacing models.
        for item in &model.items {
            if let Item::Redeclare(r) = item {
                self.check_redeclare(r);
            }
        }
    }

    /// Declares one name; reports a duplicate or a built-in name. Returns whether the name now
    /// refers to this declaration.
    pub(super) fn declare_name(&mut self, p: &Pending<'a>, order: usize) -> bool {
        let name = &p.name.name;
        if name == "pi" || name == "t" {
            let what = if name == "pi" { "the number pi" } else { "the time, in s" };
            self.error(p.name.span, format!("`{name}` is a built-in name"), format!("`{name}` is {what}"));
            self.note("choose another name");
            return false;
        }
        if let Some(first) = self.syms.get(name) {
            let (kind, line) = (first.kind, self.line(first.span));
            self.error(
                p.name.span,
                format!("`{name}` is declared twice"),
                format!("`{name}` is already declared"),
            );
            self.note(format!("the first declaration, as {}, is on line {line}", kind.describe()));
            return false;
        }
        self.syms.insert(
            name.clone(),
            Sym {
                kind: p.kind,
                unit: None,
                unit_text: None,
                size: None,
                arg_unit: None,
                span: p.name.span,
                order,
                has_init: p.has_init,
            },
        );
        true
    }

    pub(super) fn declare_component(&mut self, name: &Ident, target: &Ident, span: Span) {
        if name.name == "pi" || name.name == "t" {
            self.error(name.span, format!("`{}` is a built-in name", name.name), "choose another name");
            return;
        }
        if let Some(first) = self.syms.get(&name.name) {
            let line = self.line(first.span);
            self.error(
                name.span,
                format!("`{}` is declared twice", name.name),
                format!("`{}` is already declared", name.name),
            );
            self.note(format!("the first declaration is on line {line}"));
            return;
        }
        if let Some(first) = self.components.get(&name.name) {
            let line = self.line(first.span);
            self.error(
                name.span,
                format!("component `{}` is declared twice", name.name),
                format!("`{}` is already a component", name.name),
            );
            self.note(format!("the first declaration is on line {line}"));
            return;
        }
        if !self.done.iter().any(|s| s.model_name == target.name) {
            self.error(
                target.span,
                format!("unknown model `{}`", target.name),
                "no model of this name is loaded",
            );
            return;
        }
        self.components.insert(name.name.clone(), CompRef { model: target.name.clone(), span });
    }

    /// Resolves a written unit, reporting an invalid one.
    pub(super) fn resolve(&mut self, unit: &UnitExpr) -> Option<Unit> {
        let syms = &self.syms;
        let is_base = |b: &str| matches!(syms.get(b).map(|s| s.kind), Some(Kind::Param | Kind::Let));
        match resolve_unit(self.file, unit, &is_base) {
            Ok(u) => Some(u),
            Err(d) => {
                self.diags.push(d);
                None
            }
        }
    }

    /// Checks the written size of an array declaration.
    pub(super) fn check_size(&mut self, size: &Size) -> SizeRef {
        match size {
            Size::Literal(n, span) => {
                if *n < 1 {
                    self.error(*span, format!("an array cannot have {n} elements"), "expected at least 1");
                    SizeRef::Unknown
                } else {
                    SizeRef::Literal(*n)
                }
            }
            Size::Param(id) => match self.syms.get(&id.name) {
                Some(sym) if sym.kind == Kind::Param => {
                    if sym.size.is_some() {
                        self.error(
                            id.span,
                            format!("the array size `{}` is itself an array", id.name),
                            "expected a scalar parameter",
                        );
                        SizeRef::Unknown
                    } else {
                        SizeRef::Param(id.name.clone())
                    }
                }
                Some(sym) => {
                    let kind = sym.kind.describe();
                    self.error(
                        id.span,
                        format!("the array size `{}` is {kind}", id.name),
                        "expected a parameter",
                    );
                    self.note("an array size is a parameter, like `n` in `param n: 1 = 10`, or a number");
                    SizeRef::Unknown
                }
                None => {
                    self.undefined(&id.name, id.span, None);
                    SizeRef::Unknown
                }
            },
        }
    }

    /// The size a `for` block runs over, without reporting anything.
    pub(super) fn loop_size(&self, f: &ForBlock) -> SizeRef {
        match &f.hi.kind {
            ExprKind::Name(p) if p.parts.len() == 1 && self.size_params.contains(&p.parts[0].name) => {
                SizeRef::Param(p.parts[0].name.clone())
            }
            ExprKind::Number(x) if x.fract() == 0.0 && *x >= 1.0 && *x < 1e15 => {
                // The value is integral and in range, so the conversion is exact.
                SizeRef::Literal(*x as i64)
            }
            _ => SizeRef::Unknown,
        }
    }
}

/// One declaration found by the first pass.
pub(super) struct Pending<'a> {
    pub(super) name: &'a Ident,
    kind: Kind,
    unit: Option<&'a UnitExpr>,
    size: Option<&'a Size>,
    arg_unit: Option<&'a UnitExpr>,
    /// The `for` block of a let declared in one.
    lp: Option<&'a ForBlock>,
    /// Whether it is an indexed let.
    indexed: bool,
    has_init: bool,
    pub(super) definition: Definition<'a>,
}

/// Collects the declarations of `items` in source order, descending into `for` and `lagrangian`.
pub(super) fn collect_decls<'a>(items: &'a [Item], lp: Option<&'a ForBlock>, out: &mut Vec<Pending<'a>>) {
    let plain = |name, kind, unit, size, definition| Pending {
        name,
        kind,
        unit,
        size,
        arg_unit: None,
        lp: None,
        indexed: false,
        has_init: false,
        definition,
    };
    for item in items {
        match item {
            Item::Param { decl, default, range } => out.push(plain(
                &decl.name,
                Kind::Param,
                decl.unit.as_ref(),
                decl.size.as_ref(),
                Definition::Param { decl, default, range: range.as_ref() },
            )),
            Item::Input { decl, default } => out.push(plain(
                &decl.name,
                Kind::Input,
                decl.unit.as_ref(),
                decl.size.as_ref(),
                Definition::Input { decl, default },
            )),
            Item::State { decl, init } => out.push(Pending {
                has_init: init.is_some(),
                ..plain(
                    &decl.name,
                    Kind::State,
                    decl.unit.as_ref(),
                    decl.size.as_ref(),
                    Definition::State { decl, init: init.as_ref() },
                )
            }),
            Item::Output { decl, index, value, base } => out.push(Pending {
                lp,
                indexed: index.is_some() && lp.is_some(),
                ..plain(
                    &decl.name,
                    Kind::Output,
                    decl.unit.as_ref(),
                    decl.size.as_ref(),
                    Definition::Output { decl, value, lp, base: base.as_ref() },
                )
            }),
            Item::Let { target, unit, value, .. } => {
                if let Some(name) = target.name.parts.first() {
                    out.push(Pending {
                        lp,
                        indexed: target.index.is_some() && lp.is_some(),
                        ..plain(name, Kind::Let, unit.as_ref(), None, Definition::Let { value, lp })
                    });
                }
            }
            Item::For(f) => collect_decls(&f.items, Some(f), out),
            Item::Table(t) => out.push(Pending {
                arg_unit: t.arg_unit.as_ref(),
                ..plain(&t.name, Kind::Table, t.unit.as_ref(), None, Definition::Table(t))
            }),
            Item::Lagrangian(l) => {
                for c in &l.coords {
                    out.push(plain(&c.coord, Kind::Coord, c.unit.as_ref(), None, Definition::Coord(c)));
                    out.push(plain(&c.speed, Kind::Speed, c.unit.as_ref(), None, Definition::Speed(c)));
                }
            }
            Item::Discrete { decl, init } => out.push(plain(
                &decl.name,
                Kind::Discrete,
                decl.unit.as_ref(),
                None,
                Definition::Discrete { decl, init },
            )),
            Item::When(_)
            | Item::Der { .. }
            | Item::Init { .. }
            | Item::Component { .. }
            | Item::Redeclare(_)
            | Item::Set { .. }
            | Item::Connect { .. }
            | Item::Rigid { .. } => {}
        }
    }
}

pub(super) fn collect_loop_vars(items: &[Item], out: &mut BTreeSet<String>) {
    for item in items {
        if let Item::For(f) = item {
            out.insert(f.var.name.clone());
        }
    }
}
