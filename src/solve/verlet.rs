//! The velocity Verlet step ([`super::Method::Verlet`]) and its kinematic pairs.

// Index loops over several state vectors at once read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use super::core::{state_name, Core};
use super::schedule::Side;
use super::settings::{VERLET_REFRESH, VERLET_STIFF};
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
    /// True for the states in `runs` at the last restart.
    is_position: Vec<bool>,
    /// Per state, the place of its diagonal entry in the Jacobian's values, if the pattern has one.
    diag: Vec<Option<usize>>,
    /// Per state, the most negative diagonal entry of the Jacobian seen in this run (0 at most).
    d_min: Vec<f64>,
    /// The Jacobian's pattern by columns: the entries of column `i` are `col_entries[col_ptr[i]..
    /// col_ptr[i + 1]]`, each `(row, place in the values)`, the diagonal left out.
    col_ptr: Vec<usize>,
    col_entries: Vec<(usize, usize)>,
    /// The step the run takes ([`VerletWork::set_step`]); 0 until it is known.
    h: f64,
    /// The stiff states `(i, D)`: not positions, with `h D < -VERLET_STIFF` for `D` their entry of
    /// `d_min` (see [`verlet_step`]).
    stiff: Vec<(usize, f64)>,
    /// The stiff states' new values and their corrections, one per entry of `stiff`.
    stiff_new: Vec<f64>,
    /// Steps since the Jacobian was last evaluated.
    since_jacobian: usize,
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
        let rows = n.min(row_ptr.len().saturating_sub(1));
        let mut diag = vec![None; n];
        let mut col_count = vec![0usize; n + 1];
        for r in 0..rows {
            for k in row_ptr[r]..row_ptr[r + 1].min(cols.len()) {
                let c = cols[k];
                if c == r {
                    diag[r] = Some(k);
                } else if c < n {
                    col_count[c + 1] += 1;
                }
            }
        }
        let mut col_ptr = col_count;
        for i in 0..n {
            col_ptr[i + 1] += col_ptr[i];
        }
        let mut fill = col_ptr.clone();
        let mut col_entries = vec![(0, 0); col_ptr[n]];
        for r in 0..rows {
            for k in row_ptr[r]..row_ptr[r + 1].min(cols.len()) {
                let c = cols[k];
                if c != r && c < n {
                    col_entries[fill[c]] = (r, k);
                    fill[c] += 1;
                }
            }
        }
        VerletWork {
            candidates,
            row_ptr,
            cols,
            jac,
            omega2: 0.0,
            runs: Vec::new(),
            others: vec![(0, n)],
            is_position: vec![false; n],
            diag,
            d_min: vec![0.0; n],
            col_ptr,
            col_entries,
            h: 0.0,
            stiff: Vec::new(),
            stiff_new: Vec::new(),
            since_jacobian: 0,
        }
    }

    /// Sets the step the run takes, which decides the stiff states ([`verlet_step`]).
    pub(crate) fn set_step(&mut self, h: f64) {
        self.h = h;
        self.update_stiff();
    }

    /// The stiff states as `(state, D)`: the states that [`verlet_step`] integrates by the
    /// linearly implicit trapezoidal rule with the diagonal entry `D` (see there).
    pub(crate) fn stiff_states(&self) -> &[(usize, f64)] {
        &self.stiff
    }

    /// Evaluates the Jacobian at `(t, x)` and takes its diagonal into `d_min`.
    fn evaluate_jacobian(&mut self, core: &mut Core, t: f64, x: &[f64]) {
        core.inputs.eval(t, Side::Right, &mut core.u);
        core.sys.jacobian(t, x, &core.u, &mut self.jac);
        core.stats.jac_evals += 1;
        self.since_jacobian = 0;
        for (d, k) in self.d_min.iter_mut().zip(&self.diag) {
            if let Some(k) = *k {
                let v = self.jac[k];
                // A value that is not a number is left to the finite check of the states.
                if v < *d {
                    *d = v;
                }
            }
        }
    }

    /// The stiff states from `d_min`, the step and the positions.
    fn update_stiff(&mut self) {
        self.stiff.clear();
        if self.h > 0.0 {
            for (i, &d) in self.d_min.iter().enumerate() {
                if !self.is_position[i] && self.h * d < -VERLET_STIFF {
                    self.stiff.push((i, d));
                }
            }
        }
        self.stiff_new.resize(self.stiff.len(), 0.0);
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
        if !self.candidates.is_empty() || self.diag.iter().any(Option::is_some) {
            self.evaluate_jacobian(core, t, x);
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
        self.is_position = is_position;
        self.update_stiff();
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
///
/// Stiff states. A non-position state whose Jacobian diagonal `D` has been seen with `h D <
/// -VERLET_STIFF` in this run (`D` the most negative value seen, at the restarts and every
/// `VERLET_REFRESH` steps) is integrated by the trapezoidal rule linearised about the predictor,
/// `s1 = s0 + h/2 (k1_s + f1_s + D (s1 - s~))`, solved for `s1`; then `f1` is corrected to the
/// linearised derivative at the new value, `f1_j += J_js (s1 - s~)` over the state's Jacobian
/// column (`D` on the diagonal), before the other states take their trapezoidal step with it. On
/// `s' = D s` this is the trapezoidal rule exactly (A-stable, `R = (1 + hD/2)/(1 - hD/2)`); with
/// the true slope `a D` for any `a` in `[0, 1]` (a friction contact that slips: `a = 0`) the step
/// with its reused derivative stays stable at every `h D` (the 2x2 map of `(s, k)` has spectral
/// radius at most 1, checked over `h D` up to -50) and consistent (a constant derivative is
/// integrated exactly), which is why `D` is the stiffest value seen and not the latest. A slope
/// steeper than `D` (a state that became stiff between two Jacobians) is not covered: it is
/// caught at the next refresh. Without stiff states the step is the plain Verlet step, to the bit.
#[allow(clippy::too_many_arguments)]
pub(crate) fn verlet_step(
    core: &mut Core,
    t0: f64,
    x0: &[f64],
    k1: &[f64],
    h: f64,
    w: &mut VerletWork,
    x1: &mut [f64],
    f1: &mut [f64],
) -> Result<(), SolveError> {
    w.since_jacobian += 1;
    if w.since_jacobian >= VERLET_REFRESH && w.diag.iter().any(Option::is_some) {
        w.evaluate_jacobian(core, t0, x0);
        w.update_stiff();
    }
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
    for (m, &(i, d)) in w.stiff.iter().enumerate() {
        w.stiff_new[m] = (x0[i] + hh * (k1[i] + f1[i]) - hh * d * x1[i]) / (1.0 - hh * d);
    }
    for (m, &(i, d)) in w.stiff.iter().enumerate() {
        let delta = w.stiff_new[m] - x1[i];
        f1[i] += d * delta;
        for &(j, k) in &w.col_entries[w.col_ptr[i]..w.col_ptr[i + 1]] {
            if !w.is_position[j] {
                f1[j] += w.jac[k] * delta;
            }
        }
    }
    for &(a, b) in &w.others {
        for i in a..b {
            x1[i] = x0[i] + hh * (k1[i] + f1[i]);
        }
    }
    for (m, &(i, _)) in w.stiff.iter().enumerate() {
        x1[i] = w.stiff_new[m];
    }
    Ok(())
}
