//! One model compiled from `models/` at build time: the library of every one-model crate in
//! `generated/models/NAME/`, with the module that `generated/per-model/build.rs` emitted from
//! `models/NAME.model`. The `generated` crate joins them into one registry.
//!
//! Invariant: nothing in this crate is written by hand; the equations come only from the model file.

// What the generated code needs, in one place: its doc comments give each item's unit in brackets
// (`[N*m]`, `[1]`), which rustdoc would read as intra-doc links. They are units, shown as written.
#![allow(rustdoc::broken_intra_doc_links)]

pub use afc_runtime::{meta, Model};

include!(concat!(env!("OUT_DIR"), "/model.rs"));
