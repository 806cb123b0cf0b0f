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
//!
//! The checks are one `Checker` per model, its methods split by what they check: the first pass
//! in `declarations`, the second in `body` (which hands each item to `lets`, `equations`,
//! `discrete` or `composition`), and the expressions and indices those use in `expressions` and
//! `indices`.

use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};

use crate::ast::{
    BinOp, Coord, Decl, Expr, ExprKind, Extends, ForBlock, Ident, Item, Lagrangian, Model, Path, Range, Size,
    Span, SumExpr, Table, Target, Trigger, UnOp, UnitExpr, When,
};
use crate::diagnostic::Diagnostic;
use crate::files::FileId;
use crate::source::{LoadedModel, Program};
use crate::units::{edit_distance, resolve_unit, Dim, Unit};

mod body;
mod checked;
mod composition;
mod declarations;
mod discrete;
mod equations;
mod expressions;
mod indices;
mod lets;
mod redeclare;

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
pub struct Declared<'p> {
    pub kind: Kind,
    /// The unit of the value; for a table, the unit of its result.
    pub unit: Unit,
    /// The size for an array, `None` for a scalar.
    pub size: Option<ArraySize>,
    /// The unit of a table's argument; `None` for everything else.
    pub arg_unit: Option<Unit>,
    /// The span of the name where it is declared.
    pub span: Span,
    /// The declaration in the syntax tree, with its value.
    pub definition: Definition<'p>,
}

/// The declaration a name resolves to, with the expressions that give it a value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Definition<'p> {
    Param {
        decl: &'p Decl,
        default: &'p Expr,
        range: Option<&'p Range>,
    },
    Input {
        decl: &'p Decl,
        default: &'p Expr,
    },
    State {
        decl: &'p Decl,
        init: Option<&'p Expr>,
    },
    /// A let, with the `for` block it is declared in.
    Let {
        value: &'p Expr,
        lp: Option<&'p ForBlock>,
    },
    /// An output, with the `for` block of an indexed one, and its per-unit base if it has one.
    Output {
        decl: &'p Decl,
        value: &'p Expr,
        lp: Option<&'p ForBlock>,
        base: Option<&'p Expr>,
    },
    /// A coordinate or its speed: both name the same `coord` line.
    Coord(&'p Coord),
    Speed(&'p Coord),
    Table(&'p Table),
    Discrete {
        decl: &'p Decl,
        init: &'p Expr,
    },
}

/// A name of this model (`component` is `None`) or a member of one of its components.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MemberRef {
    pub component: Option<String>,
    pub name: String,
    pub span: Span,
}

/// A `component NAME = MODEL` item.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Component {
    pub name: String,
    /// The name of its model.
    pub model: String,
    /// The index of its model in [`Checked::models`] (and in the program's models).
    pub model_index: usize,
}

/// A `connect FROM -> COMPONENT.INPUT` item: the component's input is `from`, an expression of this
/// model.
#[derive(Clone, Debug, PartialEq)]
pub struct Connection<'p> {
    pub component: String,
    pub input: String,
    pub from: &'p Expr,
}

/// A `set COMPONENT.PARAM = VALUE` item (or a component's modifier, which means the same): a
/// constant of this model replaces the parameter's default. `components` is the path to the
/// component that declares the parameter (`["mg", "gb"]` for `set mg.gb.N`).
#[derive(Clone, Debug, PartialEq)]
pub struct ParamSet<'p> {
    pub components: Vec<String>,
    pub param: String,
    pub value: &'p Expr,
}

/// `extends BASE(mods)`: the model is its base with the modifiers' defaults. Each modifier's
/// `components` path starts inside the base (empty for a parameter of the base itself).
#[derive(Clone, Debug, PartialEq)]
pub struct Base<'p> {
    pub model: String,
    /// The index of the base's model in [`Checked::models`].
    pub model_index: usize,
    pub modifiers: Vec<ParamSet<'p>>,
    /// The base's components replaced by other models, paths starting inside the base.
    pub redeclares: Vec<Replaced>,
}

/// `redeclare PATH = MODEL`: the component at `path` (component names from the model that writes
/// it) is an instance of the model at `model_index` instead of its declared one.
#[derive(Clone, Debug, PartialEq)]
pub struct Replaced {
    pub path: Vec<String>,
    pub model: String,
    /// The index of the replacing model in [`Checked::models`].
    pub model_index: usize,
}

/// What a model's equations say, in source order, with the state each equation is for resolved.
#[derive(Clone, Debug, PartialEq)]
pub enum Statement<'p> {
    /// The initial value written in a scalar state's declaration.
    StateInit {
        decl: &'p Decl,
        value: &'p Expr,
    },
    /// `der(STATE) = VALUE`.
    Der {
        state: MemberRef,
        value: &'p Expr,
        span: Span,
    },
    /// `init STATE = VALUE`.
    Init {
        state: MemberRef,
        value: &'p Expr,
        span: Span,
    },
    When(&'p When),
    For {
        block: &'p ForBlock,
        body: Vec<Statement<'p>>,
    },
    Lagrangian(&'p Lagrangian),
}

/// One model after the checks: its declarations, its components and how they are connected, and
/// its statements. References point into the program's syntax tree.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckedModel<'p> {
    pub name: String,
    pub file: FileId,
    /// The model's syntax tree, for its name, doc string and span.
    pub syntax: &'p Model,
    /// Every declared name of the model (not its components' names).
    pub names: BTreeMap<String, Declared<'p>>,
    /// The components, in source order.
    pub components: Vec<Component>,
    pub connections: Vec<Connection<'p>>,
    pub sets: Vec<ParamSet<'p>>,
    /// The components of components replaced in this model's component modifiers.
    pub redeclares: Vec<Replaced>,
    /// The model this one extends, if it is a variant; a variant declares nothing of its own.
    pub base: Option<Base<'p>>,
    /// Each `rigid` item: the coordinates it joins.
    pub rigid: Vec<Vec<MemberRef>>,
    pub statements: Vec<Statement<'p>>,
}

impl<'p> CheckedModel<'p> {
    /// The declarations in source order.
    pub fn declarations(&self) -> Vec<(&str, &Declared<'p>)> {
        let mut all: Vec<(&str, &Declared<'p>)> = self.names.iter().map(|(n, d)| (n.as_str(), d)).collect();
        all.sort_by_key(|(_, d)| d.span.start);
        all
    }

    /// The component with the given name.
    pub fn component(&self, name: &str) -> Option<&Component> {
        self.components.iter().find(|c| c.name == name)
    }
}

/// The result of a successful check: every model of the program, checked.
#[derive(Clone, Debug)]
pub struct Checked<'p> {
    pub program: &'p Program,
    /// The models in the program's dependency order: index `k` is `program.models[k]`.
    pub models: Vec<CheckedModel<'p>>,
    /// The index of the root model.
    pub root: usize,
}

impl<'p> Checked<'p> {
    /// The checked model with the given name.
    pub fn model(&self, name: &str) -> Option<&CheckedModel<'p>> {
        self.models.iter().find(|m| m.name == name)
    }

    /// A declared name of a model.
    pub fn get(&self, model: &str, name: &str) -> Option<&Declared<'p>> {
        self.model(model).and_then(|m| m.names.get(name))
    }

    /// The model that the others are components of.
    pub fn root_model(&self) -> &CheckedModel<'p> {
        &self.models[self.root]
    }
}

/// Checks every model of the program and, if they pass, gives the checked models.
///
/// On failure the diagnostics are sorted by file and by the start of their span.
pub fn check(program: &Program) -> Result<Checked<'_>, Vec<Diagnostic>> {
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
    let models = program
        .models
        .iter()
        .zip(scopes)
        .map(|(loaded, scope)| checked::assemble(program, loaded, scope))
        .collect();
    Ok(Checked { program, models, root: program.root.min(program.models.len().saturating_sub(1)) })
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
    /// Each component's model, so that a modifier can reach through components (`gb.N`); a
    /// replaced component's is the model that replaces it.
    components: BTreeMap<String, String>,
    /// Every component replaced by `redeclare`, at any depth, by its path from this model.
    redeclared: BTreeMap<Vec<String>, String>,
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
    /// The components replaced by `redeclare`, by their path from this model, with the model that
    /// replaces each and the span of the path.
    redeclared: BTreeMap<Vec<String>, (String, Span)>,
    /// For a variant, the replacements its base made, which hold unless the variant makes its own.
    base_redeclared: BTreeMap<Vec<String>, String>,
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
            redeclared: BTreeMap::new(),
            base_redeclared: BTreeMap::new(),
            diags: Vec::new(),
        }
    }

    fn into_scope(self) -> Scope {
        let components = self.components.iter().map(|(name, c)| (name.clone(), c.model.clone())).collect();
        let mut redeclared = self.base_redeclared;
        redeclared.extend(self.redeclared.into_iter().map(|(path, (model, _))| (path, model)));
        Scope { model_name: self.model.name.name.clone(), syms: self.syms, components, redeclared }
    }

    /// The scope of a model checked before this one.
    fn scope(&self, model: &str) -> Option<&'a Scope> {
        self.done.iter().find(|s| s.model_name == model)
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
