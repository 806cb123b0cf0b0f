"""The fluid coupling bench's start-up simulated by FMPy from the FMU that `afc export fmu` wrote,
beside afc's own run of the same start-up (scenarios/fc_bench_startup.toml).

    cargo run --release -- export fmu fc_bench --out fc_bench.fmu
    cargo run --release -- run fc_bench_startup
    python python/examples/fmu_start_up.py fc_bench.fmu results/fc_bench_startup

Needs `pip install fmpy pandas`.
"""

import sys
import time

import fmpy
import numpy as np
import pandas as pd

fmu, run = sys.argv[1], sys.argv[2]
md = fmpy.read_model_description(fmu)
print(f"{md.modelName}: {len(md.derivatives)} states, {md.numberOfEventIndicators} event indicators, "
      f"{len(md.modelVariables)} variables")
# The scenario's inputs: full voltage at 50 Hz, no load, the fill empty until 5 s and then
# linearly full at 15 s (FMPy interpolates inputs linearly, as afc's schedules do).
inputs = np.array(
    [(t, 3300.0, 50.0, fill, 0.0) for t, fill in [(0.0, 0.0), (5.0, 0.0), (15.0, 1.0), (30.0, 1.0)]],
    dtype=[("time", float), ("V", float), ("f", float), ("fill", float), ("T_load", float)],
)
started = time.perf_counter()
r = fmpy.simulate_fmu(fmu, stop_time=30.0, output_interval=1e-3, input=inputs,
                      output=["T_e", "i_s", "w_s"], relative_tolerance=1e-8)
wall = time.perf_counter() - started
afc = pd.read_csv(f"{run}/signals.csv")
rows = {
    "peak motor torque [N*m]": (r["T_e"].max(), afc["T_e [N*m]"].max()),
    "peak stator current [A]": (r["i_s"].max(), afc["i_s [A]"].max()),
    "sprocket speed at 30 s [rad/s]": (r["w_s"][-1], afc["w_s [rad/s]"].iloc[-1]),
}
table = pd.DataFrame(rows, index=["FMPy (CVODE)", "afc run"]).T.astype(float)
table["relative difference"] = table["FMPy (CVODE)"] / table["afc run"] - 1
print(table.to_string(float_format="{:.7g}".format))
print(f"FMPy's simulation: {wall:.1f} s of wall")
