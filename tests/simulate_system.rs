//! The two `System` adapters agree: a model compiled in by `generated` and the same model file
//! loaded at run time through the interpreter have the same names, units, layout, parameters,
//! right-hand side and outputs; and `system::open` picks the right one or says what exists.

use std::path::Path;

use afc::system::{self, Compiled, Loaded, System};

fn models_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models")
}

/// Both adapters of every compiled model, with the parameter changes `sets` applied to both.
fn both(name: &str, sets: &[(&str, f64)]) -> (Box<dyn System>, Box<dyn System>) {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    let mut c: Box<dyn System> = Box::new(Compiled::by_name(name).unwrap());
    let mut l: Box<dyn System> = Box::new(Loaded::open(&models_dir().join(format!("{name}.model"))).unwrap());
    for (k, v) in sets {
        c.set_param(k, None, *v).unwrap();
        l.set_param(k, None, *v).unwrap();
    }
    (c, l)
}

#[test]
fn compiled_and_loaded_agree_on_every_model() {
    for &name in generated::NAMES {
        let sets: &[(&str, f64)] = match name {
            "chain" | "chain_sprocket" => &[("n", 3.0)],
            "afc_fluid_coupling" | "afc_cst" | "afc_fc_2p2" | "afc_fc_tl" => &[("chain.n", 3.0)],
            _ => &[],
        };
        let (c, l) = both(name, sets);
        assert_eq!(c.name(), l.name());
        assert_eq!(c.n_states(), l.n_states(), "{name}");
        assert_eq!(c.state_names(), l.state_names(), "{name}");
        assert_eq!(c.state_units(), l.state_units(), "{name}");
        assert_eq!(c.input_names(), l.input_names(), "{name}");
        assert_eq!(c.input_units(), l.input_units(), "{name}");
        assert_eq!(c.input_defaults(), l.input_defaults(), "{name}");
        assert_eq!(c.output_names(), l.output_names(), "{name}");
        assert_eq!(c.output_units(), l.output_units(), "{name}");
        assert_eq!(c.params(), l.params(), "{name}");
        assert_eq!(c.n_events(), l.n_events(), "{name}");
        c.validate().unwrap();
        l.validate().unwrap();
        let n = c.n_states();
        let (mut xc, mut xl) = (vec![0.0; n], vec![0.0; n]);
        c.initial_state(&mut xc);
        l.initial_state(&mut xl);
        assert_eq!(xc, xl, "{name}");
        // A point away from the initial state, so that the equations do something.
        let x: Vec<f64> = xc.iter().enumerate().map(|(k, v)| v + 1e-3 * (k as f64 + 1.0)).collect();
        let u = c.input_defaults();
        let (mut dc, mut dl) = (vec![0.0; n], vec![0.0; n]);
        c.rhs(0.1, &x, &u, &mut dc);
        l.rhs(0.1, &x, &u, &mut dl);
        // Relative to the largest derivative: chain accelerations are differences of large tensions.
        let scale = 1.0 + dc.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        for k in 0..n {
            assert!((dc[k] - dl[k]).abs() <= 1e-12 * scale, "{name}: der {k}: {} vs {}", dc[k], dl[k]);
        }
        let m = c.output_names().len();
        let (mut yc, mut yl) = (vec![0.0; m], vec![0.0; m]);
        c.outputs(0.1, &x, &u, &mut yc);
        l.outputs(0.1, &x, &u, &mut yl);
        for k in 0..m {
            assert!(
                (yc[k] - yl[k]).abs() <= 1e-12 * (1.0 + yc[k].abs()),
                "{name}: output {k}: {} vs {}",
                yc[k],
                yl[k]
            );
        }
        assert_eq!(c.jacobian_pattern(), l.jacobian_pattern(), "{name}");
    }
}

#[test]
fn array_states_are_named_by_element() {
    let (c, _) = both("chain", &[("n", 3.0)]);
    let names = c.state_names();
    assert_eq!(names.len(), 6);
    assert_eq!(&names[..3], ["x[1]", "x[2]", "x[3]"]);
    assert_eq!(&names[3..], ["v[1]", "v[2]", "v[3]"]);
    assert!(c.params().iter().any(|p| p.name == "n" && p.is_size));
}

#[test]
fn open_picks_the_adapter_and_names_what_exists() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    let dir = tempfile::tempdir().unwrap();
    let name = generated::NAMES[0];
    let s = system::open(name, dir.path()).unwrap();
    assert_eq!(s.name(), name);
    let e = system::open("no_such_model", dir.path()).err().unwrap().to_string();
    assert!(e.contains("no_such_model") && e.contains(name), "{e}");
    let e = system::open("missing.model", dir.path()).err().unwrap().to_string();
    assert!(e.contains("missing.model") && e.contains("does not exist"), "{e}");
    std::fs::write(dir.path().join("broken.model"), "model broken { state x: m der(x) = y }").unwrap();
    let e = system::open("broken.model", dir.path()).err().unwrap().to_string();
    assert!(e.contains("broken.model"), "{e}");
    std::fs::write(dir.path().join("ok.model"), "model ok { state x: m = 1 der(x) = 0 }").unwrap();
    let s = system::open("ok.model", dir.path()).unwrap();
    assert_eq!(s.state_names(), ["x"]);
    // A path with a folder is a model file even without the extension check.
    let s = system::open(dir.path().join("ok.model").to_str().unwrap(), Path::new("/nonexistent")).unwrap();
    assert_eq!(s.name(), "ok");
}
