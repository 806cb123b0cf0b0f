"""Work against precision on the conveyor jam: every tool and method over one span from one stored
state, at several tolerances or steps, each run in a process of its own and repeated; errors of every
metric against the one reference; a table and plots of wall time against error.

    wp.py run [--repeat 3] CONFIG ...     CONFIG = TOOL:METHOD:VALUE[:scaled]
    wp.py table                           every stored run against the reference
    wp.py markdown                        the same, and the ensembles, as bench/README.md's tables
    wp.py plot                            bench/wp/wp_METRIC.svg, one per metric, and bench/wp/rows.json

TOOL:METHOD is one of afc:verlet, afc:rk4, casadi:rk (VALUE the step in s; afc:verlet:default is its
largest step, half the stability bound), afc:adaptive, afc:rodas, scipy:RK45, scipy:DOP853,
scipy:LSODA, scipy:BDF, casadi:bdf, casadi:bdf2, casadi:adams, diffsol:bdf, diffsol:tsit45,
diffsol:tr_bdf2, diffsol:esdirk34 (VALUE the tolerance); afc-jit is afc with the model file through
its JIT, scipy-numpy SciPy with the numpy rhs instead of numba's, casadi-c CasADi with the rhs as
generated C (peer_casadi.compiled_rhs) instead of its SX virtual machine, casadi-map with a
per-element function mapped over the elements as C (peer_casadi.MappedConveyor), diffsol-dae diffsol with
the tooth-force sums as algebraic prefix sums (conveyor_ds.py), which its implicit methods need.
Without `:scaled` the tolerance is one number, rtol = atol = VALUE; with it, every state has its
nominal size (jam.NOMINAL) and the test is absolute in that scale: afc `rtol = 0`, `atol = VALUE`
and [integrator.nominal]; SciPy a vector atol = VALUE * nominal with rtol at its floor (100 eps);
CasADi and diffsol the states scaled by their nominal sizes (y = x / nominal) with atol = VALUE and
rtol = 1e-14 (their solvers take one atol).

The span is [T0, T1] = [19.5, 21] s: the jam at 20 s, the peak link tension (20.75 s), the stall
(20.90 s). Runs: bench/out/wp/*.json (one file per configuration, a list of repeats).
"""
import argparse
import functools
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

import common as C

T0, T1 = 19.5, 21.0
WP = C.OUT / "wp"                  # the runs (gitignored)
SHOWN = C.BENCH / "wp"             # the plots and the table of the runs, as bench/README.md shows them
METRICS = [("max T_link", "peak link tension"), ("max T_max 10ms", "its 10 ms average"),
           ("max T_e_MG", "MG stall torque"), ("max T_e_TG", "TG stall torque"),
           ("t_cross v_mean<0.1", "stall time"), ("t_max T_link", "time of the peak tension")]


AFC_TOOLS = ("afc:", "afc-jit:")       # the configurations that run afc itself, not a peer
# A peer's variants: the peer's script and the flag that makes the variant.
PEER_VARIANTS = {"scipy-numpy": ("scipy", "--rhs=numpy"),      # the numpy rhs: the interpreter in every call
                 "casadi-c": ("casadi", "--rhs=c"),            # the rhs as generated C, compiled
                 "casadi-map": ("casadi", "--rhs=map"),        # a per-element function mapped, as C
                 "diffsol-dae": ("diffsol", "--form=dae")}     # the tooth-force sums as algebraic prefix sums
FIXED_STEP = ("rk4", "verlet", "rk")   # methods whose VALUE is the step


def key_of(config):
    return re.sub(r"[^\w.+-]+", "_", config)


def parse(config):
    parts = config.split(":")
    if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] != "scaled"):
        raise SystemExit(f"{config}: expected TOOL:METHOD:VALUE[:scaled]")
    tool, method, value = parts[:3]
    return tool, method, value, len(parts) == 4


def afc_integrator(method, value, scaled):
    import jam as J
    if method in ("rk4", "verlet"):
        if scaled:
            raise SystemExit(f"afc:{method} takes a step, not tolerances: no :scaled")
        return {"method": method} if value == "default" else {"method": method, "step": float(value)}
    tol = float(value)
    if scaled:
        return {"method": method, "rtol": 0.0, "atol": tol, "nominal": J.NOMINAL}
    return {"method": method, "rtol": tol, "atol": tol}


def run_afc(jam, state, config):
    """afc (the compiled model) or afc-jit (the model file through the JIT). `build` is the process's
    wall time less the integration's: loading the scenario and the stored state and writing the result
    folder, and for afc-jit also the JIT's compile."""
    import bench as B
    tool, method, value, scaled = parse(config)
    integ = afc_integrator(method, value, scaled)
    system = str(C.MAIN / "models" / "afc_fluid_coupling.model") if tool == "afc-jit" else None
    r = B.jam_window_run(jam, state, integ, "wp_" + key_of(config), t_end=T1, system=system)
    return dict(wall=r["wall"], nfev=r["nfev"], njev=r["njev"], steps=r["steps"], rss_mb=r["rss_mb"],
                metrics=r["metrics"], build=r["process"] - r["wall"], command=r["command"].replace(str(C.MAIN) + "/", ""))


def run_peer(config):
    import bench as B
    tool, method, value, scaled = parse(config)
    peer, flag = PEER_VARIANTS.get(tool, (tool, None))
    args = [sys.executable, f"peer_{peer}.py", "jam", value, value, T0, T1, f"--method={method}"]
    if flag:
        args.append(flag)
    if scaled:
        args.append("--scaled")
    out, rss = B.run_measured(args)
    res = json.loads(out.strip().splitlines()[-1])
    res["rss_mb"] = rss
    res["command"] = "cd bench && " + " ".join(map(str, args[1:]))
    return res


def run_one(jam, state, config):
    """One run of a configuration, afc's or a peer's."""
    return run_afc(jam, state, config) if config.startswith(AFC_TOOLS) else run_peer(config)


def check_peers(configs):
    """No peer is timed before its rhs agrees with afc's (bench.check_conveyor)."""
    if any(not c.startswith(AFC_TOOLS) for c in configs):
        import bench as B
        B.check_conveyor("jam")


def run(configs, repeat):
    import jam as J
    jam = J.Jam()
    state = np.load(C.OUT / f"jam_state_{T0:g}.npy")
    WP.mkdir(parents=True, exist_ok=True)
    check_peers(configs)
    for config in configs:
        path = WP / f"{key_of(config)}.json"
        runs = json.loads(path.read_text()) if path.exists() else []
        while len(runs) < repeat:
            print(f"  {config} run {len(runs) + 1} of {repeat} ...", flush=True)
            try:
                r = run_one(jam, state, config)
            except SystemExit as e:        # a configuration that fails is a row that says why
                r = dict(failed=str(e)[-2000:])
            runs.append(dict(r, config=config))
            path.write_text(json.dumps(runs, indent=1))
            if "failed" in r:
                print(f"    failed: {r['failed'][-400:]}", flush=True)
                break
            print(f"    wall {r['wall']:.2f} s  {r['metrics']}", flush=True)


@functools.lru_cache(maxsize=None)
def reference():
    """The reference's metrics over [T0, T1] and bench/reference/jam.json itself (read once)."""
    ref = json.loads((C.BENCH / "reference" / "jam.json").read_text())
    if ref["window"] == [T0, T1]:
        return ref["metrics"], ref
    import bench as B
    import jam as J
    return B.jam_ref_metrics(J.Jam(), T1), ref


@functools.lru_cache(maxsize=None)
def ensembles():
    """The perturbed-start ensembles over [T0, T1] with two members or more (bench.py --ensemble N
    --until T1), read once."""
    path = C.OUT / "ensemble_jam.json"
    if not path.exists():
        return ()
    return tuple(e for e in json.loads(path.read_text()).values()
                 if abs(e["t0"] - T0) <= 1e-9 and abs(e["t1"] - T1) <= 1e-9 and len(e["runs"]) > 1)


def members(e, k):
    """Metric k of an ensemble's members."""
    return np.array([m["metrics"][k] for m in e["runs"] if k in m["metrics"]])


def spread(v, k):
    """The sample standard deviation of metric k's values v: in seconds for a time, relative for a value."""
    sd = v.std(ddof=1)
    return sd if k.startswith("t_") else sd / abs(v.mean())


def errors(m, ref):
    """Per metric: the relative error of a value, the absolute error of a time (s)."""
    out = {}
    for k, _ in METRICS:
        if k in m and k in ref:
            out[k] = abs(m[k] - ref[k]) if k.startswith("t_") else abs(m[k] - ref[k]) / abs(ref[k])
    return out


def rows():
    ref, _ = reference()
    rs = []
    for path in sorted(WP.glob("*.json")):
        runs = json.loads(path.read_text())
        ok = [r for r in runs if "failed" not in r]
        config = runs[0]["config"]
        tool, method, value, scaled = parse(config)
        row = dict(config=config, tool=tool, method=method, value=value, scaled=scaled, repeats=len(ok))
        if not ok:
            row["failed"] = runs[0]["failed"]
        else:
            walls = sorted(r["wall"] for r in ok)
            row.update(wall=float(np.median(walls)), walls=walls, build=ok[0].get("build"),
                       nfev=ok[0].get("nfev"), njev=ok[0].get("njev"), steps=ok[0].get("steps"),
                       rss_mb=max(r.get("rss_mb") or 0 for r in ok), metrics=ok[0]["metrics"],
                       errors=errors(ok[0]["metrics"], ref), command=portable(ok[0].get("command")))
        rs.append(row)
    return rs, ref


def portable(command):
    """A command as a reader reruns it: `afc` for the binary that ran (AFC_BIN)."""
    if not command:
        return command
    first, _, rest = command.partition(" ")
    return f"afc {rest}" if first.endswith("/afc") or "afc-" in first.rsplit("/", 1)[-1] else command


def fmt(v, spec):
    return "n/a" if v is None else format(v, spec)


def err_text(k, e):
    """An error of metric k as the tables print it: in ms for a time, relative for a value."""
    return f"{e * 1e3:.2f}" if k.startswith("t_") else f"{e:.1e}"


def table():
    rs, ref = rows()
    print(f"Work against precision over [{T0:g}, {T1:g}] s from the stored state; errors against "
          f"bench/reference/jam.json (afc RK4 1e-6 s) over the same span: values relative, times in ms")
    print("reference: " + ", ".join(f"{k} {ref[k]:.6g}" for k, _ in METRICS if k in ref))
    head = ["configuration", "runs", "wall s (median)", "walls", "build s", "rhs", "jac", "steps", "RSS MB"] + [k for k, _ in METRICS]
    body, failed = [], []
    for r in rs:
        if "failed" in r:
            failed.append(f"{r['config']}: " + why_failed(r))
            continue
        e = r["errors"]
        body.append([r["config"], str(r["repeats"]), f"{r['wall']:.2f}", "/".join(f"{w:.2f}" for w in r["walls"]),
                     fmt(r["build"], ".1f"), fmt(r["nfev"], "d"), fmt(r["njev"], "d"), fmt(r["steps"], "d"), f"{r['rss_mb']:.0f}"]
                    + [err_text(k, e[k]) if k in e else "n/a" for k, _ in METRICS])
    widths = [max(len(b[i]) for b in body + [head]) for i in range(len(head))]
    print("  ".join(h.ljust(w) for h, w in zip(head, widths)))
    for b in body:
        print("  ".join(c.ljust(w) for c, w in zip(b, widths)))
    for f in failed:
        print(f"failed: {f}")
    floors(ref)


def why_failed(r):
    """A failed run's reason: the last line of its message that is not the process's exit record
    (bench.run_measured's {"rc": ...}); a peer's solver times count from the span's start T0."""
    lines = [x for x in r["failed"].strip().splitlines() if x.strip() and not x.startswith('{"rc"')]
    why = lines[-1] if lines else r["failed"].strip()
    return re.sub(r"at time = ([0-9.eE+-]+)", lambda m: f"at {float(m.group(1)):.3f} s into the span", why)


def label(r):
    """A row's tool, method and setting as the README's tables name them."""
    tool = {"afc": "afc", "afc-jit": "afc (JIT)", "scipy": "SciPy (numba rhs)", "scipy-numpy": "SciPy (numpy rhs)",
            "casadi": "CasADi (SX VM)", "casadi-c": "CasADi (C rhs)", "casadi-map": "CasADi (mapped C rhs)", "diffsol": "diffsol",
            "diffsol-dae": "diffsol (DAE sums)"}[r["tool"]]
    method = {"verlet": "Verlet", "rk4": "RK4", "adaptive": "DOPRI5", "rodas": "RODAS", "bdf": "BDF", "bdf2": "BDF, orders 1-2", "adams": "Adams",
              "tsit45": "Tsit5(4)", "rk": "RK4 (rk plugin)", "tr_bdf2": "TR-BDF2", "esdirk34": "ESDIRK3(4)"}.get(r["method"], r["method"])
    if r["tool"].startswith("casadi") and r["method"] != "rk":
        method = "CVODES " + method
    if r["method"] in FIXED_STEP:
        setting = "h = 6.2e-5 s (the default)" if r["value"] == "default" else f"h = {r['value']} s"
    else:
        setting = f"tol {r['value']}, " + ("scaled" if r["scaled"] else "rtol = atol")
    return tool, method, setting


def markdown():
    """The runs and the ensembles as the Markdown tables of bench/README.md."""
    rs, ref = rows()
    names = [("max T_link", "T_link"), ("max T_max 10ms", "T 10ms"), ("max T_e_MG", "T_e_MG"), ("max T_e_TG", "T_e_TG"),
             ("t_cross v_mean<0.1", "stall ms")]
    print("| tool | method | setting | runs | wall s | build s | rhs evals | RSS MB | " + " | ".join(n for _, n in names) + " |")
    print("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | " + " | ".join("---:" for _ in names) + " |")
    order = ["afc", "afc-jit", "scipy", "scipy-numpy", "casadi", "casadi-c", "casadi-map", "diffsol", "diffsol-dae"]
    rs.sort(key=lambda r: (order.index(r["tool"]), r["method"], r["scaled"], -float(r["value"]) if r["value"] != "default" else -1.0))
    for r in rs:
        tool, method, setting = label(r)
        if "failed" in r:
            print(f"| {tool} | {method} | {setting} | 0 | {why_failed(r)} |" + " |" * (len(names) + 3))
            continue
        e = r["errors"]
        cells = [err_text(k, e[k]) if k in e else "n/a" for k, _ in names]
        walls = f"{r['wall']:.2f}"
        print(f"| {tool} | {method} | {setting} | {r['repeats']} | {walls} | {fmt(r['build'], '.1f')} | {fmt(r['nfev'], 'd')} | "
              f"{r['rss_mb']:.0f} | " + " | ".join(cells) + " |")
    if not ensembles():
        return
    print("\n| method | members | mean wall s | T_link MN: mean (range), sd | T 10ms MN: mean, sd | T_e_MG N m: mean, sd | T_e_TG N m: mean, sd | stall s: mean, sd ms |")
    print("| --- | ---: | ---: | --- | --- | --- | --- | --- |")
    for e in ensembles():
        v = lambda k: members(e, k)
        T, T10, mg, tg, st = v("max T_link") / 1e6, v("max T_max 10ms") / 1e6, v("max T_e_MG"), v("max T_e_TG"), v("t_cross v_mean<0.1")
        rel = lambda k: f"{spread(v(k), k):.2%}"
        name = {"verlet:1": "Verlet, the default step (6.2e-5 s)",
                "rk4:1e-6": "rk4 1e-6 (the reference's method; member 0 is the reference)"}.get(e["method"], e["method"].replace(":", " "))
        print(f"| {name} | {len(e['runs'])} | {np.mean([r['wall'] for r in e['runs']]):.1f} | {T.mean():.4f} ({T.min():.4f}-{T.max():.4f}), {rel('max T_link')} | "
              f"{T10.mean():.4f}, {rel('max T_max 10ms')} | {mg.mean():.1f}, {mg.std(ddof=1):.2f} | {tg.mean():.1f}, {tg.std(ddof=1):.2f} | "
              f"{st.mean():.4f}, {st.std(ddof=1) * 1e3:.2f} |")


def floor_levels(ref, k):
    """The levels below which an error of metric k is not resolved: the reference's self-check and
    each ensemble's standard deviation (as plotted)."""
    out = []
    _, r = reference()
    check = (r.get("self_check") or {}).get("metrics")
    if check and k in check:
        e = errors(check, ref).get(k)
        if e:
            out.append((e, "reference self-check (RK4 2e-6 s)", "--"))
    # The reference method's own ensemble where it was run, else RK4 at 1e-5 s's.
    shown = {e["method"]: e for e in ensembles()}
    e = shown.get("rk4:1e-6") or shown.get("rk4:1e-5")
    if e is not None and len(members(e, k)) > 1:
        v = members(e, k)
        step = e["method"].split(":")[1]
        out.append((spread(v, k), f"sd of {len(v)} RK4 {step} s starts perturbed by {e['eps']:g}", ":"))
    return out


def floors(ref):
    """What an error can be compared with: the reference's self-check (RK4 2e-6 s against 1e-6 s) and
    the spread of the perturbed-start ensembles over the same span (bench.py --ensemble N --until T1)."""
    _, r = reference()
    check = r.get("self_check") or {}
    if check.get("metrics"):
        e = errors(check["metrics"], ref)
        print(f"\nreference self-check, RK4 {check['step']:g} s against the reference: "
              + ", ".join(f"{k} {err_text(k, v)}" + (" ms" if k.startswith("t_") else "") for k, v in e.items()))
    for e in ensembles():
        parts = []
        for k, _ in METRICS:
            v = members(e, k)
            if len(v) > 1:
                unit = " ms" if k.startswith("t_") else ""
                mean_err = errors({k: v.mean()}, ref)[k]
                parts.append(f"{k} sd {err_text(k, spread(v, k))}{unit}, mean off {err_text(k, mean_err)}{unit}")
        print(f"ensemble {e['method']} ({len(e['runs'])} starts perturbed by {e['eps']:g}): " + "; ".join(parts))


def plot():
    import matplotlib
    matplotlib.use("svg")
    import matplotlib.pyplot as plt
    matplotlib.rcParams["svg.hashsalt"] = "afc"          # the same runs give the same files
    rs, ref = rows()
    SHOWN.mkdir(exist_ok=True)
    (SHOWN / "rows.json").write_text(json.dumps(dict(span=[T0, T1], reference=ref, rows=rs), indent=1) + "\n")
    series = {}
    for r in rs:
        if "failed" in r:
            continue
        label = f"{r['tool']} {r['method']}" + (" scaled" if r["scaled"] else "")
        series.setdefault(label, []).append(r)
    for k, title in METRICS:
        fig, ax = plt.subplots(figsize=(7, 5))
        for label, pts in sorted(series.items()):
            pts = [p for p in pts if k in p["errors"]]
            pts.sort(key=lambda p: p["wall"])
            if not pts:
                continue
            err = [max(p["errors"][k], 1e-7) for p in pts]     # an exact match drawn at the log axis' floor
            style = "-o" if label.startswith("afc") else "--s"
            ax.loglog([p["wall"] for p in pts], err, style, label=label, markersize=4)
        for level, text, style in floor_levels(ref, k):
            ax.axhline(level, linestyle=style, color="grey", linewidth=1)
            ax.annotate(text, (0.01, level), xycoords=("axes fraction", "data"), fontsize=6, color="grey", va="bottom")
        ax.set_xlabel(f"wall time over [{T0:g}, {T1:g}] s (s, median of the repeats)")
        ax.set_ylabel("absolute error (s)" if k.startswith("t_") else "relative error")
        ax.set_title(f"{title} ({k}) against afc RK4 1e-6 s")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        path = SHOWN / f"wp_{key_of(k)}.svg"
        fig.tight_layout()
        fig.savefig(path, metadata={"Date": None})         # no time stamp: the same runs, the same file
        plt.close(fig)
        print(f"  {path.relative_to(C.MAIN)}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["run", "table", "markdown", "plot"])
    ap.add_argument("configs", nargs="*")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_intermixed_args()
    if a.what == "run":
        run(a.configs, a.repeat)
    elif a.what == "table":
        table()
    elif a.what == "markdown":
        markdown()
    else:
        plot()
