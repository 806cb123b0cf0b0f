//! `afc motor-curve`: the torque-speed curve of an induction motor model (thesis Fig. 3.3 / C.1).
//!
//! The dynamic model (by default the compiled `induction_motor_em`, whose rotor speed is an input) is
//! held at each rotor speed and integrated from rest in the synchronously rotating frame, where the
//! steady state is an equilibrium, until its transients have died away; its settled torque and RMS
//! current are plotted against the steady-state equivalent circuit computed here from the same
//! parameters ([`super::circuit`]: stator branch, magnetising branch, rotor branch `R_r/s`). The two are independent
//! routes to the same curve, so their agreement checks the per-unit model.

use std::path::{Path, PathBuf};

pub use super::circuit::Circuit;
use super::AnalysisError;
use crate::output::write_atomically;
use crate::solve::{integrate, Method, Settings};
use crate::solve::{Inputs, Schedule};
use crate::system::{open, System};

/// One point of the curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// Mechanical rotor speed, rad/s.
    pub speed: f64,
    pub slip: f64,
    /// Settled dynamic model: torque (N m) and RMS stator current (A).
    pub torque: f64,
    pub current: f64,
    /// Equivalent circuit at the same slip.
    pub torque_ec: f64,
    pub current_ec: f64,
}

/// The settled dynamic model at slip `slip`.
fn settle(
    sys: &mut dyn System,
    circuit: &Circuit,
    slip: f64,
    settle_time: f64,
) -> Result<(f64, f64), AnalysisError> {
    let w_e = 2.0 * std::f64::consts::PI * circuit.f_rated;
    sys.set_param("w", None, w_e)?;
    let names = sys.input_names();
    let defaults = sys.input_defaults();
    let mut schedules = Vec::with_capacity(names.len());
    for (n, d) in names.iter().zip(&defaults) {
        let v = match n.as_str() {
            "w_r" => (1.0 - slip) * w_e,
            "V" => circuit.v_rated,
            "f" => circuit.f_rated,
            _ => *d,
        };
        schedules.push(Schedule::constant(v)?);
    }
    if !names.iter().any(|n| n == "w_r") {
        return Err(AnalysisError::Invalid(format!(
            "`{}` has no input `w_r` (the electrical rotor speed)",
            sys.name()
        )));
    }
    let inputs = Inputs::new(schedules);
    let mut x0 = vec![0.0; sys.n_states()];
    sys.initial_state(&mut x0);
    // The steady state is an equilibrium in this frame, which RK4 reproduces exactly at any stable
    // step; 4e-4 s resolves the 50 Hz transient comfortably.
    let settings = Settings::new(Method::Rk4 { step: 4e-4 }, settle_time, settle_time);
    let outs = sys.output_names();
    let kt = outs.iter().position(|o| o == "T_e").ok_or(AnalysisError::NoMotorOutput("T_e"))?;
    let ki = outs.iter().position(|o| o == "i_s").ok_or(AnalysisError::NoMotorOutput("i_s"))?;
    let mut y = vec![0.0; outs.len()];
    let mut last = (f64::NAN, f64::NAN);
    integrate(
        sys,
        &inputs,
        &x0,
        &settings,
        &mut |s, t, x, u| {
            s.outputs(t, x, u, &mut y);
            last = (y[kt], y[ki]);
        },
        &mut |_| {},
    )?;
    Ok(last)
}

/// The curve at `n` speeds from standstill to just below synchronous speed.
pub fn curve(system: &str, n: usize, settle_time: f64) -> Result<Vec<Point>, AnalysisError> {
    if n < 2 {
        return Err(AnalysisError::Invalid(format!("--points must be at least 2, not {n}")));
    }
    let mut sys = open(system, Path::new("."))?;
    let circuit = Circuit::read(sys.as_ref())?;
    let w_sync = 2.0 * std::f64::consts::PI * circuit.f_rated * 2.0 / circuit.poles;
    let mut points = Vec::with_capacity(n);
    for k in 0..n {
        // Denser near synchronous speed, where the curve turns.
        let a = k as f64 / (n - 1) as f64;
        let slip = 1.0 - (1.0 - 0.002) * (1.0 - (1.0 - a).powi(2));
        let (torque, current) = settle(sys.as_mut(), &circuit, slip, settle_time)?;
        let (torque_ec, current_ec) = circuit.at(slip);
        points.push(Point { speed: (1.0 - slip) * w_sync, slip, torque, current, torque_ec, current_ec });
    }
    Ok(points)
}

/// Runs `afc motor-curve` and writes `results/motor_curve/` (or `out`): `curve.csv`, `summary.json`
/// and the plots.
pub fn run(system: &str, n: usize, settle_time: f64, out: Option<&Path>) -> Result<String, AnalysisError> {
    let points = curve(system, n, settle_time)?;
    let dest: PathBuf = out.map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("results/motor_curve"));
    let mut csv = String::from("speed [rad/s],speed [rpm],slip,T_e dynamic [N*m],T_e circuit [N*m],i_s dynamic [A],i_s circuit [A]\n");
    let rpm = 60.0 / (2.0 * std::f64::consts::PI);
    let mut worst: f64 = 0.0;
    for p in &points {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            p.speed,
            p.speed * rpm,
            p.slip,
            p.torque,
            p.torque_ec,
            p.current,
            p.current_ec
        ));
        worst = worst
            .max(((p.torque - p.torque_ec) / p.torque_ec).abs())
            .max(((p.current - p.current_ec) / p.current_ec).abs());
    }
    let pull_out = points.iter().cloned().fold(None::<Point>, |best, p| match best {
        Some(b) if b.torque_ec >= p.torque_ec => Some(b),
        _ => Some(p),
    });
    let locked = points.first().copied();
    let summary = serde_json::json!({
        "system": system,
        "points": points.len(),
        "settle_time_s": settle_time,
        "largest_relative_difference_dynamic_vs_circuit": worst,
        "locked_rotor": locked.map(|p| serde_json::json!({"torque_N_m": p.torque_ec, "current_A": p.current_ec})),
        "pull_out": pull_out.map(|p| serde_json::json!({"torque_N_m": p.torque_ec, "speed_rpm": p.speed * rpm})),
        "datasheet": {
            "note": "Tables C.2 and C.3 of the thesis; docs/physics.md §2 records that the Table 6.2 ohm values do not reproduce the full-load slip",
            "locked_rotor_torque_N_m": 5203.0, "locked_rotor_current_A": 1111.0,
            "pull_out_torque_N_m": 14187.0, "pull_out_speed_rpm": 1455.0,
            "full_load_torque_N_m": 5122.0, "full_load_speed_rpm": 1491.0, "full_load_current_A": 162.3
        }
    });
    let line = |label: &str, f: &dyn Fn(&Point) -> f64| crate::output::plot::Line {
        label: label.to_string(),
        points: points.iter().map(|p| (p.speed * rpm, f(p))).collect(),
    };
    let torque = crate::output::plot::Panel {
        title: "Torque-speed curve: settled dynamic model and equivalent circuit".into(),
        y_label: "T_e".into(),
        unit: "N*m".into(),
        lines: vec![line("dynamic model", &|p| p.torque), line("equivalent circuit", &|p| p.torque_ec)],
        ..Default::default()
    };
    let current = crate::output::plot::Panel {
        title: "Stator current".into(),
        y_label: "i_s".into(),
        unit: "A".into(),
        lines: vec![line("dynamic model", &|p| p.current), line("equivalent circuit", &|p| p.current_ec)],
        ..Default::default()
    };
    let against_speed =
        |panel| crate::output::plot::XyPanel { panel, size: (900, 500), x_label: "rotor speed [rpm]" };
    let torque_plot = crate::output::plot::render(&against_speed(&torque))?;
    let current_plot = crate::output::plot::render(&against_speed(&current))?;
    let summary_text = serde_json::to_string_pretty(&summary)?;
    write_atomically(&dest, |dir| {
        let w = |name: &str, text: &str| {
            std::fs::write(dir.join(name), text)
                .map_err(|source| AnalysisError::WriteNamed { name: name.to_string(), source })
        };
        w("curve.csv", &csv)?;
        w("summary.json", &summary_text)?;
        torque_plot.write(dir, "plots/torque_speed")?;
        current_plot.write(dir, "plots/current_speed")?;
        Ok::<(), AnalysisError>(())
    })?;
    let mut report = format!("wrote {}\n", dest.display());
    if let Some(p) = pull_out {
        report.push_str(&format!(
            "  pull-out torque {:.0} N m at {:.0} rpm (datasheet 14187 N m at 1455 rpm)\n",
            p.torque_ec,
            p.speed * rpm
        ));
    }
    if let Some(p) = locked {
        report.push_str(&format!(
            "  locked rotor {:.0} N m, {:.0} A (datasheet 5203 N m, 1111 A)\n",
            p.torque_ec, p.current_ec
        ));
    }
    report.push_str(&format!(
        "  settled dynamic model vs equivalent circuit: largest relative difference {worst:.1e}\n"
    ));
    Ok(report)
}
