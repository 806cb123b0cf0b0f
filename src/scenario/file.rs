//! A scenario file as written: its tables, read from TOML with unknown keys rejected.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::ScenarioError;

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
    /// Headline metrics: a statistic of a recorded signal over a time window, or of a profile.
    #[serde(default, rename = "metric", skip_serializing_if = "Vec::is_empty")]
    pub metrics: Vec<MetricFile>,
    /// Whole arrays (an indexed output or an array state) at chosen times or at an interval.
    #[serde(default, rename = "array", skip_serializing_if = "Vec::is_empty")]
    pub arrays: Vec<ArrayFile>,
    /// Element parameters set on a group of chain elements chosen by position along the chain.
    #[serde(default, rename = "group", skip_serializing_if = "Vec::is_empty")]
    pub groups: Vec<GroupFile>,
}

/// One `[[array]]` table: every element of an indexed output or an array state, recorded at
/// `times` or every `interval` into `arrays/NAME.csv`.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ArrayFile {
    /// The file name stem; defaults to `value`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// An indexed output (`chain.T_link`) or an array state (`chain.v`).
    pub value: String,
    /// Times in s to record at; give this or `interval`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub times: Option<Vec<f64>>,
    /// Seconds between recorded rows, from `from` to `to`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interval: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<f64>,
    /// A `[[profile]]` of the same value: the value along its positions is plotted at each time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<String>,
}

/// One `[[group]]` table: the elements of a chain found by their position, on which an element
/// parameter (`chain.jam`, `chain.blk`) is set; the alternative to listing `"chain.jam[780]" = 1`.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GroupFile {
    /// The array parameter with one value per element, e.g. `"chain.jam"`.
    pub param: String,
    /// The value set on the group's elements (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// The indexed output of the elements' positions, e.g. `"chain.X_link"`, evaluated at the
    /// initial state with the chain moved on by `travel`.
    pub position: String,
    /// The array state of the elements' displacements along the chain, e.g. `"chain.x"`; needed
    /// with `travel`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacement: Option<String>,
    /// How far the chain has moved (in the position's unit) at the time the group is meant to be at
    /// `at`: added to every element's displacement before the positions are evaluated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub travel: Option<f64>,
    /// The position of the group's front (its element nearest to this position; the rest follow
    /// it towards lower positions).
    pub at: f64,
    /// The number of elements in the group; give this or `length`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elements: Option<u64>,
    /// The group's length: every element with its position in `[at - length, at]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length: Option<f64>,
}

/// One `[[metric]]` table: the mean, RMS, largest or smallest value, or the time of the largest
/// value, of a recorded signal over a time window or of a `[[profile]]` over a range of positions
/// (`crate::analysis::metrics`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MetricFile {
    /// The metric's name in the table, `summary.json` and sweeps; defaults to `SIGNAL_STAT`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// A recorded signal; give this or `profile`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signal: Option<String>,
    /// The name of a `[[profile]]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<String>,
    pub stat: crate::analysis::metrics::Stat,
    /// `[from, to]`: seconds for a signal, positions for a profile; the whole run or length when
    /// absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window: Option<Vec<f64>>,
    /// In per unit of the signal's `[per_unit]` base or the profile's `base`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub per_unit: bool,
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
    /// The stiff Rosenbrock method (`crate::solve`'s `rodas`).
    Rodas,
    /// Velocity Verlet with a fixed step.
    Verlet,
}

impl MethodName {
    pub fn parse(text: &str) -> Result<MethodName, ScenarioError> {
        match text {
            "rk4" => Ok(MethodName::Rk4),
            "adaptive" => Ok(MethodName::Adaptive),
            "rodas" => Ok(MethodName::Rodas),
            "verlet" => Ok(MethodName::Verlet),
            _ => Err(ScenarioError::UnknownMethod(text.to_string())),
        }
    }

    /// The name as written in a scenario file and after `--method`.
    pub fn name(self) -> &'static str {
        match self {
            MethodName::Rk4 => "rk4",
            MethodName::Adaptive => "adaptive",
            MethodName::Rodas => "rodas",
            MethodName::Verlet => "verlet",
        }
    }

    /// Whether the method takes a fixed step (`step`) rather than tolerances (`rtol`, `atol`,
    /// `max_step`, `initial_step`).
    pub fn is_fixed_step(self) -> bool {
        matches!(self, MethodName::Rk4 | MethodName::Verlet)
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
    /// The most steps, accepted and rejected, of the adaptive and stiff methods.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<u64>,
    /// Precision of located event times in seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub event_tol: Option<f64>,
    /// `[integrator.nominal]`: the nominal magnitude of a state (`"mg.motor.w_m" = 157`) or of
    /// every element of a state array (`"chain.x" = 4e-4`); the absolute tolerance of those states
    /// is `atol` times it (adaptive and rodas).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub nominal: BTreeMap<String, f64>,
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
    /// `[from, to]` in s: the panel's own plot shows only this time window (a zoom).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window: Option<Vec<f64>>,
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
pub fn load(path: &Path) -> Result<(ScenarioFile, Source), ScenarioError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| ScenarioError::Read { path: path.to_path_buf(), source })?;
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
pub fn parse(text: &str, origin: &str) -> Result<ScenarioFile, ScenarioError> {
    toml::from_str(text).map_err(|e| ScenarioError::Toml {
        origin: origin.to_string(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// Command-line changes to a scenario.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    /// `NAME=VALUE` or `NAME[K]=VALUE`: a parameter, an input (held constant) or a state's initial
    /// value.
    pub sets: Vec<String>,
    pub t_end: Option<f64>,
    pub method: Option<String>,
    /// The fixed step of RK4 or Verlet (Verlet's largest: it takes the smaller of this and half its
    /// stability bound), in seconds, replacing the file's.
    pub step: Option<f64>,
}

impl Overrides {
    pub fn is_empty(&self) -> bool {
        self.sets.is_empty() && self.t_end.is_none() && self.method.is_none() && self.step.is_none()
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
        if let Some(h) = self.step {
            v.push(format!("--step {h}"));
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::inputs::schedule_of;
    use crate::solve::Schedule;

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
        let e = parse("system = \"a\"\nt_end = 1\nt_stop = 2\n", "s.toml").unwrap_err().to_string();
        assert!(e.starts_with("s.toml: "), "{e}");
        assert!(e.contains("t_stop") && e.contains("t_end") && e.contains("integrator"), "{e}");
        let e = parse("system = \"a\"\nt_end = 1\n[integrator]\nmethd = \"rk4\"\n", "s.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("methd") && e.contains("method"), "{e}");
        let e = parse("system = \"a\"\nt_end = 1\n[integrator]\nmethod = \"euler\"\n", "s.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("euler") && e.contains("rk4") && e.contains("adaptive"), "{e}");
    }
}
