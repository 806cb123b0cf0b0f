//! Benchmark of the fluid coupling conveyor at three face lengths (issue 13, item 4): the thesis'
//! 263 m face with its 1730 chain elements, and 450 m and 900 m faces with 3000 and 6000 elements,
//! so that every face has the same element length (0.305 m) and so the same element stiffness and
//! mass. Each is `afc_fc_startup` with the couplings full from the start (`fill = 1`: the chain
//! moves within the window), over 2 s simulated with the scenario's method (velocity Verlet at half
//! the stability bound from the Jacobian), one core, one run after another in this process, each
//! face twice, interleaved; the smaller wall time of the two is reported.
//!
//! Reported per face: the step Verlet took and its stability bound, the wall time per simulated
//! second, the cost per element and step, the right-hand side alone at the final (moving) state, and
//! each against the 263 m face's. Linear growth in the element count shows as a cost per element and
//! step that does not grow. Run with `cargo bench --bench face_length`.

use std::path::Path;

use afc::scenario::{load, prepare, Overrides};

mod common;

/// (elements, face length in m): the element length `(2 L_afc + pi PCD)/n` is 0.3052-0.3054 m.
const FACES: [(usize, f64); 3] = [(1730, 263.0), (3000, 450.0), (6000, 900.0)];
const T_END: f64 = 2.0;

struct Measured {
    wall: f64,
    step: f64,
    bound: f64,
    steps: u64,
    rhs_at_end: f64,
}

fn run(n: usize, l_afc: f64) -> Measured {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/afc_fc_startup.toml");
    let (file, source) = load(&path).expect("the built-in scenario loads");
    let overrides = Overrides {
        sets: vec![format!("chain.n={n}"), format!("chain.L_afc={l_afc}"), "fill=1".to_string()],
        t_end: Some(T_END),
        method: None,
        step: None,
    };
    let mut p = prepare(file, source, overrides).expect("the scenario is valid");
    let (wall, outcome) = common::integrate_timed(&mut p);
    // The right-hand side alone at the final state, where the chain moves and the tooth contacts
    // and slack links are those of a running conveyor.
    let rhs_at_end = common::rhs_seconds(&mut p, outcome.t, &outcome.x, 400);
    Measured {
        wall,
        step: outcome.fixed_step.unwrap_or(f64::NAN),
        bound: outcome.stability_bound.unwrap_or(f64::NAN),
        steps: outcome.stats.steps,
        rhs_at_end,
    }
}

fn main() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    let mut best: Vec<Option<Measured>> = FACES.iter().map(|_| None).collect();
    for _round in 0..2 {
        for (k, &(n, l_afc)) in FACES.iter().enumerate() {
            let m = run(n, l_afc);
            if best[k].as_ref().is_none_or(|b| m.wall < b.wall) {
                best[k] = Some(m);
            }
        }
    }
    let best: Vec<Measured> = best.into_iter().map(|m| m.expect("each face ran")).collect();
    println!("afc_fc_startup with fill = 1, {T_END} s simulated, velocity Verlet (best of 2 per face)");
    let base = &best[0];
    let per_elem_step = |m: &Measured, n: usize| m.wall * 1e9 / (m.steps as f64 * n as f64);
    for (&(n, l_afc), m) in FACES.iter().zip(&best) {
        println!(
            "  face {l_afc:>4} m, n = {n:>4}: step {:.3e} s (bound {:.3e} s), {:>6} steps, {:>6.2} s wall per simulated second ({:.2}x the 263 m face for {:.2}x the elements), {:.1} ns per element and step ({:.2}x), rhs at the end {:.1} us ({:.1} ns per element)",
            m.step,
            m.bound,
            m.steps,
            m.wall / T_END,
            m.wall / base.wall,
            n as f64 / FACES[0].0 as f64,
            per_elem_step(m, n),
            per_elem_step(m, n) / per_elem_step(base, FACES[0].0),
            m.rhs_at_end * 1e6,
            m.rhs_at_end * 1e9 / n as f64,
        );
    }
}
