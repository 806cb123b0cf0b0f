//! The thesis' chain data (docs/physics.md §7-8) and a hand computation of the sprocket tooth forces, shared
//! by the conveyor tests (tests/conveyor.rs, tests/conveyor_cst.rs) as the independent side of their
//! checks against the generated models.

#![allow(dead_code)]

use super::Rng;

pub const K: f64 = 2.6e9;
pub const F_PRE: f64 = 30e3;
pub const L_AFC: f64 = 263.0;
pub const PCD: f64 = 0.648;
pub const ETA_SP: f64 = 0.85;
pub const K_T: f64 = 4e9;
pub const C_T: f64 = 550.0;
pub const G: f64 = 9.8;
pub const GRAD: f64 = 0.04;
pub const MU_C: f64 = 0.25;
/// The length of the engagement ramps at each end of a wrap.
pub const L_ENG: f64 = 0.05;

/// The 180 degree wrap of a sprocket, `pi*PCD/2`.
pub fn l_w() -> f64 {
    std::f64::consts::PI * PCD / 2.0
}

/// The chain loop, `2*L_afc + 2*L_w`.
pub fn l_chain() -> f64 {
    2.0 * L_AFC + 2.0 * l_w()
}

/// The engagement weight of a wrap `[a, b)` at the global position `xg`, and its slope dw/dX:
/// the smoothstep w = s^2*(3 - 2s) of s = (distance to the nearer end of the wrap)/L_eng, s clamped to
/// [0, 1], so dw/dX = +-6s(1 - s)/L_eng inside the ramps (+ at the entry, - at the exit), docs/physics.md §8.
pub fn engagement(xg: f64, a: f64, b: f64, l_eng: f64) -> (f64, f64) {
    if xg < a || xg >= b {
        return (0.0, 0.0);
    }
    let (dist, sign) = if xg - a <= b - xg { (xg - a, 1.0) } else { (b - xg, -1.0) };
    let s = dist / l_eng;
    if s >= 1.0 {
        (1.0, 0.0)
    } else {
        (s * s * (3.0 - 2.0 * s), sign * 6.0 * s * (1.0 - s) / l_eng)
    }
}

/// Tooth forces on each element, computed from the state: (MG, TG), docs/physics.md §8, with the
/// engagement ramps of length L_ENG.
pub fn tooth_forces(
    x: &[f64],
    v: &[f64],
    th_mg: f64,
    w_mg: f64,
    th_tg: f64,
    w_tg: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    let (l, lc, lw) = (l_chain() / n as f64, l_chain(), l_w());
    let delta = F_PRE / K;
    let (mut fm, mut ft) = (vec![0.0; n], vec![0.0; n]);
    for i in 0..n {
        let xg = (i as f64 * l + x[i]).rem_euclid(lc);
        let gm = i as f64 * delta + PCD / 2.0 * th_mg - x[i];
        let gt = i as f64 * delta + PCD / 2.0 * th_tg - x[i];
        if gm >= 0.0 {
            fm[i] = engagement(xg, L_AFC, L_AFC + lw, L_ENG).0 * (K_T * gm + C_T * (PCD / 2.0 * w_mg - v[i]));
        }
        if gt >= 0.0 {
            ft[i] = engagement(xg, lc - lw, lc, L_ENG).0 * (K_T * gt + C_T * (PCD / 2.0 * w_tg - v[i]));
        }
    }
    (fm, ft)
}

/// A chain of `n` elements with element n/2 + 1 in the MG wrap and element 1 in the TG wrap, every
/// tooth at sprocket angle `theta` behind its element by about 1e-4 m, speeds near 0.5 m/s.
/// Returns (x, v, theta).
pub fn engaged_state(n: usize, rng: &mut Rng) -> (Vec<f64>, Vec<f64>, f64) {
    let delta = F_PRE / K;
    let s = -0.5; // shifts element n/2 + 1 from X = L_chain/2 = L_afc + L_w back into the MG wrap
    let x: Vec<f64> = (0..n).map(|i| i as f64 * delta + s + rng.range(-2e-5, 2e-5)).collect();
    let v: Vec<f64> = (0..n).map(|_| 0.5 + rng.range(-0.01, 0.01)).collect();
    (x, v, (s + 1e-4) / (PCD / 2.0))
}
