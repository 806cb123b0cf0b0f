//! Physics of the CST drive (docs/physics.md §2, §5, §6, §10) on the compiled models `cst_clutch`,
//! `cst_controller`, `cst_drive` and `cst_bench`: short runs with a fixed-step RK4 and event location
//! by bisection (the scheme of docs/language.md §12), each checked against a result that does not come
//! from the model files: the hand-derived mass matrix of docs/physics.md §5 and the planetary gear statics
//! (ring held: output at w_1/30, ring torque 3/4 of the output torque), a power balance, the
//! behaviours the thesis describes for the decoupled CST drive (§7.2, Figs. 7.5, 7.7, 7.9), Algorithm 1
//! and the latched, shared safety switch.
//!
//! To keep the runs short, every load case starts from a settled running state computed once here
//! (motor switched on at speed, reference already at 5.2 rad/s, no load, 2 s at a step of 1e-4 s) and
//! applies its load at t = 0 of the event run, which uses a step of 5e-5 s (the scenarios use the
//! thesis' 1e-5 s; the stiffest mode of the bench, both regularised stick phases at once, is about
//! -1.2e4 1/s, so lambda*h = 0.6 here).

mod common;

use common::*;
use generated::Model;

// Data of docs/physics.md / the thesis, written out again here so that the checks do not read the model files.
const T_FL: f64 = 5122.0; // motor full-load torque, N m
const W_FL: f64 = 156.0; // full-load speed, rad/s
const I_FL: f64 = 162.3; // full-load current, A (Table C.2)
const ETA: f64 = 0.95; // eta_cst [A], as the gearbox
/// Per unit of drive torque at the sprocket, T_FL*N*eta_gb (the base of the fc_bench and cst_bench loads).
const T_PU: f64 = T_FL * 30.14 * 0.95;
const W_REF: f64 = 5.2; // reference output speed, rad/s
const DW_CRIT: f64 = 1.0; // critical speed error, rad/s
/// CST inertias [T] and the reduction ratio; radii sun : planet : ring : carrier = 1 : 1 : 3 : 2.
const J_M: f64 = 37.10;
const J: [f64; 5] = [1.95, 0.83, 1.57, 18.0, 14.0];
const N_12: f64 = 7.5;
/// This file's choices that the checks need (cst_clutch.model, cst_controller.model, cst_bench.model).
const K_T: f64 = 8500.0;
const U_MAX: f64 = 27.5;
const B_CL: f64 = 4e6;

/// The chain share of the bench (fc_bench's arithmetic): 1/3 of 183 kg/m over 2*263 + 2*1.02 m at PCD/2.
fn j_chain() -> f64 {
    183.0 * (2.0 * 263.0 + 2.0 * 1.02) * (0.648f64 / 2.0).powi(2) / 3.0
}

/// docs/physics.md §5's hand-derived mass matrix in (w_1, w_r), with the motor rotor on the input shaft and
/// J_5' = J_5 + the inertia rigid with the output.
fn mass_matrix(j_on_output: f64) -> [[f64; 2]; 2] {
    let [j1, j2, j3, j4, j5] = J;
    let j5p = j5 + j_on_output;
    let m11 = J_M + j1 + (j2 + j3 / 4.0 + j5p / 16.0) / (N_12 * N_12);
    let m22 = j4 + 9.0 * j3 / 4.0 + 9.0 * j5p / 16.0;
    let m12 = (3.0 * j3 / 4.0 - 3.0 * j5p / 16.0) / N_12;
    [[m11, m12], [m12, m22]]
}

fn b_c() -> f64 {
    (1.0 - ETA) * T_FL / W_FL
}

/// An applied event: its index and time.
#[derive(Clone, Debug)]
struct Fired {
    k: usize,
    t: f64,
}

/// What [`simulate`] calls after every step with the model, the time and the state.
type Observer<'a> = dyn FnMut(&dyn Model, f64, &[f64]) + 'a;

/// Fixed-step RK4 from `t0` over `t_span` with event location by bisection on the step length (as in
/// tests/discrete.rs): events whose functions cross from below zero to zero or above are applied at
/// the located time, then events lifted by the new discrete values at the same instant. `observe` sees
/// every step end (and every event point). The model's discrete variables must already be initialised
/// (`init_events`) by the caller, so that a run can continue from a settled state.
fn simulate(
    m: &mut dyn Model,
    x: &mut Vec<f64>,
    t0: f64,
    t_span: f64,
    h: f64,
    u: &dyn Fn(f64) -> Vec<f64>,
    observe: &mut Observer<'_>,
) -> Vec<Fired> {
    let ne = m.n_events();
    let g_at = |m: &dyn Model, t: f64, x: &[f64]| {
        let mut g = vec![0.0; ne];
        m.event_values(t, x, &u(t), &mut g);
        g
    };
    let crossed = |g0: &[f64], g: &[f64]| (0..ne).any(|k| g0[k] < 0.0 && g[k] >= 0.0);
    let mut log = Vec::new();
    let mut t = t0;
    let t_end = t0 + t_span;
    let mut g0 = g_at(m, t, x);
    observe(m, t, x);
    while t < t_end - 1e-12 {
        let step = h.min(t_end - t);
        let x1 = rk4_step(m, t, x, u, step);
        let g1 = g_at(m, t + step, &x1);
        if !crossed(&g0, &g1) {
            t += step;
            *x = x1;
            g0 = g1;
            observe(m, t, x);
            continue;
        }
        let (mut lo, mut hi) = (0.0, step);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            let xm = rk4_step(m, t, x, u, mid);
            if crossed(&g0, &g_at(m, t + mid, &xm)) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let te = t + hi;
        let xe = rk4_step(m, t, x, u, hi);
        let mut before = g0.clone();
        let mut now = g_at(m, te, &xe);
        for _ in 0..10 {
            let fire: Vec<usize> = (0..ne).filter(|&k| before[k] < 0.0 && now[k] >= 0.0).collect();
            if fire.is_empty() {
                break;
            }
            for k in fire {
                m.apply_event(k, te, &xe, &u(te));
                log.push(Fired { k, t: te });
            }
            before = now;
            now = g_at(m, te, &xe);
        }
        t = te;
        *x = xe;
        g0 = now;
        observe(m, t, x);
    }
    log
}

fn trip_event(m: &dyn Model) -> usize {
    m.events().iter().position(|e| e.contains("when w_ref - w_o > dw_crit")).expect("the safety switch event")
}

/// The bench running at no load with the reference at 5.2 rad/s: the motor switched on at speed
/// (fluxes zero, a direct-on-line switch-on at 157 rad/s), the ring turning at the speed that puts the
/// output at the reference, clutch open; 2 s at a step of 1e-4 s let the motor's switch-on transient
/// decay. Returns the model (discrete variables initialised) and the state.
fn settled_bench() -> (Box<dyn Model>, Vec<f64>) {
    let mut m = model("cst_bench");
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    let w_1 = 157.0;
    x[state(m.as_ref(), "drive.motor.w_m")] = w_1;
    x[state(m.as_ref(), "drive.cst.w_r")] = (w_1 / 30.0 - W_REF) / 0.75;
    let u = inputs(m.as_ref(), &[("w_ref", W_REF), ("T_load", 0.0)]);
    m.init_events(0.0, &x, &u);
    let log = simulate(m.as_mut(), &mut x, 0.0, 2.0, 1e-4, &|_| u.clone(), &mut |_, _, _| {});
    assert!(log.is_empty(), "no event while settling: {log:?}");
    (m, x)
}

/// A run's samples of named outputs, one row per step end.
struct Trace {
    names: Vec<&'static str>,
    rows: Vec<(f64, Vec<f64>)>,
}

impl Trace {
    fn new(names: &[&'static str]) -> Trace {
        Trace { names: names.to_vec(), rows: Vec::new() }
    }
    fn col(&self, name: &str) -> usize {
        self.names.iter().position(|n| *n == name).unwrap_or_else(|| panic!("not traced: {name}"))
    }
    /// The value of `name` at the first sample at or after `t`.
    fn at(&self, name: &str, t: f64) -> f64 {
        let c = self.col(name);
        let last = self.rows.last().expect("samples");
        if t > last.0 && t - last.0 < 1e-3 {
            return last.1[c]; // the run's end, between two samples
        }
        self.rows.iter().find(|(tt, _)| *tt >= t - 1e-9).map(|(_, v)| v[c]).expect("sample in range")
    }
    fn max_over(&self, name: &str, t0: f64, t1: f64) -> (f64, f64) {
        let c = self.col(name);
        self.rows
            .iter()
            .filter(|(t, _)| *t >= t0 && *t <= t1)
            .map(|(t, v)| (v[c], *t))
            .fold((f64::MIN, 0.0), |a, b| if b.0 > a.0 { b } else { a })
    }
    fn min_over(&self, name: &str, t0: f64, t1: f64) -> (f64, f64) {
        let c = self.col(name);
        self.rows
            .iter()
            .filter(|(t, _)| *t >= t0 && *t <= t1)
            .map(|(t, v)| (v[c], *t))
            .fold((f64::MAX, 0.0), |a, b| if b.0 < a.0 { b } else { a })
    }
    /// The first sample time at or after `t0` where `pred` holds.
    fn first(&self, name: &str, t0: f64, pred: impl Fn(f64) -> bool) -> Option<f64> {
        let c = self.col(name);
        self.rows.iter().find(|(t, v)| *t >= t0 && pred(v[c])).map(|(t, _)| *t)
    }
}

const TRACED: [&str; 14] = [
    "T_e",
    "i_s",
    "w_m",
    "w_r",
    "w_o",
    "w_s",
    "T_clutch",
    "T_hyd",
    "u",
    "err",
    "tripped",
    "saturated",
    "stuck",
    "T_sp",
];

/// Runs the settled bench for `t_span` with the load schedule `load(t)` from t = 0, tracing outputs.
fn run_load(load: impl Fn(f64) -> f64, t_span: f64) -> (Trace, Vec<Fired>, usize) {
    let (mut m, mut x) = settled_bench();
    let trip = trip_event(m.as_ref());
    let (iw, il) = (input(m.as_ref(), "w_ref"), input(m.as_ref(), "T_load"));
    let base = inputs(m.as_ref(), &[]);
    let u = move |t: f64| {
        let mut u = base.clone();
        u[iw] = W_REF;
        u[il] = load(t);
        u
    };
    let mut trace = Trace::new(&TRACED);
    let mut k = 0usize;
    let log = simulate(m.as_mut(), &mut x, 0.0, t_span, 5e-5, &u, &mut |m, t, x| {
        k += 1;
        if k % 4 == 1 {
            let y = outputs(m, t, x, &u(t));
            trace.rows.push((t, TRACED.iter().map(|n| y(n)).collect()));
        }
    });
    (trace, log, trip)
}

/// Independent result: docs/physics.md §5's hand-derived mass matrix (radii 1 : 1 : 3 : 2) with the motor rotor
/// counted once and the sprocket share (and the bench's chain share) on the output, and the generalized
/// forces Q_1 = T_e - T_o/30 - b_c w_1, Q_r = 3/4 T_o - T_clutch. With the motor unexcited (fluxes
/// zero, T_e = 0), a clutch slipping at its capacity and a known load, M * der(w) must equal Q.
#[test]
fn mass_matrix_and_generalized_forces_are_model_md() {
    let b_c = b_c();
    for (name, prefix, j_out) in [("cst_drive", "", 91.0), ("cst_bench", "drive.", 91.0 + j_chain())] {
        let m = model(name);
        let mm = mass_matrix(j_out);
        let (w1, wr, tr) = (
            state(m.as_ref(), &format!("{prefix}motor.w_m")),
            state(m.as_ref(), &format!("{prefix}cst.w_r")),
            state(m.as_ref(), &format!("{prefix}clutch.T_r")),
        );
        println!("{name}: M_11 {:.4}, M_22 {:.4}, M_12 {:.4} kg m2 (J_5' = {:.1}), ring inertia det/M_11 = {:.2} kg m2", mm[0][0], mm[1][1], mm[0][1], J[4] + j_out, (mm[0][0] * mm[1][1] - mm[0][1] * mm[0][1]) / mm[0][0]);
        for (w_1, w_r, t_r, load) in
            [(150.0, 0.5, 0.0, 0.0), (150.0, 0.5, 2e5, 0.0), (120.0, 1.0, 0.0, 1e5), (157.0, 2.0, 5e4, 2.5e5)]
        {
            let mut x = vec![0.0; m.n_states()];
            m.initial_state(&mut x);
            x[w1] = w_1;
            x[wr] = w_r;
            x[tr] = t_r;
            let u = inputs(m.as_ref(), &[("T_load", load), ("w_ref", 0.0)]);
            let mut dx = vec![0.0; m.n_states()];
            m.rhs(0.0, &x, &u, &mut dx);
            let y = outputs(m.as_ref(), 0.0, &x, &u);
            assert_eq!(y("T_e"), 0.0);
            assert!(
                close(y("T_clutch"), t_r, 1e-12, 0.0),
                "{name}: slipping clutch torque {} vs capacity {t_r}",
                y("T_clutch")
            );
            assert!(close(y("w_o"), w_1 / 30.0 - 0.75 * w_r, 1e-12, 1e-12), "{name}: w_o {}", y("w_o"));
            let q = [-load / 30.0 - b_c * w_1, 0.75 * load - t_r];
            for r in 0..2 {
                let lhs = mm[r][0] * dx[w1] + mm[r][1] * dx[wr];
                assert!(close(lhs, q[r], 1e-9, 1e-6), "{name}: row {r}: M der(w) = {lhs}, Q = {}", q[r]);
            }
        }
        // The clutch: a positive capacity never drives the ring (T_clutch*w_r >= 0), never exceeds the
        // capacity, and a negative T_r (never reached from u >= 0) gives no torque.
        let mut rng = Rng::new(5);
        for _ in 0..200 {
            let mut x = vec![0.0; m.n_states()];
            m.initial_state(&mut x);
            x[w1] = rng.range(0.0, 160.0);
            x[wr] = rng.range(-0.2, 0.2);
            x[tr] = rng.range(-1e4, 3e5);
            let y = outputs(m.as_ref(), 0.0, &x, &inputs(m.as_ref(), &[]));
            let tc = y("T_clutch");
            assert!(
                tc * x[wr] >= 0.0 && tc.abs() <= x[tr].max(0.0),
                "{name}: T_clutch {tc} at w_r {}, T_r {}",
                x[wr],
                x[tr]
            );
            if x[tr].max(0.0) > (B_CL * x[wr]).abs() {
                assert!(close(tc, B_CL * x[wr], 1e-12, 0.0) && y("stuck") == 1.0, "stick phase");
            }
        }
    }
}

/// Independent result: the power balance of the drive's mechanics with docs/physics.md's mass matrix. At
/// random states and inputs the air-gap power T_e*w_1 goes into the kinetic energy w.M.der(w), the CST
/// loss b_c*w_1^2, the clutch T_clutch*w_r and the load T_sp*w_s.
#[test]
fn bench_mechanical_power_balances() {
    let m = model("cst_bench");
    let mm = mass_matrix(91.0 + j_chain());
    let (w1, wr) = (state(m.as_ref(), "drive.motor.w_m"), state(m.as_ref(), "drive.cst.w_r"));
    let mut rng = Rng::new(31);
    for _ in 0..200 {
        let mut x = vec![0.0; m.n_states()];
        m.initial_state(&mut x);
        for v in x.iter_mut() {
            *v = rng.range(-1.5, 1.5);
        }
        x[w1] = rng.range(0.0, 165.0);
        x[wr] = rng.range(-1.0, 7.0);
        x[state(m.as_ref(), "drive.clutch.T_r")] = rng.range(0.0, 2.5e5);
        let u = inputs(
            m.as_ref(),
            &[
                ("V", rng.range(0.0, 3600.0)),
                ("w_ref", rng.range(0.0, 6.0)),
                ("T_load", rng.range(0.0, 3.0) * T_PU),
            ],
        );
        let t = rng.range(0.0, 30.0);
        let mut dx = vec![0.0; m.n_states()];
        m.rhs(t, &x, &u, &mut dx);
        let y = outputs(m.as_ref(), t, &x, &u);
        let (a, b) = (x[w1], x[wr]);
        let p_in = y("T_e") * a;
        let dke = a * (mm[0][0] * dx[w1] + mm[0][1] * dx[wr]) + b * (mm[1][0] * dx[w1] + mm[1][1] * dx[wr]);
        let p_out = b_c() * a * a + y("T_clutch") * b + y("T_sp") * y("w_s");
        let scale = p_in.abs().max(dke.abs()).max(p_out.abs()).max(1.0);
        assert!(
            close(p_in, dke + p_out, 1e-9, 1e-9 * scale),
            "T_e w_1 {p_in} vs dKE/dt + losses + load {}",
            dke + p_out
        );
        assert!(close(y("w_s"), a / 30.0 - 0.75 * b, 1e-12, 1e-12));
    }
}

/// Independent result: the statics of the planetary with the ring held (docs/physics.md §5): the output turns
/// at w_1/30, the ring carries 3/4 of the output torque and the motor T_o/30 plus the CST loss. The
/// controller is held in saturation (reference 5.6 rad/s, above the speed the motor can give the
/// output but within dw_crit of it, and the integrator started beyond u_max/Ki), so the clutch capacity
/// is K_t*u_max, far above what holding 1 p.u. needs; the ring is held by the regularised stick phase,
/// whose creep is T_clutch/b_cl.
#[test]
fn ring_held_output_turns_at_w1_over_30() {
    let mut m = model("cst_bench");
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    x[state(m.as_ref(), "drive.motor.w_m")] = 154.5;
    x[state(m.as_ref(), "drive.clutch.T_r")] = K_T * U_MAX;
    x[state(m.as_ref(), "drive.ctrl.z")] = 2.0 * U_MAX / 20.0;
    let load = T_PU;
    let u = inputs(m.as_ref(), &[("w_ref", 5.6), ("T_load", load)]);
    m.init_events(0.0, &x, &u);
    let log = simulate(m.as_mut(), &mut x, 0.0, 1.5, 1e-4, &|_| u.clone(), &mut |_, _, _| {});
    assert!(log.is_empty(), "no trip: {log:?}");
    let y = outputs(m.as_ref(), 1.5, &x, &u);
    let w_1 = y("w_m");
    let creep = y("T_clutch") / B_CL;
    println!(
        "ring held at 1 p.u.: w_1 {w_1:.4} rad/s, w_1/30 {:.5}, w_o {:.5} rad/s, ring creep {:.5} rad/s; T_clutch {:.1} N m (3/4 T_o = {:.1}), \
         capacity {:.1} N m; T_e {:.2} N m (T_o/30 + b_c w_1 = {:.2}); i_s {:.2} A; u {:.2} V",
        w_1 / 30.0,
        y("w_o"),
        y("w_r"),
        y("T_clutch"),
        0.75 * load,
        y("T_hyd"),
        y("T_e"),
        load / 30.0 + b_c() * w_1,
        y("i_s"),
        y("u")
    );
    assert_eq!(y("stuck"), 1.0, "the clutch holds the ring");
    assert_eq!(y("saturated"), 1.0, "the controller is saturated");
    assert!(close(y("T_hyd"), K_T * U_MAX, 1e-6, 0.0), "capacity {}", y("T_hyd"));
    assert!(close(y("w_r"), creep, 1e-9, 1e-9) && creep < 0.03, "ring creep {}", y("w_r"));
    assert!(close(y("w_o"), w_1 / 30.0 - 0.75 * creep, 1e-12, 1e-12));
    assert!((y("w_o") - w_1 / 30.0).abs() < 0.025, "output {} vs w_1/30 {}", y("w_o"), w_1 / 30.0);
    assert!(
        close(y("T_clutch"), 0.75 * load, 1e-4, 0.0),
        "ring torque {} vs 3/4 T_o {}",
        y("T_clutch"),
        0.75 * load
    );
    assert!(
        close(y("T_e"), load / 30.0 + b_c() * w_1, 1e-3, 0.0),
        "motor torque {} vs T_o/30 + b_c w_1",
        y("T_e")
    );
}

/// Thesis §7.2, Fig. 7.5: after the 0.5 p.u. step "the ring gear accelerates, which decelerates the
/// sprocket. The decrease in the speed of the sprocket increases the output of the proportional term
/// [...] As time progresses, the sustained error [...] increases the contribution of the integral term
/// [...] and increases the speed of the CST's output shaft to the reference speed." No trip. The
/// recovery ends at the locked-ring limit: with the ring held the output cannot turn faster than
/// w_1/30 (less the clutch's creep), and at 0.5 p.u. this motor runs below 156 rad/s.
#[test]
fn small_step_recovers_by_proportional_then_integral_action_without_a_trip() {
    let (tr, log, trip) = run_load(|_| 0.5 * T_PU, 4.0);
    assert!(log.iter().all(|f| f.k != trip), "the small step must not trip: {log:?}");
    let (e_peak, t_peak) = tr.max_over("err", 0.0, 4.0);
    let (e_03, e_05, e_1, e_4) = (tr.at("err", 0.3), tr.at("err", 0.5), tr.at("err", 1.0), tr.at("err", 4.0));
    let (tc_05, tc_4) = (tr.at("T_clutch", 0.5), tr.at("T_clutch", 4.0));
    let w_1 = tr.at("w_m", 4.0);
    let limit = W_REF - w_1 / 30.0 + 0.75 * tr.at("T_clutch", 4.0) / B_CL;
    let t_stuck = tr.first("stuck", 0.1, |v| v == 1.0);
    println!(
        "small step: peak error {e_peak:.4} rad/s at {t_peak:.4} s after the step; error {e_03:.4} at 0.3 s, {e_05:.4} at 0.5 s, {e_1:.4} at 1 s, {e_4:.4} at 4 s; \
         locked-ring limit 5.2 - w_1/30 + creep = {limit:.4} rad/s; ring held from {t_stuck:?} s; clutch torque {tc_05:.0} N m at 0.5 s, {tc_4:.0} N m at 4 s \
         (3/4 of the load {:.0}); motor {:.1} N m, {:.1} A",
        0.375 * T_PU,
        tr.at("T_e", 4.0),
        tr.at("i_s", 4.0)
    );
    assert!(e_peak < 0.8 * DW_CRIT && e_peak > 0.3, "peak error {e_peak}");
    assert!(t_peak < 0.15, "the peak is the proportional response to the step, at {t_peak} s");
    // Proportional action: the error settles at a sustained value after the peak ...
    assert!(e_03 > 0.1 && e_03 < 0.6 * e_peak, "proportional error {e_03}");
    // ... integral action then takes it down to the locked-ring limit, with the clutch torque rising.
    assert!(e_1 < e_05 && e_4 < 0.5 * e_1, "integral recovery: {e_05} {e_1} {e_4}");
    assert!((e_4 - limit).abs() < 2e-3, "final error {e_4} vs the locked-ring limit {limit}");
    assert!(close(tc_4, 0.375 * T_PU, 2e-3, 0.0), "the clutch carries 3/4 of the load: {tc_4}");
    assert!(tr.max_over("tripped", 0.0, 4.0).0 == 0.0);
}

/// Thesis §7.2, Fig. 7.7: in the large step (3 p.u.) "the error between the reference speed and the
/// speed of the CST's output shaft exceeds the critical speed error and the ring gear is released. The
/// ring gear is then accelerated and rotation of the output shaft ceases. [...] The motor torque [...]
/// reduces to its no load value once the ring gear has accelerated to full speed."
#[test]
fn large_step_trips_releases_the_ring_and_the_motor_returns_to_no_load() {
    let (tr, log, trip) = run_load(|_| 3.0 * T_PU, 1.5);
    let trips: Vec<f64> = log.iter().filter(|f| f.k == trip).map(|f| f.t).collect();
    assert_eq!(trips.len(), 1, "one trip: {log:?}");
    let t_trip = trips[0];
    let (te_max, te_max_t) = tr.max_over("T_e", 0.0, 1.5);
    let (w_1, w_r, w_s, t_e) = (tr.at("w_m", 1.5), tr.at("w_r", 1.5), tr.at("w_s", 1.5), tr.at("T_e", 1.5));
    let t_stop = tr.first("w_s", 0.0, |v| v.abs() < 1e-3);
    println!(
        "large step: trip {t_trip:.6} s after the step (error {:.4} rad/s just after); motor torque at most {te_max:.1} N m at {te_max_t:.4} s; sprocket stopped \
         from {t_stop:?} s; at 1.5 s: T_e {t_e:.2} N m ({:.2} % of T_FL; no load b_c w_1 = {:.2}), ring {w_r:.4} rad/s (free speed w_1/22.5 = {:.4}), sprocket {w_s:.2e} rad/s, \
         clutch {:.3e} N m, i_s {:.2} A",
        tr.at("err", t_trip),
        100.0 * t_e / T_FL,
        b_c() * w_1,
        w_1 / 22.5,
        tr.at("T_clutch", 1.5),
        tr.at("i_s", 1.5)
    );
    assert!(t_trip > 0.0 && t_trip < 0.05, "trip at {t_trip} s");
    assert_eq!(tr.at("u", t_trip + 1e-4), 0.0, "hydraulics cut off");
    assert!(tr.at("tripped", 1.5) == 1.0 && tr.at("u", 1.5) == 0.0, "latched");
    assert!(
        t_e.abs() < 0.1 * T_FL && close(t_e, b_c() * w_1, 0.01, 0.0),
        "motor torque after the trip {t_e}"
    );
    assert!(close(w_r, w_1 / 22.5, 1e-3, 0.0), "ring at full speed: {w_r} vs {}", w_1 / 22.5);
    assert!(w_s.abs() < 1e-3, "sprocket stopped: {w_s}");
    assert!(tr.at("T_clutch", 1.5).abs() < 1.0, "ring released");
}

/// Thesis §7.2, Fig. 7.9: under the ramp (0.25 p.u./s) the PI controller holds the sprocket speed while
/// the clutch torque rises, then "saturation of the PI controller causes the torque applied to the
/// clutch to saturate, which limits the torque that is transmitted to the motor. [...] the ring gear
/// accelerates under the increasing load [...] the critical speed error is reached and the ring gear is
/// released"; the saturation level was chosen "to yield a maximum motor current of twice the full load
/// current". Band tested: from the moment the clutch slips at its capacity until the trip, the stator
/// current stays within 2*I_FL +- 3 %, and it never exceeds 2*I_FL by more than 3 % before the trip.
///
/// This is a calibration check, not a validation: K_t = 8500 N m/V was derived from this very target
/// (models/cst_clutch.model: the capacity that gives 2*I_FL, rounded), so the test confirms the
/// derivation carried into the model and that the clutch saturates where it should; it is not
/// independent evidence that the model is right.
#[test]
fn ramp_saturates_at_twice_full_load_current_then_trips() {
    let rate = 0.25 * T_PU;
    let (tr, log, trip) = run_load(|t| rate * t.max(0.0), 9.5);
    let trips: Vec<f64> = log.iter().filter(|f| f.k == trip).map(|f| f.t).collect();
    assert_eq!(trips.len(), 1, "one trip: {log:?}");
    let t_trip = trips[0];
    let t_sat = tr.first("saturated", 0.0, |v| v == 1.0).expect("the controller saturates");
    // The ring slips at the capacity: saturated and no longer held.
    let c_sat = tr.col("saturated");
    let c_stuck = tr.col("stuck");
    let t_slip = tr
        .rows
        .iter()
        .find(|(t, v)| *t >= t_sat && v[c_sat] == 1.0 && v[c_stuck] == 0.0)
        .map(|(t, _)| *t)
        .expect("slip at capacity");
    let (i_max, i_max_t) = tr.max_over("i_s", 0.0, t_trip);
    let (i_lo, _) = tr.min_over("i_s", t_slip, t_trip - 1e-3);
    let (i_hi, _) = tr.max_over("i_s", t_slip, t_trip - 1e-3);
    let i2 = 2.0 * I_FL;
    println!(
        "ramp: controller saturated from {t_sat:.4} s (load {:.3} p.u.), ring slipping at the capacity from {t_slip:.4} s (load {:.3} p.u.), trip at {t_trip:.4} s \
         (load {:.3} p.u.); stator current between {i_lo:.1} and {i_hi:.1} A from the slip to the trip (2 I_FL = {i2:.1} A), at most {i_max:.1} A at {i_max_t:.4} s \
         before the trip; motor torque at the slip {:.1} N m; clutch capacity {:.1} N m; after the trip: T_e {:.2} N m, sprocket {:.2e} rad/s",
        rate * t_sat / T_PU,
        rate * t_slip / T_PU,
        rate * t_trip / T_PU,
        tr.at("T_e", t_slip),
        tr.at("T_hyd", t_slip),
        tr.at("T_e", 9.5),
        tr.at("w_s", 9.5)
    );
    assert!(t_sat < t_slip && t_slip < t_trip, "saturation, slip, trip in that order");
    assert!(close(tr.at("T_hyd", t_slip), K_T * U_MAX, 1e-3, 0.0), "capacity at the slip");
    assert!(i_lo > 0.97 * i2 && i_hi < 1.03 * i2, "current {i_lo}..{i_hi} A vs 2 I_FL {i2}");
    assert!(i_max < 1.03 * i2, "current before the trip at most {i_max}");
    assert!(
        tr.at("w_s", 9.5).abs() < 1e-3 && tr.at("T_e", 9.5) < 0.1 * T_FL,
        "after the trip the sprocket stops and the motor is unloaded"
    );
    // The controller held the speed within the critical error all the way up to saturation.
    assert!(tr.max_over("err", 0.0, t_sat).0 < 0.5 * DW_CRIT);
}

/// Algorithm 1 in one controller: this drive's reference is multiplied by 0.95 once its current has
/// exceeded the other drive's by more than 2 A for 2 s, and goes back to 1 as soon as the difference is
/// no longer above 2 A; a difference that does not last 2 s does nothing; the mirror case (the other
/// drive carrying more) leaves this drive at 1.
#[test]
fn load_sharing_lowers_the_reference_of_the_drive_carrying_more() {
    let mut m = model("cst_controller");
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    let (iw, io, ii, iother) = (
        input(m.as_ref(), "w_ref"),
        input(m.as_ref(), "w_o"),
        input(m.as_ref(), "i_s"),
        input(m.as_ref(), "i_other"),
    );
    // own current minus the other's: 3 A for 1.5 s (too short), 0, 3 A from 3 s to 8 s, then -5 A (mirror).
    let diff = |t: f64| {
        if (0.5..2.0).contains(&t) || (3.0..8.0).contains(&t) {
            3.0
        } else if t >= 9.0 {
            -5.0
        } else {
            0.0
        }
    };
    let base = inputs(m.as_ref(), &[]);
    let u = move |t: f64| {
        let mut u = base.clone();
        u[iw] = W_REF;
        u[io] = W_REF;
        u[ii] = 150.0 + diff(t);
        u[iother] = 150.0;
        u
    };
    m.init_events(0.0, &x, &u(0.0));
    let mut m_at = Vec::new();
    simulate(m.as_mut(), &mut x, 0.0, 12.0, 1e-3, &u, &mut |m, t, x| {
        m_at.push((t, outputs(m, t, x, &u(t))("m_out")));
    });
    let at = |t: f64| m_at.iter().find(|(tt, _)| *tt >= t).unwrap().1;
    let t_low = m_at.iter().find(|(_, v)| *v < 1.0).map(|(t, _)| *t).expect("the modifier drops");
    println!(
        "load sharing: modifier 0.95 from {t_low:.4} s; m at 2.5 s {}, 4.9 s {}, 7.9 s {}, 8.5 s {}, 11 s {}",
        at(2.5),
        at(4.9),
        at(7.9),
        at(8.5),
        at(11.0)
    );
    assert_eq!(at(2.5), 1.0, "1.5 s of difference is not enough");
    assert!((t_low - 5.0).abs() < 2e-3, "the modifier drops 2 s after the difference starts at 3 s: {t_low}");
    assert_eq!(at(7.9), 0.95);
    assert_eq!(at(8.5), 1.0, "back to 1 when the difference ends");
    assert_eq!(at(11.0), 1.0, "the mirror case leaves this drive at 1");
    // With the lowered reference the controller's error is m*w_ref - w_o.
    let y = outputs(m.as_ref(), 12.0, &x, &u(12.0));
    assert_eq!(y("err"), 0.0);
}

/// The safety switch is latched and shared: a common trip from another drive cuts this drive's
/// hydraulics off (u = 0) without setting its own trip; its own trip latches when w_ref - w_o exceeds
/// 1 rad/s and stays when the error returns; the integrator stops while the hydraulics are off.
#[test]
fn safety_switch_is_latched_and_shared() {
    let mut m = model("cst_controller");
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    let (iw, io, itrip) =
        (input(m.as_ref(), "w_ref"), input(m.as_ref(), "w_o"), input(m.as_ref(), "trip_in"));
    let trip = trip_event(m.as_ref());
    let iz = state(m.as_ref(), "z");
    // 0-1 s: error 0.5 rad/s; 1-2 s: common trip raised elsewhere; 2-3 s: released again;
    // 3-4 s: error 1.2 rad/s (own trip); 4-5 s: error back to 0.2 rad/s.
    let base = inputs(m.as_ref(), &[]);
    let u = move |t: f64| {
        let mut u = base.clone();
        u[iw] = W_REF;
        u[io] = W_REF
            - if (3.0..4.0).contains(&t) {
                1.2
            } else if t >= 4.0 {
                0.2
            } else {
                0.5
            };
        u[itrip] = if (1.0..2.0).contains(&t) { 1.0 } else { 0.0 };
        u
    };
    m.init_events(0.0, &x, &u(0.0));
    let mut rec = Vec::new();
    let log = simulate(m.as_mut(), &mut x, 0.0, 5.0, 1e-3, &u, &mut |m, t, x| {
        let y = outputs(m, t, x, &u(t));
        rec.push((t, y("u"), y("trip_out"), y("off_out"), x[iz]));
    });
    let at = |t: f64| *rec.iter().find(|r| r.0 >= t).unwrap();
    let own: Vec<f64> = log.iter().filter(|f| f.k == trip).map(|f| f.t).collect();
    println!(
        "safety switch: own trip at {own:?}; u at 0.5 s {:.3} V, 1.5 s {}, 2.5 s {:.3}, 3.5 s {}, 4.5 s {}",
        at(0.5).1,
        at(1.5).1,
        at(2.5).1,
        at(3.5).1,
        at(4.5).1
    );
    assert!(at(0.5).1 > 0.0 && at(0.5).2 == 0.0);
    assert!(at(1.5).1 == 0.0 && at(1.5).2 == 0.0 && at(1.5).3 == 1.0, "common trip: u = 0, own trip not set");
    assert_eq!(at(1.2).4, at(1.9).4, "the integrator stops while the hydraulics are off");
    assert!(at(2.5).1 > 0.0, "the common trip input alone does not latch this drive");
    assert_eq!(own.len(), 1);
    assert!((own[0] - 3.0).abs() < 2e-3, "own trip when the error passes 1 rad/s: {}", own[0]);
    assert!(at(4.5).1 == 0.0 && at(4.5).2 == 1.0, "latched");
}
