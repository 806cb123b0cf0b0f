//! Which evaluator runs a model file loaded at run time: the Cranelift JIT (`codegen::jit`, the
//! default) or the interpreter (`codegen::interp`, the reference). The command line chooses once,
//! at its start, with `--engine` ([`set_engine`]); like the model search path, it is process-wide
//! state, so that every way of loading a model file (`afc simulate`, `afc run` and `afc sweep`
//! with a model path, `afc model eval`) follows the same choice.

use std::path::Path;
use std::sync::OnceLock;

use codegen::interp::Interpreted;
use codegen::jit::{JitError, Jitted};

/// An evaluator of model files loaded at run time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Engine {
    /// The tape interpreter: no compile time, several times slower per evaluation.
    Interp,
    /// Machine code compiled with Cranelift when the model is loaded.
    #[default]
    Jit,
}

impl Engine {
    /// The engine of a command-line name (`interp`, `jit`).
    pub fn from_name(name: &str) -> Option<Engine> {
        match name {
            "interp" => Some(Engine::Interp),
            "jit" => Some(Engine::Jit),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Engine::Interp => "interp",
            Engine::Jit => "jit",
        }
    }
}

static ENGINE: OnceLock<Engine> = OnceLock::new();

/// Records the engine of this process; only the first call counts.
pub fn set_engine(engine: Engine) {
    let _ = ENGINE.set(engine);
}

/// The engine of this process: the one set with [`set_engine`], else the JIT.
pub fn engine() -> Engine {
    ENGINE.get().copied().unwrap_or_default()
}

/// The JIT's compilation of `model` (loaded from `path`) when `engine` is the JIT. `None` for the
/// interpreter, and also, with a one-line note on stderr saying why, when the JIT cannot compile
/// the model: the interpreter evaluates it then.
pub fn compile(model: &Interpreted, engine: Engine, path: &Path) -> Option<Jitted> {
    let (jit, note) = compile_with(model, engine, path, Jitted::new);
    if let Some(note) = note {
        eprintln!("{note}");
    }
    jit
}

/// [`compile`] with the JIT's compile step `jit` (normally [`Jitted::new`]; a caller may pass
/// Cranelift settings through [`Jitted::with_settings`]), returning the note instead of printing
/// it: the JIT's machine code, or `None` and, when the JIT was asked for, the one line saying
/// why the interpreter evaluates the model.
pub fn compile_with(
    model: &Interpreted,
    engine: Engine,
    path: &Path,
    jit: impl FnOnce(&Interpreted) -> Result<Jitted, JitError>,
) -> (Option<Jitted>, Option<String>) {
    match engine {
        Engine::Interp => (None, None),
        Engine::Jit => match jit(model) {
            Ok(j) => (Some(j), None),
            Err(why) => (None, Some(fallback_note(path, &why))),
        },
    }
}

/// The note for a model file the JIT cannot compile.
fn fallback_note(path: &Path, why: &JitError) -> String {
    format!("note: {}: evaluated by the interpreter, since the JIT cannot compile it: {why}", path.display())
}
