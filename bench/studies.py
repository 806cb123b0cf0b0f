#!/usr/bin/env python3
"""The figures of docs/scenarios.md §7 ("Studies") from result folders of `afc run`.

    bench/studies.py jam FOLDER T_LOAD       peak link tension, slip energy, time to stall
    bench/studies.py mean FOLDER T0 T1       means of the power and current signals over [T0, T1]

`jam`: the largest T_max_pu after T_LOAD and when it occurs; the limiters' slip energy E_slip at the
end (a torque-limited conveyor only); the time to stall, from T_LOAD until the chain's mean speed
v_mean first falls below 1 % of its value at T_LOAD. Until the scenario files' `[[metric]]` blocks
exist this script reads signals.csv directly.
"""
import csv
import sys


def columns(folder):
    with open(f"{folder}/signals.csv") as f:
        rows = list(csv.reader(f))
    # Headers are "NAME [UNIT]"; a per-unit copy "NAME [pu]" follows its signal and is skipped.
    data = {}
    for k, h in enumerate(rows[0]):
        name = h.split(" [")[0]
        if name not in data and not h.endswith("[pu]"):
            data[name] = [float(r[k]) for r in rows[1:]]
    data["time"] = data[rows[0][0].split(" [")[0]]
    return data


def jam(folder, t_load):
    d = columns(folder)
    t = d["time"]
    after = [k for k in range(len(t)) if t[k] >= t_load]
    k_peak = max(after, key=lambda k: d["T_max_pu"][k])
    v0 = d["v_mean"][after[0]]
    stall = next((t[k] - t_load for k in after if d["v_mean"][k] < 0.01 * v0), float("nan"))
    print(f"{folder}: peak T_max_pu {d['T_max_pu'][k_peak]:.3f} p.u. at {t[k_peak]:.3f} s; "
          f"time to stall {stall:.3f} s (v_mean below 1 % of {v0:.3f} m/s)", end="")
    if "E_slip" in d:
        print(f"; slip energy {d['E_slip'][-1] / 1e3:.1f} kJ at {t[-1]:.1f} s "
              f"({(d['E_slip'][-1] - d['E_slip'][after[0]]) / 1e3:.1f} kJ after {t_load} s)")
    else:
        print("; no limiter (slip energy 0)")


def mean(folder, t0, t1):
    d = columns(folder)
    ks = [k for k, t in enumerate(d["time"]) if t0 <= t <= t1]
    for name in ["P_total", "P_in_MG", "P_in_TG", "i_s_MG", "i_s_TG", "w_s_MG", "v_mean"]:
        if name in d:
            print(f"{name} {sum(d[name][k] for k in ks) / len(ks):.6g}")


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "jam":
        jam(sys.argv[2], float(sys.argv[3]))
    elif len(sys.argv) == 5 and sys.argv[1] == "mean":
        mean(sys.argv[2], float(sys.argv[3]), float(sys.argv[4]))
    else:
        sys.exit(__doc__)
