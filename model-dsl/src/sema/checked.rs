//! The checked model: what a model that passed the checks declares, how its components are
//! connected, and its statements, with every name resolved to what it is. The flattening in
//! `codegen` reads this instead of the syntax tree's items.

use super::declarations::collect_decls;
use super::*;
use crate::ast::Redeclare;

/// The checked model of one loaded model, from the declarations its checks resolved.
pub(super) fn assemble<'p>(program: &'p Program, loaded: &'p LoadedModel, scope: Scope) -> CheckedModel<'p> {
    let model = &loaded.model;
    let mut pending = Vec::new();
    collect_decls(&model.items, None, &mut pending);
    let mut names = BTreeMap::new();
    for p in pending {
        // After a clean check every name is declared once; the span tells the declaration apart.
        let Some(sym) = scope.syms.get(&p.name.name).filter(|s| s.span == p.name.span) else { continue };
        let declared = Declared {
            kind: sym.kind,
            unit: sym.unit.clone().unwrap_or_else(|| Unit::of(Dim::ONE)),
            size: sym.size.clone().and_then(|s| match s {
                SizeRef::Param(p) => Some(ArraySize::Param(p)),
                SizeRef::Literal(n) => Some(ArraySize::Literal(n)),
                SizeRef::Unknown => None,
            }),
            arg_unit: sym.arg_unit.clone(),
            span: sym.span,
            definition: p.definition,
        };
        names.insert(p.name.name.clone(), declared);
    }
    let mut checked = CheckedModel {
        name: scope.model_name,
        file: loaded.file,
        syntax: model,
        names,
        components: Vec::new(),
        connections: Vec::new(),
        sets: Vec::new(),
        redeclares: Vec::new(),
        base: model.extends.as_ref().map(|e| Base {
            model: e.base.name.clone(),
            model_index: model_index(program, &e.base.name),
            modifiers: e.modifiers.iter().map(|m| param_set(&m.target, &m.value)).collect(),
            redeclares: e.redeclares.iter().map(|r| replaced(program, r)).collect(),
        }),
        rigid: Vec::new(),
        statements: statements(&model.items, false),
    };
    for item in &model.items {
        match item {
            Item::Component { name, model: target, .. } => {
                checked.components.push(Component {
                    name: name.name.clone(),
                    model: target.name.clone(),
                    model_index: model_index(program, &target.name),
                });
            }
            Item::Connect { from, to, .. } => {
                let (component, input) = component_member(to);
                checked.connections.push(Connection { component, input, from });
            }
            Item::Set { target, value, .. } => checked.sets.push(param_set(target, value)),
            Item::Redeclare(r) => checked.redeclares.push(replaced(program, r)),
            Item::Rigid { coords, .. } => checked.rigid.push(coords.iter().map(member_ref).collect()),
            _ => {}
        }
    }
    checked
}

/// The index of a loaded model; the loader made sure that it is there.
fn model_index(program: &Program, name: &str) -> usize {
    program.models.iter().position(|m| m.model.name.name == name).unwrap_or_default()
}

/// A checked `redeclare`.
fn replaced(program: &Program, r: &Redeclare) -> Replaced {
    Replaced {
        path: r.target.parts.iter().map(|p| p.name.clone()).collect(),
        model: r.model.name.clone(),
        model_index: model_index(program, &r.model.name),
    }
}

/// A checked parameter path, `comp.comp.param`: the components, then the parameter.
fn param_set<'p>(target: &Path, value: &'p Expr) -> ParamSet<'p> {
    let mut components: Vec<String> = target.parts.iter().map(|p| p.name.clone()).collect();
    let param = components.pop().unwrap_or_default();
    ParamSet { components, param, value }
}

/// The component and member of a checked `comp.member` path.
fn component_member(path: &Path) -> (String, String) {
    let part = |k: usize| path.parts.get(k).map(|p| p.name.clone()).unwrap_or_default();
    (part(0), part(1))
}

/// A checked path of one part (a name of this model) or two (a component's member).
fn member_ref(path: &Path) -> MemberRef {
    match path.parts.as_slice() {
        [comp, member, ..] => {
            MemberRef { component: Some(comp.name.clone()), name: member.name.clone(), span: path.span }
        }
        [name] => MemberRef { component: None, name: name.name.clone(), span: path.span },
        [] => MemberRef { component: None, name: String::new(), span: path.span },
    }
}

/// The statements of `items` in source order; `in_loop` for the items of a `for` block, where a
/// `when` block has no meaning.
fn statements(items: &[Item], in_loop: bool) -> Vec<Statement<'_>> {
    let mut out = Vec::new();
    for item in items {
        match item {
            Item::State { decl, init: Some(value) } if decl.size.is_none() => {
                out.push(Statement::StateInit { decl, value })
            }
            Item::Der { target, value, span } => {
                out.push(Statement::Der { state: member_ref(&target.name), value, span: *span })
            }
            Item::Init { target, value, span } => {
                out.push(Statement::Init { state: member_ref(&target.name), value, span: *span })
            }
            Item::When(w) if !in_loop => out.push(Statement::When(w)),
            Item::For(f) => out.push(Statement::For { block: f, body: statements(&f.items, true) }),
            Item::Lagrangian(l) => out.push(Statement::Lagrangian(l)),
            _ => {}
        }
    }
    out
}
