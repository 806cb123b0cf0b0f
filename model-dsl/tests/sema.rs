//! Tests of the semantic checks: the real models check clean, and each malformed model gets a
//! snapshot of its source followed by the rendered diagnostics.

use std::fs;
use std::path::{Path, PathBuf};

use model_dsl::diagnostic::render_all;
use model_dsl::sema::{self, Kind};
use model_dsl::source::{self, Program};
use model_dsl::units::Dim;

/// The folder of the real model files.
fn models_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

/// Loads a single-file model from text; the loader must accept it.
fn load_text(source: &str) -> Program {
    match source::try_load_str("test.model", source, Path::new(".")) {
        Ok(program) => program,
        Err(failure) => panic!("the test model does not parse:\n{}", failure.render()),
    }
}

/// The rendered diagnostics of a program that must fail the checks.
fn rendered(program: &Program) -> String {
    match sema::check(program) {
        Ok(_) => panic!("the model checked clean, but it should not"),
        Err(diags) => render_all(&diags, &program.sources),
    }
}

/// The snapshot text of a single-file model: its source, then its diagnostics.
fn snapshot_of(source: &str) -> String {
    let program = load_text(source);
    let rendered = rendered(&program);
    format!("{source}\n----- diagnostic -----\n{rendered}")
}

/// A fresh temporary folder for the files of one composition test.
fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("model-dsl-sema-{}-{test}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("create a temporary folder");
    dir
}

/// Writes model files into a fresh folder, loads the first, and returns the snapshot text of all
/// files followed by the diagnostics. Paths in the diagnostics are shown relative to the folder.
fn composed_snapshot(test: &str, files: &[(&str, &str)]) -> String {
    let dir = temp_dir(test);
    for (name, text) in files {
        fs::write(dir.join(name), text).expect("write a model file");
    }
    let root = dir.join(files[0].0);
    let program = match source::try_load(&root) {
        Ok(program) => program,
        Err(failure) => panic!("the test models do not load:\n{}", failure.render()),
    };
    let rendered = rendered(&program);
    let _ = fs::remove_dir_all(&dir);
    let prefix = format!("{}{}", dir.display(), std::path::MAIN_SEPARATOR);
    let rendered = rendered.replace(&prefix, "");
    let sources: Vec<String> =
        files.iter().map(|(name, text)| format!("// ----- {name} -----\n{text}")).collect();
    format!("{}\n----- diagnostic -----\n{rendered}", sources.join("\n"))
}

#[test]
fn real_models_check_clean() {
    let mut paths: Vec<PathBuf> = fs::read_dir(models_dir())
        .expect("read the models folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "model"))
        .collect();
    paths.sort();
    assert!(!paths.is_empty(), "no model files found");
    for path in paths {
        let program = match source::try_load(&path) {
            Ok(program) => program,
            Err(failure) => panic!("{} does not load:\n{}", path.display(), failure.render()),
        };
        if let Err(diags) = sema::check(&program) {
            panic!("{} does not check clean:\n{}", path.display(), render_all(&diags, &program.sources));
        }
    }
}

#[test]
fn checked_units_and_kinds() {
    let program = source::load(&models_dir().join("induction_motor.model")).expect("load");
    let checked = sema::check(&program).expect("check");
    let em = checked.model("induction_motor_em").expect("the component is checked");
    let t_b = &em.names["T_b"];
    assert_eq!(t_b.kind, Kind::Let);
    assert_eq!(t_b.unit.dim, Dim::energy());
    let psi = &em.names["psi_qs"];
    assert_eq!(psi.kind, Kind::State);
    assert_eq!(psi.unit.per_unit_base.as_deref(), Some("psi_b"));
    let motor = checked.model("induction_motor").expect("the root is checked");
    assert_eq!(motor.names["w_m"].kind, Kind::Speed);
    assert_eq!(motor.names["w_m"].unit.dim.to_string(), "1/s (rad/s or Hz)");
    assert_eq!(motor.component("em").map(|c| c.model.as_str()), Some("induction_motor_em"));
}

#[test]
fn inferred_let_unit() {
    let program = load_text(
        "model m \"\" {\n    param k: N/m = 2\n    param x0: m = 1\n    let f = k*x0\n    output y: N = f\n}\n",
    );
    let checked = sema::check(&program).expect("check");
    assert_eq!(checked.get("m", "f").map(|d| d.unit.dim.to_string()).as_deref(), Some("kg*m/s^2 (N)"));
}

#[test]
fn undefined_name_with_suggestion() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "undefined name" {
    param k: N/m = 2.6e9
    state x: m = 0
    state v: m/s = 0
    der(x) = v
    der(v) = -kk*x
}"#
    ));
}

#[test]
fn wrong_arity() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "wrong arity" {
    param a: 1 = 0.5
    param b: 1 = 2
    output y: 1 = atan2(a) + sat(a, b) + min(a)
}"#
    ));
}

#[test]
fn unknown_function() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "unknown function" {
    param a: 1 = 0.5
    output y: 1 = sine(a) + floor(a)
}"#
    ));
}

#[test]
fn unit_mismatch_in_addition() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "torque plus speed" {
    param T: N*m = 10
    param w: rad/s = 100
    output y: N*m = T + w
}"#
    ));
}

#[test]
fn mismatch_with_declared_unit() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "power declared as torque" {
    param T: N*m = 10
    param w: rad/s = 100
    let P: N*m = T*w
    output y: W = P*w
}"#
    ));
}

#[test]
fn plain_number_added_to_quantity() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "a plain number has no unit" {
    param x: m = 2
    output y: m = 1 + x
}"#
    ));
}

#[test]
fn der_with_wrong_unit() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "der needs unit per second" {
    param v0: m/s = 1
    state x: m = 0
    der(x) = v0*t
}"#
    ));
}

#[test]
fn index_out_of_range_in_non_cyclic_loop() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "x[i+1] in a loop that does not wrap" {
    param n: 1 = 10
    param k: 1/s = 1
    state x[n]: m
    for i in 1..n {
        init x[i] = 0
        der(x[i]) = k*(x[i+1] - x[i])
    }
}"#
    ));
}

#[test]
fn cyclic_loop_wraps_indices() {
    let program = load_text(
        r#"model m "x[i+1] and x[i-1] wrap in a cyclic loop" {
    param n: 1 = 10
    param k: 1/s = 1
    state x[n]: m
    for i in 1..n cyclic {
        init x[i] = 0
        der(x[i]) = k*(x[i+1] - 2*x[i] + x[i-1])
    }
    output first: m = x[1]
    output last: m = x[n]
    output before_last: m = x[n - 1]
}"#,
    );
    if let Err(diags) = sema::check(&program) {
        panic!("{}", render_all(&diags, &program.sources));
    }
}

#[test]
fn constant_index_zero() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "arrays are 1-based" {
    param n: 1 = 3
    param L[n]: m = 1
    output first: m = L[0]
    output past_end: m = L[n+1]
}"#
    ));
}

#[test]
fn invalid_index_forms() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "indices must be simple" {
    param n: 1 = 3
    param g: 1 = 2
    param L[n]: m = 1
    state x[n]: m
    for i in 1..n cyclic {
        init x[i] = 0
        der(x[i]) = L[2*i]/1 + L[g] + x/1
    }
    output y: m = g[1]
}"#
    ));
}

#[test]
fn array_sizes() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "array sizes are counts" {
    param n: 1 = 2.5
    param L: m = 2
    param a[n]: m = 0
    param b[L]: m = 0
    param c[0]: m = 0
    input u: 1 = 0
    param d[u]: m = 0
}"#
    ));
}

#[test]
fn loop_ranges() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "loops run over 1..SIZE" {
    param n: 1 = 3
    param k: 1 = 3
    param c: 1 = 2
    state x[n]: m
    state y[c]: m
    let z: m = 0
    for i in 0..k {
        let a[i]: m = z
    }
    for j in 1..n {
        init x[j] = 0
        der(x[j]) = 0
        init y[j] = 0
        der(y[j]) = 0
    }
}"#
    ));
}

#[test]
fn cyclic_let_definition() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "lets that use each other" {
    param k: 1 = 2
    let a = k*c
    let b = a + 1
    let c = b/2
    output y: 1 = a
}"#
    ));
}

#[test]
fn indexed_let_cycle_and_recurrence() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "an indexed let may not use its own elements" {
    param n: 1 = 5
    param F: N = 1
    state x[n]: m
    for i in 1..n cyclic {
        let T[i]: N = F + T[i-1]
        let S[i]: N = 2*S[i]
        init x[i] = 0
        der(x[i]) = 0
    }
}"#
    ));
}

#[test]
fn missing_der_for_a_state() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "a state without an equation" {
    param k: 1/s = 1
    state x: m = 1
    state v: m/s = 0
    der(x) = v
}"#
    ));
}

#[test]
fn second_der_for_a_state() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "two equations for one state" {
    param k: 1/s = 1
    state x: m = 1
    der(x) = -k*x
    der(x) = k*x
}"#
    ));
}

#[test]
fn der_of_a_parameter() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "der of a parameter" {
    param k: 1/s = 1
    state x: m = 1
    der(x) = -k*x
    der(k) = 0
}"#
    ));
}

#[test]
fn der_of_a_coordinate() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "the compiler derives coordinates' equations" {
    param J: kg*m^2 = 1
    lagrangian {
        coord q -> w: rad
        kinetic = 1/2*J*w^2
    }
    der(q) = w
}"#
    ));
}

#[test]
fn der_in_an_expression() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "der and delta where they are not allowed" {
    param k: 1/s = 1
    state x: m = 1
    der(x) = -k*x
    output v: m/s = der(x)
    output d: m = delta(x)
}"#
    ));
}

#[test]
fn array_state_der_outside_loop() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "an array state needs its der in a loop" {
    param n: 1 = 2
    state x[n]: m = 0
    der(x[1]) = 0
}"#
    ));
}

#[test]
fn init_of_a_parameter() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "init targets states" {
    param k: 1/s = 1
    state x: m = 1
    der(x) = -k*x
    init k = 2
    init x = 3
}"#
    ));
}

#[test]
fn non_constant_param_default() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "defaults must be constant" {
    param a: m = b
    param b: m = 2
    input u: m = 0
    state x: m = 0
    param c: m = x + u
    param d: 1 = t
    der(x) = 0
}"#
    ));
}

#[test]
fn indexing_a_scalar_and_unindexed_array() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "scalars and arrays" {
    param n: 1 = 2
    param L[n]: m = 1
    param k: m = 1
    output y: m = k[1] + L
}"#
    ));
}

#[test]
fn pow_and_functions() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "exponents and function arguments" {
    param x: m = 2
    param p: 1 = 2
    output a: m^2 = x^p
    output b: 1 = sin(x)
    output c: m = sqrt(x)
    output d: 1 = if x { 1 } else { 0 }
    output e: m = if x > 0 { x } else { p }
}"#
    ));
}

#[test]
fn kinetic_energy_with_wrong_unit() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "energy terms" {
    param J: kg*m^2 = 1
    param b: N*m*s = 0.1
    lagrangian {
        coord q -> w: rad
        kinetic = 1/2*J*w
        dissipation = b*w^2
    }
}"#
    ));
}

#[test]
fn generalized_force_unit() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "a force on a rotation is a torque" {
    param M: kg = 1
    param F: N = 1
    lagrangian {
        coord x -> v: m
        coord q -> w: rad
        kinetic = 1/2*M*v^2
        force x = F
        force q = F
        force v = F
    }
}"#
    ));
}

#[test]
fn table_with_non_increasing_x() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "table breakpoints" {
    table T_d(s: 1) -> N*m = linear [(0, 0), (0.5, 100), (0.5, 200), (0.4, 300)]
    table T_one(s: 1) -> N*m = pchip [(0, 0)]
    output y: N*m = T_d(0.2) + T_one(0.1)
}"#
    ));
}

#[test]
fn table_use() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "tables are called with one argument of their unit" {
    param w: rad/s = 1
    table T_w(w: rad/s) -> N*m = linear [(0, 0), (100, 50)]
    output a: N*m = T_w(w, w)
    output b: N*m = T_w(2)
    output c: N*m = T_w
}"#
    ));
}

#[test]
fn duplicate_declaration() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "one name, two declarations" {
    param k: N/m = 1
    input k: N = 0
    param t: s = 1
    output y: N/m = k
}"#
    ));
}

#[test]
fn loop_variable_outside_its_loop() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "loop variables are local" {
    param n: 1 = 2
    state x[n]: m
    for i in 1..n {
        init x[i] = 0
        der(x[i]) = 0
    }
    output y: 1 = i
}"#
    ));
}

#[test]
fn units_and_per_unit_bases() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "unit names" {
    param T: Nm = 1
    param w: rad/sec = 1
    state x: pu(y) = 0
    der(x) = 0
}"#
    ));
}

const MOTOR: &str = r#"model motor "a rotor with a torque input" {
    param J: kg*m^2 = 1
    param P: 1 = 4
    input T_load: N*m = 0
    lagrangian {
        coord theta -> w: rad
        kinetic = 1/2*J*w^2
        force theta = -T_load
    }
    output speed: rad/s = w
}
"#;

const CART: &str = r#"model cart "a mass on a line" {
    param M: kg = 1
    input F: N = 0
    lagrangian {
        coord x -> v: m
        kinetic = 1/2*M*v^2
        force x = F
    }
}
"#;

#[test]
fn connect_to_a_non_input() {
    insta::assert_snapshot!(composed_snapshot(
        "connect",
        &[
            (
                "drive.model",
                r#"model drive "connections" {
    component a = motor
    param T_0: N*m = 1
    connect T_0 -> a.P
    connect T_0 -> a.speed
    connect T_0 -> a.T_load
    connect 2*T_0 -> a.T_load
}
"#,
            ),
            ("motor.model", MOTOR),
        ],
    ));
}

#[test]
fn rigid_coordinates_with_different_units() {
    insta::assert_snapshot!(composed_snapshot(
        "rigid",
        &[
            (
                "drive.model",
                r#"model drive "rigid joints" {
    component a = motor
    component b = motor
    component c = cart
    rigid a.theta, b.theta, c.x
    rigid a.w, b.theta
}
"#,
            ),
            ("motor.model", MOTOR),
            ("cart.model", CART),
        ],
    ));
}

#[test]
fn set_and_member_paths() {
    insta::assert_snapshot!(composed_snapshot(
        "set",
        &[
            (
                "drive.model",
                r#"model drive "set and component names" {
    component a = motor
    set a.J = 2
    set a.J = 3
    set a.T_load = 1
    set a.P = a.J
    set b.J = 1
    output w: rad/s = a.speedd + a.w.x + a
}
"#,
            ),
            ("motor.model", MOTOR),
        ],
    ));
}

#[test]
fn composed_model_checks_clean() {
    let dir = temp_dir("clean");
    fs::write(dir.join("motor.model"), MOTOR).expect("write");
    fs::write(dir.join("cart.model"), CART).expect("write");
    fs::write(
        dir.join("drive.model"),
        r#"model drive "two motors on one shaft, and a cart" {
    component a = motor
    component b = motor
    component c = cart
    param k: N*m = 3
    set a.J = 2
    connect k -> a.T_load
    connect 0 -> b.T_load
    param F0: N = 1
    connect F0*a.P/1 * a.speed/a.speed -> c.F
    rigid a.theta, b.theta
    output w: rad/s = a.w + b.speed
}
"#,
    )
    .expect("write");
    let program = source::load(&dir.join("drive.model")).expect("load");
    let result = sema::check(&program);
    let _ = fs::remove_dir_all(&dir);
    if let Err(diags) = result {
        panic!("{}", render_all(&diags, &program.sources));
    }
}

#[test]
fn composition_unit_mismatches() {
    insta::assert_snapshot!(composed_snapshot(
        "units",
        &[
            (
                "drive.model",
                r#"model drive "units across components" {
    component a = motor
    component c = cart
    param k: N = 3
    set a.J = k
    connect a.speed -> c.F
    connect k -> a.T_load
    init a.theta = 0
    init a.J = 1
}
"#,
            ),
            ("motor.model", MOTOR),
            ("cart.model", CART),
        ],
    ));
}

#[test]
fn cyclic_definition_through_an_output() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "an output used like a let" {
    param x0: m = 1
    let a: m = y + x0
    output y: m = 2*a
}"#
    ));
}

/// Every variant of the real models with one line removed, or one word or number replaced, that
/// still parses is checked without a panic. The result itself is not examined.
#[test]
fn mutated_models_do_not_panic() {
    let dir = models_dir();
    let mut paths: Vec<PathBuf> = fs::read_dir(&dir)
        .expect("read the models folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "model"))
        .collect();
    paths.sort();
    let replacements = ["1", "0", "x", "n", "i", "w_1", "T[2]", "q_1", "der(x)", "delta(q_1)", "pi", "t"];
    let mut checked = 0;
    for path in paths {
        let text = fs::read_to_string(&path).expect("read a model");
        let lines: Vec<&str> = text.lines().collect();
        let mut variants: Vec<String> = Vec::new();
        for skip in 0..lines.len() {
            let kept: Vec<&str> =
                lines.iter().enumerate().filter(|(k, _)| *k != skip).map(|(_, l)| *l).collect();
            variants.push(kept.join("\n"));
        }
        // Each word or number in the code (not in comments or strings) in turn, replaced.
        for (k, (start, word)) in words(&text).into_iter().enumerate() {
            let with = replacements[k % replacements.len()];
            variants.push(format!("{}{with}{}", &text[..start], &text[start + word.len()..]));
        }
        for variant in variants {
            if let Ok(program) = source::load_str("variant.model", &variant, &dir) {
                let _ = sema::check(&program);
                checked += 1;
            }
        }
    }
    assert!(checked > 100, "too few variants parsed: {checked}");
}

/// The words and numbers of a model's code, with their byte offsets, outside comments and strings.
fn words(text: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let bytes = text.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        if c == b'/' && bytes.get(i + 1) == Some(&b'/') {
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
        } else if c == b'"' {
            i += 1;
            while i < bytes.len() && bytes[i] != b'"' {
                i += if bytes[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
        } else if c.is_ascii_alphanumeric() || c == b'_' || c == b'.' {
            let start = i;
            while i < bytes.len()
                && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_' || bytes[i] == b'.')
            {
                i += 1;
            }
            out.push((start, &text[start..i]));
        } else {
            i += 1;
        }
    }
    out
}

// ----- Discrete logic -----

#[test]
fn discrete_logic_checks_clean() {
    let program = load_text(
        r#"model m "a trip, a timer and a reset" {
    param crit: rad/s = 1
    param tau: s = 0.5
    input w_ref: rad/s = 0
    state w: rad/s = 0
    der(w) = if tripped > 0.5 { 0 } else { (w_ref - w)/tau }
    discrete tripped: 1 = 0 "latched trip"
    discrete k: 1 = 1 "modifier"
    discrete since: s = -1
    when w_ref - w > crit or w > 2*crit { tripped = 1 }
    when held(w > crit, 2) { k = 0.95; since = t }
    when w <= crit { k = 1 }
    output trip: 1 = tripped
}"#,
    );
    let checked = sema::check(&program).unwrap_or_else(|d| panic!("{}", render_all(&d, &program.sources)));
    assert_eq!(checked.get("m", "tripped").map(|d| d.kind), Some(Kind::Discrete));
    assert_eq!(checked.get("m", "since").map(|d| d.unit.dim), Some(Dim::time()));
}

#[test]
fn when_assigns_a_non_discrete() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "assigning what is not a discrete variable" {
    param crit: m = 1
    state x: m = 0
    der(x) = 1
    discrete tripped: 1 = 0 "latched trip"
    when x > crit { x = 0  crit = 2  tripped = 1  tripped = 2  trpped = 1 }
}"#
    ));
}

#[test]
fn when_condition_not_a_comparison() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "conditions that are not comparisons" {
    state x: 1 = 0
    der(x) = 1
    discrete d: 1 = 0
    when x { d = 1 }
    when x == 2 { d = 2 }
    when x > 1 and x < 3 { d = 3 }
    when not (x > 1) { d = 4 }
    when x > 1 or held(x > 2, 1) { d = 5 }
    output y: 1 = d + held(x > 1, 1)
}"#
    ));
}

#[test]
fn when_condition_unit_mismatch() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "a speed compared with a torque, a value in the wrong unit" {
    param w_crit: rad/s = 1
    param T_max: N*m = 400
    input T: N*m = 0
    state w: rad/s = 0
    der(w) = 0
    discrete at: s = -1 "when it happened"
    when w > T_max or T > w_crit { at = w }
}"#
    ));
}

#[test]
fn held_with_a_non_time_duration() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "a timer whose duration is a current" {
    param I_diff: A = 2 "current difference"
    input I_mg: A = 0
    input I_tg: A = 0
    discrete k: 1 = 1
    when held(I_mg - I_tg > I_diff, I_diff) { k = 0.95 }
    when held(I_mg > I_tg, 2) { k = I_diff }
}"#
    ));
}

#[test]
fn discrete_declarations() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "discrete variables that are misused" {
    input u: 1 = 0
    state x: m = 0
    der(x) = 1
    discrete d: m = u "initial value from an input"
    discrete e: 1 = 0
    der(e) = 1
    param p: 1 = e
}"#
    ));
}

// ----- Reductions: `sum`, and the functions `floor` and `mod` -----

/// A model that must check clean.
fn checks_clean(source: &str) {
    let program = load_text(source);
    if let Err(diags) = sema::check(&program) {
        panic!("the model should check clean:\n{}", render_all(&diags, &program.sources));
    }
}

#[test]
fn sums_check_clean() {
    checks_clean(
        r#"model m "sums" {
    param n: 1 = 4
    param PCD: m = 0.5
    param eta_sp: 1 = 0.9
    param L: m = 3
    param l: m = 1
    param sum_w: 1 = 1 "a parameter may still be called `sum`"
    param kk: N/m = 10
    state theta: rad = 0
    state w: rad/s = 0
    state x[n]: m
    state v[n]: m/s
    for i in 1..n cyclic {
        let F_t[i]: N = kk*(x[i+1] - x[i])
        let X[i]: m = mod((i - 1)*l + x[i], L)
        der(x[i]) = v[i]
        der(v[i]) = F_t[i]/(1*kg_per)
    }
    param kg_per: kg = 1
    let T_sp: N*m = (PCD/2)*sum(i in 1..n, F_t[i])/eta_sp
    der(theta) = w
    der(w) = -T_sp/(1*J)
    param J: kg*m^2 = 2
    output p: kg*m/s = sum(j in 1..n, kg_per*v[j])
    output s: m = sum(i in 1..n cyclic, x[i+1] - x[i-1])
    output k: 1 = sum(i in 1..n, i)*sum_w
    output laps: 1 = floor(theta/(2*pi))
}"#,
    );
}

#[test]
fn nested_sum() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "a sum in a sum and in a loop" {
    param n: 1 = 4
    param a[n]: m = 1
    state x[n]: m
    for i in 1..n {
        der(x[i]) = sum(j in 1..n, a[j])/(1*s_p)
    }
    param s_p: s = 1
    output total: m = sum(i in 1..n, sum(j in 1..n, a[j]))
}"#
    ));
}

#[test]
fn sum_with_a_bad_range() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "bad ranges" {
    param n: 1 = 4
    param k: 1 = 2
    param a[n]: m = 1
    output s0: m = sum(i in 0..n, a[i])
    output s1: m = sum(i in 1..k, a[i])
    output s2: m = sum(i in 1..n, a[i+1])
    output s3: m = sum(pi in 1..n, a[1])
}"#
    ));
}

#[test]
fn floor_and_mod_units() {
    insta::assert_snapshot!(snapshot_of(
        r#"model m "floor and mod" {
    param L: m = 3
    param T: s = 1
    state x: m = 0
    der(x) = L/T
    output a: 1 = floor(x)
    output b: m = mod(x, T)
    output c: m = mod(x)
}"#
    ));
}
