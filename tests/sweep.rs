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

/// The `summary.json` of the result folder `folder`.
fn summary(folder: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(folder.join("summary.json")).unwrap()).unwrap()
}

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
    let sweep_summary = summary(&out);
    assert_eq!(sweep_summary["runs"], 4);
    assert_eq!(sweep_summary["jobs"], 2);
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
        let s: serde_json::Value = summary(&single);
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

/// Runs the sweep `body` on one worker into `dir/out`; the folder and its table's rows.
fn sweep_rows(dir: &Path, body: &str) -> (std::path::PathBuf, Vec<Vec<String>>) {
    let sweep = write_sweep(dir, body);
    let out = dir.join("out");
    let o = afc().arg("sweep").arg(&sweep).args(["--jobs", "1", "--out"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = read_csv(&out.join("sweep.csv"));
    (out, rows)
}

/// `afc run fc_bench_small_step` to 2 s, adaptive, with `--set`s, into `out`.
fn small_step_run(out: &Path, sets: &[&str]) {
    small_step_run_with(out, &["--method", "adaptive"], sets);
}

/// `afc run fc_bench_small_step` to 2 s with the integrator flags `integrator` and `--set`s, into `out`.
fn small_step_run_with(out: &Path, integrator: &[&str], sets: &[&str]) {
    let mut cmd = afc();
    cmd.args(["run", "fc_bench_small_step", "--t-end", "2"]).args(integrator);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let o = cmd.arg("--out").arg(out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn each_mode_varies_one_parameter_at_a_time() {
    let dir = tempfile::tempdir().unwrap();
    let body = GRID
        .replace("mode = \"grid\"", "mode = \"each\"")
        .replace("[2.0, 4.0]", "[2.0, 4.0, 6.0]")
        .replace("t_end = 8.0", "t_end = 2.0");
    let (_, rows) = sweep_rows(dir.path(), &body);
    assert_eq!(rows.len(), 1 + 2 + 3);
    // A run of `each` leaves the other key empty: it is at the scenario's value.
    assert_eq!((rows[1][1].as_str(), rows[1][2].as_str()), ("100.0", ""));
    assert_eq!((rows[3][1].as_str(), rows[3][2].as_str()), ("", "2.0"));
}

/// A sweep's `step` is `afc run --step` for every run: with `method = "rk4"` the runs take that
/// step (summary.json's `fixed_step`, and 2 s at 2e-4 s are 10 000 steps), and a run equals the
/// same `afc run` to the last digit.
#[test]
fn a_sweep_step_is_the_step_of_every_run() {
    let dir = tempfile::tempdir().unwrap();
    let body = GRID
        .replace("method = \"adaptive\"", "method = \"rk4\"\nstep = 2e-4")
        .replace("t_end = 8.0", "t_end = 2.0")
        .replace("\"drive.J_s\" = [100.0, 300.0]\n", "");
    let (out, rows) = sweep_rows(dir.path(), &body);
    assert_eq!(rows.len(), 3, "two runs and a header");
    let run = summary(&out.join("runs").join(&rows[2][0]));
    assert_eq!(
        (run["fixed_step"].as_f64(), run["steps"].as_u64()),
        (Some(2e-4), Some(10_000)),
        "{}",
        run["fixed_step"]
    );
    let single = dir.path().join("single");
    small_step_run_with(
        &single,
        &["--method", "rk4", "--step", "2e-4"],
        &[&format!("drive.fc.J_i={}", rows[2][1])],
    );
    let s = summary(&single);
    assert_eq!(rows[2][2].parse::<f64>().unwrap(), s["signals"]["T_e"]["max"].as_f64().unwrap());
}

/// A key of two parameters joined by `&` sets both to each value: its run equals `afc run` with
/// both `--set`s, and differs from the run with the first alone (Table 7.3's turbine inertia is
/// two parameters of the conveyor, one per drive).
#[test]
fn a_key_of_several_parameters_sets_each_of_them() {
    let dir = tempfile::tempdir().unwrap();
    let body = GRID
        .replace("mode = \"grid\"", "mode = \"each\"")
        .replace("\"drive.fc.J_i\" = [2.0, 4.0]\n", "")
        .replace("\"drive.J_s\" = [100.0, 300.0]", "\"drive.motor.J & drive.fc.J_i\" = [30.0]")
        .replace("t_end = 8.0", "t_end = 2.0");
    let (out, rows) = sweep_rows(dir.path(), &body);
    assert_eq!(rows[0][1], "drive.motor.J & drive.fc.J_i");
    let single = dir.path().join("single");
    small_step_run(&single, &["drive.motor.J=30", "drive.fc.J_i=30"]);
    let s: serde_json::Value = summary(&single);
    // summary.json's number read back by serde_json may be an ulp off the table's.
    let t_e_max = s["signals"]["T_e"]["max"].as_f64().unwrap();
    assert!((rows[1][2].parse::<f64>().unwrap() / t_e_max - 1.0).abs() < 1e-15);
    let sweep_run = std::fs::read_to_string(out.join("runs").join(&rows[1][0]).join("signals.csv")).unwrap();
    assert_eq!(sweep_run, std::fs::read_to_string(single.join("signals.csv")).unwrap());
    // Both were set: the run with only the first differs.
    let first_only = dir.path().join("first_only");
    small_step_run(&first_only, &["drive.motor.J=30"]);
    let other = std::fs::read_to_string(first_only.join("signals.csv")).unwrap();
    assert!(sweep_run != other, "the second parameter of the key was not set");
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
            "\"drive.J_s\": `drive.J_s` is also fixed in `set`",
        ),
        (
            GRID.replace("\"drive.J_s\" =", "\"drive.J_s & \" ="),
            "\"drive.J_s & \": a name is empty; join several parameters that take the same values with `&`",
        ),
        (
            GRID.replace("\"drive.J_s\" =", "\"drive.J_s & drive.fc.J_i\" ="),
            "`drive.fc.J_i` is in another key too; name it in one place",
        ),
        (
            GRID.to_string() + "[replicates]\nscale = \"drive.fc.J_i\"\ncount = 1\nstep = 1e-9\n",
            "[replicates] count = 1: an ensemble needs at least 2 runs per case",
        ),
        (
            GRID.to_string() + "[replicates]\nscale = \"drive.fc.J_i\"\ncount = 3\nstep = 0.0\n",
            "[replicates] step = 0: give a relative change, nonzero",
        ),
        (
            GRID.to_string() + "[replicates]\nscale = \"drive.fc.J_i\"\ncount = 3\nstep = -0.5\n",
            "[replicates] step = -0.5: give a relative change",
        ),
        (
            GRID.replace("\"drive.J_s\" =", "\"drive.J_s & drive.motor.J\" =")
                + "[replicates]\nscale = \"drive.motor.J\"\ncount = 2\nstep = 1e-9\n",
            "scale = \"drive.motor.J\": it is one of several parameters joined in one [values] key",
        ),
        (
            GRID.to_string() + "[replicates]\nscale = \"drive.nope\"\ncount = 2\nstep = 1e-9\n",
            "`NAME*=FACTOR` scales a parameter, and `drive.nope` is not one",
        ),
        (GRID.to_string() + "[replicates]\nscale = \"drive.fc.J_i\"\ncount = 2\n", "missing field `step`"),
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

/// The table without its last column, the run's wall time: the one column that differs between
/// two runs of the same sweep.
fn without_wall_time(p: &Path) -> String {
    let text = std::fs::read_to_string(p).unwrap();
    assert!(text.lines().next().unwrap().ends_with(",wall_time [s]"), "{text}");
    text.lines().map(|l| format!("{}\n", &l[..l.rfind(',').unwrap()])).collect()
}

fn run_ok(args: &[&std::ffi::OsStr]) -> String {
    let o = afc().args(args).output().unwrap();
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn run_err(args: &[&std::ffi::OsStr]) -> String {
    let o = afc().args(args).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A job array of three shards over the four runs of GRID (shard 1 takes runs 1 and 4), merged:
/// the same table as the sweep run whole, byte for byte but for the wall times, and the same runs/.
#[test]
fn three_shards_merged_equal_the_sweep_run_whole() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = write_sweep(dir.path(), &GRID.replace("t_end = 8.0", "t_end = 2.0"));
    let whole = dir.path().join("whole");
    run_ok(&["sweep".as_ref(), sweep.as_os_str(), "--out".as_ref(), whole.as_os_str()]);
    let mut shards = Vec::new();
    for k in 1..=3 {
        let out = dir.path().join(format!("shard{k}"));
        let spec = format!("{k}/3");
        let said = run_ok(&[
            "sweep".as_ref(),
            sweep.as_os_str(),
            "--shard".as_ref(),
            spec.as_ref(),
            "--jobs".as_ref(),
            "1".as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert!(said.contains(&format!("(shard {k}/3 of 4 runs)")), "{said}");
        shards.push(out);
    }
    let shard1 = read_csv(&shards[0].join("sweep.csv"));
    assert_eq!(shard1.iter().skip(1).map(|r| r[0].as_str()).collect::<Vec<_>>(), ["001", "004"]);
    assert!(shards[0].join("runs/004/summary.json").is_file());
    let merged = dir.path().join("merged");
    // The shards in any order.
    let said = run_ok(&[
        "sweep".as_ref(),
        "--merge".as_ref(),
        shards[2].as_os_str(),
        shards[0].as_os_str(),
        shards[1].as_os_str(),
        "--out".as_ref(),
        merged.as_os_str(),
    ]);
    assert!(said.contains("4 runs from 3 shards"), "{said}");
    assert_eq!(without_wall_time(&merged.join("sweep.csv")), without_wall_time(&whole.join("sweep.csv")));
    for k in 1..=4 {
        let run = |d: &Path| std::fs::read_to_string(d.join(format!("runs/{k:03}/signals.csv"))).unwrap();
        assert_eq!(run(&merged), run(&whole), "run {k:03}: signals.csv");
    }
    let sweep_summary = summary(&merged);
    assert_eq!(sweep_summary["runs"], 4);
    assert_eq!(sweep_summary["table"].as_array().unwrap().len(), 4);
    assert_eq!(sweep_summary["table"][3]["run"], "004");
    assert!(sweep_summary.get("shard").is_none());

    // A shard missing, a shard twice, a shard of another split or another sweep, a folder that is
    // no shard: each refused with what is wrong, and nothing written.
    let bad_out = dir.path().join("bad");
    let merge = |dirs: &[&Path]| {
        let mut args: Vec<&std::ffi::OsStr> = vec!["sweep".as_ref(), "--merge".as_ref()];
        args.extend(dirs.iter().map(|d| d.as_os_str()));
        args.extend(["--out".as_ref(), bad_out.as_os_str()]);
        run_err(&args)
    };
    let err = merge(&[&shards[0], &shards[2]]);
    assert!(err.contains("shard 2/3 of `s` is missing"), "{err}");
    let err = merge(&[&shards[0], &shards[1], &shards[1], &shards[2]]);
    assert!(err.contains("it is shard 2/3, as is"), "{err}");
    let err = merge(&[&shards[0], &whole]);
    assert!(err.contains("it is not a shard of a sweep"), "{err}");
    let other = write_sweep(dir.path(), &GRID.replace("t_end = 8.0", "t_end = 1.0"));
    let other_shard = dir.path().join("other2");
    run_ok(&[
        "sweep".as_ref(),
        other.as_os_str(),
        "--shard".as_ref(),
        "2/3".as_ref(),
        "--out".as_ref(),
        other_shard.as_os_str(),
    ]);
    let err = merge(&[&shards[0], &other_shard, &shards[2]]);
    assert!(err.contains("its sweep differs from that of") && err.contains("in: t_end"), "{err}");
    assert!(!bad_out.exists());
}

#[test]
fn bad_shards_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = write_sweep(dir.path(), GRID);
    let out = dir.path().join("out");
    for (spec, expect) in [
        ("0/3", "--shard 0/3: K must be between 1 and N = 3"),
        ("4/3", "--shard 4/3: K must be between 1 and N = 3"),
        ("1/0", "--shard 1/0: N, the number of shards, must be at least 1"),
        ("2", "--shard 2: expected the form K/N"),
        ("a/3", "--shard a/3: K is not a whole number"),
        ("1/5", "has 4 runs, fewer than the 5 shards"),
    ] {
        let err = run_err(&[
            "sweep".as_ref(),
            sweep.as_os_str(),
            "--shard".as_ref(),
            spec.as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert!(err.contains(expect), "expected `{expect}` in:\n{err}");
        assert!(!out.exists());
    }
}

/// `[replicates]`: each case run `count` times with one parameter times 1 + j step. Run j of a
/// case equals `afc run` with the parameter set to its value (7 kg m2, the model's impeller
/// inertia, times 1 + j step: the value computed here, not by the scaling), and `cases.csv` holds
/// each case's mean, sample standard deviation and range over its runs, computed here from
/// sweep.csv by the textbook formulas.
#[test]
fn replicates_run_each_case_a_hair_apart_and_cases_csv_gives_their_mean_and_spread() {
    let dir = tempfile::tempdir().unwrap();
    let body = GRID
        .replace("mode = \"grid\"", "mode = \"each\"")
        .replace("\"drive.fc.J_i\" = [2.0, 4.0]\n", "")
        .replace("t_end = 8.0", "t_end = 2.0")
        + "[replicates]\nscale = \"drive.fc.J_i\"\ncount = 3\nstep = 0.25\n";
    let (out, rows) = sweep_rows(dir.path(), &body);
    assert_eq!(rows[0][..3], ["run", "replicate", "drive.J_s"]);
    assert_eq!(rows.len(), 1 + 2 * 3, "two cases of three runs");
    let replicates: Vec<&str> = rows[1..].iter().map(|r| r[1].as_str()).collect();
    assert_eq!(replicates, ["0", "1", "2", "0", "1", "2"]);
    // Run 006: J_s = 300, J_i = 7 * (1 + 2 * 0.25) = 10.5.
    let single = dir.path().join("single");
    small_step_run(&single, &["drive.J_s=300", "drive.fc.J_i=10.5"]);
    let sweep_run = std::fs::read_to_string(out.join("runs/006/signals.csv")).unwrap();
    assert_eq!(sweep_run, std::fs::read_to_string(single.join("signals.csv")).unwrap());
    // The runs of a case differ (the scaling took effect).
    let t_e_max: Vec<f64> = rows[1..].iter().map(|r| r[3].parse().unwrap()).collect();
    assert!(t_e_max[0] != t_e_max[1] && t_e_max[1] != t_e_max[2], "{t_e_max:?}");

    let cases = read_csv(&out.join("cases.csv"));
    assert_eq!(cases[0][..3], ["drive.J_s", "runs", "T_e max mean [N*m]"]);
    assert_eq!(cases[0][3..6], ["T_e max sd [N*m]", "T_e max min [N*m]", "T_e max max [N*m]"]);
    assert_eq!(cases.len(), 3, "a header and two cases");
    for (case, runs) in [(&cases[1], &t_e_max[0..3]), (&cases[2], &t_e_max[3..6])] {
        assert_eq!(case[1], "3");
        let mean = (runs[0] + runs[1] + runs[2]) / 3.0;
        let sd = (runs.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / 2.0).sqrt();
        let at = |k: usize| case[k].parse::<f64>().unwrap();
        assert!((at(2) - mean).abs() <= 1e-12 * mean.abs(), "mean {} vs {mean}", at(2));
        assert!((at(3) - sd).abs() <= 1e-9 * sd, "sd {} vs {sd}", at(3));
        assert_eq!(at(4), runs.iter().copied().fold(f64::INFINITY, f64::min));
        assert_eq!(at(5), runs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    }
    assert_eq!(cases[1][0], "100.0");
}

/// A one-at-a-time sweep whose values include the scenario's own (Table 7.3's nominal values)
/// repeats the nominal run under each key: the repeat is not run again; its row is the first's,
/// with `same_as` in summary.json, and it equals the run made alone.
#[test]
fn a_run_that_is_the_same_as_an_earlier_one_is_made_once() {
    let dir = tempfile::tempdir().unwrap();
    let body = GRID
        .replace("mode = \"grid\"", "mode = \"each\"")
        .replace("[2.0, 4.0]", "[7.0, 4.0]") // 7 kg m2: the model's impeller inertia
        .replace("[100.0, 300.0]", "[182.0, 300.0]") // 182 kg m2: the model's sprocket inertia
        .replace("t_end = 8.0", "t_end = 2.0");
    let (out, rows) = sweep_rows(dir.path(), &body);
    assert_eq!(rows.len(), 5);
    // Run 001 is drive.J_s = 182 (the nominal run), run 003 drive.fc.J_i = 7: the same run.
    assert_eq!((rows[1][1].as_str(), rows[3][2].as_str()), ("182.0", "7.0"));
    assert_eq!(rows[1][3..rows[1].len() - 1], rows[3][3..rows[3].len() - 1]);
    let sweep_summary = summary(&out);
    assert_eq!(sweep_summary["runs"], 4);
    assert_eq!(sweep_summary["runs_made"], 3);
    assert_eq!(sweep_summary["table"][2]["same_as"], "001");
    assert!(sweep_summary["table"][0]["same_as"].is_null());
    assert!(!out.join("runs/003").exists());
    let nominal = dir.path().join("nominal");
    small_step_run(&nominal, &[]);
    assert_eq!(
        std::fs::read_to_string(out.join("runs/001/signals.csv")).unwrap(),
        std::fs::read_to_string(nominal.join("signals.csv")).unwrap()
    );
}

/// `--set NAME*=FACTOR` scales the value the scenario and the other sets give the parameter, in
/// whichever order they are written; bad scalings are refused with the argument and the reason.
#[test]
fn a_set_scales_a_parameter_and_bad_scalings_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scaled = dir.path().join("scaled");
    small_step_run(&scaled, &["drive.fc.J_i*=1.5", "drive.J_s=300"]);
    let set = dir.path().join("set");
    small_step_run(&set, &["drive.J_s=300", "drive.fc.J_i=10.5"]);
    let signals = |p: &Path| std::fs::read_to_string(p.join("signals.csv")).unwrap();
    assert_eq!(signals(&scaled), signals(&set), "7 kg m2 times 1.5 is 10.5");
    let after_set = dir.path().join("after_set");
    small_step_run(&after_set, &["drive.fc.J_i*=1.5", "drive.fc.J_i=5", "drive.J_s=300"]);
    let five = dir.path().join("five");
    small_step_run(&five, &["drive.fc.J_i=7.5", "drive.J_s=300"]);
    assert_eq!(signals(&after_set), signals(&five), "the scaling applies to the set value, 5 x 1.5");
    for (sets, expected) in [
        (vec!["drive.fc.nope*=2"], "`NAME*=FACTOR` scales a parameter, and `drive.fc.nope` is not one"),
        (vec!["drive.fc.J_i*=abc"], "the factor `abc` is not a finite number"),
        (vec!["drive.fc.J_i*=inf"], "the factor `inf` is not a finite number"),
        (vec!["drive.fc.J_i*=2", "drive.fc.J_i*=3"], "is already scaled by --set `drive.fc.J_i*=2`"),
    ] {
        let mut cmd = afc();
        cmd.args(["run", "fc_bench_small_step", "--t-end", "0.1"]);
        for s in &sets {
            cmd.args(["--set", s]);
        }
        let o = cmd.arg("--out").arg(dir.path().join("bad")).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(expected), "{sets:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
