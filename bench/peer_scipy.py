"""Peer 5: SciPy solve_ivp, method BDF, with the Jacobian's sparsity pattern (SciPy then forms the
Jacobian by finite differences over groups of structurally independent columns). The integration
is restarted at each breakpoint of the input schedule (the fill ramp's ends)."""
import numpy as np
from scipy.integrate import solve_ivp
from scipy.sparse import csr_matrix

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


if __name__ == "__main__":
    C.peer_main(build, run)
