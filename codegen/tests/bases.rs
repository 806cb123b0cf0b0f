//! Per-unit bases declared on outputs (`output NAME: UNIT = EXPR "doc" base EXPR`): the base is a
//! constant of parameters at any depth, computed from the parameters as they are set, and shown by
//! `afc model show`. The numeric test checks the interpreter's bases against the expressions
//! evaluated by hand; each diagnostic is a snapshot: the source, then the rendered message.

mod common;

use common::diagnostic;

const MOTOR: &str = r#"model motor "A rotor with its rating" {
    param J: kg*m^2 = 2 "rotor inertia"
    param T_FL: N*m = 500 "full-load torque"
    input T: N*m = 0 "torque on the rotor"
    state w: rad/s = 0 "speed"
    der(w) = T/J
    output w_out: rad/s = w "speed"
}
"#;

const DRIVE: &str = r#"model drive "A motor behind a gear" {
    param N: 1 = 10 "ratio"
    component m = motor
    input T_n: N*m = 0 "load on the output shaft"
    connect -T_n/N -> m.T
    output w_out: rad/s = m.w_out/N "output speed"
}
"#;

fn folder(test: &str, extra: &[(&str, &str)]) -> tempfile::TempDir {
    common::folder("bases", test, &[&[("motor", MOTOR), ("drive", DRIVE)], extra])
}

#[test]
fn bases_from_parameters_two_components_down_follow_the_parameters() {
    let plant = r#"model plant "A drive with per-unit outputs" {
    param w_top: rad/s = 150 "motor speed base"
    component d = drive(m.T_FL = 600)
    input T_load: N*m = 0 "load torque"
    connect T_load -> d.T_n
    output T_out: N*m = T_load "load torque" base d.m.T_FL*d.N
    output w: rad/s = d.w_out "output speed" base w_top/d.N
    output w_raw: rad/s = d.w_out "output speed, with no base"
}
"#;
    let dir = folder("depth", &[("plant", plant)]);
    let c = codegen::compile_file(&dir.path().join("plant.model")).expect("compiles");
    let shown = codegen::show::show(&c.model).replace(&dir.path().display().to_string(), "<dir>");
    insta::assert_snapshot!(format!("{plant}\n----- result -----\n{shown}"));
    let m = codegen::interp::Interpreted::new(c.model).expect("structure");
    let mut p = m.default_params();
    // By hand: T_FL*N = 600*10, 150/N = 15; none for w_raw.
    assert_eq!(m.output_bases(&p), [Some(6000.0), Some(15.0), None]);
    m.set_param(&mut p, "d.N", None, 20.0).expect("d.N is not structural");
    assert_eq!(m.output_bases(&p), [Some(12000.0), Some(7.5), None]);
}

#[test]
fn a_base_in_another_unit() {
    let bad = r#"model bad "a speed base for a torque" {
    component d = drive
    input T_load: N*m = 0 "load torque"
    connect T_load -> d.T_n
    output T_out: N*m = T_load "load torque" base d.m.J
}
"#;
    let dir = folder("unit", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_base_that_is_not_constant() {
    let bad = r#"model bad "a base that moves with the state" {
    component d = drive
    output w: rad/s = d.w_out "output speed" base d.w_out
}
"#;
    let dir = folder("constant", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}

#[test]
fn a_base_of_an_indexed_output() {
    let bad = r#"model bad "a profile with a base" {
    param n: 1 = 3 "elements"
    param v: m/s = 1 "speed"
    state x[n]: m = 0 "positions"
    for i in 1..n {
        der(x[i]) = v
        output x_out[i]: m = x[i] "position" base 2
    }
}
"#;
    let dir = folder("indexed", &[("bad", bad)]);
    insta::assert_snapshot!(diagnostic(dir.path(), "bad"));
}
