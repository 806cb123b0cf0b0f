//! What the model-file tests of this folder share: a small library of models, a folder of them
//! in a temporary directory, and the compiled model or rendered diagnostic of one.

// Each test file of this folder uses a part of what is here.
#![allow(dead_code)]

use std::path::Path;

/// A motor, a gear stage holding a motor, a drive of two gear stages, and a plant holding a drive:
/// parameters at depth 1 (`plant.d`), 2 (`d.gb`) and 3 (`d.gb.m`) below the plant.
pub const PLANT: &[(&str, &str)] = &[
    (
        "motor",
        r#"model motor "A rotor" {
    param J: kg*m^2 = 1 "rotor inertia"
    input T: N*m = 0 "torque on the rotor"
    state w: rad/s = 0 "speed"
    der(w) = T/J
    output w_out: rad/s = w "speed"
}
"#,
    ),
    (
        "gear",
        r#"model gear "A gear stage with its motor" {
    param N: 1 = 10 "ratio"
    component m = motor
    input T_load: N*m = 0 "load on the output shaft"
    connect -T_load/N -> m.T
    output w_out: rad/s = m.w_out/N "output speed"
}
"#,
    ),
    (
        "drive",
        r#"model drive "Two gear stages" {
    component gb = gear
    component gb2 = gear(N = 3, m.J = 2)
    input T_n: N*m = 0 "load on both output shafts"
    connect T_n -> gb.T_load
    connect T_n -> gb2.T_load
    output w_out: rad/s = gb.w_out "output speed"
}
"#,
    ),
    (
        "plant",
        r#"model plant "A plant with one drive" {
    component d = drive(gb.N = 35, gb.m.J = 7)
    output w: rad/s = d.w_out "drive speed"
}
"#,
    ),
];

/// A temporary folder holding the model files of `sets` (name, source), named after the test.
pub fn folder(prefix: &str, test: &str, sets: &[&[(&str, &str)]]) -> tempfile::TempDir {
    let dir = tempfile::Builder::new().prefix(&format!("afc-{prefix}-{test}-")).tempdir().expect("temp dir");
    for (name, text) in sets.iter().flat_map(|s| s.iter()) {
        std::fs::write(dir.path().join(format!("{name}.model")), text).expect("write");
    }
    dir
}

/// The compiled model of `model.model` in `dir`, failing the test with the diagnostic if it does
/// not compile.
pub fn compiled(dir: &Path, model: &str) -> codegen::Compiled {
    codegen::compile_file(&dir.join(format!("{model}.model")))
        .unwrap_or_else(|e| panic!("{model} does not compile:\n{e}"))
}

/// The rendered diagnostic of a model that must not compile, with the folder as `<dir>`.
pub fn diagnostic(dir: &Path, model: &str) -> String {
    match codegen::compile_file(&dir.join(format!("{model}.model"))) {
        Ok(_) => panic!("{model} compiled"),
        Err(e) => e.replace(&dir.display().to_string(), "<dir>"),
    }
}
