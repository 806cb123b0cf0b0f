//! What the Rust that `codegen` emits links at run time.
//!
//! A generated model module implements [`Model`] and describes itself with the [`meta`] types; its
//! equations call [`sign`] and [`eval_table`]. The compiler's interpreter calls the same two
//! functions, so that interpreted and generated models compute the same values from one
//! definition.
//!
//! Invariant: this crate has no dependencies and knows nothing of the model language or the
//! compiler; `generated` depends on it at run time and on the compiler only to build.

pub mod meta;
mod model;
mod table;

pub use model::Model;
pub use table::eval_table;

/// The sign of `x`: -1, 0 or 1 (0 at zero, unlike `f64::signum`, and 0 for NaN).
#[inline(always)]
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}
