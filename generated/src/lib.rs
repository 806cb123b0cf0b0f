//! Models compiled from `models/` at build time.
//!
//! `build.rs` runs the compiler (`codegen`) over every `models/*.model` file and writes one module
//! per model into `OUT_DIR`; this file includes them. Each module has a `Params` struct with the
//! model file's defaults, the state layout, `rhs`, `jacobian` with `jacobian_pattern`, `outputs` and
//! `initial_state`, and for discrete logic `DISCRETES`, `EVENTS`, `event_values`, `apply_event`,
//! `reset_discretes` and `init_events`. Editing a model file and running `cargo build` is all it
//! takes to change them.
//!
//! Every module implements [`Model`] and describes itself with the [`meta`] types, both from the
//! run-time crate `afc_runtime` (re-exported here), which is all the emitted code links at run
//! time; the compiler is only a build dependency.
//!
//! Invariant: nothing in this crate is written by hand; the equations come only from model files.

// What the generated code needs, in one place: its doc comments give each item's unit in brackets
// (`[N*m]`, `[1]`), which rustdoc would read as intra-doc links. They are units, shown as written.
#![allow(rustdoc::broken_intra_doc_links)]

pub use afc_runtime::{meta, Model};

include!(concat!(env!("OUT_DIR"), "/models.rs"));

/// The compiler's test models from `codegen/tests/fixtures/` (models with discrete logic and sums
/// that are not part of the product), compiled like `models/` when the `fixtures` feature is on.
#[cfg(feature = "fixtures")]
pub mod fixtures {
    use crate::Model;

    include!(concat!(env!("OUT_DIR"), "/fixtures.rs"));
}
