//! The pest parser of the model language and the translation of its errors.
//!
//! This module owns the generated [`ModelParser`] and its [`Rule`] enum (tokens in `lexical.pest`,
//! structure in `syntax.pest`), the human description of every rule ([`describe`]), and the
//! conversion of a pest error into a [`Diagnostic`] that names what was expected and what was found
//! in words, never as `Rule::` names. Turning successful parses into the syntax tree is the job of
//! [`crate::parse`].

use pest::error::{ErrorVariant, InputLocation};
use pest::iterators::Pairs;
use pest::Parser;

use crate::ast::Span;
use crate::diagnostic::Diagnostic;
use crate::files::FileId;

/// The parser generated from `lexical.pest` and `syntax.pest`.
#[derive(pest_derive::Parser)]
#[grammar = "lexical.pest"]
#[grammar = "syntax.pest"]
pub struct ModelParser;

/// Parses `text` with `rule` as the start rule, converting a failure into a diagnostic in `file`.
pub fn parse_rule(file: FileId, text: &str, rule: Rule) -> Result<Pairs<'_, Rule>, Diagnostic> {
    ModelParser::parse(rule, text).map_err(|err| syntax_error(file, text, err))
}

/// The keywords that begin a top-level item, in the order the draft lists them.
const ITEM_KEYWORDS: [Rule; 16] = [
    Rule::kw_param,
    Rule::kw_input,
    Rule::kw_state,
    Rule::kw_output,
    Rule::kw_let,
    Rule::kw_der,
    Rule::kw_init,
    Rule::kw_for,
    Rule::kw_table,
    Rule::kw_lagrangian,
    Rule::kw_component,
    Rule::kw_set,
    Rule::kw_connect,
    Rule::kw_rigid,
    Rule::kw_discrete,
    Rule::kw_when,
];

/// The infix operators of expressions; when all of them are expected, an expression could go on.
const INFIX_OPERATORS: [Rule; 13] = [
    Rule::op_or,
    Rule::op_and,
    Rule::op_eq,
    Rule::op_ne,
    Rule::op_le,
    Rule::op_lt,
    Rule::op_ge,
    Rule::op_gt,
    Rule::op_add,
    Rule::op_sub,
    Rule::op_mul,
    Rule::op_div,
    Rule::op_pow,
];

/// A human description of what a rule matches, as used in "expected ..." messages.
pub fn describe(rule: Rule) -> &'static str {
    match rule {
        Rule::EOI => "end of file",
        Rule::WHITESPACE => "whitespace",
        Rule::COMMENT | Rule::lex_comment => "a comment",
        Rule::kw_model => "`model`",
        Rule::kw_param => "`param`",
        Rule::kw_input => "`input`",
        Rule::kw_state => "`state`",
        Rule::kw_output => "`output`",
        Rule::kw_let => "`let`",
        Rule::kw_der => "`der`",
        Rule::kw_init => "`init`",
        Rule::kw_for => "`for`",
        Rule::kw_in => "`in`",
        Rule::kw_cyclic => "`cyclic`",
        Rule::kw_table => "`table`",
        Rule::kw_lagrangian => "`lagrangian`",
        Rule::kw_coord => "`coord`",
        Rule::kw_kinetic => "`kinetic`",
        Rule::kw_potential => "`potential`",
        Rule::kw_dissipation => "`dissipation`",
        Rule::kw_virtual_work => "`virtual_work`",
        Rule::kw_force => "`force`",
        Rule::kw_component => "`component`",
        Rule::kw_extends => "`extends`",
        Rule::kw_redeclare => "`redeclare`",
        Rule::kw_base => "`base`",
        Rule::output_base => "a per-unit base `base EXPR`",
        Rule::kw_set => "`set`",
        Rule::kw_connect => "`connect`",
        Rule::kw_rigid => "`rigid`",
        Rule::kw_if => "`if`",
        Rule::kw_else => "`else`",
        Rule::kw_and | Rule::op_and => "`and`",
        Rule::kw_or | Rule::op_or => "`or`",
        Rule::kw_not | Rule::op_not => "`not`",
        Rule::kw_linear => "`linear`",
        Rule::kw_pchip => "`pchip`",
        Rule::kw_pu => "`pu`",
        Rule::kw_sum => "`sum`",
        Rule::kw_discrete => "`discrete`",
        Rule::kw_when => "`when`",
        Rule::keyword => "a keyword",
        Rule::ident | Rule::path | Rule::let_target | Rule::target => "a name",
        Rule::number => "a number",
        Rule::int => "an integer",
        Rule::string | Rule::string_body => "a doc string",
        Rule::string_end => "`\"`",
        Rule::lbrace => "`{`",
        Rule::rbrace => "`}`",
        Rule::lparen => "`(`",
        Rule::rparen => "`)`",
        Rule::lbracket => "`[`",
        Rule::rbracket => "`]`",
        Rule::comma => "`,`",
        Rule::colon => "`:`",
        Rule::assign => "`=`",
        Rule::arrow => "`->`",
        Rule::dotdot => "`..`",
        Rule::dot => "`.`",
        Rule::op_eq => "`==`",
        Rule::op_ne => "`!=`",
        Rule::op_le => "`<=`",
        Rule::op_lt => "`<`",
        Rule::op_ge => "`>=`",
        Rule::op_gt => "`>`",
        Rule::op_add => "`+`",
        Rule::op_sub | Rule::op_neg => "`-`",
        Rule::op_mul | Rule::unit_mul => "`*`",
        Rule::op_div | Rule::unit_div => "`/`",
        Rule::op_pow | Rule::unit_pow => "`^`",
        Rule::unit_exp => "an integer exponent",
        Rule::unit_one => "`1`",
        Rule::lex_scan | Rule::lex_open | Rule::lex_close | Rule::lex_other | Rule::lex_token => "a token",
        Rule::file => "a model file",
        Rule::model => "a model block",
        Rule::param_item => "a `param` item",
        Rule::input_item => "an `input` item",
        Rule::state_item => "a `state` item",
        Rule::output_item => "an `output` item",
        Rule::let_item => "a `let` item",
        Rule::der_item => "a `der` item",
        Rule::init_item => "an `init` item",
        Rule::for_item => "a `for` block",
        Rule::table_item => "a `table` item",
        Rule::interp => "`linear` or `pchip`",
        Rule::table_point => "a table point `(x, y)`",
        Rule::lagrangian_item => "a `lagrangian` block",
        Rule::coord_item => "a `coord` entry",
        Rule::kinetic_item => "a `kinetic` entry",
        Rule::potential_item => "a `potential` entry",
        Rule::dissipation_item => "a `dissipation` entry",
        Rule::virtual_work_item => "a `virtual_work` entry",
        Rule::force_item => "a `force` entry",
        Rule::component_item => "a `component` item",
        Rule::extends_clause => "`extends BASE`",
        Rule::modifiers => "modifiers `(NAME = VALUE, ...)`",
        Rule::modifier => "a modifier `NAME = VALUE`",
        Rule::redeclare => "`redeclare COMPONENT = MODEL`",
        Rule::any_modifier => "a modifier `NAME = VALUE` or `redeclare COMPONENT = MODEL`",
        Rule::param_range => "a range `in (LO, HI)`",
        Rule::range_open => "`(` or `[`",
        Rule::range_close => "`)` or `]`",
        Rule::set_item => "a `set` item",
        Rule::connect_item => "a `connect` item",
        Rule::rigid_item => "a `rigid` item",
        Rule::discrete_item => "a `discrete` item",
        Rule::when_item => "a `when` block",
        Rule::when_assign => "an assignment `NAME = EXPR`",
        Rule::when_member => "an assignment `NAME = EXPR`",
        Rule::size => "an array size",
        Rule::unit | Rule::unit_factor | Rule::unit_name | Rule::unit_only => "a unit",
        Rule::per_unit => "a per-unit unit `pu(BASE)`",
        Rule::unit_paren => "a unit in parentheses",
        Rule::expr | Rule::operand | Rule::expr_only => "an expression",
        Rule::if_expr => "an `if` expression",
        Rule::sum_expr => "a `sum`",
        Rule::else_block => "an `else` block",
        Rule::paren_expr => "an expression in parentheses",
        Rule::der_call => "`der(...)`",
        Rule::call_args => "arguments in parentheses",
        Rule::index_arg => "an index in brackets",
        // Silent rules never appear in errors, but the enum has them.
        Rule::ident_char => "a letter, digit or `_`",
        Rule::item => "an item",
        Rule::for_member => "`let`, `der`, `init` or `output`",
        Rule::lagrangian_member => "a `lagrangian` entry",
        Rule::unit_atom => "a unit",
        Rule::prefix_op => "`-` or `not`",
        Rule::infix_op => "an operator",
        Rule::postfix_op => "`(` or `[`",
        Rule::primary => "an expression",
    }
}

/// Where a description goes in an "expected one of" list: operators first, then punctuation that
/// continues the current construct, then values and names, then keywords, then closing brackets.
fn rank(rule: Rule) -> u8 {
    match rule {
        r if INFIX_OPERATORS.contains(&r) => 0,
        Rule::unit_mul | Rule::unit_div | Rule::unit_pow => 0,
        Rule::assign
        | Rule::colon
        | Rule::comma
        | Rule::arrow
        | Rule::dotdot
        | Rule::dot
        | Rule::lbrace
        | Rule::lparen
        | Rule::lbracket => 1,
        Rule::rbrace | Rule::rparen | Rule::rbracket | Rule::string_end => 4,
        Rule::EOI => 5,
        r if describe(r).starts_with('`') => 3,
        _ => 2,
    }
}

/// Joins descriptions as "a", "a or b", "a, b or c".
fn join_or(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} or {}", init.join(", "), last),
    }
}

/// What the lexical scan of a whole file found: facts that explain a syntax error better than the
/// position pest stopped at.
#[derive(Default)]
struct Scan {
    /// The first string without a closing quote, as a byte span to the end of its line.
    unterminated: Option<Span>,
    /// Opening brackets never closed, outermost first, as (byte offset, bracket).
    unclosed: Vec<(usize, char)>,
    /// The byte offset just after the last character that is not whitespace or comment.
    last_token_end: usize,
}

fn scan(text: &str) -> Scan {
    let mut out = Scan::default();
    let Ok(mut pairs) = ModelParser::parse(Rule::lex_scan, text) else {
        // The scan accepts any text; if it fails anyway, the error is reported without its help.
        return out;
    };
    let Some(top) = pairs.next() else {
        return out;
    };
    for pair in top.into_inner() {
        let span = pair.as_span();
        match pair.as_rule() {
            Rule::string => {
                let closed = pair.clone().into_inner().any(|p| p.as_rule() == Rule::string_end);
                if !closed && out.unterminated.is_none() {
                    out.unterminated = Some(Span::new(span.start(), span.end()));
                }
                out.last_token_end = span.end();
            }
            Rule::lex_open => {
                out.unclosed.push((span.start(), pair.as_str().chars().next().unwrap_or('(')));
                out.last_token_end = span.end();
            }
            Rule::lex_close => {
                out.unclosed.pop();
                out.last_token_end = span.end();
            }
            Rule::lex_other => out.last_token_end = span.end(),
            _ => {}
        }
    }
    out
}

/// The token found at a byte offset: its span and a description such as "`5`" or "keyword `in`".
struct Found {
    span: Span,
    /// Quoted token text, or "end of file".
    text: String,
    /// The kind of token, for labels: "name", "number", "keyword", "string" or the quoted token.
    kind: String,
    is_keyword: bool,
    is_ident: bool,
    is_number: bool,
    at_eof: bool,
}

fn found_at(text: &str, pos: usize, last_token_end: usize) -> Found {
    let rest = text.get(pos..).unwrap_or("");
    let token = ModelParser::parse(Rule::lex_token, rest).ok().and_then(|mut p| p.next());
    let (len, inner_rule) = match &token {
        Some(pair) => {
            let inner = pair.clone().into_inner().next().map(|p| p.as_rule());
            (pair.as_str().len(), inner)
        }
        None => (0, None),
    };
    if len == 0 {
        let at = last_token_end.min(text.len());
        return Found {
            span: Span::new(at, at),
            text: "end of file".to_string(),
            kind: "end of file".to_string(),
            is_keyword: false,
            is_ident: false,
            is_number: false,
            at_eof: true,
        };
    }
    let token_text = &rest[..len];
    let shown = if token_text.chars().count() > 40 {
        let cut: String = token_text.chars().take(37).collect();
        format!("{cut}...")
    } else {
        token_text.to_string()
    };
    let (kind, is_keyword, is_ident, is_number) = match inner_rule {
        Some(Rule::keyword) => ("keyword".to_string(), true, false, false),
        Some(Rule::ident) => ("name".to_string(), false, true, false),
        Some(Rule::number) => ("number".to_string(), false, false, true),
        Some(Rule::string) => ("string".to_string(), false, false, false),
        _ => (format!("`{shown}`"), false, false, false),
    };
    let text_desc = if is_keyword { format!("keyword `{shown}`") } else { format!("`{shown}`") };
    Found {
        span: Span::new(pos, pos + len),
        text: text_desc,
        kind,
        is_keyword,
        is_ident,
        is_number,
        at_eof: false,
    }
}

/// The 1-based line and column (in characters) of a byte offset, for notes that name a place.
fn line_col(text: &str, pos: usize) -> (usize, usize) {
    let mut pos = pos.min(text.len());
    while !text.is_char_boundary(pos) {
        pos -= 1;
    }
    let before = &text[..pos];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, text[line_start..pos].chars().count() + 1)
}

/// Converts a pest error into a diagnostic that says, in words, what was expected and what was
/// found, with the span of the token found (or the end of the last token, at the end of the file).
pub fn syntax_error(file: FileId, text: &str, err: pest::error::Error<Rule>) -> Diagnostic {
    let mut pos = match err.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    }
    .min(text.len());
    while !text.is_char_boundary(pos) {
        pos -= 1;
    }
    let scan = scan(text);

    // A string left open swallows the rest of its line, so the error pest reports is somewhere
    // after it and says nothing useful; the open string is the real cause.
    if let Some(span) = scan.unterminated {
        if span.start <= pos {
            return unterminated_string(file, span);
        }
    }

    let (positives, negatives) = match err.variant {
        ErrorVariant::ParsingError { positives, negatives } => (positives, negatives),
        ErrorVariant::CustomError { message } => {
            let found = found_at(text, pos, scan.last_token_end);
            return Diagnostic::error(file, found.span, format!("the parser gave up: {message}"))
                .with_label("while parsing this")
                .with_note("the model is nested too deeply; simplify the expression");
        }
    };
    let found = found_at(text, pos, scan.last_token_end);
    let mut notes = Vec::new();

    let mut rules: Vec<Rule> = positives;
    let mut descriptions: Vec<(u8, String)> = Vec::new();
    if INFIX_OPERATORS.iter().all(|op| rules.contains(op)) {
        // After a complete operand anything that continues the expression is possible: an infix
        // operator, a call, an index or a member access. Say so in one word.
        rules.retain(|r| {
            !INFIX_OPERATORS.contains(r) && !matches!(r, Rule::lparen | Rule::lbracket | Rule::dot)
        });
        descriptions.push((0, "an operator".to_string()));
    }
    let all_items = ITEM_KEYWORDS.iter().all(|kw| rules.contains(kw));
    if all_items {
        rules.retain(|r| !ITEM_KEYWORDS.contains(r));
        descriptions.push((3, "an item".to_string()));
    }
    for rule in &rules {
        descriptions.push((rank(*rule), describe(*rule).to_string()));
    }
    descriptions.sort_by_key(|(rank, _)| *rank);
    let mut list: Vec<String> = Vec::new();
    for (_, d) in descriptions {
        if !list.contains(&d) {
            list.push(d);
        }
    }

    let (message, label) = if list.is_empty() {
        let unexpected: Vec<String> = negatives.iter().map(|r| describe(*r).to_string()).collect();
        if unexpected.is_empty() {
            (format!("unexpected {}", found.text), "not expected here".to_string())
        } else {
            (format!("unexpected {}", join_or(&unexpected)), "not allowed here".to_string())
        }
    } else {
        let expected = if list.len() == 1 { list[0].clone() } else { format!("one of: {}", join_or(&list)) };
        let label = if found.at_eof {
            "the file ends here".to_string()
        } else if list.len() == 1 {
            format!("expected {}", list[0])
        } else {
            format!("unexpected {}", found.kind)
        };
        (format!("expected {expected}, found {}", found.text), label)
    };

    if found.is_keyword && rules.contains(&Rule::ident) {
        notes.push(format!(
            "{} is reserved and cannot be used as a name",
            found.text.trim_start_matches("keyword ")
        ));
    }
    // A name where an item could start, first on its line, is most likely a misspelt keyword.
    let line_start = text[..pos].rfind('\n').map_or(0, |i| i + 1);
    let first_on_line = text[line_start..pos].trim().is_empty();
    if all_items && found.is_ident && first_on_line {
        let keywords: Vec<&str> = ITEM_KEYWORDS.iter().map(|r| describe(*r)).collect();
        notes.push(format!("an item starts with one of: {}", keywords.join(", ")));
    }
    if found.is_number && rules.contains(&Rule::unit_factor) {
        notes.push("the only number that is a unit is `1`, the dimensionless unit".to_string());
    }
    if rules.contains(&Rule::unit_exp) {
        notes.push("a unit's exponent is an integer, such as `m^2` or `s^-1`".to_string());
    }
    if rules == [Rule::kw_else] {
        notes.push("an `if` expression needs an `else` branch, so that it always has a value".to_string());
    }
    if rules.contains(&Rule::assign) && (found.is_number || found.is_ident) {
        notes.push(format!("is a `=` missing before {}?", found.text));
    }
    if rules.contains(&Rule::EOI) && rules.len() == 1 {
        notes.push(
            "a file holds exactly one `model` block, and nothing may follow its closing `}`".to_string(),
        );
    }
    if found.at_eof {
        if let Some((open, bracket)) = scan.unclosed.last() {
            let (line, col) = line_col(text, *open);
            notes.push(format!("the `{bracket}` at line {line}, column {col} is never closed"));
        }
    }

    let mut diag = Diagnostic::error(file, found.span, message).with_label(label);
    for note in notes {
        diag = diag.with_note(note);
    }
    diag
}

/// The diagnostic for a string without its closing quote.
pub(crate) fn unterminated_string(file: FileId, span: Span) -> Diagnostic {
    Diagnostic::error(file, span, "unterminated string")
        .with_label("this string has no closing `\"`")
        .with_note("a string ends on the line it starts on; close it with `\"`")
}
