//! The exported C functions, called as an importer calls them: `export_fmi2!` expanded here over the
//! compiled `fc_bench`, and an explicit Euler integration through `fmi2GetDerivatives` against the
//! same integration on the model's own `rhs` (the same numbers, bit for bit).

use std::ffi::{c_char, CStr};

use afc_fmi::ffi::{CallbackFunctions, EventInfo, ERROR, FALSE, MODEL_EXCHANGE, OK, TRUE};
use afc_runtime::Model;

fn make() -> Box<dyn Model> {
    Box::new(generated::fc_bench::Model::default())
}

const GUID: &str = "{11111111-2222-3333-4444-555555555555}";

afc_fmi::export_fmi2!(make, GUID);

use fmi2_exports::*;

fn callbacks() -> CallbackFunctions {
    CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    }
}

fn c(s: &CStr) -> *const c_char {
    s.as_ptr()
}

#[test]
fn version_and_platform() {
    unsafe {
        assert_eq!(CStr::from_ptr(fmi2GetVersion()).to_str().unwrap(), "2.0");
        assert_eq!(CStr::from_ptr(fmi2GetTypesPlatform()).to_str().unwrap(), "default");
    }
}

/// Another FMU's GUID and a Co-Simulation request get no instance.
#[test]
fn a_foreign_guid_or_co_simulation_is_refused() {
    let cb = callbacks();
    unsafe {
        let other = fmi2Instantiate(
            c(c"a"),
            MODEL_EXCHANGE,
            c(c"{not-this-one}"),
            std::ptr::null(),
            &cb,
            FALSE,
            FALSE,
        );
        assert!(other.is_null());
        let guid = std::ffi::CString::new(GUID).unwrap();
        let cs = fmi2Instantiate(c(c"a"), 1, guid.as_ptr(), std::ptr::null(), &cb, FALSE, FALSE);
        assert!(cs.is_null());
        assert_eq!(fmi2SetTime(std::ptr::null_mut(), 0.0), ERROR, "a null instance is an error, not a crash");
    }
}

#[test]
fn euler_through_the_c_interface_is_euler_on_the_model() {
    let cb = callbacks();
    let guid = std::ffi::CString::new(GUID).unwrap();
    let model = make();
    let n = model.n_states();
    let mut u: Vec<f64> = model.inputs().iter().map(|i| i.default).collect();
    u[2] = 0.5; // fill
    let mut x_ref = vec![0.0; n];
    model.initial_state(&mut x_ref);
    let h = 1e-5;
    unsafe {
        let comp =
            fmi2Instantiate(c(c"euler"), MODEL_EXCHANGE, guid.as_ptr(), std::ptr::null(), &cb, FALSE, FALSE);
        assert!(!comp.is_null());
        assert_eq!(fmi2SetupExperiment(comp, FALSE, 0.0, 0.0, FALSE, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(comp), OK);
        // The input `fill` by its value reference: after the states and their derivatives.
        let vr_fill = (2 * n + 2) as u32;
        assert_eq!(fmi2SetReal(comp, &vr_fill, 1, &0.5), OK);
        assert_eq!(fmi2ExitInitializationMode(comp), OK);
        let mut info = EventInfo::default();
        assert_eq!(fmi2NewDiscreteStates(comp, &mut info), OK);
        assert_eq!(info.new_discrete_states_needed, FALSE);
        assert_eq!(fmi2EnterContinuousTimeMode(comp), OK);
        let mut x = vec![0.0; n];
        assert_eq!(fmi2GetContinuousStates(comp, x.as_mut_ptr(), n), OK);
        assert_eq!(x, x_ref, "the initial state is the model's");
        let (mut dx, mut dx_ref) = (vec![0.0; n], vec![0.0; n]);
        let mut g = vec![0.0; 2];
        for step in 0..2000 {
            let t = step as f64 * h;
            assert_eq!(fmi2SetTime(comp, t), OK);
            assert_eq!(fmi2SetContinuousStates(comp, x.as_ptr(), n), OK);
            assert_eq!(fmi2GetDerivatives(comp, dx.as_mut_ptr(), n), OK);
            assert_eq!(fmi2GetEventIndicators(comp, g.as_mut_ptr(), 2), OK);
            let (mut enter, mut stop) = (TRUE, TRUE);
            assert_eq!(fmi2CompletedIntegratorStep(comp, TRUE, &mut enter, &mut stop), OK);
            assert_eq!((enter, stop), (FALSE, FALSE));
            model.rhs(t, &x_ref, &u, &mut dx_ref);
            assert_eq!(dx, dx_ref, "step {step}");
            for k in 0..n {
                x[k] += h * dx[k];
                x_ref[k] += h * dx_ref[k];
            }
        }
        // The motor torque, an output, by value reference against eval_outputs.
        let k_t_e = model.outputs().iter().position(|o| o.name == "T_e").unwrap();
        let vr_t_e = (2 * n + model.inputs().len() + k_t_e) as u32;
        let mut t_e = 0.0;
        assert_eq!(fmi2SetContinuousStates(comp, x.as_ptr(), n), OK);
        assert_eq!(fmi2GetReal(comp, &vr_t_e, 1, &mut t_e), OK);
        let mut y = vec![0.0; model.outputs().len()];
        model.eval_outputs(2000.0 * h - h, &x_ref, &u, &mut y);
        assert_eq!(t_e, y[k_t_e]);
        assert!(t_e.abs() > 1.0, "the motor has started: T_e = {t_e}");
        // Integer, Boolean and String variables do not exist; FMU states are not provided.
        let mut i = 0;
        assert_eq!(fmi2GetInteger(comp, &0, 1, &mut i), ERROR);
        assert_eq!(fmi2GetInteger(comp, std::ptr::null(), 0, std::ptr::null_mut()), OK);
        assert_eq!(fmi2GetFMUstate(comp, &mut std::ptr::null_mut()), ERROR);
        assert_eq!(fmi2Terminate(comp), OK);
        fmi2FreeInstance(comp);
    }
}
