//! The `afc simulate` and `afc run` commands end to end: the built binary on tiny model files and
//! scenarios in a temporary folder, checked against analytic solutions, and bad scenarios checked for
//! messages that name the key, exit code 1 and no result folder.

mod common;

use common::{afc, DECAY, INTEG};
use std::path::{Path, PathBuf};
use std::process::Output;

fn ok(out: &Output) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "afc failed:\nstdout:\n{stdout}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// Asserts that the command failed with exit code 1 and returns its stderr.
fn fails(out: &Output) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "expected exit code 1; stderr:\n{stderr}");
    stderr
}

fn setup() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("decay.model"), DECAY).unwrap();
    std::fs::write(dir.path().join("integ.model"), INTEG).unwrap();
    dir
}

/// The CSV as its header and rows of numbers.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_string).collect();
    let rows = lines
        .map(|l| {
            l.split(',').map(|v| v.parse::<f64>().unwrap_or_else(|_| panic!("`{v}` in `{l}`"))).collect()
        })
        .collect();
    (header, rows)
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn simulate_writes_a_result_folder_matching_the_analytic_solution() {
    let dir = setup();
    let out = afc(
        dir.path(),
        &[
            "simulate",
            "decay.model",
            "--t-end",
            "1",
            "--set",
            "a=3",
            "--step",
            "1e-3",
            "--interval",
            "0.1",
            "--out",
            "res/decay",
        ],
    );
    let stdout = ok(&out);
    let res = dir.path().join("res/decay");
    assert!(stdout.contains("res/decay"), "{stdout}");
    for f in ["signals.csv", "summary.json", "scenario.toml", "plots/overview.svg", "plots/01_y.svg"] {
        assert!(res.join(f).is_file(), "{f} is missing");
    }
    let (header, rows) = read_csv(&res.join("signals.csv"));
    assert_eq!(header, ["time_s", "y [1]"]);
    assert_eq!(rows.len(), 11);
    for r in &rows {
        assert!((r[1] - (-3.0 * r[0]).exp()).abs() < 1e-11, "{r:?}");
    }
    assert_eq!(rows[3][0], 0.3);
    let s = summary(&res);
    assert_eq!(s["scenario"], "decay");
    assert_eq!(s["model"], "decay");
    assert_eq!(s["integrator"]["method"], "rk4");
    assert_eq!(s["integrator"]["step"], 1e-3);
    assert_eq!(s["steps"], 1000);
    assert_eq!(s["rhs_evals"], 4000);
    assert_eq!(s["samples"], 11);
    assert_eq!(s["events"], serde_json::json!([]));
    let y = &s["signals"]["y"];
    assert!((y["final"].as_f64().unwrap() - (-3.0f64).exp()).abs() < 1e-11);
    assert_eq!(y["max"], 1.0);
    assert_eq!(y["t_max"], 0.0);
    assert_eq!(y["t_min"], 1.0);
    assert_eq!(y["unit"], "1");
    assert!(s["wall_time_s"].as_f64().unwrap() >= 0.0);
    let svg = std::fs::read_to_string(res.join("plots/overview.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("time [s]"));
    // No temporary folder is left next to the result.
    assert_eq!(std::fs::read_dir(dir.path().join("res")).unwrap().count(), 1);

    // The scenario written with the result repeats the run, with the override merged in.
    let copy = std::fs::read_to_string(res.join("scenario.toml")).unwrap();
    assert!(copy.contains("a = 3"), "{copy}");
    let again = afc(dir.path(), &["run", res.join("scenario.toml").to_str().unwrap(), "--out", "again"]);
    ok(&again);
    assert_eq!(
        std::fs::read_to_string(dir.path().join("again/signals.csv")).unwrap(),
        std::fs::read_to_string(res.join("signals.csv")).unwrap()
    );
}

#[test]
fn simulate_takes_input_schedules_and_the_adaptive_method() {
    let dir = setup();
    let out = afc(
        dir.path(),
        &[
            "simulate",
            "integ.model",
            "--t-end",
            "3",
            "--input",
            "u=1:0,1:2",
            "--method",
            "adaptive",
            "--interval",
            "0.5",
            "--out",
            "r",
        ],
    );
    ok(&out);
    let (header, rows) = read_csv(&dir.path().join("r/signals.csv"));
    assert_eq!(header, ["time_s", "y_out [s]"]);
    for r in &rows {
        let exact = 2.0 * (r[0] - 1.0).max(0.0);
        assert!((r[1] - exact).abs() < 1e-12, "{r:?}");
    }
    assert_eq!(summary(&dir.path().join("r"))["integrator"]["method"], "adaptive");
    // A bad schedule on the command line is named.
    let e = fails(&afc(
        dir.path(),
        &["simulate", "integ.model", "--t-end", "3", "--input", "u=1:0,0:2", "--out", "bad"],
    ));
    assert!(e.contains("--input `u=1:0,0:2`") && e.contains("must not decrease"), "{e}");
    assert!(!dir.path().join("bad").exists());
    let e =
        fails(&afc(dir.path(), &["simulate", "integ.model", "--t-end", "3", "--set", "b=1", "--out", "bad"]));
    assert!(e.contains("`b`") && e.contains("u"), "{e}");
    assert!(!dir.path().join("bad").exists());
}

const SCENARIO: &str = r#"
description = "Integral of a step"
system = "integ.model"
t_end = 3.0
[inputs]
u = [[1.0, 0.0], [1.0, 2.0]]
[integrator]
method = "rk4"
step = 1e-3
[record]
interval = 0.01
states = ["y"]
inputs = ["u"]
[per_unit]
y_out = 4.0
[[plot]]
title = "Integral"
signals = ["y_out", "y"]
[[plot]]
title = "Integral in per unit"
signals = ["y_out"]
per_unit = true
"#;

#[test]
fn run_writes_the_scenario_result() {
    let dir = setup();
    std::fs::create_dir(dir.path().join("sc")).unwrap();
    // The model path is relative to the scenario file.
    std::fs::write(dir.path().join("sc/step.toml"), SCENARIO.replace("integ.model", "../integ.model"))
        .unwrap();
    let out = afc(dir.path(), &["run", "sc/step.toml"]);
    let stdout = ok(&out);
    let res = dir.path().join("results/step");
    assert!(stdout.contains("results/step"), "{stdout}");
    let (header, rows) = read_csv(&res.join("signals.csv"));
    assert_eq!(header, ["time_s", "y_out [s]", "y_out [pu]", "y [s]", "u [1]"]);
    assert_eq!(rows.len(), 301);
    for r in &rows {
        let exact = 2.0 * (r[0] - 1.0).max(0.0);
        assert!((r[1] - exact).abs() < 1e-12, "{r:?}");
        assert!((r[2] - exact / 4.0).abs() < 1e-12, "{r:?}");
        assert_eq!(r[1], r[3]);
        assert_eq!(r[4], if r[0] < 1.0 { 0.0 } else { 2.0 });
    }
    let s = summary(&res);
    assert_eq!(s["scenario"], "step");
    assert_eq!(s["description"], "Integral of a step");
    assert_eq!(s["signals"]["y_out"]["base"], 4.0);
    assert!((s["signals"]["y_out"]["final"].as_f64().unwrap() - 4.0).abs() < 1e-12);
    assert_eq!(s["signals"]["u"]["t_max"], 1.0);
    for f in ["plots/01_integral.svg", "plots/02_integral_in_per_unit.svg", "plots/overview.svg"] {
        assert!(res.join(f).is_file(), "{f} is missing");
    }
    assert_eq!(
        std::fs::read_to_string(res.join("scenario.toml")).unwrap(),
        SCENARIO.replace("integ.model", "../integ.model")
    );

    // Overrides on the command line, into the same folder, which is replaced.
    let out =
        afc(dir.path(), &["run", "sc/step.toml", "--t-end", "2", "--set", "u=1", "--method", "adaptive"]);
    ok(&out);
    let s = summary(&res);
    assert_eq!(s["t_end"], 2.0);
    assert_eq!(s["integrator"]["method"], "adaptive");
    assert!((s["signals"]["y"]["final"].as_f64().unwrap() - 2.0).abs() < 1e-9);
    assert_eq!(s["overrides"], serde_json::json!(["--set u=1", "--t-end 2", "--method adaptive"]));
    let copy = std::fs::read_to_string(res.join("scenario.toml")).unwrap();
    assert!(copy.starts_with("# Run with the command-line overrides --set u=1"), "{copy}");
    assert_eq!(std::fs::read_dir(dir.path().join("results")).unwrap().count(), 1);
}

/// Writes the scenario `text` and runs it; it must fail without writing a result folder.
fn bad(dir: &Path, text: &str) -> String {
    let path: PathBuf = dir.join("bad.toml");
    std::fs::write(&path, text).unwrap();
    let e = fails(&afc(dir, &["run", "bad.toml", "--out", "bad_result"]));
    assert!(!dir.join("bad_result").exists(), "a result folder was written for a bad scenario");
    assert!(!dir.join("results").exists(), "a result folder was written for a bad scenario");
    assert!(e.contains("bad.toml"), "the message names the file: {e}");
    e
}

#[test]
fn bad_scenarios_name_the_key_and_write_nothing() {
    let dir = setup();
    let d = dir.path();
    let e = bad(d, &SCENARIO.replace("t_end = 3.0", "t_end = 3.0\nt_stop = 4.0"));
    assert!(e.contains("t_stop") && e.contains("`t_end`") && e.contains("`integrator`"), "{e}");
    let e = bad(d, &SCENARIO.replace("step = 1e-3", "step = 1e-3\nstpe = 2"));
    assert!(e.contains("stpe") && e.contains("`step`"), "{e}");
    let e = bad(d, &SCENARIO.replace("u = [[1.0, 0.0], [1.0, 2.0]]", "u = [[1.0, 0.0], [0.5, 2.0]]"));
    assert!(e.contains("[inputs] u") && e.contains("must not decrease") && e.contains("0.5"), "{e}");
    let e = bad(d, &SCENARIO.replace("u = [[1.0, 0.0], [1.0, 2.0]]", "u = [[1.0, 0.0], [2.0]]"));
    assert!(e.contains("[inputs] u") && e.contains("[time, value]"), "{e}");
    let e = bad(d, &SCENARIO.replace("u = [[1.0, 0.0], [1.0, 2.0]]", "v = 3.0"));
    assert!(e.contains("[inputs] v") && e.contains("no input `v`") && e.contains("inputs are: u"), "{e}");
    let e = bad(d, &SCENARIO.replace("t_end = 3.0", "t_end = 0.0"));
    assert!(e.contains("t_end = 0"), "{e}");
    let e = bad(d, &SCENARIO.replace("step = 1e-3", "step = -1e-3"));
    assert!(e.contains("[integrator] step = -0.001"), "{e}");
    let e = bad(d, &SCENARIO.replace("method = \"rk4\"", "method = \"euler\""));
    assert!(e.contains("euler") && e.contains("`rk4`") && e.contains("`adaptive`"), "{e}");
    let e = bad(d, &SCENARIO.replace("states = [\"y\"]", "states = [\"z\"]"));
    assert!(e.contains("no state `z`") && e.contains("states are: y"), "{e}");
    let e = bad(d, &SCENARIO.replace("y_out = 4.0", "q = 4.0"));
    assert!(e.contains("[per_unit] q"), "{e}");
    let e = bad(d, &SCENARIO.replace("signals = [\"y_out\", \"y\"]", "signals = [\"y_out\", \"w\"]"));
    assert!(e.contains("[[plot]] #1 \"Integral\"") && e.contains("`w`"), "{e}");
    let e = bad(d, &SCENARIO.replace("[inputs]", "[params]\nk = 2\n[inputs]"));
    assert!(e.contains("[params] \"k\" = 2") && e.contains("no parameter `k`"), "{e}");
    let e = bad(d, &SCENARIO.replace("integ.model", "missing.model"));
    assert!(e.contains("missing.model") && e.contains("does not exist"), "{e}");
    let e = bad(d, &SCENARIO.replace("system = \"integ.model\"", "system = \"no_such_model\""));
    assert!(e.contains("no_such_model") && e.contains("compiled models are"), "{e}");
    // Command-line overrides are checked the same way.
    std::fs::write(d.join("good.toml"), SCENARIO).unwrap();
    let e = fails(&afc(d, &["run", "good.toml", "--set", "zz=1", "--out", "bad_result"]));
    assert!(e.contains("--set `zz=1`"), "{e}");
    let e = fails(&afc(d, &["run", "good.toml", "--method", "euler", "--out", "bad_result"]));
    assert!(e.contains("--method euler"), "{e}");
    assert!(!d.join("bad_result").exists());
}

#[test]
fn run_lists_and_finds_built_in_scenarios() {
    let dir = setup();
    let stdout = ok(&afc(dir.path(), &["run", "--list"]));
    assert!(stdout.contains("scenarios"), "{stdout}");
    let e = fails(&afc(dir.path(), &["run", "no_such_scenario_here"]));
    assert!(e.contains("no built-in scenario `no_such_scenario_here`"), "{e}");
}

#[test]
fn a_folder_that_is_not_a_result_is_not_replaced() {
    let dir = setup();
    std::fs::create_dir(dir.path().join("notes")).unwrap();
    std::fs::write(dir.path().join("notes/keep.txt"), "keep").unwrap();
    let e = fails(&afc(
        dir.path(),
        &["simulate", "decay.model", "--t-end", "0.1", "--step", "1e-3", "--out", "notes"],
    ));
    assert!(e.contains("not an afc result folder"), "{e}");
    assert!(dir.path().join("notes/keep.txt").is_file());
}

/// The integral with a per-unit base declared in the model, `base 2*T_b` of a parameter: with no
/// `[per_unit]` table the per-unit column divides by it, it follows a run-time `--set` of the
/// parameter, and a scenario's `[per_unit]` entry overrides it. The expected values are the exact
/// integral of the step, 2 (t - 1), over each base.
#[test]
fn a_base_declared_in_the_model_gives_the_per_unit_column_and_the_scenario_overrides_it() {
    let dir = setup();
    let based = r#"
model based "integral of the input, with a per-unit base" {
    param T_b: s = 1.5 "half the base"
    input u: 1 = 0 "integrand"
    state y: s = 0 "integral"
    der(y) = u
    output y_out: s = y "integral" base 2*T_b
}
"#;
    std::fs::write(dir.path().join("based.model"), based).unwrap();
    let scenario = |extra: &str| {
        format!(
            "system = \"based.model\"\nt_end = 3.0\n[inputs]\nu = [[1.0, 0.0], [1.0, 2.0]]\n[integrator]\nmethod = \"rk4\"\nstep = 1e-3\n[record]\ninterval = 0.5\n{extra}"
        )
    };
    let per_unit_column = |name: &str, args: &[&str]| {
        let mut all = vec!["run", name];
        all.extend_from_slice(args);
        ok(&afc(dir.path(), &all));
        let (header, rows) = read_csv(
            &dir.path().join(format!("results/{}", name.trim_end_matches(".toml"))).join("signals.csv"),
        );
        assert_eq!(header, ["time_s", "y_out [s]", "y_out [pu]"]);
        rows.iter().map(|r| (r[0], r[2])).collect::<Vec<_>>()
    };
    let check = |rows: Vec<(f64, f64)>, base: f64| {
        for (t, pu) in rows {
            let exact = 2.0 * (t - 1.0).max(0.0) / base;
            assert!((pu - exact).abs() < 1e-12, "t {t}: {pu} against {exact} (base {base})");
        }
    };
    std::fs::write(dir.path().join("model_base.toml"), scenario("")).unwrap();
    check(per_unit_column("model_base.toml", &[]), 3.0);
    std::fs::write(dir.path().join("set_base.toml"), scenario("")).unwrap();
    check(per_unit_column("set_base.toml", &["--set", "T_b=4"]), 8.0);
    std::fs::write(dir.path().join("override.toml"), scenario("[per_unit]\ny_out = 5.0\n")).unwrap();
    check(per_unit_column("override.toml", &[]), 5.0);
}
