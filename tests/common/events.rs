//! The check that the interpreter and the generated code agree on events and discrete variables,
//! shared by the tests of the model files and of the discrete-logic fixtures.

use codegen::interp::{Interpreted, ParamValues};
use generated::Model;

use super::{close, Rng};

pub fn same(a: f64, b: f64, rel: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan()) || close(a, b, rel, 1e-300)
}

/// Random discrete values: the initial value, 0, 1 or a random number; for a `held` timer a start
/// time before `t` or `+inf`.
pub fn random_discretes(m: &Interpreted, t: f64, rng: &mut Rng) -> Vec<f64> {
    m.model
        .discretes
        .iter()
        .map(|d| {
            let r = rng.next();
            if d.hidden {
                if r < 0.3 {
                    f64::INFINITY
                } else {
                    t - rng.range(0.0, 3.0)
                }
            } else if r < 0.25 {
                d.init
            } else if r < 0.5 {
                0.0
            } else if r < 0.75 {
                1.0
            } else {
                rng.range(-2.0, 2.0)
            }
        })
        .collect()
}

/// Event functions, event assignments, `init_events` and `reset_discretes` of the two evaluators
/// agree to 1e-12 at random points with random discrete values; so do the right-hand side and
/// the outputs, which read the discretes.
pub fn check_events_agree(m: &Interpreted, p0: &ParamValues, gen: &mut dyn Model, rng: &mut Rng) {
    let name = m.model.name.clone();
    // The interpreted model was loaded by absolute path, the compiled one by workspace-relative path.
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/");
    let interpreted: Vec<String> = m.events().iter().map(|e| e.replace(root, "")).collect();
    let compiled: Vec<String> = gen.events().iter().map(|e| e.replace(root, "")).collect();
    assert_eq!(interpreted, compiled, "{name}: event descriptions");
    assert_eq!(m.n_events(), gen.n_events());
    let metas: Vec<(String, String, f64, bool)> =
        m.model.discretes.iter().map(|d| (d.name.clone(), d.unit.clone(), d.init, d.hidden)).collect();
    let gmetas: Vec<(String, String, f64, bool)> =
        gen.discretes().iter().map(|d| (d.name.to_string(), d.unit.to_string(), d.init, d.hidden)).collect();
    assert_eq!(metas, gmetas, "{name}: discrete variables");
    let n = m.n_states(p0);
    let ne = m.n_events();
    let nd = m.model.discretes.len();
    for _ in 0..8 {
        let mut x = vec![0.0; n];
        m.initial_state(p0, &mut x);
        for v in x.iter_mut() {
            *v += rng.range(-3.0, 3.0) * (1.0 + 0.1 * v.abs());
        }
        let u: Vec<f64> = m
            .model
            .inputs
            .iter()
            .map(|i| i.default + rng.range(-1.0, 1.0) * (0.1 * i.default.abs() + 100.0))
            .collect();
        let t = rng.range(0.0, 5.0);
        let ds = random_discretes(m, t, rng);
        let mut p = p0.clone();
        let set_all = |gen: &mut dyn Model, p: &mut ParamValues| {
            for (d, v) in m.model.discretes.iter().zip(&ds) {
                m.set_param(p, &d.name, None, *v).expect("a discrete");
                gen.set(&d.name, None, *v).expect("a discrete");
            }
        };
        set_all(gen, &mut p);
        let mut gd = vec![0.0; nd];
        gen.discrete_values(&mut gd);
        assert_eq!(gd, p.discretes, "{name}: discrete values after set");

        let (mut gi, mut gg) = (vec![0.0; ne], vec![0.0; ne]);
        m.event_values(t, &x, &u, &p, &mut gi);
        gen.event_values(t, &x, &u, &mut gg);
        for k in 0..ne {
            assert!(
                same(gi[k], gg[k], 1e-12),
                "{name}: event {k} ({}): g {} vs {}",
                m.events()[k],
                gi[k],
                gg[k]
            );
        }
        let (mut di, mut dg) = (vec![0.0; n], vec![0.0; n]);
        m.rhs(t, &x, &u, &p, &mut di);
        gen.rhs(t, &x, &u, &mut dg);
        for k in 0..n {
            assert!(same(di[k], dg[k], 1e-12), "{name}: rhs {k}: {} vs {}", di[k], dg[k]);
        }
        let no = m.model.outputs.len();
        let (mut yi, mut yg) = (vec![0.0; no], vec![0.0; no]);
        m.outputs(t, &x, &u, &p, &mut yi);
        gen.eval_outputs(t, &x, &u, &mut yg);
        for k in 0..no {
            assert!(same(yi[k], yg[k], 1e-12), "{name}: output {k}: {} vs {}", yi[k], yg[k]);
        }
        for k in 0..ne {
            let mut pk = p.clone();
            set_all(gen, &mut pk);
            m.apply_event(k, t, &x, &u, &mut pk);
            gen.apply_event(k, t, &x, &u);
            gen.discrete_values(&mut gd);
            // `j` indexes the interpreter's discretes, the generated ones and their names alike.
            #[allow(clippy::needless_range_loop)]
            for j in 0..nd {
                assert!(
                    same(pk.discretes[j], gd[j], 1e-12),
                    "{name}: event {k} ({}): `{}` becomes {} vs {}",
                    m.events()[k],
                    m.model.discretes[j].name,
                    pk.discretes[j],
                    gd[j]
                );
            }
        }
        let mut pk = p.clone();
        set_all(gen, &mut pk);
        m.init_events(t, &x, &u, &mut pk);
        gen.init_events(t, &x, &u);
        gen.discrete_values(&mut gd);
        assert_eq!(pk.discretes, gd, "{name}: init_events");
        gen.reset_discretes();
        m.reset_discretes(&mut pk);
        gen.discrete_values(&mut gd);
        assert_eq!(pk.discretes, gd, "{name}: reset_discretes");
        assert_eq!(pk.discretes, m.default_params().discretes, "{name}: reset to the initial values");
    }
}
