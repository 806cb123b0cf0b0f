//! Descriptions of a generated model's parameters, inputs, states, outputs and discrete variables:
//! the constant tables (`PARAMS`, `STATES`, ...) that every generated module holds.

/// A parameter, `param NAME: UNIT = DEFAULT "doc"`, scalar or array.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamMeta {
    pub name: &'static str,
    pub unit: &'static str,
    pub doc: &'static str,
    pub default: f64,
    /// The size parameter of an array parameter.
    pub size: Option<&'static str>,
}

/// An input, `input NAME: UNIT = DEFAULT "doc"`: one element of the `u` slice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputMeta {
    pub name: &'static str,
    pub unit: &'static str,
    pub doc: &'static str,
    pub default: f64,
}

/// A state, scalar or array: one element (or a contiguous run) of the `x` slice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateMeta {
    pub name: &'static str,
    pub unit: &'static str,
    pub doc: &'static str,
    /// The size parameter of an array state.
    pub size: Option<&'static str>,
}

/// An output, `output NAME: UNIT = EXPR "doc"`: one element of the `y` slice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutputMeta {
    pub name: &'static str,
    pub unit: &'static str,
    pub doc: &'static str,
}

/// An indexed output, `output NAME[i]: UNIT = EXPR "doc"` in a `for i in 1..SIZE` loop: one
/// value per element, as many elements as the size parameter `size`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArrayOutputMeta {
    pub name: &'static str,
    pub unit: &'static str,
    pub doc: &'static str,
    /// The size parameter giving the number of elements.
    pub size: &'static str,
}

/// A discrete variable: constant between events, changed by the model's `when` blocks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscreteMeta {
    pub name: &'static str,
    pub unit: &'static str,
    pub doc: &'static str,
    /// The value at the start of a run (`reset_discretes`); `+inf` for a `held` timer.
    pub init: f64,
    /// True for the variables the compiler makes for `held(COND, DURATION)` timers.
    pub hidden: bool,
}
