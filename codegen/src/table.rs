//! Interpolation tables: `table NAME(x) = linear [...]` and `= pchip [...]`.
//!
//! This module owns the table data, its validation and the knot slopes of monotone piecewise cubic
//! Hermite interpolation (PCHIP). The evaluation of a table and of its derivatives is
//! [`eval_table`], defined in the run-time crate `afc_runtime` because generated code calls it on
//! static arrays; the interpreter calls the very same function through [`TableData::eval`].
//!
//! - `Linear`: straight segments between knots. The slope at a knot is that of the segment to its
//!   right (to its left at the last knot). Derivatives of order 2 and more are 0.
//! - `Pchip`: the Fritsch-Carlson slopes exactly as SciPy's `PchipInterpolator` computes them: a
//!   weighted harmonic mean of the neighbouring secant slopes at interior knots (0 where the data
//!   turn or are flat), and the one-sided three-point estimate with shape preservation at the two
//!   ends (SciPy's `_edge_case`, after Moler's `pchiptx`). With only two knots the table is a
//!   line. The interpolant is C1 and monotone wherever the data are. Derivatives of order 0 to 3
//!   exist; at a knot, orders 2 and 3 are those of the segment to the right (left at the last knot).
//!
//! Outside `[x0, xn]` both kinds extrapolate linearly with the end slope, so value and first
//! derivative are continuous there and orders 2 and more are 0. A NaN argument gives NaN.

pub use afc_runtime::eval_table;
use afc_runtime::sign;

/// How a table interpolates between its knots.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Interp {
    Linear,
    Pchip,
}

/// A validated table: knots, values and knot slopes.
#[derive(Clone, Debug, PartialEq)]
pub struct TableData {
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
    /// The slope at each knot: the Hermite slopes for `Pchip`; for `Linear`, the slope of the
    /// segment to the right of the knot (to the left at the last knot).
    pub ds: Vec<f64>,
    pub interp: Interp,
}

impl TableData {
    /// Checks the knots (at least two, finite, `xs` strictly increasing, as many values as knots)
    /// and computes the slopes.
    pub fn new(xs: Vec<f64>, ys: Vec<f64>, interp: Interp) -> Result<Self, String> {
        if xs.len() != ys.len() {
            return Err(format!("a table needs as many values as knots, not {} and {}", ys.len(), xs.len()));
        }
        if xs.len() < 2 {
            return Err(format!("a table needs at least two points, not {}", xs.len()));
        }
        if let Some(k) = xs.iter().chain(&ys).position(|v| !v.is_finite()) {
            let (what, i) = if k < xs.len() { ("x", k) } else { ("y", k - xs.len()) };
            return Err(format!("table point {} has a non-finite {what}", i + 1));
        }
        if let Some(i) = xs.windows(2).position(|w| w[1] <= w[0]) {
            return Err(format!(
                "table knots must be strictly increasing, but point {} (x = {}) does not exceed point {} (x = {})",
                i + 2,
                xs[i + 1],
                i + 1,
                xs[i]
            ));
        }
        let ds = match interp {
            Interp::Linear => linear_slopes(&xs, &ys),
            Interp::Pchip => pchip_slopes(&xs, &ys),
        };
        Ok(TableData { xs, ys, ds, interp })
    }

    /// The derivative of order `order` (0 is the value) at `x`.
    pub fn eval(&self, order: u8, x: f64) -> f64 {
        eval_table(&self.xs, &self.ys, &self.ds, self.interp == Interp::Pchip, order, x)
    }
}

/// The slope of the segment to the right of each knot (left at the last).
fn linear_slopes(xs: &[f64], ys: &[f64]) -> Vec<f64> {
    let n = xs.len();
    let m: Vec<f64> = (0..n.saturating_sub(1)).map(|k| (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k])).collect();
    (0..n).map(|k| m.get(k).or(m.last()).copied().unwrap_or(0.0)).collect()
}

/// SciPy's `PchipInterpolator._edge_case`: the one-sided three-point slope at an end, with
/// `h0, m0` the end interval and `h1, m1` its neighbour.
fn pchip_edge(h0: f64, h1: f64, m0: f64, m1: f64) -> f64 {
    let d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1);
    if sign(d) != sign(m0) {
        0.0
    } else if sign(m0) != sign(m1) && d.abs() > 3.0 * m0.abs() {
        3.0 * m0
    } else {
        d
    }
}

/// The Fritsch-Carlson knot slopes, as SciPy's `PchipInterpolator._find_derivatives`.
pub fn pchip_slopes(xs: &[f64], ys: &[f64]) -> Vec<f64> {
    let n = xs.len().min(ys.len());
    if n < 2 {
        return vec![0.0; n];
    }
    let h: Vec<f64> = (0..n - 1).map(|k| xs[k + 1] - xs[k]).collect();
    let m: Vec<f64> = (0..n - 1).map(|k| (ys[k + 1] - ys[k]) / h[k]).collect();
    if n == 2 {
        return vec![m[0], m[0]];
    }
    let mut d = vec![0.0; n];
    for k in 1..n - 1 {
        let (m0, m1) = (m[k - 1], m[k]);
        if sign(m0) != sign(m1) || m0 == 0.0 || m1 == 0.0 {
            d[k] = 0.0;
        } else {
            let w1 = 2.0 * h[k] + h[k - 1];
            let w2 = h[k] + 2.0 * h[k - 1];
            let whmean = (w1 / m0 + w2 / m1) / (w1 + w2);
            d[k] = 1.0 / whmean;
        }
    }
    d[0] = pchip_edge(h[0], h[1], m[0], m[1]);
    d[n - 1] = pchip_edge(h[n - 2], h[n - 3], m[n - 2], m[n - 3]);
    d
}
