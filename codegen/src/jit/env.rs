//! The environment a kernel reads: one `repr(C)` record of pointers, filled by the driver before
//! each call, so that the compiled code does not depend on the parameter values or array sizes.

use crate::table::TableData;

/// An array parameter's elements as the kernels see them.
#[repr(C)]
#[derive(Clone, Copy)]
pub(crate) struct ArraySlot {
    pub ptr: *const f64,
    pub len: usize,
}

/// What a kernel reads, at the byte offsets `std::mem::offset_of!` gives the lowering.
#[repr(C)]
pub(crate) struct Env {
    pub t: f64,
    /// The state vector.
    pub x: *const f64,
    /// The inputs, padded with NaN to the model's number of inputs.
    pub u: *const f64,
    /// The scalar parameters.
    pub scalars: *const f64,
    /// One slot per parameter (empty for scalars).
    pub arrays: *const ArraySlot,
    /// The discrete variables, padded with NaN to the model's number.
    pub discretes: *const f64,
    /// The values of the sums, by sum id.
    pub sums: *const f64,
    /// The offset of each state in `x`.
    pub offsets: *const usize,
    /// The number of elements of each state (1 for a scalar).
    pub sizes: *const usize,
    pub tables: *const TableData,
    /// What an element of an empty array reads.
    pub nan: f64,
}
