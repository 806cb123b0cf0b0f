//! Paths and names that used to go wrong: a folder or a device given where a model or scenario file
//! is expected is named as what it is (it read "does not exist"), a sweep's name cannot place its
//! result folder outside results/, `model eval --json` writes infinities and NaN as strings (they
//! were `null`), and a sweep metric or an `--input` given twice is an error (the last one won).

use std::path::Path;
use std::process::{Command, Output};

fn afc_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_afc")).current_dir(dir).args(args).output().expect("afc runs")
}

/// The standard error of a command that must fail.
fn failure_in(dir: &Path, args: &[&str]) -> String {
    let out = afc_in(dir, args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{args:?} succeeded: {err}");
    err
}

#[test]
fn a_folder_or_a_device_as_a_model_or_a_scenario() {
    let dir = tempfile::tempdir().expect("temp dir");
    let folder = dir.path().to_str().expect("utf-8 path");
    let err = failure_in(dir.path(), &["simulate", folder, "--t-end", "1"]);
    assert!(err.contains("is a folder, not a model file"), "{err}");
    let err = failure_in(dir.path(), &["run", &format!("{folder}/")]);
    assert!(err.contains("is a folder, not a scenario file"), "{err}");
    if std::path::Path::new("/dev/null").exists() {
        let err = failure_in(dir.path(), &["simulate", "/dev/null", "--t-end", "1"]);
        assert!(err.contains("`/dev/null` is a device or another special file, not a model file"), "{err}");
        let err = failure_in(dir.path(), &["run", "/dev/null"]);
        assert!(err.contains("not a scenario file"), "{err}");
    }
    let missing = format!("{folder}/missing.model");
    let err = failure_in(dir.path(), &["simulate", &missing, "--t-end", "1"]);
    assert!(err.contains("does not exist"), "{err}");
}

#[test]
fn a_scenario_or_sweep_name_cannot_leave_results() {
    // A sweep named `../x` wrote its result folder outside results/ (a scenario's name was checked).
    let dir = tempfile::tempdir().expect("temp dir");
    let scenario =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/fc_bench_startup.toml"))
            .expect("scenario")
            .replacen("name = \"fc_bench_startup\"", "name = \"../x\"", 1);
    assert!(scenario.contains("name = \"../x\""));
    std::fs::write(dir.path().join("s.toml"), scenario).expect("write");
    let err = failure_in(dir.path(), &["run", "s.toml", "--t-end", "0.01"]);
    assert!(err.contains("name = \"../x\""), "{err}");
    assert!(!dir.path().join("x").exists());

    std::fs::write(
        dir.path().join("w.toml"),
        "name = \"../x\"\nscenario = \"fc_bench_startup\"\nmetrics = [\"T_e\"]\n[values]\n\"drive.motor.J\" = [30.0, 40.0]\n",
    )
    .expect("write");
    let err = failure_in(dir.path(), &["sweep", "w.toml"]);
    assert!(err.contains("name = \"../x\": the name `../x` cannot name a result folder"), "{err}");
    assert!(!dir.path().join("x").exists());
}

#[test]
fn model_eval_json_writes_infinities_and_nan_as_strings() {
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::write(
        dir.path().join("div.model"),
        "model div \"A division by a zero parameter\" {\n    param a: 1 = 0 \"zero\"\n    state x: 1 = 0 \"a state\"\n    der(x) = 0\n    output y: 1 = 1/a \"infinite\"\n    output z: 1 = -1/a \"minus infinite\"\n    output w: 1 = sqrt(a - 1) \"not a number\"\n}\n",
    )
    .expect("write");
    let out = afc_in(dir.path(), &["model", "eval", "div.model", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["outputs"]["y"], "inf");
    assert_eq!(v["outputs"]["z"], "-inf");
    assert_eq!(v["outputs"]["w"], "NaN");
}

#[test]
fn a_metric_or_an_input_given_twice() {
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::write(
        dir.path().join("w.toml"),
        "scenario = \"fc_bench_startup\"\nmetrics = [\"T_e\", \"w_m\", \"T_e\"]\n[values]\n\"drive.motor.J\" = [30.0, 40.0]\n",
    )
    .expect("write");
    let err = failure_in(dir.path(), &["sweep", "w.toml"]);
    assert!(err.contains("metrics: \"T_e\" is named twice"), "{err}");

    std::fs::write(
        dir.path().join("m.model"),
        "model m \"A first-order lag\" {\n    input u: 1 = 0 \"input\"\n    state x: 1 = 0 \"state\"\n    der(x) = u - x\n}\n",
    )
    .expect("write");
    let err = failure_in(
        dir.path(),
        &["simulate", "m.model", "--t-end", "1", "--input", "u=1", "--input", "u=0:0,1:2"],
    );
    assert!(err.contains("`u` already has a schedule from an earlier --input"), "{err}");
}
