"""Shared parts of the peer benchmark: afc's command line, the drive equations, the pchip table,
the scenario schedules, the metrics and the comparison table.

The equations are written once against an `ops` namespace (math functions and `where`), so the same
code gives a plain-float right-hand side for SciPy and a symbolic one for CasADi. They follow
`afc model show models/fc_bench.model` term by term; `check_rhs` compares them with `afc model eval`.
"""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parent
MAIN = BENCH.parent
AFC = os.environ.get("AFC_BIN", str(Path(os.environ.get("CARGO_TARGET_DIR", "/work/target-peers")) / "release" / "afc"))
OUT = BENCH / "out"


# ---------------------------------------------------------------------------------------------
# Math namespaces: plain floats (math) and numpy arrays; peer_casadi builds the CasADi one.
class FloatOps:
    cos, sin, tanh, exp, log, sqrt, fabs = math.cos, math.sin, math.tanh, math.exp, math.log, math.sqrt, abs
    fmin, fmax = staticmethod(min), staticmethod(max)

    @staticmethod
    def where(c, a, b):
        return a if c else b


class NumpyOps:
    cos, sin, tanh, exp, log, sqrt, fabs = np.cos, np.sin, np.tanh, np.exp, np.log, np.sqrt, np.abs
    fmin, fmax, where = np.minimum, np.maximum, np.where


# ---------------------------------------------------------------------------------------------
# The pchip table of models/fluid_coupling.model, with afc's slopes (codegen/src/table.rs, which
# follows SciPy's PchipInterpolator) and linear extrapolation with the end slopes.
def pchip_slopes(xs, ys):
    h = [xs[k + 1] - xs[k] for k in range(len(xs) - 1)]
    m = [(ys[k + 1] - ys[k]) / h[k] for k in range(len(xs) - 1)]
    sgn = lambda v: (v > 0) - (v < 0)

    def edge(h0, h1, m0, m1):
        d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
        if sgn(d) != sgn(m0):
            return 0.0
        if sgn(m0) != sgn(m1) and abs(d) > 3 * abs(m0):
            return 3 * m0
        return d

    d = [0.0] * len(xs)
    for k in range(1, len(xs) - 1):
        if sgn(m[k - 1]) != sgn(m[k]) or m[k - 1] == 0 or m[k] == 0:
            continue
        w1, w2 = 2 * h[k] + h[k - 1], h[k] + 2 * h[k - 1]
        d[k] = (w1 + w2) / (w1 / m[k - 1] + w2 / m[k])
    d[0] = edge(h[0], h[1], m[0], m[1])
    d[-1] = edge(h[-1], h[-2], m[-1], m[-2])
    return d


def pchip_eval(ops, xs, ys, ds, x):
    """Value of the table at x: segment k for xs[k] <= x < xs[k+1] (the last one includes its end)."""
    n = len(xs)
    val = ys[-1] + ds[-1] * (x - xs[-1])                       # right extrapolation (x > xs[-1])
    for k in range(n - 2, -1, -1):
        h = xs[k + 1] - xs[k]
        delta = (ys[k + 1] - ys[k]) / h
        c2 = (3 * delta - 2 * ds[k] - ds[k + 1]) / h
        c3 = (ds[k] + ds[k + 1] - 2 * delta) / (h * h)
        s = x - xs[k]
        seg = ys[k] + s * (ds[k] + s * (c2 + s * c3))
        upper = (x <= xs[k + 1]) if k == n - 2 else (x < xs[k + 1])
        val = ops.where(upper, seg, val)
    return ops.where(x < xs[0], ys[0] + ds[0] * (x - xs[0]), val)


TD_X = [0.0, 0.078, 0.75, 1.0]
TD_Y = [0.0, 5122.0, 12930.0, 11400.0]
TD_D = pchip_slopes(TD_X, TD_Y)


# ---------------------------------------------------------------------------------------------
# Parameters of the fluid coupling drive (defaults of the model files, as `afc model show` lists).
class DriveParams:
    S_rated, V_rated, f_rated, P = 800e3, 3300.0, 50.0, 4.0
    R_s, X_ls, R_r, X_lr, X_m, w = 0.069, 0.869, 0.232, 0.829, 41.28, 0.0
    J_m, J_i, J_t, w_d, w_small, s_hold = 37.10, 7.0, 5.0, 155.6, 0.1, 1.0
    J_2, J_3, N_12, N, eta_gb, T_FL, w_FL = 3.0, 40.0, 5.0, 30.14, 0.95, 5122.0, 156.0
    J_1 = 1.33 - 3.0 / 5.0**2 - 40.0 / 30.14**2
    J_s, PCD = 182.0, 0.648

    def __init__(self, sp_share=0.5, J_chain=0.0):
        self.sp_share, self.J_chain = sp_share, J_chain
        self.w_b = 2 * math.pi * self.f_rated
        self.Z_b = self.V_rated**2 / self.S_rated
        self.T_b = self.S_rated / (2 * self.w_b / self.P)
        self.I_b = self.S_rated / (1.5 * math.sqrt(2 / 3) * self.V_rated)
        self.r_s, self.r_r = self.R_s / self.Z_b, self.R_r / self.Z_b
        self.x_ls, self.x_lr, self.x_m = self.X_ls / self.Z_b, self.X_lr / self.Z_b, self.X_m / self.Z_b
        self.x_M = 1 / (1 / self.x_m + 1 / self.x_ls + 1 / self.x_lr)
        self.b_e = (1 - self.eta_gb) * self.T_FL / self.w_FL
        self.M_m = self.J_m + self.J_i
        self.M_t = (self.J_t + self.J_1 + self.J_2 / self.N_12**2 + self.J_3 / self.N**2
                    + (self.sp_share * self.J_s + J_chain) / self.N**2)


def fc_bench_params():
    """fc_bench.model: the chain's share of inertia lumped into the MG drive's sprocket."""
    L_chain = 2 * 263.0 + 2 * 1.02
    return DriveParams(sp_share=0.5, J_chain=(1 / 3) * 183.0 * L_chain * (0.648 / 2) ** 2)


def motor_em(ops, p, theta_v, psi_qs, psi_ds, psi_qr, psi_dr, w_m, V=3300.0, f=50.0):
    """Flux derivatives (induction_motor_em.model), electromagnetic torque and the currents."""
    psi_mq = p.x_M * (psi_qs / p.x_ls + psi_qr / p.x_lr)
    psi_md = p.x_M * (psi_ds / p.x_ls + psi_dr / p.x_lr)
    i_qs, i_ds = (psi_qs - psi_mq) / p.x_ls, (psi_ds - psi_md) / p.x_ls
    i_qr, i_dr = (psi_qr - psi_mq) / p.x_lr, (psi_dr - psi_md) / p.x_lr
    v_qs, v_ds = (V / p.V_rated) * ops.cos(theta_v), -(V / p.V_rated) * ops.sin(theta_v)
    w_r = p.P / 2 * w_m
    d = [2 * math.pi * f - p.w,
         p.w_b * (v_qs - (p.w / p.w_b) * psi_ds - p.r_s * i_qs),
         p.w_b * (v_ds + (p.w / p.w_b) * psi_qs - p.r_s * i_ds),
         p.w_b * (-((p.w - w_r) / p.w_b) * psi_dr - p.r_r * i_qr),
         p.w_b * (((p.w - w_r) / p.w_b) * psi_qr - p.r_r * i_dr)]
    T_e = (psi_ds * i_qs - psi_qs * i_ds) * p.T_b
    return d, T_e, i_qs, i_ds


def coupling_torque(ops, p, w_m, w_t, fill):
    s = (w_m - w_t) / ops.fmax(ops.fabs(w_m), p.w_small)
    return fill * pchip_eval(ops, TD_X, TD_Y, TD_D, ops.fmin(s, p.s_hold)) * (w_m / p.w_d) ** 2


def drive_rhs(ops, p, x, fill, T_load=0.0):
    """fc_drive with states [theta_m, w_m, theta_v, psi_qs, psi_ds, psi_qr, psi_dr, theta_t, w_t]
    (afc's order); T_load is the torque on the sprocket shaft."""
    _, w_m, theta_v, psi_qs, psi_ds, psi_qr, psi_dr, _, w_t = x
    d_em, T_e, _, _ = motor_em(ops, p, theta_v, psi_qs, psi_ds, psi_qr, psi_dr, w_m)
    T_fc = coupling_torque(ops, p, w_m, w_t, fill)
    dw_m = (T_e - T_fc) / p.M_m
    dw_t = (T_fc - T_load / p.N - p.b_e * w_t) / p.M_t
    return [w_m, dw_m] + d_em + [w_t, dw_t]


DRIVE_STATES = ["drive.motor.theta_m", "drive.motor.w_m", "drive.motor.em.theta_v", "drive.motor.em.psi_qs",
                "drive.motor.em.psi_ds", "drive.motor.em.psi_qr", "drive.motor.em.psi_dr", "drive.fc.theta_t",
                "drive.fc.w_t"]


def drive_outputs(p, X):
    """T_e, i_s (RMS), w_m, w_s from a (9, m) array of drive states."""
    _, T_e, i_qs, i_ds = motor_em(NumpyOps, p, X[2], X[3], X[4], X[5], X[6], X[1])
    i_s = p.I_b / math.sqrt(2) * np.sqrt(i_qs**2 + i_ds**2)
    return {"T_e": T_e, "i_s": i_s, "w_m": X[1], "w_s": X[8] / p.N}


def fill_startup(t):
    """The fill schedule of the start-up scenarios: 0 until 5 s, a ramp to 1 at 15 s."""
    return min(max((t - 5.0) / 10.0, 0.0), 1.0)


# Segments between the fill schedule's breakpoints: (t0, t1, a, b) with fill = a + b*t on [t0, t1].
STARTUP_SEGMENTS = [(0.0, 5.0, 0.0, 0.0), (5.0, 15.0, -0.5, 0.1), (15.0, 30.0, 1.0, 0.0)]


# ---------------------------------------------------------------------------------------------
# afc.
def afc(*args, capture=True):
    return subprocess.run([AFC, *args], cwd=MAIN, check=True, capture_output=capture, text=True)


def afc_eval(model, sets, t=0.0):
    args = ["model", "eval", str(MAIN / model), "--json", "--t", repr(t)]
    for k, v in sets.items():
        args += ["--set", f"{k}={v!r}"]
    return json.loads(afc(*args).stdout)


def compare_rhs(name, mine, ref, rtol=1e-9):
    """Largest component error |a - b| / max(|b|, 1e-6*max|b|) (entries far below the vector's scale
    are compared absolutely at that scale); raises on a mismatch."""
    mine, ref = np.asarray(mine, float), np.asarray(ref, float)
    scale = np.maximum(np.abs(ref), 1e-6 * np.max(np.abs(ref)) + 1e-300)
    err = float(np.max(np.abs(mine - ref) / scale))
    ok = err <= rtol
    print(f"  rhs check {name}: max rel. error {err:.2e} ({'ok' if ok else 'MISMATCH'}, tol {rtol:g})", flush=True)
    if not ok:
        k = int(np.argmax(np.abs(mine - ref) / scale))
        raise SystemExit(f"rhs mismatch for {name}: component {k}: peer {mine[k]!r} afc {ref[k]!r}")
    return err


# ---------------------------------------------------------------------------------------------
# Metrics and the comparison table.
def metrics_from_samples(scenario, t, outs):
    """Peak values and their times over the 1e-3 s samples (as afc's summary.json)."""
    m = {}
    for name in scenario["peaks"]:
        k = int(np.argmax(outs[name]))
        m[f"max {name}"], m[f"t_max {name}"] = float(outs[name][k]), float(t[k])
    for name in scenario.get("finals", []):
        m[f"final {name}"] = float(outs[name][-1])
    for name, level in scenario.get("crossings", []):
        y = outs[name]
        k = int(np.argmax(y >= level))
        if y[k] >= level and k > 0:    # linear interpolation between the samples around the crossing
            m[f"t_cross {name}"] = float(t[k - 1] + (level - y[k - 1]) / (y[k] - y[k - 1]) * (t[k] - t[k - 1]))
    return m


SCENARIOS = {
    "startup": dict(afc="fc_bench_startup", model="models/fc_bench.model", t_end=30.0,
                    peaks=["T_e", "i_s"], finals=["w_s"], crossings=[("w_s", 4.68)]),
    # The conveyor jam: settings from the scenario file, metrics over the jam window (bench/jam.py).
    "jam": dict(afc="afc_fc_jam", model="models/afc_fluid_coupling.model", check_n=40),
}


def error_vs_ref(m, ref):
    """Largest relative error of the value metrics (max, final) and largest time error, in s."""
    rel = [abs(m[k] - ref[k]) / abs(ref[k]) for k in ref if not k.startswith("t_") and k in m]
    dt = [abs(m[k] - ref[k]) for k in ref if k.startswith("t_") and k in m]
    return (max(rel) if rel else float("nan")), (max(dt) if dt else float("nan"))


def fmt(v, spec):
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def print_table(rows, title, extra=()):
    """extra: [(column title, row key)] inserted after the settings (strings or floats)."""
    head = ["tool", "method", "settings"] + [h for h, _ in extra] + ["wall s", "build s", "rhs evals", "jac evals", "max RSS MB", "rel err", "t err s"]
    ex = lambda r: [fmt(r.get(k), ".3g") if isinstance(r.get(k), float) else str(r.get(k, "")) for _, k in extra]
    body = [[r["tool"], r["method"], r["settings"]] + ex(r) + [fmt(r.get("wall"), ".3f"), fmt(r.get("build"), ".2f"),
             fmt(r.get("nfev"), "d"), fmt(r.get("njev"), "d"), fmt(r.get("rss_mb"), ".0f"),
             fmt(r.get("rel_err"), ".2e"), fmt(r.get("t_err"), ".1e")] if "skip" not in r
            else [r["tool"], r["method"], r["skip"]] + ["n/a"] * (7 + len(extra)) for r in rows]
    widths = [max(len(str(x[i])) for x in body + [head]) for i in range(len(head))]
    line = lambda cells: "  ".join(str(c).rjust(w) if i >= 3 else str(c).ljust(w) for i, (c, w) in enumerate(zip(cells, widths)))
    print(f"\n{title}\n" + line(head) + "\n" + "  ".join("-" * w for w in widths))
    for b in body:
        print(line(b))
    sys.stdout.flush()


# ---------------------------------------------------------------------------------------------
# One timed peer run, as a process of its own (bench.py measures its peak memory).
def sample_times(t_end, dt=1e-3):
    return np.arange(int(round(t_end / dt)) + 1) * dt


def peer_main(build, run):
    """`python peer_X.py SCENARIO RTOL ATOL`: build the model (timed as build), integrate (timed as
    wall), print one JSON line with the counters and the metrics."""
    case, rtol, atol = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
    import time
    t0 = time.perf_counter()
    model = build(case, rtol, atol)
    t1 = time.perf_counter()
    t, X, stats = run(model, case, rtol, atol)
    t2 = time.perf_counter()
    outs = drive_outputs(fc_bench_params(), X)
    res = dict(build=t1 - t0, wall=t2 - t1, metrics=metrics_from_samples(SCENARIOS[case], t, outs), **stats)
    print(json.dumps(res))


# ---------------------------------------------------------------------------------------------
# The coupled conveyor: models/afc_fluid_coupling.model with models/chain_sprocket.model, written
# loop-free over the element arrays (numpy arrays or CasADi SX column vectors). `ops` needs, besides
# the functions above, next(a) = a[i+1], prev(a) = a[i-1] (cyclic), sum(a) and floor(a).
class ChainParams:
    n, m, k, c, F_pre, L_afc, PCD, eta_sp = 1730, 55.6, 2.6e9, 350.0, 30e3, 263.0, 0.648, 0.85
    k_t, c_t, g, grad, mu_c, mu_coal, mu_cb, v_eps, T_s = 4e9, 550.0, 9.8, 0.04, 0.25, 0.45, 0.30, 1e-3, 5e3
    L_eng = 0.05          # the tooth force's smoothstep ramp at each wrap's entry and exit (engagement_ramp)
    rho_c, w_web, H_cut, H_flit, eta_l, f_cb, X_sh0 = 1450.0, 0.85, 3.5, 1.5, 0.95, 0.02, 100.0
    lam_coal, lam_cb, snake, n_fb, theta_p, L_snk, d_snk = 0.0, 0.0, 0.0, 4, 0.16 * math.pi / 180, 20.76, -30.0

    def __init__(self, n=1730, jam=()):
        self.n = n
        self.delta = self.F_pre / self.k
        self.L_w = math.pi * self.PCD / 2
        self.L_chain = 2 * self.L_afc + 2 * self.L_w
        self.l = self.L_chain / n
        self.sin_a, self.cos_a = self.grad / math.sqrt(1 + self.grad**2), 1 / math.sqrt(1 + self.grad**2)
        self.l_d = self.L_w / math.log(1 / self.f_cb)
        self.i0 = np.arange(n, dtype=float)                 # i - 1
        self.jam = np.zeros(n)
        self.jam[[j - 1 for j in jam]] = 1.0                # 1-based element numbers, as afc's chain.jam[i]
        self.blk, self.F_ext = np.zeros(n), np.zeros(n)
        self.fb = (np.mod(np.arange(n), self.n_fb) == 0).astype(float)
        self.closure = np.where(self.i0 == n - 1, n * self.delta, 0.0)   # the loop's last link closes over n*delta
        self.mg, self.tg = DriveParams(sp_share=0.5), DriveParams(sp_share=1.0)

    def x0(self):
        x = np.zeros(21 + 3 * self.n)
        x[2] = self.X_sh0
        x[21:21 + self.n] = self.i0 * self.delta
        pos = self.i0 * self.l
        x[21 + 2 * self.n:] = np.where((pos >= self.X_sh0) & (pos < self.L_afc), self.lam_coal * self.l, self.lam_cb * self.l)
        return x


def engagement_ramp(ops, p, X):
    """The tooth forces' engagement weights (chain_sprocket.model): s = sat(min(distance past the wrap's
    entry, distance to its exit)/L_eng, 0, 1) and w = s^2*(3 - 2s), for the MG and the TG wrap.
    Returns (s_MG, w_MG, s_TG, w_TG); outside a wrap s and w are clamped to 0 and the tooth force's own
    indicator zeroes the force anyway."""
    s_MG = ops.fmin(ops.fmax(ops.fmin(X - p.L_afc, p.L_afc + p.L_w - X) / p.L_eng, 0.0), 1.0)
    s_TG = ops.fmin(ops.fmax(ops.fmin(X - (p.L_chain - p.L_w), p.L_chain - X) / p.L_eng, 0.0), 1.0)
    return s_MG, s_MG * s_MG * (3 - 2 * s_MG), s_TG, s_TG * s_TG * (3 - 2 * s_TG)


def chain_forces(ops, p, x, v, m_load, X_sh, theta_MG, w_MG, theta_TG, w_TG, v_sh, M_jam, r_blk):
    n, i0 = p.n, p.i0
    e = ops.next(x) - x + p.closure
    T = ops.where(e >= 0, p.k * e + p.c * (ops.next(v) - v), 0.0)
    a = i0 * p.l + x
    X = a - p.L_chain * ops.floor(a / p.L_chain)
    gap_MG = i0 * p.delta + p.PCD / 2 * theta_MG - x
    gap_TG = i0 * p.delta + p.PCD / 2 * theta_TG - x
    on_MG = (X >= p.L_afc) * (X < p.L_afc + p.L_w)
    _, we_MG, _, we_TG = engagement_ramp(ops, p, X)
    F_MG = ops.where(on_MG * (gap_MG >= 0), we_MG * (p.k_t * gap_MG + p.c_t * (p.PCD / 2 * w_MG - v)), 0.0)
    F_TG = ops.where((X >= p.L_chain - p.L_w) * (gap_TG >= 0), we_TG * (p.k_t * gap_TG + p.c_t * (p.PCD / 2 * w_TG - v)), 0.0)
    top = X < p.L_afc
    d = ops.where(top, 1.0, ops.where((X >= p.L_afc + p.L_w) * (X < p.L_chain - p.L_w), -1.0, 0.0))
    mu_l = ops.where(top, p.mu_coal, p.mu_cb)
    m_add = m_load + p.jam * M_jam
    M = p.m + m_add
    r_sh = p.rho_c * p.w_web * ops.fabs(v_sh) * ops.where(v_sh >= 0, p.eta_l * p.H_cut, p.H_flit)
    r_adv = ops.where(v_sh < 0, (1 - p.eta_l) * p.rho_c * p.H_cut * p.w_web * ops.fabs(v_sh), 0.0)
    near = top * (ops.fabs(X - X_sh) < p.l / 2)
    r_near = ops.where(near, r_sh + r_adv, 0.0)
    F_near = ops.where(near, r_sh * (v - v_sh) + r_adv * v, 0.0)
    r_out = ops.where(on_MG, ops.fmax(v, 0.0) * m_load / p.l_d, 0.0)
    th = ops.tanh(v / p.v_eps)
    X_s0 = X_sh + p.d_snk
    F_snake = (p.snake * p.mu_c * p.theta_p * p.fb) * ops.where((X >= X_s0) * (X < X_s0 + p.L_snk), ops.prev(T) * th, 0.0)
    F_g = d * M * p.g * p.sin_a
    F_f = ops.fabs(d) * (p.mu_c * p.m + mu_l * m_add) * p.g * p.cos_a * th
    dv = (T - ops.prev(T) + F_MG + F_TG + F_g - F_f + p.F_ext - F_near - p.blk * r_blk * v - F_snake) / M
    dm = r_near + p.blk * r_blk - r_out
    T_sp_MG = (p.PCD / 2) * ops.sum(F_MG) / p.eta_sp
    T_sp_TG = (p.PCD / 2) * ops.sum(F_TG) / p.eta_sp
    return dv, dm, T_sp_MG, T_sp_TG, T


def conveyor_rhs(ops, p, s, fill, M_jam, v_sh=0.0, r_blk=0.0):
    """Returns (scalar derivatives [21 entries], dx, dv, dm) for the state vector s in afc's order
    [theta_MG, theta_TG, X_sh, mg (9 drive states), tg (9), x[n], v[n], m_load[n]]."""
    n = p.n
    sc = [s[k] for k in range(21)]
    x, v, m_load = s[21:21 + n], s[21 + n:21 + 2 * n], s[21 + 2 * n:21 + 3 * n]
    mg, tg = sc[3:12], sc[12:21]
    w_MG, w_TG = mg[8] / p.mg.N, tg[8] / p.tg.N
    dv, dm, T_sp_MG, T_sp_TG, _ = chain_forces(ops, p, x, v, m_load, sc[2], sc[0], w_MG, sc[1], w_TG, v_sh, M_jam, r_blk)
    d_mg = drive_rhs(ops, p.mg, mg, fill, T_sp_MG / 2)
    d_tg = drive_rhs(ops, p.tg, tg, fill, T_sp_TG / 1)
    return [w_MG, w_TG, v_sh] + d_mg + d_tg, v, dv, dm


class NumpyChainOps(NumpyOps):
    next = staticmethod(lambda a: np.roll(a, -1))
    prev = staticmethod(lambda a: np.roll(a, 1))
    sum, floor = np.sum, np.floor


def conveyor_rhs_np(p, s, fill, M_jam):
    sc, dx, dv, dm = conveyor_rhs(NumpyChainOps, p, s, fill, M_jam)
    return np.concatenate([np.array(sc, float), dx, dv, dm])


def conveyor_state_names(n):
    drive = [s.replace("drive.", "") for s in DRIVE_STATES]
    return (["theta_MG", "theta_TG", "chain.X_sh"] + [f"mg.{s}" for s in drive] + [f"tg.{s}" for s in drive]
            + [f"chain.{a}[{i}]" for a in ("x", "v", "m_load") for i in range(1, n + 1)])
