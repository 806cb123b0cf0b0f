//! The coupled conveyor with CST drives (`models/afc_cst.model`) and the 2+2 fluid coupling variant
//! (`models/afc_fc_2p2.model`) on a reduced chain of N_RED elements (`chain.n`), each checked against a
//! result computed here from the state and the thesis' data, not read from the model files: the
//! static pretension k*delta = F_pre at rest, the split of the sprocket torques between the drives
//! through the hand-derived CST mass matrix (docs/physics.md §5) and the fluid coupling drive's output-shaft
//! inertia (docs/physics.md §4, §6), the count of motors in the total input power, and a short start-up in
//! which the PI controllers bring the sprockets to their reference.

mod common;

use afc::solve::{integrate, Method, Settings};
use afc::solve::{Inputs, Schedule};
use afc::system::{Compiled, System};
use common::chain::*;
use common::*;
use generated::Model;

const N_RED: usize = 40;
// Data of docs/physics.md §5-8, written out again so that the checks do not read the model files.
const M_EL: f64 = 55.6;
// CST (Table 6.2) and sprocket.
const J_MOTOR: f64 = 37.10;
const J_1: f64 = 1.95;
const J_2: f64 = 0.83;
const J_3: f64 = 1.57;
const J_4: f64 = 18.0;
const J_5: f64 = 14.0;
const N_12: f64 = 7.5;
const J_S: f64 = 182.0;
// Fluid coupling drive: turbine, referred gearbox inertia, gearbox ratio.
const J_T: f64 = 5.0;
const J_E: f64 = 1.33;
const N_GB: f64 = 30.14;

fn reduced(name: &str, sets: &[(&str, f64)]) -> Box<dyn Model> {
    let mut m = model(name);
    m.set("chain.n", None, N_RED as f64).expect("chain.n");
    for (k, v) in sets {
        m.set(k, None, *v).unwrap_or_else(|e| panic!("{name}: {k}: {e}"));
    }
    m.validate().expect("valid parameters");
    m
}

/// The offset of a state (for a coordinate, of its angle; the speed follows it).
fn offset(m: &dyn Model, name: &str) -> usize {
    m.layout().0[state(m, name)]
}

/// The same chain pulled 1 m ahead of every tooth (no tooth force), element 1 moved out of the TG wrap.
fn free_chain(xe: &[f64]) -> Vec<f64> {
    let mut x: Vec<f64> = xe.iter().map(|v| v + 1.0).collect();
    x[0] -= 2.0 * l_w();
    x
}

/// The CST mass matrix of docs/physics.md §5 (hand-derived entries, motor rotor on the input shaft) for a
/// drive carrying `share` of the sprocket on its output, and its inverse applied to the generalized
/// forces of a load torque T on the output: q_o = (q_1/N_12 - 3 q_r)/4, so the virtual work
/// -T*delta(q_o) gives Q_1 = -T/(4 N_12) = -T/30 and Q_r = 3T/4. Returns (dw_1/dt, dw_r/dt).
fn cst_response(share: f64, t_load: f64) -> (f64, f64) {
    let j5 = J_5 + share * J_S;
    let m11 = J_MOTOR + J_1 + (J_2 + J_3 / 4.0 + j5 / 16.0) / (N_12 * N_12);
    let m22 = J_4 + 9.0 * J_3 / 4.0 + 9.0 * j5 / 16.0;
    let m12 = (3.0 * J_3 / 4.0 - 3.0 * j5 / 16.0) / N_12;
    let (q1, qr) = (-t_load / (4.0 * N_12), 0.75 * t_load);
    let det = m11 * m22 - m12 * m12;
    ((m22 * q1 - m12 * qr) / det, (m11 * qr - m12 * q1) / det)
}

/// At rest, with every input zero (supply off: V_MG = V_TG = 0, f_MG = f_TG = 0; reference 0; no load) and no gradient, the CST conveyor stays
/// at rest: every link tension of the initial state is k*delta = F_pre (the analytic pretension,
/// computed here from the state), no tooth force acts, every derivative is zero, and 0.02 s of RK4
/// leave the state where it was.
#[test]
fn cst_conveyor_at_rest_keeps_its_pretension() {
    let m = reduced("afc_cst", &[("chain.grad", 0.0)]);
    let n = N_RED;
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    let ox = offset(m.as_ref(), "chain.x");
    let delta = F_PRE / K;
    for i in 0..n {
        let e = if i + 1 < n { x[ox + i + 1] - x[ox + i] } else { x[ox] - x[ox + i] + n as f64 * delta };
        assert!(close(K * e, F_PRE, 1e-9, 0.0), "link {i}: tension {} vs k*delta {F_PRE}", K * e);
    }
    let u = inputs(m.as_ref(), &[("V_MG", 0.0), ("V_TG", 0.0), ("f_MG", 0.0), ("f_TG", 0.0), ("w_ref", 0.0)]);
    assert!(u.iter().all(|v| *v == 0.0), "every input is zero: {u:?}");
    let y = outputs(m.as_ref(), 0.0, &x, &u);
    assert_eq!(y("T_sp_MG"), 0.0);
    assert_eq!(y("T_sp_TG"), 0.0);
    assert!(close(y("T_1"), F_PRE, 1e-9, 0.0), "T_1 {} vs F_pre", y("T_1"));
    let mut dx = vec![0.0; m.n_states()];
    m.rhs(0.0, &x, &u, &mut dx);
    for (j, d) in dx.iter().enumerate() {
        assert!(d.abs() < 1e-9, "der of state {j} is {d}");
    }
    let h = 1e-5;
    let mut xs = x.clone();
    for k in 0..2000 {
        xs = rk4_step(m.as_ref(), k as f64 * h, &xs, &|_| u.clone(), h);
    }
    // Rounding of the initial spacings (i-1)*F_pre/k, of order eps*x ~ 1e-17 m, leaves residual link
    // forces of order k*eps*x (micronewtons): the state may move by rounding, far below 1e-9 m
    // (2.6 N of link force against the 30 kN pretension).
    for j in 0..xs.len() {
        assert!((xs[j] - x[j]).abs() < 1e-9, "state {j} moved: {} -> {}", x[j], xs[j]);
    }
}

/// The torque split of the CST conveyor: between a state where the chain is clear of the teeth and one
/// where it is engaged (drive states equal), each drive's accelerations change by the response of the
/// hand-derived CST mass matrix (docs/physics.md §5) to its share of the sprocket torque: the representative
/// MG drive to T_sp_MG/2 with half the sprocket inertia, the TG drive to T_sp_TG with all of it, where
/// T_sp = (PCD/2)*sum(F_t)/eta_sp with the tooth forces computed here.
#[test]
fn cst_conveyor_splits_the_mg_torque_between_two_drives() {
    let m = reduced("afc_cst", &[]);
    let n = N_RED;
    let mut rng = Rng::new(17);
    let (ox, ov) = (offset(m.as_ref(), "chain.x"), offset(m.as_ref(), "chain.v"));
    let (oth_mg, oth_tg) = (offset(m.as_ref(), "theta_MG"), offset(m.as_ref(), "theta_TG"));
    let (ow1_mg, ow1_tg) =
        (offset(m.as_ref(), "mg.motor.theta_m") + 1, offset(m.as_ref(), "tg.motor.theta_m") + 1);
    let (owr_mg, owr_tg) = (offset(m.as_ref(), "mg.cst.q_r") + 1, offset(m.as_ref(), "tg.cst.q_r") + 1);
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    let (xe, ve, theta) = engaged_state(n, &mut rng);
    // Motors near synchronous speed, rings partly held: w_o = (w_1/7.5 - 3 w_r)/4 about 1.5 rad/s.
    let (w1_mg, w1_tg, wr_mg, wr_tg) = (155.0, 154.0, 4.9, 4.8);
    x[ow1_mg] = w1_mg;
    x[ow1_tg] = w1_tg;
    x[owr_mg] = wr_mg;
    x[owr_tg] = wr_tg;
    x[oth_mg] = theta;
    x[oth_tg] = theta + 2e-5;
    let w_o = |w1: f64, wr: f64| (w1 / N_12 - 3.0 * wr) / 4.0;
    let mut x_eng = x.clone();
    x_eng[ox..ox + n].copy_from_slice(&xe);
    x_eng[ov..ov + n].copy_from_slice(&ve);
    let mut x_free = x_eng.clone();
    x_free[ox..ox + n].copy_from_slice(&free_chain(&xe));
    let u = inputs(m.as_ref(), &[("w_ref", 5.2)]);
    let (mut d_free, mut d_eng) = (vec![0.0; m.n_states()], vec![0.0; m.n_states()]);
    m.rhs(0.0, &x_free, &u, &mut d_free);
    m.rhs(0.0, &x_eng, &u, &mut d_eng);
    let yf = outputs(m.as_ref(), 0.0, &x_free, &u);
    assert_eq!((yf("T_sp_MG"), yf("T_sp_TG")), (0.0, 0.0), "the free chain touches no tooth");
    let (fm, ft) = tooth_forces(&xe, &ve, theta, w_o(w1_mg, wr_mg), theta + 2e-5, w_o(w1_tg, wr_tg));
    let t_mg = PCD / 2.0 * fm.iter().sum::<f64>() / ETA_SP;
    let t_tg = PCD / 2.0 * ft.iter().sum::<f64>() / ETA_SP;
    assert!(t_mg > 1e3 && t_tg > 1e3, "both sprockets loaded: {t_mg} {t_tg}");
    let y = outputs(m.as_ref(), 0.0, &x_eng, &u);
    assert!(close(y("T_sp_MG"), t_mg, 1e-12, 1e-9), "T_sp_MG {} vs {t_mg}", y("T_sp_MG"));
    assert!(close(y("T_sp_TG"), t_tg, 1e-12, 1e-9), "T_sp_TG {} vs {t_tg}", y("T_sp_TG"));
    for (label, o1, or, share, t) in
        [("MG", ow1_mg, owr_mg, 0.5, t_mg / 2.0), ("TG", ow1_tg, owr_tg, 1.0, t_tg)]
    {
        let (a1, ar) = cst_response(share, t);
        let (d1, dr) = (d_eng[o1] - d_free[o1], d_eng[or] - d_free[or]);
        println!("{label}: load {t:.1} N m -> input shaft {d1:.6} (want {a1:.6}), ring {dr:.6} (want {ar:.6}) rad/s^2");
        assert!(close(d1, a1, 1e-9, 1e-9), "{label} input shaft: {d1} vs {a1}");
        assert!(close(dr, ar, 1e-9, 1e-9), "{label} ring: {dr} vs {ar}");
    }
    // The sprocket angles follow the CST output speeds.
    assert!(close(d_eng[oth_mg], w_o(w1_mg, wr_mg), 1e-12, 0.0));
    assert!(close(d_eng[oth_tg], w_o(w1_tg, wr_tg), 1e-12, 0.0));
}

/// The 2+2 fluid coupling variant: each of the two TG drives carries half the TG sprocket torque and
/// half its inertia (the turbine shaft's acceleration changes by -(T_sp_TG/2)/N over
/// J_t + J_e + J_s/(2 N^2), computed here), while afc_fluid_coupling's single TG drive carries all of
/// it; at one state the two models' motors draw the same power, and the 2+2 total counts one TG motor
/// more: P_total(2+2) - P_total(2+1) = P_in_TG, and P_total(2+2) = 2 P_in_MG + 2 P_in_TG.
#[test]
fn two_plus_two_variant_splits_the_tg_torque_and_counts_four_motors() {
    let m4 = reduced("afc_fc_2p2", &[]);
    let m3 = reduced("afc_fluid_coupling", &[]);
    assert_eq!(m4.n_states(), m3.n_states(), "same state layout");
    let n = N_RED;
    let mut rng = Rng::new(23);
    let (ox, ov) = (offset(m4.as_ref(), "chain.x"), offset(m4.as_ref(), "chain.v"));
    let mut x = vec![0.0; m4.n_states()];
    m4.initial_state(&mut x);
    let (xe, ve, theta) = engaged_state(n, &mut rng);
    let w_s = 0.5 / (PCD / 2.0);
    for (drive, wm, wt) in [("mg", 152.0, w_s * N_GB), ("tg", 151.0, w_s * N_GB * 1.001)] {
        x[offset(m4.as_ref(), &format!("{drive}.motor.theta_m")) + 1] = wm;
        x[offset(m4.as_ref(), &format!("{drive}.fc.theta_t")) + 1] = wt;
        for s in ["psi_qs", "psi_ds", "psi_qr", "psi_dr"] {
            x[offset(m4.as_ref(), &format!("{drive}.motor.em.{s}"))] = rng.range(-1.0, 1.0);
        }
    }
    x[offset(m4.as_ref(), "theta_MG")] = theta;
    x[offset(m4.as_ref(), "theta_TG")] = theta + 2e-5;
    let mut x_eng = x.clone();
    x_eng[ox..ox + n].copy_from_slice(&xe);
    x_eng[ov..ov + n].copy_from_slice(&ve);
    let mut x_free = x_eng.clone();
    x_free[ox..ox + n].copy_from_slice(&free_chain(&xe));
    let u = inputs(m4.as_ref(), &[]);
    let owt = offset(m4.as_ref(), "tg.fc.theta_t") + 1;
    let (fm, ft) = tooth_forces(
        &xe,
        &ve,
        theta,
        x[offset(m4.as_ref(), "mg.fc.theta_t") + 1] / N_GB,
        theta + 2e-5,
        x[owt] / N_GB,
    );
    let (t_mg, t_tg) =
        (PCD / 2.0 * fm.iter().sum::<f64>() / ETA_SP, PCD / 2.0 * ft.iter().sum::<f64>() / ETA_SP);
    assert!(t_mg > 1e3 && t_tg > 1e3, "both sprockets loaded: {t_mg} {t_tg}");
    let j_out = |share: f64| J_T + J_E + share * J_S / (N_GB * N_GB);
    for (m, n_tg) in [(&m4, 2.0), (&m3, 1.0)] {
        let (mut d_free, mut d_eng) = (vec![0.0; m.n_states()], vec![0.0; m.n_states()]);
        m.rhs(0.0, &x_free, &u, &mut d_free);
        m.rhs(0.0, &x_eng, &u, &mut d_eng);
        let y = outputs(m.as_ref(), 0.0, &x_eng, &u);
        assert!(close(y("T_sp_TG"), t_tg, 1e-12, 1e-9), "{}: T_sp_TG {} vs {t_tg}", m.name(), y("T_sp_TG"));
        let dtg = d_eng[owt] - d_free[owt];
        let want = -(t_tg / n_tg) / N_GB / j_out(1.0 / n_tg);
        println!("{}: TG sprocket torque {t_tg:.1} N m over {n_tg} drives -> TG turbine dw/dt change {dtg:.5} (want {want:.5})", m.name());
        assert!(close(dtg, want, 1e-9, 1e-9), "{}: TG drive {dtg} vs {want}", m.name());
    }
    let (y4, y3) = (outputs(m4.as_ref(), 0.0, &x_eng, &u), outputs(m3.as_ref(), 0.0, &x_eng, &u));
    let (p_mg, p_tg) = (y4("P_in_MG"), y4("P_in_TG"));
    assert!(p_mg.abs() > 1e4 && p_tg.abs() > 1e4, "the motors draw power: {p_mg} {p_tg}");
    assert_eq!((p_mg, p_tg), (y3("P_in_MG"), y3("P_in_TG")), "the same motor states draw the same power");
    println!(
        "P_in_MG {p_mg:.1} W, P_in_TG {p_tg:.1} W: P_total 2+2 {:.1} W, 2+1 {:.1} W",
        y4("P_total"),
        y3("P_total")
    );
    assert!(close(y4("P_total") - y3("P_total"), p_tg, 1e-12, 1e-6));
    assert!(close(y4("P_total"), 2.0 * p_mg + 2.0 * p_tg, 1e-12, 1e-6));
}

/// A short start-up of the reduced CST conveyor with the thesis' controllers and load sharing (events
/// handled by the simulator's RK4 at 1e-5 s): the motors run up with the rings free while w_ref = 0,
/// then w_ref ramps from 0 at 1.5 s to W = 0.5 rad/s at 2.5 s and is held. The 40-element chain has one
/// element in each wrap only while it has travelled less than about 1 m, so the chain starts shifted
/// back by 0.9 m with the teeth just touching (theta = -0.9/(PCD/2)) and the reference is low enough
/// that it travels about 0.3 m. Independent results: the sprockets reach the reference (speed error
/// below 2 % of W at 4.5 s, no trip), the chain moves at W*PCD/2, and the drives' sprocket torques then
/// balance the Coulomb friction of the 38 elements on the races (two are on the wraps, where no friction
/// acts, and gravity cancels between 19 elements on each race): T_sp_MG + T_sp_TG =
/// (PCD/2)/eta_sp * 38*mu_c*m*g*cos(alpha), computed here.
#[test]
fn cst_conveyor_start_up_brings_the_sprockets_to_the_reference() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    let n = N_RED;
    let gm = reduced("afc_cst", &[]);
    let mut sys = Compiled::by_name("afc_cst").expect("afc_cst is compiled in");
    sys.set_param("chain.n", None, n as f64).unwrap();
    sys.validate().unwrap();
    let mut x0 = vec![0.0; sys.n_states()];
    sys.initial_state(&mut x0);
    assert_eq!(x0.len(), gm.n_states());
    let (ox, shift) = (offset(gm.as_ref(), "chain.x"), -0.9);
    for i in 0..n {
        x0[ox + i] += shift;
    }
    x0[offset(gm.as_ref(), "theta_MG")] = shift / (PCD / 2.0);
    x0[offset(gm.as_ref(), "theta_TG")] = shift / (PCD / 2.0);
    let w = 0.5;
    let names = sys.input_names();
    let schedules = names
        .iter()
        .map(|name| match name.as_str() {
            "V_MG" | "V_TG" => Schedule::constant(3300.0),
            "f_MG" | "f_TG" => Schedule::constant(50.0),
            "w_ref" => Schedule::from_points(vec![(0.0, 0.0), (1.5, 0.0), (2.5, w)]),
            _ => Schedule::constant(0.0),
        })
        .collect::<Result<Vec<_>, _>>()
        .unwrap();
    let outs = sys.output_names();
    let col = |name: &str| outs.iter().position(|o| o == name).unwrap_or_else(|| panic!("no output {name}"));
    let mut samples: Vec<(f64, Vec<f64>)> = Vec::new();
    let t_end = 4.5;
    let out = integrate(
        &mut sys,
        &Inputs::new(schedules),
        &x0,
        &Settings::new(Method::Rk4 { step: 1e-5 }, t_end, 0.05),
        &mut |s: &dyn System, t: f64, x: &[f64], u: &[f64]| {
            let mut y = vec![0.0; s.output_names().len()];
            s.outputs(t, x, u, &mut y);
            samples.push((t, y));
        },
        &mut |_f: f64| {},
    )
    .unwrap();
    let (t, y) = samples.last().unwrap();
    assert!((t - t_end).abs() < 1e-9);
    for k in (0..samples.len()).step_by(10) {
        let (t, y) = &samples[k];
        println!("t {t:.2}: w_ref {:.3} w_s MG {:.4} TG {:.4}, w_m MG {:.2}, i_s MG {:.1} TG {:.1} A, T_sp MG {:.0} TG {:.0} N m", y[col("w_ref_out")], y[col("w_s_MG")], y[col("w_s_TG")], y[col("w_m_MG")], y[col("i_s_MG")], y[col("i_s_TG")], y[col("T_sp_MG")], y[col("T_sp_TG")]);
    }
    println!("events: {:?}", out.events.iter().map(|e| (e.time, e.description.clone())).collect::<Vec<_>>());
    assert_eq!(y[col("tripped")], 0.0, "no trip");
    for end in ["MG", "TG"] {
        let ws = y[col(&format!("w_s_{end}"))];
        assert!((ws - w).abs() < 0.02 * w, "{end} sprocket at {ws} rad/s, reference {w}");
    }
    let v_c = w * PCD / 2.0;
    assert!(
        (y[col("v_mean")] - v_c).abs() < 0.02 * v_c,
        "chain speed {} vs W*PCD/2 = {v_c}",
        y[col("v_mean")]
    );
    let cos_a = 1.0 / (1.0 + GRAD * GRAD).sqrt();
    let want = PCD / 2.0 / ETA_SP * 38.0 * MU_C * M_EL * G * cos_a;
    let got = y[col("T_sp_MG")] + y[col("T_sp_TG")];
    // The mean over the last 0.5 s: the teeth and the light chain ring at their contact frequencies.
    let tail: Vec<f64> = samples
        .iter()
        .filter(|(t, _)| *t >= t_end - 0.5 - 1e-9)
        .map(|(_, y)| y[col("T_sp_MG")] + y[col("T_sp_TG")])
        .collect();
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    println!("sprocket torques {got:.1} N m (mean over the last 0.5 s {mean:.1}) vs the races' friction {want:.1} N m");
    assert!(close(mean, want, 0.01, 0.0), "sprocket torque {mean} vs friction {want}");
}
