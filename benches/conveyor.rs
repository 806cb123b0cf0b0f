//! Benchmark of the whole fluid coupling conveyor (`afc_fluid_coupling`: 1730-element chain with
//! sprocket teeth, three motors), as the scenario `afc_fc_startup` sets it up: one simulated second
//! from rest with the thesis' fixed-step RK4 at 1e-5 s on one core, and the cost of one right-hand
//! side evaluation per chain element. Run with `cargo bench --bench conveyor`
//! (`cargo bench --bench conveyor -- rhs` for the right-hand sides alone). Target (issue 4): under
//! 20 s of wall time per simulated second.
//!
//! First the model's rhs in the product's vector form against the same model emitted in the plain
//! form (one row per iteration, for the x86-64 baseline: every rhs before the vector form; built as
//! `generated::fixtures::afc_fluid_coupling_plain`, checked to give the same bits), at the model's
//! initial state (the chain at rest: every friction `tanh` in libm's computed range) and with the
//! chain running at 1.65 m/s: medians of 21 interleaved rounds.

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use afc::scenario::{load, prepare, Overrides};
use afc::solve::Method;
use generated::afc_fluid_coupling as vector;
use generated::fixtures::afc_fluid_coupling_plain as plain;

mod common;
mod timing;

/// The vector and the plain rhs at the model's defaults, at rest and running; ns per chain element.
fn forms() {
    let (pv, pp) = (vector::Params::default(), plain::Params::default());
    let n_elements = pv.chain__n as usize;
    let mut rest = vec![0.0; vector::n_states(&pv)];
    vector::initial_state(&pv, &mut rest);
    let k = vector::STATES.iter().position(|s| s.name == "chain.v").expect("the chain's speeds");
    let v0 = vector::layout(&pv).0[k];
    let mut running = rest.clone();
    for (k, v) in running[v0..v0 + n_elements].iter_mut().enumerate() {
        *v = 1.65 + 1e-4 * ((k as f64) * 0.37).sin();
    }
    let u = vector::INPUT_DEFAULTS.to_vec();
    println!("afc_fluid_coupling at its defaults, {n_elements} chain elements: the rhs per chain element");
    for (label, x) in [("at rest", &rest), ("chain running at 1.65 m/s", &running)] {
        let (mut dv, mut dp) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        vector::rhs(0.0, x, &u, &pv, &mut dv);
        plain::rhs(0.0, x, &u, &pp, &mut dp);
        assert!(dv.iter().zip(&dp).all(|(a, b)| a.to_bits() == b.to_bits()), "the forms differ");
        let reps = 300;
        let t = timing::interleaved_medians(21, 2, |k| match k {
            0 => timing::per_call(reps, || {
                vector::rhs(0.0, black_box(x), black_box(&u), &pv, black_box(&mut dv))
            }),
            _ => timing::per_call(reps, || {
                plain::rhs(0.0, black_box(x), black_box(&u), &pp, black_box(&mut dp))
            }),
        });
        let per_element = |t: Duration| t.as_secs_f64() * 1e9 / n_elements as f64;
        let (a, b) = (per_element(t[0]), per_element(t[1]));
        println!("  {label:<26} vector {a:6.2} ns, plain {b:6.2} ns (plain / vector {:.2})", b / a);
    }
}

fn main() {
    forms();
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
