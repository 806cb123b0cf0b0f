"""Peer 4: CasADi. The right-hand side is a symbolic SX expression of the same equations (common.py);
CasADi's CVODES integrator (BDF, Newton with CasADi's own exact Jacobian of the SX expression, dense
linear solver) integrates it, with the rhs and Jacobian compiled to C by the system compiler (`cc`,
the `jit` option) when one is present. The fill schedule is a function of t inside the expression, so
CVODES steps over its breakpoints under error control."""
import shutil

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


if __name__ == "__main__":
    C.peer_main(build, run)
