//! An FMU instance driven through its safe interface as an importer would: the modes, the values by
//! value reference against the model's own functions, and events against the model's `when` logic.

use afc_fmi::variables::Role;
use afc_fmi::{Instance, Mode};
use afc_runtime::Model;

fn fc_bench() -> Box<dyn Model> {
    Box::new(generated::fc_bench::Model::default())
}

fn vr(instance: &Instance, name: &str) -> usize {
    instance
        .variables()
        .list
        .iter()
        .position(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
}

fn initialized() -> Instance {
    let mut i = Instance::new(fc_bench);
    i.setup_experiment(0.0).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    i
}

/// The derivatives and outputs by value reference are the model's `rhs` and `eval_outputs` at the
/// state, time and inputs the importer set (the same numbers, bit for bit).
#[test]
fn values_are_the_models_own() {
    let mut i = initialized();
    i.enter_continuous_time_mode().unwrap();
    let n = i.n_states();
    let x: Vec<f64> = (0..n).map(|k| 0.1 * (k as f64 + 1.0)).collect();
    i.set_continuous_states(&x).unwrap();
    i.set_time(0.25).unwrap();
    let v_in = vr(&i, "V");
    i.set_real(v_in, 3000.0).unwrap();

    let model = fc_bench();
    let mut u: Vec<f64> = model.inputs().iter().map(|p| p.default).collect();
    u[0] = 3000.0;
    let mut dx = vec![0.0; n];
    model.rhs(0.25, &x, &u, &mut dx);
    let mut got = vec![0.0; n];
    i.derivatives(&mut got).unwrap();
    assert_eq!(got, dx);
    for (k, &d) in dx.iter().enumerate() {
        assert_eq!(i.get_real(n + k).unwrap(), d, "der of state {k} by value reference");
    }
    let mut y = vec![0.0; model.outputs().len()];
    model.eval_outputs(0.25, &x, &u, &mut y);
    let t_e = vr(&i, "T_e");
    let k_t_e = model.outputs().iter().position(|o| o.name == "T_e").unwrap();
    assert_eq!(i.get_real(t_e).unwrap(), y[k_t_e]);
}

/// Parameters are set before initialization only, and a new value moves the initial state and the
/// derivatives with it; outputs and derivatives cannot be set at all.
#[test]
fn parameters_before_initialization_only() {
    let mut i = Instance::new(fc_bench);
    let j = vr(&i, "drive.gb.J_2");
    let j_2 = i.get_real(j).unwrap();
    i.set_real(j, 2.0 * j_2).unwrap();
    assert_eq!(i.get_real(j).unwrap(), 2.0 * j_2);
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    assert_eq!(i.mode(), Mode::Event);
    let err = i.set_real(j, 1.0).unwrap_err();
    assert!(err.0.contains("not allowed in the Event mode"), "{err}");
    let t_e = vr(&i, "T_e");
    let err = i.set_real(t_e, 1.0).unwrap_err();
    assert!(err.0.contains("the model computes it"), "{err}");
    assert!(i.get_real(1_000_000).unwrap_err().0.contains("no Real variable with value reference 1000000"));
    assert!(i.enter_initialization_mode().is_err(), "initialization happens once");
}

/// The fluid coupling's `when w_t > w_i` (the impeller turns with the motor, `drive.motor.w_m`) (models/fluid_coupling.model) fires when its function goes
/// from below zero to zero or above between two events, once: the model's discrete flag
/// `drive.fc.slip_below_zero` becomes 1, and a second event with nothing crossed changes nothing.
#[test]
fn an_event_fires_when_its_function_crosses_zero_upwards() {
    let mut i = initialized();
    let flag = vr(&i, "drive.fc.slip_below_zero");
    assert_eq!(i.get_real(flag).unwrap(), 0.0);
    let (w_i, w_t) = (vr(&i, "drive.motor.w_m"), vr(&i, "drive.fc.w_t"));
    let (Role::State(k_i), Role::State(k_t)) =
        (i.variables().list[w_i].role.clone(), i.variables().list[w_t].role.clone())
    else {
        panic!("w_i and w_t are states")
    };
    let n = i.n_states();
    let mut x = vec![0.0; n];
    i.continuous_states(&mut x).unwrap();
    // The turbine below the impeller: the event function w_t - w_i is negative.
    x[k_i] = 10.0;
    x[k_t] = 5.0;
    i.set_continuous_states(&x).unwrap();
    i.new_discrete_states().unwrap();
    assert_eq!(i.get_real(flag).unwrap(), 0.0, "nothing crossed yet");
    i.enter_continuous_time_mode().unwrap();
    x[k_t] = 12.0;
    i.set_continuous_states(&x).unwrap();
    let mut g = vec![0.0; i.n_events()];
    i.event_indicators(&mut g).unwrap();
    assert!(g.iter().any(|&v| v > 0.0));
    i.enter_event_mode().unwrap();
    i.new_discrete_states().unwrap();
    assert_eq!(i.get_real(flag).unwrap(), 1.0, "the crossing fired the event");
    let log = i.take_log();
    assert_eq!(log.len(), 1, "{log:?}");
    assert!(log[0].contains("w_t > w_i"), "{log:?}");
    i.new_discrete_states().unwrap();
    assert!(i.take_log().is_empty(), "no second firing without a new crossing");
}
