//! `afc._native`: the simulator as the Python package calls it. Each function is a thin layer over
//! the library (`afc::run`, `afc::sweep`, `afc::system`); python/afc/__init__.py turns what they
//! return into pandas and SciPy objects. Every afc error becomes an `afc.AfcError` carrying afc's
//! own message, as the command line prints it. Runs and sweeps release the interpreter while they
//! compute, so other Python threads (a Dask worker's, say) go on meanwhile.

use std::path::{Path, PathBuf};

use afc::run::ProgressMode;
use afc::scenario::Overrides;
use afc::sweep::{self, Plan, Shard};
use afc::system::{self, System};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(afc, AfcError, PyException, "An error reported by afc, with afc's message.");

fn afc_error(e: impl std::fmt::Display) -> PyErr {
    AfcError::new_err(e.to_string().trim_end().to_string())
}

/// The compiled models, installed once (as the `afc` binary does at its start).
fn install() {
    system::install_compiled(generated::NAMES, generated::by_name);
}

/// Runs a scenario (a built-in name or a scenario file) into the result folder `out`; returns the
/// folder's path.
#[pyfunction]
#[pyo3(signature = (scenario, sets, t_end, method, step, out))]
fn run(
    py: Python<'_>,
    scenario: String,
    sets: Vec<String>,
    t_end: Option<f64>,
    method: Option<String>,
    step: Option<f64>,
    out: PathBuf,
) -> PyResult<String> {
    py.detach(|| {
        let overrides = Overrides { sets, t_end, method, step };
        afc::run::run_scenario(&scenario, overrides, Some(&out), ProgressMode::Hidden)
            .map(|r| r.out_dir.display().to_string())
            .map_err(afc_error)
    })
}

/// The names of the compiled models.
#[pyfunction]
fn compiled_models() -> Vec<String> {
    system::compiled_names().iter().map(|s| s.to_string()).collect()
}

/// A sweep, read and checked: from a sweep file (`kind` "toml", its text) or a dict (`kind`
/// "json"); `origin` names it in messages, a scenario path in it is relative to `base_dir`.
#[pyclass(frozen)]
struct SweepPlan {
    plan: Plan,
}

#[pymethods]
impl SweepPlan {
    #[new]
    fn new(
        py: Python<'_>,
        kind: &str,
        text: &str,
        origin: &str,
        base_dir: PathBuf,
        name: &str,
    ) -> PyResult<Self> {
        let file = match kind {
            "toml" => sweep::parse(text, origin),
            "json" => sweep::parse_json(text, origin),
            other => return Err(AfcError::new_err(format!("a sweep is TOML or JSON, not `{other}`"))),
        }
        .map_err(afc_error)?;
        let plan = py.detach(|| Plan::new(file, origin, &base_dir, name)).map_err(afc_error)?;
        Ok(SweepPlan { plan })
    }

    /// The number of runs.
    fn __len__(&self) -> usize {
        self.plan.specs.len()
    }

    /// The sweep's name.
    #[getter]
    fn name(&self) -> String {
        self.plan.name.clone()
    }

    /// Runs run `k` (0-based) and returns the sweep table's header and that run's row.
    fn run_row(&self, py: Python<'_>, k: usize) -> PyResult<(String, String)> {
        py.detach(|| self.plan.run_row(k)).map_err(afc_error)
    }

    /// Runs the whole sweep (or shard `shard` = (K, N)) into `out` on `jobs` threads, as
    /// `afc sweep`; returns the folder's path.
    #[pyo3(signature = (out, jobs=None, shard=None))]
    fn run_all(
        &self,
        py: Python<'_>,
        out: PathBuf,
        jobs: Option<usize>,
        shard: Option<(usize, usize)>,
    ) -> PyResult<String> {
        let shard = shard.map(|(k, n)| Shard::parse(&format!("{k}/{n}"))).transpose().map_err(afc_error)?;
        py.detach(|| sweep::run_plan(&self.plan, Some(&out), jobs, shard))
            .map(|r| r.out_dir.display().to_string())
            .map_err(afc_error)
    }
}

/// The sweep table from its header and the rows of its `total` runs, in any order.
#[pyfunction]
fn join_table(header: &str, rows: Vec<String>, total: usize) -> PyResult<String> {
    sweep::join_table(header, &rows, total).map_err(afc_error)
}

/// A model, compiled in or loaded from a model file, at its default parameters or with `set`.
/// Unsendable: a loaded model's interpreter is used by one thread at a time.
#[pyclass(unsendable)]
struct Model {
    spec: String,
    base_dir: PathBuf,
    system: Box<dyn System>,
    /// The assignments applied to `system`, as given.
    applied: Vec<String>,
    u: Vec<f64>,
}

impl Model {
    fn open(spec: &str, base_dir: &Path, sets: &[String]) -> PyResult<(Box<dyn System>, Vec<f64>)> {
        let mut sys = system::open(spec, base_dir).map_err(afc_error)?;
        let mut u = sys.input_defaults();
        let inputs = sys.input_names();
        let states = sys.state_names();
        for text in sets {
            let a = system::parse_assignment(text, "`J=40` or `x[3]=0.1`").map_err(afc_error)?;
            if let Some(k) = inputs.iter().position(|n| *n == a.name) {
                if a.index.is_some() {
                    return Err(AfcError::new_err(format!(
                        "set {text}: the input `{}` is not an array",
                        a.name
                    )));
                }
                u[k] = a.value;
            } else if states.iter().any(|n| *n == a.key || n.split('[').next() == Some(a.name.as_str())) {
                return Err(AfcError::new_err(format!(
                    "set {text}: `{}` is a state of `{}`; give its value in x",
                    a.key,
                    sys.name()
                )));
            } else {
                sys.set_param(&a.name, a.index, a.value).map_err(afc_error)?;
            }
        }
        sys.validate().map_err(afc_error)?;
        Ok((sys, u))
    }

    /// Makes `sets` the applied assignments, reopening the model when they changed.
    fn apply(&mut self, sets: Vec<String>) -> PyResult<()> {
        if sets != self.applied {
            let (system, u) = Model::open(&self.spec, &self.base_dir, &sets)?;
            self.system = system;
            self.u = u;
            self.applied = sets;
        }
        Ok(())
    }

    fn check_x(&self, x: &[f64]) -> PyResult<()> {
        let n = self.system.n_states();
        if x.len() != n {
            return Err(AfcError::new_err(format!(
                "x has {} values, but `{}` has {n} states (Model.states lists them)",
                x.len(),
                self.system.name()
            )));
        }
        Ok(())
    }
}

#[pymethods]
impl Model {
    #[new]
    fn new(spec: String, base_dir: PathBuf) -> PyResult<Self> {
        let (system, u) = Model::open(&spec, &base_dir, &[])?;
        Ok(Model { spec, base_dir, system, applied: Vec::new(), u })
    }

    #[getter]
    fn name(&self) -> String {
        self.system.name().to_string()
    }

    /// The parameters as (name, default value, unit), in declaration order.
    fn params(&mut self, sets: Vec<String>) -> PyResult<Vec<(String, f64, String)>> {
        self.apply(sets)?;
        Ok(self
            .system
            .params()
            .into_iter()
            .map(|p| {
                let value = self.system.get_param(&p.name, None).unwrap_or(p.default);
                (p.name, value, p.unit)
            })
            .collect())
    }

    /// The states' names and units at the applied parameters.
    fn states(&mut self, sets: Vec<String>) -> PyResult<(Vec<String>, Vec<String>)> {
        self.apply(sets)?;
        Ok((self.system.state_names(), self.system.state_units()))
    }

    /// The inputs' names, units and default values.
    fn inputs(&self) -> (Vec<String>, Vec<String>, Vec<f64>) {
        (self.system.input_names(), self.system.input_units(), self.system.input_defaults())
    }

    /// The outputs' names and units.
    fn outputs_info(&self) -> (Vec<String>, Vec<String>) {
        (self.system.output_names(), self.system.output_units())
    }

    /// The initial state.
    fn initial_state(&mut self, sets: Vec<String>) -> PyResult<Vec<f64>> {
        self.apply(sets)?;
        let mut x = vec![0.0; self.system.n_states()];
        self.system.initial_state(&mut x);
        Ok(x)
    }

    /// The right-hand side dx/dt at (t, x), the inputs at their defaults or as set.
    fn rhs(&mut self, x: Vec<f64>, t: f64, sets: Vec<String>) -> PyResult<Vec<f64>> {
        self.apply(sets)?;
        self.check_x(&x)?;
        let mut dx = vec![0.0; x.len()];
        self.system.rhs(t, &x, &self.u, &mut dx);
        Ok(dx)
    }

    /// The Jacobian d(dx/dt)/dx at (t, x) in CSR form: (row pointers, column indices, values).
    fn jacobian(
        &mut self,
        x: Vec<f64>,
        t: f64,
        sets: Vec<String>,
    ) -> PyResult<(Vec<usize>, Vec<usize>, Vec<f64>)> {
        self.apply(sets)?;
        self.check_x(&x)?;
        let (row_ptr, cols) = self.system.jacobian_pattern();
        let mut values = vec![0.0; cols.len()];
        self.system.jacobian(t, &x, &self.u, &mut values);
        Ok((row_ptr, cols, values))
    }

    /// The outputs at (t, x).
    fn outputs(&mut self, x: Vec<f64>, t: f64, sets: Vec<String>) -> PyResult<Vec<f64>> {
        self.apply(sets)?;
        self.check_x(&x)?;
        let mut y = vec![0.0; self.system.output_names().len()];
        self.system.outputs(t, &x, &self.u, &mut y);
        Ok(y)
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    install();
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(compiled_models, m)?)?;
    m.add_function(wrap_pyfunction!(join_table, m)?)?;
    m.add_class::<SweepPlan>()?;
    m.add_class::<Model>()?;
    m.add("AfcError", m.py().get_type::<AfcError>())?;
    Ok(())
}
