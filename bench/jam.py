"""The conveyor jam (scenario `jam`, scenarios/afc_fc_jam.toml): its schedule read from the scenario
file, the outputs every tool's samples are reduced to, and the metrics.

The scenario file is read at run time (jam group, jam mass and time, fill ramp, t_end), so the peers
follow whatever calibration the file has. The metrics are taken over a window [t_from, t_end] that
starts just before the jam (t_jam - WINDOW_LEAD): the start-up has its own scenario (`startup`),
and the reference of the jam is RK4 at 1e-6 s over that window (bench.py reference_jam).
"""
import math
import sys
import tomllib

import numpy as np

import common as C

WINDOW_LEAD = 0.5          # s: the window (metrics, reference at 1e-6 s, short peer runs) starts at t_jam - 0.5 s


def step_schedule(points):
    """(time of the step, value before, value after) of a [[t, v], ...] schedule with one step."""
    for (t0, v0), (t1, v1) in zip(points, points[1:]):
        if t0 == t1 and v0 != v1:
            return float(t0), float(v0), float(v1)
    raise SystemExit(f"the schedule {points} has no step")


def group_elements(path):
    """The elements of the scenario's chain.jam [[group]] as afc finds them (by position at the
    start): summary.json "groups" of a run of the first 1 ms."""
    import json
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        C.afc("run", str(path), "--t-end", "0.001", "--out", f"{tmp}/run")
        summary = json.loads((C.Path(tmp) / "run" / "summary.json").read_text())
    return [e for g in summary.get("groups", []) if g["param"] == "chain.jam" for e in g["elements"]]


class Jam:
    """The jam scenario's settings, from the scenario file."""

    def __init__(self, name="afc_fc_jam"):
        self.path = C.MAIN / "scenarios" / f"{name}.toml"
        sc = tomllib.loads(self.path.read_text())
        self.name, self.t_end = name, float(sc["t_end"])
        params = sc.get("params", {})
        self.n = int(params.get("chain.n", 1730))
        self.jam = sorted(int(k[len("chain.jam["):-1]) for k, v in params.items() if k.startswith("chain.jam[") and v)
        groups = sc.get("group", [])
        if any(g.get("param") != "chain.jam" for g in groups):
            raise SystemExit(f"{self.path}: the peers model a [[group]] of chain.jam only")
        if groups:
            self.jam = sorted(set(self.jam) | set(group_elements(self.path)))
        others = {k: v for k, v in params.items() if k != "chain.n" and not k.startswith("chain.jam[")}
        if others:
            raise SystemExit(f"{self.path}: the peers do not model the parameter overrides {sorted(others)}")
        inputs = sc["inputs"]
        supply = {"V_MG": 3300.0, "V_TG": 3300.0, "f_MG": 50.0, "f_TG": 50.0}
        if any(inputs.get(k, v) != v for k, v in supply.items()) or set(inputs) - set(supply) - {"fill", "M_jam"}:
            raise SystemExit(f"{self.path}: the peers model V_MG = V_TG = 3300, f_MG = f_TG = 50 and the inputs fill, M_jam only")
        self.fill_points = [(float(t), float(v)) for t, v in inputs["fill"]]
        self.t_jam, m0, self.M_jam = step_schedule(inputs["M_jam"])
        if m0 != 0.0:
            raise SystemExit("the jam schedule must step from 0")
        self.t_from = self.t_jam - WINDOW_LEAD
        self.record_interval = float(sc["record"]["interval"])
        self.integrator = sc["integrator"]

    def fill(self, t):
        return float(np.interp(t, [p[0] for p in self.fill_points], [p[1] for p in self.fill_points]))

    def breakpoints(self):
        """Times where an input has a kink or a step, inside (0, t_end)."""
        ts = {p[0] for p in self.fill_points} | {self.t_jam}
        return sorted(t for t in ts if 0.0 < t < self.t_end)

    def fill_segments(self, t0, t1):
        """[(a, b, c, d)] pieces with fill = c + d*t on [a, b], covering [t0, t1], split at the breakpoints."""
        cuts = [t0] + [t for t in self.breakpoints() if t0 < t < t1] + [t1]
        out = []
        for a, b in zip(cuts, cuts[1:]):
            fa, fb = self.fill(a), self.fill(b)
            d = (fb - fa) / (b - a)
            out.append((a, b, fa - d * a, d))
        return out

    def M_jam_at(self, t_mid):
        return self.M_jam if t_mid >= self.t_jam else 0.0

    def params(self):
        return C.ChainParams(n=self.n, jam=self.jam)

    def samples(self, t0=0.0):
        """The record grid k*interval from t0 (a multiple of the interval) to t_end."""
        dt = self.record_interval
        k0, k1 = int(round(t0 / dt)), int(round(self.t_end / dt))
        return np.arange(k0, k1 + 1) * dt


OUTPUTS = ["T_max", "T_e_MG", "T_e_TG", "w_s_MG", "v_mean"]
AVERAGE_WINDOW = 0.01      # s: the moving average of the peak-tension metric "max T_max 10ms"
PEAKS = ["T_e_MG", "T_e_TG"]
# The peak chain tension: the largest link tension T[i] over the links and the samples of the window
# ("max T_link"). afc's value is taken from a [[profile]] of chain.T_link over the window
# (summary.json profiles.max, the same samples), since its smooth maximum T_max =
# T_s*ln(sum(exp(T/T_s))) is above the true maximum by up to T_s*ln(n) (and overflowed above 6 MN
# before 2026-12-13); the peers take max(T[i]) of their samples. T_max itself is the basis of the
# conditioned metric "max T_max 10ms" (metrics).


# Each state's nominal size, for the scaled tolerances of the work-precision runs (wp.py): the size
# of an error that matters. A chain position's: 4e-4 m of elongation is 1.04 MN of link tension
# (k = 2.6e9 N/m), so a tolerance of 1e-3 allows 1 kN; the positions themselves grow with the
# chain's travel (21 m at 20 s), so a relative tolerance on them allows millimetres. The sprocket
# angles enter the tooth gaps as PCD/2 * theta with k_t = 4e9 N/m: 1.2e-3 rad is 0.39 mm, 1.6 MN. The
# speeds: the chain's 1.65 m/s, the motors' and turbines' 157 rad/s. The fluxes are per unit (1);
# the phases and the motor and turbine angles enter through sin/cos or not at all (1 rad).
# m_load and X_sh stay 0 and 100 m in this scenario (no coal, no shearer travel): 1.
NOMINAL = {"chain.x": 4e-4, "chain.v": 1.0, "chain.m_load": 1.0, "chain.X_sh": 1.0,
           "theta_MG": 1.2e-3, "theta_TG": 1.2e-3,
           **{f"{d}.{s}": v for d in ("mg", "tg") for s, v in (
               ("motor.theta_m", 1.0), ("motor.w_m", 157.0), ("motor.em.theta_v", 1.0), ("motor.em.psi_qs", 1.0),
               ("motor.em.psi_ds", 1.0), ("motor.em.psi_qr", 1.0), ("motor.em.psi_dr", 1.0), ("fc.theta_t", 1.0),
               ("fc.w_t", 157.0))}}


def nominal_vector(n):
    """NOMINAL in afc's state order (common.conveyor_state_names)."""
    names = C.conveyor_state_names(n)
    return np.array([NOMINAL.get(nm, NOMINAL.get(nm.split("[")[0])) for nm in names], float)


def peer_args(argv):
    """A peer's jam command line `peer_X.py jam RTOL ATOL [T0 [T1]] [--flags]`: rtol, atol, the
    start t0 (0: from rest; else the stored state at t0) and the end t1 (None: the scenario's t_end)."""
    rtol, atol = float(argv[2]), float(argv[3])
    t0 = float(argv[4]) if len(argv) > 4 and not argv[4].startswith("--") else 0.0
    t1 = float(argv[5]) if len(argv) > 5 and not argv[5].startswith("--") else None
    return rtol, atol, t0, t1


def option(name, default=None):
    """A peer's `--name=value` flag (`--name` alone: True)."""
    for a in sys.argv:
        if a == f"--{name}":
            return True
        if a.startswith(f"--{name}="):
            return a.split("=", 1)[1]
    return default


def outputs_from_states(p, S):
    """afc's outputs T_max (smooth maximum), T_e_MG, T_e_TG, w_s_MG, v_mean from a (21 + 3n, m) array of states."""
    n = p.n
    x, v = S[21:21 + n], S[21 + n:21 + 2 * n]
    e = np.roll(x, -1, axis=0) - x
    e[-1] += n * p.delta
    T = np.where(e >= 0, p.k * e + p.c * (np.roll(v, -1, axis=0) - v), 0.0)
    Tm = T.max(axis=0)
    T_max = p.T_s * np.log(np.sum(np.exp((T - Tm) / p.T_s), axis=0)) + Tm   # = T_s*ln(sum(exp(T/T_s)))
    mg, tg = S[3:12], S[12:21]
    _, T_e_MG, _, _ = C.motor_em(C.NumpyOps, p.mg, mg[2], mg[3], mg[4], mg[5], mg[6], mg[1])
    _, T_e_TG, _, _ = C.motor_em(C.NumpyOps, p.tg, tg[2], tg[3], tg[4], tg[5], tg[6], tg[1])
    return {"T_max": T_max, "T_peak": Tm, "T_e_MG": T_e_MG, "T_e_TG": T_e_TG, "w_s_MG": mg[8] / p.mg.N, "v_mean": v.mean(axis=0)}


class Collector:
    """Collects the outputs of the samples in [t_from, t_end] chunk by chunk (the states are not kept:
    24001 samples of 5211 states would be 1 GB)."""

    def __init__(self, jam):
        self.jam, self.p = jam, jam.params()
        self.t, self.outs = [], {k: [] for k in OUTPUTS + ["T_peak"]}

    def add(self, t, S):
        keep = t >= self.jam.t_from - 1e-9
        if not np.any(keep):
            return
        o = outputs_from_states(self.p, S[:, keep])
        self.t.append(t[keep])
        for k in self.outs:
            self.outs[k].append(o[k])

    def metrics(self):
        t = np.concatenate(self.t)
        return metrics(self.jam, t, {k: np.concatenate(v) for k, v in self.outs.items()})


def metrics(jam, t, outs):
    """Over the samples in [t_from, t_end]: peaks of T_max and both motor torques with their sample
    times; the stall time (v_mean first below 0.1 m/s after the jam, interpolated) when it stalls;
    the final mean chain speed is left out (it is about 0 after a stall: no relative error)."""
    keep = t >= jam.t_from - 1e-9
    t = t[keep]
    m = {}
    if "T_peak" in outs:
        y = outs["T_peak"][keep]
        k = int(np.argmax(y))
        m["max T_link"], m["t_max T_link"] = float(y[k]), float(t[k])
    if "T_max" in outs:
        # The peak of the 10 ms centred moving average of the largest link tension (the smooth
        # maximum T_max, the same functional of the state for every tool): the sampled peak itself
        # is ill-conditioned (bench/README.md, "Conditioning: how far a metric is defined"); the
        # average keeps the stall's slow peak and filters the kilohertz ringing of the element chain
        # and single-sample impact spikes.
        y = outs["T_max"][keep]
        w = max(1, int(round(AVERAGE_WINDOW / jam.record_interval)))
        if len(y) >= w:
            f = np.convolve(y, np.ones(w) / w, mode="valid")
            k = int(np.argmax(f))
            m["max T_max 10ms"], m["t_max T_max 10ms"] = float(f[k]), float(t[k] + 0.5 * (w - 1) * jam.record_interval)
    for name in PEAKS:
        y = outs[name][keep]
        k = int(np.argmax(y))
        m[f"max {name}"], m[f"t_max {name}"] = float(y[k]), float(t[k])
    y = outs["v_mean"][keep]
    after = np.nonzero((t >= jam.t_jam) & (y < 0.1))[0]
    if len(after) and after[0] > 0 and y[after[0] - 1] >= 0.1:   # a stall from running speed
        k = after[0]
        m["t_cross v_mean<0.1"] = float(t[k - 1] + (0.1 - y[k - 1]) / (y[k] - y[k - 1]) * (t[k] - t[k - 1]))
    return m


def afc_metrics(jam, t, cols, summary=None, t_shift=0.0):
    """afc's metrics from its signals, and max T_link from the T_link profile of summary.json."""
    m = metrics(jam, t, {k: cols[k] for k in OUTPUTS})
    prof = [q for q in (summary or {}).get("profiles", {}).values() if q.get("value") == "chain.T_link" and q.get("from", 0.0) + t_shift <= jam.t_from + 1e-9]
    if prof:
        mx = prof[0]["max"]
        m = {"max T_link": float(mx["value"]), "t_max T_link": float(mx["time"]) + t_shift, **m}
    return m
