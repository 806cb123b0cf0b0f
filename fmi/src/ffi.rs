//! The C side of FMI 2.0 (the types of `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h`) and the
//! bodies of the exported functions. Each body checks its pointers, calls [`Instance`] inside
//! `catch_unwind` (a panic must not cross into the importer) and logs an error through the
//! importer's logger. The `#[no_mangle]` symbols themselves are made by [`crate::export_fmi2`] in
//! the FMU's own crate, which names the model.

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use afc_runtime::Model;

use crate::instance::{FmiError, Instance};

pub type Component = *mut c_void;
pub type ComponentEnvironment = *mut c_void;
pub type FmuState = *mut c_void;
pub type ValueReference = c_uint;
pub type Real = f64;
pub type Integer = c_int;
pub type Boolean = c_int;
pub type Str = *const c_char;
pub type Byte = c_char;
/// `fmi2Status`, a C enum.
pub type Status = c_int;
/// `fmi2Type`, a C enum.
pub type Type = c_int;
/// `fmi2StatusKind`, a C enum.
pub type StatusKind = c_int;

pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;

pub const MODEL_EXCHANGE: Type = 0;
pub const TRUE: Boolean = 1;
pub const FALSE: Boolean = 0;

pub const TYPES_PLATFORM: &CStr = c"default";
pub const VERSION: &CStr = c"2.0";

pub type CallbackLogger = Option<unsafe extern "C" fn(ComponentEnvironment, Str, Status, Str, Str, ...)>;
pub type CallbackAllocateMemory = Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>;
pub type CallbackFreeMemory = Option<unsafe extern "C" fn(*mut c_void)>;
pub type StepFinished = Option<unsafe extern "C" fn(ComponentEnvironment, Status)>;

/// `fmi2CallbackFunctions`: copied at instantiation.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct CallbackFunctions {
    pub logger: CallbackLogger,
    pub allocate_memory: CallbackAllocateMemory,
    pub free_memory: CallbackFreeMemory,
    pub step_finished: StepFinished,
    pub component_environment: ComponentEnvironment,
}

/// `fmi2EventInfo`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct EventInfo {
    pub new_discrete_states_needed: Boolean,
    pub terminate_simulation: Boolean,
    pub nominals_of_continuous_states_changed: Boolean,
    pub values_of_continuous_states_changed: Boolean,
    pub next_event_time_defined: Boolean,
    pub next_event_time: Real,
}

/// What a `Component` pointer points to.
struct Wrapper {
    instance: Instance,
    name: CString,
    callbacks: CallbackFunctions,
    logging: bool,
}

impl Wrapper {
    fn log(&self, status: Status, category: &CStr, message: &str) {
        // Errors are always reported; the rest only with logging on (fmi2SetDebugLogging).
        if status < ERROR && !self.logging {
            return;
        }
        log(&self.callbacks, &self.name, status, category, message);
    }
}

fn log(callbacks: &CallbackFunctions, name: &CStr, status: Status, category: &CStr, message: &str) {
    let Some(logger) = callbacks.logger else { return };
    let text = CString::new(message.replace('\0', " ")).unwrap_or_default();
    // The message goes through "%s": the importer's logger formats like printf, and a model's
    // text must not be read as a format.
    unsafe {
        logger(
            callbacks.component_environment,
            name.as_ptr(),
            status,
            category.as_ptr(),
            c"%s".as_ptr(),
            text.as_ptr(),
        );
    }
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".to_string())
}

/// Runs `f` on the instance behind `c`: `fmi2OK`, or `fmi2Error` with the error logged, or
/// `fmi2Fatal` after a panic (the instance may then be inconsistent).
///
/// # Safety
/// `c` is null or a pointer returned by [`instantiate`] and not yet freed.
pub unsafe fn with(c: Component, f: impl FnOnce(&mut Instance) -> Result<(), FmiError>) -> Status {
    if c.is_null() {
        return ERROR;
    }
    let w = &mut *(c as *mut Wrapper);
    let result = catch_unwind(AssertUnwindSafe(|| f(&mut w.instance)));
    for line in w.instance.take_log() {
        w.log(OK, c"logEvents", &line);
    }
    match result {
        Ok(Ok(())) => OK,
        Ok(Err(e)) => {
            w.log(ERROR, c"logStatusError", &e.0);
            ERROR
        }
        Err(payload) => {
            w.log(FATAL, c"logStatusFatal", &format!("the model panicked: {}", panic_text(&*payload)));
            FATAL
        }
    }
}

/// A slice from a C array; empty when `n` is 0 (the pointer may then be null).
///
/// # Safety
/// `p` points to `n` valid values when `n > 0`.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Result<&'a [T], FmiError> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        Err(FmiError("a null array".to_string()))
    } else {
        Ok(std::slice::from_raw_parts(p, n))
    }
}

/// # Safety
/// As [`slice`], for writing.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Result<&'a mut [T], FmiError> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        Err(FmiError("a null array".to_string()))
    } else {
        Ok(std::slice::from_raw_parts_mut(p, n))
    }
}

unsafe fn text(s: Str) -> String {
    if s.is_null() {
        String::new()
    } else {
        CStr::from_ptr(s).to_string_lossy().into_owned()
    }
}

/// `fmi2Instantiate`: a new instance of the model `make` builds, or null (with the reason logged)
/// for a Co-Simulation request or another FMU's GUID.
///
/// # Safety
/// The pointers are null or valid C strings and a valid `fmi2CallbackFunctions`.
pub unsafe fn instantiate(
    make: fn() -> Box<dyn Model>,
    guid: &str,
    instance_name: Str,
    fmu_type: Type,
    fmu_guid: Str,
    functions: *const CallbackFunctions,
    logging_on: Boolean,
) -> Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    let callbacks = *functions;
    let name = CString::new(text(instance_name)).unwrap_or_default();
    let refuse = |message: String| {
        log(&callbacks, &name, ERROR, c"logStatusError", &message);
        std::ptr::null_mut()
    };
    if fmu_type != MODEL_EXCHANGE {
        return refuse("this FMU implements FMI 2.0 Model Exchange only, not Co-Simulation".to_string());
    }
    let given = text(fmu_guid);
    if !fmu_guid.is_null() && given != guid {
        return refuse(format!(
            "the GUID {given} is not this FMU's ({guid}): modelDescription.xml belongs to another export"
        ));
    }
    match catch_unwind(|| Instance::new(make)) {
        Ok(instance) => {
            let w = Box::new(Wrapper { instance, name, callbacks, logging: logging_on != FALSE });
            Box::into_raw(w) as Component
        }
        Err(payload) => refuse(format!("the model could not be made: {}", panic_text(&*payload))),
    }
}

/// `fmi2FreeInstance`.
///
/// # Safety
/// `c` is null or a pointer returned by [`instantiate`], freed once.
pub unsafe fn free_instance(c: Component) {
    if !c.is_null() {
        drop(Box::from_raw(c as *mut Wrapper));
    }
}

/// `fmi2SetDebugLogging`.
///
/// # Safety
/// As [`with`].
pub unsafe fn set_debug_logging(c: Component, logging_on: Boolean) -> Status {
    if c.is_null() {
        return ERROR;
    }
    (*(c as *mut Wrapper)).logging = logging_on != FALSE;
    OK
}

/// `fmi2GetReal`.
///
/// # Safety
/// As [`with`]; `vr` and `value` hold `nvr` values.
pub unsafe fn get_real(c: Component, vr: *const ValueReference, nvr: usize, value: *mut Real) -> Status {
    with(c, |i| {
        let (vr, value) = (slice(vr, nvr)?, slice_mut(value, nvr)?);
        for (r, v) in vr.iter().zip(value.iter_mut()) {
            *v = i.get_real(*r as usize)?;
        }
        Ok(())
    })
}

/// `fmi2SetReal`.
///
/// # Safety
/// As [`get_real`].
pub unsafe fn set_real(c: Component, vr: *const ValueReference, nvr: usize, value: *const Real) -> Status {
    with(c, |i| {
        let (vr, value) = (slice(vr, nvr)?, slice(value, nvr)?);
        for (r, v) in vr.iter().zip(value) {
            i.set_real(*r as usize, *v)?;
        }
        Ok(())
    })
}

/// `fmi2Get/SetInteger`, `Boolean` and `String`: the FMU has only Real variables, so any value
/// reference is an error and an empty request succeeds.
///
/// # Safety
/// As [`with`].
pub unsafe fn no_variables(c: Component, nvr: usize, kind: &str) -> Status {
    with(c, |_| {
        if nvr == 0 {
            Ok(())
        } else {
            Err(FmiError(format!("the FMU has no {kind} variables (every variable is a Real)")))
        }
    })
}

/// The functions this FMU does not provide (FMU state, directional derivatives, Co-Simulation's
/// status queries), as its modelDescription.xml says.
///
/// # Safety
/// As [`with`].
pub unsafe fn not_provided(c: Component, what: &str) -> Status {
    with(c, |_| Err(FmiError(format!("{what} is not provided by this FMU (see its modelDescription.xml)"))))
}

/// `fmi2NewDiscreteStates`.
///
/// # Safety
/// As [`with`]; `info` is a valid `fmi2EventInfo`.
pub unsafe fn new_discrete_states(c: Component, info: *mut EventInfo) -> Status {
    with(c, |i| {
        if info.is_null() {
            return Err(FmiError("fmi2NewDiscreteStates: a null fmi2EventInfo".to_string()));
        }
        let update = i.new_discrete_states()?;
        let flag = |b: bool| if b { TRUE } else { FALSE };
        *info = EventInfo {
            new_discrete_states_needed: flag(update.new_discrete_states_needed),
            terminate_simulation: flag(update.terminate_simulation),
            nominals_of_continuous_states_changed: FALSE,
            values_of_continuous_states_changed: flag(update.values_of_continuous_states_changed),
            next_event_time_defined: FALSE,
            next_event_time: 0.0,
        };
        Ok(())
    })
}

/// `fmi2CompletedIntegratorStep`: no step of the model needs an event or a stop.
///
/// # Safety
/// As [`with`]; the flags are null or valid.
pub unsafe fn completed_integrator_step(
    c: Component,
    enter_event_mode: *mut Boolean,
    terminate: *mut Boolean,
) -> Status {
    with(c, |i| {
        i.completed_integrator_step()?;
        if !enter_event_mode.is_null() {
            *enter_event_mode = FALSE;
        }
        if !terminate.is_null() {
            *terminate = FALSE;
        }
        Ok(())
    })
}

/// `fmi2SetContinuousStates`.
///
/// # Safety
/// As [`with`]; `x` holds `nx` values.
pub unsafe fn set_continuous_states(c: Component, x: *const Real, nx: usize) -> Status {
    with(c, |i| i.set_continuous_states(slice(x, nx)?))
}

/// `fmi2GetContinuousStates`.
///
/// # Safety
/// As [`set_continuous_states`], for writing.
pub unsafe fn get_continuous_states(c: Component, x: *mut Real, nx: usize) -> Status {
    with(c, |i| i.continuous_states(slice_mut(x, nx)?))
}

/// `fmi2GetDerivatives`.
///
/// # Safety
/// As [`get_continuous_states`].
pub unsafe fn get_derivatives(c: Component, dx: *mut Real, nx: usize) -> Status {
    with(c, |i| i.derivatives(slice_mut(dx, nx)?))
}

/// `fmi2GetEventIndicators`.
///
/// # Safety
/// As [`with`]; `g` holds `ni` values.
pub unsafe fn get_event_indicators(c: Component, g: *mut Real, ni: usize) -> Status {
    with(c, |i| i.event_indicators(slice_mut(g, ni)?))
}

/// `fmi2GetNominalsOfContinuousStates`: 1 for every state (the model declares no nominal values).
///
/// # Safety
/// As [`get_continuous_states`].
pub unsafe fn get_nominals(c: Component, x_nominal: *mut Real, nx: usize) -> Status {
    with(c, |i| {
        if nx != i.n_states() {
            return Err(FmiError(format!(
                "fmi2GetNominalsOfContinuousStates: the model has {} states, not {nx}",
                i.n_states()
            )));
        }
        slice_mut(x_nominal, nx)?.fill(1.0);
        Ok(())
    })
}
