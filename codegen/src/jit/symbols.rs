//! The Rust functions that JIT-compiled kernels call by symbol, with the C calling convention.
//!
//! Each one is the function the interpreter and the generated code use (`f64::sin`, `afc_runtime::tanh`,
//! [`crate::expr::pow_f64`], [`TableData::eval`]), so the three evaluators agree to the last bit
//! on them. The functions that have machine instructions (`sqrt`, `abs`, `floor`, `min`, `max`,
//! `sign`) are not here: the kernels compute them inline, with the same results.

use crate::table::TableData;

macro_rules! unary {
    ($($name:ident => $f:expr;)*) => {
        $(extern "C" fn $name(x: f64) -> f64 {
            let f: fn(f64) -> f64 = $f;
            f(x)
        })*
        /// The one-operand functions: (language name, symbol, address).
        pub(crate) fn unary() -> Vec<(&'static str, &'static str, *const u8)> {
            vec![$((stringify!($name).trim_start_matches("afc_jit_"), stringify!($name), $name as *const u8)),*]
        }
    };
}

unary! {
    afc_jit_sin => f64::sin;
    afc_jit_cos => f64::cos;
    afc_jit_tan => f64::tan;
    afc_jit_asin => f64::asin;
    afc_jit_acos => f64::acos;
    afc_jit_atan => f64::atan;
    afc_jit_sinh => f64::sinh;
    afc_jit_cosh => f64::cosh;
    afc_jit_tanh => afc_runtime::tanh;
    afc_jit_exp => f64::exp;
    afc_jit_ln => f64::ln;
    afc_jit_log10 => f64::log10;
}

macro_rules! binary {
    ($($name:ident => $f:expr;)*) => {
        $(extern "C" fn $name(a: f64, b: f64) -> f64 {
            let f: fn(f64, f64) -> f64 = $f;
            f(a, b)
        })*
        /// The two-operand functions: (name, symbol, address).
        pub(crate) fn binary() -> Vec<(&'static str, &'static str, *const u8)> {
            vec![$((stringify!($name).trim_start_matches("afc_jit_"), stringify!($name), $name as *const u8)),*]
        }
    };
}

binary! {
    afc_jit_atan2 => f64::atan2;
    afc_jit_powf => f64::powf;
    afc_jit_pow => crate::expr::pow_f64;
}

/// `b^k` for an integer `k`, as `pow_f64` computes it for integer exponents.
pub(crate) extern "C" fn afc_jit_powi(b: f64, k: i32) -> f64 {
    b.powi(k)
}

/// The `order`-th derivative of table `id` at `x`.
///
/// # Safety
/// `tables` points at the model's tables and `id` is below their number: the kernel checks `id`
/// when it is compiled, and the environment always carries the model's own tables.
pub(crate) unsafe extern "C" fn afc_jit_table(tables: *const TableData, id: u64, order: u64, x: f64) -> f64 {
    // SAFETY: as the function's contract says.
    let table = unsafe { &*tables.add(id as usize) };
    table.eval(order as u8, x)
}
