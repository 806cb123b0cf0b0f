"""Peer 5: SciPy's BDF (solve_ivp's method "BDF").

Start-up (9 states): solve_ivp with the Jacobian's sparsity pattern (SciPy then forms the Jacobian
by finite differences over groups of structurally independent columns).

Jam (5211 states): scipy.integrate.BDF stepped directly (as solve_ivp does, but the samples are
reduced to the outputs as they come: all states at 24001 samples would be 1 GB), with an analytic
sparse Jacobian (scipy.sparse CSR; the 9 x 9 drive blocks by forward differences of the drive
equations). jac_sparsity with finite differences is not usable here: each drive's speed row depends
on every x[i] and v[i] (the tooth forces of whichever elements are on the wrap), so SciPy's column
grouping finds no two chain columns that can share a difference (see jam_fd_groups), about 3500
rhs calls per Jacobian.

Both restart the integration at every breakpoint of the input schedules (fill ramp ends, jam step)."""
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.sparse import csr_matrix, coo_matrix

import common as C

# Rows: derivatives, columns: states, in afc's order (common.DRIVE_STATES).
DRIVE_PATTERN = {0: [1], 1: [1, 3, 4, 5, 6, 8], 2: [], 3: [2, 3, 4, 5], 4: [2, 3, 4, 6],
                 5: [1, 3, 5, 6], 6: [1, 4, 5, 6], 7: [8], 8: [1, 8]}


def sparsity(pattern, n):
    rows = [r for r, cols in pattern.items() for _ in cols]
    cols = [c for cs in pattern.values() for c in cs]
    return csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))


class Drive:
    def __init__(self):
        self.p = C.fc_bench_params()
        self.pattern = sparsity(DRIVE_PATTERN, 9)
        self.x0 = np.zeros(9)
        self.segments = C.STARTUP_SEGMENTS

    def rhs(self, t, x, fill=None):
        return np.array(C.drive_rhs(C.FloatOps, self.p, x, C.fill_startup(t) if fill is None else fill))


def build(case, rtol=None, atol=None):
    return Drive()


def run(model, case, rtol, atol):
    nfev = [0]

    def counted(fill_a, fill_b):
        def f(t, x):
            nfev[0] += 1
            return model.rhs(t, x, fill_a + fill_b * t)
        return f

    t_all = C.sample_times(C.SCENARIOS[case]["t_end"])
    ts, xs, njev, y = [t_all[:1]], [model.x0[:, None]], 0, model.x0
    for t0, t1, a, b in model.segments:
        t_eval = t_all[(t_all > t0) & (t_all <= t1 + 1e-12)]
        sol = solve_ivp(counted(a, b), (t0, t1), y, method="BDF", t_eval=t_eval, rtol=rtol, atol=atol,
                        jac_sparsity=model.pattern)
        if sol.status != 0:
            raise SystemExit(f"solve_ivp failed: {sol.message}")
        ts.append(sol.t), xs.append(sol.y)
        njev += sol.njev
        y = sol.y[:, -1]
    return np.concatenate(ts), np.hstack(xs), dict(nfev=nfev[0], njev=njev)


# ---------------------------------------------------------------------------------------------
# The jam.
class Conveyor:
    def __init__(self, jam):
        import jam as J
        self.jam, self.p = jam, jam.params()
        assert self.p.snake == 0 and not self.p.blk.any(), "the analytic Jacobian assumes no snaking and no blockage"
        self.nfev = 0
        self.n_state = 21 + 3 * self.p.n

    def rhs(self, t, s, fill, M_jam):
        self.nfev += 1
        return C.conveyor_rhs_np(self.p, s, fill, M_jam)

    def jac(self, s, fill, M_jam):
        """The analytic Jacobian of conveyor_rhs_np (the indicators are piecewise constant in the
        states: their derivative is 0 away from the switching surfaces; the tooth forces' engagement
        weights are C1 in X and enter with their slope)."""
        p, n = self.p, self.p.n
        ix, iv, im = 21 + np.arange(n), 21 + n + np.arange(n), 21 + 2 * n + np.arange(n)
        x, v, ml = s[21:21 + n], s[21 + n:21 + 2 * n], s[21 + 2 * n:]
        th_MG, th_TG, X_sh = s[0], s[1], s[2]
        mg, tg = s[3:12], s[12:21]
        w_MG, w_TG = mg[8] / p.mg.N, tg[8] / p.tg.N
        i0 = p.i0
        e = np.roll(x, -1) - x
        e[-1] += n * p.delta
        H = (e >= 0).astype(float)
        T = H * (p.k * e + p.c * (np.roll(v, -1) - v))
        a = i0 * p.l + x
        X = a - p.L_chain * np.floor(a / p.L_chain)
        on_MG = ((X >= p.L_afc) & (X < p.L_afc + p.L_w)).astype(float)
        gap_MG = i0 * p.delta + p.PCD / 2 * th_MG - x
        gap_TG = i0 * p.delta + p.PCD / 2 * th_TG - x
        # Engagement weights (common.engagement_ramp) and their slopes dw/dX = 6 s (1 - s) ds/dX, with
        # ds/dX = +1/L_eng on the entry branch of the min, -1/L_eng on the exit branch (0 where s is
        # clamped, which the factor s (1 - s) gives by itself); dX/dx[i] = 1.
        s_MG, w_eMG, s_TG, w_eTG = C.engagement_ramp(C.NumpyOps, p, X)
        sgn_MG = np.where(X - p.L_afc <= p.L_afc + p.L_w - X, 1.0, -1.0) / p.L_eng
        sgn_TG = np.where(X - (p.L_chain - p.L_w) <= p.L_chain - X, 1.0, -1.0) / p.L_eng
        dw_MG, dw_TG = 6 * s_MG * (1 - s_MG) * sgn_MG, 6 * s_TG * (1 - s_TG) * sgn_TG
        eMG = on_MG * (gap_MG >= 0)
        eTG = ((X >= p.L_chain - p.L_w) & (gap_TG >= 0)).astype(float)
        G_MG = p.k_t * gap_MG + p.c_t * (p.PCD / 2 * w_MG - v)        # the tooth force before its weight
        G_TG = p.k_t * gap_TG + p.c_t * (p.PCD / 2 * w_TG - v)
        F_MG, F_TG = eMG * w_eMG * G_MG, eTG * w_eTG * G_TG
        wMG, wTG = eMG * w_eMG, eTG * w_eTG                           # dF/dG (engaged and weighted)
        dFx_MG = -p.k_t * wMG + eMG * G_MG * dw_MG                     # dF/dx[i]
        dFx_TG = -p.k_t * wTG + eTG * G_TG * dw_TG
        top = X < p.L_afc
        d = np.where(top, 1.0, np.where((X >= p.L_afc + p.L_w) & (X < p.L_chain - p.L_w), -1.0, 0.0))
        mu_l = np.where(top, p.mu_coal, p.mu_cb)
        m_add = ml + p.jam * M_jam
        M = p.m + m_add
        v_sh = 0.0
        near = top & (np.abs(X - X_sh) < p.l / 2)
        r_sh = p.rho_c * p.w_web * abs(v_sh) * (p.eta_l * p.H_cut if v_sh >= 0 else p.H_flit)
        r_adv = (1 - p.eta_l) * p.rho_c * p.H_cut * p.w_web * abs(v_sh) if v_sh < 0 else 0.0
        th = np.tanh(v / p.v_eps)
        fric = np.abs(d) * (p.mu_c * p.m + mu_l * m_add) * p.g * p.cos_a
        Nf = (T - np.roll(T, 1) + F_MG + F_TG + d * M * p.g * p.sin_a - fric * th + p.F_ext
              - np.where(near, r_sh * (v - v_sh) + r_adv * v, 0.0))
        Hp = np.roll(H, 1)                     # H[i-1]
        nxt, prv = np.roll(np.arange(n), -1), np.roll(np.arange(n), 1)
        rows, cols, vals = [], [], []

        def add(r, c, val):
            rows.append(np.broadcast_to(r, np.shape(val)) if np.ndim(r) == 0 else r)
            cols.append(np.broadcast_to(c, np.shape(val)) if np.ndim(c) == 0 else c)
            vals.append(val)

        # der(x) = v
        add(ix, iv, np.ones(n))
        # der(v) = Nf/M
        add(iv, ix[nxt], H * p.k / M)
        add(iv, ix, (-p.k * (H + Hp) + dFx_MG + dFx_TG) / M)
        add(iv, ix[prv], Hp * p.k / M)
        dNf_dv = -p.c * (H + Hp) - p.c_t * (wMG + wTG) - fric * (1 - th**2) / p.v_eps - near * (r_sh + r_adv)
        add(iv, iv[nxt], H * p.c / M)
        add(iv, iv, dNf_dv / M)
        add(iv, iv[prv], Hp * p.c / M)
        add(iv, im, (d * p.g * p.sin_a - np.abs(d) * mu_l * p.g * p.cos_a * th) / M - Nf / M**2)
        add(iv, np.full(n, 0), wMG * p.k_t * p.PCD / 2 / M)
        add(iv, np.full(n, 11), wMG * p.c_t * p.PCD / 2 / p.mg.N / M)
        add(iv, np.full(n, 1), wTG * p.k_t * p.PCD / 2 / M)
        add(iv, np.full(n, 20), wTG * p.c_t * p.PCD / 2 / p.tg.N / M)
        # der(m_load) = r_near - on_MG*max(v, 0)*m_load/l_d
        add(im, iv, -on_MG * (v > 0) * ml / p.l_d)
        add(im, im, -on_MG * np.maximum(v, 0) / p.l_d)
        # sprocket angles
        add(np.array([0, 1]), np.array([11, 20]), np.array([1 / p.mg.N, 1 / p.tg.N]))
        # drives: the 9 x 9 blocks by forward differences at fixed load, and the load's dependence on the chain
        for off, dp, share, F, eng, dFx, th_col, w_col in ((3, p.mg, 2.0, F_MG, wMG, dFx_MG, 0, 11),
                                                           (12, p.tg, 1.0, F_TG, wTG, dFx_TG, 1, 20)):
            ds_ = s[off:off + 9]
            T_load = (p.PCD / 2) * F.sum() / p.eta_sp / share
            f0 = np.array(C.drive_rhs(C.FloatOps, dp, ds_, fill, T_load))
            for j in range(9):
                h = 1.5e-8 * max(1.0, abs(ds_[j]))
                y = ds_.copy()
                y[j] += h
                col = (np.array(C.drive_rhs(C.FloatOps, dp, y, fill, T_load)) - f0) / h
                nz = np.nonzero(col)[0]
                add(off + nz, np.full(len(nz), off + j), col[nz])
            g = -1.0 / (dp.N * dp.M_t) * (p.PCD / 2) / p.eta_sp / share     # d(der w_t)/d(sum F)
            add(np.full(n, off + 8), ix, g * dFx)
            add(np.full(n, off + 8), iv, g * (-p.c_t) * eng)
            add(np.array([off + 8]), np.array([th_col]), np.array([g * p.k_t * p.PCD / 2 * eng.sum()]))
            add(np.array([off + 8]), np.array([w_col]), np.array([g * p.c_t * p.PCD / 2 / dp.N * eng.sum()]))
        r, c, val = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
        keep = val != 0
        N = self.n_state
        return coo_matrix((val[keep], (r[keep], c[keep])), shape=(N, N)).tocsr()


def jam_fd_groups(n=1730):
    """The number of column groups SciPy's finite differences would need with jac_sparsity."""
    from scipy.optimize._numdiff import group_columns
    p = C.ChainParams(n=n)
    N = 21 + 3 * n
    rows, cols = [], []
    ix, iv, im = 21 + np.arange(n), 21 + n + np.arange(n), 21 + 2 * n + np.arange(n)
    for sh in (-1, 0, 1):
        for blk in (ix, iv):
            rows.append(iv), cols.append(np.roll(blk, sh))
    rows += [iv, ix, im, im, iv, iv, iv, iv]
    cols += [im, iv, iv, im, np.full(n, 0), np.full(n, 1), np.full(n, 11), np.full(n, 20)]
    for off in (3, 12):
        rows += [np.full(2 * n, off + 8)]
        cols += [np.concatenate([ix, iv])]
        rows += [np.repeat(off + np.arange(9), 9)]
        cols += [np.tile(off + np.arange(9), 9)]
    A = coo_matrix((np.ones(sum(map(len, rows))), (np.concatenate(rows), np.concatenate(cols))), shape=(N, N)).tocsc()
    return int(group_columns(A).max() + 1)


def load_state(jam, t0):
    """The stored afc state at t0 (bench.py reference_jam writes it), in afc's state order."""
    path = C.OUT / f"jam_state_{t0:g}.npy"
    if not path.exists():
        raise SystemExit(f"{path} is missing: run `bench/run --reference --scenario jam` first")
    return np.load(path)


METHODS = ("BDF", "RK45", "DOP853", "LSODA")


def compiled_rhs(jam):
    """numba's right-hand side, compiled (numba compiles on the first call; cached on disk after)."""
    import numba_conveyor
    p = jam.params()
    f = numba_conveyor.Rhs(p)
    f(p.x0(), 0.0, 0.0)
    f.nfev = 0
    return f


def run_jam(jam, rtol, atol, t0=0.0, method="BDF", compiled=None):
    """One of SciPy's solvers (`method`, stepped directly) from t0 (0, or a stored state) to t_end,
    restarted at the input breakpoints; BDF and LSODA with the analytic sparse Jacobian (LSODA
    densifies it); the rhs numpy's or numba's (`compiled`). Returns the metrics and the counters."""
    import scipy.integrate as si
    import jam as J
    m = Conveyor(jam)
    rhs = m.rhs if compiled is None else (lambda t, s, fill, M_jam: compiled(s, fill, M_jam))
    y = m.p.x0() if t0 == 0.0 else load_state(jam, t0)
    col = J.Collector(jam)
    t_samples = jam.samples(t0)
    col.add(t_samples[:1], y[:, None])
    njev = nlu = nsteps = 0
    for a, b, f0, f1 in jam.fill_segments(t0, jam.t_end):
        M_jam = jam.M_jam_at(0.5 * (a + b))
        fun = lambda t, s: rhs(t, s, f0 + f1 * t, M_jam)
        kw = {}
        if method == "BDF":
            kw["jac"] = lambda t, s: m.jac(s, f0 + f1 * t, M_jam)
        elif method == "LSODA":
            kw["jac"] = lambda t, s: m.jac(s, f0 + f1 * t, M_jam).toarray()
        solver = getattr(si, method)(fun, a, y, b, rtol=rtol, atol=atol, **kw)
        pending = list(t_samples[(t_samples > a + 1e-12) & (t_samples <= b + 1e-12)])
        buf_t, buf_y = [], []
        while solver.status == "running":
            msg = solver.step()
            if solver.status == "failed":
                raise SystemExit(f"{method} failed at t = {solver.t}: {msg}")
            nsteps += 1
            k = 0
            while k < len(pending) and pending[k] <= solver.t + 1e-12:
                k += 1
            if k:
                ts = np.array(pending[:k])
                pending = pending[k:]
                buf_t.append(ts), buf_y.append(solver.dense_output()(ts).reshape(len(y), -1))
                if sum(map(len, buf_t)) >= 500:
                    col.add(np.concatenate(buf_t), np.hstack(buf_y))
                    buf_t, buf_y = [], []
            if "--progress" in sys.argv:
                print(f"t = {solver.t:.4f} h = {solver.t - solver.t_old:.2e}", file=sys.stderr, flush=True)
        if buf_t:
            col.add(np.concatenate(buf_t), np.hstack(buf_y))
        njev, nlu = njev + int(getattr(solver, "njev", 0)), nlu + int(getattr(solver, "nlu", 0))
        y = solver.y
    nfev = int(m.nfev if compiled is None else compiled.nfev)
    return col.metrics(), dict(nfev=nfev, njev=njev, nlu=nlu, steps=nsteps)


def jam_main():
    """`python peer_scipy.py jam RTOL ATOL [T0 [T1]] [--method=BDF|RK45|DOP853|LSODA] [--rhs=numpy|numba]
    [--scaled]`: one timed run of the jam, one JSON line. --scaled: atol times each state's nominal
    size (jam.NOMINAL) and rtol at SciPy's floor, 100 machine epsilons (the test then absolute in
    each state's scale); the rhs numba's unless --rhs=numpy."""
    import json
    import jam as J
    rtol, atol, t0, t1 = J.peer_args(sys.argv)
    method = J.option("method", "BDF")
    if method not in METHODS:
        raise SystemExit(f"--method={method}: one of {', '.join(METHODS)}")
    use_numba = J.option("rhs", "numba") == "numba"
    jam = J.Jam()
    jam.t_end = t1 or jam.t_end
    t_a = time.perf_counter()
    compiled = compiled_rhs(jam) if use_numba else None
    if J.option("scaled"):
        atol, rtol = atol * J.nominal_vector(jam.n), 100 * np.finfo(float).eps
    t_b = time.perf_counter()
    metrics, stats = run_jam(jam, rtol, atol, t0, method, compiled)
    t_c = time.perf_counter()
    print(json.dumps(dict(build=t_b - t_a, wall=t_c - t_b, t0=t0, t1=jam.t_end, metrics=metrics, method=method,
                          rhs="numba" if use_numba else "numpy", **stats)))


if __name__ == "__main__":
    if sys.argv[1] == "jam":
        jam_main()
    else:
        C.peer_main(build, run)
