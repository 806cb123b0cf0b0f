//! The flat model: what every model file becomes after flattening and Lagrange's equations.
//!
//! A [`FlatModel`] is a set of first-order equations `der(x) = f(t, x, u, p)` over scalar states and
//! over arrays of states indexed by a loop, with the expressions held in one hash-consed
//! [`Arena`]. Emission ([`mod@crate::emit`]) and interpretation ([`crate::interp`]) both start from here,
//! which is what makes the interpreter an oracle for the generated code.
//!
//! Discrete logic lives beside the equations: [`DiscreteInfo`] variables that are constant between
//! events (read in expressions as [`crate::expr::Var::Discrete`], constants for the Jacobian), and
//! [`EventInfo`] events, each an event function `g` that fires when it crosses from below zero to
//! zero or above, with the assignments it applies. A `when` block with several comparisons joined by
//! `or` gives one event per comparison; `held(COND, DURATION)` expands into a hidden discrete that
//! holds the time since which `COND` has held, events that start and stop it, and the timer event.

use crate::expr::{Arena, ExprId};
use crate::table::TableData;

/// Where a declaration came from, for the comments on generated items and for `afc model show`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Origin {
    /// The model file, as the user named it (relative paths stay relative).
    pub file: String,
    /// 1-based line of the declaration or equation.
    pub line: usize,
}

impl std::fmt::Display for Origin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.file, self.line)
    }
}

#[derive(Clone, Debug)]
pub struct ParamInfo {
    /// Flattened name: `J`, or `em.R_s` for a component's parameter.
    pub name: String,
    pub unit: String,
    pub doc: String,
    pub default: f64,
    /// For an array parameter, the index of the size parameter.
    pub size: Option<u32>,
    /// True when some array is sized by this parameter: its value must be a positive integer.
    pub is_size: bool,
    /// The parameters whose defaults were computed from this one when the model was compiled
    /// (`set tg.sp_share = 1/n_tg`). Non-empty makes it structural: a run-time value would leave
    /// them behind, so setting it is refused in favour of a variant.
    pub derived: Vec<String>,
    /// The admissible values declared with `in (LO, HI]`, checked by `validate`.
    pub range: Option<afc_runtime::ParamRange>,
    pub origin: Origin,
}

#[derive(Clone, Debug)]
pub struct InputInfo {
    pub name: String,
    pub unit: String,
    pub doc: String,
    pub default: f64,
    pub origin: Origin,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StateKind {
    /// A state with a `der` equation written in the model.
    Plain,
    /// A generalized coordinate of a Lagrangian block.
    Coord,
    /// A generalized speed of a Lagrangian block.
    Speed,
}

#[derive(Clone, Debug)]
pub struct StateInfo {
    pub name: String,
    pub unit: String,
    pub doc: String,
    /// For an array state, the index of its size parameter.
    pub size: Option<u32>,
    pub kind: StateKind,
    pub origin: Origin,
}

#[derive(Clone, Debug)]
pub struct OutputInfo {
    pub name: String,
    pub unit: String,
    pub doc: String,
    pub expr: ExprId,
    /// The per-unit base (`base EXPR`), an expression of parameters only.
    pub base: Option<ExprId>,
    pub origin: Origin,
}

/// An indexed output `output NAME[i]: UNIT = EXPR` of a `for i in 1..size` loop: one value per
/// element, `expr` relative to the running element as a loop equation's right-hand side is.
#[derive(Clone, Debug)]
pub struct ArrayOutputInfo {
    pub name: String,
    pub unit: String,
    pub doc: String,
    /// The index of the size parameter of the loop.
    pub size: u32,
    /// Whether the loop was written `cyclic` (offsets in `expr` wrap modulo the size).
    pub cyclic: bool,
    pub expr: ExprId,
    pub origin: Origin,
}

/// A discrete variable: constant between events, changed only by [`EventInfo`] assignments.
#[derive(Clone, Debug)]
pub struct DiscreteInfo {
    /// Flattened name: `tripped`, `ctrl.tripped`; a `held` timer's hidden variable is
    /// `held_since.1` (in its component's prefix), a name no model file can write.
    pub name: String,
    pub unit: String,
    pub doc: String,
    /// The value at the start of a run (`+inf` for a `held` timer that is not running).
    pub init: f64,
    /// True for the variables the compiler makes for `held` timers.
    pub hidden: bool,
    pub origin: Origin,
}

/// An event: when `g` crosses from below zero to zero or above, and `guard` (if any) is true, the
/// assignments are applied, every right-hand side evaluated before any discrete is assigned.
#[derive(Clone, Debug)]
pub struct EventInfo {
    /// The event function, continuous in time between events where the model allows.
    pub g: ExprId,
    /// For one comparison of several joined with `or`: the event applies only if none of the
    /// others holds, so that the block fires when the whole condition becomes true.
    pub guard: Option<ExprId>,
    /// (discrete index, new value) in the order written.
    pub assigns: Vec<(u32, ExprId)>,
    pub origin: Origin,
    /// What the event is, for logs: "when w_ref - w_o > dw_crit (models/x.model:41)".
    pub description: String,
}

#[derive(Clone, Debug)]
pub struct TableInfo {
    pub name: String,
    pub data: TableData,
    pub origin: Origin,
}

/// `der(state) = rhs` for a scalar state, or for element `i` of an array state inside a loop.
#[derive(Clone, Debug)]
pub struct Equation {
    pub state: u32,
    pub rhs: ExprId,
    pub origin: Origin,
}

/// Equations over `i in 1..size`: every state they define is an array of that size.
#[derive(Clone, Debug)]
pub struct Loop {
    pub size: u32,
    pub cyclic: bool,
    pub equations: Vec<Equation>,
    /// Initial values of the loop's array elements (states without one start at zero).
    pub inits: Vec<Equation>,
    pub origin: Origin,
}

#[derive(Clone)]
pub struct FlatModel {
    pub name: String,
    pub doc: String,
    pub origin: Origin,
    pub arena: Arena,
    pub tables: Vec<TableInfo>,
    pub params: Vec<ParamInfo>,
    pub inputs: Vec<InputInfo>,
    /// Scalar states first, in declaration order, then arrays: this is also the state layout.
    pub states: Vec<StateInfo>,
    pub outputs: Vec<OutputInfo>,
    /// The top-level model's indexed outputs, in declaration order.
    pub array_outputs: Vec<ArrayOutputInfo>,
    pub equations: Vec<Equation>,
    pub inits: Vec<Equation>,
    pub loops: Vec<Loop>,
    /// Human-readable notes from the derivation (mass matrices, generalized forces), for `show`.
    pub derivation: Vec<String>,
    /// The Lagrangian parts, kept for the tests and for analyses (energy, linearisation).
    pub lagrange: Option<LagrangeInfo>,
    /// Discrete variables: the declared ones in declaration order (the root's, then each
    /// component's), then the hidden variables of the `held` timers in the order of the events.
    pub discretes: Vec<DiscreteInfo>,
    /// Events in the order of the `when` blocks.
    pub events: Vec<EventInfo>,
    /// Values some discretes take when a run starts, after they are reset to their initial values:
    /// a `held` timer whose condition already holds starts at the start time.
    pub starts: Vec<(u32, ExprId)>,
}

/// What Lagrange's equations were derived from, and the mass matrix they gave.
#[derive(Clone, Debug)]
pub struct LagrangeInfo {
    /// (coordinate state, speed state) pairs.
    pub coords: Vec<(u32, u32)>,
    pub kinetic: ExprId,
    pub potential: ExprId,
    pub dissipation: ExprId,
    /// Row-major mass matrix `d2T/dw_j dw_k`.
    pub mass: Vec<ExprId>,
    /// Generalized forces `Q_j` from the virtual work and the direct forces.
    pub generalized: Vec<ExprId>,
    /// The right-hand side `f` of `M der(w) = f`: `Q_j + dL/dq_j - dD/dw_j - sum_k d(dL/dw_j)/dq_k w_k`.
    pub f: Vec<ExprId>,
}

impl FlatModel {
    /// Number of scalar states (they come first in the layout).
    pub fn n_scalar_states(&self) -> usize {
        self.states.iter().filter(|s| s.size.is_none()).count()
    }

    /// The array states in layout order.
    pub fn array_states(&self) -> impl Iterator<Item = (u32, &StateInfo)> {
        self.states.iter().enumerate().filter(|(_, s)| s.size.is_some()).map(|(i, s)| (i as u32, s))
    }

    /// Sizes of the arrays at the given parameter values: the value of each size parameter.
    pub fn size_of(&self, params: &[f64], size_param: u32) -> usize {
        params[size_param as usize].max(0.0) as usize
    }
}
