//! Small functions that generated code calls: kept here so that the interpreter and the generated
//! code share one definition.

/// The sign of `x`: -1, 0 or 1 (0 at zero, unlike `f64::signum`).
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
