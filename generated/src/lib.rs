//! Models compiled from `models/` at build time, in one registry.
//!
//! Each `models/NAME.model` is compiled by a crate of its own, `generated/models/NAME/`
//! (`model-NAME`), whose build script runs the compiler (`codegen`) over that file alone, so that
//! editing one model file recompiles only the models made from it. This crate re-exports their
//! modules (`generated::gearbox`) and lists them ([`NAMES`], [`by_name`]). Each module has a
//! `Params` struct with the model file's defaults, the state layout, `rhs`, `jacobian` with
//! `jacobian_pattern`, `outputs` and `initial_state`, and for discrete logic `DISCRETES`, `EVENTS`,
//! `event_values`, `apply_event`, `reset_discretes` and `init_events`.
//!
//! Every module implements [`Model`] and describes itself with the [`meta`] types, both from the
//! run-time crate `afc_runtime` (re-exported here), which is all the emitted code links at run
//! time; the compiler is only a build dependency.
//!
//! Invariant: nothing in this crate is written by hand; the equations come only from model files.

pub use afc_runtime::{meta, Model};

include!(concat!(env!("OUT_DIR"), "/registry.rs"));

/// The compiler's test models from `codegen/tests/fixtures/` (models with discrete logic and sums
/// that are not part of the product), compiled like `models/` when the `fixtures` feature is on.
#[cfg(feature = "fixtures")]
pub use generated_fixtures as fixtures;
