//! The built-in decoupled-drive scenarios (docs/physics.md §10, thesis §7.2) run end to end through
//! `afc::run`, each checked against what the thesis describes and against independent figures. The
//! runs use the adaptive integrator (the fixed-step RK4 the files name is benchmarked in
//! `benches/drives.rs`, where the two agree to 1e-7 on the peak torque), so the suite stays fast.

mod common;

use common::column;

use std::path::PathBuf;

use afc::run::{run_scenario, ProgressMode, Report};
use afc::scenario::Overrides;

fn run(name: &str) -> Report {
    run_with_csv(name).0
}

/// The run's report and its `signals.csv`.
fn run_with_csv(name: &str) -> (Report, String) {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    let out: PathBuf = std::env::temp_dir().join(format!("afc-scenario-{name}-{}", std::process::id()));
    let overrides = Overrides { method: Some("adaptive".into()), ..Overrides::default() };
    let report = run_scenario(name, overrides, Some(&out), ProgressMode::Hidden)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(out.join("summary.json").exists() && out.join("plots/overview.svg").exists());
    let csv = std::fs::read_to_string(out.join("signals.csv")).expect("signals.csv");
    std::fs::remove_dir_all(&out).ok();
    (report, csv)
}

fn stat(r: &Report, signal: &str, key: &str) -> f64 {
    r.summary["signals"][signal][key].as_f64().unwrap_or_else(|| panic!("summary has no {signal}.{key}"))
}

/// The unloaded drive's sprocket runs at the motor speed over the gearbox ratio, less the coupling
/// slip; the motor runs at the speed the equivalent circuit gives for its torque. Independent check:
/// the steady-state circuit of Table 6.2 (tests/common/mod.rs, `motor_slip_at_torque`) at the final
/// motor torque (257 N m: the gearbox loss) gives the slip, 9.0e-4 (w_sync - w_m = 0.141 rad/s).
/// Tolerance: 5e-4 rad/s, three times the run's error (rtol 1e-6 of 157 rad/s, 1.6e-4 rad/s); what
/// is left of the start-up at 30 s is far less (the fill ramp ends at 15 s; the two agree to 1e-5
/// rad/s). It fails the wrong answers: the motor at synchronous speed (0.14 away), or a slip off by
/// a tenth (0.014 away).
#[test]
fn fc_startup_reaches_no_load_speed_with_small_slip() {
    let r = run("fc_bench_startup");
    let slip = stat(&r, "slip", "final");
    let w_m = stat(&r, "w_m", "final");
    let w_s = stat(&r, "w_s", "final");
    let t_e = stat(&r, "T_e", "final");
    let w_sync = 50.0 * std::f64::consts::PI;
    let w_circuit = w_sync * (1.0 - common::motor_slip_at_torque(t_e));
    println!("no load: T_e {t_e:.3} N m, w_m {w_m:.5} rad/s, circuit {w_circuit:.5} rad/s, coupling slip {slip:.5}");
    assert!(slip > 0.0 && slip < 0.01, "no-load coupling slip {slip}");
    assert!(
        (w_m - w_circuit).abs() < 5e-4,
        "no-load motor speed {w_m} vs the circuit's {w_circuit} at {t_e} N m"
    );
    let expected = w_m * (1.0 - slip) / 30.14;
    // The coupling slip is defined from the two speeds, so this holds to rounding.
    assert!((w_s - expected).abs() < 1e-9 * expected, "sprocket speed {w_s} vs w_m (1 - s)/N = {expected}");
    assert!(r.outcome.events.is_empty(), "no event in an unloaded start-up: {:?}", r.outcome.events);
}

/// Half the drive torque at the sprocket: the coupling settles below its full-load slip (7.8 % at
/// 5122 N m, Table C.4) and the motor carries the load referred to its shaft plus the gearbox loss.
/// Independent check, the steady-state torque balance of the shafts (docs/physics.md §4, §6): T_e =
/// T_fc = T_load/N + b_e*w_t, with T_load = 73329.1 N m, N = 30.14, b_e = (1 - eta_gb) T_FL/w_FL =
/// 1.6417 N m s and w_t = N*w_s, 2679.57 N m. Tolerance: 0.1 N m (4e-5). The run's error is rtol
/// 1e-6 of 2680 N m, 3e-3 N m; what is left of the step's transient 5 s after it, (J_m + J_i)
/// dw_m/dt from the motor's acceleration over the last second (printed: 7e-8 rad/s^2 times 44.1 kg
/// m2), 3e-6 N m; the drive takes b_e from its motor's full-load point, which the printed 5122 N m
/// and 156 rad/s round, and the two agree to 0.015 N m. The wrong answers it fails: the gearbox
/// loss dropped (246 N m away), the load referred through eta_gb (128 N m), any torque but the
/// balance in the range the test accepted before (2433-3176 N m).
#[test]
fn fc_small_step_settles_within_the_curve() {
    let (r, csv) = run_with_csv("fc_bench_small_step");
    let slip = stat(&r, "slip", "final");
    let t_e = stat(&r, "T_e", "final");
    let w_s = stat(&r, "w_s", "final");
    assert!(slip > 0.01 && slip < 0.078, "slip after a 0.5 p.u. step {slip}");
    let b_e = 0.05 * 5122.0 / 156.0;
    let want = 73329.113 / 30.14 + b_e * 30.14 * w_s;
    let w_m = column(&csv, "w_m [rad/s]");
    let (a, b) = (w_m[w_m.len() - 1001], w_m[w_m.len() - 1]);
    println!("after the step: T_e {t_e:.3} N m, balance {want:.3} N m, motor dw/dt over the last second {:e} rad/s^2", (b.1 - a.1) / (b.0 - a.0));
    assert!((t_e - want).abs() < 0.1, "motor torque after the step {t_e} vs the balance {want}");
    assert!(r.outcome.events.is_empty());
}

/// Three times the drive torque exceeds what the coupling can transmit (12930 N m at design speed
/// is about 2.5 p.u. at the sprocket): the turbine stops and turns back, which the fluid coupling
/// model logs as the slip leaving [0, 1], after the step at 20 s.
#[test]
fn fc_large_step_stalls_the_turbine_and_says_so() {
    let r = run("fc_bench_large_step");
    let e = r.outcome.events.first().expect("the slip leaves [0, 1]");
    assert!(e.description.contains("w_t < 0"), "{}", e.description);
    assert!(e.time > 20.0 && e.time < 21.0, "stall at {}", e.time);
}

/// Under the ramp the coupling passes its maximum torque (12930 N m at design speed, scaled by
/// (w_i/w_d)^2) and the motor torque falls after it: the thesis' ramp result (§7.2).
#[test]
fn fc_ramp_passes_the_coupling_maximum() {
    let r = run("fc_bench_ramp");
    let t_fc_max = stat(&r, "T_fc", "max");
    let t_fc_final = stat(&r, "T_fc", "final");
    let t_e_max = stat(&r, "T_e", "max");
    let t_e_final = stat(&r, "T_e", "final");
    assert!(t_fc_max > 0.9 * 12930.0 && t_fc_max < 12930.0, "coupling maximum {t_fc_max}");
    assert!(
        t_fc_final < 0.95 * t_fc_max,
        "coupling torque falls past its maximum: {t_fc_final} of {t_fc_max}"
    );
    assert!(t_e_final < t_e_max, "motor torque falls after the maximum");
    assert!(stat(&r, "T_fc", "t_max") > 20.0, "the maximum comes during the ramp");
}

/// The CST start-up follows the reference ramp to 5.2 rad/s at the sprocket with the motor near
/// no-load, and nothing trips.
#[test]
fn cst_startup_tracks_the_reference() {
    let r = run("cst_bench_startup");
    let w_s = stat(&r, "w_s", "final");
    assert!((w_s - 5.2).abs() < 0.05, "sprocket speed after start-up {w_s}");
    assert!(stat(&r, "tripped", "max") == 0.0 && r.outcome.events.is_empty());
    assert!(stat(&r, "T_e", "final") < 0.1 * 5122.0, "unloaded motor torque");
}

/// The small step is recovered by the controller (proportional, then integral action): no trip,
/// the sprocket back within 0.05 rad/s of the reference (the motor's own slip at that load limits it
/// to w_m/30 with the ring held).
#[test]
fn cst_small_step_recovers_without_a_trip() {
    let (r, csv) = run_with_csv("cst_bench_small_step");
    assert!(r.outcome.events.is_empty(), "{:?}", r.outcome.events);
    let w_s = stat(&r, "w_s", "final");
    assert!((w_s - 5.2).abs() < 0.05, "sprocket speed after the step {w_s}");
    let after: Vec<(f64, f64)> =
        column(&csv, "w_s [rad/s]").into_iter().filter(|(t, _)| *t >= 30.0).collect();
    let (t_min, w_min) = after.iter().cloned().fold((0.0, f64::MAX), |a, b| if b.1 < a.1 { b } else { a });
    assert!(w_min > 5.2 - 1.0, "the speed error stays below the critical 1 rad/s: {w_min}");
    // Proportional then integral action: the dip is early, and the speed later recovers past the
    // proportional level.
    assert!(t_min < 30.5, "the largest dip comes in the proportional response, at {t_min} s");
    let late = after.iter().filter(|(t, _)| *t > 33.0).map(|p| p.1).fold(f64::MAX, f64::min);
    assert!(5.2 - late < 0.3 * (5.2 - w_min), "integral action recovers the speed: {late} vs dip {w_min}");
}

/// The large step saturates the clutch, the speed error passes 1 rad/s, the safety switch trips and
/// releases the ring, and the motor goes back to its no-load torque (docs/physics.md §5).
#[test]
fn cst_large_step_trips_and_unloads_the_motor() {
    let r = run("cst_bench_large_step");
    let e = r.outcome.events.first().expect("the safety switch trips");
    assert!(e.description.contains("dw_crit"), "{}", e.description);
    assert!(e.time > 30.0 && e.time < 30.5, "trip at {}", e.time);
    assert_eq!(stat(&r, "tripped", "final"), 1.0);
    assert!(stat(&r, "T_e", "final") < 0.1 * 5122.0, "motor torque after the trip");
}

/// Under the ramp the saturated clutch holds the motor current near twice full-load current
/// (2 * 162.3 A) until the trip. A calibration check, not a validation: the clutch's K_t was derived
/// from this target (models/cst_clutch.model), so the test shows the scenario reaches it. +-3 % is
/// how the thesis' "about twice" is read; the rounding of K_t in that derivation (8513 to 8500 N m/V)
/// accounts for 0.15 % of it.
#[test]
fn cst_ramp_holds_twice_full_load_current_then_trips() {
    let (r, csv) = run_with_csv("cst_bench_ramp");
    let e = r.outcome.events.first().expect("the ramp ends in a trip");
    let t_trip = e.time;
    assert!(t_trip > 35.0 && t_trip < 41.0, "trip at {t_trip}");
    // The last 0.3 s before the trip: the clutch slips at its saturated torque.
    let plateau: Vec<f64> = column(&csv, "i_s [A]")
        .into_iter()
        .filter(|(t, _)| *t > t_trip - 0.3 && *t < t_trip)
        .map(|(_, i)| i)
        .collect();
    assert!(!plateau.is_empty());
    for i in plateau {
        assert!(
            (i - 2.0 * 162.3).abs() < 0.03 * 2.0 * 162.3,
            "current {i} A before the trip, not near 2 * 162.3 A"
        );
    }
    // Before the ramp and after the start-up the current never exceeds that band.
    let before: f64 = column(&csv, "i_s [A]")
        .into_iter()
        .filter(|(t, _)| *t > 26.0 && *t < t_trip - 0.3)
        .map(|(_, i)| i)
        .fold(0.0, f64::max);
    assert!(before < 1.03 * 2.0 * 162.3, "current {before} A above the saturation band before the trip");
}
