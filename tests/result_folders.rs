//! Result folders written safely, through the afc binary: a second writer of the same `--out`
//! fails at once and the first one's result is complete; the leftovers of a killed run (a
//! temporary folder, a result left only under its aside name) are cleaned up or restored by the
//! next run; and only folders that afc marked are replaced.

use std::path::Path;
use std::process::{Command, Output};

mod common;

fn afc(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_afc")).current_dir(dir).args(args).output().expect("afc runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

const SIMULATE: [&str; 7] = ["simulate", "decay.model", "--t-end", "1", "--step", "1e-3", "--out"];

fn simulate_into(dir: &Path, out: &str) -> Output {
    let mut args = SIMULATE.to_vec();
    args.push(out);
    afc(dir, &args)
}

fn setup() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::write(dir.path().join("decay.model"), common::DECAY).expect("write");
    dir
}

#[test]
fn a_result_is_marked_and_leaves_nothing_beside_it() {
    let dir = setup();
    let out = simulate_into(dir.path(), "r/decay");
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(dir.path().join("r/decay/.afc-result").is_file());
    // Replaced by the next run, with no temporary folder and no lock file left in r/.
    let out = simulate_into(dir.path(), "r/decay");
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(names(&dir.path().join("r")), ["decay"]);
}

#[test]
fn a_folder_afc_did_not_mark_is_not_replaced() {
    let dir = setup();
    // `{}` as summary.json with other files beside it was replaced, losing them.
    std::fs::create_dir(dir.path().join("mine")).unwrap();
    std::fs::write(dir.path().join("mine/summary.json"), "{}").unwrap();
    std::fs::write(dir.path().join("mine/notes.txt"), "keep").unwrap();
    let out = simulate_into(dir.path(), "mine");
    assert_eq!(out.status.code(), Some(1));
    let e = stderr(&out);
    assert!(e.contains("`mine` holds a summary.json but has no `.afc-result` mark"), "{e}");
    assert!(e.contains("remove it or choose another --out"), "{e}");
    assert_eq!(names(&dir.path().join("mine")), ["notes.txt", "summary.json"]);
}

#[test]
fn a_killed_run_s_temporary_folder_is_removed_by_the_next_run() {
    let dir = setup();
    let r = dir.path().join("r");
    std::fs::create_dir(&r).unwrap();
    // What a kill while writing leaves: a hidden, half-written folder (older afc versions named it
    // with the process id and a time stamp), and the lock file of the dead process.
    for stale in [".decay.tmp-4242-1766000000000000000", ".decay.tmp-Xy12Ab34Cd"] {
        std::fs::create_dir(r.join(stale)).unwrap();
        std::fs::write(r.join(stale).join("signals.csv"), "time_s\n0\n").unwrap();
    }
    std::fs::write(r.join(".decay.afc-lock"), "").unwrap();
    let out = simulate_into(dir.path(), "r/decay");
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(names(&r), ["decay"]);
}

#[test]
fn a_result_left_only_aside_by_a_kill_is_restored_first() {
    let dir = setup();
    let out = simulate_into(dir.path(), "r/decay");
    assert!(out.status.success(), "{}", stderr(&out));
    // A kill between the two renames: the old result only as `.decay.old-*`, no `decay`.
    let r = dir.path().join("r");
    std::fs::rename(r.join("decay"), r.join(".decay.old-4242-1766000000000000000")).unwrap();
    let out = simulate_into(dir.path(), "r/decay");
    assert!(out.status.success(), "{}", stderr(&out));
    let e = stderr(&out);
    assert!(
        e.contains("restored the result `r/decay` that an interrupted afc left as `r/.decay.old-4242-"),
        "{e}"
    );
    assert!(r.join("decay/summary.json").is_file());
    assert_eq!(names(&r), ["decay"]);
}

#[test]
fn two_writers_of_one_folder_never_lose_a_result() {
    // Two sweeps on one --out sometimes failed with "Directory not empty" after their runs, losing
    // both. Now one of two runs started together may fail at once, naming the folder, but the
    // folder always ends up as one complete result and nothing is left beside it.
    let dir = setup();
    let mut failed_at_once = 0;
    for _ in 0..4 {
        let a = {
            let d = dir.path().to_path_buf();
            std::thread::spawn(move || simulate_into(&d, "r/decay"))
        };
        let b = simulate_into(dir.path(), "r/decay");
        let a = a.join().expect("thread");
        assert!(a.status.success() || b.status.success(), "{}\n{}", stderr(&a), stderr(&b));
        for o in [&a, &b] {
            if !o.status.success() {
                let e = stderr(o);
                assert!(e.contains("`r/decay` is being written by another afc process"), "{e}");
                failed_at_once += 1;
            }
        }
        let summary = std::fs::read_to_string(dir.path().join("r/decay/summary.json")).expect("a result");
        assert!(summary.ends_with("}\n"), "{summary}");
        assert_eq!(names(&dir.path().join("r")), ["decay"]);
    }
    eprintln!("{failed_at_once} of 8 writers found the folder busy");
}

#[test]
fn a_writer_holding_the_lock_makes_a_sweep_fail_before_its_runs() {
    let dir = setup();
    std::fs::write(
        dir.path().join("w.toml"),
        "scenario = \"fc_bench_startup\"\nt_end = 0.05\nmetrics = [\"T_e\"]\n[values]\n\"drive.J_s\" = [100.0, 300.0]\n",
    )
    .unwrap();
    // A lock held by another process: `flock` from util-linux where it is installed.
    let Ok(mut holder) = Command::new("flock")
        .current_dir(dir.path())
        .args(["--exclusive", ".o.afc-lock", "sleep", "30"])
        .spawn()
    else {
        eprintln!("no flock command; skipped");
        return;
    };
    let lock = dir.path().join(".o.afc-lock");
    let start = std::time::Instant::now();
    while !lock.exists() && start.elapsed().as_secs() < 10 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(200));
    let out = afc(dir.path(), &["sweep", "w.toml", "--out", "o"]);
    let _ = holder.kill();
    let _ = holder.wait();
    assert_eq!(out.status.code(), Some(1));
    let e = stderr(&out);
    assert!(
        e.contains("`o` is being written by another afc process right now (it holds `./.o.afc-lock`)"),
        "{e}"
    );
    assert!(!e.contains("[1/2]"), "a run started: {e}");
    assert!(!dir.path().join("o").exists());
}
