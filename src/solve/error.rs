//! The errors of the integrators, their settings and the input schedules.

use thiserror::Error;

/// What can go wrong in `crate::solve`; the messages are the ones the command line prints.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum SolveError {
    #[error("a schedule needs at least one [time, value] point")]
    EmptySchedule,
    /// Point `point` (1-based) of a schedule.
    #[error("point {point} [{t}, {v}] is not finite")]
    PointNotFinite { point: usize, t: f64, v: f64 },
    /// Point `point` (1-based) of a schedule comes before the point ahead of it.
    #[error("the times must not decrease, but point {point} is at t = {t} after point {} at t = {t_before}", .point - 1)]
    TimesDecrease { point: usize, t: f64, t_before: f64 },
    #[error("the value {0} is not finite")]
    ValueNotFinite(f64),
    #[error("`{part}` is not a point TIME:VALUE (write for example `0:0,1:0,1:100`)")]
    NotAPoint { part: String },
    #[error("the time `{time}` in `{part}` is not a number")]
    TimeNotANumber { time: String, part: String },
    #[error("the value `{value}` in `{part}` is not a number")]
    ValueNotANumber { value: String, part: String },

    /// A duration setting (`what`, e.g. "the RK4 step") that is not positive.
    #[error("{what} must be a positive number of seconds, not {value}")]
    NotPositiveSeconds { what: &'static str, value: f64 },
    #[error("the start time must be finite, not {0}")]
    StartNotFinite(f64),
    #[error("the end time must be after the start time {t_start} s, not {t_end}")]
    EndNotAfterStart { t_start: f64, t_end: f64 },
    #[error("rtol must be zero or a positive number, not {0}")]
    Rtol(f64),
    #[error("rtol and atol are both zero, which leaves a state that is zero without an error weight; give atol a positive value")]
    BothTolerancesZero,
    #[error("the nominal magnitude of state {index} is {value}; it must be a positive number")]
    Nominal { index: usize, value: f64 },
    #[error("the settings give nominal magnitudes for {given} states, but the system has {states}")]
    NominalCount { given: usize, states: usize },
    #[error("atol must be zero or a positive number, not {0}")]
    Atol(f64),
    #[error("max_steps must be at least 1")]
    MaxSteps,
    #[error("max_step must be a positive number of seconds, not {0}")]
    MaxStep(f64),

    #[error("`{system}` has {inputs} inputs but {schedules} schedules were given")]
    InputCount { system: String, inputs: usize, schedules: usize },
    #[error("`{system}` has {states} states but the initial state has {values} values")]
    StateCount { system: String, states: usize, values: usize },
    #[error(
        "the extra recording time {t} s is outside the run [{t_start}, {t_end}] s or not after the one before it"
    )]
    ExtraTimes { t: f64, t_start: f64, t_end: f64 },
    #[error("the initial value of state `{state}` is {value}")]
    InitialNotFinite { state: String, value: f64 },
    #[error(
        "the state `{state}` became {value} at t = {t} s: the model diverges or the step is too large for it"
    )]
    Diverged { state: String, value: f64, t: f64 },
    #[error("more than {max} events by t = {t} s (the last: {last}): the model's events chatter")]
    EventsChatter { max: u64, t: f64, last: String },
    /// An adaptive method's step (`what`) collapsed below round-off; `why` is the likely cause.
    #[error(
        "{what} fell below {h_min:e} s at t = {t} s: the model is {why} for rtol = {rtol}, atol = {atol}"
    )]
    StepCollapsed { what: &'static str, h_min: f64, t: f64, why: &'static str, rtol: f64, atol: f64 },
    /// A fixed step (`what`) that is zero, negative, not finite or below the round-off of the time.
    #[error(
        "{what} is {h} s, which cannot advance the time from {t_start} s to {t_end} s (it must be positive, finite and above the round-off of the time); {hint}"
    )]
    FixedStepUnusable { what: &'static str, h: f64, t_start: f64, t_end: f64, hint: &'static str },
    /// Verlet's stability bound `2/omega` is zero or not a number, so its step would be too.
    #[error(
        "the Verlet step would be {safety} x the stability bound 2/omega = {bound} s (omega^2 = {omega2} from the Jacobian's position columns at t = {t} s), which is no usable step: a mass or inertia that is zero (a division by it) or a stiffness that is infinite or not a number; check the model's parameters (for example a mass set to 0), or use another method"
    )]
    VerletBound { safety: f64, bound: f64, omega2: f64, t: f64 },
    /// The RK4 step is above [`super::RK4_REFUSE`] times its stability bound `2.785/rho` at `t`.
    #[error(
        "the RK4 step {h} s is {ratio:.2} x its stability bound {bound:.4e} s ({limit}/rho, rho = {rho:.4e} 1/s the spectral radius of the Jacobian at t = {t} s, estimated by power iteration): the fastest mode would be wrong by more than half each step or unstable, so the result would be wrong; use a step of {suggested} s or less, or the adaptive, rodas or verlet method", ratio = .h / .bound, limit = super::RK4_REAL_LIMIT
    )]
    Rk4Unstable { h: f64, bound: f64, rho: f64, t: f64, suggested: f64 },
    /// A fixed-step run (`what` names the step) whose grid has more steps than the budget.
    #[error(
        "{what} {h} s would take {steps:.4e} steps from {t_start} s to {t_end} s, more than max_steps = {max}: {hint}; or raise [integrator] max_steps if the run is legitimately this long"
    )]
    FixedStepBudget {
        what: &'static str,
        h: f64,
        steps: f64,
        t_start: f64,
        t_end: f64,
        max: u64,
        hint: &'static str,
    },
    /// An adaptive method (`what`) cut its step to round-off because a state, its derivative or its
    /// error estimate stayed not finite: `state` (the first stage derivative that was not finite,
    /// else the result or the error estimate) was `value` on the last step tried from `t`.
    #[error(
        "the state `{state}` or its derivative became {value} on every step tried from t = {t} s, with {what} cut down to {h_min:e} s: the model's right-hand side is not finite there (a division by zero, a root or logarithm of a negative number, an overflow); check the model's parameters and initial values"
    )]
    NotFinite { what: &'static str, state: String, value: f64, t: f64, h_min: f64 },
    /// An adaptive method (`what`) used up its step budget.
    #[error(
        "{what} took {max} steps (accepted and rejected), the most allowed, and reached only t = {t} s of t_end = {t_end} s, the step now {h:e} s: the model is probably ill-posed or too stiff for the method; {hint}, or raise [integrator] max_steps if the run is legitimately this long"
    )]
    StepBudget { what: &'static str, max: u64, t: f64, t_end: f64, h: f64, hint: &'static str },
    /// An adaptive method (`what`) whose time stopped advancing.
    #[error(
        "{what} has stalled: {steps} steps advanced the time only from t = {t0} s to t = {t} s (of t_end = {t_end} s), the step now {h:e} s: the model is probably ill-posed or too stiff for the method; {hint}"
    )]
    Stalled { what: &'static str, steps: u64, t0: f64, t: f64, t_end: f64, h: f64, hint: &'static str },
    /// Velocity Verlet found a position state `q` whose derivative is not the velocity state `p`.
    #[error("at t = {t} s the derivative of `{q}` is {dq} but `{p}` is {p_value}: the verlet method needs a state whose derivative is another state to stay so between events (it was at the last start); use another method")]
    NotSecondOrder { t: f64, q: String, dq: f64, p: String, p_value: f64 },
    #[error("`{system}`: the Jacobian pattern has {row_ptrs} row pointers for {n} states")]
    PatternRowPointers { system: String, row_ptrs: usize, n: usize },
    #[error("`{system}`: the Jacobian pattern's row pointers decrease at row {row}")]
    PatternDecreasing { system: String, row: usize },
    #[error("`{system}`: the Jacobian pattern's row {row} has column indices out of range or unsorted")]
    PatternColumns { system: String, row: usize },
    /// The Jacobian entry of the derivative of `row` with respect to `column` is `value`.
    #[error("the Jacobian of `{system}` is not finite at t = {t} s: the derivative of der({row}) with respect to `{column}` is {value}; check the model's parameters and initial values (a division by zero?)")]
    JacobianNotFinite { system: String, t: f64, row: String, column: String, value: f64 },
    /// The derivative of `state` is `value` at a step's start, where the state is finite.
    #[error("the derivative of the state `{state}` is {value} at t = {t} s, where every state is finite ({what}): the model's right-hand side is not finite there (a division by zero, a root or logarithm of a negative number, an overflow); check the model's parameters and initial values")]
    DerivativeNotFinite { what: &'static str, state: String, value: f64, t: f64 },
}
