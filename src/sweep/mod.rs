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

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde::Deserialize;
use serde_json::json;

use crate::output;
use crate::run::{self, ProgressMode};
use crate::scenario::{self, Overrides};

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
    /// Runs at once, at least 1; absent, every core. See [`worker_count`] for the cap.
    #[serde(default)]
    pub jobs: Option<usize>,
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
}

/// The runs a sweep file asks for, in a deterministic order (the last key varies fastest).
pub fn runs_of(file: &SweepFile) -> Vec<RunSpec> {
    let keys: Vec<(&String, &Vec<f64>)> = file.values.iter().collect();
    match file.mode {
        Mode::Grid => {
            let mut out = vec![RunSpec { values: Vec::new() }];
            for (name, vals) in &keys {
                let mut next = Vec::with_capacity(out.len() * vals.len());
                for r in &out {
                    for v in vals.iter() {
                        let mut values = r.values.clone();
                        values.push(((*name).clone(), *v));
                        next.push(RunSpec { values });
                    }
                }
                out = next;
            }
            out
        }
        Mode::Each => keys
            .iter()
            .flat_map(|(name, vals)| {
                vals.iter().map(move |v| RunSpec { values: vec![((*name).clone(), *v)] })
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
        if file.set.iter().any(|s| crate::system::assigned_key(s) == name.as_str()) {
            return Err(SweepError::Invalid(format!(
                "{origin}: [values] \"{name}\" is also fixed in `set`; name it in one place"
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
    match file.mode {
        Mode::Grid => lens.fold(1usize, |n, k| n.saturating_mul(k)),
        Mode::Each => lens.fold(0usize, |n, k| n.saturating_add(k)),
    }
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

/// The overrides of one run: the sweep's fixed `set`, then the run's values.
fn overrides_of(file: &SweepFile, r: &RunSpec) -> Overrides {
    Overrides {
        sets: file
            .set
            .iter()
            .cloned()
            .chain(r.values.iter().map(|(n, v)| format!("{n}={}", format_value(*v))))
            .collect(),
        t_end: file.t_end,
        method: file.method.clone(),
    }
}

/// Checks every run before any starts: each is prepared (names and values checked against the
/// scenario's system), and the metrics must be recorded signals. Nothing is written or run.
pub fn check_runs(
    file: &SweepFile,
    origin: &str,
    scenario_path: &Path,
    specs: &[RunSpec],
) -> Result<(), SweepError> {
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
    }
    Ok(())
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
}

/// Runs a sweep file and writes `out` (default `results/<sweep name>`).
pub fn run(path: &Path, out: Option<&Path>, jobs: Option<usize>) -> Result<SweepReport, SweepError> {
    let file = load(path)?;
    let origin = path.display().to_string();
    let base_dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    let scenario_path = scenario_path(&file, &origin, &base_dir)?;
    let name = file.name.clone().unwrap_or_else(|| {
        path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "sweep".into())
    });
    let out_dir = match out {
        Some(o) => o.to_path_buf(),
        None => {
            if let Some(why) = output::folder::result_name_problem(&name) {
                return Err(SweepError::Invalid(format!(
                    "{origin}: name = \"{name}\": the name `{name}` cannot name a result folder under \
                     results/: {why}; rename it or give --out"
                )));
            }
            run::default_out_dir(&name)
        }
    };
    let specs = runs_of(&file);
    check_runs(&file, &origin, &scenario_path, &specs)?;

    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (jobs, jobs_capped_from) = worker_count(
        match (jobs, file.jobs) {
            (Some(j), _) => Some((j, "--jobs")),
            (None, Some(j)) => Some((j, "jobs")),
            (None, None) => None,
        },
        specs.len(),
        cores,
        &origin,
    )?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|source| SweepError::Threads { jobs, source })?;
    let start = Instant::now();
    let done = AtomicUsize::new(0);
    let total = specs.len();
    let mut rows: Vec<(RunSpec, serde_json::Value)> = Vec::new();
    output::write_atomically(&out_dir, |dir| {
        let outcomes: Vec<Result<serde_json::Value, SweepError>> = pool.install(|| {
            specs
                .par_iter()
                .enumerate()
                .map(|(k, r)| {
                    let run_dir = dir.join("runs").join(format!("{:03}", k + 1));
                    let report = run::run_scenario(
                        &scenario_path.display().to_string(),
                        overrides_of(&file, r),
                        Some(&run_dir),
                        ProgressMode::Hidden,
                    )
                    .map_err(|source| SweepError::Run {
                        run: k + 1,
                        values: describe_run(r),
                        source: Box::new(source),
                    })?;
                    let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                    eprintln!(
                        "  [{n}/{total}] run {:03} ({}) in {:.2} s",
                        k + 1,
                        describe_run(r),
                        report.wall_time
                    );
                    for w in &report.warnings {
                        eprintln!("  run {:03} warning: {w}", k + 1);
                    }
                    let mut s = report.summary;
                    s["wall_time_s"] = json!(report.wall_time);
                    Ok(s)
                })
                .collect()
        });
        for (r, o) in specs.iter().zip(outcomes) {
            rows.push((r.clone(), o?));
        }
        let csv = table(&file, &rows);
        output::write_file(dir, "sweep.csv", &csv)?;
        for (name, svg) in metric_plots(&file, &rows)? {
            output::write_file(dir, &format!("plots/{name}.svg"), &svg)?;
        }
        let wall = start.elapsed().as_secs_f64();
        let run_sum: f64 = rows.iter().map(|(_, s)| s["wall_time_s"].as_f64().unwrap_or(0.0)).sum();
        let summary = json!({
            "sweep": name,
            "description": file.description,
            "scenario": file.scenario,
            "mode": match file.mode { Mode::Grid => "grid", Mode::Each => "each" },
            "set": file.set,
            "t_end": file.t_end,
            "method": file.method,
            "jobs": jobs,
            "jobs_capped_from": jobs_capped_from,
            "runs": rows.len(),
            "wall_time_s": wall,
            "run_wall_time_sum_s": run_sum,
            "parallel_speedup": if wall > 0.0 { run_sum / wall } else { 0.0 },
            "table": rows.iter().enumerate().map(|(k, (r, s))| json!({
                "run": format!("{:03}", k + 1),
                "values": r.values.iter().map(|(n, v)| (n.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
                "wall_time_s": s["wall_time_s"],
                "metrics": file.metrics.iter().map(|m| (m.clone(), metric_entry(s, m).clone())).collect::<serde_json::Map<_, _>>(),
            })).collect::<Vec<_>>(),
        });
        let text = serde_json::to_string_pretty(&summary)? + "\n";
        output::write_file(dir, "summary.json", &text)?;
        Ok::<(), SweepError>(())
    })?;
    let wall_time = start.elapsed().as_secs_f64();
    let run_wall_sum = rows.iter().map(|(_, s)| s["wall_time_s"].as_f64().unwrap_or(0.0)).sum();
    Ok(SweepReport {
        out_dir,
        runs: rows.len(),
        jobs,
        jobs_capped_from,
        wall_time,
        run_wall_sum,
        csv: table(&file, &rows),
    })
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
    r.values.iter().map(|(n, v)| format!("{n}={}", format_value(*v))).collect::<Vec<_>>().join(", ")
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
fn is_scenario_metric(rows: &[(RunSpec, serde_json::Value)], m: &str) -> bool {
    rows.first().is_some_and(|(_, s)| s["metrics"].get(m).is_some())
}

/// A run's number for a sweep metric: a `[[metric]]`'s value, a recorded signal's largest value.
fn metric_number(summary: &serde_json::Value, m: &str) -> Option<f64> {
    match summary["metrics"].get(m) {
        Some(v) => v["value"].as_f64(),
        None => summary["signals"][m]["max"].as_f64(),
    }
}

/// One plot per swept parameter and metric, `METRIC_vs_PARAMETER`: at each value of the
/// parameter the mean, smallest and largest metric over the runs with that value (in `grid` mode
/// the other parameters vary among them, as thesis Table 7.3 and Fig. 7.22 average them).
fn metric_plots(
    file: &SweepFile,
    rows: &[(RunSpec, serde_json::Value)],
) -> Result<Vec<(String, String)>, SweepError> {
    use output::plot::{Line, Panel};
    let mut out = Vec::new();
    for key in file.values.keys() {
        for m in &file.metrics {
            let mut at: BTreeMap<u64, (f64, Vec<f64>)> = BTreeMap::new();
            for (r, s) in rows {
                let (Some((_, x)), Some(v)) = (r.values.iter().find(|(n, _)| n == key), metric_number(s, m))
                else {
                    continue;
                };
                if v.is_finite() {
                    at.entry(x.to_bits()).or_insert((*x, Vec::new())).1.push(v);
                }
            }
            let mut points: Vec<(f64, f64, f64, f64)> = at
                .values()
                .map(|(x, vs)| {
                    let mean = vs.iter().sum::<f64>() / vs.len() as f64;
                    let lo = vs.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = vs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    (*x, mean, lo, hi)
                })
                .collect();
            if points.is_empty() {
                continue;
            }
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            let first = rows.first().map(|(_, s)| s);
            let (unit, what) = match first.and_then(|s| s["metrics"].get(m)) {
                Some(v) => (v["unit"].as_str().unwrap_or("").to_string(), m.clone()),
                None => (
                    first.and_then(|s| s["signals"][m]["unit"].as_str()).unwrap_or("").to_string(),
                    format!("largest {m}"),
                ),
            };
            let line = |label: &str, f: &dyn Fn(&(f64, f64, f64, f64)) -> f64| Line {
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
            let svg = output::plot::xy_panel_svg(&panel, (900, 420), key)?;
            out.push((format!("{}_vs_{}", output::format::slug(m), output::format::slug(key)), svg));
        }
    }
    Ok(out)
}

/// `sweep.csv`: one row per run.
fn table(file: &SweepFile, rows: &[(RunSpec, serde_json::Value)]) -> String {
    let mut header: Vec<String> = vec!["run".into()];
    header.extend(file.values.keys().cloned());
    for m in &file.metrics {
        if is_scenario_metric(rows, m) {
            let unit = rows.first().and_then(|(_, s)| s["metrics"][m]["unit"].as_str()).unwrap_or("");
            header.push(format!("{m} [{unit}]"));
            continue;
        }
        let unit = rows
            .first()
            .and_then(|(_, s)| s["signals"][m]["unit"].as_str().map(str::to_string))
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
    for (k, (r, s)) in rows.iter().enumerate() {
        let mut f: Vec<String> = vec![format!("{:03}", k + 1)];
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
