"""The fluid coupling drive against the CST drive on the test bench: the same 0.5 p.u. step of drive
torque at the sprocket (5 s after each start-up ends), from Python. Run from the workspace:

    python python/examples/fc_vs_cst.py

It prints, per drive, the peak motor torque and stator current after the step, the sprocket speed
just before the step and at the end, and the largest dip of the sprocket speed after the step."""

import afc
import pandas as pd

# The step comes at 20 s (fluid coupling) and 30 s (CST), 5 s after each start-up ends.
step_at = {"fc": 20.0, "cst": 30.0}
rows = {}
for drive, t_step in step_at.items():
    r = afc.run(f"{drive}_bench_small_step")
    s = r.signals
    w_s = s["w_s [rad/s]"]
    before = w_s[w_s.index < t_step].iloc[-1]
    after = w_s[w_s.index >= t_step]
    rows[drive] = {
        "T_e max after step [N*m]": s.loc[s.index >= t_step, "T_e [N*m]"].max(),
        "i_s max after step [A]": s.loc[s.index >= t_step, "i_s [A]"].max(),
        "w_s before step [rad/s]": before,
        "w_s dip after step [rad/s]": before - after.min(),
        "w_s final [rad/s]": r.summary["signals"]["w_s"]["final"],
        "events": len(r.events),
    }

table = pd.DataFrame(rows)
pd.set_option("display.float_format", "{:.4g}".format)
print(table)
