//! Checks that hold for every file in `models/`: the generated Jacobian against central finite
//! differences of the generated right-hand side (an independent check of the symbolic derivatives and
//! of the sparsity pattern), and the generated code against the run-time interpreter (two
//! independent evaluators of the same IR) to 1e-12 relative; for models with discrete logic, also
//! their event functions and event assignments.

mod common;

use common::events::*;
use common::*;

/// A generator of its own for each model, so that adding a model file does not move the random
/// points of the others.
fn rng_for(seed: u64, name: &str) -> Rng {
    Rng::new(name.bytes().fold(seed, |h, b| h.wrapping_mul(131).wrapping_add(b as u64)))
}

/// A random point near the initial state: arrays are perturbed a little relative to their spacing so
/// that piecewise terms (slack chain links) stay on one side of their switch.
fn random_point(
    m: &codegen::interp::Interpreted,
    p: &codegen::interp::ParamValues,
    rng: &mut Rng,
) -> (Vec<f64>, Vec<f64>) {
    let (offsets, n) = m.layout(p);
    let mut x = vec![0.0; n];
    m.initial_state(p, &mut x);
    for (s, info) in m.model.states.iter().enumerate() {
        match info.size {
            None => x[offsets[s]] += rng.range(-0.8, 0.8) * (1.0 + 0.1 * x[offsets[s]].abs()),
            Some(size) => {
                let len = m.model.size_of(&p.scalars, size);
                for k in 0..len {
                    let v = &mut x[offsets[s] + k];
                    *v += rng.range(-2e-7, 2e-7);
                }
            }
        }
    }
    let u = m
        .model
        .inputs
        .iter()
        .map(|i| i.default + rng.range(-1.0, 1.0) * (0.1 * i.default.abs() + 1.0))
        .collect();
    (x, u)
}

fn generated_with(name: &str, sets: &[(&str, f64)]) -> Box<dyn generated::Model> {
    let mut g = generated::by_name(name).unwrap_or_else(|| panic!("`{name}` is compiled into `generated`"));
    for (k, v) in sets {
        g.set(k, None, *v).expect("parameter exists");
    }
    g.validate().expect("valid parameters");
    g
}

#[test]
fn every_model_file_is_compiled_in() {
    for f in model_files() {
        let m = interpret(&f);
        assert!(generated::by_name(&m.model.name).is_some(), "{} is not in generated::NAMES", m.model.name);
    }
}

/// The generated Jacobian at a point, dense, with the central differences of the generated rhs.
fn jacobian_and_differences(
    g: &dyn generated::Model,
    t: f64,
    x: &[f64],
    u: &[f64],
) -> (Vec<f64>, Vec<Vec<jacobian::Step>>) {
    let n = g.n_states();
    let (row_ptr, col_idx) = g.jacobian_pattern();
    let mut values = vec![0.0; col_idx.len()];
    g.jacobian(t, x, u, &mut values);
    let dense = jacobian::dense(n, &row_ptr, &col_idx, &values);
    // Positions of 1e-5 m and speeds of 1e-3 m/s are the smallest scales a step is taken relative to.
    let diffs = jacobian::differences(&|x: &[f64], f: &mut [f64]| g.rhs(t, x, u, f), x, 1e-3);
    (dense, diffs)
}

/// Every entry of every model's generated Jacobian against central differences of the generated
/// rhs, each to 1e-6 of itself plus the differences' own error estimate (tests/common/jacobian.rs);
/// every nonzero entry must be resolved, its tolerance below half its value, so that no term of the
/// Jacobian could be missing and pass (except the negligible ones of tests/common/jacobian.rs). 1e-6 is far above the differences' attainable accuracy (about
/// 1e-8 where truncation and rounding balance) and far below any coefficient's contribution.
#[test]
fn generated_jacobian_matches_central_differences() {
    let (mut checked, mut negligible) = (0, 0);
    for f in model_files() {
        let m = interpret(&f);
        let mut rng = rng_for(7, &m.model.name);
        let sets = common::reduced(&m.model.name);
        let p = params_with(&m, &sets);
        let g = generated_with(&m.model.name, &sets);
        for trial in 0..3 {
            let (x, u) = random_point(&m, &p, &mut rng);
            assert!(
                x.len() <= 1000,
                "{}: {} states, too many for dense differences: reduce it in common::reduced",
                m.model.name,
                x.len()
            );
            let t = 0.1 * trial as f64;
            let (dense, diffs) = jacobian_and_differences(g.as_ref(), t, &x, &u);
            let report = jacobian::check(&diffs, &dense, 1e-6);
            assert!(
                report.mismatches.is_empty(),
                "{}: {:#?}",
                m.model.name,
                &report.mismatches[..report.mismatches.len().min(5)]
            );
            assert!(
                report.unresolved.is_empty(),
                "{}: entries too small to check: {:?}",
                m.model.name,
                report.unresolved
            );
            checked += report.checked;
            negligible += report.negligible;
        }
    }
    println!("{checked} nonzero Jacobian entries checked, {negligible} negligible");
}

/// The check above fails for a Jacobian whose dampers pull on the neighbours' speeds not at all: in
/// `chain` (n = 12) the damper entries of der(v[i]) in v[i+1] and v[i-1] are c/m = 350/55.6 =
/// 6.29 1/s, beside the spring entries 2k/m = 9.35e7 1/s of the same row. The tolerance used before,
/// 1e-7 of the row's largest entry (9.35 1/s), passed them at zero; it is evaluated here on the same
/// wrong Jacobian to show the difference.
#[test]
fn a_jacobian_without_damping_fails_the_check() {
    let f = models_dir().join("chain.model");
    let m = interpret(&f);
    let sets = reduced("chain");
    let p = params_with(&m, &sets);
    let g = generated_with("chain", &sets);
    let (x, u) = random_point(&m, &p, &mut rng_for(7, "chain"));
    let (mut dense, diffs) = jacobian_and_differences(g.as_ref(), 0.0, &x, &u);
    let n = g.n_states();
    let (ov, n_el) = (g.layout().0[state(g.as_ref(), "v")], 12);
    let mut dropped = 0;
    for r in ov..ov + n_el {
        for c in ov..ov + n_el {
            if c != r && dense[r * n + c] != 0.0 {
                dense[r * n + c] = 0.0;
                dropped += 1;
            }
        }
    }
    assert_eq!(dropped, 2 * n_el, "two neighbour damper entries per element");
    let report = jacobian::check(&diffs, &dense, 1e-6);
    assert_eq!(report.mismatches.len(), dropped, "every dropped damper entry is found");
    for e in &report.mismatches {
        assert!(close(e.difference, 350.0 / 55.6, 1e-6, 0.0), "{e:?}: the differences give c/m");
    }
    let old_passes = (0..n).all(|r| {
        let row_scale = (0..n).map(|c| dense[r * n + c].abs()).fold(0.0, f64::max);
        (0..n).all(|c| {
            let (d, _) = jacobian::estimate(&diffs, r, c);
            close(d, dense[r * n + c], 1e-5, 1e-7 * row_scale + 1e-12)
        })
    });
    assert!(old_passes, "the row-relative tolerance could not see the damping");
}

#[test]
fn interpreted_and_generated_agree() {
    for f in model_files() {
        let m = interpret(&f);
        let mut rng = rng_for(11, &m.model.name);
        let sets = common::reduced(&m.model.name);
        let p = params_with(&m, &sets);
        let g = generated_with(&m.model.name, &sets);
        assert_eq!(m.n_states(&p), g.n_states(), "{}: state count", m.model.name);
        assert_eq!(m.jacobian_pattern(&p), g.jacobian_pattern(), "{}: Jacobian pattern", m.model.name);
        let n = g.n_states();
        let mut xi = vec![0.0; n];
        let mut xg = vec![0.0; n];
        m.initial_state(&p, &mut xi);
        g.initial_state(&mut xg);
        for k in 0..n {
            assert!(
                close(xi[k], xg[k], 1e-12, 1e-300),
                "{}: initial state {k}: {} vs {}",
                m.model.name,
                xi[k],
                xg[k]
            );
        }
        for _ in 0..5 {
            let (x, u) = random_point(&m, &p, &mut rng);
            let t = rng.range(0.0, 2.0);
            let (mut di, mut dg) = (vec![0.0; n], vec![0.0; n]);
            m.rhs(t, &x, &u, &p, &mut di);
            g.rhs(t, &x, &u, &mut dg);
            for k in 0..n {
                assert!(
                    close(di[k], dg[k], 1e-12, 1e-12 * di.iter().fold(0.0f64, |a, b| a.max(b.abs()))),
                    "{}: rhs {k}: {} vs {}",
                    m.model.name,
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
                    close(ji[k], jg[k], 1e-12, 1e-14 * jscale),
                    "{}: jacobian entry {k}: {} vs {}",
                    m.model.name,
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
                    close(yi[k], yg[k], 1e-12, 1e-300),
                    "{}: output {k}: {} vs {}",
                    m.model.name,
                    yi[k],
                    yg[k]
                );
            }
        }
    }
}

#[test]
fn interpreted_and_generated_events_agree() {
    let mut rng = Rng::new(13);
    for f in model_files() {
        let m = interpret(&f);
        if m.n_events() == 0 && m.model.discretes.is_empty() {
            continue;
        }
        let sets = common::reduced(&m.model.name);
        let mut g = generated_with(&m.model.name, &sets);
        let p = params_with(&m, &sets);
        check_events_agree(&m, &p, &mut *g, &mut rng);
    }
}
