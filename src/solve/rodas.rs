//! The stiff integrator: RODAS, the L-stable Rosenbrock method of order 4 with an embedded
//! order-3 error estimate and a stiffly accurate third-order dense output (Hairer and Wanner,
//! *Solving Ordinary Differential Equations II*, §IV.7, and their code `rodas.f`; the coefficients
//! below are those of `rodas.f`, method 1).
//!
//! Each step uses the model's Jacobian `J = df/dx` at the step's start, from the generated
//! derivative code on its CSR pattern ([`crate::system::System::jacobian`]), and the time
//! derivative `df/dt` by a one-sided difference (the right-hand side depends on time through the
//! inputs, which are linear between breakpoints). When a probe at the start shows that the model
//! does not read `t` itself, `df/dt` is zero on steps over which the inputs are constant, and the
//! two extra right-hand sides of the difference are skipped. The six stages solve linear systems with the one
//! matrix `I/(h gamma) - J`, factored by [`super::sparse::Lu`]: its symbolic analysis (border,
//! band ordering) is done once per run and only the values are refactored. A Rosenbrock method
//! needs the exact Jacobian, so it is evaluated once per accepted step; a rejected step keeps it
//! and only refactors with the smaller step.
//!
//! Why this and not a crate (diffsol, the maintained Rust solver with BDF and SDIRK methods): its
//! closure interface takes the Jacobian only as a Jacobian-vector product and rebuilds the matrix
//! by column colouring, and the chain's `sum()` rows touch every column, so every column would need
//! its own colour (about 3500 products per Jacobian instead of one call of the generated code);
//! events change discrete variables that live inside the [`crate::system::System`], which its root
//! finding (stop at a root) does not cover without re-creating the problem; and it brings faer,
//! petgraph and two more crates of its own. The banded-plus-border LU here is about 400 lines.
//!
//! Why Rosenbrock and not BDF: the conveyor's right-hand side jumps whenever a chain element enters
//! or leaves a sprocket wrap (a sharp `if`, tens of times per second). A one-step method restarts
//! at full order after every jump and event without a history to rebuild; RODAS is stiffly accurate
//! and L-stable, so the chain's undamped kilohertz modes are damped rather than resolved once the
//! error test lets the step grow.
//!
//! Steps end at input breakpoints and at `t_end`; stages at a step's end see the inputs from the
//! left, as in the other methods ([`super`]). Event functions are checked at every
//! accepted step's end, crossings are located on the dense output by the Illinois method and the
//! events are applied there; the step after an event starts with a fresh Jacobian.
//!
//! Step-size control as in `rodas.f`: `h_new = h / clamp(err^(1/4) / 0.9, 1/6, 5)`, with
//! Gustafsson's predictive controller after the first accepted step and no growth right after a
//! rejection.

// Index loops over several state vectors at once read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use super::core::{clip_step, err_norm, err_test, first_non_finite, locate_and_apply, state_name, Core, G};
use super::schedule::Side;
use super::settings::Adaptive;
use super::sparse::Lu;
use super::SolveError;

// RODAS (rodas.f, METH = 1): the transformed coefficients a_ij (stage arguments), c_ij (stage
// couplings, divided by h), the stage times c_i, d_i (the time-derivative coefficients, sums of
// the gamma_ij) and the dense output coefficients.
const GAMMA: f64 = 0.25;
const C2: f64 = 0.386;
const C3: f64 = 0.21;
const C4: f64 = 0.63;
const D1: f64 = 0.25;
const D2: f64 = -0.1043;
const D3: f64 = 0.1035;
const D4: f64 = -0.362_000_000_000_002_3e-1;
const A21: f64 = 0.154_4e1;
const A31: f64 = 0.946_678_528_081_582_6;
const A32: f64 = 0.255_701_169_898_328_4;
const A41: f64 = 0.331_482_518_706_852_1e1;
const A42: f64 = 0.289_612_401_597_220_1e1;
const A43: f64 = 0.998_641_913_997_781_7;
const A51: f64 = 0.122_122_450_922_664_1e1;
const A52: f64 = 0.601_913_448_128_862_9e1;
const A53: f64 = 0.125_370_833_293_208_7e2;
const A54: f64 = -0.687_886_036_105_895;
const C21: f64 = -0.566_88e1;
const C31: f64 = -0.243_009_335_683_387_5e1;
const C32: f64 = -0.206_359_915_709_191_5;
const C41: f64 = -0.107_352_905_815_137_5;
const C42: f64 = -0.959_456_225_102_335_5e1;
const C43: f64 = -0.204_702_861_480_961_6e2;
const C51: f64 = 0.749_644_331_396_764_7e1;
const C52: f64 = -0.102_468_043_146_435_2e2;
const C53: f64 = -0.339_999_035_281_990_5e2;
const C54: f64 = 0.117_089_089_320_616e2;
const C61: f64 = 0.808_324_679_592_152_2e1;
const C62: f64 = -0.798_113_298_806_489_3e1;
const C63: f64 = -0.315_215_943_287_437_1e2;
const C64: f64 = 0.163_193_054_312_313_6e2;
const C65: f64 = -0.605_881_823_883_405_4e1;
const E21: f64 = 0.101_262_350_834_458_6e2;
const E22: f64 = -0.748_799_587_761_016_7e1;
const E23: f64 = -0.348_009_186_155_574_7e2;
const E24: f64 = -0.799_277_170_756_882_3e1;
const E25: f64 = 0.102_513_772_329_566_2e1;
const E31: f64 = -0.676_280_339_280_125_3;
const E32: f64 = 0.608_771_465_168_001_5e1;
const E33: f64 = 0.164_308_432_089_247_8e2;
const E34: f64 = 0.247_672_251_141_838_6e2;
const E35: f64 = -0.659_438_912_571_687_2e1;

// Step-size control (rodas.f): safety factor, largest decrease (1/FAC1) and increase (1/FAC2).
const SAFE: f64 = 0.9;
const FAC1: f64 = 5.0;
const FAC2: f64 = 1.0 / 6.0;

/// The dense output of one accepted step: `y(s) = (1-s) y0 + s (y1 + (1-s) (d2 + s d3))`.
struct Dense {
    t0: f64,
    h: f64,
    y0: Vec<f64>,
    y1: Vec<f64>,
    d2: Vec<f64>,
    d3: Vec<f64>,
}

impl Dense {
    fn eval(&self, t: f64, out: &mut [f64]) {
        let s = if self.h > 0.0 { (t - self.t0) / self.h } else { 1.0 };
        let s1 = 1.0 - s;
        for i in 0..out.len() {
            out[i] = s1 * self.y0[i] + s * (self.y1[i] + s1 * (self.d2[i] + s * self.d3[i]));
        }
    }
}

/// Checks a CSR pattern of an `n` x `n` matrix: `n + 1` non-decreasing row pointers starting at 0,
/// column indices below `n`, sorted within each row.
fn check_pattern(system: &str, n: usize, row_ptr: &[usize], col_idx: &[usize]) -> Result<(), SolveError> {
    let system = || system.to_string();
    if row_ptr.len() != n + 1 || row_ptr[0] != 0 || row_ptr[n] != col_idx.len() {
        return Err(SolveError::PatternRowPointers { system: system(), row_ptrs: row_ptr.len(), n });
    }
    for r in 0..n {
        if row_ptr[r + 1] < row_ptr[r] {
            return Err(SolveError::PatternDecreasing { system: system(), row: r });
        }
        let cols = &col_idx[row_ptr[r]..row_ptr[r + 1]];
        if cols.iter().any(|&c| c >= n) || cols.windows(2).any(|w| w[0] >= w[1]) {
            return Err(SolveError::PatternColumns { system: system(), row: r });
        }
    }
    Ok(())
}

/// Integrates with RODAS from `x0` at `core.t_start` to `core.t_end`; returns the final state.
///
/// The step loop stays in one function: the Jacobian update, the LU factorisation, the six stages,
/// the error test, the step-size control, the event location on the dense output and the recording
/// share the step's state (`t`, `h`, the Jacobian and its reuse flag, the stage vectors and the
/// controller's memory), and every piece updates some of it. The pattern check and the shared
/// pieces (step clipping, the error norm, event location) are already outside; cutting the rest
/// apart would pass most of the loop's variables to each piece and obscure the order of the
/// floating-point operations, which must stay exactly as it is (results are compared byte for byte).
pub(crate) fn rodas(core: &mut Core, x0: &[f64], opts: &Adaptive) -> Result<Vec<f64>, SolveError> {
    let n = x0.len();
    let (t_start, t_end) = (core.t_start, core.t_end);
    let (rtol, atol) = (opts.rtol, opts.atol);
    let atol_of = opts.atol_of_states(n)?;
    let tol_t = 1e-12 * t_start.abs().max(t_end.abs()).max(1.0);
    let max_step = opts.max_step.min(t_end - t_start);

    let (row_ptr, col_idx) = core.sys.jacobian_pattern();
    check_pattern(core.sys.name(), n, &row_ptr, &col_idx)?;
    let mut lu = Lu::analyse(n, &row_ptr, &col_idx);
    let mut jac = vec![0.0; col_idx.len()];
    let mut u_in = vec![0.0; core.u.len()];

    let mut t = t_start;
    let mut x = x0.to_vec();
    let mut f0 = vec![0.0; n];
    let mut fx = vec![0.0; n];
    let mut k1 = vec![0.0; n];
    let mut k2 = vec![0.0; n];
    let mut k3 = vec![0.0; n];
    let mut k4 = vec![0.0; n];
    let mut k5 = vec![0.0; n];
    let mut k6 = vec![0.0; n];
    let mut yn = vec![0.0; n];
    let mut xe = vec![0.0; n];
    let mut dense =
        Dense { t0: t, h: 0.0, y0: vec![0.0; n], y1: vec![0.0; n], d2: vec![0.0; n], d3: vec![0.0; n] };

    core.g(G::Prev, t, Side::Right, &x);
    core.record_until(t, &x, tol_t, &mut |_, _| {});

    let mut h = match opts.initial_step {
        Some(h) => h,
        None => {
            // From the sizes of the state and its derivative (Hairer's first guess), kept within
            // [1e-10, 1e-3] of the time span: the error test corrects it within a few steps.
            core.f(t, Side::Right, &x, &mut f0);
            let zero = vec![0.0; n];
            let d0 = err_norm(&x, &x, &zero, rtol, &atol_of);
            let d1 = err_norm(&f0, &x, &zero, rtol, &atol_of);
            let h0 = if d0 <= 1e-5 || d1 <= 1e-5 { 1e-6 } else { 0.01 * d0 / d1 };
            let span = t_end - t_start;
            h0.clamp(1e-10 * span, 1e-3 * span)
        }
    };
    h = h.min(max_step);

    // Whether the model reads the time itself or only through its inputs: probed once, by the
    // right-hand side at the same state and inputs at three times. When it does not, df/dt is zero
    // on every step over which the inputs are constant (between the breakpoints of a step
    // schedule), and the two evaluations of the difference quotient are skipped.
    let time_invariant = {
        core.inputs.eval(t, Side::Right, &mut u_in);
        core.sys.rhs(t, &x, &u_in, &mut f0);
        let mut same = true;
        for probe in [0.5 * (t_start + t_end) + 0.123_456, t_end + 1.0] {
            core.sys.rhs(probe, &x, &u_in, &mut fx);
            same &= fx == f0;
        }
        core.stats.rhs_evals += 3;
        same
    };
    let mut u_ahead = vec![0.0; core.u.len()];

    let mut need_jac = true;
    let mut first = true;
    let mut last_rejected = false;
    let mut n_accepted = 0u64;
    let (mut h_acc, mut err_acc) = (h, 1e-2);

    while t < t_end - tol_t {
        let (hit_stop, t_stop);
        (h, hit_stop, t_stop) =
            clip_step(core, t, h, t_end, tol_t, "the stiff method's step", "too discontinuous", rtol, atol)?;
        core.check_budget(
            t,
            h,
            "the stiff method's step",
            "check the model's parameters (a zero or negative mass, inertia or efficiency?)",
        )?;
        if need_jac {
            core.f(t, Side::Right, &x, &mut f0);
            core.inputs.eval(t, Side::Right, &mut u_in);
            core.sys.jacobian(t, &x, &u_in, &mut jac);
            core.stats.jac_evals += 1;
            // df/dt by the one-sided second-order difference (-3 f(t) + 4 f(t+d) - f(t+2d)) / (2d)
            // inside the step, d = h/100: its rounding error enters the step multiplied by h, so
            // it stays near 100 ulps of the terms of f whatever the step. When f(t+d) equals f(t)
            // exactly (no time dependence, constant inputs) df/dt is zero and the second
            // evaluation is skipped.
            let delt = (1e-2 * h).max(1e4 * f64::EPSILON * t.abs().max(1.0));
            let constant_inputs = time_invariant && {
                core.inputs.eval(t + 2.0 * delt, Side::Right, &mut u_ahead);
                u_ahead == u_in
            };
            let time_independent = constant_inputs || {
                core.f(t + delt, Side::Right, &x, &mut fx);
                fx == f0
            };
            if time_independent {
                fx.iter_mut().for_each(|v| *v = 0.0);
            } else {
                core.f(t + 2.0 * delt, Side::Right, &x, &mut yn);
                for i in 0..n {
                    fx[i] = (4.0 * fx[i] - 3.0 * f0[i] - yn[i]) / (2.0 * delt);
                }
            }
            if let Some((k, value)) = first_non_finite(&f0) {
                return Err(SolveError::DerivativeNotFinite {
                    what: "the stiff method",
                    state: state_name(&*core.sys, k),
                    value,
                    t,
                });
            }
            if let Some((k, _)) = first_non_finite(&jac) {
                let row = row_ptr.partition_point(|&p| p <= k).saturating_sub(1);
                return Err(SolveError::JacobianNotFinite {
                    system: core.sys.name().to_string(),
                    t,
                    row: state_name(&*core.sys, row),
                    column: state_name(&*core.sys, col_idx[k]),
                    value: jac[k],
                });
            }
            need_jac = false;
        }
        let t1 = if hit_stop { t_stop } else { t + h };
        core.stats.lu_factorisations += 1;
        if lu.factor(1.0 / (h * GAMMA), &jac).is_err() {
            core.stats.rejected += 1;
            last_rejected = true;
            h *= 0.5;
            continue;
        }
        // The first stage derivative that is not finite, if any: the linear solves mix a NaN into
        // every state, so the stages' own values name the state it came from.
        let mut bad: Option<(usize, f64)> = None;
        let (hc21, hc31, hc32) = (C21 / h, C31 / h, C32 / h);
        let (hc41, hc42, hc43) = (C41 / h, C42 / h, C43 / h);
        let (hc51, hc52, hc53, hc54) = (C51 / h, C52 / h, C53 / h, C54 / h);
        let (hc61, hc62, hc63, hc64, hc65) = (C61 / h, C62 / h, C63 / h, C64 / h, C65 / h);
        // Stage 1.
        for i in 0..n {
            k1[i] = f0[i] + h * D1 * fx[i];
        }
        lu.solve(&mut k1);
        // Stage 2.
        for i in 0..n {
            yn[i] = x[i] + A21 * k1[i];
        }
        core.f(t + C2 * h, Side::Right, &yn, &mut k2);
        bad = bad.or_else(|| first_non_finite(&k2));
        for i in 0..n {
            k2[i] += hc21 * k1[i] + h * D2 * fx[i];
        }
        lu.solve(&mut k2);
        // Stage 3.
        for i in 0..n {
            yn[i] = x[i] + A31 * k1[i] + A32 * k2[i];
        }
        core.f(t + C3 * h, Side::Right, &yn, &mut k3);
        bad = bad.or_else(|| first_non_finite(&k3));
        for i in 0..n {
            k3[i] += hc31 * k1[i] + hc32 * k2[i] + h * D3 * fx[i];
        }
        lu.solve(&mut k3);
        // Stage 4.
        for i in 0..n {
            yn[i] = x[i] + A41 * k1[i] + A42 * k2[i] + A43 * k3[i];
        }
        core.f(t + C4 * h, Side::Right, &yn, &mut k4);
        bad = bad.or_else(|| first_non_finite(&k4));
        for i in 0..n {
            k4[i] += hc41 * k1[i] + hc42 * k2[i] + hc43 * k3[i] + h * D4 * fx[i];
        }
        lu.solve(&mut k4);
        // Stage 5, at the step's end.
        for i in 0..n {
            yn[i] = x[i] + A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i];
        }
        core.f(t1, Side::Left, &yn, &mut k5);
        bad = bad.or_else(|| first_non_finite(&k5));
        for i in 0..n {
            k5[i] += hc51 * k1[i] + hc52 * k2[i] + hc53 * k3[i] + hc54 * k4[i];
        }
        lu.solve(&mut k5);
        // Stage 6, the embedded solution's correction, which is the error estimate.
        for i in 0..n {
            yn[i] += k5[i];
        }
        core.f(t1, Side::Left, &yn, &mut k6);
        bad = bad.or_else(|| first_non_finite(&k6));
        for i in 0..n {
            k6[i] += hc61 * k1[i] + hc62 * k2[i] + hc63 * k3[i] + hc64 * k4[i] + hc65 * k5[i];
        }
        lu.solve(&mut k6);
        for i in 0..n {
            yn[i] += k6[i];
        }
        let err = err_test(&mut core.leads, &k6, &x, &yn, rtol, &atol_of);
        if !err.is_finite() || yn.iter().any(|v| !v.is_finite()) {
            match bad {
                Some((k, v)) => core.non_finite = Some((k, v, t)),
                None => core.note_non_finite(t, &yn, &k6),
            }
            core.stats.rejected += 1;
            last_rejected = true;
            h /= FAC1;
            continue;
        }
        let fac = (err.powf(0.25) / SAFE).clamp(FAC2, FAC1);
        let mut h_new = h / fac;
        if err > 1.0 {
            core.stats.rejected += 1;
            last_rejected = true;
            h = if first { 0.1 * h } else { h_new };
            continue;
        }
        // Accepted.
        core.stats.steps += 1;
        core.non_finite = None;
        n_accepted += 1;
        if n_accepted > 1 {
            let fac_gus = ((h_acc / h) * (err * err / err_acc).powf(0.25) / SAFE).clamp(FAC2, FAC1);
            h_new = h / fac.max(fac_gus);
        }
        h_acc = h;
        err_acc = err.max(1e-2);
        if last_rejected {
            h_new = h_new.min(h);
        }
        last_rejected = false;
        first = false;
        dense.t0 = t;
        dense.h = t1 - t;
        for i in 0..n {
            dense.y0[i] = x[i];
            dense.y1[i] = yn[i];
            dense.d2[i] = E21 * k1[i] + E22 * k2[i] + E23 * k3[i] + E24 * k4[i] + E25 * k5[i];
            dense.d3[i] = E31 * k1[i] + E32 * k2[i] + E33 * k3[i] + E34 * k4[i] + E35 * k5[i];
        }
        need_jac = true;
        core.g(G::New, t1, Side::Left, &yn);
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
            h = h_new.min(max_step);
            core.report(t);
            continue;
        }
        let d = &dense;
        core.record_until(t1, &yn, tol_t, &mut |tr, out| d.eval(tr, out));
        core.observe(t1, Side::Left, &yn);
        std::mem::swap(&mut core.g_prev, &mut core.g_new);
        std::mem::swap(&mut x, &mut yn);
        t = t1;
        h = h_new.min(max_step);
        core.report(t);
    }
    core.record_until(f64::INFINITY, &x, f64::INFINITY, &mut |_, _| {});
    Ok(x)
}
