//! `afc motor-fit` on the thesis' motor datasheet (Tables C.1-C.3, data/motor_thesis.toml): the
//! single cage cannot meet every point within 2 %, the fit says which points cannot be met together,
//! the written model checks and simulates, and bad datasheet keys get errors that name them.

mod common;

use std::process::Command;

use afc::analysis::motor_fit::{self, Role, POINTS, TOLERANCE};
use common::workspace_path;

fn thesis_text() -> String {
    std::fs::read_to_string(workspace_path("data/motor_thesis.toml")).unwrap()
}

fn thesis() -> motor_fit::Datasheet {
    motor_fit::parse(&thesis_text(), "motor_thesis.toml").unwrap()
}

/// Torque (N m) at slip `s` of the circuit, computed here with real arithmetic on the rotor branch:
/// the Thevenin source seen by `R_r/s + jX_lr`, then `T = 3 |I_r|^2 (R_r/s) / w_sync`.
fn torque_by_hand(ohms: [f64; 5], s: f64) -> f64 {
    let [r_s, x_ls, r_r, x_lr, x_m] = ohms;
    let v = 3300.0 / 3f64.sqrt();
    // Z_th = jX_m (R_s + jX_ls) / (R_s + j(X_ls + X_m)); V_th = V jX_m / (R_s + j(X_ls + X_m)).
    let (dr, di) = (r_s, x_ls + x_m);
    let d2 = dr * dr + di * di;
    let (nr, ni) = (-x_m * x_ls, x_m * r_s);
    let (r_th, x_th) = ((nr * dr + ni * di) / d2, (ni * dr - nr * di) / d2);
    let v_th2 = v * v * x_m * x_m / d2;
    let i_r2 = v_th2 / ((r_th + r_r / s).powi(2) + (x_th + x_lr).powi(2));
    3.0 * i_r2 * (r_r / s) / (2.0 * std::f64::consts::PI * 50.0 * 2.0 / 4.0)
}

#[test]
fn thesis_datasheet_cannot_be_met_by_one_cage_and_the_fit_says_which_points() {
    let d = thesis();
    let f = motor_fit::fit(&d).unwrap();
    // All seven points together: the least squares miss one by far more than 2 %.
    assert!(f.all_points.1 > 0.3, "all-points fit: {}", f.all_points.1);
    // No single point is the culprit: every smallest omission has two points, and leaving out the
    // locked-rotor torque and current (the cage's standstill values) lets the rated point and the
    // breakdown torque be met.
    assert!(!f.omissions.is_empty());
    assert!(f.omissions.iter().all(|o| o.points.len() == 2), "{:?}", f.omissions);
    assert!(f.omissions.iter().any(|o| o.points == vec![4, 5]));
    assert_eq!(f.left_out(), vec![POINTS[4], POINTS[5]]);
    for r in &f.rows {
        match r.role {
            Role::Fitted => {
                assert!(r.error().abs() < TOLERANCE, "{} {} vs {}", r.point, r.model, r.datasheet)
            }
            Role::LeftOut => assert!(r.error().abs() > TOLERANCE, "{}", r.point),
            Role::Reported => {}
        }
    }
    // The single cage's standstill torque is far below the datasheet's 5203 N m.
    let lr = f.rows.iter().find(|r| r.point == POINTS[4]).unwrap();
    assert!(lr.model < 0.5 * 5203.0, "{}", lr.model);
    let verdict = f.verdict("");
    assert!(verdict.contains("cannot meet every point"), "{verdict}");
    assert!(verdict.contains("deep bars or a\ndouble cage"), "{verdict}");
}

#[test]
fn fitted_rated_torque_matches_power_over_speed_by_hand() {
    // Independent check: the rated torque is P/(2 pi n/60) = 800e3/(2 pi 1491/60) = 5123.7 N m
    // (Table C.2 lists 5122.1), and the fitted circuit's torque at the rated slip (1500 - 1491)/1500
    // = 0.006, computed here from the Thevenin source by hand, must be within 2 % of it.
    let f = motor_fit::fit(&thesis()).unwrap();
    let t_rated = 800e3 / (2.0 * std::f64::consts::PI * 1491.0 / 60.0);
    assert!((t_rated - 5123.7).abs() < 0.1);
    let t = torque_by_hand(f.ohms, 0.006);
    assert!((t / t_rated - 1.0).abs() < TOLERANCE, "{t} vs {t_rated}");
    // The closed-form breakdown torque agrees with a scan of the same hand-computed curve.
    let scan = (1..=100_000).map(|k| torque_by_hand(f.ohms, k as f64 * 1e-5)).fold(0.0, f64::max);
    let (t_max, _) = f.circuit().breakdown();
    assert!((scan / t_max - 1.0).abs() < 1e-6, "{scan} vs {t_max}");
    assert!((t_max / 14187.0 - 1.0).abs() < TOLERANCE);
}

/// Runs afc in `dir` and returns what it printed, failing the test when it fails.
fn afc_ok(dir: &std::path::Path, args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_afc")).current_dir(dir).args(args).output().unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "afc {args:?}: {text}");
    text
}

#[test]
fn written_model_checks_and_simulates() {
    let dir = tempfile::tempdir().unwrap();
    let afc = |args: &[&str]| afc_ok(dir.path(), args);
    let data = workspace_path("data/motor_thesis.toml");
    let report = afc(&["motor-fit", data.to_str().unwrap(), "--out", "motor_thesis.model"]);
    assert!(report.contains("rated current [A]"), "{report}");
    let text = std::fs::read_to_string(dir.path().join("motor_thesis.model")).unwrap();
    assert!(text.contains("model motor_thesis \""), "{text}");
    assert!(text.contains("extends induction_motor("), "{text}");
    assert!(text.contains("//   breakdown torque [N m]"), "{text}");
    assert!(afc(&["model", "check", "motor_thesis.model"]).contains("ok"));
    // The fitted values reach the flattened system.
    let f = motor_fit::fit(&thesis()).unwrap();
    let shown = afc(&["model", "show", "motor_thesis.model"]);
    assert!(shown.contains("em.R_s"), "{shown}");
    // A direct-on-line start from rest: 0.3 s, through the first current peak.
    let sim = afc(&["simulate", "motor_thesis.model", "--t-end", "0.3", "--out", "sim"]);
    assert!(dir.path().join("sim/signals.csv").exists(), "{sim}");
    // The peak is the circuit's standstill current (909 A RMS) with the DC offset of the start.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("sim/summary.json")).unwrap()).unwrap();
    let peak = summary["signals"]["i_s"]["max"].as_f64().unwrap_or_else(|| panic!("no i_s max in {summary}"));
    let i_lr = f.circuit().at(1.0).1;
    assert!(peak > i_lr && peak < 2.5 * i_lr, "peak {peak} vs locked-rotor {i_lr}");
}

fn bad(edit: (&str, &str)) -> String {
    let text = thesis_text();
    assert!(text.contains(edit.0), "{}", edit.0);
    match motor_fit::parse(&text.replacen(edit.0, edit.1, 1), "m.toml") {
        Ok(_) => panic!("accepted {edit:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_datasheet_keys_name_the_key_the_value_and_why() {
    let e = bad(("efficiency = 0.972", "efficiency = 97.2"));
    assert!(
        e.starts_with("m.toml: rated.efficiency = 97.2: must be a fraction in (0, 1) (97.2 % is 0.972)"),
        "{e}"
    );
    let e = bad(("speed_rpm = 1491.0", "speed_rpm = 1510.0"));
    assert!(
        e.contains("rated.speed_rpm = 1510: must be between 0 and the synchronous speed 1500 rpm"),
        "{e}"
    );
    let e = bad(("poles = 4", "poles = 3"));
    assert!(e.contains("motor.poles = 3: must be an even number"), "{e}");
    let e = bad(("torque_N_m = 5122.1", "torque_N_m = 5400"));
    assert!(e.contains("rated.torque_N_m = 5400: differs by more than 1 % from motor.power_kW over rated.speed_rpm, 5123.7 N m"), "{e}");
    let e = bad(("current_A = 162.3", "current_A = 180"));
    assert!(e.contains("the rated point contradicts itself"), "{e}");
    let e = bad(("current_A = 1111.0", "current_A = 100"));
    assert!(e.contains("locked_rotor.current_A = 100: must be larger than rated.current_A = 162.3"), "{e}");
    let e = bad(("torque_N_m = 14187.0", "torque_N_m = 4000"));
    assert!(
        e.contains("breakdown.torque_N_m = 4000: must be larger than the rated torque 5123.7 N m"),
        "{e}"
    );
    // Unknown and missing keys and wrong types: the TOML reader names the key and the line.
    let e = bad(("speed_rpm = 1491.0", "speed = 1491.0"));
    assert!(e.contains("unknown field `speed`") && e.contains("m.toml"), "{e}");
    let e = bad(("power_factor = 0.887", "power_factor = \"0.887\""));
    assert!(e.contains("power_factor") && e.contains("expected f64"), "{e}");
    let e = bad(("[breakdown]\ntorque_N_m = 14187.0", "[breakdown]"));
    assert!(e.contains("missing field `torque_N_m`"), "{e}");
}

#[test]
fn bad_model_name_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let data = workspace_path("data/motor_thesis.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_afc"))
        .current_dir(dir.path())
        .args(["motor-fit", data.to_str().unwrap(), "--name", "2motor"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("`2motor` cannot name the fitted model"), "{e}");
    let o = Command::new(env!("CARGO_BIN_EXE_afc"))
        .current_dir(dir.path())
        .args(["motor-fit", data.to_str().unwrap(), "--name", "m1", "--out", "m2.model"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--out m2.model: the model file must be `m1.model`"), "{e}");
}

/// A fitted motor swapped into a shipped drive with `redeclare`: the bench's drive takes it, and the
/// gearbox loss, derived from the drive's motor (`gb.T_FL = motor.em.T_FL`), follows it with no
/// second edit. The check is the fitted file's own full-load torque, read back from the flattened
/// model.
#[test]
fn a_fitted_motor_replaces_the_drives_motor_and_the_gearbox_loss_follows() {
    let dir = tempfile::tempdir().unwrap();
    let afc = |args: &[&str]| afc_ok(dir.path(), args);
    let data = workspace_path("data/motor_thesis.toml");
    afc(&["motor-fit", data.to_str().unwrap(), "--out", "motor_thesis.model"]);
    let fitted = std::fs::read_to_string(dir.path().join("motor_thesis.model")).unwrap();
    let written = |key: &str| -> f64 {
        let at = fitted.find(&format!("{key} = ")).unwrap_or_else(|| panic!("no {key} in {fitted}"));
        let rest = &fitted[at + key.len() + 3..];
        rest[..rest.find([',', ')']).unwrap()].trim().parse().unwrap()
    };
    std::fs::write(
        dir.path().join("fc_bench_fitted.model"),
        "model fc_bench_fitted \"The fluid coupling bench with the fitted motor\"\n    \
         extends fc_bench(redeclare drive.motor = motor_thesis) {\n}\n",
    )
    .unwrap();
    let shown = afc(&["model", "show", "fc_bench_fitted.model"]);
    let default = |name: &str| -> f64 {
        let line = shown
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{name}:")))
            .unwrap_or_else(|| panic!("no {name} in\n{shown}"));
        let value = line.split(" = ").nth(1).unwrap().split_whitespace().next().unwrap();
        value.parse().unwrap_or_else(|_| panic!("{line}"))
    };
    for key in ["em.R_s", "em.X_m", "em.T_FL"] {
        let flat = format!("drive.motor.{key}");
        assert!((default(&flat) - written(key)).abs() <= 1e-9 * written(key).abs(), "{flat}");
    }
    assert_eq!(default("drive.gb.T_FL"), written("em.T_FL"), "the gearbox takes the fitted motor's torque");
    assert_eq!(default("drive.gb.w_FL"), written("em.w_FL"));
    let sim = afc(&["simulate", "fc_bench_fitted.model", "--t-end", "0.5", "--out", "sim"]);
    assert!(dir.path().join("sim/signals.csv").exists(), "{sim}");
    // The conveyor of docs/language.md, with the fitted motor in both drives, two levels down.
    std::fs::write(
        dir.path().join("afc_fc_fitted.model"),
        "model afc_fc_fitted \"The fluid coupling conveyor with the fitted motor in every drive\"\n    \
         extends afc_fluid_coupling(redeclare mg.motor = motor_thesis, redeclare tg.motor = motor_thesis) {\n}\n",
    )
    .unwrap();
    assert!(afc(&["model", "check", "afc_fc_fitted.model"]).contains("ok"));
}
