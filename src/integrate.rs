//! Time integration of a [`System`] under input [`Inputs`], with events and recording.
//!
//! Four methods are offered:
//!
//! - [`Method::Rk4`]: the classical fourth-order Runge-Kutta method with a fixed step, the method
//!   of the thesis (default step [`DEFAULT_RK4_STEP`]). Steps lie on the grid `t_start + k h`; a grid
//!   point within `1e-6 h` of an input breakpoint is moved onto it, and the last step is shortened
//!   to end at `t_end` exactly. Event functions are checked at the end of every step; when one has
//!   crossed, the crossing is located by bisection on the Hermite cubic through the step's end
//!   points and derivatives, the step is redone up to the event time with RK4, the event is applied,
//!   and integration continues to the next grid point, so that the grid is kept.
//! - [`Method::Verlet`]: velocity Verlet with a fixed step, second order, one right-hand side per
//!   step. States whose derivative is another state (`der(x[i]) = v[i]`: positions and angles) are
//!   advanced by the Taylor step `x + h v + h^2/2 v'`; every other state by the trapezoidal rule on
//!   an Euler predictor, whose end-point derivative is the next step's first (see [`verlet_step`]).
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
//!   systems, using the model's sparse Jacobian; see [`crate::stiff`]. Steps, breakpoints, events
//!   and recording follow the adaptive method's rules.
//!
//! On a step `[t0, t1]` the inputs are evaluated from the right at every stage except those at
//! `t1`, which take the limit from below (see [`crate::schedule`]); a step that ends at a jump of an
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

use crate::schedule::{Inputs, Side};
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
/// The default precision of located event times, in seconds.
pub const DEFAULT_EVENT_TOL: f64 = 1e-9;
/// The most events one run may apply; more means that the model's events chatter.
pub const MAX_EVENTS: u64 = 1_000_000;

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
}

impl Default for Adaptive {
    fn default() -> Self {
        Adaptive { rtol: 1e-6, atol: 1e-8, max_step: f64::INFINITY, initial_step: None }
    }
}

/// An integration method with its settings.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// Classical Runge-Kutta 4 with a fixed step in seconds.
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
    /// The stiff Rosenbrock method RODAS 4(3) with error control ([`crate::stiff`]); the settings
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
}

impl Settings {
    pub fn new(method: Method, t_end: f64, record_interval: f64) -> Settings {
        Settings { method, t_start: 0.0, t_end, record_interval, event_tol: DEFAULT_EVENT_TOL }
    }

    /// Checks the settings; the message says which setting is wrong and why.
    pub fn check(&self) -> Result<(), String> {
        let positive = |what: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{what} must be a positive number of seconds, not {v}"))
            }
        };
        if !self.t_start.is_finite() {
            return Err(format!("the start time must be finite, not {}", self.t_start));
        }
        if !(self.t_end.is_finite() && self.t_end > self.t_start) {
            return Err(format!(
                "the end time must be after the start time {} s, not {}",
                self.t_start, self.t_end
            ));
        }
        positive("the recording interval", self.record_interval)?;
        positive("the event time tolerance", self.event_tol)?;
        match &self.method {
            Method::Rk4 { step } => positive("the RK4 step", *step)?,
            Method::Verlet { step } => positive("the Verlet step", *step)?,
            Method::Adaptive(a) | Method::Rodas(a) => {
                if !(a.rtol.is_finite() && a.rtol > 0.0) {
                    return Err(format!("rtol must be a positive number, not {}", a.rtol));
                }
                if !(a.atol.is_finite() && a.atol >= 0.0) {
                    return Err(format!("atol must be zero or a positive number, not {}", a.atol));
                }
                if a.max_step.is_nan() || a.max_step <= 0.0 {
                    return Err(format!("max_step must be a positive number of seconds, not {}", a.max_step));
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
    /// Verlet's stability bound `2/omega` at the start, from the Jacobian (see [`Method::Verlet`]).
    pub stability_bound: Option<f64>,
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
/// Called with the fraction of the time span done, from 0 to 1.
pub type Progress<'a> = dyn FnMut(f64) + 'a;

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
) -> Result<Outcome, String> {
    settings.check()?;
    let n_inputs = system.input_names().len();
    if inputs.len() != n_inputs {
        return Err(format!(
            "`{}` has {n_inputs} inputs but {} schedules were given",
            system.name(),
            inputs.len()
        ));
    }
    let n = system.n_states();
    if x0.len() != n {
        return Err(format!(
            "`{}` has {n} states but the initial state has {} values",
            system.name(),
            x0.len()
        ));
    }
    if let Some(k) = x0.iter().position(|v| !v.is_finite()) {
        return Err(format!("the initial value of state `{}` is {}", state_name(system, k), x0[k]));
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
    };
    let (mut fixed_step, mut stability_bound) = (None, None);
    let x = match &settings.method {
        Method::Rk4 { step } => {
            let mut w = Rk4Work { k2: vec![0.0; n], k3: vec![0.0; n], k4: vec![0.0; n], tmp: vec![0.0; n] };
            fixed_step = Some(*step);
            fixed(&mut core, x0, *step, &mut Fixed::Rk4(&mut w), None)?
        }
        Method::Verlet { step } => {
            let mut w = VerletWork::new(&mut core);
            let mut f0 = vec![0.0; n];
            let t0 = core.t_start;
            core.f(t0, Side::Right, x0, &mut f0);
            w.restart(&mut core, t0, x0, &f0);
            let bound = w.stability_bound();
            let h = step.min(VERLET_SAFETY * bound);
            (fixed_step, stability_bound) = (Some(h), Some(bound).filter(|b| b.is_finite()));
            fixed(&mut core, x0, h, &mut Fixed::Verlet(&mut w), Some(f0))?
        }
        Method::Adaptive(a) => dopri(&mut core, x0, a)?,
        Method::Rodas(a) => crate::stiff::rodas(&mut core, x0, a)?,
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
    })
}

fn state_name(sys: &dyn System, k: usize) -> String {
    sys.state_names().get(k).cloned().unwrap_or_else(|| format!("#{}", k + 1))
}

/// The recording times: `t_start + j * interval` up to `t_end`, and `t_end`.
pub(crate) struct Clock {
    t_start: f64,
    t_end: f64,
    interval: f64,
    j: u64,
    n_regular: u64,
    extra_end: bool,
    done: bool,
}

impl Clock {
    fn new(t_start: f64, t_end: f64, interval: f64) -> Clock {
        let span = t_end - t_start;
        let n_regular = ((span / interval) * (1.0 + 1e-12)).floor() as u64;
        let last = t_start + n_regular as f64 * interval;
        let extra_end = t_end - last > 1e-9 * interval;
        Clock { t_start, t_end, interval, j: 0, n_regular, extra_end, done: false }
    }

    /// The next recording time, if any is left.
    fn next(&self) -> Option<f64> {
        if self.done {
            None
        } else if self.j <= self.n_regular {
            // Rounded to 12 significant digits, so that 3 * 0.1 is recorded as 0.3.
            let t = self.t_start + self.j as f64 * self.interval;
            let t = format!("{t:.11e}").parse::<f64>().unwrap_or(t);
            Some(t.min(self.t_end))
        } else {
            Some(self.t_end)
        }
    }

    fn advance(&mut self) {
        if self.j < self.n_regular || (self.j == self.n_regular && self.extra_end) {
            self.j += 1;
        } else {
            self.done = true;
        }
    }
}

/// Which event-value buffer to fill.
#[derive(Clone, Copy)]
pub(crate) enum G {
    Prev,
    New,
    Tmp,
}

/// State shared by both methods: the system, the counters, the event buffers and the recorder.
pub(crate) struct Core<'a, 'r, 'p> {
    pub(crate) sys: &'a mut dyn System,
    pub(crate) inputs: &'a Inputs,
    pub(crate) u: Vec<f64>,
    pub(crate) stats: Stats,
    pub(crate) log: Vec<EventRecord>,
    pub(crate) g_prev: Vec<f64>,
    pub(crate) g_new: Vec<f64>,
    pub(crate) g_tmp: Vec<f64>,
    pub(crate) fired: Vec<usize>,
    pub(crate) clock: Clock,
    pub(crate) xr: Vec<f64>,
    pub(crate) record: &'a mut Recorder<'r>,
    pub(crate) progress: &'a mut Progress<'p>,
    pub(crate) last_progress: f64,
    pub(crate) t_start: f64,
    pub(crate) t_end: f64,
    pub(crate) event_tol: f64,
    /// Per state, the error tests it led ([`Outcome::step_limiters`]); empty for RK4 and Verlet.
    pub(crate) leads: Vec<u64>,
}

impl Core<'_, '_, '_> {
    pub(crate) fn f(&mut self, t: f64, side: Side, x: &[f64], dx: &mut [f64]) {
        self.inputs.eval(t, side, &mut self.u);
        self.sys.rhs(t, x, &self.u, dx);
        self.stats.rhs_evals += 1;
    }

    pub(crate) fn g(&mut self, which: G, t: f64, side: Side, x: &[f64]) {
        if self.g_prev.is_empty() {
            return;
        }
        self.inputs.eval(t, side, &mut self.u);
        let out = match which {
            G::Prev => &mut self.g_prev,
            G::New => &mut self.g_new,
            G::Tmp => &mut self.g_tmp,
        };
        self.sys.event_values(t, x, &self.u, out);
    }

    /// Collects the events whose functions crossed from `g_prev` to `g_new`; true if any did.
    pub(crate) fn detect(&mut self) -> bool {
        self.fired.clear();
        for k in 0..self.g_prev.len() {
            if self.g_prev[k] < 0.0 && self.g_new[k] >= 0.0 {
                self.fired.push(k);
            }
        }
        !self.fired.is_empty()
    }

    /// True when a recording time lies before `t1 - tol`, so that the step must be interpolated.
    fn needs_interp(&self, t1: f64, tol: f64) -> bool {
        self.clock.next().is_some_and(|tr| tr < t1 - tol)
    }

    /// Records every pending time up to `t1 + tol`: at `t1` itself from `x1`, before it from `interp`.
    pub(crate) fn record_until(
        &mut self,
        t1: f64,
        x1: &[f64],
        tol: f64,
        interp: &mut dyn FnMut(f64, &mut [f64]),
    ) {
        while let Some(tr) = self.clock.next() {
            if tr > t1 + tol {
                break;
            }
            self.inputs.eval(tr, Side::Right, &mut self.u);
            if (tr - t1).abs() <= tol {
                (self.record)(&*self.sys, tr, x1, &self.u);
            } else {
                interp(tr, &mut self.xr);
                (self.record)(&*self.sys, tr, &self.xr, &self.u);
            }
            self.clock.advance();
        }
    }

    pub(crate) fn report(&mut self, t: f64) {
        let frac = ((t - self.t_start) / (self.t_end - self.t_start)).clamp(0.0, 1.0);
        if frac >= self.last_progress + 1e-3 {
            self.last_progress = frac;
            (self.progress)(frac);
        }
    }

    pub(crate) fn check_finite(&self, t: f64, x: &[f64]) -> Result<(), String> {
        // An OR over the exponent bits of every state (a loop that vectorises, unlike a search
        // that stops at the first hit); the search runs only when something is not finite.
        let exp = 0x7ff0_0000_0000_0000u64;
        if x.iter().fold(0u64, |acc, v| acc | u64::from(v.to_bits() & exp == exp)) == 0 {
            return Ok(());
        }
        match x.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(k) => Err(format!(
                "the state `{}` became {} at t = {t} s: the model diverges or the step is too large for it",
                state_name(&*self.sys, k),
                x[k]
            )),
        }
    }

    /// Applies the events located at `t_star` with state `x`: `primary` always, and the other fired
    /// events whose functions are at or above zero there. Then the event values after the change
    /// become the reference for the next crossing; `scale` holds each event function's variation
    /// over the step, to tell a value just below zero by round-off from a real reset.
    pub(crate) fn apply_events(
        &mut self,
        t_star: f64,
        x: &[f64],
        primary: usize,
        scale: &[f64],
    ) -> Result<(), String> {
        if self.stats.events >= MAX_EVENTS {
            return Err(format!(
                "more than {MAX_EVENTS} events by t = {t_star} s (the last: {}): the model's events chatter",
                self.log.last().map_or(String::new(), |e| e.description.clone())
            ));
        }
        self.g(G::Tmp, t_star, Side::Right, x);
        let applied: Vec<usize> =
            self.fired.iter().copied().filter(|&k| k == primary || self.g_tmp[k] >= 0.0).collect();
        self.inputs.eval(t_star, Side::Right, &mut self.u);
        for &k in &applied {
            let said = self.sys.apply_event(k, t_star, x, &self.u);
            let description = if said.is_empty() { format!("event {k}") } else { said };
            self.log.push(EventRecord { time: t_star, index: k, description });
            self.stats.events += 1;
        }
        self.g(G::Prev, t_star, Side::Right, x);
        for &k in &applied {
            let g = self.g_prev[k];
            if g < 0.0 && g > -1e-9 * scale[k] {
                self.g_prev[k] = 0.0;
            }
        }
        Ok(())
    }

    /// Each fired event function's variation between `g_prev` and `g_new`.
    pub(crate) fn scales(&self) -> Vec<f64> {
        self.g_prev
            .iter()
            .zip(&self.g_new)
            .map(|(a, b)| a.abs().max(b.abs()).max(f64::MIN_POSITIVE))
            .collect()
    }
}

/// One classical RK4 step from `(t0, x0)` with derivative `k1` over `h`, into `x1`.
#[allow(clippy::too_many_arguments)]
fn rk4_step(core: &mut Core, t0: f64, x0: &[f64], k1: &[f64], h: f64, w: &mut Rk4Work, x1: &mut [f64]) {
    let n = x0.len();
    let th = t0 + 0.5 * h;
    for i in 0..n {
        w.tmp[i] = x0[i] + 0.5 * h * k1[i];
    }
    core.f(th, Side::Right, &w.tmp, &mut w.k2);
    for i in 0..n {
        w.tmp[i] = x0[i] + 0.5 * h * w.k2[i];
    }
    core.f(th, Side::Right, &w.tmp, &mut w.k3);
    for i in 0..n {
        w.tmp[i] = x0[i] + h * w.k3[i];
    }
    core.f(t0 + h, Side::Left, &w.tmp, &mut w.k4);
    for i in 0..n {
        x1[i] = x0[i] + h / 6.0 * (k1[i] + 2.0 * w.k2[i] + 2.0 * w.k3[i] + w.k4[i]);
    }
}

struct Rk4Work {
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    tmp: Vec<f64>,
}

/// The Hermite cubic through `(t0, x0, f0)` and `(t1, x1, f1)` at `t`.
#[allow(clippy::too_many_arguments)]
fn hermite(t0: f64, x0: &[f64], f0: &[f64], t1: f64, x1: &[f64], f1: &[f64], t: f64, out: &mut [f64]) {
    let h = t1 - t0;
    let s = if h > 0.0 { (t - t0) / h } else { 1.0 };
    let s2 = s * s;
    let s3 = s2 * s;
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    for i in 0..out.len() {
        out[i] = h00 * x0[i] + h10 * h * f0[i] + h01 * x1[i] + h11 * h * f1[i];
    }
}

/// A fixed-step method: its step and its work space.
enum Fixed<'w> {
    Rk4(&'w mut Rk4Work),
    Verlet(&'w mut VerletWork),
}

impl Fixed<'_> {
    /// True when event crossings are located by shortened steps rather than on the Hermite cubic.
    fn locates_by_steps(&self) -> bool {
        matches!(self, Fixed::Verlet(_))
    }

    /// Called with the exact derivative `f` at `(t, x)` whenever the driver (re)starts from it.
    fn restart(&mut self, core: &mut Core, t: f64, x: &[f64], f: &[f64]) {
        if let Fixed::Verlet(w) = self {
            w.restart(core, t, x, f);
        }
    }

    /// One step from `(t0, x0)` with derivative `k1` over `h`, into `x1`. True when the step has
    /// left the derivative to take at its end in `f1` (Verlet's, by construction), false when it
    /// has not touched `f1` (RK4).
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        core: &mut Core,
        t0: f64,
        x0: &[f64],
        k1: &[f64],
        h: f64,
        x1: &mut [f64],
        f1: &mut [f64],
    ) -> Result<bool, String> {
        match self {
            Fixed::Rk4(w) => {
                rk4_step(core, t0, x0, k1, h, w, x1);
                Ok(false)
            }
            Fixed::Verlet(w) => {
                verlet_step(core, t0, x0, k1, h, w, x1, f1)?;
                Ok(true)
            }
        }
    }
}

/// The kinematic pairs of a system for [`Method::Verlet`], kept as runs of consecutive states so
/// that the step's loops run over slices.
pub(crate) struct VerletWork {
    /// `(q, p, k)` from the Jacobian pattern: the derivative of state `q` reads state `p` only, and
    /// `k` is that entry's place in the Jacobian's values.
    candidates: Vec<(usize, usize, usize)>,
    /// The Jacobian's CSR pattern and its values, evaluated at every restart.
    row_ptr: Vec<usize>,
    cols: Vec<usize>,
    jac: Vec<f64>,
    /// `omega^2` bounded from above at the last restart: over the velocities, the largest sum of
    /// the magnitudes of their derivatives' entries in the position columns (Gershgorin).
    omega2: f64,
    /// The candidates whose derivative is their state exactly, as runs `(q0, p0, len)`: the
    /// derivative of state `q0 + j` is state `p0 + j` for `j < len`.
    runs: Vec<(usize, usize, usize)>,
    /// The ranges `[start, end)` of the other states.
    others: Vec<(usize, usize)>,
}

impl VerletWork {
    /// Takes the states whose Jacobian row (the generated pattern) has one column, another state's.
    fn new(core: &mut Core) -> VerletWork {
        let n = core.sys.n_states();
        let (row_ptr, cols) = core.sys.jacobian_pattern();
        let mut candidates = Vec::new();
        for q in 0..n.min(row_ptr.len().saturating_sub(1)) {
            if row_ptr[q + 1] - row_ptr[q] == 1 && cols[row_ptr[q]] != q {
                candidates.push((q, cols[row_ptr[q]], row_ptr[q]));
            }
        }
        let jac = vec![0.0; cols.len()];
        VerletWork { candidates, row_ptr, cols, jac, omega2: 0.0, runs: Vec::new(), others: vec![(0, n)] }
    }

    /// The stability limit `2/omega` of the step at the last restart (infinite with no pairs).
    fn stability_bound(&self) -> f64 {
        2.0 / self.omega2.sqrt()
    }

    /// Decides the kinematic pairs at a (re)start from `(t, x)` with its exact derivative `f`: the
    /// candidates whose Jacobian entry is exactly 1 there and whose derivative equals their state,
    /// to the bit (the Jacobian tells `der(q) = p` from `der(q) = p/N` at rest, where both are 0).
    /// Every step checks the equality again ([`verlet_step`]), so a derivative that matched only
    /// here (say `der(q) = p*u` with an input `u` that is 1 now) stops the run with an error instead
    /// of being integrated wrongly; an event or an input jump that changes the derivative (a body
    /// that lands and stops) is followed by a restart, and so by a new decision.
    fn restart(&mut self, core: &mut Core, t: f64, x: &[f64], f: &[f64]) {
        let n = x.len();
        let mut is_position = vec![false; n];
        self.runs.clear();
        if !self.candidates.is_empty() {
            core.inputs.eval(t, Side::Right, &mut core.u);
            core.sys.jacobian(t, x, &core.u, &mut self.jac);
            core.stats.jac_evals += 1;
        }
        for &(q, p, k) in &self.candidates {
            if self.jac[k] != 1.0 || f[q].to_bits() != x[p].to_bits() {
                continue;
            }
            is_position[q] = true;
            match self.runs.last_mut() {
                Some((q0, p0, len)) if *q0 + *len == q && *p0 + *len == p => *len += 1,
                _ => self.runs.push((q, p, 1)),
            }
        }
        // The other states are the gaps between the runs (the runs come in increasing `q`).
        self.others.clear();
        let mut start = 0;
        for &(q0, _, len) in &self.runs {
            if q0 > start {
                self.others.push((start, q0));
            }
            start = q0 + len;
        }
        if start < n {
            self.others.push((start, n));
        }
        // Gershgorin: every eigenvalue of the acceleration's position block lies within the
        // largest absolute row sum, so `omega^2` of the fastest undamped mode is at most that.
        self.omega2 = 0.0;
        for &(_, p0, len) in &self.runs {
            for p in p0..p0 + len {
                let r: f64 = (self.row_ptr[p]..self.row_ptr[p + 1])
                    .filter(|&k| is_position[self.cols[k]])
                    .map(|k| self.jac[k].abs())
                    .sum();
                self.omega2 = self.omega2.max(r);
            }
        }
    }
}

/// One velocity Verlet step from `(t0, x0)` with derivative `k1` over `h`, into `x1`, leaving in
/// `f1` the derivative the step evaluated at its end.
///
/// A position `q` with velocity `p` (`q' = p`) takes the Taylor step `q1 = q0 + h p0 + h^2/2 k1_p`.
/// Every other state `s` (velocities included) is predicted by Euler, `s~ = s0 + h k1_s`; the
/// right-hand side is evaluated once, at `(t0 + h, q1, s~)`, into `f1`, and `s1 = s0 + h/2 (k1_s +
/// f1_s)`. When the acceleration depends on the positions only, this is Störmer-Verlet exactly
/// (`p1 = p0 + h/2 (a(q0) + a(q1))`); a velocity-dependent force (damping, friction) is taken at the
/// predicted velocity, which keeps the order two. The next step takes `f1` as its `k1`: it differs
/// from the derivative at `x1` by `O(h^2)` in the non-position states, which keeps the order too
/// and saves the second right-hand side of Heun's method (the driver restarts from `f(x1)` after
/// events and input jumps).
///
/// Stability: an undamped mode of angular frequency `omega` needs `h omega < 2`; a velocity
/// damping rate `gamma` (say the slope of a regularised friction) lowers that bound (at `h gamma =
/// 0.44` to about `h omega < 1.5`), and a decaying state alone needs `h gamma < 1` (the predictor's
/// derivative is reused, half of Heun's interval).
#[allow(clippy::too_many_arguments)]
fn verlet_step(
    core: &mut Core,
    t0: f64,
    x0: &[f64],
    k1: &[f64],
    h: f64,
    w: &VerletWork,
    x1: &mut [f64],
    f1: &mut [f64],
) -> Result<(), String> {
    for &(a, b) in &w.others {
        for i in a..b {
            x1[i] = x0[i] + h * k1[i];
        }
    }
    let h2 = 0.5 * h * h;
    for &(q0, p0, len) in &w.runs {
        let (q, qx, p, pk) = (&mut x1[q0..q0 + len], &x0[q0..q0 + len], &x0[p0..p0 + len], &k1[p0..p0 + len]);
        for j in 0..len {
            q[j] = qx[j] + h * p[j] + h2 * pk[j];
        }
    }
    let t1 = t0 + h;
    core.f(t1, Side::Left, x1, f1);
    for &(q0, p0, len) in &w.runs {
        // Bitwise equality over the run as one OR of XORs (vectorised); the search only on a miss.
        let (fq, xp) = (&f1[q0..q0 + len], &x1[p0..p0 + len]);
        if fq.iter().zip(xp).fold(0u64, |acc, (a, b)| acc | (a.to_bits() ^ b.to_bits())) == 0 {
            continue;
        }
        if let Some(j) = (0..len).find(|&j| f1[q0 + j].to_bits() != x1[p0 + j].to_bits()) {
            return Err(format!(
                "at t = {t1} s the derivative of `{}` is {} but `{}` is {}: the verlet method needs a state whose derivative is another state to stay so between events (it was at the last start); use another method",
                state_name(&*core.sys, q0 + j),
                f1[q0 + j],
                state_name(&*core.sys, p0 + j),
                x1[p0 + j]
            ));
        }
    }
    let hh = 0.5 * h;
    for &(a, b) in &w.others {
        for i in a..b {
            x1[i] = x0[i] + hh * (k1[i] + f1[i]);
        }
    }
    Ok(())
}

/// The fixed-step driver of RK4 and Verlet: the grid, breakpoints, events and recording. `f0`,
/// when given, is the derivative at the start, already evaluated (and the stepper restarted on it).
fn fixed(
    core: &mut Core,
    x0: &[f64],
    h: f64,
    stepper: &mut Fixed,
    f0: Option<Vec<f64>>,
) -> Result<Vec<f64>, String> {
    let n = x0.len();
    let (t_start, t_end) = (core.t_start, core.t_end);
    let n_steps = (((t_end - t_start) / h) - 1e-9).ceil().max(1.0) as u64;
    let snap_tol = 1e-6 * h;
    let breakpoints: Vec<f64> = core.inputs.breakpoints().to_vec();
    // Grid point `k`, moved onto a breakpoint within `snap_tol`; the last one is `t_end`.
    let grid = |k: u64| -> f64 {
        if k >= n_steps {
            return t_end;
        }
        let t = t_start + k as f64 * h;
        let b = breakpoints.partition_point(|&b| b < t - snap_tol);
        match breakpoints.get(b) {
            Some(&bt) if (bt - t).abs() <= snap_tol => bt,
            _ => t,
        }
    };
    let mut t = t_start;
    let mut x = x0.to_vec();
    let mut x1 = vec![0.0; n];
    let mut have_k1 = f0.is_some();
    let mut k1 = f0.unwrap_or_else(|| vec![0.0; n]);
    let mut f1 = vec![0.0; n];
    let mut fe = vec![0.0; n];
    let mut xe = vec![0.0; n];
    core.g(G::Prev, t, Side::Right, &x);
    core.record_until(t, &x, snap_tol, &mut |_, _| {});
    let mut k = 1u64;
    while k <= n_steps {
        let t1 = grid(k);
        if t1 <= t {
            k += 1;
            continue;
        }
        let step = t1 - t;
        if !have_k1 {
            core.f(t, Side::Right, &x, &mut k1);
            stepper.restart(core, t, &x, &k1);
        }
        let mut have_f1 = stepper.step(core, t, &x, &k1, step, &mut x1, &mut f1)?;
        core.check_finite(t1, &x1)?;
        core.g(G::New, t1, Side::Left, &x1);
        if core.detect() {
            // Locate the first crossing by bisection: RK4 on the step's Hermite cubic; Verlet by
            // its own shortened steps (one rhs each), so that the state it applies the event to is
            // one where the event function was seen at or above zero (its Hermite cubic, from a
            // derivative reused from the predictor, can disagree with its step by more than the
            // round-off margin of `apply_events`, and the event would fire twice).
            let by_steps = stepper.locates_by_steps();
            if !by_steps {
                // The Hermite cubic's end derivative.
                core.f(t1, Side::Left, &x1, &mut f1);
            }
            let scale = core.scales();
            let fired = core.fired.clone();
            let (mut lo, mut hi) = (t, t1);
            let mut primary = fired[0];
            while hi - lo > core.event_tol {
                let mid = 0.5 * (lo + hi);
                if by_steps {
                    stepper.step(core, t, &x, &k1, mid - t, &mut xe, &mut fe)?;
                } else {
                    hermite(t, &x, &k1, t1, &x1, &f1, mid, &mut xe);
                }
                core.g(G::Tmp, mid, Side::Right, &xe);
                match fired.iter().find(|&&e| core.g_tmp[e] >= 0.0) {
                    Some(&e) => {
                        hi = mid;
                        primary = e;
                    }
                    None => lo = mid,
                }
            }
            let t_star = hi;
            // Redo the step up to the event.
            core.stats.rejected += 1;
            let have_fe = stepper.step(core, t, &x, &k1, t_star - t, &mut xe, &mut fe)?;
            core.check_finite(t_star, &xe)?;
            core.stats.steps += 1;
            let tol = snap_tol.min(core.event_tol);
            if core.needs_interp(t_star, tol) {
                if !have_fe {
                    core.f(t_star, Side::Left, &xe, &mut fe);
                }
                let (xs, ks, xes, fes) = (&x, &k1, &xe, &fe);
                core.record_until(t_star, &xe, tol, &mut |tr, out| {
                    hermite(t, xs, ks, t_star, xes, fes, tr, out)
                });
            } else {
                core.record_until(t_star, &xe, tol, &mut |_, _| {});
            }
            core.apply_events(t_star, &xe, primary, &scale)?;
            std::mem::swap(&mut x, &mut xe);
            t = t_star;
            have_k1 = false;
            core.report(t);
            // The same grid point is the next target, so the grid is kept.
            continue;
        }
        core.stats.steps += 1;
        if core.needs_interp(t1, snap_tol) {
            if !have_f1 {
                core.f(t1, Side::Left, &x1, &mut f1);
                have_f1 = true;
            }
            let (xs, ks, x1s, f1s) = (&x, &k1, &x1, &f1);
            core.record_until(t1, &x1, snap_tol, &mut |tr, out| hermite(t, xs, ks, t1, x1s, f1s, tr, out));
        } else {
            core.record_until(t1, &x1, snap_tol, &mut |_, _| {});
        }
        std::mem::swap(&mut core.g_prev, &mut core.g_new);
        std::mem::swap(&mut x, &mut x1);
        // The derivative at the step's end is the next step's first stage unless an input jumps here.
        if have_f1 && !core.inputs.jumps_at(t1) {
            std::mem::swap(&mut k1, &mut f1);
            have_k1 = true;
        } else {
            have_k1 = false;
        }
        t = t1;
        k += 1;
        core.report(t);
    }
    // Any recording time left (only round-off can leave one) is taken at the end.
    core.record_until(f64::INFINITY, &x, f64::INFINITY, &mut |_, _| {});
    Ok(x)
}

// The Dormand-Prince 5(4) tableau, with the error coefficients e = b5 - b4 and Hairer's dense
// output coefficients (DOPRI5, contd5).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The dense output of one accepted step.
struct Dense {
    t0: f64,
    h: f64,
    r1: Vec<f64>,
    r2: Vec<f64>,
    r3: Vec<f64>,
    r4: Vec<f64>,
    r5: Vec<f64>,
}

impl Dense {
    fn eval(&self, t: f64, out: &mut [f64]) {
        let s = if self.h > 0.0 { (t - self.t0) / self.h } else { 1.0 };
        let s1 = 1.0 - s;
        for i in 0..out.len() {
            out[i] = self.r1[i] + s * (self.r2[i] + s1 * (self.r3[i] + s * (self.r4[i] + s1 * self.r5[i])));
        }
    }
}

/// The error test's norm [`err_norm`] of the local error estimate `v` for a step from `a` to `b`,
/// with the state whose weighted error is the largest counted in `leads` (nothing is counted when
/// `leads` is empty).
pub(crate) fn err_test(leads: &mut [u64], v: &[f64], a: &[f64], b: &[f64], rtol: f64, atol: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut sum = 0.0;
    let (mut lead, mut largest) = (0, -1.0);
    for (i, (e, (a, b))) in v.iter().zip(a.iter().zip(b)).enumerate() {
        let sc = atol + rtol * a.abs().max(b.abs());
        let r = if sc > 0.0 {
            e / sc
        } else if *e == 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
        let r2 = r * r;
        sum += r2;
        // A NaN weighted error fails the comparison and never leads.
        if r2 > largest {
            (lead, largest) = (i, r2);
        }
    }
    if let Some(c) = leads.get_mut(lead) {
        *c += 1;
    }
    (sum / v.len() as f64).sqrt()
}

/// The root-mean-square norm of `v` scaled by `atol + rtol * max(|a|, |b|)`.
pub(crate) fn err_norm(v: &[f64], a: &[f64], b: &[f64], rtol: f64, atol: f64) -> f64 {
    err_test(&mut [], v, a, b, rtol, atol)
}

fn dopri(core: &mut Core, x0: &[f64], opts: &Adaptive) -> Result<Vec<f64>, String> {
    let n = x0.len();
    let (t_start, t_end) = (core.t_start, core.t_end);
    let (rtol, atol) = (opts.rtol, opts.atol);
    let tol_t = 1e-12 * t_start.abs().max(t_end.abs()).max(1.0);
    let max_step = opts.max_step.min(t_end - t_start);
    // Step-size control (Hairer and Wanner, DOPRI5): a PI controller with beta = 0.04.
    let (safe, fac_min, fac_max, beta) = (0.9, 0.2, 10.0, 0.04);
    let expo1 = 0.2 - beta * 0.75;
    let mut facold: f64 = 1e-4;
    let mut last_rejected = false;

    let mut t = t_start;
    let mut x = x0.to_vec();
    let mut k1 = vec![0.0; n];
    let mut k2 = vec![0.0; n];
    let mut k3 = vec![0.0; n];
    let mut k4 = vec![0.0; n];
    let mut k5 = vec![0.0; n];
    let mut k6 = vec![0.0; n];
    let mut k7 = vec![0.0; n];
    let mut y = vec![0.0; n];
    let mut y1 = vec![0.0; n];
    let mut err = vec![0.0; n];
    let mut xe = vec![0.0; n];
    let mut dense = Dense {
        t0: t,
        h: 0.0,
        r1: vec![0.0; n],
        r2: vec![0.0; n],
        r3: vec![0.0; n],
        r4: vec![0.0; n],
        r5: vec![0.0; n],
    };

    core.f(t, Side::Right, &x, &mut k1);
    core.g(G::Prev, t, Side::Right, &x);
    core.record_until(t, &x, tol_t, &mut |_, _| {});

    let mut h = match opts.initial_step {
        Some(h) => h,
        None => {
            // Hairer's starting step: from the sizes of the state, its derivative and an estimate
            // of the second derivative.
            let zero = vec![0.0; n];
            let d0 = err_norm(&x, &x, &zero, rtol, atol);
            let d1 = err_norm(&k1, &x, &zero, rtol, atol);
            let mut h0 = if d0 <= 1e-5 || d1 <= 1e-5 { 1e-6 } else { 0.01 * d0 / d1 };
            h0 = h0.min(max_step);
            for i in 0..n {
                y[i] = x[i] + h0 * k1[i];
            }
            core.f(t + h0, Side::Right, &y, &mut k2);
            for i in 0..n {
                err[i] = k2[i] - k1[i];
            }
            let d2 = err_norm(&err, &x, &zero, rtol, atol) / h0;
            let dd = d1.max(d2);
            let h1 = if dd <= 1e-15 { (h0 * 1e-3).max(1e-6) } else { (0.01 / dd).powf(0.2) };
            (100.0 * h0).min(h1)
        }
    };
    h = h.min(max_step);

    while t < t_end - tol_t {
        let (hit_stop, t_stop);
        (h, hit_stop, t_stop) = clip_step(
            core,
            t,
            h,
            t_end,
            tol_t,
            "the adaptive step",
            "too stiff or discontinuous",
            rtol,
            atol,
        )?;
        for i in 0..n {
            y[i] = x[i] + h * A21 * k1[i];
        }
        core.f(t + C2 * h, Side::Right, &y, &mut k2);
        for i in 0..n {
            y[i] = x[i] + h * (A31 * k1[i] + A32 * k2[i]);
        }
        core.f(t + C3 * h, Side::Right, &y, &mut k3);
        for i in 0..n {
            y[i] = x[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        }
        core.f(t + C4 * h, Side::Right, &y, &mut k4);
        for i in 0..n {
            y[i] = x[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        }
        core.f(t + C5 * h, Side::Right, &y, &mut k5);
        for i in 0..n {
            y[i] = x[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
        }
        let t1 = if hit_stop { t_stop } else { t + h };
        core.f(t1, Side::Left, &y, &mut k6);
        for i in 0..n {
            y1[i] = x[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
        }
        core.f(t1, Side::Left, &y1, &mut k7);
        for i in 0..n {
            err[i] = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
        }
        let e = err_test(&mut core.leads, &err, &x, &y1, rtol, atol);
        if !e.is_finite() || y1.iter().any(|v| !v.is_finite()) {
            core.stats.rejected += 1;
            last_rejected = true;
            h *= fac_min;
            continue;
        }
        let fac11 = e.powf(expo1);
        if e > 1.0 {
            core.stats.rejected += 1;
            last_rejected = true;
            h /= (1.0 / fac_min).min(fac11 / safe);
            continue;
        }
        // Accepted.
        core.stats.steps += 1;
        let fac = (fac11 / facold.powf(beta) / safe).clamp(1.0 / fac_max, 1.0 / fac_min);
        let mut h_new = h / fac;
        facold = e.max(1e-4);
        if last_rejected {
            h_new = h_new.min(h);
        }
        last_rejected = false;
        dense.t0 = t;
        dense.h = t1 - t;
        for i in 0..n {
            let dy = y1[i] - x[i];
            let bspl = h * k1[i] - dy;
            dense.r1[i] = x[i];
            dense.r2[i] = dy;
            dense.r3[i] = bspl;
            dense.r4[i] = dy - h * k7[i] - bspl;
            dense.r5[i] = h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
        }
        core.g(G::New, t1, Side::Left, &y1);
        if core.detect() {
            let t_star = locate_and_apply(
                core,
                t,
                t1,
                &|tc: f64, out: &mut [f64]| dense.eval(tc, out),
                &mut xe,
                tol_t,
            )?;
            std::mem::swap(&mut x, &mut xe);
            t = t_star;
            core.f(t, Side::Right, &x, &mut k1);
            h = h_new.min(max_step);
            core.report(t);
            continue;
        }
        let d = &dense;
        core.record_until(t1, &y1, tol_t, &mut |tr, out| d.eval(tr, out));
        std::mem::swap(&mut core.g_prev, &mut core.g_new);
        std::mem::swap(&mut x, &mut y1);
        t = t1;
        if hit_stop && t < t_end && core.inputs.jumps_at(t) {
            core.f(t, Side::Right, &x, &mut k1);
        } else {
            std::mem::swap(&mut k1, &mut k7);
        }
        h = h_new.min(max_step);
        core.report(t);
    }
    core.record_until(f64::INFINITY, &x, f64::INFINITY, &mut |_, _| {});
    Ok(x)
}

/// The first time in `[a, b]` where event `k`'s function on the dense output is at or above zero,
/// to within the event tolerance, by the Illinois variant of regula falsi; `ga < 0 <= gb`.
#[allow(clippy::too_many_arguments)]
/// The next step of an adaptive method from `t`: `h`, shortened to end on the next input breakpoint
/// or `t_end` when it would reach or pass it (then `true`), and that stop time. An error names the method (`what`) when
/// the step has collapsed below round-off, with `why` the likely cause.
#[allow(clippy::too_many_arguments)]
pub(crate) fn clip_step(
    core: &Core,
    t: f64,
    h: f64,
    t_end: f64,
    tol_t: f64,
    what: &str,
    why: &str,
    rtol: f64,
    atol: f64,
) -> Result<(f64, bool, f64), String> {
    let t_stop = core.inputs.next_breakpoint(t, tol_t).map_or(t_end, |b| b.min(t_end));
    let (h, hit_stop) = if t + 1.0001 * h >= t_stop { (t_stop - t, true) } else { (h, false) };
    let h_min = 1e-14 * t.abs().max(1.0);
    if h < h_min {
        return Err(format!(
            "{what} fell below {h_min:e} s at t = {t} s: the model is {why} for rtol = {rtol}, atol = {atol}"
        ));
    }
    Ok((h, hit_stop, t_stop))
}

/// After a step from `t` to `t1` whose event functions crossed (`core.fired`): locates each
/// crossing on the step's dense output `interp` (Illinois), takes the earliest, records the samples
/// up to it, applies the events there and leaves the state at the event in `xe`. Returns its time.
pub(crate) fn locate_and_apply(
    core: &mut Core,
    t: f64,
    t1: f64,
    interp: &dyn Fn(f64, &mut [f64]),
    xe: &mut [f64],
    tol_t: f64,
) -> Result<f64, String> {
    let scale = core.scales();
    let fired = core.fired.clone();
    let mut best = (t1, fired[0]);
    for &k in &fired {
        let (ga, gb) = (core.g_prev[k], core.g_new[k]);
        let tk = illinois(core, interp, xe, k, t, t1, ga, gb);
        if tk < best.0 {
            best = (tk, k);
        }
    }
    let (t_star, primary) = best;
    interp(t_star, xe);
    core.check_finite(t_star, xe)?;
    core.record_until(t_star, xe, tol_t, &mut |tr, out| interp(tr, out));
    core.apply_events(t_star, xe, primary, &scale)?;
    Ok(t_star)
}

pub(crate) fn illinois(
    core: &mut Core,
    dense: &dyn Fn(f64, &mut [f64]),
    xe: &mut [f64],
    k: usize,
    mut a: f64,
    mut b: f64,
    mut ga: f64,
    mut gb: f64,
) -> f64 {
    let tol = core.event_tol;
    let mut side = 0i8;
    for _ in 0..200 {
        if b - a <= tol {
            break;
        }
        let mut c = b - gb * (b - a) / (gb - ga);
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        // Keep away from the ends by half the tolerance so that the bracket always shrinks.
        c = c.clamp(a + 0.5 * tol, b - 0.5 * tol);
        dense(c, xe);
        core.g(G::Tmp, c, Side::Right, xe);
        let gc = core.g_tmp[k];
        if gc >= 0.0 {
            b = c;
            gb = gc;
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
            if gc == 0.0 {
                break;
            }
        } else {
            a = c;
            ga = gc;
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        }
    }
    b
}
