//! The integrators guard themselves and the summary tells the truth: RK4 refuses a step beyond its
//! stability bound and warns near it, every fixed-step run has a step budget, a state that stops
//! being finite under the adaptive and stiff methods is named with its time, warnings go into
//! `summary.json` and once onto stderr, and the extremes of a signal are taken at every step, not
//! only at the recorded samples. Each case runs the `afc` binary on a small model in well under a
//! second.

mod common;

use common::{afc, SPRING};

use std::path::Path;
use std::process::Output;

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn summary(dir: &Path, out: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(out).join("summary.json")).unwrap()).unwrap()
}

/// Writes the model `text` (into the file its name asks for) and the scenario `file.toml` running it.
fn scenario(dir: &Path, file: &str, text: &str, t_end: f64, integrator: &str, record: &str) {
    let name = text.split_whitespace().skip_while(|w| *w != "model").nth(1).unwrap();
    std::fs::write(dir.join(format!("{name}.model")), text).unwrap();
    std::fs::write(
        dir.join(format!("{file}.toml")),
        format!(
            "system = \"{name}.model\"\nt_end = {t_end}\n[integrator]\n{integrator}\n[record]\n{record}\n"
        ),
    )
    .unwrap();
}

#[test]
fn rk4_refuses_a_step_beyond_its_stability_bound_and_warns_near_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // h omega = 2.5: 0.90 of the bound 2.785/omega, above the refusal threshold 0.8.
    scenario(d, "s", SPRING, 1.0, "method = \"rk4\"\nstep = 0.25", "interval = 0.25");
    let out = afc(d, &["run", "s.toml", "--out", "o"]);
    let e = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(e.contains("the RK4 step 0.25 s is 0.90 x its stability bound 2.7853e-1 s"), "{e}");
    assert!(e.contains("rho = 1.0000e1 1/s the spectral radius of the Jacobian at t = 0 s"), "{e}");
    assert!(e.contains("use a step of 0.1 s or less"), "{e}");
    assert!(!d.join("o").exists());
    // h omega = 1.5: 0.54 of the bound, runs with one warning, in summary.json and once on stderr.
    scenario(d, "s", SPRING, 1.0, "method = \"rk4\"\nstep = 0.15", "interval = 0.15");
    let out = afc(d, &["run", "s.toml", "--out", "o"]);
    let e = stderr(&out);
    assert!(out.status.success(), "{e}");
    assert_eq!(e.matches("warning: the RK4 step 0.15 s is 0.54 of its stability bound").count(), 1, "{e}");
    let s = summary(d, "o");
    let w = s["warnings"].as_array().unwrap();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].as_str().unwrap().starts_with("the RK4 step 0.15 s is 0.54 of its stability bound"),
        "{w:?}"
    );
    assert!((s["stability_bound"].as_f64().unwrap() - 0.278_529_356_3).abs() < 1e-9, "{s}");
    // The thesis' kind of step: no warning, and the key is there, empty.
    scenario(d, "s", SPRING, 1.0, "method = \"rk4\"\nstep = 1e-3", "interval = 0.01");
    let out = afc(d, &["run", "s.toml", "--out", "o"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(!stderr(&out).contains("warning"), "{}", stderr(&out));
    assert_eq!(summary(d, "o")["warnings"], serde_json::json!([]));
}

#[test]
fn a_fixed_step_run_over_its_step_budget_is_refused_before_it_starts() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 1e9 steps: within what a scenario file accepts (t_end / step up to 1e10), hours of work.
    for method in ["rk4", "verlet"] {
        scenario(d, "s", SPRING, 1.0, &format!("method = \"{method}\"\nstep = 1e-9"), "interval = 0.1");
        let start = std::time::Instant::now();
        let out = afc(d, &["run", "s.toml", "--out", "o"]);
        let e = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{e}");
        assert!(start.elapsed().as_secs_f64() < 5.0);
        let what = if method == "rk4" { "the RK4 step" } else { "the Verlet step" };
        assert!(e.contains(&format!("{what} 0.000000001 s would take 1.0000e9 steps")), "{e}");
        assert!(
            e.contains("more than max_steps = 10000000") && e.contains("raise [integrator] max_steps"),
            "{e}"
        );
    }
    // The budget is the scenario's max_steps: 1000 steps of 1 ms fit in 1000, not in 999.
    scenario(d, "s", SPRING, 1.0, "method = \"rk4\"\nstep = 1e-3\nmax_steps = 1000", "interval = 0.1");
    assert!(afc(d, &["run", "s.toml", "--out", "o"]).status.success());
    scenario(d, "s", SPRING, 1.0, "method = \"rk4\"\nstep = 1e-3\nmax_steps = 999", "interval = 0.1");
    let e = stderr(&afc(d, &["run", "s.toml", "--out", "o2"]));
    assert!(e.contains("would take 1.0000e3 steps from 0 s to 1 s, more than max_steps = 999"), "{e}");
}

/// `y` stops being finite at t = 1 s, when `x = t/T` passes 1 and `1 - x` turns negative under the
/// root.
const ROOT: &str = r#"
model root "a root of a negative number after 1 s" {
    param T: s = 1 "time scale"
    state x: 1 = 0 "time over T"
    state y: 1 = 0 "integral of the root"
    der(x) = 1/T
    der(y) = sqrt(1 - x)/T
    output y_out: 1 = y "the integral"
}
"#;

#[test]
fn a_state_that_is_not_finite_is_named_with_its_time_by_the_adaptive_and_stiff_methods() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    scenario(d, "r", ROOT, 2.0, "method = \"adaptive\"", "interval = 0.1");
    let out = afc(d, &["run", "r.toml", "--out", "o"]);
    let e = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(
        e.contains("the state `y` or its derivative became NaN on every step tried from t = 0.99"),
        "{e}"
    );
    assert!(e.contains("with the adaptive step cut down to 1e-14 s"), "{e}");
    assert!(!e.contains("too stiff"), "{e}");
    scenario(d, "r", ROOT, 2.0, "method = \"rodas\"", "interval = 0.1");
    let e = stderr(&afc(d, &["run", "r.toml", "--out", "o"]));
    assert!(
        e.contains("the state `y` or its derivative became NaN on every step tried from t = 0.99"),
        "{e}"
    );
    assert!(e.contains("with the stiff method's step cut down to 1e-14 s"), "{e}");
    // A parameter that makes the derivative NaN at the start: named at once by the stiff method,
    // whose first step evaluates the derivative and the Jacobian.
    let nan = ROOT
        .replace("der(y) = sqrt(1 - x)/T", "der(y) = sqrt(a)/T")
        .replace("state x: 1 = 0", "param a: 1 = 1 \"a number\"\n    state x: 1 = 0");
    scenario(d, "n", &nan, 2.0, "method = \"rodas\"", "interval = 0.1");
    let e = stderr(&afc(d, &["run", "n.toml", "--set", "a=-1", "--out", "o"]));
    assert!(
        e.contains("the derivative of the state `y` is NaN at t = 0 s, where every state is finite"),
        "{e}"
    );
    scenario(d, "n", &nan, 2.0, "method = \"adaptive\"", "interval = 0.1");
    let e = stderr(&afc(d, &["run", "n.toml", "--set", "a=-1", "--out", "o"]));
    assert!(e.contains("the state `y` or its derivative became NaN on every step tried from t = 0 s"), "{e}");
}

/// A 50 Hz signal of amplitude 1000: `y = -A cos(2 pi 50 t)`, from the angle `th`, which RK4
/// integrates exactly (its derivative is constant).
const SINE: &str = r#"
model sine "a 50 Hz sine" {
    param A: N*m = 1000 "amplitude"
    param f: Hz = 50 "frequency"
    state th: rad = 0 "angle"
    der(th) = 2*pi*f
    output y: N*m = -A*cos(th) "the sine"
}
"#;

#[test]
fn the_extremes_are_true_between_recorded_samples_and_aliasing_is_warned() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Recorded once a period, the signal is -A at every sample; analytically it peaks at
    // A = 1000 N m at t = 1/(2 f) = 10 ms (the first maximum). RK4's grid of 0.1 ms steps has that
    // time on it.
    scenario(d, "w", SINE, 0.1, "method = \"rk4\"\nstep = 1e-4", "interval = 0.02");
    let out = afc(d, &["run", "w.toml", "--out", "o"]);
    let e = stderr(&out);
    assert!(out.status.success(), "{e}");
    let s = summary(d, "o");
    let y = &s["signals"]["y"];
    assert!((y["max"].as_f64().unwrap() - 1000.0).abs() < 1e-6, "{y}");
    assert!((y["t_max"].as_f64().unwrap() - 0.01).abs() < 1e-9, "{y}");
    assert!((y["min"].as_f64().unwrap() + 1000.0).abs() < 1e-6, "{y}");
    assert!((y["recorded_max"].as_f64().unwrap() + 1000.0).abs() < 1e-6, "{y}");
    // signals.csv keeps the samples: 6 rows, every one at -A.
    let csv = std::fs::read_to_string(d.join("o/signals.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7, "{csv}");
    // The miss is the whole range (2000 N m): a warning with both values and an interval of
    // 0.02 * sqrt(0.01 * 2000 / 2000) = 2e-3 s.
    let w = s["warnings"].as_array().unwrap();
    assert_eq!(w.len(), 1, "{w:?}");
    let w = w[0].as_str().unwrap();
    assert!(w.starts_with("the recording interval 0.02 s aliases `y`: its largest value is 1000"), "{w}");
    assert!(w.contains("N*m at t = 0.01") && w.contains("(100 % of its range lower)"), "{w}");
    assert!(
        w.contains("recorded samples' largest is -1000")
            || w.contains("recorded samples' largest is -999.99"),
        "{w}"
    );
    assert!(w.contains("a [record] interval of 0.002 s or less"), "{w}");
    assert_eq!(e.matches("aliases `y`").count(), 1, "{e}");
    // Recorded every 0.1 ms, the samples are the extremes themselves: no warning.
    scenario(d, "w", SINE, 0.1, "method = \"rk4\"\nstep = 1e-4", "interval = 1e-4");
    let out = afc(d, &["run", "w.toml", "--out", "o"]);
    assert!(!stderr(&out).contains("aliases"), "{}", stderr(&out));
    assert_eq!(summary(d, "o")["warnings"], serde_json::json!([]));
}
