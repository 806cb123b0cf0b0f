//! Inputs that used to make a command run forever now end at once with an error that says what,
//! where and why: non-finite terms in `afc identify`, a zero Verlet step, an adaptive run without
//! a step budget, and sweeps asking for 0 or very many workers. Each runs in well under a second.

use std::path::Path;

use afc::analysis::identify::{identify, parse};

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
