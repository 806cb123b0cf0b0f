//! The afc simulator.
//!
//! This crate owns everything a user runs: the command line, the integrators, the scenarios, the
//! result folders and the plots. It reaches models in two ways only: the modules that `generated`
//! compiled in at build time, and the run-time evaluator of `codegen` for model files that were not
//! compiled in; [`system`] puts both behind one trait.
//!
//! The modules form layers, each using only those below it:
//!
//! - [`cli`]: the command line, parsing arguments and printing;
//! - [`scenario`], [`run`], [`sweep`], [`validate`], [`export`]: scenario files, running them,
//!   sensitivity sweeps, the validation table, models as FMUs for other tools;
//! - [`analysis`]: modes, spectra, identification, motor curves;
//! - [`output`]: recording, CSV, result folders, plots;
//! - [`solve`]: the integrators, the sparse LU and the input schedules;
//! - [`system`]: compiled and loaded models behind one trait, and the `NAME=VALUE` parser.
//!
//! Invariant: the simulator never parses model text itself; loading a model file goes through
//! `model-dsl` and `codegen`.

pub mod analysis;
pub mod cli;
pub mod export;
pub mod output;
pub mod run;
pub mod scenario;
pub mod solve;
pub mod sweep;
pub mod system;
pub mod validate;
