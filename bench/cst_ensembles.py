#!/usr/bin/env python3
"""Whole-run ensembles of the CST conveyor jam (scenarios/afc_cst_jam.toml) compared: for each sweep
result folder given (a sweep of runs a hair apart, e.g. `afc sweep sweeps/cst_jam_ensemble_adaptive.toml`),
the mean, sample standard deviation and range over its runs of the peak link tension (`T_link_peak`
of sweep.csv), the safety switches' trip times after the jam at 30 s (each run's events), and the
steady means over [29.5, 30) s of the signals in MEANS (each run's signals.csv); then each folder
after the first against the first: the difference of the means, in the first's standard
deviations of one run and relative. Standard library only.

    bench/cst_ensembles.py REFERENCE_DIR OTHER_DIR...
"""
import csv
import json
import math
import sys
from pathlib import Path

JAM_AT = 30.0
MEANS = ["i_s_MG", "i_s_TG", "w_s_MG", "w_s_TG", "T_clutch_MG", "T_clutch_TG", "w_r_MG", "w_r_TG", "P_total"]
WINDOW = (29.5, 30.0)


def stats(xs):
    n = len(xs)
    mean = sum(xs) / n
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1)) if n > 1 else float("nan")
    return mean, sd, min(xs), max(xs)


def run_values(run_dir):
    """The trip times after the jam (ms) and the steady means of one run."""
    s = json.loads((run_dir / "summary.json").read_text())
    trips = {}
    for e in s["events"]:
        if "w_ref - w_o > dw_crit" in e["description"] and e["time"] >= JAM_AT:
            trips.setdefault(e["description"].split(":")[0], (e["time"] - JAM_AT) * 1e3)
    with open(run_dir / "signals.csv") as fh:
        rows = csv.reader(fh)
        head = next(rows)
        col = {h.split(" [")[0]: k for k, h in reversed(list(enumerate(head)))}
        sums, count = {m: 0.0 for m in MEANS}, 0
        for r in rows:
            t = float(r[0])
            if WINDOW[0] <= t < WINDOW[1]:
                for m in MEANS:
                    sums[m] += float(r[col[m]])
                count += 1
    return trips, {m: v / count for m, v in sums.items()}


def ensemble(folder):
    folder = Path(folder)
    with open(folder / "sweep.csv") as fh:
        rows = list(csv.reader(fh))
    head = rows[0]
    peak_col = next(k for k, h in enumerate(head) if h.startswith("T_link_peak"))
    summary = json.loads((folder / "summary.json").read_text())
    # A run that was the same as an earlier one was not made again: its folder is the earlier run's.
    same_as = {t["run"]: t.get("same_as") or t["run"] for t in summary.get("table", [])}
    out = {"name": folder.name, "method": summary.get("method"), "T_link_peak": [], "trip_mg": [], "trip_tg": []}
    out.update({m: [] for m in MEANS})
    for r in rows[1:]:
        out["T_link_peak"].append(float(r[peak_col]))
        trips, means = run_values(folder / "runs" / same_as.get(r[0], r[0]))
        out["trip_mg"].append(trips.get("mg.ctrl", float("nan")))
        out["trip_tg"].append(trips.get("tg.ctrl", float("nan")))
        for m in MEANS:
            out[m].append(means[m])
    return out


def main(argv):
    if len(argv) < 1:
        raise SystemExit(__doc__)
    ens = [ensemble(f) for f in argv]
    keys = ["T_link_peak", "trip_mg", "trip_tg"] + MEANS
    for e in ens:
        print(f"{e['name']} ({len(e['T_link_peak'])} runs)")
        for k in keys:
            mean, sd, lo, hi = stats(e[k])
            print(f"  {k:>12}: mean {mean:.6g}, sd {sd:.3g} ({sd / abs(mean):.2%}), range {lo:.6g} .. {hi:.6g}")
    ref = ens[0]
    for e in ens[1:]:
        print(f"{e['name']} against {ref['name']}:")
        for k in keys:
            (m0, sd0, _, _), (m1, sd1, _, _) = stats(ref[k]), stats(e[k])
            # The standard error of a difference of two means of n0 and n1 runs.
            se = math.sqrt(sd0 ** 2 / len(ref[k]) + sd1 ** 2 / len(e[k]))
            print(f"  {k:>12}: {m1 - m0:+.4g} ({(m1 - m0) / abs(m0):+.2%}; {abs(m1 - m0) / se if se > 0 else float('inf'):.1f} "
                  f"standard errors of the difference)")


if __name__ == "__main__":
    main(sys.argv[1:])
