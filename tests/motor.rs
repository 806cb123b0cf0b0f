//! The per-unit induction motor (docs/physics.md §2) held at a fixed rotor speed and integrated to steady
//! state reproduces the steady-state equivalent circuit (stator branch, magnetising branch, rotor
//! branch R_r/s) for torque, RMS stator current and input power to 1e-4 relative. The circuit is
//! computed here independently with complex arithmetic from the ohm values of Table 6.2.

mod common;

use common::*;
use generated::Model;

#[derive(Clone, Copy, Debug)]
struct C(f64, f64);

impl C {
    fn add(self, o: C) -> C {
        C(self.0 + o.0, self.1 + o.1)
    }
    fn mul(self, o: C) -> C {
        C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    fn div(self, o: C) -> C {
        let d = o.0 * o.0 + o.1 * o.1;
        C((self.0 * o.0 + self.1 * o.1) / d, (self.1 * o.0 - self.0 * o.1) / d)
    }
    fn abs(self) -> f64 {
        self.0.hypot(self.1)
    }
}

/// The ohm values of Table 6.2: R_s, X_ls, R_r, X_lr, X_m.
const OHMS: [f64; 5] = [0.069, 0.869, 0.232, 0.829, 41.28];

/// Torque (N m), RMS stator current (A) and input power (W) of the equivalent circuit at slip `s`.
fn equivalent_circuit(s: f64) -> (f64, f64, f64) {
    equivalent_circuit_with(OHMS, s)
}

/// The same with the given ohm values.
fn equivalent_circuit_with(ohms: [f64; 5], s: f64) -> (f64, f64, f64) {
    let [r_s, x_ls, r_r, x_lr, x_m] = ohms;
    let v_phase = 3300.0 / 3f64.sqrt();
    let w_sync_mech = 2.0 * std::f64::consts::PI * 50.0 * 2.0 / 4.0;
    let z_m = C(0.0, x_m);
    let z_r = C(r_r / s, x_lr);
    let z_par = z_m.mul(z_r).div(z_m.add(z_r));
    let z = C(r_s, x_ls).add(z_par);
    let i_s = C(v_phase, 0.0).div(z);
    let i_r = i_s.mul(z_m).div(z_m.add(z_r));
    let torque = 3.0 * i_r.abs().powi(2) * r_r / s / w_sync_mech;
    let power = 3.0 * v_phase * i_s.0;
    (torque, i_s.abs(), power)
}

/// Fixed-step RK4 from t = 0 to `t_end` with constant inputs.
fn rk4(m: &dyn Model, x: &mut Vec<f64>, u: &[f64], t_end: f64, dt: f64) {
    let steps = (t_end / dt).round() as usize;
    for step in 0..steps {
        *x = rk4_step(m, step as f64 * dt, x, &|_| u.to_vec(), dt);
    }
}

fn settle(slip: f64) -> (f64, f64, f64) {
    let mut m = generated::by_name("induction_motor_em").expect("compiled in");
    // The synchronously rotating frame makes the steady state a constant state; torque, current and
    // power do not depend on the frame.
    let w_e = 2.0 * std::f64::consts::PI * 50.0;
    m.set("w", None, w_e).expect("frame speed parameter");
    let mut u: Vec<f64> = m.inputs().iter().map(|i| i.default).collect();
    let k = m.inputs().iter().position(|i| i.name == "w_r").expect("input w_r");
    u[k] = (1.0 - slip) * w_e;
    let mut x = vec![0.0; m.n_states()];
    m.initial_state(&mut x);
    // The slowest electrical mode near standstill decays at about 0.43 1/s (an eigenvalue of the
    // generated Jacobian), so 30 s leaves less than 1e-5 of the start-up transient. The steady state
    // is an equilibrium in this frame, which RK4 reproduces exactly whatever its step.
    rk4(m.as_ref(), &mut x, &u, 30.0, 4e-4);
    let mut y = vec![0.0; m.outputs().len()];
    m.eval_outputs(30.0, &x, &u, &mut y);
    let out = |name: &str| y[m.outputs().iter().position(|o| o.name == name).expect("output")];
    (out("T_e"), out("i_s"), out("P_in"))
}

#[test]
fn settled_motor_reproduces_the_equivalent_circuit() {
    for slip in [0.01, 0.05, 0.3, 1.0] {
        let (t, i, p) = settle(slip);
        let (t_ec, i_ec, p_ec) = equivalent_circuit(slip);
        assert!(close(t, t_ec, 1e-4, 0.0), "slip {slip}: torque {t} vs equivalent circuit {t_ec}");
        assert!(close(i, i_ec, 1e-4, 0.0), "slip {slip}: current {i} vs equivalent circuit {i_ec}");
        assert!(close(p, p_ec, 1e-4, 0.0), "slip {slip}: power {p} vs equivalent circuit {p_ec}");
    }
}

/// The locked rotor: the dynamic model settled at slip 1 against the datasheet (Tables C.2/C.3:
/// 5203 N m and 1111 A). What the model gives is pinned to the README's row (5298 N m, 1115 A) at
/// its printing, half a unit of the last digit. The datasheet is the independent side, and how far
/// it may lie from the model follows from the model's own data: Table 6.2 prints the ohm values to
/// three decimals (X_m to two), so each is uncertain by half a unit of its last digit, and the sum
/// of the figures' changes over those five half-units (computed here: 0.33 % of the torque, 0.07 %
/// of the current) bounds what the printing explains. The datasheet lies outside both bands (1.8 %
/// and 0.4 % off): the documented discrepancy of docs/physics.md §2 (the ohm values do not
/// reproduce the datasheet), asserted so that a change of either side shows. The wrong answers
/// this separates: the line instead of the phase voltage (3x the torque), any ohm value off by a
/// few per cent, or a circuit that happened to match the datasheet.
#[test]
fn locked_rotor_against_the_datasheet() {
    let (t, i, _) = settle(1.0);
    let (t_ec, i_ec, _) = equivalent_circuit(1.0);
    let (mut band_t, mut band_i) = (0.0, 0.0);
    for (k, half_unit) in [0.0005, 0.0005, 0.0005, 0.0005, 0.005].into_iter().enumerate() {
        let mut ohms = OHMS;
        ohms[k] += half_unit;
        let (tp, ip, _) = equivalent_circuit_with(ohms, 1.0);
        band_t += (tp - t_ec).abs() / t_ec;
        band_i += (ip - i_ec).abs() / i_ec;
    }
    let (off_t, off_i) = ((t - 5203.0) / 5203.0, (i - 1111.0) / 1111.0);
    println!(
        "locked rotor: {t:.2} N m, {i:.2} A (circuit {t_ec:.2}, {i_ec:.2}); datasheet off by {:.2} % and {:.2} %; \
         rounding band of the ohm values {:.2} % and {:.2} %",
        100.0 * off_t,
        100.0 * off_i,
        100.0 * band_t,
        100.0 * band_i
    );
    assert!((t - 5298.0).abs() <= 0.5, "locked-rotor torque {t}");
    assert!((i - 1115.0).abs() <= 0.5, "locked-rotor current {i}");
    assert!(off_i.abs() > band_i, "current {i} A vs datasheet 1111 A: {off_i} inside the band {band_i}");
    assert!(off_t.abs() > band_t, "torque {t} N m vs datasheet 5203 N m: {off_t} inside the band {band_t}");
}

/// The pull-out torque found by searching the full equivalent circuit (golden section over slip,
/// to 1e-12): 19 025 N m at 1293 rpm, the same as tests/drives.rs' closed form through the
/// Thevenin equivalent (two routes to one number), at the README's printing (0.5 N m, 0.5 rpm).
#[test]
fn pull_out_torque_by_search_of_the_full_circuit() {
    let torque = |s: f64| equivalent_circuit(s).0;
    let golden = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (1e-3, 1.0);
    while b - a > 1e-12 {
        let (c, d) = (b - golden * (b - a), a + golden * (b - a));
        if torque(c) > torque(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let s = 0.5 * (a + b);
    let (t, rpm) = (torque(s), 1500.0 * (1.0 - s));
    println!("pull-out torque (search) {t:.2} N m at {rpm:.2} rpm");
    assert!((t - 19025.0).abs() <= 0.5 && (rpm - 1293.0).abs() <= 0.5, "{t} N m at {rpm} rpm");
}

/// `afc motor-curve` settles the dynamic model at each speed and writes the curve with the
/// equivalent circuit beside it: the two agree to 1e-4 at every point (same independent check as
/// above, through the command line).
#[test]
fn motor_curve_command_writes_the_curve() {
    let out = std::env::temp_dir().join(format!("afc-motor-curve-{}", std::process::id()));
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
        .args(["motor-curve", "--points", "4", "--out"])
        .arg(&out)
        .status()
        .expect("afc runs");
    assert!(status.success());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    let worst = summary["largest_relative_difference_dynamic_vs_circuit"].as_f64().expect("number");
    assert!(worst < 1e-4, "dynamic vs circuit {worst}");
    let csv = std::fs::read_to_string(out.join("curve.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 5, "header and four speeds");
    assert!(out.join("plots/torque_speed.svg").exists());
    std::fs::remove_dir_all(&out).ok();
}
