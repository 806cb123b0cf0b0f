//! Limits that keep a model from exhausting the machine: an array size is at most
//! `afc_runtime::MAX_ARRAY_SIZE` in the model file (refused when compiled, before any allocation)
//! and at run time (refused by `set`).

fn compile(source: &str) -> Result<codegen::Compiled, String> {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("big.model");
    std::fs::write(&path, source).expect("write");
    codegen::compile_file(&path).map_err(|e| e.replace(&dir.path().display().to_string(), "<dir>"))
}

/// The source, then the diagnostic of a model that must not compile.
fn diagnostic(source: &str) -> String {
    let err = compile(source).err().expect("refused");
    format!("{source}\n----- diagnostic -----\n{err}")
}

const BIG: &str = r#"model big "An array too large to allocate" {
    param n: 1 = 4294967296 "number of elements"
    param m_load[n]: kg/s = 0 "loading rate per element"
    state x: kg = 0 "a state"
    der(x) = m_load[1]
}
"#;

#[test]
fn an_array_size_above_the_limit_in_the_model_file() {
    // This passed `model check` and then aborted `model eval`, allocating 34 GB.
    insta::assert_snapshot!(diagnostic(BIG));
}

#[test]
fn an_array_size_above_the_limit_at_run_time() {
    let small = BIG.replace("4294967296", "10");
    let m = codegen::interp::Interpreted::new(compile(&small).expect("compiles").model).expect("structure");
    let mut p = m.default_params();
    let err = m.set_param(&mut p, "n", None, 1e9).expect_err("1e9 elements are refused");
    assert!(err.contains("may be at most 10000000"), "{err}");
    m.set_param(&mut p, "n", None, 1000.0).expect("a size within the limit");
    assert_eq!(p.arrays.iter().map(Vec::len).max(), Some(1000));
}

// ----- Parameter ranges -----

const RANGED: &str = r#"model big "A shaft with declared ranges" {
    param J: kg*m^2 = 2 in (0, inf) "inertia"
    param eta: 1 = 0.95 in (0, 1] "efficiency"
    param c: N*m*s = 0 in [0, inf) "damping"
    param k[3]: 1 = 1 in [0.5, 2] "gains"
    input T: N*m = 0 "torque"
    state w: rad/s = 0 "speed"
    der(w) = k[1]*(eta*T - c*w)/J
}
"#;

#[test]
fn ranges_are_checked_at_run_time_with_the_declaration_line() {
    let c = compile(RANGED).expect("compiles");
    let m = codegen::interp::Interpreted::new(c.model).expect("structure");
    let mut p = m.default_params();
    m.validate(&p).expect("the defaults are inside their ranges");
    // The issue's cases: a zero or negative inertia, an efficiency of 0, -0.95 or 5.
    for (name, index, value) in
        [("J", None, 0.0), ("J", None, -1.0), ("eta", None, 0.0), ("eta", None, -0.95), ("eta", None, 5.0)]
    {
        let mut q = p.clone();
        m.set_param(&mut q, name, index, value).expect("set");
        let err = m.validate(&q).expect_err("outside the range");
        assert!(err.contains(&format!("`{name}` = {value} is outside its admissible range")), "{err}");
        assert!(err.ends_with("big.model:2)") || err.ends_with("big.model:3)"), "names the line: {err}");
    }
    // Closed bounds are admissible; an array is checked element by element.
    m.set_param(&mut p, "eta", None, 1.0).expect("set");
    m.set_param(&mut p, "c", None, 0.0).expect("set");
    m.validate(&p).expect("closed bounds are inside");
    m.set_param(&mut p, "k", Some(3), 2.5).expect("set");
    let err = m.validate(&p).expect_err("k[3] is outside [0.5, 2]");
    assert!(err.contains("`k` = 2.5 is outside its admissible range [0.5, 2]"), "{err}");
}

#[test]
fn a_default_outside_its_range() {
    let bad = RANGED.replace("param eta: 1 = 0.95", "param eta: 1 = 1.2");
    insta::assert_snapshot!(diagnostic(&bad));
}

#[test]
fn an_empty_range() {
    let bad = RANGED.replace("in [0.5, 2]", "in [2, 0.5]");
    insta::assert_snapshot!(diagnostic(&bad));
}

#[test]
fn a_range_bound_in_another_unit() {
    let bad = RANGED.replace("param c: N*m*s = 0 in [0, inf)", "param c: N*m*s = 0 in [0, J)");
    insta::assert_snapshot!(diagnostic(&bad));
}
