//! Composition: components, `set`, `connect` and `rigid`, and the members of components.

use super::*;

impl<'a> Checker<'a> {
    /// Resolves `comp.member`, reporting an unknown component or member.
    pub(super) fn member(&mut self, comp: &Ident, member: &Ident) -> Option<Sym> {
        let Some(c) = self.components.get(&comp.name) else {
            self.unknown_component(comp);
            return None;
        };
        let model = c.model.clone();
        let scope = self.done.iter().find(|s| s.model_name == model)?;
        if let Some(sym) = scope.syms.get(&member.name) {
            return Some(sym.clone());
        }
        let suggestion = suggest(&member.name, scope.syms.keys().map(String::as_str));
        self.error(
            member.span,
            format!("component `{}` has no `{}`", comp.name, member.name),
            format!("not declared in model `{model}`"),
        );
        if let Some(s) = suggestion {
            self.note(format!("did you mean `{}.{s}`?", comp.name));
        }
        None
    }

    pub(super) fn unknown_component(&mut self, comp: &Ident) {
        if let Some(sym) = self.syms.get(&comp.name) {
            let kind = sym.kind.describe();
            self.error(
                comp.span,
                format!("`{}` is {kind}, not a component", comp.name),
                "expected a component name",
            );
            return;
        }
        let suggestion = suggest(&comp.name, self.components.keys().map(String::as_str)).map(str::to_string);
        self.error(comp.span, format!("unknown component `{}`", comp.name), "not a component of this model");
        match suggestion {
            Some(s) => self.note(format!("did you mean `{s}`?")),
            None => self.note(format!(
                "declare it with `component {} = MODEL`, which loads `MODEL.model` from this folder",
                comp.name
            )),
        }
    }

    pub(super) fn deep_path(&mut self, path: &Path) {
        let text = path.parts.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(".");
        self.error(
            path.span,
            format!("`{text}` reaches through more than one component"),
            "expected `component.name`",
        );
        self.note("a model can use its own components' names only, not their components'");
    }

    /// The component and member of a `set` or `connect` target, which must be `comp.NAME`.
    pub(super) fn comp_target(&mut self, path: &Path, what: &str) -> Option<(Ident, Ident, Sym)> {
        match path.parts.as_slice() {
            [comp, member] => {
                let sym = self.member(comp, member)?;
                Some((comp.clone(), member.clone(), sym))
            }
            [name] => {
                self.error(
                    path.span,
                    format!("`{what}` needs a component's name, as in `{what} comp.{}`", name.name),
                    "expected `component.name`",
                );
                None
            }
            _ => {
                self.deep_path(path);
                None
            }
        }
    }

    pub(super) fn check_set(&mut self, target: &'a Path, value: &'a Expr) {
        let v = self.eval(value, Cx::constant("a `set` value"));
        if target.parts.len() > 2 {
            // Through a component's components: the first is this model's, the rest are looked up
            // in the models the path passes through.
            let Some(c) = self.components.get(&target.parts[0].name).map(|c| c.model.clone()) else {
                self.unknown_component(&target.parts[0]);
                return;
            };
            let shown = path_text(&target.parts);
            if let Some(sym) = self.param_in(&c, &target.parts[1..], &target.parts[..1], "set") {
                self.check_param_value(&shown, &sym, target.span, v, value.span, "set");
            }
            return;
        }
        let Some((comp, member, sym)) = self.comp_target(target, "set") else { return };
        let shown = format!("{}.{}", comp.name, member.name);
        if sym.kind != Kind::Param {
            self.error(
                target.span,
                format!("`set {shown}`: `{shown}` is {}, not a parameter", sym.kind.describe()),
                "expected a parameter of the component",
            );
            if sym.kind == Kind::Input {
                self.note(format!("an input is given a value with `connect EXPR -> {shown}`"));
            }
            return;
        }
        self.check_param_value(&shown, &sym, target.span, v, value.span, "set");
    }

    /// The parameter at `parts` (components, then the parameter) inside `model`, reporting an
    /// unknown component, an unknown member or a member that is not a parameter. `before` is the
    /// path already walked, for messages.
    fn param_in(&mut self, model: &str, parts: &[Ident], before: &[Ident], what: &str) -> Option<Sym> {
        let (sym, shown) = self.member_at(model, parts, before)?;
        if sym.kind != Kind::Param {
            let param = parts.last().expect("a path has a last part");
            self.error(
                param.span,
                format!("`{shown}` is {}, not a parameter", sym.kind.describe()),
                "expected a parameter",
            );
            self.note(format!("only parameters take new defaults, with `{what}` or a modifier"));
            return None;
        }
        Some(sym)
    }

    /// The member at `parts` (components, then the member) inside `model`, with the whole path as
    /// written, reporting an unknown component or member. `before` is the path already walked.
    pub(super) fn member_at(
        &mut self,
        model: &str,
        parts: &[Ident],
        before: &[Ident],
    ) -> Option<(Sym, String)> {
        let mut model = model.to_string();
        let mut walked: Vec<Ident> = before.to_vec();
        let (param, comps) = parts.split_last()?;
        for comp in comps {
            let scope = self.scope(&model)?;
            match scope.components.get(&comp.name) {
                Some(declared) => {
                    // Paths from this model, where the replaced components are recorded.
                    let from_here: Vec<String> =
                        walked.iter().chain(std::iter::once(comp)).map(|p| p.name.clone()).collect();
                    model = self.model_at(&from_here).unwrap_or_else(|| declared.clone());
                }
                None => {
                    let known: Vec<String> = scope.components.keys().cloned().collect();
                    let message = format!("{} has no component `{}`", owner(&model, &walked), comp.name);
                    self.not_found(comp, message, format!("not a component of model `{model}`"), &known);
                    return None;
                }
            }
            walked.push(comp.clone());
        }
        let scope = self.scope(&model)?;
        let Some(sym) = scope.syms.get(&param.name).cloned() else {
            let known: Vec<String> = scope.syms.keys().cloned().collect();
            let message = format!("{} has no `{}`", owner(&model, &walked), param.name);
            self.not_found(param, message, format!("not declared in model `{model}`"), &known);
            return None;
        };
        walked.push(param.clone());
        Some((sym, path_text(&walked)))
    }

    /// Reports a name on a path that its model does not declare, with the nearest known name.
    fn not_found(&mut self, name: &Ident, message: String, label: String, known: &[String]) {
        let suggestion = suggest(&name.name, known.iter().map(String::as_str)).map(str::to_string);
        self.error(name.span, message, label);
        if let Some(s) = suggestion {
            self.note(format!("did you mean `{s}`?"));
        }
    }

    /// The checks every new default gets: one per parameter, in the parameter's unit.
    fn check_param_value(&mut self, shown: &str, sym: &Sym, target: Span, v: Val, value: Span, what: &str) {
        if let Some(first) = self.set_seen.get(shown).copied() {
            let line = self.line(first);
            self.error(
                target,
                format!("`{shown}` is set twice"),
                format!("expected one `{what}` per parameter"),
            );
            self.note(format!("the first `{what}` is on line {line}"));
            return;
        }
        self.set_seen.insert(shown.to_string(), target);
        if let Some(unit) = &sym.unit {
            self.expect_unit(v, unit.dim, value, true, |found| {
                format!("the value set for `{shown}` is {found}, not in the parameter's unit")
            });
        }
    }

    /// `model NAME extends BASE(mods) { }`: the base's names become this model's, and each
    /// modifier must name a parameter of the base (at any depth) and give it a constant in its unit.
    pub(super) fn declare_variant(&mut self, extends: &'a Extends) {
        let Some(base) = self.scope(&extends.base.name) else {
            self.error(
                extends.base.span,
                format!("unknown model `{}`", extends.base.name),
                "no model of this name is loaded",
            );
            return;
        };
        if !self.model.items.is_empty() {
            self.error(
                extends.span,
                format!(
                    "`{}` extends `{}` and cannot declare items of its own",
                    self.model.name.name, extends.base.name
                ),
                "a variant's body must be empty: `{ }`",
            );
            self.note(format!(
                "a variant changes its base's parameters with modifiers, `extends {}(NAME = VALUE, ...)`; \
                 to add equations or outputs, use the base as a component of a new model",
                extends.base.name
            ));
        }
        self.syms = base.syms.clone();
        self.components = base
            .components
            .iter()
            .map(|(name, model)| (name.clone(), CompRef { model: model.clone(), span: extends.span }))
            .collect();
        // The base's own replacements hold in the variant, below any it writes itself.
        self.base_redeclared = base.redeclared.clone();
        // The replacements before the new defaults, which are looked up in the replacing models.
        for r in &extends.redeclares {
            self.check_redeclare(r);
        }
        for m in &extends.modifiers {
            // The value is a constant of the variant, which declares no names: numbers and `pi`.
            let v = self.eval(&m.value, Cx::constant("a modifier's value"));
            let shown = path_text(&m.target.parts);
            let Some(sym) = self.param_in(&base.model_name, &m.target.parts, &[], "extends") else {
                continue;
            };
            self.check_param_value(&shown, &sym, m.target.span, v, m.value.span, "modifier");
        }
    }

    pub(super) fn check_connect(&mut self, from: &'a Expr, to: &'a Path) {
        let v = self.eval(from, Cx::any(None));
        let Some((comp, member, sym)) = self.comp_target(to, "connect") else { return };
        let shown = format!("{}.{}", comp.name, member.name);
        if sym.kind != Kind::Input {
            self.error(
                to.span,
                format!("`connect` to `{shown}`, which is {}", sym.kind.describe()),
                "expected an input of the component",
            );
            if sym.kind == Kind::Param {
                self.note(format!("a parameter is given a value with `set {shown} = ...`"));
            } else {
                self.note("only a component's inputs can be connected");
            }
            return;
        }
        if let Some(first) = self.connect_seen.get(&shown).copied() {
            let line = self.line(first);
            self.error(
                to.span,
                format!("input `{shown}` is connected twice"),
                "expected one connection per input",
            );
            self.note(format!("the first connection is on line {line}"));
            return;
        }
        self.connect_seen.insert(shown.clone(), to.span);
        if let Some(unit) = &sym.unit {
            self.expect_unit(v, unit.dim, from.span, true, |found| {
                format!("the signal connected to `{shown}` is {found}, not in the input's unit")
            });
        }
    }

    pub(super) fn check_rigid(&mut self, coords: &'a [Path]) {
        let mut first: Option<(String, Dim, String)> = None;
        let mut seen: BTreeSet<String> = BTreeSet::new();
        for path in coords {
            let (shown, sym) = match path.parts.as_slice() {
                [name] => match self.syms.get(&name.name).cloned() {
                    Some(sym) => (name.name.clone(), sym),
                    None => {
                        self.undefined(&name.name, name.span, None);
                        continue;
                    }
                },
                [comp, member] => match self.member(comp, member) {
                    Some(sym) => (format!("{}.{}", comp.name, member.name), sym),
                    None => continue,
                },
                _ => {
                    self.deep_path(path);
                    continue;
                }
            };
            if sym.kind != Kind::Coord {
                self.error(
                    path.span,
                    format!("`rigid` joins coordinates, but `{shown}` is {}", sym.kind.describe()),
                    "expected a coordinate",
                );
                if sym.kind == Kind::Speed {
                    self.note("name the coordinate, `coord q -> w`: `q`, not its speed `w`");
                }
                continue;
            }
            if !seen.insert(shown.clone()) {
                self.error(
                    path.span,
                    format!("`{shown}` appears twice in `rigid`"),
                    "expected each coordinate once",
                );
                continue;
            }
            let Some(unit) = &sym.unit else { continue };
            let written = sym.unit_text.clone().unwrap_or_else(|| unit.to_string());
            match &first {
                None => first = Some((shown, unit.dim, written)),
                Some((first_name, first_dim, first_written)) => {
                    if *first_dim != unit.dim {
                        self.error(
                            path.span,
                            format!(
                                "rigidly joined coordinates must have the same unit: `{shown}` is in `{written}`, \
                                 `{first_name}` in `{first_written}`"
                            ),
                            format!("expected `{first_written}`, the unit of `{first_name}`"),
                        );
                    }
                }
            }
        }
    }
}

/// A path as written: `mg.gb.N`.
fn path_text(parts: &[Ident]) -> String {
    parts.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(".")
}

/// What a path walked so far names, for messages: the model at its start, or the component.
fn owner(model: &str, walked: &[Ident]) -> String {
    if walked.is_empty() {
        format!("model `{model}`")
    } else {
        format!("component `{}`", path_text(walked))
    }
}
