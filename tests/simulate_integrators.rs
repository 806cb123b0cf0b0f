//! The integrators against analytic solutions: exponential decay (RK4's fourth order, the adaptive
//! method's tolerance), a harmonic oscillator (energy drift), a schedule-driven integral (exact for
//! piecewise-linear inputs) and events located on a falling body and on a relay with hysteresis.
//!
//! The models without events are tiny model files written to a temporary folder and loaded through
//! the interpreter, as a user's file would be; the models with events are hand-written `System`s,
//! since the model language cannot express events yet.

mod common;

use common::{DECAY, INTEG};
use std::path::Path;

use afc::solve::{integrate, Adaptive, Method, Outcome, Settings};
use afc::solve::{Inputs, Schedule};
use afc::system::{self, System};

const OSC: &str = r#"
model osc "harmonic oscillator" {
    param w0: rad/s = 2*pi "natural frequency"
    state q: m = 1 "position"
    state v: m/s = 0 "speed"
    der(q) = v
    der(v) = -w0^2*q
    output E: m^2/s^2 = 1/2*v^2 + 1/2*w0^2*q^2 "energy per unit mass"
}
"#;

/// `q'' = -w0^2 q - 2 zeta w0 q'` from `q = 1, v = 0`, with an event each time the speed rises
/// through `v_w` (it counts itself; with `v_w` far below any speed it never fires).
const DAMPED: &str = r#"
model damped "a damped oscillator whose rising speed is watched" {
    param w0: rad/s = 2*pi "natural frequency"
    param zeta: 1 = 0.1 "damping ratio"
    param v_w: m/s = -1e9 "the watched speed"
    state q: m = 1 "position"
    state v: m/s = 0 "speed"
    discrete count: 1 = 0 "rising crossings of v_w"
    der(q) = v
    der(v) = -w0^2*q - 2*zeta*w0*v
    when v > v_w { count = count + 1 }
    output n: 1 = count "crossings so far"
}
"#;

/// Writes `text` as `dir/name.model` and loads it through the interpreter.
fn load(dir: &Path, name: &str, text: &str) -> Box<dyn System> {
    let path = dir.join(format!("{name}.model"));
    std::fs::write(&path, text).unwrap();
    system::open(path.to_str().unwrap(), dir).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Runs `sys` from its initial state and returns the outcome and the recorded `(t, x)` samples.
fn run(sys: &mut dyn System, inputs: &Inputs, settings: &Settings) -> (Outcome, Vec<(f64, Vec<f64>)>) {
    let mut x0 = vec![0.0; sys.n_states()];
    sys.initial_state(&mut x0);
    let mut samples = Vec::new();
    let mut fractions = Vec::new();
    let out = integrate(
        sys,
        inputs,
        &x0,
        settings,
        &mut |_s: &dyn System, t: f64, x: &[f64], _u: &[f64]| samples.push((t, x.to_vec())),
        &mut |f: f64| fractions.push(f),
    )
    .unwrap();
    assert!(fractions.windows(2).all(|w| w[0] <= w[1]), "progress is monotone");
    assert_eq!(fractions.last(), Some(&1.0), "progress ends at 1");
    (out, samples)
}

fn rk4(step: f64, t_end: f64, interval: f64) -> Settings {
    Settings::new(Method::Rk4 { step }, t_end, interval)
}

fn adaptive(rtol: f64, atol: f64, t_end: f64, interval: f64) -> Settings {
    Settings::new(Method::Adaptive(Adaptive { rtol, atol, ..Adaptive::default() }), t_end, interval)
}

#[test]
fn rk4_decay_is_fourth_order() {
    let dir = tempfile::tempdir().unwrap();
    let mut sys = load(dir.path(), "decay", DECAY);
    let exact = (-2.0f64).exp();
    let mut errors = Vec::new();
    for h in [0.1, 0.05, 0.025] {
        let (out, _) = run(&mut *sys, &Inputs::constants(&[]), &rk4(h, 1.0, 0.5));
        assert_eq!(out.stats.steps, (1.0 / h).round() as u64);
        assert_eq!(out.stats.rhs_evals, 4 * out.stats.steps);
        errors.push((out.x[0] - exact).abs());
    }
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((3.8..4.2).contains(&order), "observed order {order} from errors {errors:?}");
    }
    // The thesis' step is accurate to round-off on this problem.
    let (out, samples) = run(&mut *sys, &Inputs::constants(&[]), &rk4(1e-4, 1.0, 0.01));
    assert!((out.x[0] - exact).abs() < 1e-13);
    assert_eq!(samples.len(), 101);
    for (t, x) in &samples {
        assert!((x[0] - (-2.0 * t).exp()).abs() < 1e-13, "t = {t}");
    }
}

#[test]
fn rk4_records_between_steps_by_hermite_interpolation() {
    let dir = tempfile::tempdir().unwrap();
    let mut sys = load(dir.path(), "decay", DECAY);
    let (_, samples) = run(&mut *sys, &Inputs::constants(&[]), &rk4(1e-3, 1.0, 0.0123));
    // 0, 0.0123, ..., 0.9963 and the end time.
    assert_eq!(samples.len(), 83);
    assert_eq!(samples.last().unwrap().0, 1.0);
    for (t, x) in &samples {
        assert!((x[0] - (-2.0 * t).exp()).abs() < 1e-9, "t = {t}: {} vs {}", x[0], (-2.0 * t).exp());
    }
}

#[test]
fn adaptive_decay_meets_its_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let mut sys = load(dir.path(), "decay", DECAY);
    sys.set_param("a", None, 5.0).unwrap();
    for rtol in [1e-4, 1e-7, 1e-10] {
        let (out, samples) = run(&mut *sys, &Inputs::constants(&[]), &adaptive(rtol, 1e-14, 2.0, 0.01));
        let worst = samples
            .iter()
            .map(|(t, x)| ((x[0] - (-5.0 * t).exp()) / (-5.0 * t).exp()).abs())
            .fold(0.0, f64::max);
        // The global error of a well-conditioned decay stays within a small multiple of rtol.
        assert!(worst < 10.0 * rtol, "rtol {rtol}: worst relative error {worst}");
        assert!(out.stats.steps < 2000, "rtol {rtol}: {} steps", out.stats.steps);
        assert_eq!(samples.len(), 201);
        // FSAL: six evaluations per step attempt, plus the start and the initial-step estimate.
        assert_eq!(out.stats.rhs_evals, 6 * (out.stats.steps + out.stats.rejected) + 2);
    }
}

/// `x' = -x` from 1, logging the time of every right-hand side evaluation, so that a test can see
/// the steps an integrator takes.
struct Logged {
    times: std::sync::Mutex<Vec<f64>>,
}

impl System for Logged {
    fn name(&self) -> &str {
        "logged"
    }
    fn n_states(&self) -> usize {
        1
    }
    fn state_names(&self) -> Vec<String> {
        vec!["x".into()]
    }
    fn input_names(&self) -> Vec<String> {
        vec![]
    }
    fn input_units(&self) -> Vec<String> {
        vec![]
    }
    fn input_defaults(&self) -> Vec<f64> {
        vec![]
    }
    fn output_names(&self) -> Vec<String> {
        vec![]
    }
    fn output_units(&self) -> Vec<String> {
        vec![]
    }
    fn set_param(
        &mut self,
        name: &str,
        _index: Option<usize>,
        _value: f64,
    ) -> Result<(), afc::system::SystemError> {
        Err(afc::system::SystemError::Model(format!("no parameter {name}")))
    }
    fn validate(&self) -> Result<(), afc::system::SystemError> {
        Ok(())
    }
    fn initial_state(&self, x: &mut [f64]) {
        x[0] = 1.0;
    }
    fn rhs(&self, t: f64, x: &[f64], _u: &[f64], dx: &mut [f64]) {
        self.times.lock().unwrap().push(t);
        dx[0] = -x[0];
    }
    fn jacobian_pattern(&self) -> (Vec<usize>, Vec<usize>) {
        (vec![0, 1], vec![0])
    }
    fn jacobian(&self, _t: f64, _x: &[f64], _u: &[f64], values: &mut [f64]) {
        values[0] = -1.0;
    }
    fn outputs(&self, _t: f64, _x: &[f64], _u: &[f64], _y: &mut [f64]) {}
}

/// The steps of an adaptive run of `x' = -x` over 1 s: the first stage time after the start
/// (Dormand-Prince's second stage is at h/5 of the first step), the largest gap between
/// evaluations, and the number of steps.
fn adaptive_steps(max_step: f64, initial_step: Option<f64>) -> (f64, f64, u64) {
    let mut sys = Logged { times: std::sync::Mutex::new(Vec::new()) };
    let s = Settings::new(
        Method::Adaptive(Adaptive { rtol: 1e-3, atol: 1e-6, max_step, initial_step, nominal: Vec::new() }),
        1.0,
        0.5,
    );
    let (out, _) = run(&mut sys, &Inputs::constants(&[]), &s);
    assert_eq!(out.t, 1.0);
    let mut times = sys.times.into_inner().unwrap();
    let first = times.iter().cloned().filter(|t| *t > 0.0).fold(f64::MAX, f64::min);
    times.sort_by(f64::total_cmp);
    let gap = times.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    (first, gap, out.stats.steps)
}

/// The given initial step is the first step: its second stage is at exactly h/5 = 2e-5 s (a step
/// of 1e-4 s at rtol 1e-3 on a decay of rate 1 is far inside the tolerance, so it is not rejected);
/// without it the method's own estimate starts elsewhere, which the same assertion tells apart. The
/// maximum step bounds every step: Dormand-Prince evaluates at 0, 1/5, 3/10, 4/5, 8/9 and 1 of a
/// step, so the largest gap between evaluations is half the largest step (3/10 to 4/5), at most
/// 0.005, and at least 1/0.01 = 100 steps are taken; without the bound the method takes fewer than
/// 100 (rtol 1e-3 allows steps of about 0.1 s) and its gaps are wider.
#[test]
fn adaptive_respects_max_step_and_initial_step() {
    let (first, gap, steps) = adaptive_steps(0.01, Some(1e-4));
    assert!((first - 1e-4 / 5.0).abs() < 1e-18, "first stage after the start at {first}");
    assert!(gap <= 0.005 + 1e-15, "largest gap between evaluations {gap}");
    assert!(steps >= 100, "{steps} steps");
    // The wrong answers these assertions separate: the initial step ignored, the bound ignored.
    let (first_free, gap_free, steps_free) = adaptive_steps(f64::INFINITY, None);
    println!("with both: first stage {first:e}, {steps} steps; with neither: first stage {first_free:e}, {steps_free} steps");
    assert!((first_free - 1e-4 / 5.0).abs() > 1e-6, "the estimate's first step is not 1e-4");
    assert!(steps_free < 100 && gap_free > 0.005, "without the bound: {steps_free} steps, gap {gap_free}");
}

#[test]
fn harmonic_oscillator_keeps_its_energy() {
    let dir = tempfile::tempdir().unwrap();
    let mut sys = load(dir.path(), "osc", OSC);
    let w0 = 2.0 * std::f64::consts::PI;
    let e0 = 0.5 * w0 * w0;
    for (settings, drift_bound, phase_bound) in
        [(rk4(1e-3, 10.0, 0.01), 1e-9, 1e-7), (adaptive(1e-9, 1e-12, 10.0, 0.01), 1e-7, 1e-6)]
    {
        let (out, samples) = run(&mut *sys, &Inputs::constants(&[]), &settings);
        let mut worst = 0.0f64;
        for (t, x) in &samples {
            let e = 0.5 * x[1] * x[1] + 0.5 * w0 * w0 * x[0] * x[0];
            worst = worst.max(((e - e0) / e0).abs());
            assert!((x[0] - (w0 * t).cos()).abs() < phase_bound, "{:?} t = {t}", settings.method);
        }
        assert!(worst < drift_bound, "{:?}: energy drift {worst}", settings.method);
        assert!((out.x[0] - 1.0).abs() < phase_bound);
    }
}

#[test]
fn step_and_ramp_inputs_integrate_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let mut sys = load(dir.path(), "integ", INTEG);
    // A step from 0 to 2 at t = 1, then a ramp down to -1 between 2 and 2.5.
    let u = Schedule::from_points(vec![(1.0, 0.0), (1.0, 2.0), (2.0, 2.0), (2.5, -1.0)]).unwrap();
    let exact = |t: f64| u.integral(0.0, t);
    let inputs = Inputs::new(vec![u.clone()]);
    for settings in [rk4(1e-3, 3.0, 0.05), rk4(0.25, 3.0, 0.25), adaptive(1e-6, 1e-9, 3.0, 0.05)] {
        let (out, samples) = run(&mut *sys, &inputs, &settings);
        assert!(
            (out.x[0] - exact(3.0)).abs() < 1e-12,
            "{:?}: {} vs {}",
            settings.method,
            out.x[0],
            exact(3.0)
        );
        for (t, x) in &samples {
            assert!(
                (x[0] - exact(*t)).abs() < 1e-12,
                "{:?} t = {t}: {} vs {}",
                settings.method,
                x[0],
                exact(*t)
            );
        }
    }
    assert!((exact(3.0) - (2.0 + 0.5 * 0.5 * (2.0 - 1.0) - 0.5)).abs() < 1e-15);
}

#[test]
fn a_step_off_the_rk4_grid_is_sampled_at_stage_times() {
    let dir = tempfile::tempdir().unwrap();
    let mut sys = load(dir.path(), "integ", INTEG);
    let inputs = Inputs::new(vec![Schedule::from_points(vec![(0.5, 0.0), (0.5, 1.0)]).unwrap()]);
    // RK4 does not stop at breakpoints, it samples the input at its stage times. The step [0.3, 0.6]
    // straddles the jump at 0.5: its stages are at 0.3, 0.45, 0.45 (u = 0) and 0.6 (u = 1), so it
    // adds 0.3/6*(0 + 2*0 + 2*0 + 1) = 0.05, and the steps [0.6, 0.9] and [0.9, 1.2] add 0.3 each:
    // 0.65 to rounding (a few ulps). Sampling at the step start would give 0.6, at the step end 0.9,
    // stopping at the breakpoint the exact 0.7: each wrong answer is 0.05 or more away.
    let (out, _) = run(&mut *sys, &inputs, &rk4(0.3, 1.2, 0.3));
    assert!((out.x[0] - 0.65).abs() < 1e-12, "{}", out.x[0]);
    let (out, _) = run(&mut *sys, &inputs, &adaptive(1e-8, 1e-10, 1.2, 0.3));
    assert!((out.x[0] - 0.7).abs() < 1e-12, "{}", out.x[0]);
}

/// A body falling from `h0` under gravity `g`, which stops when it lands: the event `g = -x`
/// crosses zero at `sqrt(2 h0 / g)`.
struct Falling {
    g: f64,
    h0: f64,
    landed: bool,
}

impl System for Falling {
    fn name(&self) -> &str {
        "falling"
    }
    fn n_states(&self) -> usize {
        2
    }
    fn state_names(&self) -> Vec<String> {
        vec!["x".into(), "v".into()]
    }
    fn input_names(&self) -> Vec<String> {
        vec![]
    }
    fn input_units(&self) -> Vec<String> {
        vec![]
    }
    fn input_defaults(&self) -> Vec<f64> {
        vec![]
    }
    fn output_names(&self) -> Vec<String> {
        vec![]
    }
    fn output_units(&self) -> Vec<String> {
        vec![]
    }
    fn set_param(
        &mut self,
        name: &str,
        _index: Option<usize>,
        _value: f64,
    ) -> Result<(), afc::system::SystemError> {
        Err(afc::system::SystemError::Model(format!("no parameter {name}")))
    }
    fn validate(&self) -> Result<(), afc::system::SystemError> {
        Ok(())
    }
    fn initial_state(&self, x: &mut [f64]) {
        x[0] = self.h0;
        x[1] = 0.0;
    }
    fn rhs(&self, _t: f64, x: &[f64], _u: &[f64], dx: &mut [f64]) {
        if self.landed {
            dx[0] = 0.0;
            dx[1] = 0.0;
        } else {
            dx[0] = x[1];
            dx[1] = -self.g;
        }
    }
    fn jacobian_pattern(&self) -> (Vec<usize>, Vec<usize>) {
        (vec![0, 1, 1], vec![1])
    }
    fn jacobian(&self, _t: f64, _x: &[f64], _u: &[f64], values: &mut [f64]) {
        values[0] = if self.landed { 0.0 } else { 1.0 };
    }
    fn outputs(&self, _t: f64, _x: &[f64], _u: &[f64], _y: &mut [f64]) {}
    fn n_events(&self) -> usize {
        1
    }
    fn event_values(&self, _t: f64, x: &[f64], _u: &[f64], g: &mut [f64]) {
        g[0] = -x[0];
    }
    fn apply_event(&mut self, _k: usize, _t: f64, _x: &[f64], _u: &[f64]) -> String {
        self.landed = true;
        "landed".into()
    }
}

#[test]
fn falling_body_lands_at_the_analytic_time() {
    let t_star = (2.0f64 * 10.0 / 9.81).sqrt();
    for settings in
        [rk4(1e-5, 3.0, 0.01), rk4(1e-3, 3.0, 0.01), rk4(0.1, 3.0, 0.1), adaptive(1e-6, 1e-9, 3.0, 0.01)]
    {
        let mut sys = Falling { g: 9.81, h0: 10.0, landed: false };
        let (out, samples) = run(&mut sys, &Inputs::constants(&[]), &settings);
        assert_eq!(out.events.len(), 1, "{:?}", settings.method);
        let e = &out.events[0];
        assert!(
            (e.time - t_star).abs() < 1e-8,
            "{:?}: landed at {} instead of {t_star}",
            settings.method,
            e.time
        );
        assert_eq!(e.description, "landed");
        assert_eq!(out.stats.events, 1);
        // It stays on the ground, and the samples before landing are on the parabola.
        assert!(
            out.x[0].abs() < 1e-7 && (out.x[1] + 9.81 * t_star).abs() < 1e-6,
            "{:?}: {:?}",
            settings.method,
            out.x
        );
        for (t, x) in samples.iter().filter(|(t, _)| *t < t_star) {
            assert!((x[0] - (10.0 - 0.5 * 9.81 * t * t)).abs() < 1e-9, "{:?} t = {t}", settings.method);
        }
        // The RK4 grid is kept after the event: samples are still at multiples of the interval.
        assert_eq!(samples.len(), (3.0 / settings.record_interval).round() as usize + 1);
    }
}

/// A relay with hysteresis: `x` rises at 1/s while on and falls at 1/s while off; it switches off at
/// `x = 1` and on at `x = -1`. Starting on at 0, it switches at t = 1, 3, 5, 7, ...
struct Relay {
    on: bool,
}

impl System for Relay {
    fn name(&self) -> &str {
        "relay"
    }
    fn n_states(&self) -> usize {
        1
    }
    fn state_names(&self) -> Vec<String> {
        vec!["x".into()]
    }
    fn input_names(&self) -> Vec<String> {
        vec![]
    }
    fn input_units(&self) -> Vec<String> {
        vec![]
    }
    fn input_defaults(&self) -> Vec<f64> {
        vec![]
    }
    fn output_names(&self) -> Vec<String> {
        vec!["on".into()]
    }
    fn output_units(&self) -> Vec<String> {
        vec!["1".into()]
    }
    fn set_param(
        &mut self,
        name: &str,
        _index: Option<usize>,
        _value: f64,
    ) -> Result<(), afc::system::SystemError> {
        Err(afc::system::SystemError::Model(format!("no parameter {name}")))
    }
    fn validate(&self) -> Result<(), afc::system::SystemError> {
        Ok(())
    }
    fn initial_state(&self, x: &mut [f64]) {
        x[0] = 0.0;
    }
    fn rhs(&self, _t: f64, _x: &[f64], _u: &[f64], dx: &mut [f64]) {
        dx[0] = if self.on { 1.0 } else { -1.0 };
    }
    fn jacobian_pattern(&self) -> (Vec<usize>, Vec<usize>) {
        (vec![0, 0], vec![])
    }
    fn jacobian(&self, _t: f64, _x: &[f64], _u: &[f64], _values: &mut [f64]) {}
    fn outputs(&self, _t: f64, _x: &[f64], _u: &[f64], y: &mut [f64]) {
        y[0] = if self.on { 1.0 } else { 0.0 };
    }
    fn n_events(&self) -> usize {
        2
    }
    fn event_values(&self, _t: f64, x: &[f64], _u: &[f64], g: &mut [f64]) {
        // Each switching condition is armed only in the state it leaves.
        g[0] = if self.on { x[0] - 1.0 } else { -1.0 };
        g[1] = if self.on { -1.0 } else { -1.0 - x[0] };
    }
    fn apply_event(&mut self, k: usize, _t: f64, _x: &[f64], _u: &[f64]) -> String {
        self.on = k == 1;
        if self.on {
            "on".into()
        } else {
            "off".into()
        }
    }
}

#[test]
fn relay_switches_repeatedly_at_the_right_times() {
    for settings in [
        rk4(1e-3, 8.0, 0.01),
        rk4(0.3, 8.0, 0.3),
        adaptive(1e-6, 1e-9, 8.0, 0.01),
        verlet(1e-3, 8.0, 0.01),
        verlet(0.3, 8.0, 0.3),
    ] {
        let mut sys = Relay { on: true };
        let (out, samples) = run(&mut sys, &Inputs::constants(&[]), &settings);
        let times: Vec<f64> = out.events.iter().map(|e| e.time).collect();
        let what: Vec<&str> = out.events.iter().map(|e| e.description.as_str()).collect();
        assert_eq!(what, ["off", "on", "off", "on"], "{:?}: {times:?}", settings.method);
        for (t, want) in times.iter().zip([1.0, 3.0, 5.0, 7.0]) {
            assert!((t - want).abs() < 1e-8, "{:?}: {times:?}", settings.method);
        }
        // A triangle wave between -1 and 1.
        for (t, x) in &samples {
            let tri = if *t <= 1.0 { *t } else { (((t - 1.0) % 4.0) - 2.0).abs() - 1.0 };
            assert!((x[0] - tri).abs() < 1e-7, "{:?} t = {t}: {} vs {tri}", settings.method, x[0]);
        }
        assert!((out.x[0] - 0.0).abs() < 1e-7, "{:?}: ends at {}", settings.method, out.x[0]);
    }
}

#[test]
fn bad_settings_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let mut sys = load(dir.path(), "decay", DECAY);
    let x0 = [1.0];
    let mut rec = |_: &dyn System, _: f64, _: &[f64], _: &[f64]| {};
    let mut prog = |_: f64| {};
    let bad = [
        rk4(0.0, 1.0, 0.1),
        rk4(1e-3, -1.0, 0.1),
        rk4(1e-3, 1.0, 0.0),
        adaptive(-1e-6, 1e-6, 1.0, 0.1),
        adaptive(0.0, 0.0, 1.0, 0.1),
        adaptive(1e-6, -1.0, 1.0, 0.1),
    ];
    for s in bad {
        let e = integrate(&mut *sys, &Inputs::constants(&[]), &x0, &s, &mut rec, &mut prog).unwrap_err();
        assert!(!e.to_string().is_empty());
    }
    let e = integrate(&mut *sys, &Inputs::constants(&[1.0]), &x0, &rk4(1e-3, 1.0, 0.1), &mut rec, &mut prog)
        .unwrap_err()
        .to_string();
    assert!(e.contains("inputs"), "{e}");
    // A step far beyond RK4's stability bound is refused at the start: `x' = 1e6 x` has the
    // eigenvalue 1e6, so h rho = 1e4.
    sys.set_param("a", None, -1e6).unwrap();
    let e = integrate(&mut *sys, &Inputs::constants(&[]), &x0, &rk4(1e-2, 10.0, 0.1), &mut rec, &mut prog)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("the RK4 step 0.01 s is 3590.29 x its stability bound") && e.contains("t = 0 s"),
        "{e}"
    );
    // A diverging solution at a step the check lets through (h rho = 0.1) stops with the state and
    // the time named: x = exp(1000 t) overflows near t = 0.71 s.
    sys.set_param("a", None, -1e3).unwrap();
    let e = integrate(&mut *sys, &Inputs::constants(&[]), &x0, &rk4(1e-4, 10.0, 0.1), &mut rec, &mut prog)
        .unwrap_err()
        .to_string();
    assert!(e.contains("state `x`") && e.contains("t = 0.7"), "{e}");
}

#[test]
fn events_reach_the_result_folder() {
    let dir = tempfile::tempdir().unwrap();
    let prepared = afc::scenario::Prepared::new(
        "relay",
        Box::new(Relay { on: true }),
        Inputs::constants(&[]),
        rk4(1e-3, 8.0, 0.4),
    );
    let out = dir.path().join("relay");
    let report = afc::run::execute(prepared, Some(&out), afc::run::ProgressMode::Hidden).unwrap();
    assert_eq!(report.outcome.stats.events, 4);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let events = s["events"].as_array().unwrap();
    assert_eq!(events.len(), 4);
    for (e, (t, what, k)) in
        events.iter().zip([(1.0, "off", 0), (3.0, "on", 1), (5.0, "off", 0), (7.0, "on", 1)])
    {
        assert!((e["time"].as_f64().unwrap() - t).abs() < 1e-8, "{e}");
        assert_eq!(e["description"], what);
        assert_eq!(e["event"], k);
    }
    assert_eq!(s["events_applied"], 4);
    let csv = std::fs::read_to_string(out.join("signals.csv")).unwrap();
    let on: Vec<&str> = csv.lines().skip(1).map(|l| l.split(',').nth(1).unwrap()).collect();
    // Samples every 0.4 s, never at a switching time: on until 1, off until 3, on until 5, off until
    // 7, then on.
    let want: Vec<&str> = [("1", 3), ("0", 5), ("1", 5), ("0", 5), ("1", 3)]
        .iter()
        .flat_map(|(v, n)| std::iter::repeat_n(*v, *n))
        .collect();
    assert_eq!(on, want);
}

/// Every compiled model of modest size, from its initial state with its default inputs for a short
/// time: RK4 at the thesis' step and the adaptive method at a tight tolerance are two independent
/// integrations of the same equations and must agree.
#[test]
fn rk4_and_adaptive_agree_on_the_compiled_models() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    for &name in generated::NAMES {
        let mut sys = system::open(name, Path::new(".")).unwrap();
        if sys.n_states() > 50 {
            continue;
        }
        let inputs = Inputs::constants(&sys.input_defaults());
        let (a, _) = run(&mut *sys, &inputs, &rk4(1e-5, 0.05, 0.01));
        let (b, _) = run(&mut *sys, &inputs, &adaptive(1e-10, 1e-12, 0.05, 0.01));
        let names = sys.state_names();
        for ((xa, xb), state) in a.x.iter().zip(&b.x).zip(&names) {
            assert!(
                (xa - xb).abs() < 1e-6 * (1.0 + xa.abs()),
                "{name}: state {state}: rk4 {xa} vs adaptive {xb}"
            );
        }
    }
}

/// Two independent decays, one 40 times faster: the local error of a one-step method on
/// `x' = -a x` grows like `(a h)^(p+1)`, so at the same relative tolerance the fast state has the
/// larger weighted error on every step (a hand argument), and the summary's step limiters must name
/// it. RK4, with no error test, names none.
#[test]
fn the_fast_state_limits_the_adaptive_and_stiff_steps() {
    const TWO_RATES: &str = r#"
model two_rates "a slow and a fast decay" {
    param a: 1/s = 1 "slow rate"
    param b: 1/s = 40 "fast rate"
    state slow: 1 = 1 "slow value"
    state fast: 1 = 1 "fast value"
    der(slow) = -a*slow
    der(fast) = -b*fast
}
"#;
    let dir = tempfile::tempdir().unwrap();
    let mut sys = load(dir.path(), "two_rates", TWO_RATES);
    let names = sys.state_names();
    let fast = names.iter().position(|n| n == "fast").unwrap();
    let stiff =
        Settings::new(Method::Rodas(Adaptive { rtol: 1e-6, atol: 1e-12, ..Adaptive::default() }), 0.2, 0.01);
    for settings in [adaptive(1e-6, 1e-12, 0.2, 0.01), stiff] {
        let (out, _) = run(&mut *sys, &Inputs::constants(&[]), &settings);
        let tests: u64 = out.step_limiters.iter().map(|l| l.tests).sum();
        assert_eq!(
            tests,
            out.stats.steps + out.stats.rejected,
            "{:?}: one leader per error test",
            settings.method
        );
        let first = &out.step_limiters[0];
        assert_eq!(first.state, fast, "{:?}: {:?}", settings.method, out.step_limiters);
        assert!(first.tests as f64 >= 0.95 * tests as f64, "{:?}: {:?}", settings.method, out.step_limiters);
    }
    let (out, _) = run(&mut *sys, &Inputs::constants(&[]), &rk4(1e-3, 0.2, 0.01));
    assert!(out.step_limiters.is_empty());
}

fn verlet(step: f64, t_end: f64, interval: f64) -> Settings {
    Settings::new(Method::Verlet { step }, t_end, interval)
}

/// Velocity Verlet on `q'' = -w0^2 q` from `q = 1, v = 0` has the closed-form discrete solution
/// `q_n = cos(n theta)` with `cos(theta) = 1 - (h w0)^2/2` (the map's eigenvalues are `exp(+-i
/// theta)`; a hand derivation), so the method is checked to round-off, not to a tolerance. The
/// same numbers give its order against `cos(w0 t)` (at t = 10.25 s, a zero crossing, where the
/// phase error shows to first order), its bounded energy error (no drift), one right-hand side a
/// step, and the cap of the step at `VERLET_SAFETY` (0.5) of the stability limit `h w0 < 2`.
#[test]
fn verlet_is_stormer_verlet_on_the_oscillator() {
    let dir = tempfile::tempdir().unwrap();
    let mut sys = load(dir.path(), "osc", OSC);
    let w0 = 2.0 * std::f64::consts::PI;
    let mut phase_errors = Vec::new();
    for h in [1e-2, 5e-3, 2.5e-3] {
        let (out, samples) = run(&mut *sys, &Inputs::constants(&[]), &verlet(h, 10.25, 0.05));
        assert_eq!(out.stats.steps, (10.25 / h).round() as u64);
        assert_eq!(out.stats.rhs_evals, out.stats.steps + 1, "one right-hand side a step");
        let theta = (1.0 - 0.5 * (h * w0).powi(2)).acos();
        let mut energy = (f64::INFINITY, f64::NEG_INFINITY);
        for (t, x) in &samples {
            let n = (t / h).round();
            assert!(
                (x[0] - (n * theta).cos()).abs() < 1e-10,
                "h {h}, t = {t}: {} vs {}",
                x[0],
                (n * theta).cos()
            );
            let e = 0.5 * x[1] * x[1] + 0.5 * w0 * w0 * x[0] * x[0];
            energy = (energy.0.min(e), energy.1.max(e));
        }
        // Störmer-Verlet keeps a modified energy: the energy oscillates by O((h w0)^2), no drift.
        let e0 = 0.5 * w0 * w0;
        assert!((energy.1 - energy.0) / e0 < (h * w0).powi(2), "h {h}: energy range {energy:?}");
        phase_errors.push((out.x[0] - (w0 * 10.25).cos()).abs());
    }
    for w in phase_errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((1.9..2.1).contains(&order), "observed order {order} from errors {phase_errors:?}");
    }
    // Asked for a step beyond the stability limit h w0 = 2, it takes VERLET_SAFETY of the bound 2/w0 (the
    // Jacobian's one entry -w0^2 is its own Gershgorin bound) and stays on the closed form.
    let h_cap = afc::solve::VERLET_SAFETY * 2.0 / w0;
    let t_end = 1000.0 * h_cap;
    let (out, _) = run(&mut *sys, &Inputs::constants(&[]), &verlet(2.1 / w0, t_end, t_end));
    let bound = out.stability_bound.unwrap();
    assert!((bound - 2.0 / w0).abs() < 1e-12, "bound {bound}");
    let h = out.fixed_step.unwrap();
    assert!((h - h_cap).abs() < 1e-12, "step {h}");
    assert_eq!(out.stats.steps, 1000);
    let theta = (1.0 - 0.5 * (h * w0).powi(2)).acos();
    assert!((out.x[0] - (1000.0 * theta).cos()).abs() < 1e-9, "{} vs {}", out.x[0], (1000.0 * theta).cos());
}

/// With damping the acceleration depends on the speed, which Verlet takes at its Euler predictor;
/// the method stays second order (against the damped oscillator's closed form), and a model with
/// no position-velocity pair (the decay) is integrated by the trapezoidal rule on the predictor,
/// second order too.
#[test]
fn verlet_is_second_order_with_damping_and_without_pairs() {
    let dir = tempfile::tempdir().unwrap();
    let (w0, zeta) = (2.0 * std::f64::consts::PI, 0.1f64);
    let wd = w0 * (1.0 - zeta * zeta).sqrt();
    let exact = |t: f64| (-zeta * w0 * t).exp() * ((wd * t).cos() + zeta * w0 / wd * (wd * t).sin());
    let mut sys = load(dir.path(), "damped", DAMPED);
    let mut decay = load(dir.path(), "decay", DECAY);
    let (mut e_osc, mut e_decay) = (Vec::new(), Vec::new());
    for h in [4e-3, 2e-3, 1e-3] {
        let (out, _) = run(&mut *sys, &Inputs::constants(&[]), &verlet(h, 2.0, 0.5));
        e_osc.push((out.x[0] - exact(2.0)).abs());
        let (out, _) = run(&mut *decay, &Inputs::constants(&[]), &verlet(h, 1.0, 0.5));
        e_decay.push((out.x[0] - (-2.0f64).exp()).abs());
    }
    for errors in [&e_osc, &e_decay] {
        for w in errors.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!((1.85..2.15).contains(&order), "observed order {order} from errors {errors:?}");
        }
    }
}

/// An oscillator driving a first-order lag, `q'' = -w0^2 q`, `tau y' = q - y`, from `q = 1, v = 0,
/// y = y0`: `q = cos(w0 t)` and `y = g (cos(w0 t) + w0 tau sin(w0 t)) + (y0 - g) exp(-t/tau)` with
/// `g = 1/(1 + (w0 tau)^2)` (a hand derivation: the particular solution plus the homogeneous one
/// that gives `y(0) = y0`).
const OSC_LAG: &str = r#"
model osc_lag "harmonic oscillator driving a first-order lag" {
    param w0: rad/s = 2*pi "natural frequency"
    param tau: s = 1e-3 "time constant of the lag"
    state q: m = 1 "position"
    state v: m/s = 0 "speed"
    state y: m = 0 "lagged position"
    der(q) = v
    der(v) = -w0^2*q
    der(y) = (q - y)/tau
}
"#;

/// The lag of [`OSC_LAG`] with its rate saturated at `r_max` (the stick and slip of a regularised
/// friction contact: a stiff linear band, a constant rate outside it), started in the band: it
/// slips while `|q'| > r_max` (twice a period) and sticks again.
const OSC_SAT: &str = r#"
model osc_sat "harmonic oscillator driving a rate-limited first-order lag" {
    param w0: rad/s = 2*pi "natural frequency"
    param tau: s = 1e-4 "time constant of the lag"
    param r_max: m/s = 4 "largest rate of the lag"
    state q: m = 1 "position"
    state v: m/s = 0 "speed"
    state y: m = 1 "lagged position"
    der(q) = v
    der(v) = -w0^2*q
    der(y) = sat((q - y)/tau, -r_max, r_max)
}
"#;

/// Verlet's stiff states (`VERLET_STIFF`): the lag at `h/tau` from 1 to 100, far beyond the explicit
/// step's bound `h/tau < 1`, is integrated by the linearised trapezoidal rule. Against the closed
/// form of [`OSC_LAG`]: second order at `h/tau` = 4, 2, 1 (the lag's error follows the forcing's);
/// at `h/tau` = 100 it stays within the oscillator's own error; the lag is reported as stiff with
/// `D = -1/tau`; and a lag with `h/tau` = 0.1 is not stiff (the plain step). With a saturated rate
/// (`OSC_SAT`, slope `-1/tau` in the band and 0 outside it, the case the stiffest-seen `D` is for)
/// it agrees with the adaptive method at rtol 1e-10 to second order in `h` as well.
#[test]
fn verlet_integrates_a_stiff_lag_implicitly_to_second_order() {
    let dir = tempfile::tempdir().unwrap();
    let mut sys = load(dir.path(), "osc_lag", OSC_LAG);
    let w0 = 2.0 * std::f64::consts::PI;
    let from = |t: f64, tau: f64, y0: f64| {
        let g = 1.0 / (1.0 + (w0 * tau).powi(2));
        g * ((w0 * t).cos() + w0 * tau * (w0 * t).sin()) + (y0 - g) * (-t / tau).exp()
    };
    let exact = |t: f64, tau: f64| from(t, tau, 0.0);
    let t_end = 2.1;
    let mut errors = Vec::new();
    for h in [4e-3, 2e-3, 1e-3] {
        let (out, _) = run(&mut *sys, &Inputs::constants(&[]), &verlet(h, t_end, 0.3));
        assert_eq!(out.stiff_states.len(), 1, "{:?}", out.stiff_states);
        let (state, d) = out.stiff_states[0];
        assert_eq!(state, 2);
        assert!((d + 1e3).abs() < 1e-9, "D = {d}");
        assert!(out.x[2].is_finite());
        errors.push((out.x[2] - exact(t_end, 1e-3)).abs());
    }
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((1.85..2.15).contains(&order), "observed order {order} from errors {errors:?}");
    }
    // h/tau = 100, where the plain step would multiply the lag's error by -99 a step. The
    // trapezoidal rule is A-stable but not L-stable: the start's transient (y from 0 towards q = 1)
    // decays by R = (1 + hD/2)/(1 - hD/2) = -49/51 a step, which the error after n steps shows to
    // round-off; started on its equilibrium (y = 1, transient 4e-9) the lag follows the closed form.
    sys.set_param("tau", None, 1e-5).unwrap();
    let r = -49.0f64 / 51.0;
    let (out, samples) = run(&mut *sys, &Inputs::constants(&[]), &verlet(1e-3, 0.02, 1e-3));
    assert_eq!(out.stiff_states.len(), 1);
    for (t, x) in samples.iter().skip(1) {
        let n = (t / 1e-3).round() as i32;
        let ratio = (x[2] - exact(*t, 1e-5)) / -r.powi(n);
        assert!((ratio - 1.0).abs() < 2e-3, "t = {t}: error {} vs R^n {}", x[2] - exact(*t, 1e-5), r.powi(n));
    }
    let mut settled =
        load(dir.path(), "osc_lag1", &OSC_LAG.replace("osc_lag", "osc_lag1").replace("y: m = 0", "y: m = 1"));
    settled.set_param("tau", None, 1e-5).unwrap();
    let (_, samples) = run(&mut *settled, &Inputs::constants(&[]), &verlet(1e-3, t_end, 0.01));
    for (t, x) in &samples {
        let e = (x[2] - from(*t, 1e-5, 1.0)).abs();
        assert!(e < 1e-3, "t = {t}: y = {} vs {}", x[2], from(*t, 1e-5, 1.0));
    }
    // h/tau = 0.1: not stiff, the explicit trapezoidal step.
    sys.set_param("tau", None, 1e-2).unwrap();
    let (out, _) = run(&mut *sys, &Inputs::constants(&[]), &verlet(1e-3, 0.5, 0.1));
    assert!(out.stiff_states.is_empty(), "{:?}", out.stiff_states);
    let e = (out.x[2] - exact(0.5, 1e-2)).abs();
    assert!(e < 1e-4, "error {e}");

    let mut sat = load(dir.path(), "osc_sat", OSC_SAT);
    let (reference, _) = run(&mut *sat, &Inputs::constants(&[]), &adaptive(1e-10, 1e-12, 1.0, 0.5));
    let mut errors = Vec::new();
    for h in [2e-3, 1e-3, 5e-4] {
        let (out, _) = run(&mut *sat, &Inputs::constants(&[]), &verlet(h, 1.0, 0.5));
        assert_eq!(out.stiff_states.len(), 1);
        errors.push((out.x[2] - reference.x[2]).abs());
    }
    assert!(errors[2] < 1e-4, "{errors:?}");
    assert!(errors[0] / errors[2] > 8.0, "second order expected: {errors:?}");
}

/// A derivative that is its state only at the start (`der(q) = v*u` with the input `u` ramping from
/// 1 to 2) must not be integrated as a position: the run stops with an error that names the state.
/// A jump of the input or an event is a restart, where the pairs are decided again: with `u`
/// stepping from 1 to 2, `q` is a position before the step and an ordinary state after it; the
/// falling body, whose derivative an event changes, lands at the analytic time.
#[test]
fn verlet_checks_its_position_velocity_pairs() {
    const SCALED: &str = r#"
model scaled "a position whose speed is scaled by an input" {
    param w: 1/s = 1 "natural frequency"
    input u: 1 = 1 "scale"
    state q: m = 0 "position"
    state v: m/s = 1 "speed"
    der(q) = v*u
    der(v) = -w^2*q
}
"#;
    let dir = tempfile::tempdir().unwrap();
    let mut sys = load(dir.path(), "scaled", SCALED);
    let ramp = Inputs::new(vec![Schedule::from_points(vec![(0.0, 1.0), (1.0, 2.0)]).unwrap()]);
    let mut x0 = vec![0.0; 2];
    sys.initial_state(&mut x0);
    let e = integrate(
        &mut *sys,
        &ramp,
        &x0,
        &verlet(0.01, 1.0, 0.1),
        &mut |_: &dyn System, _: f64, _: &[f64], _: &[f64]| {},
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("`q`") && e.contains("`v`") && e.contains("verlet"), "{e}");
    // After the step q' = 2 v, v' = -q: q = q(0.5) cos(sqrt(2) tau) + sqrt(2) v(0.5) sin(sqrt(2) tau), tau = t - 0.5, from the state at
    // 0.5 s (q = sin 0.5, v = cos 0.5); a second-order method at h = 1e-3 is within 1e-5 of it.
    let step = Inputs::new(vec![Schedule::from_points(vec![(0.0, 1.0), (0.5, 1.0), (0.5, 2.0)]).unwrap()]);
    let (out, _) = run(&mut *sys, &step, &verlet(1e-3, 1.0, 0.1));
    assert_eq!(out.stats.rhs_evals, out.stats.steps + 2, "one restart at the jump");
    let (q5, v5) = (0.5f64.sin(), 0.5f64.cos());
    let r = 2.0f64.sqrt();
    let q1 = q5 * (r * 0.5).cos() + r * v5 * (r * 0.5).sin();
    assert!((out.x[0] - q1).abs() < 1e-5, "{} vs {q1}", out.x[0]);

    let t_star = (2.0f64 * 10.0 / 9.81).sqrt();
    let mut falling = Falling { g: 9.81, h0: 10.0, landed: false };
    let (out, samples) = run(&mut falling, &Inputs::constants(&[]), &verlet(1e-3, 3.0, 0.01));
    assert_eq!(out.events.len(), 1);
    // A constant acceleration is integrated exactly, so the landing time is located to event_tol.
    assert!(
        (out.events[0].time - t_star).abs() < 1e-8,
        "landed at {} instead of {t_star}",
        out.events[0].time
    );
    assert!(out.x[0].abs() < 1e-7, "{:?}", out.x);
    for (t, x) in samples.iter().filter(|(t, _)| *t < t_star) {
        assert!((x[0] - (10.0 - 0.5 * 9.81 * t * t)).abs() < 1e-9, "t = {t}");
    }
}

/// Verlet's step on the thesis' chain (models/chain.model, 20 elements, all links taut at the
/// pretensioned start): every interior velocity row of the Jacobian holds -2k/m on the diagonal
/// and k/m twice, so Gershgorin bounds omega^2 by 4k/m (a hand derivation; the chain's true fastest
/// mode is 2 sqrt(k/m), the same here) and the step taken is VERLET_SAFETY * 2/omega of it, below the 1e-4 s
/// asked for.
#[test]
fn verlet_caps_its_step_at_the_chains_stability_bound() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    let mut sys = system::Compiled::by_name("chain").expect("chain is compiled in");
    sys.set_param("n", None, 20.0).unwrap();
    let (k, m) = (2.6e9f64, 55.6f64);
    let bound = 2.0 / (4.0 * k / m).sqrt();
    let (out, _) = run(&mut sys, &Inputs::constants(&[]), &verlet(1e-4, 0.01, 0.001));
    let got = out.stability_bound.unwrap();
    assert!((got - bound).abs() < 1e-12 * bound, "bound {got} vs {bound}");
    let h = out.fixed_step.unwrap();
    assert!((h - afc::solve::VERLET_SAFETY * bound).abs() < 1e-15, "step {h}");
    assert_eq!(out.stats.steps, (0.01 / h).ceil() as u64);
    // A step below the cap is taken as asked.
    let (out, _) = run(&mut sys, &Inputs::constants(&[]), &verlet(1e-6, 0.001, 0.001));
    assert_eq!(out.fixed_step, Some(1e-6));
}

/// Verlet locates an event on a speed by its own shortened steps, so that the event is applied to
/// a state where its function was seen at or above zero, once per crossing. (On the CST conveyor
/// jam, locating on the step's Hermite cubic, whose end derivative Verlet takes at a predicted
/// speed, applied 3 events twice at the same time, and 287 events in all against 198 by shortened
/// steps and 208 with the adaptive method; this small case does not reproduce that, but checks
/// the count and the times.) The times are checked against RK4 at a fifth of the
/// smallest step, to within two Verlet steps plus Verlet's phase drift: its frequency is off by
/// `(h w0)^2/24` relative, which over ten periods of 1 s shifts a crossing by `10 (h w0)^2/24` s.
#[test]
fn verlet_applies_each_event_once() {
    // Lightly damped (zeta 0.02), the event fires once per period.
    let dir = tempfile::tempdir().unwrap();
    let w0 = 2.0 * std::f64::consts::PI;
    let watch = |dir: &Path| {
        let mut sys = load(dir, "damped", DAMPED);
        sys.set_param("zeta", None, 0.02).unwrap();
        sys.set_param("v_w", None, -0.25 * w0).unwrap();
        sys
    };
    let mut fine = watch(dir.path());
    let (reference, _) = run(&mut *fine, &Inputs::constants(&[]), &rk4(2e-4, 10.0, 0.01));
    let want: Vec<f64> = reference.events.iter().map(|e| e.time).collect();
    assert_eq!(want.len(), 10, "{want:?}");
    for h in [1e-3, 5e-3, 0.02] {
        let mut sys = watch(dir.path());
        let (out, _) = run(&mut *sys, &Inputs::constants(&[]), &verlet(h, 10.0, 0.01));
        let times: Vec<f64> = out.events.iter().map(|e| e.time).collect();
        assert_eq!(times.len(), 10, "h {h}: {times:?}");
        for (k, (t, w)) in times.iter().zip(&want).enumerate() {
            assert!(
                (t - w).abs() < 2.0 * h + 10.0 * (h * w0).powi(2) / 24.0,
                "h {h}: event {k} at {t}, RK4 {w}"
            );
        }
    }
}
