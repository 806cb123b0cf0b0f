//! The afc model language.
//!
//! This crate owns the text of model files and everything that can be said about it without
//! deriving equations. The stages of the compiler, each consuming the previous one's type, are
//! text -> parse (AST) -> sema (checked model) -> flatten (FlatModel) -> sparsity -> emit / interp;
//! the first two are here:
//!
//! - [`parse`]: the pest grammar ([`grammar`]; `lexical.pest` for tokens, `syntax.pest` for
//!   structure) and the turning of pest pairs into the syntax tree of [`ast`];
//! - [`source`]: the loading of a model and of the component models it names, into a
//!   [`source::Program`] whose files are kept in a [`files::SourceMap`];
//! - [`sema`]: the name, arity, index and unit checks ([`units`] holds the unit algebra), which give
//!   the checked model, [`sema::Checked`], that the flattening in `codegen` consumes.
//!
//! Every stage reports problems as [`diagnostic::Diagnostic`]s, rendered with file, line, column and
//! a caret.
//!
//! Invariant: this crate knows nothing of symbolic algebra or of Rust emission, and depends on
//! nothing in the workspace.

pub mod ast;
pub mod diagnostic;
pub mod files;
pub mod grammar;
pub mod parse;
pub mod sema;
pub mod source;
pub mod units;
