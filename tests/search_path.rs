//! The model search path of the command line: a model file outside `models/` finds its components
//! beside itself, then in the `--models` folders, then in `AFC_MODEL_PATH`'s, then in the shipped
//! `models/`. Each test runs the `afc` binary in a temporary folder, with the environment variable
//! cleared unless the test sets it.

use std::path::Path;
use std::process::{Command, Output};

fn afc(dir: &Path, args: &[&str], model_path: Option<&Path>) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_afc"));
    cmd.current_dir(dir).args(args).env_remove("AFC_MODEL_PATH");
    if let Some(p) = model_path {
        cmd.env("AFC_MODEL_PATH", p);
    }
    cmd.output().expect("the afc binary runs")
}

fn text(out: &[u8]) -> String {
    String::from_utf8_lossy(out).into_owned()
}

/// A user's folder with a model that names `part`, and a library folder that holds `part`.
fn user_and_library() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::create_dir_all(dir.path().join("user")).expect("user/");
    std::fs::create_dir_all(dir.path().join("lib")).expect("lib/");
    std::fs::write(
        dir.path().join("user/top.model"),
        "model top \"uses a part from a library\" {\n    component p = part\n    output y: 1 = p.y \"the part's output\"\n}\n",
    )
    .expect("write");
    std::fs::write(
        dir.path().join("lib/part.model"),
        "model part \"a part\" {\n    param k: 1 = 3 \"a gain\"\n    output y: 1 = 2*k \"twice the gain\"\n}\n",
    )
    .expect("write");
    dir
}

#[test]
fn a_variant_outside_models_extends_a_shipped_model() {
    // The "Variants" example of docs/language.md: the conveyor with another MG gear ratio and motor.
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::write(
        dir.path().join("afc_fc_n35.model"),
        "model afc_fc_n35 \"Fluid coupling conveyor, MG gear ratio 35\"\n    extends afc_fluid_coupling(mg.gb.N = 35, mg.motor.J = 40) {\n}\n",
    )
    .expect("write");
    let out = afc(dir.path(), &["model", "show", "afc_fc_n35.model"], None);
    let shown = text(&out.stdout);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(shown.contains("mg.gb.N: 1 = 35.0"), "{shown}");
    assert!(shown.contains("mg.motor.J: kg*m^2 = 40.0"), "{shown}");
    assert!(shown.contains("tg.gb.N: 1 = 30.14"), "the TG drive keeps the base's ratio:\n{shown}");
}

#[test]
fn models_folders_from_the_command_line_and_the_environment() {
    let dir = user_and_library();
    let top = "user/top.model";
    let alone = afc(dir.path(), &["model", "check", top], None);
    assert!(!alone.status.success(), "`part` is nowhere on the search path");
    let with_flag = afc(dir.path(), &["model", "check", top, "--models", "lib"], None);
    assert!(with_flag.status.success(), "{}", text(&with_flag.stderr));
    let with_env = afc(dir.path(), &["model", "check", top], Some(&dir.path().join("lib")));
    assert!(with_env.status.success(), "{}", text(&with_env.stderr));
    // The part is evaluated from the library: y = 2 k.
    let eval = afc(dir.path(), &["model", "eval", top, "--models", "lib", "--set", "p.k=5"], None);
    assert!(eval.status.success(), "{}", text(&eval.stderr));
    let printed = text(&eval.stdout);
    let y: f64 = printed
        .lines()
        .find_map(|l| l.trim_start().strip_prefix("y ").and_then(|r| r.split_whitespace().next()))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no output y in:\n{printed}"));
    assert_eq!(y, 10.0);
}

#[test]
fn a_component_missing_from_the_search_path() {
    let dir = user_and_library();
    let out = afc(dir.path(), &["model", "check", "user/top.model", "--models", "elsewhere"], None);
    assert!(!out.status.success());
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/models");
    insta::assert_snapshot!(text(&out.stderr).replace(shipped, "<shipped models>"));
}
