//! The afc model compiler.
//!
//! This crate turns checked model files (from `model-dsl`) into equations and code: the hash-consed
//! symbolic expression DAG with value-preserving simplification and differentiation ([`expr`],
//! [`simplify`], [`diff`]), monotone tables ([`table`]), the flattening of composed systems and
//! Lagrange's equations ([`flatten`], [`lagrange`]), the Jacobian's sparsity ([`sparsity`]), the
//! run-time evaluator that also serves as the test oracle ([`interp`]), the Cranelift JIT of models
//! loaded at run time (`jit`, with the `jit` feature), and Rust emission with
//! proc-macro2 and quote ([`mod@emit`]).
//!
//! Discrete logic (`discrete` variables, `when` events, `held` timers) is flattened into
//! [`ir::FlatModel::discretes`] and [`ir::FlatModel::events`] beside the equations, and the
//! interpreter and the emitted code both offer `event_values` and `apply_event` over them.
//!
//! Invariant: nothing here knows about conveyors, drives or scenarios; a model is just states,
//! inputs, parameters, discrete variables, events and equations. The crate never reads model text itself: `model-dsl` does.

pub mod diff;
pub mod display;
pub mod emit;
pub mod expr;
pub mod flatten;
pub mod fusion;
pub mod interp;
pub mod ir;
#[cfg(feature = "jit")]
pub mod jit;
pub mod lagrange;
pub mod show;
pub mod simplify;
pub mod sparsity;
pub mod table;
pub mod tape;

use std::path::Path;

use model_dsl::diagnostic::render_all;
use model_dsl::source::{Program, SearchPath};

/// A compiled model: the flat equations and the Jacobian's structure.
pub struct Compiled {
    pub model: ir::FlatModel,
    pub structure: sparsity::Structure,
}

/// Checks and flattens a loaded program; on failure, the rendered diagnostics.
pub fn compile_program(program: &Program) -> Result<Compiled, String> {
    let checked = model_dsl::sema::check(program).map_err(|d| render_all(&d, &program.sources))?;
    let mut model = flatten::flatten(&checked).map_err(|d| render_all(&d, &program.sources))?;
    let structure =
        sparsity::analyse(&mut model).map_err(|e| format!("error: {e}\n --> {}\n", model.origin))?;
    Ok(Compiled { model, structure })
}

/// Loads, checks and flattens the model file at `path` and the component files it names.
pub fn compile_file(path: &Path) -> Result<Compiled, String> {
    let program = model_dsl::source::try_load(path).map_err(|f| f.render())?;
    compile_program(&program)
}

/// Like [`compile_file`], with components that are not beside the file naming them looked up in the
/// folders of `search`.
pub fn compile_file_in(path: &Path, search: &SearchPath) -> Result<Compiled, String> {
    let program = model_dsl::source::try_load_in(path, search).map_err(|f| f.render())?;
    compile_program(&program)
}

/// Like [`compile_file`] for model text that is not on disk, shown as `path`; components are looked
/// up in `dir`.
pub fn compile_str(path: &str, text: &str, dir: &Path) -> Result<Compiled, String> {
    let program = model_dsl::source::try_load_str(path, text, dir).map_err(|f| f.render())?;
    compile_program(&program)
}

/// The generated Rust module of a compiled model, formatted.
pub fn emit(compiled: &Compiled) -> Result<String, String> {
    emit::emit_module(&compiled.model, &compiled.structure)
}

/// Like [`emit()`], with the choices of [`emit::Options`].
pub fn emit_with(compiled: &Compiled, options: emit::Options) -> Result<String, String> {
    emit::emit_module_with(&compiled.model, &compiled.structure, options)
}
