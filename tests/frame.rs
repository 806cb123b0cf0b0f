//! The motor's reference-frame speed `w` is a modelling choice, not physics: torque, RMS stator
//! current and rotor speed during the direct-on-line start-up transient of the decoupled fluid
//! coupling drive must be the same in the stationary frame (the thesis' choice), the synchronous
//! frame and an arbitrary one. The frames differ only by a rotation of the qd variables (Krause), so
//! any difference is integration error, which at RK4 with 1e-5 s is far below the tolerance used.

use afc::solve::{integrate, Method, Settings};
use afc::solve::{Inputs, Schedule};
use afc::system::{Compiled, System};

fn start_up(frame_speed: f64) -> Vec<[f64; 3]> {
    let mut sys = Compiled(generated::by_name("fc_bench").expect("compiled in"));
    sys.set_param("drive.motor.em.w", None, frame_speed).expect("frame speed parameter");
    let names = sys.input_names();
    let defaults = sys.input_defaults();
    let schedules: Vec<Schedule> = names
        .iter()
        .zip(&defaults)
        .map(|(n, d)| {
            if n == "fill" {
                Schedule::constant(1.0).expect("finite")
            } else {
                Schedule::constant(*d).expect("finite")
            }
        })
        .collect();
    let inputs = Inputs::new(schedules);
    let mut x0 = vec![0.0; sys.n_states()];
    sys.initial_state(&mut x0);
    let outs = sys.output_names();
    let k = |name: &str| outs.iter().position(|o| o == name).unwrap_or_else(|| panic!("output {name}"));
    let (kt, ki, kw) = (k("T_e"), k("i_s"), k("w_m"));
    let mut y = vec![0.0; outs.len()];
    let mut samples = Vec::new();
    let settings = Settings::new(Method::Rk4 { step: 1e-5 }, 0.6, 0.01);
    integrate(
        &mut sys,
        &inputs,
        &x0,
        &settings,
        &mut |s, t, x, u| {
            s.outputs(t, x, u, &mut y);
            samples.push([y[kt], y[ki], y[kw]]);
        },
        &mut |_| {},
    )
    .expect("runs");
    samples
}

#[test]
fn torque_current_and_speed_do_not_depend_on_the_reference_frame() {
    let stationary = start_up(0.0);
    let w_b = 2.0 * std::f64::consts::PI * 50.0;
    for frame in [w_b, 123.4] {
        let other = start_up(frame);
        assert_eq!(stationary.len(), other.len());
        for (a, b) in stationary.iter().zip(&other) {
            // Torque swings through +-26 kN m during the transient; scale the tolerance by its size.
            assert!((a[0] - b[0]).abs() <= 1e-6 * 30_000.0, "frame {frame}: T_e {} vs {}", a[0], b[0]);
            assert!((a[1] - b[1]).abs() <= 1e-6 * 2_000.0, "frame {frame}: i_s {} vs {}", a[1], b[1]);
            assert!((a[2] - b[2]).abs() <= 1e-9 * 157.0 + 1e-9, "frame {frame}: w_m {} vs {}", a[2], b[2]);
        }
    }
}
