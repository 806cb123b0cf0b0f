//! The chain with sprocket teeth (`models/chain_sprocket.model`, docs/physics.md §6-8) and the coupled
//! conveyor with fluid coupling drives (`models/afc_fluid_coupling.model`) on a reduced chain of
//! N_RED elements (set through the parameter `n`), each checked against results computed here from the
//! state and the thesis' data, not read from the model files: the static pretension, the balance of
//! gravity at rest, the tooth forces and the sprocket torque T_sp = (PCD/2)*sum(F_t)/eta_sp, the split
//! of the MG sprocket torque between the two MG drives, the Jacobian against finite differences, and
//! the shearer loading, MG discharge, loading momentum, jam mass and blockage of docs/physics.md §8-9
//! (each against a closed form or a hand derivation written out in the test).

mod common;

use common::chain::*;
use common::*;
use generated::Model;

const N_RED: usize = 40;
// Data of docs/physics.md §6-8, written out again so that the checks do not read the model files.
const M: f64 = 55.6;
const C: f64 = 350.0;
const V_EPS: f64 = 1e-3;
const MU_COAL: f64 = 0.45;
const MU_CB: f64 = 0.30;
const RHO_C: f64 = 1450.0;
const W_WEB: f64 = 0.85;
const H_CUT: f64 = 3.5;
const H_FLIT: f64 = 1.5;
const ETA_L: f64 = 0.95;
const F_CB: f64 = 0.02;

fn model(name: &str, sets: &[(&str, f64)]) -> Box<dyn Model> {
    let mut m = generated::by_name(name).unwrap_or_else(|| panic!("`{name}` is compiled into `generated`"));
    for (k, v) in sets {
        m.set(k, None, *v).unwrap_or_else(|e| panic!("{name}: {k}: {e}"));
    }
    m.validate().expect("valid parameters");
    m
}

/// The coupled conveyor.
fn coupled(sets: &[(&str, f64)]) -> Option<Box<dyn Model>> {
    Some(model("afc_fluid_coupling", sets))
}

fn offset(m: &dyn Model, state: &str) -> usize {
    let k = m
        .states()
        .iter()
        .position(|s| s.name == state)
        .unwrap_or_else(|| panic!("{}: no state {state}", m.name()));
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
            let d = if xg < L_AFC {
                1.0
            } else if xg >= L_AFC + lw && xg < l_chain() - lw {
                -1.0
            } else {
                0.0
            };
            // The springs are in equilibrium at the uniform pretension, so only gravity accelerates.
            let a = d * G * sin_a;
            assert!(
                close(dx[ov + i], a, 1e-6, 1e-9),
                "element {i}: acceleration {} vs gravity {a}",
                dx[ov + i]
            );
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
        let (w_mg, w_tg) =
            (0.5 / (PCD / 2.0) + rng.range(-0.1, 0.1), 0.5 / (PCD / 2.0) + rng.range(-0.1, 0.1));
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
        assert!(
            engaged_mg == 1 && engaged_tg == 1,
            "one element in each wrap: {engaged_mg} MG, {engaged_tg} TG"
        );
        let (sm, st): (f64, f64) = (fm.iter().sum(), ft.iter().sum());
        let t_mg = output(m.as_ref(), 0.0, &x, &u, "T_sp_MG");
        let t_tg = output(m.as_ref(), 0.0, &x, &u, "T_sp_TG");
        println!("F_t MG {sm:.1} N -> T_sp_MG {t_mg:.1} N m; F_t TG {st:.1} N -> T_sp_TG {t_tg:.1} N m");
        assert!(
            close(t_mg, PCD / 2.0 * sm / ETA_SP, 1e-12, 1e-9),
            "T_sp_MG {t_mg} vs {}",
            PCD / 2.0 * sm / ETA_SP
        );
        assert!(
            close(t_tg, PCD / 2.0 * st / ETA_SP, 1e-12, 1e-9),
            "T_sp_TG {t_tg} vs {}",
            PCD / 2.0 * st / ETA_SP
        );
        // Every element's equation of motion.
        let mut dx = vec![0.0; m.n_states()];
        m.rhs(0.0, &x, &u, &mut dx);
        let delta = F_PRE / K;
        let tension = |i: usize| {
            let j = (i + 1) % n;
            let e = xe[j] - xe[i] + if i == n - 1 { n as f64 * delta } else { 0.0 };
            if e >= 0.0 {
                K * e + C * (ve[j] - ve[i])
            } else {
                0.0
            }
        };
        let (sin_a, cos_a) = (GRAD / (1.0 + GRAD * GRAD).sqrt(), 1.0 / (1.0 + GRAD * GRAD).sqrt());
        let (l, lw, lc) = (l_chain() / n as f64, l_w(), l_chain());
        for i in 0..n {
            let xg = (i as f64 * l + xe[i]).rem_euclid(lc);
            let d: f64 = if xg < L_AFC {
                1.0
            } else if xg >= L_AFC + lw && xg < lc - lw {
                -1.0
            } else {
                0.0
            };
            let f = tension(i) - tension((i + n - 1) % n) + fm[i] + ft[i] + d * M * G * sin_a
                - d.abs() * MU_C * M * G * cos_a * (ve[i] / V_EPS).tanh();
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
    let (owm_mg, owm_tg) =
        (offset(m.as_ref(), "mg.motor.theta_m") + 1, offset(m.as_ref(), "tg.motor.theta_m") + 1);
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

/// (b) The engagement ramps (docs/physics.md §8): with one element in the MG wrap and one in the TG
/// wrap, placed at fractions sigma of L_eng = 50 mm from a wrap's entry or exit, the summed tooth
/// forces F_t_MG and F_t_TG are w*(k_t*gap + c_t*(v_t - v)) with the smoothstep w computed by hand
/// (tests/common/chain.rs), and the Jacobian entries of the element's acceleration in its own
/// position and speed are the hand derivatives
///   d der(v)/d x = (-2k - w*k_t + dw/dX*(k_t*gap + c_t*(v_t - v)))/m,  d der(v)/d v = (-2c - w*c_t)/m
/// (both links taut, no gravity or friction on a wrap). The slope term dw/dX*F/m is up to
/// 1.5/L_eng*F/m, the part of the entry a ramp with the wrong shape (linear: slope 1/L_eng) or none
/// (a sharp indicator) would get wrong. Rounding: X is about 263 m, so s = (X - L_afc)/L_eng carries
/// 263*eps/0.05 = 1e-12 relative; 1e-9 allows for it.
#[test]
fn tooth_forces_follow_the_engagement_ramp() {
    let m = model("chain_sprocket", &[("n", N_RED as f64)]);
    let n = N_RED;
    let ns = m.n_states();
    let (ox, ov) = (offset(m.as_ref(), "x"), offset(m.as_ref(), "v"));
    let (lw, lc, l) = (l_w(), l_chain(), l_chain() / n as f64);
    let delta = F_PRE / K;
    let (w_mg, w_tg) = (1.55, 1.6);
    let (row_ptr, col_idx) = m.jacobian_pattern();
    let mut values = vec![0.0; col_idx.len()];
    let mut on_the_ramp = 0;
    for entry in [true, false] {
        for sigma in [0.05, 0.2, 0.35, 0.5, 0.65, 0.8, 0.95, 1.3] {
            // Element n/2 sits at X = L_chain/2 + shift = L_afc + L_w + shift (+ its stretch) and
            // element 1 at L_chain + shift: the MG and TG wraps' entry or exit ramps alike.
            let shift = if entry { -lw + sigma * L_ENG } else { -sigma * L_ENG };
            let gap = 1e-4;
            let theta = (shift + gap) / (PCD / 2.0);
            let mut x = vec![0.0; ns];
            m.initial_state(&mut x);
            for i in 0..n {
                x[ox + i] = i as f64 * delta + shift;
                x[ov + i] = 0.5 + 0.001 * i as f64;
            }
            let mut u = defaults(m.as_ref());
            u[input(m.as_ref(), "theta_MG")] = theta;
            u[input(m.as_ref(), "w_MG")] = w_mg;
            u[input(m.as_ref(), "theta_TG")] = theta;
            u[input(m.as_ref(), "w_TG")] = w_tg;
            m.jacobian(0.0, &x, &u, &mut values);
            let dense = jacobian::dense(ns, &row_ptr, &col_idx, &values);
            for (i, wrap, w_s, out) in
                [(n / 2, (L_AFC, L_AFC + lw), w_mg, "F_t_MG"), (0, (lc - lw, lc), w_tg, "F_t_TG")]
            {
                let xg = (i as f64 * l + x[ox + i]).rem_euclid(lc);
                let (w, dw) = engagement(xg, wrap.0, wrap.1, L_ENG);
                let g = i as f64 * delta + PCD / 2.0 * theta - x[ox + i];
                let f_raw = K_T * g + C_T * (PCD / 2.0 * w_s - x[ov + i]);
                let f = w * f_raw;
                let y = output(m.as_ref(), 0.0, &x, &u, out);
                assert!(
                    close(y, f, 1e-9, 0.0),
                    "{out} at sigma {sigma} (entry {entry}): {y} vs w*F = {f}, w = {w}"
                );
                if sigma < 1.0 {
                    assert!(w > 0.0 && w < 1.0 && dw != 0.0, "sigma {sigma}: on the ramp, w = {w}");
                    on_the_ramp += 1;
                } else {
                    assert_eq!((w, dw), (1.0, 0.0));
                }
                let r = ov + i;
                let want_x = (-2.0 * K - w * K_T + dw * f_raw) / M;
                let want_v = (-2.0 * C - w * C_T) / M;
                let (jx, jv) = (dense[r * ns + ox + i], dense[r * ns + ov + i]);
                assert!(close(jx, want_x, 1e-9, 0.0), "{out} sigma {sigma}: d der(v)/dx {jx} vs {want_x}");
                assert!(close(jv, want_v, 1e-9, 0.0), "{out} sigma {sigma}: d der(v)/dv {jv} vs {want_v}");
                // The slope term is what the ramp's shape decides: it is resolved by the check above
                // (1e-9 of 2k/M is 0.09 1/s; the term is dw*F/M, at least 1e3 1/s here).
                if sigma < 1.0 {
                    assert!(
                        (dw * f_raw / M).abs() > 1e4 * 1e-9 * want_x.abs(),
                        "sigma {sigma}: slope term resolved"
                    );
                }
            }
            // The whole Jacobian at the real L_eng against central differences, entry by entry.
            let diffs = jacobian::differences(&|x: &[f64], f: &mut [f64]| m.rhs(0.0, x, &u, f), &x, 1e-3);
            let report = jacobian::check(&diffs, &dense, 1e-6);
            assert!(report.mismatches.is_empty(), "sigma {sigma}: {:#?}", report.mismatches);
        }
    }
    assert_eq!(on_the_ramp, 2 * 2 * 7);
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
        let Some(mut m) = (if pre.is_empty() { Some(model(name, &sets)) } else { coupled(&sets) }) else {
            continue;
        };
        // The loading terms too: a jam group, a blockage group, loads on every element (one of them
        // on the MG wrap, discharging) and the shearer at element 9.
        for i in [10usize, 11] {
            m.set(&format!("{pre}jam"), Some(i), 1.0).unwrap();
        }
        for i in [14usize, 15] {
            m.set(&format!("{pre}blk"), Some(i), 1.0).unwrap();
        }
        let n = N_RED;
        let (ox, ov, om) = (
            offset(m.as_ref(), &format!("{pre}x")),
            offset(m.as_ref(), &format!("{pre}v")),
            offset(m.as_ref(), &format!("{pre}m_load")),
        );
        let mut x = vec![0.0; m.n_states()];
        m.initial_state(&mut x);
        let (xe, ve, theta) = engaged_state(n, &mut rng);
        x[ox..ox + n].copy_from_slice(&xe);
        x[ov..ov + n].copy_from_slice(&ve);
        for i in 0..n {
            x[om + i] = rng.range(10.0, 200.0);
        }
        x[offset(m.as_ref(), &format!("{pre}X_sh"))] = 8.0 * l_chain() / n as f64 - 0.5 + 1.0;
        let mut u = defaults(m.as_ref());
        u[input(m.as_ref(), "v_sh")] = 0.27;
        u[input(m.as_ref(), "M_jam")] = 3000.0;
        u[input(m.as_ref(), "r_blk")] = 400.0;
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
        let mut dense = jacobian::dense(ns, &row_ptr, &col_idx, &values);
        let diffs = jacobian::differences(&|x: &[f64], f: &mut [f64]| m.rhs(0.3, x, &u, f), &x, 1e-3);
        // Each entry to 1e-6 of itself plus the differences' error estimate (tests/common/jacobian.rs),
        // and every nonzero entry resolved: the damping c/M, the tooth damping c_t/M and the
        // loads' entries -a/M (in m_load) are checked as strictly as the stiffness 2k/M.
        let report = jacobian::check(&diffs, &dense, 1e-6);
        assert!(
            report.mismatches.is_empty(),
            "{name}: {:#?}",
            &report.mismatches[..report.mismatches.len().min(5)]
        );
        assert!(report.unresolved.is_empty(), "{name}: entries too small to check: {:?}", report.unresolved);
        println!("{name}: {} nonzero entries checked", report.checked);
        // Two deliberately wrong Jacobians fail: the tooth damping dropped from the engaged MG
        // element's own entry (c_t/M, 2-9 1/s, in a row whose largest entry is 2k/M + k_t/M), and
        // the loads' entries, d der(v[i])/d m_load[i] = -der(v[i])/M[i], set to zero.
        let i_mg = n / 2;
        let m_i = M + x[om + i_mg] + if i_mg == 10 || i_mg == 11 { 3000.0 } else { 0.0 };
        let r = ov + i_mg;
        let kept = dense[r * ns + r];
        dense[r * ns + r] += C_T / m_i;
        let wrong = jacobian::check(&diffs, &dense, 1e-6).mismatches;
        assert!(wrong.len() == 1 && wrong[0].row == r && wrong[0].col == r, "{name}: without c_t: {wrong:?}");
        dense[r * ns + r] = kept;
        let mut dropped = 0;
        for i in 0..n {
            let k = (ov + i) * ns + om + i;
            if dense[k] != 0.0 {
                dense[k] = 0.0;
                dropped += 1;
            }
        }
        assert_eq!(jacobian::check(&diffs, &dense, 1e-6).mismatches.len(), dropped, "{name}: without m_load");
        assert!(dropped >= n - 2, "{name}: the loads enter every accelerating element");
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
    m.set("F_ext", Some(5), -2e4).unwrap();
    let mut rng = Rng::new(21);
    let (ox, ov, om) = (offset(m.as_ref(), "x"), offset(m.as_ref(), "v"), offset(m.as_ref(), "m_load"));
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
        for i in [3usize, 7, 21] {
            x[om + i - 1] = load; // the load is a state now (its initial value is the pre-fill)
        }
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
            let d: f64 = if xg < L_AFC {
                1.0
            } else if xg >= L_AFC + lw && xg < lc - lw {
                -1.0
            } else {
                0.0
            };
            let mu_l = if xg < L_AFC { MU_COAL } else { MU_CB };
            let m_l = mass(i) - M;
            let f_f = d.abs() * (MU_C * M + mu_l * m_l) * G * cos_a * (ve[i] / V_EPS).tanh();
            let f_ext = if i == 4 { -2e4 } else { 0.0 };
            p_ext += ve[i] * (fm[i] + ft[i] + d * mass(i) * G * sin_a - f_f + f_ext);
        }
        let want = p_ext - damp;
        println!(
            "trial {trial}: {slack} slack links, dE/dt {de:.3} W, external {p_ext:.3} W, dampers {damp:.3} W"
        );
        assert!(trial % 2 == 1 || slack >= 2, "links 10 and 30 are slack");
        assert!(
            close(de, want, 1e-9, 1e-6 * p_ext.abs().max(1.0)),
            "dE/dt {de} vs external - damper power {want}"
        );
    }
}

/// The shearing pass's loading rate eta_l*rho_c*H_cut*w_web*v_sh and the flitting pass's
/// rho_c*w_web*|v_sh|*(H_flit + (1 - eta_l)*H_cut) (docs/physics.md §9, thesis Eqs. 5.12-5.16).
fn shearing_rate(v_sh: f64) -> f64 {
    if v_sh >= 0.0 {
        ETA_L * RHO_C * H_CUT * W_WEB * v_sh
    } else {
        RHO_C * W_WEB * v_sh.abs() * (H_FLIT + (1.0 - ETA_L) * H_CUT)
    }
}

/// A chain at rest without gradient stays nearly at rest (the pretension is in equilibrium; the
/// loading momentum of the shearing pass, r_sh*v_sh = 299 N, makes it creep against its friction at
/// about 6e-5 m/s), so over an RK4 run at 1e-5 s the shearer loads only the element nearest to it, found here from the positions (i-1)*l, and
/// the mass loaded is the integral of the analytic rate (shearer from X_sh0 = 105 m, 0.6 m from element 9): r*t for a shearer at constant speed, in the
/// shearing pass (0.27 m/s, Table 7.1) and in the flitting pass (-0.55 m/s = 33 m/min). The outputs
/// M_load and r_load agree, and the shearer moves by v_sh*t.
#[test]
fn loading_conserves_the_mass_cut() {
    let n = N_RED;
    for v_sh in [0.27, -0.55] {
        let m = model("chain_sprocket", &[("n", n as f64), ("grad", 0.0), ("X_sh0", 105.0)]);
        let (om, osh) = (offset(m.as_ref(), "m_load"), offset(m.as_ref(), "X_sh"));
        let mut x = vec![0.0; m.n_states()];
        m.initial_state(&mut x);
        assert_eq!(x[osh], 105.0, "the shearer starts at X_sh0");
        let u = inputs(m.as_ref(), &[("v_sh", v_sh)]);
        let (dt, steps) = (1e-5, 200_000);
        let l = l_chain() / n as f64;
        let nearest = (0..n)
            .min_by(|a, b| ((*a as f64 * l - 105.0).abs()).total_cmp(&(*b as f64 * l - 105.0).abs()))
            .unwrap();
        assert!(
            (nearest as f64 * l - 105.0).abs() + v_sh.abs() * dt * (steps as f64) < l / 2.0,
            "the shearer stays nearest one element"
        );
        for k in 0..steps {
            x = rk4_step(m.as_ref(), k as f64 * dt, &x, &|_| u.clone(), dt);
        }
        let t = dt * steps as f64;
        let r = shearing_rate(v_sh);
        let y = outputs(m.as_ref(), t, &x, &u);
        println!(
            "v_sh {v_sh} m/s: rate {:.2} kg/s (analytic {r:.2}), loaded {:.3} kg in {t} s (analytic {:.3})",
            y("r_load"),
            y("M_load"),
            r * t
        );
        assert!(close(y("r_load"), r, 1e-12, 0.0));
        assert!(close(y("M_load"), r * t, 1e-10, 0.0), "loaded {} vs {}", y("M_load"), r * t);
        assert!(close(x[om + nearest], r * t, 1e-10, 0.0), "element {} carries it all", nearest + 1);
        for i in (0..n).filter(|&i| i != nearest) {
            assert_eq!(x[om + i], 0.0, "element {} is not loaded", i + 1);
        }
        assert!(close(x[osh], 105.0 + v_sh * t, 1e-9, 0.0));
    }
}

/// A frictionless chain without gradient and without teeth runs at a constant speed v0 (every
/// element at v0, uniform tension). An element carrying 100 kg that crosses the whole MG wrap keeps
/// f_cb = 2 % of it (the analytic exp(-L_w/l_d) = f_cb), the same at 1 and 2 m/s; no other element
/// gains or loses load. On the wrap the rate is v0*m_load/l_d (l_d = L_w/ln(1/f_cb)), and nothing is
/// discharged while the chain runs backwards or stands.
#[test]
fn discharge_keeps_the_carry_back_fraction() {
    let n = N_RED;
    let sets = [
        ("n", n as f64),
        ("grad", 0.0),
        ("mu_c", 0.0),
        ("mu_coal", 0.0),
        ("mu_cb", 0.0),
        ("k_t", 0.0),
        ("c_t", 0.0),
    ];
    let m = model("chain_sprocket", &sets);
    let (ox, ov, om) = (offset(m.as_ref(), "x"), offset(m.as_ref(), "v"), offset(m.as_ref(), "m_load"));
    let (l, delta) = (l_chain() / n as f64, F_PRE / K);
    let j = 19; // element 20, placed 0.2 m before the MG wrap
    let s = L_AFC - 0.2 - j as f64 * l;
    let l_d = l_w() / (1.0 / F_CB).ln();
    let u = inputs(m.as_ref(), &[("v_sh", 0.0)]);
    let start = |v0: f64| {
        let mut x = vec![0.0; m.n_states()];
        m.initial_state(&mut x);
        for i in 0..n {
            x[ox + i] = i as f64 * delta + s;
            x[ov + i] = v0;
        }
        x[om + j] = 100.0;
        x
    };
    for v0 in [1.0, 2.0] {
        let mut x = start(v0);
        let dt = 1e-5;
        let steps = ((0.2 + l_w() + 0.2) / v0 / dt).round() as usize;
        for k in 0..steps {
            x = rk4_step(m.as_ref(), k as f64 * dt, &x, &|_| u.clone(), dt);
        }
        let kept = x[om + j] / 100.0;
        println!(
            "v0 {v0} m/s: element 20 keeps {kept:.6} of its load after the MG wrap (f_cb {F_CB}); speed {}",
            x[ov + j]
        );
        assert!(close(x[ov + j], v0, 1e-6, 0.0), "the free chain keeps its speed");
        assert!(close(kept, F_CB, 2e-4, 0.0), "kept {kept} vs f_cb {F_CB}");
        for i in (0..n).filter(|&i| i != j) {
            assert_eq!(x[om + i], 0.0);
        }
    }
    // On the wrap: the rate by hand, and none backwards or at rest.
    for v0 in [1.5, 0.0, -1.0] {
        let mut x = start(v0);
        for i in 0..n {
            x[ox + i] += 0.5; // element 20 at 0.3 m into the wrap
        }
        let mut dx = vec![0.0; m.n_states()];
        m.rhs(0.0, &x, &u, &mut dx);
        let want = -v0.max(0.0) * 100.0 / l_d;
        assert!(close(dx[om + j], want, 1e-12, 0.0), "v0 {v0}: dm/dt {} vs {want}", dx[om + j]);
        assert!(close(outputs(m.as_ref(), 0.0, &x, &u)("r_dis"), -want, 1e-12, 0.0));
    }
}

/// Loading momentum (docs/physics.md §8, thesis §5.4.2), derived by hand: material loaded at the rate r with
/// the velocity v_0 onto an element moving at v_i must be accelerated to v_i, which takes the force
/// r*(v_i - v_0) from the element: its acceleration changes by -r*(v_i - v_0)/M_i when the loading is
/// switched on, nothing else changes. Shearing: r_sh with v_0 = v_sh; flitting: the flitting cut with
/// v_0 = v_sh plus the advancement spill at rest; blockage: r_blk at rest. Hence on a free chain (no
/// friction, gradient or teeth, so the link forces cancel in the sum) the momentum of chain and load,
/// sum M_i*v_i, changes at d/dt sum(M_i v_i) = sum(M_i dv_i/dt + v_i dm_i/dt) = r_sh*v_sh, the momentum
/// the shearer's material brings in (0 for material at rest).
#[test]
fn loading_momentum_matches_the_hand_derivation() {
    let n = N_RED;
    let mut rng = Rng::new(31);
    for free in [false, true] {
        let mut sets = vec![("n", n as f64)];
        if free {
            sets.extend([("grad", 0.0), ("mu_c", 0.0), ("mu_coal", 0.0), ("mu_cb", 0.0)]);
        }
        let mut m = model("chain_sprocket", &sets);
        for b in [5usize, 6] {
            m.set("blk", Some(b), 1.0).unwrap();
        }
        let (ox, ov, om, osh) = (
            offset(m.as_ref(), "x"),
            offset(m.as_ref(), "v"),
            offset(m.as_ref(), "m_load"),
            offset(m.as_ref(), "X_sh"),
        );
        let (l, delta) = (l_chain() / n as f64, F_PRE / K);
        let mut x = vec![0.0; m.n_states()];
        m.initial_state(&mut x);
        // Every element 0.3 m ahead of its teeth (no tooth force, none on the MG wrap: element 21 is at
        // X = 264.36 m + 0.3 m, past the wrap's end at 264.02 m).
        for i in 0..n {
            x[ox + i] = i as f64 * delta + 0.3 + rng.range(-1e-6, 1e-6);
            x[ov + i] = 1.5 + rng.range(-0.05, 0.05);
            x[om + i] = rng.range(0.0, 50.0);
        }
        let j = 8; // element 9 at X = 105.9 m
        x[osh] = j as f64 * l + 0.3 + 1.0;
        let mass = |i: usize| M + x[om + i];
        let rates = |u: &[f64]| {
            let mut dx = vec![0.0; m.n_states()];
            m.rhs(0.0, &x, u, &mut dx);
            dx
        };
        let base = rates(&inputs(m.as_ref(), &[]));
        for (v_sh, r_blk) in [(0.27, 0.0), (-0.55, 0.0), (0.0, 800.0), (0.27, 800.0)] {
            let u = inputs(m.as_ref(), &[("v_sh", v_sh), ("r_blk", r_blk)]);
            let dx = rates(&u);
            let (r_cut, r_adv) = if v_sh >= 0.0 {
                (shearing_rate(v_sh), 0.0)
            } else {
                (RHO_C * W_WEB * v_sh.abs() * H_FLIT, (1.0 - ETA_L) * RHO_C * H_CUT * W_WEB * v_sh.abs())
            };
            let mut p_rate = 0.0;
            for i in 0..n {
                let vi = x[ov + i];
                let (mut dm, mut f) = (0.0, 0.0);
                if i == j {
                    dm += r_cut + r_adv;
                    f -= r_cut * (vi - v_sh) + r_adv * vi;
                }
                if i == 4 || i == 5 {
                    dm += r_blk;
                    f -= r_blk * vi;
                }
                assert!(close(dx[om + i], dm, 1e-12, 0.0), "element {}: dm/dt {} vs {dm}", i + 1, dx[om + i]);
                let want = base[ov + i] + f / mass(i);
                assert!(
                    close(dx[ov + i], want, 1e-12, 1e-12),
                    "element {}: dv/dt {} vs {want}",
                    i + 1,
                    dx[ov + i]
                );
                p_rate += mass(i) * dx[ov + i] + vi * dx[om + i];
            }
            if free {
                let want = r_cut * v_sh;
                println!("v_sh {v_sh}, r_blk {r_blk}: d/dt sum M v = {p_rate:.6} N, momentum brought in {want:.6} N");
                assert!(close(p_rate, want, 1e-9, 1e-6), "momentum rate {p_rate} vs {want}");
            }
        }
    }
}

/// The jam mass (docs/physics.md §8/§10, thesis §5.4.6): M_jam is added to each element with jam[i] = 1 as
/// moving mass, in its inertia, its gravity and its friction (at the coal coefficient on the top
/// race). On the coupled conveyor through `afc`'s System interface, at a state with the chain moving
/// and away from the teeth, every jammed element's acceleration is, by hand,
/// (T_i - T_{i-1} + d*M_i*g*sin(a) - (mu_c*m + mu_coal*(m_load + M_jam))*g*cos(a)*tanh(v/v_eps))/M_i with
/// M_i = m + m_load + M_jam, and the other elements do not change.
#[test]
fn jam_mass_adds_inertia_and_friction() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    use afc::system::{Compiled, System};
    let n = N_RED;
    let mut sys = Compiled::by_name("afc_fluid_coupling").expect("afc_fluid_coupling is compiled in");
    sys.set_param("chain.n", None, n as f64).unwrap();
    let jammed = [17usize, 18, 19]; // elements 18-20, on the top race 1 m and more before the MG
    for j in jammed {
        sys.set_param("chain.jam", Some(j + 1), 1.0).unwrap();
    }
    sys.validate().unwrap();
    let names = sys.state_names();
    let at = |s: &str| names.iter().position(|k| k == s).unwrap_or_else(|| panic!("no state {s}"));
    let (ox, ov, om) = (at("chain.x[1]"), at("chain.v[1]"), at("chain.m_load[1]"));
    let mut x = vec![0.0; sys.n_states()];
    sys.initial_state(&mut x);
    let mut rng = Rng::new(41);
    let (l, delta, lc) = (l_chain() / n as f64, F_PRE / K, l_chain());
    let shift = 2.0; // element 20 at X = 250.8 + 2 = 252.8 m; every element ahead of its teeth
    for i in 0..n {
        x[ox + i] = i as f64 * delta + shift + rng.range(0.0, 1e-8);
        x[ov + i] = 1.6 + rng.range(-0.02, 0.02);
        x[om + i] = rng.range(0.0, 100.0);
    }
    let names_in = sys.input_names();
    let mut u = sys.input_defaults();
    let k_jam = names_in.iter().position(|s| s == "M_jam").unwrap();
    let mut d0 = vec![0.0; sys.n_states()];
    sys.rhs(0.0, &x, &u, &mut d0);
    let m_jam = 2.0e4;
    u[k_jam] = m_jam;
    let mut d1 = vec![0.0; sys.n_states()];
    sys.rhs(0.0, &x, &u, &mut d1);
    let tension = |i: usize| {
        let k = (i + 1) % n;
        let e = x[ox + k] - x[ox + i] + if i == n - 1 { n as f64 * delta } else { 0.0 };
        if e >= 0.0 {
            K * e + C * (x[ov + k] - x[ov + i])
        } else {
            0.0
        }
    };
    let (sin_a, cos_a) = (GRAD / (1.0 + GRAD * GRAD).sqrt(), 1.0 / (1.0 + GRAD * GRAD).sqrt());
    for i in 0..n {
        if jammed.contains(&i) {
            let xg = (i as f64 * l + x[ox + i]).rem_euclid(lc);
            assert!(xg < L_AFC - 1.0, "element {} on the top race: X = {xg}", i + 1);
            let (ml, vi) = (x[om + i], x[ov + i]);
            let mass = M + ml + m_jam;
            let f = tension(i) - tension((i + n - 1) % n) + mass * G * sin_a
                - (MU_C * M + MU_COAL * (ml + m_jam)) * G * cos_a * (vi / V_EPS).tanh();
            println!(
                "element {}: dv/dt {:.5} m/s2 without the jam, {:.5} with {m_jam} kg (hand {:.5})",
                i + 1,
                d0[ov + i],
                d1[ov + i],
                f / mass
            );
            assert!(
                close(d1[ov + i], f / mass, 1e-9, 1e-9),
                "element {}: {} vs {}",
                i + 1,
                d1[ov + i],
                f / mass
            );
            let f0 = tension(i) - tension((i + n - 1) % n) + (M + ml) * G * sin_a
                - (MU_C * M + MU_COAL * ml) * G * cos_a * (vi / V_EPS).tanh();
            assert!(
                close(d0[ov + i], f0 / (M + ml), 1e-9, 1e-9),
                "element {} without the jam: {} vs {}",
                i + 1,
                d0[ov + i],
                f0 / (M + ml)
            );
            assert!(d1[ov + i] < -3.0, "the jam's friction decelerates the element: {}", d1[ov + i]);
        } else {
            assert_eq!(d1[ov + i], d0[ov + i], "element {} is not jammed", i + 1);
        }
        assert_eq!(d1[om + i], d0[om + i], "the jam mass is not load");
    }
}

/// Blockage (thesis §5.4.7, a load growing linearly in time): on a chain at rest without gradient the
/// elements with blk[i] = 1 gain r_blk*t each over an RK4 run (so their friction, mu_coal*r_blk*t*g*cos(a),
/// grows linearly), the others nothing, and the output r_load is the number of blocked elements times r_blk.
#[test]
fn blockage_loads_at_the_given_rate() {
    let n = N_RED;
    let mut m = model("chain_sprocket", &[("n", n as f64), ("grad", 0.0)]);
    let group = [15usize, 16, 17, 18];
    for b in group {
        m.set("blk", Some(b + 1), 1.0).unwrap();
    }
    m.validate().unwrap();
    let om = offset(m.as_ref(), "m_load");
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    let r_blk = 1234.5;
    let u = inputs(m.as_ref(), &[("r_blk", r_blk)]);
    let (dt, steps) = (1e-3, 1500);
    for k in 0..steps {
        x = rk4_step(m.as_ref(), k as f64 * dt, &x, &|_| u.clone(), dt);
    }
    let t = dt * steps as f64;
    let y = outputs(m.as_ref(), t, &x, &u);
    assert!(close(y("r_load"), group.len() as f64 * r_blk, 1e-12, 0.0));
    assert!(close(y("M_load"), group.len() as f64 * r_blk * t, 1e-10, 0.0));
    for i in 0..n {
        let want = if group.contains(&i) { r_blk * t } else { 0.0 };
        assert!(close(x[om + i], want, 1e-10, 0.0), "element {}: {} vs {want}", i + 1, x[om + i]);
    }
}

/// The pre-fill: an element whose initial position (i-1)*l lies in [X_sh0, L_afc) starts with
/// lam_coal*l, every other one with lam_cb*l, plus m_load0[i]; so the chain carries
/// lam_coal*l*(number of elements in [X_sh0, L_afc)) + lam_cb*l*(the rest), counted here.
#[test]
fn prefill_follows_the_shearer_position() {
    let n = N_RED;
    let mut m =
        model("chain_sprocket", &[("n", n as f64), ("lam_coal", 800.0), ("lam_cb", 16.0), ("X_sh0", 120.0)]);
    m.set("m_load0", Some(3), 7.0).unwrap();
    let om = offset(m.as_ref(), "m_load");
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    let l = l_chain() / n as f64;
    let mut total = 0.0;
    for i in 0..n {
        let xi = i as f64 * l;
        let want =
            if (120.0..L_AFC).contains(&xi) { 800.0 * l } else { 16.0 * l } + if i == 2 { 7.0 } else { 0.0 };
        assert!(close(x[om + i], want, 1e-12, 0.0), "element {}: {} vs {want}", i + 1, x[om + i]);
        total += want;
    }
    let u = defaults(m.as_ref());
    assert!(close(outputs(m.as_ref(), 0.0, &x, &u)("M_load"), total, 1e-12, 0.0));
}

/// Snaking (docs/physics.md §8, thesis Eq. 5.32), off by default: with snake = 0 nothing changes; with
/// snake = 1 every flight bar (elements 1, 5, 9, ...) inside the snake [X_sh + d_snk, X_sh + d_snk +
/// L_snk) gets mu_c*theta_p*T_low opposing its motion, T_low = T[i-1] the tension on its TG side
/// (computed here from the state), and no other element changes.
#[test]
fn snaking_force_on_the_flight_bars_in_the_snake() {
    let n = N_RED;
    let m0 = model("chain_sprocket", &[("n", n as f64)]);
    // A reduced chain has few elements in 20.76 m, so the snake is lengthened to 60 m for the check.
    let m1 = model("chain_sprocket", &[("n", n as f64), ("snake", 1.0), ("L_snk", 60.0), ("d_snk", -30.0)]);
    let (ox, ov, osh) = (offset(m0.as_ref(), "x"), offset(m0.as_ref(), "v"), offset(m0.as_ref(), "X_sh"));
    let mut rng = Rng::new(51);
    let (l, delta) = (l_chain() / n as f64, F_PRE / K);
    let mut x = vec![0.0; m0.n_states()];
    m0.initial_state(&mut x);
    for i in 0..n {
        x[ox + i] = i as f64 * delta + 0.3 + rng.range(0.0, 2e-5);
        x[ov + i] = 1.5 + rng.range(-0.01, 0.01);
    }
    x[osh] = 100.0; // snake on [70, 130): elements 7-10 (X = 79.5 ... 119.1 m); flight bars among them: 9
    let u = defaults(m0.as_ref());
    let (mut d0, mut d1) = (vec![0.0; m0.n_states()], vec![0.0; m0.n_states()]);
    m0.rhs(0.0, &x, &u, &mut d0);
    m1.rhs(0.0, &x, &u, &mut d1);
    let tension = |i: usize| {
        let k = (i + 1) % n;
        let e = x[ox + k] - x[ox + i] + if i == n - 1 { n as f64 * delta } else { 0.0 };
        if e >= 0.0 {
            K * e + C * (x[ov + k] - x[ov + i])
        } else {
            0.0
        }
    };
    let theta_p = 0.16f64.to_radians();
    let mut hit = 0;
    for i in 0..n {
        let xg = i as f64 * l + x[ox + i];
        let inside = (70.0..130.0).contains(&xg) && i % 4 == 0;
        let want = if inside {
            -MU_C * theta_p * tension((i + n - 1) % n) * (x[ov + i] / V_EPS).tanh() / M
        } else {
            0.0
        };
        if inside {
            hit += 1;
            println!(
                "element {} at X = {xg:.2} m: snaking changes dv/dt by {:.6} (hand {want:.6})",
                i + 1,
                d1[ov + i] - d0[ov + i]
            );
        }
        assert!(
            close(d1[ov + i] - d0[ov + i], want, 1e-9, 1e-12),
            "element {}: {} vs {want}",
            i + 1,
            d1[ov + i] - d0[ov + i]
        );
    }
    assert_eq!(hit, 1, "one flight bar in the snake");
}

/// The smooth peak tension `T_max` stays finite and within its bounds `max T <= T_max <= max T +
/// T_s*ln(n)` (T_s = 5 kN) at any tension, up to 300 MN in one link, where a log-sum-exp with a fixed
/// shift overflowed above 6 MN (the bounds of the log-sum-exp: max <= T_s ln(sum exp(T/T_s)) <=
/// max + T_s ln(n), by hand). The link tensions are computed here from the state.
#[test]
fn smooth_peak_tension_is_finite_and_bounded_at_any_tension() {
    let n = N_RED;
    let m = model("chain_sprocket", &[("n", n as f64)]);
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    let ox = offset(m.as_ref(), "x");
    let u = defaults(m.as_ref());
    let delta = F_PRE / K;
    for peak in [0.0, 1e5, 3.6e6, 6.5e6, 2e7, 3e8] {
        // Stretch link 3 (between elements 3 and 4) to carry `peak` on top of the pretension.
        let mut xs = x.clone();
        for i in 3..n {
            xs[ox + i] += peak / K;
        }
        let tensions: Vec<f64> = (0..n)
            .map(|i| {
                let e = if i + 1 < n {
                    xs[ox + i + 1] - xs[ox + i]
                } else {
                    xs[ox] - xs[ox + i] + n as f64 * delta
                };
                if e >= 0.0 {
                    K * e
                } else {
                    0.0
                }
            })
            .collect();
        let max = tensions.iter().cloned().fold(0.0, f64::max);
        let t_max = output(m.as_ref(), 0.0, &xs, &u, "T_max");
        let t_s = 5e3;
        assert!(t_max.is_finite(), "peak {peak}: T_max = {t_max}");
        assert!(
            t_max >= max * (1.0 - 1e-12) && t_max <= max + t_s * (n as f64).ln() * (1.0 + 1e-9),
            "peak {peak}: T_max {t_max}, max {max}"
        );
    }
}

/// The jam as a step force (thesis §5.4.6, eq. 5.33): F_jam acts on each element with jam[i] = 1
/// against the running direction, -F_jam, and on nothing else. On both coupled conveyors through
/// `afc`'s System interface, at a state with the chain moving, each jammed element's acceleration
/// changes by exactly that force over its mass M_i = m + m_load (by hand; the step force adds no
/// mass), and no other derivative changes.
#[test]
fn jam_step_force_acts_on_the_jam_group_only() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    use afc::system::{Compiled, System};
    let n = N_RED;
    for name in ["afc_fluid_coupling", "afc_cst"] {
        let mut sys = Compiled::by_name(name).unwrap_or_else(|| panic!("{name} is compiled in"));
        sys.set_param("chain.n", None, n as f64).unwrap();
        let jammed = [17usize, 18, 19];
        for j in jammed {
            sys.set_param("chain.jam", Some(j + 1), 1.0).unwrap();
        }
        sys.validate().unwrap();
        let names = sys.state_names();
        let at = |s: &str| names.iter().position(|k| k == s).unwrap_or_else(|| panic!("no state {s}"));
        let (ox, ov, om) = (at("chain.x[1]"), at("chain.v[1]"), at("chain.m_load[1]"));
        let mut x = vec![0.0; sys.n_states()];
        sys.initial_state(&mut x);
        let mut rng = Rng::new(43);
        let delta = F_PRE / K;
        for i in 0..n {
            x[ox + i] = i as f64 * delta + 2.0 + rng.range(0.0, 1e-8);
            // Speeds of either sign: the force does not depend on the speed.
            x[ov + i] = rng.range(-0.5, 1.6);
            x[om + i] = rng.range(0.0, 100.0);
        }
        let names_in = sys.input_names();
        let mut u = sys.input_defaults();
        let k_f =
            names_in.iter().position(|s| s == "F_jam").unwrap_or_else(|| panic!("{name}: no input F_jam"));
        let mut d0 = vec![0.0; sys.n_states()];
        sys.rhs(0.0, &x, &u, &mut d0);
        let f_jam = 4.4e5;
        u[k_f] = f_jam;
        let mut d1 = vec![0.0; sys.n_states()];
        sys.rhs(0.0, &x, &u, &mut d1);
        for k in 0..sys.n_states() {
            let i = k.wrapping_sub(ov);
            if i < n && jammed.contains(&i) {
                let want = -f_jam / (M + x[om + i]);
                assert!(
                    close(d1[k] - d0[k], want, 1e-9, 1e-9),
                    "{name}: element {}: dv/dt changes by {} (hand {want})",
                    i + 1,
                    d1[k] - d0[k]
                );
            } else {
                assert_eq!(d1[k], d0[k], "{name}: state {} does not feel the jam force", names[k]);
            }
        }
    }
}

/// The step force's momentum balance: a free chain (no gradient, no friction, no teeth in contact,
/// no load) running at v0 has the momentum P = n*m*v0 until the step at t_j, and the step force of
/// n_j elements then takes n_j*F_jam from it per second (internal tensions cancel in the sum):
/// P(t) = n*m*v0 - n_j*F_jam*(t - t_j), through zero at t_j + n*m*v0/(n_j*F_jam) (by hand: 1.112 s
/// after the step here) and on below it, since the step force is an active force that drives the
/// stopped chain backwards, as eq. 5.33 says.
#[test]
fn jam_step_force_takes_the_chain_momentum_linearly() {
    let n = N_RED;
    let mut m = model("chain_sprocket", &[("n", n as f64), ("grad", 0.0), ("mu_c", 0.0)]);
    let jammed = [10usize, 11];
    for j in jammed {
        m.set("jam", Some(j + 1), 1.0).unwrap();
    }
    m.validate().unwrap();
    let (ox, ov) = (offset(m.as_ref(), "x"), offset(m.as_ref(), "v"));
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    let (v0, f_jam, delta) = (1.0, 1000.0, F_PRE / K);
    for i in 0..n {
        // 1 um ahead of the teeth, so that no tooth touches the chain running forward.
        x[ox + i] = i as f64 * delta + 1e-6;
        x[ov + i] = v0;
    }
    // A power-of-two step, so that the step time t_j is a step boundary exactly.
    let (h, t_j) = (1.0 / 8192.0, 0.125);
    let k_f = input(m.as_ref(), "F_jam");
    let u0 = defaults(m.as_ref());
    let u = |t: f64| {
        let mut u = u0.clone();
        u[k_f] = if t >= t_j { f_jam } else { 0.0 };
        u
    };
    let momentum = |x: &[f64]| (0..n).map(|i| M * x[ov + i]).sum::<f64>();
    let (p0, nj) = (n as f64 * M * v0, jammed.len() as f64);
    let t_zero_hand = t_j + p0 / (nj * f_jam);
    let mut t_zero = None;
    let mut k = 0u64;
    while (k as f64) * h < 1.5 {
        let t = k as f64 * h;
        if t == t_j || t == 0.5 || t == 1.0 || t == 1.25 {
            // RK4's last stage before t_j already sees the step: an impulse of h/6*n_j*F_jam
            // (0.04 N s, 2e-5 of P0) is taken early.
            let want = p0 - nj * f_jam * (t - t_j).max(0.0);
            assert!(close(momentum(&x), want, 0.0, 0.05), "P({t}) = {} (hand {want})", momentum(&x));
        }
        if t_zero.is_none() && momentum(&x) < 0.0 {
            t_zero = Some(t);
        }
        x = rk4_step(m.as_ref(), t, &x, &u, h);
        k += 1;
    }
    let t_zero = t_zero.expect("the momentum passes zero");
    println!("momentum through zero at {t_zero:.5} s (hand {t_zero_hand:.5} s)");
    assert!((t_zero - t_zero_hand).abs() <= 2.0 * h, "zero at {t_zero} s, hand {t_zero_hand} s");
}

/// The conveyor studies' scenario files load, pass the scenario checks and start with their own
/// method: each is run for 2 ms of its 1730-element chain (their full runs take minutes; their
/// physics is checked on reduced chains above).
#[test]
fn study_scenarios_load_and_start() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    for name in [
        "afc_fc_jam_force",
        "afc_cst_jam_force",
        "afc_fc_table_7_1_unloaded",
        "afc_fc_table_7_1_loaded",
        "afc_fc_tl_jam",
        "afc_fc_tl_ramp",
    ] {
        let out = std::env::temp_dir().join(format!("afc-study-{name}-{}", std::process::id()));
        let overrides = afc::scenario::Overrides { t_end: Some(2e-3), ..Default::default() };
        afc::run::run_scenario(name, overrides, Some(&out), afc::run::ProgressMode::Hidden)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let csv = std::fs::read_to_string(out.join("signals.csv")).expect("signals.csv");
        assert!(csv.lines().count() > 2, "{name}: samples recorded");
        std::fs::remove_dir_all(&out).ok();
    }
}

/// Per-motor supply: V_MG and f_MG feed only the MG motors, V_TG and f_TG only the TG motor, on
/// every conveyor. Checked on the right-hand side at a random state against the motor's
/// equations written out by hand (docs/physics.md §2, thesis §3.5): the stator flux equations are
/// affine in the voltage, so raising an end's line voltage by dV changes that motor's
/// d(psi_qs)/dt by w_b*(dV/V_rated)*cos(theta_v) and d(psi_ds)/dt by -w_b*(dV/V_rated)*sin(theta_v)
/// (w_b = 2*pi*50 rad/s, V_rated 3300 V), and raising its frequency by df changes d(theta_v)/dt by
/// 2*pi*df; every other derivative stays bit for bit.
#[test]
fn per_motor_supply_feeds_its_own_end_only() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    use afc::system::{Compiled, System};
    let (w_b, v_rated) = (2.0 * std::f64::consts::PI * 50.0, 3300.0);
    for name in ["afc_fluid_coupling", "afc_cst", "afc_fc_2p2", "afc_fc_tl"] {
        let mut sys = Compiled::by_name(name).unwrap_or_else(|| panic!("{name} is compiled in"));
        sys.set_param("chain.n", None, N_RED as f64).unwrap();
        sys.validate().unwrap();
        let names = sys.state_names();
        let mut x = vec![0.0; sys.n_states()];
        sys.initial_state(&mut x);
        let mut rng = Rng::new(47);
        for (k, s) in names.iter().enumerate() {
            if s.contains(".em.") {
                x[k] = rng.range(-1.0, 1.0);
            }
        }
        let names_in = sys.input_names();
        let base = sys.input_defaults();
        let mut d0 = vec![0.0; sys.n_states()];
        sys.rhs(0.0, &x, &base, &mut d0);
        for end in ["MG", "TG"] {
            let prefix = if end == "MG" { "mg." } else { "tg." };
            let motor =
                |s: &str| format!("{prefix}{}motor.em.{s}", if name == "afc_fc_tl" { "d." } else { "" });
            let at = |s: &str| {
                names.iter().position(|k| *k == motor(s)).unwrap_or_else(|| panic!("{name}: no {}", motor(s)))
            };
            let theta = x[at("theta_v")];
            for (input, dv, df) in [(format!("V_{end}"), 40.0, 0.0), (format!("f_{end}"), 0.0, 0.5)] {
                let mut u = base.clone();
                let k_in = names_in
                    .iter()
                    .position(|s| *s == input)
                    .unwrap_or_else(|| panic!("{name}: no input {input}"));
                u[k_in] += dv + df;
                let mut d1 = vec![0.0; sys.n_states()];
                sys.rhs(0.0, &x, &u, &mut d1);
                for (k, s) in names.iter().enumerate() {
                    let want = if *s == motor("psi_qs") {
                        w_b * dv / v_rated * theta.cos()
                    } else if *s == motor("psi_ds") {
                        -w_b * dv / v_rated * theta.sin()
                    } else if *s == motor("theta_v") {
                        2.0 * std::f64::consts::PI * df
                    } else {
                        assert_eq!(d1[k], d0[k], "{name}: {input} does not reach {s}");
                        continue;
                    };
                    assert!(
                        close(d1[k] - d0[k], want, 1e-9, 1e-9),
                        "{name}: {input} changes d({s})/dt by {} (hand {want})",
                        d1[k] - d0[k]
                    );
                }
            }
        }
    }
}
