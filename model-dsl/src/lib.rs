//! The afc model language.
//!
//! This crate owns the text of model files and everything that can be said about it without
//! deriving equations: the pest grammar (`lexical.pest` for tokens, `syntax.pest` for structure),
//! the lowering of pest pairs into the syntax tree of [`ast`] (all of it in [`lower`]), the loading
//! of a model and the component models it names ([`source`]), the name, arity, index and unit checks
//! ([`sema`], [`units`]), and the rendering of diagnostics with file, line, column and a caret
//! ([`diagnostic`]).
//!
//! Invariant: this crate knows nothing of symbolic algebra or of Rust emission, and depends on
//! nothing in the workspace. The compiler (`codegen`) consumes the checked tree.

pub mod ast;
pub mod diagnostic;
pub mod files;
pub mod grammar;
pub mod parse;
pub mod sema;
pub mod source;
pub mod units;
