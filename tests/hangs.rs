//! Inputs that used to make a command run forever now end at once with an error that says what,
//! where and why: non-finite terms in `afc identify`, a zero Verlet step, an adaptive run without
//! a step budget, and sweeps asking for 0 or very many workers. Each runs in well under a second.

mod common;

use common::SPRING;

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use afc::analysis::identify::{identify, parse};
use afc::solve::{integrate, Inputs, Method, Settings};
use afc::sweep::worker_count;

fn afc(dir: &Path, args: &[&str]) -> (Output, Duration) {
    let start = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_afc"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the afc binary runs");
    (out, start.elapsed())
}

/// Asserts that the command failed with exit code 1 within `secs` and returns its stderr.
fn fails_within(out: &(Output, Duration), secs: f64) -> String {
    let stderr = String::from_utf8_lossy(&out.0.stderr).into_owned();
    assert_eq!(out.0.status.code(), Some(1), "expected exit code 1; stderr:\n{stderr}");
    assert!(out.1.as_secs_f64() < secs, "took {:?}; stderr:\n{stderr}", out.1);
    stderr
}

fn shipped_identify_data() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/identify_thesis.toml")).unwrap()
}

#[test]
fn identify_with_a_huge_shearer_speed_names_the_record_and_the_value() {
    // Cutting away from the MG the shearer may be faster than the chain, so the speed passes the
    // checks of the file, but the loading rate overflows; the SVD never converged on it.
    let text = shipped_identify_data()
        .replace("shearer_speed_m_per_min = 17.0", "shearer_speed_m_per_min = 1e308")
        .replace("toward_mg = true ", "toward_mg = false");
    let d = parse(&text, "huge.toml").unwrap();
    let e = identify(&d).unwrap_err().to_string();
    assert!(e.contains("record[2] (\"recirculation_last_lump\")"), "{e}");
    assert!(e.contains("the loading rate dm/dt is inf"), "{e}");
    assert!(e.contains("cut.shearer_speed_m_per_min = 1e308"), "{e}");
    assert!(e.contains("far too large"), "{e}");
}

#[test]
fn identify_with_a_huge_power_names_the_force() {
    let text = shipped_identify_data()
        .replace("power_mg_kw = ", "power_mg_kw = 1e307 # ")
        .lines()
        .filter(|l| !l.starts_with("power_total_kw"))
        .collect::<Vec<_>>()
        .join("\n");
    let d = parse(&text, "huge.toml").unwrap();
    let e = identify(&d).unwrap_err().to_string();
    assert!(e.contains("record[1]") && e.contains("the force on the chain eta P / v is inf"), "{e}");
    assert!(e.contains("power_mg_kw = 1e307"), "{e}");
}

fn spring_scenario(dir: &Path, integrator: &str) {
    std::fs::write(dir.join("spring.model"), SPRING).unwrap();
    std::fs::write(
        dir.join("spring.toml"),
        format!(
            "system = \"spring.model\"\nt_end = 1.0\n[integrator]\n{integrator}\n[record]\ninterval = 0.01\n"
        ),
    )
    .unwrap();
}

#[test]
fn verlet_with_a_zero_mass_fails_with_the_stability_bound() {
    let dir = tempfile::tempdir().unwrap();
    spring_scenario(dir.path(), "method = \"verlet\"");
    let e = fails_within(&afc(dir.path(), &["run", "spring.toml", "--set", "m=0", "--out", "o"]), 5.0);
    assert!(e.contains("the Verlet step would be 0.5 x the stability bound 2/omega = 0 s"), "{e}");
    assert!(e.contains("omega^2 = inf") && e.contains("a mass or inertia that is zero"), "{e}");
    assert!(!dir.path().join("o").exists());
}

#[test]
fn an_adaptive_run_over_its_step_budget_fails_with_the_time_reached() {
    let dir = tempfile::tempdir().unwrap();
    spring_scenario(dir.path(), "method = \"adaptive\"\nmax_steps = 50");
    let e = fails_within(&afc(dir.path(), &["run", "spring.toml", "--out", "o"]), 5.0);
    assert!(e.contains("the adaptive step took 50 steps (accepted and rejected), the most allowed"), "{e}");
    assert!(e.contains("reached only t = ") && e.contains("of t_end = 1 s"), "{e}");
    assert!(e.contains("ill-posed or too stiff") && e.contains("`rodas`"), "{e}");
    assert!(!dir.path().join("o").exists());
    spring_scenario(dir.path(), "method = \"rodas\"\nmax_steps = 50");
    let e = fails_within(&afc(dir.path(), &["run", "spring.toml", "--out", "o"]), 5.0);
    assert!(e.contains("the stiff method's step took 50 steps"), "{e}");
    // The default budget is generous: the same run completes.
    spring_scenario(dir.path(), "method = \"adaptive\"");
    let (out, _) = afc(dir.path(), &["run", "spring.toml", "--out", "o"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    spring_scenario(dir.path(), "method = \"adaptive\"\nmax_steps = 0");
    let e = fails_within(&afc(dir.path(), &["run", "spring.toml", "--out", "o2"]), 5.0);
    assert!(e.contains("max_steps must be at least 1"), "{e}");
}

/// A forcing so fast that the adaptive step is tiny, over a span so long that it would take years.
const FAST: &str = r#"
model fast "a fast forcing" {
    param w: 1/s = 1e8 "frequency"
    state x: 1 = 0 "value"
    der(x) = w*sin(w*t)
    output x_out: 1 = x "value"
}
"#;

#[test]
fn an_adaptive_run_whose_time_does_not_advance_is_stopped_as_stalled() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("fast.model"), FAST).unwrap();
    std::fs::write(
        dir.path().join("fast.toml"),
        "system = \"fast.model\"\nt_end = 1e7\n[integrator]\nmethod = \"adaptive\"\n[record]\ninterval = 1e5\n",
    )
    .unwrap();
    let e = fails_within(&afc(dir.path(), &["run", "fast.toml", "--out", "o"]), 5.0);
    assert!(
        e.contains("the adaptive step has stalled: 100000 steps advanced the time only from t = 0 s"),
        "{e}"
    );
    assert!(e.contains("ill-posed or too stiff"), "{e}");
}

#[test]
fn sweep_workers_must_be_at_least_one_and_are_capped() {
    let e = worker_count(Some((0, "--jobs")), 5, 2, "s.toml").unwrap_err().to_string();
    assert!(e.contains("s.toml: --jobs = 0: the number of runs at once must be at least 1"), "{e}");
    let e = worker_count(Some((0, "jobs")), 5, 2, "s.toml").unwrap_err().to_string();
    assert!(e.contains("s.toml: jobs = 0"), "{e}");
    // Capped to the runs, and to 4 per core.
    assert_eq!(worker_count(Some((100_000, "jobs")), 5, 2, "s").unwrap(), (5, Some(100_000)));
    assert_eq!(worker_count(Some((100_000, "jobs")), 50, 2, "s").unwrap(), (8, Some(100_000)));
    assert_eq!(worker_count(Some((3, "jobs")), 50, 2, "s").unwrap(), (3, None));
    assert_eq!(worker_count(None, 50, 2, "s").unwrap(), (2, None));
    assert_eq!(worker_count(None, 1, 2, "s").unwrap(), (1, None));
}

#[test]
fn an_rk4_step_lost_in_the_round_off_of_the_time_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("spring.model"), SPRING).unwrap();
    let mut sys = afc::system::open(dir.path().join("spring.model").to_str().unwrap(), dir.path()).unwrap();
    let mut x0 = vec![0.0; sys.n_states()];
    sys.initial_state(&mut x0);
    // 1e-12 s is positive, but 1e6 + 1e-12 == 1e6: every grid point would be the start.
    let mut settings = Settings::new(Method::Rk4 { step: 1e-12 }, 1e6 + 1.0, 0.5);
    settings.t_start = 1e6;
    let start = Instant::now();
    let e = integrate(&mut *sys, &Inputs::constants(&[]), &x0, &settings, &mut |_, _, _, _| {}, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(start.elapsed().as_secs_f64() < 1.0);
    assert!(
        e.contains("the RK4 step is 0.000000000001 s, which cannot advance the time from 1000000 s"),
        "{e}"
    );
    assert!(e.contains("above the round-off of the time") && e.contains("check [integrator] step"), "{e}");
}

const SWEEP: &str = r#"
scenario = "fc_bench_small_step"
mode = "each"
t_end = 0.5
method = "adaptive"
metrics = ["T_e"]
jobs = 100000
[values]
"drive.J_s" = [100.0, 300.0]
"#;

#[test]
fn a_sweep_caps_its_workers_and_refuses_zero() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SWEEP).unwrap();
    let (out, took) = afc(dir.path(), &["sweep", "s.toml", "--out", "o"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        stdout.contains("2 runs on 2 workers (capped from 100000: at most the number of runs"),
        "{stdout}"
    );
    assert!(took.as_secs_f64() < 10.0, "took {took:?}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("o/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["jobs"], 2);
    assert_eq!(summary["jobs_capped_from"], 100000);
    let e = fails_within(&afc(dir.path(), &["sweep", "s.toml", "--jobs", "0", "--out", "o0"]), 5.0);
    assert!(e.contains("s.toml: --jobs = 0: the number of runs at once must be at least 1"), "{e}");
    std::fs::write(dir.path().join("z.toml"), SWEEP.replace("jobs = 100000", "jobs = 0")).unwrap();
    let e = fails_within(&afc(dir.path(), &["sweep", "z.toml", "--out", "o0"]), 5.0);
    assert!(e.contains("z.toml: jobs = 0: the number of runs at once must be at least 1"), "{e}");
    assert!(!dir.path().join("o0").exists());
}
