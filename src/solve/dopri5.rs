//! Dormand and Prince's embedded 5(4) pair with PI step-size control and dense output
//! ([`super::Method::Adaptive`]).

// Index loops over several state vectors at once read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use super::core::{clip_step, err_norm, err_test, first_non_finite, locate_and_apply, Core, G};
use super::schedule::Side;
use super::settings::Adaptive;
use super::SolveError;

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

/// Integrates with the Dormand-Prince 5(4) pair from `x0` at `core.t_start` to `core.t_end`;
/// returns the final state.
///
/// The step loop stays in one function: the stages, the error test, the PI controller, the event
/// location on the dense output and the recording share the step's state (`t`, `h`, the stage
/// vectors, the FSAL derivative and the controller's memory), and every piece updates some of it.
/// The shared pieces (step clipping, the error norm, event location) are already in `core.rs`;
/// cutting the rest apart would pass most of the loop's variables to each piece and obscure the
/// order of the floating-point operations, which must stay exactly as it is (results are compared
/// byte for byte).
pub(crate) fn dopri(core: &mut Core, x0: &[f64], opts: &Adaptive) -> Result<Vec<f64>, SolveError> {
    let n = x0.len();
    let (t_start, t_end) = (core.t_start, core.t_end);
    let (rtol, atol) = (opts.rtol, opts.atol);
    let atol_of = opts.atol_of_states(n)?;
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
            let d0 = err_norm(&x, &x, &zero, rtol, &atol_of);
            let d1 = err_norm(&k1, &x, &zero, rtol, &atol_of);
            let mut h0 = if d0 <= 1e-5 || d1 <= 1e-5 { 1e-6 } else { 0.01 * d0 / d1 };
            h0 = h0.min(max_step);
            for i in 0..n {
                y[i] = x[i] + h0 * k1[i];
            }
            core.f(t + h0, Side::Right, &y, &mut k2);
            for i in 0..n {
                err[i] = k2[i] - k1[i];
            }
            let d2 = err_norm(&err, &x, &zero, rtol, &atol_of) / h0;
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
        core.check_budget(t, h, "the adaptive step", "check the model's parameters or try method `rodas`")?;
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
        let e = err_test(&mut core.leads, &err, &x, &y1, rtol, &atol_of);
        if !e.is_finite() || y1.iter().any(|v| !v.is_finite()) {
            // The first stage whose derivative is not finite names the state it came from; the
            // later stages and the result may have it in states that only read it.
            match [&k1, &k2, &k3, &k4, &k5, &k6, &k7].iter().find_map(|k| first_non_finite(k)) {
                Some((k, v)) => core.non_finite = Some((k, v, t)),
                None => core.note_non_finite(t, &y1, &err),
            }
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
        core.non_finite = None;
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
        core.observe(t1, Side::Left, &y1);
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
