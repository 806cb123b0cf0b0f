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

/// The 180 degree wrap of a sprocket, `pi*PCD/2`.
pub fn l_w() -> f64 {
    std::f64::consts::PI * PCD / 2.0
}

/// The chain loop, `2*L_afc + 2*L_w`.
pub fn l_chain() -> f64 {
    2.0 * L_AFC + 2.0 * l_w()
}

/// Tooth forces on each element, computed from the state: (MG, TG), docs/physics.md §8.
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
        if xg >= L_AFC && xg < L_AFC + lw && gm >= 0.0 {
            fm[i] = K_T * gm + C_T * (PCD / 2.0 * w_mg - v[i]);
        }
        if xg >= lc - lw && gt >= 0.0 {
            ft[i] = K_T * gt + C_T * (PCD / 2.0 * w_tg - v[i]);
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
