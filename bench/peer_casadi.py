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


def conveyor_ode(p, s, fill, M_jam):
    """der(s) of the coupled conveyor as one SX vector, afc's order."""
    sc, dx, dv, dm = C.conveyor_rhs(CasChainOps, p, s, fill, M_jam)
    return ca.vertcat(*sc, dx, dv, dm)


class Conveyor:
    """The coupled conveyor as one SX expression built from whole-array operations (no loop over
    the elements), so that its size stays proportional to n."""

    def __init__(self, n, jam):
        self.p = C.ChainParams(n=n, jam=jam)
        self.s, self.fill, self.M_jam = ca.SX.sym("s", 21 + 3 * n), ca.SX.sym("fill"), ca.SX.sym("M_jam")
        self.ode = conveyor_ode(self.p, self.s, self.fill, self.M_jam)
        self.f = ca.Function("f", [self.s, self.fill, self.M_jam], [self.ode])

    def rhs(self, fill, M_jam, s):
        return np.array(self.f(s, fill, M_jam)).ravel()


class CasWindowOps(CasOps):
    """One element seen through a window of three (i-1, i, i+1), cyclic within the window: the middle
    one's tension T[i] and its neighbour's T[i-1] are exact; `sum` takes the middle element's own term,
    so that the map's sum over the elements is the chain's sum."""
    next = staticmethod(lambda a: ca.vertcat(a[1:], a[0]))
    prev = staticmethod(lambda a: ca.vertcat(a[-1], a[:-1]))
    sum = staticmethod(lambda a: a[1])
    floor = ca.floor


class MappedConveyor:
    """The conveyor's rhs as a per-element function mapped over the n elements (CasADi's `map`), with
    common.chain_forces evaluated on a window of three elements: the generated C is one small element
    function and a loop, not 179 000 lines, so that `cc -O2` compiles it in seconds. Inputs and
    output as Conveyor.f: (s, fill, M_jam) -> der(s) in afc's order."""

    PER_ELEMENT = ("i0", "jam", "blk", "F_ext", "fb", "closure")

    def __init__(self, n, jam, jit=False):
        import copy
        p = C.ChainParams(n=n, jam=jam)
        w = copy.copy(p)
        xw, vw, mw = ca.SX.sym("xw", 3), ca.SX.sym("vw", 3), ca.SX.sym("mw", 3)
        cw = {k: ca.SX.sym(k, 3) for k in self.PER_ELEMENT}
        for k, sym in cw.items():
            setattr(w, k, sym)
        sc = ca.SX.sym("sc", 8)          # X_sh, theta_MG, w_MG, theta_TG, w_TG, v_sh, M_jam, r_blk
        dv, dm, T_MG, T_TG, _ = C.chain_forces(CasWindowOps, w, xw, vw, mw, *ca.vertsplit(sc))
        element = ca.Function("conveyor_element", [xw, vw, mw, *cw.values(), sc], [dv[1], dm[1], T_MG, T_TG])
        chain = element.map(n, "serial")
        s, fill, M_jam = ca.MX.sym("s", 21 + 3 * n), ca.MX.sym("fill"), ca.MX.sym("M_jam")
        x, v, m_load = s[21:21 + n], s[21 + n:21 + 2 * n], s[21 + 2 * n:]

        def window(a):                   # rows i-1, i, i+1 of an n-vector, as a 3 x n matrix
            a = ca.reshape(a, 1, n)
            return ca.vertcat(ca.horzcat(a[:, n - 1], a[:, :n - 1]), a, ca.horzcat(a[:, 1:], a[:, 0]))
        consts = [ca.DM(np.vstack([np.roll(getattr(p, k), 1), getattr(p, k), np.roll(getattr(p, k), -1)]))
                  for k in self.PER_ELEMENT]
        mg, tg = s[3:12], s[12:21]
        w_MG, w_TG = mg[8] / p.mg.N, tg[8] / p.tg.N
        scal = ca.vertcat(s[2], s[0], w_MG, s[1], w_TG, 0.0, M_jam, 0.0)
        dv, dm, T_MG, T_TG = chain(window(x), window(v), window(m_load), *consts, ca.repmat(scal, 1, n))
        d_mg = drive_rhs_mx(p.mg, mg, fill, ca.sum2(T_MG) / 2)
        d_tg = drive_rhs_mx(p.tg, tg, fill, ca.sum2(T_TG) / 1)
        self.ode = ca.vertcat(w_MG, w_TG, 0.0, *d_mg, *d_tg, v, dv.T, dm.T)
        # jit: the function compiled to C by CasADi itself (cc -O2, every process: about a second);
        # unlike an `external` of the same C it keeps its sparsity, without which CasADi's integrators
        # take the Jacobian as dense and spend 1.5 minutes building.
        C.OUT.mkdir(exist_ok=True)      # the shell compiler's files there, not in the working directory
        opts = dict(jit=True, compiler="shell",
                    jit_options=dict(flags=["-O2"], verbose=False, directory=f"{C.OUT}/")) if jit else {}
        self.f = ca.Function("conveyor_mapped", [s, fill, M_jam], [self.ode], opts)


def drive_rhs_mx(dp, y, fill, T_load):
    return C.drive_rhs(CasOps, dp, ca.vertsplit(y), fill, T_load)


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


def build_jam(jam, rtol, atol, method="bdf", scaled=False, rhs="sx"):
    """The chunk integrator: time inside a chunk t = t_start + tau, tau in (0, CHUNK*interval].
    method "bdf": Newton iterations with the exact SX Jacobian and CSparse's LU ("bdf2": at most order 2,
    the A-stable orders); "adams": CVODES' Adams-Moulton with functional (fixed-point) iterations, no
    Jacobian; "rk": CasADi's fixed-step RK4 plugin with the step `atol`. scaled: the integrator's states
    are y = x / nominal (jam.NOMINAL), so that its one atol is absolute in each state's scale. rhs: "sx"
    the SX virtual machine, "c" the whole rhs as C (compiled_rhs, cc -O1), "map" MappedConveyor as C
    (its jit, cc -O2), the reordering and scaling around it in MX."""
    import jam as J
    n = jam.n
    p = jam.params()
    perm = solver_order(n)
    nominal = J.nominal_vector(n)[perm] if scaled else np.ones(21 + 3 * n)
    dt = jam.record_interval
    grid = [dt * k for k in range(1, CHUNK + 1)]
    if rhs == "map":            # the per-element function mapped, as C; the solver's order and scale in MX
        y_int, tau, par, ode = solver_ode(ca.MX, MappedConveyor(n, jam.jam, jit=True).f, n, perm, nominal, scaled)
    else:
        y_int, tau, par, ode = solver_ode(ca.SX, lambda s, fill, M_jam: conveyor_ode(p, s, fill, M_jam),
                                          n, perm, nominal, scaled)
    if rhs == "c":              # the rhs as compiled C: the integrator sees a call of the external function
        f = compiled_rhs(ca.Function("conveyor_rhs", [y_int, tau, par], [ode]))
        y_int, tau, par = ca.MX.sym("s", 21 + 3 * n), ca.MX.sym("tau"), ca.MX.sym("par", 4)
        ode = f(y_int, tau, par)
    if method == "rk":          # CasADi's fixed-step RK4: `atol` is the step, a whole number per sample
        per_sample = round(dt / atol)
        if per_sample < 1 or abs(per_sample * atol - dt) > 1e-9 * dt:
            raise SystemExit(f"--method=rk: the step {atol:g} s must divide the sample interval {dt:g} s")
        F = ca.integrator("F", "rk", dict(x=y_int, t=tau, p=par, ode=ode), 0.0, grid,
                          dict(number_of_finite_elements=CHUNK * per_sample))   # over the chunk, not per sample
        F.perm, F.nominal = perm, nominal
        return F, p
    opts = dict(reltol=rtol, abstol=atol, max_num_steps=10**8)
    if method in ("bdf", "bdf2"):
        opts.update(linear_solver="csparse")
        if method == "bdf2":         # orders 1 and 2 only: A-stable, for the chain's lightly damped modes
            opts.update(max_order=2)
    elif method == "adams":
        opts.update(linear_multistep_method="adams", nonlinear_solver_iteration="functional")
    else:
        raise SystemExit(f"--method={method}: bdf, bdf2 (orders 1-2), adams or rk")
    F = ca.integrator("F", "cvodes", dict(x=y_int, t=tau, p=par, ode=ode), 0.0, grid, opts)
    F.perm, F.nominal = perm, nominal
    return F, p


def solver_ode(sym, rhs_of, n, perm, nominal, scaled):
    """The integrator's symbols (SX or MX): its states y in the solver's order (y = x / nominal where
    scaled), the time tau in the chunk, the parameters par = (t_start, f0, f1, M_jam) with
    fill = f0 + f1*t, and der(y) from rhs_of(s, fill, M_jam), which takes and gives afc's order."""
    y, tau, par = sym.sym("s", 21 + 3 * n), sym.sym("tau"), sym.sym("par", 4)
    s = (y * ca.DM(nominal) if scaled else y)[list(np.argsort(perm))]
    ode = rhs_of(s, par[1] + par[2] * (par[0] + tau), par[3])[list(perm)]
    return y, tau, par, (ode / ca.DM(nominal) if scaled else ode)


CFLAGS = ["-O1"]


def compiled_rhs(f, flags=None):
    """f as C: CasADi's code generator, the system compiler at `flags` (default CFLAGS: -O2 did not
    finish within 15 minutes on the 179 000-line function; bench/README.md), loaded back as an external
    function. The library is kept in bench/out under the hash of its source and flags, so that only the
    first run compiles."""
    import hashlib
    import os
    import subprocess
    cwd = os.getcwd()
    C.OUT.mkdir(exist_ok=True)
    os.chdir(C.OUT)                   # CasADi's generate takes a bare file name
    try:
        f.generate(f"casadi_{f.name()}.c")
    finally:
        os.chdir(cwd)
    flags = flags or CFLAGS
    src = C.OUT / f"casadi_{f.name()}.c"
    key = hashlib.sha256(src.read_bytes() + " ".join(flags).encode()).hexdigest()[:16]
    lib = C.OUT / f"casadi_{f.name()}_{key}.so"
    if not lib.exists():
        tmp = lib.with_suffix(".so.tmp")
        subprocess.run(["cc", *flags, "-shared", "-fPIC", str(src), "-o", str(tmp)], check=True)
        tmp.rename(lib)
    return ca.external(f.name(), str(lib))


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
        nfev, njev = nfev + int(st.get("nfevals", 0)), njev + int(st.get("n_call_jacF", 0))
        steps += int(st.get("nsteps", 0))
        y, t = X[:, -1], round(t + CHUNK * dt, 9)
        if "--progress" in sys.argv:
            print(f"t = {t:g} steps {steps}", file=sys.stderr, flush=True)
    return col.metrics(), dict(nfev=nfev, njev=njev, steps=steps)


def jam_main():
    """`python peer_casadi.py jam RTOL ATOL [T0 [T1]] [--method=bdf|bdf2|adams|rk] [--scaled] [--rhs=sx|c|map]`;
    with --scaled the tolerance is absolute in each state's scale: atol = ATOL on the scaled states,
    rtol = 1e-14; with --method=rk ATOL is the step; --rhs=c the rhs as compiled C (compiled_rhs),
    --rhs=map the mapped element function as C (MappedConveyor)."""
    import jam as J
    rtol, atol, t0, t1 = J.peer_args(sys.argv)
    method, scaled, rhs = J.option("method", "bdf"), bool(J.option("scaled")), J.option("rhs", "sx")
    if rhs not in ("sx", "c", "map"):
        raise SystemExit(f"--rhs={rhs}: sx (CasADi's virtual machine), c (generated C, compiled) or map (a mapped element function as C)")
    if scaled:
        rtol = 1e-14
    jam = J.Jam()
    jam.t_end = t1 or jam.t_end
    t_a = time.perf_counter()
    F, p = build_jam(jam, rtol, atol, method=method, scaled=scaled, rhs=rhs)
    t_b = time.perf_counter()
    metrics, stats = run_jam(jam, F, p, t0)
    t_c = time.perf_counter()
    print(json.dumps(dict(build=t_b - t_a, wall=t_c - t_b, t0=t0, t1=jam.t_end, metrics=metrics, method=method, rhs=rhs, **stats)))


if __name__ == "__main__":
    if sys.argv[1] == "jam":
        jam_main()
    else:
        C.peer_main(build, run)
