//! `afc sweep`: the runs of a sweep file, in parallel, against the same runs made one at a time
//! with `afc run --set` (the independent result here: a sweep must change nothing but the
//! parameters it names, so every number of its table equals the single run's summary).

use std::path::Path;
use std::process::Command;

fn afc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_afc"))
}

fn write_sweep(dir: &Path, body: &str) -> std::path::PathBuf {
    let p = dir.join("s.toml");
    std::fs::write(&p, body).unwrap();
    p
}

const GRID: &str = r#"
description = "fluid coupling bench small step, turbine inertia and fill-up"
scenario = "fc_bench_small_step"
mode = "grid"
t_end = 8.0
method = "adaptive"
metrics = ["T_e", "w_s"]
jobs = 2
[values]
"drive.fc.J_i" = [2.0, 4.0]
"drive.J_s" = [100.0, 300.0]
"#;

fn read_csv(p: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(p).unwrap().lines().map(|l| l.split(',').map(str::to_string).collect()).collect()
}

#[test]
fn a_grid_sweep_equals_its_runs_made_one_at_a_time() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = write_sweep(dir.path(), GRID);
    let out = dir.path().join("out");
    let o = afc().arg("sweep").arg(&sweep).arg("--out").arg(&out).output().unwrap();
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let rows = read_csv(&out.join("sweep.csv"));
    assert_eq!(rows[0][..3], ["run", "drive.J_s", "drive.fc.J_i"]);
    assert_eq!(rows[0][3], "T_e max [N*m]");
    assert_eq!(rows[0][7], "T_e non_finite [samples]");
    let w_s_final_col = rows[0].iter().position(|h| h.starts_with("w_s final")).expect("a w_s final column");
    assert_eq!(rows.len(), 5, "four runs and a header");
    // The grid order: the last key (sorted) varies fastest.
    let combos: Vec<(&str, &str)> = rows[1..].iter().map(|r| (r[1].as_str(), r[2].as_str())).collect();
    assert_eq!(combos, [("100.0", "2.0"), ("100.0", "4.0"), ("300.0", "2.0"), ("300.0", "4.0")]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["runs"], 4);
    assert_eq!(summary["jobs"], 2);
    // Runs 2 and 3 again, alone: every metric equals the sweep's row to the last digit.
    for row in [&rows[2], &rows[3]] {
        let single = dir.path().join(format!("single_{}", row[0]));
        let o = afc()
            .args(["run", "fc_bench_small_step", "--t-end", "8", "--method", "adaptive"])
            .arg("--set")
            .arg(format!("drive.J_s={}", row[1]))
            .arg("--set")
            .arg(format!("drive.fc.J_i={}", row[2]))
            .arg("--out")
            .arg(&single)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(single.join("summary.json")).unwrap()).unwrap();
        let t_e_max = s["signals"]["T_e"]["max"].as_f64().unwrap();
        let w_s_final = s["signals"]["w_s"]["final"].as_f64().unwrap();
        assert_eq!(row[3].parse::<f64>().unwrap(), t_e_max, "run {}: T_e max", row[0]);
        assert_eq!(row[w_s_final_col].parse::<f64>().unwrap(), w_s_final, "run {}: w_s final", row[0]);
        assert_eq!(row[7], "0", "run {}: every T_e sample is finite", row[0]);
        assert!(out.join("runs").join(&row[0]).join("summary.json").is_file());
    }
    // The parameters matter: a larger sprocket inertia changes the run.
    assert_ne!(rows[1][3..w_s_final_col + 1], rows[3][3..w_s_final_col + 1]);
}

#[test]
fn each_mode_varies_one_parameter_at_a_time() {
    let dir = tempfile::tempdir().unwrap();
    let body = GRID
        .replace("mode = \"grid\"", "mode = \"each\"")
        .replace("[2.0, 4.0]", "[2.0, 4.0, 6.0]")
        .replace("t_end = 8.0", "t_end = 2.0");
    let sweep = write_sweep(dir.path(), &body);
    let out = dir.path().join("out");
    let o = afc().arg("sweep").arg(&sweep).args(["--jobs", "1", "--out"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = read_csv(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 1 + 2 + 3);
    // A run of `each` leaves the other key empty: it is at the scenario's value.
    assert_eq!((rows[1][1].as_str(), rows[1][2].as_str()), ("100.0", ""));
    assert_eq!((rows[3][1].as_str(), rows[3][2].as_str()), ("", "2.0"));
}

#[test]
fn bad_sweeps_are_refused_before_any_run() {
    let dir = tempfile::tempdir().unwrap();
    for (body, expect) in [
        (GRID.replace("\"drive.J_s\"", "\"drive.nope\""), "run 1 (drive.fc.J_i=2.0, drive.nope=100.0)"),
        (
            GRID.replace("[\"T_e\", \"w_s\"]", "[\"T_e\", \"torque\"]"),
            "metrics: `torque` is neither a recorded signal nor a [[metric]]",
        ),
        (GRID.replace("[100.0, 300.0]", "[]"), "\"drive.J_s\" = []: give at least one value"),
        (GRID.replace("mode = \"grid\"", "mode = \"random\""), "unknown variant `random`"),
        (
            GRID.replace("jobs = 2", "jobs = 2\nset = [\"drive.J_s=5\"]"),
            "\"drive.J_s\" is also fixed in `set`",
        ),
    ] {
        let sweep = write_sweep(dir.path(), &body);
        let out = dir.path().join("bad");
        let o = afc().arg("sweep").arg(&sweep).arg("--out").arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{expect}: {err}");
        assert!(err.contains(expect), "expected `{expect}` in:\n{err}");
        assert!(!out.exists(), "a result folder was written for a bad sweep");
    }
}

/// Ten keys of ten values on a grid are 10^10 runs. The run list is built before any run is
/// prepared, so without the cap on runs this sweep would run out of memory listing them; it must be
/// refused when the file is read (fuzz/regressions/sweep/grid_10_pow_10.toml is the same case).
#[test]
fn a_sweep_of_too_many_runs_is_refused_before_its_runs_are_listed() {
    let dir = tempfile::tempdir().unwrap();
    let keys: String =
        (0..10).map(|k| format!("\"drive.p{k}\" = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n")).collect();
    let body = format!("scenario = \"fc_bench_small_step\"\nmetrics = [\"T_e\"]\n[values]\n{keys}");
    let sweep = write_sweep(dir.path(), &body);
    let o = afc().arg("sweep").arg(&sweep).arg("--out").arg(dir.path().join("out")).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("every combination of these values is 10000000000 runs, more than the 100000"),
        "{err}"
    );
}
