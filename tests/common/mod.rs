//! Helpers shared by the integration tests: a small deterministic random generator and the loading
//! of a model both ways (interpreted at run time, and compiled in by `generated`).

#![allow(dead_code)]

pub mod events;

use std::path::{Path, PathBuf};

use codegen::interp::{Interpreted, ParamValues};

/// A xorshift generator: deterministic, so a failing case can be rerun.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// Uniform in [0, 1).
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

pub fn models_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models")
}

/// Every model file, sorted.
pub fn model_files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(models_dir())
        .expect("models/ exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "model"))
        .collect();
    v.sort();
    v
}

pub fn interpret(path: &Path) -> Interpreted {
    let c = codegen::compile_file(path).unwrap_or_else(|e| panic!("{} does not compile:\n{e}", path.display()));
    Interpreted::new(c.model).expect("structure")
}

/// Parameters of the interpreted model with the given overrides.
pub fn params_with(m: &Interpreted, sets: &[(&str, f64)]) -> ParamValues {
    let mut p = m.default_params();
    for (name, v) in sets {
        m.set_param(&mut p, name, None, *v).expect("parameter exists");
    }
    p
}

/// `|a - b| <= rel * max(|a|, |b|) + abs`.
pub fn close(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) + abs
}
