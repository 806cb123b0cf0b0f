//! What a run is asked for ([`Settings`], [`Method`]) and what it reports ([`Outcome`]).

pub use super::spectral::{RK4_REAL_LIMIT, RK4_REFUSE, RK4_WARN};
use super::SolveError;
use crate::system::System;

/// The thesis' RK4 step, in seconds.
pub const DEFAULT_RK4_STEP: f64 = 1e-5;
/// The default (largest) Verlet step, in seconds: below the stability limit `2/omega` of the
/// thesis' chain (its fastest mode, an element on a sprocket wrap, about 1.3e4 rad/s).
pub const DEFAULT_VERLET_STEP: f64 = 1e-4;
/// Verlet takes at most this fraction of its stability bound `2/omega` as its step. The bound is
/// that of a smooth linear chain; where chain links go slack and taut again (one-sided springs)
/// each switch costs an energy error of order `(h omega)^2`, and on the loaded conveyor
/// (`afc_fc_loaded`, bound 1.30e-4 s) a step of 0.77 of the bound (1e-4 s) let that error grow
/// until the chain diverged at 19 s, while 0.7, 0.6 and 0.4 ran through (their means within 1e-3
/// of each other, the peak tension 1.8, 1.3 and 0.6 % below the adaptive method's). 0.5 keeps a
/// factor of 1.5 to the step that diverged.
pub const VERLET_SAFETY: f64 = 0.5;
/// Verlet integrates a non-position state by its linearly implicit trapezoidal rule (see
/// `verlet_step`) once the step times the most negative diagonal entry of the Jacobian seen for it
/// falls below minus this. The explicit step is stable up to `h |D| = 1`; the threshold keeps a
/// factor of two to that. The fluid coupling conveyor has no such state (`afc_fc_jam` over its first
/// 1.5 s), so its runs are the plain Verlet steps; the CST clutch's stick phase is at -3.1 and -1.9.
pub const VERLET_STIFF: f64 = 0.5;
/// Verlet evaluates the Jacobian every this many steps (and at every restart) to see states that
/// have become stiff, about 1 % of a conveyor run's right-hand side cost.
pub const VERLET_REFRESH: usize = 256;
/// The default precision of located event times, in seconds.
pub const DEFAULT_EVENT_TOL: f64 = 1e-9;
/// The most events one run may apply; more means that the model's events chatter.
pub const MAX_EVENTS: u64 = 1_000_000;

/// The default most steps (accepted and rejected) an adaptive or stiff run may take
/// ([`Settings::max_steps`]): some 15 s of a decoupled benchmark's adaptive steps.
pub const DEFAULT_MAX_STEPS: u64 = 10_000_000;
/// An adaptive or stiff run has stalled when [`STALL_STEPS`] consecutive steps advance the time
/// by less than this fraction of the time span.
pub const STALL_FRACTION: f64 = 1e-9;
/// See [`STALL_FRACTION`].
pub const STALL_STEPS: u64 = 100_000;

/// Settings of the adaptive Dormand-Prince method.
#[derive(Clone, Debug, PartialEq)]
pub struct Adaptive {
    /// Relative tolerance of the local error.
    pub rtol: f64,
    /// Absolute tolerance of the local error, in the states' units.
    pub atol: f64,
    /// The largest step, in seconds; infinity for none.
    pub max_step: f64,
    /// The first step, in seconds; `None` estimates it from the initial derivatives.
    pub initial_step: Option<f64>,
    /// Each state's nominal magnitude, in the system's state order, or empty for 1 everywhere:
    /// the error test weighs state `i` by `atol * nominal[i] + rtol * |x[i]|`, as Modelica tools
    /// use a variable's `nominal` attribute. States of very different sizes (a chain position whose
    /// error of a micrometre is a kilonewton of link tension, a motor speed of 150 rad/s) then share
    /// one tolerance.
    pub nominal: Vec<f64>,
}

impl Default for Adaptive {
    fn default() -> Self {
        Adaptive { rtol: 1e-6, atol: 1e-8, max_step: f64::INFINITY, initial_step: None, nominal: Vec::new() }
    }
}

impl Adaptive {
    /// The absolute tolerance of each of `n` states: `atol` times its nominal magnitude; an error
    /// when the nominal magnitudes are not one per state.
    pub(crate) fn atol_of_states(&self, n: usize) -> Result<Vec<f64>, SolveError> {
        match self.nominal.len() {
            0 => Ok(vec![self.atol; n]),
            len if len == n => Ok(self.nominal.iter().map(|s| self.atol * s).collect()),
            given => Err(SolveError::NominalCount { given, states: n }),
        }
    }
}

/// An integration method with its settings.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// Classical Runge-Kutta 4 with a fixed step in seconds. At the start and every hundredth of
    /// the time span (at most every 100 steps), the step is
    /// checked against the stability bound `2.785/rho`, `rho` the spectral radius of the generated
    /// Jacobian estimated by power iteration: a step above [`RK4_REFUSE`] times the bound fails with
    /// [`SolveError::Rk4Unstable`], one above [`RK4_WARN`] times it runs with a
    /// [`SolveWarning::Rk4NearBound`] (the thresholds are reasoned in `spectral.rs`).
    Rk4 { step: f64 },
    /// Velocity Verlet (second order, one right-hand side a step) with a fixed step in seconds: the
    /// smaller of `step` and [`VERLET_SAFETY`] times the stability bound `2/omega` at the start,
    /// where `omega^2` is bounded by the largest absolute row sum (Gershgorin) of the generated
    /// Jacobian's position columns in the velocity rows. So a stiffer model (a larger tooth
    /// stiffness in a sweep) takes a smaller step instead of diverging; [`Outcome::fixed_step`]
    /// says which step was taken.
    Verlet { step: f64 },
    /// Dormand-Prince 5(4) with error control.
    Adaptive(Adaptive),
    /// The stiff Rosenbrock method RODAS 4(3) with error control (`rodas.rs`); the settings
    /// have the same meaning as for [`Method::Adaptive`].
    Rodas(Adaptive),
}

impl Method {
    /// The short name used in scenario files and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Rk4 { .. } => "rk4",
            Method::Verlet { .. } => "verlet",
            Method::Adaptive(_) => "adaptive",
            Method::Rodas(_) => "rodas",
        }
    }
}

/// What to integrate over and how.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub method: Method,
    pub t_start: f64,
    pub t_end: f64,
    /// Time between recorded samples, in seconds.
    pub record_interval: f64,
    /// Precision of located event times, in seconds.
    pub event_tol: f64,
    /// The most steps, accepted and rejected, the adaptive and stiff methods may take (default
    /// [`DEFAULT_MAX_STEPS`]); more fail with [`SolveError::StepBudget`]. A fixed-step run whose
    /// grid from `t_start` to `t_end` has more steps is refused before it starts
    /// ([`SolveError::FixedStepBudget`]).
    pub max_steps: u64,
}

impl Settings {
    pub fn new(method: Method, t_end: f64, record_interval: f64) -> Settings {
        Settings {
            method,
            t_start: 0.0,
            t_end,
            record_interval,
            event_tol: DEFAULT_EVENT_TOL,
            max_steps: DEFAULT_MAX_STEPS,
        }
    }

    /// Checks the settings; the message says which setting is wrong and why.
    pub fn check(&self) -> Result<(), SolveError> {
        let positive = |what: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(SolveError::NotPositiveSeconds { what, value })
            }
        };
        if !self.t_start.is_finite() {
            return Err(SolveError::StartNotFinite(self.t_start));
        }
        if !(self.t_end.is_finite() && self.t_end > self.t_start) {
            return Err(SolveError::EndNotAfterStart { t_start: self.t_start, t_end: self.t_end });
        }
        positive("the recording interval", self.record_interval)?;
        positive("the event time tolerance", self.event_tol)?;
        if self.max_steps == 0 {
            return Err(SolveError::MaxSteps);
        }
        match &self.method {
            Method::Rk4 { step } => positive("the RK4 step", *step)?,
            Method::Verlet { step } => positive("the Verlet step", *step)?,
            Method::Adaptive(a) | Method::Rodas(a) => {
                if !(a.rtol.is_finite() && a.rtol >= 0.0) {
                    return Err(SolveError::Rtol(a.rtol));
                }
                if !(a.atol.is_finite() && a.atol >= 0.0) {
                    return Err(SolveError::Atol(a.atol));
                }
                // With both zero a state that is zero has no error weight at all.
                if a.rtol == 0.0 && a.atol == 0.0 {
                    return Err(SolveError::BothTolerancesZero);
                }
                if let Some((k, &v)) =
                    a.nominal.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v > 0.0))
                {
                    return Err(SolveError::Nominal { index: k, value: v });
                }
                if a.max_step.is_nan() || a.max_step <= 0.0 {
                    return Err(SolveError::MaxStep(a.max_step));
                }
                if let Some(h) = a.initial_step {
                    positive("the initial step", h)?;
                }
            }
        }
        Ok(())
    }
}

/// Work counters of a run.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Right-hand side evaluations.
    pub rhs_evals: u64,
    /// Steps whose result was kept.
    pub steps: u64,
    /// Steps thrown away: for the adaptive method those that failed the error test, for RK4 those
    /// redone up to an event inside them.
    pub rejected: u64,
    /// Events applied.
    pub events: u64,
    /// Jacobian evaluations (the stiff method only).
    pub jac_evals: u64,
    /// LU factorisations of the iteration matrix (the stiff method only).
    pub lu_factorisations: u64,
}

/// One applied event.
#[derive(Clone, Debug, PartialEq)]
pub struct EventRecord {
    pub time: f64,
    pub index: usize,
    /// What the system said changed, or `event K` when it said nothing.
    pub description: String,
}

/// The end of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    pub stats: Stats,
    pub events: Vec<EventRecord>,
    /// The states that limited the step (adaptive and stiff methods): for each state, how many of
    /// the run's error tests it led, i.e. had the largest weighted error; the states that led at
    /// least one test, most first (ties by state index). Empty for RK4 and Verlet, which have no error test.
    pub step_limiters: Vec<StepLimiter>,
    /// The final time (`t_end`) and state.
    pub t: f64,
    pub x: Vec<f64>,
    /// The step the fixed-step methods took (Verlet's may be below the one asked for, see
    /// [`Method::Verlet`]); `None` for the adaptive and stiff methods.
    pub fixed_step: Option<f64>,
    /// The fixed-step methods' stability bound at the start, from the Jacobian: Verlet's `2/omega`
    /// (see [`Method::Verlet`]), RK4's `2.785/rho` (see [`Method::Rk4`]); `None` for the adaptive
    /// and stiff methods, and when the Jacobian gave no finite bound.
    pub stability_bound: Option<f64>,
    /// Verlet's stiff states at the end of the run, `(state, D)` with `D` the most negative
    /// diagonal entry of the Jacobian seen for the state: the states it integrated by its linearly
    /// implicit trapezoidal rule (`verlet_step`; [`VERLET_STIFF`]). Empty for the other methods.
    pub stiff_states: Vec<(usize, f64)>,
    /// What the run did not refuse but should be looked at (an RK4 step near its stability bound),
    /// once each.
    pub warnings: Vec<SolveWarning>,
}

/// A state that led error tests: the one whose weighted local error `e / (atol + rtol |x|)` was the
/// largest of all states in `tests` of the run's error tests (accepted and rejected steps).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StepLimiter {
    pub state: usize,
    pub tests: u64,
}

/// Called with the system, the time, the state and the inputs at every recording time.
pub type Recorder<'a> = dyn FnMut(&dyn System, f64, &[f64], &[f64]) + 'a;
/// Called like a [`Recorder`] at the end of every accepted step (inputs from the left) and at every
/// located event, before and after it is applied: what the true extremes of the signals are
/// tracked from ([`crate::solve::integrate_observed`]).
pub type Observer<'a> = dyn FnMut(&dyn System, f64, &[f64], &[f64]) + 'a;

/// A finding that does not stop a run but goes into its summary.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum SolveWarning {
    /// The RK4 step `h` is above [`RK4_WARN`] times (but not above [`RK4_REFUSE`] times) its
    /// stability bound, the largest ratio seen at time `t`.
    #[error(
        "the RK4 step {h} s is {ratio:.2} of its stability bound {bound:.4e} s ({limit}/rho, rho = {rho:.4e} 1/s the spectral radius of the Jacobian at t = {t} s): the fastest mode is off by 5-20 % a step, harmless for a stiff damped mode, wrong for one that carries physics; a step of {suggested} s or less resolves it", ratio = .h / .bound, limit = RK4_REAL_LIMIT
    )]
    Rk4NearBound { h: f64, bound: f64, rho: f64, t: f64, suggested: f64 },
}
/// Called with the fraction of the time span done, from 0 to 1.
pub type Progress<'a> = dyn FnMut(f64) + 'a;
