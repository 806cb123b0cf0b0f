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

/// `floor(x)`, exactly `f64::floor` for every `x` (NaN and the infinities included), written
/// without a branch or a call: on the x86-64 baseline (SSE2, no `roundsd`) `f64::floor` is a call
/// into libm, which keeps the compiler from vectorising the chain's element loop, where `mod` puts
/// a floor in every element's global position. Below 2^52 in magnitude, `(|x| + 2^52) - 2^52` is
/// `|x|` rounded to an integer (the sum's rounding does it, and IEEE arithmetic is not reassociated
/// in Rust); with `x`'s sign it is `x` rounded to an integer, from which 1 is taken when it lies
/// above `x`. From 2^52 on every double is an integer and is its own floor.
#[inline(always)]
pub fn floor(x: f64) -> f64 {
    const TWO_52: f64 = 4_503_599_627_370_496.0;
    let a = x.abs();
    let r = ((a + TWO_52) - TWO_52).copysign(x);
    let f = r - if r > x { 1.0 } else { 0.0 };
    if a < TWO_52 {
        f
    } else {
        x
    }
}

/// `tanh(x)`, exactly `f64::tanh` for every `x`, with the saturated range answered inline: from
/// |x| = 22 on, 1 - tanh|x| < 2e-19 lies below half an ulp of 1, so the correctly rounded result is
/// +-1, which is what glibc (its own cut is 22 too), musl and every faithful libm return. The
/// chain's Coulomb friction is `tanh(v/v_eps)` with v_eps = 1 mm/s: every element moving faster
/// than 22 mm/s is saturated and skips the call into libm. (libm's tanh was a fifth of the first
/// 6 s of afc_fc_jam under `perf`, mostly while the chain stands, where the call remains: the whole
/// jam ran 1-5 % faster.) NaN is not caught by the comparison and goes to libm.
#[inline(always)]
pub fn tanh(x: f64) -> f64 {
    if x.abs() >= 22.0 {
        1.0f64.copysign(x)
    } else {
        x.tanh()
    }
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

#[cfg(test)]
mod tests {
    use super::{floor, tanh};

    /// Against `f64::floor` (the reference it must equal bit for bit, sign of zero included): the
    /// special values, the integers and half-integers around zero and around 2^52 and 2^53, and a
    /// sweep over bit patterns that covers every exponent.
    #[test]
    fn floor_is_f64_floor_to_the_bit() {
        let mut xs = vec![
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            f64::MAX,
            f64::MIN,
            0.5,
            -0.5,
            0.49999999999999994,
            -0.49999999999999994,
        ];
        for base in [0.0, 4_503_599_627_370_496.0, 9_007_199_254_740_992.0] {
            for k in -8..=8 {
                for frac in [0.0, 0.25, 0.5, 0.75] {
                    let v = base + k as f64 + frac;
                    xs.extend([
                        v,
                        -v,
                        f64::from_bits(v.to_bits() + 1),
                        f64::from_bits(v.to_bits().saturating_sub(1)),
                    ]);
                }
            }
        }
        let mut bits: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..200_000 {
            bits ^= bits << 13;
            bits ^= bits >> 7;
            bits ^= bits << 17;
            xs.push(f64::from_bits(bits));
            // The same mantissa with a small exponent, where the fraction matters.
            xs.push(f64::from_bits((bits & 0x800F_FFFF_FFFF_FFFF) | ((1023 + (bits >> 52) % 60) << 52)));
        }
        for x in xs {
            let (want, got) = (x.floor(), floor(x));
            assert!(
                want.to_bits() == got.to_bits() || (want.is_nan() && got.is_nan()),
                "floor({x:e}) = {got:e}, f64::floor gives {want:e}"
            );
        }
    }

    /// Against `f64::tanh` bit for bit: the special values, both sides of the cut at 22 and a
    /// dense sweep through [-30, 30], where the saturated and the computed ranges meet.
    #[test]
    fn tanh_is_f64_tanh_to_the_bit() {
        let mut xs = vec![0.0, -0.0, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, f64::MAX, f64::MIN, 5e-324];
        for cut in [22.0f64, 19.0, 20.0, 21.0] {
            for d in 0..64u64 {
                for v in [f64::from_bits(cut.to_bits() + d), f64::from_bits(cut.to_bits() - d)] {
                    xs.extend([v, -v]);
                }
            }
        }
        for k in -300_000..=300_000 {
            xs.push(k as f64 * 1e-4);
        }
        for x in xs {
            let (want, got) = (x.tanh(), tanh(x));
            assert!(
                want.to_bits() == got.to_bits() || (want.is_nan() && got.is_nan()),
                "tanh({x:e}) = {got:e}, f64::tanh gives {want:e}"
            );
        }
    }
}
