//! The afc simulator.
//!
//! This crate owns everything a user runs: the command line, the integrators, the scenarios, the
//! result folders and the plots. It reaches models in two ways only: the modules that `generated`
//! compiled in at build time, and the run-time evaluator of `codegen` for model files that were not
//! compiled in; [`system`] puts both behind one trait.
//!
//! Invariant: the simulator never parses model text itself; loading a model file goes through
//! `model-dsl` and `codegen`.

pub mod identify;
pub mod integrate;
pub mod model_cmd;
pub mod modes;
pub mod motor_curve;
pub mod plot;
pub mod psd;
pub mod results;
pub mod run;
pub mod scenario;
pub mod schedule;
pub mod sparse;
pub mod stiff;
pub mod sweep;
pub mod system;
