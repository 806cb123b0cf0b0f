//! Reading what a run wrote: `signals.csv` as columns, for the analyses of result folders
//! (`afc psd`, `afc compare`).

use std::path::{Path, PathBuf};

use super::AnalysisError;
use crate::output::csv::split_csv;

/// One column of `signals.csv`.
#[derive(Clone, Debug)]
pub struct Series {
    /// The column name, e.g. `w_m [rad/s]`.
    pub column: String,
    /// The unit between the brackets (empty when the column has none).
    pub unit: String,
    pub times: Vec<f64>,
    pub values: Vec<f64>,
}

/// `name [unit]` -> (`name`, `unit`); a column without brackets has an empty unit.
pub fn split_column(col: &str) -> (&str, &str) {
    match col.rfind(" [") {
        Some(i) if col.ends_with(']') => (&col[..i], &col[i + 2..col.len() - 1]),
        _ => (col, ""),
    }
}

/// Picks the column of `signal` among `header` (without `time_s`): an exact column name first, else
/// the column named `signal [unit]` whose unit is not `pu` (the SI column).
fn pick_column(header: &[String], signal: &str) -> Option<usize> {
    if let Some(k) = header.iter().position(|h| h == signal) {
        return Some(k);
    }
    header.iter().position(|h| {
        let (name, unit) = split_column(h);
        name == signal && unit != "pu"
    })
}

/// A whole `signals.csv`: the column names after `time_s`, the times and each column's values.
#[derive(Clone, Debug)]
pub struct SignalsCsv {
    pub path: PathBuf,
    pub columns: Vec<String>,
    pub times: Vec<f64>,
    /// One vector per column, as long as `times`.
    pub values: Vec<Vec<f64>>,
}

impl SignalsCsv {
    /// Reads `csv_path`, checking that it starts with `time_s` and that every row is complete and
    /// numeric (the row and line are named otherwise).
    pub fn read(csv_path: &Path) -> Result<SignalsCsv, AnalysisError> {
        let text = std::fs::read_to_string(csv_path)
            .map_err(|source| AnalysisError::Read { path: csv_path.to_path_buf(), source })?;
        let mut lines = text.lines();
        let header = split_csv(
            lines
                .next()
                .ok_or_else(|| AnalysisError::Invalid(format!("`{}` is empty", csv_path.display())))?,
        );
        if header.first().map(String::as_str) != Some("time_s") {
            return Err(AnalysisError::Invalid(format!(
                "`{}`: the first column must be `time_s` (an afc signals.csv)",
                csv_path.display()
            )));
        }
        let columns = header[1..].to_vec();
        let mut times = Vec::new();
        let mut values = vec![Vec::new(); columns.len()];
        for (i, line) in lines.enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let row = i + 1;
            let fields = split_csv(line);
            if fields.len() != header.len() {
                return Err(AnalysisError::Invalid(format!(
                    "`{}` row {row} (line {}): {} fields, the header has {}",
                    csv_path.display(),
                    row + 1,
                    fields.len(),
                    header.len()
                )));
            }
            let num = |s: &str, what: &str| -> Result<f64, AnalysisError> {
                s.trim().parse::<f64>().map_err(|_| {
                    AnalysisError::Invalid(format!(
                        "`{}` row {row} (line {}): {what} `{s}` is not a number",
                        csv_path.display(),
                        row + 1
                    ))
                })
            };
            times.push(num(&fields[0], "time")?);
            for (k, column) in columns.iter().enumerate() {
                values[k].push(num(&fields[k + 1], column)?);
            }
        }
        Ok(SignalsCsv { path: csv_path.to_path_buf(), columns, times, values })
    }

    /// The signal names with an SI column, in the file's order.
    pub fn signal_names(&self) -> Vec<String> {
        let mut names: Vec<String> = Vec::new();
        for c in &self.columns {
            let (name, unit) = split_column(c);
            if unit != "pu" && !names.iter().any(|n| n == name) {
                names.push(name.to_string());
            }
        }
        names
    }

    /// The series of `signal`: an exact column name, else the signal's SI column; the error lists
    /// the signals there are.
    pub fn series(&self, signal: &str) -> Result<Series, AnalysisError> {
        let k = pick_column(&self.columns, signal).ok_or_else(|| {
            AnalysisError::Invalid(format!(
                "`{}` has no signal `{signal}`; the available signals are: {} (or a full column name, e.g. `{}`)",
                self.path.display(),
                self.signal_names().join(", "),
                self.columns
                    .iter()
                    .find(|c| split_column(c).1 == "pu")
                    .or(self.columns.first())
                    .map(String::as_str)
                    .unwrap_or("-")
            ))
        })?;
        let (_, unit) = split_column(&self.columns[k]);
        Ok(Series {
            column: self.columns[k].clone(),
            unit: unit.to_string(),
            times: self.times.clone(),
            values: self.values[k].clone(),
        })
    }
}

/// Reads one signal of a `signals.csv`.
pub fn read_signal(csv_path: &Path, signal: &str) -> Result<Series, AnalysisError> {
    SignalsCsv::read(csv_path)?.series(signal)
}
