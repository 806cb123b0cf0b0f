//! The `[[metric]]` tables of a scenario: their values against pandas-style statistics computed
//! here from the `signals.csv` the same run wrote (the independent check: the CSV holds every
//! digit, and `df[(t >= a) & (t <= b)].mean()` is the arithmetic mean of the rows in the window),
//! the terminal table at four significant digits, sweep columns, and the errors of bad tables.

mod common;

use common::{afc_command as afc, column, text};

use std::path::Path;

/// What pandas gives for the rows with `a <= t <= b`: their mean and root mean square.
fn window_mean_rms(rows: &[(f64, f64)], a: f64, b: f64) -> (f64, f64, usize) {
    let w: Vec<f64> = rows.iter().filter(|(t, _)| (a..=b).contains(t)).map(|(_, v)| *v).collect();
    let n = w.len() as f64;
    (w.iter().sum::<f64>() / n, (w.iter().map(|v| v * v).sum::<f64>() / n).sqrt(), w.len())
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary.json"))
        .expect("summary.json parses")
}

const EXTRA: &str = r#"
[[metric]]
name = "T_e_rms"
signal = "T_e"
stat = "rms"
window = [20.0, 30.0]

[[metric]]
signal = "T_e"
stat = "time_of_max"

[[metric]]
name = "w_m_min_late"
description = "slowest motor speed after the fill"
signal = "w_m"
stat = "min"
window = [15.0, 30.0]
"#;

#[test]
fn metrics_equal_pandas_style_statistics_of_the_written_signals() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(afc::scenario::builtin_dir().join("fc_bench_startup.toml")).unwrap();
    let scenario = dir.path().join("startup.toml");
    std::fs::write(&scenario, format!("{base}{EXTRA}")).unwrap();
    let out = dir.path().join("out");
    let o = afc().arg("run").arg(&scenario).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let csv = std::fs::read_to_string(out.join("signals.csv")).unwrap();
    let s = summary(&out);
    let m = &s["metrics"];
    let value = |name: &str| m[name]["value"].as_f64().unwrap_or_else(|| panic!("no metric {name}: {m}"));

    for (name, col) in [("w_s_mean", "w_s [rad/s]"), ("slip_mean", "slip [1]"), ("P_in_mean", "P_in [W]")] {
        let (mean, _, n) = window_mean_rms(&column(&csv, col), 25.0, 30.0);
        assert_eq!(n, 5001, "25-30 s at 1 ms, both ends");
        assert_eq!(m[name]["samples"], 5001);
        assert!((value(name) - mean).abs() <= 1e-12 * mean.abs(), "{name}: {} against {mean}", value(name));
    }
    let (_, rms, _) = window_mean_rms(&column(&csv, "T_e [N*m]"), 20.0, 30.0);
    assert!((value("T_e_rms") - rms).abs() <= 1e-12 * rms, "{} against {rms}", value("T_e_rms"));
    assert_eq!(m["T_e_rms"]["unit"], "N*m");

    // The largest value takes every integrator step, as the signal's own extreme in summary.json
    // does, so over the whole run the two are the same number; per unit it is divided by the base.
    let t_e = &s["signals"]["T_e"];
    // (serde_json reads numbers back to within an ulp, not always exactly.)
    let t_e_max_pu = t_e["max"].as_f64().unwrap() / 5122.0;
    assert!(
        (value("T_e_max") - t_e_max_pu).abs() <= 1e-15 * t_e_max_pu,
        "{} against {t_e_max_pu}",
        value("T_e_max")
    );
    assert_eq!(m["T_e_max"]["unit"], "pu");
    assert_eq!(m["T_e_max"]["time"], t_e["t_max"]);
    assert_eq!(value("T_e_time_of_max"), t_e["t_max"].as_f64().unwrap());
    assert_eq!(m["T_e_time_of_max"]["unit"], "s");
    // A windowed minimum is at most the smallest recorded sample in the window.
    let late = column(&csv, "w_m [rad/s]");
    let recorded_min =
        late.iter().filter(|(t, _)| (15.0..=30.0).contains(t)).map(|(_, v)| *v).fold(f64::INFINITY, f64::min);
    assert!(value("w_m_min_late") <= recorded_min && value("w_m_min_late") > 0.99 * recorded_min);
    assert_eq!(m["w_m_min_late"]["description"], "slowest motor speed after the fill");

    // The terminal shows the metrics first, in the scenario's order, at four significant digits,
    // with SI prefixes in the unit.
    let stdout = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines[0], "metrics:", "{stdout}");
    assert!(lines[1].trim_start().starts_with("T_e_max "), "{stdout}");
    let p_in = lines.iter().find(|l| l.trim_start().starts_with("P_in_mean")).expect("a P_in_mean row");
    let p_kw = value("P_in_mean") / 1e3;
    assert!((1.0..1000.0).contains(&p_kw), "{p_kw} kW");
    let decimals = (3 - p_kw.log10().floor() as i32) as usize;
    assert!(p_in.contains(&format!("{p_kw:.decimals$} kW")), "{p_in}");
    assert!(p_in.contains("mean of P_in over 25-30 s"), "{p_in}");
    assert_eq!(
        m["P_in_mean"]["text"].as_str().unwrap(),
        p_in.split_whitespace().skip(1).take(2).collect::<Vec<_>>().join(" ")
    );
    // No number on the terminal has more than four significant digits (event times are to the
    // millisecond, and whole numbers are counts).
    let numbers: String =
        lines.iter().filter(|l| !l.trim_start().starts_with("event at")).map(|l| format!("{l}\n")).collect();
    for word in numbers.split(|c: char| c.is_whitespace() || c == ',' || c == '(' || c == ')') {
        if let Ok(v) = word.parse::<f64>() {
            let digits = word.trim_start_matches('-').split('e').next().unwrap().replace('.', "");
            let digits = digits.trim_start_matches('0');
            assert!(digits.len() <= 4 || v.fract() == 0.0, "`{word}` has more than four digits:\n{stdout}");
        }
    }
}

#[test]
fn a_sweep_takes_scenario_metrics_as_columns() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = dir.path().join("s.toml");
    std::fs::write(
        &sweep,
        "scenario = \"fc_bench_startup\"\nmetrics = [\"w_s_mean\", \"T_e\"]\njobs = 2\n[values]\n\"drive.J_s\" = [100.0, 300.0]\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = afc().arg("sweep").arg(&sweep).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header[2], "w_s_mean [rad/s]");
    assert_eq!(header[3], "T_e max [N*m]");
    for (k, line) in csv.lines().skip(1).enumerate() {
        let run = summary(&out.join("runs").join(format!("{:03}", k + 1)));
        let cell: f64 = line.split(',').nth(2).unwrap().parse().unwrap();
        let value = run["metrics"]["w_s_mean"]["value"].as_f64().unwrap();
        assert!((cell - value).abs() <= 1e-15 * value.abs(), "{cell} against {value}");
    }
    // One plot per swept parameter and metric, titled with both, its axis in the metric's unit.
    let svg = std::fs::read_to_string(out.join("plots/w_s_mean_vs_drive_j_s.svg")).expect("the metric plot");
    assert!(svg.contains("w_s_mean against drive.J_s") && svg.contains("w_s_mean [rad/s]"), "{svg}");
    assert!(out.join("plots/t_e_vs_drive_j_s.svg").is_file());
    // The terminal's table: every digit stays in sweep.csv, the terminal shows four.
    let stdout = String::from_utf8_lossy(&o.stdout);
    let cell: f64 = csv.lines().nth(1).unwrap().split(',').nth(2).unwrap().parse().unwrap();
    assert!(stdout.contains(&afc::output::format::format_sig(cell, 4)), "{stdout}");
    assert!(!stdout.contains(&format!("{cell}")) || format!("{cell}").len() <= 6, "{stdout}");
    // A name that is neither a signal nor a metric names both lists.
    std::fs::write(
        &sweep,
        "scenario = \"fc_bench_startup\"\nmetrics = [\"nope\"]\n[values]\n\"drive.J_s\" = [100.0]\n",
    )
    .unwrap();
    let o = afc().arg("sweep").arg(&sweep).arg("--out").arg(dir.path().join("bad")).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o);
    assert!(
        err.contains("`nope` is neither a recorded signal nor a [[metric]]") && err.contains("w_s_mean"),
        "{err}"
    );
}

#[test]
fn bad_metric_tables_are_refused_with_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let base =
        std::fs::read_to_string(afc::scenario::builtin_dir().join("fc_bench_small_step.toml")).unwrap();
    let scenario = dir.path().join("bad.toml");
    for (table, expect) in [
        (
            "signal = \"nope\"\nstat = \"mean\"",
            "[[metric]] #1 \"nope_mean\": signal = \"nope\": not a recorded signal",
        ),
        ("stat = \"mean\"", "give either `signal`"),
        ("signal = \"T_e\"\nprofile = \"x\"\nstat = \"max\"", "not both or neither"),
        ("signal = \"T_e\"\nstat = \"median\"", "unknown variant `median`"),
        ("signal = \"T_e\"\nstat = \"mean\"\nwindow = [1.0]", "window = [1]: a window is two numbers"),
        (
            "signal = \"T_e\"\nstat = \"mean\"\nwindow = [5.0, 99.0]",
            "window = [5, 99]: 99 is not a time in s from 0 to t_end",
        ),
        ("signal = \"T_e\"\nstat = \"mean\"\nwindow = [5.0, 2.0]", "the window must end after it starts"),
        ("signal = \"slip\"\nstat = \"mean\"\nper_unit = true", "per_unit = true, but `slip` has no base"),
        ("name = \"T_e\"\nsignal = \"T_e\"\nstat = \"max\"", "a recorded signal has this name"),
        ("name = \"a b\"\nsignal = \"T_e\"\nstat = \"max\"", "name = \"a b\": a metric name is letters"),
        ("profile = \"T_link\"\nstat = \"max\"", "the scenario has no [[profile]] of this name"),
        (
            "signal = \"T_e\"\nstat = \"max\"\n[[metric]]\nsignal = \"T_e\"\nstat = \"max\"",
            "two metrics have this name",
        ),
    ] {
        std::fs::write(&scenario, format!("{base}\n[[metric]]\n{table}\n")).unwrap();
        let o = afc().arg("run").arg(&scenario).arg("--out").arg(dir.path().join("bad")).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{table}: {err}");
        assert!(err.contains(expect), "{table}: expected `{expect}` in:\n{err}");
        assert!(!dir.path().join("bad").exists(), "{table}: a result folder was written");
    }
    // A shorter trial run leaves a metric whose window ends after it out, with a note.
    std::fs::write(
        &scenario,
        format!("{base}\n[[metric]]\nsignal = \"T_e\"\nstat = \"mean\"\nwindow = [20.0, 30.0]\n"),
    )
    .unwrap();
    let out = dir.path().join("short");
    let o = afc().arg("run").arg(&scenario).args(["--t-end", "5", "--out"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("is left out: its window ends after --t-end 5"), "{}", text(&o));
    assert!(summary(&out).get("metrics").is_none());
}
