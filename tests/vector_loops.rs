//! The rhs and the outputs in their vector form (the loops of the equations and of the sums in
//! blocks of passes, compiled for AVX2 where the processor has it:
//! `codegen::emit::Options::vector_loops`) give the same bits as the plain form, one row per
//! iteration, that the model files were validated with. The plain forms of `chain_sprocket`,
//! `afc_fluid_coupling` and the fixture `sum_demo` (a sum accumulated in its loop) are built beside
//! the product's as `generated::fixtures::*_plain`.
//!
//! The independent check is the plain form itself: the same equations emitted without blocks,
//! windows, call passes or AVX2, so any difference is the vector form's. The states cover every
//! branch of the chain's element: both wraps and their engagement ramps, slack and taut links, the
//! shearer's element, the jam and blockage groups, the snaking force (which reads the link tension
//! on the other side), moving and standing elements (the friction's `tanh` saturated and not), and
//! sizes whose interior rows fill no block, one block exactly, and a block and one row.

use afc_runtime::Model;
use generated::chain_sprocket as vector;
use generated::fixtures::chain_sprocket_plain as plain;

/// Sets a parameter in both forms alike.
fn set_both(a: &mut dyn Model, b: &mut dyn Model, name: &str, index: Option<usize>, value: f64) {
    a.set(name, index, value).unwrap_or_else(|e| panic!("{}: {e}", a.name()));
    b.set(name, index, value).unwrap_or_else(|e| panic!("{}: {e}", b.name()));
}

/// The first index whose bits differ in `a` and `b`, with both values.
fn first_difference(a: &[f64], b: &[f64]) -> Option<(usize, f64, f64)> {
    a.iter().zip(b).enumerate().find(|(_, (a, b))| a.to_bits() != b.to_bits()).map(|(k, (a, b))| (k, *a, *b))
}

/// The vector form's derivatives and outputs at `(x, u)`, after checking that the plain form gives
/// the same bits in every one (the panic names the first that differs and `case`).
fn same_bits(
    vector: &dyn Model,
    plain: &dyn Model,
    x: &[f64],
    u: &[f64],
    case: &str,
) -> (Vec<f64>, Vec<f64>) {
    let (mut dv, mut dp) = (vec![0.0; x.len()], vec![0.0; x.len()]);
    vector.rhs(0.0, x, u, &mut dv);
    plain.rhs(0.0, x, u, &mut dp);
    if let Some((k, a, b)) = first_difference(&dv, &dp) {
        panic!("{case}: dx[{k}] is {a:e} in the vector form, {b:e} in the plain one");
    }
    let (mut yv, mut yp) = (vec![0.0; vector.outputs().len()], vec![0.0; plain.outputs().len()]);
    vector.eval_outputs(0.0, x, u, &mut yv);
    plain.eval_outputs(0.0, x, u, &mut yp);
    if let Some((k, a, b)) = first_difference(&yv, &yp) {
        let name = vector.outputs()[k].name;
        panic!("{case}: output {name} is {a:e} in the vector form, {b:e} in the plain one");
    }
    (dv, yv)
}

/// The offset of state `name` in the model's layout.
fn offset(m: &dyn Model, name: &str) -> usize {
    let k = m.states().iter().position(|s| s.name == name).unwrap_or_else(|| panic!("no state {name}"));
    m.layout().0[k]
}

/// Both forms of the chain at size `n`, with the groups, the snake and a varied load set alike.
fn chains(n: usize) -> (vector::Model, plain::Model) {
    let (mut a, mut b) = (vector::Model::default(), plain::Model::default());
    let mut set = |name: &str, index: Option<usize>, value: f64| set_both(&mut a, &mut b, name, index, value);
    set("n", None, n as f64);
    set("snake", None, 1.0);
    set("d_snk", None, -0.4 * 263.0);
    set("L_snk", None, 60.0);
    set("n_fb", None, 3.0);
    for i in 1..=n {
        if i % 7 == 3 {
            set("jam", Some(i), 1.0);
        }
        if i % 11 == 5 {
            set("blk", Some(i), 1.0);
        }
        set("F_ext", Some(i), 10.0 * ((i as f64) * 0.3).sin());
    }
    (a, b)
}

/// A state of `n` elements rolled `shift` m along the loop (elements in both wraps and their ramps),
/// running at `v_run` with small disturbances, every third link slack, and the inputs that go with
/// it; `v_run = 0` leaves the friction's `tanh` in its computed range.
fn state(p: &vector::Params, v_run: f64, shift: f64) -> (Vec<f64>, Vec<f64>) {
    let n = p.n as usize;
    let mut x = vec![0.0; vector::n_states(p)];
    vector::initial_state(p, &mut x);
    for i in 0..n {
        let wobble = ((i as f64) * 0.37).sin();
        let slack = if i % 3 == 0 { -2e-5 } else { 0.0 };
        x[1 + i] += shift + 1e-7 * wobble + slack;
        x[1 + n + i] = v_run + 1e-3 * wobble;
        x[1 + 2 * n + i] = 5.0 * (1.0 + wobble);
    }
    x[0] = 0.3 * 263.0;
    let mut u = vector::INPUT_DEFAULTS.to_vec();
    let r = p.PCD / 2.0;
    (u[0], u[1], u[2], u[3]) = ((shift + 2e-6) / r, v_run / r, (shift + 3e-6) / r, v_run / r);
    (u[4], u[5], u[6], u[7]) = (0.1, 2e3, 5.0, 1e3);
    (x, u)
}

#[test]
fn the_chain_s_vector_rhs_and_outputs_give_the_plain_form_s_bits() {
    // 1730 is the thesis' chain; 3 has one interior row, 66 one full block of 64, 67 a block and a row.
    for n in [3, 40, 66, 67, 1730] {
        let (mv, mp) = chains(n);
        for (v_run, shift) in [(0.0, 0.37), (1.65, 0.37), (-0.8, 131.6), (1e-4, 263.5)] {
            let (x, u) = state(&mv.p, v_run, shift);
            // The outputs: the sprocket torques, the smooth maximum's two log-sum-exp passes, the
            // kinetic energy and the loads, each a sum accumulated in a block's rows.
            let (dv, yv) = same_bits(&mv, &mp, &x, &u, &format!("n = {n}, v = {v_run}, shift {shift}"));
            assert!(dv.iter().all(|d| d.is_finite()), "n = {n}, v = {v_run}: a derivative is not finite");
            assert!(dv.iter().any(|&d| d != 0.0), "n = {n}, v = {v_run}: every derivative is zero");
            assert!(yv.iter().all(|y| y.is_finite()), "n = {n}, v = {v_run}: an output is not finite");
        }
    }
}

#[test]
fn sums_accumulated_in_vector_loops_give_the_plain_form_s_bits() {
    use generated::fixtures::{sum_demo, sum_demo_plain};
    // sum_demo reads element 3 in an output, so n >= 3; 66 has 64 interior rows, one full block.
    for n in [3, 8, 64, 65, 66, 200] {
        let (mut mv, mut mp) = (sum_demo::Model::default(), sum_demo_plain::Model::default());
        set_both(&mut mv, &mut mp, "n", None, n as f64);
        set_both(&mut mv, &mut mp, "L_chain", None, 0.1 * n as f64);
        for i in 1..=n {
            let engaged = if i % 3 == 0 { 0.0 } else { 1.0 + 0.1 * i as f64 };
            set_both(&mut mv, &mut mp, "engaged", Some(i), engaged);
        }
        let mut x = vec![0.0; mv.n_states()];
        mv.initial_state(&mut x);
        for (k, xk) in x.iter_mut().enumerate() {
            *xk += 1e-3 * ((k as f64) * 0.71).sin();
        }
        let (dv, _) = same_bits(&mv, &mp, &x, &sum_demo::INPUT_DEFAULTS, &format!("n = {n}"));
        assert!(dv[1] != 0.0, "n = {n}: the sprocket's acceleration, which reads the sum, is zero");
    }
}

#[test]
fn the_whole_conveyor_s_vector_rhs_and_outputs_give_the_plain_form_s_bits() {
    use generated::afc_fluid_coupling as conveyor;
    use generated::fixtures::afc_fluid_coupling_plain as conveyor_plain;
    // The fluid coupling conveyor at its defaults: the sprocket sums fused into the chain's loop, the
    // drives reading them, the outputs' sums. The state moved off its initial values a little (every
    // state, so the drives' too), then with the chain running.
    let (mv, mp) = (conveyor::Model::default(), conveyor_plain::Model::default());
    let mut x = vec![0.0; mv.n_states()];
    mv.initial_state(&mut x);
    for (k, xk) in x.iter_mut().enumerate() {
        *xk += 1e-6 * ((k as f64) * 0.61).sin();
    }
    let (n, v0) = (mv.p.chain__n as usize, offset(&mv, "chain.v"));
    let mut running = x.clone();
    for v in &mut running[v0..v0 + n] {
        *v += 1.65;
    }
    for (label, x) in [("moved", &x), ("running", &running)] {
        let (dv, _) = same_bits(&mv, &mp, x, &conveyor::INPUT_DEFAULTS, label);
        assert!(dv.iter().all(|d| d.is_finite()), "{label}: a derivative is not finite");
    }
}
