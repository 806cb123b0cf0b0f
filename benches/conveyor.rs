//! Benchmark of the whole fluid coupling conveyor (`afc_fluid_coupling`: 1730-element chain with
//! sprocket teeth, three motors), as the scenario `afc_fc_startup` sets it up: one simulated second
//! from rest with the thesis' fixed-step RK4 at 1e-5 s on one core, and the cost of one right-hand
//! side evaluation per chain element. Run with `cargo bench --bench conveyor`
//! (`cargo bench --bench conveyor -- rhs` for the right-hand side alone). Target (issue 4): under
//! 20 s of wall time per simulated second.

use std::path::Path;

use afc::scenario::{load, prepare, Overrides};
use afc::solve::Method;

mod common;

fn main() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/afc_fc_startup.toml");
    let (file, source) = load(&path).expect("the built-in scenario loads");
    let overrides = Overrides { t_end: Some(1.0), ..Overrides::default() };
    let mut p = prepare(file, source, overrides).expect("the scenario is valid");
    p.settings.method = Method::Rk4 { step: 1e-5 };
    let n_elements = p.system.get_param("chain.n", None).unwrap_or(f64::NAN);

    // The right-hand side alone, at the initial state with the scenario's inputs at t = 0.
    let n = p.system.n_states();
    let reps = 2000;
    let x0 = p.x0.clone();
    let best = common::rhs_seconds(&mut p, 0.0, &x0, reps);
    println!("afc_fluid_coupling, {n_elements} chain elements, {n} states");
    println!(
        "  rhs: {:.1} us per evaluation, {:.1} ns per chain element (best of 5 x {reps})",
        best * 1e6,
        best * 1e9 / n_elements
    );
    if std::env::args().skip(1).any(|a| a == "rhs") {
        return;
    }

    let (wall, outcome) = common::integrate_timed(&mut p);
    println!(
        "  1 s simulated with RK4 at 1e-5 s: {wall:.2} s wall, {} rhs evaluations ({:.1} us each including the integrator)",
        outcome.stats.rhs_evals,
        wall * 1e6 / outcome.stats.rhs_evals as f64
    );
}
