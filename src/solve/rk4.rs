//! The classical fourth-order Runge-Kutta step ([`super::Method::Rk4`]).

use super::core::Core;
use super::schedule::Side;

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

pub(crate) struct Rk4Work {
    pub(crate) k2: Vec<f64>,
    pub(crate) k3: Vec<f64>,
    pub(crate) k4: Vec<f64>,
    pub(crate) tmp: Vec<f64>,
}
