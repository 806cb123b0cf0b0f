"""`afc export fmu` against an independent importer: FMPy validates the FMU's modelDescription.xml
and shared library and simulates it with its own integrator (SUNDIALS CVODE), which must give what
`afc run` gives with afc's integrator. AFC_BIN names the afc binary (see test_afc.py)."""

import subprocess
import zipfile

import numpy as np
import pandas as pd
import pytest

fmpy = pytest.importorskip("fmpy", reason="FMPy is installed by .ci/run (pip install fmpy)")
from fmpy.validation import validate_fmu  # noqa: E402

from test_afc import AFC_BIN, ROOT, afc_cli  # noqa: E402

EVENT_MODEL = """
model ramp_event "a speed rising at a constant rate, and an event when it passes v_1" {
    param a: m/s^2 = 2 "acceleration"
    param v_1: m/s = 1 "the speed at which the flag is set"
    state x: m = 0 "position"
    state v: m/s = 0 "speed"
    discrete passed: 1 = 0 "1 once the speed has passed v_1"
    der(x) = v
    der(v) = a
    when v > v_1 { passed = 1 }
    output flag: 1 = passed "the flag, as an output"
}
"""


def export(tmp_path, model, *args):
    """`afc export fmu MODEL ARGS` into tmp_path; the FMU's path."""
    out = tmp_path / (str(model).rsplit("/", 1)[-1].removesuffix(".model") + ".fmu")
    afc_cli("export", "fmu", model, "--out", out, *args)
    return out


def test_the_fc_bench_fmu_is_valid_and_simulates_as_afc_runs_it(tmp_path):
    fmu = export(tmp_path, "fc_bench")
    assert validate_fmu(str(fmu)) == []
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
    assert "modelDescription.xml" in names and "binaries/linux64/fc_bench.so" in names, names

    # The start-up of scenarios/fc_bench_startup.toml: full voltage, the fill ramped from 0 at 5 s
    # to 1 at 15 s (FMPy interpolates an input linearly, as afc's schedules do), no load.
    fill = np.array([(0.0, 0.0), (5.0, 0.0), (15.0, 1.0), (30.0, 1.0)], dtype=[("time", float), ("fill", float)])
    result = fmpy.simulate_fmu(
        str(fmu),
        stop_time=30.0,
        output_interval=1e-3,
        input=fill,
        output=["T_e", "w_s", "w_m"],
        relative_tolerance=1e-8,
    )
    afc_cli("run", "fc_bench_startup", "--out", tmp_path / "afc_run")
    run = pd.read_csv(tmp_path / "afc_run" / "signals.csv")
    # Two integrators at tight tolerances on the same equations, sampled at the same 1 ms grid:
    # the peak torque of the 50 Hz start-up transient and the steady speeds after the fill agree
    # far inside the 1e-4 asked of the FMU (measured: 2e-7 and 5e-8).
    assert result["T_e"].max() == pytest.approx(run["T_e [N*m]"].max(), rel=1e-4)
    assert result["w_s"][-1] == pytest.approx(run["w_s [rad/s]"].iloc[-1], rel=1e-4)
    assert result["w_m"][-1] == pytest.approx(run["w_m [rad/s]"].iloc[-1], rel=1e-4)


def test_an_event_of_a_model_file_fires_at_its_crossing(tmp_path):
    model = tmp_path / "ramp_event.model"
    model.write_text(EVENT_MODEL)
    fmu = export(tmp_path, model, "--set", "a=4")
    assert validate_fmu(str(fmu)) == []
    md = fmpy.read_model_description(str(fmu))
    assert md.numberOfEventIndicators == 1
    assert [v.name for v in md.modelVariables if v.causality == "parameter"] == ["a", "v_1"]
    assert [float(v.start) for v in md.modelVariables if v.causality == "parameter"] == [4.0, 1.0]
    result = fmpy.simulate_fmu(
        str(fmu), stop_time=0.5, output_interval=0.01, output=["flag", "v", "x"], relative_tolerance=1e-9
    )
    # v = a t with a = 4 (the export's value) passes v_1 = 1 at t = 0.25 exactly: the flag is 0
    # before and 1 after; x = a t^2 / 2 at the end (CVODE at rtol 1e-9).
    t = result["time"]
    assert np.all(result["flag"][t < 0.25 - 1e-6] == 0.0)
    assert np.all(result["flag"][t > 0.25 + 1e-6] == 1.0)
    assert result["x"][-1] == pytest.approx(4.0 * 0.5**2 / 2, rel=1e-6)
    # The parameter set by the importer takes effect: a = 2 moves the crossing to 0.5 s.
    late = fmpy.simulate_fmu(str(fmu), stop_time=1.0, output_interval=0.01, start_values={"a": 2.0}, output=["flag"])
    assert np.all(late["flag"][late["time"] < 0.5 - 1e-6] == 0.0)
    assert late["flag"][-1] == 1.0


def test_array_lengths_are_fixed_at_export(tmp_path):
    fmu = export(tmp_path, "chain", "--set", "n=5")
    assert validate_fmu(str(fmu)) == []
    md = fmpy.read_model_description(str(fmu))
    assert len(md.derivatives) == 10
    n = [v for v in md.modelVariables if v.name == "n"][0]
    assert (n.variability, float(n.start)) == ("constant", 5.0)
    assert [v.name for v in md.modelVariables if v.name.startswith("m_load[")] == [f"m_load[{i}]" for i in range(1, 6)]


@pytest.mark.parametrize(
    "args, message",
    [
        (["fc_bench", "--set", "nothing=1"], "has no parameter `nothing`"),
        (["fc_bench", "--set", "V=3000"], "has no parameter `V`"),
        (["fc_bench", "--out", "x.zip"], "ends in .fmu"),
        (["no_such_model"], "no model file `no_such_model.model`"),
        (["chain", "--set", "m=-1"], "`m` = -1 is outside its admissible range (0, inf)"),
    ],
)
def test_bad_requests_are_refused_with_the_reason(tmp_path, args, message):
    o = subprocess.run([AFC_BIN, "export", "fmu", *args], capture_output=True, text=True, cwd=tmp_path)
    assert o.returncode != 0
    assert message in o.stderr, o.stderr
    assert not list(tmp_path.glob("*.fmu"))
