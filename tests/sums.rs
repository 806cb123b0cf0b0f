//! Reductions over arrays (`sum(i in 1..n, ...)`) and the functions `floor` and `mod`, end to end:
//! the fixture `codegen/tests/fixtures/sum_demo.model` (a sprocket driven through the tangential
//! forces of a closed chain) through the interpreter and through its generated Rust, which
//! generated/fixtures/build.rs compiles into `generated::fixtures` (its snapshots are in codegen/tests/snapshots.rs).
//!
//! The generated code is compared with the interpreter (1e-12), its Jacobian (with the dense rows of
//! the scalar equations that read the arrays through sums) with central differences, the sum of a
//! known series with its closed form at several sizes, and `rhs` and `jacobian` must not allocate.

mod common;

use common::*;

use codegen::interp::{Interpreted, ParamValues};

// The fixture is compiled into `generated::fixtures` by generated/fixtures/build.rs, like models/.
use generated::fixtures::sum_demo;
use generated::Model;

const FIXTURE_MODEL: &str = "codegen/tests/fixtures/sum_demo.model";

// Counting allocations of this thread only (the tests run in parallel).
mod alloc_count;
use alloc_count::allocations;

// ----- Helpers -----

fn compiled() -> codegen::Compiled {
    codegen::compile_file(&workspace_path(FIXTURE_MODEL))
        .unwrap_or_else(|e| panic!("sum_demo does not compile:\n{e}"))
}

fn interpreted() -> Interpreted {
    Interpreted::new(compiled().model).expect("structure")
}

fn generated_with(n: f64) -> sum_demo::Model {
    let mut g = sum_demo::Model::default();
    g.set("n", None, n).expect("n");
    g.validate().expect("valid");
    g
}

fn params_n(m: &Interpreted, n: f64) -> ParamValues {
    let mut p = m.default_params();
    m.set_param(&mut p, "n", None, n).expect("n");
    m.validate(&p).expect("valid");
    p
}

/// A random point: every state moved, the element speeds and displacements by small amounts.
fn random_point(m: &Interpreted, p: &ParamValues, rng: &mut Rng) -> (Vec<f64>, Vec<f64>) {
    let (offsets, n) = m.layout(p);
    let mut x = vec![0.0; n];
    m.initial_state(p, &mut x);
    for (s, info) in m.model.states.iter().enumerate() {
        match info.size {
            None => x[offsets[s]] += rng.range(-3.0, 3.0),
            Some(size) => {
                for k in 0..m.model.size_of(&p.scalars, size) {
                    x[offsets[s] + k] += rng.range(-0.05, 0.05);
                }
            }
        }
    }
    let u = vec![rng.range(50.0, 150.0)];
    (x, u)
}

/// A point away from the jumps of `floor` (in der(z) = mod(theta, 2*pi)*w, at theta = 2*pi*k).
fn away_from_jumps(m: &Interpreted, x: &mut [f64]) {
    let theta = m.model.states.iter().position(|s| s.name == "theta").expect("theta");
    let tau = 2.0 * std::f64::consts::PI;
    let r = x[theta].rem_euclid(tau);
    if r < 0.1 || r > tau - 0.1 {
        x[theta] += 0.5;
    }
}

// ----- Tests -----

#[test]
fn interpreted_and_generated_agree() {
    let m = interpreted();
    let mut rng = Rng::new(5);
    for n in [3.0, 8.0, 13.0] {
        let p = params_n(&m, n);
        let g = generated_with(n);
        assert_eq!(m.n_states(&p), g.n_states());
        assert_eq!(m.jacobian_pattern(&p), g.jacobian_pattern(), "n = {n}: Jacobian pattern");
        let ns = g.n_states();
        let (mut xi, mut xg) = (vec![0.0; ns], vec![0.0; ns]);
        m.initial_state(&p, &mut xi);
        g.initial_state(&mut xg);
        assert_eq!(xi, xg, "initial state");
        for _ in 0..5 {
            let (x, u) = random_point(&m, &p, &mut rng);
            let t = rng.range(0.0, 2.0);
            let (mut di, mut dg) = (vec![0.0; ns], vec![0.0; ns]);
            m.rhs(t, &x, &u, &p, &mut di);
            g.rhs(t, &x, &u, &mut dg);
            let scale = di.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            for k in 0..ns {
                assert!(
                    close(di[k], dg[k], 1e-12, 1e-12 * scale),
                    "n = {n}: rhs {k}: {} vs {}",
                    di[k],
                    dg[k]
                );
            }
            let nnz = g.jacobian_pattern().1.len();
            let (mut ji, mut jg) = (vec![0.0; nnz], vec![0.0; nnz]);
            m.jacobian(t, &x, &u, &p, &mut ji);
            g.jacobian(t, &x, &u, &mut jg);
            let jscale = ji.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            for k in 0..nnz {
                assert!(
                    close(ji[k], jg[k], 1e-12, 1e-12 * jscale),
                    "n = {n}: jacobian {k}: {} vs {}",
                    ji[k],
                    jg[k]
                );
            }
            let no = m.model.outputs.len();
            let (mut yi, mut yg) = (vec![0.0; no], vec![0.0; no]);
            m.outputs(t, &x, &u, &p, &mut yi);
            g.eval_outputs(t, &x, &u, &mut yg);
            for k in 0..no {
                assert!(
                    close(yi[k], yg[k], 1e-12, 1e-12),
                    "n = {n}: output {}: {} vs {}",
                    m.model.outputs[k].name,
                    yi[k],
                    yg[k]
                );
            }
        }
    }
}

#[test]
fn jacobian_matches_central_differences() {
    let m = interpreted();
    let mut rng = Rng::new(9);
    for n in [3.0, 6.0] {
        let p = params_n(&m, n);
        let g = generated_with(n);
        let ns = g.n_states();
        let (row_ptr, col_idx) = g.jacobian_pattern();
        for r in 0..ns {
            let cols = &col_idx[row_ptr[r]..row_ptr[r + 1]];
            assert!(cols.windows(2).all(|w| w[0] < w[1]), "row {r}: columns not sorted: {cols:?}");
        }
        // The scalar rows der(w) and der(q) read every element of `x` (and `v`) through sums.
        let (offsets, _) = m.layout(&p);
        let w_row = offsets[1];
        assert_eq!(row_ptr[w_row + 1] - row_ptr[w_row], 1 + n as usize, "der(w): theta and every x[i]");
        for trial in 0..3 {
            let (mut x, u) = random_point(&m, &p, &mut rng);
            away_from_jumps(&m, &mut x);
            let t = 0.3 * trial as f64;
            let mut values = vec![0.0; col_idx.len()];
            g.jacobian(t, &x, &u, &mut values);
            let mut dense = vec![0.0; ns * ns];
            for r in 0..ns {
                for k in row_ptr[r]..row_ptr[r + 1] {
                    dense[r * ns + col_idx[k]] = values[k];
                }
            }
            let (mut fp, mut fm) = (vec![0.0; ns], vec![0.0; ns]);
            for c in 0..ns {
                let h = 1e-6 * x[c].abs().max(1e-2);
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[c] += h;
                xm[c] -= h;
                g.rhs(t, &xp, &u, &mut fp);
                g.rhs(t, &xm, &u, &mut fm);
                for r in 0..ns {
                    let fd = (fp[r] - fm[r]) / (2.0 * h);
                    let row_scale: f64 = (0..ns).map(|k| dense[r * ns + k].abs()).fold(0.0, f64::max);
                    assert!(
                        close(fd, dense[r * ns + c], 1e-5, 1e-7 * row_scale + 1e-9),
                        "n = {n}: d dx[{r}] / d x[{c}]: finite difference {fd:e}, generated {:e}",
                        dense[r * ns + c]
                    );
                }
            }
        }
    }
}

#[test]
fn sum_of_a_known_series() {
    let m = interpreted();
    let series = m.model.outputs.iter().position(|o| o.name == "series").expect("series");
    for n in [3usize, 4, 10, 57, 1000] {
        let p = params_n(&m, n as f64);
        let g = generated_with(n as f64);
        let ns = g.n_states();
        let mut x = vec![0.0; ns];
        g.initial_state(&mut x);
        let no = m.model.outputs.len();
        let (mut yi, mut yg) = (vec![0.0; no], vec![0.0; no]);
        m.outputs(0.0, &x, &[100.0], &p, &mut yi);
        g.eval_outputs(0.0, &x, &[100.0], &mut yg);
        let expected = (n * (n + 1) / 2) as f64;
        assert_eq!(yi[series], expected, "interpreted, n = {n}");
        assert_eq!(yg[series], expected, "generated, n = {n}");
    }
}

#[test]
fn sums_floor_and_mod_values() {
    let m = interpreted();
    let p = params_n(&m, 5.0);
    let g = generated_with(5.0);
    let ns = g.n_states();
    let mut x = vec![0.0; ns];
    g.initial_state(&mut x);
    let (offsets, _) = m.layout(&p);
    let (xo, vo) = (offsets[4], offsets[5]);
    x[0] = 13.0; // theta: two whole turns and a bit
    for k in 0..5 {
        x[vo + k] = 0.1 * (k + 1) as f64;
    }
    x[xo + 2] = 0.65; // element 3 at (3 - 1)*l + 0.65 = 0.85 > L_chain = 0.8: wraps to 0.05
    let mut y = vec![0.0; m.model.outputs.len()];
    g.eval_outputs(0.0, &x, &[100.0], &mut y);
    let out = |name: &str| y[m.model.outputs.iter().position(|o| o.name == name).expect("output")];
    // Momentum: (m + m_load)*(0.1 + 0.2 + 0.3 + 0.4 + 0.5).
    assert!(close(out("p_chain"), 2.5 * 1.5, 1e-14, 0.0), "p_chain = {}", out("p_chain"));
    assert!(out("stretch").abs() < 1e-15, "stretch = {}", out("stretch"));
    assert_eq!(out("laps"), 2.0);
    assert!(close(out("X_3"), 0.05, 1e-12, 1e-15), "X_3 = {}", out("X_3"));
    // mod of a negative value is still in [0, y).
    let mut dx = vec![0.0; ns];
    x[0] = -1.0;
    x[1] = 1.0;
    g.rhs(0.0, &x, &[100.0], &mut dx);
    assert!(close(dx[3], 2.0 * std::f64::consts::PI - 1.0, 1e-14, 0.0), "der(z) = {}", dx[3]);
}

#[test]
fn loop_invariant_sums_are_computed_once() {
    // In `rhs`, every sum is a local computed before the loops that read it (the chain's equations
    // read `M_load`, a sum over a parameter array), never inside them.
    let code = codegen::emit(&compiled()).expect("emits");
    let rhs = code.split("pub fn rhs(").nth(1).and_then(|s| s.split("pub fn jacobian(").next()).expect("rhs");
    let first_loop = rhs.find("// Loop over").expect("a loop");
    let defs: Vec<usize> = rhs.match_indices("let sum").map(|(i, _)| i).collect();
    assert!(!defs.is_empty());
    assert!(defs.iter().all(|&i| i < first_loop), "a sum is defined inside a loop of rhs");
    assert!(rhs[first_loop..].contains("sum0"), "the loop reads the hoisted sum");
}

#[test]
fn rhs_and_jacobian_do_not_allocate() {
    let g = generated_with(1730.0);
    let n = g.n_states();
    let mut x = vec![0.0; n];
    g.initial_state(&mut x);
    let u = [100.0];
    let mut dx = vec![0.0; n];
    let mut values = vec![0.0; g.jacobian_pattern().1.len()];
    let mut y = vec![0.0; sum_demo::N_OUTPUTS];
    let before = allocations();
    for _ in 0..3 {
        g.rhs(0.1, &x, &u, &mut dx);
        g.jacobian(0.1, &x, &u, &mut values);
        g.eval_outputs(0.1, &x, &u, &mut y);
    }
    assert_eq!(allocations(), before, "rhs, jacobian or outputs allocated");
}

#[test]
fn sums_need_their_boundary_rows() {
    // The cyclic sum reads x[i-1] and x[i+1]: sizes below 3 would make its peeled rows overlap.
    let mut g = sum_demo::Model::default();
    g.set("n", None, 2.0).expect("n");
    assert!(g.validate().is_err());
}
