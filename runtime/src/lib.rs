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
pub use table::{eval_table, pchip_segment};

/// The largest array a model may have: a size parameter above it is refused when the model is
/// compiled and when it is set, before anything is allocated.
pub const MAX_ARRAY_SIZE: usize = 10_000_000;

/// Checks a value for the size parameter `name`: a positive integer, at most [`MAX_ARRAY_SIZE`].
pub fn check_size(name: &str, value: f64) -> Result<(), String> {
    if !(value >= 1.0 && value.fract() == 0.0) {
        return Err(format!("`{name}` is a size and must be a positive integer, not {value}"));
    }
    if value > MAX_ARRAY_SIZE as f64 {
        return Err(format!(
            "`{name}` is a size and may be at most {MAX_ARRAY_SIZE} (the largest array afc allocates), not {value}"
        ));
    }
    Ok(())
}

/// The admissible values of a parameter, as declared with `in (LO, HI]`: an infinite bound is none.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamRange {
    pub lo: f64,
    pub lo_closed: bool,
    pub hi: f64,
    pub hi_closed: bool,
}

impl ParamRange {
    pub fn contains(&self, v: f64) -> bool {
        let above = if self.lo_closed { v >= self.lo } else { v > self.lo };
        let below = if self.hi_closed { v <= self.hi } else { v < self.hi };
        above && below
    }
}

impl std::fmt::Display for ParamRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let open = if self.lo_closed { '[' } else { '(' };
        let close = if self.hi_closed { ']' } else { ')' };
        write!(f, "{open}{}, {}{close}", self.lo, self.hi)
    }
}

/// Checks a value of the parameter `name` declared at `origin` against its range.
pub fn check_range(name: &str, value: f64, range: ParamRange, origin: &str) -> Result<(), String> {
    if range.contains(value) {
        return Ok(());
    }
    Err(format!("`{name}` = {value} is outside its admissible range {range} ({origin})"))
}

/// The message for a run-time value of a structural parameter `name` of `model`: one whose value
/// the defaults of `derived` were computed from when the model was compiled. The emitted code and
/// the interpreter both refuse such a value with it.
pub fn structural_error(model: &str, name: &str, value: f64, derived: &[&str]) -> String {
    let shown: Vec<String> = derived.iter().map(|d| format!("`{d}`")).collect();
    let (what, verb) = if derived.len() == 1 { ("the default", "is") } else { ("the defaults", "are") };
    format!(
        "`{name}` is a structural parameter of `{model}`: {what} of {} {verb} computed from it when the \
         model is compiled and would not follow a new value; give it one in a variant instead: \
         `model my_variant extends {model}({name} = {value}) {{ }}`",
        shown.join(", ")
    )
}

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
