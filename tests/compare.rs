//! `afc compare`: two runs of the fluid coupling bench start-up, the second at a lower supply
//! voltage (3000 V held). The independent check: the metric differences are the two summary.json values
//! subtracted here, and the largest `|B - A|` of a signal is the largest difference of the two
//! `signals.csv` columns computed here row by row (the runs share their recording grid). The
//! overlay plots are read back from their SVG text; bad folders and signals give errors that name
//! them.

mod common;

use common::{afc_command as afc, column, text};

use std::path::Path;

fn run(out: &Path, set: &[&str]) {
    let mut c = afc();
    c.args(["run", "fc_bench_startup", "--t-end", "27", "--out"]).arg(out);
    for s in set {
        c.args(["--set", s]);
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn compares_metrics_and_signals_of_two_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("nominal"), tmp.path().join("low_v"));
    run(&a, &[]);
    run(&b, &["V=3000"]);
    let out = tmp.path().join("cmp");
    let o = afc()
        .arg("compare")
        .arg(&a)
        .arg(&b)
        .args(["--signal", "w_s", "--signal", "T_e [pu]", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let printed = text(&o);
    assert!(printed.contains("A: ") && printed.contains("nominal") && printed.contains("low_v"), "{printed}");

    // Metrics: B - A of the two summaries.
    let (sa, sb, sc) =
        (json(&a.join("summary.json")), json(&b.join("summary.json")), json(&out.join("summary.json")));
    let metrics = sc["metrics"].as_array().unwrap();
    assert_eq!(metrics.len(), sa["metrics"].as_object().unwrap().len());
    for m in metrics {
        let name = m["name"].as_str().unwrap();
        let (va, vb) =
            (sa["metrics"][name]["value"].as_f64().unwrap(), sb["metrics"][name]["value"].as_f64().unwrap());
        // serde_json's float parsing may be one unit in the last place off: compare to 1e-12.
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs().max(1e-300);
        assert!(close(m["difference"].as_f64().unwrap(), vb - va), "{name}");
        assert!((m["relative"].as_f64().unwrap() - (vb - va) / va.abs()).abs() < 1e-15, "{name}");
        assert!(printed.contains(name), "{printed}");
    }
    assert!(
        metrics.iter().any(|m| m["difference"].as_f64() != Some(0.0)),
        "the lower voltage changes a metric"
    );

    // Signals: the largest row-by-row difference of the two columns.
    let (ca, cb) = (
        std::fs::read_to_string(a.join("signals.csv")).unwrap(),
        std::fs::read_to_string(b.join("signals.csv")).unwrap(),
    );
    let signals = sc["signals"].as_array().unwrap();
    assert_eq!(signals.len(), 2);
    for (s, column_name) in signals.iter().zip(["w_s [rad/s]", "T_e [pu]"]) {
        assert_eq!(s["column"], column_name);
        let (xa, xb) = (column(&ca, column_name), column(&cb, column_name));
        assert_eq!(xa.len(), xb.len());
        let (mut d, mut at) = (0.0f64, 0.0);
        for (p, q) in xa.iter().zip(&xb) {
            assert_eq!(p.0, q.0, "one recording grid");
            if (q.1 - p.1).abs() > d {
                (d, at) = ((q.1 - p.1).abs(), p.0);
            }
        }
        assert!(d > 0.0);
        assert!((s["max_abs_difference"].as_f64().unwrap() - d).abs() <= 1e-12 * d, "{column_name}");
        assert_eq!(s["time_of_max_abs_difference"].as_f64().unwrap(), at, "{column_name}");
        let max_a = xa.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        assert!((s["max_a"].as_f64().unwrap() - max_a).abs() <= 1e-12 * max_a.abs());
    }
    let table = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    assert_eq!(table.lines().count(), metrics.len() + 1);
    assert!(table.starts_with("metric,unit,A,B,B - A,(B - A)/|A|,description\n"));

    // The overlays: both runs in the legend, the sprocket speed axis in rad/s, a PNG beside.
    let svg = std::fs::read_to_string(out.join("plots/01_w_s.svg")).unwrap();
    for label in ["w_s in nominal", "w_s in low_v", "w_s [rad/s]", "time [s]"] {
        assert!(svg.contains(label), "`{label}` not in the overlay");
    }
    assert!(std::fs::read(out.join("plots/02_t_e.png")).unwrap().starts_with(b"\x89PNG"));

    // Comparing a run with itself: no difference anywhere.
    let same =
        afc().arg("compare").arg(&a).arg(&a).arg("--out").arg(tmp.path().join("same")).output().unwrap();
    assert!(same.status.success(), "{}", text(&same));
    let s = json(&tmp.path().join("same/summary.json"));
    assert!(s["signals"].as_array().unwrap().iter().all(|x| x["max_abs_difference"] == 0.0));
    assert!(s["metrics"].as_array().unwrap().iter().all(|x| x["difference"] == 0.0));
}

#[test]
fn bad_folders_and_signals_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a");
    let o = afc().arg("compare").arg(&a).arg(&a).output().unwrap();
    assert!(!o.status.success());
    assert!(text(&o).contains("cannot read") && text(&o).contains("summary.json"), "{}", text(&o));

    run(&a, &[]);
    let o = afc()
        .arg("compare")
        .arg(&a)
        .arg(&a)
        .args(["--signal", "w_x", "--out"])
        .arg(tmp.path().join("c"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let t = text(&o);
    assert!(t.contains("no signal `w_x`") && t.contains("w_s"), "{t}");
    assert!(!tmp.path().join("c").exists(), "nothing written on an error");
}
