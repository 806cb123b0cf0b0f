#!/usr/bin/env python3
"""The CST conveyor jam (scenarios/afc_cst_jam.toml) over a window from a stored state, by several
methods, against a reference: the accuracy and cost study of the CST conveyor's Verlet (README.md,
Speed; docs/physics.md §13). Standard library only.

    bench/cst_window.py state T0 [METHOD]          # every state at T0 by METHOD (default verlet)
    bench/cst_window.py run T0 T1 METHOD...        # the window [T0, T1] by each METHOD, first = reference
    bench/cst_window.py table T0 T1 METHOD...      # the same table from the runs already made

A METHOD is `rk4:STEP`, `verlet[:STEP]` or `adaptive:RTOL`. The window scenario is the jam with the
stored state as [initial], its time shifted by -T0 (so the input schedules are shifted too) and
t_end = T1 - T0; the discrete states (the trips, the load-sharing modifiers and timers) start from
the model's values (not tripped, modifiers 1, timers off), the same for every method. The metrics
per run: wall time (summary.json), wall per simulated second, the largest link tension T_max
(its true extreme, summary.json) and when, the safety switches' trip times (the events), and the
means of the motor currents, sprocket speeds, clutch torques and total power before the jam
(from T0 + 0.1 s to 30 s, the steady state after the start transient). AFC_BIN names the binary (default
$CARGO_TARGET_DIR/release/afc). Results go to bench/out/cst_window_*.
"""
import csv
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

BENCH = Path(__file__).resolve().parent
MAIN = BENCH.parent
OUT = BENCH / "out"
AFC = os.environ.get("AFC_BIN", str(Path(os.environ.get("CARGO_TARGET_DIR", "target")) / "release" / "afc"))
JAM = MAIN / "scenarios" / "afc_cst_jam.toml"
MEANS = ["i_s_MG", "i_s_TG", "w_s_MG", "w_s_TG", "T_clutch_MG", "T_clutch_TG", "P_total"]


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    return "[" + ", ".join(toml_value(x) for x in v) + "]"


def is_tables(v):
    return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)


def toml_text(d):
    out = [f"{k} = {toml_value(v)}" for k, v in d.items() if not isinstance(v, dict) and not is_tables(v)]
    for k, v in d.items():
        for table in [v] if isinstance(v, dict) else v if is_tables(v) else []:
            out.append(f"\n[[{k}]]" if is_tables(v) else f"\n[{k}]")
            out += [f"{json.dumps(kk)} = {toml_value(vv)}" for kk, vv in table.items()]
    return "\n".join(out) + "\n"


def integrator(method):
    name, _, arg = method.partition(":")
    if name == "rk4":
        return {"method": "rk4", "step": float(arg or 1e-5)}
    if name == "verlet":
        return {"method": "verlet", **({"step": float(arg)} if arg else {})}
    if name in ("adaptive", "rodas"):
        r = float(arg or 1e-6)
        return {"method": name, "rtol": r, "atol": r * 1e-2}
    raise SystemExit(f"unknown method {method!r}: rk4:STEP, verlet[:STEP], adaptive:RTOL or rodas:RTOL")


def base_scenario():
    sc = tomllib.loads(JAM.read_text())
    return {k: v for k, v in sc.items() if k in ("name", "system", "t_end", "params", "group", "inputs", "record", "integrator")}


def state_names():
    """The system's state names, from `afc model eval` (the column names of the results)."""
    sc = base_scenario()
    args = [AFC, "model", "eval", f"models/{sc['system']}.model", "--json"] + [a for k, v in sc["params"].items() for a in ("--set", f"{k}={v}")]
    out = subprocess.run(args, cwd=MAIN, check=True, capture_output=True, text=True).stdout
    return list(json.loads(out)["states"])


def run(sc, tag):
    OUT.mkdir(exist_ok=True)
    path = OUT / f"cst_window_{tag}.toml"
    path.write_text(toml_text(sc))
    out = OUT / f"cst_window_{tag}"
    subprocess.run([AFC, "run", str(path), "--out", str(out)], cwd=MAIN, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return out


def store_state(t0, method):
    sc = base_scenario()
    names = state_names()
    sc["name"], sc["t_end"] = "afc_cst_jam_prefix", t0
    sc["record"] = {"interval": t0 / 10, "outputs": ["T_max"], "states": names}
    sc["integrator"] = integrator(method)
    out = run(sc, f"prefix_{t0:g}")
    with open(out / "signals.csv") as fh:
        rows = list(csv.reader(fh))
    head = [h.split(" [")[0] for h in rows[0]]
    last = [float(v) for v in rows[-1]]
    if abs(last[0] - t0) > 1e-9:
        raise SystemExit(f"the last sample is at {last[0]}, not {t0}")
    state = {h: last[k] for k, h in enumerate(head) if h in set(names)}
    summary = json.loads((out / "summary.json").read_text())
    path = OUT / f"cst_state_{t0:g}.json"
    # The element groups (the jam's elements, found by position from the start of the whole run): the
    # window starts elsewhere along the chain, so it sets the groups' elements by number instead.
    path.write_text(json.dumps({"t0": t0, "method": method, "wall_s": summary["wall_time_s"], "state": state,
                                "groups": summary.get("groups", [])}))
    print(f"state at {t0:g} s by {method}: {path} ({summary['wall_time_s']:.1f} s of wall)")


def shifted(points, t0):
    """A schedule [[t, v], ...] shifted by -t0, starting with its value at t0."""
    if not isinstance(points, list):
        return points
    def at(t):
        v = points[0][1]
        for (a, va), (b, vb) in zip(points, points[1:]):
            if a <= t < b:
                return va + (vb - va) * (t - a) / (b - a)
            if t >= b:
                v = vb
        return v
    out = [[0.0, at(t0)]] + [[round(t - t0, 12), v] for t, v in points if t > t0]
    return out


def window(t0, t1, methods, rerun=True):
    stored = json.loads((OUT / f"cst_state_{t0:g}.json").read_text())
    rows = []
    for method in methods:
        sc = base_scenario()
        sc["name"] = f"afc_cst_jam_window_{method.replace(':', '_')}"
        sc["t_end"] = round(t1 - t0, 12)
        sc["initial"] = stored["state"]
        value = {g["param"]: g.get("value", 1.0) for g in sc.pop("group", [])}
        for g in stored.get("groups", []):
            sc["params"].update({f"{g['param']}[{e}]": value.get(g["param"], 1.0) for e in g["elements"]})
        sc["inputs"] = {k: shifted(v, t0) for k, v in sc["inputs"].items()}
        sc["record"] = {"interval": 1e-3, "outputs": MEANS + ["T_max", "tripped"]}
        sc["integrator"] = integrator(method)
        tag = f"{t0:g}_{t1:g}_{method.replace(':', '_')}"
        out = run(sc, tag) if rerun else OUT / f"cst_window_{tag}"
        s = json.loads((out / "summary.json").read_text())
        with open(out / "signals.csv") as fh:
            data = list(csv.reader(fh))
        head = [h.split(" [")[0] for h in data[0]]
        vals = [[float(v) for v in r] for r in data[1:]]
        # The steady means before the jam (M_jam steps at 30 s), over [t0 + 0.1, 30) s: the first
        # 0.1 s after the start from the stored state carry a start transient (the discrete states
        # start afresh), which the methods resolve differently.
        tail = [r for r in vals if r[0] >= 0.1 - 1e-9 and r[0] + t0 < 30.0 - 1e-9]
        means = {m: sum(r[head.index(m)] for r in tail) / len(tail) for m in MEANS}
        trips = [(e["description"].split(":")[0], round(e["time"] + t0, 6)) for e in s["events"]
                 if "w_ref - w_o > dw_crit" in e["description"]]
        tm = s["signals"]["T_max"]
        rows.append(dict(method=method, wall=s["wall_time_s"], per_s=s["wall_time_s"] / (t1 - t0),
                         rhs=s["rhs_evals"], step=s["fixed_step"], peak=tm["max"], t_peak=tm["t_max"] + t0,
                         trips=trips, means=means, stiff=s.get("stiff_states", [])))
    ref = rows[0]
    print(f"window [{t0:g}, {t1:g}] s from the state by {stored['method']}; reference {ref['method']}")
    for r in rows:
        dpeak = r["peak"] / ref["peak"] - 1
        dtrip = [a[1] - b[1] for a, b in zip(r["trips"], ref["trips"])]
        dmean = max(abs(r["means"][m] - ref["means"][m]) / max(abs(ref["means"][m]), 1e-9) for m in MEANS)
        r["d_peak"], r["d_trips_ms"], r["d_means"] = dpeak, [d * 1e3 for d in dtrip], dmean
        print(f"{r['method']:>14}: wall {r['wall']:8.2f} s ({r['per_s']:6.2f} s per simulated s, ratio to the reference "
              f"{r['wall'] / ref['wall']:.3f}), {r['rhs']} rhs, step {r['step']}; peak T_max {r['peak'] / 1e6:.5f} MN at "
              f"{r['t_peak']:.4f} s ({dpeak:+.3%}); trips {r['trips']} (diff {[round(d * 1e3, 2) for d in dtrip]} ms); "
              f"means rel. diff {dmean:.1e}; stiff {[(x['state'], round(x['h_D'], 2)) for x in r['stiff']]}")
    path = OUT / f"cst_window_{t0:g}_{t1:g}.json"
    path.write_text(json.dumps(rows, indent=1))


def main(argv):
    if len(argv) >= 2 and argv[0] == "state":
        store_state(float(argv[1]), argv[2] if len(argv) > 2 else "verlet")
    elif len(argv) >= 4 and argv[0] in ("run", "table"):
        window(float(argv[1]), float(argv[2]), argv[3:], rerun=argv[0] == "run")
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main(sys.argv[1:])
