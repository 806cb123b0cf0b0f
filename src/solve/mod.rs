//! Time integration of a [`System`] under input [`Inputs`], with events and recording.
//!
//! Four methods are offered:
//!
//! - [`Method::Rk4`]: the classical fourth-order Runge-Kutta method with a fixed step, the method
//!   of the thesis (default step [`DEFAULT_RK4_STEP`]), checked against the stability bound from
//!   the spectral radius of the Jacobian (`spectral.rs`). Steps lie on the grid `t_start + k h`; a grid
//!   point within `1e-6 h` of an input breakpoint is moved onto it, and the last step is shortened
//!   to end at `t_end` exactly. Event functions are checked at the end of every step; when one has
//!   crossed, the crossing is located by bisection on the Hermite cubic through the step's end
//!   points and derivatives, the step is redone up to the event time with RK4, the event is applied,
//!   and integration continues to the next grid point, so that the grid is kept.
//! - [`Method::Verlet`]: velocity Verlet with a fixed step, second order, one right-hand side per
//!   step. States whose derivative is another state (`der(x[i]) = v[i]`: positions and angles) are
//!   advanced by the Taylor step `x + h v + h^2/2 v'`; every other state by the trapezoidal rule on
//!   an Euler predictor, whose end-point derivative is the next step's first (see `verlet_step` in `verlet.rs`).
//!   For a position-dependent force this is exactly Störmer-Verlet, stable while `h omega < 2` for
//!   the fastest mode `omega` (RK4: `h omega < 2.83` at four right-hand sides a step), so on a stiff
//!   but undamped oscillating chain it takes about three times fewer right-hand sides than RK4 per
//!   simulated second at its stability limit. The step is capped at a fraction of the stability
//!   bound estimated from the Jacobian at the start. Grid, breakpoints and recording are RK4's;
//!   event crossings are located by bisection with shortened Verlet steps.
//! - [`Method::Adaptive`]: Dormand and Prince's embedded 5(4) pair with PI step-size control, the
//!   first-same-as-last property and Hairer's fourth-order dense output (as in `DOPRI5`). Steps end
//!   at input breakpoints and at `t_end` exactly. Event crossings are located on the dense output by
//!   the Illinois variant of regula falsi, and applied at the located time.
//! - [`Method::Rodas`]: the L-stable Rosenbrock method RODAS (order 4, embedded order 3) for stiff
//!   systems, using the model's sparse Jacobian; see `rodas.rs`. Steps, breakpoints, events
//!   and recording follow the adaptive method's rules.
//!
//! On a step `[t0, t1]` the inputs are evaluated from the right at every stage except those at
//! `t1`, which take the limit from below (see [`schedule`]); a step that ends at a jump of an
//! input therefore never sees the value after the jump.
//!
//! An event `k` fires when `g_k` goes from below zero to zero or above between two step ends. It is
//! applied at the located time `t*`, the first time (within [`Settings::event_tol`]) where `g_k` is
//! at or above zero. Several events that have crossed at `t*` are applied in index order. An event
//! that was just applied does not fire again until its function has been below zero once more.
//!
//! The recorder is called at `t_start + j * interval` for every `j` with that time not after
//! `t_end`, and at `t_end`; states between step ends come from the dense output (adaptive) or the
//! Hermite cubic of the step (RK4, only when the interval is not a multiple of the step).

// Index loops over several state vectors at once read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]
//!
//! Layout: [`settings`] holds what a run is asked for and what it reports; `core` the state every
//! method shares (the system, the recorder, events, error norms); `fixed` the fixed-step driver
//! of `rk4` and `verlet`; `dopri5` and `rodas` the adaptive methods, the latter with the sparse LU
//! of [`sparse`]; [`schedule`] the input schedules. This folder may depend on [`crate::system`]
//! only.

mod core;
mod dopri5;
mod error;
mod fixed;
mod rk4;
mod rodas;
pub mod schedule;
pub mod settings;
pub mod sparse;
mod spectral;
mod verlet;

pub use error::SolveError;
pub use schedule::{Inputs, Schedule, Side};
pub use settings::{
    Adaptive, EventRecord, Method, Observer, Outcome, Progress, Recorder, Settings, SolveWarning, Stats,
    StepLimiter, DEFAULT_EVENT_TOL, DEFAULT_MAX_STEPS, DEFAULT_RK4_STEP, DEFAULT_VERLET_STEP, MAX_EVENTS,
    RK4_REAL_LIMIT, RK4_REFUSE, RK4_WARN, STALL_FRACTION, STALL_STEPS, VERLET_REFRESH, VERLET_SAFETY,
    VERLET_STIFF,
};
pub use spectral::round_down_125;

use self::core::{state_name, Clock, Core};
use self::fixed::{fixed, Fixed};
use self::rk4::Rk4Work;
use self::verlet::VerletWork;
use crate::system::System;

/// Integrates `system` from `x0` at `settings.t_start` to `settings.t_end`.
///
/// `inputs` must hold one schedule per input of the system. Errors say what was wrong with the
/// settings, or at what time and in which state the solution stopped being finite.
pub fn integrate(
    system: &mut dyn System,
    inputs: &Inputs,
    x0: &[f64],
    settings: &Settings,
    record: &mut Recorder<'_>,
    progress: &mut Progress<'_>,
) -> Result<Outcome, SolveError> {
    integrate_observed(system, inputs, x0, settings, record, None, progress)
}

/// [`integrate`], with `observe` called at the end of every accepted step and at every event
/// ([`Observer`]), for what must see more of the solution than the recorded samples (the true
/// extremes of the signals). The observer does not change the solution.
pub fn integrate_observed(
    system: &mut dyn System,
    inputs: &Inputs,
    x0: &[f64],
    settings: &Settings,
    record: &mut Recorder<'_>,
    observe: Option<&mut Observer<'_>>,
    progress: &mut Progress<'_>,
) -> Result<Outcome, SolveError> {
    integrate_at_times(system, inputs, x0, settings, record, observe, None, progress)
}

/// [`integrate_observed`], with `at`'s recorder called at each of its times as well (increasing,
/// inside `[t_start, t_end]`; [`SolveError::ExtraTimes`] otherwise), exactly like the recorder at
/// the regular recording times: on a step's end when the step ends there (within the method's
/// snapping tolerance), otherwise on the step's interpolant (the Hermite cubic of RK4 and Verlet,
/// the dense output of the adaptive methods), so that the solution is the same with and without
/// the extra times. A time that is also a regular recording time is handed to both recorders.
#[allow(clippy::too_many_arguments)]
pub fn integrate_at_times<'r>(
    system: &mut dyn System,
    inputs: &Inputs,
    x0: &[f64],
    settings: &Settings,
    record: &mut Recorder<'r>,
    observe: Option<&mut Observer<'_>>,
    at: Option<(&[f64], &mut Recorder<'r>)>,
    progress: &mut Progress<'_>,
) -> Result<Outcome, SolveError> {
    settings.check()?;
    if let Some((times, _)) = &at {
        let bad = times
            .iter()
            .enumerate()
            .find(|&(k, &t)| !(t >= settings.t_start && t <= settings.t_end) || (k > 0 && t <= times[k - 1]));
        if let Some((_, &t)) = bad {
            return Err(SolveError::ExtraTimes { t, t_start: settings.t_start, t_end: settings.t_end });
        }
    }
    let n_inputs = system.input_names().len();
    if inputs.len() != n_inputs {
        return Err(SolveError::InputCount {
            system: system.name().to_string(),
            inputs: n_inputs,
            schedules: inputs.len(),
        });
    }
    let n = system.n_states();
    if x0.len() != n {
        return Err(SolveError::StateCount {
            system: system.name().to_string(),
            states: n,
            values: x0.len(),
        });
    }
    if let Some(k) = x0.iter().position(|v| !v.is_finite()) {
        return Err(SolveError::InitialNotFinite { state: state_name(system, k), value: x0[k] });
    }
    let mut u0 = vec![0.0; n_inputs];
    inputs.eval(settings.t_start, Side::Right, &mut u0);
    system.init_events(settings.t_start, x0, &u0);
    let ne = system.n_events();
    let mut core = Core {
        sys: system,
        inputs,
        u: vec![0.0; n_inputs],
        stats: Stats::default(),
        log: Vec::new(),
        g_prev: vec![0.0; ne],
        g_new: vec![0.0; ne],
        g_tmp: vec![0.0; ne],
        fired: Vec::new(),
        clock: Clock::new(settings.t_start, settings.t_end, settings.record_interval),
        xr: vec![0.0; n],
        record,
        extra: at,
        extra_next: 0,
        observe,
        progress,
        last_progress: -1.0,
        t_start: settings.t_start,
        t_end: settings.t_end,
        event_tol: settings.event_tol,
        leads: if matches!(settings.method, Method::Rk4 { .. } | Method::Verlet { .. }) {
            Vec::new()
        } else {
            vec![0; n]
        },
        max_steps: settings.max_steps,
        stall_t0: settings.t_start,
        stall_steps: 0,
        non_finite: None,
    };
    let mut warnings = Vec::new();
    let (mut fixed_step, mut stability_bound) = (None, None);
    let mut stiff_states = Vec::new();
    let x = match &settings.method {
        Method::Rk4 { step } => {
            let mut w = Rk4Work::new(&core, *step);
            fixed_step = Some(*step);
            let x = fixed(&mut core, x0, *step, "the RK4 step", &mut Fixed::Rk4(&mut w), None)?;
            stability_bound = w.start_bound;
            warnings.extend(w.warning.take());
            x
        }
        Method::Verlet { step } => {
            let mut w = VerletWork::new(&mut core);
            let mut f0 = vec![0.0; n];
            let t0 = core.t_start;
            core.f(t0, Side::Right, x0, &mut f0);
            w.restart(&mut core, t0, x0, &f0);
            let bound = w.stability_bound();
            // A zero mass makes omega infinite and the bound 0; a Jacobian that is not a number
            // makes it NaN, which `min` would ignore.
            if bound.is_nan() || bound <= 0.0 {
                return Err(SolveError::VerletBound {
                    safety: VERLET_SAFETY,
                    bound,
                    omega2: w.omega2(),
                    t: t0,
                });
            }
            let h = step.min(VERLET_SAFETY * bound);
            w.set_step(h);
            (fixed_step, stability_bound) = (Some(h), Some(bound).filter(|b| b.is_finite()));
            let x = fixed(&mut core, x0, h, "the Verlet step", &mut Fixed::Verlet(&mut w), Some(f0))?;
            stiff_states = w.stiff_states().to_vec();
            x
        }
        Method::Adaptive(a) => dopri5::dopri(&mut core, x0, a)?,
        Method::Rodas(a) => rodas::rodas(&mut core, x0, a)?,
    };
    (core.progress)(1.0);
    let mut step_limiters: Vec<StepLimiter> = core
        .leads
        .iter()
        .enumerate()
        .filter(|(_, &c)| c > 0)
        .map(|(state, &tests)| StepLimiter { state, tests })
        .collect();
    step_limiters.sort_by(|a, b| b.tests.cmp(&a.tests).then(a.state.cmp(&b.state)));
    Ok(Outcome {
        stats: core.stats,
        events: core.log,
        step_limiters,
        t: settings.t_end,
        x,
        fixed_step,
        stability_bound,
        stiff_states,
        warnings,
    })
}
