//! Discrete logic end to end: `discrete` variables, `when` events and `held` timers, through the
//! interpreter and through generated Rust.
//!
//! The models are fixtures in `codegen/tests/fixtures/` (not in `models/`, so that they are not part
//! of the simulator's model set); generated/fixtures/build.rs compiles them into `generated::fixtures`
//! when the tests build `generated` with its `fixtures` feature.
//!
//! A tiny fixed-step RK4 integrator with event location by bisection drives both evaluators: the
//! latched trip of `discrete_demo` fires at t = 2 and its timer at t = 3.5, and the drives of
//! `trip_system` trip together and share load.

mod common;

use common::events::*;
use common::*;

use codegen::interp::{Interpreted, ParamValues};

// The fixtures are compiled into `generated::fixtures` by generated/fixtures/build.rs, like models/.
use generated::fixtures::{discrete_demo, trip_system};
use generated::Model;

const FIXTURES: [&str; 2] = ["discrete_demo", "trip_system"];

fn fixture_path(name: &str) -> std::path::PathBuf {
    workspace_path("codegen/tests/fixtures").join(format!("{name}.model"))
}

fn interpreted(name: &str) -> Interpreted {
    let c = codegen::compile_file(&fixture_path(name))
        .unwrap_or_else(|e| panic!("{name} does not compile:\n{e}"));
    Interpreted::new(c.model).expect("structure")
}

fn generated_fixture(name: &str) -> Box<dyn Model> {
    match name {
        "discrete_demo" => Box::new(discrete_demo::Model::default()),
        "trip_system" => Box::new(trip_system::Model::default()),
        _ => panic!("no fixture `{name}`"),
    }
}

// ----- A small simulator -----

/// What the test integrator needs of a model, by either evaluator.
trait Sim {
    fn n_states(&self) -> usize;
    fn initial_state(&self, x: &mut [f64]);
    fn rhs(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]);
    fn n_events(&self) -> usize;
    fn event_values(&self, t: f64, x: &[f64], u: &[f64], g: &mut [f64]);
    fn apply_event(&mut self, k: usize, t: f64, x: &[f64], u: &[f64]);
    fn init_events(&mut self, t: f64, x: &[f64], u: &[f64]);
    fn discrete(&self, name: &str) -> f64;
    fn outputs(&self, t: f64, x: &[f64], u: &[f64]) -> Vec<f64>;
}

struct Interp {
    m: Interpreted,
    p: ParamValues,
}

impl Sim for Interp {
    fn n_states(&self) -> usize {
        self.m.n_states(&self.p)
    }
    fn initial_state(&self, x: &mut [f64]) {
        self.m.initial_state(&self.p, x)
    }
    fn rhs(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.m.rhs(t, x, u, &self.p, dx)
    }
    fn n_events(&self) -> usize {
        self.m.n_events()
    }
    fn event_values(&self, t: f64, x: &[f64], u: &[f64], g: &mut [f64]) {
        self.m.event_values(t, x, u, &self.p, g)
    }
    fn apply_event(&mut self, k: usize, t: f64, x: &[f64], u: &[f64]) {
        self.m.apply_event(k, t, x, u, &mut self.p)
    }
    fn init_events(&mut self, t: f64, x: &[f64], u: &[f64]) {
        self.m.init_events(t, x, u, &mut self.p)
    }
    fn discrete(&self, name: &str) -> f64 {
        self.m.get_param(&self.p, name, None).expect("a discrete variable")
    }
    fn outputs(&self, t: f64, x: &[f64], u: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; self.m.model.outputs.len()];
        self.m.outputs(t, x, u, &self.p, &mut y);
        y
    }
}

impl Sim for Box<dyn Model> {
    fn n_states(&self) -> usize {
        Model::n_states(&**self)
    }
    fn initial_state(&self, x: &mut [f64]) {
        Model::initial_state(&**self, x)
    }
    fn rhs(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        Model::rhs(&**self, t, x, u, dx)
    }
    fn n_events(&self) -> usize {
        Model::n_events(&**self)
    }
    fn event_values(&self, t: f64, x: &[f64], u: &[f64], g: &mut [f64]) {
        Model::event_values(&**self, t, x, u, g)
    }
    fn apply_event(&mut self, k: usize, t: f64, x: &[f64], u: &[f64]) {
        Model::apply_event(&mut **self, k, t, x, u)
    }
    fn init_events(&mut self, t: f64, x: &[f64], u: &[f64]) {
        Model::init_events(&mut **self, t, x, u)
    }
    fn discrete(&self, name: &str) -> f64 {
        self.get(name, None).expect("a discrete variable")
    }
    fn outputs(&self, t: f64, x: &[f64], u: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; Model::outputs(&**self).len()];
        self.eval_outputs(t, x, u, &mut y);
        y
    }
}

fn rk4(sim: &dyn Sim, t: f64, x: &[f64], u: &[f64], h: f64) -> Vec<f64> {
    let n = x.len();
    let mut k = [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]];
    sim.rhs(t, x, u, &mut k[0]);
    let at = |k: &[f64], c: f64| -> Vec<f64> { x.iter().zip(k).map(|(a, b)| a + c * b).collect() };
    let x1 = at(&k[0], h / 2.0);
    sim.rhs(t + h / 2.0, &x1, u, &mut k[1]);
    let x2 = at(&k[1], h / 2.0);
    sim.rhs(t + h / 2.0, &x2, u, &mut k[2]);
    let x3 = at(&k[2], h);
    sim.rhs(t + h, &x3, u, &mut k[3]);
    (0..n).map(|i| x[i] + h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i])).collect()
}

/// One fired event: its index and time.
#[derive(Clone, Debug, PartialEq)]
struct Fired {
    k: usize,
    t: f64,
}

/// Integrates with fixed steps `h` from 0 to `t_end`, inputs `u(t)` held over each step. An event
/// fires when its function crosses from below zero to zero or above within a step; the earliest
/// crossing is located by bisection on the step length, every event that has crossed by then is
/// applied, and events whose functions the new discrete values have lifted to zero or above fire at
/// the same time (an event iteration). Returns the events in the order applied and the final state.
fn simulate(sim: &mut dyn Sim, u: &dyn Fn(f64) -> Vec<f64>, h: f64, t_end: f64) -> (Vec<Fired>, Vec<f64>) {
    let ne = sim.n_events();
    let mut x = vec![0.0; sim.n_states()];
    sim.initial_state(&mut x);
    let mut t = 0.0;
    sim.init_events(t, &x, &u(t));
    let g_at = |sim: &dyn Sim, t: f64, x: &[f64], u: &[f64]| {
        let mut g = vec![0.0; ne];
        sim.event_values(t, x, u, &mut g);
        g
    };
    let mut log = Vec::new();
    let mut g0 = g_at(sim, t, &x, &u(t));
    while t < t_end - 1e-12 {
        let step = h.min(t_end - t);
        let uk = u(t);
        let x1 = rk4(sim, t, &x, &uk, step);
        let g1 = g_at(sim, t + step, &x1, &uk);
        let crossed = |g: &[f64], g0: &[f64]| (0..ne).any(|k| g0[k] < 0.0 && g[k] >= 0.0);
        if !crossed(&g1, &g0) {
            t += step;
            x = x1;
            g0 = g1;
            continue;
        }
        let (mut lo, mut hi) = (0.0, step);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            let xm = rk4(sim, t, &x, &uk, mid);
            if crossed(&g_at(sim, t + mid, &xm, &uk), &g0) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let te = t + hi;
        let xe = rk4(sim, t, &x, &uk, hi);
        let mut before = g0.clone();
        let mut now = g_at(sim, te, &xe, &uk);
        for _ in 0..10 {
            let fire: Vec<usize> = (0..ne).filter(|&k| before[k] < 0.0 && now[k] >= 0.0).collect();
            if fire.is_empty() {
                break;
            }
            for k in fire {
                sim.apply_event(k, te, &xe, &uk);
                log.push(Fired { k, t: te });
            }
            before = now;
            now = g_at(sim, te, &xe, &uk);
        }
        t = te;
        x = xe;
        g0 = now;
    }
    (log, x)
}

fn event_index(sim: &dyn Model, starts_with: &str) -> usize {
    sim.events()
        .iter()
        .position(|e| e.starts_with(starts_with))
        .unwrap_or_else(|| panic!("no event `{starts_with}`"))
}

#[test]
fn latched_trip_at_two_and_timer_at_three_and_a_half() {
    let gen = generated_fixture("discrete_demo");
    let trip = event_index(&*gen, "when x > 2");
    let timer = event_index(&*gen, "when held(x > 3, 0.5)");
    let start = event_index(&*gen, "held(x > 3, 0.5) starts");
    let m = interpreted("discrete_demo");
    let p = m.default_params();
    let mut sims: Vec<(&str, Box<dyn Sim>)> =
        vec![("interpreted", Box::new(Interp { m, p })), ("generated", Box::new(gen))];
    let mut logs = Vec::new();
    for (what, sim) in sims.iter_mut() {
        let (log, x) = simulate(&mut **sim, &|_| Vec::new(), 0.01, 5.0);
        let at = |k: usize| log.iter().filter(|f| f.k == k).map(|f| f.t).collect::<Vec<_>>();
        assert_eq!(at(trip).len(), 1, "{what}: the trip fires once: {log:?}");
        assert!((at(trip)[0] - 2.0).abs() < 1e-6, "{what}: trip at {}", at(trip)[0]);
        assert!((at(start)[0] - 3.0).abs() < 1e-6, "{what}: timer starts at {}", at(start)[0]);
        assert_eq!(at(timer).len(), 1, "{what}: the timer fires once: {log:?}");
        assert!((at(timer)[0] - 3.5).abs() < 1e-6, "{what}: timer at {}", at(timer)[0]);
        assert_eq!(log.len(), 3, "{what}: trip, timer start, timer: {log:?}");
        assert_eq!(sim.discrete("tripped"), 1.0, "{what}: the trip is latched");
        assert!((sim.discrete("fired") - 3.5).abs() < 1e-6, "{what}: `fired = t` at the timer");
        assert!((sim.discrete("held_since.1") - 3.0).abs() < 1e-6, "{what}: the timer's start");
        assert_eq!(sim.outputs(5.0, &x, &[]), vec![1.0], "{what}: the trip output");
        logs.push(log);
    }
    for (a, b) in logs[0].iter().zip(&logs[1]) {
        assert_eq!(a.k, b.k);
        assert!(close(a.t, b.t, 1e-12, 1e-12), "event {} at {} vs {}", a.k, a.t, b.t);
    }
}

#[test]
fn a_condition_that_stops_holding_resets_the_timer() {
    let mut gen = generated_fixture("discrete_demo");
    let start = event_index(&*gen, "held(x > 3, 0.5) starts");
    let stop = event_index(&*gen, "held(x > 3, 0.5) stops");
    let timer = event_index(&*gen, "when held(x > 3, 0.5)");
    let mut g = vec![0.0; gen.n_events()];
    gen.reset_discretes();
    gen.event_values(1.0, &[0.0], &[], &mut g);
    assert_eq!(g[timer], f64::NEG_INFINITY, "the timer does not run while the condition is false");
    gen.apply_event(start, 3.0, &[3.0], &[]);
    gen.event_values(3.2, &[3.2], &[], &mut g);
    assert!(close(g[timer], -0.3, 1e-12, 1e-12), "running: {}", g[timer]);
    gen.apply_event(stop, 3.3, &[3.0], &[]);
    assert_eq!(gen.get("held_since.1", None), Some(f64::INFINITY));
    gen.event_values(3.4, &[2.9], &[], &mut g);
    assert_eq!(g[timer], f64::NEG_INFINITY, "stopped");
    // A condition that holds when the run starts starts the timer at the start.
    gen.init_events(0.0, &[3.2], &[]);
    assert_eq!(gen.get("held_since.1", None), Some(0.0));
    assert_eq!(gen.get("tripped", None), Some(0.0), "init_events resets the other discretes");
    let m = interpreted("discrete_demo");
    let mut p = m.default_params();
    m.init_events(0.0, &[3.2], &[], &mut p);
    assert_eq!(m.get_param(&p, "held_since.1", None), Some(0.0));
    m.init_events(0.0, &[2.9], &[], &mut p);
    assert_eq!(m.get_param(&p, "held_since.1", None), Some(f64::INFINITY));
}

#[test]
fn drives_trip_together_and_share_load() {
    let idx = |name: &str| trip_system::INPUTS.iter().position(|i| i.name == name).expect("input");
    let (w_ref, t_a, t_b) = (idx("w_ref"), idx("T_a"), idx("T_b"));
    let n_inputs = trip_system::INPUTS.len();
    let gen = generated_fixture("trip_system");
    let b_trip = event_index(&*gen, "b: when e > dw_crit");
    let a_trip = event_index(&*gen, "a: when e > dw_crit");
    let share_a = event_index(&*gen, "when held(a.T_m - b.T_m > dT, t_hold)");
    let share_start = event_index(&*gen, "held(a.T_m - b.T_m > dT, t_hold) starts");

    // A load above the torque limit on drive b at t = 2: b loses speed and trips, and a with it.
    let jam = move |t: f64| {
        let mut u = vec![0.0; n_inputs];
        u[w_ref] = 5.0;
        if t >= 2.0 {
            u[t_b] = 1000.0;
        }
        u
    };
    // Drive a carries more from t = 1: after 2 s its reference is lowered to 0.95 of the common one.
    let unequal = move |t: f64| {
        let mut u = vec![0.0; n_inputs];
        u[w_ref] = 5.0;
        if t >= 1.0 {
            u[t_a] = 100.0;
            u[t_b] = 50.0;
        }
        u
    };
    let mut logs = Vec::new();
    for scenario in 0..2 {
        let m = interpreted("trip_system");
        let p = m.default_params();
        let mut sims: Vec<(&str, Box<dyn Sim>)> = vec![
            ("interpreted", Box::new(Interp { m, p })),
            ("generated", Box::new(generated_fixture("trip_system"))),
        ];
        for (what, sim) in sims.iter_mut() {
            if scenario == 0 {
                let (log, x) = simulate(&mut **sim, &jam, 0.001, 3.0);
                let b =
                    log.iter().find(|f| f.k == b_trip).unwrap_or_else(|| panic!("{what}: b trips: {log:?}"));
                assert!(b.t > 2.0 && b.t < 2.05, "{what}: b trips soon after the jam, at {}", b.t);
                assert!(!log.iter().any(|f| f.k == a_trip), "{what}: a does not trip by itself: {log:?}");
                let y = sim.outputs(3.0, &x, &jam(3.0));
                assert_eq!(y[2], 1.0, "{what}: the trip output");
                let mut dx = vec![0.0; x.len()];
                sim.rhs(3.0, &x, &jam(3.0), &mut dx);
                let w_a = trip_system::STATES.iter().position(|s| s.name == "a.w").expect("a.w");
                assert_eq!(dx[w_a], 0.0, "{what}: drive a produces no torque after b's trip");
                assert!(!log.iter().any(|f| f.k == share_a), "{what}: no load sharing: {log:?}");
                logs.push(log);
            } else {
                let (log, x) = simulate(&mut **sim, &unequal, 0.001, 8.0);
                let start = log
                    .iter()
                    .find(|f| f.k == share_start)
                    .unwrap_or_else(|| panic!("{what}: the timer starts: {log:?}"));
                let fired: Vec<&Fired> = log.iter().filter(|f| f.k == share_a).collect();
                assert_eq!(fired.len(), 1, "{what}: the load-sharing rule fires once: {log:?}");
                assert!(
                    (fired[0].t - start.t - 2.0).abs() < 1e-6,
                    "{what}: after 2 s: {} and {}",
                    start.t,
                    fired[0].t
                );
                assert_eq!(sim.discrete("k_a"), 0.95, "{what}: a's reference is lowered");
                assert_eq!(sim.discrete("k_b"), 1.0, "{what}: b's is not");
                let y = sim.outputs(8.0, &x, &unequal(8.0));
                assert!((y[0] - 4.75).abs() < 1e-3, "{what}: a runs at 0.95 of the reference: {}", y[0]);
                assert!((y[1] - 5.0).abs() < 1e-3, "{what}: b at the reference: {}", y[1]);
                assert_eq!(y[2], 0.0, "{what}: nothing trips");
                logs.push(log);
            }
        }
    }
    for pair in logs.chunks(2) {
        assert_eq!(pair[0].len(), pair[1].len(), "interpreted {:?} vs generated {:?}", pair[0], pair[1]);
        for (a, b) in pair[0].iter().zip(&pair[1]) {
            assert_eq!(a.k, b.k);
            assert!(close(a.t, b.t, 1e-9, 1e-9), "event {} at {} vs {}", a.k, a.t, b.t);
        }
    }
}

#[test]
fn interpreted_and_generated_events_agree() {
    let mut rng = Rng::new(23);
    for name in FIXTURES {
        let m = interpreted(name);
        let mut gen = generated_fixture(name);
        check_events_agree(&m, &m.default_params(), &mut *gen, &mut rng);
    }
}

#[test]
fn jacobian_treats_discretes_as_constants() {
    // The Jacobian's entries of the drives use the current discrete values (a tripped drive's torque
    // does not depend on its speed error), and match the generated code there.
    let m = interpreted("trip_system");
    let mut p = m.default_params();
    let mut gen = generated_fixture("trip_system");
    let n = m.n_states(&p);
    let x: Vec<f64> = (0..n).map(|k| 1.0 + 0.3 * k as f64).collect();
    let u = vec![5.0, 10.0, 20.0];
    let nnz = m.jacobian_pattern(&p).1.len();
    for stop in [0.0, 1.0] {
        m.set_param(&mut p, "stop", None, stop).expect("a discrete");
        gen.set("stop", None, stop).expect("a discrete");
        let (mut ji, mut jg) = (vec![0.0; nnz], vec![0.0; nnz]);
        m.jacobian(0.5, &x, &u, &p, &mut ji);
        gen.jacobian(0.5, &x, &u, &mut jg);
        assert_eq!(ji, jg);
        let (row_ptr, col_idx) = m.jacobian_pattern(&p);
        let w_a = m.model.states.iter().position(|s| s.name == "a.w").expect("a.w");
        let entry = (row_ptr[w_a]..row_ptr[w_a + 1]).find(|&k| col_idx[k] == w_a).expect("d der(a.w)/d a.w");
        if stop == 1.0 {
            assert_eq!(ji[entry], 0.0, "tripped: no torque, so no dependence on the speed");
        } else {
            assert!(ji[entry] < 0.0, "running: the controller damps the speed");
        }
    }
}

// ----- The documentation's examples -----

#[test]
fn every_fixture_compiles() {
    for entry in std::fs::read_dir(workspace_path("codegen/tests/fixtures")).expect("fixtures") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "model") {
            let c = codegen::compile_file(&path)
                .unwrap_or_else(|e| panic!("{} does not compile:\n{e}", path.display()));
            codegen::emit(&c).unwrap_or_else(|e| panic!("{} does not emit:\n{e}", path.display()));
        }
    }
}

#[test]
fn the_language_guide_shows_the_fixtures() {
    let guide = std::fs::read_to_string(workspace_path("docs/language.md")).expect("docs/language.md");
    for name in ["discrete_demo", "cst_controller"] {
        let text = std::fs::read_to_string(fixture_path(name)).expect("fixture");
        let model = &text[text.find("model ").expect("a model")..];
        assert!(guide.contains(model), "docs/language.md does not show {name}.model as it is");
    }
    let c = codegen::compile_file(&fixture_path("discrete_demo")).expect("compiles");
    let shown = workspace_relative(&codegen::show::show(&c.model));
    let events = &shown[shown.find("events (").expect("events")..];
    assert!(
        guide.contains(events.trim_end()),
        "docs/language.md does not show the events of discrete_demo as `show` prints them:\n{events}"
    );
    let discretes =
        &shown[shown.find("discretes:").expect("discretes")..shown.find("\n\nequations").expect("equations")];
    assert!(
        guide.contains(discretes),
        "docs/language.md does not show the discretes of discrete_demo:\n{discretes}"
    );
}
