//! Physics of the fluid coupling drive (docs/physics.md §1, §3, §4, §6, §10) on the compiled models
//! `fluid_coupling`, `fc_drive`, `fc_bench` and `torque_limiter`: short runs with a fixed-step RK4 (the
//! thesis' integrator, §7.6), each checked against a result that does not come from the model files:
//! the points of Table C.4 and the scaling law of §3, the steady state of a drive at no load, the
//! thesis' description of the ramp (§7.2, Fig. 7.8), a power balance with the inertias computed here
//! by hand from the thesis' data, and the torque limiter's slip torque.

mod common;

use common::*;
use generated::Model;

// Data of docs/physics.md / the thesis, written out again here so that the checks do not read the model files.
const W_D: f64 = 155.6; // design impeller speed, rad/s (§3)
const N: f64 = 30.14; // gearbox ratio (§4)
const ETA_GB: f64 = 0.95;
const T_FL: f64 = 5122.0; // motor full-load torque, N m
const W_FL: f64 = 156.0; // motor full-load speed, rad/s
const W_SYNC: f64 = 50.0 * std::f64::consts::PI; // 1500 rpm, rad/s
/// Per unit of drive torque at the sprocket, T_FL*N*eta_gb (scenarios/fc_bench_*.toml).
const T_PU: f64 = T_FL * N * ETA_GB;
/// Table C.4: slip, torque at design fill and speed.
const TABLE_C4: [(f64, f64); 4] = [(0.0, 0.0), (0.078, 5122.0), (0.75, 12930.0), (1.0, 11400.0)];

/// The bench started at speed (motor near synchronous speed, turbine just below it, fluxes zero: a
/// direct-on-line switch-on at speed), fill 1 and no load, run for `t_end`. Returns the state.
fn settled_bench(m: &dyn Model, t_end: f64) -> Vec<f64> {
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    x[state(m, "drive.motor.w_m")] = 157.0;
    x[state(m, "drive.fc.w_t")] = 156.0;
    let u = inputs(m, &[("fill", 1.0), ("T_load", 0.0)]);
    let dt = 1e-4;
    let steps = (t_end / dt).round() as usize;
    for k in 0..steps {
        x = rk4_step(m, k as f64 * dt, &x, &|_| u.clone(), dt);
    }
    x
}

/// Independent result: Table C.4 and the law T_fc = (f/f_d) T_d(s) (w_i/w_d)^2 of docs/physics.md §3, with
/// -T_fc on the impeller and +T_fc on the turbine (action and reaction).
#[test]
fn fluid_coupling_torque_is_table_c4_scaled_by_fill_and_speed_squared() {
    let m = model("fluid_coupling");
    let (wi, wt) = (state(m.as_ref(), "w_i"), state(m.as_ref(), "w_t"));
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    let (j_i, j_t) = (7.0, 5.0); // [T]
    for fill in [1.0, 0.6, 0.25] {
        for speed in [1.0, 0.9, 0.5] {
            for (s, t_d) in TABLE_C4 {
                x[wi] = speed * W_D;
                x[wt] = (1.0 - s) * speed * W_D;
                let u = inputs(m.as_ref(), &[("fill", fill)]);
                let y = outputs(m.as_ref(), 0.0, &x, &u);
                let want = fill * t_d * speed * speed;
                assert!(
                    close(y("T_fc"), want, 1e-9, 1e-9),
                    "fill {fill}, speed {speed}, slip {s}: T_fc {} want {want}",
                    y("T_fc")
                );
                assert!(close(y("slip"), s, 1e-12, 1e-12));
                assert_eq!(y("slip_out_of_range"), 0.0);
                let mut dx = vec![0.0; m.n_states()];
                m.rhs(0.0, &x, &u, &mut dx);
                assert!(close(dx[wi], -want / j_i, 1e-9, 1e-9), "impeller: {} want {}", dx[wi], -want / j_i);
                assert!(close(dx[wt], want / j_t, 1e-9, 1e-9), "turbine: {} want {}", dx[wt], want / j_t);
            }
        }
    }
    // The monotone interpolation does not overshoot the maximum of Table C.4: over [0, 1] the curve
    // peaks at 12930 N m at 75 % slip.
    let (mut best, mut at) = (f64::MIN, 0.0);
    for k in 0..=10000 {
        let s = k as f64 / 10000.0;
        x[wi] = W_D;
        x[wt] = (1.0 - s) * W_D;
        let t = outputs(m.as_ref(), 0.0, &x, &inputs(m.as_ref(), &[("fill", 1.0)]))("T_fc");
        if t > best {
            (best, at) = (t, s);
        }
    }
    assert!(close(best, 12930.0, 1e-9, 0.0) && (at - 0.75).abs() < 1e-9, "maximum {best} at slip {at}");
    // At rest the slip is finite and the torque zero; outside [0, 1] the range flag is set.
    for (w_i, w_t) in [(0.0, 0.0), (0.0, 1.0), (1e-9, 0.0)] {
        x[wi] = w_i;
        x[wt] = w_t;
        let y = outputs(m.as_ref(), 0.0, &x, &inputs(m.as_ref(), &[]));
        assert!(
            y("slip").is_finite() && y("T_fc").abs() < 1e-9,
            "at rest: slip {} torque {}",
            y("slip"),
            y("T_fc")
        );
    }
    for (s, flag) in [(-0.05, 1.0), (0.5, 0.0), (1.2, 1.0)] {
        x[wi] = W_D;
        x[wt] = (1.0 - s) * W_D;
        assert_eq!(
            outputs(m.as_ref(), 0.0, &x, &inputs(m.as_ref(), &[]))("slip_out_of_range"),
            flag,
            "slip {s}"
        );
    }
}

/// Independent result: at no load the only load on the drive is the gearbox loss b_e*w_1 (eq. 4.25,
/// b_e = (1 - eta_gb) T_FL/w_FL), so in the steady state the motor torque equals the coupling torque
/// equals b_e*w_t, the coupling slip is small (Table C.4: 5122 N m needs only 7.8 % slip, and the loss
/// is about 5 % of that), the motor runs close to synchronous speed and the sprocket turns at w_t/N.
#[test]
fn unloaded_bench_settles_with_small_slip() {
    let m = model("fc_bench");
    let x = settled_bench(m.as_ref(), 4.0);
    let u = inputs(m.as_ref(), &[("fill", 1.0), ("T_load", 0.0)]);
    let y = outputs(m.as_ref(), 4.0, &x, &u);
    let b_e = (1.0 - ETA_GB) * T_FL / W_FL;
    let (t_e, t_fc, w_m, w_t, w_s, slip) = (y("T_e"), y("T_fc"), y("w_m"), y("w_t"), y("w_s"), y("slip"));
    println!("no load: T_e {t_e:.2} N m, T_fc {t_fc:.2} N m, b_e*w_t {:.2} N m, w_m {w_m:.4} rad/s, slip {slip:.5}, w_s {w_s:.4} rad/s (w_m/N {:.4}), i_s {:.2} A", b_e * w_t, w_m / N, y("i_s"));
    assert!(slip > 0.0 && slip < 0.03, "coupling slip {slip}");
    // The motor's slip is the equivalent circuit's at its torque (tests/common/mod.rs), 9.0e-4 here
    // (0.141 rad/s below synchronous speed). Tolerance 1e-3 rad/s: after 4 s the drive still
    // settles (T_e = T_fc to 1e-3 above, so (J_m + J_i) dw_m/dt is within 0.26 N m, and the motor's
    // torque-speed slope, 5122 N m over 1.08 rad/s, turns that into 5e-5 rad/s); RK4 at 1e-4 s is
    // exact to far less. The 0.5 % bound used before admitted a slip 5.5 times too large; the
    // motor at synchronous speed is 0.14 rad/s away.
    let w_circuit = W_SYNC * (1.0 - motor_slip_at_torque(t_e));
    assert!((w_m - w_circuit).abs() < 1e-3, "motor speed {w_m} vs the circuit's {w_circuit} at {t_e} N m");
    assert!(close(t_fc, b_e * w_t, 1e-3, 0.0), "coupling torque {t_fc} vs gearbox loss {}", b_e * w_t);
    assert!(close(t_e, t_fc, 1e-3, 0.0), "motor torque {t_e} vs coupling torque {t_fc}");
    assert!(close(w_s, w_t / N, 1e-12, 0.0));
    assert!(w_s > 0.97 * w_m / N && w_s < w_m / N, "sprocket {w_s} vs no-load speed w_m/N {}", w_m / N);
    assert_eq!(y("slip_out_of_range"), 0.0);
}

/// The motor's pull-out torque from the steady-state equivalent circuit of Table 6.2 (independent of
/// the dynamic model): the maximum over slip of 3 |I_r|^2 R_r/s / w_sync.
fn pull_out_torque() -> f64 {
    pull_out().0
}

/// The pull-out torque and the slip it is reached at, in closed form: with the stator side replaced
/// by its Thevenin equivalent (V_th, R_th + jX_th), the air-gap power 3 V_th^2 (R_r/s)/((R_th +
/// R_r/s)^2 + (X_th + X_lr)^2) is largest where R_r/s = |R_th + j(X_th + X_lr)|.
fn pull_out() -> (f64, f64) {
    let (r_s, x_ls, r_r, x_lr, x_m) = (0.069, 0.869, 0.232, 0.829, 41.28);
    let v = 3300.0 / 3f64.sqrt();
    // Thevenin equivalent seen by the rotor branch.
    let (zr, zi) = (r_s, x_ls + x_m); // stator + magnetising
    let d = zr * zr + zi * zi;
    let k = x_m * x_m / d; // |jX_m/(Z_s + jX_m)|^2
    let v_th2 = v * v * k;
    // Z_th = jX_m*(r_s + jX_ls)/(r_s + j(X_ls + X_m))
    let (nr, ni) = (-x_m * x_ls, x_m * r_s);
    let r_th = (nr * zr + ni * zi) / d;
    let x_th = (ni * zr - nr * zi) / d;
    let s_max = r_r / (r_th * r_th + (x_th + x_lr).powi(2)).sqrt();
    (3.0 * v_th2 * (r_r / s_max) / ((r_th + r_r / s_max).powi(2) + (x_th + x_lr).powi(2)) / W_SYNC, s_max)
}

/// The README's pull-out row: the circuit's maximum is 19 025 N m at 1293 rpm (the closed form above;
/// tests/motor.rs finds the same maximum by searching the full circuit). The tolerance is the
/// README's printing: half a unit of the last digit, 0.5 N m and 0.5 rpm, which the maximum over 40
/// sampled speeds (18 997 N m at 1304 rpm, the row's earlier figure) is far outside.
#[test]
fn pull_out_torque_is_the_circuit_maximum() {
    let (t_po, s_max) = pull_out();
    let rpm = 1500.0 * (1.0 - s_max);
    println!("pull-out torque {t_po:.1} N m at slip {s_max:.5}, {rpm:.1} rpm");
    assert!((t_po - 19025.0).abs() <= 0.5, "pull-out torque {t_po}");
    assert!((rpm - 1293.0).abs() <= 0.5, "pull-out speed {rpm} rpm");
}

/// Independent result: the thesis' ramp on the decoupled fluid coupling drive (§7.2, Fig. 7.8): "at
/// [a time] the motor torque achieves a maximum. This point corresponds to the maximum torque that can
/// be transmitted by the fluid coupling. After the maximum torque is reached, the motor torque steadily
/// decreases until the rotation of the sprocket ceases. At this point, the slip of the fluid coupling
/// is equal to one." The coupling's maximum is Table C.4's 12930 N m at 75 % slip, scaled by fill (1)
/// and (w_i/w_d)^2; and it protects the motor: the motor torque stays below its pull-out torque.
#[test]
fn ramp_passes_the_coupling_maximum_and_the_motor_torque_falls_after_it() {
    let m = model("fc_bench");
    let mut x = settled_bench(m.as_ref(), 3.0);
    let rate = 0.25 * T_PU; // 0.25 p.u./s (docs/physics.md §10 [A])
    let u = |t: f64| inputs(m.as_ref(), &[("fill", 1.0), ("T_load", rate * t)]);
    let dt = 1e-4;
    let (mut fc_max, mut fc_max_slip, mut fc_max_curve, mut fc_max_t) = (f64::MIN, 0.0, 0.0, 0.0);
    let (mut te_max, mut te_max_t) = (f64::MIN, 0.0);
    let (mut w_m_min, mut t_stall, mut te_stall) = (f64::MAX, f64::NAN, f64::NAN);
    let mut te_prev = f64::NAN;
    let mut falling = true; // T_e never rises after its maximum (checked below)
    for k in 0..200_000 {
        let t = k as f64 * dt;
        let y = outputs(m.as_ref(), t, &x, &u(t));
        let (t_fc, t_e, slip, w_m) = (y("T_fc"), y("T_e"), y("slip"), y("w_m"));
        if t_fc > fc_max {
            (fc_max, fc_max_slip, fc_max_curve, fc_max_t) = (t_fc, slip, 12930.0 * (w_m / W_D).powi(2), t);
        }
        if t_e > te_max {
            (te_max, te_max_t) = (t_e, t);
        } else if t > te_max_t + 0.05 && t_e > te_prev + 1e-6 {
            falling = false;
        }
        te_prev = t_e;
        w_m_min = w_m_min.min(w_m);
        if slip >= 1.0 {
            (t_stall, te_stall) = (t, t_e);
            break;
        }
        x = rk4_step(m.as_ref(), t, &x, &u, dt);
    }
    let t_po = pull_out_torque();
    println!(
        "ramp: coupling maximum {fc_max:.1} N m at {fc_max_t:.4} s, slip {fc_max_slip:.4} (curve maximum at this speed {fc_max_curve:.1} N m); \
         motor maximum {te_max:.1} N m at {te_max_t:.4} s; sprocket stops (slip 1) at {t_stall:.4} s with T_e {te_stall:.1} N m; \
         lowest motor speed {w_m_min:.3} rad/s; pull-out torque (equivalent circuit) {t_po:.1} N m"
    );
    assert!(t_stall.is_finite(), "the ramp never stalled the sprocket");
    assert!(
        close(fc_max, fc_max_curve, 2e-3, 0.0),
        "coupling maximum {fc_max} vs 12930 (w_i/w_d)^2 = {fc_max_curve}"
    );
    assert!((fc_max_slip - 0.75).abs() < 0.02, "slip at the coupling maximum {fc_max_slip}");
    assert!(
        (te_max_t - fc_max_t).abs() < 0.3,
        "motor maximum at {te_max_t} s, coupling maximum at {fc_max_t} s"
    );
    assert!(te_stall < 0.95 * te_max, "motor torque at stall {te_stall} vs maximum {te_max}");
    assert!(falling, "the motor torque rose again after its maximum");
    assert!(te_max < t_po, "motor maximum {te_max} above the pull-out torque {t_po}");
    assert!(w_m_min > 0.9 * W_SYNC, "the motor slowed to {w_m_min}");
}

/// The inertias on the bench's two shafts, computed here from the thesis' data (docs/physics.md §3, §4, §6,
/// and the chain share of fc_bench: 1/3 of 183 kg/m over 2*263 + 2*1.02 m at PCD/2), and the gearbox
/// loss coefficient of eq. 4.25.
fn bench_inertias() -> (f64, f64, f64) {
    let j_motor = 37.10 + 7.0; // rotor + impeller with fluid
    let j_chain = 183.0 * (2.0 * 263.0 + 2.0 * 1.02) * (0.648f64 / 2.0).powi(2) / 3.0;
    let j_sprocket_shaft = 182.0 / 2.0 + j_chain; // half the MG sprocket + the chain share
    let j_turbine = 5.0 + 1.33 + j_sprocket_shaft / (N * N); // turbine + gearbox (J_e) + sprocket shaft
    (j_motor, j_turbine, (1.0 - ETA_GB) * T_FL / W_FL)
}

/// Independent result: the lumped inertias of the hand arithmetic (fc_drive's and fc_bench's
/// comments). With the motor unexcited (fluxes zero, so T_e = 0) and the coupling empty (fill 0), each
/// shaft decelerates under its own known torques only.
#[test]
fn lumped_inertias_match_the_hand_arithmetic() {
    let (j_motor, j_turbine, b_e) = bench_inertias();
    println!("bench: motor shaft {j_motor:.4} kg m2, turbine shaft {j_turbine:.4} kg m2, b_e {b_e:.5} N m s");
    for (name, j_t, prefix) in
        [("fc_bench", j_turbine, "drive."), ("fc_drive", 5.0 + 1.33 + 91.0 / (N * N), "")]
    {
        let m = model(name);
        let mut x = vec![0.0; m.n_states()];
        m.initial_state(&mut x);
        let (wm, wt) =
            (state(m.as_ref(), &format!("{prefix}motor.w_m")), state(m.as_ref(), &format!("{prefix}fc.w_t")));
        x[wm] = 120.0;
        x[wt] = 80.0;
        let t_load = 50_000.0;
        let u = inputs(m.as_ref(), &[("fill", 0.0), ("T_load", t_load)]);
        let mut dx = vec![0.0; m.n_states()];
        m.rhs(0.0, &x, &u, &mut dx);
        assert_eq!(dx[wm], 0.0, "{name}: no torque on the motor shaft");
        let want = -(b_e * 80.0 + t_load / N) / j_t;
        assert!(close(dx[wt], want, 1e-12, 0.0), "{name}: dw_t/dt {} want {want}", dx[wt]);
        let y = outputs(m.as_ref(), 0.0, &x, &u);
        assert!(close(y("w_s"), 80.0 / N, 1e-12, 0.0));
        if name == "fc_drive" {
            assert!(close(y("J_e"), 1.33, 1e-12, 0.0), "gearbox J_e {}", y("J_e"));
        }
    }
}

/// Independent result: the power balance of the drive's mechanics, with the inertias of the hand
/// arithmetic. At random states and inputs, the motor's air-gap power T_e*w_m goes into the kinetic
/// energy of the two shafts, the heat of the coupling T_fc*(w_i - w_t), the gearbox loss b_e*w_t^2 and
/// the load T_load*w_s. The model's own derivatives and outputs must satisfy it exactly; a wrong sign
/// of the coupling pair, a wrong gear referral or a missing inertia term breaks it.
#[test]
fn bench_mechanical_power_balances() {
    let m = model("fc_bench");
    let (j_motor, j_turbine, b_e) = bench_inertias();
    let (wm, wt) = (state(m.as_ref(), "drive.motor.w_m"), state(m.as_ref(), "drive.fc.w_t"));
    let mut rng = Rng::new(21);
    for _ in 0..200 {
        let mut x = vec![0.0; m.n_states()];
        m.initial_state(&mut x);
        for v in x.iter_mut() {
            *v = rng.range(-1.5, 1.5);
        }
        x[wm] = rng.range(0.0, 165.0);
        x[wt] = rng.range(-20.0, 165.0);
        let u = inputs(
            m.as_ref(),
            &[
                ("V", rng.range(0.0, 3600.0)),
                ("f", rng.range(10.0, 55.0)),
                ("fill", rng.range(0.0, 1.2)),
                ("T_load", rng.range(-2.0, 4.0) * T_PU),
            ],
        );
        let mut dx = vec![0.0; m.n_states()];
        let t = rng.range(0.0, 30.0);
        m.rhs(t, &x, &u, &mut dx);
        let y = outputs(m.as_ref(), t, &x, &u);
        let (w_m, w_t) = (x[wm], x[wt]);
        let p_in = y("T_e") * w_m;
        let dke = j_motor * w_m * dx[wm] + j_turbine * w_t * dx[wt];
        let p_out = y("T_fc") * (w_m - w_t) + b_e * w_t * w_t + u[input(m.as_ref(), "T_load")] * y("w_s");
        let scale = p_in.abs().max(dke.abs()).max(p_out.abs()).max(1.0);
        assert!(
            close(p_in, dke + p_out, 1e-9, 1e-9 * scale),
            "T_e w_m {p_in} vs dKE/dt + losses + load {}",
            dke + p_out
        );
    }
}

/// Independent result: the torque limiter's slip torque (its definition, thesis §4.6). The sprocket
/// half carries the bench's sprocket and chain share (3472 kg m2) and the gearbox half turns at a
/// fixed 5.2 rad/s; a load of 1.5 T_slip is applied for 0.3 s, then removed. Disabled, the coupling
/// is a linear spring whose torque rises past the slip torque; enabled, the transmitted torque
/// saturates at T_slip while the halves slip, and once the load is removed the halves re-lock and the
/// torque returns to zero (it does not keep driving the sprocket).
#[test]
fn torque_limiter_slips_at_its_slip_torque() {
    let t_slip = 2.0 * T_PU; // the file's default [A]
    for enabled in [0.0, 1.0] {
        let mut m = model("torque_limiter");
        m.set("enabled", None, enabled).expect("parameter enabled");
        m.set("J_b", None, 3472.3).expect("parameter J_b");
        let (wb, phi) = (state(m.as_ref(), "w_b"), state(m.as_ref(), "phi"));
        let mut x = vec![0.0; m.n_states()];
        m.initial_state(&mut x);
        x[wb] = 5.2;
        let load = |t: f64| if t < 0.3 { 1.5 * t_slip } else { 0.0 };
        let u = |t: f64| inputs(m.as_ref(), &[("w_a", 5.2), ("T_b", load(t))]);
        let dt = 1e-5;
        let (mut peak, mut at_03, mut slip_03) = (f64::MIN, 0.0, 0.0);
        let steps = 200_000;
        for k in 0..steps {
            let t = k as f64 * dt;
            let y = outputs(m.as_ref(), t, &x, &u(t));
            if t < 0.3 {
                peak = peak.max(y("T_tl"));
            }
            if k == 29_999 {
                (at_03, slip_03) = (y("T_tl"), y("w_slip"));
            }
            x = rk4_step(m.as_ref(), t, &x, &u, dt);
        }
        let t = steps as f64 * dt;
        let y = outputs(m.as_ref(), t, &x, &u(t));
        println!(
            "torque limiter enabled = {enabled}: peak T_tl under load {peak:.1} N m, T_tl at 0.3 s {at_03:.1} N m with slip speed {slip_03:.3} rad/s \
             (T_slip {t_slip:.1}); at 2 s T_tl {:.3} N m, w_slip {:.2e} rad/s, phi {:.3e} rad",
            y("T_tl"),
            y("w_slip"),
            x[phi]
        );
        if enabled == 1.0 {
            assert!(peak <= t_slip * (1.0 + 1e-3), "slipping: peak T_tl {peak} above T_slip {t_slip}");
            assert!(
                slip_03 > 1.0 && close(at_03, t_slip, 0.01, 0.0),
                "slipping: T_tl {at_03} at slip speed {slip_03} vs T_slip {t_slip}"
            );
            assert!(
                y("T_tl").abs() < 1e-3 * t_slip && y("w_slip").abs() < 1e-3,
                "after the load: T_tl {}, w_slip {}",
                y("T_tl"),
                y("w_slip")
            );
        } else {
            assert!(peak > 1.5 * t_slip, "disabled: peak T_tl {peak}");
            assert!(y("w_slip").abs() < 1e-3, "disabled: w_slip {}", y("w_slip"));
        }
    }
}

/// The torque limiting coupling in the drive (models/fc_drive_tl.model, thesis §4.6). Independent
/// results: the slip torque by hand from the drive's rating, T_slip = 2*T_FL*N*eta_gb = 293 316 N m;
/// below it the coupling holds (sprocket and gearbox output at one speed, the coupling carrying the
/// load torque, no slip energy); above it the transmitted torque is T_slip and the slip energy is
/// the work of that torque on the slip speed, E = integral of T_tl*w_slip dt (computed here from the
/// outputs by the trapezoid rule, against the model's own state E_slip).
#[test]
fn drive_with_torque_limiter_holds_below_and_slips_at_twice_the_drive_torque() {
    let m = model("fc_drive_tl");
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    // Started at speed as the bench above, so that the motor need not run up.
    x[state(m.as_ref(), "d.motor.w_m")] = 157.0;
    x[state(m.as_ref(), "d.fc.w_t")] = 156.0;
    x[state(m.as_ref(), "lim.w_b")] = 156.0 / N;
    let t_slip = 2.0 * T_PU;
    let at = |t_load: f64| inputs(m.as_ref(), &[("fill", 1.0), ("T_load", t_load)]);
    // Locked: half the drive torque, settled over 4 s.
    let (dt, mut t) = (5e-5, 0.0);
    let u = at(0.5 * T_PU);
    let mut e_3s = f64::NAN;
    while t < 4.0 - 0.5 * dt {
        x = rk4_step(m.as_ref(), t, &x, &|_| u.clone(), dt);
        t += dt;
        if e_3s.is_nan() && t >= 3.0 {
            e_3s = outputs(m.as_ref(), t, &x, &u)("E_tl");
        }
    }
    let y = outputs(m.as_ref(), t, &x, &u);
    println!(
        "locked: T_tl {:.1} N m, w_slip {:.2e} rad/s, E_slip {:.3e} J",
        y("T_tl"),
        y("w_slip"),
        y("E_tl")
    );
    assert!(close(y("T_tl"), 0.5 * T_PU, 1e-3, 0.0), "the locked coupling carries the load: {}", y("T_tl"));
    assert!(y("w_slip").abs() < 1e-4 && close(y("w_s"), y("w_gb"), 1e-4, 0.0), "locked: {}", y("w_slip"));
    // The switch-on transient slips a little (some 15 J); settled, the coupling adds nothing.
    let e_locked = y("E_tl");
    assert!(
        e_locked - e_3s < 1e-3,
        "no slip energy while locked: {} J over the last second",
        e_locked - e_3s
    );
    // Slipping: three times the drive torque for 50 ms.
    let (dt, u) = (1e-5, at(3.0 * T_PU));
    let (mut e_hand, mut p_prev) = (0.0, y("T_tl") * y("w_slip"));
    let t0 = t;
    while t < t0 + 0.05 - 0.5 * dt {
        x = rk4_step(m.as_ref(), t, &x, &|_| u.clone(), dt);
        t += dt;
        let y = outputs(m.as_ref(), t, &x, &u);
        let p = y("T_tl") * y("w_slip");
        e_hand += 0.5 * dt * (p + p_prev);
        p_prev = p;
    }
    let y = outputs(m.as_ref(), t, &x, &u);
    println!(
        "slipping: T_tl {:.1} N m (hand {t_slip:.1}), w_slip {:.2} rad/s, E_slip {:.1} J (work {e_hand:.1} J)",
        y("T_tl"),
        y("w_slip"),
        y("E_tl") - e_locked
    );
    assert!(y("w_slip") > 1.0, "the coupling slips: {}", y("w_slip"));
    assert!(close(y("T_tl"), t_slip, 5e-3, 0.0), "slip torque {} vs {t_slip}", y("T_tl"));
    assert!(
        close(y("E_tl") - e_locked, e_hand, 2e-2, 0.0),
        "slip energy {} vs {e_hand}",
        y("E_tl") - e_locked
    );
}
