//! `afc timestep`: the time-step study of thesis §7.6 as a command.
//!
//! The thesis chose its RK4 step by running the jam at that step and at a finer one and comparing
//! the drive trends and the peak chain tension. This module does the same for any scenario and any
//! of afc's methods: the scenario runs at a ladder of fixed steps (rk4, verlet) or of relative
//! tolerances (adaptive, rodas) per method, each run is compared with one reference run (the
//! finest run of the first method, or `--reference METHOD:VALUE`), and the cost of each run is
//! taken from its own integrator statistics. The error of a run is
//!
//! - per chosen metric (a `[[metric]]` of the scenario, or a recorded signal, whose largest value
//!   counts): the absolute and the relative difference from the reference's value;
//! - over all recorded signals: the largest, over the signals, of the largest absolute difference
//!   from the reference on the recording's sample grid, divided by the range (max - min) of the
//!   reference's signal. All runs of one scenario share the sample grid (`[record] interval`);
//!   where a run's samples differ, the run is interpolated linearly onto the reference's times.
//!
//! From the signal errors along each method's ladder comes the observed order of convergence: per
//! run, `ln(e_coarser / e) / ln(x_coarser / x)` against the next coarser run of the method (`x` the
//! step taken, or the tolerance), and per method, the least-squares slope of `ln e` against `ln x`
//! over its runs with a non-zero error.
//!
//! A run that does not finish because its step is beyond its method's stability bound, or whose
//! states became non-finite, is a row with the status `unstable` and the message; any other failure
//! is `failed`. Neither stops the study, except for the reference run, without which nothing can be
//! compared.
//!
//! The runs go to a rayon pool as a sweep's do. Each run's wall time is its own integration timer
//! (`wall_time_s` of its summary.json: integration only, not the writing of its folder); runs that
//! share the cores disturb each other's timings, so `--jobs 1` gives the timings to quote.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde_json::json;

use super::{thread_pool, worker_count, SweepError};
use crate::output::{self, format, plot, Recording};
use crate::run::{self, ProgressMode, RunError};
use crate::scenario::{self, MethodName, Overrides, ScenarioFile, Source};
use crate::solve::{SolveError, DEFAULT_RK4_STEP, DEFAULT_VERLET_STEP};

/// The factors of a method's own step (or tolerance) that make its default ladder, coarse to fine.
pub const STEP_FACTORS: [f64; 5] = [4.0, 2.0, 1.0, 0.5, 0.25];
/// The default tolerance ladder of the adaptive and stiff methods, coarse to fine.
pub const DEFAULT_TOLERANCES: [f64; 5] = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7];
/// `atol / rtol` when the scenario's own method gives no tolerances: that of the defaults
/// (1e-8 / 1e-6).
pub const DEFAULT_ATOL_RATIO: f64 = 1e-2;

/// What `afc timestep` is asked for, as given on the command line.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// A built-in scenario name or a scenario file.
    pub scenario: String,
    /// The methods (`--method`, repeatable or comma-separated); empty: the scenario's own.
    pub methods: Vec<String>,
    /// `--steps` as given: comma-separated steps in s for rk4 and verlet.
    pub steps: Option<String>,
    /// `--tolerances` as given: comma-separated relative tolerances for adaptive and rodas.
    pub tolerances: Option<String>,
    /// The metrics compared (`--metric`); empty: the scenario's `[[metric]]`s.
    pub metrics: Vec<String>,
    /// `--reference METHOD:VALUE`.
    pub reference: Option<String>,
    /// `--end T`: the end time of every run.
    pub t_end: Option<f64>,
    /// `--set NAME=VALUE` for every run.
    pub sets: Vec<String>,
    /// The result folder (default `results/<scenario>_timestep`).
    pub out: Option<PathBuf>,
    /// Runs at once (default every core).
    pub jobs: Option<usize>,
}

/// One run of a study: a method with its step in s (rk4, verlet) or its relative tolerance
/// (adaptive, rodas).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setting {
    pub method: MethodName,
    pub value: f64,
}

impl Setting {
    /// `rk4 step 1e-5 s` or `adaptive rtol 1e-6`, for messages and legends.
    pub fn label(&self) -> String {
        if self.method.is_fixed_step() {
            format!("{} step {} s", self.method.name(), format::format_number(self.value))
        } else {
            format!("{} rtol {}", self.method.name(), format::format_number(self.value))
        }
    }

    /// The run's folder under `runs/`: `rk4_1e-5`.
    fn folder(&self) -> String {
        format!("{}_{}", self.method.name(), format::format_number(self.value).replace('+', ""))
    }

    fn same(&self, other: &Setting) -> bool {
        self.method == other.method && (self.value - other.value).abs() <= 1e-12 * self.value.abs()
    }
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    Ok,
    /// Refused or stopped for instability (a step beyond the stability bound, non-finite states or
    /// recorded values); the message says which.
    Unstable(String),
    /// Any other failure, with its message.
    Failed(String),
}

impl Status {
    pub fn name(&self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Unstable(_) => "unstable",
            Status::Failed(_) => "failed",
        }
    }

    pub fn message(&self) -> &str {
        match self {
            Status::Ok => "",
            Status::Unstable(m) | Status::Failed(m) => m,
        }
    }
}

/// A metric's value in one run and its difference from the reference's.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricError {
    pub value: Option<f64>,
    pub abs_error: Option<f64>,
    /// `abs_error / |reference value|`; absent when the reference value is zero.
    pub rel_error: Option<f64>,
}

/// One row of the study.
#[derive(Clone, Debug)]
pub struct Row {
    pub setting: Setting,
    /// The absolute tolerance of an adaptive or stiff run.
    pub atol: Option<f64>,
    /// Whether the setting is on the ladder (false for a `--reference` run outside it).
    pub in_ladder: bool,
    pub is_reference: bool,
    pub status: Status,
    /// The step the fixed-step run took (Verlet's can be below the one asked for).
    pub step_taken: Option<f64>,
    /// The fixed-step methods' stability bound at the start.
    pub stability_bound: Option<f64>,
    /// The run's own integration wall time, s.
    pub wall_time: Option<f64>,
    pub rhs_evals: Option<u64>,
    pub steps: Option<u64>,
    pub rejected: Option<u64>,
    pub jac_evals: Option<u64>,
    /// The largest relative difference over all recorded signals (see the module docs), and the
    /// signal it is largest for.
    pub signal_error: Option<f64>,
    pub worst_signal: Option<String>,
    /// The observed order against the next coarser run of the same method.
    pub order: Option<f64>,
    pub metrics: Vec<MetricError>,
}

impl Row {
    /// The x of the convergence plot and of the orders: the step taken, or the tolerance.
    fn x(&self) -> f64 {
        self.step_taken.unwrap_or(self.setting.value)
    }
}

/// A finished study.
pub struct Report {
    pub out_dir: PathBuf,
    pub scenario: String,
    pub t_end: f64,
    pub reference: Setting,
    /// The metrics compared, with their units.
    pub metrics: Vec<(String, String)>,
    pub rows: Vec<Row>,
    /// Per method: the least-squares order over its ladder, when two or more runs have an error.
    pub orders: Vec<(MethodName, Option<f64>)>,
    pub jobs: usize,
    pub wall_time: f64,
    /// The text of timestep.csv.
    pub csv: String,
}

fn invalid(text: String) -> SweepError {
    SweepError::Invalid(text)
}

fn parse_method(text: &str) -> Result<MethodName, SweepError> {
    MethodName::parse(text.trim()).map_err(|e| invalid(format!("--method {}: {e}", text.trim())))
}

/// A comma-separated list of positive numbers (`--steps`, `--tolerances`); `what` names one.
fn parse_list(flag: &str, text: &str, what: &str) -> Result<Vec<f64>, SweepError> {
    let mut out = Vec::new();
    for part in text.split(',') {
        let part = part.trim();
        let v: f64 = part.parse().map_err(|_| {
            invalid(format!("{flag} {text}: `{part}` is not a number; give {what}s separated by commas, like 4e-5,2e-5,1e-5"))
        })?;
        if !(v.is_finite() && v > 0.0) {
            return Err(invalid(format!("{flag} {text}: {part} is not a positive {what}")));
        }
        if out.iter().any(|&w: &f64| (w - v).abs() <= 1e-12 * v) {
            return Err(invalid(format!("{flag} {text}: {part} is given twice")));
        }
        out.push(v);
    }
    // Coarse to fine, so that each run's order is taken against the one before it.
    out.sort_by(|a, b| b.total_cmp(a));
    Ok(out)
}

/// `METHOD:VALUE`, as `--reference` takes it.
fn parse_reference(text: &str) -> Result<Setting, SweepError> {
    let (m, v) = text.split_once(':').ok_or_else(|| {
        invalid(format!("--reference {text}: expected METHOD:VALUE, like rk4:1e-6 or adaptive:1e-9"))
    })?;
    let method = MethodName::parse(m.trim()).map_err(|e| invalid(format!("--reference {text}: {e}")))?;
    let what = if method.is_fixed_step() { "step in s" } else { "relative tolerance" };
    let value: f64 = v
        .trim()
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite() && *v > 0.0)
        .ok_or_else(|| invalid(format!("--reference {text}: `{}` is not a positive {what}", v.trim())))?;
    Ok(Setting { method, value })
}

/// The plan of a study: the scenario, the runs and what they are compared in.
struct Plan {
    file: ScenarioFile,
    source: Source,
    overrides: Overrides,
    name: String,
    settings: Vec<(Setting, bool)>,
    reference: Setting,
    /// The tolerance ratio `atol / rtol` and the scenario's own `max_step` and `initial_step`, for
    /// the adaptive and stiff runs.
    atol_ratio: f64,
    own_adaptive: Option<(Option<f64>, Option<f64>)>,
    metrics: Vec<String>,
}

impl Plan {
    /// The scenario with its `[integrator]` table replaced by `s`.
    fn file_for(&self, s: &Setting) -> ScenarioFile {
        let mut f = self.file.clone();
        let ig = &mut f.integrator;
        ig.method = Some(s.method);
        if s.method.is_fixed_step() {
            (ig.step, ig.rtol, ig.atol, ig.max_step, ig.initial_step) =
                (Some(s.value), None, None, None, None);
            ig.nominal.clear();
        } else {
            ig.step = None;
            ig.rtol = Some(s.value);
            ig.atol = Some(s.value * self.atol_ratio);
            (ig.max_step, ig.initial_step) = self.own_adaptive.unwrap_or((None, None));
        }
        f
    }

    fn atol_of(&self, s: &Setting) -> Option<f64> {
        (!s.method.is_fixed_step()).then_some(s.value * self.atol_ratio)
    }

    /// The prepared run of `s`, its scenario.toml the scenario it amounts to.
    fn prepare(&self, s: &Setting) -> Result<scenario::Prepared, SweepError> {
        let mut p = scenario::prepare(self.file_for(s), self.source.clone(), self.overrides.clone())
            .map_err(|e| invalid(format!("{}: {}: {e}", self.source.origin, s.label())))?;
        p.source.text = run::scenario_text(
            &p.effective,
            &format!("Written by afc timestep ({}); `afc run` on this file repeats the run.", s.label()),
        )
        .map_err(|e| invalid(e.to_string()))?;
        p.overrides = Overrides::default();
        Ok(p)
    }
}

/// Reads the scenario and the options into a plan; every run is prepared (checked) once, so that a
/// bad value stops the study before any run starts.
fn plan(opts: &Options) -> Result<Plan, SweepError> {
    let path = scenario::find(&opts.scenario)?;
    let (file, source) = scenario::load(&path)?;
    let own = file.integrator.clone();
    let own_method = own.method.unwrap_or_default();
    let mut methods: Vec<MethodName> = Vec::new();
    for text in opts.methods.iter().flat_map(|m| m.split(',')) {
        let m = parse_method(text)?;
        if methods.contains(&m) {
            return Err(invalid(format!("--method {}: the method is given twice", text.trim())));
        }
        methods.push(m);
    }
    if methods.is_empty() {
        methods.push(own_method);
    }
    let steps = opts.steps.as_deref().map(|t| parse_list("--steps", t, "step in s")).transpose()?;
    let tolerances = opts
        .tolerances
        .as_deref()
        .map(|t| parse_list("--tolerances", t, "relative tolerance"))
        .transpose()?;
    let names = |fixed: bool| {
        methods.iter().filter(|m| m.is_fixed_step() == fixed).map(|m| m.name()).collect::<Vec<_>>()
    };
    if let (Some(_), true) = (&steps, names(true).is_empty()) {
        return Err(invalid(format!(
            "--steps: none of the methods ({}) takes a fixed step; --steps applies to rk4 and verlet, --tolerances to adaptive and rodas",
            names(false).join(", ")
        )));
    }
    if let (Some(_), true) = (&tolerances, names(false).is_empty()) {
        return Err(invalid(format!(
            "--tolerances: none of the methods ({}) takes a tolerance; --tolerances applies to adaptive and rodas, --steps to rk4 and verlet",
            names(true).join(", ")
        )));
    }
    let own_adaptive = (!own_method.is_fixed_step()).then_some((own.max_step, own.initial_step));
    let atol_ratio = match (own_method.is_fixed_step(), own.rtol, own.atol) {
        (false, Some(r), Some(a)) if r > 0.0 => a / r,
        _ => DEFAULT_ATOL_RATIO,
    };
    let mut settings: Vec<(Setting, bool)> = Vec::new();
    for &m in &methods {
        let ladder: Vec<f64> = if m.is_fixed_step() {
            match &steps {
                Some(s) => s.clone(),
                None => {
                    let base = match (own.step, own_method == m, m) {
                        (Some(h), true, _) => h,
                        (_, _, MethodName::Verlet) => DEFAULT_VERLET_STEP,
                        _ => DEFAULT_RK4_STEP,
                    };
                    STEP_FACTORS.iter().map(|f| f * base).collect()
                }
            }
        } else {
            tolerances.clone().unwrap_or_else(|| DEFAULT_TOLERANCES.to_vec())
        };
        settings.extend(ladder.into_iter().map(|value| (Setting { method: m, value }, true)));
    }
    let reference = match opts.reference.as_deref() {
        Some(text) => parse_reference(text)?,
        None => settings
            .iter()
            .filter(|(s, _)| s.method == methods[0])
            .map(|(s, _)| *s)
            .min_by(|a, b| a.value.total_cmp(&b.value))
            .ok_or_else(|| invalid("afc timestep: no runs".into()))?,
    };
    if !settings.iter().any(|(s, _)| s.same(&reference)) {
        settings.push((reference, false));
    }
    let overrides = Overrides { sets: opts.sets.clone(), t_end: opts.t_end, method: None, step: None };
    let mut plan = Plan {
        file,
        source,
        overrides,
        name: String::new(),
        settings,
        reference,
        atol_ratio,
        own_adaptive,
        metrics: opts.metrics.clone(),
    };
    for (k, (s, _)) in plan.settings.iter().enumerate() {
        let p = plan.prepare(s)?;
        if k > 0 {
            continue;
        }
        plan.name = p.name.clone();
        let signals: Vec<&str> = p.signals.iter().map(|s| s.name.as_str()).collect();
        let metrics: Vec<&str> = p.metrics.iter().map(|s| s.name.as_str()).collect();
        for (j, m) in plan.metrics.iter().enumerate() {
            if plan.metrics[..j].contains(m) {
                return Err(invalid(format!("--metric {m}: the metric is given twice")));
            }
            if !signals.contains(&m.as_str()) && !metrics.contains(&m.as_str()) {
                return Err(invalid(format!(
                    "--metric {m}: `{m}` is neither a [[metric]] nor a recorded signal of scenario `{}`; its metrics are: {}; its recorded signals are: {}",
                    p.name,
                    format::list_names(&metrics),
                    format::list_names(&signals)
                )));
            }
        }
        if plan.metrics.is_empty() {
            plan.metrics = metrics.iter().map(|s| s.to_string()).collect();
        }
    }
    Ok(plan)
}

/// What one run gave before the comparison.
struct Outcome {
    status: Status,
    summary: Option<serde_json::Value>,
    recording: Option<Recording>,
    signal_names: Vec<String>,
}

/// Whether a failed run failed for instability: a step beyond the bound, or non-finite values.
fn is_instability(e: &SolveError) -> bool {
    matches!(
        e,
        SolveError::Rk4Unstable { .. }
            | SolveError::Diverged { .. }
            | SolveError::NotFinite { .. }
            | SolveError::DerivativeNotFinite { .. }
            | SolveError::VerletBound { .. }
    )
}

fn run_one(plan: &Plan, s: &Setting, dir: &Path) -> Result<Outcome, SweepError> {
    let p = plan.prepare(s)?;
    let signal_names: Vec<String> = p.signals.iter().map(|s| s.name.clone()).collect();
    match run::execute_recorded(p, Some(dir), ProgressMode::Hidden) {
        Ok((report, rec)) => {
            let non_finite: u64 = report.summary["signals"]
                .as_object()
                .map(|m| m.values().filter_map(|v| v["non_finite"].as_u64()).sum())
                .unwrap_or(0);
            let status = if non_finite > 0 {
                Status::Unstable(format!("{non_finite} recorded values are not finite"))
            } else {
                Status::Ok
            };
            Ok(Outcome { status, summary: Some(report.summary), recording: Some(rec), signal_names })
        }
        Err(RunError::Failed { source, .. }) => {
            let status = if is_instability(&source) {
                Status::Unstable(source.to_string())
            } else {
                Status::Failed(source.to_string())
            };
            Ok(Outcome { status, summary: None, recording: None, signal_names })
        }
        Err(e) => Err(SweepError::TimestepRun { setting: s.label(), source: Box::new(e) }),
    }
}

/// The value of `rec`'s signal `k` at time `t`, linear between samples (the times increase).
fn value_at(rec: &Recording, k: usize, t: f64) -> f64 {
    let times = &rec.times;
    let i = times.partition_point(|&x| x < t);
    if i < times.len() && (times[i] - t).abs() <= 1e-12 * t.abs().max(1.0) {
        return rec.value(i, k);
    }
    if i == 0 || i >= times.len() {
        return f64::NAN;
    }
    let (t0, t1) = (times[i - 1], times[i]);
    let w = (t - t0) / (t1 - t0);
    rec.value(i - 1, k) * (1.0 - w) + rec.value(i, k) * w
}

/// The largest difference of `run` from `reference` over every signal (see the module docs), with
/// the name of the signal it is largest for. Infinite when the run has a non-finite value where
/// the reference has a finite one.
fn signal_error(reference: &Recording, run: &Recording, names: &[String]) -> (f64, Option<String>) {
    let same_grid = reference.times.len() == run.times.len()
        && reference.times.iter().zip(&run.times).all(|(a, b)| (a - b).abs() <= 1e-12 * a.abs().max(1.0));
    let mut worst = (0.0_f64, None);
    for k in 0..reference.n_signals.min(run.n_signals) {
        let col: Vec<f64> = (0..reference.len()).map(|i| reference.value(i, k)).collect();
        let (lo, hi) = col
            .iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        let range = hi - lo;
        let scale = if range > 0.0 {
            range
        } else if lo.is_finite() && lo.abs() > 0.0 {
            lo.abs()
        } else {
            1.0
        };
        let mut e = 0.0_f64;
        for (i, &y_ref) in col.iter().enumerate() {
            if !y_ref.is_finite() {
                continue;
            }
            let y = if same_grid { run.value(i, k) } else { value_at(run, k, reference.times[i]) };
            let d = if y.is_finite() { (y - y_ref).abs() / scale } else { f64::INFINITY };
            e = e.max(d);
        }
        if e > worst.0 || worst.1.is_none() {
            worst = (e, names.get(k).cloned());
        }
    }
    worst
}

/// A run's value of metric `m`: a `[[metric]]`'s value, else the recorded signal's largest value.
fn metric_value(summary: &serde_json::Value, m: &str) -> Option<f64> {
    match summary["metrics"].get(m) {
        Some(v) => v["value"].as_f64(),
        None => summary["signals"][m]["max"].as_f64(),
    }
    .filter(|v| v.is_finite())
}

fn metric_unit(summary: &serde_json::Value, m: &str) -> String {
    match summary["metrics"].get(m) {
        Some(v) => v["unit"].as_str().unwrap_or(""),
        None => summary["signals"][m]["unit"].as_str().unwrap_or(""),
    }
    .to_string()
}

/// The least-squares slope of `ln e` against `ln x` over the points with a positive error and at
/// least two distinct x.
fn fitted_order(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, e)| *x > 0.0 && *e > 0.0 && e.is_finite())
        .map(|(x, e)| (x.ln(), e.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx <= 1e-24 {
        return None;
    }
    Some(pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx)
}

/// What the written folder was made of: the rows, the metrics with their units, the wall time.
type Finished = (Vec<Row>, Vec<(String, String)>, f64);

/// Runs the study and writes its folder: `timestep.csv`, `summary.json`, `plots/convergence.svg`
/// and every run's result folder under `runs/`.
// One function from the plan to the written folder: the folder is written atomically, so the runs
// and everything made of them happen inside one closure, as in `run_plan`.
pub fn run(opts: &Options) -> Result<Report, SweepError> {
    let plan = plan(opts)?;
    let out_dir = match &opts.out {
        Some(o) => o.clone(),
        None => run::default_out_dir(&format!("{}_timestep", plan.name)),
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (jobs, _) =
        worker_count(opts.jobs.map(|j| (j, "--jobs")), plan.settings.len(), cores, "afc timestep")?;
    let pool = thread_pool(jobs)?;
    let start = Instant::now();
    let done = AtomicUsize::new(0);
    let total = plan.settings.len();
    let mut result: Option<Finished> = None;
    output::write_atomically(&out_dir, |dir| {
        let outcomes: Vec<Result<Outcome, SweepError>> = pool.install(|| {
            plan.settings
                .par_iter()
                .map(|(s, _)| {
                    let o = run_one(&plan, s, &dir.join("runs").join(s.folder()))?;
                    let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                    let wall = o.summary.as_ref().and_then(|v| v["wall_time_s"].as_f64());
                    match wall {
                        Some(w) => eprintln!("  [{n}/{total}] {} in {w:.2} s", s.label()),
                        None => eprintln!("  [{n}/{total}] {}: {}", s.label(), o.status.name()),
                    }
                    Ok(o)
                })
                .collect()
        });
        let outcomes: Vec<Outcome> = outcomes.into_iter().collect::<Result<_, _>>()?;
        let k_ref = plan.settings.iter().position(|(s, _)| s.same(&plan.reference)).unwrap_or(0);
        let (ref_rec, ref_summary) = match (&outcomes[k_ref].recording, &outcomes[k_ref].summary) {
            (Some(r), Some(s)) if outcomes[k_ref].status == Status::Ok => (r, s),
            _ => {
                return Err(invalid(format!(
                    "the reference run ({}) did not give a result, so no run can be compared: {}: {}; give another with --reference METHOD:VALUE",
                    plan.reference.label(),
                    outcomes[k_ref].status.name(),
                    outcomes[k_ref].status.message()
                )))
            }
        };
        let metric_units: Vec<(String, String)> =
            plan.metrics.iter().map(|m| (m.clone(), metric_unit(ref_summary, m))).collect();
        let mut rows: Vec<Row> = Vec::new();
        for (k, ((s, in_ladder), o)) in plan.settings.iter().zip(&outcomes).enumerate() {
            let sm = o.summary.as_ref();
            let u64_of = |key: &str| sm.and_then(|v| v[key].as_u64());
            let (signal_err, worst) = match (&o.recording, &o.status) {
                (Some(rec), Status::Ok) => {
                    let (e, w) = signal_error(ref_rec, rec, &o.signal_names);
                    (Some(e), w)
                }
                _ => (None, None),
            };
            let metrics = plan
                .metrics
                .iter()
                .map(|m| {
                    let v = sm.and_then(|s| metric_value(s, m));
                    let r = metric_value(ref_summary, m);
                    let abs = v.zip(r).map(|(v, r)| (v - r).abs());
                    let rel = abs.zip(r).and_then(|(a, r)| (r != 0.0).then(|| a / r.abs()));
                    MetricError { value: v, abs_error: abs, rel_error: rel }
                })
                .collect();
            rows.push(Row {
                setting: *s,
                atol: plan.atol_of(s),
                in_ladder: *in_ladder,
                is_reference: k == k_ref,
                status: o.status.clone(),
                step_taken: sm.and_then(|v| v["fixed_step"].as_f64()),
                stability_bound: sm.and_then(|v| v["stability_bound"].as_f64()),
                wall_time: sm.and_then(|v| v["wall_time_s"].as_f64()),
                rhs_evals: u64_of("rhs_evals"),
                steps: u64_of("steps"),
                rejected: u64_of("rejected_steps"),
                jac_evals: u64_of("jacobian_evals"),
                signal_error: signal_err,
                worst_signal: worst,
                order: None,
                metrics,
            });
        }
        local_orders(&mut rows);
        let csv = table(&rows, &metric_units);
        output::write_file(dir, "timestep.csv", &csv)?;
        let orders = method_orders(&rows);
        convergence_plot(&plan.name, &rows, &orders)?.write(dir, "plots/convergence")?;
        let wall = start.elapsed().as_secs_f64();
        let summary = json!({
            "scenario": plan.name,
            "t_end": plan.overrides.t_end.unwrap_or(plan.file.t_end),
            "set": plan.overrides.sets,
            "reference": plan.reference.label(),
            "metrics": metric_units.iter().map(|(m, u)| json!({"name": m, "unit": u})).collect::<Vec<_>>(),
            "jobs": jobs,
            "wall_time_s": wall,
            "run_wall_time": "each run's own integration timer (its summary.json's wall_time_s); runs sharing the cores (jobs > 1) slow each other",
            "signal_error": "largest over the recorded signals of max |y - y_ref| / (max y_ref - min y_ref) on the sample grid",
            "orders": orders.iter().map(|(m, o)| json!({"method": m.name(), "order": o})).collect::<Vec<_>>(),
            "runs": rows.iter().map(|r| json!({
                "method": r.setting.method.name(),
                "value": r.setting.value,
                "atol": r.atol,
                "folder": format!("runs/{}", r.setting.folder()),
                "reference": r.is_reference,
                "in_ladder": r.in_ladder,
                "status": r.status.name(),
                "message": r.status.message(),
                "step_taken": r.step_taken,
                "stability_bound": r.stability_bound,
                "wall_time_s": r.wall_time,
                "rhs_evals": r.rhs_evals,
                "steps": r.steps,
                "signal_error": r.signal_error,
                "worst_signal": r.worst_signal,
                "order": r.order,
                "metrics": plan.metrics.iter().zip(&r.metrics).map(|(m, e)| (m.clone(), json!({
                    "value": e.value, "abs_error": e.abs_error, "rel_error": e.rel_error,
                }))).collect::<serde_json::Map<_, _>>(),
            })).collect::<Vec<_>>(),
        });
        output::write_file(dir, "summary.json", &(serde_json::to_string_pretty(&summary)? + "\n"))?;
        result = Some((rows, metric_units, wall));
        Ok::<(), SweepError>(())
    })?;
    let (rows, metrics, wall_time) = result.ok_or_else(|| invalid("afc timestep: no result".into()))?;
    let orders = method_orders(&rows);
    let csv = table(&rows, &metrics);
    Ok(Report {
        out_dir,
        scenario: plan.name.clone(),
        t_end: plan.overrides.t_end.unwrap_or(plan.file.t_end),
        reference: plan.reference,
        metrics,
        rows,
        orders,
        jobs,
        wall_time,
        csv,
    })
}

/// Each ladder run's order against the next coarser finished run of its method with a distinct x.
fn local_orders(rows: &mut [Row]) {
    let n = rows.len();
    for k in 0..n {
        if !rows[k].in_ladder {
            continue;
        }
        let Some(e) = rows[k].signal_error.filter(|e| *e > 0.0) else { continue };
        let x = rows[k].x();
        let coarser = (0..k).rev().find(|&j| {
            rows[j].in_ladder
                && rows[j].setting.method == rows[k].setting.method
                && rows[j].signal_error.is_some_and(|e| e > 0.0)
                && rows[j].x() > x * (1.0 + 1e-9)
        });
        if let Some(j) = coarser {
            let (ej, xj) = (rows[j].signal_error.unwrap_or(f64::NAN), rows[j].x());
            rows[k].order = Some((ej / e).ln() / (xj / x).ln()).filter(|o| o.is_finite());
        }
    }
}

/// Per method (in the order of the rows), the least-squares order over its finished ladder runs.
fn method_orders(rows: &[Row]) -> Vec<(MethodName, Option<f64>)> {
    let mut methods: Vec<MethodName> = Vec::new();
    for r in rows.iter().filter(|r| r.in_ladder) {
        if !methods.contains(&r.setting.method) {
            methods.push(r.setting.method);
        }
    }
    methods
        .into_iter()
        .map(|m| {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.in_ladder && r.setting.method == m)
                .filter_map(|r| r.signal_error.map(|e| (r.x(), e)))
                .collect();
            (m, fitted_order(&pts))
        })
        .collect()
}

fn opt_f(v: Option<f64>) -> String {
    v.map(|v| format!("{v:?}")).unwrap_or_default()
}

fn opt_u(v: Option<u64>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}

/// `timestep.csv`: one row per run, every digit.
fn table(rows: &[Row], metrics: &[(String, String)]) -> String {
    let mut header: Vec<String> = [
        "method",
        "step [s]",
        "rtol",
        "atol",
        "role",
        "status",
        "step_taken [s]",
        "stability_bound [s]",
        "wall_time [s]",
        "rhs_evals",
        "steps",
        "rejected_steps",
        "jacobian_evals",
        "signal_error",
        "worst_signal",
        "order",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for (m, u) in metrics {
        header.push(format!("{m} [{u}]"));
        header.push(format!("{m} abs_error [{u}]"));
        header.push(format!("{m} rel_error"));
    }
    header.push("message".into());
    let mut out = header.iter().map(|h| format::csv_field(h)).collect::<Vec<_>>().join(",") + "\n";
    for r in rows {
        let fixed = r.setting.method.is_fixed_step();
        let role = match (r.in_ladder, r.is_reference) {
            (true, true) => "ladder, reference",
            (true, false) => "ladder",
            (false, _) => "reference",
        };
        let mut f: Vec<String> = vec![
            r.setting.method.name().to_string(),
            if fixed { opt_f(Some(r.setting.value)) } else { String::new() },
            if fixed { String::new() } else { opt_f(Some(r.setting.value)) },
            opt_f(r.atol),
            role.to_string(),
            r.status.name().to_string(),
            opt_f(r.step_taken),
            opt_f(r.stability_bound),
            r.wall_time.map(|v| format!("{v:.4}")).unwrap_or_default(),
            opt_u(r.rhs_evals),
            opt_u(r.steps),
            opt_u(r.rejected),
            opt_u(r.jac_evals),
            opt_f(r.signal_error),
            r.worst_signal.clone().unwrap_or_default(),
            opt_f(r.order),
        ];
        for e in &r.metrics {
            f.extend([opt_f(e.value), opt_f(e.abs_error), opt_f(e.rel_error)]);
        }
        f.push(r.status.message().to_string());
        out.push_str(&f.iter().map(|x| format::csv_field(x)).collect::<Vec<_>>().join(","));
        out.push('\n');
    }
    out
}

/// The legend of a method's line: its name and its observed order.
fn legend(m: MethodName, orders: &[(MethodName, Option<f64>)]) -> String {
    match orders.iter().find(|(n, _)| *n == m).and_then(|(_, o)| *o) {
        Some(o) => format!("{} (observed order {})", m.name(), format::format_sig(o, 3)),
        None => format!("{} (no observed order)", m.name()),
    }
}

/// `plots/convergence.svg` and `.png`: the signal error against the step (fixed-step methods), against the
/// tolerance (adaptive and stiff methods) and against the wall time (all), log-log, one line per
/// method. The reference run (error zero) cannot be drawn on a log axis and is left out.
fn convergence_plot(
    scenario: &str,
    rows: &[Row],
    orders: &[(MethodName, Option<f64>)],
) -> Result<plot::Rendered, SweepError> {
    use plot::{Line, LogChart};
    let methods: Vec<MethodName> = orders.iter().map(|(m, _)| *m).collect();
    let line = |m: MethodName, x: &dyn Fn(&Row) -> Option<f64>| Line {
        label: legend(m, orders),
        points: rows
            .iter()
            .filter(|r| r.in_ladder && r.setting.method == m)
            .filter_map(|r| Some((x(r)?, r.signal_error?)))
            .collect(),
    };
    let y_label = "signal error (max |y - y_ref| / range of y_ref)".to_string();
    let mut charts = Vec::new();
    let fixed: Vec<MethodName> = methods.iter().copied().filter(|m| m.is_fixed_step()).collect();
    let adaptive: Vec<MethodName> = methods.iter().copied().filter(|m| !m.is_fixed_step()).collect();
    // One style per method in every chart: its place among all the methods.
    let styles = |ms: &[MethodName]| -> Vec<usize> {
        ms.iter().map(|m| methods.iter().position(|n| n == m).unwrap_or(0)).collect()
    };
    if !fixed.is_empty() {
        charts.push(LogChart {
            title: "error against step".into(),
            x_label: "step taken [s]".into(),
            y_label: y_label.clone(),
            lines: fixed.iter().map(|&m| line(m, &|r: &Row| Some(r.x()))).collect(),
            styles: styles(&fixed),
            legend_left: true,
        });
    }
    if !adaptive.is_empty() {
        charts.push(LogChart {
            title: "error against tolerance".into(),
            x_label: "rtol".into(),
            y_label: y_label.clone(),
            lines: adaptive.iter().map(|&m| line(m, &|r: &Row| Some(r.setting.value))).collect(),
            styles: styles(&adaptive),
            legend_left: true,
        });
    }
    charts.push(LogChart {
        title: "error against cost".into(),
        x_label: "wall time [s]".into(),
        y_label,
        lines: methods.iter().map(|&m| line(m, &|r: &Row| r.wall_time)).collect(),
        styles: styles(&methods),
        legend_left: false,
    });
    let width = 560 * charts.len() as u32;
    let title = format!("{scenario}: time-step study");
    Ok(plot::render(&plot::LogLogPlot { title: &title, charts: &charts, size: (width, 480) })?)
}
