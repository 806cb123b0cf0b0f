//! Replays the stored fuzz inputs through the harness on stable Rust: every file of
//! `fuzz/regressions/<target>/` (inputs that once crashed, hung or ran out of memory, and the small
//! curated seeds) and the seed folders the fuzz runs start from (`models/` for the model targets,
//! `scenarios/` and `sweeps/` for theirs). A panic fails the test and names the file; an input
//! that is refused with an error passes.

use std::path::{Path, PathBuf};

/// The seed folders of a target, relative to the repository root (as `fuzz/run` passes them).
fn seed_dirs(target: &str) -> &'static [&'static str] {
    match target {
        "scenario" => &["scenarios"],
        "sweep" => &["sweeps"],
        _ => &["models"],
    }
}

fn files_in(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut files: Vec<PathBuf> =
        entries.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.is_file()).collect();
    files.sort();
    files
}

fn replay(target: &str, run: fn(&[u8])) -> usize {
    let root = fuzz_harness::repo_dir();
    let mut files = files_in(&root.join("fuzz/regressions").join(target));
    for dir in seed_dirs(target) {
        files.extend(files_in(&root.join(dir)));
    }
    for file in &files {
        let data = std::fs::read(file).unwrap();
        let outcome = std::panic::catch_unwind(|| run(&data));
        assert!(outcome.is_ok(), "fuzz target `{target}` panicked on {}", file.display());
    }
    files.len()
}

#[test]
fn every_stored_input_replays_without_a_panic() {
    for (target, run) in fuzz_harness::TARGETS {
        let n = replay(target, run);
        // The seed folders are never empty, so a wrong path cannot make this pass vacuously.
        assert!(n > 0, "no inputs found for fuzz target `{target}`");
        eprintln!("{target}: {n} inputs replayed");
    }
}

#[test]
fn every_target_has_a_regression_folder() {
    let root = fuzz_harness::repo_dir().join("fuzz/regressions");
    for (target, _) in fuzz_harness::TARGETS {
        assert!(root.join(target).is_dir(), "fuzz/regressions/{target}/ is missing");
    }
}
