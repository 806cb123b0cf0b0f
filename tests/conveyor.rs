//! The chain with sprocket teeth (`models/chain_sprocket.model`, MODEL.md §6-8) and the coupled
//! conveyor with fluid coupling drives (`models/afc_fluid_coupling.model`) on a reduced chain of
//! N_RED elements (set through the parameter `n`), each checked against results computed here from the
//! state and the thesis' data, not read from the model files: the static pretension, the balance of
//! gravity at rest, the tooth forces and the sprocket torque T_sp = (PCD/2)*sum(F_t)/eta_sp, the split
//! of the MG sprocket torque between the two MG drives, and the Jacobian against finite differences.
//!
//! The checks of the coupled conveyor run only when `afc_fluid_coupling` is compiled in (it is kept
//! out of `models/` until the generic tests can evaluate a Lagrangian force that reads a `sum`, see
//! `models/chain_sprocket.model`); without it they print that they were skipped.

mod common;

use common::*;
use generated::Model;

const N_RED: usize = 40;
// Data of MODEL.md §6-8, written out again so that the checks do not read the model files.
const M: f64 = 55.6;
const K: f64 = 2.6e9;
const C: f64 = 350.0;
const F_PRE: f64 = 30e3;
const L_AFC: f64 = 263.0;
const PCD: f64 = 0.648;
const ETA_SP: f64 = 0.85;
const K_T: f64 = 4e9;
const C_T: f64 = 550.0;
const G: f64 = 9.8;
const GRAD: f64 = 0.04;
const MU_C: f64 = 0.25;
const V_EPS: f64 = 1e-3;

fn l_w() -> f64 {
    std::f64::consts::PI * PCD / 2.0
}
fn l_chain() -> f64 {
    2.0 * L_AFC + 2.0 * l_w()
}

fn model(name: &str, sets: &[(&str, f64)]) -> Box<dyn Model> {
    let mut m = generated::by_name(name).unwrap_or_else(|| panic!("`{name}` is compiled into `generated`"));
    for (k, v) in sets {
        m.set(k, None, *v).unwrap_or_else(|e| panic!("{name}: {k}: {e}"));
    }
    m.validate().expect("valid parameters");
    m
}

/// The coupled conveyor, if it is compiled in.
fn coupled(sets: &[(&str, f64)]) -> Option<Box<dyn Model>> {
    if generated::by_name("afc_fluid_coupling").is_none() {
        println!("skipped: afc_fluid_coupling is not in models/");
        return None;
    }
    Some(model("afc_fluid_coupling", sets))
}

fn offset(m: &dyn Model, state: &str) -> usize {
    let k = m.states().iter().position(|s| s.name == state).unwrap_or_else(|| panic!("{}: no state {state}", m.name()));
    m.layout().0[k]
}

fn input(m: &dyn Model, name: &str) -> usize {
    m.inputs().iter().position(|s| s.name == name).unwrap_or_else(|| panic!("{}: no input {name}", m.name()))
}

fn output(m: &dyn Model, t: f64, x: &[f64], u: &[f64], name: &str) -> f64 {
    let mut y = vec![0.0; m.outputs().len()];
    m.eval_outputs(t, x, u, &mut y);
    y[m.outputs().iter().position(|o| o.name == name).unwrap_or_else(|| panic!("no output {name}"))]
}

fn defaults(m: &dyn Model) -> Vec<f64> {
    m.inputs().iter().map(|i| i.default).collect()
}

/// Tooth forces on each element, computed from the state: (MG, TG).
fn tooth_forces(x: &[f64], v: &[f64], th_mg: f64, w_mg: f64, th_tg: f64, w_tg: f64) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    let (l, lc, lw) = (l_chain() / n as f64, l_chain(), l_w());
    let delta = F_PRE / K;
    let (mut fm, mut ft) = (vec![0.0; n], vec![0.0; n]);
    for i in 0..n {
        let xg = (i as f64 * l + x[i]).rem_euclid(lc);
        let gm = i as f64 * delta + PCD / 2.0 * th_mg - x[i];
        let gt = i as f64 * delta + PCD / 2.0 * th_tg - x[i];
        if xg >= L_AFC && xg < L_AFC + lw && gm >= 0.0 {
            fm[i] = K_T * gm + C_T * (PCD / 2.0 * w_mg - v[i]);
        }
        if xg >= lc - lw && gt >= 0.0 {
            ft[i] = K_T * gt + C_T * (PCD / 2.0 * w_tg - v[i]);
        }
    }
    (fm, ft)
}

/// A state with element `MG_EL` in the MG wrap and element 1 in the TG wrap, every tooth behind its
/// element by about 1e-4 m, and random small speeds. Returns (x, v, theta).
fn engaged_state(n: usize, rng: &mut Rng) -> (Vec<f64>, Vec<f64>, f64) {
    let delta = F_PRE / K;
    let s = -0.5; // shifts element n/2 + 1 from X = L_chain/2 = L_afc + L_w back into the MG wrap
    let x: Vec<f64> = (0..n).map(|i| i as f64 * delta + s + rng.range(-2e-5, 2e-5)).collect();
    let v: Vec<f64> = (0..n).map(|_| 0.5 + rng.range(-0.01, 0.01)).collect();
    let theta = (s + 1e-4) / (PCD / 2.0);
    (x, v, theta)
}

/// (a) At rest, pretensioned, with the sprockets still and no gradient, the chain is in equilibrium:
/// every link tension is k*delta = F_pre (checked on the state), every acceleration is zero, no tooth
/// force acts. With the 4 % gradient the gravity forces of the two races cancel (equal numbers of
/// elements on each race), so the chain's momentum does not change, while each race is pulled
/// towards the MG by (m*g*sin(alpha)) per element.
#[test]
fn chain_at_rest_keeps_its_pretension() {
    for grad in [0.0, GRAD] {
        let m = model("chain_sprocket", &[("n", N_RED as f64), ("grad", grad)]);
        let n = N_RED;
        let mut x = vec![0.0; m.n_states()];
        m.initial_state(&mut x);
        let (ox, ov) = (offset(m.as_ref(), "x"), offset(m.as_ref(), "v"));
        let delta = F_PRE / K;
        for i in 0..n {
            let e = if i + 1 < n { x[ox + i + 1] - x[ox + i] } else { x[ox] - x[ox + i] + n as f64 * delta };
            assert!(close(K * e, F_PRE, 1e-9, 0.0), "link {i}: tension {} vs k*delta {F_PRE}", K * e);
        }
        let u = defaults(m.as_ref());
        let mut dx = vec![0.0; m.n_states()];
        m.rhs(0.0, &x, &u, &mut dx);
        assert_eq!(output(m.as_ref(), 0.0, &x, &u, "T_sp_MG"), 0.0);
        assert_eq!(output(m.as_ref(), 0.0, &x, &u, "T_sp_TG"), 0.0);
        assert!(close(output(m.as_ref(), 0.0, &x, &u, "T_1"), F_PRE, 1e-9, 0.0));
        let sin_a = grad / (1.0 + grad * grad).sqrt();
        let (l, lw) = (l_chain() / n as f64, l_w());
        let mut momentum_rate = 0.0;
        for i in 0..n {
            assert_eq!(dx[ox + i], 0.0, "element {i} at rest");
            let xg = (i as f64 * l + x[ox + i]).rem_euclid(l_chain());
            let d = if xg < L_AFC { 1.0 } else if xg >= L_AFC + lw && xg < l_chain() - lw { -1.0 } else { 0.0 };
            // The springs are in equilibrium at the uniform pretension, so only gravity accelerates.
            let a = d * G * sin_a;
            assert!(close(dx[ov + i], a, 1e-6, 1e-9), "element {i}: acceleration {} vs gravity {a}", dx[ov + i]);
            momentum_rate += M * dx[ov + i];
        }
        assert!(momentum_rate.abs() < 1e-9, "gradient {grad}: chain momentum changes at {momentum_rate}");
        // A short RK4 run without gradient stays at rest (to the rounding of k*e = F_pre).
        if grad == 0.0 {
            let dt = 1e-5;
            let mut xs = x.clone();
            for k in 0..2000 {
                xs = rk4_step(m.as_ref(), k as f64 * dt, &xs, &|_| u.clone(), dt);
            }
            for j in 0..xs.len() {
                assert!((xs[j] - x[j]).abs() < 1e-12, "state {j} moved: {} -> {}", x[j], xs[j]);
            }
        }
    }
}


/// (b) The sprocket torques are (PCD/2)*sum(F_t)/eta_sp with the tooth forces computed here from the
/// state; each element's acceleration is (T_i - T_{i-1} + F_t + gravity - friction)/m, all computed here.
#[test]
fn sprocket_torque_is_the_sum_of_the_tooth_forces() {
    let m = model("chain_sprocket", &[("n", N_RED as f64)]);
    let n = N_RED;
    let mut rng = Rng::new(3);
    let (ox, ov) = (offset(m.as_ref(), "x"), offset(m.as_ref(), "v"));
    for _ in 0..5 {
        let (xe, ve, theta) = engaged_state(n, &mut rng);
        let (w_mg, w_tg) = (0.5 / (PCD / 2.0) + rng.range(-0.1, 0.1), 0.5 / (PCD / 2.0) + rng.range(-0.1, 0.1));
        let th_tg = theta + rng.range(-1e-4, 1e-4);
        let mut x = vec![0.0; m.n_states()];
        x[ox..ox + n].copy_from_slice(&xe);
        x[ov..ov + n].copy_from_slice(&ve);
        let mut u = defaults(m.as_ref());
        u[input(m.as_ref(), "theta_MG")] = theta;
        u[input(m.as_ref(), "w_MG")] = w_mg;
        u[input(m.as_ref(), "theta_TG")] = th_tg;
        u[input(m.as_ref(), "w_TG")] = w_tg;
        let (fm, ft) = tooth_forces(&xe, &ve, theta, w_mg, th_tg, w_tg);
        let engaged_mg = fm.iter().filter(|f| **f != 0.0).count();
        let engaged_tg = ft.iter().filter(|f| **f != 0.0).count();
        assert!(engaged_mg == 1 && engaged_tg == 1, "one element in each wrap: {engaged_mg} MG, {engaged_tg} TG");
        let (sm, st): (f64, f64) = (fm.iter().sum(), ft.iter().sum());
        let t_mg = output(m.as_ref(), 0.0, &x, &u, "T_sp_MG");
        let t_tg = output(m.as_ref(), 0.0, &x, &u, "T_sp_TG");
        println!("F_t MG {sm:.1} N -> T_sp_MG {t_mg:.1} N m; F_t TG {st:.1} N -> T_sp_TG {t_tg:.1} N m");
        assert!(close(t_mg, PCD / 2.0 * sm / ETA_SP, 1e-12, 1e-9), "T_sp_MG {t_mg} vs {}", PCD / 2.0 * sm / ETA_SP);
        assert!(close(t_tg, PCD / 2.0 * st / ETA_SP, 1e-12, 1e-9), "T_sp_TG {t_tg} vs {}", PCD / 2.0 * st / ETA_SP);
        // Every element's equation of motion.
        let mut dx = vec![0.0; m.n_states()];
        m.rhs(0.0, &x, &u, &mut dx);
        let delta = F_PRE / K;
        let tension = |i: usize| {
            let j = (i + 1) % n;
            let e = xe[j] - xe[i] + if i == n - 1 { n as f64 * delta } else { 0.0 };
            if e >= 0.0 { K * e + C * (ve[j] - ve[i]) } else { 0.0 }
        };
        let (sin_a, cos_a) = (GRAD / (1.0 + GRAD * GRAD).sqrt(), 1.0 / (1.0 + GRAD * GRAD).sqrt());
        let (l, lw, lc) = (l_chain() / n as f64, l_w(), l_chain());
        for i in 0..n {
            let xg = (i as f64 * l + xe[i]).rem_euclid(lc);
            let d: f64 = if xg < L_AFC { 1.0 } else if xg >= L_AFC + lw && xg < lc - lw { -1.0 } else { 0.0 };
            let f = tension(i) - tension((i + n - 1) % n) + fm[i] + ft[i] + d * M * G * sin_a - d.abs() * MU_C * M * G * cos_a * (ve[i] / V_EPS).tanh();
            assert!(close(dx[ov + i], f / M, 1e-9, 1e-6), "element {i}: {} vs {}", dx[ov + i], f / M);
            assert_eq!(dx[ox + i], ve[i]);
        }
    }
}

/// The coupled conveyor: each MG representative drive carries half the MG sprocket torque and the
/// TG drive all of the TG sprocket torque. Changing only the chain state changes the tooth forces; the
/// turbine shaft's acceleration changes by -(T_sp/n_drives)/N over its inertia, computed here from the
/// thesis' inertias (J_t 5 + J_e 1.33 + sp_share*J_s/N^2).
#[test]
fn coupled_conveyor_splits_the_mg_torque_between_two_drives() {
    let Some(m) = coupled(&[("chain.n", N_RED as f64)]) else { return };
    let n = N_RED;
    let mut rng = Rng::new(5);
    let (ox, ov) = (offset(m.as_ref(), "chain.x"), offset(m.as_ref(), "chain.v"));
    let (oth_mg, oth_tg) = (offset(m.as_ref(), "theta_MG"), offset(m.as_ref(), "theta_TG"));
    let (owt_mg, owt_tg) = (offset(m.as_ref(), "mg.fc.theta_t") + 1, offset(m.as_ref(), "tg.fc.theta_t") + 1);
    let (owm_mg, owm_tg) = (offset(m.as_ref(), "mg.motor.theta_m") + 1, offset(m.as_ref(), "tg.motor.theta_m") + 1);
    assert_eq!(m.states()[m.states().iter().position(|s| s.name == "mg.fc.w_t").unwrap()].name, "mg.fc.w_t");
    let n_gb = 30.14;
    let j_out = |share: f64| 5.0 + 1.33 + share * 182.0 / (n_gb * n_gb);
    let mut x0 = vec![0.0; m.n_states()];
    m.initial_state(&mut x0);
    let u = defaults(m.as_ref());
    let (xe, ve, theta) = engaged_state(n, &mut rng);
    let mut x = x0.clone();
    x[owm_mg] = 157.0;
    x[owm_tg] = 157.0;
    let w_s = 0.5 / (PCD / 2.0);
    x[owt_mg] = w_s * n_gb;
    x[owt_tg] = w_s * n_gb * 1.001;
    x[oth_mg] = theta;
    x[oth_tg] = theta + 2e-5;
    // Chain far from the teeth (every element slack against its teeth: no tooth force) and engaged.
    let mut x_free = x.clone();
    for i in 0..n {
        x_free[ox + i] = xe[i] + 1.0;
        x_free[ov + i] = ve[i];
    }
    x_free[ox] = xe[0] + 1.0 - 2.0 * l_w(); // element 1 out of the TG wrap
    let mut x_eng = x.clone();
    x_eng[ox..ox + n].copy_from_slice(&xe);
    x_eng[ov..ov + n].copy_from_slice(&ve);
    let (mut d_free, mut d_eng) = (vec![0.0; m.n_states()], vec![0.0; m.n_states()]);
    m.rhs(0.0, &x_free, &u, &mut d_free);
    m.rhs(0.0, &x_eng, &u, &mut d_eng);
    assert_eq!(output(m.as_ref(), 0.0, &x_free, &u, "T_sp_MG"), 0.0);
    assert_eq!(output(m.as_ref(), 0.0, &x_free, &u, "T_sp_TG"), 0.0);
    let (fm, ft) = tooth_forces(&xe, &ve, x[oth_mg], x[owt_mg] / n_gb, x[oth_tg], x[owt_tg] / n_gb);
    let t_mg = PCD / 2.0 * fm.iter().sum::<f64>() / ETA_SP;
    let t_tg = PCD / 2.0 * ft.iter().sum::<f64>() / ETA_SP;
    assert!(t_mg > 1e3 && t_tg > 1e3, "both sprockets loaded: {t_mg} {t_tg}");
    assert!(close(output(m.as_ref(), 0.0, &x_eng, &u, "T_sp_MG"), t_mg, 1e-12, 1e-9));
    assert!(close(output(m.as_ref(), 0.0, &x_eng, &u, "T_sp_TG"), t_tg, 1e-12, 1e-9));
    let dmg = d_eng[owt_mg] - d_free[owt_mg];
    let dtg = d_eng[owt_tg] - d_free[owt_tg];
    let want_mg = -(t_mg / 2.0) / n_gb / j_out(0.5);
    let want_tg = -t_tg / n_gb / j_out(1.0);
    println!("MG sprocket torque {t_mg:.1} N m -> MG turbine dw/dt change {dmg:.4} (want {want_mg:.4}); TG {t_tg:.1} N m -> {dtg:.4} (want {want_tg:.4})");
    assert!(close(dmg, want_mg, 1e-9, 1e-9), "MG drive: {dmg} vs {want_mg}");
    assert!(close(dtg, want_tg, 1e-9, 1e-9), "TG drive: {dtg} vs {want_tg}");
    // The sprocket angles follow the drives' sprocket speeds w_1/N.
    assert!(close(d_eng[oth_mg], x[owt_mg] / n_gb, 1e-12, 0.0));
    assert!(close(d_eng[oth_tg], x[owt_tg] / n_gb, 1e-12, 0.0));
    // The motors are not touched by the chain directly.
    assert_eq!(d_eng[owm_mg], d_free[owm_mg]);
}

/// (c) The generated Jacobian against central differences of the generated right-hand side at an
/// engaged state (away from the switches of engagement and contact), for the chain alone and for
/// the coupled conveyor.
#[test]
fn jacobians_match_central_differences() {
    let mut rng = Rng::new(9);
    for name in ["chain_sprocket", "afc_fluid_coupling"] {
        let pre = if name == "chain_sprocket" { "" } else { "chain." };
        let sets = [(format!("{pre}n"), N_RED as f64)];
        let sets: Vec<(&str, f64)> = sets.iter().map(|(k, v)| (k.as_str(), *v)).collect();
        let Some(m) = (if pre.is_empty() { Some(model(name, &sets)) } else { coupled(&sets) }) else { continue };
        let n = N_RED;
        let (ox, ov) = (offset(m.as_ref(), &format!("{pre}x")), offset(m.as_ref(), &format!("{pre}v")));
        let mut x = vec![0.0; m.n_states()];
        m.initial_state(&mut x);
        let (xe, ve, theta) = engaged_state(n, &mut rng);
        x[ox..ox + n].copy_from_slice(&xe);
        x[ov..ov + n].copy_from_slice(&ve);
        let mut u = defaults(m.as_ref());
        if pre.is_empty() {
            u[input(m.as_ref(), "theta_MG")] = theta;
            u[input(m.as_ref(), "theta_TG")] = theta;
            u[input(m.as_ref(), "w_MG")] = 1.5;
            u[input(m.as_ref(), "w_TG")] = 1.6;
        } else {
            x[offset(m.as_ref(), "theta_MG")] = theta;
            x[offset(m.as_ref(), "theta_TG")] = theta;
            x[offset(m.as_ref(), "mg.motor.theta_m") + 1] = 150.0;
            x[offset(m.as_ref(), "tg.motor.theta_m") + 1] = 151.0;
            x[offset(m.as_ref(), "mg.fc.theta_t") + 1] = 140.0;
            x[offset(m.as_ref(), "tg.fc.theta_t") + 1] = 141.0;
            for s in ["psi_qs", "psi_ds", "psi_qr", "psi_dr"] {
                x[offset(m.as_ref(), &format!("mg.motor.em.{s}"))] = rng.range(-1.0, 1.0);
                x[offset(m.as_ref(), &format!("tg.motor.em.{s}"))] = rng.range(-1.0, 1.0);
            }
        }
        let ns = m.n_states();
        let (row_ptr, col_idx) = m.jacobian_pattern();
        let mut values = vec![0.0; col_idx.len()];
        m.jacobian(0.3, &x, &u, &mut values);
        let mut dense = vec![0.0; ns * ns];
        for r in 0..ns {
            for k in row_ptr[r]..row_ptr[r + 1] {
                dense[r * ns + col_idx[k]] = values[k];
            }
        }
        let row_scale: Vec<f64> = (0..ns).map(|r| (0..ns).map(|c| dense[r * ns + c].abs()).fold(0.0, f64::max)).collect();
        let (mut fp, mut fm) = (vec![0.0; ns], vec![0.0; ns]);
        for c in 0..ns {
            let h = 1e-7 * x[c].abs().max(1e-3);
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[c] += h;
            xm[c] -= h;
            m.rhs(0.3, &xp, &u, &mut fp);
            m.rhs(0.3, &xm, &u, &mut fm);
            for r in 0..ns {
                let fd = (fp[r] - fm[r]) / (2.0 * h);
                assert!(close(fd, dense[r * ns + c], 1e-5, 1e-6 * row_scale[r] + 1e-9), "{name}: d der({r})/d x({c}): finite difference {fd:e}, generated {:e}", dense[r * ns + c]);
            }
        }
    }
}

/// (c) Power bookkeeping of the chain: with E = sum 1/2 (m + m_load) v^2 + sum over taut links of
/// 1/2 k e^2, the model's accelerations give dE/dt = -(damper power of the taut links) + the power of
/// the tooth, gravity, friction and external forces, each computed here from the state. Some links are
/// made slack (e < 0), where neither spring nor damper acts.
#[test]
fn chain_power_balance() {
    let n = N_RED;
    let m = model("chain_sprocket", &[("n", n as f64)]);
    let mut m = m;
    let load = 120.0;
    for i in [3usize, 7, 21] {
        m.set("m_load", Some(i), load).unwrap();
    }
    m.set("F_ext", Some(5), -2e4).unwrap();
    let mut rng = Rng::new(21);
    let (ox, ov) = (offset(m.as_ref(), "x"), offset(m.as_ref(), "v"));
    for trial in 0..5 {
        let (mut xe, ve, theta) = engaged_state(n, &mut rng);
        // Slack links: element 10 and 30 pushed forward past their successors.
        if trial % 2 == 0 {
            xe[9] += 2e-4;
            xe[29] += 2e-4;
        }
        let mut x = vec![0.0; m.n_states()];
        x[ox..ox + n].copy_from_slice(&xe);
        x[ov..ov + n].copy_from_slice(&ve);
        let mut u = defaults(m.as_ref());
        let (w_mg, w_tg) = (1.5, 1.55);
        u[input(m.as_ref(), "theta_MG")] = theta;
        u[input(m.as_ref(), "w_MG")] = w_mg;
        u[input(m.as_ref(), "theta_TG")] = theta;
        u[input(m.as_ref(), "w_TG")] = w_tg;
        let mut dx = vec![0.0; m.n_states()];
        m.rhs(0.0, &x, &u, &mut dx);
        let mass = |i: usize| M + if [2usize, 6, 20].contains(&i) { load } else { 0.0 };
        let delta = F_PRE / K;
        let (mut de, mut damp, mut slack) = (0.0, 0.0, 0);
        for i in 0..n {
            let j = (i + 1) % n;
            let e = xe[j] - xe[i] + if i == n - 1 { n as f64 * delta } else { 0.0 };
            de += mass(i) * ve[i] * dx[ov + i];
            if e >= 0.0 {
                de += K * e * (ve[j] - ve[i]);
                damp += C * (ve[j] - ve[i]).powi(2);
            } else {
                slack += 1;
            }
        }
        let (fm, ft) = tooth_forces(&xe, &ve, theta, w_mg, theta, w_tg);
        let (sin_a, cos_a) = (GRAD / (1.0 + GRAD * GRAD).sqrt(), 1.0 / (1.0 + GRAD * GRAD).sqrt());
        let (l, lw, lc) = (l_chain() / n as f64, l_w(), l_chain());
        let mut p_ext = 0.0;
        for i in 0..n {
            let xg = (i as f64 * l + xe[i]).rem_euclid(lc);
            let d: f64 = if xg < L_AFC { 1.0 } else if xg >= L_AFC + lw && xg < lc - lw { -1.0 } else { 0.0 };
            let mu_l = if xg < L_AFC { 0.45 } else { 0.30 };
            let m_l = mass(i) - M;
            let f_f = d.abs() * (MU_C * M + mu_l * m_l) * G * cos_a * (ve[i] / V_EPS).tanh();
            let f_ext = if i == 4 { -2e4 } else { 0.0 };
            p_ext += ve[i] * (fm[i] + ft[i] + d * mass(i) * G * sin_a - f_f + f_ext);
        }
        let want = p_ext - damp;
        println!("trial {trial}: {slack} slack links, dE/dt {de:.3} W, external {p_ext:.3} W, dampers {damp:.3} W");
        assert!(trial % 2 == 1 || slack >= 2, "links 10 and 30 are slack");
        assert!(close(de, want, 1e-9, 1e-6 * p_ext.abs().max(1.0)), "dE/dt {de} vs external - damper power {want}");
    }
}
