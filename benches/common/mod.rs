//! What the conveyor benchmarks do alike: a prepared scenario integrated without recording, timed,
//! and one right-hand side timed at a given state.

use std::hint::black_box;
use std::time::Instant;

use afc::scenario::Prepared;
use afc::solve::{integrate, Outcome, Side};

/// The prepared run integrated from its initial state with its settings, nothing recorded: the wall
/// time in seconds and the outcome.
pub fn integrate_timed(p: &mut Prepared) -> (f64, Outcome) {
    let x0 = p.x0.clone();
    let start = Instant::now();
    let outcome =
        integrate(p.system.as_mut(), &p.inputs, &x0, &p.settings, &mut |_, _, _, _| {}, &mut |_| {})
            .expect("the run succeeds");
    (start.elapsed().as_secs_f64(), outcome)
}

/// Seconds per right-hand side at `(t, x)` with the scenario's inputs at `t`: the best of 5 rounds
/// of `reps` evaluations.
pub fn rhs_seconds(p: &mut Prepared, t: f64, x: &[f64], reps: usize) -> f64 {
    let mut u = vec![0.0; p.system.input_names().len()];
    p.inputs.eval(t, Side::Right, &mut u);
    let mut dx = vec![0.0; x.len()];
    let mut best = f64::MAX;
    for _ in 0..5 {
        let s = Instant::now();
        for _ in 0..reps {
            p.system.rhs(t, black_box(x), black_box(&u), black_box(&mut dx));
        }
        best = best.min(s.elapsed().as_secs_f64() / reps as f64);
    }
    best
}
