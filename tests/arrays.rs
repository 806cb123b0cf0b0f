//! `[[array]]` (whole arrays at chosen times or at an interval, arrays/NAME.csv, the snapshot plot)
//! and `[[group]]` (element parameters set by position along the chain).
//!
//! The array tests run a small model file whose states and indexed outputs are known in closed
//! form (elements moving around a loop at constant speed, displacements growing linearly), so
//! that a row of arrays/NAME.csv is checked against the formula, against `signals.csv` at the same
//! time and against a `[[profile]]` that saw one sample. The group tests check the conveyor
//! scenarios' groups against the element lists they replaced and against a hand computation of the
//! element positions from the thesis' chain data (tests/common/chain.rs).

// The elements are 1-based in the CSV columns and in the formulas: index loops read as the formulas.
#![allow(clippy::needless_range_loop)]

mod common;

use std::path::{Path, PathBuf};

use common::chain::{l_chain, F_PRE, K, L_AFC};

/// Five elements moving at 1 m/s around a 10 m loop (positions `X`, values `T` growing with
/// position, as tests/profiles.rs), displacements `x[i]` growing at `i` m/s, and offsets `d[i]`
/// along the loop that stay at zero unless a group's `travel` moves them.
const MOVERS: &str = r#"model movers "Elements moving at constant speed around a loop" {
    param n: 1 = 5 "number of elements"
    param L: m = 10 "loop length"
    param V: m/s = 1 "speed"
    param s0: m = 0.05 "start offset"
    param k_T: N/m = 100 "value per metre of position"
    param g[n]: N = 0 "offset of each element's value"
    state s: m = s0 "distance travelled"
    state x[n]: m "displacement of each element"
    state d[n]: m "offset of each element along the loop"
    der(s) = V
    for i in 1..n {
        init x[i] = 0
        init d[i] = 0
        der(x[i]) = V*i
        der(d[i]) = 0
        output X[i]: m = mod((i - 1)*L/n + s + d[i], L) "position of element i"
        output T[i]: N = k_T*mod((i - 1)*L/n + s, L) + g[i] "a value that grows with position"
    }
    output s_out: m = s "distance travelled"
}
"#;

/// A fresh folder with the model, named by the test and a counter (the tests run in parallel).
fn temp_dir(test: &str) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("afc-arrays-{test}-{}-{k}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    std::fs::write(dir.join("movers.model"), MOVERS).expect("model file");
    dir
}

/// The scenario head: 3 s of RK4 at 1 ms, recorded every 0.05 s, with `x[2]` as a signal and the
/// profile `T` along `X` in 1 m bins; `tables` follow.
fn scenario_text(t_end: f64, tables: &str) -> String {
    format!(
        "system = \"movers.model\"\nt_end = {t_end}\n[integrator]\nstep = 1e-3\n[record]\ninterval = 0.05\nstates = [\"x[2]\"]\n\n[[profile]]\nvalue = \"T\"\nposition = \"X\"\nlength = 10.0\nbins = 10\nmarks = [5.0]\nmark_labels = [\"half way\"]\ntitle = \"T along the loop\"\n\n{tables}\n"
    )
}

fn run(test: &str, t_end: f64, tables: &str) -> (afc::run::Report, PathBuf) {
    let dir = temp_dir(test);
    let path = dir.join("movers.toml");
    std::fs::write(&path, scenario_text(t_end, tables)).expect("scenario");
    let out = dir.join("out");
    let report = afc::run::run_scenario(
        path.to_str().expect("utf-8"),
        Default::default(),
        Some(&out),
        afc::run::ProgressMode::Hidden,
    )
    .unwrap_or_else(|e| panic!("{test}: {e}"));
    (report, out)
}

fn error(test: &str, tables: &str) -> String {
    let dir = temp_dir(test);
    let path = dir.join("movers.toml");
    std::fs::write(&path, scenario_text(3.0, tables)).expect("scenario");
    let e = common::scenario_error(test, &path, &dir.join("out"));
    let e = e.replace(&path.display().to_string(), "movers.toml");
    std::fs::remove_dir_all(&dir).ok();
    e
}

/// The header and the rows of a CSV of numbers.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().expect("header").split(',').map(str::to_string).collect();
    let rows = lines.map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect()).collect();
    (header, rows)
}

/// The position of element `i` (1-based) of the movers at `t`: `mod((i-1)*2 + 0.05 + t, 10)`.
fn position(i: usize, t: f64) -> f64 {
    ((i - 1) as f64 * 2.0 + 0.05 + t).rem_euclid(10.0)
}

#[test]
fn an_array_at_chosen_times_has_one_column_per_element_and_the_exact_times() {
    let (report, out) = run(
        "times",
        3.0,
        "[[array]]\nvalue = \"T\"\ntimes = [0.5, 1.2345, 2.9]\nprofile = \"T\"\n\n[[array]]\nname = \"x_at\"\nvalue = \"x\"\ntimes = [1.2345]",
    );
    let (header, rows) = read_csv(&out.join("arrays/T.csv"));
    assert_eq!(header, ["time_s", "T[1] [N]", "T[2] [N]", "T[3] [N]", "T[4] [N]", "T[5] [N]"]);
    assert_eq!(rows.len(), 3);
    for (row, t) in rows.iter().zip([0.5, 1.2345, 2.9]) {
        // 1.2345 s is between RK4's 1 ms steps: the row is at the time asked for, interpolated.
        assert_eq!(row[0], t);
        for i in 1..=5 {
            let want = 100.0 * position(i, t);
            assert!((row[i] - want).abs() < 1e-9, "T[{i}] at {t}: {} against {want}", row[i]);
        }
    }
    // The array state: x[i] = i*t, exact on the step's Hermite cubic.
    let (header, rows) = read_csv(&out.join("arrays/x_at.csv"));
    assert_eq!(header, ["time_s", "x[1] [m]", "x[2] [m]", "x[3] [m]", "x[4] [m]", "x[5] [m]"]);
    assert_eq!(rows.len(), 1);
    for i in 1..=5 {
        assert!((rows[0][i] - i as f64 * 1.2345).abs() < 1e-12, "x[{i}]: {}", rows[0][i]);
    }
    let a = &report.summary["arrays"]["T"];
    assert_eq!(a["rows"], 3);
    assert_eq!(a["elements"], 5);
    assert_eq!(a["csv"], "arrays/T.csv");
    assert_eq!(a["plot"], "plots/snapshots_T.svg");
    std::fs::remove_dir_all(out.parent().expect("dir")).ok();
}

#[test]
fn an_interval_array_has_its_rows_and_the_values_of_signals_csv() {
    let (report, out) =
        run("interval", 3.0, "[[array]]\nvalue = \"x\"\ninterval = 0.25\nfrom = 1.0\nto = 2.6");
    let (_, rows) = read_csv(&out.join("arrays/x.csv"));
    // 1.0, 1.25, ..., 2.5: floor((2.6 - 1.0)/0.25) + 1 = 7 rows.
    let times: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    assert_eq!(times, [1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5]);
    assert_eq!(report.summary["arrays"]["x"]["rows"], 7);
    // signals.csv records x[2] every 0.05 s: at the same times the values are the same numbers.
    let (header, sig) = read_csv(&out.join("signals.csv"));
    let col = header.iter().position(|h| h == "x[2] [m]").expect("x[2] column");
    for r in &rows {
        let s = sig.iter().find(|s| s[0] == r[0]).unwrap_or_else(|| panic!("no row at {}", r[0]));
        assert_eq!(s[col], r[2], "x[2] at {}", r[0]);
    }
    std::fs::remove_dir_all(out.parent().expect("dir")).ok();
}

#[test]
fn the_array_at_the_last_sample_equals_a_profile_of_that_sample_alone() {
    // The profile starts at t_end, so it holds the one sample at 2.9 s: per bin the value of the
    // element in it, which must be the array's value of that element at 2.9 s.
    let dir = temp_dir("profile");
    let text = scenario_text(2.9, "[[array]]\nvalue = \"T\"\ntimes = [2.9]\nprofile = \"T\"")
        .replace("title = \"T along the loop\"", "title = \"T along the loop\"\nfrom = 2.9");
    let path = dir.join("movers.toml");
    std::fs::write(&path, text).expect("scenario");
    let out = dir.join("out");
    afc::run::run_scenario(
        path.to_str().expect("utf-8"),
        Default::default(),
        Some(&out),
        afc::run::ProgressMode::Hidden,
    )
    .expect("run");
    let (_, rows) = read_csv(&out.join("arrays/T.csv"));
    let (_, bins) = read_csv(&out.join("profiles/T.csv"));
    assert_eq!(rows.len(), 1);
    let mut filled = 0;
    for i in 1..=5 {
        let b = position(i, 2.9).floor() as usize;
        assert_eq!(bins[b][2], rows[0][i], "element {i} in bin {b}");
        filled += 1;
    }
    assert_eq!(filled, 5);
    // Columns x_start, x_end, max, min, hits (no base): five bins hold one element each.
    assert_eq!(bins.iter().filter(|r| r[4] == 1.0).count(), 5);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_snapshot_plot_has_one_line_per_time_with_the_time_in_its_legend() {
    let (_, out) = run("plot", 3.0, "[[array]]\nvalue = \"T\"\ntimes = [0.5, 1.2345, 2.9]\nprofile = \"T\"");
    let svg = std::fs::read_to_string(out.join("plots/snapshots_T.svg")).expect("snapshot plot");
    for label in
        ["t = 0.5 s", "t = 1.2345 s", "t = 2.9 s", "T along the loop at chosen times", "half way", "X [m]"]
    {
        assert!(svg.contains(label), "no `{label}` in the snapshot plot");
    }
    // The envelope beside it is still drawn.
    assert!(out.join("plots/profile_T.svg").is_file());
    std::fs::remove_dir_all(out.parent().expect("dir")).ok();
}

#[test]
fn arrays_do_not_change_the_solution() {
    let (_, plain) = run("plain", 3.0, "");
    let (_, with) = run("with", 3.0, "[[array]]\nvalue = \"x\"\ntimes = [0.0001, 1.2345, 2.99999]");
    let a = std::fs::read_to_string(plain.join("signals.csv")).expect("signals");
    let b = std::fs::read_to_string(with.join("signals.csv")).expect("signals");
    assert_eq!(a, b);
    for d in [plain, with] {
        std::fs::remove_dir_all(d.parent().expect("dir")).ok();
    }
}

#[test]
fn array_errors_name_the_key_and_value() {
    let cases = [
        ("unknown", "[[array]]\nvalue = \"T_link\"\ntimes = [1.0]"),
        ("scalar", "[[array]]\nvalue = \"s_out\"\ntimes = [1.0]"),
        ("decreasing", "[[array]]\nvalue = \"T\"\ntimes = [2.0, 1.0]"),
        ("late", "[[array]]\nvalue = \"T\"\ntimes = [1.0, 4.0]"),
        ("negative", "[[array]]\nvalue = \"T\"\ntimes = [-1.0]"),
        ("both", "[[array]]\nvalue = \"T\"\ntimes = [1.0]\ninterval = 0.1"),
        ("neither", "[[array]]\nvalue = \"T\""),
        ("interval", "[[array]]\nvalue = \"x\"\ninterval = 0.0"),
        ("window", "[[array]]\nvalue = \"x\"\ninterval = 0.1\nfrom = 2.0\nto = 1.0"),
        ("profile", "[[array]]\nvalue = \"x\"\ntimes = [1.0]\nprofile = \"T\""),
        ("no_profile", "[[array]]\nvalue = \"T\"\ntimes = [1.0]\nprofile = \"P\""),
        ("key", "[[array]]\nvalue = \"T\"\ntime = [1.0]"),
    ];
    let text: Vec<String> =
        cases.iter().map(|(test, tables)| format!("{tables}\n=> {}\n", error(test, tables))).collect();
    insta::assert_snapshot!("array_errors", text.join("\n"));
}

#[test]
fn a_group_takes_the_elements_nearest_its_position() {
    // At t = 0 the elements are at 0.05, 2.05, 4.05, 6.05, 8.05 m; moved on by 1 m of travel of
    // `d`, at 1.05 ... 9.05 m. The front nearest to 7.0 is then element 4 (7.05 m).
    let (report, out) = run(
        "group",
        0.1,
        "[[group]]\nparam = \"g\"\nvalue = 1000.0\nposition = \"X\"\ndisplacement = \"d\"\ntravel = 1.0\nat = 7.0\nelements = 2",
    );
    assert_eq!(report.summary["groups"][0]["elements"], serde_json::json!([3, 4]));
    let (report, _) =
        run("group_length", 0.1, "[[group]]\nparam = \"g\"\nposition = \"X\"\nat = 6.1\nlength = 4.1");
    assert_eq!(report.summary["groups"][0]["elements"], serde_json::json!([2, 3, 4]));
    std::fs::remove_dir_all(out.parent().expect("dir")).ok();
}

#[test]
fn group_errors_name_the_key_and_value() {
    let g = "[[group]]\nparam = \"g\"\nposition = \"X\"\n";
    let cases = [
        ("negative", format!("{g}at = -1.0\nelements = 2")),
        ("outside", format!("{g}at = 30.0\nelements = 2")),
        ("count", format!("{g}at = 2.0\nelements = 9")),
        ("size", format!("{g}at = 2.0")),
        ("length", format!("{g}at = 2.0\nlength = -3.0")),
        ("empty", format!("{g}at = 1.0\nlength = 0.5")),
        ("param", "[[group]]\nparam = \"k_T\"\nposition = \"X\"\nat = 2.0\nelements = 1".to_string()),
        ("travel", format!("{g}at = 2.0\nelements = 1\ntravel = 1.0")),
        ("position", "[[group]]\nparam = \"g\"\nposition = \"T_link\"\nat = 2.0\nelements = 1".to_string()),
    ];
    let text: Vec<String> =
        cases.iter().map(|(test, tables)| format!("{tables}\n=> {}\n", error(test, tables))).collect();
    insta::assert_snapshot!("group_errors", text.join("\n"));
}

/// A built-in scenario, prepared (its system opened and its parameters set), not run.
fn prepared(name: &str) -> afc::scenario::Prepared {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    let path = common::workspace_path(&format!("scenarios/{name}.toml"));
    let (file, source) = afc::scenario::load(&path).expect("scenario");
    afc::scenario::prepare(file, source, Default::default()).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn the_conveyor_groups_are_the_element_lists_they_replaced() {
    // (scenario, parameter, the list of elements the scenario gave by hand before, travel, at)
    let cases = [
        ("afc_fc_jam", "chain.jam", 780, 21.469, 262.0),
        ("afc_fc_jam_force", "chain.jam", 780, 21.469, 262.0),
        ("afc_fc_tl_jam", "chain.jam", 780, 21.469, 262.0),
        ("afc_fc_ramp", "chain.blk", 744, 21.469, 251.0),
        ("afc_fc_tl_ramp", "chain.blk", 744, 21.469, 251.0),
        ("afc_cst_jam", "chain.jam", 768, 25.208, 262.0),
        ("afc_cst_jam_force", "chain.jam", 768, 25.208, 262.0),
        ("afc_cst_ramp", "chain.blk", 732, 25.208, 251.0),
    ];
    // The hand computation (docs/physics.md §7): element i starts at (i-1)*delta of displacement
    // (the pretension stretch delta = F_pre/k) and sits at X = (i-1)*l + x_i with l = L_chain/n.
    let n = 1730;
    let (l, delta) = (l_chain() / n as f64, F_PRE / K);
    for (name, param, first, travel, at) in cases {
        let p = prepared(name);
        let want: Vec<usize> = (first..first + 10).collect();
        let set: Vec<usize> =
            (1..=n).filter(|&i| p.system.get_param(param, Some(i)).expect("element") != 0.0).collect();
        assert_eq!(set, want, "{name}: the elements with {param} set");
        assert_eq!(p.groups, [(param.to_string(), want.clone())], "{name}");
        let x = |i: usize| (i - 1) as f64 * l + (i - 1) as f64 * delta + travel;
        let front = (1..=n).min_by(|&a, &b| (x(a) - at).abs().total_cmp(&(x(b) - at).abs())).expect("n > 0");
        assert_eq!(front, first + 9, "{name}: the hand computation's front element");
        assert!(x(front) < L_AFC, "{name}: the front is on the top race");
    }
}
