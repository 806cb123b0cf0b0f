//! The syntax tree of a model file.
//!
//! Every node carries the byte span of the source text it was parsed from, so that every later
//! stage (name and unit checks here, Lagrange's equations and emission in `codegen`) can point a
//! diagnostic at the exact place in the file. The tree is a faithful picture of what was written:
//! nothing is resolved, substituted or simplified here.

use std::fmt;

/// A half-open byte range `[start, end)` into one source file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Span {
    pub start: usize,
    pub end: usize,
}

impl Span {
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }

    /// The smallest span that covers both `self` and `other`.
    pub fn to(self, other: Span) -> Span {
        Span { start: self.start.min(other.start), end: self.end.max(other.end) }
    }
}

/// A name as written, with its span.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

impl fmt::Display for Ident {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name)
    }
}

/// One parsed model file: exactly one `model` block.
#[derive(Clone, Debug, PartialEq)]
pub struct File {
    pub model: Model,
}

/// `model NAME "doc" { items }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    pub name: Ident,
    pub doc: Option<String>,
    /// `extends BASE(mods)`: the model is BASE with new parameter defaults.
    pub extends: Option<Extends>,
    pub items: Vec<Item>,
    pub span: Span,
}

/// `extends BASE(PATH = EXPR, ...)`: a model that is another model with modified defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct Extends {
    pub base: Ident,
    pub modifiers: Vec<Modifier>,
    /// The base's components replaced by other models, at any depth.
    pub redeclares: Vec<Redeclare>,
    pub span: Span,
}

/// `redeclare PATH = MODEL` in the parentheses after a model name: the component at `PATH` (`motor`,
/// `mg.motor`) is an instance of `MODEL`, which must offer everything the original model declares.
#[derive(Clone, Debug, PartialEq)]
pub struct Redeclare {
    pub target: Path,
    pub model: Ident,
    pub span: Span,
}

/// `PATH = EXPR` in the parentheses after a model name: a new default for the parameter at `PATH`
/// (`N`, `gb.N`, `drive.gb.N`).
#[derive(Clone, Debug, PartialEq)]
pub struct Modifier {
    pub target: Path,
    pub value: Expr,
    pub span: Span,
}

/// A unit expression as written after a colon: `N*m`, `kg*m^2`, `rad/s`, `1`, `pu(T_b)`.
#[derive(Clone, Debug, PartialEq)]
pub enum UnitExpr {
    /// The dimensionless unit `1`.
    One(Span),
    /// A named unit such as `N`, `rad`, `ohm`.
    Named(Ident),
    Mul(Box<UnitExpr>, Box<UnitExpr>, Span),
    Div(Box<UnitExpr>, Box<UnitExpr>, Span),
    /// `u^k` with an integer exponent, possibly negative.
    Pow(Box<UnitExpr>, i32, Span),
    /// `pu(BASE)`: a per-unit quantity, dimensionless, measured against the parameter or let `BASE`.
    PerUnit(Ident, Span),
}

impl UnitExpr {
    pub fn span(&self) -> Span {
        match self {
            UnitExpr::One(s) => *s,
            UnitExpr::Named(i) => i.span,
            UnitExpr::Mul(_, _, s) | UnitExpr::Div(_, _, s) | UnitExpr::Pow(_, _, s) => *s,
            UnitExpr::PerUnit(_, s) => *s,
        }
    }
}

/// The size of an array declaration: `x[n]` where `n` is a parameter (or an integer literal).
#[derive(Clone, Debug, PartialEq)]
pub enum Size {
    Param(Ident),
    Literal(i64, Span),
}

impl Size {
    pub fn span(&self) -> Span {
        match self {
            Size::Param(i) => i.span,
            Size::Literal(_, s) => *s,
        }
    }
}

/// A declaration's common head: `NAME[size]: unit`.
#[derive(Clone, Debug, PartialEq)]
pub struct Decl {
    pub name: Ident,
    pub size: Option<Size>,
    pub unit: Option<UnitExpr>,
    pub doc: Option<String>,
    pub span: Span,
}

/// The admissible values of a parameter: `in (0, inf)`, `in (0, 1]`. A bound of `None` was written
/// `inf` (or `-inf`): there is none on that side.
#[derive(Clone, Debug, PartialEq)]
pub struct Range {
    pub lo: Option<Expr>,
    pub lo_closed: bool,
    pub hi: Option<Expr>,
    pub hi_closed: bool,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    /// `param NAME[size]: UNIT = EXPR in (LO, HI] "doc"`; the default is a constant expression.
    Param { decl: Decl, default: Expr, range: Option<Range> },
    /// `input NAME: UNIT = EXPR "doc"`; inputs are scalars.
    Input { decl: Decl, default: Expr },
    /// `state NAME[size]: UNIT = EXPR "doc"`; the optional value is the initial value.
    State { decl: Decl, init: Option<Expr> },
    /// `output NAME: UNIT = EXPR "doc"`, or, inside a `for i` block, the indexed output
    /// `output NAME[i]: UNIT = EXPR "doc"` with one value per element; `index` is the written index.
    /// `base EXPR` at the end gives a scalar output its per-unit base, a constant expression of
    /// parameters computed when the parameters are set.
    Output { decl: Decl, index: Option<Expr>, value: Expr, base: Option<Expr> },
    /// `let NAME: UNIT = EXPR` or, inside a `for` block, `let NAME[i] = EXPR`.
    Let { target: Target, unit: Option<UnitExpr>, value: Expr, span: Span },
    /// `der(TARGET) = EXPR`.
    Der { target: Target, value: Expr, span: Span },
    /// `init TARGET = EXPR`: the initial value of a state (or coordinate, or speed).
    Init { target: Target, value: Expr, span: Span },
    /// `for i in LO..HI [cyclic] { items }`: equations over an index range, inclusive of both ends.
    For(ForBlock),
    /// `table NAME(ARG: UNIT) -> UNIT = KIND [(x, y), ...] "doc"`.
    Table(Table),
    /// `lagrangian { ... }`.
    Lagrangian(Lagrangian),
    /// `component NAME = MODEL_NAME`: an instance of the model in `MODEL_NAME.model` beside this file.
    Component { name: Ident, model: Ident, span: Span },
    /// `redeclare COMPONENT.PATH = MODEL` written in a component's modifiers: the component (or one
    /// of its components at any depth) is an instance of another model.
    Redeclare(Redeclare),
    /// `set COMPONENT.PARAM = EXPR`: override a component parameter's default.
    Set { target: Path, value: Expr, span: Span },
    /// `connect EXPR -> COMPONENT.INPUT`: a signal connection.
    Connect { from: Expr, to: Path, span: Span },
    /// `rigid A.q, B.q [, C.q ...]`: one shaft; the coordinates become one generalized coordinate.
    Rigid { coords: Vec<Path>, span: Span },
    /// `discrete NAME: UNIT = EXPR "doc"`: a scalar that is constant between events; the value is
    /// its initial value, a constant expression.
    Discrete { decl: Decl, init: Expr },
    /// `when COND { NAME = EXPR ... }`: assignments to discrete variables applied at an event.
    When(When),
}

/// `when COND { NAME = EXPR ... }` or `when held(COND, DURATION) { ... }`.
#[derive(Clone, Debug, PartialEq)]
pub struct When {
    pub trigger: Trigger,
    /// The assignments in the order written; all right-hand sides are evaluated before any
    /// discrete variable is assigned.
    pub assigns: Vec<Assign>,
    pub span: Span,
}

/// What makes a `when` block fire.
#[derive(Clone, Debug, PartialEq)]
pub enum Trigger {
    /// `when COND`: fires when the condition becomes true.
    Cond(Expr),
    /// `when held(COND, DURATION)`: fires when the condition has held for the duration. `span`
    /// covers `held(...)`.
    Held { cond: Expr, duration: Expr, span: Span },
}

impl Trigger {
    /// The condition, with or without `held`.
    pub fn cond(&self) -> &Expr {
        match self {
            Trigger::Cond(c) | Trigger::Held { cond: c, .. } => c,
        }
    }

    /// The span of the whole trigger as written after `when`.
    pub fn span(&self) -> Span {
        match self {
            Trigger::Cond(c) => c.span,
            Trigger::Held { span, .. } => *span,
        }
    }
}

/// `NAME = EXPR` in a `when` block.
#[derive(Clone, Debug, PartialEq)]
pub struct Assign {
    pub target: Path,
    pub value: Expr,
    pub span: Span,
}

/// A dotted name `a.b` (a component member) or a plain name.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    pub parts: Vec<Ident>,
    pub span: Span,
}

/// The left-hand side of `let`, `der` and `init`: a name, possibly indexed.
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    pub name: Path,
    pub index: Option<Expr>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ForBlock {
    pub var: Ident,
    pub lo: Expr,
    pub hi: Expr,
    pub cyclic: bool,
    pub items: Vec<Item>,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interp {
    /// Piecewise linear.
    Linear,
    /// Monotone piecewise cubic Hermite (Fritsch-Carlson): no overshoot, continuous derivative.
    Pchip,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub name: Ident,
    pub arg: Ident,
    pub arg_unit: Option<UnitExpr>,
    pub unit: Option<UnitExpr>,
    pub interp: Interp,
    /// The breakpoints as written: each entry is `(x, y)` with constant expressions.
    pub points: Vec<(Expr, Expr)>,
    pub doc: Option<String>,
    pub span: Span,
}

/// `coord q -> w: UNIT "doc"`: a generalized coordinate `q` and its generalized speed `w`.
#[derive(Clone, Debug, PartialEq)]
pub struct Coord {
    pub coord: Ident,
    pub speed: Ident,
    pub unit: Option<UnitExpr>,
    pub doc: Option<String>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Lagrangian {
    pub coords: Vec<Coord>,
    /// Kinetic energy `T`, potential energy `V`, Rayleigh dissipation `D`; each may be given more
    /// than once and the terms add.
    pub kinetic: Vec<Expr>,
    pub potential: Vec<Expr>,
    pub dissipation: Vec<Expr>,
    /// `virtual_work = ...` with `delta(EXPR)` marking virtual displacements.
    pub virtual_work: Vec<Expr>,
    /// `force q = EXPR`: a generalized force on coordinate `q` directly.
    pub forces: Vec<(Ident, Expr)>,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
}

impl BinOp {
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::And => "and",
            BinOp::Or => "or",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum UnOp {
    Neg,
    Not,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    Number(f64),
    /// A name or a dotted component member, e.g. `w_1`, `motor.T_e`, `pi`, `t`.
    Name(Path),
    /// `a[index]`.
    Index(Path, Box<Expr>),
    /// `f(args)`: a built-in function, a table, or `der`/`delta` where allowed.
    Call(Ident, Vec<Expr>),
    Unary(UnOp, Box<Expr>),
    Binary(BinOp, Box<Expr>, Box<Expr>),
    /// `if c { a } else if c2 { b } else { c }`, nested in the else branch.
    If(Box<Expr>, Box<Expr>, Box<Expr>),
    /// `sum(i in 1..n, body)`: the sum of `body` over the range, with the range held as a `for`
    /// block without items so that the checks of loops apply to the body unchanged.
    Sum(Box<SumExpr>),
}

/// A reduction `sum(VAR in LO..HI cyclic, BODY)`.
#[derive(Clone, Debug, PartialEq)]
pub struct SumExpr {
    /// The index variable, the range and `cyclic`; `items` is always empty.
    pub range: ForBlock,
    pub body: Expr,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

impl Expr {
    pub fn new(kind: ExprKind, span: Span) -> Self {
        Expr { kind, span }
    }
}
