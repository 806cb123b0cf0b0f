//! Tests of the parser: the model files of the repository parse, operators group as the precedence
//! table says, spans point at the text of their nodes, the loader follows components, and syntax
//! errors render as clear diagnostics (snapshots in `tests/snapshots`).

use std::fs;
use std::path::{Path, PathBuf};

use model_dsl::ast::{BinOp, Expr, ExprKind, File, Interp, Item, Size, Span, Target, UnOp, UnitExpr};
use model_dsl::diagnostic::{render_all, Diagnostic};
use model_dsl::files::{FileId, SourceMap};
use model_dsl::parse::{parse, parse_expr, parse_unit};
use model_dsl::source;

// ----- Helpers -----

fn models_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

/// Every `.model` file of the repository's models folder, then the compiler's test fixtures
/// (which use discrete logic), each folder sorted by name.
fn model_files() -> Vec<PathBuf> {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../codegen/tests/fixtures");
    let mut all = Vec::new();
    for dir in [models_dir(), fixtures] {
        let mut files: Vec<PathBuf> = fs::read_dir(&dir)
            .expect("the folder exists")
            .map(|entry| entry.expect("a readable folder entry").path())
            .filter(|p| p.extension().is_some_and(|e| e == "model"))
            .collect();
        files.sort();
        all.extend(files);
    }
    all
}

fn parse_ok(text: &str) -> File {
    match parse(FileId(0), text) {
        Ok(file) => file,
        Err(diag) => panic!("{}", render_one(text, &diag)),
    }
}

fn expr(text: &str) -> Expr {
    match parse_expr(FileId(0), text) {
        Ok(e) => e,
        Err(diag) => panic!("{}", render_one(text, &diag)),
    }
}

fn render_one(text: &str, diag: &Diagnostic) -> String {
    let mut sources = SourceMap::new();
    sources.add("test.model", text.to_string());
    diag.render(&sources)
}

/// An expression as an s-expression, to compare groupings compactly.
fn sexp(e: &Expr) -> String {
    match &e.kind {
        ExprKind::Number(v) => format!("{v}"),
        ExprKind::Name(p) => p.parts.iter().map(|i| i.name.as_str()).collect::<Vec<_>>().join("."),
        ExprKind::Index(p, i) => format!("{}[{}]", sexp_path(p), sexp(i)),
        ExprKind::Call(f, args) => {
            let args: Vec<String> = args.iter().map(sexp).collect();
            format!("{}({})", f.name, args.join(", "))
        }
        ExprKind::Unary(UnOp::Neg, x) => format!("(neg {})", sexp(x)),
        ExprKind::Unary(UnOp::Not, x) => format!("(not {})", sexp(x)),
        ExprKind::Binary(op, a, b) => format!("({} {} {})", op.symbol(), sexp(a), sexp(b)),
        ExprKind::If(c, a, b) => format!("(if {} {} {})", sexp(c), sexp(a), sexp(b)),
        ExprKind::Sum(s) => format!(
            "(sum {} {} {}{} {})",
            s.range.var.name,
            sexp(&s.range.lo),
            sexp(&s.range.hi),
            if s.range.cyclic { " cyclic" } else { "" },
            sexp(&s.body)
        ),
    }
}

fn sexp_path(p: &model_dsl::ast::Path) -> String {
    p.parts.iter().map(|i| i.name.as_str()).collect::<Vec<_>>().join(".")
}

fn unit_sexp(u: &UnitExpr) -> String {
    match u {
        UnitExpr::One(_) => "1".to_string(),
        UnitExpr::Named(i) => i.name.clone(),
        UnitExpr::Mul(a, b, _) => format!("(* {} {})", unit_sexp(a), unit_sexp(b)),
        UnitExpr::Div(a, b, _) => format!("(/ {} {})", unit_sexp(a), unit_sexp(b)),
        UnitExpr::Pow(a, k, _) => format!("(^ {} {k})", unit_sexp(a)),
        UnitExpr::PerUnit(b, _) => format!("pu({})", b.name),
    }
}

/// The rendered syntax error of a malformed source, with the source above it, for a snapshot.
fn syntax_error(source: &str) -> String {
    let mut sources = SourceMap::new();
    let file = sources.add("models/bad.model", source.to_string());
    let diag = match parse(file, source) {
        Ok(_) => panic!("expected a syntax error in:\n{source}"),
        Err(diag) => diag,
    };
    let rendered = diag.render(&sources);
    assert!(!rendered.contains("Rule::"), "a rule name leaked: {rendered}");
    assert!(!rendered.contains("internal error"), "{rendered}");
    format!("{source}\n----- diagnostic -----\n{rendered}")
}

// ----- The repository's models -----

#[test]
fn every_model_file_parses() {
    let files = model_files();
    assert!(files.len() >= 5, "found only {files:?}");
    for path in files {
        let text = fs::read_to_string(&path).expect("a readable model file");
        let mut sources = SourceMap::new();
        let id = sources.add(path.clone(), text.clone());
        if let Err(diag) = parse(id, &text) {
            panic!("{} does not parse:\n{}", path.display(), diag.render(&sources));
        }
    }
}

#[test]
fn every_model_file_loads_with_its_components() {
    for path in model_files() {
        if let Err(failure) = source::try_load(&path) {
            panic!("{} does not load:\n{}", path.display(), failure.render());
        }
    }
}

#[test]
fn the_motor_loads_its_electromagnetic_part_first() {
    let program = source::load(&models_dir().join("induction_motor.model")).expect("loads");
    let names: Vec<&str> = program.models.iter().map(|m| m.model.name.name.as_str()).collect();
    assert_eq!(names, ["induction_motor_em", "induction_motor"]);
    assert_eq!(program.root, 1);
    assert_eq!(program.root_model().model.name.name, "induction_motor");
    let em = program.model_by_name("induction_motor_em").expect("the component model");
    assert!(program.sources.path(em.file).ends_with("induction_motor_em.model"));
    assert!(program.model_by_name("gearbox").is_none());
}

#[test]
fn the_chain_model_has_the_expected_items() {
    let text = fs::read_to_string(models_dir().join("chain.model")).expect("readable");
    let file = parse_ok(&text);
    let model = &file.model;
    assert_eq!(model.name.name, "chain");
    assert!(model.doc.as_deref().is_some_and(|d| d.starts_with("Closed-loop")));
    let Some(Item::For(block)) = model.items.iter().find(|i| matches!(i, Item::For(_))) else {
        panic!("no for block");
    };
    assert_eq!(block.var.name, "i");
    assert!(block.cyclic);
    assert_eq!(sexp(&block.lo), "1");
    assert_eq!(sexp(&block.hi), "n");
    assert_eq!(block.items.len(), 6);
    let Item::Let { target, unit, value, .. } = &block.items[2] else {
        panic!("the third item of the loop is not a let");
    };
    assert_eq!(sexp_path(&target.name), "e");
    assert_eq!(target.index.as_ref().map(sexp).as_deref(), Some("i"));
    assert_eq!(unit.as_ref().map(unit_sexp).as_deref(), Some("m"));
    assert_eq!(sexp(value), "(+ (- x[(+ i 1)] x[i]) (if (== i n) (* n delta) 0))");
    let Item::Der { target, value, .. } = &block.items[5] else {
        panic!("the last item of the loop is not a der");
    };
    assert_eq!(sexp_path(&target.name), "v");
    assert_eq!(sexp(value), "(/ (+ (- T[i] T[(- i 1)]) F_ext[i]) (+ m m_load[i]))");
    let sizes: Vec<String> = model
        .items
        .iter()
        .filter_map(|item| match item {
            Item::Param { decl, .. } | Item::State { decl, .. } => decl.size.as_ref(),
            _ => None,
        })
        .map(|s| match s {
            Size::Param(p) => p.name.clone(),
            Size::Literal(n, _) => n.to_string(),
        })
        .collect();
    assert_eq!(sizes, ["n", "n", "n", "n"]);
}

// ----- Precedence -----

#[test]
fn unary_minus_binds_looser_than_power() {
    let e = expr("-x^2");
    assert!(matches!(&e.kind, ExprKind::Unary(UnOp::Neg, inner)
        if matches!(inner.kind, ExprKind::Binary(BinOp::Pow, _, _))));
    assert_eq!(sexp(&e), "(neg (^ x 2))");
}

#[test]
fn subtraction_is_left_associative() {
    assert_eq!(sexp(&expr("a - b - c")), "(- (- a b) c)");
    assert_eq!(sexp(&expr("a / b / c")), "(/ (/ a b) c)");
}

#[test]
fn power_is_right_associative() {
    assert_eq!(sexp(&expr("2^3^2")), "(^ 2 (^ 3 2))");
}

#[test]
fn the_precedence_table_orders_every_level() {
    let cases = [
        ("a + b*c", "(+ a (* b c))"),
        ("a*b + c", "(+ (* a b) c)"),
        ("-a*b", "(* (neg a) b)"),
        ("a*-b", "(* a (neg b))"),
        ("2^-1", "(^ 2 (neg 1))"),
        ("a - -b", "(- a (neg b))"),
        ("a + b < c*d", "(< (+ a b) (* c d))"),
        ("not a == b", "(not (== a b))"),
        ("not a and b", "(and (not a) b)"),
        ("a or b and c", "(or a (and b c))"),
        ("a and b or c and d", "(or (and a b) (and c d))"),
        ("a < b and b <= c", "(and (< a b) (<= b c))"),
        ("a != b or a >= b", "(or (!= a b) (>= a b))"),
        ("(a + b)*c", "(* (+ a b) c)"),
        ("(a < b) == c", "(== (< a b) c)"),
        ("f(x)^2", "(^ f(x) 2)"),
        ("atan2(y, x) + max(a, b, c)", "(+ atan2(y, x) max(a, b, c))"),
        ("em.P/2*w_m", "(* (/ em.P 2) w_m)"),
        ("T_d(s)", "T_d(s)"),
        ("der(x)", "der(x)"),
        ("delta(q_1/N)", "delta((/ q_1 N))"),
        ("x[i+1]", "x[(+ i 1)]"),
        ("if a { 1 } else if b { 2 } else { 3 }", "(if a 1 (if b 2 3))"),
        ("1 + if c { a } else { b } * 2", "(+ 1 (* (if c a b) 2))"),
        ("orbit or notch and android", "(or orbit (and notch android))"),
        ("input_x + iffy - deri(lets)", "(- (+ input_x iffy) deri(lets))"),
        ("a // a comment\n + b", "(+ a b)"),
    ];
    for (text, want) in cases {
        assert_eq!(sexp(&expr(text)), want, "in `{text}`");
    }
}

#[test]
fn numbers_are_read_in_every_form() {
    let cases = [("12", 12.0), ("0.5", 0.5), ("1.", 1.0), (".5", 0.5), ("2.6e9", 2.6e9)];
    for (text, want) in cases {
        assert!(matches!(expr(text).kind, ExprKind::Number(v) if v == want), "{text}");
    }
    assert!(matches!(expr("1e-300").kind, ExprKind::Number(v) if v == 1e-300));
    assert!(matches!(expr("800e3").kind, ExprKind::Number(v) if v == 800e3));
}

#[test]
fn comparisons_do_not_chain() {
    for text in ["a < b < c", "a == b == c", "a < b >= c", "not a < b < c"] {
        let err = parse_expr(FileId(0), text).expect_err(text);
        assert_eq!(err.message, "comparison operators cannot be chained", "{text}");
    }
}

// ----- Units and items -----

#[test]
fn units_group_like_the_draft_says() {
    let cases = [
        ("kg*m^2", "(* kg (^ m 2))"),
        ("N*s/m", "(/ (* N s) m)"),
        ("s^-1", "(^ s -1)"),
        ("m/s^2", "(/ m (^ s 2))"),
        ("1", "1"),
        ("1/s", "(/ 1 s)"),
        ("pu(Z_b)", "pu(Z_b)"),
        ("(N*m)^2", "(^ (* N m) 2)"),
        ("V*s", "(* V s)"),
    ];
    for (text, want) in cases {
        let unit = parse_unit(FileId(0), text).unwrap_or_else(|d| panic!("{text}: {d}"));
        assert_eq!(unit_sexp(&unit), want, "in `{text}`");
    }
}

#[test]
fn every_item_kind_parses() {
    let text = r#"model all "every item" {
    param n: 1 = 3 "count";
    param w[n]: kg = 0
    param v[4]: m = 1
    input u: N*m = 0 "load"
    state x: m "position"
    state y[n]: m/s = 1
    output o: N = x*2 "out"
    let a = 1
    let b: m = a
    der(x) = u
    init x = 0
    init motor.theta = 1
    for i in 1..n {
        let z[i]: m = y[i]
        der(y[i]) = -y[i];
        init y[i] = i
    }
    table T_d(s: rad/s) -> N*m = pchip [(0, 1), (1, 2),] "torque"
    table E(q: 1) -> 1 = linear []
    lagrangian {
        coord q -> w: rad "angle"
        kinetic = 1/2*w^2
        kinetic = w
        potential = q^2
        dissipation = w^2
        virtual_work = u*delta(q)
        force q = -u
    }
    component motor = induction_motor
    set motor.J = 2
    connect 2*w -> motor.T_load
    rigid q, motor.theta_m, other.q
}"#;
    let file = parse_ok(text);
    let items = &file.model.items;
    assert_eq!(items.len(), 20);
    assert!(matches!(&items[2], Item::Param { decl, .. }
        if matches!(decl.size, Some(Size::Literal(4, _)))));
    assert!(matches!(&items[4], Item::State { init: None, decl } if decl.doc.as_deref() == Some("position")));
    assert!(matches!(&items[11], Item::Init { target: Target { name, index: None, .. }, .. }
        if sexp_path(name) == "motor.theta"));
    let Item::Table(table) = &items[13] else { panic!("not a table") };
    assert_eq!(table.interp, Interp::Pchip);
    assert_eq!(table.points.len(), 2);
    assert_eq!(table.arg.name, "s");
    assert_eq!(table.arg_unit.as_ref().map(unit_sexp).as_deref(), Some("(/ rad s)"));
    let Item::Table(empty) = &items[14] else { panic!("not a table") };
    assert_eq!(empty.interp, Interp::Linear);
    assert!(empty.points.is_empty());
    let Item::Lagrangian(lag) = &items[15] else { panic!("not a lagrangian") };
    assert_eq!(lag.coords.len(), 1);
    assert_eq!(lag.kinetic.len(), 2);
    assert_eq!(lag.forces[0].0.name, "q");
    assert!(matches!(&items[16], Item::Component { name, model, .. }
        if name.name == "motor" && model.name == "induction_motor"));
    assert!(matches!(&items[19], Item::Rigid { coords, .. } if coords.len() == 3));
}

#[test]
fn doc_strings_are_unescaped() {
    let file = parse_ok(r#"model m "a \"quoted\" back\\slash" { }"#);
    assert_eq!(file.model.doc.as_deref(), Some(r#"a "quoted" back\slash"#));
}

#[test]
fn comments_and_semicolons_are_ignored() {
    let file = parse_ok("// head\nmodel m { // open\n let a = 1; // one\n let b = 2 ; }\n// tail");
    assert_eq!(file.model.items.len(), 2);
}

// ----- Spans -----

#[test]
fn spans_cover_the_text_of_their_nodes() {
    let text = "model spans {\n    param k: N/m = 2.6e9 \"stiffness\"\n    let e: m = (a + b)*c - em.T_e\n    der(x[i]) = f(x, 2)[1]\n}\n";
    let text = text.replace("f(x, 2)[1]", "g[i + 1]");
    let file = parse_ok(&text);
    let model = &file.model;
    let slice = |s: Span| &text[s.start..s.end];
    assert_eq!(slice(model.name.span), "spans");
    assert!(slice(model.span).starts_with("model spans {") && slice(model.span).ends_with('}'));

    let Item::Param { decl, default, .. } = &model.items[0] else { panic!("not a param") };
    assert_eq!(slice(decl.span), "param k: N/m = 2.6e9 \"stiffness\"");
    assert_eq!(slice(decl.name.span), "k");
    assert_eq!(slice(decl.unit.as_ref().expect("a unit").span()), "N/m");
    assert_eq!(slice(default.span), "2.6e9");

    let Item::Let { target, unit, value, span } = &model.items[1] else { panic!("not a let") };
    assert_eq!(slice(*span), "let e: m = (a + b)*c - em.T_e");
    assert_eq!(slice(target.span), "e");
    assert_eq!(slice(unit.as_ref().expect("a unit").span()), "m");
    assert_eq!(slice(value.span), "(a + b)*c - em.T_e");
    let ExprKind::Binary(BinOp::Sub, product, member) = &value.kind else { panic!("not a -") };
    assert_eq!(slice(product.span), "(a + b)*c");
    assert_eq!(slice(member.span), "em.T_e");
    let ExprKind::Binary(BinOp::Mul, sum, _) = &product.kind else { panic!("not a *") };
    assert_eq!(slice(sum.span), "a + b");

    let Item::Der { target, value, span } = &model.items[2] else { panic!("not a der") };
    assert_eq!(slice(*span), "der(x[i]) = g[i + 1]");
    assert_eq!(slice(target.span), "x[i]");
    assert_eq!(slice(target.name.span), "x");
    assert_eq!(slice(value.span), "g[i + 1]");
    let ExprKind::Index(_, index) = &value.kind else { panic!("not an index") };
    assert_eq!(slice(index.span), "i + 1");
}

/// Checks every span in an expression tree: inside the text, not empty, and not starting or
/// ending with whitespace; names and numbers span exactly their text.
fn check_expr_spans(text: &str, e: &Expr) {
    let s = &text[e.span.start..e.span.end];
    assert!(!s.is_empty() && s.trim() == s, "bad span {:?} = {s:?}", e.span);
    match &e.kind {
        ExprKind::Number(v) => assert_eq!(s.parse::<f64>().ok(), Some(*v)),
        ExprKind::Name(p) => assert_eq!(s, sexp_path(p)),
        ExprKind::Index(p, i) => {
            assert!(s.starts_with(&sexp_path(p)) && s.ends_with(']'), "{s}");
            check_expr_spans(text, i);
        }
        ExprKind::Call(f, args) => {
            assert_eq!(&text[f.span.start..f.span.end], f.name);
            assert!(s.starts_with(&f.name) && s.ends_with(')'), "{s}");
            args.iter().for_each(|a| check_expr_spans(text, a));
        }
        ExprKind::Unary(_, x) => {
            assert!(e.span.start < x.span.start && e.span.end >= x.span.end, "{s}");
            check_expr_spans(text, x);
        }
        ExprKind::Binary(op, a, b) => {
            assert!(e.span.start <= a.span.start && b.span.end <= e.span.end, "{s}");
            assert!(text[a.span.end..b.span.start].contains(op.symbol()), "{s}");
            check_expr_spans(text, a);
            check_expr_spans(text, b);
        }
        ExprKind::If(c, a, b) => {
            assert!(s.starts_with("if") && s.ends_with('}'), "{s}");
            [c, a, b].iter().for_each(|x| check_expr_spans(text, x));
        }
        ExprKind::Sum(sum) => {
            assert!(s.starts_with("sum") && s.ends_with(')'), "{s}");
            [&sum.range.lo, &sum.range.hi, &sum.body].iter().for_each(|x| check_expr_spans(text, x));
        }
    }
}

fn check_unit_spans(text: &str, u: &UnitExpr) {
    let s = &text[u.span().start..u.span().end];
    assert!(!s.is_empty() && s.trim() == s, "bad unit span {s:?}");
    match u {
        UnitExpr::Mul(a, b, _) | UnitExpr::Div(a, b, _) => {
            check_unit_spans(text, a);
            check_unit_spans(text, b);
        }
        UnitExpr::Pow(a, k, _) => {
            assert!(s.ends_with(&k.to_string()), "{s}");
            check_unit_spans(text, a);
        }
        UnitExpr::Named(i) => assert_eq!(s, i.name),
        UnitExpr::One(_) => assert_eq!(s, "1"),
        UnitExpr::PerUnit(b, _) => assert_eq!(s, format!("pu({})", b.name)),
    }
}

fn check_item_spans(text: &str, item: &Item) {
    let item_text = |s: Span| {
        let t = &text[s.start..s.end];
        assert!(t.trim() == t && !t.is_empty(), "bad item span {t:?}");
        t
    };
    match item {
        Item::Param { decl, default: e, .. }
        | Item::Input { decl, default: e }
        | Item::Output { decl, value: e, .. } => {
            let t = item_text(decl.span);
            assert!(t.contains(&text[e.span.start..e.span.end]));
            check_expr_spans(text, e);
            decl.unit.iter().for_each(|u| check_unit_spans(text, u));
        }
        Item::State { decl, init } => {
            item_text(decl.span);
            init.iter().for_each(|e| check_expr_spans(text, e));
            decl.unit.iter().for_each(|u| check_unit_spans(text, u));
        }
        Item::Let { target, unit, value, span } => {
            assert!(item_text(*span).starts_with("let"));
            assert!(item_text(target.span).starts_with(&target.name.parts[0].name));
            unit.iter().for_each(|u| check_unit_spans(text, u));
            check_expr_spans(text, value);
        }
        Item::Der { target, value, span } | Item::Init { target, value, span } => {
            item_text(*span);
            item_text(target.span);
            target.index.iter().for_each(|e| check_expr_spans(text, e));
            check_expr_spans(text, value);
        }
        Item::For(block) => {
            assert!(item_text(block.span).starts_with("for") && item_text(block.span).ends_with('}'));
            block.items.iter().for_each(|i| check_item_spans(text, i));
        }
        Item::Lagrangian(lag) => {
            assert!(item_text(lag.span).starts_with("lagrangian"));
            for c in &lag.coords {
                assert!(item_text(c.span).starts_with("coord"));
                c.unit.iter().for_each(|u| check_unit_spans(text, u));
            }
            for e in lag.kinetic.iter().chain(&lag.potential).chain(&lag.dissipation) {
                check_expr_spans(text, e);
            }
            lag.virtual_work.iter().for_each(|e| check_expr_spans(text, e));
            lag.forces.iter().for_each(|(_, e)| check_expr_spans(text, e));
        }
        Item::Component { span, .. } | Item::Rigid { span, .. } => {
            item_text(*span);
        }
        Item::Redeclare(r) => {
            assert!(item_text(r.span).starts_with("redeclare"));
        }
        Item::Set { value, span, .. } | Item::Connect { from: value, span, .. } => {
            item_text(*span);
            check_expr_spans(text, value);
        }
        Item::Table(t) => {
            item_text(t.span);
        }
        Item::Discrete { decl, init } => {
            assert!(item_text(decl.span).starts_with("discrete"));
            check_expr_spans(text, init);
            decl.unit.iter().for_each(|u| check_unit_spans(text, u));
        }
        Item::When(w) => {
            let t = item_text(w.span);
            assert!(t.starts_with("when") && t.ends_with('}'));
            assert!(t.contains(&text[w.trigger.span().start..w.trigger.span().end]));
            check_expr_spans(text, w.trigger.cond());
            if let model_dsl::ast::Trigger::Held { duration, span, .. } = &w.trigger {
                assert!(item_text(*span).starts_with("held("));
                check_expr_spans(text, duration);
            }
            for a in &w.assigns {
                assert!(item_text(a.span).starts_with(&a.target.parts[0].name));
                check_expr_spans(text, &a.value);
            }
        }
    }
}

#[test]
fn every_span_in_the_model_files_is_tight() {
    for path in model_files() {
        let text = fs::read_to_string(&path).expect("readable");
        let file = parse_ok(&text);
        for item in &file.model.items {
            check_item_spans(&text, item);
        }
    }
}

// ----- Robustness -----

#[test]
fn no_prefix_of_a_model_file_panics() {
    for path in model_files() {
        let text = fs::read_to_string(&path).expect("readable");
        let mut sources = SourceMap::new();
        for (cut, _) in text.char_indices().step_by(11) {
            let prefix = &text[..cut];
            let id = sources.add("cut.model", prefix.to_string());
            if let Err(diag) = parse(id, prefix) {
                let rendered = diag.render(&sources);
                assert!(rendered.starts_with("error: "));
                assert!(!rendered.contains("Rule::") && !rendered.contains("internal error"), "{rendered}");
            }
        }
    }
}

#[test]
fn deep_nesting_is_an_error_not_a_crash() {
    for depth in [1_000, 20_000] {
        let text = format!("model m {{ let a = {}1{} }}", "(".repeat(depth), ")".repeat(depth));
        assert!(parse(FileId(0), &text).is_err(), "{depth}");
        let text = format!("model m {{ let a = {}1 }}", "-".repeat(depth));
        assert!(parse(FileId(0), &text).is_err(), "{depth}");
        let text = format!("model m {{ let a = 1{} }}", "^2".repeat(depth));
        assert!(parse(FileId(0), &text).is_err(), "{depth}");
        let text = format!("model m {{ let a = 1{} }}", "+1".repeat(depth));
        assert!(parse(FileId(0), &text).is_err(), "{depth}");
        let text = format!(
            "model m {{ let a = {}1{} }}",
            "if c { 1 } else if c { ".repeat(depth / 10),
            " } else { 2 }".repeat(depth / 10)
        );
        let _ = parse(FileId(0), &text);
    }
    // Moderate nesting is fine, and so is a long sum.
    let text = format!("model m {{ let a = {}1{} }}", "(".repeat(50), ")".repeat(50));
    parse_ok(&text);
    parse_ok(&format!("model m {{ let a = 1{} }}", "+1".repeat(300)));
}

/// Odd inputs (empty, truncated, stray quotes and braces, a byte-order mark, a NUL, CRLF line ends,
/// non-ASCII names) either parse or fail with a diagnostic a user can act on: an `error: ` line, the
/// file:line:col of the fault inside the text, and a caret under it. Which of the two each one does
/// is written beside it, so that an input that starts to parse (or stops) shows.
#[test]
fn odd_inputs_parse_or_fail_with_a_located_message() {
    let cases: [(&str, bool); 17] = [
        ("", false),
        (" ", false),
        ("\n", false),
        ("model", false),
        ("model m", false),
        ("model m {", false),
        ("model m { param", false),
        ("\"", false),
        ("model m \"", false),
        ("model m { let a = \u{e9} }", false),
        ("model é { }", false),
        ("\u{feff}model m { }", false),
        ("model m { let a = 1 } \0", false),
        ("model m {\r\n let a = 1\r\n}\r\n", true),
        ("model m { let a = \"\\", false),
        ("}}}}", false),
        ("model m { table }", false),
    ];
    let mut verdicts = Vec::new();
    for (text, _) in cases {
        let mut sources = SourceMap::new();
        let id = sources.add("odd.model", text.to_string());
        match parse(id, text) {
            Ok(_) => verdicts.push((text, true)),
            Err(diag) => {
                verdicts.push((text, false));
                let rendered = diag.render(&sources);
                assert!(rendered.starts_with("error: "), "{text:?}: {rendered}");
                assert!(!rendered.contains("Rule::") && !rendered.contains("internal error"), "{rendered}");
                let at = rendered
                    .lines()
                    .find_map(|l| l.trim_start().strip_prefix("--> odd.model:"))
                    .unwrap_or_else(|| panic!("{text:?}: no location in {rendered}"));
                let (line, col) = at.split_once(':').expect("line:col");
                let (line, col): (usize, usize) = (line.parse().unwrap(), col.trim().parse().unwrap());
                assert!(line >= 1 && line <= text.lines().count().max(1) + 1, "{text:?}: line {line}");
                assert!(col >= 1, "{text:?}: column {col}");
                assert!(
                    rendered.lines().any(|l| l.contains('|') && l.contains('^')),
                    "{text:?}: no caret in {rendered}"
                );
            }
        }
    }
    let want: Vec<(&str, bool)> = cases.to_vec();
    assert_eq!(verdicts, want, "which odd inputs parse");
}

// ----- Rendering -----

#[test]
fn render_points_at_the_span() {
    let mut sources = SourceMap::new();
    let text = "model bad {\n    param a: 1 = 1\n    let x = w_2 + 1\n}\n";
    let file = sources.add("models/bad.model", text.to_string());
    let start = text.find("w_2").expect("present");
    let diag = Diagnostic::error(file, Span::new(start, start + 3), "undefined name `w_2`")
        .with_label("not declared in this model")
        .with_note("names are declared by `param`, `input`, `state`, `let` or `coord`");
    assert_eq!(
        diag.render(&sources),
        "error: undefined name `w_2`\n --> models/bad.model:3:13\n  |\n3 |     let x = w_2 + 1\n  |             ^^^ not declared in this model\n  = note: names are declared by `param`, `input`, `state`, `let` or `coord`\n"
    );
    assert_eq!(diag.to_string(), "undefined name `w_2`");
}

#[test]
fn render_handles_edges() {
    let mut sources = SourceMap::new();
    let text = "a\n\tb = \u{e9}\u{e9} + c\nlast line";
    let file = sources.add("edge.model", text.to_string());
    // A span at the very end of the file gets one caret after the last character.
    let end = Diagnostic::error(file, Span::new(text.len(), text.len()), "at the end");
    assert_eq!(
        end.render(&sources),
        format!("error: at the end\n --> edge.model:3:10\n  |\n3 | last line\n  | {}^\n", " ".repeat(9))
    );
    // Columns count characters; tabs are shown as spaces and the carets stay aligned.
    let plus = text.find('+').expect("present");
    let d = Diagnostic::error(file, Span::new(plus, plus + 1), "plus").with_label("here");
    assert_eq!(
        d.render(&sources),
        format!(
            "error: plus\n --> edge.model:2:9\n  |\n2 |     b = \u{e9}\u{e9} + c\n  | {}^ here\n",
            " ".repeat(11)
        )
    );
    // A span over several lines is underlined to the end of its first line.
    let multi = Diagnostic::error(file, Span::new(2, text.len()), "multi");
    let carets = format!("\n  | {}\n", "^".repeat(14));
    assert!(multi.render(&sources).contains(&carets), "{}", multi.render(&sources));
    // Spans out of range, inside a character, or backwards do not panic.
    for span in [Span::new(usize::MAX, usize::MAX), Span::new(5, 6), Span::new(9, 3)] {
        let _ = Diagnostic::error(file, span, "odd").render(&sources);
    }
    // An unknown file still renders its message.
    let unknown = Diagnostic::error(FileId(99), Span::new(0, 1), "lost").with_note("n");
    assert!(unknown.render(&sources).starts_with("error: lost\n"));
    // An empty file.
    let empty = sources.add("empty.model", String::new());
    assert_eq!(
        Diagnostic::error(empty, Span::new(0, 0), "empty").render(&sources),
        "error: empty\n --> empty.model:1:1\n  |\n1 |\n  | ^\n"
    );
    let both = render_all(&[end, d], &sources);
    assert!(both.contains("at the end") && both.contains("\n\nerror: plus"));
}

#[test]
fn line_numbers_widen_the_gutter() {
    let mut sources = SourceMap::new();
    let text = format!("{}x\n", "\n".repeat(11));
    let file = sources.add("wide.model", text.clone());
    let d = Diagnostic::error(file, Span::new(11, 12), "twelve").with_note("n");
    assert_eq!(
        d.render(&sources),
        "error: twelve\n  --> wide.model:12:1\n   |\n12 | x\n   | ^\n   = note: n\n"
    );
}

#[test]
fn source_map_lines_and_columns() {
    let mut sources = SourceMap::new();
    let file = sources.add("dir/a.model", "ab\r\nc\u{e9}d\n".to_string());
    assert_eq!(sources.path(file), Path::new("dir/a.model"));
    assert_eq!(sources.line_col(file, 0), (1, 1));
    assert_eq!(sources.line_col(file, 4), (2, 1));
    assert_eq!(sources.line_col(file, 7), (2, 3));
    assert_eq!(sources.line_col(file, 6), (2, 2));
    assert_eq!(sources.line_col(file, 1000), (3, 1));
    assert_eq!(sources.line_text(file, 1), "ab");
    assert_eq!(sources.line_text(file, 2), "c\u{e9}d");
    assert_eq!(sources.line_text(file, 3), "");
    assert_eq!(sources.line_text(file, 0), "");
    assert_eq!(sources.line_text(file, 9), "");
    assert_eq!(sources.text(FileId(7)), "");
}

// ----- Loader -----

/// A fresh folder for loader tests, under cargo's temporary folder for tests.
fn scratch_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("model-dsl-parse").join(name);
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("a writable temporary folder");
    dir
}

fn write(dir: &Path, name: &str, text: &str) {
    fs::write(dir.join(name), text).expect("a writable temporary file");
}

/// The rendered failure of a load, with the temporary folder replaced by `<dir>`.
fn load_failure(path: &Path, dir: &Path) -> String {
    match source::try_load(path) {
        Ok(_) => panic!("{} loaded", path.display()),
        Err(failure) => failure.render().replace(&dir.display().to_string(), "<dir>"),
    }
}

#[test]
fn loader_reports_a_missing_component_file() {
    let dir = scratch_dir("missing");
    write(&dir, "top.model", "model top {\n    component a = nowhere\n}\n");
    insta::assert_snapshot!("loader_missing_component", load_failure(&dir.join("top.model"), &dir));
}

#[test]
fn loader_reports_a_model_name_that_is_not_its_file_name() {
    let dir = scratch_dir("misnamed");
    write(&dir, "top.model", "model top {\n    component a = part\n}\n");
    write(&dir, "part.model", "model piece {\n}\n");
    insta::assert_snapshot!("loader_misnamed_model", load_failure(&dir.join("top.model"), &dir));
}

#[test]
fn loader_reports_a_component_cycle() {
    let dir = scratch_dir("cycle");
    write(&dir, "a.model", "model a {\n    component x = b\n}\n");
    write(&dir, "b.model", "model b {\n    component y = a\n}\n");
    insta::assert_snapshot!("loader_cycle", load_failure(&dir.join("a.model"), &dir));
}

#[test]
fn loader_loads_shared_components_once_in_dependency_order() {
    let dir = scratch_dir("diamond");
    write(&dir, "d.model", "model d {\n}\n");
    write(&dir, "b.model", "model b {\n    component x = d\n}\n");
    write(&dir, "c.model", "model c {\n    component x = d\n}\n");
    let program = source::load_str("<top>", "model top { component p = b component q = c }", &dir)
        .unwrap_or_else(|d| panic!("{d:?}"));
    let names: Vec<&str> = program.models.iter().map(|m| m.model.name.name.as_str()).collect();
    assert_eq!(names, ["d", "b", "c", "top"]);
    assert_eq!(program.root_model().model.name.name, "top");
    assert_eq!(program.sources.path(program.root_model().file), Path::new("<top>"));
}

#[test]
fn loader_reports_an_unreadable_root_and_syntax_errors_in_components() {
    let dir = scratch_dir("unreadable");
    let missing = dir.join("absent.model");
    let failure = source::try_load(&missing).expect_err("no such file");
    assert_eq!(failure.diagnostics.len(), 1);
    assert!(failure.diagnostics[0].message.contains("absent.model"));
    assert_eq!(failure.diagnostics[0].span, Span::new(0, 0));
    assert!(failure.render().starts_with("error: cannot read model file"));
    assert!(source::load(&missing).is_err());

    write(&dir, "broken.model", "model broken {\n    param a: 1 =\n}\n");
    let failure = source::try_load_str("top.model", "model top { component b = broken }", &dir)
        .expect_err("a syntax error in the component");
    let rendered = failure.render().replace(&dir.display().to_string(), "<dir>");
    assert!(rendered.contains("<dir>/broken.model:3:1"), "{rendered}");
}

// ----- Loader: the search path -----

/// A user's folder and a library folder, as `afc --models` sets them up: `user/` holds the root,
/// `lib/` the shared components.
fn user_and_library(name: &str) -> (PathBuf, PathBuf, PathBuf) {
    let root = scratch_dir(name);
    let (user, lib) = (root.join("user"), root.join("lib"));
    fs::create_dir_all(&user).expect("user folder");
    fs::create_dir_all(&lib).expect("library folder");
    (root, user, lib)
}

#[test]
fn loader_finds_a_component_on_the_search_path_and_its_own_components_beside_it() {
    let (_root, user, lib) = user_and_library("search-found");
    write(&user, "variant.model", "model variant {\n    component d = drive\n}\n");
    write(&lib, "drive.model", "model drive {\n    component m = motor\n}\n");
    write(&lib, "motor.model", "model motor {\n}\n");
    let search = source::SearchPath::new([lib.clone()]);
    let program = source::try_load_in(&user.join("variant.model"), &search)
        .unwrap_or_else(|f| panic!("{}", f.render()));
    let files: Vec<PathBuf> =
        program.models.iter().map(|m| program.sources.path(m.file).to_path_buf()).collect();
    assert_eq!(files, [lib.join("motor.model"), lib.join("drive.model"), user.join("variant.model")]);
    // Without the search path the library is not found.
    assert!(source::try_load(&user.join("variant.model")).is_err());
}

#[test]
fn loader_prefers_the_file_beside_the_model_to_the_search_path() {
    let (_root, user, lib) = user_and_library("search-beside-first");
    write(&user, "variant.model", "model variant {\n    component m = motor\n}\n");
    write(&user, "motor.model", "model motor {\n    param J: kg*m^2 = 40 \"the user's motor\"\n}\n");
    write(&lib, "motor.model", "model motor {\n}\n");
    let folders = [lib.clone(), user.clone(), lib.clone()];
    let search = source::SearchPath::new(folders);
    assert_eq!(search.folders(), [lib.clone(), user.clone()], "a folder given twice is searched once");
    let program = source::try_load_in(&user.join("variant.model"), &search)
        .unwrap_or_else(|f| panic!("{}", f.render()));
    let motor = program.model_by_name("motor").expect("motor");
    assert_eq!(program.sources.path(motor.file), user.join("motor.model"));
}

#[test]
fn loader_reports_a_component_missing_from_the_search_path() {
    let (root, user, lib) = user_and_library("search-missing");
    write(&user, "variant.model", "model variant {\n    component d = nowhere\n}\n");
    let search = source::SearchPath::new([lib, root.join("shipped")]);
    let rendered = match source::try_load_in(&user.join("variant.model"), &search) {
        Ok(_) => panic!("loaded"),
        Err(failure) => failure.render().replace(&root.display().to_string(), "<dir>"),
    };
    insta::assert_snapshot!("loader_missing_from_the_search_path", rendered);
}

#[test]
fn loader_names_the_file_a_component_was_found_in() {
    // A syntax error in a component from the library points into the library's file.
    let (root, user, lib) = user_and_library("search-error-in-library");
    write(&user, "variant.model", "model variant {\n    component d = drive\n}\n");
    write(&lib, "drive.model", "model drive {\n    param N: 1 = \n}\n");
    let search = source::SearchPath::new([lib]);
    let rendered = match source::try_load_in(&user.join("variant.model"), &search) {
        Ok(_) => panic!("loaded"),
        Err(failure) => failure.render().replace(&root.display().to_string(), "<dir>"),
    };
    insta::assert_snapshot!("loader_error_in_a_component_from_the_search_path", rendered);
}

// ----- Syntax errors, as snapshots -----

#[test]
fn error_missing_equals_after_param() {
    insta::assert_snapshot!(
        "missing_equals_after_param",
        syntax_error("model m {\n    param k: N/m 2.6e9 \"stiffness\"\n}\n")
    );
}

#[test]
fn error_unterminated_string() {
    insta::assert_snapshot!(
        "unterminated_string",
        syntax_error("model m {\n    param k: N/m = 2.6e9 \"stiffness\n    param c: N*s/m = 350\n}\n")
    );
}

#[test]
fn error_unterminated_string_that_swallows_the_brace() {
    insta::assert_snapshot!(
        "unterminated_string_swallows_brace",
        syntax_error("model m \"a model {\n    param k: N/m = 2.6e9\n}\n")
    );
}

#[test]
fn error_unit_exponent_beyond_the_limit() {
    // Exponents this large saturated the unit's integer, so m^2000000000 * m^2000000000 passed.
    insta::assert_snapshot!(
        "unit_exponent_beyond_the_limit",
        syntax_error("model m {\n    param a: m^2000000000 = 1\n}\n")
    );
}

#[test]
fn error_unit_with_too_many_factors() {
    // 20 000 factors overflowed the stack of the unit checks; the parser now stops at 500.
    let unit = vec!["m"; 20_000].join("*");
    let rendered = syntax_error(&format!("model m {{\n    param a: {unit} = 1\n}}\n"));
    let diagnostic = &rendered[rendered.find("----- diagnostic -----").expect("diagnostic")..];
    insta::assert_snapshot!(
        "unit_with_too_many_factors",
        diagnostic.lines().filter(|l| l.len() < 200).collect::<Vec<_>>().join("\n")
    );
}

#[test]
fn error_bad_unit_exponent() {
    insta::assert_snapshot!("bad_unit_exponent", syntax_error("model m {\n    param a: m^x = 1\n}\n"));
}

#[test]
fn error_number_as_unit() {
    insta::assert_snapshot!("number_as_unit", syntax_error("model m {\n    param a: 10 = 1\n}\n"));
}

#[test]
fn error_chained_comparison() {
    insta::assert_snapshot!(
        "chained_comparison",
        syntax_error("model m {\n    let a = if 0 < x < 1 { x } else { 0 }\n}\n")
    );
}

#[test]
fn error_range_without_upper_bound() {
    insta::assert_snapshot!(
        "range_without_upper_bound",
        syntax_error("model m {\n    state x[n]: m\n    for i in 1.. {\n        der(x[i]) = 0\n    }\n}\n")
    );
}

#[test]
fn error_unknown_item_keyword() {
    insta::assert_snapshot!(
        "unknown_item_keyword",
        syntax_error("model m {\n    param a: 1 = 1 \"one\"\n    parameter b: 1 = 2\n}\n")
    );
}

#[test]
fn error_missing_closing_brace_at_end_of_file() {
    insta::assert_snapshot!(
        "missing_closing_brace",
        syntax_error("model m {\n    param a: 1 = 1\n    let b = a*2\n")
    );
}

#[test]
fn error_keyword_as_name() {
    insta::assert_snapshot!("keyword_as_name", syntax_error("model m {\n    param in: 1 = 1\n}\n"));
}

#[test]
fn error_stray_token() {
    insta::assert_snapshot!("stray_token", syntax_error("model m {\n    let a = 1 + 2 )\n}\n"));
}

#[test]
fn error_missing_operand() {
    insta::assert_snapshot!("missing_operand", syntax_error("model m {\n    let a = 1 +\n}\n"));
}

#[test]
fn error_if_without_else() {
    insta::assert_snapshot!("if_without_else", syntax_error("model m {\n    let a = if x > 0 { x }\n}\n"));
}

#[test]
fn error_param_in_for_block() {
    insta::assert_snapshot!(
        "param_in_for_block",
        syntax_error("model m {\n    for i in 1..3 {\n        param y: m = 1\n    }\n}\n")
    );
}

#[test]
fn error_text_after_the_model() {
    insta::assert_snapshot!("text_after_model", syntax_error("model m {\n}\nmodel n {\n}\n"));
}

#[test]
fn error_unknown_escape() {
    insta::assert_snapshot!("unknown_escape", syntax_error("model m {\n    param a: 1 = 1 \"a\\tb\"\n}\n"));
}

#[test]
fn error_missing_colon_before_unit() {
    insta::assert_snapshot!("missing_colon", syntax_error("model m {\n    state x m = 0\n}\n"));
}

#[test]
fn error_call_of_a_member() {
    insta::assert_snapshot!("call_of_member", syntax_error("model m {\n    let a = em.T_d(s)\n}\n"));
}

#[test]
fn error_empty_file() {
    insta::assert_snapshot!("empty_file", syntax_error("// nothing here\n"));
}

#[test]
fn error_missing_member_name() {
    insta::assert_snapshot!("missing_member_name", syntax_error("model m {\n    set motor. = 1\n}\n"));
}

#[test]
fn held_with_one_argument() {
    insta::assert_snapshot!(syntax_error(
        "model m {\n    input I: A = 0\n    discrete k: 1 = 1\n    when held(I > 2) { k = 0.95 }\n}\n"
    ));
}

#[test]
fn when_block_with_a_bad_assignment() {
    insta::assert_snapshot!(syntax_error(
        "model m {\n    state x: 1 = 0\n    der(x) = 1\n    discrete d: 1 = 0\n    when x > 1 { d := 1 }\n}\n"
    ));
}

#[test]
fn sums_parse() {
    assert_eq!(sexp(&expr("sum(i in 1..n, F_t[i])")), "(sum i 1 n F_t[i])");
    assert_eq!(
        sexp(&expr("PCD/2*sum(i in 1..n cyclic, x[i+1] - x[i])/eta")),
        "(/ (* (/ PCD 2) (sum i 1 n cyclic (- x[(+ i 1)] x[i]))) eta)"
    );
    assert_eq!(sexp(&expr("sum(j in 1..n, j)^2")), "(^ (sum j 1 n j) 2)");
    // `sum` is not reserved: without `in` after the first name it is a call or a name.
    assert_eq!(sexp(&expr("sum(a, b) + sum")), "(+ sum(a, b) sum)");
    for text in ["sum(i in 1..n, F_t[i])", "1 + sum(k in 1..m cyclic, a[k-1]*b[k])"] {
        check_expr_spans(text, &expr(text));
    }
}
