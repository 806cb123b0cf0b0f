//! The JIT backend (`codegen::jit`) against the two other evaluators of the same IR: the
//! interpreter and the code generated at build time. For every file in `models/` and every
//! compiler fixture (`codegen/tests/fixtures/`, compiled in as `generated::fixtures`), at random
//! points with random discrete values: the initial state, the right-hand side, the Jacobian's
//! values, the outputs and indexed outputs, the event functions, the event assignments and
//! `init_events` agree to 1e-12 relative. The three are independent implementations of the IR's
//! semantics (machine code from Cranelift, a tape walk, and Rust through LLVM), so an error in
//! the lowering shows as a disagreement.

mod common;

use std::path::{Path, PathBuf};

use codegen::interp::{Interpreted, ParamValues};
use codegen::jit::Jitted;
use common::events::{random_discretes, same};
use common::*;
use generated::Model;

/// Evaluates one quantity into three buffers: the JIT's, the interpreter's and the generated code's.
type ThreeWay<'a> = dyn Fn(&mut [f64], &mut [f64], &mut [f64]) + 'a;

fn fixture_files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(workspace_path("codegen/tests/fixtures"))
        .expect("codegen/tests/fixtures/ exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "model"))
        .collect();
    v.sort();
    v
}

/// Each value within 1e-12 relative, or within 1e-12 of the largest value of the vector (the
/// tolerance of the interpreter-against-generated check in tests/models.rs: the chain's forces
/// are differences of nearly equal positions, and the generated code groups them differently).
fn close_all(name: &str, what: &str, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "{name}: {what}: lengths");
    let scale = a.iter().filter(|v| v.is_finite()).fold(0.0f64, |m, v| m.max(v.abs()));
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            same(*x, *y, 1e-12) || close(*x, *y, 1e-12, 1e-12 * scale),
            "{name}: {what} {k}: {x:e} vs {y:e}"
        );
    }
}

/// A random point around the initial state, with random inputs.
fn random_point(m: &Interpreted, p: &ParamValues, rng: &mut Rng) -> (Vec<f64>, Vec<f64>) {
    let (offsets, n) = m.layout(p);
    let mut x = vec![0.0; n];
    m.initial_state(p, &mut x);
    for (s, info) in m.model.states.iter().enumerate() {
        match info.size {
            None => x[offsets[s]] += rng.range(-0.8, 0.8) * (1.0 + 0.1 * x[offsets[s]].abs()),
            Some(size) => {
                for k in 0..m.model.size_of(&p.scalars, size) {
                    x[offsets[s] + k] += rng.range(-2e-7, 2e-7);
                }
            }
        }
    }
    let u = m
        .model
        .inputs
        .iter()
        .map(|i| i.default + rng.range(-1.0, 1.0) * (0.1 * i.default.abs() + 1.0))
        .collect();
    (x, u)
}

/// The three evaluators of one model at `trials` random points.
fn check(path: &Path, g: &mut dyn Model, rng: &mut Rng, trials: usize) {
    let m = interpret(path);
    let name = m.model.name.clone();
    let sets = common::reduced_size(&name);
    for (k, v) in &sets {
        g.set(k, None, *v).expect("parameter exists");
    }
    g.validate().expect("valid parameters");
    let p0 = params_with(&m, &sets);
    let j = Jitted::new(&m).unwrap_or_else(|e| panic!("{name}: the JIT fails: {e}"));
    let n = m.n_states(&p0);
    assert_eq!(n, g.n_states(), "{name}: state count");
    let (mut xi, mut xj, mut xg) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    m.initial_state(&p0, &mut xi);
    j.initial_state(&p0, &mut xj);
    g.initial_state(&mut xg);
    close_all(&name, "initial state (jit, interp)", &xj, &xi);
    close_all(&name, "initial state (jit, generated)", &xj, &xg);
    let nnz = m.jacobian_pattern(&p0).1.len();
    let (ne, no, nd) = (m.n_events(), m.model.outputs.len(), m.model.discretes.len());
    for trial in 0..trials {
        let (x, u) = random_point(&m, &p0, rng);
        let t = rng.range(0.0, 2.0);
        let mut p = p0.clone();
        // Half of the points at the initial discretes, half at random ones (set in all three).
        if trial % 2 == 1 {
            for (d, v) in m.model.discretes.iter().zip(random_discretes(&m, t, rng)) {
                m.set_param(&mut p, &d.name, None, v).expect("a discrete");
                g.set(&d.name, None, v).expect("a discrete");
            }
        } else {
            g.reset_discretes();
        }
        let eval3 = |f: &ThreeWay, len: usize, what: &str| {
            let (mut a, mut b, mut c) = (vec![0.0; len], vec![0.0; len], vec![0.0; len]);
            f(&mut a, &mut b, &mut c);
            close_all(&name, &format!("{what} (jit, interp)"), &a, &b);
            close_all(&name, &format!("{what} (jit, generated)"), &a, &c);
        };
        eval3(
            &|a, b, c| {
                j.rhs(t, &x, &u, &p, a);
                m.rhs(t, &x, &u, &p, b);
                g.rhs(t, &x, &u, c);
            },
            n,
            "rhs",
        );
        eval3(
            &|a, b, c| {
                j.jacobian(t, &x, &u, &p, a);
                m.jacobian(t, &x, &u, &p, b);
                g.jacobian(t, &x, &u, c);
            },
            nnz,
            "Jacobian value",
        );
        eval3(
            &|a, b, c| {
                j.outputs(t, &x, &u, &p, a);
                m.outputs(t, &x, &u, &p, b);
                g.eval_outputs(t, &x, &u, c);
            },
            no,
            "output",
        );
        for k in 0..m.model.array_outputs.len() {
            eval3(
                &|a, b, c| {
                    j.array_output(k, t, &x, &u, &p, a);
                    m.array_output(k, t, &x, &u, &p, b);
                    g.eval_array_output(k, t, &x, &u, c);
                },
                m.array_output_len(k, &p),
                &format!("indexed output {k}"),
            );
        }
        eval3(
            &|a, b, c| {
                j.event_values(t, &x, &u, &p, a);
                m.event_values(t, &x, &u, &p, b);
                g.event_values(t, &x, &u, c);
            },
            ne,
            "event function",
        );
        let mut gd = vec![0.0; nd];
        for k in 0..ne {
            let (mut pj, mut pi) = (p.clone(), p.clone());
            j.apply_event(k, t, &x, &u, &mut pj);
            m.apply_event(k, t, &x, &u, &mut pi);
            close_all(
                &name,
                &format!("discretes after event {k} (jit, interp)"),
                &pj.discretes,
                &pi.discretes,
            );
        }
        let (mut pj, mut pi) = (p.clone(), p.clone());
        j.init_events(t, &x, &u, &mut pj);
        m.init_events(t, &x, &u, &mut pi);
        g.init_events(t, &x, &u);
        g.discrete_values(&mut gd);
        close_all(&name, "init_events (jit, interp)", &pj.discretes, &pi.discretes);
        close_all(&name, "init_events (jit, generated)", &pj.discretes, &gd);
    }
}

#[test]
fn jit_agrees_with_interpreter_and_generated_code_on_every_model_file() {
    let mut rng = Rng::new(17);
    for f in model_files() {
        let name = interpret(&f).model.name.clone();
        let mut g = generated::by_name(&name).unwrap_or_else(|| panic!("`{name}` is compiled in"));
        check(&f, &mut *g, &mut rng, 6);
    }
}

#[test]
fn jit_agrees_with_interpreter_and_generated_code_on_every_fixture() {
    let mut rng = Rng::new(19);
    let files = fixture_files();
    assert!(files.len() >= 5, "the fixtures are found");
    for f in files {
        let name = interpret(&f).model.name.clone();
        let mut g =
            generated::fixtures::by_name(&name).unwrap_or_else(|| panic!("`{name}` is a compiled fixture"));
        check(&f, &mut *g, &mut rng, 8);
    }
}

/// The Jacobian's placement follows the parameters: after a change of the array size, the JIT's
/// values still agree with the interpreter's at the new pattern.
#[test]
fn jit_follows_a_change_of_size() {
    let m = interpret(&models_dir().join("chain_sprocket.model"));
    let j = Jitted::new(&m).expect("compiles");
    let mut rng = Rng::new(23);
    for n in [40.0, 7.0, 61.0] {
        let p = params_with(&m, &[("n", n)]);
        let (x, u) = random_point(&m, &p, &mut rng);
        let len = m.n_states(&p);
        let (mut a, mut b) = (vec![0.0; len], vec![0.0; len]);
        j.rhs(0.3, &x, &u, &p, &mut a);
        m.rhs(0.3, &x, &u, &p, &mut b);
        close_all("chain_sprocket", &format!("rhs at n = {n}"), &a, &b);
        let nnz = m.jacobian_pattern(&p).1.len();
        let (mut a, mut b) = (vec![0.0; nnz], vec![0.0; nnz]);
        j.jacobian(0.3, &x, &u, &p, &mut a);
        m.jacobian(0.3, &x, &u, &p, &mut b);
        close_all("chain_sprocket", &format!("Jacobian at n = {n}"), &a, &b);
    }
}

fn signals(dir: &Path) -> (String, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(dir.join("signals.csv")).expect("signals.csv is written");
    let mut lines = text.lines();
    let header = lines.next().expect("a header").to_string();
    let rows = lines.map(|l| l.split(',').map(|v| v.trim().parse().expect("a number")).collect()).collect();
    (header, rows)
}

/// A built-in scenario with discrete logic (the CST bench's trip on a large step load, thesis
/// §7.2) run from its model file through the JIT, through the interpreter, and compiled in: the
/// three result tables agree (to 1e-6 of each column's range, since the adaptive steps may differ
/// in the last bits), and the JIT's run reports the same events as the compiled model's.
#[test]
fn a_scenario_runs_the_same_through_the_jit_the_interpreter_and_the_compiled_model() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let text =
        std::fs::read_to_string(workspace_path("scenarios/cst_bench_large_step.toml")).expect("scenario");
    let model = workspace_path("models/cst_bench.model");
    let loaded = text.replace("system = \"cst_bench\"", &format!("system = \"{}\"", model.display()));
    assert_ne!(loaded, text, "the scenario names its system as expected");
    std::fs::write(dir.path().join("loaded.toml"), loaded).expect("write");
    std::fs::write(dir.path().join("compiled.toml"), &text).expect("write");
    let run = |file: &str, engine: &str, out: &str| {
        let o = afc(dir.path(), &["run", file, "--t-end", "30.5", "--engine", engine, "--out", out]);
        assert!(o.status.success(), "{file} --engine {engine}: {}", String::from_utf8_lossy(&o.stderr));
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!stderr.contains("evaluated by the interpreter"), "no fallback to the interpreter: {stderr}");
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(out).join("summary.json")).expect("summary.json"),
        )
        .expect("json");
        (signals(&dir.path().join(out)), summary["events"].as_array().map_or(0, |e| e.len()))
    };
    let ((hj, jit), ej) = run("loaded.toml", "jit", "jit");
    let ((hi, interp), _) = run("loaded.toml", "interp", "interp");
    let ((hc, compiled), ec) = run("compiled.toml", "jit", "compiled");
    assert_eq!(hj, hi);
    assert_eq!(hj, hc);
    assert_eq!(ej, ec, "the same events");
    assert!(ej > 0, "the trip happens in the window");
    for (other, what) in [(&interp, "interpreter"), (&compiled, "compiled")] {
        assert_eq!(jit.len(), other.len(), "{what}: rows");
        for c in 0..jit[0].len() {
            let range = jit.iter().map(|r| r[c].abs()).fold(0.0, f64::max);
            for (r, (a, b)) in jit.iter().zip(other.iter()).enumerate() {
                assert!(
                    (a[c] - b[c]).abs() <= 1e-6 * range + 1e-12,
                    "{what}: row {r} column {c}: {} vs {}",
                    a[c],
                    b[c]
                );
            }
        }
    }
}

/// Runs a loaded model file with RK4 from its initial state over 0.2 s at its default inputs and
/// returns the recorded states.
fn run_loaded(sys: &mut afc::system::Loaded) -> Vec<Vec<f64>> {
    use afc::solve::{integrate, Inputs, Method, Settings};
    use afc::system::System;
    let mut x0 = vec![0.0; sys.n_states()];
    sys.initial_state(&mut x0);
    let inputs = Inputs::constants(&sys.input_defaults());
    let settings = Settings::new(Method::Rk4 { step: 1e-4 }, 0.2, 0.01);
    let mut samples = Vec::new();
    integrate(sys, &inputs, &x0, &settings, &mut |_, _, x, _| samples.push(x.to_vec()), &mut |_| {})
        .expect("runs");
    samples
}

/// A model file the JIT cannot compile is run by the interpreter, with a one-line note that
/// names the file and the reason. The failure is Cranelift's own: a setting it refuses, given
/// through the compile step the engine runs (`Jitted::with_settings`). The run is then the
/// interpreter's to the bit, and the JIT's run of the same file agrees with it to 1e-12.
#[test]
fn a_model_the_jit_cannot_compile_runs_through_the_interpreter_with_a_note() {
    use afc::system::{Engine, Loaded};
    let path = workspace_path("models/fc_bench.model");
    let refused = |m: &Interpreted| Jitted::with_settings(m, &[("opt_level", "fastest")]);
    let mut fallback = Loaded::open_with_jit(&path, Engine::Jit, refused).expect("loads");
    assert_eq!(fallback.engine(), Engine::Interp);
    let note = fallback.note().expect("a note says why").to_string();
    assert_eq!(note.lines().count(), 1, "{note}");
    for part in ["fc_bench.model", "evaluated by the interpreter", "opt_level = fastest"] {
        assert!(note.contains(part), "the note names `{part}`: {note}");
    }
    let mut interp = Loaded::open_with(&path, Engine::Interp).expect("loads");
    assert!(interp.note().is_none());
    let mut jit = Loaded::open_with(&path, Engine::Jit).expect("loads");
    assert_eq!(jit.engine(), Engine::Jit);
    assert!(jit.note().is_none());
    let (a, b, c) = (run_loaded(&mut fallback), run_loaded(&mut interp), run_loaded(&mut jit));
    assert_eq!(a, b, "the fallback's run is the interpreter's");
    assert_eq!(a.len(), c.len());
    for (k, (x, y)) in c.iter().zip(&b).enumerate() {
        close_all("fc_bench", &format!("state at sample {k} (jit, interp)"), x, y);
    }
}

/// Tables of up to `INLINE_TABLE_KNOTS` (8) knots are evaluated inline by the JIT, larger ones by
/// a call of the Rust function. Inline or called, the value is `TableData::eval`'s to the last bit
/// (same operations in the same order; the segment constants come from
/// `afc_runtime::pchip_segment`, which `eval_table` uses too): at every knot, between knots,
/// beyond both ends, at the infinities and at NaN; for the value (an output), the first
/// derivative (a potential's force) and the second (that force's Jacobian entry).
#[test]
fn inline_tables_are_the_table_function_to_the_last_bit() {
    let big: Vec<String> =
        (0..12).map(|k| format!("({}, {})", k as f64 * 0.5, ((k * k) % 7) as f64)).collect();
    let text = format!(
        "model tables \"tables inline and called\" {{
    table L(x: m) -> J = linear [(0, 1), (1, 3), (2, 2), (4, 5), (5, 5)]
    table P(x: m) -> J = pchip [(0, 0), (0.078, 5122), (0.75, 12930), (1.0, 11400)]
    table B(x: m) -> J = pchip [{}]
    param m0: kg = 1 \"unit mass\"
    input u: m = 0 \"table argument\"
    lagrangian {{
        coord q -> w: m \"argument of P\"
        coord r -> v: m \"argument of B\"
        coord s -> z: m \"argument of L\"
        kinetic = 1/2*m0*w^2 + 1/2*m0*v^2 + 1/2*m0*z^2
        potential = P(q) + B(r) + L(s)
    }}
    output yL: J = L(u) \"linear, 5 knots\"
    output yP: J = P(u) \"pchip, 4 knots\"
    output yB: J = B(u) \"pchip, 12 knots (called)\"
}}",
        big.join(", ")
    );
    let c = codegen::compile_str("tables.model", &text, Path::new(".")).unwrap_or_else(|e| panic!("{e}"));
    let m = Interpreted::new(c.model).expect("structure");
    let j = Jitted::new(&m).expect("the JIT compiles it");
    let p = m.default_params();
    let data = |name: &str| {
        let t = m.model.tables.iter().find(|t| t.name == name).expect("table");
        t.data.clone()
    };
    let (l, pc, b) = (data("L"), data("P"), data("B"));
    let mut points: Vec<f64> = vec![f64::NEG_INFINITY, f64::INFINITY, f64::NAN, -1.0, -0.0, 0.0, 7.5, 1e300];
    for t in [&l, &pc, &b] {
        for w in t.xs.windows(2) {
            points.extend([w[0], w[1], 0.5 * (w[0] + w[1]), w[0] + 0.1 * (w[1] - w[0]), w[0] - 1e-9]);
        }
        let last = *t.xs.last().expect("knots");
        points.extend([last + 1e-9, last + 0.3]);
    }
    let bits_equal = |a: f64, e: f64| a.to_bits() == e.to_bits() || (a.is_nan() && e.is_nan());
    let nnz = m.jacobian_pattern(&p).1.len();
    let mut y = vec![0.0; m.model.outputs.len()];
    let (mut dx, mut dx_interp) = (vec![0.0; 6], vec![0.0; 6]);
    let (mut jac, mut jac_interp) = (vec![0.0; nnz], vec![0.0; nnz]);
    for &x in &points {
        j.outputs(0.0, &[0.0; 6], &[x], &p, &mut y);
        for (k, t) in [&l, &pc, &b].iter().enumerate() {
            assert!(bits_equal(y[k], t.eval(0, x)), "output {k} at {x:e}: {:e} vs {:e}", y[k], t.eval(0, x));
        }
        // States q, w, r, v, s, z: der(w) = -P'(q), der(v) = -B'(r), der(z) = -L'(s), and the
        // Jacobian holds -P''(q), -B''(r) (the linear table's second derivative is 0): against
        // the interpreter, which calls `TableData::eval` in the same expressions.
        let state = [x, 0.0, x, 0.0, x, 0.0];
        j.rhs(0.0, &state, &[0.0], &p, &mut dx);
        m.rhs(0.0, &state, &[0.0], &p, &mut dx_interp);
        j.jacobian(0.0, &state, &[0.0], &p, &mut jac);
        m.jacobian(0.0, &state, &[0.0], &p, &mut jac_interp);
        for (k, (a, e)) in dx.iter().zip(&dx_interp).enumerate() {
            assert!(bits_equal(*a, *e), "rhs {k} at {x:e}: {a:e} vs {e:e}");
        }
        for (k, (a, e)) in jac.iter().zip(&jac_interp).enumerate() {
            assert!(bits_equal(*a, *e), "Jacobian value {k} at {x:e}: {a:e} vs {e:e}");
        }
    }
    assert_eq!(nnz, 6, "three speeds, and the three forces on their coordinates (the linear one 0)");
}
