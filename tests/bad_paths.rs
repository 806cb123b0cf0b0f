//! A folder or a device given where a model or scenario file is expected is named as what it is,
//! not reported as missing (it used to read "does not exist").

use std::process::Command;

fn stderr_of(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_afc")).args(args).output().expect("afc runs");
    assert!(!out.status.success(), "{args:?} succeeded");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn a_folder_or_a_device_as_a_model_or_a_scenario() {
    let dir = tempfile::tempdir().expect("temp dir");
    let folder = dir.path().to_str().expect("utf-8 path");
    let err = stderr_of(&["simulate", folder, "--t-end", "1"]);
    assert!(err.contains("is a folder, not a model file"), "{err}");
    let err = stderr_of(&["run", &format!("{folder}/")]);
    assert!(err.contains("is a folder, not a scenario file"), "{err}");
    if std::path::Path::new("/dev/null").exists() {
        let err = stderr_of(&["simulate", "/dev/null", "--t-end", "1"]);
        assert!(err.contains("`/dev/null` is a device or another special file, not a model file"), "{err}");
        let err = stderr_of(&["run", "/dev/null"]);
        assert!(err.contains("not a scenario file"), "{err}");
    }
    let missing = format!("{folder}/missing.model");
    let err = stderr_of(&["simulate", &missing, "--t-end", "1"]);
    assert!(err.contains("does not exist"), "{err}");
}
