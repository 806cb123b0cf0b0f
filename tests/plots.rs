//! A run's plots as a reader sees them: every panel in SVG and PNG, and the scenario's input steps
//! (a load step, a jam's onset) marked on the time panels like the model's events.

use std::process::Command;

#[test]
fn input_steps_are_marked_and_every_plot_has_a_png() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("step");
    let o = Command::new(env!("CARGO_BIN_EXE_afc"))
        .args(["run", "fc_bench_small_step", "--t-end", "21", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // scenarios/fc_bench_small_step.toml steps T_load at 20 s.
    let svg = std::fs::read_to_string(out.join("plots/01_motor_torque.svg")).unwrap();
    assert!(svg.contains("T_load step 20.000 s"), "the load step is not marked");
    let overview = std::fs::read_to_string(out.join("plots/overview.svg")).unwrap();
    assert!(overview.contains("T_load step 20.000 s"));
    let mut svgs = 0;
    for e in std::fs::read_dir(out.join("plots")).unwrap() {
        let path = e.unwrap().path();
        if path.extension().is_some_and(|x| x == "svg") {
            svgs += 1;
            let png = std::fs::read(path.with_extension("png")).unwrap();
            assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "{path:?}");
        }
    }
    assert!(svgs >= 3, "{svgs} plots");
}
