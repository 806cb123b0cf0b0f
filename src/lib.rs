//! The afc simulator.
//!
//! This crate owns everything a user runs: the command line, and (as the drive and conveyor work
//! lands) integrators, scenarios, results and plots. It reaches models in two ways only: the modules
//! that `generated` compiled in at build time, and the run-time evaluator of `codegen` for model files
//! that were not compiled in.
//!
//! Invariant: the simulator never parses model text itself; loading a model file goes through
//! `model-dsl` and `codegen`.

pub mod model_cmd;
