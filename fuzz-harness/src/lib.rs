//! The fuzz targets of afc as plain functions on bytes.
//!
//! Each `pub fn` here takes an arbitrary input and runs it through the real code of one stage:
//! the cargo-fuzz targets in `fuzz/` (nightly) call them, and the stable test `tests/replay.rs`
//! replays the seed corpus and every stored crash input through them, so CI checks the regressions
//! without nightly. An `Err` with a message is the right answer to bad input; a panic, an abort, a
//! stack overflow, a hang or a huge allocation is a bug.
//!
//! Inputs that are not UTF-8 are skipped: every file afc reads is read as UTF-8 text and refused
//! before any of the code under test runs.
//!
//! Model inputs are one file, the root model, shown as `fuzz.model`; the component models it names
//! are looked up in the shipped `models/` folder (the only files on disk the targets read, besides
//! the scenarios a sweep names), so a fuzzed model can compose the shipped ones.

use std::path::{Path, PathBuf};

use codegen::interp::Interpreted;
use model_dsl::diagnostic::render_all;
use model_dsl::files::SourceMap;
use model_dsl::source::{self, Program, SearchPath};

/// The largest array size and the most states [`interpret`] evaluates. The project's own cap is
/// [`afc_runtime::MAX_ARRAY_SIZE`] (checked when a model is compiled); that is right for a run but
/// lets one input allocate hundreds of megabytes, which is not a bug, only slow for a fuzzer.
pub const INTERP_LIMIT: usize = 10_000;

/// The most runs of a sweep that [`sweep`] prepares; larger sweeps are parsed and counted only.
pub const SWEEP_CHECK_RUNS: usize = 32;

/// The repository root, where `models/` and `scenarios/` are.
pub fn repo_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the harness crate is in the repository")
        .to_path_buf()
}

/// The shipped models' folder, where fuzzed models find their components.
pub fn models_dir() -> PathBuf {
    repo_dir().join("models")
}

fn text(data: &[u8]) -> Option<&str> {
    std::str::from_utf8(data).ok()
}

/// Loads the input as a root model with its components from `models/`; a failure is rendered, as
/// the command line does, so that the rendering of spans is fuzzed too.
fn load(text: &str) -> Option<Program> {
    let dir = models_dir();
    match source::try_load_str_in("fuzz.model", text, &dir, &SearchPath::new([dir.clone()])) {
        Ok(program) => Some(program),
        Err(failure) => {
            std::hint::black_box(failure.render());
            None
        }
    }
}

/// Target `parse`: the grammar and the building of the syntax tree, then the rendering of the
/// diagnostic on failure.
pub fn parse(data: &[u8]) {
    let Some(text) = text(data) else { return };
    let mut sources = SourceMap::new();
    let file = sources.add("fuzz.model", text.to_string());
    if let Err(d) = model_dsl::parse::parse(file, sources.text(file)) {
        std::hint::black_box(d.render(&sources));
    }
}

/// Target `check`: loading (with components from `models/`) and the semantic checks of
/// `model_dsl::sema` (names, arity, indices, units), with the diagnostics rendered.
pub fn check(data: &[u8]) {
    let Some(program) = text(data).and_then(load) else { return };
    if let Err(d) = model_dsl::sema::check(&program) {
        std::hint::black_box(render_all(&d, &program.sources));
    }
}

/// Target `compile`: check, flatten, sparsity analysis and emission of the Rust module as text
/// (the build-time compiler of `generated/`).
pub fn compile(data: &[u8]) {
    let Some(program) = text(data).and_then(load) else { return };
    let Ok(compiled) = codegen::compile_program(&program) else { return };
    let _ = std::hint::black_box(codegen::emit(&compiled));
}

/// Target `interpret`: compile, build the run-time evaluator, take the default parameters,
/// validate them, and evaluate the initial state, the right-hand side (at two times), the outputs,
/// the Jacobian and the event functions, as `afc model eval` and a loaded system do. Models with an
/// array size or a state count above [`INTERP_LIMIT`] are compiled but not evaluated.
pub fn interpret(data: &[u8]) {
    let Some(program) = text(data).and_then(load) else { return };
    let Ok(compiled) = codegen::compile_program(&program) else { return };
    let big = |v: f64| v.is_nan() || v > INTERP_LIMIT as f64;
    if compiled.model.params.iter().any(|p| p.is_size && big(p.default)) {
        return;
    }
    let Ok(model) = Interpreted::new(compiled.model) else { return };
    let mut params = model.default_params();
    if model.validate(&params).is_err() {
        return;
    }
    let (_, n) = model.layout(&params);
    if n > INTERP_LIMIT {
        return;
    }
    let mut x = vec![0.0; n];
    model.initial_state(&params, &mut x);
    let u: Vec<f64> = model.model.inputs.iter().map(|i| i.default).collect();
    model.init_events(0.0, &x, &u, &mut params);
    let mut dx = vec![0.0; n];
    for t in [0.0, 1.0] {
        model.rhs(t, &x, &u, &params, &mut dx);
    }
    let (_, col_idx) = model.jacobian_pattern(&params);
    let mut jac = vec![0.0; col_idx.len()];
    model.jacobian(0.0, &x, &u, &params, &mut jac);
    let mut y = vec![0.0; model.model.outputs.len()];
    model.outputs(0.0, &x, &u, &params, &mut y);
    for k in 0..model.model.array_outputs.len() {
        let len = model.array_output_len(k, &params);
        if len <= INTERP_LIMIT {
            let mut ya = vec![0.0; len];
            model.array_output(k, 0.0, &x, &u, &params, &mut ya);
        }
    }
    let mut g = vec![0.0; model.n_events()];
    model.event_values(0.0, &x, &u, &params, &mut g);
    for k in 0..model.n_events() {
        model.apply_event(k, 0.0, &x, &u, &mut params);
    }
    std::hint::black_box((dx, jac, y, g));
}

/// Gives the library the compiled models, as the `afc` binary does at its start, so that scenarios
/// naming a shipped system open it; only the first call counts.
fn install_compiled() {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
}

/// Target `scenario`: a scenario file parsed and prepared (its system opened, every name and value
/// checked) as `afc run` does before running, from the `scenarios/` folder, so that relative model
/// paths resolve as for the shipped scenarios. Nothing is run or written.
pub fn scenario(data: &[u8]) {
    install_compiled();
    let Some(text) = text(data) else { return };
    let origin = "scenarios/fuzz.toml";
    let Ok(file) = afc::scenario::parse(text, origin) else { return };
    let source = afc::scenario::Source {
        origin: origin.to_string(),
        base_dir: repo_dir().join("scenarios"),
        stem: "fuzz".to_string(),
        text: text.to_string(),
    };
    let result = afc::scenario::prepare(file, source, afc::scenario::Overrides::default());
    if let Err(e) = result {
        std::hint::black_box(e.to_string());
    }
}

/// Target `sweep`: a sweep file parsed and checked as `afc sweep` does before any run starts: its
/// keys and values, its scenario (looked up from `sweeps/`), and, for sweeps of at most
/// [`SWEEP_CHECK_RUNS`] runs, every run prepared against the scenario's system. Nothing is run.
pub fn sweep(data: &[u8]) {
    install_compiled();
    let Some(text) = text(data) else { return };
    let origin = "sweeps/fuzz.toml";
    let file = match afc::sweep::parse(text, origin) {
        Ok(file) => file,
        Err(e) => {
            std::hint::black_box(e.to_string());
            return;
        }
    };
    if afc::sweep::run_count(&file) > SWEEP_CHECK_RUNS {
        return;
    }
    let specs = afc::sweep::runs_of(&file);
    let checked = afc::sweep::scenario_path(&file, origin, &repo_dir().join("sweeps"))
        .and_then(|path| afc::sweep::check_runs(&file, origin, &path, &specs));
    if let Err(e) = checked {
        std::hint::black_box(e.to_string());
    }
}

/// A fuzz target: it returns normally on every input, or the input has found a bug.
pub type Target = fn(&[u8]);

/// The targets by name, as `fuzz/` names its binaries and `fuzz/regressions/` its folders.
pub const TARGETS: [(&str, Target); 6] = [
    ("parse", parse),
    ("check", check),
    ("compile", compile),
    ("interpret", interpret),
    ("scenario", scenario),
    ("sweep", sweep),
];
