//! The models compiled in at build time, as the program that links them installs them.
//!
//! The simulator library does not depend on the compiled models (the `generated` crate), so that
//! editing a model file recompiles only that model's crate and relinks the binary, never this
//! library. The `afc` binary (and every test or benchmark that runs compiled models by name)
//! installs `generated`'s registry once, at its start, with [`install_compiled`]; [`Compiled::by_name`]
//! and [`open`](super::open) look names up there.
//!
//! [`Compiled::by_name`]: super::Compiled::by_name

use std::sync::OnceLock;

use afc_runtime::Model;

/// What `generated` provides: the names of its models and a constructor by name.
struct CompiledModels {
    names: &'static [&'static str],
    by_name: fn(&str) -> Option<Box<dyn Model>>,
}

static INSTALLED: OnceLock<CompiledModels> = OnceLock::new();

/// Installs the compiled models (`generated::NAMES`, `generated::by_name`); only the first call
/// counts, so every test may call it.
pub fn install_compiled(names: &'static [&'static str], by_name: fn(&str) -> Option<Box<dyn Model>>) {
    let _ = INSTALLED.set(CompiledModels { names, by_name });
}

/// The names of the installed compiled models, in file order; empty before [`install_compiled`].
pub fn compiled_names() -> &'static [&'static str] {
    INSTALLED.get().map_or(&[], |m| m.names)
}

/// The installed compiled model named `name`, with its default parameters.
pub(super) fn compiled_by_name(name: &str) -> Option<Box<dyn Model>> {
    INSTALLED.get().and_then(|m| (m.by_name)(name))
}
