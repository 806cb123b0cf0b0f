"""The benchmark driver (bench/run calls it): equivalence checks of every peer's right-hand side
against afc's, then the timed runs, each in a process of its own, and one comparison table.

    bench.py [--reference] [--scenario startup] [--rtols 1e-5,1e-7,1e-9]
"""
import argparse
import functools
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
STIFF_CANDIDATES = ["bdf", "rodas", "esdirk", "radau", "sdirk", "rosenbrock", "stiff"]


def afc_methods():
    """The methods of `afc run --help`, plus any stiff method the scenario files accept that the help
    does not list (probed on the 9-state start-up for 1 ms: an unknown method is a scenario error)."""
    text = C.afc("run", "--help").stdout
    m = re.search(r"--method <([^>]*)>", text)
    methods = m.group(1).split("|") if m else ["rk4"]
    for cand in STIFF_CANDIDATES:
        if cand in methods:
            continue
        path = scenario_copy("startup", f"probe_{cand}", {"method": cand, "rtol": 1e-5, "atol": 1e-5})
        r = subprocess.run([C.AFC, "run", str(path), "--t-end", "0.001", "--out", str(C.OUT / f"probe_{cand}")],
                           cwd=C.MAIN, capture_output=True, text=True)
        if r.returncode == 0:
            methods.append(cand)
    return methods


def scenario_copy(case, tag, integrator):
    """A copy of the afc scenario with its [integrator] table replaced."""
    src = (C.MAIN / "scenarios" / f"{C.SCENARIOS[case]['afc']}.toml").read_text()
    block = "[integrator]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in integrator.items()) + "\n"
    # The table's header at the start of a line (a description may name "[integrator]" in its text),
    # and its lines up to the next table.
    text, n = re.subn(r"(?m)^\[integrator\][^\n]*\n(?:(?!\[).*\n?)*", block, src, count=1)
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
    engaged or not, on each race and wrap, near the shearer, jammed, loaded), evaluated once by afc
    and compared with every available peer."""
    import peer_casadi
    sc = C.SCENARIOS[case]
    n = sc["check_n"]
    jam = [j for j in range(n // 2 - 2, n // 2 + 1)]
    p = C.ChainParams(n=n, jam=jam)
    names = C.conveyor_state_names(n)
    rng = np.random.default_rng(7)
    print(f"\nEquivalence of the conveyor right-hand sides with `afc model eval {sc['model']}` at chain.n = {n}:", flush=True)
    cases = []      # (state, fill, M_jam, afc's rhs)
    # Trials 4 and 5 (states 5 and 6) put elements inside the tooth forces' ramps (within L_eng of a wrap's end), which
    # the random shifts miss (0.2 m of ramps in a 528 m loop): at n = 40 one element is on each wrap at
    # a time (l = 13.2 m > L_w), and the one 20 elements on is on the other wrap at the same distance
    # u from its entry (L_afc + L_w = 20 l), so the TG half of the chain is offset by a few cm (the links
    # between take it up, 1-2 mm each) to put the two at different points of their ramps. Targets:
    # u on the MG and on the TG wrap (trial 4 at the entries, trial 5 at the exits), teeth pushing.
    ramp_u = {4: (0.012, 0.035), 5: (p.L_w - 0.008, p.L_w - 0.046)}
    for trial in range(6):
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
        if trial in ramp_u:
            u_MG, u_TG = ramp_u[trial]
            a, b = n // 2 - 1, n - 1                        # 0-based: the elements on the MG and TG wraps
            dist = np.minimum(np.abs(np.arange(n) - b), n - np.abs(np.arange(n) - b))   # elements from b, cyclic
            off = (u_TG - u_MG) * np.clip((n // 2 - 1 - dist) / (n // 2 - 2), 0.0, 1.0)   # 1 near b, 0 near a
            s[21:21 + n] = p.i0 * p.delta + (p.l - p.L_w + u_MG) + off + 2e-5 * rng.standard_normal(n)
            x = s[21:21 + n]
            s[0] = (x[a] - a * p.delta + 2e-4) / (p.PCD / 2)     # gap_MG[a] = 0.2 mm: the tooth pushes
            s[1] = (x[b] - b * p.delta + 3e-4) / (p.PCD / 2)
            X = np.mod(p.i0 * p.l + x, p.L_chain)
            sm, _, st, _ = C.engagement_ramp(C.NumpyOps, p, X)
            assert 0 < sm[a] < 1 and 0 < st[b] < 1, "the ramp states missed the ramps"
            print(f"  state {trial + 1}: element {a + 1} {X[a] - p.L_afc:.4f} m into the MG wrap (s = {sm[a]:.3f}), "
                  f"element {b + 1} {X[b] - (p.L_chain - p.L_w):.4f} m into the TG wrap (s = {st[b]:.3f})", flush=True)
        s[21:21 + 2 * n] += 1e-6 * rng.standard_normal(2 * n) * (trial == 0)
        fill, M_jam = rng.uniform(0, 1), (1e5 if trial % 2 else 0.0)
        sets = dict(zip(names, map(float, s)), **{"chain.n": n, "fill": fill, "M_jam": M_jam})
        sets.update({f"chain.jam[{j}]": 1 for j in jam})
        ref = C.afc_eval(sc["model"], sets)
        assert ref["states"] == names, "afc's state order changed"
        cases.append((s, fill, M_jam, np.asarray(ref["rhs"])))
    # A peer whose states are scaled holds s / nominal, which rounds s: it is compared with the numpy
    # rhs (checked against afc's above it) at the state it holds, nominal * (s / nominal), since the
    # rounding alone moves the chain's accelerations by ~1e-8 (a tension is x[i+1] - x[i] of tens of m).
    represented = {}
    cas = peer_casadi.Conveyor(n, jam)
    cas_c = peer_casadi.compiled_rhs(cas.f)
    cas_map = peer_casadi.MappedConveyor(n, jam, jit=True).f
    peers = [("SciPy (numpy)", lambda s, fill, M_jam: C.conveyor_rhs_np(p, s, fill, M_jam)),
             ("CasADi (SX)", lambda s, fill, M_jam: cas.rhs(fill, M_jam, s)),
             ("CasADi (C)", lambda s, fill, M_jam: np.array(cas_c(s, fill, M_jam)).ravel()),
             ("CasADi (mapped, C)", lambda s, fill, M_jam: np.array(cas_map(s, fill, M_jam)).ravel())]
    try:
        import numba_conveyor
        nb = numba_conveyor.Rhs(p)
        peers.append(("SciPy (numba)", lambda s, fill, M_jam: nb(s, fill, M_jam)))
    except ImportError:
        print("  numba is not installed: SciPy's compiled rhs is not checked")
    if available("diffsol"):
        import peer_diffsol
        dm = peer_diffsol.conveyor_model(n, jam)
        peers.append(("diffsol (DiffSL)", lambda s, fill, M_jam: dm.rhs_at(s, fill, M_jam)))
        dae = peer_diffsol.conveyor_model(n, jam, dae=True, scaled=True)
        peers.append(("diffsol (DAE, scaled)", lambda s, fill, M_jam: dae.rhs_at(s, fill, M_jam)))
        represented[peers[-1][0]] = dae.represented
    for name, rhs in peers:
        worst, where = 0.0, ""
        for k, (s, fill, M_jam, r) in enumerate(cases):
            mine = np.asarray(rhs(s, fill, M_jam))
            if name in represented:
                r = C.conveyor_rhs_np(p, represented[name](s), fill, M_jam)
            rel = np.abs(mine - r) / np.maximum(np.abs(r), 1e-6 * np.max(np.abs(r)))
            if rel.max() > worst:
                worst, where = float(rel.max()), f"der({names[int(rel.argmax())]}) at state {k + 1}"
        against = " against numpy at its rounded state" if name in represented else ""
        print(f"  {name:22s} {len(cases)} states: max rel. rhs error {worst:.1e} ({where}){against}  {'ok' if worst <= 1e-9 else 'MISMATCH'}")
        if worst > 1e-9:
            raise SystemExit(f"{name}: conveyor right-hand side differs from afc's")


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


def bench(case, rtols, peers_only=None, t0_peers=None, t1_peers=None, repeat=3):
    if case == "jam":
        check_conveyor(case)
        return bench_jam(rtols, peers_only, t0_peers, t1_peers)
    ref_path = C.BENCH / "reference" / f"{case}.json"
    if not ref_path.exists():
        raise SystemExit(f"no reference for {case}: run `bench/run --reference` first")
    ref = json.loads(ref_path.read_text())["metrics"]
    peers = [p for p in PEERS if available(p)]
    for p in PEERS:
        if p not in peers:
            print(f"{PEERS[p][0]}: not installed, skipped")
    check_peers(case, peers)

    methods = afc_methods()
    print(f"\nafc run methods: {methods}", flush=True)
    runs = [("afc", "RK4", "h = 1e-5 s", {"method": "rk4", "step": 1e-5})]
    if "verlet" in methods:
        runs += [("afc", "velocity Verlet", "h = 1e-4 s", {"method": "verlet", "step": 1e-4})]
    runs += [("afc", "adaptive DOPRI5(4)", f"rtol = atol = {r:g}", {"method": "adaptive", "rtol": r, "atol": r}) for r in rtols]
    stiff = [m for m in methods if m not in ("rk4", "adaptive", "verlet")]
    runs += [("afc", f"stiff ({m})", f"rtol = atol = {r:g}", {"method": m, "rtol": r, "atol": r}) for m in stiff for r in rtols]

    def afc_once(tool, method, settings, integ):
        print(f"  running afc {method} {settings}", flush=True)
        return dict(tool=tool, method=method, settings=settings,
                    **afc_run(case, re.sub(r"\W+", "_", f"{integ['method']}_{settings}"), integ))

    def peer_once(peer, r):
        print(f"  running {peer} rtol = atol = {r:g}", flush=True)
        out, rss = run_measured([sys.executable, f"peer_{peer}.py", case, r, r])
        res = json.loads(out.strip().splitlines()[-1])
        return dict(tool=PEERS[peer][0], method=PEERS[peer][1], settings=f"rtol = atol = {r:g}", rss_mb=rss, **res)

    # Every configuration once per round, `repeat` rounds: a configuration's runs are spread over the
    # whole command, so that the machine's drift over minutes reaches every row alike; each row is
    # its first run with the median wall of all (the runs' counters and metrics are equal).
    todo = [functools.partial(afc_once, *run) for run in runs]
    todo += [functools.partial(peer_once, peer, r) for peer in peers for r in rtols]
    rounds = [[once() for once in todo] for _ in range(repeat)]
    rows = []
    for each in zip(*rounds):
        walls = sorted(r["wall"] for r in each)
        rows.append(dict(each[0], walls=walls, wall=float(np.median(walls)), walls_text="/".join(f"{w:.3f}" for w in walls)))
    if not stiff:
        rows.append(dict(tool="afc", method="stiff", settings="", skip="not available in this build (afc run --help)"))
    for r in rows:
        if "metrics" in r:
            r["rel_err"], r["t_err"] = C.error_vs_ref(r["metrics"], ref)
    C.print_table(rows, f"Scenario {case} ({C.SCENARIOS[case]['afc']}); error against bench/reference/{case}.json "
                        f"(rel err: largest relative error of {', '.join(k for k in ref if not k.startswith('t_'))}; "
                        f"t err: largest error of {', '.join(k for k in ref if k.startswith('t_'))}); "
                        f"wall s: the median of {repeat} runs",
                  extra=[("walls s", "walls_text")])
    C.OUT.mkdir(exist_ok=True)
    (C.OUT / f"table_{case}.json").write_text(json.dumps(rows, indent=1, default=str))
    print(f"\n(rows with all metrics: bench/out/table_{case}.json)")


# ---------------------------------------------------------------------------------------------
# The jam (scenario `jam`): afc rows, peer rows, the reference over the jam window.
def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(v)


def toml_text(d):
    """A small TOML writer for scenario dictionaries (scalars, lists, tables, arrays of tables)."""
    out = [f"{json.dumps(k) if '.' in k or '[' in k else k} = {toml_value(v)}" for k, v in d.items() if not isinstance(v, (dict, list)) or (isinstance(v, list) and not (v and isinstance(v[0], dict)))]
    for k, v in d.items():
        if isinstance(v, dict):
            out.append(f"\n[{k}]")
            out += [f"{json.dumps(kk)} = {toml_value(vv)}" for kk, vv in v.items() if not isinstance(vv, dict)]
            for kk, vv in v.items():         # a table inside a table: [integrator.nominal]
                if isinstance(vv, dict):
                    out.append(f"\n[{k}.{kk}]")
                    out += [f"{json.dumps(x)} = {toml_value(y)}" for x, y in vv.items()]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                out.append(f"\n[[{k}]]")
                out += [f"{kk} = {toml_value(vv)}" for kk, vv in item.items()]
    return "\n".join(out) + "\n"


def jam_afc_metrics(jam, folder, t_shift=0.0):
    import jam as J
    t, cols = afc_signals(folder)
    summary = json.loads((folder / "summary.json").read_text())
    return J.afc_metrics(jam, t + t_shift, cols, summary, t_shift)


def jam_afc_run(jam, tag, integrator):
    """The jam scenario as it is, with its [integrator] table replaced."""
    path = scenario_copy("jam", tag, integrator)
    out = C.OUT / f"afc_jam_{tag}"
    _, rss = run_measured([C.AFC, "run", str(path), "--out", str(out)], cwd=C.MAIN)
    s = json.loads((out / "summary.json").read_text())
    return dict(wall=s["wall_time_s"], nfev=s["rhs_evals"], njev=s.get("jacobian_evals"), rss_mb=rss,
                metrics=jam_afc_metrics(jam, out), command=f"{C.AFC} run {path} --out {out}")


# The scenario keys a prefix or window copy keeps: what the run is, not what it reports (plots,
# profiles, arrays and metrics name signals and times of the whole run).
RUN_KEYS = ("name", "description", "system", "t_end", "params", "group", "inputs", "initial", "record", "integrator")


def jam_prefix_state(jam, step=1e-5):
    """afc RK4 at `step` from 0 to t_from (the jam window's start), every state recorded at the end:
    bench/out/jam_state_T.npy in afc's state order."""
    import tomllib
    path = C.OUT / f"jam_state_{jam.t_from:g}.npy"
    if path.exists():
        print(f"  stored state at {jam.t_from:g} s: {path.relative_to(C.MAIN)} (delete it to recompute)")
        return np.load(path), json.loads(path.with_suffix(".json").read_text())
    sc = tomllib.loads(jam.path.read_text())
    names = C.conveyor_state_names(jam.n)
    sc = {k: v for k, v in sc.items() if k in RUN_KEYS}
    sc["name"], sc["t_end"] = "afc_fc_jam_prefix", jam.t_from
    sc["record"] = {"interval": jam.t_from / 10, "outputs": ["T_max"], "states": names}
    sc["integrator"] = {"method": "rk4", "step": step}
    C.OUT.mkdir(exist_ok=True)
    scen = C.OUT / "jam_prefix.toml"
    scen.write_text(toml_text(sc))
    out = C.OUT / "afc_jam_prefix"
    print(f"  afc RK4 {step:g} s from 0 to {jam.t_from:g} s, all states recorded ...", flush=True)
    run_measured([C.AFC, "run", str(scen), "--out", str(out)], cwd=C.MAIN)
    with open(out / "signals.csv") as fh:
        head = [h.split(" [")[0] for h in fh.readline().strip().split(",")]
    data = np.loadtxt(out / "signals.csv", delimiter=",", skiprows=1)
    last = data[-1]
    if abs(last[0] - jam.t_from) > 1e-9:
        raise SystemExit(f"the prefix run's last sample is at {last[0]}, not {jam.t_from}")
    col = {h: k for k, h in enumerate(head)}
    state = np.array([last[col[nm]] for nm in names])
    info = dict(t=jam.t_from, step=step, command=f"{C.AFC} run {scen} --out {out}",
                wall_s=json.loads((out / "summary.json").read_text())["wall_time_s"])
    np.save(path, state)
    path.with_suffix(".json").write_text(json.dumps(info, indent=1))
    return state, info


def jam_window_scenario(jam, state, integrator, tag, outputs=None, t_end=None, system=None):
    """The jam window [t_from, t_end] as a scenario of its own: time shifted by -t_from, the stored
    state as [initial], the schedules shifted; `t_end` (absolute) shortens it; `system` replaces the
    scenario's (a model file's path: afc loads it through its JIT)."""
    import jam as J
    import tomllib
    sc = tomllib.loads(jam.path.read_text())
    names = C.conveyor_state_names(jam.n)
    # The jam's elements by number: a [[group]] would find them by position again, from the stored
    # state, a chain's travel further on.
    sc = {k: v for k, v in sc.items() if k in RUN_KEYS and k != "group"}
    sc["params"] = {**sc.get("params", {}), **{f"chain.jam[{j}]": 1 for j in jam.jam}}
    t0 = jam.t_from
    sc["name"], sc["t_end"] = f"afc_fc_jam_window_{tag}", round((t_end or jam.t_end) - t0, 12)
    sc["initial"] = dict(zip(names, map(float, state)))
    fill = [[0.0, jam.fill(t0)]] + [[round(t - t0, 12), v] for t, v in jam.fill_points if t > t0]
    sc["inputs"] = {"V_MG": 3300.0, "V_TG": 3300.0, "f_MG": 50.0, "f_TG": 50.0, "fill": fill,
                    "M_jam": [[0.0, 0.0], [round(jam.t_jam - t0, 12), 0.0], [round(jam.t_jam - t0, 12), jam.M_jam]]}
    sc["record"] = {"interval": jam.record_interval, "outputs": outputs or J.OUTPUTS}
    sc["integrator"] = integrator
    if system:
        sc["system"] = system
    sc["profile"] = [{"name": "T_link", "value": "chain.T_link", "position": "chain.X_link",
                      "length": jam.params().L_chain, "bins": 528, "from": 0.0}]
    path = C.OUT / f"jam_window_{tag}.toml"
    path.write_text(toml_text(sc))
    return path


def jam_window_run(jam, state, integrator, tag, t_end=None, system=None):
    path = jam_window_scenario(jam, state, integrator, tag, t_end=t_end, system=system)
    out = C.OUT / f"afc_jam_window_{tag}"
    t_start = time.perf_counter()
    _, rss = run_measured([C.AFC, "run", str(path), "--out", str(out)], cwd=C.MAIN)
    process = time.perf_counter() - t_start
    s = json.loads((out / "summary.json").read_text())
    return dict(wall=s["wall_time_s"], nfev=s["rhs_evals"], njev=s.get("jacobian_evals"), rss_mb=rss,
                steps=s.get("steps"), rejected=s.get("rejected_steps"), process=process,
                metrics=jam_afc_metrics(jam, out, t_shift=jam.t_from), command=f"{C.AFC} run {path} --out {out}")


ENSEMBLE_EPS = 1e-12       # relative size of the perturbation of the element speeds at t_from


def perturbed_state(jam, state, member, eps=ENSEMBLE_EPS):
    """Member 0: the stored state; member k > 0: every element speed v[i] times 1 + eps*z, z standard
    normal from a generator seeded with k (the same perturbation for every method)."""
    if member == 0:
        return state
    n, s = jam.n, state.copy()
    s[21 + n:21 + 2 * n] *= 1.0 + eps * np.random.default_rng(member).standard_normal(n)
    return s


def parse_method(text):
    """`rk4:1e-5` or `verlet:1e-4` (fixed step), `adaptive:1e-5` or `rodas:1e-3` (rtol = atol)."""
    name, _, value = text.partition(":")
    v = float(value)
    return {"method": name, "step": v} if name in ("rk4", "verlet") else {"method": name, "rtol": v, "atol": v}


def jam_ensemble(methods, members, t1, eps=ENSEMBLE_EPS):
    """The conditioning of the jam's metrics: for each method, `members` runs of the window
    [t_from, t1] from the stored state, perturbed by a relative `eps` in the element speeds (member 0
    unperturbed); the spread of every metric over the members. bench/out/ensemble_jam.json."""
    import jam as J
    jam = J.Jam()
    state, _ = jam_prefix_state(jam)
    path = C.OUT / "ensemble_jam.json"
    stored = json.loads(path.read_text()) if path.exists() else {}
    for text in methods:
        integ = parse_method(text)
        key = f"{text} t1={t1:g} eps={eps:g}"
        runs = stored.get(key, {}).get("runs", [])
        for k in range(len(runs), members):
            tag = re.sub(r"\W+", "_", f"ens_{text}_{k}")
            r = jam_window_run(jam, perturbed_state(jam, state, k, eps), integ, tag, t_end=t1)
            print(f"  {text} member {k}: wall {r['wall']:.1f} s  steps {r['steps']}  {r['metrics']}", flush=True)
            runs.append({x: r[x] for x in ("wall", "nfev", "njev", "steps", "rejected", "metrics")} | {"folder": f"afc_jam_window_{tag}"})
            stored[key] = dict(method=text, integrator=integ, t0=jam.t_from, t1=t1, eps=eps, runs=runs)
            C.OUT.mkdir(exist_ok=True)
            path.write_text(json.dumps(stored, indent=1))
    # The metrics again from the result folders, where they are still there (so that a metric
    # added since is computed for the stored members too).
    for e in stored.values():
        for r in e["runs"]:
            if "folder" in r and (C.OUT / r["folder"] / "signals.csv").exists():
                r["metrics"] = jam_afc_metrics(jam, C.OUT / r["folder"], t_shift=jam.t_from)
    path.write_text(json.dumps(stored, indent=1))
    ensemble_table(stored, [f"{m} t1={t1:g} eps={eps:g}" for m in methods])


def ensemble_table(stored, keys):
    """Per method: members, mean wall, and for each metric the mean, the spread (max - min) and the
    sample standard deviation over the members."""
    names = ["max T_link", "t_max T_link", "max T_max 10ms", "t_max T_max 10ms", "max T_e_MG", "max T_e_TG", "t_cross v_mean<0.1"]
    print("\nJam ensemble: the window's metrics from the stored state with the element speeds perturbed "
          "(member 0 unperturbed): mean, range and sample standard deviation over the members")
    for key in keys:
        if key not in stored:
            continue
        e = stored[key]
        runs = e["runs"]
        wall = np.mean([r["wall"] for r in runs])
        print(f"\n{e['method']} over [{e['t0']:g}, {e['t1']:g}] s, perturbation {e['eps']:g}: {len(runs)} members, mean wall {wall:.1f} s, "
              f"mean steps {np.mean([r['steps'] or 0 for r in runs]):.0f}")
        for name in names:
            v = np.array([r["metrics"].get(name, np.nan) for r in runs])
            scale = 1e6 if ("T_link" in name or "T_max" in name) and not name.startswith("t_") else 1.0
            sd = v.std(ddof=1) if len(v) > 1 else float("nan")
            rel = f" ({sd / abs(v.mean()):.2%} of the mean)" if not name.startswith("t_") else ""
            print(f"  {name:20s} mean {v.mean() / scale:12.5f}  range {v.min() / scale:.5f} .. {v.max() / scale:.5f}"
                  f"  sd {sd / scale:.5f}{rel}" + ("  MN" if scale != 1.0 else ""))


def reference_jam(steps=(2e-6, 1e-6), until=None):
    """The jam reference: afc RK4 at 1e-5 s (the scenario's own step) from 0 to t_from = t_jam - 0.5 s,
    then RK4 at steps[-1] over the window [t_from, t_end] from that state, checked against steps[0];
    metrics over the window. bench/reference/jam.json is written after the fine run (self_check
    null) and again after the check run."""
    import jam as J
    jam = J.Jam()
    state, prefix = jam_prefix_state(jam)
    jam.t_end = until or jam.t_end
    fine, coarse = steps[-1], steps[0]
    runs = {}

    def write():
        r = runs[fine]
        check = None
        if coarse in runs and coarse != fine:
            rel, dt = C.error_vs_ref(runs[coarse]["metrics"], r["metrics"])
            check = {"step": coarse, "max_rel_diff": rel, "max_time_diff_s": dt, "metrics": runs[coarse]["metrics"]}
        ref = dict(scenario=jam.name, window=[jam.t_from, jam.t_end],
                   settings={"prefix": {"method": "rk4", "step": prefix["step"], "t": [0.0, jam.t_from]},
                             "window": {"method": "rk4", "step": fine}, "record_interval": jam.record_interval},
                   commands=[prefix["command"].replace(str(C.MAIN) + "/", ""), r["command"].replace(str(C.MAIN) + "/", "")],
                   wall_s={"prefix": prefix["wall_s"], "window": r["wall"]},
                   jam={"elements": jam.jam, "M_jam": jam.M_jam, "t_jam": jam.t_jam, "fill": jam.fill_points, "t_end": jam.t_end},
                   metrics=r["metrics"], self_check=check,
                   afc_commit=subprocess.run(["git", "rev-parse", "HEAD"], cwd=C.MAIN, capture_output=True, text=True).stdout.strip())
        (C.BENCH / "reference").mkdir(exist_ok=True)
        (C.BENCH / "reference" / "jam.json").write_text(json.dumps(ref, indent=2) + "\n")
        print(f"  reference written: bench/reference/jam.json" + (f" (rk4 {coarse:g} vs {fine:g}: rel {check['max_rel_diff']:.1e}, "
              f"time {check['max_time_diff_s']:.1e} s)" if check else " (self-check pending)"), flush=True)

    for step in [fine] + [st for st in steps if st != fine]:
        print(f"  afc RK4 {step:g} s over [{jam.t_from:g}, {jam.t_end:g}] s ...", flush=True)
        r = jam_window_run(jam, state, {"method": "rk4", "step": step}, f"ref_rk4_{step:g}")
        runs[step] = r
        print(f"  rk4 {step:g} s: wall {r['wall']:.1f} s  {r['metrics']}", flush=True)
        write()


JAM_PEERS = {"scipy": ("SciPy BDF", "BDF, analytic sparse Jacobian (CSR), SuperLU"),
             "casadi": ("CasADi CVODES", "BDF, exact SX Jacobian, CSparse LU"),
             "diffsol": ("diffsol (pydiffsol)", "BDF, AD Jacobian, faer sparse LU, LLVM JIT")}


def jam_ref_metrics(jam, t1):
    """The reference's metrics over [t_from, t1] (for the rows run on a shorter horizon), from the
    reference run's samples."""
    import copy
    import jam as J
    ref = json.loads((C.BENCH / "reference" / "jam.json").read_text())
    folder = C.MAIN / ref["commands"][1].split("--out ")[1].strip()
    short = copy.copy(jam)
    t, cols = afc_signals(folder)
    t = t + ref["window"][0]
    keep = t <= t1 + 1e-9
    m = J.metrics(short, t[keep], {k: cols[k][keep] for k in J.OUTPUTS})
    if ref["metrics"].get("t_max T_link", float("inf")) <= t1:     # the window's peak lies inside [t_from, t1]
        m["max T_link"], m["t_max T_link"] = ref["metrics"]["max T_link"], ref["metrics"]["t_max T_link"]
    return m


def bench_jam(rtols, peers_only=None, t0_peers=None, t1_peers=None):
    """Timed jam runs. afc: the full scenario (0 to t_end); with --afc-window also the window alone.
    Peers: the full scenario, or with --t0 T the window from the stored state at T = t_from."""
    import jam as J
    jam = J.Jam()
    ref_path = C.BENCH / "reference" / "jam.json"
    ref = json.loads(ref_path.read_text())["metrics"] if ref_path.exists() else None
    if ref is None:
        print("no bench/reference/jam.json yet (bench/run --reference --scenario jam): errors are n/a")
    rows = []
    which = peers_only.split(",") if peers_only else ["afc"] + list(JAM_PEERS)
    if "afc" in which:
        methods = afc_methods()
        print(f"\nafc run methods: {methods}", flush=True)
        runs = [("RK4", "h = 1e-5 s", {"method": "rk4", "step": 1e-5})]
        if "verlet" in methods:     # its default step: 0.5 of the stability bound (6.2e-5 s here)
            runs += [("velocity Verlet", "h = 0.5 x 2/omega", {"method": "verlet"})]
        runs += [("adaptive DOPRI5(4)", f"rtol = atol = {r:g}", {"method": "adaptive", "rtol": r, "atol": r}) for r in rtols]
        stiff = [m for m in methods if m not in ("rk4", "adaptive", "verlet")]
        runs += [(f"stiff ({m})", f"rtol = atol = {r:g}", {"method": m, "rtol": r, "atol": r}) for m in stiff for r in rtols]
        t0 = t0_peers if t0_peers is not None else 0.0
        state = np.load(C.OUT / f"jam_state_{t0:g}.npy") if t0 > 0 else None
        for method, settings, integ in runs:
            print(f"  running afc {method} {settings} ({t0:g} to {jam.t_end:g} s)", flush=True)
            tag = re.sub(r"\W+", "_", f"{integ['method']}_{settings}")
            r = jam_window_run(jam, state, integ, tag) if t0 > 0 else jam_afc_run(jam, tag, integ)
            print(f"    wall {r['wall']:.1f} s {r['metrics']}", flush=True)
            rows.append(dict(tool="afc", method=method, settings=settings, span=f"{t0:g}-{jam.t_end:g}", **r))
        if not stiff:
            rows.append(dict(tool="afc", method="stiff", settings="", skip="not available in this build (afc run --help)"))
    ends = dict(kv.split("=") for kv in t1_peers.split(",")) if t1_peers else {}
    for peer in [p for p in JAM_PEERS if p in which]:
        if not available(peer):
            print(f"{JAM_PEERS[peer][0]}: not installed, skipped")
            continue
        for r in rtols:
            t0 = t0_peers if t0_peers is not None else 0.0
            t1 = float(ends.get(peer, jam.t_end))
            print(f"  running {peer} rtol = atol = {r:g} from t = {t0:g} s to {t1:g} s", flush=True)
            out, rss = run_measured([sys.executable, f"peer_{peer}.py", "jam", r, r, t0, t1])
            res = json.loads(out.strip().splitlines()[-1])
            print(f"    wall {res['wall']:.1f} s {res['metrics']}", flush=True)
            rows.append(dict(tool=JAM_PEERS[peer][0], method=JAM_PEERS[peer][1], settings=f"rtol = atol = {r:g}",
                             span=f"{t0:g}-{t1:g}", rss_mb=rss, **res))
    C.OUT.mkdir(exist_ok=True)
    tag = "_".join(which)
    (C.OUT / f"table_jam_{tag}.json").write_text(json.dumps(rows, indent=1, default=str))
    jam_table(jam, rows)
    print(f"\n(rows with all metrics: bench/out/table_jam_{tag}.json; `bench/run --scenario jam --table` prints all stored rows again)")


def jam_table(jam, rows):
    """Errors against bench/reference/jam.json (over each row's own span) and the table."""
    ref_path = C.BENCH / "reference" / "jam.json"
    ref = json.loads(ref_path.read_text())["metrics"] if ref_path.exists() else None
    for r in rows:
        if "metrics" in r:
            m = r["metrics"]
            r["T_link_MN"] = m.get("max T_link", float("nan")) / 1e6
            r["t_T_link"] = f"{m['t_max T_link']:.3f}" if "t_max T_link" in m else "n/a"
        if "metrics" in r and ref:
            t1 = float(r["span"].split("-")[1])
            rm = ref if t1 >= jam.t_end else jam_ref_metrics(jam, t1)
            m = r["metrics"]
            # The peak link tension is reported on its own: the sampled peak of the jam's tension
            # waves is ill-conditioned (several near-equal peaks, 0.5 s apart), see README.md.
            r["T_link_err"] = abs(m["max T_link"] - rm["max T_link"]) / rm["max T_link"] if "max T_link" in rm and "max T_link" in m else float("nan")
            r["T10_err"] = abs(m["max T_max 10ms"] - rm["max T_max 10ms"]) / rm["max T_max 10ms"] if "max T_max 10ms" in rm and "max T_max 10ms" in m else float("nan")
            rest = {k: v for k, v in rm.items() if "T_link" not in k and "T_max" not in k}
            r["rel_err"], r["t_err"] = C.error_vs_ref(m, rest)
        if "wall" in r:
            a, b = map(float, r["span"].split("-"))
            r["wall_per_s"] = r["wall"] / (b - a)
    C.print_table(rows, f"Scenario jam ({jam.name}, n = {jam.n}); metrics over [{jam.t_from:g} s, the span's end]; "
                        f"errors against bench/reference/jam.json over the same span (rel err: max T_e_MG, max T_e_TG; "
                        f"t err: their times and the stall time t_cross v_mean<0.1; T_link err: the peak link tension)",
                  extra=[("span s", "span"), ("wall/sim s", "wall_per_s"), ("max T_link MN", "T_link_MN"), ("at s", "t_T_link"), ("T_link err", "T_link_err"), ("T 10ms err", "T10_err")])


def jam_table_all():
    import jam as J
    jam = J.Jam()
    rows = []
    for path in sorted(C.OUT.glob("table_jam_*.json")):
        rows += json.loads(path.read_text())
    jam_table(jam, rows)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--reference", action="store_true", help="compute the reference solutions (afc RK4 at 1e-6 s)")
    ap.add_argument("--scenario", default="startup", choices=sorted(C.SCENARIOS))
    ap.add_argument("--rtols", default=None, help="default 1e-5,1e-7,1e-9 (startup), 1e-5,1e-7 (jam)")
    ap.add_argument("--only", default=None, help="jam: comma-separated subset of afc,scipy,casadi,diffsol")
    ap.add_argument("--t0", type=float, default=None, help="jam: start the peers (and afc's extra window rows) at the stored state at T (the window start)")
    ap.add_argument("--t1", default=None, help="jam: shorter horizons for peers, e.g. scipy=20.5,casadi=21")
    ap.add_argument("--table", action="store_true", help="jam: print the stored rows (bench/out/table_jam_*.json) against the reference")
    ap.add_argument("--ref-steps", default="2e-6,1e-6", help="jam reference: RK4 steps over the window, the last one is the reference")
    ap.add_argument("--ref-until", type=float, default=None, help="jam reference: end of the window (default the scenario's t_end)")
    ap.add_argument("--ensemble", type=int, default=None, help="jam: members of the perturbed-start ensemble per method (see README.md)")
    ap.add_argument("--methods", default="rk4:1e-5,adaptive:1e-5,adaptive:1e-4,rodas:1e-3", help="jam ensemble: METHOD:STEP_OR_TOL,...")
    ap.add_argument("--repeat", type=int, default=3, help="startup: runs of each row, spread over rounds; the table gives the median wall")
    ap.add_argument("--until", type=float, default=21.5, help="jam ensemble: end of the window runs, in s")
    a = ap.parse_args()
    rtols = a.rtols or ("1e-5,1e-7" if a.scenario == "jam" else "1e-5,1e-7,1e-9")
    if a.ensemble:
        jam_ensemble(a.methods.split(","), a.ensemble, a.until)
    elif a.table:
        jam_table_all()
    elif a.reference:
        reference_jam(tuple(float(v) for v in a.ref_steps.split(",")), a.ref_until) if a.scenario == "jam" else reference(a.scenario)
    else:
        bench(a.scenario, [float(v) for v in rtols.split(",")], a.only, a.t0, a.t1, a.repeat)
