//! Snapshots in the style of Gleam and Ruff: each holds a model's source, then what the compiler
//! made of it: the derived first-order equations after Lagrange's equations and flattening
//! (`afc model show`), or the generated Rust (`afc model emit`). A change in the derivation or the
//! emission shows up as a reviewable diff.
//!
//! Every file in `models/` has both snapshots (`every_model_has_both_snapshots` fails for a model
//! without them), and so do the fixtures in `codegen/tests/fixtures/` that the simulator's tests use.
//!
//! Models are compiled from their absolute path, so that the test does not depend on (or change) the
//! process's working directory; the workspace prefix is then taken out of the result, which leaves
//! the paths as a user in the workspace would give them (`models/chain.model:12`).

use std::path::{Path, PathBuf};

// ----- Helpers -----

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("codegen/ lives in the workspace").to_path_buf()
}

/// The workspace-relative form of every path the compiler printed.
fn relative(text: &str) -> String {
    text.replace(&format!("{}/", workspace().display()), "")
}

fn compiled(relative_path: &str) -> codegen::Compiled {
    codegen::compile_file(&workspace().join(relative_path))
        .unwrap_or_else(|e| panic!("{relative_path} does not compile:\n{}", relative(&e)))
}

fn source(relative_path: &str) -> String {
    std::fs::read_to_string(workspace().join(relative_path)).expect("model file")
}

/// The source, then the derived equations.
fn show(relative_path: &str) -> String {
    let shown = codegen::show::show(&compiled(relative_path).model);
    format!("{}\n----- result -----\n{}", source(relative_path), relative(&shown))
}

/// The source, then the generated Rust.
fn emit(relative_path: &str) -> String {
    let code = codegen::emit(&compiled(relative_path)).expect("emits");
    format!("{}\n----- result -----\n{}", source(relative_path), relative(&code))
}

/// The source, then both (for the small fixtures, whose two halves are read together).
fn show_and_emit(relative_path: &str) -> String {
    let c = compiled(relative_path);
    let shown = relative(&codegen::show::show(&c.model));
    let code = relative(&codegen::emit(&c).expect("emits"));
    format!("{}\n----- derived -----\n{shown}\n----- generated -----\n{code}", source(relative_path))
}

/// One test per model and view, so that a failing snapshot names its model.
macro_rules! model_snapshots {
    ($($model:literal: $show:ident, $emit:ident;)*) => {
        $(
            #[test]
            fn $show() {
                insta::assert_snapshot!(show(concat!("models/", $model, ".model")));
            }

            #[test]
            fn $emit() {
                insta::assert_snapshot!(emit(concat!("models/", $model, ".model")));
            }
        )*

        const SNAPSHOTTED_MODELS: &[&str] = &[$($model),*];
    };
}

// ----- The models -----

model_snapshots! {
    "afc_cst": afc_cst_derived_equations, afc_cst_generated_rust;
    "afc_fc_2p2": afc_fc_2p2_derived_equations, afc_fc_2p2_generated_rust;
    "afc_fc_tl": afc_fc_tl_derived_equations, afc_fc_tl_generated_rust;
    "afc_fluid_coupling": afc_fluid_coupling_derived_equations, afc_fluid_coupling_generated_rust;
    "chain": chain_derived_equations, chain_generated_rust;
    "chain_sprocket": chain_sprocket_derived_equations, chain_sprocket_generated_rust;
    "cst": cst_derived_equations, cst_generated_rust;
    "cst_bench": cst_bench_derived_equations, cst_bench_generated_rust;
    "cst_clutch": cst_clutch_derived_equations, cst_clutch_generated_rust;
    "cst_controller": cst_controller_derived_equations, cst_controller_generated_rust;
    "cst_drive": cst_drive_derived_equations, cst_drive_generated_rust;
    "fc_bench": fc_bench_derived_equations, fc_bench_generated_rust;
    "fc_drive": fc_drive_derived_equations, fc_drive_generated_rust;
    "fc_drive_tl": fc_drive_tl_derived_equations, fc_drive_tl_generated_rust;
    "fluid_coupling": fluid_coupling_derived_equations, fluid_coupling_generated_rust;
    "gearbox": gearbox_derived_equations, gearbox_generated_rust;
    "induction_motor": induction_motor_flattened_equations, induction_motor_generated_rust;
    "induction_motor_em": induction_motor_em_derived_equations, induction_motor_em_generated_rust;
    "torque_limiter": torque_limiter_derived_equations, torque_limiter_generated_rust;
    "voltage_source": voltage_source_derived_equations, voltage_source_generated_rust;
}

#[test]
fn every_model_has_both_snapshots() {
    let mut missing = Vec::new();
    for entry in std::fs::read_dir(workspace().join("models")).expect("models/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "model") {
            let stem = path.file_stem().expect("stem").to_string_lossy().into_owned();
            if !SNAPSHOTTED_MODELS.contains(&stem.as_str()) {
                missing.push(stem);
            }
        }
    }
    missing.sort();
    assert!(missing.is_empty(), "models without snapshots (add them to model_snapshots!): {missing:?}");
}

// ----- The fixtures -----

#[test]
fn discrete_demo_events_and_discretes() {
    insta::assert_snapshot!(show("codegen/tests/fixtures/discrete_demo.model"));
}

#[test]
fn discrete_demo_generated_rust() {
    insta::assert_snapshot!(emit("codegen/tests/fixtures/discrete_demo.model"));
}

#[test]
fn trip_system_events_and_discretes() {
    insta::assert_snapshot!(show("codegen/tests/fixtures/trip_system.model"));
}

#[test]
fn profile_demo_show_and_generated_rust() {
    insta::assert_snapshot!(show_and_emit("codegen/tests/fixtures/profile_demo.model"));
}

#[test]
fn sum_demo_generated_rust() {
    insta::assert_snapshot!(show_and_emit("codegen/tests/fixtures/sum_demo.model"));
}

// ----- Diagnostics only the compiler gives -----

/// A diagnostic that only the compiler can give, after the checker passed: the source, then the
/// rendered diagnostic.
fn compiler_diagnostic(name: &str, source: &str) -> String {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join(format!("{name}.model"));
    std::fs::write(&path, source).expect("write");
    let rendered = match codegen::compile_file(&path) {
        Ok(_) => "(compiled without a diagnostic)".to_string(),
        Err(d) => d.replace(&dir.path().display().to_string(), "<dir>"),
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
