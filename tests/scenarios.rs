//! The built-in decoupled-drive scenarios (MODEL.md §10, thesis §7.2) run end to end through
//! `afc::run`, each checked against what the thesis describes and against independent figures. The
//! runs use the adaptive integrator (the fixed-step RK4 the files name is benchmarked in
//! `benches/drives.rs`, where the two agree to 1e-7 on the peak torque), so the suite stays fast.

use std::path::PathBuf;

use afc::run::{run_scenario, ProgressMode, Report};
use afc::scenario::Overrides;

fn run(name: &str) -> Report {
    let out: PathBuf = std::env::temp_dir().join(format!("afc-scenario-{name}-{}", std::process::id()));
    let overrides = Overrides { method: Some("adaptive".into()), ..Overrides::default() };
    let report = run_scenario(name, overrides, Some(&out), ProgressMode::Hidden).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(out.join("summary.json").exists() && out.join("signals.csv").exists() && out.join("plots/overview.svg").exists());
    std::fs::remove_dir_all(&out).ok();
    report
}

fn stat(r: &Report, signal: &str, key: &str) -> f64 {
    r.summary["signals"][signal][key].as_f64().unwrap_or_else(|| panic!("summary has no {signal}.{key}"))
}

/// The unloaded drive's sprocket runs at the motor speed over the gearbox ratio, less the coupling
/// slip; the motor runs near synchronous speed (157.08 rad/s) and the slip is small.
#[test]
fn fc_startup_reaches_no_load_speed_with_small_slip() {
    let r = run("fc_bench_startup");
    let slip = stat(&r, "slip", "final");
    let w_m = stat(&r, "w_m", "final");
    let w_s = stat(&r, "w_s", "final");
    assert!(slip > 0.0 && slip < 0.01, "no-load coupling slip {slip}");
    assert!((w_m - 157.08).abs() < 0.5, "no-load motor speed {w_m}");
    let expected = w_m * (1.0 - slip) / 30.14;
    assert!((w_s - expected).abs() < 1e-3 * expected, "sprocket speed {w_s} vs w_m (1 - s)/N = {expected}");
    assert!(r.outcome.events.is_empty(), "no event in an unloaded start-up: {:?}", r.outcome.events);
}

/// Half the drive torque at the sprocket: the coupling settles below its full-load slip (7.8 % at
/// 5122 N m, Table C.4) and the motor carries about half of its full-load torque plus losses.
#[test]
fn fc_small_step_settles_within_the_curve() {
    let r = run("fc_bench_small_step");
    let slip = stat(&r, "slip", "final");
    let t_e = stat(&r, "T_e", "final");
    assert!(slip > 0.01 && slip < 0.078, "slip after a 0.5 p.u. step {slip}");
    // 0.5 p.u. at the sprocket is 0.5 * 5122 * 0.95 N m at the motor, plus the gearbox loss b_e w.
    assert!(t_e > 0.5 * 5122.0 * 0.95 && t_e < 0.62 * 5122.0, "motor torque after the step {t_e}");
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
    assert!(t_fc_final < 0.95 * t_fc_max, "coupling torque falls past its maximum: {t_fc_final} of {t_fc_max}");
    assert!(t_e_final < t_e_max, "motor torque falls after the maximum");
    assert!(stat(&r, "T_fc", "t_max") > 20.0, "the maximum comes during the ramp");
}
