//! Structural parameters: a parameter whose value other defaults were computed from when the model
//! was compiled (`set tg.sp_share = 1/n_tg` in `afc_fluid_coupling`) is refused at run time, by the
//! generated code, by the interpreter and therefore by every command, with the variant to write
//! instead; the variant (`afc_fc_2p2`) has the derived default that follows. A parameter outside the
//! range its declaration gives (`in (0, 1]`) is refused before a run starts.

use std::process::Command;

#[test]
fn the_generated_model_refuses_a_structural_parameter() {
    let mut p = generated::afc_fluid_coupling::Params::default();
    let err = p.set("n_tg", None, 2.0).expect_err("n_tg is structural");
    assert!(err.contains("`n_tg` is a structural parameter of `afc_fluid_coupling`"), "{err}");
    assert!(err.contains("extends afc_fluid_coupling(n_tg = 2)"), "{err}");
    // The variant compiled with n_tg = 2 has the TG share that follows from it.
    let v = generated::afc_fc_2p2::Params::default();
    assert_eq!((v.n_tg, v.tg__sp_share), (2.0, 0.5));
    assert_eq!(p.tg__sp_share, 1.0);
}

#[test]
fn a_run_with_a_structural_parameter_is_an_error_before_it_starts() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = Command::new(env!("CARGO_BIN_EXE_afc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["run", "afc_fc_startup", "--set", "n_tg=2", "--out"])
        .arg(dir.path().join("result"))
        .output()
        .expect("afc runs");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("`n_tg` is a structural parameter"), "{stderr}");
    assert!(!dir.path().join("result").exists(), "no result folder for a refused run");
}

#[test]
fn a_parameter_outside_its_declared_range_is_refused_before_the_run() {
    // gearbox.model declares `eta_gb ... in (0, 1]`: an efficiency of 5 ran for minutes before.
    let dir = tempfile::tempdir().expect("temp dir");
    for (set, range) in
        [("drive.gb.eta_gb=5", "(0, 1] (models/gearbox.model:12)"), ("drive.motor.J=0", "(0, inf)")]
    {
        let out = Command::new(env!("CARGO_BIN_EXE_afc"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["run", "fc_bench_startup", "--set", set, "--out"])
            .arg(dir.path().join("result"))
            .output()
            .expect("afc runs");
        assert!(!out.status.success(), "{set}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("is outside its admissible range"), "{stderr}");
        assert!(stderr.contains(range), "{stderr}");
    }
}
