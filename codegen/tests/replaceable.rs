//! Replaceable components: `redeclare PATH = MODEL` in a component's modifiers or a variant's
//! (`component g = gear(redeclare m = motor_damped)`, `model v extends plant(redeclare d.gb.m = ...)`).
//!
//! The numeric tests check the flattened parameters and equations against what the replacement
//! declares (its own parameters appear, the outer modifiers still apply to it, the outermost
//! replacement wins); each diagnostic is a snapshot: the sources, then the rendered message.

mod common;

use std::path::Path;

use common::{compiled, diagnostic};

// ----- A small library -----

/// Three candidates to replace the motor of the shared library (a motor in a gear stage, two stages
/// in a drive, a drive in a plant): a variant of it, a model of its own with a damping
/// parameter the original lacks, and one whose interface does not fit.
const REPLACEMENTS: &[(&str, &str)] = &[
    (
        "motor_heavy",
        r#"model motor_heavy "A heavier rotor" extends motor(J = 5) {
}
"#,
    ),
    (
        "motor_damped",
        r#"model motor_damped "A rotor with viscous damping" {
    param J: kg*m^2 = 1 "rotor inertia"
    param b: N*m*s/rad = 0.25 "viscous damping"
    input T: N*m = 0 "torque on the rotor"
    state w: rad/s = 0 "speed"
    der(w) = (T - b*w)/J
    output w_out: rad/s = w "speed"
}
"#,
    ),
    (
        "motor_wrong",
        r#"model motor_wrong "A rotor with another interface" {
    param J: kg*m = 1 "not an inertia"
    param T: N = 0 "a parameter where the original has an input"
    state w: rad/s = 0 "speed"
    der(w) = T/J
}
"#,
    ),
];

fn library(test: &str, extra: &[(&str, &str)]) -> tempfile::TempDir {
    common::folder("replaceable", test, &[common::PLANT, REPLACEMENTS, extra])
}

fn default_of(c: &codegen::Compiled, name: &str) -> Option<f64> {
    c.model.params.iter().find(|p| p.name == name).map(|p| p.default)
}

fn shown(c: &codegen::Compiled, dir: &Path) -> String {
    codegen::show::show(&c.model).replace(&dir.display().to_string(), "<dir>")
}

// ----- Replacements at depth 1 to 3 -----

#[test]
fn a_component_replaced_in_its_modifiers_brings_its_own_parameters() {
    let user = r#"model user "a gear stage with a damped motor" {
    component g = gear(redeclare m = motor_damped, m.b = 0.5)
    output w: rad/s = g.w_out "speed"
}
"#;
    let dir = library("depth1", &[("user", user)]);
    let c = compiled(dir.path(), "user");
    assert_eq!(default_of(&c, "g.m.b"), Some(0.5), "the modifier reaches the replacement's own parameter");
    assert_eq!(default_of(&c, "g.m.J"), Some(1.0));
    insta::assert_snapshot!(format!("{user}\n----- result -----\n{}", shown(&c, dir.path())));
}

#[test]
fn a_variant_replaces_a_component_two_levels_down_and_the_outer_modifiers_still_apply() {
    let v = r#"model v "plant with heavy motors" extends plant(redeclare d.gb.m = motor_heavy, redeclare d.gb2.m = motor_heavy) {
}
"#;
    let dir = library("depth2", &[("v", v)]);
    let c = compiled(dir.path(), "v");
    // motor_heavy's own J = 5 is the innermost default; plant's `gb.m.J = 7` and drive's `m.J = 2`
    // are written further out and win, as they would over motor's own J = 1.
    assert_eq!(default_of(&c, "d.gb.m.J"), Some(7.0));
    assert_eq!(default_of(&c, "d.gb2.m.J"), Some(2.0));
    let base = compiled(dir.path(), "plant");
    let equations = |c: &codegen::Compiled| {
        let text = codegen::show::show(&c.model);
        text[text.find("\nstates").expect("states")..].to_string()
    };
    assert_eq!(equations(&c), equations(&base), "a variant of the motor changes no equation");
}

#[test]
fn a_replacement_three_levels_down_from_a_component_of_a_component() {
    let user = r#"model user "a plant whose first motor is damped" {
    component p = plant(redeclare d.gb.m = motor_damped, d.gb.m.b = 2)
    output w: rad/s = p.w "speed"
}
"#;
    let dir = library("depth3", &[("user", user)]);
    let c = compiled(dir.path(), "user");
    assert_eq!(default_of(&c, "p.d.gb.m.b"), Some(2.0));
    assert_eq!(default_of(&c, "p.d.gb.m.J"), Some(7.0), "plant's modifier applies to the replacement");
    assert_eq!(default_of(&c, "p.d.gb2.m.b"), None, "the second stage keeps the plain motor");
    let text = shown(&c, dir.path());
    assert!(text.contains("p.d.gb.m.b"), "the damping term is in the equations:\n{text}");
}

#[test]
fn the_outermost_replacement_wins() {
    let heavy = r#"model heavy "plant with a heavy first motor" extends plant(redeclare d.gb.m = motor_heavy) {
}
"#;
    let damped = r#"model damped "and then a damped one" extends heavy(redeclare d.gb.m = motor_damped) {
}
"#;
    let dir = library("outermost", &[("heavy", heavy), ("damped", damped)]);
    assert_eq!(default_of(&compiled(dir.path(), "heavy"), "d.gb.m.b"), None);
    assert_eq!(default_of(&compiled(dir.path(), "damped"), "d.gb.m.b"), Some(0.25));
    // A variant of `heavy` that replaces nothing keeps heavy's replacement.
    let again = r#"model again "heavy again" extends heavy(d.gb.N = 4) {
}
"#;
    let user = r#"model user "the replaced motor's parameter from outside" {
    component p = again(d.gb.m.J = 3)
    output w: rad/s = p.w "speed"
}
"#;
    let dir = library("inherited", &[("heavy", heavy), ("again", again), ("user", user)]);
    let c = compiled(dir.path(), "user");
    assert_eq!(default_of(&c, "p.d.gb.m.J"), Some(3.0));
    assert_eq!(default_of(&c, "p.d.gb.N"), Some(4.0));
}

// ----- Diagnostics -----

#[test]
fn a_replacement_with_the_wrong_interface() {
    let bad = r#"model bad "a motor that does not fit" {
    component g = gear(redeclare m = motor_wrong)
}
"#;
    let dir = library("wrong-interface", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_redeclared_parameter() {
    let bad = r#"model bad "a parameter is not a component" extends plant(redeclare d.gb.N = motor) {
}
"#;
    let dir = library("parameter", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_misspelled_component_in_a_redeclare() {
    let bad = r#"model bad "a component that is not there" {
    component d = drive(redeclare gb.mm = motor_heavy)
}
"#;
    let dir = library("misspelled", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_component_redeclared_twice() {
    let bad = r#"model bad "two replacements of one motor" {
    component g = gear(redeclare m = motor_heavy, redeclare m = motor_damped)
}
"#;
    let dir = library("twice", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_replacement_that_is_not_found() {
    let bad = r#"model bad "a replacement with no file" {
    component g = gear(redeclare m = motor_missing)
}
"#;
    let dir = library("missing", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_parameter_of_the_replacement_without_the_redeclare() {
    let bad = r#"model bad "the damping of a motor that is not replaced" {
    component g = gear(m.b = 0.5)
}
"#;
    let dir = library("no-redeclare", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}
