//! Scenario files: what to simulate, with which parameters, inputs, integrator and outputs.
//!
//! A scenario is a TOML file (format in `docs/scenarios.md`). Loading happens in two stages:
//! [`parse`] reads the text into a [`ScenarioFile`] and rejects unknown keys and values of the wrong
//! type; [`prepare()`] opens the system and checks every name and number against it, so that a run
//! never starts with a mistake in its scenario. Every error names the file, the key and the value,
//! and says why it is wrong.
//!
//! Layout: [`mod@file`] is the file as written, [`inputs`] turns `[inputs]` values into schedules,
//! [`mod@prepare`] the checked scenario with its system (the `[[psd]]`, `[[profile]]` and `[[metric]]` checks in
//! `checks`, the `[[array]]` and `[[group]]` ones in `arrays`), and [`mod@builtin`] the built-in scenarios of `afc run`. This folder may depend on
//! [`crate::analysis`], [`crate::output`], [`crate::solve`] and [`crate::system`].

mod arrays;
pub mod builtin;
mod checks;
mod error;
pub mod file;
pub mod inputs;
pub mod prepare;

pub use builtin::{builtin, builtin_dir, find, Builtin};
pub use checks::{PsdSpec, MAX_BINS};
pub use error::ScenarioError;
pub use file::{
    load, parse, ArrayFile, GroupFile, IntegratorFile, MethodName, MetricFile, Overrides, PlotFile,
    ProfileFile, PsdFile, RecordFile, ScenarioFile, Source,
};
pub use inputs::{schedule_of, schedule_value};
pub use prepare::{prepare, PlotSpec, Prepared, MAX_SAMPLES};
