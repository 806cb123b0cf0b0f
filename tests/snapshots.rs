//! Snapshots in the style of Gleam and Ruff: each holds the model source, then what the compiler
//! made of it (the derived first-order equations after Lagrange's equations and flattening, or the
//! generated Rust). A change in the derivation or the emission shows up as a reviewable diff.

mod common;

use common::*;

fn snapshot_of(file: &str, result: &str) -> String {
    let source = std::fs::read_to_string(models_dir().join(file)).expect("model file");
    format!("{source}\n----- result -----\n{result}")
}

fn show(file: &str) -> String {
    let c = codegen::compile_file(&std::path::Path::new("models").join(file)).expect("compiles");
    codegen::show::show(&c.model)
}

fn in_workspace<T>(f: impl FnOnce() -> T) -> T {
    // Paths in the output are as the user gives them; tests give them relative to the workspace.
    std::env::set_current_dir(env!("CARGO_MANIFEST_DIR")).expect("workspace");
    f()
}

#[test]
fn gearbox_derived_equations() {
    in_workspace(|| insta::assert_snapshot!(snapshot_of("gearbox.model", &show("gearbox.model"))));
}

#[test]
fn cst_derived_equations() {
    in_workspace(|| insta::assert_snapshot!(snapshot_of("cst.model", &show("cst.model"))));
}

#[test]
fn chain_derived_equations() {
    in_workspace(|| insta::assert_snapshot!(snapshot_of("chain.model", &show("chain.model"))));
}

#[test]
fn induction_motor_flattened_equations() {
    in_workspace(|| {
        insta::assert_snapshot!(snapshot_of("induction_motor.model", &show("induction_motor.model")))
    });
}

#[test]
fn gearbox_generated_rust() {
    in_workspace(|| {
        let c = codegen::compile_file(std::path::Path::new("models/gearbox.model")).expect("compiles");
        insta::assert_snapshot!(snapshot_of("gearbox.model", &codegen::emit(&c).expect("emits")));
    });
}

#[test]
fn chain_generated_rust() {
    in_workspace(|| {
        let c = codegen::compile_file(std::path::Path::new("models/chain.model")).expect("compiles");
        insta::assert_snapshot!(snapshot_of("chain.model", &codegen::emit(&c).expect("emits")));
    });
}

/// A fixture of `codegen/tests/fixtures/` (models with discrete logic that are not part of the
/// simulator's model set): its source, then `show` or the generated Rust.
fn fixture_snapshot(file: &str, emit: bool) -> String {
    let path = std::path::Path::new("codegen/tests/fixtures").join(file);
    let source = std::fs::read_to_string(&path).expect("fixture file");
    let c = codegen::compile_file(&path).expect("compiles");
    let result = if emit { codegen::emit(&c).expect("emits") } else { codegen::show::show(&c.model) };
    format!("{source}\n----- result -----\n{result}")
}

#[test]
fn discrete_demo_events_and_discretes() {
    in_workspace(|| insta::assert_snapshot!(fixture_snapshot("discrete_demo.model", false)));
}

#[test]
fn discrete_demo_generated_rust() {
    in_workspace(|| insta::assert_snapshot!(fixture_snapshot("discrete_demo.model", true)));
}

#[test]
fn trip_system_events_and_discretes() {
    in_workspace(|| insta::assert_snapshot!(fixture_snapshot("trip_system.model", false)));
}

/// Diagnostics that only the compiler can give, after the checker passed: each snapshot holds the
/// source, then the rendered diagnostic.
fn compiler_diagnostic(name: &str, source: &str) -> String {
    let dir = std::env::temp_dir().join(format!("afc-snap-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(format!("{name}.model"));
    std::fs::write(&path, source).expect("write");
    let rendered = match codegen::compile_file(&path) {
        Ok(_) => "(compiled without a diagnostic)".to_string(),
        Err(d) => d.replace(&dir.display().to_string(), "<dir>"),
    };
    format!("{source}\n----- diagnostic -----\n{rendered}")
}

#[test]
fn singular_mass_matrix() {
    let source = r#"model slack "A coordinate with no inertia" {
    param J: kg*m^2 = 2 "inertia of the first shaft"
    input T: N*m = 0 "torque"
    lagrangian {
        coord q_1 -> w_1: rad "first shaft"
        coord q_2 -> w_2: rad "second shaft, which nothing gives inertia"
        kinetic = 1/2*J*w_1^2
        virtual_work = T*delta(q_1) - T*delta(q_2)
    }
}
"#;
    insta::assert_snapshot!(compiler_diagnostic("slack", source));
}

#[test]
fn initial_value_from_an_input() {
    let source = r#"model start "An initial value read from an input" {
    input u: m = 1 "an input"
    state x: m = u "a state"
    der(x) = 0
}
"#;
    insta::assert_snapshot!(compiler_diagnostic("start", source));
}
