//! The state every method shares: the system, the inputs, the recorder, the event buffers and the
//! counters ([`Core`]), the recording clock, and the helpers of the adaptive methods (error norms,
//! step clipping, event location on a dense output).

// Index loops over several state vectors at once read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use super::schedule::{Inputs, Side};
use super::settings::{
    EventRecord, Observer, Progress, Recorder, Stats, MAX_EVENTS, STALL_FRACTION, STALL_STEPS,
};
use super::SolveError;
use crate::system::System;

pub(crate) fn state_name(sys: &dyn System, k: usize) -> String {
    sys.state_names().get(k).cloned().unwrap_or_else(|| format!("#{}", k + 1))
}

/// The index and value of the first entry of `v` that is not finite.
pub(crate) fn first_non_finite(v: &[f64]) -> Option<(usize, f64)> {
    v.iter().position(|a| !a.is_finite()).map(|k| (k, v[k]))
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
    pub(crate) fn new(t_start: f64, t_end: f64, interval: f64) -> Clock {
        let span = t_end - t_start;
        let n_regular = ((span / interval) * (1.0 + 1e-12)).floor() as u64;
        let last = t_start + n_regular as f64 * interval;
        let extra_end = t_end - last > 1e-9 * interval;
        Clock { t_start, t_end, interval, j: 0, n_regular, extra_end, done: false }
    }

    /// The next recording time, if any is left.
    pub(crate) fn next(&self) -> Option<f64> {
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

    pub(crate) fn advance(&mut self) {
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
pub(crate) struct Core<'a, 'r, 'p, 'o> {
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
    /// The extra recording times (increasing) with their own recorder, and the next one's index
    /// ([`crate::solve::integrate_at_times`]).
    pub(crate) extra: Option<(&'a [f64], &'a mut Recorder<'r>)>,
    pub(crate) extra_next: usize,
    /// Called at every accepted step's end and at events ([`Observer`]).
    pub(crate) observe: Option<&'a mut Observer<'o>>,
    pub(crate) progress: &'a mut Progress<'p>,
    pub(crate) last_progress: f64,
    pub(crate) t_start: f64,
    pub(crate) t_end: f64,
    pub(crate) event_tol: f64,
    /// Per state, the error tests it led ([`Outcome::step_limiters`]); empty for RK4 and Verlet.
    pub(crate) leads: Vec<u64>,
    /// The step budget of the adaptive methods ([`Settings::max_steps`](super::Settings::max_steps)).
    pub(crate) max_steps: u64,
    /// The stall check of the adaptive methods: the time at the start of the current window of
    /// [`STALL_STEPS`] steps, and the steps taken in it.
    pub(crate) stall_t0: f64,
    pub(crate) stall_steps: u64,
    /// The adaptive methods' last rejection for a value that was not finite, since the last
    /// accepted step: the state, its value and the step's start.
    pub(crate) non_finite: Option<(usize, f64, f64)>,
}

impl Core<'_, '_, '_, '_> {
    /// Hands `(t, x)` with the inputs from `side` to the observer, if there is one.
    pub(crate) fn observe(&mut self, t: f64, side: Side, x: &[f64]) {
        if let Some(obs) = self.observe.as_mut() {
            self.inputs.eval(t, side, &mut self.u);
            obs(&*self.sys, t, x, &self.u);
        }
    }

    /// Notes, for an adaptive step from `t` rejected because its result `y` or its error estimate
    /// `err` is not finite, the first state that is not finite (in `y`, else in `err`).
    pub(crate) fn note_non_finite(&mut self, t: f64, y: &[f64], err: &[f64]) {
        if let Some((k, v)) = first_non_finite(y).or_else(|| first_non_finite(err)) {
            self.non_finite = Some((k, v, t));
        }
    }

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
    pub(crate) fn needs_interp(&self, t1: f64, tol: f64) -> bool {
        self.clock.next().is_some_and(|tr| tr < t1 - tol) || self.next_extra().is_some_and(|tr| tr < t1 - tol)
    }

    /// The next extra recording time, if any is left.
    fn next_extra(&self) -> Option<f64> {
        self.extra.as_ref().and_then(|(times, _)| times.get(self.extra_next).copied())
    }

    /// Records every pending time up to `t1 + tol`: at `t1` itself from `x1`, before it from `interp`.
    /// The regular times go to the recorder, the extra times to theirs; a time that is both is
    /// interpolated once and handed to both.
    pub(crate) fn record_until(
        &mut self,
        t1: f64,
        x1: &[f64],
        tol: f64,
        interp: &mut dyn FnMut(f64, &mut [f64]),
    ) {
        loop {
            let regular = self.clock.next();
            let extra = self.next_extra();
            let tr = match (regular, extra) {
                (Some(a), Some(b)) => a.min(b),
                (Some(a), None) => a,
                (None, Some(b)) => b,
                (None, None) => break,
            };
            if tr > t1 + tol {
                break;
            }
            self.inputs.eval(tr, Side::Right, &mut self.u);
            let x: &[f64] = if (tr - t1).abs() <= tol {
                x1
            } else {
                interp(tr, &mut self.xr);
                &self.xr
            };
            if regular == Some(tr) {
                (self.record)(&*self.sys, tr, x, &self.u);
                self.clock.advance();
            }
            if extra == Some(tr) {
                if let Some((_, rec)) = self.extra.as_mut() {
                    rec(&*self.sys, tr, x, &self.u);
                }
                self.extra_next += 1;
            }
        }
    }

    pub(crate) fn report(&mut self, t: f64) {
        let frac = ((t - self.t_start) / (self.t_end - self.t_start)).clamp(0.0, 1.0);
        if frac >= self.last_progress + 1e-3 {
            self.last_progress = frac;
            (self.progress)(frac);
        }
    }

    /// Called by the adaptive methods before every step attempt from `t` with step `h`: fails when
    /// the run has used up its step budget, or when the last [`STALL_STEPS`] attempts advanced the
    /// time by less than [`STALL_FRACTION`] of the time span. `what` names the method's step and
    /// `hint` says what to do.
    pub(crate) fn check_budget(
        &mut self,
        t: f64,
        h: f64,
        what: &'static str,
        hint: &'static str,
    ) -> Result<(), SolveError> {
        if self.stats.steps + self.stats.rejected >= self.max_steps {
            return Err(SolveError::StepBudget { what, max: self.max_steps, t, t_end: self.t_end, h, hint });
        }
        self.stall_steps += 1;
        if self.stall_steps >= STALL_STEPS {
            if t - self.stall_t0 < STALL_FRACTION * (self.t_end - self.t_start) {
                return Err(SolveError::Stalled {
                    what,
                    steps: self.stall_steps,
                    t0: self.stall_t0,
                    t,
                    t_end: self.t_end,
                    h,
                    hint,
                });
            }
            self.stall_t0 = t;
            self.stall_steps = 0;
        }
        Ok(())
    }

    pub(crate) fn check_finite(&self, t: f64, x: &[f64]) -> Result<(), SolveError> {
        // An OR over the exponent bits of every state (a loop that vectorises, unlike a search
        // that stops at the first hit); the search runs only when something is not finite.
        let exp = 0x7ff0_0000_0000_0000u64;
        if x.iter().fold(0u64, |acc, v| acc | u64::from(v.to_bits() & exp == exp)) == 0 {
            return Ok(());
        }
        match x.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(k) => Err(SolveError::Diverged { state: state_name(&*self.sys, k), value: x[k], t }),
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
    ) -> Result<(), SolveError> {
        if self.stats.events >= MAX_EVENTS {
            return Err(SolveError::EventsChatter {
                max: MAX_EVENTS,
                t: t_star,
                last: self.log.last().map_or(String::new(), |e| e.description.clone()),
            });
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

/// The error test's norm [`err_norm`] of the local error estimate `v` for a step from `a` to `b`,
/// with the state whose weighted error is the largest counted in `leads` (nothing is counted when
/// `leads` is empty).
pub(crate) fn err_test(leads: &mut [u64], v: &[f64], a: &[f64], b: &[f64], rtol: f64, atol: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut sum = 0.0;
    let (mut lead, mut largest) = (0, -1.0);
    for (i, ((e, atol), (a, b))) in v.iter().zip(atol).zip(a.iter().zip(b)).enumerate() {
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

/// The root-mean-square norm of `v` scaled by `atol[i] + rtol * max(|a|, |b|)`.
pub(crate) fn err_norm(v: &[f64], a: &[f64], b: &[f64], rtol: f64, atol: &[f64]) -> f64 {
    err_test(&mut [], v, a, b, rtol, atol)
}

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
    what: &'static str,
    why: &'static str,
    rtol: f64,
    atol: f64,
) -> Result<(f64, bool, f64), SolveError> {
    let t_stop = core.inputs.next_breakpoint(t, tol_t).map_or(t_end, |b| b.min(t_end));
    let (h, hit_stop) = if t + 1.0001 * h >= t_stop { (t_stop - t, true) } else { (h, false) };
    let h_min = 1e-14 * t.abs().max(1.0);
    if h < h_min {
        // A step cut to round-off by results that were not finite is a model that is not finite
        // there, not a stiff one: name the state.
        if let Some((k, value, t0)) = core.non_finite {
            return Err(SolveError::NotFinite {
                what,
                state: state_name(&*core.sys, k),
                value,
                t: t0,
                h_min,
            });
        }
        return Err(SolveError::StepCollapsed { what, h_min, t, why, rtol, atol });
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
) -> Result<f64, SolveError> {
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
    core.observe(t_star, Side::Right, xe);
    core.apply_events(t_star, xe, primary, &scale)?;
    core.observe(t_star, Side::Right, xe);
    Ok(t_star)
}

/// The first time in `[a, b]` where event `k`'s function on the dense output is at or above zero,
/// to within the event tolerance, by the Illinois variant of regula falsi; `ga < 0 <= gb`.
#[allow(clippy::too_many_arguments)]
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
