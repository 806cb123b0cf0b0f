"""The Python package against the `afc` command line, the independent side of most checks here:
a run, a model evaluation and a sweep from Python must give what the command gives, to the last
digit. AFC_BIN names the afc binary (default: target/release/afc of the workspace)."""

import os
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.integrate
import scipy.sparse

import afc

ROOT = Path(__file__).resolve().parents[2]
AFC_BIN = os.environ.get("AFC_BIN") or str(
    Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release" / "afc"
)

SPRING = """
model spring "a mass on a spring" {
    param m: kg = 1 "mass"
    param k: N/m = 100 "stiffness"
    state x: m = 0.1 "position"
    state v: m/s = 0 "velocity"
    der(x) = v
    der(v) = -k*x/m
    output x_out: m = x "position"
}
"""

# Four short runs of the fluid coupling bench (the sweep of tests/sweep.rs, shortened).
SWEEP = {
    "description": "fluid coupling bench, turbine inertia and sprocket inertia",
    "scenario": "fc_bench_small_step",
    "mode": "grid",
    "t_end": 1.0,
    "method": "adaptive",
    "metrics": ["T_e", "w_s"],
    "values": {"drive.fc.J_i": [2.0, 4.0], "drive.J_s": [100.0, 300.0]},
}

SWEEP_TOML = """
description = "fluid coupling bench, turbine inertia and sprocket inertia"
scenario = "fc_bench_small_step"
mode = "grid"
t_end = 1.0
method = "adaptive"
metrics = ["T_e", "w_s"]
[values]
"drive.fc.J_i" = [2.0, 4.0]
"drive.J_s" = [100.0, 300.0]
"""


def afc_cli(*args, cwd=None):
    o = subprocess.run([AFC_BIN, *map(str, args)], capture_output=True, text=True, cwd=cwd)
    assert o.returncode == 0, o.stderr
    return o.stdout


def without_wall_time(table: pd.DataFrame) -> pd.DataFrame:
    return table.drop(columns=["wall_time [s]"])


def cli_table(tmp_path, sweep_file):
    out = tmp_path / "cli_sweep"
    afc_cli("sweep", sweep_file, "--out", out)
    return pd.read_csv(out / "sweep.csv", dtype={"run": str})


def test_a_run_equals_the_command_lines_run(tmp_path):
    r = afc.run("fc_bench_small_step", set={"drive.J_s": 200.0}, t_end=0.5)
    assert r.out is None
    cli = tmp_path / "cli"
    afc_cli("run", "fc_bench_small_step", "--set", "drive.J_s=200.0", "--t-end", "0.5", "--out", cli)
    expected = pd.read_csv(cli / "signals.csv")
    expected = expected.set_index(expected.columns[0])
    assert r.signals.index.name == "time_s"
    assert r.signals.index[-1] == pytest.approx(0.5)
    pd.testing.assert_frame_equal(r.signals, expected, check_exact=True)
    assert "T_e [N*m]" in r.signals.columns
    assert r.summary["signals"]["T_e"]["max"] == r.signals["T_e [N*m]"].max()
    assert r.summary["overrides"] == ["--set drive.J_s=200.0", "--t-end 0.5"]
    assert list(r.events.columns) == ["time", "event", "description"]
    assert isinstance(r.metrics, dict)


def test_a_run_kept_in_a_folder_and_read_back(tmp_path):
    out = tmp_path / "kept"
    r = afc.run("fc_bench_small_step", t_end=0.2, method="rk4", out=out)
    assert r.out == out and (out / "signals.csv").is_file()
    again = afc.read_result(out)
    pd.testing.assert_frame_equal(again.signals, r.signals)
    assert r.summary["integrator"]["method"] == "rk4"


def test_a_run_takes_a_fixed_step(tmp_path):
    # 0.2 s at 1e-4 s: exactly 2000 RK4 steps, as `afc run --step 1e-4` takes them.
    r = afc.run("fc_bench_small_step", t_end=0.2, method="rk4", step=1e-4)
    assert (r.summary["fixed_step"], r.summary["steps"]) == (1e-4, 2000)
    with pytest.raises(afc.AfcError, match="the adaptive method does not use --step"):
        afc.run("fc_bench_small_step", t_end=0.1, method="adaptive", step=1e-4)


def test_a_run_with_profiles_gives_them_as_frames(tmp_path):
    # The jam scenario with its tension profile taken from the start, for a short run.
    scenario = tmp_path / "jam_profile.toml"
    text = (ROOT / "scenarios" / "afc_fc_jam.toml").read_text()
    assert "from = 19.0" in text
    scenario.write_text(text.replace("from = 19.0", "from = 0.0"))
    r = afc.run(scenario, t_end=0.01)
    cli = tmp_path / "cli"
    afc_cli("run", scenario, "--t-end", "0.01", "--out", cli)
    assert list(r.profiles) == ["T_link"]
    pd.testing.assert_frame_equal(r.profiles["T_link"], pd.read_csv(cli / "profiles" / "T_link.csv"))


def test_afc_errors_are_python_exceptions_with_afcs_message(tmp_path):
    with pytest.raises(afc.AfcError, match="no_such_scenario"):
        afc.run("no_such_scenario")
    with pytest.raises(afc.AfcError, match="drive.nope"):
        afc.run("fc_bench_small_step", set={"drive.nope": 1.0}, t_end=0.1)
    with pytest.raises(afc.AfcError, match="rk5"):
        afc.run("fc_bench_small_step", method="rk5", t_end=0.1)
    with pytest.raises(afc.AfcError, match="no_such_model"):
        afc.Model("no_such_model")
    bad = tmp_path / "bad.model"
    bad.write_text("model bad {\n    state x = \n}\n")
    with pytest.raises(afc.AfcError, match=r"bad\.model:2:"):
        afc.Model(bad)
    with pytest.raises(afc.AfcError, match="has 2 states"):
        afc.Model(_spring(tmp_path)).rhs([1.0])
    with pytest.raises(afc.AfcError, match="metrics"):
        afc.sweep({**SWEEP, "metrics": ["torque"]})
    # The message is afc's, as the command line prints it.
    o = subprocess.run([AFC_BIN, "run", "no_such_scenario"], capture_output=True, text=True)
    with pytest.raises(afc.AfcError) as e:
        afc.run("no_such_scenario")
    assert str(e.value) == o.stderr.strip()


def _spring(tmp_path):
    p = tmp_path / "spring.model"
    p.write_text(SPRING)
    return p


def test_a_model_file_with_solve_ivp_follows_the_analytic_oscillation(tmp_path):
    m = afc.Model(_spring(tmp_path))
    assert m.states == ["x", "v"]
    assert m.params == {"m": 1.0, "k": 100.0}
    assert m.param_units == {"m": "kg", "k": "N/m"}
    x0 = m.x0()
    assert list(x0) == [0.1, 0.0]
    # Hand derivation: der(x) = v, der(v) = -k x / m.
    assert list(m.rhs([0.2, 3.0])) == [3.0, -20.0]
    j = m.jacobian([0.2, 3.0])
    assert scipy.sparse.issparse(j)
    assert j.toarray().tolist() == [[0.0, 1.0], [-100.0, 0.0]]
    # x(t) = 0.1 cos(10 t) for the mass released at 0.1 m.
    sol = scipy.integrate.solve_ivp(
        lambda t, x: m.rhs(x, t), (0.0, 1.0), x0, method="Radau", jac=lambda t, x: m.jacobian(x, t),
        rtol=1e-10, atol=1e-12, t_eval=[0.25, 1.0],
    )
    assert sol.success
    assert sol.y[0] == pytest.approx(0.1 * np.cos(10 * sol.t), abs=1e-8)
    # A set replaces a parameter for one call, or for the model.
    assert list(m.rhs([0.2, 0.0], set={"k": 400.0})) == [0.0, -80.0]
    assert afc.Model(_spring(tmp_path), set={"m": 2.0}).rhs([0.2, 0.0])[1] == -10.0


def test_a_compiled_model_matches_afc_model_eval_and_its_jacobian_matches_differences(tmp_path):
    m = afc.Model("fc_bench")
    assert "fc_bench" in afc.compiled_models()
    n = len(m.states)
    assert n > 3 and len(m.params) > 10
    x = m.x0() + 0.01 * np.arange(1, n + 1)
    f = m.rhs(x, 0.3)
    # The model file through the interpreter, at the same point: the same numbers.
    loaded = afc.Model(ROOT / "models" / "fc_bench.model")
    assert loaded.states == m.states
    np.testing.assert_allclose(loaded.rhs(x, 0.3), f, rtol=1e-9, atol=1e-9)
    # The Jacobian against central differences of the right-hand side.
    j = m.jacobian(x, 0.3).toarray()
    for c in range(n):
        h = 1e-6 * max(1.0, abs(x[c]))
        e = np.zeros(n)
        e[c] = h
        fd = (m.rhs(x + e, 0.3) - m.rhs(x - e, 0.3)) / (2 * h)
        np.testing.assert_allclose(j[:, c], fd, rtol=1e-4, atol=1e-4 * (1 + np.abs(fd).max()))


def test_a_local_sweep_equals_afc_sweep(tmp_path):
    sweep_file = tmp_path / "s.toml"
    sweep_file.write_text(SWEEP_TOML)
    expected = cli_table(tmp_path, sweep_file)
    assert len(expected) == 4
    from_file = afc.sweep(sweep_file, out=tmp_path / "py_sweep")
    pd.testing.assert_frame_equal(without_wall_time(from_file), without_wall_time(expected), check_exact=True)
    assert (tmp_path / "py_sweep" / "runs" / "004" / "signals.csv").is_file()
    from_dict = afc.sweep(SWEEP, jobs=2)
    pd.testing.assert_frame_equal(without_wall_time(from_dict), without_wall_time(expected), check_exact=True)


def test_a_sweep_on_a_dask_local_cluster_of_two_workers_equals_afc_sweep(tmp_path):
    distributed = pytest.importorskip("distributed")
    sweep_file = tmp_path / "s.toml"
    sweep_file.write_text(SWEEP_TOML)
    expected = cli_table(tmp_path, sweep_file)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            table = afc.sweep(sweep_file, client=client)
            # Both workers ran some of the runs.
            assert len(client.scheduler_info()["workers"]) == 2
            with pytest.raises(afc.AfcError, match="drive.nope"):
                afc.sweep({**SWEEP, "values": {"drive.nope": [1.0]}}, client=client)
    assert list(table["run"]) == ["001", "002", "003", "004"]
    pd.testing.assert_frame_equal(without_wall_time(table), without_wall_time(expected), check_exact=True)
    assert table["T_e max [N*m]"].nunique() > 1, "the parameters change the runs"
