//! `afc sweep`: a sensitivity study, many runs of one scenario with parameters changed, in parallel.
//!
//! A sweep file names a scenario and, per parameter, the values to try (thesis Table 7.3: tooth
//! stiffness and damping, chain stiffness and damping, turbine inertia, CST time constant). `mode =
//! "grid"` runs every combination (three parameters at three values: 27 runs), `mode = "each"` varies
//! one parameter at a time with the others at the scenario's values. The runs are independent, so
//! they go to a rayon pool, one run per core (`jobs`). Each run is an ordinary result folder under
//! `runs/`; `sweep.csv` has one row per run with its parameter values and, per metric signal, its
//! largest value, when it occurred, and its final value, and per metric of the scenario's
//! `[[metric]]` tables, its value; `summary.json` adds the wall times.
//! The whole sweep folder is written atomically, like a single run's.
//!
//! Every combination is prepared (checked) before any run starts, so a bad name or value stops the
//! sweep at once with the message of the run that would have failed.

mod error;
pub mod timestep;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde::Deserialize;
use serde_json::json;

use crate::output;
use crate::run::{self, ProgressMode};
use crate::scenario::{self, Overrides, ScenarioError};

pub use error::SweepError;

/// A sweep file as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// Defaults to the file stem.
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub description: String,
    /// A built-in scenario name or a scenario file path relative to the sweep file.
    pub scenario: String,
    /// `grid` (every combination) or `each` (one parameter at a time).
    #[serde(default)]
    pub mode: Mode,
    /// Per parameter (or input held constant), the values to run.
    pub values: BTreeMap<String, Vec<f64>>,
    /// Recorded signals summarised per run in sweep.csv (largest value, its time, final value), or
    /// the names of the scenario's `[[metric]]` tables (their value).
    pub metrics: Vec<String>,
    /// Fixed overrides for every run, as `afc run --set`.
    #[serde(default)]
    pub set: Vec<String>,
    #[serde(default)]
    pub t_end: Option<f64>,
    #[serde(default)]
    pub method: Option<String>,
    /// The fixed step of rk4 or verlet for every run, as `afc run --step`.
    #[serde(default)]
    pub step: Option<f64>,
    /// Runs at once, at least 1; absent, every core. See [`worker_count`] for the cap.
    #[serde(default)]
    pub jobs: Option<usize>,
    /// Each case (a combination of `values`) run several times a hair apart: an ensemble per case.
    #[serde(default)]
    pub replicates: Option<Replicates>,
}

/// `[replicates]`: every case run `count` times, run `j` (from 0) with the parameter `scale`
/// multiplied by `1 + j step`, so that run 0 is the case itself. For a result whose single run
/// scatters by more than the effect studied (the CST jam's peak moves by per cents when the chain
/// damping moves by 1e-9 of itself: docs/scenarios.md, "The CST jam's path dependence"), the mean
/// over a case's runs is its value and their spread says how far that mean can be trusted.
#[derive(Clone, Debug, Deserialize, PartialEq, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Replicates {
    /// The parameter moved a hair, as `set` names it: `chain.c`.
    pub scale: String,
    /// Runs per case, at least 2.
    pub count: usize,
    /// The relative change from one run to the next.
    pub step: f64,
}

/// Checks `[replicates]` alone: at least two runs, a small nonzero step, one parameter's name.
pub fn check_replicates(rep: &Replicates) -> Result<(), String> {
    if rep.count < 2 {
        return Err(format!("count = {}: an ensemble needs at least 2 runs per case", rep.count));
    }
    if !(rep.step.is_finite() && rep.step != 0.0 && (rep.step * (rep.count - 1) as f64).abs() < 1.0) {
        return Err(format!(
            "step = {}: give a relative change, nonzero and small enough that 1 + (count - 1) step stays positive, like 1e-9",
            rep.step
        ));
    }
    let scale = rep.scale.trim();
    if scale.is_empty() || scale.contains(['=', '*', '&']) {
        return Err(format!("scale = \"{}\": name one parameter, like \"chain.c\"", rep.scale));
    }
    Ok(())
}

impl Replicates {
    /// The `--set` of run `j` of a case: `NAME*=FACTOR`, none for run 0.
    pub fn set_of(&self, j: usize) -> Option<String> {
        (j > 0).then(|| format!("{}*={}", self.scale, format_value(1.0 + j as f64 * self.step)))
    }
}

#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    #[default]
    Grid,
    Each,
}

/// One run of a sweep: the parameter values it changes, in the sweep file's (sorted) key order.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    pub values: Vec<(String, f64)>,
    /// Which of its case's `[replicates]` runs this is (0: the case itself, and every run of a
    /// sweep without replicates).
    pub replicate: usize,
}

/// The runs a sweep file asks for, in a deterministic order (the last key varies fastest; a
/// case's replicates follow each other).
pub fn runs_of(file: &SweepFile) -> Vec<RunSpec> {
    let cases = cases_of(file);
    match &file.replicates {
        None => cases,
        Some(rep) => cases
            .iter()
            .flat_map(|c| (0..rep.count).map(move |j| RunSpec { values: c.values.clone(), replicate: j }))
            .collect(),
    }
}

/// The combinations of `values` a sweep file asks for, each once.
fn cases_of(file: &SweepFile) -> Vec<RunSpec> {
    let keys: Vec<(&String, &Vec<f64>)> = file.values.iter().collect();
    match file.mode {
        Mode::Grid => {
            let mut out = vec![RunSpec { values: Vec::new(), replicate: 0 }];
            for (name, vals) in &keys {
                let mut next = Vec::with_capacity(out.len() * vals.len());
                for r in &out {
                    for v in vals.iter() {
                        let mut values = r.values.clone();
                        values.push(((*name).clone(), *v));
                        next.push(RunSpec { values, replicate: 0 });
                    }
                }
                out = next;
            }
            out
        }
        Mode::Each => keys
            .iter()
            .flat_map(|(name, vals)| {
                vals.iter().map(move |v| RunSpec { values: vec![((*name).clone(), *v)], replicate: 0 })
            })
            .collect(),
    }
}

fn format_value(v: f64) -> String {
    format!("{v:?}")
}

/// Reads and checks a sweep file.
pub fn load(path: &Path) -> Result<SweepFile, SweepError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| SweepError::Read { path: path.to_path_buf(), source })?;
    parse(&text, &path.display().to_string())
}

/// Parses and checks sweep text; `origin` names the file in messages. The scenario and the names
/// are checked later, by [`check_runs`].
pub fn parse(text: &str, origin: &str) -> Result<SweepFile, SweepError> {
    let file: SweepFile = toml::from_str(text).map_err(|e| SweepError::Toml {
        origin: origin.to_string(),
        message: e.to_string().trim_end().to_string(),
    })?;
    check_file(file, origin)
}

/// Parses and checks a sweep given as JSON (an object with the keys of a sweep file), as the
/// Python package passes a sweep written as a dict; `origin` names it in messages.
pub fn parse_json(text: &str, origin: &str) -> Result<SweepFile, SweepError> {
    let file: SweepFile = serde_json::from_str(text)
        .map_err(|e| SweepError::Toml { origin: origin.to_string(), message: e.to_string() })?;
    check_file(file, origin)
}

/// Checks a parsed sweep's keys and values; the scenario and the names are checked later, by
/// [`check_runs`].
pub fn check_file(file: SweepFile, origin: &str) -> Result<SweepFile, SweepError> {
    if file.values.is_empty() {
        return Err(SweepError::Invalid(format!(
            "{origin}: [values] is empty: name at least one parameter and its values"
        )));
    }
    for (k, entry) in file.set.iter().enumerate() {
        let key = crate::system::assigned_key(entry);
        if let Some(earlier) = file.set[..k].iter().find(|e| crate::system::assigned_key(e) == key) {
            return Err(SweepError::Invalid(format!(
                "{origin}: set = [.. \"{entry}\" ..]: `{key}` is already set by \"{earlier}\"; set it once"
            )));
        }
        // Each entry is checked here, so that one without `=` is not taken for a parameter name.
        let Some((lhs, rhs)) = entry.split_once('=') else {
            return Err(SweepError::Invalid(format!(
                "{origin}: set = [.. \"{entry}\" ..]: an entry needs the form NAME=VALUE, like \"drive.motor.J=40\""
            )));
        };
        if lhs.trim().is_empty() || rhs.trim().parse::<f64>().is_err() {
            return Err(SweepError::Invalid(format!(
                "{origin}: set = [.. \"{entry}\" ..]: an entry needs the form NAME=VALUE with a number as the value, like \"drive.motor.J=40\""
            )));
        }
    }
    for (name, vals) in &file.values {
        if vals.is_empty() {
            return Err(SweepError::Invalid(format!(
                "{origin}: [values] \"{name}\" = []: give at least one value"
            )));
        }
        if let Some(v) = vals.iter().find(|v| !v.is_finite()) {
            return Err(SweepError::Invalid(format!(
                "{origin}: [values] \"{name}\": {v} is not a finite number"
            )));
        }
        if key_names(name).any(str::is_empty) {
            return Err(SweepError::Invalid(format!(
                "{origin}: [values] \"{name}\": a name is empty; join several parameters that take the same values \
                 with `&`, like \"mg.fc.J_t & tg.fc.J_t\""
            )));
        }
        for part in key_names(name) {
            if file.set.iter().any(|s| crate::system::assigned_key(s) == part) {
                return Err(SweepError::Invalid(format!(
                    "{origin}: [values] \"{name}\": `{part}` is also fixed in `set`; name it in one place"
                )));
            }
        }
        if let Some(part) = key_names(name).find(|part| {
            file.values.keys().any(|other| other != name && key_names(other).any(|o| o == *part))
        }) {
            return Err(SweepError::Invalid(format!(
                "{origin}: [values] \"{name}\": `{part}` is in another key too; name it in one place"
            )));
        }
    }
    if file.metrics.is_empty() {
        return Err(SweepError::Invalid(format!(
            "{origin}: metrics = []: name at least one recorded signal"
        )));
    }
    for (k, m) in file.metrics.iter().enumerate() {
        if file.metrics[..k].contains(m) {
            return Err(SweepError::Invalid(format!(
                "{origin}: metrics: \"{m}\" is named twice; name each signal once"
            )));
        }
    }
    if let Some(rep) = &file.replicates {
        let at = format!("{origin}: [replicates]");
        check_replicates(rep).map_err(|why| SweepError::Invalid(format!("{at} {why}")))?;
        let scale = rep.scale.trim();
        if file.values.keys().any(|k| key_names(k).count() > 1 && key_names(k).any(|n| n == scale)) {
            return Err(SweepError::Invalid(format!(
                "{at} scale = \"{scale}\": it is one of several parameters joined in one [values] key; \
                 scale a parameter that is swept alone or not at all"
            )));
        }
    }
    let runs = run_count(&file);
    if runs > MAX_RUNS {
        let how = match file.mode {
            Mode::Grid => "every combination of",
            Mode::Each => "one at a time over",
        };
        let runs = if runs == usize::MAX { "more than 10^19".to_string() } else { runs.to_string() };
        return Err(SweepError::Invalid(format!(
            "{origin}: [values]: {how} these values is {runs} runs, more than the {MAX_RUNS} a sweep may \
             have; give fewer values or split the sweep"
        )));
    }
    Ok(file)
}

/// The most runs one sweep may have: the run list is built before any run starts, so a grid of many
/// keys (ten keys of ten values are 10^10 runs) must be refused before it is built.
pub const MAX_RUNS: usize = 100_000;

/// The number of runs [`runs_of`] gives, without building them; `usize::MAX` if it overflows.
pub fn run_count(file: &SweepFile) -> usize {
    let lens = file.values.values().map(Vec::len);
    let cases = match file.mode {
        Mode::Grid => lens.fold(1usize, |n, k| n.saturating_mul(k)),
        Mode::Each => lens.fold(0usize, |n, k| n.saturating_add(k)),
    };
    cases.saturating_mul(file.replicates.as_ref().map_or(1, |r| r.count))
}

/// The scenario file a sweep names: a `.toml` path relative to the sweep file's folder
/// `base_dir`, else a built-in scenario name or path as `afc run` takes it.
pub fn scenario_path(file: &SweepFile, origin: &str, base_dir: &Path) -> Result<PathBuf, SweepError> {
    let p = base_dir.join(&file.scenario);
    if file.scenario.ends_with(".toml") && p.is_file() {
        return Ok(p);
    }
    scenario::find(&file.scenario).map_err(|source| SweepError::FindScenario {
        origin: origin.to_string(),
        scenario: file.scenario.clone(),
        source: Box::new(source),
    })
}

/// The parameters a `[values]` key sets: one name, or several joined by `&` that take the same
/// value in every run (`"mg.fc.J_t & tg.fc.J_t"`: both drives' turbine inertia).
pub fn key_names(key: &str) -> impl Iterator<Item = &str> {
    key.split('&').map(str::trim)
}

/// The overrides of one run: the sweep's fixed `set`, then the run's values, then its replicate's
/// scaling (of the value the others give).
pub fn overrides_of(file: &SweepFile, r: &RunSpec) -> Overrides {
    Overrides {
        sets: file
            .set
            .iter()
            .cloned()
            .chain(
                r.values
                    .iter()
                    .flat_map(|(key, v)| key_names(key).map(move |n| format!("{n}={}", format_value(*v)))),
            )
            .chain(file.replicates.as_ref().and_then(|rep| rep.set_of(r.replicate)))
            .collect(),
        t_end: file.t_end,
        method: file.method.clone(),
        step: file.step,
    }
}

/// Checks every run before any starts: each is prepared (names and values checked against the
/// scenario's system), and the metrics must be recorded signals. Nothing is written or run.
/// Returns, per run, the earlier run it is the same as (see `fingerprint`), if any.
pub fn check_runs(
    file: &SweepFile,
    origin: &str,
    scenario_path: &Path,
    specs: &[RunSpec],
) -> Result<Vec<Option<usize>>, SweepError> {
    let mut first_with: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    let mut same_as = Vec::with_capacity(specs.len());
    for (k, r) in specs.iter().enumerate() {
        let (sf, source) = scenario::load(scenario_path)?;
        let prepared =
            scenario::prepare(sf, source, overrides_of(file, r)).map_err(|source| SweepError::Check {
                origin: origin.to_string(),
                run: k + 1,
                values: describe_run(r),
                source: Box::new(source),
            })?;
        if k == 0 {
            for m in &file.metrics {
                if !prepared.signals.iter().any(|s| &s.name == m)
                    && !prepared.metrics.iter().any(|s| &s.name == m)
                {
                    let recorded: Vec<&str> = prepared.signals.iter().map(|s| s.name.as_str()).collect();
                    let metrics: Vec<&str> = prepared.metrics.iter().map(|s| s.name.as_str()).collect();
                    return Err(SweepError::Invalid(format!(
                        "{origin}: metrics: `{m}` is neither a recorded signal nor a [[metric]] of scenario `{}`; its recorded signals are: {}; its metrics are: {}",
                        file.scenario,
                        output::format::list_names(&recorded),
                        output::format::list_names(&metrics)
                    )));
                }
            }
        }
        match first_with.entry(fingerprint(&prepared)) {
            std::collections::hash_map::Entry::Occupied(first) => same_as.push(Some(*first.get())),
            std::collections::hash_map::Entry::Vacant(slot) => {
                slot.insert(k);
                same_as.push(None);
            }
        }
    }
    Ok(same_as)
}

/// What makes two prepared runs the same run: the scenario as run with its `[params]` left out,
/// the value every parameter has in the prepared system (a `--set` of a parameter to the value it
/// has anyway changes nothing) and the initial state, to the bit. A one-at-a-time sweep whose
/// values include the scenario's own repeats the nominal run under every key; it is run once.
fn fingerprint(prepared: &scenario::Prepared) -> String {
    let mut effective = prepared.effective.clone();
    let indexed: Vec<String> = effective.params.keys().filter(|k| k.contains('[')).cloned().collect();
    effective.params.clear();
    let sys = &prepared.system;
    let mut values: Vec<String> = sys
        .params()
        .iter()
        .map(|p| format!("{}={:?}", p.name, sys.get_param(&p.name, None).map(f64::to_bits)))
        .collect();
    for key in indexed {
        let value = crate::system::parse_key(&key).ok().and_then(|(n, i)| sys.get_param(&n, i));
        values.push(format!("{key}={:?}", value.map(f64::to_bits)));
    }
    let x0: Vec<u64> = prepared.x0.iter().map(|v| v.to_bits()).collect();
    format!("{effective:?}\n{values:?}\n{x0:?}\n{:?}", prepared.groups)
}

/// A finished sweep.
pub struct SweepReport {
    pub out_dir: PathBuf,
    pub runs: usize,
    pub jobs: usize,
    /// The number of workers asked for (`--jobs` or the file's `jobs`) when it was capped to `jobs`.
    pub jobs_capped_from: Option<usize>,
    /// Wall time of the whole sweep and the sum of the runs' own wall times, s.
    pub wall_time: f64,
    pub run_wall_sum: f64,
    pub csv: String,
    /// The shard this was (`--shard K/N`), with the number of runs of the whole sweep.
    pub shard: Option<(Shard, usize)>,
}

/// A sweep read and checked, ready to run: its file, where its scenario is, its name and its runs.
pub struct Plan {
    pub file: SweepFile,
    /// The sweep file as messages name it.
    pub origin: String,
    pub scenario_path: PathBuf,
    /// The sweep's name (`name`, else the file stem).
    pub name: String,
    pub specs: Vec<RunSpec>,
    /// Per run, the earlier run it is the same as: it is not run again, its row repeats that run's.
    pub same_as: Vec<Option<usize>>,
}

impl Plan {
    /// Reads a sweep file, finds its scenario and checks every run (see [`check_runs`]).
    pub fn load(path: &Path) -> Result<Plan, SweepError> {
        let file = load(path)?;
        let base_dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        let stem =
            path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "sweep".into());
        Plan::new(file, &path.display().to_string(), &base_dir, &stem)
    }

    /// A plan of a sweep given as parsed data (`file`, checked by [`check_file`]): `origin` names
    /// it in messages, a scenario path in it is relative to `base_dir`, and `default_name` names it
    /// when it has no `name`.
    pub fn new(
        file: SweepFile,
        origin: &str,
        base_dir: &Path,
        default_name: &str,
    ) -> Result<Plan, SweepError> {
        let scenario_path = scenario_path(&file, origin, base_dir)?;
        let name = file.name.clone().unwrap_or_else(|| default_name.to_string());
        let specs = runs_of(&file);
        let same_as = check_runs(&file, origin, &scenario_path, &specs)?;
        Ok(Plan { file, origin: origin.to_string(), scenario_path, name, specs, same_as })
    }

    /// Runs run `k` (0-based) of the sweep into the result folder `run_dir`; returns its summary
    /// with its wall time added as `wall_time_s`.
    pub fn run_one(&self, k: usize, run_dir: &Path) -> Result<serde_json::Value, SweepError> {
        let r = self.specs.get(k).ok_or_else(|| {
            SweepError::Invalid(format!(
                "{}: there is no run {} (the sweep has {} runs)",
                self.origin,
                k + 1,
                self.specs.len()
            ))
        })?;
        let report = run::run_scenario(
            &self.scenario_path.display().to_string(),
            overrides_of(&self.file, r),
            Some(run_dir),
            ProgressMode::Hidden,
        )
        .map_err(|source| SweepError::Run {
            run: k + 1,
            values: describe_run(r),
            source: Box::new(source),
        })?;
        for w in &report.warnings {
            eprintln!("  run {:03} warning: {w}", k + 1);
        }
        let mut s = report.summary;
        s["wall_time_s"] = json!(report.wall_time);
        Ok(s)
    }

    /// Runs run `k` (0-based) in a temporary folder, removed afterwards, and returns its lines of
    /// the sweep table: the header and its row. A sweep spread over processes or machines (the
    /// Python package's Dask sweep) joins the rows of its runs with [`join_table`].
    pub fn run_row(&self, k: usize) -> Result<(String, String), SweepError> {
        let tmp = tempfile::tempdir().map_err(|source| {
            SweepError::Output(crate::output::OutputError::CreateDir { path: std::env::temp_dir(), source })
        })?;
        let summary = self.run_one(k, &tmp.path().join("run"))?;
        let text = table(&self.file, &[(k, self.specs[k].clone(), summary)]);
        let mut lines = text.lines();
        let header = lines.next().unwrap_or_default().to_string();
        let row = lines.next().unwrap_or_default().to_string();
        Ok((header, row))
    }

    /// What makes two shards parts of one sweep: the sweep's settings, values and metrics, and a
    /// fingerprint of its scenario file's text.
    fn identity(&self) -> Result<serde_json::Value, SweepError> {
        let text = std::fs::read(&self.scenario_path).map_err(|source| {
            SweepError::Scenario(ScenarioError::Read { path: self.scenario_path.clone(), source })
        })?;
        Ok(json!({
            "sweep": self.name,
            "scenario": self.file.scenario,
            "scenario_fnv1a64": format!("{:016x}", fnv1a64(&text)),
            "mode": mode_name(self.file.mode),
            "set": self.file.set,
            "t_end": self.file.t_end,
            "method": self.file.method,
            "values": self.file.values,
            "metrics": self.file.metrics,
            "replicates": self.file.replicates,
        }))
    }
}

/// The 64-bit FNV-1a hash: a fingerprint of a scenario file that stays the same across builds and
/// platforms (std's hasher does not promise that).
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Grid => "grid",
        Mode::Each => "each",
    }
}

/// One part of a sweep split for a job array: shard `index` of `count` (1-based) takes the runs
/// `index`, `index + count`, `index + 2 count`, ... (1-based), so neighbouring runs of a grid, which
/// often take similar times, go to different shards.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Parses `K/N` as `--shard` takes it: whole numbers with 1 <= K <= N.
    pub fn parse(text: &str) -> Result<Shard, SweepError> {
        let bad = |why: &str| SweepError::Shard { text: text.to_string(), why: why.to_string() };
        let (k, n) = text.split_once('/').ok_or_else(|| bad("expected the form K/N, like 3/8"))?;
        let k: usize = k.trim().parse().map_err(|_| bad("K is not a whole number"))?;
        let n: usize = n.trim().parse().map_err(|_| bad("N is not a whole number"))?;
        if n == 0 {
            return Err(bad("N, the number of shards, must be at least 1"));
        }
        if k == 0 || k > n {
            return Err(bad(&format!("K must be between 1 and N = {n} (shards are numbered from 1)")));
        }
        Ok(Shard { index: k, count: n })
    }

    /// The 0-based runs of this shard among `total`.
    pub fn runs(&self, total: usize) -> Vec<usize> {
        (self.index - 1..total).step_by(self.count).collect()
    }
}

/// Runs a sweep file and writes `out` (default `results/<sweep name>`): every run, or with `shard`
/// only that shard's runs, numbered as in the whole sweep (join the shards with [`merge`]).
pub fn run(
    path: &Path,
    out: Option<&Path>,
    jobs: Option<usize>,
    shard: Option<Shard>,
) -> Result<SweepReport, SweepError> {
    run_plan(&Plan::load(path)?, out, jobs, shard)
}

/// Runs a checked sweep (see [`run()`]); the Python package runs a sweep given as a dict this way.
// One function from the choice of runs to the written folder: the folder is written atomically,
// so everything that goes into it happens inside one closure.
pub fn run_plan(
    plan: &Plan,
    out: Option<&Path>,
    jobs: Option<usize>,
    shard: Option<Shard>,
) -> Result<SweepReport, SweepError> {
    let (file, origin, name, specs) = (&plan.file, &plan.origin, &plan.name, &plan.specs);
    let out_dir = match out {
        Some(o) => o.to_path_buf(),
        None => {
            if let Some(why) = output::folder::result_name_problem(name) {
                return Err(SweepError::Invalid(format!(
                    "{origin}: name = \"{name}\": the name `{name}` cannot name a result folder under \
                     results/: {why}; rename it or give --out"
                )));
            }
            match shard {
                Some(s) => run::default_out_dir(&format!("{name}.shard-{}-of-{}", s.index, s.count)),
                None => run::default_out_dir(name),
            }
        }
    };
    let selected: Vec<usize> = match shard {
        Some(s) => {
            if s.count > specs.len() {
                return Err(SweepError::Shard {
                    text: format!("{}/{}", s.index, s.count),
                    why: format!(
                        "{origin} has {} runs, fewer than the {} shards: some shards would have no run; \
                         give at most {} shards",
                        specs.len(),
                        s.count,
                        specs.len()
                    ),
                });
            }
            s.runs(specs.len())
        }
        None => (0..specs.len()).collect(),
    };
    let identity = match shard {
        Some(_) => Some(plan.identity()?),
        None => None,
    };

    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (jobs, jobs_capped_from) = worker_count(
        match (jobs, file.jobs) {
            (Some(j), _) => Some((j, "--jobs")),
            (None, Some(j)) => Some((j, "jobs")),
            (None, None) => None,
        },
        selected.len(),
        cores,
        origin,
    )?;
    let pool = thread_pool(jobs)?;
    let start = Instant::now();
    let done = AtomicUsize::new(0);
    // A run that is the same as an earlier one of this shard takes that run's result.
    let mut in_shard = vec![false; specs.len()];
    for &k in &selected {
        in_shard[k] = true;
    }
    let original = |k: usize| plan.same_as.get(k).copied().flatten().filter(|&o| in_shard[o]);
    let distinct: Vec<usize> = selected.iter().copied().filter(|&k| original(k).is_none()).collect();
    let total = distinct.len();
    let mut rows: Vec<(usize, RunSpec, serde_json::Value)> = Vec::new();
    output::write_atomically(&out_dir, |dir| {
        let outcomes: Vec<Result<serde_json::Value, SweepError>> = pool.install(|| {
            distinct
                .par_iter()
                .map(|&k| {
                    let run_dir = dir.join("runs").join(format!("{:03}", k + 1));
                    let s = plan.run_one(k, &run_dir)?;
                    let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                    eprintln!(
                        "  [{n}/{total}] run {:03} ({}) in {:.2} s",
                        k + 1,
                        describe_run(&specs[k]),
                        s["wall_time_s"].as_f64().unwrap_or(0.0)
                    );
                    Ok(s)
                })
                .collect()
        });
        let mut results: BTreeMap<usize, serde_json::Value> = BTreeMap::new();
        for (&k, o) in distinct.iter().zip(outcomes) {
            results.insert(k, o?);
        }
        for &k in &selected {
            let s = match original(k) {
                Some(o) => {
                    let mut s = results[&o].clone();
                    s["wall_time_s"] = json!(0.0);
                    s["same_as"] = json!(format!("{:03}", o + 1));
                    s
                }
                None => results[&k].clone(),
            };
            rows.push((k, specs[k].clone(), s));
        }
        let csv = table(file, &rows);
        output::write_file(dir, "sweep.csv", &csv)?;
        if file.replicates.is_some() {
            output::write_file(dir, "cases.csv", &cases_table(&csv, file.values.len()))?;
        }
        for (name, figure) in metric_plots(file, &rows)? {
            figure.write(dir, &format!("plots/{name}"))?;
        }
        let wall = start.elapsed().as_secs_f64();
        let run_sum: f64 = rows.iter().map(|(_, _, s)| s["wall_time_s"].as_f64().unwrap_or(0.0)).sum();
        let mut summary = json!({
            "sweep": name,
            "description": file.description,
            "scenario": file.scenario,
            "mode": mode_name(file.mode),
            "set": file.set,
            "t_end": file.t_end,
            "method": file.method,
            "replicates": file.replicates,
            "jobs": jobs,
            "jobs_capped_from": jobs_capped_from,
            "runs": rows.len(),
            "runs_made": total,
            "wall_time_s": wall,
            "run_wall_time_sum_s": run_sum,
            "parallel_speedup": if wall > 0.0 { run_sum / wall } else { 0.0 },
            "table": rows.iter().map(|(k, r, s)| json!({
                "run": format!("{:03}", k + 1),
                "values": r.values.iter().map(|(n, v)| (n.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
                "replicate": r.replicate,
                "same_as": s["same_as"],
                "wall_time_s": s["wall_time_s"],
                "metrics": file.metrics.iter().map(|m| (m.clone(), metric_entry(s, m).clone())).collect::<serde_json::Map<_, _>>(),
            })).collect::<Vec<_>>(),
        });
        if let (Some(s), Some(identity)) = (shard, &identity) {
            summary["shard"] = json!({
                "index": s.index,
                "count": s.count,
                "runs_total": specs.len(),
                "of": identity,
            });
        }
        let text = serde_json::to_string_pretty(&summary)? + "\n";
        output::write_file(dir, "summary.json", &text)?;
        Ok::<(), SweepError>(())
    })?;
    let wall_time = start.elapsed().as_secs_f64();
    let run_wall_sum = rows.iter().map(|(_, _, s)| s["wall_time_s"].as_f64().unwrap_or(0.0)).sum();
    Ok(SweepReport {
        out_dir,
        runs: rows.len(),
        jobs,
        jobs_capped_from,
        wall_time,
        run_wall_sum,
        csv: table(file, &rows),
        shard: shard.map(|s| (s, specs.len())),
    })
}

/// The sweep table from the lines of its runs: `header` and, per run, its row (as
/// [`Plan::run_row`] gives them), in any order; the rows are put in run order. Every run of the
/// sweep's `total` must be there once.
pub fn join_table(header: &str, rows: &[String], total: usize) -> Result<String, SweepError> {
    let mut by_run: BTreeMap<usize, &String> = BTreeMap::new();
    for row in rows {
        let k = row_number(row)
            .ok_or_else(|| SweepError::Invalid(format!("a sweep table row without a run number: `{row}`")))?;
        if by_run.insert(k, row).is_some() {
            return Err(SweepError::Invalid(format!("run {k:03} is in the table twice")));
        }
    }
    let missing: Vec<String> =
        (1..=total).filter(|k| !by_run.contains_key(k)).map(|k| format!("{k:03}")).collect();
    if !missing.is_empty() {
        return Err(SweepError::Invalid(format!(
            "the sweep has {total} runs, but the rows of runs {} are missing",
            missing.join(", ")
        )));
    }
    if let Some(k) = by_run.keys().find(|&&k| k > total) {
        return Err(SweepError::Invalid(format!("run {k:03} is not one of the sweep's {total} runs")));
    }
    let mut out = format!("{header}\n");
    for row in by_run.values() {
        out.push_str(row);
        out.push('\n');
    }
    Ok(out)
}

/// The run number (1-based) at the start of a sweep table row.
fn row_number(row: &str) -> Option<usize> {
    row.split(',').next()?.parse().ok()
}

/// A merged sweep: the shards joined into one result folder.
pub struct MergeReport {
    pub out_dir: PathBuf,
    pub runs: usize,
    pub shards: usize,
    pub csv: String,
}

/// One shard's folder as read for [`merge`].
struct ShardDir {
    dir: PathBuf,
    summary: serde_json::Value,
    index: usize,
    count: usize,
    total: usize,
    header: String,
    rows: Vec<String>,
}

fn read_shard(dir: &Path) -> Result<ShardDir, SweepError> {
    let not_shard = |why: String| SweepError::Merge { dir: dir.to_path_buf(), why };
    let summary_path = dir.join("summary.json");
    let text = std::fs::read_to_string(&summary_path).map_err(|e| {
        not_shard(format!(
            "cannot read its summary.json ({e}); give the folders that `afc sweep --shard K/N` wrote"
        ))
    })?;
    let summary: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| not_shard(format!("its summary.json is not valid JSON: {e}")))?;
    let shard = &summary["shard"];
    let number = |key: &str| shard[key].as_u64().map(|v| v as usize);
    let (Some(index), Some(count), Some(total)) = (number("index"), number("count"), number("runs_total"))
    else {
        return Err(not_shard(
            "it is not a shard of a sweep: its summary.json has no `shard` (write shards with `afc sweep FILE --shard K/N`)".into(),
        ));
    };
    let csv_path = dir.join("sweep.csv");
    let csv = std::fs::read_to_string(&csv_path)
        .map_err(|e| not_shard(format!("cannot read its sweep.csv ({e})")))?;
    let mut lines = csv.lines();
    let header = lines.next().unwrap_or_default().to_string();
    let rows: Vec<String> = lines.map(str::to_string).collect();
    let expected: Vec<usize> = Shard { index, count }.runs(total).iter().map(|k| k + 1).collect();
    let found: Vec<Option<usize>> = rows.iter().map(|r| row_number(r)).collect();
    if found != expected.iter().map(|&k| Some(k)).collect::<Vec<_>>() {
        return Err(not_shard(format!(
            "its sweep.csv does not hold the {} runs of shard {index}/{count} (was it changed or cut short?)",
            expected.len()
        )));
    }
    Ok(ShardDir { dir: dir.to_path_buf(), summary, index, count, total, header, rows })
}

/// Joins the folders of every shard of one sweep (`afc sweep FILE --shard K/N` for K = 1..N) into
/// one result folder `out` (default `results/<sweep name>`), as the sweep run whole would have
/// written it: `sweep.csv`, `summary.json` and `runs/`. Refuses shards of different sweeps, a shard
/// given twice and missing shards.
pub fn merge(dirs: &[PathBuf], out: Option<&Path>) -> Result<MergeReport, SweepError> {
    let shards: Vec<ShardDir> = dirs.iter().map(|d| read_shard(d)).collect::<Result<_, _>>()?;
    let Some(first) = shards.first() else {
        return Err(SweepError::Invalid("afc sweep --merge: give the folders of the shards".into()));
    };
    let mut seen: BTreeMap<usize, &Path> = BTreeMap::new();
    for s in &shards {
        let differs = if s.summary["shard"]["of"] != first.summary["shard"]["of"] {
            let of = |s: &ShardDir, key: &str| s.summary["shard"]["of"][key].clone();
            let keys = [
                "sweep",
                "scenario",
                "scenario_fnv1a64",
                "mode",
                "set",
                "t_end",
                "method",
                "values",
                "metrics",
                "replicates",
            ];
            let what: Vec<&str> = keys.iter().copied().filter(|k| of(s, k) != of(first, k)).collect();
            Some(format!("its sweep differs from that of {} in: {}", first.dir.display(), what.join(", ")))
        } else if s.count != first.count {
            Some(format!(
                "it is shard {}/{} but {} is shard {}/{}: give the shards of one split",
                s.index,
                s.count,
                first.dir.display(),
                first.index,
                first.count
            ))
        } else if s.header != first.header {
            Some(format!("its sweep.csv has another header than that of {}", first.dir.display()))
        } else {
            None
        };
        if let Some(why) = differs {
            return Err(SweepError::Merge { dir: s.dir.clone(), why });
        }
        if let Some(other) = seen.insert(s.index, &s.dir) {
            return Err(SweepError::Merge {
                dir: s.dir.clone(),
                why: format!(
                    "it is shard {}/{}, as is {}: give each shard once",
                    s.index,
                    s.count,
                    other.display()
                ),
            });
        }
    }
    let missing: Vec<String> =
        (1..=first.count).filter(|k| !seen.contains_key(k)).map(|k| format!("{k}/{}", first.count)).collect();
    if !missing.is_empty() {
        return Err(SweepError::Invalid(format!(
            "afc sweep --merge: shard{} {} of `{}` {} missing: give the folders of all {} shards",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", "),
            first.summary["sweep"].as_str().unwrap_or("?"),
            if missing.len() == 1 { "is" } else { "are" },
            first.count
        )));
    }
    let rows: Vec<String> = shards.iter().flat_map(|s| s.rows.iter().cloned()).collect();
    let csv = join_table(&first.header, &rows, first.total)?;
    let name = first.summary["sweep"].as_str().unwrap_or("sweep").to_string();
    let out_dir = match out {
        Some(o) => o.to_path_buf(),
        None => {
            if let Some(why) = output::folder::result_name_problem(&name) {
                return Err(SweepError::Invalid(format!(
                    "afc sweep --merge: the sweep's name `{name}` cannot name a result folder under results/: {why}; give --out"
                )));
            }
            run::default_out_dir(&name)
        }
    };
    let mut table: Vec<serde_json::Value> =
        shards.iter().flat_map(|s| s.summary["table"].as_array().cloned().unwrap_or_default()).collect();
    table.sort_by(|a, b| a["run"].as_str().cmp(&b["run"].as_str()));
    let sum = |key: &str| shards.iter().map(|s| s.summary[key].as_f64().unwrap_or(0.0)).sum::<f64>();
    let wall = shards.iter().map(|s| s.summary["wall_time_s"].as_f64().unwrap_or(0.0)).fold(0.0, f64::max);
    let mut summary = first.summary.clone();
    if let Some(m) = summary.as_object_mut() {
        m.remove("shard");
        m.remove("jobs_capped_from");
    }
    summary["jobs"] = json!(shards.iter().map(|s| s.summary["jobs"].as_u64().unwrap_or(0)).sum::<u64>());
    summary["runs"] = json!(first.total);
    summary["wall_time_s"] = json!(wall);
    summary["run_wall_time_sum_s"] = json!(sum("run_wall_time_sum_s"));
    summary["parallel_speedup"] = json!(if wall > 0.0 { sum("run_wall_time_sum_s") / wall } else { 0.0 });
    summary["merged_from"] = json!(shards.iter().map(|s| s.dir.display().to_string()).collect::<Vec<_>>());
    summary["table"] = json!(table);
    output::write_atomically(&out_dir, |dir| {
        for s in &shards {
            let runs = s.dir.join("runs");
            if runs.is_dir() {
                copy_tree(&runs, &dir.join("runs"))?;
            }
        }
        output::write_file(dir, "sweep.csv", &csv)?;
        if !first.summary["replicates"].is_null() {
            let n_keys = first.summary["shard"]["of"]["values"].as_object().map_or(0, |v| v.len());
            output::write_file(dir, "cases.csv", &cases_table(&csv, n_keys))?;
        }
        output::write_file(dir, "summary.json", &(serde_json::to_string_pretty(&summary)? + "\n"))?;
        Ok::<(), SweepError>(())
    })?;
    Ok(MergeReport { out_dir, runs: first.total, shards: shards.len(), csv })
}

/// Copies the folder `from` into `to` (created), files and folders.
fn copy_tree(from: &Path, to: &Path) -> Result<(), SweepError> {
    let io = |path: &Path, source| {
        SweepError::Output(crate::output::OutputError::CreateDir { path: path.to_path_buf(), source })
    };
    std::fs::create_dir_all(to).map_err(|e| io(to, e))?;
    for entry in std::fs::read_dir(from).map_err(|e| io(from, e))? {
        let entry = entry.map_err(|e| io(from, e))?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        if entry.file_type().map_err(|e| io(&src, e))?.is_dir() {
            copy_tree(&src, &dst)?;
        } else {
            std::fs::copy(&src, &dst).map_err(|e| io(&dst, e))?;
        }
    }
    Ok(())
}

/// A pool of `jobs` worker threads for the runs of a sweep or a time-step study.
pub(crate) fn thread_pool(jobs: usize) -> Result<rayon::ThreadPool, SweepError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|source| SweepError::Threads { jobs, source })
}

/// The most workers per core: more only add threads that wait.
pub const MAX_JOBS_PER_CORE: usize = 4;

/// The number of workers for `runs` runs on `cores` cores: `asked` (the number and where it was
/// given, `--jobs` or the file's `jobs`), else `cores`; capped to the number of runs and to
/// [`MAX_JOBS_PER_CORE`] x `cores`. Returns it and, when it was capped, the number asked for. A
/// request for 0 workers is an error.
pub fn worker_count(
    asked: Option<(usize, &str)>,
    runs: usize,
    cores: usize,
    origin: &str,
) -> Result<(usize, Option<usize>), SweepError> {
    let limit = runs.min(MAX_JOBS_PER_CORE * cores.max(1)).max(1);
    match asked {
        Some((0, key)) => Err(SweepError::NoWorkers { origin: origin.to_string(), key: key.to_string() }),
        Some((j, _)) if j > limit => Ok((limit, Some(j))),
        Some((j, _)) => Ok((j, None)),
        None => Ok((cores.max(1).min(limit), None)),
    }
}

fn describe_run(r: &RunSpec) -> String {
    let mut d: Vec<String> = r.values.iter().map(|(n, v)| format!("{n}={}", format_value(*v))).collect();
    if r.replicate > 0 {
        d.push(format!("replicate {}", r.replicate));
    }
    d.join(", ")
}

/// A sweep metric's entry in a run's summary: the scenario's `[[metric]]` of that name, else the
/// recorded signal's (the scenario refuses a metric named like a recorded signal).
fn metric_entry<'a>(summary: &'a serde_json::Value, m: &str) -> &'a serde_json::Value {
    match summary["metrics"].get(m) {
        Some(v) => v,
        None => &summary["signals"][m],
    }
}

/// Whether the sweep metric `m` is one of the scenario's `[[metric]]` tables in these runs.
fn is_scenario_metric(rows: &[(usize, RunSpec, serde_json::Value)], m: &str) -> bool {
    rows.first().is_some_and(|(_, _, s)| s["metrics"].get(m).is_some())
}

/// A run's number for a sweep metric: a `[[metric]]`'s value, a recorded signal's largest value.
fn metric_number(summary: &serde_json::Value, m: &str) -> Option<f64> {
    match summary["metrics"].get(m) {
        Some(v) => v["value"].as_f64(),
        None => summary["signals"][m]["max"].as_f64(),
    }
}

/// A swept value with the mean, smallest and largest metric over the runs at it.
type ValueStats = (f64, f64, f64, f64);

/// One plot per swept parameter and metric, `METRIC_vs_PARAMETER`: at each value of the
/// parameter the mean, smallest and largest metric over the runs with that value (in `grid` mode
/// the other parameters vary among them, as thesis Table 7.3 and Fig. 7.22 average them).
fn metric_plots(
    file: &SweepFile,
    rows: &[(usize, RunSpec, serde_json::Value)],
) -> Result<Vec<(String, output::plot::Rendered)>, SweepError> {
    use output::plot::{Line, Panel};
    let mut out = Vec::new();
    for key in file.values.keys() {
        for m in &file.metrics {
            let mut at: BTreeMap<u64, (f64, Vec<f64>)> = BTreeMap::new();
            for (_, r, s) in rows {
                let (Some((_, x)), Some(v)) = (r.values.iter().find(|(n, _)| n == key), metric_number(s, m))
                else {
                    continue;
                };
                if v.is_finite() {
                    at.entry(x.to_bits()).or_insert((*x, Vec::new())).1.push(v);
                }
            }
            let mut points: Vec<ValueStats> = at
                .values()
                .filter_map(|(x, vs)| Stats::of(vs).map(|st| (*x, st.mean, st.min, st.max)))
                .collect();
            if points.is_empty() {
                continue;
            }
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            let first = rows.first().map(|(_, _, s)| s);
            let (unit, what) = match first.and_then(|s| s["metrics"].get(m)) {
                Some(v) => (v["unit"].as_str().unwrap_or("").to_string(), m.clone()),
                None => (
                    first.and_then(|s| s["signals"][m]["unit"].as_str()).unwrap_or("").to_string(),
                    format!("largest {m}"),
                ),
            };
            let line = |label: &str, f: &dyn Fn(&ValueStats) -> f64| Line {
                label: label.to_string(),
                points: points.iter().map(|p| (p.0, f(p))).collect(),
            };
            let mut lines = vec![line("mean over the runs", &|p| p.1)];
            if points.iter().any(|p| p.2 != p.3) {
                lines.push(line("smallest", &|p| p.2));
                lines.push(line("largest", &|p| p.3));
            }
            let panel = Panel {
                title: format!("{what} against {key}"),
                y_label: what.clone(),
                unit: if unit == "1" { String::new() } else { unit },
                lines,
                ..Default::default()
            };
            let figure = output::plot::render(&output::plot::XyPanel {
                panel: &panel,
                size: (900, 420),
                x_label: key,
            })?;
            out.push((format!("{}_vs_{}", output::format::slug(m), output::format::slug(key)), figure));
        }
    }
    Ok(out)
}

/// `sweep.csv`: one row per run, each numbered by its place `k` (0-based) in the whole sweep.
fn table(file: &SweepFile, rows: &[(usize, RunSpec, serde_json::Value)]) -> String {
    let mut header: Vec<String> = vec!["run".into()];
    if file.replicates.is_some() {
        header.push("replicate".into());
    }
    header.extend(file.values.keys().cloned());
    for m in &file.metrics {
        if is_scenario_metric(rows, m) {
            let unit = rows.first().and_then(|(_, _, s)| s["metrics"][m]["unit"].as_str()).unwrap_or("");
            header.push(format!("{m} [{unit}]"));
            continue;
        }
        let unit = rows
            .first()
            .and_then(|(_, _, s)| s["signals"][m]["unit"].as_str().map(str::to_string))
            .unwrap_or_default();
        for what in ["max", "t_max", "min", "final"] {
            let u = if what == "t_max" { "s".to_string() } else { unit.clone() };
            header.push(format!("{m} {what} [{u}]"));
        }
        // The samples left out of max and min because they were not finite (an overflow, say).
        header.push(format!("{m} non_finite [samples]"));
    }
    header.push("wall_time [s]".into());
    let mut out = header.iter().map(|h| output::format::csv_field(h)).collect::<Vec<_>>().join(",") + "\n";
    for (k, r, s) in rows {
        let mut f: Vec<String> = vec![format!("{:03}", k + 1)];
        if file.replicates.is_some() {
            f.push(r.replicate.to_string());
        }
        for key in file.values.keys() {
            // A key the mode does not vary in this run (mode = "each") is at the scenario's value: empty.
            f.push(
                r.values.iter().find(|(n, _)| n == key).map(|(_, v)| format_value(*v)).unwrap_or_default(),
            );
        }
        for m in &file.metrics {
            if is_scenario_metric(rows, m) {
                f.push(s["metrics"][m]["value"].as_f64().map(format_value).unwrap_or_default());
                continue;
            }
            for what in ["max", "t_max", "min", "final"] {
                f.push(s["signals"][m][what].as_f64().map(format_value).unwrap_or_default());
            }
            f.push(s["signals"][m]["non_finite"].as_u64().map(|v| v.to_string()).unwrap_or_default());
        }
        f.push(s["wall_time_s"].as_f64().map(|v| format!("{v:.3}")).unwrap_or_default());
        out.push_str(&f.join(","));
        out.push('\n');
    }
    out
}

/// `cases.csv` of a sweep with `[replicates]`, from its `sweep.csv` text (`run`, `replicate`, the
/// `n_keys` swept values, the metric columns, the wall time): one row per case (its values), its
/// number of runs, and per metric column its mean, standard deviation (over n - 1), smallest and
/// largest over the case's runs. An empty or non-finite entry is left out of its column's numbers,
/// and `runs` counts the runs of the case, whether or not each gave every column.
pub fn cases_table(sweep_csv: &str, n_keys: usize) -> String {
    let mut lines = sweep_csv.lines();
    let header = output::csv::split_csv(lines.next().unwrap_or_default());
    let first_metric = 2 + n_keys;
    if header.len() <= first_metric {
        // Not a table of `n_keys` values and metrics: no case to summarise.
        return String::new();
    }
    let last = header.len() - 1; // the wall time
    let columns: Vec<&String> = header[first_metric..last].iter().collect();
    let mut cases: Vec<(Vec<String>, Vec<Vec<f64>>, usize)> = Vec::new();
    for line in lines {
        let f = output::csv::split_csv(line);
        if f.len() != header.len() {
            continue;
        }
        let key = f[2..first_metric].to_vec();
        let at = match cases.iter().position(|(k, _, _)| *k == key) {
            Some(at) => at,
            None => {
                cases.push((key, vec![Vec::new(); columns.len()], 0));
                cases.len() - 1
            }
        };
        let case = &mut cases[at];
        case.2 += 1;
        for (c, text) in f[first_metric..last].iter().enumerate() {
            if let Some(v) = text.parse::<f64>().ok().filter(|v| v.is_finite()) {
                case.1[c].push(v);
            }
        }
    }
    let mut head: Vec<String> = header[2..first_metric].to_vec();
    head.push("runs".into());
    for c in &columns {
        let (name, unit) = match c.rsplit_once(" [") {
            Some((n, u)) => (n.to_string(), format!(" [{u}")),
            None => (c.to_string(), String::new()),
        };
        for what in ["mean", "sd", "min", "max"] {
            head.push(format!("{name} {what}{unit}"));
        }
    }
    let mut out = head.iter().map(|h| output::format::csv_field(h)).collect::<Vec<_>>().join(",") + "\n";
    for (key, values, runs) in &cases {
        let mut f: Vec<String> = key.clone();
        f.push(runs.to_string());
        for vs in values {
            match Stats::of(vs) {
                Some(st) => f.extend([st.mean, st.sd, st.min, st.max].map(format_value)),
                None => f.extend(std::iter::repeat_n(String::new(), 4)),
            }
        }
        out.push_str(&f.join(","));
        out.push('\n');
    }
    out
}

/// The mean, sample standard deviation (over n - 1; 0 for one value), smallest and largest of some
/// runs' values: a sweep's plots and `cases.csv`.
pub struct Stats {
    pub mean: f64,
    pub sd: f64,
    pub min: f64,
    pub max: f64,
}

impl Stats {
    /// The statistics of `vs`, none if it is empty.
    pub fn of(vs: &[f64]) -> Option<Stats> {
        if vs.is_empty() {
            return None;
        }
        let n = vs.len() as f64;
        let mean = vs.iter().sum::<f64>() / n;
        let ss: f64 = vs.iter().map(|v| (v - mean).powi(2)).sum();
        Some(Stats {
            mean,
            sd: if vs.len() > 1 { (ss / (n - 1.0)).sqrt() } else { 0.0 },
            min: vs.iter().copied().fold(f64::INFINITY, f64::min),
            max: vs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        })
    }
}
