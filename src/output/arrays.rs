//! Whole arrays over time (`[[array]]`): every element of an indexed output or of an array state at
//! chosen times or at an interval, streamed row by row to `arrays/NAME.csv` ([`ArrayRecorder`]), and
//! the per-bin values along a `[[profile]]`'s positions at those times for the snapshot plot.
//!
//! The recorder is called by the integrator at exactly the array's times
//! ([`crate::solve::integrate_at_times`]): on a step's end when one lands there, otherwise on the
//! step's interpolant, as the regular samples of `signals.csv` are. Rows go straight to a file, so
//! that memory stays at one row however long the recording; only the snapshot plot's per-bin values
//! (at most [`MAX_PLOT_TIMES`] rows of `bins` numbers) are kept.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use super::format::{csv_field, format_number};
use super::OutputError;
use crate::system::System;

/// The most times a snapshot plot draws (one line each, with a legend entry).
pub const MAX_PLOT_TIMES: usize = 12;

/// Where an array's elements come from.
#[derive(Clone, Debug, PartialEq)]
pub enum ArraySource {
    /// An indexed output, by index into the system's indexed outputs.
    Output(usize),
    /// An array state: the indices of its elements' states, element 1 first.
    State(Vec<usize>),
}

/// The profile a snapshot plot bins the array's values along: a `[[profile]]`'s positions, bins,
/// base and marks.
#[derive(Clone, Debug, PartialEq)]
pub struct SnapshotPlot {
    /// The `[[profile]]`'s name, for the file name and the summary.
    pub profile: String,
    pub title: String,
    /// The indexed output of the positions.
    pub position: usize,
    pub position_name: String,
    pub position_unit: String,
    pub length: f64,
    pub bins: usize,
    pub base: Option<f64>,
    pub marks: Vec<(f64, String)>,
}

/// A checked `[[array]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct ArraySpec {
    /// The file name stem: `arrays/NAME.csv`.
    pub name: String,
    /// The array's name as the scenario gives it (`chain.T_link`, `chain.v`).
    pub value_name: String,
    pub unit: String,
    pub source: ArraySource,
    /// The number of elements.
    pub size: usize,
    /// The times to record at, increasing, inside the run.
    pub times: Vec<f64>,
    /// The interval the times were made from, when they were (for the summary).
    pub interval: Option<f64>,
    pub plot: Option<SnapshotPlot>,
}

impl ArraySpec {
    /// The CSV header: `time_s`, then `NAME[i] [unit]` per element.
    pub fn header(&self) -> String {
        let mut out = String::from("time_s");
        for e in 1..=self.size {
            let col = if self.unit.is_empty() {
                format!("{}[{e}]", self.value_name)
            } else {
                format!("{}[{e}] [{}]", self.value_name, self.unit)
            };
            out.push(',');
            out.push_str(&csv_field(&col));
        }
        out.push('\n');
        out
    }
}

/// The times of an interval recording: `from + j * interval` for every `j` with the time not after
/// `to`, each rounded to 12 significant digits as the recording clock rounds its times, so that an
/// interval equal to `[record] interval` gives the times of `signals.csv`.
pub fn interval_times(from: f64, to: f64, interval: f64) -> Vec<f64> {
    let n = (((to - from) / interval) * (1.0 + 1e-12)).floor().max(0.0) as u64;
    (0..=n)
        .map(|j| {
            let t = from + j as f64 * interval;
            format!("{t:.11e}").parse::<f64>().unwrap_or(t).min(to)
        })
        .collect()
}

/// The union of the arrays' times, increasing, each once: what the integrator is asked to stop at.
pub fn all_times(specs: &[ArraySpec]) -> Vec<f64> {
    let mut v: Vec<f64> = specs.iter().flat_map(|s| s.times.iter().copied()).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// One array being recorded: its file, written as the run goes, and its snapshot plot's values.
pub struct ArrayRecorder {
    pub spec: ArraySpec,
    file: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
    /// The index of the next of `spec.times`.
    next: usize,
    /// The rows written.
    pub rows: usize,
    values: Vec<f64>,
    positions: Vec<f64>,
    line: String,
    /// Per plotted time, per bin, the largest element value in the bin (NaN for an empty bin).
    pub bin_max: Vec<(f64, Vec<f64>)>,
    /// The first write error; the run reports it when it ends.
    error: Option<std::io::Error>,
}

impl ArrayRecorder {
    /// Starts the array's file `NAME.csv` in `dir` (a scratch folder) with its header.
    pub fn create(spec: &ArraySpec, dir: &Path) -> Result<ArrayRecorder, OutputError> {
        let path = dir.join(format!("{}.csv", spec.name));
        let f = std::fs::File::create(&path)
            .map_err(|source| OutputError::Write { path: path.clone(), source })?;
        let mut file = std::io::BufWriter::with_capacity(1 << 16, f);
        file.write_all(spec.header().as_bytes())
            .map_err(|source| OutputError::Write { path: path.clone(), source })?;
        let n_pos = if spec.plot.is_some() { spec.size } else { 0 };
        Ok(ArrayRecorder {
            spec: spec.clone(),
            file,
            path,
            next: 0,
            rows: 0,
            values: vec![0.0; spec.size],
            positions: vec![0.0; n_pos],
            line: String::new(),
            bin_max: Vec::new(),
            error: None,
        })
    }

    /// Takes the array at `t` if `t` is its next time: writes its row and, for a snapshot plot, its
    /// per-bin values.
    pub fn sample(&mut self, sys: &dyn System, t: f64, x: &[f64], u: &[f64]) {
        if self.spec.times.get(self.next) != Some(&t) {
            return;
        }
        self.next += 1;
        match &self.spec.source {
            ArraySource::Output(k) => sys.array_output(*k, t, x, u, &mut self.values),
            ArraySource::State(idx) => {
                for (v, &i) in self.values.iter_mut().zip(idx) {
                    *v = x[i];
                }
            }
        }
        self.line.clear();
        self.line.push_str(&format_number(t));
        for &v in &self.values {
            let _ = write!(self.line, ",{}", format_number(v));
        }
        self.line.push('\n');
        if self.error.is_none() {
            if let Err(e) = self.file.write_all(self.line.as_bytes()) {
                self.error = Some(e);
            }
        }
        self.rows += 1;
        if let Some(p) = &self.spec.plot {
            sys.array_output(p.position, t, x, u, &mut self.positions);
            let mut bins = vec![f64::NAN; p.bins];
            for (&v, &pos) in self.values.iter().zip(&self.positions) {
                if !(pos >= 0.0 && pos < p.length && v.is_finite()) {
                    continue;
                }
                // The bin rule of [`super::Profile::bin_of`].
                let b = ((pos / p.length * p.bins as f64) as usize).min(p.bins - 1);
                if bins[b].is_nan() || v > bins[b] {
                    bins[b] = v;
                }
            }
            self.bin_max.push((t, bins));
        }
    }

    /// Flushes the file; the first error of the run, if any.
    pub fn finish(&mut self) -> Result<PathBuf, OutputError> {
        let flushed = self.file.flush();
        match self.error.take().map_or(flushed, Err) {
            Ok(()) => Ok(self.path.clone()),
            Err(source) => Err(OutputError::Write { path: self.path.clone(), source }),
        }
    }

    /// The `arrays` entry of `summary.json`.
    pub fn summary(&self) -> serde_json::Value {
        let s = &self.spec;
        serde_json::json!({
            "value": s.value_name,
            "unit": s.unit,
            "elements": s.size,
            "rows": self.rows,
            "interval": s.interval,
            "times": if s.interval.is_none() { serde_json::json!(s.times) } else { serde_json::Value::Null },
            "csv": format!("arrays/{}.csv", s.name),
            "plot": s.plot.as_ref().map(|_| format!("plots/snapshots_{}.svg", s.name)),
        })
    }
}
