//! Scenario files: what to simulate, with which parameters, inputs, integrator and outputs.
//!
//! A scenario is a TOML file (format in `docs/scenarios.md`). Loading happens in two stages:
//! [`parse`] reads the text into a [`ScenarioFile`] and rejects unknown keys and values of the wrong
//! type; [`prepare`] opens the system and checks every name and number against it, so that a run
//! never starts with a mistake in its scenario. Every error names the file, the key and the value,
//! and says why it is wrong.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::integrate::{
    Adaptive, Method, Settings, DEFAULT_EVENT_TOL, DEFAULT_RK4_STEP, DEFAULT_VERLET_STEP,
};
use crate::schedule::{Inputs, Schedule};
use crate::system::{self, System};

/// The largest number of recorded samples a run may ask for.
pub const MAX_SAMPLES: f64 = 1e7;

/// A scenario file as written.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Defaults to the file stem.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// A compiled model name, or a path to a `.model` file relative to the scenario file.
    pub system: String,
    /// End time in seconds; the run starts at 0.
    pub t_end: f64,
    /// Parameter overrides: `"name" = value` or `"name[3]" = value`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub params: BTreeMap<String, f64>,
    /// Initial values of states, overriding the model's: `"name" = value` or `"x[3]" = value`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub initial: BTreeMap<String, f64>,
    /// Input schedules: a number or a list of `[time, value]` points.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub inputs: BTreeMap<String, toml::Value>,
    #[serde(default)]
    pub integrator: IntegratorFile,
    #[serde(default)]
    pub record: RecordFile,
    /// Per-unit bases of recorded signals, in SI units.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub per_unit: BTreeMap<String, f64>,
    #[serde(default, rename = "plot", skip_serializing_if = "Vec::is_empty")]
    pub plots: Vec<PlotFile>,
    /// Profiles along the chain: per position bin, the extremes of an indexed output over the run.
    #[serde(default, rename = "profile", skip_serializing_if = "Vec::is_empty")]
    pub profiles: Vec<ProfileFile>,
    /// Power spectral densities of recorded signals, written with the results (as `afc psd`).
    #[serde(default, rename = "psd", skip_serializing_if = "Vec::is_empty")]
    pub psds: Vec<PsdFile>,
}

/// One `[[psd]]` table: the power spectral density of a recorded signal by Welch's method, with the
/// polygon frequency and the chain's natural frequencies marked; the keys are those of `afc psd`.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PsdFile {
    /// A recorded signal, e.g. `"w_m_MG"`.
    pub signal: String,
    /// The time window in seconds; by default the last half of the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<f64>,
    /// The Welch segment length in seconds; by default a quarter of the window.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segment: Option<f64>,
    /// Also mark the chain natural frequencies of the model's eigen-analysis (as `afc modes`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub mark_modes: bool,
    /// The polygon frequency marker in Hz; by default the thesis' 5.4 Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polygon: Option<f64>,
    /// The upper frequency of the plot and the peak search in Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_freq: Option<f64>,
}

/// A checked `[[psd]]`: the recorded signal and the options of the analysis (whose result folder
/// is set when the run writes its results).
#[derive(Clone, Debug)]
pub struct PsdSpec {
    /// The index of the signal among the recorded ones.
    pub signal: usize,
    pub options: crate::psd::PsdOptions,
}

/// One `[[profile]]` table: the largest and smallest value of an indexed output seen at each
/// position, with the positions given by another indexed output of the same size.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ProfileFile {
    /// The file name of the result (`profiles/NAME.csv`); defaults to `value`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub title: Option<String>,
    /// The indexed output whose extremes are kept, e.g. `"T_link"`.
    pub value: String,
    /// The indexed output giving each element's position, e.g. `"X_link"`.
    pub position: String,
    /// Positions range over `[0, length)`, in the position output's unit.
    pub length: f64,
    /// Number of equal bins over `[0, length)`.
    pub bins: u64,
    /// Per-unit base of the value (e.g. the proof load), in its SI unit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<f64>,
    /// Samples before this time (s) are not used, to skip the start-up.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<f64>,
    /// Positions marked with vertical lines in the plot (race boundaries, sprockets).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub marks: Vec<f64>,
    /// One label per mark; defaults to the positions.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mark_labels: Vec<String>,
}

/// The integration method's name in a scenario file.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum MethodName {
    #[default]
    Rk4,
    Adaptive,
    /// The stiff Rosenbrock method (`crate::stiff`).
    Rodas,
    /// Velocity Verlet with a fixed step.
    Verlet,
}

impl MethodName {
    pub fn parse(text: &str) -> Result<MethodName, String> {
        match text {
            "rk4" => Ok(MethodName::Rk4),
            "adaptive" => Ok(MethodName::Adaptive),
            "rodas" => Ok(MethodName::Rodas),
            "verlet" => Ok(MethodName::Verlet),
            _ => Err(format!(
                "the method `{text}` is not known; the methods are `rk4`, `verlet`, `adaptive` and `rodas`"
            )),
        }
    }
}

/// The `[integrator]` table.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct IntegratorFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<MethodName>,
    /// RK4 or Verlet step in seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rtol: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub atol: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_step: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_step: Option<f64>,
    /// Precision of located event times in seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub event_tol: Option<f64>,
}

/// The `[record]` table.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RecordFile {
    /// Seconds between samples; defaults to `t_end / 1000`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interval: Option<f64>,
    /// Outputs to record; every output when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outputs: Option<Vec<String>>,
    /// States to record too.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub states: Vec<String>,
    /// Inputs to record too.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub inputs: Vec<String>,
}

/// One `[[plot]]` panel.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlotFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub title: Option<String>,
    pub signals: Vec<String>,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub per_unit: bool,
}

/// Where a scenario's text came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Source {
    /// The file as shown in messages.
    pub origin: String,
    /// Relative model paths are taken from here.
    pub base_dir: PathBuf,
    /// The default scenario name.
    pub stem: String,
    /// The text as read, copied into the result folder.
    pub text: String,
}

/// Reads and parses a scenario file.
pub fn load(path: &Path) -> Result<(ScenarioFile, Source), String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read the scenario file: {e}", path.display()))?;
    let base_dir = path
        .parent()
        .map(Path::to_path_buf)
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or_else(|| PathBuf::from("."));
    let stem =
        path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "scenario".to_string());
    let source = Source { origin: path.display().to_string(), base_dir, stem, text };
    let file = parse(&source.text, &source.origin)?;
    Ok((file, source))
}

/// Parses scenario text; `origin` names the file in messages.
pub fn parse(text: &str, origin: &str) -> Result<ScenarioFile, String> {
    toml::from_str(text).map_err(|e| format!("{origin}: {}", e.to_string().trim_end()))
}

/// Command-line changes to a scenario.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    /// `NAME=VALUE` or `NAME[K]=VALUE`: a parameter, an input (held constant) or a state's initial
    /// value.
    pub sets: Vec<String>,
    pub t_end: Option<f64>,
    pub method: Option<String>,
}

impl Overrides {
    pub fn is_empty(&self) -> bool {
        self.sets.is_empty() && self.t_end.is_none() && self.method.is_none()
    }

    /// The overrides as command-line arguments, for the record.
    pub fn to_args(&self) -> Vec<String> {
        let mut v = Vec::new();
        for s in &self.sets {
            v.push(format!("--set {s}"));
        }
        if let Some(t) = self.t_end {
            v.push(format!("--t-end {t}"));
        }
        if let Some(m) = &self.method {
            v.push(format!("--method {m}"));
        }
        v
    }
}

/// Where a recorded signal comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SignalSource {
    Output(usize),
    State(usize),
    Input(usize),
}

/// A recorded signal.
#[derive(Clone, Debug, PartialEq)]
pub struct Signal {
    pub name: String,
    pub unit: String,
    pub source: SignalSource,
    /// Per-unit base in SI units.
    pub base: Option<f64>,
}

/// A plot panel with its signals as indices into [`Prepared::signals`].
#[derive(Clone, Debug, PartialEq)]
pub struct PlotSpec {
    pub title: String,
    pub signals: Vec<usize>,
    pub per_unit: bool,
}

/// The largest number of bins a profile may have.
pub const MAX_BINS: u64 = 10_000_000;

/// A checked `[[profile]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct ProfileSpec {
    /// The file name stem of its results.
    pub name: String,
    pub title: String,
    /// The indexed outputs of the value and of the positions, by index into the system's.
    pub value: usize,
    pub position: usize,
    pub value_name: String,
    pub position_name: String,
    pub value_unit: String,
    pub position_unit: String,
    /// The number of elements of both outputs.
    pub size: usize,
    pub length: f64,
    pub bins: usize,
    pub base: Option<f64>,
    pub from: f64,
    /// (position, label) of each mark.
    pub marks: Vec<(f64, String)>,
}

/// A checked scenario with its system, ready to run.
pub struct Prepared {
    pub name: String,
    pub description: String,
    /// The system as written in the scenario.
    pub system_spec: String,
    /// The model file of a system loaded at run time.
    pub system_path: Option<PathBuf>,
    pub system: Box<dyn System>,
    pub inputs: Inputs,
    pub x0: Vec<f64>,
    pub settings: Settings,
    pub signals: Vec<Signal>,
    pub plots: Vec<PlotSpec>,
    pub profiles: Vec<ProfileSpec>,
    pub psds: Vec<PsdSpec>,
    /// The scenario with the overrides merged in.
    pub effective: ScenarioFile,
    pub source: Source,
    pub overrides: Overrides,
}

impl Prepared {
    /// A run of `system` from its initial state without a scenario file: every output recorded,
    /// one plot panel per output. For tests and for programs that build systems themselves.
    pub fn new(name: &str, system: Box<dyn System>, inputs: Inputs, settings: Settings) -> Prepared {
        let mut x0 = vec![0.0; system.n_states()];
        system.initial_state(&mut x0);
        let units = system.output_units();
        let signals: Vec<Signal> = system
            .output_names()
            .into_iter()
            .enumerate()
            .map(|(k, n)| Signal {
                name: n,
                unit: units.get(k).cloned().unwrap_or_default(),
                source: SignalSource::Output(k),
                base: None,
            })
            .collect();
        let plots = signals
            .iter()
            .enumerate()
            .map(|(k, s)| PlotSpec { title: s.name.clone(), signals: vec![k], per_unit: false })
            .collect();
        let effective = ScenarioFile {
            name: Some(name.to_string()),
            system: system.name().to_string(),
            t_end: settings.t_end,
            ..Default::default()
        };
        Prepared {
            name: name.to_string(),
            description: String::new(),
            system_spec: system.name().to_string(),
            system_path: None,
            system,
            inputs,
            x0,
            settings,
            signals,
            plots,
            profiles: Vec::new(),
            psds: Vec::new(),
            effective,
            source: Source {
                origin: name.to_string(),
                base_dir: PathBuf::from("."),
                stem: name.to_string(),
                text: String::new(),
            },
            overrides: Overrides::default(),
        }
    }
}

/// A list of names for a message, shortened when long.
pub fn list_names<S: AsRef<str>>(names: &[S]) -> String {
    if names.is_empty() {
        return "(none)".to_string();
    }
    const MAX: usize = 24;
    let shown: Vec<&str> = names.iter().take(MAX).map(|s| s.as_ref()).collect();
    if names.len() > MAX {
        format!("{}, ... ({} in all)", shown.join(", "), names.len())
    } else {
        shown.join(", ")
    }
}

/// Splits `name` or `name[k]` into the name and the 1-based index.
pub fn parse_key(key: &str) -> Result<(String, Option<usize>), String> {
    let key = key.trim();
    match key.split_once('[') {
        None => {
            if key.is_empty() {
                Err("the name is empty".to_string())
            } else {
                Ok((key.to_string(), None))
            }
        }
        Some((name, rest)) => {
            let k = rest
                .strip_suffix(']')
                .and_then(|k| k.trim().parse::<usize>().ok())
                .filter(|&k| k >= 1)
                .ok_or_else(|| {
                format!("`{key}` is not a name or an element like `{}[3]` (indices start at 1)", name.trim())
            })?;
            Ok((name.trim().to_string(), Some(k)))
        }
    }
}

fn value_text(v: &toml::Value) -> String {
    let s = v.to_string();
    if s.len() > 80 {
        format!(
            "{}...",
            &s[..s.char_indices().take_while(|(i, _)| *i < 77).last().map_or(0, |(i, c)| i + c.len_utf8())]
        )
    } else {
        s
    }
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// Turns an `[inputs]` value into a schedule.
pub fn schedule_of(v: &toml::Value) -> Result<Schedule, String> {
    const FORM: &str =
        "expected a number or a list of [time, value] points like [[0.0, 0.0], [20.0, 0.0], [20.0, 77000.0]]";
    if let Some(x) = number(v) {
        return Schedule::constant(x);
    }
    let toml::Value::Array(items) = v else {
        return Err(FORM.to_string());
    };
    let mut points = Vec::with_capacity(items.len());
    for (k, item) in items.iter().enumerate() {
        let pair = match item {
            toml::Value::Array(p) if p.len() == 2 => (number(&p[0]), number(&p[1])),
            _ => (None, None),
        };
        match pair {
            (Some(t), Some(x)) => points.push((t, x)),
            _ => {
                return Err(format!(
                    "point {} `{}` is not a [time, value] pair of numbers; {FORM}",
                    k + 1,
                    value_text(item)
                ))
            }
        }
    }
    Schedule::from_points(points)
}

/// The schedule as a TOML value.
pub fn schedule_value(s: &Schedule) -> toml::Value {
    match s {
        Schedule::Constant(v) => toml::Value::Float(*v),
        Schedule::Points(p) => toml::Value::Array(
            p.iter()
                .map(|(t, v)| toml::Value::Array(vec![toml::Value::Float(*t), toml::Value::Float(*v)]))
                .collect(),
        ),
    }
}

fn positive(origin: &str, key: &str, v: f64) -> Result<f64, String> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{origin}: {key} = {v}: must be a positive number of seconds"))
    }
}

/// Where a `--set NAME=VALUE` goes.
enum SetTarget {
    Param,
    Input,
    State,
}

/// Merges the overrides into the scenario, deciding for each `--set` whether it names a parameter,
/// an input or a state of `sys`. Returns the parameter keys that came from `--set`, with the
/// argument as given, so that a later error can name the argument rather than the file.
fn merge_overrides(
    file: &mut ScenarioFile,
    ov: &Overrides,
    sys: &dyn System,
) -> Result<BTreeMap<String, String>, String> {
    let mut from_cli = BTreeMap::new();
    if let Some(t) = ov.t_end {
        file.t_end = t;
    }
    if let Some(m) = &ov.method {
        let method = MethodName::parse(m).map_err(|e| format!("--method {m}: {e}"))?;
        // A fixed step belongs to the file's method: `--method rk4` on a Verlet scenario takes
        // RK4's default step (the thesis' 1e-5 s), not Verlet's.
        if file.integrator.method.unwrap_or_default() != method {
            file.integrator.step = None;
        }
        file.integrator.method = Some(method);
    }
    let params: Vec<String> = sys.params().into_iter().map(|p| p.name).collect();
    let inputs = sys.input_names();
    let states = sys.state_names();
    let state_bases: Vec<&str> = states.iter().map(|s| s.split('[').next().unwrap_or(s)).collect();
    for text in &ov.sets {
        let (lhs, rhs) = text.split_once('=').ok_or_else(|| {
            format!("--set `{text}`: expected NAME=VALUE, for example `J=40` or `x[3]=0.1`")
        })?;
        let value: f64 = rhs
            .trim()
            .parse()
            .map_err(|_| format!("--set `{text}`: the value `{}` is not a number", rhs.trim()))?;
        let (name, _) = parse_key(lhs).map_err(|e| format!("--set `{text}`: {e}"))?;
        let target = if params.contains(&name) {
            SetTarget::Param
        } else if inputs.contains(&name) {
            SetTarget::Input
        } else if state_bases.contains(&name.as_str()) {
            SetTarget::State
        } else if params.is_empty() {
            // The system does not list its parameters: let set_param decide.
            SetTarget::Param
        } else {
            return Err(format!(
                "--set `{text}`: `{}` has no parameter, input or state named `{name}`; its parameters are: {}; its inputs are: {}",
                sys.name(),
                list_names(&params),
                list_names(&inputs)
            ));
        };
        let key = lhs.trim().to_string();
        match target {
            SetTarget::Param => {
                from_cli.insert(key.clone(), text.clone());
                file.params.insert(key, value);
            }
            SetTarget::Input => {
                if key != name {
                    return Err(format!("--set `{text}`: the input `{name}` is not an array"));
                }
                file.inputs.insert(key, toml::Value::Float(value));
            }
            SetTarget::State => {
                file.initial.insert(key, value);
            }
        }
    }
    Ok(from_cli)
}

/// Opens the system of a parsed scenario, applies the overrides and checks every name and value.
/// Nothing is written and nothing is run.
pub fn prepare(file: ScenarioFile, source: Source, overrides: Overrides) -> Result<Prepared, String> {
    let origin = source.origin.clone();
    let mut file = file;
    let mut sys = system::open(&file.system, &source.base_dir)
        .map_err(|e| format!("{origin}: system = \"{}\": {e}", file.system))?;
    let from_cli = merge_overrides(&mut file, &overrides, &*sys)?;
    let where_param = |key: &str, value: f64| match from_cli.get(key) {
        Some(text) => format!("--set `{text}`"),
        None => format!("{origin}: [params] \"{key}\" = {value}"),
    };
    let name = file.name.clone().unwrap_or_else(|| source.stem.clone());
    if name.is_empty() || name.contains(['/', '\\']) || name == "." || name == ".." {
        return Err(format!("{origin}: name = \"{name}\": a scenario name must be non-empty and contain no `/`, since it names the result folder"));
    }
    if !(file.t_end.is_finite() && file.t_end > 0.0) {
        return Err(format!("{origin}: t_end = {}: must be a positive number of seconds", file.t_end));
    }

    // Parameters: sizes first, so that elements of resized arrays can be set.
    let descs = sys.params();
    let param_names: Vec<String> = descs.iter().map(|p| p.name.clone()).collect();
    let mut sets = Vec::new();
    for (key, &value) in &file.params {
        let (pname, index) = parse_key(key).map_err(|e| format!("{}: {e}", where_param(key, value)))?;
        if !descs.is_empty() && !param_names.contains(&pname) {
            return Err(format!(
                "{}: `{}` has no parameter `{pname}`; its parameters are: {}",
                where_param(key, value),
                sys.name(),
                list_names(&param_names)
            ));
        }
        if !value.is_finite() {
            return Err(format!("{}: the value must be finite", where_param(key, value)));
        }
        let is_size = descs.iter().any(|p| p.name == pname && p.is_size);
        sets.push((is_size, key.clone(), pname, index, value));
    }
    sets.sort_by_key(|s| !s.0);
    for (_, key, pname, index, value) in &sets {
        if let Err(e) = sys.set_param(pname, *index, *value) {
            let also = if from_cli.contains_key(key) {
                format!(
                    "; its inputs are: {}; its states are: {}",
                    list_names(&sys.input_names()),
                    list_names(&sys.state_names())
                )
            } else {
                String::new()
            };
            return Err(format!("{}: {e}{also}", where_param(key, *value)));
        }
    }
    sys.validate().map_err(|e| format!("{origin}: [params]: the parameters are inconsistent: {e}"))?;

    // Inputs: every input at its default unless the scenario gives a schedule.
    let input_names = sys.input_names();
    let mut schedules: Vec<Schedule> = sys.input_defaults().into_iter().map(Schedule::Constant).collect();
    for (key, v) in &file.inputs {
        let Some(k) = input_names.iter().position(|n| n == key) else {
            return Err(format!(
                "{origin}: [inputs] {key} = {}: `{}` has no input `{key}`; its inputs are: {}",
                value_text(v),
                sys.name(),
                list_names(&input_names)
            ));
        };
        schedules[k] =
            schedule_of(v).map_err(|e| format!("{origin}: [inputs] {key} = {}: {e}", value_text(v)))?;
    }
    let inputs = Inputs::new(schedules);

    // The initial state, with overrides.
    let n = sys.n_states();
    let state_names = sys.state_names();
    let mut x0 = vec![0.0; n];
    sys.initial_state(&mut x0);
    // By name: a stored state of the conveyor sets all of its 5211 states.
    let state_index: BTreeMap<&str, usize> =
        state_names.iter().enumerate().map(|(k, s)| (s.as_str(), k)).collect();
    for (key, &value) in &file.initial {
        let k = state_index.get(key.trim()).copied().ok_or_else(|| {
            let hint = if state_names.iter().any(|s| s.starts_with(&format!("{}[", key.trim()))) {
                format!("`{key}` is an array; give an element like `{key}[1]`")
            } else {
                format!("`{}` has no state `{key}`; its states are: {}", sys.name(), list_names(&state_names))
            };
            format!("{origin}: [initial] \"{key}\" = {value}: {hint}")
        })?;
        if !value.is_finite() {
            return Err(format!("{origin}: [initial] \"{key}\" = {value}: the value must be finite"));
        }
        x0[k] = value;
    }

    // The integrator.
    let ig = &file.integrator;
    for (key, v) in [
        ("step", ig.step),
        ("max_step", ig.max_step),
        ("initial_step", ig.initial_step),
        ("event_tol", ig.event_tol),
    ] {
        if let Some(v) = v {
            positive(&origin, &format!("[integrator] {key}"), v)?;
        }
    }
    if let Some(r) = ig.rtol {
        if !(r.is_finite() && r > 0.0) {
            return Err(format!("{origin}: [integrator] rtol = {r}: must be a positive number"));
        }
    }
    if let Some(a) = ig.atol {
        if !(a.is_finite() && a >= 0.0) {
            return Err(format!("{origin}: [integrator] atol = {a}: must be zero or a positive number"));
        }
    }
    let method = match ig.method.unwrap_or_default() {
        MethodName::Rk4 => Method::Rk4 { step: ig.step.unwrap_or(DEFAULT_RK4_STEP) },
        MethodName::Verlet => Method::Verlet { step: ig.step.unwrap_or(DEFAULT_VERLET_STEP) },
        MethodName::Adaptive | MethodName::Rodas => {
            let d = Adaptive::default();
            let a = Adaptive {
                rtol: ig.rtol.unwrap_or(d.rtol),
                atol: ig.atol.unwrap_or(d.atol),
                max_step: ig.max_step.unwrap_or(d.max_step),
                initial_step: ig.initial_step,
            };
            if ig.method == Some(MethodName::Rodas) {
                Method::Rodas(a)
            } else {
                Method::Adaptive(a)
            }
        }
    };
    if let Method::Rk4 { step } | Method::Verlet { step } = method {
        if step > file.t_end {
            return Err(format!(
                "{origin}: [integrator] step = {step}: the step is longer than t_end = {}",
                file.t_end
            ));
        }
        if file.t_end / step > 1e10 {
            return Err(format!(
                "{origin}: [integrator] step = {step}: t_end / step = {:e} steps is too many",
                file.t_end / step
            ));
        }
    }
    let interval = match file.record.interval {
        Some(v) => positive(&origin, "[record] interval", v)?,
        None => file.t_end / 1000.0,
    };
    if file.t_end / interval > MAX_SAMPLES {
        return Err(format!(
            "{origin}: [record] interval = {interval}: that records {:e} samples, more than {MAX_SAMPLES:e}; choose a longer interval",
            file.t_end / interval
        ));
    }
    let settings = Settings {
        method,
        t_start: 0.0,
        t_end: file.t_end,
        record_interval: interval,
        event_tol: ig.event_tol.unwrap_or(DEFAULT_EVENT_TOL),
    };
    settings.check().map_err(|e| format!("{origin}: {e}"))?;

    // Recorded signals.
    let out_names = sys.output_names();
    let out_units = sys.output_units();
    let state_units = sys.state_units();
    let input_units = sys.input_units();
    let mut signals: Vec<Signal> = Vec::new();
    let add = |signals: &mut Vec<Signal>, key: &str, s: Signal| -> Result<(), String> {
        if signals.iter().any(|o| o.name == s.name) {
            return Err(format!("{origin}: [record] {key}: `{}` is recorded twice", s.name));
        }
        signals.push(s);
        Ok(())
    };
    match &file.record.outputs {
        None => {
            for (k, name) in out_names.iter().enumerate() {
                let unit = out_units.get(k).cloned().unwrap_or_default();
                add(
                    &mut signals,
                    "outputs",
                    Signal { name: name.clone(), unit, source: SignalSource::Output(k), base: None },
                )?;
            }
        }
        Some(list) => {
            for name in list {
                let k = out_names.iter().position(|o| o == name).ok_or_else(|| {
                    format!(
                        "{origin}: [record] outputs = [.. \"{name}\" ..]: `{}` has no output `{name}`; its outputs are: {}",
                        sys.name(),
                        list_names(&out_names)
                    )
                })?;
                let unit = out_units.get(k).cloned().unwrap_or_default();
                add(
                    &mut signals,
                    "outputs",
                    Signal { name: name.clone(), unit, source: SignalSource::Output(k), base: None },
                )?;
            }
        }
    }
    for name in &file.record.states {
        let k = state_names.iter().position(|o| o == name).ok_or_else(|| {
            format!(
                "{origin}: [record] states = [.. \"{name}\" ..]: `{}` has no state `{name}`; its states are: {}",
                sys.name(),
                list_names(&state_names)
            )
        })?;
        let unit = state_units.get(k).cloned().unwrap_or_default();
        add(
            &mut signals,
            "states",
            Signal { name: name.clone(), unit, source: SignalSource::State(k), base: None },
        )?;
    }
    for name in &file.record.inputs {
        let k = input_names.iter().position(|o| o == name).ok_or_else(|| {
            format!(
                "{origin}: [record] inputs = [.. \"{name}\" ..]: `{}` has no input `{name}`; its inputs are: {}",
                sys.name(),
                list_names(&input_names)
            )
        })?;
        let unit = input_units.get(k).cloned().unwrap_or_default();
        add(
            &mut signals,
            "inputs",
            Signal { name: name.clone(), unit, source: SignalSource::Input(k), base: None },
        )?;
    }
    let recorded: Vec<String> = signals.iter().map(|s| s.name.clone()).collect();
    for (key, &base) in &file.per_unit {
        let Some(s) = signals.iter_mut().find(|s| &s.name == key) else {
            return Err(format!(
                "{origin}: [per_unit] {key} = {base}: `{key}` is not a recorded signal; the recorded signals are: {}",
                list_names(&recorded)
            ));
        };
        if !(base.is_finite() && base != 0.0) {
            return Err(format!(
                "{origin}: [per_unit] {key} = {base}: a base must be a finite, non-zero number"
            ));
        }
        s.base = Some(base);
    }

    // Plot panels.
    let mut plots = Vec::new();
    if file.plots.is_empty() {
        for (k, s) in signals.iter().enumerate() {
            plots.push(PlotSpec { title: s.name.clone(), signals: vec![k], per_unit: false });
        }
    }
    for (p, panel) in file.plots.iter().enumerate() {
        let what = format!(
            "[[plot]] #{}{}",
            p + 1,
            panel.title.as_ref().map(|t| format!(" \"{t}\"")).unwrap_or_default()
        );
        if panel.signals.is_empty() {
            return Err(format!("{origin}: {what}: signals = []: a panel needs at least one signal"));
        }
        let mut idx = Vec::new();
        for name in &panel.signals {
            let k = signals.iter().position(|s| &s.name == name).ok_or_else(|| {
                format!(
                    "{origin}: {what}: signals = [.. \"{name}\" ..]: `{name}` is not a recorded signal; the recorded signals are: {}",
                    list_names(&recorded)
                )
            })?;
            if panel.per_unit && signals[k].base.is_none() {
                return Err(format!(
                    "{origin}: {what}: per_unit = true, but `{name}` has no base; give it one in [per_unit]"
                ));
            }
            idx.push(k);
        }
        let title = panel.title.clone().unwrap_or_else(|| panel.signals.join(", "));
        plots.push(PlotSpec { title, signals: idx, per_unit: panel.per_unit });
    }

    let profiles = check_profiles(&file, &origin, &*sys, overrides.t_end.is_some())?;
    let psds = check_psds(&file, &origin, &signals, &recorded, overrides.t_end.is_some())?;

    let system_path = if system::is_model_path(&file.system) {
        let p = Path::new(&file.system);
        let p = if p.is_absolute() { p.to_path_buf() } else { source.base_dir.join(p) };
        Some(std::fs::canonicalize(&p).unwrap_or(p))
    } else {
        None
    };
    Ok(Prepared {
        name,
        description: file.description.clone(),
        system_spec: file.system.clone(),
        system_path,
        system: sys,
        inputs,
        x0,
        settings,
        signals,
        plots,
        profiles,
        psds,
        effective: file,
        source,
        overrides,
    })
}

/// Checks the `[[psd]]` tables against the recorded signals and the run's time span.
///
/// With `--t-end` shortening the run, a spectrum whose window lies beyond the new end is left out
/// (with a note on stderr) rather than refused: a short trial run of a scenario should not fail.
fn check_psds(
    file: &ScenarioFile,
    origin: &str,
    signals: &[Signal],
    recorded: &[String],
    t_end_overridden: bool,
) -> Result<Vec<PsdSpec>, String> {
    let mut out: Vec<PsdSpec> = Vec::new();
    for (p, pf) in file.psds.iter().enumerate() {
        let what = format!("{origin}: [[psd]] #{} \"{}\"", p + 1, pf.signal);
        if t_end_overridden && [pf.from, pf.to].iter().flatten().any(|&v| v.is_finite() && v > file.t_end) {
            eprintln!("note: {what} is left out: its window ends after --t-end {}", file.t_end);
            continue;
        }
        let signal = signals.iter().position(|s| s.name == pf.signal).ok_or_else(|| {
            format!(
                "{what}: signal = \"{}\": not a recorded signal; the recorded signals are: {}",
                pf.signal,
                list_names(recorded)
            )
        })?;
        if out.iter().any(|o| o.signal == signal) {
            return Err(format!("{what}: signal = \"{}\": two [[psd]] tables analyse this signal; their results would share a folder", pf.signal));
        }
        for (key, v) in [("from", pf.from), ("to", pf.to)] {
            if let Some(v) = v {
                if !(v.is_finite() && (0.0..=file.t_end).contains(&v)) {
                    return Err(format!(
                        "{what}: {key} = {v}: must be a time in s from 0 to t_end = {}",
                        file.t_end
                    ));
                }
            }
        }
        if let (Some(a), Some(b)) = (pf.from, pf.to) {
            if a >= b {
                return Err(format!("{what}: from = {a}, to = {b}: the window must end after it starts"));
            }
        }
        for (key, v) in [("segment", pf.segment), ("polygon", pf.polygon), ("max_freq", pf.max_freq)] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(format!("{what}: {key} = {v}: must be a positive number"));
                }
            }
        }
        let mut options = crate::psd::PsdOptions::new(PathBuf::new(), &pf.signal);
        options.from = pf.from;
        options.to = pf.to;
        options.segment = pf.segment;
        options.mark_modes = pf.mark_modes;
        if let Some(v) = pf.polygon {
            options.polygon_hz = v;
        }
        if let Some(v) = pf.max_freq {
            options.max_freq = v;
        }
        out.push(PsdSpec { signal, options });
    }
    Ok(out)
}

/// Checks the `[[profile]]` tables against the system's indexed outputs. With `--t-end` shortening
/// the run, a profile that would start after the new end is left out (with a note), as a spectrum is.
fn check_profiles(
    file: &ScenarioFile,
    origin: &str,
    sys: &dyn System,
    t_end_overridden: bool,
) -> Result<Vec<ProfileSpec>, String> {
    let names = sys.array_output_names();
    let units = sys.array_output_units();
    let sizes = sys.array_output_sizes();
    let mut out: Vec<ProfileSpec> = Vec::new();
    for (p, pf) in file.profiles.iter().enumerate() {
        let name = pf.name.clone().unwrap_or_else(|| pf.value.clone());
        let what = format!("{origin}: [[profile]] #{} \"{name}\"", p + 1);
        let find = |key: &str, v: &str| -> Result<usize, String> {
            names.iter().position(|n| n == v).ok_or_else(|| {
                let scalar = if sys.output_names().iter().any(|o| o == v) {
                    format!(" (`{v}` is a scalar output; a profile needs an indexed output, `output {v}[i]` in a loop)")
                } else {
                    String::new()
                };
                format!(
                    "{what}: {key} = \"{v}\": `{}` has no indexed output `{v}`{scalar}; its indexed outputs are: {}",
                    sys.name(),
                    list_names(&names)
                )
            })
        };
        if name.is_empty()
            || !name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
            || name.starts_with('.')
        {
            return Err(format!("{what}: name = \"{name}\": a profile name is a file name of letters, digits, `_`, `-` and `.`"));
        }
        if out.iter().any(|o| o.name == name) {
            return Err(format!("{what}: name = \"{name}\": two profiles have this name; give one a `name`"));
        }
        let value = find("value", &pf.value)?;
        let position = find("position", &pf.position)?;
        if sizes[value] != sizes[position] {
            return Err(format!(
                "{what}: position = \"{}\": it has {} elements, but value = \"{}\" has {}; they must be indexed alike",
                pf.position, sizes[position], pf.value, sizes[value]
            ));
        }
        if !(pf.length.is_finite() && pf.length > 0.0) {
            return Err(format!(
                "{what}: length = {}: must be a positive number (positions range over [0, length))",
                pf.length
            ));
        }
        if pf.bins < 1 || pf.bins > MAX_BINS {
            return Err(format!("{what}: bins = {}: must be a whole number from 1 to {MAX_BINS}", pf.bins));
        }
        if let Some(b) = pf.base {
            if !(b.is_finite() && b != 0.0) {
                return Err(format!("{what}: base = {b}: a base must be a finite, non-zero number"));
            }
        }
        let from = pf.from.unwrap_or(0.0);
        if !(from.is_finite() && from >= 0.0) {
            return Err(format!("{what}: from = {from}: must be a time of zero or more seconds"));
        }
        if from > file.t_end && t_end_overridden {
            eprintln!("note: {what} is left out: it starts at {from} s, after --t-end {}", file.t_end);
            continue;
        }
        if from > file.t_end {
            return Err(format!(
                "{what}: from = {from}: the run ends at t_end = {}, so nothing would be recorded",
                file.t_end
            ));
        }
        for &m in &pf.marks {
            if !(m.is_finite() && (0.0..=pf.length).contains(&m)) {
                return Err(format!(
                    "{what}: marks = [.. {m} ..]: a mark must be a position in [0, length = {}]",
                    pf.length
                ));
            }
        }
        if !pf.mark_labels.is_empty() && pf.mark_labels.len() != pf.marks.len() {
            return Err(format!(
                "{what}: mark_labels: {} labels for {} marks; give one label per mark or none",
                pf.mark_labels.len(),
                pf.marks.len()
            ));
        }
        let marks = pf
            .marks
            .iter()
            .enumerate()
            .map(|(k, &m)| (m, pf.mark_labels.get(k).cloned().unwrap_or_else(|| crate::plot::format_tick(m))))
            .collect();
        let title = pf.title.clone().unwrap_or_else(|| format!("largest {} along {}", pf.value, pf.position));
        out.push(ProfileSpec {
            name,
            title,
            value,
            position,
            value_name: pf.value.clone(),
            position_name: pf.position.clone(),
            value_unit: units.get(value).cloned().unwrap_or_default(),
            position_unit: units.get(position).cloned().unwrap_or_default(),
            size: sizes[value],
            length: pf.length,
            bins: pf.bins as usize,
            base: pf.base,
            from,
            marks,
        });
    }
    Ok(out)
}

/// The folder of the built-in scenarios: `scenarios/` of the workspace this binary was built from,
/// or `./scenarios` when that is gone.
pub fn builtin_dir() -> PathBuf {
    let baked = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    if baked.is_dir() {
        baked
    } else {
        PathBuf::from("scenarios")
    }
}

/// The scenario file for `name_or_path`: a path when it ends in `.toml` or contains `/`, otherwise
/// `NAME.toml` in the built-in folder.
pub fn find(name_or_path: &str) -> Result<PathBuf, String> {
    if name_or_path.ends_with(".toml") || name_or_path.contains('/') || name_or_path.contains('\\') {
        let p = PathBuf::from(name_or_path);
        if p.is_file() {
            return Ok(p);
        }
        return Err(format!("the scenario file `{name_or_path}` does not exist"));
    }
    let dir = builtin_dir();
    let p = dir.join(format!("{name_or_path}.toml"));
    if p.is_file() {
        return Ok(p);
    }
    let names: Vec<String> = builtin().into_iter().map(|b| b.name).collect();
    Err(format!(
        "there is no built-in scenario `{name_or_path}` in {}; the built-in scenarios are: {} (or give a path to a .toml file)",
        dir.display(),
        list_names(&names)
    ))
}

/// A built-in scenario for `afc run --list`.
#[derive(Clone, Debug, PartialEq)]
pub struct Builtin {
    /// The file stem, which `afc run NAME` takes.
    pub name: String,
    pub description: String,
    pub path: PathBuf,
    /// Set when the file does not parse.
    pub error: Option<String>,
}

/// The scenarios in [`builtin_dir`], sorted by name.
pub fn builtin() -> Vec<Builtin> {
    let dir = builtin_dir();
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                .collect()
        })
        .unwrap_or_default();
    paths.sort();
    paths
        .into_iter()
        .map(|path| {
            let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            match load(&path) {
                Ok((f, _)) => Builtin { name, description: f.description, path, error: None },
                Err(e) => Builtin { name, description: String::new(), path, error: Some(e) },
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_example() {
        let text = r#"
name = "fc_bench_startup"
description = "start-up"
system = "fc_bench"
t_end = 30.0
[params]
"gb.eta_gb" = 0.95
"m[3]" = 2
[inputs]
V = 3300
T_load = [[0.0, 0.0], [20.0, 0.0], [20.0, 77000.0]]
[integrator]
method = "rk4"
step = 1e-5
[record]
interval = 1e-3
outputs = ["T_e", "i_s"]
[per_unit]
T_e = 5122.0
[[plot]]
title = "Motor torque"
signals = ["T_e"]
per_unit = true
"#;
        let f = parse(text, "x.toml").unwrap();
        assert_eq!(f.system, "fc_bench");
        assert_eq!(f.params["m[3]"], 2.0);
        assert_eq!(schedule_of(&f.inputs["V"]).unwrap(), Schedule::Constant(3300.0));
        assert_eq!(
            schedule_of(&f.inputs["T_load"]).unwrap(),
            Schedule::Points(vec![(0.0, 0.0), (20.0, 0.0), (20.0, 77000.0)])
        );
        assert_eq!(f.integrator.method, Some(MethodName::Rk4));
        assert_eq!(f.plots.len(), 1);
        assert!(f.plots[0].per_unit);
        // The file survives a round trip through the serializer.
        let again = parse(&toml::to_string(&f).unwrap(), "y.toml").unwrap();
        assert_eq!(again, f);
    }

    #[test]
    fn unknown_keys_are_named_with_the_valid_ones() {
        let e = parse("system = \"a\"\nt_end = 1\nt_stop = 2\n", "s.toml").unwrap_err();
        assert!(e.starts_with("s.toml: "), "{e}");
        assert!(e.contains("t_stop") && e.contains("t_end") && e.contains("integrator"), "{e}");
        let e = parse("system = \"a\"\nt_end = 1\n[integrator]\nmethd = \"rk4\"\n", "s.toml").unwrap_err();
        assert!(e.contains("methd") && e.contains("method"), "{e}");
        let e = parse("system = \"a\"\nt_end = 1\n[integrator]\nmethod = \"euler\"\n", "s.toml").unwrap_err();
        assert!(e.contains("euler") && e.contains("rk4") && e.contains("adaptive"), "{e}");
    }

    #[test]
    fn bad_schedules_say_why() {
        let v: toml::Value = toml::from_str::<toml::Table>("a = [[0, 1], [2]]").unwrap()["a"].clone();
        assert!(schedule_of(&v).unwrap_err().contains("point 2 `[2]`"));
        let v: toml::Value = toml::from_str::<toml::Table>("a = [[1, 1], [0, 2]]").unwrap()["a"].clone();
        assert!(schedule_of(&v).unwrap_err().contains("must not decrease"));
        let v: toml::Value = toml::from_str::<toml::Table>("a = \"x\"").unwrap()["a"].clone();
        assert!(schedule_of(&v).unwrap_err().contains("expected a number"));
    }

    #[test]
    fn keys_with_indices() {
        assert_eq!(parse_key("x[3]").unwrap(), ("x".to_string(), Some(3)));
        assert_eq!(parse_key("gb.eta").unwrap(), ("gb.eta".to_string(), None));
        assert!(parse_key("x[0]").is_err());
        assert!(parse_key("x[a]").is_err());
    }
}
