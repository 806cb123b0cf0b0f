//! `afc compare RESULT_A RESULT_B`: two result folders side by side (FC against CST, a model before
//! and after a change).
//!
//! Metrics are matched by name: each metric of either run with its value in both, the difference
//! `B - A` and the relative change `(B - A) / |A|`. Signals are matched by column: for each signal
//! both folders recorded (or each `--signal`), the largest and smallest values of each run and the
//! largest `|B - A|` over the times both runs cover, with `B` interpolated linearly to `A`'s sample
//! times (exact where the two runs share their recording grid, the usual case of one scenario run
//! twice). Each signal gets a plot with `A` and `B` overlaid, the two runs' events marked.
//!
//! The folder written (default `results/compare_A_vs_B`, atomically like every result folder):
//! `metrics.csv`, `signal_differences.csv`, `summary.json` and `plots/NN_signal.svg` and `.png`.

use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use super::results::SignalsCsv;
use super::AnalysisError;
use crate::output::format::{aligned, csv_field, format_si, format_sig, slug, SIG_DIGITS};
use crate::output::plot::{self, Line, Panel};
use crate::output::write_atomically;

/// The most events of each run marked on a plot.
const MAX_EVENTS: usize = 20;

/// What `afc compare` was asked.
#[derive(Clone, Debug, Default)]
pub struct CompareOptions {
    pub a: PathBuf,
    pub b: PathBuf,
    /// The signals to overlay (an SI signal name or a full column name such as `T_e [pu]`);
    /// every signal both folders recorded when empty.
    pub signals: Vec<String>,
    /// The output folder (default `results/compare_A_vs_B`).
    pub out: Option<PathBuf>,
}

/// One result folder as read.
#[derive(Clone, Debug)]
pub struct ResultRun {
    pub dir: PathBuf,
    /// How tables and legends name the run: its folder's name, or its path when both folders
    /// have the same name.
    pub label: String,
    pub summary: Value,
    pub csv: SignalsCsv,
}

impl ResultRun {
    fn read(dir: &Path) -> Result<ResultRun, AnalysisError> {
        let summary_path = dir.join("summary.json");
        let text = std::fs::read_to_string(&summary_path)
            .map_err(|source| AnalysisError::Read { path: summary_path.clone(), source })?;
        let summary: Value = serde_json::from_str(&text).map_err(|e| {
            AnalysisError::Invalid(format!("`{}` is not valid JSON: {e}", summary_path.display()))
        })?;
        let csv = SignalsCsv::read(&dir.join("signals.csv"))?;
        let label =
            dir.file_name().map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into_owned());
        Ok(ResultRun { dir: dir.to_path_buf(), label, summary, csv })
    }

    /// The run's events as plot markers, labelled with the run and the component that fired.
    fn markers(&self, tag: &str) -> Vec<(f64, String)> {
        self.summary["events"]
            .as_array()
            .map(|events| {
                events
                    .iter()
                    .take(MAX_EVENTS)
                    .filter_map(|e| {
                        let t = e["time"].as_f64()?;
                        let who =
                            e["description"].as_str().unwrap_or("event").split(':').next().unwrap_or("event");
                        Some((t, format!("{tag}: {who} {t:.3} s")))
                    })
                    .collect()
            })
            .unwrap_or_default()
    }
}

/// One metric in both runs.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricDiff {
    pub name: String,
    /// The metric's unit (SI or `pu`), or the two units when they differ (then no difference).
    pub unit: String,
    pub a: Option<f64>,
    pub b: Option<f64>,
    pub description: String,
}

impl MetricDiff {
    /// `B - A`, when both have a value in the same unit.
    pub fn difference(&self) -> Option<f64> {
        Some(self.b? - self.a?).filter(|_| !self.unit.contains(" / "))
    }

    /// `(B - A) / |A|`, when `A` is not zero.
    pub fn relative(&self) -> Option<f64> {
        let a = self.a?;
        self.difference().filter(|_| a != 0.0).map(|d| d / a.abs())
    }
}

/// One signal in both runs.
#[derive(Clone, Debug, PartialEq)]
pub struct SignalDiff {
    /// The signal's column in A (`T_e [N*m]`).
    pub column: String,
    pub name: String,
    pub unit: String,
    /// (smallest, largest) of the recorded samples of each run.
    pub range_a: (f64, f64),
    pub range_b: (f64, f64),
    /// The largest `|B - A|` over the common times and the time of A's sample where it is, or
    /// `None` when the runs share no time.
    pub max_abs_diff: Option<(f64, f64)>,
    /// The times both runs cover.
    pub overlap: Option<(f64, f64)>,
}

/// The two runs compared.
#[derive(Clone, Debug)]
pub struct Comparison {
    pub a: ResultRun,
    pub b: ResultRun,
    pub metrics: Vec<MetricDiff>,
    pub signals: Vec<SignalDiff>,
    /// The overlaid series of each signal, A then B, for the plots.
    series: Vec<(super::results::Series, super::results::Series)>,
}

/// The metrics of either run, in A's order then B's own.
fn metric_diffs(a: &Value, b: &Value) -> Vec<MetricDiff> {
    let empty = serde_json::Map::new();
    let ma = a["metrics"].as_object().unwrap_or(&empty);
    let mb = b["metrics"].as_object().unwrap_or(&empty);
    let mut names: Vec<&String> = ma.keys().collect();
    names.extend(mb.keys().filter(|k| !ma.contains_key(*k)));
    names
        .into_iter()
        .map(|name| {
            let (ea, eb) = (&ma.get(name), &mb.get(name));
            let unit_of = |e: &Option<&Value>| e.and_then(|v| v["unit"].as_str()).map(str::to_string);
            let unit = match (unit_of(ea), unit_of(eb)) {
                (Some(x), Some(y)) if x != y => format!("{x} / {y}"),
                (Some(x), _) | (None, Some(x)) => x,
                (None, None) => String::new(),
            };
            let value = |e: &Option<&Value>| e.and_then(|v| v["value"].as_f64());
            let description =
                ea.or(*eb).and_then(|v| v["description"].as_str()).unwrap_or_default().to_string();
            MetricDiff { name: name.clone(), unit, a: value(ea), b: value(eb), description }
        })
        .collect()
}

/// `B`'s value at time `t` by linear interpolation between its samples (`times` ascending), or
/// `None` outside them.
fn interpolate(times: &[f64], values: &[f64], t: f64) -> Option<f64> {
    let k = times.partition_point(|&x| x < t);
    if k < times.len() && times[k] == t {
        return Some(values[k]);
    }
    if k == 0 || k == times.len() {
        return None;
    }
    let (t0, t1) = (times[k - 1], times[k]);
    let w = (t - t0) / (t1 - t0);
    Some(values[k - 1] + w * (values[k] - values[k - 1]))
}

/// The recorded samples' smallest and largest finite values.
fn range(values: &[f64]) -> (f64, f64) {
    values.iter().filter(|v| v.is_finite()).fold((f64::NAN, f64::NAN), |(lo, hi), &v| {
        (if lo.is_nan() { v } else { lo.min(v) }, if hi.is_nan() { v } else { hi.max(v) })
    })
}

/// Reads both folders and compares them.
pub fn compare(opts: &CompareOptions) -> Result<Comparison, AnalysisError> {
    let mut a = ResultRun::read(&opts.a)?;
    let mut b = ResultRun::read(&opts.b)?;
    if a.label == b.label {
        a.label = a.dir.display().to_string();
        b.label = b.dir.display().to_string();
    }
    let metrics = metric_diffs(&a.summary, &b.summary);
    let names: Vec<String> = if opts.signals.is_empty() {
        let in_b = b.csv.signal_names();
        a.csv.signal_names().into_iter().filter(|n| in_b.contains(n)).collect()
    } else {
        opts.signals.clone()
    };
    if names.is_empty() {
        return Err(AnalysisError::Invalid(format!(
            "`{}` and `{}` have no signal in common: name one in each with --signal",
            a.dir.display(),
            b.dir.display()
        )));
    }
    let mut signals = Vec::new();
    let mut series = Vec::new();
    for name in &names {
        let sa = a.csv.series(name)?;
        let sb = b.csv.series(name)?;
        if sa.unit != sb.unit {
            return Err(AnalysisError::Invalid(format!(
                "`{name}` is in {} in `{}` but in {} in `{}`: compare columns of one unit (e.g. `{name} [pu]`)",
                sa.unit,
                a.dir.display(),
                sb.unit,
                b.dir.display()
            )));
        }
        let (lo, hi) = match (sa.times.first(), sa.times.last(), sb.times.first(), sb.times.last()) {
            (Some(a0), Some(a1), Some(b0), Some(b1)) => (a0.max(*b0), a1.min(*b1)),
            _ => (f64::NAN, f64::NAN),
        };
        let overlap = (lo <= hi).then_some((lo, hi));
        let mut max_abs_diff: Option<(f64, f64)> = None;
        for (&t, &va) in sa.times.iter().zip(&sa.values) {
            if overlap.is_none_or(|(lo, hi)| t < lo || t > hi) {
                continue;
            }
            if let Some(vb) = interpolate(&sb.times, &sb.values, t) {
                let d = (vb - va).abs();
                if d.is_finite() && max_abs_diff.is_none_or(|(m, _)| d > m) {
                    max_abs_diff = Some((d, t));
                }
            }
        }
        let (column_name, _) = super::results::split_column(&sa.column);
        signals.push(SignalDiff {
            column: sa.column.clone(),
            name: column_name.to_string(),
            unit: sa.unit.clone(),
            range_a: range(&sa.values),
            range_b: range(&sb.values),
            max_abs_diff,
            overlap,
        });
        series.push((sa, sb));
    }
    Ok(Comparison { a, b, metrics, signals, series })
}

/// A value with its unit at four significant digits (`1.698 MW`), `-` when absent.
fn show(v: Option<f64>, unit: &str) -> String {
    match v.filter(|x| x.is_finite()) {
        None => "-".to_string(),
        Some(x) => {
            let (text, unit) = format_si(x, unit, SIG_DIGITS);
            if unit.is_empty() {
                text
            } else {
                format!("{text} {unit}")
            }
        }
    }
}

impl Comparison {
    /// What the command prints: the two runs, the metric table, the signal table.
    pub fn report(&self) -> String {
        let scenario = |r: &ResultRun| r.summary["scenario"].as_str().unwrap_or("-").to_string();
        let mut out = format!(
            "A: {} (scenario {})\nB: {} (scenario {})\n",
            self.a.dir.display(),
            scenario(&self.a),
            self.b.dir.display(),
            scenario(&self.b)
        );
        if self.metrics.is_empty() {
            out.push_str("metrics: neither run has [[metric]]s\n");
        } else {
            out.push_str("metrics:\n");
            let mut rows = vec![vec![
                "metric".to_string(),
                "A".into(),
                "B".into(),
                "B - A".into(),
                "(B - A)/|A|".into(),
            ]];
            for m in &self.metrics {
                let unit = if m.unit.contains(" / ") { "" } else { m.unit.as_str() };
                rows.push(vec![
                    m.name.clone(),
                    show(m.a, unit),
                    show(m.b, unit),
                    show(m.difference(), unit),
                    m.relative()
                        .map_or("-".to_string(), |r| format!("{} %", format_sig(100.0 * r, SIG_DIGITS))),
                ]);
            }
            out.push_str(&aligned(&rows, &[0]));
        }
        out.push_str("signals (recorded samples; |B - A| over the times both runs cover):\n");
        let mut rows = vec![vec![
            "signal".to_string(),
            "min A".into(),
            "min B".into(),
            "max A".into(),
            "max B".into(),
            "max |B - A|".into(),
            "at t".into(),
        ]];
        for s in &self.signals {
            let unit = if s.unit == "1" { "" } else { s.unit.as_str() };
            rows.push(vec![
                s.column.clone(),
                show(Some(s.range_a.0), unit),
                show(Some(s.range_b.0), unit),
                show(Some(s.range_a.1), unit),
                show(Some(s.range_b.1), unit),
                show(s.max_abs_diff.map(|d| d.0), unit),
                s.max_abs_diff.map_or("-".to_string(), |d| format!("{} s", format_sig(d.1, SIG_DIGITS))),
            ]);
        }
        out.push_str(&aligned(&rows, &[0]));
        out
    }

    /// `metrics.csv`: one row per metric, every digit.
    pub fn metrics_csv(&self) -> String {
        let num = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:e}"));
        let mut out = String::from("metric,unit,A,B,B - A,(B - A)/|A|,description\n");
        for m in &self.metrics {
            out.push_str(&format!(
                "{},{},{},{},{},{},{}\n",
                csv_field(&m.name),
                csv_field(&m.unit),
                num(m.a),
                num(m.b),
                num(m.difference()),
                num(m.relative()),
                csv_field(&m.description)
            ));
        }
        out
    }

    /// `signal_differences.csv`: one row per signal, every digit.
    pub fn signals_csv(&self) -> String {
        let mut out =
            String::from("signal,unit,min A,min B,max A,max B,max |B - A|,time of max |B - A| [s]\n");
        for s in &self.signals {
            let (d, t) = s
                .max_abs_diff
                .map_or((String::new(), String::new()), |(d, t)| (d.to_string(), t.to_string()));
            out.push_str(&format!(
                "{},{},{},{},{},{},{d},{t}\n",
                csv_field(&s.column),
                csv_field(&s.unit),
                s.range_a.0,
                s.range_b.0,
                s.range_a.1,
                s.range_b.1
            ));
        }
        out
    }

    /// `summary.json`.
    pub fn summary(&self) -> Value {
        let finite = |x: Option<f64>| x.filter(|v| v.is_finite()).map_or(Value::Null, |v| json!(v));
        json!({
            "a": {"dir": self.a.dir.display().to_string(), "label": self.a.label, "scenario": self.a.summary["scenario"]},
            "b": {"dir": self.b.dir.display().to_string(), "label": self.b.label, "scenario": self.b.summary["scenario"]},
            "metrics": self.metrics.iter().map(|m| json!({
                "name": m.name, "unit": m.unit, "a": finite(m.a), "b": finite(m.b),
                "difference": finite(m.difference()), "relative": finite(m.relative()),
                "description": m.description,
            })).collect::<Vec<_>>(),
            "signals": self.signals.iter().map(|s| json!({
                "column": s.column, "unit": s.unit,
                "min_a": finite(Some(s.range_a.0)), "max_a": finite(Some(s.range_a.1)),
                "min_b": finite(Some(s.range_b.0)), "max_b": finite(Some(s.range_b.1)),
                "max_abs_difference": finite(s.max_abs_diff.map(|d| d.0)),
                "time_of_max_abs_difference": finite(s.max_abs_diff.map(|d| d.1)),
                "overlap": s.overlap.map(|(a, b)| json!([a, b])),
            })).collect::<Vec<_>>(),
        })
    }

    /// One panel per signal: A solid, B dashed (the second line style), both runs' events marked.
    pub fn panels(&self) -> Vec<Panel> {
        let mut markers = self.a.markers("A");
        markers.extend(self.b.markers("B"));
        markers.sort_by(|x, y| x.0.total_cmp(&y.0));
        self.signals
            .iter()
            .zip(&self.series)
            .map(|(s, (sa, sb))| {
                let line = |label: &str, x: &super::results::Series| Line {
                    label: format!("{} in {label}", s.name),
                    points: x.times.iter().copied().zip(x.values.iter().copied()).collect(),
                };
                Panel {
                    title: format!("{}: {} (A) and {} (B)", s.name, self.a.label, self.b.label),
                    y_label: s.name.clone(),
                    unit: if s.unit == "1" { String::new() } else { s.unit.clone() },
                    lines: vec![line(&self.a.label, sa), line(&self.b.label, sb)],
                    markers: markers.clone(),
                    window: None,
                }
            })
            .collect()
    }
}

/// The default output folder: `results/compare_A_vs_B` with the folders' names.
pub fn default_out(a: &Path, b: &Path) -> PathBuf {
    let name = |p: &Path| p.file_name().map_or("result".to_string(), |n| slug(&n.to_string_lossy()));
    PathBuf::from("results").join(format!("compare_{}_vs_{}", name(a), name(b)))
}

/// Runs `afc compare`: compares, writes the folder and returns what to print.
pub fn run(opts: &CompareOptions) -> Result<String, AnalysisError> {
    let c = compare(opts)?;
    let dest = opts.out.clone().unwrap_or_else(|| default_out(&opts.a, &opts.b));
    let panels = c.panels();
    let figures: Vec<plot::Rendered> = panels
        .iter()
        .map(|panel| plot::render(&plot::TimePanel { panel, size: (900, 420) }))
        .collect::<Result<_, _>>()?;
    let summary = serde_json::to_string_pretty(&c.summary())? + "\n";
    write_atomically(&dest, |dir| {
        crate::output::write_file(dir, "metrics.csv", &c.metrics_csv())?;
        crate::output::write_file(dir, "signal_differences.csv", &c.signals_csv())?;
        for (k, (s, figure)) in c.signals.iter().zip(&figures).enumerate() {
            figure.write(dir, &format!("plots/{:02}_{}", k + 1, slug(&s.name)))?;
        }
        crate::output::write_file(dir, "summary.json", &summary)
    })?;
    let mut report = c.report();
    report.push_str(&format!("wrote {}\n", dest.display()));
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_between_and_at_samples() {
        let t = [0.0, 1.0, 2.0];
        let v = [0.0, 10.0, 30.0];
        assert_eq!(interpolate(&t, &v, 1.0), Some(10.0));
        assert_eq!(interpolate(&t, &v, 1.5), Some(20.0));
        assert_eq!(interpolate(&t, &v, -0.1), None);
        assert_eq!(interpolate(&t, &v, 2.1), None);
    }

    #[test]
    fn metrics_match_by_name_and_unit() {
        let a = json!({"metrics": {"p": {"value": 2.0, "unit": "W", "description": "power"},
                                   "only_a": {"value": 1.0, "unit": "A"}}});
        let b = json!({"metrics": {"p": {"value": 3.0, "unit": "W"}, "q": {"value": 1.0, "unit": "pu"},
                                   "only_a": {"value": 5.0, "unit": "V"}}});
        let d = metric_diffs(&a, &b);
        let names: Vec<&str> = d.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["only_a", "p", "q"]);
        let p = &d[1];
        assert_eq!((p.difference(), p.relative(), p.description.as_str()), (Some(1.0), Some(0.5), "power"));
        assert_eq!(d[0].unit, "A / V");
        assert_eq!(d[0].difference(), None, "different units have no difference");
        assert_eq!((d[2].a, d[2].b, d[2].difference()), (None, Some(1.0), None));
    }
}
