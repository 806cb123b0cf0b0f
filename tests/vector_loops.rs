//! The rhs and the outputs in their vector form (the loops of the equations and of the sums in
//! blocks of passes, compiled for AVX2 where the processor has it:
//! `codegen::emit::Options::vector_loops`) give the same bits as the plain form, one row per
//! iteration, that the model files were validated with. The plain forms of `chain_sprocket` and of
//! the fixture `sum_demo` (a sum accumulated in its loop) are built beside the product's as
//! `generated::fixtures::*_plain`.
//!
//! The independent check is the plain form itself: the same equations emitted without blocks,
//! windows, call passes or AVX2, so any difference is the vector form's. The states cover every
//! branch of the chain's element: both wraps and their engagement ramps, slack and taut links, the
//! shearer's element, the jam and blockage groups, the snaking force (which reads the link tension
//! on the other side), moving and standing elements (the friction's `tanh` saturated and not), and
//! sizes whose interior rows fill no block, one block exactly, and a block and one row.

use generated::chain_sprocket as vector;
use generated::fixtures::chain_sprocket_plain as plain;
use generated::fixtures::sum_demo as sum_vector;
use generated::fixtures::sum_demo_plain as sum_plain;

/// Both forms' parameters at size `n`, with the groups, the snake and a varied load set alike.
fn params(n: usize) -> (vector::Params, plain::Params) {
    let mut a = vector::Params::default();
    let mut b = plain::Params::default();
    let mut set = |name: &str, index: Option<usize>, value: f64| {
        a.set(name, index, value).expect("chain_sprocket has the parameter");
        b.set(name, index, value).expect("chain_sprocket_plain has the parameter");
    };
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

/// The index and both values of the first derivative whose bits differ.
fn first_difference(a: &[f64], b: &[f64]) -> Option<(usize, f64, f64)> {
    a.iter().zip(b).enumerate().find(|(_, (a, b))| a.to_bits() != b.to_bits()).map(|(k, (a, b))| (k, *a, *b))
}

#[test]
fn the_chain_s_vector_rhs_and_outputs_give_the_plain_form_s_bits() {
    // 1730 is the thesis' chain; 3 has one interior row, 66 one full block of 64, 67 a block and a row.
    for n in [3, 40, 66, 67, 1730] {
        let (pv, pp) = params(n);
        for (v_run, shift) in [(0.0, 0.37), (1.65, 0.37), (-0.8, 131.6), (1e-4, 263.5)] {
            let (x, u) = state(&pv, v_run, shift);
            let (mut dv, mut dp) = (vec![0.0; x.len()], vec![0.0; x.len()]);
            vector::rhs(0.0, &x, &u, &pv, &mut dv);
            plain::rhs(0.0, &x, &u, &pp, &mut dp);
            assert!(dv.iter().all(|d| d.is_finite()), "n = {n}, v = {v_run}: a derivative is not finite");
            assert!(dv.iter().any(|&d| d != 0.0), "n = {n}, v = {v_run}: every derivative is zero");
            if let Some((k, a, b)) = first_difference(&dv, &dp) {
                panic!("n = {n}, v = {v_run}, shift {shift}: dx[{k}] is {a:e} in the vector form, {b:e} in the plain one");
            }
            // The outputs: the sprocket torques, the smooth maximum's two log-sum-exp passes, the
            // kinetic energy and the loads, each a sum accumulated in a block's rows.
            let (mut yv, mut yp) = (vec![0.0; vector::N_OUTPUTS], vec![0.0; plain::N_OUTPUTS]);
            vector::outputs(0.0, &x, &u, &pv, &mut yv);
            plain::outputs(0.0, &x, &u, &pp, &mut yp);
            assert!(yv.iter().all(|y| y.is_finite()), "n = {n}, v = {v_run}: an output is not finite");
            if let Some((k, a, b)) = first_difference(&yv, &yp) {
                let name = vector::OUTPUTS[k].name;
                panic!("n = {n}, v = {v_run}, shift {shift}: output {name} is {a:e} in the vector form, {b:e} in the plain one");
            }
        }
    }
}

#[test]
fn sums_accumulated_in_vector_loops_give_the_plain_form_s_bits() {
    // sum_demo reads element 3 in an output, so n >= 3; 66 has 64 interior rows, one full block.
    for n in [3, 8, 64, 65, 66, 200] {
        let mut pv = sum_vector::Params::default();
        let mut pp = sum_plain::Params::default();
        for (name, value) in [("n", n as f64), ("L_chain", 0.1 * n as f64)] {
            pv.set(name, None, value).expect("sum_demo has the parameter");
            pp.set(name, None, value).expect("sum_demo_plain has the parameter");
        }
        for i in 1..=n {
            let engaged = if i % 3 == 0 { 0.0 } else { 1.0 + 0.1 * i as f64 };
            pv.set("engaged", Some(i), engaged).expect("sum_demo has engaged");
            pp.set("engaged", Some(i), engaged).expect("sum_demo_plain has engaged");
        }
        let mut x = vec![0.0; sum_vector::n_states(&pv)];
        sum_vector::initial_state(&pv, &mut x);
        for (k, xk) in x.iter_mut().enumerate() {
            *xk += 1e-3 * ((k as f64) * 0.71).sin();
        }
        let u = sum_vector::INPUT_DEFAULTS.to_vec();
        let (mut dv, mut dp) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        sum_vector::rhs(0.0, &x, &u, &pv, &mut dv);
        sum_plain::rhs(0.0, &x, &u, &pp, &mut dp);
        assert!(dv[1] != 0.0, "n = {n}: the sprocket's acceleration, which reads the sum, is zero");
        if let Some((k, a, b)) = first_difference(&dv, &dp) {
            panic!("n = {n}: dx[{k}] is {a:e} in the vector form, {b:e} in the plain one");
        }
        let (mut yv, mut yp) = (vec![0.0; sum_vector::N_OUTPUTS], vec![0.0; sum_plain::N_OUTPUTS]);
        sum_vector::outputs(0.0, &x, &u, &pv, &mut yv);
        sum_plain::outputs(0.0, &x, &u, &pp, &mut yp);
        if let Some((k, a, b)) = first_difference(&yv, &yp) {
            panic!("n = {n}: output {k} is {a:e} in the vector form, {b:e} in the plain one");
        }
    }
}

#[test]
fn the_whole_conveyor_s_vector_rhs_and_outputs_give_the_plain_form_s_bits() {
    use generated::afc_fluid_coupling as conveyor;
    use generated::fixtures::afc_fluid_coupling_plain as conveyor_plain;
    // The fluid coupling conveyor at its defaults: the sprocket sums fused into the chain's loop, the
    // drives reading them, the outputs' sums. The state moved off its initial values a little (every
    // state, so the drives' too), then with the chain running.
    let (pv, pp) = (conveyor::Params::default(), conveyor_plain::Params::default());
    let mut x = vec![0.0; conveyor::n_states(&pv)];
    conveyor::initial_state(&pv, &mut x);
    for (k, xk) in x.iter_mut().enumerate() {
        *xk += 1e-6 * ((k as f64) * 0.61).sin();
    }
    let u = conveyor::INPUT_DEFAULTS.to_vec();
    let n = pv.chain__n as usize;
    let v0 = conveyor::STATES
        .iter()
        .take_while(|s| s.name != "chain.v")
        .map(|s| if s.size.is_some() { n } else { 1 })
        .sum::<usize>();
    let mut running = x.clone();
    for v in &mut running[v0..v0 + n] {
        *v += 1.65;
    }
    for (label, x) in [("moved", &x), ("running", &running)] {
        let (mut dv, mut dp) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        conveyor::rhs(0.0, x, &u, &pv, &mut dv);
        conveyor_plain::rhs(0.0, x, &u, &pp, &mut dp);
        assert!(dv.iter().all(|d| d.is_finite()), "{label}: a derivative is not finite");
        if let Some((k, a, b)) = first_difference(&dv, &dp) {
            panic!("{label}: dx[{k}] is {a:e} in the vector form, {b:e} in the plain one");
        }
        let (mut yv, mut yp) = (vec![0.0; conveyor::N_OUTPUTS], vec![0.0; conveyor_plain::N_OUTPUTS]);
        conveyor::outputs(0.0, x, &u, &pv, &mut yv);
        conveyor_plain::outputs(0.0, x, &u, &pp, &mut yp);
        if let Some((k, a, b)) = first_difference(&yv, &yp) {
            panic!(
                "{label}: output {} is {a:e} in the vector form, {b:e} in the plain one",
                conveyor::OUTPUTS[k].name
            );
        }
    }
}
