//! The semantic checks of loaded models: names, arity, indices, units and cyclic definitions.
//!
//! This module owns [`check`], which takes a loaded [`Program`] and either returns the resolved
//! declarations of every model ([`Checked`]: each declared name with its kind, unit and array size)
//! or every problem it found as a [`Diagnostic`], sorted by file and position. The rules are those
//! of docs/language.md; the unit algebra itself is in [`crate::units`].
//!
//! Models are checked in the program's dependency order, so that when a model names a component its
//! declarations (with the units of its lets already inferred) are known. Each model is checked in
//! two passes: the first collects every declaration (names are visible in the whole model, whatever
//! the order of the items), the second checks every expression. Lets and outputs are checked first
//! in the second pass, in the order of their dependencies, so that a let without a written unit has
//! its unit inferred before anything uses it.
//!
//! A bare number assigned to something with a unit (a default, an initial value, a `set`, a table
//! point) is taken to be in that unit: `param m: kg = 55.6`. Inside an expression a number other than
//! `0` is dimensionless, and `0` is compatible with any unit.

use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};

use crate::ast::{
    BinOp, Expr, ExprKind, ForBlock, Ident, Item, Lagrangian, Model, Path, Size, Span, SumExpr, Table,
    Target, Trigger, UnOp, UnitExpr, When,
};
use crate::diagnostic::Diagnostic;
use crate::files::FileId;
use crate::source::Program;
use crate::units::{edit_distance, resolve_unit, Dim, Unit};

/// What a declared name is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    Param,
    Input,
    State,
    Let,
    Output,
    /// A generalized coordinate of a `lagrangian` block.
    Coord,
    /// The generalized speed of a coordinate.
    Speed,
    Table,
    /// A discrete variable: constant between events, assigned by `when` blocks.
    Discrete,
}

impl Kind {
    /// The kind in words, with an article: "a parameter", "an input".
    pub fn describe(self) -> &'static str {
        match self {
            Kind::Param => "a parameter",
            Kind::Input => "an input",
            Kind::State => "a state",
            Kind::Let => "a let",
            Kind::Output => "an output",
            Kind::Coord => "a coordinate",
            Kind::Speed => "a speed",
            Kind::Table => "a table",
            Kind::Discrete => "a discrete variable",
        }
    }
}

/// The size of an array: a parameter of the same model or an integer literal.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum ArraySize {
    Param(String),
    Literal(i64),
}

/// A declared name after the checks.
#[derive(Clone, Debug, PartialEq)]
pub struct Declared {
    pub kind: Kind,
    /// The unit of the value; for a table, the unit of its result.
    pub unit: Unit,
    /// The size for an array, `None` for a scalar.
    pub size: Option<ArraySize>,
    /// The unit of a table's argument; `None` for everything else.
    pub arg_unit: Option<Unit>,
    /// The span of the name where it is declared.
    pub span: Span,
}

/// The declarations of one checked model.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CheckedModel {
    /// Every declared name of the model (not its components' names).
    pub names: BTreeMap<String, Declared>,
    /// Each component's name with the name of its model.
    pub components: BTreeMap<String, String>,
}

/// The result of a successful check: the declarations of every model, by model name.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Checked {
    pub models: BTreeMap<String, CheckedModel>,
}

impl Checked {
    /// The declarations of the model with the given name.
    pub fn model(&self, name: &str) -> Option<&CheckedModel> {
        self.models.get(name)
    }

    /// A declared name of a model.
    pub fn get(&self, model: &str, name: &str) -> Option<&Declared> {
        self.models.get(model).and_then(|m| m.names.get(name))
    }
}

/// Checks every model of the program.
///
/// On failure the diagnostics are sorted by file and by the start of their span.
pub fn check(program: &Program) -> Result<Checked, Vec<Diagnostic>> {
    let mut diags = Vec::new();
    let mut scopes: Vec<Scope> = Vec::new();
    for loaded in &program.models {
        let mut checker = Checker::new(program, loaded.file, &loaded.model, &scopes);
        checker.declare();
        checker.check_body();
        diags.append(&mut checker.diags);
        let scope = checker.into_scope();
        scopes.push(scope);
    }
    if !diags.is_empty() {
        diags.sort_by_key(|d| (d.file, d.span.start));
        diags.dedup();
        return Err(diags);
    }
    let mut checked = Checked::default();
    for scope in scopes {
        let names = scope
            .syms
            .into_iter()
            .map(|(name, sym)| {
                let declared = Declared {
                    kind: sym.kind,
                    unit: sym.unit.unwrap_or_else(|| Unit::of(Dim::ONE)),
                    size: sym.size.and_then(|s| match s {
                        SizeRef::Param(p) => Some(ArraySize::Param(p)),
                        SizeRef::Literal(n) => Some(ArraySize::Literal(n)),
                        SizeRef::Unknown => None,
                    }),
                    arg_unit: sym.arg_unit,
                    span: sym.span,
                };
                (name, declared)
            })
            .collect();
        let components = scope.components.into_iter().map(|(n, c)| (n, c.model)).collect();
        checked.models.insert(scope.model_name, CheckedModel { names, components });
    }
    Ok(checked)
}

/// The built-in functions and the number of arguments each takes.
const FUNCTIONS: [(&str, Arity); 23] = [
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
enum Arity {
    Exactly(usize),
    AtLeast(usize),
}

impl Arity {
    fn accepts(self, n: usize) -> bool {
        match self {
            Arity::Exactly(k) => n == k,
            Arity::AtLeast(k) => n >= k,
        }
    }

    fn describe(self) -> String {
        let plural = |k: usize| if k == 1 { "argument" } else { "arguments" };
        match self {
            Arity::Exactly(k) => format!("{k} {}", plural(k)),
            Arity::AtLeast(k) => format!("at least {k} {}", plural(k)),
        }
    }
}

/// The size of an array as the checks see it; `Unknown` when the written size was invalid.
#[derive(Clone, Debug, PartialEq, Eq)]
enum SizeRef {
    Param(String),
    Literal(i64),
    Unknown,
}

impl SizeRef {
    fn text(&self) -> String {
        match self {
            SizeRef::Param(p) => p.clone(),
            SizeRef::Literal(n) => n.to_string(),
            SizeRef::Unknown => "?".to_string(),
        }
    }
}

/// A declared name while the checks run.
#[derive(Clone, Debug)]
struct Sym {
    kind: Kind,
    /// `None` while a let's unit is not yet inferred, or when the written unit was invalid.
    unit: Option<Unit>,
    /// The unit as written, to quote it in messages (the symbol may be in another file).
    unit_text: Option<String>,
    size: Option<SizeRef>,
    arg_unit: Option<Unit>,
    span: Span,
    /// The position of the declaration in the model, to tell earlier parameters from later ones.
    order: usize,
    /// Whether a state has an initial value in its declaration.
    has_init: bool,
}

/// A component item: the model it instantiates.
#[derive(Clone, Debug)]
struct CompRef {
    model: String,
    span: Span,
}

/// The declarations of a model once it has been checked, for the models that use it as a component.
#[derive(Clone, Debug)]
struct Scope {
    model_name: String,
    syms: BTreeMap<String, Sym>,
    components: BTreeMap<String, CompRef>,
}

/// A value as the checks see it: its dimension (`None` when an error was already reported), its
/// numeric value when it is computed from number literals and `pi` alone, and whether it is a
/// condition rather than a number.
#[derive(Clone, Copy, Debug)]
struct Val {
    dim: Option<Dim>,
    konst: Option<f64>,
    boolean: bool,
}

impl Val {
    fn unknown() -> Val {
        Val { dim: None, konst: None, boolean: false }
    }

    fn of(dim: Option<Dim>) -> Val {
        Val { dim, konst: None, boolean: false }
    }

    fn number(x: f64) -> Val {
        Val { dim: Some(Dim::ONE), konst: Some(x), boolean: false }
    }

    fn condition() -> Val {
        Val { dim: None, konst: None, boolean: true }
    }

    fn is_zero(&self) -> bool {
        self.konst == Some(0.0)
    }
}

/// What may appear in an expression, by where it stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Rule {
    /// Anything declared.
    Any,
    /// A parameter's default: numbers, `pi`, and the parameters declared before the one at this
    /// position.
    ParamDefault(usize),
    /// Another constant (an input's default, a `set` value, a table point): numbers, `pi` and
    /// parameters. The text names the place, for messages.
    Constant(&'static str),
}

/// The context of an expression.
#[derive(Clone, Copy, Debug)]
struct Cx<'a> {
    /// The `for` block the expression is in, if any.
    lp: Option<&'a ForBlock>,
    /// Whether `delta(..)` is allowed (inside `virtual_work`).
    delta_ok: bool,
    rule: Rule,
}

impl<'a> Cx<'a> {
    fn any(lp: Option<&'a ForBlock>) -> Cx<'a> {
        Cx { lp, delta_ok: false, rule: Rule::Any }
    }

    fn constant(what: &'static str) -> Cx<'a> {
        Cx { lp: None, delta_ok: false, rule: Rule::Constant(what) }
    }
}

/// An index expression by its form.
enum IndexForm {
    /// The loop variable plus a constant offset: `i`, `i + 1`, `i - 1`.
    Loop(i64),
    /// An integer constant: a literal plus multiples of size parameters.
    Const(Linear),
    /// Anything else.
    Bad,
}

/// An integer `c + sum(k * p)` over size parameters `p`.
#[derive(Clone, Debug, Default, PartialEq)]
struct Linear {
    c: i64,
    terms: BTreeMap<String, i64>,
}

impl Linear {
    fn add(mut self, other: Linear, sign: i64) -> Linear {
        self.c = self.c.saturating_add(other.c.saturating_mul(sign));
        for (p, k) in other.terms {
            let entry = self.terms.entry(p).or_insert(0);
            *entry = entry.saturating_add(k.saturating_mul(sign));
        }
        self.terms.retain(|_, k| *k != 0);
        self
    }

    fn scale(mut self, f: i64) -> Linear {
        self.c = self.c.saturating_mul(f);
        for k in self.terms.values_mut() {
            *k = k.saturating_mul(f);
        }
        self.terms.retain(|_, k| *k != 0);
        self
    }
}

/// A let or output in the dependency graph of definitions.
struct DefNode<'a> {
    name: String,
    kind: Kind,
    name_span: Span,
    value: &'a Expr,
    lp: Option<&'a ForBlock>,
    /// Whether it is an indexed let, `let T[i] = ..`.
    indexed: bool,
    /// Whether this is the declaration the name resolves to (not a duplicate).
    primary: bool,
    /// The unit written for it, if any.
    declared: Option<&'a UnitExpr>,
}

/// The checks of one model.
struct Checker<'a> {
    program: &'a Program,
    file: FileId,
    model: &'a Model,
    /// The models checked before this one, which its components may name.
    done: &'a [Scope],
    syms: BTreeMap<String, Sym>,
    components: BTreeMap<String, CompRef>,
    /// The parameters used as array sizes.
    size_params: BTreeSet<String>,
    /// Every loop variable of the model, to explain a use outside its loop.
    loop_vars: BTreeSet<String>,
    /// The span of the first `der` equation of each state.
    der_seen: HashMap<String, Span>,
    /// The span of the first `init` of each scalar target, by its written path.
    init_seen: HashMap<String, Span>,
    set_seen: HashMap<String, Span>,
    connect_seen: HashMap<String, Span>,
    lagrangian_seen: Option<Span>,
    diags: Vec<Diagnostic>,
}

impl<'a> Checker<'a> {
    fn new(program: &'a Program, file: FileId, model: &'a Model, done: &'a [Scope]) -> Self {
        Checker {
            program,
            file,
            model,
            done,
            syms: BTreeMap::new(),
            components: BTreeMap::new(),
            size_params: BTreeSet::new(),
            loop_vars: BTreeSet::new(),
            der_seen: HashMap::new(),
            init_seen: HashMap::new(),
            set_seen: HashMap::new(),
            connect_seen: HashMap::new(),
            lagrangian_seen: None,
            diags: Vec::new(),
        }
    }

    fn into_scope(self) -> Scope {
        Scope { model_name: self.model.name.name.clone(), syms: self.syms, components: self.components }
    }

    fn error(&mut self, span: Span, message: impl Into<String>, label: impl Into<String>) -> &mut Diagnostic {
        self.diags.push(Diagnostic::error(self.file, span, message).with_label(label));
        let last = self.diags.len() - 1;
        &mut self.diags[last]
    }

    fn note(&mut self, note: impl Into<String>) {
        if let Some(last) = self.diags.last_mut() {
            last.notes.push(note.into());
        }
    }

    /// The source text of a span, for quoting in messages.
    fn snippet(&self, span: Span) -> String {
        let text = self.program.sources.text(self.file);
        text.get(span.start..span.end).unwrap_or("").split_whitespace().collect::<Vec<_>>().join(" ")
    }

    /// The 1-based line of a byte offset in this model's file.
    fn line(&self, span: Span) -> usize {
        self.program.sources.line_col(self.file, span.start).0
    }

    // The first pass collects the declarations.

    /// Collects every declaration of the model, resolving units and array sizes.
    fn declare(&mut self) {
        let model = self.model;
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
    }

    /// Declares one name; reports a duplicate or a built-in name. Returns whether the name now
    /// refers to this declaration.
    fn declare_name(&mut self, p: &Pending<'a>, order: usize) -> bool {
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

    fn declare_component(&mut self, name: &Ident, target: &Ident, span: Span) {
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
    fn resolve(&mut self, unit: &UnitExpr) -> Option<Unit> {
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
    fn check_size(&mut self, size: &Size) -> SizeRef {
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
    fn loop_size(&self, f: &ForBlock) -> SizeRef {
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

    // The second pass checks everything else.

    fn check_body(&mut self) {
        let model = self.model;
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

    fn check_item(&mut self, item: &'a Item, lp: Option<&'a ForBlock>) {
        match item {
            Item::Param { decl, default } => {
                let order = self.syms.get(&decl.name.name).map_or(usize::MAX, |s| s.order);
                let order = if self.is_primary(&decl.name) { order } else { usize::MAX };
                let cx = Cx { lp: None, delta_ok: false, rule: Rule::ParamDefault(order) };
                let v = self.eval(default, cx);
                self.expect_declared(&decl.name, default, v, "default");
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
            Item::Output { .. } | Item::Let { .. } => {}
            Item::Der { target, value, span } => self.check_der(target, value, *span, lp),
            Item::Init { target, value, span } => self.check_init(target, value, *span, lp),
            Item::For(f) => self.check_for(f),
            Item::Table(t) => self.check_table(t),
            Item::Lagrangian(l) => self.check_lagrangian(l),
            Item::Component { .. } => {}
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
    fn is_primary(&self, name: &Ident) -> bool {
        self.syms.get(&name.name).is_some_and(|s| s.span == name.span)
    }

    /// Checks a value against the unit declared for `name`.
    fn expect_declared(&mut self, name: &Ident, value: &Expr, v: Val, what: &str) {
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
    fn expect_unit(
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

    // Lets and outputs are checked in the order of their dependencies.

    /// Checks lets and outputs in dependency order, reporting cyclic definitions, and infers the
    /// units of lets written without one.
    fn check_definitions(&mut self) {
        let model = self.model;
        let mut nodes: Vec<DefNode<'a>> = Vec::new();
        collect_defs(&model.items, None, &mut nodes);
        for node in &mut nodes {
            node.primary = self.syms.get(&node.name).is_some_and(|s| s.span == node.name_span);
        }
        let index: HashMap<&str, usize> =
            nodes.iter().enumerate().filter(|(_, n)| n.primary).map(|(i, n)| (n.name.as_str(), i)).collect();

        // The definitions each node uses; a node's use of itself is reported here and dropped.
        let mut deps: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); nodes.len()];
        for (i, node) in nodes.iter().enumerate() {
            let mut refs = Vec::new();
            collect_refs(node.value, node.lp, &mut refs);
            for (name, idx, span) in refs {
                let Some(&j) = index.get(name.as_str()) else { continue };
                if j != i {
                    deps[i].insert(j);
                    continue;
                }
                let cx = Cx::any(node.lp);
                match (node.indexed, idx.map(|e| self.classify_index(e, cx))) {
                    (true, Some(IndexForm::Loop(0))) | (false, _) => {
                        let shown =
                            if node.indexed { format!("{}[i]", node.name) } else { node.name.clone() };
                        self.error(
                            span,
                            format!("cyclic definition: `{shown}` is defined in terms of itself"),
                            format!("`{shown}` is used in its own definition"),
                        );
                    }
                    (true, _) => {
                        let var = node.lp.map_or("i", |f| f.var.name.as_str());
                        self.error(
                            span,
                            format!(
                                "`{}[{var}]` is defined from `{}`: a let cannot be a recurrence",
                                node.name,
                                self.snippet(span)
                            ),
                            format!("expected no other element of `{}`", node.name),
                        );
                        self.note(
                            "the elements of a let are all defined at once, not one after another; \
                             write the recurrence as a state, or spell out the terms",
                        );
                    }
                }
            }
        }

        // Kahn's algorithm: a node is ready when everything it uses is.
        let mut remaining: Vec<usize> = deps.iter().map(BTreeSet::len).collect();
        let mut users: Vec<Vec<usize>> = vec![Vec::new(); nodes.len()];
        for (i, d) in deps.iter().enumerate() {
            for &j in d {
                users[j].push(i);
            }
        }
        let mut ready: BTreeSet<usize> = (0..nodes.len()).filter(|&i| remaining[i] == 0).collect();
        let mut order = Vec::with_capacity(nodes.len());
        let mut placed = vec![false; nodes.len()];
        while let Some(i) = ready.pop_first() {
            order.push(i);
            placed[i] = true;
            for &u in &users[i] {
                remaining[u] -= 1;
                if remaining[u] == 0 {
                    ready.insert(u);
                }
            }
        }
        let left: Vec<usize> = (0..nodes.len()).filter(|&i| !placed[i]).collect();
        self.report_cycles(&nodes, &deps, &left);

        for i in order.into_iter().chain(left) {
            self.check_definition(&nodes[i]);
        }
    }

    /// Reports one cycle through each group of mutually dependent definitions among `left`.
    fn report_cycles(&mut self, nodes: &[DefNode<'a>], deps: &[BTreeSet<usize>], left: &[usize]) {
        let in_left: BTreeSet<usize> = left.iter().copied().collect();
        let mut reported = vec![false; nodes.len()];
        for &start in left {
            if reported[start] {
                continue;
            }
            // The shortest way from `start` back to itself, by breadth-first search.
            let mut parent: HashMap<usize, usize> = HashMap::new();
            let mut queue = VecDeque::from([start]);
            let mut closing = None;
            while let Some(cur) = queue.pop_front() {
                for &next in &deps[cur] {
                    if !in_left.contains(&next) {
                        continue;
                    }
                    if next == start {
                        closing = Some(cur);
                        break;
                    }
                    if let std::collections::hash_map::Entry::Vacant(e) = parent.entry(next) {
                        e.insert(cur);
                        queue.push_back(next);
                    }
                }
                if closing.is_some() {
                    break;
                }
            }
            let Some(mut cur) = closing else { continue };
            let mut cycle = vec![cur];
            while cur != start {
                match parent.get(&cur) {
                    Some(&p) => {
                        cur = p;
                        cycle.push(cur);
                    }
                    None => break,
                }
            }
            cycle.reverse();
            if cycle.iter().any(|&i| reported[i]) {
                continue;
            }
            for &i in &cycle {
                reported[i] = true;
            }
            let mut chain: Vec<String> = cycle.iter().map(|&i| format!("`{}`", nodes[i].name)).collect();
            chain.push(format!("`{}`", nodes[start].name));
            let first = &nodes[start];
            let through = nodes[cycle.get(1).copied().unwrap_or(start)].name.clone();
            self.error(
                first.name_span,
                format!("cyclic definition: {}", chain.join(" -> ")),
                format!("`{}` depends on itself through `{through}`", first.name),
            );
            let uses: Vec<String> = cycle
                .iter()
                .enumerate()
                .map(|(k, &i)| {
                    let next = cycle.get(k + 1).copied().unwrap_or(start);
                    format!(
                        "`{}` uses `{}` (line {})",
                        nodes[i].name,
                        nodes[next].name,
                        self.line(nodes[i].name_span)
                    )
                })
                .collect();
            self.note(uses.join(", "));
            self.note("a let or output cannot use its own value, directly or through other definitions");
        }
    }

    /// Checks one let or output, and records the inferred unit of a let written without one.
    fn check_definition(&mut self, node: &DefNode<'a>) {
        let cx = Cx::any(node.lp);
        let v = self.eval(node.value, cx);
        if !node.primary {
            return;
        }
        if node.declared.is_some() {
            let name = Ident { name: node.name.clone(), span: node.name_span };
            self.expect_declared(&name, node.value, v, "value");
        } else if v.boolean {
            self.error(
                node.value.span,
                "a condition is not a number",
                "expected a number, found a comparison",
            );
        } else if let Some(sym) = self.syms.get_mut(&node.name) {
            sym.unit = v.dim.map(Unit::of);
        }
        if node.kind == Kind::Let {
            self.check_let_target(node);
        }
        if node.kind == Kind::Output {
            self.check_output_target(node);
        }
    }

    /// Checks how an output is indexed: `output NAME[i]` by the loop variable inside a `for` block,
    /// a plain `output NAME` outside loops.
    fn check_output_target(&mut self, node: &DefNode<'a>) {
        let model = self.model;
        let Some(index) = find_output_index(&model.items, node.name_span) else { return };
        match (node.lp, index) {
            (None, Some(idx)) => {
                self.error(
                    idx.span,
                    format!("`{}` is an indexed output outside a `for` block", node.name),
                    "expected no index here",
                );
                self.note(format!(
                    "an indexed output, `output {}[i]: UNIT = ...`, is defined inside `for i in 1..n {{ ... }}`, one value per element",
                    node.name
                ));
            }
            (Some(f), None) => {
                let var = &f.var.name;
                self.error(
                    node.name_span,
                    format!("an output inside a `for` block must be indexed by the loop variable `{var}`"),
                    format!("expected `{}[{var}]`", node.name),
                );
                self.note("a scalar output is declared outside loops; use a `sum` there to reduce an array");
            }
            (Some(f), Some(idx)) => self.check_loop_element(f, idx, "an output", &node.name),
            (None, None) => {}
        }
    }

    /// Inside `for i in ...`, an indexed let or output (`what`) named `name` must define element `i`:
    /// its index is the loop variable itself.
    fn check_loop_element(&mut self, f: &ForBlock, idx: &Expr, what: &str, name: &str) {
        let is_var =
            matches!(&idx.kind, ExprKind::Name(p) if p.parts.len() == 1 && p.parts[0].name == f.var.name);
        if !is_var {
            let var = &f.var.name;
            self.error(
                idx.span,
                format!("{what} inside a `for` block defines element `{var}`"),
                format!("expected `{name}[{var}]`"),
            );
        }
    }

    /// Checks how a let is indexed: by the loop variable inside a `for` block, not at all outside.
    fn check_let_target(&mut self, node: &DefNode<'a>) {
        let model = self.model;
        let Some(target) = find_let_target(&model.items, node.name_span) else { return };
        match (node.lp, &target.index) {
            (None, Some(idx)) => {
                self.error(
                    idx.span,
                    format!("`{}` is indexed outside a `for` block", node.name),
                    "expected no index here",
                );
                self.note("an indexed let, `let x[i] = ...`, is defined inside `for i in 1..n { ... }`");
            }
            (Some(f), None) => {
                let var = &f.var.name;
                self.error(
                    node.name_span,
                    format!("a let inside a `for` block must be indexed by the loop variable `{var}`"),
                    format!("expected `{}[{var}]`", node.name),
                );
            }
            (Some(f), Some(idx)) => self.check_loop_element(f, idx, "a let", &node.name),
            (None, None) => {}
        }
    }

    // Equations: `der` and `init`.

    fn check_der(&mut self, target: &'a Target, value: &'a Expr, _span: Span, lp: Option<&'a ForBlock>) {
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
    fn check_element_target(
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
    fn own_target(&mut self, target: &Target, what: &str) -> Option<Ident> {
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

    fn check_init(&mut self, target: &'a Target, value: &'a Expr, _span: Span, lp: Option<&'a ForBlock>) {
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

    fn check_for(&mut self, f: &'a ForBlock) {
        self.check_range(f, false);
        for item in &f.items {
            self.check_item(item, Some(f));
        }
    }

    /// Checks the range and the index variable of a `for` loop or of a `sum`.
    fn check_range(&mut self, f: &ForBlock, is_sum: bool) {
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

    fn check_table(&mut self, t: &'a Table) {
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

    fn check_lagrangian(&mut self, l: &'a Lagrangian) {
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
    fn coords_note(&mut self) {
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

    // Discrete logic: `when` blocks.

    /// Checks a `when` block: the form and units of its condition, the duration of `held`, and its
    /// assignments, which must assign this model's discrete variables in their units.
    fn check_when(&mut self, w: &'a When) {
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
    fn check_when_form(&mut self, e: &'a Expr, trigger: Span) {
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

    // Composition: components, `set`, `connect` and `rigid`.

    /// Resolves `comp.member`, reporting an unknown component or member.
    fn member(&mut self, comp: &Ident, member: &Ident) -> Option<Sym> {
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

    fn unknown_component(&mut self, comp: &Ident) {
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

    fn deep_path(&mut self, path: &Path) {
        let text = path.parts.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(".");
        self.error(
            path.span,
            format!("`{text}` reaches through more than one component"),
            "expected `component.name`",
        );
        self.note("a model can use its own components' names only, not their components'");
    }

    /// The component and member of a `set` or `connect` target, which must be `comp.NAME`.
    fn comp_target(&mut self, path: &Path, what: &str) -> Option<(Ident, Ident, Sym)> {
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

    fn check_set(&mut self, target: &'a Path, value: &'a Expr) {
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

    fn check_connect(&mut self, from: &'a Expr, to: &'a Path) {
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

    fn check_rigid(&mut self, coords: &'a [Path]) {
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

    // Expressions get a unit, or an error.

    fn eval(&mut self, e: &'a Expr, cx: Cx<'a>) -> Val {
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
    fn eval_sum(&mut self, sum: &'a SumExpr, span: Span, cx: Cx<'a>) -> Val {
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
    fn need_number(&mut self, v: Val, span: Span) -> bool {
        if v.boolean {
            self.error(span, "a condition is not a number", "expected a number, found a comparison");
            self.note("use `if COND { a } else { b }` to choose a value by a condition");
            return false;
        }
        true
    }

    fn need_condition(&mut self, v: Val, span: Span, op: &str) {
        if !v.boolean && v.dim.is_some() {
            self.error(span, format!("{op} needs a condition"), "expected a comparison like `x > 0`");
        }
    }

    /// The common dimension of two values that must agree; `0` agrees with anything. On a mismatch
    /// the right value is blamed (the left when it is a plain number other than 0).
    /// `message` gets both values described, as "in `m`" or "a plain number".
    fn same_dims(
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

    fn eval_binary(&mut self, op: BinOp, a: &'a Expr, b: &'a Expr, cx: Cx<'a>) -> Val {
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

    fn eval_pow(&mut self, va: Val, vb: Val, a: &Expr, b: &Expr) -> Val {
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

    fn eval_call(&mut self, f: &Ident, args: &'a [Expr], span: Span, cx: Cx<'a>) -> Val {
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
    fn builtin_unit(&mut self, f: &Ident, args: &[Expr], vals: &[Val]) -> Val {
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

    fn not_constant(&mut self, span: Span, rule: Rule, what: &str) {
        match rule {
            Rule::ParamDefault(_) => {
                self.error(span, "a parameter's default must be constant", format!("{what} is not constant"));
                self.note("a default may use numbers, `pi` and parameters declared before it");
            }
            Rule::Constant(place) => {
                self.error(span, format!("{place} must be constant"), format!("{what} is not constant"));
                self.note("a constant may use numbers, `pi` and parameters");
            }
            Rule::Any => {}
        }
    }

    fn eval_name(&mut self, path: &Path, index: Option<&'a Expr>, cx: Cx<'a>) -> Val {
        let (id, member) = match path.parts.as_slice() {
            [id] => (id, None),
            [comp, member] => (comp, Some(member)),
            _ => {
                self.deep_path(path);
                return Val::unknown();
            }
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

    fn eval_member(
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

    /// Reports an undefined name, with a suggestion when a declared name is close.
    fn undefined(&mut self, name: &str, span: Span, lp: Option<&ForBlock>) {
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

    // Indices are classified by form, then checked against the array's size.

    /// Classifies an index expression by its form.
    fn classify_index(&self, e: &Expr, cx: Cx<'a>) -> IndexForm {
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
    fn linear(&self, e: &Expr, var: Option<&str>) -> Option<Linear> {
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
    fn check_index(&mut self, name: &str, size: &SizeRef, idx: &'a Expr, cx: Cx<'a>, foreign: bool) {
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

    fn check_const_index(&mut self, name: &str, size: &SizeRef, idx: &Expr, lin: &Linear, foreign: bool) {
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

/// One declaration found by the first pass.
struct Pending<'a> {
    name: &'a Ident,
    kind: Kind,
    unit: Option<&'a UnitExpr>,
    size: Option<&'a Size>,
    arg_unit: Option<&'a UnitExpr>,
    /// The `for` block of a let declared in one.
    lp: Option<&'a ForBlock>,
    /// Whether it is an indexed let.
    indexed: bool,
    has_init: bool,
}

/// Collects the declarations of `items` in source order, descending into `for` and `lagrangian`.
fn collect_decls<'a>(items: &'a [Item], lp: Option<&'a ForBlock>, out: &mut Vec<Pending<'a>>) {
    let plain = |name, kind, unit, size| Pending {
        name,
        kind,
        unit,
        size,
        arg_unit: None,
        lp: None,
        indexed: false,
        has_init: false,
    };
    for item in items {
        match item {
            Item::Param { decl, .. } => {
                out.push(plain(&decl.name, Kind::Param, decl.unit.as_ref(), decl.size.as_ref()))
            }
            Item::Input { decl, .. } => {
                out.push(plain(&decl.name, Kind::Input, decl.unit.as_ref(), decl.size.as_ref()))
            }
            Item::State { decl, init } => out.push(Pending {
                has_init: init.is_some(),
                ..plain(&decl.name, Kind::State, decl.unit.as_ref(), decl.size.as_ref())
            }),
            Item::Output { decl, index, .. } => out.push(Pending {
                lp,
                indexed: index.is_some() && lp.is_some(),
                ..plain(&decl.name, Kind::Output, decl.unit.as_ref(), decl.size.as_ref())
            }),
            Item::Let { target, unit, .. } => {
                if let Some(name) = target.name.parts.first() {
                    out.push(Pending {
                        lp,
                        indexed: target.index.is_some() && lp.is_some(),
                        ..plain(name, Kind::Let, unit.as_ref(), None)
                    });
                }
            }
            Item::For(f) => collect_decls(&f.items, Some(f), out),
            Item::Table(t) => out.push(Pending {
                arg_unit: t.arg_unit.as_ref(),
                ..plain(&t.name, Kind::Table, t.unit.as_ref(), None)
            }),
            Item::Lagrangian(l) => {
                for c in &l.coords {
                    out.push(plain(&c.coord, Kind::Coord, c.unit.as_ref(), None));
                    out.push(plain(&c.speed, Kind::Speed, c.unit.as_ref(), None));
                }
            }
            Item::Discrete { decl, .. } => {
                out.push(plain(&decl.name, Kind::Discrete, decl.unit.as_ref(), None))
            }
            Item::When(_)
            | Item::Der { .. }
            | Item::Init { .. }
            | Item::Component { .. }
            | Item::Set { .. }
            | Item::Connect { .. }
            | Item::Rigid { .. } => {}
        }
    }
}

fn collect_loop_vars(items: &[Item], out: &mut BTreeSet<String>) {
    for item in items {
        if let Item::For(f) = item {
            out.insert(f.var.name.clone());
        }
    }
}

/// Collects the lets and outputs of `items` in source order.
fn collect_defs<'a>(items: &'a [Item], lp: Option<&'a ForBlock>, out: &mut Vec<DefNode<'a>>) {
    for item in items {
        match item {
            Item::Let { target, unit, value, .. } => {
                if let Some(name) = target.name.parts.first() {
                    out.push(DefNode {
                        name: name.name.clone(),
                        kind: Kind::Let,
                        name_span: name.span,
                        value,
                        lp,
                        indexed: target.index.is_some() && lp.is_some(),
                        primary: false,
                        declared: unit.as_ref(),
                    });
                }
            }
            Item::Output { decl, index, value } => out.push(DefNode {
                name: decl.name.name.clone(),
                kind: Kind::Output,
                name_span: decl.name.span,
                value,
                lp,
                indexed: index.is_some() && lp.is_some(),
                primary: false,
                declared: decl.unit.as_ref(),
            }),
            Item::For(f) => collect_defs(&f.items, Some(f), out),
            _ => {}
        }
    }
}

/// The target of the let whose name is at `span`.
fn find_let_target(items: &[Item], span: Span) -> Option<&Target> {
    items.iter().find_map(|item| match item {
        Item::Let { target, .. } if target.name.parts.first().is_some_and(|p| p.span == span) => Some(target),
        Item::For(f) => find_let_target(&f.items, span),
        _ => None,
    })
}

/// The written index of the output whose name is at `span`: `Some(None)` for a plain output.
fn find_output_index(items: &[Item], span: Span) -> Option<Option<&Expr>> {
    items.iter().find_map(|item| match item {
        Item::Output { decl, index, .. } if decl.name.span == span => Some(index.as_ref()),
        Item::For(f) => find_output_index(&f.items, span),
        _ => None,
    })
}

/// Collects the plain names an expression uses (not the loop variable), with their index and span.
fn collect_refs<'e>(e: &'e Expr, lp: Option<&ForBlock>, out: &mut Vec<(String, Option<&'e Expr>, Span)>) {
    let var = lp.map(|f| f.var.name.as_str());
    match &e.kind {
        ExprKind::Number(_) => {}
        ExprKind::Name(p) => {
            if let [id] = p.parts.as_slice() {
                if Some(id.name.as_str()) != var {
                    out.push((id.name.clone(), None, e.span));
                }
            }
        }
        ExprKind::Index(p, idx) => {
            if let [id] = p.parts.as_slice() {
                out.push((id.name.clone(), Some(idx), e.span));
            }
            collect_refs(idx, lp, out);
        }
        ExprKind::Call(_, args) => {
            for a in args {
                collect_refs(a, lp, out);
            }
        }
        ExprKind::Unary(_, a) => collect_refs(a, lp, out),
        ExprKind::Binary(_, a, b) => {
            collect_refs(a, lp, out);
            collect_refs(b, lp, out);
        }
        ExprKind::If(c, a, b) => {
            collect_refs(c, lp, out);
            collect_refs(a, lp, out);
            collect_refs(b, lp, out);
        }
        ExprKind::Sum(sum) => {
            collect_refs(&sum.range.hi, lp, out);
            collect_refs(&sum.body, Some(&sum.range), out);
        }
    }
}

fn is_comparison(op: BinOp) -> bool {
    matches!(op, BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge | BinOp::Eq | BinOp::Ne)
}

/// The value of a whole-number literal.
fn int_literal(e: &Expr) -> Option<i64> {
    match &e.kind {
        ExprKind::Number(x) if x.fract() == 0.0 && x.abs() < 1e15 => Some(*x as i64),
        _ => None,
    }
}

/// `n+1`, `n-2`, or `n` for an offset from a size written as text.
fn offset_text(n: &str, k: i64) -> String {
    match (n.parse::<i64>(), k) {
        (Ok(v), _) => v.saturating_add(k).to_string(),
        (Err(_), 0) => n.to_string(),
        (Err(_), k) if k > 0 => format!("{n}+{k}"),
        (Err(_), k) => format!("{n}{k}"),
    }
}

/// A value described for a message: "in `m`", or "a plain number" for one made of numbers alone.
fn describe(v: Val) -> String {
    match (v.konst, v.dim) {
        (Some(_), _) => "a plain number".to_string(),
        (None, Some(d)) => format!("in {}", fmt_dim(d)),
        (None, None) => "of unknown unit".to_string(),
    }
}

/// A dimension quoted for a message: `` `kg*m^2/s^2` (J or N*m) ``, `` `1` (dimensionless) ``.
fn fmt_dim(d: Dim) -> String {
    if d.is_dimensionless() {
        return "`1` (dimensionless)".to_string();
    }
    match d.common_name() {
        Some(name) => format!("`{}` ({name})", d.base_form()),
        None => format!("`{}`", d.base_form()),
    }
}

/// A number for a message, without a needless fraction.
fn fmt_num(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e15 {
        format!("{}", x as i64)
    } else {
        format!("{x}")
    }
}

/// The candidate closest to `name` by edit distance, if it is within 2 and shorter than the name.
fn suggest<'s>(name: &str, candidates: impl Iterator<Item = &'s str>) -> Option<&'s str> {
    let len = name.chars().count();
    candidates
        .filter(|c| *c != name)
        .map(|c| (edit_distance(name, c), c))
        .filter(|&(d, _)| d <= 2 && d < len)
        .min()
        .map(|(_, c)| c)
}
