//! An afc model as an FMI 2.0 Model Exchange FMU.
//!
//! `afc export fmu` (src/export/) copies this crate's sources beside the Rust that codegen emits for
//! a model, adds a crate whose library is the FMU's shared library and runs cargo on it offline.
//! That crate holds one line, `afc_fmi::export_fmi2!(make, GUID)`, which defines every C function
//! of FMI 2.0's common and Model Exchange interfaces over the model `make` builds; its `describe`
//! program prints [`model_description`] for the same model, so the numbering of the variables in
//! `modelDescription.xml` and in the library comes from one place ([`Variables`]).
//!
//! The layers: [`variables`] (what the FMU exposes, by value reference), [`description`] (the XML),
//! [`instance`] (FMI's modes and events in safe Rust over `afc_runtime::Model`) and [`ffi`] (the C
//! types and the bodies of the exported functions).

pub mod description;
pub mod ffi;
pub mod instance;
pub mod variables;

pub use description::{model_description, Info};
pub use instance::{Instance, Mode};
pub use variables::{Variable, Variables};

/// A deterministic GUID for `text` (the emitted code and the export's parameters): two 64-bit
/// FNV-1a hashes with different offsets, written as a UUID. The same export gives the same GUID.
pub fn guid_of(text: &str) -> String {
    let hash = |offset: u64| {
        text.bytes().fold(offset, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
    };
    let (a, b) = (hash(0xcbf2_9ce4_8422_2325), hash(0x6c62_272e_07bb_0142));
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

/// Defines the exported C functions of an FMI 2.0 Model Exchange FMU for the model that `$make`
/// builds (a `fn() -> Box<dyn afc_runtime::Model>` of the calling module), with the GUID `$guid`
/// of its modelDescription.xml (a constant of the calling module). Use it once, in the crate that becomes the FMU's shared library.
#[macro_export]
macro_rules! export_fmi2 {
    ($make:ident, $guid:ident) => {
        mod fmi2_exports {
            #![allow(non_snake_case, clippy::missing_safety_doc)]
            use $crate::ffi::{
                self, Boolean, Byte, CallbackFunctions, Component, EventInfo, FmuState, Integer, Real,
                Status, Str, Type, ValueReference,
            };

            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> Str {
                ffi::TYPES_PLATFORM.as_ptr()
            }
            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> Str {
                ffi::VERSION.as_ptr()
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: Component,
                on: Boolean,
                _n: usize,
                _categories: *const Str,
            ) -> Status {
                ffi::set_debug_logging(c, on)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: Str,
                fmu_type: Type,
                guid: Str,
                _resources: Str,
                functions: *const CallbackFunctions,
                _visible: Boolean,
                logging_on: Boolean,
            ) -> Component {
                ffi::instantiate(super::$make, super::$guid, name, fmu_type, guid, functions, logging_on)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: Component) {
                ffi::free_instance(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: Component,
                _tol_defined: Boolean,
                _tol: Real,
                start: Real,
                _stop_defined: Boolean,
                _stop: Real,
            ) -> Status {
                ffi::with(c, |i| i.setup_experiment(start))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Component) -> Status {
                ffi::with(c, |i| i.enter_initialization_mode())
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Component) -> Status {
                ffi::with(c, |i| i.exit_initialization_mode())
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: Component) -> Status {
                ffi::with(c, |i| i.terminate())
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: Component) -> Status {
                ffi::with(c, |i| {
                    i.reset();
                    Ok(())
                })
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(
                c: Component,
                vr: *const ValueReference,
                nvr: usize,
                value: *mut Real,
            ) -> Status {
                ffi::get_real(c, vr, nvr, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(
                c: Component,
                vr: *const ValueReference,
                nvr: usize,
                value: *const Real,
            ) -> Status {
                ffi::set_real(c, vr, nvr, value)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: Component,
                _vr: *const ValueReference,
                nvr: usize,
                _v: *mut Integer,
            ) -> Status {
                ffi::no_variables(c, nvr, "Integer")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: Component,
                _vr: *const ValueReference,
                nvr: usize,
                _v: *const Integer,
            ) -> Status {
                ffi::no_variables(c, nvr, "Integer")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: Component,
                _vr: *const ValueReference,
                nvr: usize,
                _v: *mut Boolean,
            ) -> Status {
                ffi::no_variables(c, nvr, "Boolean")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: Component,
                _vr: *const ValueReference,
                nvr: usize,
                _v: *const Boolean,
            ) -> Status {
                ffi::no_variables(c, nvr, "Boolean")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(
                c: Component,
                _vr: *const ValueReference,
                nvr: usize,
                _v: *mut Str,
            ) -> Status {
                ffi::no_variables(c, nvr, "String")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(
                c: Component,
                _vr: *const ValueReference,
                nvr: usize,
                _v: *const Str,
            ) -> Status {
                ffi::no_variables(c, nvr, "String")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(c: Component, _s: *mut FmuState) -> Status {
                ffi::not_provided(c, "fmi2GetFMUstate")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(c: Component, _s: FmuState) -> Status {
                ffi::not_provided(c, "fmi2SetFMUstate")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(c: Component, _s: *mut FmuState) -> Status {
                ffi::not_provided(c, "fmi2FreeFMUstate")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: Component,
                _s: FmuState,
                _size: *mut usize,
            ) -> Status {
                ffi::not_provided(c, "fmi2SerializedFMUstateSize")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: Component,
                _s: FmuState,
                _b: *mut Byte,
                _size: usize,
            ) -> Status {
                ffi::not_provided(c, "fmi2SerializeFMUstate")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: Component,
                _b: *const Byte,
                _size: usize,
                _s: *mut FmuState,
            ) -> Status {
                ffi::not_provided(c, "fmi2DeSerializeFMUstate")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: Component,
                _unknown: *const ValueReference,
                _n_unknown: usize,
                _known: *const ValueReference,
                _n_known: usize,
                _dv_known: *const Real,
                _dv_unknown: *mut Real,
            ) -> Status {
                ffi::not_provided(c, "fmi2GetDirectionalDerivative")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterEventMode(c: Component) -> Status {
                ffi::with(c, |i| i.enter_event_mode())
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2NewDiscreteStates(c: Component, info: *mut EventInfo) -> Status {
                ffi::new_discrete_states(c, info)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: Component) -> Status {
                ffi::with(c, |i| i.enter_continuous_time_mode())
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
                c: Component,
                _no_set_prior: Boolean,
                enter_event_mode: *mut Boolean,
                terminate: *mut Boolean,
            ) -> Status {
                ffi::completed_integrator_step(c, enter_event_mode, terminate)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetTime(c: Component, t: Real) -> Status {
                ffi::with(c, |i| i.set_time(t))
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetContinuousStates(
                c: Component,
                x: *const Real,
                nx: usize,
            ) -> Status {
                ffi::set_continuous_states(c, x, nx)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDerivatives(c: Component, dx: *mut Real, nx: usize) -> Status {
                ffi::get_derivatives(c, dx, nx)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetEventIndicators(c: Component, g: *mut Real, ni: usize) -> Status {
                ffi::get_event_indicators(c, g, ni)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetContinuousStates(
                c: Component,
                x: *mut Real,
                nx: usize,
            ) -> Status {
                ffi::get_continuous_states(c, x, nx)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
                c: Component,
                x: *mut Real,
                nx: usize,
            ) -> Status {
                ffi::get_nominals(c, x, nx)
            }
        }
    };
}
