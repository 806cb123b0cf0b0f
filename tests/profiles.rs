//! Indexed outputs (`output NAME[i]` inside a `for` loop) and the simulator's `[[profile]]`
//! recording built on them.
//!
//! The language part runs the fixture `codegen/tests/fixtures/profile_demo.model` (a closed chain
//! reporting per-link tensions and per-element positions) through the interpreter and through its
//! generated Rust (`generated::fixtures::profile_demo`), which must agree to 1e-12 and must not
//! allocate; `show` and the generated code are snapshots in codegen/tests/snapshots.rs, the
//! checker's message for an indexed output outside a loop is one here. The simulator part runs small
//! model files in a temporary folder whose positions and values are known in closed form and checks
//! the per-bin maxima.

mod common;

use common::*;

use codegen::interp::{Interpreted, ParamValues};
use generated::fixtures::profile_demo;
use generated::Model;

const FIXTURE_MODEL: &str = "codegen/tests/fixtures/profile_demo.model";

// Counting allocations of this thread only (the tests run in parallel).
mod alloc_count;
use alloc_count::allocations;

// ----- Helpers -----

fn compiled() -> codegen::Compiled {
    codegen::compile_file(&workspace_path(FIXTURE_MODEL))
        .unwrap_or_else(|e| panic!("profile_demo does not compile:\n{e}"))
}

fn interpreted() -> Interpreted {
    Interpreted::new(compiled().model).expect("structure")
}

fn params_n(m: &Interpreted, n: f64) -> ParamValues {
    let mut p = m.default_params();
    m.set_param(&mut p, "n", None, n).expect("n");
    m.validate(&p).expect("valid");
    p
}

fn generated_with(n: f64) -> profile_demo::Model {
    let mut g = profile_demo::Model::default();
    g.set("n", None, n).expect("n");
    g.validate().expect("valid");
    g
}

// ----- The language: indexed outputs -----

#[test]
fn metadata_of_indexed_outputs() {
    let names: Vec<&str> = profile_demo::ARRAY_OUTPUTS.iter().map(|o| o.name).collect();
    assert_eq!(names, ["T_link", "X_link", "dT", "v_rel"]);
    assert_eq!(profile_demo::N_ARRAY_OUTPUTS, 4);
    let t = &profile_demo::ARRAY_OUTPUTS[0];
    assert_eq!((t.unit, t.size), ("N", "n"));
    assert_eq!(t.doc, "tension between element i and element i+1");
    let g = generated_with(13.0);
    assert_eq!(g.array_outputs().len(), 4);
    assert_eq!(g.array_output_len(1), 13);
    let m = interpreted();
    let p = params_n(&m, 13.0);
    assert_eq!(m.array_output_len(1, &p), 13);
    assert_eq!(m.model.array_outputs.iter().map(|o| o.name.as_str()).collect::<Vec<_>>(), names);
    // Scalar outputs are unchanged by the indexed ones.
    assert_eq!(profile_demo::N_OUTPUTS, 2);
}

#[test]
fn interpreted_and_generated_indexed_outputs_agree() {
    let m = interpreted();
    let mut rng = Rng::new(17);
    for n in [3.0, 8.0, 21.0] {
        let p = params_n(&m, n);
        let g = generated_with(n);
        let ns = g.n_states();
        for _ in 0..5 {
            let mut x = vec![0.0; ns];
            m.initial_state(&p, &mut x);
            for v in x.iter_mut() {
                *v += rng.range(-0.2, 0.2);
            }
            let u = [rng.range(-20.0, 20.0)];
            let t = rng.range(0.0, 3.0);
            for k in 0..profile_demo::N_ARRAY_OUTPUTS {
                let len = n as usize;
                // One slot more than needed: the element past the end is left alone.
                let (mut yi, mut yg) = (vec![7.0; len + 1], vec![7.0; len + 1]);
                m.array_output(k, t, &x, &u, &p, &mut yi);
                g.eval_array_output(k, t, &x, &u, &mut yg);
                let scale = yi.iter().fold(0.0f64, |a, b| a.max(b.abs()));
                for i in 0..len {
                    assert!(
                        close(yi[i], yg[i], 1e-12, 1e-12 * scale),
                        "n = {n}: {}[{}]: {} vs {}",
                        profile_demo::ARRAY_OUTPUTS[k].name,
                        i + 1,
                        yi[i],
                        yg[i]
                    );
                }
                assert_eq!((yi[len], yg[len]), (7.0, 7.0), "wrote past the end");
            }
        }
    }
}

#[test]
fn indexed_outputs_have_their_meaning() {
    // At the initial state (every spacing stretched by delta) every link carries the pretension and
    // element i sits at (i - 1)*(l + delta), taken modulo the chain length.
    let m = interpreted();
    let p = params_n(&m, 8.0);
    let mut x = vec![0.0; m.n_states(&p)];
    m.initial_state(&p, &mut x);
    let mut y = vec![0.0; 8];
    m.array_output(0, 0.0, &x, &[0.0], &p, &mut y);
    for (i, v) in y.iter().enumerate() {
        assert!((v - 50.0).abs() < 1e-9, "T_link[{}] = {v}", i + 1);
    }
    m.array_output(1, 0.0, &x, &[0.0], &p, &mut y);
    let delta = 50.0 / 1000.0;
    for (i, v) in y.iter().enumerate() {
        let want = (i as f64 * (0.1 + delta)).rem_euclid(0.8);
        assert!((v - want).abs() < 1e-12, "X_link[{}] = {v}, expected {want}", i + 1);
    }
}

#[test]
fn indexed_outputs_do_not_allocate() {
    let g = generated_with(1730.0);
    let n = g.n_states();
    let mut x = vec![0.0; n];
    g.initial_state(&mut x);
    let mut y = vec![0.0; 1730];
    let before = allocations();
    for k in 0..profile_demo::N_ARRAY_OUTPUTS {
        g.eval_array_output(k, 0.1, &x, &[1.0], &mut y);
    }
    assert_eq!(allocations(), before, "eval_array_output allocated");
}

#[test]
fn system_adapters_list_and_evaluate_indexed_outputs() {
    use afc::system::{Compiled, Loaded, System};
    let loaded = Loaded::open(&workspace_path(FIXTURE_MODEL)).expect("loads");
    let compiled = Compiled(Box::new(profile_demo::Model::default()));
    for sys in [&loaded as &dyn System, &compiled as &dyn System] {
        assert_eq!(sys.array_output_names(), ["T_link", "X_link", "dT", "v_rel"]);
        assert_eq!(sys.array_output_units(), ["N", "m", "N", "m/s"]);
        assert_eq!(sys.array_output_sizes(), [8, 8, 8, 8]);
    }
    let mut x = vec![0.0; loaded.n_states()];
    loaded.initial_state(&mut x);
    let (mut a, mut b) = (vec![0.0; 8], vec![0.0; 8]);
    loaded.array_output(1, 0.0, &x, &[0.0], &mut a);
    compiled.array_output(1, 0.0, &x, &[0.0], &mut b);
    for i in 0..8 {
        assert!(close(a[i], b[i], 1e-12, 1e-15), "X_link[{}]: {} vs {}", i + 1, a[i], b[i]);
    }
}

#[test]
fn indexed_outputs_of_a_component_reach_the_system_under_its_path() {
    // The composed fixture drives profile_demo as component `ring`: its indexed outputs are listed as
    // `ring.T_link` ... and, evaluated at a state of the composed model, equal the component's own
    // model evaluated at the same state (the composition adds no state), compiled and interpreted.
    use afc::system::{Compiled, Loaded, System};
    use generated::fixtures::profile_system;
    let path = "codegen/tests/fixtures/profile_system.model";
    let loaded = Loaded::open(&workspace_path(path)).expect("loads");
    let composed = Compiled(Box::new(profile_system::Model::default()));
    let alone = Compiled(Box::new(profile_demo::Model::default()));
    for sys in [&loaded as &dyn System, &composed as &dyn System] {
        assert_eq!(sys.array_output_names(), ["ring.T_link", "ring.X_link", "ring.dT", "ring.v_rel"]);
        assert_eq!(sys.array_output_units(), ["N", "m", "N", "m/s"]);
        assert_eq!(sys.array_output_sizes(), [8, 8, 8, 8]);
    }
    let mut rng = Rng::new(17);
    let mut x = vec![0.0; alone.n_states()];
    alone.initial_state(&mut x);
    for xi in x.iter_mut() {
        *xi += 1e-3 * rng.range(-1.0, 1.0);
    }
    for k in 0..4 {
        let (mut a, mut b, mut c) = (vec![0.0; 8], vec![0.0; 8], vec![0.0; 8]);
        loaded.array_output(k, 0.0, &x, &[3.0], &mut a);
        composed.array_output(k, 0.0, &x, &[3.0], &mut b);
        alone.array_output(k, 0.0, &x, &[3.0], &mut c);
        for i in 0..8 {
            assert!(
                close(a[i], c[i], 1e-12, 1e-15) && close(b[i], c[i], 1e-12, 1e-15),
                "output {k}[{}]: {} {} vs {}",
                i + 1,
                a[i],
                b[i],
                c[i]
            );
        }
    }
}

#[test]
fn indexed_output_outside_a_loop() {
    let source = r#"model m "an indexed output outside a loop" {
    param n: 1 = 4 "number of elements"
    state x[n]: m "positions"
    for i in 1..n {
        der(x[i]) = 0
    }
    output X[i]: m = x[i] "position of element i"
}
"#;
    insta::assert_snapshot!(checker_diagnostic(source));
}

#[test]
fn unindexed_output_in_a_loop_and_use_of_an_indexed_output() {
    let source = r#"model m "a plain output in a loop, an indexed output read by a let" {
    param n: 1 = 4 "number of elements"
    state x[n]: m "positions"
    for i in 1..n {
        der(x[i]) = 0
        output X: m = x[i] "position"
        output Y[i]: m = x[i] "position of element i"
        output Z[1]: m = x[i] "not the loop variable"
    }
    let y1: m = Y[1]
}
"#;
    insta::assert_snapshot!(checker_diagnostic(source));
}

fn checker_diagnostic(source: &str) -> String {
    let program = model_dsl::source::try_load_str("test.model", source, std::path::Path::new("."))
        .unwrap_or_else(|f| panic!("{}", f.render()));
    let rendered = match model_dsl::sema::check(&program) {
        Ok(_) => "(checked without a diagnostic)".to_string(),
        Err(d) => model_dsl::diagnostic::render_all(&d, &program.sources),
    };
    format!("{source}\n----- diagnostic -----\n{rendered}")
}

// ----- The simulator: `[[profile]]` -----

/// Five elements 2 m apart moving at 1 m/s around a 10 m loop, starting 0.05 m past the grid, and
/// a value of 100 N per metre of position: at the samples (every 0.1 s) every element sits at
/// 0.05 + 0.1*k, so the bins of 1 m see known positions.
const MOVERS: &str = r#"model movers "Elements moving at constant speed around a loop" {
    param n: 1 = 5 "number of elements"
    param L: m = 10 "loop length"
    param V: m/s = 1 "speed"
    param s0: m = 0.05 "start offset"
    param k_T: N/m = 100 "value per metre of position"
    param g[n]: N = 0 "offset of each element's value"
    state s: m = s0 "distance travelled"
    der(s) = V
    for i in 1..n {
        output X[i]: m = mod((i - 1)*L/n + s, L) "position of element i"
        output T[i]: N = k_T*mod((i - 1)*L/n + s, L) + g[i] "a value that grows with position"
    }
    output s_out: m = s "distance travelled"
}
"#;

/// A fresh folder for one test. The tests of this file run in parallel in one process, so the name
/// carries a counter as well as the tag and the process id: two tests with the same tag once shared
/// a folder, and one removed it while the other ran.
fn temp_dir(test: &str) -> std::path::PathBuf {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("afc-profiles-{test}-{}-{k}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    std::fs::write(dir.join("movers.model"), MOVERS).expect("model file");
    dir
}

fn scenario(dir: &std::path::Path, profile: &str) -> std::path::PathBuf {
    let text = format!(
        "system = \"movers.model\"\nt_end = 3.0\n[integrator]\nstep = 1e-3\n[record]\ninterval = 0.1\n\n[[profile]]\n{profile}\n"
    );
    let path = dir.join("movers.toml");
    std::fs::write(&path, text).expect("scenario");
    path
}

fn run_profile(test: &str, profile: &str) -> (afc::run::Report, String, std::path::PathBuf) {
    let dir = temp_dir(test);
    let path = scenario(&dir, profile);
    let out = dir.join("out");
    let report = afc::run::run_scenario(
        path.to_str().expect("utf-8"),
        Default::default(),
        Some(&out),
        afc::run::ProgressMode::Hidden,
    )
    .unwrap_or_else(|e| panic!("{test}: {e}"));
    let csv = std::fs::read_to_string(out.join("profiles/T.csv")).expect("profiles/T.csv");
    (report, csv, out)
}

/// The rows of a profile CSV, empty cells as NaN.
fn rows(csv: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = csv.lines();
    let header = lines.next().expect("header").split(',').map(str::to_string).collect();
    let rows = lines.map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect()).collect();
    (header, rows)
}

#[test]
fn profile_keeps_the_largest_value_per_position_bin() {
    let (report, csv, out) = run_profile(
        "whole",
        "value = \"T\"\nposition = \"X\"\nlength = 10.0\nbins = 10\nbase = 50.0\nmarks = [5.0, 10.0]\nmark_labels = [\"half way\", \"end\"]\ntitle = \"T along the loop\"",
    );
    let (header, rows) = rows(&csv);
    assert_eq!(
        header,
        ["x_start [m]", "x_end [m]", "T max [N]", "T min [N]", "T max [pu]", "T min [pu]", "hits"]
    );
    assert_eq!(rows.len(), 10);
    // 31 samples (t = 0, 0.1, ..., 3) of 5 elements: every element passes 30 grid points of 0.1 m,
    // so every bin sees positions b + 0.05 ... b + 0.95.
    let mut hits = 0.0;
    for (b, r) in rows.iter().enumerate() {
        let b = b as f64;
        assert!((r[0] - b).abs() < 1e-12 && (r[1] - (b + 1.0)).abs() < 1e-12, "bin {b}: {r:?}");
        assert!((r[2] - 100.0 * (b + 0.95)).abs() < 1e-6, "bin {b}: max {}", r[2]);
        assert!((r[3] - 100.0 * (b + 0.05)).abs() < 1e-6, "bin {b}: min {}", r[3]);
        assert!(
            (r[4] - 2.0 * (b + 0.95)).abs() < 1e-8 && (r[5] - 2.0 * (b + 0.05)).abs() < 1e-8,
            "bin {b}: pu {r:?}"
        );
        hits += r[6];
    }
    assert_eq!(hits, 31.0 * 5.0);
    let p = &report.summary["profiles"]["T"];
    assert_eq!(p["samples"], 31);
    assert_eq!(p["skipped"], 0);
    assert_eq!(p["empty_bins"], 0);
    assert!((p["max"]["value"].as_f64().unwrap() - 995.0).abs() < 1e-6, "{p}");
    assert!((p["max"]["pu"].as_f64().unwrap() - 19.9).abs() < 1e-8, "{p}");
    assert!((p["max"]["position"].as_f64().unwrap() - 9.95).abs() < 1e-8, "{p}");
    let svg = std::fs::read_to_string(out.join("plots/profile_T.svg")).expect("profile plot");
    assert!(
        svg.contains("T along the loop")
            && svg.contains("half way")
            && svg.contains("end")
            && svg.contains("X [m]")
    );
    assert!(svg.contains("largest T [pu]"));
    std::fs::remove_dir_all(out.parent().expect("dir")).ok();
}

#[test]
fn profile_from_skips_the_start() {
    // From t = 2.05 on, element i covers positions 2(i-1) + 2.15 ... 2(i-1) + 3.05: in each pair of
    // bins the even one sees b + 0.15 ... b + 0.95, the odd one only b + 0.05.
    let (report, csv, out) =
        run_profile("from", "value = \"T\"\nposition = \"X\"\nlength = 10.0\nbins = 10\nfrom = 2.05");
    let (header, rows) = rows(&csv);
    assert_eq!(header, ["x_start [m]", "x_end [m]", "T max [N]", "T min [N]", "hits"]);
    for (b, r) in rows.iter().enumerate() {
        let bf = b as f64;
        let (max, min, hits) =
            if b % 2 == 0 { (bf + 0.95, bf + 0.15, 9.0) } else { (bf + 0.05, bf + 0.05, 1.0) };
        assert!((r[2] - 100.0 * max).abs() < 1e-6 && (r[3] - 100.0 * min).abs() < 1e-6, "bin {b}: {r:?}");
        assert_eq!(r[4], hits, "bin {b}");
    }
    assert_eq!(report.summary["profiles"]["T"]["samples"], 10);
    std::fs::remove_dir_all(out.parent().expect("dir")).ok();
}

#[test]
fn a_shorter_t_end_leaves_out_a_profile_that_would_start_after_it() {
    // A trial run with --t-end before the profile's `from` runs and writes no profile; without the
    // override the same `from` beyond t_end is an error naming the key.
    let dir = temp_dir("t_end_override");
    let path = scenario(&dir, "value = \"T\"\nposition = \"X\"\nlength = 10.0\nbins = 10\nfrom = 2.05");
    let overrides = afc::scenario::Overrides { t_end: Some(1.0), ..Default::default() };
    let out = dir.join("out");
    let report = afc::run::run_scenario(
        path.to_str().expect("utf-8"),
        overrides,
        Some(&out),
        afc::run::ProgressMode::Hidden,
    )
    .expect("runs");
    assert!(report.summary.get("profiles").is_none(), "{}", report.summary);
    assert!(!out.join("profiles").exists());
    let path = scenario(&dir, "value = \"T\"\nposition = \"X\"\nlength = 10.0\nbins = 10\nfrom = 5.0");
    let err = afc::run::run_scenario(
        path.to_str().expect("utf-8"),
        Default::default(),
        Some(&dir.join("bad")),
        afc::run::ProgressMode::Hidden,
    )
    .expect_err("from after t_end is refused")
    .to_string();
    assert!(err.contains("from = 5: the run ends at t_end = 3, so nothing would be recorded"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn profile_positions_outside_the_length_are_skipped_and_counted() {
    // With length 5 the elements on the second half of the loop are outside [0, length).
    let (report, csv, out) = run_profile("short", "value = \"T\"\nposition = \"X\"\nlength = 5.0\nbins = 5");
    let (_, rows) = rows(&csv);
    assert_eq!(rows.len(), 5);
    let hits: f64 = rows.iter().map(|r| r[4]).sum();
    let skipped = report.summary["profiles"]["T"]["skipped"].as_f64().unwrap();
    assert_eq!(hits + skipped, 155.0);
    assert!(skipped > 0.0);
    std::fs::remove_dir_all(out.parent().expect("dir")).ok();
}

fn profile_error(test: &str, profile: &str) -> String {
    let dir = temp_dir(test);
    let path = scenario(&dir, profile);
    let e = common::scenario_error(test, &path, &dir.join("out"));
    std::fs::remove_dir_all(&dir).ok();
    e
}

#[test]
fn profile_errors_name_the_key() {
    let e = profile_error("unknown", "value = \"T_link\"\nposition = \"X\"\nlength = 10.0\nbins = 10");
    assert!(e.contains("[[profile]] #1") && e.contains("value = \"T_link\""), "{e}");
    assert!(e.contains("its indexed outputs are: X, T"), "{e}");
    let e = profile_error("scalar", "value = \"T\"\nposition = \"s_out\"\nlength = 10.0\nbins = 10");
    assert!(e.contains("position = \"s_out\"") && e.contains("is a scalar output"), "{e}");
    let e = profile_error("bins", "value = \"T\"\nposition = \"X\"\nlength = 10.0\nbins = 0");
    assert!(e.contains("bins = 0"), "{e}");
    let e = profile_error("length", "value = \"T\"\nposition = \"X\"\nlength = -1.0\nbins = 10");
    assert!(e.contains("length = -1"), "{e}");
    let e = profile_error("base", "value = \"T\"\nposition = \"X\"\nlength = 10.0\nbins = 10\nbase = 0.0");
    assert!(e.contains("base = 0"), "{e}");
    let e =
        profile_error("from_late", "value = \"T\"\nposition = \"X\"\nlength = 10.0\nbins = 10\nfrom = 5.0");
    assert!(e.contains("from = 5") && e.contains("t_end"), "{e}");
    let e =
        profile_error("mark", "value = \"T\"\nposition = \"X\"\nlength = 10.0\nbins = 10\nmarks = [11.0]");
    assert!(e.contains("marks = [.. 11 ..]"), "{e}");
    let e = profile_error("labels", "value = \"T\"\nposition = \"X\"\nlength = 10.0\nbins = 10\nmarks = [1.0]\nmark_labels = [\"a\", \"b\"]");
    assert!(e.contains("mark_labels"), "{e}");
    let e = profile_error("key", "value = \"T\"\nposition = \"X\"\nlength = 10.0\nbin = 10");
    assert!(e.contains("bin") && e.contains("bins"), "{e}");
}

#[test]
fn profile_metrics_take_the_bins_in_their_window() {
    // The bins' largest values are 100 N/m times b + 0.95 m (see above): by hand, the largest of
    // all is 995 N (19.9 pu of the 50 N base) in the last bin, reached by element 5 (starting at
    // 8.05 m) at t = 1.9 s; over positions [2, 5] the bins of middle 2.5, 3.5 and 4.5 m count, with
    // the largest 495 N and the mean of their largest values 395 N.
    let metrics = "\n[[metric]]\nname = \"peak\"\nprofile = \"T\"\nstat = \"max\"\nper_unit = true\n\
        \n[[metric]]\nname = \"when\"\nprofile = \"T\"\nstat = \"time_of_max\"\n\
        \n[[metric]]\nname = \"mid_max\"\nprofile = \"T\"\nstat = \"max\"\nwindow = [2.0, 5.0]\n\
        \n[[metric]]\nname = \"mid_mean\"\nprofile = \"T\"\nstat = \"mean\"\nwindow = [2.0, 5.0]\n";
    let (report, _, out) = run_profile(
        "metrics",
        &format!("value = \"T\"\nposition = \"X\"\nlength = 10.0\nbins = 10\nbase = 50.0\n{metrics}"),
    );
    let m = &report.summary["metrics"];
    let v = |name: &str| m[name]["value"].as_f64().unwrap_or_else(|| panic!("no {name}: {m}"));
    assert!(close(v("peak"), 19.9, 1e-12, 0.0), "{}", v("peak"));
    assert_eq!(m["peak"]["unit"], "pu");
    assert!(close(m["peak"]["position"].as_f64().unwrap(), 9.5, 1e-12, 0.0));
    assert!(close(v("when"), 1.9, 1e-9, 0.0), "{}", v("when"));
    assert!(close(v("mid_max"), 495.0, 1e-12, 0.0), "{}", v("mid_max"));
    assert!(close(v("mid_mean"), 395.0, 1e-12, 0.0), "{}", v("mid_mean"));
    assert_eq!(m["mid_mean"]["samples"], 3);
    assert_eq!(m["mid_mean"]["description"], "mean of T at 2-5 m");
    std::fs::remove_dir_all(out.parent().expect("dir")).ok();
}
