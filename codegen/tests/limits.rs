//! Limits that keep a model from exhausting the machine: an array size is at most
//! `afc_runtime::MAX_ARRAY_SIZE` in the model file (refused when compiled, before any allocation)
//! and at run time (refused by `set`).

fn compile(source: &str) -> Result<codegen::Compiled, String> {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("big.model");
    std::fs::write(&path, source).expect("write");
    codegen::compile_file(&path).map_err(|e| e.replace(&dir.path().display().to_string(), "<dir>"))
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
    let err = compile(BIG).err().expect("refused");
    insta::assert_snapshot!(format!("{BIG}\n----- diagnostic -----\n{err}"));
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
