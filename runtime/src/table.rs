//! The evaluation of an interpolation table, over slices so that generated code can call it on
//! static arrays without allocating; the compiler's interpreter calls the very same function.

/// The derivative of order `order` (0 is the value) of a table at `x`, over the knots `xs`, values
/// `ys` and (for PCHIP, `pchip == true`) knot slopes `ds`. Binary search, no allocation. Slices of
/// unequal length are cut to the shortest; no knots give NaN, one knot the constant value.
///
/// - Linear: straight segments between knots. The slope at a knot is that of the segment to its
///   right (to its left at the last knot). Derivatives of order 2 and more are 0.
/// - PCHIP: the cubic Hermite segment through the two knots with their slopes `ds`. Derivatives of
///   order 0 to 3 exist; at a knot, orders 2 and 3 are those of the segment to the right (left at
///   the last knot).
///
/// Outside `[x0, xn]` both kinds extrapolate linearly with the end slope, so value and first
/// derivative are continuous there and orders 2 and more are 0. A NaN argument gives NaN.
pub fn eval_table(xs: &[f64], ys: &[f64], ds: &[f64], pchip: bool, order: u8, x: f64) -> f64 {
    let n = if pchip { xs.len().min(ys.len()).min(ds.len()) } else { xs.len().min(ys.len()) };
    if x.is_nan() || n == 0 {
        return f64::NAN;
    }
    if n == 1 {
        return if order == 0 { ys[0] } else { 0.0 };
    }
    let (xs, ys) = (&xs[..n], &ys[..n]);
    let secant = |k: usize| (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k]);
    // Outside the knots the table extrapolates linearly.
    let outside = if x < xs[0] {
        Some((xs[0], ys[0], if pchip { ds[0] } else { secant(0) }))
    } else if x > xs[n - 1] {
        Some((xs[n - 1], ys[n - 1], if pchip { ds[n - 1] } else { secant(n - 2) }))
    } else {
        None
    };
    if let Some((x0, y0, d0)) = outside {
        return match order {
            0 => y0 + d0 * (x - x0),
            1 => d0,
            _ => 0.0,
        };
    }
    // The segment is k with xs[k] <= x < xs[k+1], or the last one at the last knot.
    let k = xs.partition_point(|&v| v <= x).saturating_sub(1).min(n - 2);
    let s = x - xs[k];
    if !pchip {
        let m = secant(k);
        return match order {
            0 => ys[k] + m * s,
            1 => m,
            _ => 0.0,
        };
    }
    let d0 = ds[k];
    let (c2, c3) = pchip_segment(xs, ys, ds, k);
    match order {
        0 => ys[k] + s * (d0 + s * (c2 + s * c3)),
        1 => d0 + s * (2.0 * c2 + 3.0 * c3 * s),
        2 => 2.0 * c2 + 6.0 * c3 * s,
        3 => 6.0 * c3,
        _ => 0.0,
    }
}

/// The coefficients `(c2, c3)` of PCHIP segment `k` (from knot `k` to `k + 1`), on which the table is
/// `ys[k] + ds[k]*s + c2*s^2 + c3*s^3` with `s = x - xs[k]`. [`eval_table`] evaluates segments with
/// them, and the JIT, which inlines small tables, takes its constants from here, so that both round
/// alike. `k + 1` must index all three slices.
pub fn pchip_segment(xs: &[f64], ys: &[f64], ds: &[f64], k: usize) -> (f64, f64) {
    let h = xs[k + 1] - xs[k];
    let delta = (ys[k + 1] - ys[k]) / h;
    let (d0, d1) = (ds[k], ds[k + 1]);
    let c2 = (3.0 * delta - 2.0 * d0 - d1) / h;
    let c3 = (d0 + d1 - 2.0 * delta) / (h * h);
    (c2, c3)
}
