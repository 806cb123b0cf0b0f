"""The benchmark driver (bench/run calls it): equivalence checks of every peer's right-hand side
against afc's, then the timed runs, each in a process of its own, and one comparison table.

    bench.py [--reference] [--scenario startup] [--rtols 1e-5,1e-7,1e-9]
"""
import argparse
import json
import re
import subprocess
import sys
import time

import numpy as np

import common as C

PEERS = {"scipy": ("SciPy solve_ivp", "BDF, sparse FD Jacobian"),
         "casadi": ("CasADi CVODES", "BDF, exact SX Jacobian" + (", C (cc)" if __import__("shutil").which("cc") else "")),
         "diffsol": ("diffsol (pydiffsol)", "BDF, AD Jacobian, LLVM JIT")}


def available(peer):
    try:
        __import__({"scipy": "scipy.integrate", "casadi": "casadi", "diffsol": "pydiffsol"}[peer])
        return True
    except ImportError:
        return False


def run_measured(args, cwd=C.BENCH):
    """Runs `args` under a small Python wrapper that reports the child's own peak RSS (os.wait4)."""
    wrapper = ("import os,sys,subprocess,json;p=subprocess.Popen(sys.argv[1:]);"
               "_,st,ru=os.wait4(p.pid,0);print(json.dumps({'rc':os.waitstatus_to_exitcode(st),'rss_kb':ru.ru_maxrss}),file=sys.stderr)")
    p = subprocess.run([sys.executable, "-c", wrapper, *map(str, args)], cwd=cwd, capture_output=True, text=True)
    info = json.loads(p.stderr.strip().splitlines()[-1])
    if info["rc"] != 0:
        raise SystemExit(f"{' '.join(map(str, args))} failed:\n{p.stderr[-3000:]}")
    return p.stdout, info["rss_kb"] / 1024


# ---------------------------------------------------------------------------------------------
# afc runs.
def afc_methods():
    text = C.afc("run", "--help").stdout
    m = re.search(r"--method <([^>]*)>", text)
    return m.group(1).split("|") if m else ["rk4"]


def scenario_copy(case, tag, integrator):
    """A copy of the afc scenario with its [integrator] table replaced."""
    src = (C.MAIN / "scenarios" / f"{C.SCENARIOS[case]['afc']}.toml").read_text()
    block = "[integrator]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in integrator.items()) + "\n"
    text, n = re.subn(r"\[integrator\][^\[]*", block, src, count=1)
    if n != 1:
        raise SystemExit("scenario has no [integrator] table")
    C.OUT.mkdir(exist_ok=True)
    path = C.OUT / f"{case}_{tag}.toml"
    path.write_text(text)
    return path


def afc_signals(folder):
    with open(folder / "signals.csv") as fh:
        head = fh.readline().strip().split(",")
    data = np.loadtxt(folder / "signals.csv", delimiter=",", skiprows=1)
    cols = {}
    for k, h in enumerate(head):
        name = h.split(" [")[0]
        if not h.endswith("[pu]") and name not in cols:
            cols[name] = data[:, k]
    return cols["time_s"], cols


def afc_run(case, tag, integrator):
    path = scenario_copy(case, tag, integrator)
    out = C.OUT / f"afc_{case}_{tag}"
    _, rss = run_measured([C.AFC, "run", str(path), "--out", str(out)], cwd=C.MAIN)
    s = json.loads((out / "summary.json").read_text())
    t, outs = afc_signals(out)
    return dict(wall=s["wall_time_s"], nfev=s["rhs_evals"], njev=s.get("jacobian_evals"), rss_mb=rss,
                metrics=C.metrics_from_samples(C.SCENARIOS[case], t, outs),
                command=f"{C.AFC} run {path} --out {out}")


# ---------------------------------------------------------------------------------------------
# Equivalence checks.
def check_states(case, rng):
    """Random perturbations of the initial state, states along a run (CasADi-free: SciPy's RK45 on
    the common equations), and states that put the coupling slip into every table segment."""
    import peer_scipy
    m = peer_scipy.Drive()
    states = [(0.0, m.x0 + 1e-3 * rng.standard_normal(9))]
    from scipy.integrate import solve_ivp
    sol = solve_ivp(m.rhs, (0, 12.0), m.x0, t_eval=[0.05, 7.0, 12.0], rtol=1e-6, atol=1e-6)
    for t, x in zip(sol.t, sol.y.T):
        states.append((float(t), x * (1 + 1e-2 * rng.standard_normal(9))))
    for s in (-0.2, 0.03, 0.4, 0.9, 1.4):
        x = sol.y[:, -1].copy()
        x[8] = x[1] * (1 - s)
        states.append((12.0, x))
    return states


def check_peers(case, peers):
    print(f"\nEquivalence of the right-hand sides with `afc model eval {C.SCENARIOS[case]['model']}`:", flush=True)
    rng = np.random.default_rng(2024)
    states = check_states(case, rng)
    models = {}
    for peer in peers:
        mod = __import__(f"peer_{peer}")
        models[peer] = (mod, mod.build(case))  # the model without its integrator
    worst = {peer: 0.0 for peer in peers}
    for t, x in states:
        ref = C.afc_eval(C.SCENARIOS[case]["model"], dict(zip(C.DRIVE_STATES, map(float, x)), fill=C.fill_startup(t)), t)
        assert ref["states"] == C.DRIVE_STATES, ref["states"]
        for peer, (mod, model) in models.items():
            mine = model.rhs(t, x)
            err = np.abs(np.asarray(mine) - ref["rhs"]) / np.maximum(np.abs(ref["rhs"]), 1e-6 * np.max(np.abs(ref["rhs"])))
            worst[peer] = max(worst[peer], float(np.max(err)))
    for peer in peers:
        ok = worst[peer] <= 1e-9
        print(f"  {PEERS[peer][0]:22s} {len(states)} states: max rel. rhs error {worst[peer]:.1e}  {'ok' if ok else 'MISMATCH'}")
        if not ok:
            raise SystemExit(f"{peer}: right-hand side differs from afc's; no timing")


def check_conveyor(case):
    """The conveyor at a reduced chain: states with every element in a different situation (teeth
    engaged or not, on each race and wrap, near the shearer, jammed, loaded)."""
    import peer_casadi
    sc = C.SCENARIOS[case]
    n = sc["check_n"]
    jam = [j for j in range(n // 2 - 2, n // 2 + 1)]
    p = C.ChainParams(n=n, jam=jam)
    cas = peer_casadi.Conveyor(n, jam)
    names = C.conveyor_state_names(n)
    rng = np.random.default_rng(7)
    print(f"\nEquivalence of the conveyor right-hand sides with `afc model eval {sc['model']}` at chain.n = {n}:", flush=True)
    worst = {"SciPy (numpy)": 0.0, "CasADi (SX)": 0.0}
    for trial in range(4):
        s = p.x0()
        if trial > 0:   # running: drives near speed, chain moved on by up to a few elements, tensions varied
            s[[0, 1]] = rng.uniform(0, 30, 2)
            s[[4, 13]], s[[11, 20]] = rng.uniform(140, 157, 2), rng.uniform(130, 155, 2)
            s[[5, 14]] = rng.uniform(0, 6, 2)
            s[[6, 7, 8, 9, 15, 16, 17, 18]] = rng.uniform(-1, 1, 8)
            shift = rng.uniform(0, 3 * p.l)
            s[21:21 + n] += shift + 2e-4 * rng.standard_normal(n)
            s[[0, 1]] = (shift + rng.uniform(-3e-4, 3e-4, 2)) / (p.PCD / 2)
            s[21 + n:21 + 2 * n] = rng.uniform(-0.01, 1.7, n)
            s[21 + 2 * n:] = rng.uniform(0, 40, n)
            s[2] = rng.uniform(0, p.L_afc)
        s[21:21 + 2 * n] += 1e-6 * rng.standard_normal(2 * n) * (trial == 0)
        fill, M_jam = rng.uniform(0, 1), (1e5 if trial % 2 else 0.0)
        sets = dict(zip(names, map(float, s)), **{"chain.n": n, "fill": fill, "M_jam": M_jam})
        sets.update({f"chain.jam[{j}]": 1 for j in jam})
        ref = C.afc_eval(sc["model"], sets)
        assert ref["states"] == names, "afc's state order changed"
        r = np.asarray(ref["rhs"])
        for name, mine in (("SciPy (numpy)", C.conveyor_rhs_np(p, s, fill, M_jam)), ("CasADi (SX)", cas.rhs(fill, M_jam, s))):
            err = np.abs(mine - r) / np.maximum(np.abs(r), 1e-6 * np.max(np.abs(r)))
            worst[name] = max(worst[name], float(np.max(err)))
    for name, err in worst.items():
        print(f"  {name:22s} 4 states: max rel. rhs error {err:.1e}  {'ok' if err <= 1e-9 else 'MISMATCH'}")
        if err > 1e-9:
            raise SystemExit(f"{name}: conveyor right-hand side differs from afc's")
    print("  (diffsol: no DiffSL conveyor model; timed conveyor runs are not implemented, see README.md)")


# ---------------------------------------------------------------------------------------------
def reference(case):
    """afc RK4 at 1e-6 s, checked against 2e-6 s; written to bench/reference/CASE.json."""
    runs = {}
    for step in (2e-6, 1e-6):
        r = afc_run(case, f"ref_rk4_{step:g}", {"method": "rk4", "step": step})
        runs[step] = r
        print(f"  rk4 {step:g} s: wall {r['wall']:.1f} s  {r['metrics']}", flush=True)
    rel, dt = C.error_vs_ref(runs[2e-6]["metrics"], runs[1e-6]["metrics"])
    ref = dict(scenario=C.SCENARIOS[case]["afc"], settings={"method": "rk4", "step": 1e-6, "record_interval": 1e-3},
               command=runs[1e-6]["command"].replace(str(C.MAIN) + "/", ""),
               scenario_file=f"scenarios/{C.SCENARIOS[case]['afc']}.toml with its [integrator] table replaced by "
                             "method = \"rk4\", step = 1e-06 (bench.py scenario_copy)", metrics=runs[1e-6]["metrics"],
               self_check={"step": 2e-6, "max_rel_diff": rel, "max_time_diff_s": dt},
               afc_commit=subprocess.run(["git", "rev-parse", "HEAD"], cwd=C.MAIN, capture_output=True, text=True).stdout.strip())
    (C.BENCH / "reference").mkdir(exist_ok=True)
    (C.BENCH / "reference" / f"{case}.json").write_text(json.dumps(ref, indent=2) + "\n")
    print(f"  reference written: bench/reference/{case}.json (rk4 2e-6 vs 1e-6: rel {rel:.1e}, time {dt:.1e} s)")


def bench(case, rtols):
    if case == "jam":
        return check_conveyor(case)
    ref_path = C.BENCH / "reference" / f"{case}.json"
    if not ref_path.exists():
        raise SystemExit(f"no reference for {case}: run `bench/run --reference` first")
    ref = json.loads(ref_path.read_text())["metrics"]
    peers = [p for p in PEERS if available(p)]
    for p in PEERS:
        if p not in peers:
            print(f"{PEERS[p][0]}: not installed, skipped")
    check_peers(case, peers)

    rows = []
    methods = afc_methods()
    print(f"\nafc run methods: {methods}", flush=True)
    runs = [("afc", "RK4", "h = 1e-5 s", {"method": "rk4", "step": 1e-5})]
    runs += [("afc", "adaptive DOPRI5(4)", f"rtol = atol = {r:g}", {"method": "adaptive", "rtol": r, "atol": r}) for r in rtols]
    stiff = [m for m in methods if m not in ("rk4", "adaptive")]
    runs += [("afc", f"stiff ({m})", f"rtol = atol = {r:g}", {"method": m, "rtol": r, "atol": r}) for m in stiff for r in rtols]
    for tool, method, settings, integ in runs:
        print(f"  running afc {method} {settings}", flush=True)
        r = afc_run(case, re.sub(r"\W+", "_", f"{integ['method']}_{settings}"), integ)
        rows.append(dict(tool=tool, method=method, settings=settings, **r))
    if not stiff:
        rows.append(dict(tool="afc", method="stiff", settings="", skip="not available in this build (afc run --help)"))
    for peer in peers:
        for r in rtols:
            print(f"  running {peer} rtol = atol = {r:g}", flush=True)
            out, rss = run_measured([sys.executable, f"peer_{peer}.py", case, r, r])
            res = json.loads(out.strip().splitlines()[-1])
            rows.append(dict(tool=PEERS[peer][0], method=PEERS[peer][1], settings=f"rtol = atol = {r:g}", rss_mb=rss, **res))
    for r in rows:
        if "metrics" in r:
            r["rel_err"], r["t_err"] = C.error_vs_ref(r["metrics"], ref)
    C.print_table(rows, f"Scenario {case} ({C.SCENARIOS[case]['afc']}); error against bench/reference/{case}.json "
                        f"(rel err: largest relative error of {', '.join(k for k in ref if not k.startswith('t_'))}; "
                        f"t err: largest error of {', '.join(k for k in ref if k.startswith('t_'))})")
    C.OUT.mkdir(exist_ok=True)
    (C.OUT / f"table_{case}.json").write_text(json.dumps(rows, indent=1, default=str))
    print(f"\n(rows with all metrics: bench/out/table_{case}.json)")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--reference", action="store_true", help="compute the reference solutions (afc RK4 at 1e-6 s)")
    ap.add_argument("--scenario", default="startup", choices=sorted(C.SCENARIOS))
    ap.add_argument("--rtols", default="1e-5,1e-7,1e-9")
    a = ap.parse_args()
    if a.reference:
        reference(a.scenario)
    else:
        bench(a.scenario, [float(v) for v in a.rtols.split(",")])
