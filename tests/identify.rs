//! `afc identify`: the friction coefficients of thesis Appendix B from the shipped data
//! (data/identify_thesis.toml) against the values the thesis uses (Table 6.3), a hand calculation of
//! the power balance, and malformed data files whose errors name the key and the value.

use std::path::Path;

use afc::analysis::identify::{identify, load, parse};

fn shipped() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/identify_thesis.toml")).unwrap()
}

#[test]
fn the_shipped_data_reproduces_the_thesis_coefficients() {
    let d = load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("data/identify_thesis.toml")).unwrap();
    let id = identify(&d).unwrap();
    let [mu_chain, mu_coal, mu_cb] = id.fit.mu;
    // Stated tolerances: coal and carry-back within 0.005 of Table 6.3's 0.45 and 0.30; the chain's
    // power balance gives 0.233, 0.017 below Table 6.3's 0.25 (docs/analyses.md), so within 0.02.
    assert!((mu_coal - 0.45).abs() < 0.005, "mu_coal {mu_coal}");
    assert!((mu_cb - 0.30).abs() < 0.005, "mu_carry_back {mu_cb}");
    assert!((mu_chain - 0.25).abs() < 0.02, "mu_chain {mu_chain}");
    // Three equations, three unknowns: solved exactly.
    assert!(id.fit.residual_kw.iter().all(|r| r.abs() < 1e-6), "{:?}", id.fit.residual_kw);
    assert!((id.eta - 0.767125).abs() < 1e-12);
}

#[test]
fn the_power_balance_by_hand() {
    let id = identify(&parse(&shipped(), "shipped").unwrap()).unwrap();
    let (eta, v, g) = (0.95 * 0.95 * 0.85, 1.67, 9.8);
    let a = 0.04_f64.atan();
    // B.2-B.6: chain on pans from the no-load power.
    let m_chain = 159.0 * 528.0;
    let mu_chain = eta * 417e3 / v / (m_chain * g * a.cos());
    // B.13-B.14: loaded mass per metre.
    let rate = 0.95 * 1450.0 * 3.5 * 0.85 * (17.0 / 60.0);
    let m_l = rate / (v - 17.0 / 60.0);
    // B.7-B.19: carry-back on the bottom race, uphill.
    let m_rc = 0.02 * m_l * 263.0;
    let mu_cb = (eta * 32e3 / v - m_rc * g * a.sin()) / (m_rc * g * a.cos());
    // B.20-B.26: coal on the top race, downhill.
    let m_u = m_l * 170.0;
    let mu_coal = (eta * (1659e3 - 417e3) / v + m_u * g * a.sin()) / (m_u * g * a.cos());
    for (got, want) in id.fit.mu.iter().zip([mu_chain, mu_coal, mu_cb]) {
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    }
    assert!((rate - 1161.1).abs() < 0.1 && (m_l - 837.3).abs() < 0.1);
    assert!(
        (mu_chain - 0.2330).abs() < 1e-4 && (mu_coal - 0.4493).abs() < 1e-4 && (mu_cb - 0.3008).abs() < 1e-4
    );
}

#[test]
fn all_records_least_squares_is_reported() {
    let id = identify(&parse(&shipped(), "shipped").unwrap()).unwrap();
    let all = id.all_records.expect("four records, three unknowns: a least-squares fit");
    assert_eq!(all.equations.len(), 4);
    // The two chain-only records (417 kW and 376 kW) disagree; the fit splits the difference.
    assert!(
        (all.residual_kw[0] - 20.5).abs() < 0.01 && (all.residual_kw[2] + 20.5).abs() < 0.01,
        "{:?}",
        all.residual_kw
    );
}

fn error_of(from: &str, to: &str) -> String {
    let text = shipped();
    assert!(text.contains(from), "the shipped file has `{from}`");
    let bad = text.replacen(from, to, 1);
    match parse(&bad, "bad.toml") {
        Ok(d) => match identify(&d) {
            Ok(_) => panic!("the malformed file is refused"),
            Err(e) => e.to_string(),
        },
        Err(e) => e.to_string(),
    }
}

#[test]
fn malformed_files_name_the_key_and_the_value() {
    let e = error_of("eta_sprocket = 0.85", "eta_sprocket = 1.85");
    assert!(e.contains("bad.toml") && e.contains("drive.eta_sprocket") && e.contains("1.85"), "{e}");

    let e = error_of("eta_sprocket = 0.85", "eta_sprocket = \"high\"");
    assert!(e.contains("eta_sprocket") && e.contains("high"), "{e}");

    let e = error_of("power_tg_kw = 189.0", "power_tg_kw = -189.0");
    assert!(e.contains("record[1] (\"no_load\").power_tg_kw") && e.contains("-189"), "{e}");

    let e = error_of("power_total_kw = 417.0", "power_total_kw = 471.0");
    assert!(e.contains("power_total_kw") && e.contains("471"), "{e}");

    let e = error_of("minus = \"recirculation_plus_one_cycle\"", "minus = \"recirculation_plus_two_cycles\"");
    assert!(
        e.contains("equation[2]") && e.contains("minus") && e.contains("recirculation_plus_two_cycles"),
        "{e}"
    );

    let e = error_of("chain_speed_m_per_s = 1.67", "chain_sped_m_per_s = 1.67");
    assert!(e.contains("chain_sped_m_per_s"), "{e}");

    let e = error_of("gradient = 0.04", "gradient = 4.0");
    assert!(e.contains("conveyor.gradient") && e.contains('4'), "{e}");

    // Without any record carrying coal the coal coefficient cannot be identified.
    let e = error_of("top_loaded_length_m = 170.0", "top_loaded_length_m = 0.0");
    assert!(e.contains("mu_coal"), "{e}");
}

#[test]
fn the_command_writes_its_result_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("identify");
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/identify_thesis.toml");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
        .arg("identify")
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("mu_coal") && stdout.contains("0.45"), "{stdout}");
    for f in ["coefficients.csv", "summary.json", "input.toml"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // A malformed file: exit code 1, the key in the message, no result folder.
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, shipped().replacen("eta_gearbox = 0.95", "eta_gearbox = 0", 1)).unwrap();
    let out2 = dir.path().join("bad_out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_afc"))
        .arg("identify")
        .arg(&bad)
        .arg("--out")
        .arg(&out2)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("drive.eta_gearbox = 0"));
    assert!(!out2.exists());
}
