//! Running a prepared scenario: integration with recording and a progress bar, then the result
//! folder (see [`crate::output`]).

mod error;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde_json::json;

use crate::analysis::metrics::{self, MetricSpec, MetricValue, StepExtremes};
use crate::output::plot::{self, Line, Panel};
use crate::output::{self, csv, format, html, ArrayRecorder, Extremes, OutputError, Profile, Recording};
use crate::scenario::{Prepared, ScenarioFile, Source};
use crate::solve::{self, Method, Outcome};

pub use error::RunError;

/// What a finished run reports.
#[derive(Clone, Debug)]
pub struct Report {
    /// The result folder.
    pub out_dir: PathBuf,
    pub outcome: Outcome,
    /// Seconds of wall time spent integrating.
    pub wall_time: f64,
    pub samples: usize,
    /// The contents of `summary.json`.
    pub summary: serde_json::Value,
    /// The run's warnings, as in `summary.json`'s `warnings`: the integrator's and the recording's.
    pub warnings: Vec<String>,
    /// The scenario's `[[metric]]` tables with their values, in the scenario's order.
    pub metrics: Vec<(MetricSpec, MetricValue)>,
}

/// How to show progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressMode {
    /// A bar on stderr once a run has taken a second, if stderr is a terminal.
    Auto,
    Hidden,
}

/// The default result folder of a scenario: `results/<name>`.
/// The name was checked with [`crate::output::folder::result_name_problem`] when it was read.
pub fn default_out_dir(name: &str) -> PathBuf {
    Path::new("results").join(name)
}

/// The integrator settings as JSON.
fn integrator_json(p: &Prepared) -> serde_json::Value {
    let s = &p.settings;
    let finite = |v: f64| if v.is_finite() { json!(v) } else { serde_json::Value::Null };
    let mut v = match &s.method {
        Method::Rk4 { step } | Method::Verlet { step } => json!({ "method": s.method.name(), "step": step }),
        Method::Adaptive(a) | Method::Rodas(a) => {
            let mut v = json!({
                "method": s.method.name(),
                "rtol": a.rtol,
                "atol": a.atol,
                "max_step": finite(a.max_step),
                "initial_step": a.initial_step,
            });
            // The nominal magnitudes as the scenario gave them (a few keys), not one per state.
            let nominal = &p.effective.integrator.nominal;
            if !nominal.is_empty() {
                v["nominal"] = json!(nominal);
            }
            v
        }
    };
    v["event_tol"] = json!(s.event_tol);
    v["record_interval"] = json!(s.record_interval);
    v
}

/// The text of the result's `scenario.toml`: the scenario as given, with a note of any overrides.
fn scenario_copy(p: &Prepared) -> String {
    if p.overrides.is_empty() {
        return p.source.text.clone();
    }
    let mut s = format!(
        "# Run with the command-line overrides {}; the scenario as given follows. summary.json has the values used.\n",
        p.overrides.to_args().join(" ")
    );
    s.push_str(&p.source.text);
    s
}

/// The text of a scenario written by a command rather than a file, as TOML.
pub fn scenario_text(file: &ScenarioFile, note: &str) -> Result<String, RunError> {
    let body = toml::to_string(file)?;
    Ok(format!("# {note}\n{body}"))
}

/// The most event markers a time panel draws: a run whose slip leaves its range thousands of
/// times would otherwise paint the panel grey.
pub const MAX_MARKERS: usize = 40;

/// The plot panels of a run, with the run's `events` as markers on every panel. Each line's
/// legend gives the signal's description from the model file, its name and its unit; the axis
/// takes the unit the signals share (with an SI prefix when drawn).
pub fn panels(p: &Prepared, rec: &Recording, events: &[solve::EventRecord]) -> Vec<Panel> {
    let docs = p.system.output_docs();
    let mut markers: Vec<(f64, String)> = events
        .iter()
        .take(MAX_MARKERS)
        // The component that fired and the time to the millisecond: the description's condition
        // and source line are in summary.json and the terminal's event list.
        .map(|e| {
            let who = e.description.split(':').next().unwrap_or("event");
            (e.time, format!("{} {:.3} s", format::shorten(who, 30), e.time))
        })
        .collect();
    // The scenario's own steps (a jam's onset, a load step) are no events of the model, but a
    // reader looks for them as for a trip.
    for (k, name) in p.system.input_names().iter().enumerate().take(p.inputs.len()) {
        for t in p.inputs.steps_of(k).into_iter().filter(|&t| t <= p.settings.t_end) {
            markers.push((t, format!("{name} step {t:.3} s")));
        }
    }
    markers.sort_by(|a, b| a.0.total_cmp(&b.0));
    markers.truncate(MAX_MARKERS);
    p.plots
        .iter()
        .map(|spec| {
            let unit_of = |k: usize| if spec.per_unit { "pu".to_string() } else { p.signals[k].unit.clone() };
            let lines = spec
                .signals
                .iter()
                .map(|&k| {
                    let s = &p.signals[k];
                    let scale = if spec.per_unit { s.base.unwrap_or(1.0) } else { 1.0 };
                    let doc = match s.source {
                        crate::output::SignalSource::Output(o) => docs.get(o).cloned().unwrap_or_default(),
                        _ => String::new(),
                    };
                    let unit = format::unit_text(&unit_of(k));
                    let what = match (doc.is_empty(), unit.is_empty()) {
                        (true, true) => s.name.clone(),
                        (true, false) => format!("{} [{unit}]", s.name),
                        (false, true) => format!("{doc} ({})", s.name),
                        (false, false) => format!("{doc} ({}, {unit})", s.name),
                    };
                    Line {
                        label: format::shorten(&what, 70),
                        points: rec.column(k).into_iter().map(|(t, v)| (t, v / scale)).collect(),
                    }
                })
                .collect();
            let mut units: Vec<String> = spec.signals.iter().map(|&k| unit_of(k)).collect();
            units.dedup();
            let names: Vec<&str> = spec.signals.iter().map(|&k| p.signals[k].name.as_str()).collect();
            let (y_label, unit) = if units.len() == 1 {
                let u = if units[0] == "1" { String::new() } else { units[0].clone() };
                let label = format::shorten(&names.join(", "), 40);
                if u.is_empty() {
                    (label, String::new())
                } else {
                    (label, u)
                }
            } else {
                let shown: Vec<String> = units
                    .iter()
                    .filter(|u| !u.is_empty() && *u != "1")
                    .map(|u| format!("[{}]", format::unit_text(u)))
                    .collect();
                (shown.join(", "), String::new())
            };
            Panel {
                title: spec.title.clone(),
                y_label,
                unit,
                lines,
                markers: markers.clone(),
                window: spec.window,
            }
        })
        .collect()
}

/// Runs the scenario and writes its result folder to `out` (default `results/<name>`).
pub fn execute(p: Prepared, out: Option<&Path>, mode: ProgressMode) -> Result<Report, RunError> {
    execute_recorded(p, out, mode).map(|(report, _)| report)
}

/// [`execute`], also returning the recorded samples (as `signals.csv` holds them, every digit):
/// what a study comparing runs sample by sample (`afc timestep`) reads.
pub fn execute_recorded(
    mut p: Prepared,
    out: Option<&Path>,
    mode: ProgressMode,
) -> Result<(Report, Recording), RunError> {
    let out_dir = out.map(Path::to_path_buf).unwrap_or_else(|| default_out_dir(&p.name));
    // Locked before the run, so that a second writer of the folder fails before it computes.
    let lock = output::OutputLock::acquire(&out_dir)?;
    let signals = p.signals.clone();
    // The arrays are streamed into a scratch folder beside the result while the run goes.
    let scratch = if p.arrays.is_empty() { None } else { Some(lock.scratch()?) };
    let mut arrays: Vec<ArrayRecorder> = match &scratch {
        Some(dir) => {
            p.arrays.iter().map(|a| ArrayRecorder::create(a, dir.path())).collect::<Result<_, _>>()?
        }
        None => Vec::new(),
    };
    let start = Instant::now();
    let (outcome, rec, profiles, extremes, steps) =
        integrate_recording(&mut p, &signals, &mut arrays, mode, start)?;
    let wall_time = start.elapsed().as_secs_f64();
    let mut array_files: Vec<(String, PathBuf, Option<plot::Rendered>)> = Vec::new();
    for a in arrays.iter_mut() {
        let path = a.finish()?;
        array_files.push((a.spec.name.clone(), path, snapshot_plot(a)?));
    }

    let (mut summary, mut warnings) = summary_json(&p, &signals, &rec, &extremes, &outcome, wall_time);
    let values = metrics::evaluate(&p.metrics, &rec, &steps, &profiles);
    for (spec, v) in p.metrics.iter().zip(&values) {
        if v.value.is_nan() {
            warnings.push(format!(
                "the metric `{}` ({}) has no value: its window holds no finite recorded value",
                spec.name, spec.description
            ));
        }
    }
    if !p.metrics.is_empty() {
        summary["metrics"] = metrics::summary(&p.metrics, &values);
        summary["warnings"] = json!(warnings);
    }
    if !profiles.is_empty() {
        let map: serde_json::Map<String, serde_json::Value> =
            profiles.iter().map(|pr| (pr.spec.name.clone(), pr.summary())).collect();
        summary["profiles"] = serde_json::Value::Object(map);
    }
    let profile_files: Vec<(String, String, plot::Rendered)> = profiles
        .iter()
        .map(|pr| -> Result<(String, String, plot::Rendered), RunError> {
            Ok((pr.spec.name.clone(), pr.csv(), profile_plot(pr)?))
        })
        .collect::<Result<_, _>>()?;
    if !arrays.is_empty() {
        let map: serde_json::Map<String, serde_json::Value> =
            arrays.iter().map(|a| (a.spec.name.clone(), a.summary())).collect();
        summary["arrays"] = serde_json::Value::Object(map);
    }
    if !p.groups.is_empty() {
        let groups: Vec<serde_json::Value> =
            p.groups.iter().map(|(param, el)| json!({ "param": param, "elements": el })).collect();
        summary["groups"] = json!(groups);
    }
    let psd_files = psd_results(&p, &signals, &rec, &out_dir, &mut summary)?;
    let summary_text = serde_json::to_string_pretty(&summary)? + "\n";
    let page = report_page(&p, &summary, &outcome.events, &warnings, &values);
    let files = ResultFiles {
        profiles: &profile_files,
        psds: &psd_files,
        arrays: &array_files,
        summary: &summary_text,
        page,
    };
    write_results(&p, &lock, &signals, &rec, &outcome.events, files)?;
    drop(scratch);
    drop(lock);
    let metrics = p.metrics.iter().cloned().zip(values).collect();
    let samples = rec.len();
    Ok((Report { out_dir, outcome, wall_time, samples, summary, warnings, metrics }, rec))
}

/// Integrates the prepared run, recording its signals and profiles and tracking the signals'
/// extremes at every accepted step, with a progress bar on a terminal (`mode`) once the run has
/// taken more than a second since `start`.
fn integrate_recording(
    p: &mut Prepared,
    signals: &[output::Signal],
    arrays: &mut [ArrayRecorder],
    mode: ProgressMode,
    start: Instant,
) -> Result<(Outcome, Recording, Vec<Profile>, Extremes, StepExtremes), RunError> {
    let mut rec = Recording::new(signals.len());
    // The extremes between recorded samples, of the recorded signals only (no indexed outputs):
    // states and inputs at every accepted step's end and event, the outputs as well at every one
    // but with Verlet, at every fourth. Verlet's step costs one right-hand side, and the outputs
    // of the conveyors cost about as much again (they evaluate the chain's forces), so that every
    // step would nearly double its run time (measured on afc_fc_startup); every fourth step
    // (2.5e-4 s at Verlet's 6.2e-5 s) keeps the cost near a quarter of that and the sampling four
    // times finer than the conveyors' 1 ms recording. The other methods take four or more
    // right-hand sides a step.
    let output_stride: u64 = if matches!(p.settings.method, Method::Verlet { .. }) { 4 } else { 1 };
    let mut extremes = Extremes::new(signals.len());
    let metric_specs = p.metrics.clone();
    let mut steps = StepExtremes::new(&metric_specs);
    let mut step_row = vec![0.0; signals.len()];
    let mut step_y = Vec::new();
    let mut calls = 0u64;
    let mut observe = |sys: &dyn crate::system::System, t: f64, x: &[f64], u: &[f64]| {
        calls += 1;
        let with_outputs = calls.is_multiple_of(output_stride);
        output::record::sample_some(signals, sys, t, x, u, &mut step_y, &mut step_row, with_outputs);
        extremes.fold(t, &step_row);
        steps.fold(&metric_specs, t, &step_row);
    };
    let mut profiles: Vec<Profile> = p.profiles.iter().map(Profile::new).collect();
    let mut row = vec![0.0; signals.len()];
    let mut y = Vec::new();
    let show = mode == ProgressMode::Auto && std::io::stderr().is_terminal();
    let mut bar: Option<indicatif::ProgressBar> = None;
    let label = p.name.clone();
    let outcome = {
        let mut record = |sys: &dyn crate::system::System, t: f64, x: &[f64], u: &[f64]| {
            output::record::sample(signals, sys, t, x, u, &mut y, &mut row);
            rec.push(t, &row);
            for prof in profiles.iter_mut() {
                prof.sample(sys, t, x, u);
            }
        };
        let mut progress = |frac: f64| {
            if !show {
                return;
            }
            if bar.is_none() && start.elapsed().as_secs_f64() > 1.0 && frac < 0.9 {
                let mut b = indicatif::ProgressBar::with_draw_target(
                    Some(1000),
                    indicatif::ProgressDrawTarget::hidden(),
                )
                .with_elapsed(start.elapsed())
                .with_position((frac * 1000.0) as u64)
                .with_message(label.clone());
                if let Ok(style) = indicatif::ProgressStyle::with_template(
                    "{msg} [{bar:40}] {percent:>3}% {elapsed} elapsed, eta {eta}",
                ) {
                    b = b.with_style(style.progress_chars("=> "));
                }
                b.set_draw_target(indicatif::ProgressDrawTarget::stderr());
                bar = Some(b);
            }
            if let Some(b) = &bar {
                b.set_position((frac * 1000.0) as u64);
            }
        };
        let times = output::arrays::all_times(&p.arrays);
        let mut at = |sys: &dyn crate::system::System, t: f64, x: &[f64], u: &[f64]| {
            for a in arrays.iter_mut() {
                a.sample(sys, t, x, u);
            }
        };
        let extra: Option<(&[f64], &mut solve::Recorder<'_>)> =
            if times.is_empty() { None } else { Some((&times, &mut at)) };
        let r = solve::integrate_at_times(
            &mut *p.system,
            &p.inputs,
            &p.x0,
            &p.settings,
            &mut record,
            Some(&mut observe),
            extra,
            &mut progress,
        );
        if let Some(b) = &bar {
            b.finish_and_clear();
        }
        r.map_err(|source| RunError::Failed { origin: p.source.origin.clone(), source })?
    };
    Ok((outcome, rec, profiles, extremes, steps))
}

/// The run's `summary.json` without the profiles and spectra (the scenario, the integrator's
/// statistics, the true extremes of every signal, the event log and the warnings), and the
/// warnings: the integrator's, then one per signal that the recording interval aliases.
fn summary_json(
    p: &Prepared,
    signals: &[output::Signal],
    rec: &Recording,
    extremes: &Extremes,
    outcome: &Outcome,
    wall_time: f64,
) -> (serde_json::Value, Vec<String>) {
    let mut warnings: Vec<String> = outcome.warnings.iter().map(|w| w.to_string()).collect();
    let mut sig_json = serde_json::Map::new();
    for (k, s) in signals.iter().enumerate() {
        let recorded = output::record::stats(rec, k);
        let st = extremes.widen(k, &recorded);
        warnings.extend(output::record::alias_warning(
            &s.name,
            &s.unit,
            p.settings.record_interval,
            &recorded,
            &st,
        ));
        sig_json.insert(
            s.name.clone(),
            json!({
                "unit": s.unit,
                "base": s.base,
                "min": st.min,
                "t_min": st.t_min,
                "max": st.max,
                "t_max": st.t_max,
                "recorded_min": recorded.min,
                "recorded_max": recorded.max,
                "final": st.final_value,
                "non_finite": st.non_finite,
            }),
        );
    }
    let events: Vec<serde_json::Value> = outcome
        .events
        .iter()
        .map(|e| json!({ "time": e.time, "event": e.index, "description": e.description }))
        .collect();
    // The ten states that led the most error tests, with their share of all tests.
    let tests: u64 = outcome.step_limiters.iter().map(|l| l.tests).sum();
    let names = p.system.state_names();
    let step_limiters: Vec<serde_json::Value> = outcome
        .step_limiters
        .iter()
        .take(10)
        .map(|l| {
            let name = names.get(l.state).cloned().unwrap_or_else(|| format!("#{}", l.state + 1));
            json!({ "state": name, "error_tests": l.tests, "share": l.tests as f64 / tests as f64 })
        })
        .collect();
    // Verlet's stiff states (solve::VERLET_STIFF), by name, with their diagonal entry and h*D.
    let state_names = if outcome.stiff_states.is_empty() { Vec::new() } else { p.system.state_names() };
    let stiff_states: Vec<serde_json::Value> = outcome
        .stiff_states
        .iter()
        .map(|&(i, d)| {
            json!({
                "state": state_names.get(i).cloned().unwrap_or_else(|| format!("x[{i}]")),
                "D": d,
                "h_D": outcome.fixed_step.map(|h| h * d),
            })
        })
        .collect();
    let summary = json!({
        "scenario": p.name,
        "description": p.description,
        "system": p.system_spec,
        "system_path": p.system_path.as_ref().map(|x| x.display().to_string()),
        "model": p.system.name(),
        "t_end": p.settings.t_end,
        "integrator": integrator_json(p),
        "overrides": p.overrides.to_args(),
        "wall_time_s": wall_time,
        "rhs_evals": outcome.stats.rhs_evals,
        "steps": outcome.stats.steps,
        "rejected_steps": outcome.stats.rejected,
        "fixed_step": outcome.fixed_step,
        "stability_bound": outcome.stability_bound,
        "stiff_states": stiff_states,
        "events_applied": outcome.stats.events,
        "jacobian_evals": outcome.stats.jac_evals,
        "lu_factorisations": outcome.stats.lu_factorisations,
        "error_tests": tests,
        "step_limiters": step_limiters,
        "samples": rec.len(),
        "signals": sig_json,
        "events": events,
        "warnings": warnings,
    });
    (summary, warnings)
}

/// The spectra of recorded signals (`[[psd]]`), from the recording in memory: their files, each
/// with the folder `psd_<signal>/` it goes into, and their summaries added to `summary["psd"]`.
fn psd_results(
    p: &Prepared,
    signals: &[output::Signal],
    rec: &Recording,
    out_dir: &Path,
    summary: &mut serde_json::Value,
) -> Result<Vec<(String, crate::analysis::psd::PsdFiles)>, RunError> {
    let mut psd_files: Vec<(String, crate::analysis::psd::PsdFiles)> = Vec::new();
    let mut psd_json = serde_json::Map::new();
    for spec in &p.psds {
        let s = &signals[spec.signal];
        let series = crate::analysis::psd::Series {
            column: format!("{} [{}]", s.name, s.unit),
            unit: s.unit.clone(),
            times: rec.times.clone(),
            values: (0..rec.len()).map(|row| rec.value(row, spec.signal)).collect(),
        };
        let mut options = spec.options.clone();
        options.result_dir = out_dir.to_path_buf();
        let psd = crate::analysis::psd::analyse_series(&options, series).map_err(|source| RunError::Psd {
            origin: p.source.origin.clone(),
            name: s.name.clone(),
            source: Box::new(source),
        })?;
        let folder = crate::analysis::psd::default_folder(&s.name);
        let mut entry = psd.summary();
        entry["folder"] = json!(folder);
        psd_json.insert(s.name.clone(), entry);
        psd_files.push((folder, psd.files()?));
    }
    if !psd_json.is_empty() {
        summary["psd"] = serde_json::Value::Object(psd_json);
    }
    Ok(psd_files)
}

/// The files of a run besides its signals and panels, rendered before the folder is written: per
/// profile its name, CSV and plot; per spectrum its folder and files; per array its name, its
/// streamed CSV in the scratch folder and its snapshot plot.
struct ResultFiles<'a> {
    profiles: &'a [(String, String, plot::Rendered)],
    psds: &'a [(String, crate::analysis::psd::PsdFiles)],
    arrays: &'a [(String, PathBuf, Option<plot::Rendered>)],
    summary: &'a str,
    /// `report.html` without its figures, which are added as they are written.
    page: html::Page,
}

/// Writes the result folder atomically: signals, the scenario, the plots, the profiles, the
/// spectra, the arrays, the report page and, last, the summary.
fn write_results(
    p: &Prepared,
    lock: &output::OutputLock,
    signals: &[output::Signal],
    rec: &Recording,
    events: &[solve::EventRecord],
    files: ResultFiles<'_>,
) -> Result<(), OutputError> {
    let panels = panels(p, rec, events);
    let copy = scenario_copy(p);
    let title = if p.description.is_empty() {
        p.name.clone()
    } else {
        format!("{}: {}", p.name, format::shorten(&p.description, 90))
    };
    let mut page = files.page;
    let figure = |caption: &str, rendered: &plot::Rendered| html::FigureEntry {
        caption: caption.to_string(),
        svg: rendered.svg.clone(),
    };
    output::write_locked(lock, |dir| {
        output::write_with(dir, "signals.csv", |w| csv::write_csv(signals, rec, w))?;
        output::write_file(dir, "scenario.toml", &copy)?;
        if !panels.is_empty() {
            let overview = plot::Overview { title: &title, panels: &panels, width: 1000, panel_height: 260 };
            let rendered = plot::render(&overview)?;
            rendered.write(dir, "plots/overview")?;
            page.figures.push(figure("all panels on one time axis", &rendered));
        }
        for (k, panel) in panels.iter().enumerate() {
            let rendered = plot::render(&plot::TimePanel { panel, size: (900, 420) })?;
            rendered.write(dir, &format!("plots/{:02}_{}", k + 1, format::slug(&panel.title)))?;
            page.figures.push(figure(&panel.title, &rendered));
        }
        for (name, csv, rendered) in files.profiles {
            output::write_file(dir, &format!("profiles/{name}.csv"), csv)?;
            rendered.write(dir, &format!("plots/profile_{name}"))?;
            page.figures.push(figure(&format!("profile `{name}`"), rendered));
        }
        for (folder, psd) in files.psds {
            psd.write(&dir.join(folder))?;
            page.figures.push(figure(&format!("power spectral density ({folder})"), &psd.plot));
        }
        for (name, csv, rendered) in files.arrays {
            output::move_file(dir, &format!("arrays/{name}.csv"), csv)?;
            if let Some(rendered) = rendered {
                rendered.write(dir, &format!("plots/snapshots_{name}"))?;
                page.figures.push(figure(&format!("`{name}` along the chain at chosen times"), rendered));
            }
        }
        output::write_file(dir, "report.html", &html::html(&page))?;
        // The summary goes last; write_locked adds the mark once everything is written.
        output::write_file(dir, "summary.json", files.summary)
    })
}

/// `report.html`'s content but the figures: the scenario's description, its metrics (as the
/// terminal prints them), the warnings, the events, the integrator's statistics, every signal's
/// extremes and the scenario as run, all read from what the run wrote to `summary`.
fn report_page(
    p: &Prepared,
    summary: &serde_json::Value,
    events: &[solve::EventRecord],
    warnings: &[String],
    values: &[metrics::MetricValue],
) -> html::Page {
    let sig = |x: f64| format::format_sig(x, format::SIG_DIGITS);
    let metrics = html::Table {
        caption: String::new(),
        columns: vec!["metric".into(), "value".into(), "what".into()],
        rows: p
            .metrics
            .iter()
            .zip(values)
            .map(|(spec, v)| {
                let (value, unit) = metrics::display(spec, v);
                vec![
                    spec.name.clone(),
                    format!("{value} {unit}").trim().to_string(),
                    spec.description.clone(),
                ]
            })
            .collect(),
    };
    let events = html::Table {
        caption: String::new(),
        columns: vec!["time [s]".into(), "event".into()],
        rows: events.iter().map(|e| vec![format!("{:.6}", e.time), e.description.clone()]).collect(),
    };
    let text = |v: &serde_json::Value| match v {
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Number(n) => n.as_f64().map_or(n.to_string(), sig),
        serde_json::Value::Null => "-".to_string(),
        other => other.to_string(),
    };
    let mut integrator: Vec<html::Row> = Vec::new();
    if let Some(settings) = summary["integrator"].as_object() {
        integrator.extend(settings.iter().map(|(k, v)| vec![k.clone(), text(v)]));
    }
    for key in [
        "t_end",
        "wall_time_s",
        "steps",
        "rejected_steps",
        "rhs_evals",
        "jacobian_evals",
        "lu_factorisations",
        "events_applied",
        "fixed_step",
        "stability_bound",
        "samples",
    ] {
        if !summary[key].is_null() {
            integrator.push(vec![key.to_string(), text(&summary[key])]);
        }
    }
    for (key, name) in [("stiff_states", "state"), ("step_limiters", "state")] {
        if let Some(list) = summary[key].as_array().filter(|l| !l.is_empty()) {
            let names: Vec<String> = list.iter().take(5).map(|e| text(&e[name])).collect();
            integrator.push(vec![key.to_string(), names.join(", ")]);
        }
    }
    let mut signals: Vec<html::Row> = Vec::new();
    if let Some(map) = summary["signals"].as_object() {
        for (name, v) in map {
            let t = format::SignalText::of(v);
            signals.push(vec![name.clone(), t.unit, t.min, t.max, t.t_max, t.last]);
        }
    }
    html::Page {
        title: p.name.clone(),
        description: p.description.clone(),
        metrics,
        warnings: warnings.to_vec(),
        figures: Vec::new(),
        events,
        integrator: html::Table {
            caption: String::new(),
            columns: vec!["statistic".into(), "value".into()],
            rows: integrator,
        },
        signals: html::Table {
            caption: String::new(),
            columns: vec![
                "signal".into(),
                "unit".into(),
                "min".into(),
                "max".into(),
                "time of max [s]".into(),
                "final".into(),
            ],
            rows: signals,
        },
        scenario: scenario_copy(p),
    }
}

/// The plot of a profile: the largest value in each bin (per unit when the profile has a base)
/// against the bin's middle position, with the marks.
pub fn profile_plot(pr: &Profile) -> Result<plot::Rendered, OutputError> {
    let s = &pr.spec;
    let scale = s.base.unwrap_or(1.0);
    let points: Vec<(f64, f64)> = (0..s.bins)
        .map(|b| {
            let (a, z) = pr.bin_range(b);
            (0.5 * (a + z), if pr.max[b].is_finite() { pr.max[b] / scale } else { f64::NAN })
        })
        .collect();
    let unit = if s.base.is_some() { "pu".to_string() } else { s.value_unit.clone() };
    let panel = Panel {
        title: s.title.clone(),
        y_label: format!("largest {}", s.value_name),
        unit,
        lines: vec![Line { label: format!("{} max", s.value_name), points }],
        ..Default::default()
    };
    let x_label = if s.position_unit.is_empty() {
        s.position_name.clone()
    } else {
        format!("{} [{}]", s.position_name, s.position_unit)
    };
    plot::render(&plot::ProfilePlot {
        panel: &panel,
        size: (1000, 420),
        x_label: &x_label,
        length: s.length,
        marks: &s.marks,
    })
}

/// An array's snapshot plot (`None` without a profile to draw it along): per recorded time, the largest value in each of its
/// profile's bins (per unit with the profile's base) against the bin's middle, with the profile's
/// marks, one line per time (the same drawing as the profile's envelope, [`profile_plot`]).
pub fn snapshot_plot(a: &ArrayRecorder) -> Result<Option<plot::Rendered>, OutputError> {
    let Some(sp) = &a.spec.plot else {
        return Ok(None);
    };
    let scale = sp.base.unwrap_or(1.0);
    let width = sp.length / sp.bins as f64;
    let lines = a
        .bin_max
        .iter()
        .map(|(t, bins)| Line {
            label: format!("t = {} s", format::format_number(*t)),
            points: bins.iter().enumerate().map(|(b, v)| ((b as f64 + 0.5) * width, v / scale)).collect(),
        })
        .collect();
    let unit = if sp.base.is_some() { "pu".to_string() } else { a.spec.unit.clone() };
    let panel = Panel {
        title: sp.title.clone(),
        y_label: a.spec.value_name.clone(),
        unit,
        lines,
        ..Default::default()
    };
    let x_label = if sp.position_unit.is_empty() {
        sp.position_name.clone()
    } else {
        format!("{} [{}]", sp.position_name, sp.position_unit)
    };
    plot::render(&plot::ProfilePlot {
        panel: &panel,
        size: (1000, 420),
        x_label: &x_label,
        length: sp.length,
        marks: &sp.marks,
    })
    .map(Some)
}

/// Loads `afc run`'s scenario, applies the overrides and runs it.
pub fn run_scenario(
    name_or_path: &str,
    overrides: crate::scenario::Overrides,
    out: Option<&Path>,
    mode: ProgressMode,
) -> Result<Report, RunError> {
    let path = crate::scenario::find(name_or_path)?;
    let (file, source) = crate::scenario::load(&path)?;
    let prepared = crate::scenario::prepare(file, source, overrides)?;
    execute(prepared, out, mode)
}

/// The options of `afc simulate`.
#[derive(Clone, Debug, Default)]
pub struct SimulateArgs {
    pub file: PathBuf,
    pub t_end: f64,
    pub sets: Vec<String>,
    /// `NAME=t0:v0,t1:v1,...` or `NAME=VALUE`.
    pub inputs: Vec<String>,
    pub method: Option<String>,
    pub step: Option<f64>,
    pub rtol: Option<f64>,
    pub atol: Option<f64>,
    pub interval: Option<f64>,
    pub out: Option<PathBuf>,
}

/// Refuses `afc simulate` flags that contradict each other: `--set` and `--input` for the same
/// input, and integrator flags that the chosen method ignores.
fn check_flags(args: &SimulateArgs) -> Result<(), RunError> {
    for set in &args.sets {
        let name = crate::system::assigned_key(set);
        if let Some(input) =
            args.inputs.iter().find(|i| i.split_once('=').is_some_and(|(n, _)| n.trim() == name))
        {
            return Err(RunError::SetAndInput { set: set.clone(), input: input.clone() });
        }
    }
    let method = match &args.method {
        Some(m) => crate::scenario::MethodName::parse(m).map_err(|e| crate::scenario::ScenarioError::At {
            at: format!("--method {m}"),
            source: Box::new(e),
        })?,
        None => crate::scenario::MethodName::default(),
    };
    let given = |flag: &'static str, v: Option<f64>| v.map(|v| (flag, v));
    let ignored = if method.is_fixed_step() {
        given("--rtol", args.rtol).or(given("--atol", args.atol))
    } else {
        given("--step", args.step)
    };
    match ignored {
        Some((flag, value)) => Err(RunError::FlagIgnored {
            flag,
            value,
            method: method.name(),
            applies_to: if method.is_fixed_step() { "adaptive and rodas" } else { "rk4 and verlet" },
        }),
        None => Ok(()),
    }
}

/// `afc simulate`: a model file at run time, every input at its default unless given a schedule.
pub fn simulate(args: &SimulateArgs, mode: ProgressMode) -> Result<Report, RunError> {
    if !args.file.is_file() {
        return Err(crate::system::missing_model_file(args.file.clone()).into());
    }
    let path = std::fs::canonicalize(&args.file)
        .map_err(|source| RunError::Canonicalize { path: args.file.clone(), source })?;
    let stem =
        path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "model".to_string());
    let mut file = ScenarioFile {
        name: Some(stem.clone()),
        description: format!("afc simulate {}", args.file.display()),
        system: path.display().to_string(),
        t_end: args.t_end,
        ..Default::default()
    };
    check_flags(args)?;
    for text in &args.inputs {
        let (name, sched) = text.split_once('=').ok_or_else(|| RunError::InputForm(text.clone()))?;
        let s = crate::solve::Schedule::parse_cli(sched)
            .map_err(|source| RunError::Input { text: text.clone(), source })?;
        if file.inputs.insert(name.trim().to_string(), crate::scenario::schedule_value(&s)).is_some() {
            return Err(RunError::InputTwice { text: text.clone(), name: name.trim().to_string() });
        }
    }
    if let Some(m) = &args.method {
        file.integrator.method = Some(crate::scenario::MethodName::parse(m).map_err(|e| {
            crate::scenario::ScenarioError::At { at: format!("--method {m}"), source: Box::new(e) }
        })?);
    }
    file.integrator.step = args.step;
    file.integrator.rtol = args.rtol;
    file.integrator.atol = args.atol;
    file.record.interval = args.interval;
    let source = Source {
        origin: "afc simulate".to_string(),
        base_dir: PathBuf::from("."),
        stem,
        text: String::new(),
    };
    let overrides =
        crate::scenario::Overrides { sets: args.sets.clone(), t_end: None, method: None, step: None };
    let mut prepared = crate::scenario::prepare(file, source, overrides)?;
    // The result's scenario.toml is the scenario this command amounts to, overrides merged.
    prepared.source.text = scenario_text(
        &prepared.effective,
        "Written by afc simulate; `afc run` on this file repeats the run.",
    )?;
    prepared.overrides = Default::default();
    execute(prepared, args.out.as_deref(), mode)
}
