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

/// Torque (N m), RMS stator current (A) and input power (W) of the equivalent circuit at slip `s`.
fn equivalent_circuit(s: f64) -> (f64, f64, f64) {
    let (r_s, x_ls, r_r, x_lr, x_m) = (0.069, 0.869, 0.232, 0.829, 41.28);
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

#[test]
fn locked_rotor_is_near_the_datasheet() {
    // Tables C.2/C.3: locked rotor 5203 N m and 1111 A. docs/physics.md §2 records that the ohm values give figures
    // close to these; "close" is taken as 10 %.
    let (t, i, _) = equivalent_circuit(1.0);
    assert!(close(t, 5203.0, 0.1, 0.0), "locked-rotor torque {t}");
    assert!(close(i, 1111.0, 0.1, 0.0), "locked-rotor current {i}");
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
