//! The fixed-step driver of RK4 and Verlet: the grid, input breakpoints, events located by
//! bisection, and recording on the Hermite cubic of a step.

// Index loops over several state vectors at once read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use super::core::{Core, G};
use super::rk4::{rk4_step, Rk4Work};
use super::schedule::Side;
use super::verlet::{verlet_step, VerletWork};
use super::SolveError;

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
pub(crate) enum Fixed<'w> {
    Rk4(&'w mut Rk4Work),
    Verlet(&'w mut VerletWork),
}

impl Fixed<'_> {
    /// True when event crossings are located by shortened steps rather than on the Hermite cubic.
    fn locates_by_steps(&self) -> bool {
        matches!(self, Fixed::Verlet(_))
    }

    /// Called with the exact derivative `f` at `(t, x)` whenever the driver (re)starts from it:
    /// Verlet decides its pairs, RK4 checks its step against its stability bound now and then
    /// (RK4 restarts at every step, as it evaluates its first stage afresh).
    fn restart(&mut self, core: &mut Core, t: f64, x: &[f64], f: &[f64]) -> Result<(), SolveError> {
        match self {
            Fixed::Verlet(w) => w.restart(core, t, x, f),
            Fixed::Rk4(w) => w.check(core, t, x)?,
        }
        Ok(())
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
    ) -> Result<bool, SolveError> {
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

/// The fixed-step driver of RK4 and Verlet: the grid, breakpoints, events and recording. `f0`,
/// when given, is the derivative at the start, already evaluated (and the stepper restarted on it).
/// `what` names the step `h` in the error when it cannot advance the time.
pub(crate) fn fixed(
    core: &mut Core,
    x0: &[f64],
    h: f64,
    what: &'static str,
    stepper: &mut Fixed,
    f0: Option<Vec<f64>>,
) -> Result<Vec<f64>, SolveError> {
    let n = x0.len();
    let (t_start, t_end) = (core.t_start, core.t_end);
    // A step that is zero, negative, not a number or lost in the round-off of the time would
    // leave every grid point at the start, and the loop below would never end.
    let t_max = t_start.abs().max(t_end.abs());
    if !(h.is_finite() && h > 0.0 && t_max + h > t_max) {
        let hint = match stepper {
            Fixed::Rk4(_) => "check [integrator] step",
            Fixed::Verlet(_) => "check [integrator] step and the model's masses and stiffnesses, which give Verlet's stability bound",
        };
        return Err(SolveError::FixedStepUnusable { what, h, t_start, t_end, hint });
    }
    // The step budget, before anything is computed: a step of 1e-15 s would otherwise run for
    // years.
    let steps = (t_end - t_start) / h;
    if steps > core.max_steps as f64 {
        let hint = match stepper {
            Fixed::Rk4(_) => "use a larger [integrator] step or another method",
            Fixed::Verlet(_) => "Verlet's step is the smaller of [integrator] step and half the stability bound, which a very stiff model makes small; use a larger step or another method",
        };
        return Err(SolveError::FixedStepBudget {
            what,
            h,
            steps,
            t_start,
            t_end,
            max: core.max_steps,
            hint,
        });
    }
    let n_steps = ((steps - 1e-9).ceil().max(1.0)) as u64;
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
            stepper.restart(core, t, &x, &k1)?;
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
            core.observe(t_star, Side::Right, &xe);
            core.apply_events(t_star, &xe, primary, &scale)?;
            core.observe(t_star, Side::Right, &xe);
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
        core.observe(t1, Side::Left, &x1);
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
