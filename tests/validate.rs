//! `afc validate`: the short rows of validation/rows.toml run and pass (each row's reference is its
//! own independent check: a thesis table, an analytic formula or a hand derivation, named in the
//! row), a row outside its tolerance makes the command fail and names the row, and a bad rows file
//! is an error with the key, the value and the reason. No conveyor run here: the `full` rows'
//! mechanism (a scenario's metric, a `summary.json` entry, a reference from another metric) is the
//! same as the short bench rows', which the last test exercises.

use std::path::Path;
use std::process::{Command, Output};

fn afc_validate(args: &[&str], out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_afc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .arg("validate")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("afc runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The short rows of the shipped file, with whether each is a test row and whether it is reported only.
fn short_rows() -> Vec<(String, bool, bool)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("validation/rows.toml");
    let v: toml::Value = toml::from_str(&std::fs::read_to_string(path).expect("rows file")).expect("TOML");
    v["row"]
        .as_array()
        .expect("rows")
        .iter()
        .filter(|r| !r.get("full").and_then(toml::Value::as_bool).unwrap_or(false))
        .map(|r| {
            (
                r["id"].as_str().expect("id").to_string(),
                r.get("test").is_some(),
                r.get("reported").and_then(toml::Value::as_bool).unwrap_or(false),
            )
        })
        .collect()
}

#[test]
fn the_short_rows_pass_and_the_report_lists_each() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("validation.md");
    let o = afc_validate(&[], &out);
    assert!(o.status.success(), "stdout:\n{}\nstderr:\n{}", text(&o.stdout), text(&o.stderr));
    let md = std::fs::read_to_string(&out).expect("report written");
    assert!(md.starts_with("# Validation"), "{md}");
    let rows = short_rows();
    assert!(rows.len() >= 10, "{rows:?}");
    for (id, test, reported) in rows {
        let line = md
            .lines()
            .find(|l| l.starts_with(&format!("| `{id}` |")))
            .unwrap_or_else(|| panic!("{id}:\n{md}"));
        let want = if test {
            "| by the test suite |"
        } else if reported {
            "| reported |"
        } else {
            "| pass |"
        };
        assert!(line.contains(want), "{id}: {line}");
    }
    // The full rows are listed as not run.
    assert!(md.contains("`fc-unloaded-total`") && md.contains("not run (needs --full)"), "{md}");
    assert!(text(&o.stdout).contains("motor-steady-state"), "{}", text(&o.stdout));
}

fn rows_file(dir: &Path, body: &str) -> String {
    let p = dir.join("rows.toml");
    std::fs::write(&p, body).expect("write rows");
    p.display().to_string()
}

#[test]
fn a_row_outside_its_tolerance_fails_the_command_and_is_named() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rows = rows_file(
        dir.path(),
        r#"
[[row]]
id = "c4-impossible"
check = "Table C.4 against a reference it cannot meet"
against = "nothing"
analysis = "fluid-coupling"
quantity = "table_c4_largest_relative_difference"
reference = 1.0
unit = "1"
abs = 1e-12

[[row]]
id = "c4-fine"
check = "Table C.4"
against = "Table C.4"
analysis = "fluid-coupling"
quantity = "table_c4_largest_relative_difference"
reference = 0.0
unit = "1"
abs = 1e-9
"#,
    );
    let out = dir.path().join("v.md");
    let o = afc_validate(&["--rows", &rows], &out);
    assert!(!o.status.success());
    let stderr = text(&o.stderr);
    assert!(stderr.contains("row `c4-impossible` is outside its tolerance"), "{stderr}");
    assert!(!stderr.contains("c4-fine"), "{stderr}");
    let md = std::fs::read_to_string(&out).expect("the report is written all the same");
    assert!(md.lines().any(|l| l.starts_with("| `c4-impossible` |") && l.contains("| FAIL |")), "{md}");
    assert!(md.lines().any(|l| l.starts_with("| `c4-fine` |") && l.contains("| pass |")), "{md}");
}

#[test]
fn a_bad_rows_file_is_an_error_with_key_value_and_reason() {
    let dir = tempfile::tempdir().expect("temp dir");
    let row = |extra: &str| {
        format!(
            "[[row]]\nid = \"r\"\ncheck = \"c\"\nagainst = \"a\"\nreference = 0.0\nunit = \"1\"\nabs = 1e-9\n{extra}\n"
        )
    };
    for (extra, wanted) in [
        (
            "analysis = \"motor-curves\"\nquantity = \"x\"",
            "row `r`: analysis = \"motor-curves\": the analyses are motor-curve, fluid-coupling, modes, identify and motor-fit",
        ),
        ("analysis = \"modes\"\nquantity = \"fundamental\"", "row `r`: unit = \"1\": `fundamental` is in `Hz`"),
        ("analysis = \"modes\"\nquantity = \"q\"", "quantity = \"q\": `modes` gives ring_largest_relative_error, fundamental"),
        ("scenario = \"no_such_scenario\"\nmetric = \"m\"", "row `r`: scenario = \"no_such_scenario\""),
        ("analysis = \"modes\"\nquantity = \"fundamental\"\nrel = 0.1", "a row has exactly one of `abs`, `rel` or `reported = true`"),
        ("analysis = \"modes\"\ncolour = 1", "unknown field `colour`"),
        ("analysis = \"motor-fit\"\nquantity = \"rated_current_error\"", "row `r`: file = (missing): `motor-fit` needs its data file"),
        ("scenario = \"fc_bench_startup\"\nmetric = \"T_e_mean\"\nstep = -1e-5", "row `r`: step = -0.00001: a step is a positive number of seconds"),
        ("analysis = \"motor-curve\"\nquantity = \"largest_relative_difference\"\nstep = 1e-5", "row `r`: step = (given): belongs to a scenario row"),
    ] {
        let rows = rows_file(dir.path(), &row(extra));
        let out = dir.path().join("v.md");
        let o = afc_validate(&["--rows", &rows], &out);
        assert!(!o.status.success(), "{extra}");
        let stderr = text(&o.stderr);
        assert!(stderr.contains(wanted), "{extra}: {stderr}");
        assert!(stderr.contains("rows.toml"), "{stderr}");
        assert!(!out.exists(), "no report for a bad rows file");
    }
}

/// The mechanism of the conveyor rows on a short run: a `summary.json` entry by JSON pointer, a
/// reference from another metric of the same run times a factor, and `--only` (one row) with
/// `t_end` shortening the run. The reference is the metric itself, so the difference is exactly 0.
#[test]
fn scenario_rows_take_metrics_and_summary_entries() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rows = rows_file(
        dir.path(),
        r#"
[[row]]
id = "pointer"
check = "the mean motor torque through summary.json"
against = "the same metric"
scenario = "fc_bench_startup"
summary = "/metrics/T_e_mean/value"
reference_metric = "T_e_mean"
reference_factor = 1.0
unit = "N*m"
abs = 0.0

[[row]]
id = "other"
check = "not selected"
against = "-"
analysis = "modes"
quantity = "fundamental"
reference = 1.0
unit = "Hz"
abs = 0.0
"#,
    );
    let out = dir.path().join("v.md");
    let o = afc_validate(&["--rows", &rows, "--only", "pointer"], &out);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let md = std::fs::read_to_string(&out).expect("report");
    let line = md.lines().find(|l| l.starts_with("| `pointer` |")).expect("row");
    assert!(line.contains("| pass |") && line.contains("afc run fc_bench_startup"), "{line}");
    assert!(
        md.lines().any(|l| l.starts_with("| `other` |") && l.contains("not run (not in --only)")),
        "{md}"
    );
    let o = afc_validate(&["--rows", &rows, "--only", "nope"], &out);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("--only nope: no row of"), "{}", text(&o.stderr));
}

/// A reference from another run: the fluid coupling bench at no load with the gearbox efficiency
/// lowered from 0.95 to 0.90 against the nominal run (`reference_set = []`). At no load the motor
/// torque is the gearbox loss b_e N w_s with b_e = (1 - eta_gb) T_FL/w_FL (row
/// `fc-bench-no-load-torque`), so it doubles, less the lower sprocket speed at the doubled load:
/// the coupling slips about 0.078*257/5122 = 0.39 % more (Table C.4's first segment, 5122 N m at
/// 7.8 % slip, taken as linear) and the motor about 0.03 % more (its rated 0.6 % slip scaled to
/// 257 N m), 0.42 % in all; hence a tolerance of 6e-3, which the nominal run itself (factor 1,
/// 50 % off) fails.
/// A reference run that cannot be found is an error naming `reference_scenario`.
#[test]
fn a_row_takes_its_reference_from_another_run() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rows = rows_file(
        dir.path(),
        r#"
[[row]]
id = "double-loss"
check = "no-load motor torque with twice the gearbox loss"
against = "twice the nominal run's"
scenario = "fc_bench_startup"
set = ["drive.gb.eta_gb=0.9"]
metric = "T_e_mean"
reference_set = []
reference_factor = 2.0
unit = "N*m"
rel = 6e-3
"#,
    );
    let out = dir.path().join("v.md");
    let o = afc_validate(&["--rows", &rows], &out);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let md = std::fs::read_to_string(&out).expect("report");
    let line = md.lines().find(|l| l.starts_with("| `double-loss` |")).expect("row");
    assert!(line.contains("| pass |"), "{line}");
    assert!(
        line.contains("--set drive.gb.eta_gb=0.9")
            && line.contains("reference: `afc run fc_bench_startup` (metric `T_e_mean`)"),
        "{line}"
    );

    // The same with the factor 1 fails: the reference is the other run's, not the row's own.
    let rows = rows_file(
        dir.path(),
        &std::fs::read_to_string(&rows).expect("rows").replace("reference_factor = 2.0\n", ""),
    );
    let o = afc_validate(&["--rows", &rows], &out);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("row `double-loss` is outside its tolerance"), "{}", text(&o.stderr));

    for (extra, wanted) in [
        ("reference_scenario = \"no_such_scenario\"", "row `r`: reference_scenario = \"no_such_scenario\""),
        ("reference_set = []\nreference = 1.0", "give either `reference` or a reference run"),
    ] {
        let body = format!(
            "[[row]]\nid = \"r\"\ncheck = \"c\"\nagainst = \"a\"\nscenario = \"fc_bench_startup\"\nmetric = \"T_e_mean\"\nunit = \"N*m\"\nabs = 1.0\n{extra}\n"
        );
        let rows = rows_file(dir.path(), &body);
        let o = afc_validate(&["--rows", &rows], &out);
        assert!(!o.status.success(), "{extra}");
        assert!(text(&o.stderr).contains(wanted), "{extra}: {}", text(&o.stderr));
    }
}

/// A row's `step` is `afc run --step` for its run and for a reference run of the same method: the
/// run of 0.5 s at 2e-5 s takes exactly 25 000 RK4 steps (summary.json's `steps`, against the
/// count by hand), and the report's command names the step for both runs.
#[test]
fn a_row_s_step_is_the_step_of_its_runs() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rows = rows_file(
        dir.path(),
        r#"
[[row]]
id = "steps"
check = "RK4 steps over 0.5 s at 2e-5 s"
against = "0.5/2e-5 by hand"
scenario = "fc_bench_startup"
t_end = 0.5
method = "rk4"
step = 2e-5
summary = "/steps"
reference = 25000.0
unit = "1"
abs = 0.0

[[row]]
id = "same-step"
check = "the no-load torque's largest value against the same run as a reference run"
against = "the nominal run at the same step"
scenario = "fc_bench_startup"
t_end = 0.5
method = "rk4"
step = 2e-5
metric = "T_e_max"
reference_set = []
unit = "pu"
abs = 0.0
"#,
    );
    let out = dir.path().join("v.md");
    let o = afc_validate(&["--rows", &rows], &out);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let md = std::fs::read_to_string(&out).expect("report");
    let line = md.lines().find(|l| l.starts_with("| `steps` |")).expect("row");
    assert!(line.contains("| pass |") && line.contains("--method rk4 --step 0.00002"), "{line}");
    let line = md.lines().find(|l| l.starts_with("| `same-step` |")).expect("row");
    assert!(line.contains("| pass |") && line.matches("--method rk4 --step 0.00002").count() == 2, "{line}");
}

/// A reference that is the mean of a metric over the runs of a sweep file: the no-load motor torque
/// of `fc_bench_startup` with the gearbox efficiency at 0.925 against the mean of the runs at 0.95
/// and 0.90. The gearbox loss is linear in `1 - eta_gb` (models/gearbox.model: `b_e = (1 -
/// eta_gb) T_FL/w_FL`), and the torque nearly so (the previous test: 0.42 % for a doubled loss), so
/// the mean of the two ends is the middle's value to second order: within 1e-3 by far. Moved by 1 %
/// (`reference_factor`), the row fails. A sweep with one run, a missing sweep file and a sweep given
/// with `reference_set` are refused, naming `reference_sweep`.
#[test]
fn a_row_takes_its_reference_from_the_mean_of_an_ensemble() {
    let dir = tempfile::tempdir().expect("temp dir");
    let sweep = |values: &str| {
        std::fs::write(
            dir.path().join("ens.toml"),
            format!(
                "scenario = \"fc_bench_startup\"\nmetrics = [\"T_e\"]\n[values]\n\"drive.gb.eta_gb\" = [{values}]\n"
            ),
        )
        .expect("write sweep");
    };
    sweep("0.95, 0.9");
    let row = |extra: &str| {
        format!(
            "[[row]]\nid = \"mid-loss\"\ncheck = \"c\"\nagainst = \"a\"\nscenario = \"fc_bench_startup\"\nset = [\"drive.gb.eta_gb=0.925\"]\nmetric = \"T_e_mean\"\nunit = \"N*m\"\nrel = 1e-3\n{extra}\n"
        )
    };
    let out = dir.path().join("v.md");
    let rows = rows_file(dir.path(), &row("reference_sweep = \"ens.toml\""));
    let o = afc_validate(&["--rows", &rows], &out);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let md = std::fs::read_to_string(&out).expect("report");
    let line = md.lines().find(|l| l.starts_with("| `mid-loss` |")).expect("row");
    assert!(line.contains("| pass |"), "{line}");
    assert!(line.contains("ens.toml` (the mean of metric `T_e_mean` over its 2 runs)"), "{line}");

    let rows = rows_file(dir.path(), &row("reference_sweep = \"ens.toml\"\nreference_factor = 1.01"));
    let o = afc_validate(&["--rows", &rows], &out);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("row `mid-loss` is outside its tolerance"), "{}", text(&o.stderr));

    for (extra, wanted) in [
        ("reference_sweep = \"missing.toml\"", "reference_sweep = \"missing.toml\""),
        (
            "reference_sweep = \"ens.toml\"\nreference_set = []",
            "give it without `reference_scenario`, `reference_set`",
        ),
    ] {
        let rows = rows_file(dir.path(), &row(extra));
        let o = afc_validate(&["--rows", &rows], &out);
        assert!(!o.status.success(), "{extra}");
        assert!(text(&o.stderr).contains(wanted), "{extra}: {}", text(&o.stderr));
    }
    sweep("0.95");
    let rows = rows_file(dir.path(), &row("reference_sweep = \"ens.toml\""));
    let o = afc_validate(&["--rows", &rows], &out);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("an ensemble needs two runs or more"), "{}", text(&o.stderr));
}

/// `replicates`: a row's run repeated a hair apart, its value the mean over the runs. The
/// independent result: the three runs made one at a time with `afc run --set` at eta_gb 0.95,
/// 0.95 x 0.99 and 0.95 x 0.98 (the gearbox efficiency, which moves the mean motor torque), their
/// `T_e_mean` read from summary.json and averaged here. The row passes against that mean to 1e-9
/// and fails against the first run alone. The reference run is repeated the same way (the row
/// against itself: a difference of 0). Repeats on an analysis row, with a reference sweep, or with
/// one run are refused, naming `replicates`.
#[test]
fn a_row_with_replicates_takes_the_mean_of_its_runs() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut means = Vec::new();
    for (k, eta) in [0.95, 0.95 * (1.0 + 1.0 * -0.01), 0.95 * (1.0 + 2.0 * -0.01)].iter().enumerate() {
        let out = dir.path().join(format!("run{k}"));
        let o = Command::new(env!("CARGO_BIN_EXE_afc"))
            .args(["run", "fc_bench_startup", "--set", &format!("drive.gb.eta_gb={eta:?}"), "--out"])
            .arg(&out)
            .output()
            .expect("afc runs");
        assert!(o.status.success(), "{}", text(&o.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
                .expect("JSON");
        means.push(s["metrics"]["T_e_mean"]["value"].as_f64().expect("T_e_mean"));
    }
    assert!(means[0] != means[1] && means[1] != means[2], "{means:?}");
    let mean = means.iter().sum::<f64>() / 3.0;
    let row = |extra: &str| {
        format!(
            "[[row]]\nid = \"repeats\"\ncheck = \"c\"\nagainst = \"a\"\nscenario = \"fc_bench_startup\"\nmetric = \"T_e_mean\"\nunit = \"N*m\"\n\
             replicates = {{ scale = \"drive.gb.eta_gb\", count = 3, step = -0.01 }}\n{extra}\n"
        )
    };
    let out = dir.path().join("v.md");
    let pass = row(&format!("reference = {mean:?}\nabs = {:?}", 1e-9 * mean.abs()));
    let o = afc_validate(&["--rows", &rows_file(dir.path(), &pass)], &out);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let md = std::fs::read_to_string(&out).expect("report");
    let line = md.lines().find(|l| l.starts_with("| `repeats` |")).expect("row");
    assert!(line.contains("| pass |"), "{line}");
    assert!(
        line.contains(
            "`afc run fc_bench_startup` and 2 more with `--set drive.gb.eta_gb*=1+j*-0.01`, j = 1..2 (the mean of 3)"
        ),
        "{line}"
    );
    let first_only = row(&format!("reference = {:?}\nabs = {:?}", means[0], 1e-9 * mean.abs()));
    let o = afc_validate(&["--rows", &rows_file(dir.path(), &first_only)], &out);
    assert!(!o.status.success(), "the mean of three runs is not the first run's value");
    let itself = row("reference_set = []\nabs = 0.0");
    let o = afc_validate(&["--rows", &rows_file(dir.path(), &itself)], &out);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));

    std::fs::write(
        dir.path().join("ens.toml"),
        "scenario = \"fc_bench_startup\"\nmetrics = [\"T_e\"]\n[values]\n\"drive.gb.eta_gb\" = [0.95, 0.9]\n",
    )
    .expect("write sweep");
    for (body, wanted) in [
        (
            row("reference_sweep = \"ens.toml\"\nrel = 1e-3"),
            "a reference sweep has its own",
        ),
        (
            row("reference = 1.0\nrel = 1e-3").replace("count = 3", "count = 1"),
            "count = 1: an ensemble needs at least 2 runs per case",
        ),
        (
            "[[row]]\nid = \"repeats\"\ncheck = \"c\"\nagainst = \"a\"\nanalysis = \"modes\"\nquantity = \"fundamental\"\nunit = \"Hz\"\nreference = 1.0\nrel = 0.1\nreplicates = { scale = \"c\", count = 2, step = 1e-9 }\n".to_string(),
            "repeats belong to a scenario row",
        ),
    ] {
        let o = afc_validate(&["--rows", &rows_file(dir.path(), &body)], &out);
        assert!(!o.status.success(), "{body}");
        let err = text(&o.stderr);
        assert!(err.contains("replicates") && err.contains(wanted), "{body}: {err}");
    }
}
