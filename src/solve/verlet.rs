//! The velocity Verlet step ([`super::Method::Verlet`]) and its kinematic pairs.

// Index loops over several state vectors at once read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use super::core::{state_name, Core};
use super::schedule::Side;
use super::SolveError;

/// The kinematic pairs of a system for [`super::Method::Verlet`], kept as runs of consecutive states so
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
    pub(crate) fn new(core: &mut Core) -> VerletWork {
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
    pub(crate) fn stability_bound(&self) -> f64 {
        2.0 / self.omega2.sqrt()
    }

    /// The bound on `omega^2` at the last restart (see [`VerletWork::stability_bound`]).
    pub(crate) fn omega2(&self) -> f64 {
        self.omega2
    }

    /// Decides the kinematic pairs at a (re)start from `(t, x)` with its exact derivative `f`: the
    /// candidates whose Jacobian entry is exactly 1 there and whose derivative equals their state,
    /// to the bit (the Jacobian tells `der(q) = p` from `der(q) = p/N` at rest, where both are 0).
    /// Every step checks the equality again ([`verlet_step`]), so a derivative that matched only
    /// here (say `der(q) = p*u` with an input `u` that is 1 now) stops the run with an error instead
    /// of being integrated wrongly; an event or an input jump that changes the derivative (a body
    /// that lands and stops) is followed by a restart, and so by a new decision.
    pub(crate) fn restart(&mut self, core: &mut Core, t: f64, x: &[f64], f: &[f64]) {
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
pub(crate) fn verlet_step(
    core: &mut Core,
    t0: f64,
    x0: &[f64],
    k1: &[f64],
    h: f64,
    w: &VerletWork,
    x1: &mut [f64],
    f1: &mut [f64],
) -> Result<(), SolveError> {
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
            return Err(SolveError::NotSecondOrder {
                t: t1,
                q: state_name(&*core.sys, q0 + j),
                dq: f1[q0 + j],
                p: state_name(&*core.sys, p0 + j),
                p_value: x1[p0 + j],
            });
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
