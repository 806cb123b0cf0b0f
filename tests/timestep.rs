//! `afc timestep`: the time-step study (thesis §7.6) on the decoupled fluid coupling drive's first
//! 2 s (the direct-on-line start of the motor, before the coupling fills at 5 s: smooth inputs and
//! no events). The independent check is RK4's theoretical order: its global error falls as h^4.

use std::path::Path;
use std::process::{Command, Output};

fn afc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_afc"))
}

fn timestep(args: &[&str], out: &Path) -> Output {
    afc().arg("timestep").args(args).arg("--out").arg(out).output().unwrap()
}

fn ok(o: &Output) -> String {
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    stdout
}

/// The rows of a CSV without quoted commas in the columns read (the message column is last).
fn rows(out: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(out.join("timestep.csv")).unwrap();
    let mut lines = text.lines();
    let split = |l: &str| -> Vec<String> {
        let mut cells = Vec::new();
        let (mut cur, mut quoted) = (String::new(), false);
        for c in l.chars() {
            match c {
                '"' => quoted = !quoted,
                ',' if !quoted => cells.push(std::mem::take(&mut cur)),
                _ => cur.push(c),
            }
        }
        cells.push(cur);
        cells
    };
    let header = split(lines.next().unwrap());
    (header, lines.map(split).collect())
}

fn col(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column `{name}` in {header:?}"))
}

#[test]
fn rk4_errors_fall_at_its_fourth_order() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ts");
    let stdout = ok(&timestep(
        &["fc_bench_startup", "--method", "rk4", "--steps", "4e-4,2e-4,1e-4,5e-5,2.5e-5", "--end", "2"],
        &out,
    ));
    let (h, r) = rows(&out);
    assert_eq!(r.len(), 5, "one row per step: {r:?}");
    let (step, err, role, status) =
        (col(&h, "step [s]"), col(&h, "signal_error"), col(&h, "role"), col(&h, "status"));
    let steps: Vec<f64> = r.iter().map(|x| x[step].parse().unwrap()).collect();
    assert_eq!(steps, [4e-4, 2e-4, 1e-4, 5e-5, 2.5e-5], "coarse to fine");
    assert!(r.iter().all(|x| x[status] == "ok"), "{r:?}");
    // The finest run is the reference: its error is zero.
    assert_eq!(r[4][role], "ladder, reference");
    assert_eq!(r[4][err].parse::<f64>().unwrap(), 0.0);
    let errs: Vec<f64> = r[..4].iter().map(|x| x[err].parse().unwrap()).collect();
    assert!(errs.windows(2).all(|w| w[1] < w[0]), "errors fall with the step: {errs:?}");
    // RK4's global error is C h^4. Against the reference at h/4 the error of the run at h is
    // e(h) - e(h/4), which biases the finest pair's order by log2((1 - 1/256) / (1 - 1/16)) =
    // +0.09; at the coarsest step (h omega = 0.13 for the 50 Hz supply) the error is not yet in
    // its asymptotic h^4 regime (3.6 measured for the first pair). Hence a margin of 0.5 on the
    // fitted order over the ladder and on each finer pair's order.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let order = summary["orders"][0]["order"].as_f64().unwrap();
    assert!((order - 4.0).abs() < 0.5, "fitted order {order}");
    let local = col(&h, "order");
    for x in &r[2..4] {
        let o: f64 = x[local].parse().unwrap();
        assert!((o - 4.0).abs() < 0.5, "order {o} at step {}", x[step]);
    }
    // The terminal table at four significant digits, and the order.
    assert!(stdout.contains("observed order of rk4: 3."), "{stdout}");
    assert!(stdout.contains("rk4 (ref)") && stdout.contains("2.500e-5"), "{stdout}");
    // The convergence plot: log-log charts against step and cost, the order in the legend.
    let svg = std::fs::read_to_string(out.join("plots/convergence.svg")).unwrap();
    for label in [
        "error against step",
        "error against cost",
        "step taken [s]",
        "wall time [s]",
        "rk4 (observed order 3.",
    ] {
        assert!(svg.contains(label), "`{label}` is not in the plot");
    }
    // Each run's result folder, with its integrator as run.
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("runs/rk4_0.0001/summary.json")).unwrap())
            .unwrap();
    assert_eq!(run["integrator"]["step"], 1e-4);
    assert_eq!(run["t_end"], 2.0);
}

#[test]
fn methods_and_an_unstable_step_are_rows_of_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ts");
    // 0.1 s is twice RK4's stability bound on the motor (0.05 s at the start): refused, a row.
    let stdout = ok(&timestep(
        &[
            "fc_bench_startup",
            "--method",
            "rk4,adaptive",
            "--steps",
            "0.1,1e-4",
            "--tolerances",
            "1e-4,1e-6",
            "--reference",
            "rk4:5e-5",
            "--metric",
            "T_e_max",
            "--metric",
            "w_m",
            "--end",
            "1",
            "--jobs",
            "1",
        ],
        &out,
    ));
    let (h, r) = rows(&out);
    assert_eq!(r.len(), 5, "two methods x two settings, and the reference: {r:?}");
    let (m, status, role, err) =
        (col(&h, "method"), col(&h, "status"), col(&h, "role"), col(&h, "signal_error"));
    let methods: Vec<&str> = r.iter().map(|x| x[m].as_str()).collect();
    assert_eq!(methods, ["rk4", "rk4", "adaptive", "adaptive", "rk4"]);
    assert_eq!(r[0][status], "unstable");
    assert!(r[0].last().unwrap().contains("stability bound"), "{:?}", r[0]);
    assert_eq!(r[0][err], "", "an unstable run has no error");
    assert_eq!(r[4][role], "reference");
    assert_eq!(r[4][err].parse::<f64>().unwrap(), 0.0);
    for x in &r[1..4] {
        assert_eq!(x[status], "ok");
        assert!(x[err].parse::<f64>().unwrap() > 0.0, "{x:?}");
    }
    // The metrics: a [[metric]] and a recorded signal (its largest value), with their units.
    assert!(h.contains(&"T_e_max [pu]".to_string()) || h.iter().any(|c| c.starts_with("T_e_max [")), "{h:?}");
    assert!(h.contains(&"w_m rel_error".to_string()), "{h:?}");
    assert!(h.contains(&"atol".to_string()) && h.contains(&"rhs_evals".to_string()), "{h:?}");
    assert!(stdout.contains("unstable"), "{stdout}");
    let svg = std::fs::read_to_string(out.join("plots/convergence.svg")).unwrap();
    assert!(svg.contains("error against tolerance") && svg.contains("adaptive (observed order"));
}

#[test]
fn bad_arguments_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ts");
    let cases: [(&[&str], &[&str]); 6] = [
        (&["--method", "euler"], &["euler", "rk4"]),
        (&["--method", "rk4", "--steps", "-1e-5"], &["-1e-5", "positive"]),
        (&["--method", "rk4", "--steps", "1e-5,x"], &["`x`", "not a number"]),
        (&["--metric", "T_nope"], &["T_nope", "T_e_max"]),
        (&["--reference", "rk4:abc"], &["abc", "positive"]),
        (&["--method", "adaptive", "--steps", "1e-5"], &["--steps", "adaptive"]),
    ];
    for (args, words) in cases {
        let mut all = vec!["fc_bench_startup", "--end", "0.5"];
        all.extend_from_slice(args);
        let o = timestep(&all, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        for w in words {
            assert!(err.contains(w), "{args:?}: `{w}` is not in: {err}");
        }
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(!out.exists(), "nothing is written before the runs are checked");
}
