//! The classical fourth-order Runge-Kutta step ([`super::Method::Rk4`]).

use super::core::Core;
use super::schedule::Side;
use super::settings::SolveWarning;
use super::spectral::{round_down_125, spectral_radius, RK4_REAL_LIMIT, RK4_REFUSE, RK4_WARN};
use super::SolveError;

/// One classical RK4 step from `(t0, x0)` with derivative `k1` over `h`, into `x1`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn rk4_step(
    core: &mut Core,
    t0: f64,
    x0: &[f64],
    k1: &[f64],
    h: f64,
    w: &mut Rk4Work,
    x1: &mut [f64],
) {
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

/// RK4's stages and its stability check (see `spectral.rs`).
pub(crate) struct Rk4Work {
    pub(crate) k2: Vec<f64>,
    pub(crate) k3: Vec<f64>,
    pub(crate) k4: Vec<f64>,
    pub(crate) tmp: Vec<f64>,
    /// The step asked for.
    h: f64,
    /// The Jacobian's CSR pattern and its values at the last check.
    row_ptr: Vec<usize>,
    cols: Vec<usize>,
    jac: Vec<f64>,
    /// The time of the last check, and the least time between two: a hundredth of the span, and
    /// at least 100 steps. An estimate costs 300 products with the Jacobian, about 27 ms on the
    /// conveyor (as much as 200 of its RK4 steps, so some 0.3 % of a full run); a hundred checks
    /// follow a Jacobian that changes with the run's slow variables (the motor's speed turns its
    /// flux; on `fc_bench_startup` at 0.01 s, `rho` grows from 56 1/s at the start to 232 1/s at
    /// 10.3 s, where the step is refused).
    last_check: Option<f64>,
    min_gap: f64,
    /// The bound at the start, when it was finite.
    pub(crate) start_bound: Option<f64>,
    /// The check with the largest `h / bound` above [`RK4_WARN`], as a warning.
    pub(crate) warning: Option<SolveWarning>,
    worst_ratio: f64,
}

impl Rk4Work {
    pub(crate) fn new(core: &Core, h: f64) -> Rk4Work {
        let n = core.sys.n_states();
        let (row_ptr, cols) = core.sys.jacobian_pattern();
        let jac = vec![0.0; cols.len()];
        Rk4Work {
            k2: vec![0.0; n],
            k3: vec![0.0; n],
            k4: vec![0.0; n],
            tmp: vec![0.0; n],
            h,
            row_ptr,
            cols,
            jac,
            last_check: None,
            min_gap: (1e-2 * (core.t_end - core.t_start)).max(100.0 * h),
            start_bound: None,
            warning: None,
            worst_ratio: 0.0,
        }
    }

    /// Checks the step against the stability bound from the Jacobian at `(t, x)`, at the start and
    /// then at the first step start [`Rk4Work::min_gap`] after the last check (the Jacobian changes
    /// along the run: the rotor's speed turns the motor's flux): refuses a step above
    /// [`RK4_REFUSE`] times the bound and keeps a warning for one above [`RK4_WARN`] times it. A
    /// Jacobian that is not finite (a square root at zero) gives no bound and is let through: a
    /// right-hand side that is not finite stops the run by itself, with the state's name.
    pub(crate) fn check(&mut self, core: &mut Core, t: f64, x: &[f64]) -> Result<(), SolveError> {
        let first = self.last_check.is_none();
        if self.last_check.is_some_and(|t0| t - t0 < self.min_gap) {
            return Ok(());
        }
        self.last_check = Some(t);
        core.inputs.eval(t, Side::Right, &mut core.u);
        core.sys.jacobian(t, x, &core.u, &mut self.jac);
        core.stats.jac_evals += 1;
        let Some(rho) = spectral_radius(x.len(), &self.row_ptr, &self.cols, &self.jac) else {
            return Ok(());
        };
        let bound = RK4_REAL_LIMIT / rho;
        if first {
            self.start_bound = Some(bound).filter(|b| b.is_finite());
        }
        let ratio = self.h / bound;
        let suggested = round_down_125(0.5 * bound);
        if ratio > RK4_REFUSE {
            return Err(SolveError::Rk4Unstable { h: self.h, bound, rho, t, suggested });
        }
        if ratio > RK4_WARN && ratio > self.worst_ratio {
            self.worst_ratio = ratio;
            self.warning = Some(SolveWarning::Rk4NearBound { h: self.h, bound, rho, t, suggested });
        }
        Ok(())
    }
}
