"""The conveyor's right-hand side (common.conveyor_rhs) as one loop compiled by numba: SciPy's
compiled right-hand side. The same equations term by term, written per element instead of over
whole arrays, for the terms this scenario has: no shearer travel (v_sh = 0), no blockage, no
external forces, no snaking (`Rhs` refuses parameters that would need them). bench.py's
equivalence check compares it with `afc model eval` like the other peers.
"""
import math

import numba
import numpy as np

import common as C


def drive_params(p):
    """The drive's parameters as the kernel reads them."""
    return np.array([p.x_M, p.x_ls, p.x_lr, p.w, p.w_b, p.r_s, p.r_r, p.P, p.T_b, p.w_small, p.s_hold, p.w_d,
                     p.M_m, p.M_t, p.N, p.b_e, 2 * math.pi * 50.0 - p.w])


TD = np.array([C.TD_X, C.TD_Y, C.TD_D])


@numba.njit(cache=True, fastmath=False)
def pchip(x):
    xs, ys, ds = TD[0], TD[1], TD[2]
    n = xs.shape[0]
    if x < xs[0]:
        return ys[0] + ds[0] * (x - xs[0])
    if x > xs[n - 1]:
        return ys[n - 1] + ds[n - 1] * (x - xs[n - 1])
    k = n - 2
    for j in range(n - 1):
        if x < xs[j + 1]:
            k = j
            break
    h = xs[k + 1] - xs[k]
    delta = (ys[k + 1] - ys[k]) / h
    c2 = (3 * delta - 2 * ds[k] - ds[k + 1]) / h
    c3 = (ds[k] + ds[k + 1] - 2 * delta) / (h * h)
    s = x - xs[k]
    return ys[k] + s * (ds[k] + s * (c2 + s * c3))


@numba.njit(cache=True, fastmath=False)
def drive(q, x, o, fill, T_load, out):
    """drive_rhs: x = the 9 drive states from x[o], derivatives into out[o:o + 9]."""
    x_M, x_ls, x_lr, w, w_b, r_s, r_r, P, T_b = q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7], q[8]
    w_small, s_hold, w_d, M_m, M_t, N, b_e, w_supply = q[9], q[10], q[11], q[12], q[13], q[14], q[15], q[16]
    w_m, theta_v, psi_qs, psi_ds, psi_qr, psi_dr, w_t = x[o + 1], x[o + 2], x[o + 3], x[o + 4], x[o + 5], x[o + 6], x[o + 8]
    psi_mq = x_M * (psi_qs / x_ls + psi_qr / x_lr)
    psi_md = x_M * (psi_ds / x_ls + psi_dr / x_lr)
    i_qs, i_ds = (psi_qs - psi_mq) / x_ls, (psi_ds - psi_md) / x_ls
    i_qr, i_dr = (psi_qr - psi_mq) / x_lr, (psi_dr - psi_md) / x_lr
    v_qs, v_ds = math.cos(theta_v), -math.sin(theta_v)
    w_r = P / 2 * w_m
    T_e = (psi_ds * i_qs - psi_qs * i_ds) * T_b
    s = (w_m - w_t) / max(abs(w_m), w_small)
    T_fc = fill * pchip(min(s, s_hold)) * (w_m / w_d) ** 2
    out[o] = w_m
    out[o + 1] = (T_e - T_fc) / M_m
    out[o + 2] = w_supply
    out[o + 3] = w_b * (v_qs - (w / w_b) * psi_ds - r_s * i_qs)
    out[o + 4] = w_b * (v_ds + (w / w_b) * psi_qs - r_s * i_ds)
    out[o + 5] = w_b * (-((w - w_r) / w_b) * psi_dr - r_r * i_qr)
    out[o + 6] = w_b * (((w - w_r) / w_b) * psi_qr - r_r * i_dr)
    out[o + 7] = w_t
    out[o + 8] = (T_fc - T_load / N - b_e * w_t) / M_t


@numba.njit(cache=True, fastmath=False)
def rhs(s, fill, M_jam, c, jam, q_mg, q_tg, out):
    """The whole right-hand side into `out` (afc's state order). c: the chain's constants (Rhs)."""
    n = jam.shape[0]
    m, k, cd, delta, L_afc, PCD, eta_sp, k_t, c_t = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8]
    g, mu_c, mu_coal, mu_cb, v_eps, L_eng, L_w, L_chain, l = c[9], c[10], c[11], c[12], c[13], c[14], c[15], c[16], c[17]
    sin_a, cos_a, l_d = c[18], c[19], c[20]
    theta_MG, theta_TG = s[0], s[1]
    w_MG, w_TG = s[3 + 8] / q_mg[14], s[12 + 8] / q_tg[14]
    x0, v0, m0 = 21, 21 + n, 21 + 2 * n
    # The last link's tension first: element 1 reads T[n] as T[i-1].
    e = s[x0] - s[x0 + n - 1] + n * delta
    T_prev = k * e + cd * (s[v0] - s[v0 + n - 1]) if e >= 0 else 0.0
    sum_MG, sum_TG = 0.0, 0.0
    for i in range(n):
        j = i + 1 if i < n - 1 else 0
        x, v = s[x0 + i], s[v0 + i]
        e = s[x0 + j] - x + (n * delta if i == n - 1 else 0.0)
        T = k * e + cd * (s[v0 + j] - v) if e >= 0 else 0.0
        a = i * l + x
        X = a - L_chain * math.floor(a / L_chain)
        gap_MG = i * delta + PCD / 2 * theta_MG - x
        gap_TG = i * delta + PCD / 2 * theta_TG - x
        on_MG = X >= L_afc and X < L_afc + L_w
        s_MG = min(max(min(X - L_afc, L_afc + L_w - X) / L_eng, 0.0), 1.0)
        s_TG = min(max(min(X - (L_chain - L_w), L_chain - X) / L_eng, 0.0), 1.0)
        F_MG = s_MG * s_MG * (3 - 2 * s_MG) * (k_t * gap_MG + c_t * (PCD / 2 * w_MG - v)) if on_MG and gap_MG >= 0 else 0.0
        F_TG = s_TG * s_TG * (3 - 2 * s_TG) * (k_t * gap_TG + c_t * (PCD / 2 * w_TG - v)) if X >= L_chain - L_w and gap_TG >= 0 else 0.0
        top = X < L_afc
        d = 1.0 if top else (-1.0 if (X >= L_afc + L_w and X < L_chain - L_w) else 0.0)
        mu_l = mu_coal if top else mu_cb
        m_load = s[m0 + i]
        m_add = m_load + jam[i] * M_jam
        M = m + m_add
        r_out = max(v, 0.0) * m_load / l_d if on_MG else 0.0
        th = math.tanh(v / v_eps)
        F_g = d * M * g * sin_a
        F_f = abs(d) * (mu_c * m + mu_l * m_add) * g * cos_a * th
        out[x0 + i] = v
        out[v0 + i] = (T - T_prev + F_MG + F_TG + F_g - F_f) / M
        out[m0 + i] = -r_out
        sum_MG += F_MG
        sum_TG += F_TG
        T_prev = T
    out[0], out[1], out[2] = w_MG, w_TG, 0.0
    drive(q_mg, s, 3, fill, (PCD / 2) * sum_MG / eta_sp / 2, out)
    drive(q_tg, s, 12, fill, (PCD / 2) * sum_TG / eta_sp, out)


class Rhs:
    """The compiled right-hand side for the chain parameters `p` (common.ChainParams)."""

    def __init__(self, p):
        if p.snake or p.lam_coal or p.lam_cb or np.any(p.blk) or np.any(p.F_ext):
            raise SystemExit("numba_conveyor models no snaking, coal, blockage or external forces")
        self.c = np.array([p.m, p.k, p.c, p.delta, p.L_afc, p.PCD, p.eta_sp, p.k_t, p.c_t, p.g, p.mu_c, p.mu_coal,
                           p.mu_cb, p.v_eps, p.L_eng, p.L_w, p.L_chain, p.l, p.sin_a, p.cos_a, p.l_d])
        self.jam, self.q_mg, self.q_tg = p.jam.astype(float), drive_params(p.mg), drive_params(p.tg)
        self.n_states = 21 + 3 * p.n
        self.nfev = 0

    def __call__(self, s, fill, M_jam):
        out = np.empty(self.n_states)
        rhs(np.ascontiguousarray(s, dtype=float), fill, M_jam, self.c, self.jam, self.q_mg, self.q_tg, out)
        self.nfev += 1
        return out
