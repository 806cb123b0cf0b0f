//! Flags and file entries that contradict each other or do nothing are errors that say so (they
//! were resolved silently): `--set` and `--input` for one input, a repeated `--set`, `--step` with
//! a method that chooses its own steps and `--rtol`/`--atol` with a fixed-step one, the same in
//! scenario files; a sweep `set` entry without `=`; and `afc identify` on data that gives no
//! finite answer, or a negative friction coefficient (a warning).

use std::path::Path;

mod common;

use common::{afc, INTEG};

/// The standard error of a command that must fail with exit code 1, having written nothing.
fn failure(dir: &Path, args: &[&str]) -> String {
    let out = afc(dir, args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
    assert!(!dir.join("o").exists(), "{args:?} wrote its result");
    err
}

fn setup() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::write(dir.path().join("integ.model"), INTEG).expect("write");
    std::fs::write(dir.path().join("decay.model"), common::DECAY).expect("write");
    dir
}

#[test]
fn set_and_input_for_one_input_or_a_repeated_set() {
    let dir = setup();
    let d = dir.path();
    let base = ["simulate", "integ.model", "--t-end", "1", "--out", "o"];
    let e = failure(d, &[&base[..], &["--input", "u=0:0,1:1", "--set", "u=3"]].concat());
    assert!(e.contains("--set `u=3` and --input `u=0:0,1:1` both give that input; give it once"), "{e}");
    let e = failure(d, &[&base[..], &["--set", "u=1", "--set", "u=2"]].concat());
    assert!(e.contains("--set `u=2`: `u` is already set by --set `u=1`; give each once"), "{e}");
    // `afc run --set` over the scenario file's [inputs] is an ordinary override.
    std::fs::write(
        d.join("s.toml"),
        "system = \"integ.model\"\nt_end = 1.0\n[integrator]\nstep = 1e-3\n[inputs]\nu = 1.0\n",
    )
    .unwrap();
    let out = afc(d, &["run", "s.toml", "--set", "u=2", "--out", "r"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn an_integrator_flag_the_method_ignores() {
    let dir = setup();
    let d = dir.path();
    let base = ["simulate", "decay.model", "--t-end", "1", "--out", "o"];
    for (flags, want) in [
        (
            &["--method", "adaptive", "--step", "1e-3"][..],
            "--step 0.001: the adaptive method does not use --step (it applies to rk4 and verlet)",
        ),
        (&["--method", "rodas", "--step", "1e-3"][..], "--step 0.001: the rodas method does not use --step"),
        (
            &["--rtol", "1e-6"][..],
            "--rtol 0.000001: the rk4 method does not use --rtol (it applies to adaptive and rodas)",
        ),
        (&["--method", "verlet", "--atol", "1e-9"][..], "the verlet method does not use --atol"),
    ] {
        let e = failure(d, &[&base[..], flags].concat());
        assert!(e.contains(want), "{flags:?}: {e}");
    }
}

#[test]
fn an_integrator_key_the_scenario_s_method_ignores() {
    let dir = setup();
    let d = dir.path();
    let scenario = |integrator: &str| {
        std::fs::write(
            d.join("s.toml"),
            format!("system = \"decay.model\"\nt_end = 1.0\n[integrator]\n{integrator}\n"),
        )
        .unwrap();
    };
    scenario("method = \"adaptive\"\nstep = 1e-3");
    let e = failure(d, &["run", "s.toml", "--out", "o"]);
    assert!(
        e.contains(
            "[integrator] step = 0.001: method = \"adaptive\" chooses its own steps, so step has no effect"
        ),
        "{e}"
    );
    scenario("method = \"rk4\"\nstep = 1e-3\nrtol = 1e-6");
    let e = failure(d, &["run", "s.toml", "--out", "o"]);
    assert!(
        e.contains(
            "[integrator] rtol = 0.000001: method = \"rk4\" takes a fixed step, so rtol has no effect"
        ),
        "{e}"
    );
    // `--method` on the command line overrides the file's method, and the settings of the file's
    // method do not follow it to the new one (as its fixed step did not before).
    scenario("method = \"adaptive\"\nrtol = 1e-6\nmax_step = 0.1");
    let out = afc(d, &["run", "s.toml", "--method", "rk4", "--out", "r"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // `afc run --step` is for the fixed-step methods, the file's or the one `--method` gives.
    let e = failure(d, &["run", "s.toml", "--step", "1e-3", "--out", "o"]);
    assert!(
        e.contains("--step 0.001: the adaptive method does not use --step (it applies to rk4 and verlet)"),
        "{e}"
    );
    let e = failure(d, &["run", "s.toml", "--method", "rk4", "--step=-1e-3", "--out", "o"]);
    assert!(e.contains("--step -0.001: a step is a positive number of seconds"), "{e}");
}

/// `afc run --step` replaces the file's step, and with `--method` it is the new method's step: the
/// run takes exactly the steps it asks for (1 s at 1e-2 s: 100), which summary.json records.
#[test]
fn run_step_replaces_the_file_s_step() {
    let dir = setup();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), "system = \"decay.model\"\nt_end = 1.0\n[integrator]\nstep = 1e-3\n")
        .unwrap();
    let summary = |args: &[&str], out: &str| -> serde_json::Value {
        let o = afc(d, &[&["run", "s.toml", "--out", out][..], args].concat());
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_str(&std::fs::read_to_string(d.join(out).join("summary.json")).unwrap()).unwrap()
    };
    let s = summary(&[], "r0");
    assert_eq!(s["fixed_step"], 1e-3, "{}", s["fixed_step"]);
    let s = summary(&["--step", "1e-2"], "r1");
    assert_eq!(s["fixed_step"], 1e-2, "{}", s["fixed_step"]);
    assert_eq!(s["steps"], 100, "{}", s["steps"]);
    let s = summary(&["--method", "verlet", "--step", "2e-2"], "r2");
    assert_eq!(
        (s["integrator"]["method"].as_str(), s["fixed_step"].as_f64()),
        (Some("verlet"), Some(2e-2)),
        "{s}"
    );
}

#[test]
fn a_sweep_set_entry_needs_name_equals_value() {
    let dir = setup();
    let d = dir.path();
    let sweep = |set: &str| {
        std::fs::write(
            d.join("w.toml"),
            format!("scenario = \"fc_bench_startup\"\nmetrics = [\"T_e\"]\nset = {set}\n[values]\n\"drive.J_s\" = [100.0, 300.0]\n"),
        )
        .unwrap();
    };
    sweep("[\"drive.J_s\"]");
    let e = failure(d, &["sweep", "w.toml", "--out", "o"]);
    assert!(e.contains("set = [.. \"drive.J_s\" ..]: an entry needs the form NAME=VALUE"), "{e}");
    assert!(!e.contains("also fixed"), "{e}");
    sweep("[\"drive.gb.eta_gb=high\"]");
    let e = failure(d, &["sweep", "w.toml", "--out", "o"]);
    assert!(
        e.contains(
            "set = [.. \"drive.gb.eta_gb=high\" ..]: an entry needs the form NAME=VALUE with a number"
        ),
        "{e}"
    );
    sweep("[\"drive.gb.eta_gb=0.9\", \"drive.gb.eta_gb=0.8\"]");
    let e = failure(d, &["sweep", "w.toml", "--out", "o"]);
    assert!(e.contains("`drive.gb.eta_gb` is already set by \"drive.gb.eta_gb=0.9\""), "{e}");
}

fn identify_data() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/identify_thesis.toml")).expect("data")
}

#[test]
fn identify_refuses_data_without_a_finite_answer() {
    let dir = setup();
    let d = dir.path();
    let data = identify_data();
    let bad = |from: &str, to: &str| {
        assert!(data.contains(from), "{from}");
        std::fs::write(d.join("id.toml"), data.replacen(from, to, 1)).unwrap();
        failure(d, &["identify", "id.toml", "--out", "o"])
    };
    let e = bad("power_total_kw = 417.0", "power_total_kw = nan");
    assert!(
        e.contains("record[1] (\"no_load\").power_total_kw = NaN: must be zero or a positive finite number"),
        "{e}"
    );
    let e = bad("power_mg_kw = 228.0", "power_mg_kw = inf");
    assert!(e.contains("record[1] (\"no_load\").power_mg_kw = inf"), "{e}");
    let e = bad("chain_density_kg_per_m = 159.0", "chain_density_kg_per_m = 1e-320");
    assert!(e.contains("mu_chain comes out as inf"), "{e}");
    assert!(e.contains("conveyor.chain_density_kg_per_m = 1e-320"), "{e}");
}

#[test]
fn identify_warns_of_a_negative_friction_coefficient() {
    let dir = setup();
    let d = dir.path();
    // The recirculation test at less power than the no-load test: the carry-back would drive the chain.
    let data = identify_data()
        .replacen("power_mg_kw = 200.0", "power_mg_kw = 150.0", 1)
        .replacen("power_tg_kw = 208.0", "power_tg_kw = 150.0", 1)
        .replacen("power_total_kw = 408.0", "power_total_kw = 300.0", 1);
    std::fs::write(d.join("id.toml"), data).unwrap();
    let out = afc(d, &["identify", "id.toml", "--out", "o"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("warning: the [[equation]] set: mu_carry_back = -"), "{err}");
    assert!(err.contains("is negative, which no friction can be"), "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/summary.json")).unwrap()).unwrap();
    let warnings = summary["warnings"].as_array().expect("a warnings list");
    assert!(warnings.iter().any(|w| w.as_str().unwrap_or("").contains("mu_carry_back = -")), "{summary}");
}
