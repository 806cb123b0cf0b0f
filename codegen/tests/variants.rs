//! Variants: a component's modifiers (`component d = drive(gb.N = 35)`), `set` through components
//! (`set d.gb.m.J = 9`) and whole models that extend another (`model v extends plant(d.gb.N = 40)`).
//!
//! Each numeric test checks the flattened parameter defaults against the value the modifier wrote
//! (the outermost one wins, as in Modelica), and that a variant has exactly its base's equations;
//! each diagnostic is a snapshot: the sources, then the rendered message.

mod common;

use common::{compiled, diagnostic};

// ----- A small library -----

fn library(test: &str, extra: &[(&str, &str)]) -> tempfile::TempDir {
    common::folder("variants", test, &[common::PLANT, extra])
}

fn default_of(c: &codegen::Compiled, name: &str) -> f64 {
    let names: Vec<&str> = c.model.params.iter().map(|p| p.name.as_str()).collect();
    c.model
        .params
        .iter()
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("no `{name}` in {names:?}"))
        .default
}

// ----- Modifiers at depth 1 to 3 -----

#[test]
fn component_modifiers_reach_one_two_and_three_levels_down() {
    let dir = library("depths", &[]);
    let c = compiled(dir.path(), "plant");
    // Depth 1 (drive's own modifier of its component gb2), 2 and 3 (plant's modifiers of d).
    assert_eq!(default_of(&c, "d.gb2.N"), 3.0);
    assert_eq!(default_of(&c, "d.gb2.m.J"), 2.0);
    assert_eq!(default_of(&c, "d.gb.N"), 35.0);
    assert_eq!(default_of(&c, "d.gb.m.J"), 7.0);
}

#[test]
fn set_reaches_through_components_and_the_outermost_default_wins() {
    let deep = r#"model deep "set at depth 3, over the drive's own modifier" {
    component d = drive
    set d.gb2.m.J = 9
    set d.gb.N = 12
    output w: rad/s = d.w_out "drive speed"
}
"#;
    let dir = library("deep-set", &[("deep", deep)]);
    let c = compiled(dir.path(), "deep");
    assert_eq!(default_of(&c, "d.gb2.m.J"), 9.0, "the plant's set wins over drive's modifier m.J = 2");
    assert_eq!(default_of(&c, "d.gb2.N"), 3.0);
    assert_eq!(default_of(&c, "d.gb.N"), 12.0);
}

#[test]
fn a_variant_is_its_base_with_new_defaults() {
    let variant = r#"model variant "plant with another ratio" extends plant(d.gb.N = 40) {
}
"#;
    let dir = library("variant", &[("variant", variant)]);
    let (v, base) = (compiled(dir.path(), "variant"), compiled(dir.path(), "plant"));
    assert_eq!(v.model.name, "variant");
    assert_eq!(default_of(&v, "d.gb.N"), 40.0, "the variant's modifier wins over plant's gb.N = 35");
    assert_eq!(default_of(&v, "d.gb.m.J"), 7.0, "plant's other modifier stays");
    // Everything else is the base's: the same states, inputs, outputs and equations.
    let show = |c: &codegen::Compiled| {
        let text = codegen::show::show(&c.model);
        text[text.find("\nstates").expect("states")..].to_string()
    };
    assert_eq!(show(&v), show(&base).replace("d.gb.N: 1 = 35.0", "d.gb.N: 1 = 40.0"));
    let names = |c: &codegen::Compiled| c.model.outputs.iter().map(|o| o.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(&v), names(&base));
}

#[test]
fn a_variant_used_as_a_component_and_a_variant_of_a_variant() {
    let variant = r#"model variant "plant with another ratio" extends plant(d.gb.N = 40) {
}
"#;
    let again = r#"model again "a variant of the variant" extends variant(d.gb.m.J = 5) {
}
"#;
    let user = r#"model user "a variant as a component" {
    component p = again(d.gb2.N = 4)
    output w: rad/s = p.w "speed"
}
"#;
    let dir = library("variant-of-variant", &[("variant", variant), ("again", again), ("user", user)]);
    let c = compiled(dir.path(), "user");
    assert_eq!(default_of(&c, "p.d.gb.N"), 40.0);
    assert_eq!(default_of(&c, "p.d.gb.m.J"), 5.0);
    assert_eq!(default_of(&c, "p.d.gb2.N"), 4.0);
    assert_eq!(c.model.outputs.iter().map(|o| o.name.as_str()).collect::<Vec<_>>(), ["w"]);
}

#[test]
fn the_flattened_equations_of_a_variant() {
    let variant = r#"model variant "plant with another ratio" extends plant(d.gb.N = 40) {
}
"#;
    let dir = library("variant-show", &[("variant", variant)]);
    let shown = codegen::show::show(&compiled(dir.path(), "variant").model)
        .replace(&dir.path().display().to_string(), "<dir>");
    insta::assert_snapshot!(format!("{variant}\n----- result -----\n{shown}"));
}

// ----- Diagnostics -----

#[test]
fn a_misspelled_modifier_target() {
    let bad = r#"model bad "a modifier of a parameter that is not there" {
    component d = drive(gb.Nx = 35)
}
"#;
    let dir = library("misspelled", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_misspelled_component_in_a_modifier_path() {
    let bad = r#"model bad "a modifier through a component that is not there" {
    component d = drive(gbx.m.J = 3)
}
"#;
    let dir = library("misspelled-component", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_unit_mismatch_in_a_modifier() {
    let bad = r#"model bad "a length given to a ratio" {
    param L: m = 2 "a length"
    component d = drive(gb.N = L)
}
"#;
    let dir = library("unit", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_modifier_of_a_state() {
    let bad = r#"model bad "a state is not a parameter" {
    component d = drive(gb.m.w = 1)
}
"#;
    let dir = library("state", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_parameter_set_by_a_modifier_and_by_set() {
    let bad = r#"model bad "two new defaults for one parameter" {
    component d = drive(gb.N = 35)
    set d.gb.N = 36
}
"#;
    let dir = library("twice", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_variant_with_items_of_its_own() {
    let bad = r#"model bad "a variant that declares" extends plant(d.gb.N = 40) {
    param k: 1 = 2 "not allowed here"
}
"#;
    let dir = library("variant-items", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_variant_modifier_that_names_a_parameter() {
    let bad = r#"model bad "a variant's values are constants" extends plant(d.gb.N = N) {
}
"#;
    let dir = library("variant-name", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_variant_of_a_missing_model() {
    let bad = r#"model bad "extends a model that is not there" extends plantx(d.gb.N = 40) {
}
"#;
    let dir = library("variant-missing", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

// ----- Structural parameters -----

#[test]
fn a_structural_parameter_set_at_run_time_is_refused() {
    // `n` feeds the default of d.gb.N when the model is compiled: a run-time value would leave
    // d.gb.N behind, so the interpreter refuses it and names the variant to write instead.
    let counted = r#"model counted "a count that another default is derived from" {
    param n: 1 = 2 "number of stages"
    component d = drive(gb.N = 10*n)
    output w: rad/s = d.w_out "drive speed"
}
"#;
    let dir = library("structural", &[("counted", counted)]);
    let c = compiled(dir.path(), "counted");
    assert_eq!(default_of(&c, "d.gb.N"), 20.0);
    let n = c.model.params.iter().find(|p| p.name == "n").expect("n");
    assert_eq!(n.derived, ["d.gb.N"]);
    let m = codegen::interp::Interpreted::new(c.model).expect("structure");
    let mut p = m.default_params();
    m.set_param(&mut p, "d.gb.N", None, 25.0).expect("a parameter nothing is derived from can be set");
    let refused = m.set_param(&mut p, "n", None, 3.0).expect_err("n is structural");
    insta::assert_snapshot!(refused);
}

// ----- Defaults derived from components' parameters -----

#[test]
fn a_default_from_a_component_parameter_at_depth_one_to_three() {
    // Hand derivation: d.gb.m.J = 7 and d.gb.N = 35 (plant's modifiers), d.gb2.N = 3 (drive's
    // modifier); so J_out = 7*35^2 = 8575, ratio = 35/3, and the set gives d.gb2.m.J = 2*35 = 70.
    let derived = r#"model derived "defaults computed from the components' parameters" {
    component p = plant
    param J_unit: kg*m^2 = 1 "one inertia unit"
    param J_out: kg*m^2 = p.d.gb.m.J*p.d.gb.N^2 "the rotor inertia referred to the output"
    param ratio: 1 = p.d.gb.N/p.d.gb2.N "the ratio of the two stages"
    set p.d.gb2.m.J = 2*p.d.gb.N*J_unit
    output w: rad/s = p.w "speed"
}
"#;
    let dir = library("derived", &[("derived", derived)]);
    let c = compiled(dir.path(), "derived");
    assert_eq!(default_of(&c, "J_out"), 8575.0);
    assert_eq!(default_of(&c, "ratio"), 35.0 / 3.0);
    assert_eq!(default_of(&c, "p.d.gb2.m.J"), 70.0);
    // What a default was computed from cannot change at run time: it is structural.
    let n = c.model.params.iter().find(|p| p.name == "p.d.gb.N").expect("p.d.gb.N");
    assert_eq!(n.derived, ["J_out", "ratio", "p.d.gb2.m.J"]);
}

#[test]
fn a_sibling_component_parameter_in_a_modifier() {
    // e's second stage takes its ratio from d's first stage: 35 (d's modifier) + 1.
    let sibling = r#"model sibling "a modifier computed from a sibling component" {
    component d = drive(gb.N = 35)
    component e = drive(gb2.N = d.gb.N + 1)
    output w: rad/s = d.w_out "drive speed"
}
"#;
    let dir = library("sibling", &[("sibling", sibling)]);
    let c = compiled(dir.path(), "sibling");
    assert_eq!(default_of(&c, "e.gb2.N"), 36.0);
    assert_eq!(default_of(&c, "e.gb.N"), 10.0, "e's own first stage keeps gear's default");
}

#[test]
fn a_let_uses_a_parameter_two_components_down() {
    // A let is computed during the run, so the parameter stays free to change.
    let deep = r#"model deep "a let of a deeper parameter" {
    component d = drive
    let J_ref: kg*m^2 = d.gb.m.J*d.gb.N^2
    output J_out: kg*m^2 = J_ref "the rotor inertia referred to the output"
}
"#;
    let dir = library("deep-let", &[("deep", deep)]);
    let c = compiled(dir.path(), "deep");
    let m = codegen::interp::Interpreted::new(c.model).expect("structure");
    let mut p = m.default_params();
    m.set_param(&mut p, "d.gb.N", None, 4.0).expect("d.gb.N is not structural");
    // Hand check at the defaults: 1 kg m2 * 10^2 = 100 kg m2; with d.gb.N = 4, 16 kg m2.
    let out = |p: &codegen::interp::ParamValues| {
        let mut x = vec![0.0; m.n_states(p)];
        m.initial_state(p, &mut x);
        let u: Vec<f64> = m.model.inputs.iter().map(|i| i.default).collect();
        let mut y = vec![0.0; m.model.outputs.len()];
        m.outputs(0.0, &x, &u, p, &mut y);
        y[0]
    };
    assert_eq!(out(&m.default_params()), 100.0);
    assert_eq!(out(&p), 16.0);
}

#[test]
fn a_default_that_depends_on_itself_through_a_component() {
    let bad = r#"model bad "a default and a modifier that need each other" {
    param N_0: 1 = d.gb.N "the ratio of the drive"
    component d = drive(gb.N = 2*N_0)
}
"#;
    let dir = library("derived-cycle", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_default_from_a_component_let() {
    let bad = r#"model bad "a let is not constant" {
    component d = drive
    param w_0: rad/s = d.w_out "the drive's output speed"
}
"#;
    let dir = library("derived-let", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_misspelled_component_parameter_in_a_default() {
    let bad = r#"model bad "a parameter that is not there" {
    component d = drive
    param N_0: 1 = d.gb.Nx "the ratio of the drive"
}
"#;
    let dir = library("derived-misspelled", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn an_equation_that_reaches_a_deep_state() {
    let bad = r#"model bad "only parameters are reached deeper than one level" {
    component d = drive
    output w: rad/s = d.gb.m.w "the motor speed"
}
"#;
    let dir = library("deep-state", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}
