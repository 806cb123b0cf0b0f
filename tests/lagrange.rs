//! Lagrange's equations as the compiler derives them, checked against the hand derivations of
//! docs/physics.md §4 (gearbox: `J_e dw_1/dt + b_e w_1 = T_1 - T_n/N`, eq. 4.25) and §5 (CST: the 2x2 mass
//! matrix `M_11`, `M_22`, `M_12` and the generalized forces of the virtual work
//! `T_in dq_1 - T_clutch dq_r - T_o dq_o`), at random parameter values, and the energy balance
//! `dE/dt = Q . q' - 2 D` of every Lagrangian model at random states.

mod common;

use codegen::expr::{eval, Var};
use codegen::interp::{Interpreted, ParamValues};
use common::*;

/// Random positive values for every parameter (sizes kept), so that the check is not tied to the
/// defaults.
fn random_params(m: &Interpreted, rng: &mut Rng) -> ParamValues {
    let mut p = m.default_params();
    for (k, info) in m.model.params.iter().enumerate() {
        if !info.is_size && info.size.is_none() {
            p.scalars[k] = rng.range(0.5, 3.0);
        }
    }
    p
}

fn param(m: &Interpreted, p: &ParamValues, name: &str) -> f64 {
    let k =
        m.model.params.iter().position(|q| q.name == name).unwrap_or_else(|| panic!("no parameter {name}"));
    p.scalars[k]
}

fn input_index(m: &Interpreted, name: &str) -> usize {
    m.model.inputs.iter().position(|q| q.name == name).unwrap_or_else(|| panic!("no input {name}"))
}

fn state_index(m: &Interpreted, name: &str) -> usize {
    m.model.states.iter().position(|q| q.name == name).unwrap_or_else(|| panic!("no state {name}"))
}

fn eval_at(m: &Interpreted, e: codegen::expr::ExprId, p: &ParamValues, x: &[f64], u: &[f64]) -> f64 {
    let tables: Vec<_> = m.model.tables.iter().map(|t| t.data.clone()).collect();
    let (offsets, _) = m.layout(p);
    value_at(m, e, p, x, u, &offsets, &tables, None)
}

/// Evaluates `e` with array elements resolved at element `row` (0-based) of a reduction, and
/// reductions (`Var::Sum`, as in the drives loaded by a chain's tooth forces) summed element by
/// element: an evaluator independent of the interpreter's tapes.
#[allow(clippy::too_many_arguments)]
fn value_at(
    m: &Interpreted,
    e: codegen::expr::ExprId,
    p: &ParamValues,
    x: &[f64],
    u: &[f64],
    offsets: &[usize],
    tables: &[codegen::table::TableData],
    row: Option<(usize, usize)>,
) -> f64 {
    use codegen::sparsity::resolve;
    let arena = &m.model.arena;
    eval(
        arena,
        e,
        &mut |v| match v {
            Var::Param(k) => p.scalars[k as usize],
            Var::ParamElem(k, idx) => {
                let (i, _) = row.unwrap_or((0, 0));
                let arr = &p.arrays[k as usize];
                arr[resolve(idx, i, arr.len())]
            }
            Var::State(s) => x[offsets[s as usize]],
            Var::StateElem(s, idx) => {
                let (i, _) = row.unwrap_or((0, 0));
                let n = m.model.size_of(&p.scalars, m.model.states[s as usize].size.unwrap_or(0));
                x[offsets[s as usize] + resolve(idx, i, n)]
            }
            Var::LoopIndexAt(k) => {
                let (i, n) = row.unwrap_or((0, 1));
                (resolve(codegen::expr::Index::Loop(k), i, n) + 1) as f64
            }
            Var::Discrete(k) => p.discretes[k as usize],
            Var::Input(k) => u[k as usize],
            Var::Time => 0.0,
            Var::Sum(k) => {
                let info = arena.sum_info(k);
                let n = m.model.size_of(&p.scalars, info.size);
                (0..n).map(|i| value_at(m, info.body, p, x, u, offsets, tables, Some((i, n)))).sum()
            }
            _ => f64::NAN,
        },
        tables,
    )
}

#[test]
fn cst_mass_matrix_and_forces_match_the_hand_derivation() {
    let m = interpret(&models_dir().join("cst.model"));
    let info = m.model.lagrange.clone().expect("the CST is a Lagrangian");
    assert_eq!(info.coords.len(), 2);
    let mut rng = Rng::new(3);
    for _ in 0..20 {
        let p = random_params(&m, &mut rng);
        let g = |n: &str| param(&m, &p, n);
        let (j_m, j_1, j_2, j_3, j_4) = (g("J_m"), g("J_1"), g("J_2"), g("J_3"), g("J_4"));
        let j_5p = g("J_5") + g("J_sp");
        let (n12, rs, rp, rr) = (g("N_12"), g("r_s"), g("r_p"), g("r_r"));
        // Hand derivation for general radii: w_2 = w_1/N_12, w_o = (r_s w_2 - r_r w_r)/(r_s + r_r),
        // w_p = (r_s w_2 + r_r w_r)/(2 r_p). docs/physics.md's entries are the case r_s : r_p : r_r = 1 : 1 : 3.
        let a_o = rs / (n12 * (rs + rr));
        let b_o = -rr / (rs + rr);
        let a_p = rs / (n12 * 2.0 * rp);
        let b_p = rr / (2.0 * rp);
        let m11 = j_m + j_1 + j_2 / (n12 * n12) + j_3 * a_p * a_p + j_5p * a_o * a_o;
        let m22 = j_4 + j_3 * b_p * b_p + j_5p * b_o * b_o;
        let m12 = j_3 * a_p * b_p + j_5p * a_o * b_o;
        let x: Vec<f64> = (0..4).map(|_| rng.range(-2.0, 2.0)).collect();
        let u: Vec<f64> = (0..3).map(|_| rng.range(-100.0, 100.0)).collect();
        let got: Vec<f64> = info.mass.iter().map(|&e| eval_at(&m, e, &p, &x, &u)).collect();
        for (k, want) in [m11, m12, m12, m22].iter().enumerate() {
            assert!(close(got[k], *want, 1e-12, 0.0), "M entry {k}: derived {} hand {}", got[k], want);
        }
        let (t_in, t_cl, t_o) =
            (u[input_index(&m, "T_in")], u[input_index(&m, "T_clutch")], u[input_index(&m, "T_o")]);
        let q1 = eval_at(&m, info.generalized[0], &p, &x, &u);
        let qr = eval_at(&m, info.generalized[1], &p, &x, &u);
        assert!(close(q1, t_in - t_o * a_o, 1e-12, 1e-12), "Q_1 {q1}");
        assert!(close(qr, -t_cl - t_o * b_o, 1e-12, 1e-12), "Q_r {qr}");
    }
}

#[test]
fn cst_mass_matrix_at_the_thesis_radii_is_model_md() {
    // docs/physics.md §5 with r_s : r_p : r_r = 1 : 1 : 3, at random inertias.
    let m = interpret(&models_dir().join("cst.model"));
    let info = m.model.lagrange.clone().expect("Lagrangian");
    let mut rng = Rng::new(5);
    for _ in 0..20 {
        let mut p = m.default_params();
        for name in ["J_m", "J_1", "J_2", "J_3", "J_4", "J_5", "J_sp", "N_12"] {
            m.set_param(&mut p, name, None, rng.range(0.3, 20.0)).expect("parameter");
        }
        let g = |n: &str| param(&m, &p, n);
        let j5p = g("J_5") + g("J_sp");
        let n12 = g("N_12");
        let m11 = g("J_m") + g("J_1") + (g("J_2") + g("J_3") / 4.0 + j5p / 16.0) / (n12 * n12);
        let m22 = g("J_4") + 9.0 * g("J_3") / 4.0 + 9.0 * j5p / 16.0;
        let m12 = (3.0 * g("J_3") / 4.0 - 3.0 * j5p / 16.0) / n12;
        let got: Vec<f64> = info.mass.iter().map(|&e| eval_at(&m, e, &p, &[0.0; 4], &[0.0; 3])).collect();
        for (k, want) in [m11, m12, m12, m22].iter().enumerate() {
            assert!(
                close(got[k], *want, 1e-12, 0.0),
                "M entry {k}: derived {} docs/physics.md {}",
                got[k],
                want
            );
        }
    }
}

#[test]
fn gearbox_equation_matches_eq_4_25() {
    let m = interpret(&models_dir().join("gearbox.model"));
    let mut rng = Rng::new(9);
    for _ in 0..20 {
        let p = random_params(&m, &mut rng);
        let g = |n: &str| param(&m, &p, n);
        let j_e = g("J_1") + g("J_2") / g("N_12").powi(2) + g("J_3") / g("N").powi(2);
        let b_e = (1.0 - g("eta_gb")) * g("T_FL") / g("w_FL");
        let n = m.n_states(&p);
        let x: Vec<f64> = (0..n).map(|_| rng.range(-50.0, 50.0)).collect();
        let mut u = vec![0.0; m.model.inputs.len()];
        u[input_index(&m, "T_1")] = rng.range(-5000.0, 5000.0);
        u[input_index(&m, "T_n")] = rng.range(-50000.0, 50000.0);
        let mut dx = vec![0.0; n];
        m.rhs(0.0, &x, &u, &p, &mut dx);
        let w1 = state_index(&m, "w_1");
        let want = (u[input_index(&m, "T_1")] - u[input_index(&m, "T_n")] / g("N") - b_e * x[w1]) / j_e;
        assert!(close(dx[w1], want, 1e-12, 0.0), "dw_1/dt: derived {} hand {}", dx[w1], want);
        assert_eq!(dx[state_index(&m, "q_1")], x[w1]);
        // The output J_e is the referred inertia of eq. 4.25.
        let mut y = vec![0.0; m.model.outputs.len()];
        m.outputs(0.0, &x, &u, &p, &mut y);
        let k = m.model.outputs.iter().position(|o| o.name == "J_e").expect("output J_e");
        assert!(close(y[k], j_e, 1e-12, 0.0));
    }
}

/// `dE/dt = Q . q' - 2 D` along the derived equations: E = T + V is differentiated symbolically
/// along the state derivative the model computes.
#[test]
fn lagrangian_models_balance_energy() {
    let mut rng = Rng::new(13);
    let mut checked = 0;
    for f in model_files() {
        let mut m = interpret(&f);
        let Some(info) = m.model.lagrange.clone() else { continue };
        let n_scalar = m.model.n_scalar_states();
        let arena = &mut m.model.arena;
        let e = arena.add(info.kinetic, info.potential);
        let grads: Vec<_> =
            (0..n_scalar as u32).map(|s| codegen::diff::diff(arena, e, Var::State(s))).collect();
        let m = Interpreted::new(m.model).expect("structure");
        for _ in 0..10 {
            let p = m.default_params();
            let n = m.n_states(&p);
            let mut x = vec![0.0; n];
            m.initial_state(&p, &mut x);
            for v in x.iter_mut().take(n_scalar) {
                *v += rng.range(-2.0, 2.0);
            }
            let u: Vec<f64> = m.model.inputs.iter().map(|i| i.default + rng.range(-10.0, 10.0)).collect();
            let mut dx = vec![0.0; n];
            m.rhs(0.0, &x, &u, &p, &mut dx);
            let de: f64 = grads.iter().enumerate().map(|(s, &g)| eval_at(&m, g, &p, &x, &u) * dx[s]).sum();
            let power: f64 = info
                .coords
                .iter()
                .zip(&info.generalized)
                .map(|(&(_, w), &q)| eval_at(&m, q, &p, &x, &u) * x[w as usize])
                .sum();
            let d = eval_at(&m, info.dissipation, &p, &x, &u);
            let want = power - 2.0 * d;
            let scale = power.abs().max(d.abs()).max(de.abs());
            assert!(
                close(de, want, 1e-10, 1e-12 * scale),
                "{}: dE/dt {de} but Q.q' - 2D = {want}",
                m.model.name
            );
        }
        checked += 1;
    }
    assert!(checked >= 3, "gearbox, CST and motor are Lagrangian models");
}
