//! Replaced components: `redeclare PATH = MODEL` in a variant's or a component's modifiers, and the
//! interface a replacement must offer.
//!
//! A replacement is checked against the model it replaces, not against the uses the enclosing
//! models make of it: the models around a component were checked with the original, so the
//! replacement must declare every name the original declares (with the same kind, unit and
//! array-ness) and every component of it (with the same interface, recursively). It may declare
//! more. A variant of the original (`extends`) always fits.

use super::*;
use crate::ast::Redeclare;

/// Everything declared by a model that another model can refer to: not its tables, which are
/// called only where they are declared.
fn is_interface(kind: Kind) -> bool {
    kind != Kind::Table
}

impl<'a> Checker<'a> {
    /// Checks one `redeclare` and, if it fits, records the new model of the component at its path
    /// (relative to this model; a variant's paths start in its base, whose components are its own).
    pub(super) fn check_redeclare(&mut self, r: &'a Redeclare) {
        let path: Vec<String> = r.target.parts.iter().map(|p| p.name.clone()).collect();
        let Some(original) = self.component_at(&r.target) else { return };
        let Some(replacement) = self.scope(&r.model.name) else {
            self.error(
                r.model.span,
                format!("unknown model `{}`", r.model.name),
                "no model of this name is loaded",
            );
            return;
        };
        let shown = path.join(".");
        if let Some((_, first)) = self.redeclared.get(&path) {
            let line = self.line(*first);
            self.error(
                r.target.span,
                format!("`{shown}` is redeclared twice"),
                "expected one `redeclare` per component",
            );
            self.note(format!("the first `redeclare` is on line {line}"));
            return;
        }
        let mut gaps = Vec::new();
        self.interface_gaps(&original, &replacement.model_name, "", &mut gaps);
        if !gaps.is_empty() {
            self.error(
                r.model.span,
                format!("`{}` cannot replace `{shown}`, an instance of `{original}`", r.model.name),
                format!("does not offer `{original}`'s interface"),
            );
            const SHOWN: usize = 6;
            for gap in gaps.iter().take(SHOWN) {
                self.note(gap.clone());
            }
            if gaps.len() > SHOWN {
                self.note(format!("... and {} more", gaps.len() - SHOWN));
            }
            self.note(format!(
                "a replacement declares every name and component of `{original}` with the same kind and \
                 unit, and may add its own; a variant `model NAME extends {original}(...) {{ }}` always fits"
            ));
            return;
        }
        if let [only] = r.target.parts.as_slice() {
            if let Some(c) = self.components.get_mut(&only.name) {
                c.model = r.model.name.clone();
            }
        }
        self.redeclared.insert(path, (r.model.name.clone(), r.target.span));
    }

    /// The model of the component a `redeclare` names, reporting a path that does not end in a
    /// component.
    fn component_at(&mut self, target: &Path) -> Option<String> {
        let (first, rest) = target.parts.split_first()?;
        let Some(c) = self.components.get(&first.name) else {
            self.unknown_component(first);
            return None;
        };
        let mut model = c.model.clone();
        let mut walked = vec![first.clone()];
        for part in rest {
            let scope = self.scope(&model)?;
            if !scope.components.contains_key(&part.name) {
                let owner = walked.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(".");
                if let Some(sym) = scope.syms.get(&part.name) {
                    let shown = format!("{owner}.{}", part.name);
                    self.error(
                        part.span,
                        format!("`{shown}` is {}, not a component", sym.kind.describe()),
                        "`redeclare` replaces a component",
                    );
                    if sym.kind == Kind::Param {
                        self.note(format!("a parameter takes a new default with `{shown} = VALUE`"));
                    }
                } else {
                    let known: Vec<&str> = scope.components.keys().map(String::as_str).collect();
                    let suggestion = suggest(&part.name, known.into_iter()).map(str::to_string);
                    self.error(
                        part.span,
                        format!("component `{owner}` has no component `{}`", part.name),
                        format!("not a component of model `{model}`"),
                    );
                    if let Some(s) = suggestion {
                        self.note(format!("did you mean `{s}`?"));
                    }
                }
                return None;
            }
            walked.push(part.clone());
            let names: Vec<String> = walked.iter().map(|p| p.name.clone()).collect();
            model = self.model_at(&names)?;
        }
        Some(model)
    }

    /// The model of the component at `path` (component names from this model): the outermost
    /// `redeclare` of it (this model's, then those written inside the components on the way, outer
    /// first), or the model its parent declares it with.
    pub(super) fn model_at(&self, path: &[String]) -> Option<String> {
        let (first, rest) = path.split_first()?;
        // This model's components already carry its own replacements of them.
        let mut at = self.components.get(first)?.model.clone();
        // Each model entered on the way, with the depth at which its own paths start.
        let mut entered = vec![(at.clone(), 1)];
        for depth in 1..=rest.len() {
            let here = &path[..=depth];
            let outer = self
                .redeclared
                .get(here)
                .map(|(model, _)| model.clone())
                .or_else(|| self.base_redeclared.get(here).cloned())
                .or_else(|| {
                    entered
                        .iter()
                        .find_map(|(model, from)| self.scope(model)?.redeclared.get(&here[*from..]).cloned())
                });
            at = match outer {
                Some(model) => model,
                None => self.scope(&at)?.components.get(&path[depth])?.clone(),
            };
            entered.push((at.clone(), depth + 1));
        }
        Some(at)
    }

    /// What `replacement` lacks of `original`'s interface, each gap as a sentence; `prefix` is the
    /// path of the component being compared, for nested components.
    fn interface_gaps(&self, original: &str, replacement: &str, prefix: &str, out: &mut Vec<String>) {
        if original == replacement {
            return;
        }
        let (Some(o), Some(r)) = (self.scope(original), self.scope(replacement)) else { return };
        for (name, sym) in o.syms.iter().filter(|(_, s)| is_interface(s.kind)) {
            let what = describe_sym(sym);
            match r.syms.get(name) {
                None => out.push(format!(
                    "`{replacement}` does not declare `{prefix}{name}`, {what} in `{original}`"
                )),
                Some(other) if other.kind != sym.kind => out.push(format!(
                    "`{prefix}{name}` is {} in `{replacement}`, {} in `{original}`",
                    other.kind.describe(),
                    sym.kind.describe()
                )),
                Some(other) => {
                    let dims = (sym.unit.as_ref().map(|u| u.dim), other.unit.as_ref().map(|u| u.dim));
                    if let (Some(a), Some(b)) = dims {
                        if a != b {
                            out.push(format!(
                                "`{prefix}{name}` is in `{}` in `{replacement}`, in `{}` in `{original}`",
                                unit_text(other),
                                unit_text(sym)
                            ));
                            continue;
                        }
                    }
                    if sym.size.is_some() != other.size.is_some() {
                        let array = |s: &Sym| if s.size.is_some() { "an array" } else { "a scalar" };
                        out.push(format!(
                            "`{prefix}{name}` is {} in `{replacement}`, {} in `{original}`",
                            array(other),
                            array(sym)
                        ));
                    }
                }
            }
        }
        for (name, model) in &o.components {
            match r.components.get(name) {
                None => out.push(format!(
                    "`{replacement}` has no component `{prefix}{name}`, an instance of `{model}` in `{original}`"
                )),
                Some(other) => self.interface_gaps(model, other, &format!("{prefix}{name}."), out),
            }
        }
    }
}

/// A declaration in words for messages: "a parameter in `kg*m^2`".
fn describe_sym(sym: &Sym) -> String {
    match &sym.unit {
        Some(_) => format!("{} in `{}`", sym.kind.describe(), unit_text(sym)),
        None => sym.kind.describe().to_string(),
    }
}

fn unit_text(sym: &Sym) -> String {
    sym.unit_text.clone().or_else(|| sym.unit.as_ref().map(|u| u.to_string())).unwrap_or_default()
}
