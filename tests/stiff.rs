//! Tests of the stiff integrator (`method = "rodas"`, src/solve/rodas.rs) and of its structured LU
//! (src/solve/sparse.rs). Each test names the independent result it checks against: an exact matrix
//! exponential, published reference values of Robertson's problem, analytic event times, a dense
//! LU with partial pivoting (nalgebra), and the tested explicit adaptive method on a real model.

use std::path::Path;

use afc::scenario::{load, prepare, Overrides};
use afc::solve::sparse::Lu;
use afc::solve::Inputs;
use afc::solve::{integrate, Adaptive, Method, Outcome, Settings};
use afc::system::{Compiled, System};

/// A test system given by closures: a right-hand side, a dense Jacobian, and optional events.
struct Test {
    n: usize,
    x0: Vec<f64>,
    f: fn(f64, &[f64], &[f64], &mut [f64]),
    jac: fn(f64, &[f64], &[f64], &mut [f64]),
    /// Discrete variables: for the thermostat, the heater mode.
    d: Vec<f64>,
    n_events: usize,
    g: fn(f64, &[f64], &[f64], &mut [f64]),
    apply: fn(usize, &mut [f64]),
}

fn no_g(_t: f64, _x: &[f64], _d: &[f64], _g: &mut [f64]) {}
fn no_apply(_k: usize, _d: &mut [f64]) {}

impl System for Test {
    fn name(&self) -> &str {
        "test"
    }
    fn n_states(&self) -> usize {
        self.n
    }
    fn state_names(&self) -> Vec<String> {
        (0..self.n).map(|i| format!("x{i}")).collect()
    }
    fn input_names(&self) -> Vec<String> {
        Vec::new()
    }
    fn input_units(&self) -> Vec<String> {
        Vec::new()
    }
    fn input_defaults(&self) -> Vec<f64> {
        Vec::new()
    }
    fn output_names(&self) -> Vec<String> {
        Vec::new()
    }
    fn output_units(&self) -> Vec<String> {
        Vec::new()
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
        x.copy_from_slice(&self.x0);
    }
    fn rhs(&self, t: f64, x: &[f64], _u: &[f64], dx: &mut [f64]) {
        (self.f)(t, x, &self.d, dx)
    }
    /// The full dense pattern.
    fn jacobian_pattern(&self) -> (Vec<usize>, Vec<usize>) {
        let n = self.n;
        ((0..=n).map(|r| r * n).collect(), (0..n * n).map(|k| k % n).collect())
    }
    fn jacobian(&self, t: f64, x: &[f64], _u: &[f64], values: &mut [f64]) {
        (self.jac)(t, x, &self.d, values)
    }
    fn outputs(&self, _t: f64, _x: &[f64], _u: &[f64], _y: &mut [f64]) {}
    fn init_events(&mut self, _t: f64, _x: &[f64], _u: &[f64]) {
        self.d.iter_mut().for_each(|v| *v = 1.0);
    }
    fn n_events(&self) -> usize {
        self.n_events
    }
    fn event_values(&self, t: f64, x: &[f64], _u: &[f64], g: &mut [f64]) {
        (self.g)(t, x, &self.d, g)
    }
    fn apply_event(&mut self, k: usize, _t: f64, _x: &[f64], _u: &[f64]) -> String {
        (self.apply)(k, &mut self.d);
        String::new()
    }
}

fn rodas(rtol: f64, atol: f64) -> Method {
    Method::Rodas(Adaptive { rtol, atol, ..Adaptive::default() })
}

fn run(sys: &mut dyn System, settings: &Settings) -> (Outcome, Vec<(f64, Vec<f64>)>) {
    let mut x0 = vec![0.0; sys.n_states()];
    sys.initial_state(&mut x0);
    let mut samples = Vec::new();
    let out = integrate(
        sys,
        &Inputs::new(Vec::new()),
        &x0,
        settings,
        &mut |_, t, x, _| samples.push((t, x.to_vec())),
        &mut |_| {},
    )
    .expect("the run succeeds");
    (out, samples)
}

// Linear systems x' = A (x - p(t)) + p'(t) with A = V diag(l1, l2) V^-1, V = [1 1; 1 -1], so that
// x(t) = e^(At) (x0 - p(0)) + p(t) exactly. The stiff case (l2 = -1000) is homogeneous (p = 0)
// with both modes excited; the forced case (p(t) = (cos t, sin 2t)) is non-stiff (l2 = -2), so
// that the time derivative df/dt enters every stage at full order. (A stiff forced problem, the
// Prothero-Robinson type, shows the order reduction every Rosenbrock method has there.)
#[derive(Clone, Copy)]
struct Lin {
    l1: f64,
    l2: f64,
    forced: bool,
}

const STIFF: Lin = Lin { l1: -1.0, l2: -1000.0, forced: false };
const FORCED: Lin = Lin { l1: -1.0, l2: -2.0, forced: true };

thread_local! {
    static LIN: std::cell::Cell<Lin> = const { std::cell::Cell::new(STIFF) };
}

fn lin() -> Lin {
    LIN.with(|c| c.get())
}

fn a_mat(l: Lin) -> [[f64; 2]; 2] {
    let (s, d) = (0.5 * (l.l1 + l.l2), 0.5 * (l.l1 - l.l2));
    [[s, d], [d, s]]
}

fn p_of(l: Lin, t: f64) -> ([f64; 2], [f64; 2]) {
    if l.forced {
        ([t.cos(), (2.0 * t).sin()], [-t.sin(), 2.0 * (2.0 * t).cos()])
    } else {
        ([0.0; 2], [0.0; 2])
    }
}

fn lin_f(t: f64, x: &[f64], _d: &[f64], dx: &mut [f64]) {
    let l = lin();
    let a = a_mat(l);
    let (p, dp) = p_of(l, t);
    for i in 0..2 {
        dx[i] = a[i][0] * (x[0] - p[0]) + a[i][1] * (x[1] - p[1]) + dp[i];
    }
}

fn lin_jac(_t: f64, _x: &[f64], _d: &[f64], j: &mut [f64]) {
    let a = a_mat(lin());
    j.copy_from_slice(&[a[0][0], a[0][1], a[1][0], a[1][1]]);
}

fn lin_exact(l: Lin, t: f64, x0: [f64; 2]) -> [f64; 2] {
    // e^(At) = V diag(e^(l1 t), e^(l2 t)) V^-1, V^-1 = V / 2.
    let (e1, e2) = ((l.l1 * t).exp(), (l.l2 * t).exp());
    let (p0, _) = p_of(l, 0.0);
    let (p, _) = p_of(l, t);
    let w = [x0[0] - p0[0], x0[1] - p0[1]];
    let (a, b) = (0.5 * (w[0] + w[1]), 0.5 * (w[0] - w[1]));
    [a * e1 + b * e2 + p[0], a * e1 - b * e2 + p[1]]
}

fn lin_system(x0: [f64; 2]) -> Test {
    Test { n: 2, x0: x0.to_vec(), f: lin_f, jac: lin_jac, d: vec![], n_events: 0, g: no_g, apply: no_apply }
}

/// The errors at t = 1 with fixed steps h (tolerances too loose to reject; initial and largest
/// step h) and the observed orders log2(e(h) / e(h/2)).
fn fixed_step_orders(l: Lin, x0: [f64; 2], hs: &[f64]) -> (Vec<f64>, Vec<f64>) {
    LIN.with(|c| c.set(l));
    let exact = lin_exact(l, 1.0, x0);
    let mut errs = Vec::new();
    for &h in hs {
        let mut sys = lin_system(x0);
        let m = Method::Rodas(Adaptive {
            rtol: 1e6,
            atol: 1e6,
            max_step: h,
            initial_step: Some(h),
            nominal: Vec::new(),
        });
        let (out, _) = run(&mut sys, &Settings::new(m, 1.0, 1.0));
        assert_eq!(out.stats.rejected, 0);
        assert_eq!(out.stats.steps, (1.0 / h).round() as u64);
        errs.push((out.x[0] - exact[0]).abs().max((out.x[1] - exact[1]).abs()));
    }
    let orders = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    (errs, orders)
}

/// RODAS is of order 4: on the stiff system (h |l2| = 12.5 ... 100, the fast mode damped by the
/// L-stable method) and on the forced one the error falls by about 2^4 per halving of h.
#[test]
fn order_four_on_linear_systems() {
    for (name, l, hs) in
        [("stiff", STIFF, [0.1, 0.05, 0.025, 0.0125]), ("forced", FORCED, [0.2, 0.1, 0.05, 0.025])]
    {
        let (errs, orders) = fixed_step_orders(l, [2.0, -1.0], &hs);
        eprintln!("{name}: errors {errs:?}, observed orders {orders:?}");
        assert!(orders.iter().all(|&p| p > 3.6 && p < 4.6), "{name}: orders {orders:?}");
    }
}

/// With error control the global error follows the tolerance, and on the stiff system the work
/// is far below the explicit stability limit (|h l2| < 3.3 means at least 1500 steps over 5 s).
#[test]
fn error_control_on_the_stiff_linear_system() {
    let x0 = [2.0, -1.0];
    LIN.with(|c| c.set(STIFF));
    for rtol in [1e-4, 1e-6, 1e-8] {
        let mut sys = lin_system(x0);
        let (out, samples) = run(&mut sys, &Settings::new(rodas(rtol, rtol), 5.0, 0.1));
        let err = samples.iter().map(|(t, x)| {
            let e = lin_exact(STIFF, *t, x0);
            (x[0] - e[0]).abs().max((x[1] - e[1]).abs())
        });
        let err = err.fold(0.0, f64::max);
        eprintln!(
            "rtol {rtol:e}: max error {err:e} in {} steps ({} rejected), {} LU",
            out.stats.steps, out.stats.rejected, out.stats.lu_factorisations
        );
        assert!(err < 30.0 * rtol, "rtol {rtol}: error {err}");
        assert!(out.stats.steps < 500, "{} steps", out.stats.steps);
        assert_eq!(out.stats.jac_evals, out.stats.steps, "one Jacobian per accepted step");
    }
}

fn rober_f(_t: f64, y: &[f64], _d: &[f64], dy: &mut [f64]) {
    dy[0] = -0.04 * y[0] + 1e4 * y[1] * y[2];
    dy[1] = 0.04 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] * y[1];
    dy[2] = 3e7 * y[1] * y[1];
}

fn rober_jac(_t: f64, y: &[f64], _d: &[f64], j: &mut [f64]) {
    j.copy_from_slice(&[
        -0.04,
        1e4 * y[2],
        1e4 * y[1],
        0.04,
        -1e4 * y[2] - 6e7 * y[1],
        -1e4 * y[1],
        0.0,
        6e7 * y[1],
        0.0,
    ]);
}

/// Robertson's chemical kinetics (stiffness ratio about 1e11) to t = 40 against the published
/// reference values (Hindmarsh's LSODE demonstration problem and Hairer and Wanner's test set):
/// y = (0.7158270687, 9.185534765e-6, 0.2841637458).
#[test]
fn robertson_against_the_published_reference() {
    let mut sys = Test {
        n: 3,
        x0: vec![1.0, 0.0, 0.0],
        f: rober_f,
        jac: rober_jac,
        d: vec![],
        n_events: 0,
        g: no_g,
        apply: no_apply,
    };
    let (out, _) = run(&mut sys, &Settings::new(rodas(1e-8, 1e-14), 40.0, 40.0));
    let reference = [0.715_827_068_7, 9.185_534_765e-6, 0.284_163_745_8];
    for (i, &r) in reference.iter().enumerate() {
        let rel = (out.x[i] - r).abs() / r;
        assert!(rel < 1e-6, "y{} = {} against {r}: relative error {rel:e}", i + 1, out.x[i]);
    }
    eprintln!(
        "Robertson: {} steps, {} rejected, {} rhs",
        out.stats.steps, out.stats.rejected, out.stats.rhs_evals
    );
    assert!(out.stats.steps < 1000, "{} steps", out.stats.steps);
}

// A thermostat with a stiff sensor: the temperature x heats towards 1 while the heater is on
// (d = 1) and cools towards 0 while off, x' = d - x; the sensor s follows with a time constant of
// 1e-4 s, s' = 1e4 (x - s). The heater turns off when s reaches 0.8 (event 0) and on when s falls to
// 0.2 (event 1). Without the sensor the switching times are ln 5, then every ln 4. With it, once
// its transient has died out, s = x - tau x' to first order in tau = 1e-4 s: heating from 0 (x' =
// 1 - x) the first switch is at x = 0.8 + 0.2 tau, t = ln 5 + tau; cooling (x' = -x) the next at
// x = 0.2 - 0.2 tau, after ln((0.8 + 0.2 tau)/(0.2 - 0.2 tau)) = ln 4 + 1.25 tau, and every later
// half cycle takes the same by symmetry. The neglected terms are O(tau^2) = 1e-8 s.
fn thermo_f(_t: f64, x: &[f64], d: &[f64], dx: &mut [f64]) {
    dx[0] = d[0] - x[0];
    dx[1] = 1e4 * (x[0] - x[1]);
}

fn thermo_jac(_t: f64, _x: &[f64], _d: &[f64], j: &mut [f64]) {
    j.copy_from_slice(&[-1.0, 0.0, 1e4, -1e4]);
}

fn thermo_g(_t: f64, x: &[f64], d: &[f64], g: &mut [f64]) {
    // Each event only while it can switch, so that the other one does not fire twice.
    g[0] = if d[0] == 1.0 { x[1] - 0.8 } else { -1.0 };
    g[1] = if d[0] == 0.0 { 0.2 - x[1] } else { -1.0 };
}

fn thermo_apply(k: usize, d: &mut [f64]) {
    d[0] = if k == 0 { 0.0 } else { 1.0 };
}

#[test]
fn events_at_the_analytic_switching_times() {
    let mut sys = Test {
        n: 2,
        x0: vec![0.0, 0.0],
        f: thermo_f,
        jac: thermo_jac,
        d: vec![1.0],
        n_events: 2,
        g: thermo_g,
        apply: thermo_apply,
    };
    let (out, _) = run(&mut sys, &Settings::new(rodas(1e-9, 1e-12), 6.0, 0.01));
    let tau = 1e-4;
    let expected: Vec<f64> = (0..4).map(|k| 5f64.ln() + tau + k as f64 * (4f64.ln() + 1.25 * tau)).collect();
    let times: Vec<f64> = out.events.iter().map(|e| e.time).collect();
    let kinds: Vec<usize> = out.events.iter().map(|e| e.index).collect();
    assert_eq!(kinds, vec![0, 1, 0, 1], "alternating switches: {times:?}");
    for (k, (t, te)) in times.iter().zip(&expected).enumerate() {
        assert!((t - te).abs() < 2e-6, "switch {k} at {t}, expected {te}");
    }
}

/// The structured LU (RCM band plus border) on the coupled conveyor's own Jacobian pattern at a
/// reduced chain (chain.n = 40), with random values, against nalgebra's dense LU with partial
/// pivoting: the same solution to round-off.
#[test]
fn structured_lu_matches_a_dense_solve_on_the_conveyor_pattern() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    let mut sys = Compiled::by_name("afc_fluid_coupling").expect("the conveyor is compiled in");
    sys.set_param("chain.n", None, 40.0).unwrap();
    let n = sys.n_states();
    let (rp, ci) = sys.jacobian_pattern();
    let mut lu = Lu::analyse_with(n, &rp, &ci, 0);
    let shape = lu.describe();
    eprintln!("{n} states, {} entries: {shape}", ci.len());
    assert!(shape.starts_with("band"), "the structured path is taken: {shape}");
    let mut seed = 12345u64;
    let mut rnd = move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for (trial, c) in [0.5, 3.0, 1e4].into_iter().enumerate() {
        let vals: Vec<f64> = ci.iter().map(|_| rnd()).collect();
        let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
        for r in 0..n {
            for p in rp[r]..rp[r + 1] {
                dense[(r, ci[p])] -= vals[p];
            }
            dense[(r, r)] += c;
        }
        let b: Vec<f64> = (0..n).map(|_| rnd()).collect();
        let reference = dense
            .clone()
            .lu()
            .solve(&nalgebra::DVector::from_vec(b.clone()))
            .expect("the random matrix is regular");
        lu.factor(c, &vals).expect("regular");
        let mut x = b.clone();
        lu.solve(&mut x);
        let scale = reference.amax();
        let diff = (0..n).map(|i| (x[i] - reference[i]).abs()).fold(0.0, f64::max);
        eprintln!("trial {trial}, c = {c}: max difference {diff:e} (solution size {scale:e})");
        assert!(diff <= 1e-8 * scale.max(1.0), "trial {trial}: difference {diff}");
        // Refactoring with new values reuses the analysis.
        let r = &dense * nalgebra::DVector::from_vec(x.clone()) - nalgebra::DVector::from_vec(b);
        assert!(r.amax() < 1e-8 * scale.max(1.0), "residual {}", r.amax());
    }
}

/// A real model with the generated sparse Jacobian: the fluid coupling bench's start-up (motor,
/// coupling filling from 5 s), stiff method against the tested explicit adaptive method at tight
/// tolerance: the recorded outputs agree.
#[test]
fn fc_bench_start_up_agrees_with_the_adaptive_method() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fc_bench_startup.toml");
    let run_with = |m: Method| {
        let (file, source) = load(&path).unwrap();
        let mut p = prepare(file, source, Overrides { t_end: Some(8.0), ..Overrides::default() }).unwrap();
        p.settings.method = m;
        p.settings.record_interval = 0.01;
        let names = p.system.output_names();
        let mut rows = Vec::new();
        let x0 = p.x0.clone();
        let out = integrate(
            p.system.as_mut(),
            &p.inputs,
            &x0,
            &p.settings,
            &mut |s, t, x, u| {
                let mut y = vec![0.0; s.output_names().len()];
                s.outputs(t, x, u, &mut y);
                rows.push((t, y));
            },
            &mut |_| {},
        )
        .unwrap();
        (out, rows, names)
    };
    let (oa, ra, names) =
        run_with(Method::Adaptive(Adaptive { rtol: 1e-9, atol: 1e-9, ..Adaptive::default() }));
    let (os, rs, _) = run_with(rodas(1e-6, 1e-6));
    let (_, rs_loose, _) = run_with(rodas(1e-4, 1e-4));
    eprintln!(
        "fc_bench 8 s: adaptive {} steps {} rhs; rodas {} steps ({} rejected) {} rhs {} Jacobians",
        oa.stats.steps,
        oa.stats.rhs_evals,
        os.stats.steps,
        os.stats.rejected,
        os.stats.rhs_evals,
        os.stats.jac_evals
    );
    assert_eq!(ra.len(), rs.len());
    // Tolerance: 5e-5 of each signal's peak, 50 times rodas' rtol. The reference (rtol 1e-9) is
    // exact by comparison, so the difference is rodas' global error, rtol times the problem's error
    // amplification C (the local errors the controller holds to rtol, carried through the
    // start-up's lightly damped electrical modes); measured, C is 0.2 (w_s) to 17 (T_e, whose 50 Hz
    // switch-on oscillation of 1.9e4 N m carries the most error), so 50 leaves a factor 3. The same
    // run at rtol 1e-4 fails it (global errors near 1e-3 of the peak), which the bound used
    // before, 2e-3 of the peak, let pass.
    let worst = |rows: &[(f64, Vec<f64>)], name: &str| {
        let c = names.iter().position(|n| n == name).unwrap();
        let peak = ra.iter().map(|(_, y)| y[c].abs()).fold(0.0, f64::max);
        let diff = ra.iter().zip(rows).map(|((_, a), (_, b))| (a[c] - b[c]).abs()).fold(0.0, f64::max);
        diff / peak
    };
    let mut loose_fails = false;
    for name in ["w_m", "w_s", "T_e", "i_s"] {
        let (rel, rel_loose) = (worst(&rs, name), worst(&rs_loose, name));
        eprintln!("{name}: max difference {rel:e} of the peak (rtol 1e-4: {rel_loose:e})");
        assert!(rel < 5e-5, "{name}: difference {rel} of the peak");
        loose_fails |= rel_loose >= 5e-5;
    }
    assert!(loose_fails, "rodas at rtol 1e-4 passes the bound: it does not tell the tolerances apart");
}

/// A border column acting on one state of a long, strongly diagonal band: `B^-1 C` decays by a
/// factor of about 1e-3 per state and would run into subnormal numbers after about a hundred
/// states, which the LU sets to zero (src/solve/sparse.rs, `TINY` and `Z_REL`). The solution still
/// agrees with a dense LU with partial pivoting (nalgebra) to rounding, whichever way the border
/// couples in, and holds no subnormal numbers.
#[test]
fn decaying_border_columns_match_the_dense_lu() {
    let n: usize = 600;
    // State 0 is the border: its row and column are full in the pattern, but only a few values are
    // nonzero. The others form a tridiagonal band 1..n.
    let mut rp = vec![0usize];
    let mut ci = Vec::new();
    for r in 0..n {
        if r == 0 {
            ci.extend(0..n);
        } else {
            ci.push(0);
            for c in r.saturating_sub(1).max(1)..(r + 2).min(n) {
                ci.push(c);
            }
        }
        rp.push(ci.len());
    }
    let mut lu = Lu::analyse_with(n, &rp, &ci, 0);
    let shape = lu.describe();
    assert!(
        shape.starts_with("band") && shape.contains("border"),
        "the structured path with a border is taken: {shape}"
    );
    let c = 1e3;
    for coupled in [1usize, 300, 599] {
        let mut vals = vec![0.0; ci.len()];
        for r in 0..n {
            for p in rp[r]..rp[r + 1] {
                let col = ci[p];
                vals[p] = if r == 0 {
                    if col == coupled {
                        2.0
                    } else if col == 0 {
                        -5.0
                    } else {
                        0.0
                    }
                } else if col == 0 {
                    if r == coupled {
                        3.0
                    } else {
                        0.0
                    }
                } else if col != r {
                    1.0 + 0.1 * ((r + col) % 7) as f64
                } else {
                    0.0
                };
            }
        }
        let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
        for r in 0..n {
            for p in rp[r]..rp[r + 1] {
                dense[(r, ci[p])] -= vals[p];
            }
            dense[(r, r)] += c;
        }
        let b: Vec<f64> = (0..n).map(|i| 1.0 + (i % 5) as f64).collect();
        let reference = dense.clone().lu().solve(&nalgebra::DVector::from_vec(b.clone())).expect("regular");
        lu.factor(c, &vals).expect("regular");
        let mut x = b.clone();
        lu.solve(&mut x);
        let diff = (0..n).map(|i| (x[i] - reference[i]).abs()).fold(0.0, f64::max);
        eprintln!("border coupled to state {coupled}: max difference {diff:e}");
        assert!(diff <= 1e-15 * reference.amax() * 10.0, "coupled to {coupled}: difference {diff}");
        assert!(x.iter().all(|v| !v.is_subnormal()), "no subnormal values in the solution");
        // A right-hand side with only the border entry: the solution decays away from the coupled
        // state as the border column does, and is still exact.
        let mut e0 = vec![0.0; n];
        e0[0] = 1.0;
        let reference = dense.clone().lu().solve(&nalgebra::DVector::from_vec(e0.clone())).expect("regular");
        lu.solve(&mut e0);
        let diff = (0..n).map(|i| (e0[i] - reference[i]).abs()).fold(0.0, f64::max);
        assert!(
            diff <= 1e-15 * reference.amax() * 10.0,
            "unit border rhs, coupled to {coupled}: difference {diff}"
        );
        assert!(e0.iter().all(|v| !v.is_subnormal()), "no subnormal values in the unit solution");
    }
}
