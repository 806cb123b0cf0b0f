"""Peer 3: diffsol through its Python package pydiffsol: the DiffSL model bench/fc_bench.ds,
JIT-compiled (LLVM) by pydiffsol, integrated with diffsol's BDF method (Jacobian by automatic
differentiation of the compiled DiffSL code, dense LU). pydiffsol does not report solver statistics,
so its rhs and Jacobian counts are not available. The fill schedule is a function of t in the model."""
import numpy as np
import pydiffsol as ds

import common as C


class Model:
    def __init__(self, file):
        self.ode = ds.Ode((C.BENCH / file).read_text(), matrix_type=ds.nalgebra_dense, ode_solver=ds.bdf)

    def rhs(self, t, x):
        return np.asarray(self.ode.rhs(np.array([]), t, np.asarray(x, float)))


def build(case, rtol=None, atol=None):
    return Model("fc_bench.ds")


def run(model, case, rtol, atol):
    model.ode.rtol, model.ode.atol = rtol, atol
    t_all = C.sample_times(C.SCENARIOS[case]["t_end"])
    sol = model.ode.solve_dense(np.array([]), t_all)
    return t_all, np.asarray(sol.ys), dict(nfev=None, njev=None)


if __name__ == "__main__":
    C.peer_main(build, run)
