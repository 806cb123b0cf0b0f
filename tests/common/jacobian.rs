//! A check of a Jacobian entry by entry against central differences of the right-hand side, each
//! entry against its own scale, so that small entries next to large ones (the chain's damping c/M,
//! 1.4-6.3 1/s, beside its stiffness 2k/M, 9.35e7 1/s) are checked as strictly as the large ones.
//!
//! Error model. A central difference with step h, D(h) = (f(x + h) - f(x - h))/(2h), differs from the
//! derivative by the truncation error f'''h^2/6 + O(h^4) and by the rounding of f over 2h.
//! Dividing the step by q = 1.7 divides the truncation error by q^2 = 2.89, so |D(h) - D(h/q)| is
//! 1.89 times D(h/q)'s truncation error as long as truncation dominates; once rounding dominates,
//! the difference is of the size of the rounding of both. Either way 2|D(h) - D(h/q)| bounds the
//! error of D(h/q). The step is chosen per entry, from steps 1.7^-k apart over six decades, where
//! that estimate is smallest (where truncation and rounding balance). The tolerance of an entry is then that estimate
//! plus `rel` of its value plus the rounding floor of the step (f's measured rounding over 2h); it does not
//! depend on the other entries of the row. An entry is *checked* when that tolerance is below half its
//! value: setting it to zero (dropping the term) would then fail.

#![allow(dead_code)]

/// One entry that differs from the differences by more than its tolerance.
#[derive(Debug)]
pub struct Mismatch {
    pub row: usize,
    pub col: usize,
    pub generated: f64,
    pub difference: f64,
    pub tolerance: f64,
}

/// The outcome of a check: the entries that failed, and the nonzero entries whose tolerance was not
/// below half their value (too small to tell from zero at this point). Entries below 1e-9 of their
/// row's largest are counted apart (`negligible`): they change that row's part of a Newton step by
/// less than 1e-9, far below any integrator tolerance (the smallest entries the issue is about, the
/// damping c/M, are 6.7e-8 of the chain row's 2k/M), and they arise where a tooth's ramp weight is
/// a few 1e-14 at a random point.
#[derive(Debug, Default)]
pub struct Report {
    pub mismatches: Vec<Mismatch>,
    pub unresolved: Vec<(usize, usize, f64, f64)>,
    /// The nonzero entries that were resolved, so a test can say how many it checked.
    pub checked: usize,
    /// Unresolved entries below 1e-9 of their row's largest.
    pub negligible: usize,
}

/// The central differences of one column at one step, and the rounding floor of each.
pub struct Step {
    pub d: Vec<f64>,
    pub noise: Vec<f64>,
}

/// Central differences of every column at steps `h0 * 1.7^k`, k = 13 down to -12 (three decades
/// each side of `h0 = 1e-6*max(|x_c|, x_min)`: coarser steps reach past the switches of the models,
/// where a difference of zero on a flat side agrees with itself), coarsest first, returned as
/// `steps[c][k]`. The ratio is 1.7 rather than 2: a state that enters through a large
/// intermediate (X = x + L_chain, 528 m) has its perturbation rounded to that intermediate's ulps,
/// and with steps a power of 2 apart that rounding repeats from step
/// to step and looks like agreement.
pub fn differences(rhs: &dyn Fn(&[f64], &mut [f64]), x: &[f64], x_min: f64) -> Vec<Vec<Step>> {
    let n = x.len();
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    // The rounding of f at x, measured: the largest change of f when every state moves by a few
    // ulps (random signs). It is set by the intermediate terms f sums, which can be far larger than
    // f (a tension difference of 1e-14 of its tensions, a coupling torque over its inertia), so a
    // bound from |f| alone would let rounding pass for accuracy at small steps.
    let mut f0 = vec![0.0; n];
    rhs(x, &mut f0);
    let mut sigma = vec![0.0f64; n];
    let mut bits = 0x2545_f491_4f6c_dd1du64;
    for _ in 0..8 {
        let xr: Vec<f64> = x
            .iter()
            .map(|v| {
                bits ^= bits << 13;
                bits ^= bits >> 7;
                bits ^= bits << 17;
                v * (1.0 + if bits & 1 == 0 { 4.0 } else { -4.0 } * f64::EPSILON)
            })
            .collect();
        rhs(&xr, &mut fp);
        for r in 0..n {
            sigma[r] = sigma[r].max((fp[r] - f0[r]).abs());
        }
    }
    (0..n)
        .map(|c| {
            let h0 = 1e-6 * x[c].abs().max(x_min);
            (-13..=12)
                .map(|k| {
                    let h = h0 * 1.7f64.powi(-k);
                    let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
                    xp[c] += h;
                    xm[c] -= h;
                    // The step actually taken, after the rounding of x +- h.
                    let h2 = xp[c] - xm[c];
                    rhs(&xp, &mut fp);
                    rhs(&xm, &mut fm);
                    Step {
                        d: (0..n).map(|r| (fp[r] - fm[r]) / h2).collect(),
                        noise: (0..n)
                            .map(|r| (8.0 * f64::EPSILON * (fp[r].abs() + fm[r].abs()) + 4.0 * sigma[r]) / h2)
                            .collect(),
                    }
                })
                .collect()
        })
        .collect()
}

/// The best difference of entry (r, c) and its error estimate, from `differences`. The estimate at
/// a step is taken from both neighbours (the larger of the two changes), so that a step where
/// rounding noise happens to agree with one neighbour, or where a coarser step crosses a switch of
/// the model, is not mistaken for an accurate one: three steps must agree.
pub fn estimate(steps: &[Vec<Step>], r: usize, c: usize) -> (f64, f64) {
    let steps = &steps[c];
    let mut best = (f64::NAN, f64::INFINITY);
    for k in 1..steps.len() - 1 {
        let (coarse, mid, fine) = (steps[k - 1].d[r], steps[k].d[r], steps[k + 1].d[r]);
        let err = 2.0 * (coarse - mid).abs().max((mid - fine).abs()) + steps[k].noise[r];
        if err < best.1 {
            best = (mid, err);
        }
    }
    best
}

/// Checks the dense Jacobian `dense` (row-major, n x n) against `diffs`, entry by entry, to `rel` of
/// each entry plus its error estimate.
pub fn check(diffs: &[Vec<Step>], dense: &[f64], rel: f64) -> Report {
    let n = diffs.len();
    let mut report = Report::default();
    for r in 0..n {
        let row_max = (0..n).map(|c| dense[r * n + c].abs()).fold(0.0, f64::max);
        for c in 0..n {
            let j = dense[r * n + c];
            let (d, err) = estimate(diffs, r, c);
            let tolerance = rel * j.abs().max(d.abs()) + err;
            if (d - j).abs() > tolerance {
                report.mismatches.push(Mismatch { row: r, col: c, generated: j, difference: d, tolerance });
            }
            if j != 0.0 {
                if rel * j.abs() + err < 0.5 * j.abs() {
                    report.checked += 1;
                } else if j.abs() < 1e-9 * row_max {
                    report.negligible += 1;
                } else {
                    report.unresolved.push((r, c, j, err));
                }
            }
        }
    }
    report
}

/// A row-major dense copy of a sparse Jacobian.
pub fn dense(n: usize, row_ptr: &[usize], col_idx: &[usize], values: &[f64]) -> Vec<f64> {
    let mut d = vec![0.0; n * n];
    for r in 0..n {
        for k in row_ptr[r]..row_ptr[r + 1] {
            d[r * n + col_idx[k]] = values[k];
        }
    }
    d
}
