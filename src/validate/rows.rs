//! The rows file of `afc validate` (`validation/rows.toml`, docs/analyses.md "afc validate"): each
//! `[[row]]` names what is checked, the reference (a value, or a metric of the same run times a
//! factor), the tolerance, and how afc's value is obtained: a scenario's metric or an entry of its
//! `summary.json`, a quantity of an analysis, or a test of the suite that `afc validate` only names.
//! Everything is checked here, before any row runs, with the key, the value and the reason.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::ValidateError;
use crate::scenario::Overrides;
use crate::sweep::Replicates;

/// One `[[row]]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRow {
    id: String,
    check: String,
    against: String,
    #[serde(default)]
    note: String,
    #[serde(default)]
    full: bool,
    reference: Option<f64>,
    reference_metric: Option<String>,
    reference_factor: Option<f64>,
    reference_scenario: Option<String>,
    reference_set: Option<Vec<String>>,
    reference_method: Option<String>,
    reference_sweep: Option<String>,
    origin: Option<f64>,
    unit: Option<String>,
    abs: Option<f64>,
    rel: Option<f64>,
    #[serde(default)]
    reported: bool,
    scenario: Option<String>,
    metric: Option<String>,
    summary: Option<String>,
    t_end: Option<f64>,
    method: Option<String>,
    /// The fixed step of rk4 or verlet, as `afc run --step`; the reference run takes it too unless it
    /// names another method.
    step: Option<f64>,
    #[serde(default)]
    set: Vec<String>,
    analysis: Option<String>,
    quantity: Option<String>,
    file: Option<String>,
    test: Option<String>,
    filter: Option<String>,
    replicates: Option<Replicates>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    row: Vec<RawRow>,
}

/// The value afc's result is compared with.
#[derive(Clone, Debug, PartialEq)]
pub enum Reference {
    /// A number in the row's unit.
    Value(f64),
    /// Another metric of the same scenario run times `factor` (an analytic relation, e.g. the
    /// element passing frequency v/l from the chain speed).
    Metric { name: String, factor: f64 },
    /// A metric of another run times `factor`: the row's scenario with other `set`s (a
    /// sensitivity against the nominal run), another scenario (a variant against its base) or
    /// another method, with the row's `t_end` (and `method`, unless another is given).
    Run { run: RunJob, metric: String, factor: f64 },
    /// The mean of a metric over the runs of a sweep file (`sweep`, as written) times `factor`: an
    /// ensemble of runs a hair apart, for a result whose single run scatters by more than the row's
    /// tolerance (the FC jam's peak; sweeps/fc_jam_ensemble.toml).
    /// `sweep` is the file's path from the workspace (the rows file's folder's parent).
    Ensemble { sweep: String, runs: Vec<RunJob>, metric: String, factor: f64 },
    /// A test row: the test holds its own reference.
    InTest,
}

impl Reference {
    /// The runs the reference is taken from: one for [`Reference::Run`], the ensemble's for
    /// [`Reference::Ensemble`], none otherwise.
    pub fn runs(&self) -> &[RunJob] {
        match self {
            Reference::Run { run, .. } => std::slice::from_ref(run),
            Reference::Ensemble { runs, .. } => runs,
            Reference::Value(_) | Reference::Metric { .. } | Reference::InTest => &[],
        }
    }
}

/// A scenario run that rows share: the scenario's name as written, its file, and the overrides.
#[derive(Clone, Debug, PartialEq)]
pub struct RunJob {
    pub scenario: String,
    pub path: PathBuf,
    pub overrides: Overrides,
}

impl RunJob {
    /// The key that rows (and references) sharing this run have in common.
    pub fn key(&self) -> String {
        let o = &self.overrides;
        format!("run {} {:?} {:?} {:?} {:?}", self.scenario, o.t_end, o.method, o.step, o.sets)
    }

    /// The command that makes this run.
    pub fn command(&self) -> String {
        let mut c = format!("afc run {}", self.scenario);
        if let Some(t) = self.overrides.t_end {
            c.push_str(&format!(" --t-end {t}"));
        }
        if let Some(m) = &self.overrides.method {
            c.push_str(&format!(" --method {m}"));
        }
        if let Some(h) = self.overrides.step {
            c.push_str(&format!(" --step {h}"));
        }
        for s in &self.overrides.sets {
            c.push_str(&format!(" --set {s}"));
        }
        c
    }
}

/// How far afc's value may be from the reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Tolerance {
    /// |afc - reference| <= this, in the row's unit.
    Abs(f64),
    /// |afc - reference| <= this * |reference|.
    Rel(f64),
    /// The row is known not to agree (the README says why): its difference is reported, never a
    /// failure.
    Reported,
    /// A test of the suite decides.
    Test,
}

/// What a scenario row takes of its run.
#[derive(Clone, Debug, PartialEq)]
pub enum Take {
    /// A `[[metric]]` by name.
    Metric(String),
    /// A number in `summary.json`, by JSON pointer (`/psd/w_m_MG/peaks/0/f_refined_Hz`).
    Summary(String),
}

/// The analyses a row can take a quantity of, each with its quantities and their units.
#[derive(Clone, Debug, PartialEq)]
pub enum Analysis {
    /// `afc motor-curve` on `induction_motor_em` (40 speeds, 30 s settling) and its equivalent
    /// circuit.
    MotorCurve,
    /// The compiled `fluid_coupling` evaluated at Table C.4's points, fills and speeds.
    FluidCoupling,
    /// `afc modes` on the compiled `chain`.
    Modes,
    /// `afc identify FILE`.
    Identify(PathBuf),
    /// `afc motor-fit FILE`: each datasheet point's relative error of the fitted circuit.
    MotorFit(PathBuf),
}

impl Analysis {
    pub fn name(&self) -> &'static str {
        match self {
            Analysis::MotorCurve => "motor-curve",
            Analysis::FluidCoupling => "fluid-coupling",
            Analysis::Modes => "modes",
            Analysis::Identify(_) => "identify",
            Analysis::MotorFit(_) => "motor-fit",
        }
    }

    /// The quantities it gives, with their units.
    pub fn quantities(&self) -> &'static [(&'static str, &'static str)] {
        match self {
            Analysis::MotorCurve => &[
                ("largest_relative_difference", "1"),
                ("locked_rotor_torque", "N*m"),
                ("locked_rotor_current", "A"),
                ("pull_out_torque", "N*m"),
                ("pull_out_speed", "rpm"),
            ],
            Analysis::FluidCoupling => &[("table_c4_largest_relative_difference", "1")],
            Analysis::Modes => &[("ring_largest_relative_error", "1"), ("fundamental", "Hz")],
            Analysis::Identify(_) => &[("mu_chain", "1"), ("mu_coal", "1"), ("mu_carry_back", "1")],
            Analysis::MotorFit(_) => &MOTOR_FIT_QUANTITIES,
        }
    }
}

/// The quantities of `motor-fit`: the relative error (model/datasheet - 1) of the fitted circuit at
/// each datasheet point of [`crate::analysis::motor_fit::POINTS`], in its order.
const MOTOR_FIT_QUANTITIES: [(&str, &str); 7] = [
    ("rated_current_error", "1"),
    ("rated_power_factor_error", "1"),
    ("rated_efficiency_error", "1"),
    ("rated_torque_error", "1"),
    ("locked_rotor_torque_error", "1"),
    ("locked_rotor_current_error", "1"),
    ("breakdown_torque_error", "1"),
];

/// Where afc's value of a row comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    Scenario { run: RunJob, take: Take },
    Analysis { analysis: Analysis, quantity: String },
    Test { name: String, filter: Option<String> },
}

/// A checked row.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub id: String,
    pub check: String,
    /// The reference's source: a thesis table or section, a formula, a hand derivation.
    pub against: String,
    /// Why the row agrees or does not, carried into docs/validation.md.
    pub note: String,
    /// Needs `--full` (a long conveyor run).
    pub full: bool,
    pub reference: Reference,
    /// The unit of afc's value and of the reference: SI as the metrics give it (`W`, not `kW`),
    /// `pu`, `1` for a pure number, `rpm`.
    pub unit: String,
    /// Subtracted from afc's value before the comparison: the time of a step, so that the row
    /// compares the delay after it (at four significant digits 30.008 s is only `30.01 s`).
    pub origin: f64,
    pub tolerance: Tolerance,
    pub source: Source,
    /// The row's run and its reference run each repeated a hair apart, as a sweep's
    /// `[replicates]`: afc's value and the reference are means over their runs (the CST jam's
    /// Table 7.3, whose single runs scatter by more than the effects).
    pub replicates: Option<Replicates>,
}

impl Row {
    /// The key that rows sharing one run or one analysis have in common.
    pub fn job_key(&self) -> String {
        match &self.source {
            Source::Scenario { run, .. } => run.key(),
            Source::Analysis { analysis, .. } => format!("analysis {analysis:?}"),
            Source::Test { name, filter } => format!("test {name} {filter:?}"),
        }
    }

    /// The command that reproduces the row's value.
    pub fn command(&self) -> String {
        match &self.source {
            Source::Scenario { run, .. } => run.command(),
            Source::Analysis { analysis, .. } => match analysis {
                Analysis::MotorCurve => "afc motor-curve".to_string(),
                Analysis::FluidCoupling => {
                    "cargo test --release --test drives fluid_coupling_torque_is_table_c4".to_string()
                }
                Analysis::Modes => "afc modes".to_string(),
                Analysis::Identify(file) => format!("afc identify {}", shown(file).display()),
                Analysis::MotorFit(file) => format!("afc motor-fit {}", shown(file).display()),
            },
            Source::Test { name, filter } => match filter {
                Some(f) => format!("cargo test --release --test {name} {f} -- --nocapture"),
                None => format!("cargo test --release --test {name}"),
            },
        }
    }

    /// The runs afc's value is the mean of: the row's run and, with `replicates`, its repeats.
    pub fn value_runs(&self) -> Vec<RunJob> {
        match &self.source {
            Source::Scenario { run, .. } => replicated(run, self.replicates.as_ref()),
            Source::Analysis { .. } | Source::Test { .. } => Vec::new(),
        }
    }

    /// The runs the reference is the mean of ([`Reference::runs`], each with its repeats).
    pub fn reference_runs(&self) -> Vec<RunJob> {
        self.reference.runs().iter().flat_map(|run| replicated(run, self.replicates.as_ref())).collect()
    }

    /// The repeats a command of the row stands for, as Markdown: "` and 5 more with `--set
    /// chain.c*=1+j*1e-9`, j = 1..5 (the mean of 6)`", empty without `replicates`.
    pub fn replicates_text(&self) -> String {
        match &self.replicates {
            Some(rep) => format!(
                " and {} more with `--set {}*=1+j*{}`, j = 1..{} (the mean of {})",
                rep.count - 1,
                rep.scale,
                rep.step,
                rep.count - 1,
                rep.count
            ),
            None => String::new(),
        }
    }

    /// What of the command's result the row reads, as Markdown: "metric `P_total_mean`".
    pub fn reads(&self) -> String {
        let mut r = match &self.source {
            Source::Scenario { take: Take::Metric(m), .. } => format!("metric `{m}`"),
            Source::Scenario { take: Take::Summary(p), .. } => format!("summary.json `{p}`"),
            Source::Analysis { quantity, .. } => format!("`{quantity}`"),
            Source::Test { .. } => return String::new(),
        };
        if self.origin != 0.0 {
            r.push_str(&format!(" minus {}", self.origin));
        }
        r
    }
}

/// `run` and, with `replicates`, its repeats: run `j` with the sweep's `--set NAME*=FACTOR` of `j`.
fn replicated(run: &RunJob, replicates: Option<&Replicates>) -> Vec<RunJob> {
    let Some(rep) = replicates else {
        return vec![run.clone()];
    };
    (0..rep.count)
        .map(|j| {
            let mut r = run.clone();
            r.overrides.sets.extend(rep.set_of(j));
            r
        })
        .collect()
}

/// `path` (under `dir`, the rows file's folder) as a path from the workspace, `dir`'s parent, for the
/// commands of docs/validation.md: `validation/../sweeps/x.toml` is `sweeps/x.toml`. Lexical: a path
/// outside the workspace is shown whole.
fn from_workspace(path: &Path, dir: &Path) -> String {
    let mut parts: Vec<std::path::Component> = Vec::new();
    for c in path.components() {
        match c {
            std::path::Component::ParentDir
                if matches!(parts.last(), Some(std::path::Component::Normal(_))) =>
            {
                parts.pop();
            }
            std::path::Component::CurDir => {}
            c => parts.push(c),
        }
    }
    let normal: PathBuf = parts.iter().collect();
    let root = dir.parent().unwrap_or(dir);
    normal.strip_prefix(root).unwrap_or(&normal).display().to_string()
}

/// The runs of the sweep file `sweep` (relative to `dir`, the rows file's folder), as validate's jobs: the
/// sweep's scenario with its fixed `set`s and each run's values, its `t_end` and its method.
fn ensemble_runs(sweep: &str, dir: &Path) -> Result<Vec<RunJob>, String> {
    let path = dir.join(sweep);
    let file = crate::sweep::load(&path).map_err(|e| e.to_string())?;
    let base = path.parent().unwrap_or(dir);
    let scenario =
        crate::sweep::scenario_path(&file, &path.display().to_string(), base).map_err(|e| e.to_string())?;
    let runs = crate::sweep::runs_of(&file);
    if runs.len() < 2 {
        return Err(format!("an ensemble needs two runs or more; the sweep has {}", runs.len()));
    }
    Ok(runs
        .iter()
        .map(|spec| RunJob {
            scenario: file.scenario.clone(),
            path: scenario.clone(),
            overrides: crate::sweep::overrides_of(&file, spec),
        })
        .collect())
}

/// A scenario by name (a built-in one) or by path (ending in `.toml` or holding a `/`: relative to
/// the rows file's folder `dir`).
fn find_scenario(scenario: &str, dir: &Path) -> Result<PathBuf, String> {
    if scenario.ends_with(".toml") || scenario.contains('/') {
        crate::scenario::find(&dir.join(scenario).display().to_string())
    } else {
        crate::scenario::find(scenario)
    }
    .map_err(|e| e.to_string())
}

/// A path as a command run from the workspace's folder takes it: relative to the workspace when it
/// lies inside it (`data/identify_thesis.toml`), with `..` resolved; otherwise as it is.
fn shown(path: &Path) -> PathBuf {
    let mut clean = PathBuf::new();
    for c in path.components() {
        match c {
            std::path::Component::ParentDir if clean.file_name().is_some() => {
                clean.pop();
            }
            std::path::Component::CurDir => {}
            other => clean.push(other),
        }
    }
    let sim = Path::new(env!("CARGO_MANIFEST_DIR"));
    let root = sim.parent().unwrap_or(sim);
    clean.strip_prefix(root).map(Path::to_path_buf).unwrap_or(clean)
}

/// The rows file of the workspace this binary was built from, else `validation/rows.toml` of the
/// current folder (as the built-in scenarios are found).
pub fn default_rows_file() -> PathBuf {
    let sim = Path::new(env!("CARGO_MANIFEST_DIR"));
    let baked = sim.parent().unwrap_or(sim).join("validation").join("rows.toml");
    if baked.is_file() {
        baked
    } else {
        PathBuf::from("validation/rows.toml")
    }
}

/// Reads and checks a rows file; paths in it (`file`, a scenario given as a path) are relative to
/// the file's folder.
pub fn load(path: &Path) -> Result<Vec<Row>, ValidateError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| ValidateError::Read { path: path.to_path_buf(), source })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    parse(&text, &path.display().to_string(), dir)
}

/// Parses and checks the text of a rows file from `origin`, with paths relative to `dir`.
pub fn parse(text: &str, origin: &str, dir: &Path) -> Result<Vec<Row>, ValidateError> {
    let raw: RawFile = toml::from_str(text)
        .map_err(|e| ValidateError::Toml { origin: origin.to_string(), message: e.to_string() })?;
    let mut rows: Vec<Row> = Vec::with_capacity(raw.row.len());
    for r in raw.row {
        let row = check(r, origin, dir)?;
        if rows.iter().any(|o| o.id == row.id) {
            return Err(bad(
                origin,
                &row.id,
                "id",
                &quoted(&row.id),
                "another row has this id; ids are unique",
            ));
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(ValidateError::Toml { origin: origin.to_string(), message: "no [[row]]".to_string() });
    }
    Ok(rows)
}

fn quoted(s: &str) -> String {
    format!("\"{s}\"")
}

fn bad(origin: &str, id: &str, key: &str, value: &str, why: &str) -> ValidateError {
    ValidateError::Row {
        origin: origin.to_string(),
        id: id.to_string(),
        key: key.to_string(),
        value: value.to_string(),
        why: why.to_string(),
    }
}

/// One row's checks. It is long because it is one list of independent checks, each with its
/// message; splitting it would only pass the same five arguments around.
fn check(r: RawRow, origin: &str, dir: &Path) -> Result<Row, ValidateError> {
    let id = r.id.clone();
    let err = |key: &str, value: String, why: &str| bad(origin, &id, key, &value, why);
    let check_method = |key: &str, m: &str| -> Result<(), ValidateError> {
        match ["rk4", "verlet", "adaptive", "rodas"].contains(&m) {
            true => Ok(()),
            false => Err(err(key, quoted(m), "rk4, verlet, adaptive or rodas")),
        }
    };
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.') {
        return Err(err("id", quoted(&id), "an id is letters, digits, `-`, `_` and `.`"));
    }
    let kinds = [r.scenario.is_some(), r.analysis.is_some(), r.test.is_some()];
    if kinds.iter().filter(|k| **k).count() != 1 {
        let given: Vec<&str> =
            ["scenario", "analysis", "test"].iter().zip(kinds).filter(|(_, k)| *k).map(|(n, _)| *n).collect();
        return Err(err(
            "scenario/analysis/test",
            if given.is_empty() { "(none)".to_string() } else { given.join(", ") },
            "a row takes its value from exactly one of a scenario, an analysis or a test",
        ));
    }
    let finite = |key: &str, v: Option<f64>| -> Result<(), ValidateError> {
        match v {
            Some(x) if !x.is_finite() => Err(err(key, format!("{x}"), "must be a finite number")),
            _ => Ok(()),
        }
    };
    finite("reference", r.reference)?;
    finite("reference_factor", r.reference_factor)?;
    finite("origin", r.origin)?;
    finite("t_end", r.t_end)?;
    finite("step", r.step)?;
    if let Some(h) = r.step {
        if h <= 0.0 {
            return Err(err("step", format!("{h}"), "a step is a positive number of seconds"));
        }
    }
    if let Some(t) = r.t_end {
        if t <= 0.0 {
            return Err(err("t_end", format!("{t}"), "the end time must be positive"));
        }
    }
    if let Some(test) = r.test {
        for (key, given) in [
            ("reference", r.reference.is_some()),
            ("reference_metric", r.reference_metric.is_some()),
            ("reference_scenario", r.reference_scenario.is_some()),
            ("reference_set", r.reference_set.is_some()),
            ("reference_method", r.reference_method.is_some()),
            ("abs", r.abs.is_some()),
            ("rel", r.rel.is_some()),
            ("reported", r.reported),
            ("unit", r.unit.is_some()),
            ("origin", r.origin.is_some()),
            ("full", r.full),
            ("replicates", r.replicates.is_some()),
        ] {
            if given {
                return Err(err(
                    key,
                    "(given)".into(),
                    "a test row holds its reference and tolerance in the test",
                ));
            }
        }
        if test.is_empty() || !test.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(err("test", quoted(&test), "the name of a test file of tests/, without `.rs`"));
        }
        return Ok(Row {
            id: id.clone(),
            check: r.check,
            against: r.against,
            note: r.note,
            full: false,
            reference: Reference::InTest,
            unit: String::new(),
            origin: 0.0,
            tolerance: Tolerance::Test,
            source: Source::Test { name: test, filter: r.filter },
            replicates: None,
        });
    }
    if r.filter.is_some() {
        return Err(err("filter", "(given)".into(), "`filter` belongs to a test row"));
    }
    let unit = r.unit.clone().ok_or_else(|| {
        err(
            "unit",
            "(missing)".into(),
            "the unit of the reference and of afc's value (`1` for a pure number)",
        )
    })?;
    let other_run = r.reference_scenario.is_some()
        || r.reference_set.is_some()
        || r.reference_method.is_some()
        || r.reference_sweep.is_some();
    // The reference runs' metric: `reference_metric`, else the row's own.
    let row_metric = &r.metric;
    let reference_metric = |m: &Option<String>| -> Result<String, ValidateError> {
        match (m, row_metric) {
            (Some(m), _) | (None, Some(m)) => Ok(m.clone()),
            (None, None) => Err(err(
                "reference_metric",
                "(missing)".into(),
                "a row that reads summary.json names the reference runs' metric",
            )),
        }
    };
    let reference = match (r.reference, &r.reference_metric, other_run) {
        (None, m, true) if r.reference_sweep.is_some() => {
            let sweep = r.reference_sweep.clone().unwrap_or_default();
            if r.reference_scenario.is_some() || r.reference_set.is_some() || r.reference_method.is_some() {
                return Err(err(
                    "reference_sweep",
                    quoted(&sweep),
                    "the sweep file names its scenario, sets and method: give it without `reference_scenario`, `reference_set` and `reference_method`",
                ));
            }
            let metric = reference_metric(m)?;
            let runs = ensemble_runs(&sweep, dir).map_err(|why| err("reference_sweep", quoted(&sweep), &why))?;
            let sweep = from_workspace(&dir.join(&sweep), dir);
            Reference::Ensemble { sweep, runs, metric, factor: r.reference_factor.unwrap_or(1.0) }
        }
        (Some(v), None, false) => {
            if r.reference_factor.is_some() {
                return Err(err(
                    "reference_factor",
                    "(given)".into(),
                    "a factor goes with `reference_metric`",
                ));
            }
            Reference::Value(v)
        }
        (None, Some(m), false) => {
            if r.scenario.is_none() {
                return Err(err(
                    "reference_metric",
                    quoted(m),
                    "a reference metric is one of the row's scenario run",
                ));
            }
            Reference::Metric { name: m.clone(), factor: r.reference_factor.unwrap_or(1.0) }
        }
        (None, m, true) => {
            let Some(scenario) = &r.scenario else {
                return Err(err(
                    "reference_scenario/reference_set/reference_method",
                    "(given)".into(),
                    "a reference run belongs to a scenario row",
                ));
            };
            let metric = reference_metric(m)?;
            let name = r.reference_scenario.clone().unwrap_or_else(|| scenario.clone());
            let path = find_scenario(&name, dir).map_err(|e| {
                err(if r.reference_scenario.is_some() { "reference_scenario" } else { "scenario" }, quoted(&name), &e)
            })?;
            if let Some(m) = &r.reference_method {
                check_method("reference_method", m)?;
            }
            let overrides = Overrides {
                sets: r.reference_set.clone().unwrap_or_default(),
                t_end: r.t_end,
                method: r.reference_method.clone().or_else(|| r.method.clone()),
                step: if r.reference_method.is_some() { None } else { r.step },
            };
            Reference::Run { run: RunJob { scenario: name, path, overrides }, metric, factor: r.reference_factor.unwrap_or(1.0) }
        }
        (Some(_), Some(m), _) => {
            return Err(err(
                "reference_metric",
                quoted(m),
                "give either `reference` or `reference_metric`, not both",
            ))
        }
        (Some(v), None, true) => {
            return Err(err(
                "reference",
                format!("{v}"),
                "give either `reference` or a reference run (`reference_scenario`, `reference_set`, `reference_method`), not both",
            ))
        }
        (None, None, false) => {
            return Err(err(
                "reference",
                "(missing)".into(),
                "a row needs `reference` (a value), `reference_metric` or a reference run (`reference_scenario`, `reference_set`, `reference_method`)",
            ))
        }
    };
    let tolerance = match (r.abs, r.rel, r.reported) {
        (Some(a), None, false) if a.is_finite() && a >= 0.0 => Tolerance::Abs(a),
        (None, Some(q), false) if q.is_finite() && q >= 0.0 => Tolerance::Rel(q),
        (None, None, true) => Tolerance::Reported,
        (Some(a), None, false) => {
            return Err(err("abs", format!("{a}"), "a tolerance is a finite number >= 0"))
        }
        (None, Some(q), false) => {
            return Err(err("rel", format!("{q}"), "a tolerance is a finite number >= 0"))
        }
        _ => {
            return Err(err(
                "abs/rel/reported",
                format!("abs {:?}, rel {:?}, reported {}", r.abs, r.rel, r.reported),
                "a row has exactly one of `abs`, `rel` or `reported = true`",
            ))
        }
    };
    if matches!(tolerance, Tolerance::Rel(_)) && reference == Reference::Value(0.0) {
        return Err(err(
            "rel",
            format!("{:?}", r.rel),
            "a relative tolerance needs a reference other than 0; use `abs`",
        ));
    }
    let source = if let Some(scenario) = r.scenario {
        let path = find_scenario(&scenario, dir).map_err(|e| err("scenario", quoted(&scenario), &e))?;
        let take = match (r.metric, r.summary) {
            (Some(m), None) => Take::Metric(m),
            (None, Some(p)) if p.starts_with('/') => Take::Summary(p),
            (None, Some(p)) => return Err(err("summary", quoted(&p), "a JSON pointer into summary.json starts with `/`")),
            _ => {
                return Err(err(
                    "metric/summary",
                    "(both or neither)".into(),
                    "a scenario row takes exactly one of `metric` (a [[metric]] name) or `summary` (a JSON pointer)",
                ))
            }
        };
        if let Some(m) = &r.method {
            check_method("method", m)?;
        }
        for (key, given) in [("quantity", r.quantity.is_some()), ("file", r.file.is_some())] {
            if given {
                return Err(err(key, "(given)".into(), "belongs to an analysis row"));
            }
        }
        let overrides = Overrides { sets: r.set, t_end: r.t_end, method: r.method, step: r.step };
        Source::Scenario { run: RunJob { scenario, path, overrides }, take }
    } else {
        let name = r.analysis.unwrap_or_default();
        for (key, given) in [
            ("metric", r.metric.is_some()),
            ("summary", r.summary.is_some()),
            ("t_end", r.t_end.is_some()),
            ("method", r.method.is_some()),
            ("step", r.step.is_some()),
            ("set", !r.set.is_empty()),
        ] {
            if given {
                return Err(err(key, "(given)".into(), "belongs to a scenario row"));
            }
        }
        let analysis = match (name.as_str(), &r.file) {
            ("motor-curve", None) => Analysis::MotorCurve,
            ("fluid-coupling", None) => Analysis::FluidCoupling,
            ("modes", None) => Analysis::Modes,
            ("identify" | "motor-fit", Some(f)) => {
                let p = dir.join(f);
                if !p.is_file() {
                    return Err(err("file", quoted(f), &format!("{} is not a file", p.display())));
                }
                if name == "identify" {
                    Analysis::Identify(p)
                } else {
                    Analysis::MotorFit(p)
                }
            }
            ("identify" | "motor-fit", None) => {
                return Err(err("file", "(missing)".into(), &format!("`{name}` needs its data file")))
            }
            ("motor-curve" | "fluid-coupling" | "modes", Some(f)) => {
                return Err(err("file", quoted(f), "only `identify` and `motor-fit` read a file"))
            }
            _ => {
                return Err(err(
                    "analysis",
                    quoted(&name),
                    "the analyses are motor-curve, fluid-coupling, modes, identify and motor-fit",
                ))
            }
        };
        let quantity = r
            .quantity
            .ok_or_else(|| err("quantity", "(missing)".into(), "which quantity of the analysis"))?;
        let known = analysis.quantities();
        match known.iter().find(|(q, _)| *q == quantity) {
            None => {
                let names: Vec<&str> = known.iter().map(|(q, _)| *q).collect();
                return Err(err(
                    "quantity",
                    quoted(&quantity),
                    &format!("`{}` gives {}", analysis.name(), names.join(", ")),
                ));
            }
            Some((_, u)) if *u != unit => {
                return Err(err("unit", quoted(&unit), &format!("`{quantity}` is in `{u}`")));
            }
            Some(_) => {}
        }
        Source::Analysis { analysis, quantity }
    };
    if let Some(rep) = &r.replicates {
        let why = if !matches!(source, Source::Scenario { .. }) {
            Some("repeats belong to a scenario row".to_string())
        } else if !matches!(reference, Reference::Value(_) | Reference::Run { .. }) {
            Some("repeats go with a `reference` value or a reference run (`reference_set`, ...); a reference sweep has its own".to_string())
        } else {
            crate::sweep::check_replicates(rep).err()
        };
        if let Some(why) = why {
            return Err(err(
                "replicates",
                format!("{{ scale = {}, count = {}, step = {} }}", quoted(&rep.scale), rep.count, rep.step),
                &why,
            ));
        }
    }
    Ok(Row {
        id: r.id,
        check: r.check,
        against: r.against,
        note: r.note,
        full: r.full,
        reference,
        unit,
        origin: r.origin.unwrap_or(0.0),
        tolerance,
        source,
        replicates: r.replicates,
    })
}
