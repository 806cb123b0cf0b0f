//! Per-state nominal magnitudes (`[integrator.nominal]`): the error test weighs state `i` by
//! `atol * nominal[i] + rtol * |x[i]|`. Checked against the scale invariance of a linear problem
//! (a state that is a million times smaller, with a nominal a million times smaller, takes the
//! same steps and has the same relative error) and against the analytic decays `exp(-3t)` and
//! `exp(-t)`; then the scenario table's keys and its errors.

use std::path::Path;

mod common;

use common::afc;

use afc::solve::Inputs;
use afc::solve::{integrate, Adaptive, Method, Settings};
use afc::system::{self, System};

/// Two independent decays, `a` three times as fast as `b` and a million times smaller.
const TWO_DECAYS: &str = r#"
model two_decays "two decays of very different sizes" {
    param a0: m = 1e-6 "the small state's start"
    param r: 1/s = 1 "rate"
    state a: m = a0 "small"
    state b: m = 1 "large"
    der(a) = -3*r*a
    der(b) = -r*b
}
"#;

fn load(dir: &Path) -> Box<dyn System> {
    let path = dir.join("two_decays.model");
    std::fs::write(&path, TWO_DECAYS).unwrap();
    system::open(path.to_str().unwrap(), dir).unwrap()
}

/// The end state and the accepted and rejected steps of a run to t = 2 with purely absolute
/// tolerances (`rtol = 0`).
fn run(sys: &mut dyn System, method: &str, atol: f64, nominal: Vec<f64>) -> (Vec<f64>, u64, u64) {
    let a = Adaptive { rtol: 0.0, atol, nominal, ..Adaptive::default() };
    let m = if method == "rodas" { Method::Rodas(a) } else { Method::Adaptive(a) };
    let mut x0 = vec![0.0; sys.n_states()];
    sys.initial_state(&mut x0);
    let out = integrate(
        sys,
        &Inputs::constants(&[]),
        &x0,
        &Settings::new(m, 2.0, 0.5),
        &mut |_, _, _, _| {},
        &mut |_| {},
    )
    .unwrap();
    (out.x, out.stats.steps, out.stats.rejected)
}

#[test]
fn a_small_state_with_a_small_nominal_is_controlled_like_a_large_one() {
    let dir = tempfile::tempdir().unwrap();
    let mut sys = load(dir.path());
    // a = a0 exp(-3 t), b = exp(-t) at t = 2.
    let (exact_a, exact_b) = ((-6.0f64).exp(), (-2.0f64).exp());
    for method in ["adaptive", "rodas"] {
        sys.set_param("a0", None, 1e-6).unwrap();
        // Without nominals the small state is below the absolute tolerance from the start: its
        // error is not controlled (the large, slower state sets the steps), and its relative error
        // is far above the large state's.
        let (x, ..) = run(&mut *sys, method, 1e-6, Vec::new());
        let rel_a = (x[0] / 1e-6 - exact_a).abs() / exact_a;
        let rel_b = (x[1] - exact_b).abs() / exact_b;
        assert!(rel_b < 1e-4 && rel_a > 10.0 * rel_b, "{method}: {rel_a:e} {rel_b:e}");
        // With its nominal in proportion, the small state is controlled as well as the large one.
        let (x, ..) = run(&mut *sys, method, 1e-6, vec![1e-6, 1.0]);
        let rel_a = (x[0] / 1e-6 - exact_a).abs() / exact_a;
        assert!(rel_a < 1e-4, "{method}: {rel_a:e}");

        // Scale invariance: the run with a0 = 1e-6 and its nominal 1e-6 takes the steps of the run
        // with a0 = 1 and the nominal 1, and its `a` is that run's times 1e-6.
        let (small, steps_small, rejected_small) = run(&mut *sys, method, 1e-6, vec![1e-6, 1.0]);
        sys.set_param("a0", None, 1.0).unwrap();
        let (unit, steps_unit, rejected_unit) = run(&mut *sys, method, 1e-6, vec![1.0, 1.0]);
        assert_eq!((steps_small, rejected_small), (steps_unit, rejected_unit), "{method}: the same steps");
        // (To round-off: the weights a / 1e-6 and a differ in their last bits.)
        assert!((small[0] / 1e-6 - unit[0]).abs() < 1e-14, "{method}: {small:?} {unit:?}");
        assert!((small[1] - unit[1]).abs() < 1e-14, "{method}: {small:?} {unit:?}");
    }
}

#[test]
fn a_nominal_table_of_the_wrong_length_or_sign_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut sys = load(dir.path());
    let mut x0 = vec![0.0; 2];
    sys.initial_state(&mut x0);
    let settings = |nominal: Vec<f64>| {
        let a = Adaptive { nominal, ..Adaptive::default() };
        Settings::new(Method::Adaptive(a), 1.0, 0.5)
    };
    let mut err = |s: &Settings| {
        integrate(&mut *sys, &Inputs::constants(&[]), &x0, s, &mut |_, _, _, _| {}, &mut |_| {})
            .unwrap_err()
            .to_string()
    };
    let e = err(&settings(vec![1.0]));
    assert!(e.contains("nominal magnitudes for 1 states, but the system has 2"), "{e}");
    let e = err(&settings(vec![1.0, -2.0]));
    assert!(e.contains("the nominal magnitude of state 1 is -2"), "{e}");
    let both =
        Settings::new(Method::Adaptive(Adaptive { rtol: 0.0, atol: 0.0, ..Adaptive::default() }), 1.0, 0.5);
    let e = err(&both);
    assert!(e.contains("rtol and atol are both zero"), "{e}");
}

/// A scenario of the two decays with `integrator` as its `[integrator]` table's body.
fn scenario(d: &Path, integrator: &str) {
    std::fs::write(d.join("two_decays.model"), TWO_DECAYS).unwrap();
    std::fs::write(
        d.join("s.toml"),
        format!("system = \"two_decays.model\"\nt_end = 2.0\n[record]\ninterval = 0.5\n[integrator]\n{integrator}\n"),
    )
    .unwrap();
}

fn summary(d: &Path, out: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(d.join(out).join("summary.json")).unwrap()).unwrap()
}

#[test]
fn the_scenario_table_names_states_and_arrays() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The same run through the file: the scaled run's steps are those of the direct call above.
    scenario(d, "method = \"adaptive\"\nrtol = 0.0\natol = 1e-6\n[integrator.nominal]\na = 1e-6\n");
    let out = afc(d, &["run", "s.toml", "--out", "r"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = summary(d, "r");
    assert_eq!(s["integrator"]["nominal"], serde_json::json!({ "a": 1e-6 }), "{s}");
    let mut sys = load(d);
    let (_, steps, _) = run(&mut *sys, "adaptive", 1e-6, vec![1e-6, 1.0]);
    assert_eq!(s["steps"].as_u64(), Some(steps), "{s}");

    // An array's name gives all its elements.
    std::fs::write(
        d.join("arr.model"),
        "model arr \"decays\" {\n    param n: 1 = 3 \"count\"\n    param r: 1/s = 1 \"rate\"\n    state q[n]: m \"small\"\n    for i in 1..n {\n        init q[i] = 1e-6\n        der(q[i]) = -r*q[i]\n    }\n}\n",
    )
    .unwrap();
    std::fs::write(
        d.join("a.toml"),
        "system = \"arr.model\"\nt_end = 1.0\n[integrator]\nmethod = \"rodas\"\nrtol = 0.0\natol = 1e-6\n[integrator.nominal]\nq = 1e-6\n\"q[2]\" = 1.0\n",
    )
    .unwrap();
    let out = afc(d, &["run", "a.toml", "--out", "ra"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_nominal_the_scenario_cannot_use_is_an_error_that_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (integrator, want) in [
        (
            "method = \"adaptive\"\n[integrator.nominal]\nc = 1.0\n",
            "[integrator.nominal] \"c\" = 1: no state or state array of that name; the states are: a, b",
        ),
        ("method = \"adaptive\"\n[integrator.nominal]\na = 0.0\n", "\"a\" = 0: a nominal magnitude must be a positive number"),
        (
            "method = \"verlet\"\n[integrator.nominal]\na = 1.0\n",
            "[integrator.nominal] \"a\": method = \"verlet\" takes a fixed step, so nominal magnitudes have no effect",
        ),
        ("method = \"adaptive\"\nrtol = -1.0\n", "[integrator] rtol = -1: must be zero or a positive number"),
        ("method = \"adaptive\"\nrtol = 0.0\natol = 0.0\n", "rtol and atol are both zero"),
    ] {
        scenario(d, integrator);
        let out = afc(d, &["run", "s.toml", "--out", "o"]);
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{integrator}: {e}");
        assert!(e.contains(want), "{integrator}: {e}");
        assert!(!d.join("o").exists());
    }
    // `--method rk4` on a scenario with nominals drops them with the tolerances.
    scenario(d, "method = \"adaptive\"\nrtol = 1e-6\n[integrator.nominal]\na = 1e-6\n");
    let out = afc(d, &["run", "s.toml", "--method", "rk4", "--out", "k"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(summary(d, "k")["integrator"].get("nominal").is_none());
}
