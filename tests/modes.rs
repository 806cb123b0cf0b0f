//! `afc modes`: the eigen-analysis of the linearised chain against the analytic frequencies of the
//! discrete ring, the rigid-body mode, the in-tension assumption (a slack link turns the ring into
//! an open chain), the full 1730-element chain against Table 7.2, and the command end to end.

use std::f64::consts::PI;

use afc::analysis::modes::{analyse, open_chain_frequencies, ring_frequencies, Modes, ModesOptions};

fn chain(sets: &[String]) -> Modes {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    let mut opts = ModesOptions::new("chain");
    opts.sets = sets.to_vec();
    analyse(&opts).expect("the chain linearises")
}

#[test]
fn ring_of_20_matches_the_analytic_frequencies() {
    let m = chain(&["n=20".to_string()]);
    assert_eq!(m.n, 20);
    assert_eq!(m.links_in_tension, 20, "pretensioned at rest: every link in tension");
    assert!(m.min_extension.unwrap() > 0.0);
    assert!(m.uniform);
    let analytic = ring_frequencies(20, 2.6e9, 55.6);
    for (i, (f, a)) in m.frequencies_hz.iter().zip(&analytic).enumerate().skip(1) {
        let rel = (f - a).abs() / a;
        assert!(rel < 1e-9, "mode {i}: {f} Hz vs {a} Hz ({rel:.1e})");
    }
    // Spot check of the formula itself: j = 1, twice.
    let f1 = 2.0 * (2.6e9_f64 / 55.6).sqrt() * (PI / 20.0).sin() / (2.0 * PI);
    assert!((m.frequencies_hz[1] - f1).abs() < 1e-9 * f1 && (m.frequencies_hz[2] - f1).abs() < 1e-9 * f1);
    // j = n/2 = 10 appears once, as the highest mode.
    let f10 = 2.0 * (2.6e9_f64 / 55.6).sqrt() / (2.0 * PI);
    assert!((m.frequencies_hz[19] - f10).abs() < 1e-9 * f10);
    assert!(m.max_relative_error(20) < 1e-9);
}

#[test]
fn the_closed_ring_has_one_zero_mode() {
    let m = chain(&["n=20".to_string()]);
    assert!(m.zero_mode_ratio < 1e-12, "|lambda_0|/max|lambda| = {:.1e}", m.zero_mode_ratio);
    assert!(m.positive_ratio < 1e-12, "no unstable mode");
    // Exactly one: the next eigenvalue is far from zero.
    let lmax = m.eigenvalues.iter().fold(0.0_f64, |a, l| a.max(l.abs()));
    assert!(m.eigenvalues[1].abs() / lmax > 1e-3);
    assert!(m.frequencies_hz[0] < 1e-6 * m.frequencies_hz[1]);
}

#[test]
fn parameters_change_the_frequencies_as_sqrt_k_over_m() {
    let a = chain(&["n=20".to_string()]);
    let b = chain(&["n=20".to_string(), "k=1.3e9".to_string()]);
    let c = chain(&["n=20".to_string(), "m=111.2".to_string()]);
    for i in 1..20 {
        assert!((b.frequencies_hz[i] * 2f64.sqrt() - a.frequencies_hz[i]).abs() < 1e-9 * a.frequencies_hz[i]);
        assert!((c.frequencies_hz[i] * 2f64.sqrt() - a.frequencies_hz[i]).abs() < 1e-9 * a.frequencies_hz[i]);
    }
}

#[test]
fn a_slack_link_opens_the_ring() {
    // Element 11 moved back by two spacings' stretch: link 10-11 is compressed (slack, no stiffness),
    // link 11-12 stretched further. The ring becomes a free-free chain of 20 masses and 19 springs.
    let delta = 30e3 / 2.6e9;
    let x11 = 8.0 * delta;
    let m = chain(&["n=20".to_string(), format!("x[11]={x11:e}")]);
    assert_eq!(m.links_in_tension, 19);
    assert!(m.min_extension.unwrap() < 0.0);
    let open = open_chain_frequencies(20, 2.6e9, 55.6);
    for (i, (f, a)) in m.frequencies_hz.iter().zip(&open).enumerate().skip(1) {
        let rel = (f - a).abs() / a;
        assert!(rel < 1e-9, "mode {i}: {f} Hz vs open chain {a} Hz");
    }
    // And the lowest frequency halves, roughly: sin(pi/40) against sin(pi/20).
    assert!(m.frequencies_hz[1] < 0.51 * ring_frequencies(20, 2.6e9, 55.6)[1]);
}

#[test]
fn the_full_chain_against_the_ring_formula_and_table_7_2() {
    let m = chain(&[]);
    assert_eq!(m.n, 1730);
    assert_eq!(m.links_in_tension, 1730);
    assert!(m.max_relative_error(21) < 1e-10, "lowest 21 modes: {:.1e}", m.max_relative_error(21));
    assert!(m.max_relative_error(m.n) < 1e-10);
    let tc = m.thesis_comparison();
    // The model: 3.953 Hz; the continuous string j c/L agrees at low j.
    assert!((tc.model_fundamental_hz - 3.9528).abs() < 1e-3, "{}", tc.model_fundamental_hz);
    assert!((tc.string_fundamental_hz - tc.model_fundamental_hz).abs() < 1e-5 * tc.model_fundamental_hz);
    assert!((m.wave_speed - 2087.2).abs() < 0.1, "c = {}", m.wave_speed);
    // Table 7.2 is not reproduced: it is 1/sqrt(2) of the model's (k/2 or 2m would give it).
    assert!((tc.thesis_fundamental_hz - 2.794).abs() < 1e-3);
    assert!((tc.ratio - 0.7069).abs() < 1e-3, "ratio {}", tc.ratio);
    assert!((tc.stiffness_for_thesis - 1.3e9).abs() < 0.01e9);
}

#[test]
fn the_command_writes_its_result_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("modes");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
        .args(["modes", "--set", "n=20", "--count", "5", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("Table 7.2"), "{stdout}");
    for f in ["frequencies.csv", "summary.json", "plots/harmonics.svg", "plots/spectrum.svg"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(out.join("frequencies.csv")).unwrap();
    assert_eq!(csv.lines().count(), 21);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["n"], 20);
    assert!(summary["max_relative_error_all"].as_f64().unwrap() < 1e-9);
    // A bad --set names the key.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
        .args(["modes", "--set", "nope=3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope"));
}

#[test]
fn the_carried_load_of_the_sprocket_chain_lowers_every_frequency_by_sqrt_m_over_m_plus_load() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    // chain_sprocket carries its load as states (m_load[i], the loading dynamics); the eigen-analysis
    // takes the masses at the operating point from them. A uniform load lambda per metre on every
    // element scales the mass matrix by (m + lambda*l)/m and leaves the stiffness (links and engaged
    // teeth) alone, so every frequency is divided by sqrt((m + lambda*l)/m) exactly.
    let run = |sets: &[&str]| {
        let mut opts = ModesOptions::new("chain_sprocket");
        opts.sets = sets.iter().map(|s| s.to_string()).collect();
        analyse(&opts).expect("the sprocket chain linearises")
    };
    let bare = run(&["n=40"]);
    let loaded = run(&["n=40", "lam_coal=100", "lam_cb=100"]);
    let l = (2.0 * 263.0 + 2.0 * PI * 0.648 / 2.0) / 40.0;
    let ratio = ((55.6 + 100.0 * l) / 55.6_f64).sqrt();
    assert!((loaded.masses[0] - (55.6 + 100.0 * l)).abs() < 1e-9, "{}", loaded.masses[0]);
    for i in 1..40 {
        let (a, b) = (bare.frequencies_hz[i], loaded.frequencies_hz[i]);
        assert!((b * ratio - a).abs() < 1e-9 * a, "mode {i}: {b} Hz loaded, {a} Hz bare, ratio {ratio}");
    }
}
