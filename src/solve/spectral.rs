//! RK4's stability check: the spectral radius of the model's sparse Jacobian, estimated by power
//! iteration, and the thresholds that turn it into a refusal or a warning.
//!
//! The classical RK4 step multiplies a mode `exp(lambda t)` by `R(h lambda)`, with
//! `R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24`; it is stable while `|R(h lambda)| <= 1`. That region
//! reaches [`RK4_REAL_LIMIT`] on the negative real axis and `2 sqrt 2 = 2.828` on the imaginary
//! axis; in the left half plane its boundary lies between 2.61 (at 122.5 degrees from the positive
//! real axis) and 2.95 (at 100 degrees) from the origin. The power iteration gives the size
//! `rho = max |lambda|` of the Jacobian's eigenvalues but not their direction, so the stability
//! bound is taken as `RK4_REAL_LIMIT / rho`, the limit for a real (damped) mode, which is within 6 %
//! of the limit in every direction of the left half plane:
//!
//! The thresholds are about accuracy as much as stability, because the fastest mode of a drive is
//! often physics, not a parasitic stiffness: on `fc_bench` it is the motor's rotor flux turning at
//! the rotor's electrical speed (`rho` from 56 1/s at standstill to about 320 1/s near synchronous
//! speed). The error of one step on a mode, `|R(z) - exp(z)| / |exp(z)|` with `z = h lambda`, is
//! 1-2 % at `|z| = 1`, 8-23 % at 1.5 and 60-300 % at 2.23, depending on the direction:
//!
//! - a step above [`RK4_REFUSE`] = 0.8 times the bound (`h rho > 2.23`) is refused: within 15 %
//!   of the radius 2.61 up to which stability is certain (less with the estimate's few per cent of
//!   error), and wrong by more than half on the fastest mode in every direction. This is what
//!   happened on `fc_bench_startup` at 0.01 s: `h rho` reached 2.46 as the motor ran up, and the
//!   motor speed ended at 114 rad/s instead of 157, with the flux turning in 2.5 steps a period;
//! - a step above [`RK4_WARN`] = 0.5 times the bound (`h rho > 1.39`) runs with a warning: the
//!   fastest mode is off by 5-20 % a step, harmless for a stiff, damped mode that carries no
//!   physics, wrong for one that does;
//! - below it the fastest mode is resolved to a few per cent a step. At the thesis' 1e-5 s the
//!   shipped conveyors have `h rho` well below 0.1.
//!
//! The Jacobian changes along the run (the rotor's speed turns the flux), so the check is repeated
//! every hundredth of the time span (and at most every 100 steps), not only at the start; a
//! refusal names the time.
//!
//! The estimate: `rho` is the geometric mean growth `|J v_{k+1}| / |J v_k|` over iterations 100 to
//! 300 from a fixed pseudo-random start. A pair of complex eigenvalues makes single ratios
//! oscillate, but their product over many steps grows like `rho^k`; the error of the mean is about
//! `ln(kappa) / 200` for an eigenvector basis of condition `kappa` (a chain's mode `(phi, i omega
//! phi)` has `kappa ~ omega`; 5 % at 1e4 rad/s). A sub-dominant eigenvalue close to `rho` pulls the
//! estimate only towards itself, so the error stays small; Gershgorin's row sums, which Verlet uses
//! on the position block alone, overstate `rho` of a whole drive's Jacobian several times (the
//! motor's flux rows mix quantities of very different size), which would refuse good steps.

/// How far RK4's stability region reaches along the negative real axis: the root of
/// `R(-x) = 1` with `R` the RK4 stability polynomial (see the module documentation).
pub const RK4_REAL_LIMIT: f64 = 2.785_293_563;
/// RK4 refuses a step above this multiple of its stability bound `RK4_REAL_LIMIT / rho`.
pub const RK4_REFUSE: f64 = 0.8;
/// RK4 warns about a step above this multiple of its stability bound.
pub const RK4_WARN: f64 = 0.5;

/// Iterations before the growth is measured, and iterations over which it is averaged (even, so
/// that the two-step cycles of oscillating modes cancel).
const WARM_UP: usize = 100;
const MEASURED: usize = 200;

/// The spectral radius of the `n` x `n` matrix with CSR pattern `(row_ptr, cols)` and values
/// `vals`, estimated by power iteration (see the module documentation); `None` when a value is
/// not finite. Entries whose column is out of range are ignored.
pub(crate) fn spectral_radius(n: usize, row_ptr: &[usize], cols: &[usize], vals: &[f64]) -> Option<f64> {
    if vals.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let rows = n.min(row_ptr.len().saturating_sub(1));
    if rows == 0 {
        return Some(0.0);
    }
    // A fixed pseudo-random start (splitmix64), so that the estimate is the same on every run.
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut v: Vec<f64> = (0..n)
        .map(|_| {
            seed = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = seed;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect();
    let norm = |x: &[f64]| x.iter().map(|a| a * a).sum::<f64>().sqrt();
    let n0 = norm(&v);
    v.iter_mut().for_each(|a| *a /= n0);
    let mut w = vec![0.0; n];
    let mut log_growth = 0.0;
    for it in 0..WARM_UP + MEASURED {
        for r in 0..rows {
            let (a, b) = (row_ptr[r], row_ptr[r + 1].min(cols.len()).min(vals.len()));
            w[r] = (a..b).filter(|&k| cols[k] < n).map(|k| vals[k] * v[cols[k]]).sum();
        }
        let g = norm(&w);
        if g == 0.0 {
            // The start lies in the null space of a power of J: for a generic start only a
            // nilpotent matrix (every eigenvalue 0) does that.
            return Some(0.0);
        }
        if !g.is_finite() {
            return None;
        }
        if it >= WARM_UP {
            log_growth += g.ln();
        }
        for (vi, wi) in v.iter_mut().zip(&w) {
            *vi = wi / g;
        }
    }
    Some((log_growth / MEASURED as f64).exp())
}

/// The largest of 1, 2 and 5 times a power of ten that is at most `x` (a step to suggest).
pub fn round_down_125(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let p = 10f64.powf(x.log10().floor());
    let m = x / p;
    let d = if m >= 5.0 {
        5.0
    } else if m >= 2.0 {
        2.0
    } else {
        1.0
    };
    // Written as a number with a few digits, so that 2e-3 is not 0.0020000000000000005.
    format!("{:.3e}", d * p).parse().unwrap_or(d * p)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Dense rows as CSR.
    fn csr(m: &[&[f64]]) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
        let (mut rp, mut c, mut v) = (vec![0], Vec::new(), Vec::new());
        for row in m {
            for (j, &x) in row.iter().enumerate() {
                if x != 0.0 {
                    c.push(j);
                    v.push(x);
                }
            }
            rp.push(c.len());
        }
        (rp, c, v)
    }

    #[test]
    fn the_radius_of_an_undamped_oscillator_is_its_frequency() {
        // x'' = -w^2 x: eigenvalues +-i w, and an eigenvector basis of condition w.
        let w = 1.3e4;
        let (rp, c, v) = csr(&[&[0.0, 1.0], &[-w * w, 0.0]]);
        let rho = spectral_radius(2, &rp, &c, &v).unwrap();
        assert!((rho / w - 1.0).abs() < 1e-9, "{rho}");
    }

    #[test]
    fn the_radius_of_a_damped_system_with_a_fast_real_mode() {
        // Block diagonal: a damped oscillator (eigenvalues -5 +- i 99.87, |lambda| = 100) and a
        // real mode at -300, which dominates.
        let (rp, c, v) = csr(&[&[0.0, 1.0, 0.0], &[-1e4, -10.0, 0.0], &[0.0, 0.0, -300.0]]);
        let rho = spectral_radius(3, &rp, &c, &v).unwrap();
        assert!((rho / 300.0 - 1.0).abs() < 1e-6, "{rho}");
        // A non-finite entry gives no estimate.
        assert_eq!(spectral_radius(3, &rp, &c, &[0.0, 1.0, f64::NAN, -10.0, -300.0]), None);
    }

    #[test]
    fn suggested_steps_are_round() {
        assert_eq!(round_down_125(3.9e-3), 2e-3);
        assert_eq!(round_down_125(7.3e-5), 5e-5);
        assert_eq!(round_down_125(1.0), 1.0);
        assert_eq!(round_down_125(0.0199), 0.01);
    }
}
