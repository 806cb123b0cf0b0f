"""Peer 4: CasADi. The right-hand side is a symbolic SX expression of the same equations (common.py);
CasADi's CVODES integrator (BDF, Newton with CasADi's own exact sparse Jacobian of the SX expression)
integrates it, with the rhs and Jacobian compiled to C by the system compiler (`cc`, the `jit`
option) when one is present.

Start-up: the fill schedule is a function of t inside the expression, so CVODES steps over its
breakpoints under error control; linear solver: CasADi's default for CVODES, its sparse QR ("qr").

Jam (5211 states): linear solver "csparse" (CSparse sparse LU), the states reordered element by
element for it (solver_order). No C compilation here: the rhs has 140k SX instructions and its
Jacobian 270k, and `cc` would take longer than the runs; CasADi's SX virtual machine evaluates them
(1.3 ms per rhs, 4 ms per Jacobian at n = 1730). The build (SX Jacobian with its coloring, the two
drive rows depend on every element) takes about 4-7 minutes. The run is cut into chunks of
CHUNK samples (0.5 s), each one CVODES call from the last state, with the chunk's start time, the
fill ramp's coefficients and the jam mass as parameters: the chunk ends fall on the input
breakpoints (5, 15, 19.5, 20 s), so no chunk contains a kink or a step, and each chunk's samples
are reduced to the outputs before the next (all states at 24001 samples would be 1 GB). Each call
restarts CVODES (order 1, a new first step).
"""
import json
import shutil
import sys
import time

import casadi as ca
import numpy as np

import common as C


class CasOps:
    cos, sin, tanh, exp, log, sqrt, fabs = ca.cos, ca.sin, ca.tanh, ca.exp, ca.log, ca.sqrt, ca.fabs
    fmin, fmax, where = ca.fmin, ca.fmax, ca.if_else


class CasChainOps(CasOps):
    next = staticmethod(lambda a: ca.vertcat(a[1:], a[0]))
    prev = staticmethod(lambda a: ca.vertcat(a[-1], a[:-1]))
    sum, floor = ca.sum1, ca.floor


class Conveyor:
    """The coupled conveyor as one SX expression built from whole-array operations (no loop over
    the elements), so that its size stays proportional to n."""

    def __init__(self, n, jam):
        self.p = C.ChainParams(n=n, jam=jam)
        self.s, self.fill, self.M_jam = ca.SX.sym("s", 21 + 3 * n), ca.SX.sym("fill"), ca.SX.sym("M_jam")
        sc, dx, dv, dm = C.conveyor_rhs(CasChainOps, self.p, self.s, self.fill, self.M_jam)
        self.ode = ca.vertcat(*sc, dx, dv, dm)
        self.f = ca.Function("f", [self.s, self.fill, self.M_jam], [self.ode])

    def rhs(self, fill, M_jam, s):
        return np.array(self.f(s, fill, M_jam)).ravel()


JIT = shutil.which("cc") is not None


class Drive:
    def __init__(self):
        p = C.fc_bench_params()
        self.x, self.t = ca.SX.sym("x", 9), ca.SX.sym("t")
        fill = ca.fmin(ca.fmax((self.t - 5.0) / 10.0, 0.0), 1.0)
        self.ode = ca.vertcat(*C.drive_rhs(CasOps, p, ca.vertsplit(self.x), fill))
        self.f = ca.Function("f", [self.t, self.x], [self.ode])
        self.x0 = np.zeros(9)

    def rhs(self, t, x):
        return np.array(self.f(t, x)).ravel()


def build(case, rtol=None, atol=None):
    """The model; with tolerances also its integrator (the C compilation happens here)."""
    model = Drive()
    if rtol is not None:
        t_all = C.sample_times(C.SCENARIOS[case]["t_end"])
        opts = dict(reltol=rtol, abstol=atol, max_num_steps=10**8)
        if JIT:
            opts.update(jit=True, compiler="shell", jit_options=dict(flags=["-O2"], verbose=False))
        model.F = ca.integrator("F", "cvodes", dict(x=model.x, t=model.t, ode=model.ode), 0.0, t_all[1:], opts)
        model.t_all = t_all
    return model


def run(model, case, rtol, atol):
    F, t_all = model.F, model.t_all
    X = np.hstack([model.x0[:, None], np.array(F(x0=model.x0)["xf"])])
    st = F.stats()
    return t_all, X, dict(nfev=int(st["nfevals"]), njev=int(st["n_call_jacF"]))


# ---------------------------------------------------------------------------------------------
# The jam.
CHUNK = 500


def build_jam(jam, rtol, atol, jit=False, method="bdf", scaled=False):
    """The chunk integrator: time inside a chunk t = t_start + tau, tau in (0, CHUNK*interval].
    method "bdf": Newton iterations with the exact SX Jacobian and CSparse's LU ("bdf2": at most order 2,
    the A-stable orders); "adams": CVODES' Adams-Moulton with functional (fixed-point) iterations, no
    Jacobian. scaled: the integrator's states are y = x / nominal (jam.NOMINAL), so that its one atol
    is absolute in each state's scale."""
    import jam as J
    n = jam.n
    p = jam.params()
    perm = solver_order(n)
    nominal = J.nominal_vector(n)[perm] if scaled else np.ones(21 + 3 * n)
    y_int, tau = ca.SX.sym("s", 21 + 3 * n), ca.SX.sym("tau")
    s_int = y_int * ca.DM(nominal) if scaled else y_int
    s = s_int[list(np.argsort(perm))]      # afc's order from the solver's
    par = ca.SX.sym("par", 4)             # t_start, fill = f0 + f1*t, M_jam
    t = par[0] + tau
    fill = par[1] + par[2] * t
    sc, dx, dv, dm = C.conveyor_rhs(CasChainOps, p, s, fill, par[3])
    ode = ca.vertcat(*sc, dx, dv, dm)[list(perm)]
    if scaled:
        ode = ode / ca.DM(nominal)
    dt = jam.record_interval
    grid = [dt * k for k in range(1, CHUNK + 1)]
    opts = dict(reltol=rtol, abstol=atol, max_num_steps=10**8)
    if method in ("bdf", "bdf2"):
        opts.update(linear_solver="csparse")
        if method == "bdf2":         # orders 1 and 2 only: A-stable, for the chain's lightly damped modes
            opts.update(max_order=2)
    elif method == "adams":
        opts.update(linear_multistep_method="adams", nonlinear_solver_iteration="functional")
    else:
        raise SystemExit(f"--method={method}: bdf, bdf2 (orders 1-2) or adams")
    if jit:
        opts.update(jit=True, compiler="shell", jit_options=dict(flags=["-O1"], verbose=False))
    F = ca.integrator("F", "cvodes", dict(x=y_int, t=tau, p=par, ode=ode), 0.0, grid, opts)
    F.perm, F.nominal = perm, nominal
    return F, p


def solver_order(n):
    """The state order CVODES sees: element by element (x[i], v[i], m_load[i]), then the 21 scalar
    states. In afc's order (21 scalars first, then the arrays) the Jacobian's dense columns (sprocket
    angles and speeds) and the x-v coupling n apart give CSparse's LU (natural order) a dense fill-in;
    in this order the matrix is banded with a border of 21 rows and columns plus the loop closure."""
    el = np.arange(n)
    chain = np.stack([21 + el, 21 + n + el, 21 + 2 * n + el], axis=1).ravel()
    return np.concatenate([chain, np.arange(21)])


def run_jam(jam, F, p, t0=0.0):
    import jam as J
    import peer_scipy
    y = p.x0() if t0 == 0.0 else peer_scipy.load_state(jam, t0)
    col = J.Collector(jam)
    col.add(np.array([t0]), y[:, None])
    dt = jam.record_interval
    nfev = njev = steps = 0
    t = t0
    while t < jam.t_end - 1e-9:
        seg = [sg for sg in jam.fill_segments(t, jam.t_end)][0]
        if seg[1] < t + CHUNK * dt - 1e-9:
            raise SystemExit(f"a breakpoint at {seg[1]} s falls inside the chunk from {t} s")
        M_jam = jam.M_jam_at(t + 0.5 * CHUNK * dt)
        X = np.empty((len(y), CHUNK))
        X[F.perm] = np.array(F(x0=y[F.perm] / F.nominal, p=[t, seg[2], seg[3], M_jam])["xf"]) * F.nominal[:, None]
        ts = t + dt * np.arange(1, CHUNK + 1)
        col.add(ts, X)
        st = F.stats()
        nfev, njev, steps = nfev + int(st["nfevals"]), njev + int(st["n_call_jacF"]), steps + int(st["nsteps"])
        y, t = X[:, -1], round(t + CHUNK * dt, 9)
        if "--progress" in sys.argv:
            print(f"t = {t:g} steps {steps}", file=sys.stderr, flush=True)
    return col.metrics(), dict(nfev=nfev, njev=njev, steps=steps)


def jam_main():
    """`python peer_casadi.py jam RTOL ATOL [T0 [T1]] [--method=bdf|bdf2|adams] [--scaled]`; with --scaled
    the tolerance is absolute in each state's scale: atol = ATOL on the scaled states, rtol = 1e-14."""
    import jam as J
    rtol, atol, t0, t1 = J.peer_args(sys.argv)
    method, scaled = J.option("method", "bdf"), bool(J.option("scaled"))
    if scaled:
        rtol = 1e-14
    jam = J.Jam()
    jam.t_end = t1 or jam.t_end
    t_a = time.perf_counter()
    F, p = build_jam(jam, rtol, atol, method=method, scaled=scaled)
    t_b = time.perf_counter()
    metrics, stats = run_jam(jam, F, p, t0)
    t_c = time.perf_counter()
    print(json.dumps(dict(build=t_b - t_a, wall=t_c - t_b, t0=t0, t1=jam.t_end, metrics=metrics, method=method, **stats)))


if __name__ == "__main__":
    if sys.argv[1] == "jam":
        jam_main()
    else:
        C.peer_main(build, run)
