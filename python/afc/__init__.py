"""afc from Python: runs, models and sweeps of the armoured face conveyor simulator.

- ``afc.run(scenario, set=None, t_end=None, method=None, step=None, out=None)`` runs a scenario (a built-in
  name or a scenario file) and returns a :class:`Result` with the signals as a pandas DataFrame
  indexed by time;
- ``afc.Model(path_or_name)`` is a model with its right-hand side and its sparse Jacobian, ready for
  SciPy's solvers;
- ``afc.sweep(file_or_dict, client=None)`` runs a sweep here, or on a Dask cluster when given a
  ``dask.distributed.Client``, and returns the sweep table as a DataFrame.

Every error of afc is raised as :class:`AfcError` with afc's own message.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np
import pandas as pd

from . import _native
from ._native import AfcError

__all__ = ["AfcError", "Model", "Result", "run", "sweep", "compiled_models", "read_result"]

Sets = Union[None, Mapping[str, float], Sequence[str]]


def _sets(set: Sets) -> list:
    """``{"drive.motor.J": 40}`` or ``["drive.motor.J=40"]`` as afc's ``NAME=VALUE`` list."""
    if set is None:
        return []
    if isinstance(set, Mapping):
        # repr keeps every digit of a float.
        return [f"{k}={float(v)!r}" for k, v in set.items()]
    if isinstance(set, str):
        return [set]
    return [str(s) for s in set]


def compiled_models() -> list:
    """The names of the models compiled into afc."""
    return _native.compiled_models()


class Result:
    """A finished run: what its result folder holds, read into pandas.

    - ``signals``: the recorded signals, indexed by time in s (``time_s``, the first column of signals.csv), one column per signal
      as in signals.csv (SI units, and the per-unit columns ``... [pu]``);
    - ``summary``: summary.json as a dict;
    - ``events``: the events that fired, a DataFrame (time, event, description);
    - ``metrics``: the summary's ``metrics`` (empty when the run has none);
    - ``profiles``: per profile, its DataFrame (profiles/NAME.csv);
    - ``warnings``: the run's warnings;
    - ``out``: the result folder, or None when the run was written to a temporary folder.
    """

    def __init__(self, folder: Path, keep: bool):
        folder = Path(folder)
        self.out = folder if keep else None
        self.summary = json.loads((folder / "summary.json").read_text())
        self.signals = _read_signals(folder / "signals.csv")
        self.events = pd.DataFrame(
            self.summary.get("events", []), columns=["time", "event", "description"]
        )
        self.metrics = self.summary.get("metrics", {}) or {}
        self.warnings = list(self.summary.get("warnings", []))
        self.profiles = {}
        profiles = folder / "profiles"
        if profiles.is_dir():
            for p in sorted(profiles.glob("*.csv")):
                self.profiles[p.stem] = pd.read_csv(p)

    def __repr__(self) -> str:
        return (
            f"<afc.Result {self.summary.get('scenario')}: {len(self.signals)} samples of "
            f"{len(self.signals.columns)} columns, {len(self.events)} events>"
        )


def _read_signals(path: Path) -> pd.DataFrame:
    frame = pd.read_csv(path)
    return frame.set_index(frame.columns[0])


def read_result(folder: Union[str, os.PathLike]) -> Result:
    """Reads a result folder written by ``afc run`` (or :func:`run` with ``out``)."""
    return Result(Path(folder), keep=True)


def run(
    scenario: Union[str, os.PathLike],
    set: Sets = None,
    t_end: Optional[float] = None,
    method: Optional[str] = None,
    step: Optional[float] = None,
    out: Union[None, str, os.PathLike] = None,
) -> Result:
    """Runs a scenario, as ``afc run``.

    ``scenario`` is a built-in name (``afc run --list``) or a scenario file; ``set`` overrides
    parameters, inputs held constant or initial states (a dict, or ``NAME=VALUE`` strings);
    ``t_end`` (s), ``method`` (rk4, verlet, adaptive, rodas) and ``step`` (s, the fixed step of rk4
    or verlet) override the scenario's. With
    ``out`` the result folder is written there and kept; without, it is read and removed.
    """
    sets = _sets(set)
    if out is not None:
        folder = _native.run(os.fspath(scenario), sets, t_end, method, step, os.fspath(out))
        return Result(Path(folder), keep=True)
    tmp = tempfile.mkdtemp(prefix="afc-run-")
    try:
        folder = _native.run(os.fspath(scenario), sets, t_end, method, step, os.path.join(tmp, "run"))
        return Result(Path(folder), keep=False)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


class Model:
    """A model: compiled into afc (by name, e.g. ``"fc_bench"``) or a model file loaded at run time.

    ``set`` (a dict or ``NAME=VALUE`` strings) changes parameters and holds inputs at values; each
    method takes its own ``set`` too, which replaces the model's for that call.

    - ``params``: the parameters at their values, a dict name -> value (``param_units`` their units);
    - ``states``: the state names, arrays expanded as ``x[1]``, ``x[2]``, ...;
    - ``x0()``: the initial state;
    - ``rhs(x, t=0, set=None)``: dx/dt, a numpy array;
    - ``jacobian(x, t=0, set=None)``: d(dx/dt)/dx, a ``scipy.sparse.csr_matrix`` with the model's
      sparsity pattern (``jac_sparsity()`` gives the pattern alone, for ``solve_ivp``).
    """

    def __init__(self, path_or_name: Union[str, os.PathLike], set: Sets = None):
        spec = os.fspath(path_or_name)
        self._native = _native.Model(spec, os.getcwd())
        self._set = _sets(set)
        # Opened once with the model's own set, so that a bad set fails here.
        self._native.states(self._set)

    def _use(self, set: Sets) -> list:
        return self._set if set is None else _sets(set)

    @property
    def name(self) -> str:
        return self._native.name

    @property
    def params(self) -> dict:
        return {n: v for n, v, _ in self._native.params(self._set)}

    @property
    def param_units(self) -> dict:
        return {n: u for n, _, u in self._native.params(self._set)}

    @property
    def states(self) -> list:
        return self._native.states(self._set)[0]

    @property
    def state_units(self) -> list:
        return self._native.states(self._set)[1]

    @property
    def inputs(self) -> dict:
        names, _, defaults = self._native.inputs()
        return dict(zip(names, defaults))

    @property
    def outputs(self) -> list:
        return self._native.outputs_info()[0]

    def x0(self, set: Sets = None) -> np.ndarray:
        return np.asarray(self._native.initial_state(self._use(set)), dtype=float)

    def rhs(self, x, t: float = 0.0, set: Sets = None) -> np.ndarray:
        x = np.asarray(x, dtype=float).tolist()
        return np.asarray(self._native.rhs(x, float(t), self._use(set)), dtype=float)

    def jacobian(self, x, t: float = 0.0, set: Sets = None):
        import scipy.sparse

        x = np.asarray(x, dtype=float).tolist()
        indptr, indices, data = self._native.jacobian(x, float(t), self._use(set))
        n = len(x)
        return scipy.sparse.csr_matrix(
            (np.asarray(data, dtype=float), np.asarray(indices), np.asarray(indptr)), shape=(n, n)
        )

    def jac_sparsity(self, set: Sets = None):
        """The Jacobian's pattern, ones where it may be nonzero (``solve_ivp``'s ``jac_sparsity``)."""
        j = self.jacobian(self.x0(set), 0.0, set)
        j.data[:] = 1.0
        return j

    def output_values(self, x, t: float = 0.0, set: Sets = None) -> dict:
        x = np.asarray(x, dtype=float).tolist()
        return dict(zip(self.outputs, self._native.outputs(x, float(t), self._use(set))))

    def __repr__(self) -> str:
        return f"<afc.Model {self.name}: {len(self.states)} states, {len(self.params)} parameters>"


def _sweep_source(file_or_dict) -> tuple:
    """The sweep as (kind, text, origin, base folder, default name): all a worker needs to plan it."""
    if isinstance(file_or_dict, Mapping):
        return ("json", json.dumps(dict(file_or_dict)), "<sweep dict>", os.getcwd(), "sweep")
    path = Path(os.fspath(file_or_dict))
    try:
        text = path.read_text()
    except OSError as e:
        raise AfcError(f"{path}: cannot read the sweep file: {e.strerror}") from None
    base = path.parent if str(path.parent) else Path(".")
    return ("toml", text, str(path), str(base.resolve()), path.stem)


_plans: dict = {}


def _plan(source: tuple):
    """The plan of a sweep, made once per process (a Dask worker makes it at its first run)."""
    plan = _plans.get(source)
    if plan is None:
        plan = _native.SweepPlan(*source)
        _plans[source] = plan
    return plan


def _sweep_row(source: tuple, k: int) -> tuple:
    """Runs run k (0-based) of a sweep; the task a Dask worker is given."""
    return _plan(source).run_row(k)


def _read_table(text: str) -> pd.DataFrame:
    # The run numbers stay text ("001"), as in sweep.csv.
    return pd.read_csv(io.StringIO(text), dtype={"run": str})


def sweep(
    file_or_dict,
    client=None,
    out: Union[None, str, os.PathLike] = None,
    jobs: Optional[int] = None,
) -> pd.DataFrame:
    """Runs a sweep and returns its table (sweep.csv) as a DataFrame, one row per run.

    ``file_or_dict`` is a sweep file or a dict with a sweep file's keys (a scenario path in a dict
    is relative to the working folder). Without ``client`` the runs go to ``jobs`` threads here, as
    ``afc sweep``, and ``out`` keeps the sweep's result folder. With a ``dask.distributed.Client``
    each run is one task on the cluster; the workers need afc installed and, for a scenario file,
    the same path to it. The table then equals ``afc sweep``'s but for the wall times.
    """
    source = _sweep_source(file_or_dict)
    plan = _plan(source)
    if client is None:
        if out is not None:
            folder = plan.run_all(os.fspath(out), jobs)
            return _read_table(Path(folder, "sweep.csv").read_text())
        tmp = tempfile.mkdtemp(prefix="afc-sweep-")
        try:
            folder = plan.run_all(os.path.join(tmp, "sweep"), jobs)
            return _read_table(Path(folder, "sweep.csv").read_text())
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    if out is not None or jobs is not None:
        raise AfcError("afc.sweep on a Dask client: `out` and `jobs` are for a local sweep; leave them out")
    total = len(plan)
    futures = client.map(_sweep_row, [source] * total, range(total), pure=False)
    lines = client.gather(futures)
    header = lines[0][0]
    return _read_table(_native.join_table(header, [row for _, row in lines], total))
