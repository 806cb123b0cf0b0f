//! Benchmark of the whole fluid coupling conveyor (`afc_fluid_coupling`: 1730-element chain with
//! sprocket teeth, three motors), as the scenario `afc_fc_startup` sets it up: one simulated second
//! from rest with the thesis' fixed-step RK4 at 1e-5 s on one core, and the cost of one right-hand
//! side evaluation per chain element. Run with `cargo bench --bench conveyor`
//! (`cargo bench --bench conveyor -- rhs` for the right-hand side alone). Target (issue 4): under
//! 20 s of wall time per simulated second.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use afc::scenario::{load, prepare, Overrides};
use afc::solve::{integrate, Method};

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
    let mut u = vec![0.0; p.system.input_names().len()];
    p.inputs.eval(0.0, afc::solve::Side::Right, &mut u);
    let mut dx = vec![0.0; n];
    let reps = 2000;
    let mut best = f64::MAX;
    for _ in 0..5 {
        let s = Instant::now();
        for _ in 0..reps {
            p.system.rhs(0.0, black_box(&p.x0), black_box(&u), black_box(&mut dx));
        }
        best = best.min(s.elapsed().as_secs_f64() / reps as f64);
    }
    println!("afc_fluid_coupling, {n_elements} chain elements, {n} states");
    println!(
        "  rhs: {:.1} us per evaluation, {:.1} ns per chain element (best of 5 x {reps})",
        best * 1e6,
        best * 1e9 / n_elements
    );
    if std::env::args().skip(1).any(|a| a == "rhs") {
        return;
    }

    let start = Instant::now();
    let outcome = integrate(
        p.system.as_mut(),
        &p.inputs,
        &p.x0.clone(),
        &p.settings,
        &mut |_, _, _, _| {},
        &mut |_| {},
    )
    .expect("the run succeeds");
    let wall = start.elapsed().as_secs_f64();
    println!(
        "  1 s simulated with RK4 at 1e-5 s: {wall:.2} s wall, {} rhs evaluations ({:.1} us each including the integrator)",
        outcome.stats.rhs_evals,
        wall * 1e6 / outcome.stats.rhs_evals as f64
    );
}
