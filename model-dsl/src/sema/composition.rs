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
        if let Some(first) = self.set_seen.get(&shown).copied() {
            let line = self.line(first);
            self.error(target.span, format!("`{shown}` is set twice"), "expected one `set` per parameter");
            self.note(format!("the first `set` is on line {line}"));
            return;
        }
        self.set_seen.insert(shown.clone(), target.span);
        if let Some(unit) = &sym.unit {
            self.expect_unit(v, unit.dim, value.span, true, |found| {
                format!("the value set for `{shown}` is {found}, not in the parameter's unit")
            });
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
