//! The parse stage: pest pairs into the syntax tree of [`crate::ast`].
//!
//! This module owns every step from a successful pest parse to an [`crate::ast::File`]: reading the pairs
//! of each item, applying the operator precedence table of the language with pest's Pratt parser,
//! folding unit expressions, unescaping doc strings, and giving every node its byte span. It also
//! reports the errors that the grammar accepts on purpose so that they can be explained well: a
//! chained comparison such as `a < b < c`, an unterminated string, an unknown escape, a number or
//! size that does not fit, a call of something that is not a name, and an expression nested too
//! deeply to be processed safely.
//!
//! Spans: an expression's span is its own text; parentheses around it are not part of it, but they
//! are part of the span of the expression that contains it, so `(a + b)*c` spans from `(` to `c`
//! while its left operand spans `a + b`. A declaration's span ([`Decl::span`]) covers the whole
//! item, from its keyword to its doc string.

use std::cell::Cell;
use std::sync::LazyLock;

use pest::iterators::{Pair, Pairs};
use pest::pratt_parser::{Assoc, Op, PrattParser};

use crate::ast::{
    Assign, BinOp, Coord, Decl, Expr, ExprKind, Extends, File, ForBlock, Ident, Interp, Item, Lagrangian,
    Model, Modifier, Path, Range, Redeclare, Size, Span, SumExpr, Table, Target, Trigger, UnOp, UnitExpr,
    When,
};
use crate::diagnostic::Diagnostic;
use crate::files::FileId;
use crate::grammar::{parse_rule, unterminated_string, Rule};

/// The deepest expression or unit tree the parser builds. Later stages walk the tree
/// recursively, so a limit here keeps every stage's stack small.
const MAX_DEPTH: usize = 500;

/// How deeply the parser itself may recurse: through parentheses, calls, indexing, `if`, and the
/// prefix operators and `^` that the Pratt parser recurses on.
const MAX_NESTING: usize = 200;

/// The largest exponent a written unit may have (`m^100`): units beyond it are typing errors, and
/// the bound keeps every product of written units far from the limits of the exponent's integer.
const MAX_UNIT_EXPONENT: i32 = 100;

/// The precedence table of docs/language.md, lowest first. Comparisons are declared
/// left-associative here, and a comparison whose left operand is itself an unparenthesized
/// comparison is reported as an error, which makes them non-associative.
static PRATT: LazyLock<PrattParser<Rule>> = LazyLock::new(|| {
    PrattParser::new()
        .op(Op::infix(Rule::op_or, Assoc::Left))
        .op(Op::infix(Rule::op_and, Assoc::Left))
        .op(Op::prefix(Rule::op_not))
        .op(Op::infix(Rule::op_eq, Assoc::Left)
            | Op::infix(Rule::op_ne, Assoc::Left)
            | Op::infix(Rule::op_lt, Assoc::Left)
            | Op::infix(Rule::op_le, Assoc::Left)
            | Op::infix(Rule::op_gt, Assoc::Left)
            | Op::infix(Rule::op_ge, Assoc::Left))
        .op(Op::infix(Rule::op_add, Assoc::Left) | Op::infix(Rule::op_sub, Assoc::Left))
        .op(Op::infix(Rule::op_mul, Assoc::Left) | Op::infix(Rule::op_div, Assoc::Left))
        .op(Op::prefix(Rule::op_neg))
        .op(Op::infix(Rule::op_pow, Assoc::Right))
        .op(Op::postfix(Rule::call_args) | Op::postfix(Rule::index_arg))
});

type Res<T> = Result<T, Diagnostic>;

/// Parses a whole model file.
pub fn parse(file: FileId, text: &str) -> Result<File, Diagnostic> {
    let top = first_pair(file, text, Rule::file)?;
    TreeBuilder::new(file, text).file(top)
}

/// Parses a lone expression, such as `a + b*c`; for tests and tools.
pub fn parse_expr(file: FileId, text: &str) -> Result<Expr, Diagnostic> {
    let top = first_pair(file, text, Rule::expr_only)?;
    let builder = TreeBuilder::new(file, text);
    let mut kids = builder.kids(top);
    let expr = kids.expect(Rule::expr)?;
    builder.expr(expr)
}

/// Parses a lone unit, such as `kg*m^2/s`; for tests and tools.
pub fn parse_unit(file: FileId, text: &str) -> Result<UnitExpr, Diagnostic> {
    let top = first_pair(file, text, Rule::unit_only)?;
    let builder = TreeBuilder::new(file, text);
    let mut kids = builder.kids(top);
    let unit = kids.expect(Rule::unit)?;
    builder.unit(unit)
}

fn first_pair(file: FileId, text: &str, rule: Rule) -> Res<Pair<'_, Rule>> {
    let mut pairs = parse_rule(file, text, rule)?;
    pairs.next().ok_or_else(|| {
        Diagnostic::error(file, Span::default(), "internal error: the parser produced nothing")
    })
}

/// The span of a pair without trailing whitespace and comments.
///
/// Pest lets a pair swallow the whitespace (and comments) before an optional part that turns out
/// to be absent, as in `param ... = 1` followed by a newline and no doc string. Every token is an
/// atomic rule, which holds no trailing whitespace, and every rule ends with a token or another
/// rule; so the true end of a pair is the end of its last token, found by descending through last
/// children.
fn span_of(pair: &Pair<'_, Rule>) -> Span {
    let start = pair.as_span().start();
    let mut last = pair.clone();
    while let Some(child) = last.clone().into_inner().last() {
        last = child;
    }
    let end = last.as_span().end().max(start);
    Span::new(start, end)
}

/// Punctuation, keywords and the end of input: pairs that carry no information of their own once
/// the rule around them is known.
fn is_noise(rule: Rule) -> bool {
    matches!(
        rule,
        Rule::EOI
            | Rule::lbrace
            | Rule::rbrace
            | Rule::lparen
            | Rule::rparen
            | Rule::lbracket
            | Rule::rbracket
            | Rule::comma
            | Rule::colon
            | Rule::assign
            | Rule::arrow
            | Rule::dotdot
            | Rule::unit_pow
            | Rule::kw_model
            | Rule::kw_param
            | Rule::kw_input
            | Rule::kw_state
            | Rule::kw_output
            | Rule::kw_let
            | Rule::kw_der
            | Rule::kw_init
            | Rule::kw_for
            | Rule::kw_in
            | Rule::kw_cyclic
            | Rule::kw_table
            | Rule::kw_lagrangian
            | Rule::kw_coord
            | Rule::kw_kinetic
            | Rule::kw_potential
            | Rule::kw_dissipation
            | Rule::kw_virtual_work
            | Rule::kw_force
            | Rule::kw_component
            | Rule::kw_extends
            | Rule::kw_redeclare
            | Rule::kw_base
            | Rule::kw_set
            | Rule::kw_connect
            | Rule::kw_rigid
            | Rule::kw_if
            | Rule::kw_else
            | Rule::kw_pu
            | Rule::kw_sum
            | Rule::kw_discrete
            | Rule::kw_when
    )
}

/// The children of a pair without the noise, as an iterator.
type Meaningful<'i> = std::iter::Peekable<std::iter::Filter<Pairs<'i, Rule>, fn(&Pair<'i, Rule>) -> bool>>;

/// The meaningful children of a pair, read in order, each checked against the rule expected.
struct Kids<'i> {
    file: FileId,
    span: Span,
    pairs: Meaningful<'i>,
}

impl<'i> Kids<'i> {
    /// The next child, which must be a `rule`.
    fn expect(&mut self, rule: Rule) -> Res<Pair<'i, Rule>> {
        match self.pairs.next() {
            Some(pair) if pair.as_rule() == rule => Ok(pair),
            Some(pair) => Err(internal(
                self.file,
                span_of(&pair),
                &format!("expected {rule:?}, got {:?}", pair.as_rule()),
            )),
            None => Err(internal(self.file, self.span, &format!("missing {rule:?}"))),
        }
    }

    /// The next child if it is a `rule`.
    fn opt(&mut self, rule: Rule) -> Option<Pair<'i, Rule>> {
        self.pairs.next_if(|p| p.as_rule() == rule)
    }

    /// The next child, whatever it is.
    fn any(&mut self) -> Res<Pair<'i, Rule>> {
        self.pairs.next().ok_or_else(|| internal(self.file, self.span, "missing child"))
    }
}

impl<'i> Iterator for Kids<'i> {
    type Item = Pair<'i, Rule>;
    fn next(&mut self) -> Option<Self::Item> {
        self.pairs.next()
    }
}

/// A diagnostic for a pair tree that does not have the shape the grammar promises: a bug here.
fn internal(file: FileId, span: Span, what: &str) -> Diagnostic {
    Diagnostic::error(file, span, "internal error: unexpected parse tree")
        .with_note(format!("this is a bug in the model-dsl parser ({what})"))
}

/// An expression being built by the Pratt parser, with what the operators around it need to know.
struct ParsedExpr {
    expr: Expr,
    /// The span including any parentheses around the expression.
    outer: Span,
    /// Whether this is a comparison not in parentheses, which another comparison may not take as
    /// its left operand.
    comparison: bool,
    /// The depth of the tree.
    depth: usize,
}

impl ParsedExpr {
    fn leaf(kind: ExprKind, span: Span) -> Self {
        ParsedExpr { expr: Expr::new(kind, span), outer: span, comparison: false, depth: 1 }
    }
}

struct TreeBuilder<'t> {
    file: FileId,
    text: &'t str,
    /// How many more levels of recursion the parser may still enter.
    budget: Cell<usize>,
}

impl<'t> TreeBuilder<'t> {
    fn new(file: FileId, text: &'t str) -> Self {
        TreeBuilder { file, text, budget: Cell::new(MAX_NESTING) }
    }

    fn kids<'i>(&self, pair: Pair<'i, Rule>) -> Kids<'i> {
        let span = span_of(&pair);
        let keep: fn(&Pair<'i, Rule>) -> bool = |p| !is_noise(p.as_rule());
        Kids { file: self.file, span, pairs: pair.into_inner().filter(keep).peekable() }
    }

    fn error(&self, span: Span, message: impl Into<String>) -> Diagnostic {
        Diagnostic::error(self.file, span, message)
    }

    fn too_deep(&self, span: Span, limit: usize, what: &str) -> Diagnostic {
        self.error(span, "expression is nested too deeply")
            .with_label("this expression")
            .with_note(format!("{what} may be nested at most {limit} levels deep; split it with `let`"))
    }

    /// Runs `f` one recursion level deeper, or fails if the budget is spent.
    fn nested<T>(&self, span: Span, cost: usize, f: impl FnOnce() -> Res<T>) -> Res<T> {
        let left = self.budget.get();
        if left < cost {
            return Err(self.too_deep(span, MAX_NESTING, "parentheses, calls, `if`, `-`, `not` and `^`"));
        }
        self.budget.set(left - cost);
        let out = f();
        self.budget.set(left);
        out
    }

    fn src(&self, span: Span) -> &'t str {
        self.text.get(span.start..span.end).unwrap_or("")
    }

    // ----- File, model and items -----

    fn file(&self, pair: Pair<'_, Rule>) -> Res<File> {
        let mut kids = self.kids(pair);
        let model = self.model(kids.expect(Rule::model)?)?;
        Ok(File { model })
    }

    fn model(&self, pair: Pair<'_, Rule>) -> Res<Model> {
        let span = span_of(&pair);
        let mut kids = self.kids(pair);
        let name = self.ident(kids.expect(Rule::ident)?);
        let doc = self.opt_doc(&mut kids)?;
        let extends = match kids.opt(Rule::extends_clause) {
            Some(clause) => Some(self.extends_clause(clause)?),
            None => None,
        };
        let mut items = Vec::new();
        for pair in kids {
            // A component's modifiers are the `set` items they stand for, right after it.
            if pair.as_rule() == Rule::component_item {
                let (component, sets) = self.component_item(pair)?;
                items.push(component);
                items.extend(sets);
            } else {
                items.push(self.item(pair)?);
            }
        }
        Ok(Model { name, doc, extends, items, span })
    }

    fn param_range(&self, pair: Pair<'_, Rule>) -> Res<Range> {
        let span = span_of(&pair);
        let mut k = self.kids(pair);
        let lo_closed = k.expect(Rule::range_open)?.as_str().trim() == "[";
        let lo = self.range_bound(k.expect(Rule::expr)?, "-inf")?;
        let hi = self.range_bound(k.expect(Rule::expr)?, "inf")?;
        let hi_closed = k.expect(Rule::range_close)?.as_str().trim() == "]";
        Ok(Range { lo, lo_closed, hi, hi_closed, span })
    }

    /// A bound of a range: an expression, or `None` for the written infinity (`-inf` below, `inf`
    /// above).
    fn range_bound(&self, pair: Pair<'_, Rule>, infinity: &str) -> Res<Option<Expr>> {
        if pair.as_str().split_whitespace().collect::<String>() == infinity {
            return Ok(None);
        }
        Ok(Some(self.expr(pair)?))
    }

    fn extends_clause(&self, pair: Pair<'_, Rule>) -> Res<Extends> {
        let span = span_of(&pair);
        let mut kids = self.kids(pair);
        let base = self.ident(kids.expect(Rule::ident)?);
        let (modifiers, redeclares) = match kids.opt(Rule::modifiers) {
            Some(m) => self.modifiers(m)?,
            None => (Vec::new(), Vec::new()),
        };
        Ok(Extends { base, modifiers, redeclares, span })
    }

    /// The new defaults and the replaced components of a modifier list, each in source order.
    fn modifiers(&self, pair: Pair<'_, Rule>) -> Res<(Vec<Modifier>, Vec<Redeclare>)> {
        let mut modifiers = Vec::new();
        let mut redeclares = Vec::new();
        for m in self.kids(pair) {
            let span = span_of(&m);
            let rule = m.as_rule();
            let mut k = self.kids(m);
            if rule == Rule::redeclare {
                let target = self.path(k.expect(Rule::path)?);
                let model = self.ident(k.expect(Rule::ident)?);
                redeclares.push(Redeclare { target, model, span });
            } else {
                let target = self.path(k.expect(Rule::path)?);
                let value = self.expr(k.expect(Rule::expr)?)?;
                modifiers.push(Modifier { target, value, span });
            }
        }
        Ok((modifiers, redeclares))
    }

    /// `component NAME = MODEL(mods)`: the component, and each modifier as the `set NAME.PATH =
    /// VALUE` it means, so that the checks and the flattening treat both spellings alike.
    fn component_item(&self, pair: Pair<'_, Rule>) -> Res<(Item, Vec<Item>)> {
        let span = span_of(&pair);
        let mut k = self.kids(pair);
        let name = self.ident(k.expect(Rule::ident)?);
        let model = self.ident(k.expect(Rule::ident)?);
        let (modifiers, redeclares) = match k.opt(Rule::modifiers) {
            Some(m) => self.modifiers(m)?,
            None => (Vec::new(), Vec::new()),
        };
        let prefixed = |target: Path| {
            let parts = std::iter::once(name.clone()).chain(target.parts).collect();
            Path { parts, span: target.span }
        };
        // The replacements first: the new defaults after them are looked up in the new models.
        let replaced = redeclares
            .into_iter()
            .map(|r| Item::Redeclare(Redeclare { target: prefixed(r.target), model: r.model, span: r.span }));
        let sets = modifiers.into_iter().map(|m| Item::Set {
            target: prefixed(m.target),
            value: m.value,
            span: m.span,
        });
        let sets = replaced.chain(sets).collect();
        Ok((Item::Component { name, model, span }, sets))
    }

    fn item(&self, pair: Pair<'_, Rule>) -> Res<Item> {
        let span = span_of(&pair);
        let rule = pair.as_rule();
        let has_cyclic =
            rule == Rule::for_item && pair.clone().into_inner().any(|p| p.as_rule() == Rule::kw_cyclic);
        let mut k = self.kids(pair);
        Ok(match rule {
            Rule::param_item => {
                let name = self.ident(k.expect(Rule::ident)?);
                let size = k.opt(Rule::size).map(|p| self.size(p)).transpose()?;
                let unit = Some(self.unit(k.expect(Rule::unit)?)?);
                let default = self.expr(k.expect(Rule::expr)?)?;
                let range = k.opt(Rule::param_range).map(|r| self.param_range(r)).transpose()?;
                let doc = self.opt_doc(&mut k)?;
                Item::Param { decl: Decl { name, size, unit, doc, span }, default, range }
            }
            Rule::input_item => {
                let name = self.ident(k.expect(Rule::ident)?);
                let unit = Some(self.unit(k.expect(Rule::unit)?)?);
                let default = self.expr(k.expect(Rule::expr)?)?;
                let doc = self.opt_doc(&mut k)?;
                Item::Input { decl: Decl { name, size: None, unit, doc, span }, default }
            }
            Rule::state_item => {
                let name = self.ident(k.expect(Rule::ident)?);
                let size = k.opt(Rule::size).map(|p| self.size(p)).transpose()?;
                let unit = Some(self.unit(k.expect(Rule::unit)?)?);
                let init = k.opt(Rule::expr).map(|p| self.expr(p)).transpose()?;
                let doc = self.opt_doc(&mut k)?;
                Item::State { decl: Decl { name, size, unit, doc, span }, init }
            }
            Rule::output_item => {
                let name = self.ident(k.expect(Rule::ident)?);
                let index = k.opt(Rule::index_arg).map(|p| self.index(p)).transpose()?;
                let unit = Some(self.unit(k.expect(Rule::unit)?)?);
                let value = self.expr(k.expect(Rule::expr)?)?;
                let doc = self.opt_doc(&mut k)?;
                let base = match k.opt(Rule::output_base) {
                    Some(b) => Some(self.expr(self.kids(b).expect(Rule::expr)?)?),
                    None => None,
                };
                Item::Output { decl: Decl { name, size: None, unit, doc, span }, index, value, base }
            }
            Rule::let_item => {
                let target = self.let_target(k.expect(Rule::let_target)?)?;
                let unit = k.opt(Rule::unit).map(|p| self.unit(p)).transpose()?;
                let value = self.expr(k.expect(Rule::expr)?)?;
                Item::Let { target, unit, value, span }
            }
            Rule::der_item => {
                let target = self.target(k.expect(Rule::target)?)?;
                let value = self.expr(k.expect(Rule::expr)?)?;
                Item::Der { target, value, span }
            }
            Rule::init_item => {
                let target = self.target(k.expect(Rule::target)?)?;
                let value = self.expr(k.expect(Rule::expr)?)?;
                Item::Init { target, value, span }
            }
            Rule::for_item => {
                let var = self.ident(k.expect(Rule::ident)?);
                let lo = self.expr(k.expect(Rule::expr)?)?;
                let hi = self.expr(k.expect(Rule::expr)?)?;
                let items = k.map(|p| self.item(p)).collect::<Res<Vec<_>>>()?;
                Item::For(ForBlock { var, lo, hi, cyclic: has_cyclic, items, span })
            }
            Rule::table_item => Item::Table(self.table(k, span)?),
            Rule::lagrangian_item => Item::Lagrangian(self.lagrangian(k, span)?),
            Rule::set_item => {
                let target = self.path(k.expect(Rule::path)?);
                let value = self.expr(k.expect(Rule::expr)?)?;
                Item::Set { target, value, span }
            }
            Rule::connect_item => {
                let from = self.expr(k.expect(Rule::expr)?)?;
                let to = self.path(k.expect(Rule::path)?);
                Item::Connect { from, to, span }
            }
            Rule::rigid_item => {
                let coords = k.map(|p| self.path(p)).collect();
                Item::Rigid { coords, span }
            }
            Rule::discrete_item => {
                let name = self.ident(k.expect(Rule::ident)?);
                let unit = Some(self.unit(k.expect(Rule::unit)?)?);
                let init = self.expr(k.expect(Rule::expr)?)?;
                let doc = self.opt_doc(&mut k)?;
                Item::Discrete { decl: Decl { name, size: None, unit, doc, span }, init }
            }
            Rule::when_item => {
                let cond = self.expr(k.expect(Rule::expr)?)?;
                let trigger = self.trigger(cond)?;
                let mut assigns = Vec::new();
                for member in k {
                    let member_span = span_of(&member);
                    let mut mk = self.kids(member);
                    let target = self.path(mk.expect(Rule::path)?);
                    let value = self.expr(mk.expect(Rule::expr)?)?;
                    assigns.push(Assign { target, value, span: member_span });
                }
                Item::When(When { trigger, assigns, span })
            }
            other => return Err(internal(self.file, span, &format!("{other:?} is not an item"))),
        })
    }

    /// The trigger of a `when`: `held(COND, DURATION)` written as the whole condition is a timer;
    /// anything else is a condition, whose form the checks examine.
    fn trigger(&self, cond: Expr) -> Res<Trigger> {
        let span = cond.span;
        match cond.kind {
            ExprKind::Call(f, args) if f.name == "held" => {
                let n = args.len();
                let mut args = args.into_iter();
                match (args.next(), args.next(), n) {
                    (Some(cond), Some(duration), 2) => Ok(Trigger::Held { cond, duration, span }),
                    _ => Err(self
                        .error(
                            span,
                            format!(
                                "`held` takes 2 arguments but {n} {} given",
                                if n == 1 { "was" } else { "were" }
                            ),
                        )
                        .with_label("expected `held(CONDITION, DURATION)`")
                        .with_note("`when held(x > 3, 0.5) { ... }` fires when `x > 3` has held for 0.5 s")),
                }
            }
            kind => Ok(Trigger::Cond(Expr { kind, span })),
        }
    }

    fn table(&self, mut k: Kids<'_>, span: Span) -> Res<Table> {
        let name = self.ident(k.expect(Rule::ident)?);
        let arg = self.ident(k.expect(Rule::ident)?);
        let arg_unit = Some(self.unit(k.expect(Rule::unit)?)?);
        let unit = Some(self.unit(k.expect(Rule::unit)?)?);
        let interp_pair = k.expect(Rule::interp)?;
        let interp = match interp_pair.clone().into_inner().next().map(|p| p.as_rule()) {
            Some(Rule::kw_linear) => Interp::Linear,
            Some(Rule::kw_pchip) => Interp::Pchip,
            _ => return Err(internal(self.file, span_of(&interp_pair), "unknown interpolation")),
        };
        let mut points = Vec::new();
        while let Some(point) = k.opt(Rule::table_point) {
            let mut pk = self.kids(point);
            let x = self.expr(pk.expect(Rule::expr)?)?;
            let y = self.expr(pk.expect(Rule::expr)?)?;
            points.push((x, y));
        }
        let doc = self.opt_doc(&mut k)?;
        Ok(Table { name, arg, arg_unit, unit, interp, points, doc, span })
    }

    fn lagrangian(&self, k: Kids<'_>, span: Span) -> Res<Lagrangian> {
        let mut lag = Lagrangian {
            coords: Vec::new(),
            kinetic: Vec::new(),
            potential: Vec::new(),
            dissipation: Vec::new(),
            virtual_work: Vec::new(),
            forces: Vec::new(),
            span,
        };
        for member in k {
            let member_span = span_of(&member);
            let rule = member.as_rule();
            let mut mk = self.kids(member);
            match rule {
                Rule::coord_item => {
                    let coord = self.ident(mk.expect(Rule::ident)?);
                    let speed = self.ident(mk.expect(Rule::ident)?);
                    let unit = Some(self.unit(mk.expect(Rule::unit)?)?);
                    let doc = self.opt_doc(&mut mk)?;
                    lag.coords.push(Coord { coord, speed, unit, doc, span: member_span });
                }
                Rule::kinetic_item => lag.kinetic.push(self.expr(mk.expect(Rule::expr)?)?),
                Rule::potential_item => lag.potential.push(self.expr(mk.expect(Rule::expr)?)?),
                Rule::dissipation_item => lag.dissipation.push(self.expr(mk.expect(Rule::expr)?)?),
                Rule::virtual_work_item => lag.virtual_work.push(self.expr(mk.expect(Rule::expr)?)?),
                Rule::force_item => {
                    let coord = self.ident(mk.expect(Rule::ident)?);
                    let value = self.expr(mk.expect(Rule::expr)?)?;
                    lag.forces.push((coord, value));
                }
                other => {
                    return Err(internal(
                        self.file,
                        member_span,
                        &format!("{other:?} is not a lagrangian entry"),
                    ))
                }
            }
        }
        Ok(lag)
    }

    // ----- Names, sizes, targets and strings -----

    fn ident(&self, pair: Pair<'_, Rule>) -> Ident {
        Ident { name: pair.as_str().to_string(), span: span_of(&pair) }
    }

    fn path(&self, pair: Pair<'_, Rule>) -> Path {
        let span = span_of(&pair);
        let parts = pair.into_inner().filter(|p| p.as_rule() == Rule::ident).map(|p| self.ident(p));
        Path { parts: parts.collect(), span }
    }

    fn size(&self, pair: Pair<'_, Rule>) -> Res<Size> {
        let mut k = self.kids(pair);
        let inner = k.any()?;
        let span = span_of(&inner);
        match inner.as_rule() {
            Rule::ident => Ok(Size::Param(self.ident(inner))),
            Rule::int => match inner.as_str().parse::<i64>() {
                Ok(n) => Ok(Size::Literal(n, span)),
                Err(_) => Err(self
                    .error(span, format!("array size `{}` is too large", inner.as_str()))
                    .with_label("does not fit in 64 bits")),
            },
            other => Err(internal(self.file, span, &format!("{other:?} is not a size"))),
        }
    }

    fn let_target(&self, pair: Pair<'_, Rule>) -> Res<Target> {
        let span = span_of(&pair);
        let mut k = self.kids(pair);
        let name = self.ident(k.expect(Rule::ident)?);
        let index = k.opt(Rule::index_arg).map(|p| self.index(p)).transpose()?;
        let name = Path { span: name.span, parts: vec![name] };
        Ok(Target { name, index, span })
    }

    fn target(&self, pair: Pair<'_, Rule>) -> Res<Target> {
        let span = span_of(&pair);
        let mut k = self.kids(pair);
        let name = self.path(k.expect(Rule::path)?);
        let index = k.opt(Rule::index_arg).map(|p| self.index(p)).transpose()?;
        Ok(Target { name, index, span })
    }

    fn index(&self, pair: Pair<'_, Rule>) -> Res<Expr> {
        let mut k = self.kids(pair);
        self.expr(k.expect(Rule::expr)?)
    }

    fn opt_doc(&self, kids: &mut Kids<'_>) -> Res<Option<String>> {
        kids.opt(Rule::string).map(|p| self.string(p)).transpose()
    }

    /// The contents of a string literal with its escapes resolved.
    fn string(&self, pair: Pair<'_, Rule>) -> Res<String> {
        let span = span_of(&pair);
        let mut body = None;
        let mut closed = false;
        for part in pair.into_inner() {
            match part.as_rule() {
                Rule::string_body => body = Some((part.as_str(), part.as_span().start())),
                Rule::string_end => closed = true,
                _ => {}
            }
        }
        if !closed {
            return Err(unterminated_string(self.file, span));
        }
        let (body, start) = body.unwrap_or(("", span.start + 1));
        let mut out = String::with_capacity(body.len());
        let mut chars = body.char_indices();
        while let Some((i, c)) = chars.next() {
            if c != '\\' {
                out.push(c);
                continue;
            }
            match chars.next() {
                Some((_, e @ ('"' | '\\'))) => out.push(e),
                Some((j, e)) => {
                    let esc = Span::new(start + i, start + j + e.len_utf8());
                    return Err(self
                        .error(esc, format!("unknown escape `\\{e}` in a string"))
                        .with_label("not an escape")
                        .with_note("the only escapes in a string are `\\\"` and `\\\\`"));
                }
                None => out.push('\\'),
            }
        }
        Ok(out)
    }

    // ----- Units -----

    fn unit(&self, pair: Pair<'_, Rule>) -> Res<UnitExpr> {
        let span = span_of(&pair);
        self.nested(span, 1, || {
            let mut k = self.kids(pair);
            let mut acc = self.unit_factor(k.expect(Rule::unit_factor)?)?;
            let mut factors = 1;
            while let Some(op) = k.pairs.next() {
                // The tree is as deep as the unit has factors, and the checks walk it recursively.
                factors += 1;
                if factors > MAX_DEPTH {
                    return Err(self
                        .error(span, "unit has too many factors")
                        .with_label("this unit")
                        .with_note(format!(
                            "a unit may have at most {MAX_DEPTH} factors; use powers, `m^3`"
                        )));
                }
                let rhs_pair = k.expect(Rule::unit_factor)?;
                let whole = Span::new(span.start, span_of(&rhs_pair).end);
                let rhs = self.unit_factor(rhs_pair)?;
                acc = match op.as_rule() {
                    Rule::unit_mul => UnitExpr::Mul(Box::new(acc), Box::new(rhs), whole),
                    Rule::unit_div => UnitExpr::Div(Box::new(acc), Box::new(rhs), whole),
                    other => {
                        return Err(internal(
                            self.file,
                            span_of(&op),
                            &format!("{other:?} is not a unit operator"),
                        ))
                    }
                };
            }
            Ok(acc)
        })
    }

    fn unit_factor(&self, pair: Pair<'_, Rule>) -> Res<UnitExpr> {
        let span = span_of(&pair);
        let mut k = self.kids(pair);
        let atom = k.any()?;
        let atom_span = span_of(&atom);
        let base = match atom.as_rule() {
            Rule::unit_one => UnitExpr::One(atom_span),
            Rule::unit_name => {
                let mut ak = self.kids(atom);
                UnitExpr::Named(self.ident(ak.expect(Rule::ident)?))
            }
            Rule::per_unit => {
                let mut ak = self.kids(atom);
                UnitExpr::PerUnit(self.ident(ak.expect(Rule::ident)?), atom_span)
            }
            Rule::unit_paren => {
                let mut ak = self.kids(atom);
                self.unit(ak.expect(Rule::unit)?)?
            }
            other => return Err(internal(self.file, atom_span, &format!("{other:?} in a unit"))),
        };
        match k.opt(Rule::unit_exp) {
            None => Ok(base),
            Some(exp) => match exp.as_str().parse::<i32>() {
                Ok(n) if n.abs() <= MAX_UNIT_EXPONENT => Ok(UnitExpr::Pow(Box::new(base), n, span)),
                Ok(_) => Err(self
                    .error(span_of(&exp), format!("unit exponent `{}` is too large", exp.as_str()))
                    .with_label(format!("expected at most {MAX_UNIT_EXPONENT} in size"))),
                Err(_) => Err(self
                    .error(span_of(&exp), format!("unit exponent `{}` is too large", exp.as_str()))
                    .with_label("does not fit in 32 bits")),
            },
        }
    }

    // ----- Expressions -----

    fn expr(&self, pair: Pair<'_, Rule>) -> Res<Expr> {
        Ok(self.parsed(pair)?.expr)
    }

    /// Lowers an `expr` pair: its operands and operators, flattened, go through the Pratt parser.
    fn parsed(&self, pair: Pair<'_, Rule>) -> Res<ParsedExpr> {
        let span = span_of(&pair);
        let mut flat: Vec<Pair<'_, Rule>> = Vec::new();
        for part in pair.into_inner() {
            if part.as_rule() == Rule::operand {
                flat.extend(part.into_inner());
            } else {
                flat.push(part);
            }
        }
        if flat.is_empty() {
            return Err(internal(self.file, span, "empty expression"));
        }
        // The Pratt parser recurses once for each prefix operator and each `^`; count those
        // against the budget before it runs.
        let cost = 1 + flat
            .iter()
            .filter(|p| matches!(p.as_rule(), Rule::op_neg | Rule::op_not | Rule::op_pow))
            .count();
        self.nested(span, cost, || {
            PRATT
                .map_primary(|p| self.primary(p))
                .map_prefix(|op, rhs| self.prefix(op, rhs?))
                .map_infix(|lhs, op, rhs| self.infix(lhs?, op, rhs?))
                .map_postfix(|lhs, op| self.postfix(lhs?, op))
                .parse(flat.into_iter())
        })
    }

    fn node(&self, kind: ExprKind, span: Span, depth: usize) -> Res<ParsedExpr> {
        if depth > MAX_DEPTH {
            return Err(self.too_deep(span, MAX_DEPTH, "operators"));
        }
        Ok(ParsedExpr { expr: Expr::new(kind, span), outer: span, comparison: false, depth })
    }

    fn primary(&self, pair: Pair<'_, Rule>) -> Res<ParsedExpr> {
        let span = span_of(&pair);
        match pair.as_rule() {
            Rule::number => {
                let text = pair.as_str();
                match text.parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(ParsedExpr::leaf(ExprKind::Number(v), span)),
                    _ => Err(self
                        .error(span, format!("number `{text}` is too large"))
                        .with_label("overflows a 64-bit float")),
                }
            }
            Rule::path => Ok(ParsedExpr::leaf(ExprKind::Name(self.path(pair)), span)),
            Rule::paren_expr => {
                let mut k = self.kids(pair);
                let inner = self.parsed(k.expect(Rule::expr)?)?;
                Ok(ParsedExpr { outer: span, comparison: false, ..inner })
            }
            Rule::if_expr => self.if_expr(pair),
            Rule::sum_expr => self.sum_expr(pair),
            Rule::der_call => {
                let mut inner = pair.into_inner();
                let kw = inner.next().ok_or_else(|| internal(self.file, span, "empty der"))?;
                let callee = Ident { name: kw.as_str().to_string(), span: span_of(&kw) };
                let args_pair = inner
                    .find(|p| p.as_rule() == Rule::call_args)
                    .ok_or_else(|| internal(self.file, span, "der without arguments"))?;
                let (args, depth) = self.call_args(args_pair)?;
                self.node(ExprKind::Call(callee, args), span, depth + 1)
            }
            other => Err(internal(self.file, span, &format!("{other:?} is not an operand"))),
        }
    }

    fn if_expr(&self, pair: Pair<'_, Rule>) -> Res<ParsedExpr> {
        let span = span_of(&pair);
        self.nested(span, 1, || {
            let mut k = self.kids(pair);
            let cond = self.parsed(k.expect(Rule::expr)?)?;
            let then = self.parsed(k.expect(Rule::expr)?)?;
            let other = k.any()?;
            let other = match other.as_rule() {
                Rule::if_expr => self.if_expr(other)?,
                Rule::else_block => {
                    let mut ek = self.kids(other);
                    self.parsed(ek.expect(Rule::expr)?)?
                }
                rule => return Err(internal(self.file, span, &format!("{rule:?} after `else`"))),
            };
            let depth = 1 + cond.depth.max(then.depth).max(other.depth);
            let kind = ExprKind::If(Box::new(cond.expr), Box::new(then.expr), Box::new(other.expr));
            self.node(kind, span, depth)
        })
    }

    fn sum_expr(&self, pair: Pair<'_, Rule>) -> Res<ParsedExpr> {
        let span = span_of(&pair);
        let cyclic = pair.clone().into_inner().any(|p| p.as_rule() == Rule::kw_cyclic);
        self.nested(span, 1, || {
            let mut k = self.kids(pair);
            let var = self.ident(k.expect(Rule::ident)?);
            let lo = self.parsed(k.expect(Rule::expr)?)?;
            let hi = self.parsed(k.expect(Rule::expr)?)?;
            let body = self.parsed(k.expect(Rule::expr)?)?;
            let depth = 1 + lo.depth.max(hi.depth).max(body.depth);
            let range = ForBlock { var, lo: lo.expr, hi: hi.expr, cyclic, items: Vec::new(), span };
            let kind = ExprKind::Sum(Box::new(SumExpr { range, body: body.expr }));
            self.node(kind, span, depth)
        })
    }

    /// The arguments of a call, and the depth of the deepest.
    fn call_args(&self, pair: Pair<'_, Rule>) -> Res<(Vec<Expr>, usize)> {
        let mut depth = 0;
        let mut args = Vec::new();
        for arg in self.kids(pair) {
            let arg = self.parsed(arg)?;
            depth = depth.max(arg.depth);
            args.push(arg.expr);
        }
        Ok((args, depth))
    }

    fn prefix(&self, op: Pair<'_, Rule>, rhs: ParsedExpr) -> Res<ParsedExpr> {
        let span = Span::new(op.as_span().start(), rhs.outer.end);
        let unop = match op.as_rule() {
            Rule::op_neg => UnOp::Neg,
            Rule::op_not => UnOp::Not,
            other => return Err(internal(self.file, span, &format!("{other:?} is not prefix"))),
        };
        self.node(ExprKind::Unary(unop, Box::new(rhs.expr)), span, rhs.depth + 1)
    }

    fn infix(&self, lhs: ParsedExpr, op: Pair<'_, Rule>, rhs: ParsedExpr) -> Res<ParsedExpr> {
        let op_span = span_of(&op);
        let span = lhs.outer.to(rhs.outer);
        let binop = match op.as_rule() {
            Rule::op_or => BinOp::Or,
            Rule::op_and => BinOp::And,
            Rule::op_eq => BinOp::Eq,
            Rule::op_ne => BinOp::Ne,
            Rule::op_lt => BinOp::Lt,
            Rule::op_le => BinOp::Le,
            Rule::op_gt => BinOp::Gt,
            Rule::op_ge => BinOp::Ge,
            Rule::op_add => BinOp::Add,
            Rule::op_sub => BinOp::Sub,
            Rule::op_mul => BinOp::Mul,
            Rule::op_div => BinOp::Div,
            Rule::op_pow => BinOp::Pow,
            other => return Err(internal(self.file, op_span, &format!("{other:?} is not infix"))),
        };
        let is_comparison =
            matches!(binop, BinOp::Eq | BinOp::Ne | BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge);
        if is_comparison && lhs.comparison {
            return Err(self.chained_comparison(&lhs, binop, op_span, &rhs));
        }
        let depth = 1 + lhs.depth.max(rhs.depth);
        let kind = ExprKind::Binary(binop, Box::new(lhs.expr), Box::new(rhs.expr));
        let mut out = self.node(kind, span, depth)?;
        out.comparison = is_comparison;
        Ok(out)
    }

    fn chained_comparison(&self, lhs: &ParsedExpr, op: BinOp, op_span: Span, rhs: &ParsedExpr) -> Diagnostic {
        let mut diag =
            self.error(op_span, "comparison operators cannot be chained").with_label("a second comparison");
        if let ExprKind::Binary(_, _, middle) = &lhs.expr.kind {
            diag = diag.with_note(format!(
                "to test both, write `{} and {} {} {}`",
                self.src(lhs.outer),
                self.src(middle.span),
                op.symbol(),
                self.src(rhs.outer)
            ));
        }
        diag.with_note("or put the first comparison in parentheses if that is what you mean")
    }

    fn postfix(&self, lhs: ParsedExpr, op: Pair<'_, Rule>) -> Res<ParsedExpr> {
        let span = Span::new(lhs.outer.start, op.as_span().end());
        let parenthesized = lhs.outer != lhs.expr.span;
        let rule = op.as_rule();
        match rule {
            Rule::call_args => {
                let callee = match lhs.expr.kind {
                    ExprKind::Name(path) if !parenthesized && path.parts.len() == 1 => {
                        path.parts.into_iter().next()
                    }
                    ExprKind::Name(path) if !parenthesized => {
                        return Err(self
                            .error(path.span, "a component member cannot be called")
                            .with_label("not a function or table of this model")
                            .with_note("only built-in functions and this model's tables can be called"))
                    }
                    _ => None,
                };
                let Some(callee) = callee else {
                    return Err(self
                        .error(lhs.outer, "only a function or table name can be called")
                        .with_label("this is not a name"));
                };
                let (args, depth) = self.call_args(op)?;
                self.node(ExprKind::Call(callee, args), span, depth.max(1) + 1)
            }
            Rule::index_arg => {
                let ExprKind::Name(path) = lhs.expr.kind else {
                    let what = match lhs.expr.kind {
                        ExprKind::Index(..) => "an array has exactly one index",
                        _ => "only a named array can be indexed",
                    };
                    return Err(self.error(lhs.outer, what).with_label("cannot be indexed"));
                };
                if parenthesized {
                    return Err(self
                        .error(lhs.outer, "only a named array can be indexed")
                        .with_label("remove the parentheses"));
                }
                let index = {
                    let mut k = self.kids(op);
                    self.parsed(k.expect(Rule::expr)?)?
                };
                let depth = index.depth + 1;
                self.node(ExprKind::Index(path, Box::new(index.expr)), span, depth)
            }
            other => Err(internal(self.file, span, &format!("{other:?} is not postfix"))),
        }
    }
}
