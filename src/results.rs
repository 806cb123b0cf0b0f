//! Result folders: the recorded signals, a summary, plots and a copy of the scenario.
//!
//! A run writes one folder (default `results/<scenario name>/`):
//!
//! - `signals.csv`: a `time_s` column, then one column per recorded signal named with its unit, like
//!   `T_e [N*m]`, each followed by `T_e [pu]` when the signal has a per-unit base;
//! - `summary.json`: the scenario, the system, the integrator settings, the work counters, per signal
//!   the minimum, the maximum, their times and the final value, and the event log;
//! - `plots/*.svg`: one file per plot panel and `plots/overview.svg` with all panels stacked;
//! - for each `[[profile]]`, `profiles/NAME.csv` (per position bin the largest and smallest value
//!   of an indexed output over the run, see [`Profile`]) and `plots/profile_NAME.svg`;
//! - `scenario.toml`: the scenario as given.
//!
//! The folder is written atomically: everything goes into a temporary sibling folder, which is then
//! renamed into place, replacing an older result. A folder that exists but does not hold an afc
//! result (no `summary.json`) and is not empty is never replaced.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::scenario::{ProfileSpec, Signal, SignalSource};
use crate::system::System;

/// Recorded samples, row by row.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recording {
    pub n_signals: usize,
    pub times: Vec<f64>,
    /// Row-major: `values[row * n_signals + k]`.
    pub values: Vec<f64>,
}

impl Recording {
    pub fn new(n_signals: usize) -> Recording {
        Recording { n_signals, times: Vec::new(), values: Vec::new() }
    }

    pub fn len(&self) -> usize {
        self.times.len()
    }

    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    pub fn push(&mut self, t: f64, row: &[f64]) {
        self.times.push(t);
        self.values.extend_from_slice(row);
    }

    pub fn value(&self, row: usize, k: usize) -> f64 {
        self.values[row * self.n_signals + k]
    }

    /// The samples of signal `k` as `(t, value)` points.
    pub fn column(&self, k: usize) -> Vec<(f64, f64)> {
        self.times.iter().enumerate().map(|(r, &t)| (t, self.value(r, k))).collect()
    }
}

/// Fills `row` with the recorded signals at one time; `y` is scratch space for the outputs.
pub fn sample(
    signals: &[Signal],
    sys: &dyn System,
    t: f64,
    x: &[f64],
    u: &[f64],
    y: &mut Vec<f64>,
    row: &mut [f64],
) {
    if signals.iter().any(|s| matches!(s.source, SignalSource::Output(_))) {
        y.resize(sys.output_names().len(), 0.0);
        sys.outputs(t, x, u, y);
    }
    for (r, s) in row.iter_mut().zip(signals) {
        *r = match s.source {
            SignalSource::Output(k) => y.get(k).copied().unwrap_or(f64::NAN),
            SignalSource::State(k) => x.get(k).copied().unwrap_or(f64::NAN),
            SignalSource::Input(k) => u.get(k).copied().unwrap_or(f64::NAN),
        };
    }
}

/// Extremes and final value of one recorded signal; times of the first minimum and maximum.
#[derive(Clone, Debug, PartialEq)]
pub struct SignalStats {
    pub min: f64,
    pub t_min: f64,
    pub max: f64,
    pub t_max: f64,
    pub final_value: f64,
    /// Samples that were not finite (infinite or NaN): left out of the extremes, and reported so
    /// that an overflowing signal is not mistaken for its largest finite value.
    pub non_finite: usize,
}

/// The statistics of signal `k`, over its finite samples.
pub fn stats(rec: &Recording, k: usize) -> SignalStats {
    let mut s = SignalStats {
        min: f64::NAN,
        t_min: f64::NAN,
        max: f64::NAN,
        t_max: f64::NAN,
        final_value: f64::NAN,
        non_finite: 0,
    };
    for r in 0..rec.len() {
        let v = rec.value(r, k);
        if !v.is_finite() {
            s.non_finite += 1;
            continue;
        }
        if s.min.is_nan() || v < s.min {
            s.min = v;
            s.t_min = rec.times[r];
        }
        if s.max.is_nan() || v > s.max {
            s.max = v;
            s.t_max = rec.times[r];
        }
    }
    if let Some(r) = rec.len().checked_sub(1) {
        s.final_value = rec.value(r, k);
    }
    s
}

/// The extremes of one `[[profile]]` over a run: per position bin, the largest and smallest value
/// of any element whose position fell into the bin at a recorded sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    pub spec: ProfileSpec,
    /// Per bin; `-inf` / `+inf` while no element has been seen in the bin.
    pub max: Vec<f64>,
    pub min: Vec<f64>,
    /// Per bin, how many element values went into it.
    pub hits: Vec<u64>,
    /// The overall largest value: (value, position, time, 1-based element).
    pub top: Option<(f64, f64, f64, usize)>,
    /// The overall smallest value, likewise.
    pub bottom: Option<(f64, f64, f64, usize)>,
    /// Recorded samples used (at or after `from`).
    pub samples: u64,
    /// Element values left out because the position was outside `[0, length)` or a value was not
    /// finite.
    pub skipped: u64,
    values: Vec<f64>,
    positions: Vec<f64>,
}

impl Profile {
    pub fn new(spec: &ProfileSpec) -> Profile {
        Profile {
            spec: spec.clone(),
            max: vec![f64::NEG_INFINITY; spec.bins],
            min: vec![f64::INFINITY; spec.bins],
            hits: vec![0; spec.bins],
            top: None,
            bottom: None,
            samples: 0,
            skipped: 0,
            values: vec![0.0; spec.size],
            positions: vec![0.0; spec.size],
        }
    }

    /// The bin of a position, `None` outside `[0, length)`.
    pub fn bin_of(&self, x: f64) -> Option<usize> {
        if !(x >= 0.0 && x < self.spec.length) {
            return None;
        }
        Some(((x / self.spec.length * self.spec.bins as f64) as usize).min(self.spec.bins - 1))
    }

    /// The start and end position of bin `b`.
    pub fn bin_range(&self, b: usize) -> (f64, f64) {
        let w = self.spec.length / self.spec.bins as f64;
        (b as f64 * w, if b + 1 == self.spec.bins { self.spec.length } else { (b + 1) as f64 * w })
    }

    /// Takes one recorded sample: evaluates both indexed outputs and folds every element in.
    pub fn sample(&mut self, sys: &dyn System, t: f64, x: &[f64], u: &[f64]) {
        if t < self.spec.from {
            return;
        }
        sys.array_output(self.spec.value, t, x, u, &mut self.values);
        sys.array_output(self.spec.position, t, x, u, &mut self.positions);
        self.samples += 1;
        for e in 0..self.spec.size {
            let (v, pos) = (self.values[e], self.positions[e]);
            let Some(b) = self.bin_of(pos).filter(|_| v.is_finite()) else {
                self.skipped += 1;
                continue;
            };
            self.hits[b] += 1;
            if v > self.max[b] {
                self.max[b] = v;
            }
            if v < self.min[b] {
                self.min[b] = v;
            }
            if self.top.is_none_or(|(m, ..)| v > m) {
                self.top = Some((v, pos, t, e + 1));
            }
            if self.bottom.is_none_or(|(m, ..)| v < m) {
                self.bottom = Some((v, pos, t, e + 1));
            }
        }
    }

    /// The text of `profiles/NAME.csv`: one row per bin with its position range, the largest and
    /// smallest value seen in it (empty for a bin no element reached), the same in per unit when
    /// the profile has a base, and the number of element values that fell into it.
    pub fn csv(&self) -> String {
        let s = &self.spec;
        let unit =
            |name: &str, u: &str| if u.is_empty() { name.to_string() } else { format!("{name} [{u}]") };
        let mut out = String::new();
        out.push_str(&csv_field(&unit("x_start", &s.position_unit)));
        out.push(',');
        out.push_str(&csv_field(&unit("x_end", &s.position_unit)));
        out.push(',');
        out.push_str(&csv_field(&unit(&format!("{} max", s.value_name), &s.value_unit)));
        out.push(',');
        out.push_str(&csv_field(&unit(&format!("{} min", s.value_name), &s.value_unit)));
        if s.base.is_some() {
            let _ = write!(
                out,
                ",{},{}",
                csv_field(&format!("{} max [pu]", s.value_name)),
                csv_field(&format!("{} min [pu]", s.value_name))
            );
        }
        out.push_str(",hits\n");
        let cell = |v: f64| if v.is_finite() { format_number(v) } else { String::new() };
        for b in 0..s.bins {
            let (a, z) = self.bin_range(b);
            let _ = write!(
                out,
                "{},{},{},{}",
                format_number(a),
                format_number(z),
                cell(self.max[b]),
                cell(self.min[b])
            );
            if let Some(base) = s.base {
                let _ = write!(out, ",{},{}", cell(self.max[b] / base), cell(self.min[b] / base));
            }
            let _ = writeln!(out, ",{}", self.hits[b]);
        }
        out
    }

    /// The `profiles` entry of `summary.json`.
    pub fn summary(&self) -> serde_json::Value {
        let s = &self.spec;
        let extreme = |e: Option<(f64, f64, f64, usize)>| match e {
            Some((v, x, t, k)) => serde_json::json!({
                "value": v,
                "pu": s.base.map(|b| v / b),
                "position": x,
                "time": t,
                "element": k,
            }),
            None => serde_json::Value::Null,
        };
        serde_json::json!({
            "value": s.value_name,
            "position": s.position_name,
            "unit": s.value_unit,
            "position_unit": s.position_unit,
            "base": s.base,
            "length": s.length,
            "bins": s.bins,
            "from": s.from,
            "elements": s.size,
            "samples": self.samples,
            "skipped": self.skipped,
            "empty_bins": self.hits.iter().filter(|&&h| h == 0).count(),
            "max": extreme(self.top),
            "min": extreme(self.bottom),
            "csv": format!("profiles/{}.csv", s.name),
            "plot": format!("plots/profile_{}.svg", s.name),
        })
    }
}

/// A number for the CSV file: the shortest text that reads back to the same value, in scientific
/// notation only for very small or very large magnitudes.
pub fn format_number(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-4..1e15).contains(&a) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The CSV column name of a signal: `name [unit]`, or just the name when the unit is unknown.
pub fn column_name(s: &Signal) -> String {
    if s.unit.is_empty() {
        s.name.clone()
    } else {
        format!("{} [{}]", s.name, s.unit)
    }
}

/// The text of `signals.csv`.
pub fn csv(signals: &[Signal], rec: &Recording) -> String {
    let mut out = String::with_capacity(rec.len() * (signals.len() + 1) * 14 + 64);
    out.push_str("time_s");
    for s in signals {
        out.push(',');
        out.push_str(&csv_field(&column_name(s)));
        if s.base.is_some() {
            out.push(',');
            out.push_str(&csv_field(&format!("{} [pu]", s.name)));
        }
    }
    out.push('\n');
    for r in 0..rec.len() {
        out.push_str(&format_number(rec.times[r]));
        for (k, s) in signals.iter().enumerate() {
            let v = rec.value(r, k);
            let _ = write!(out, ",{}", format_number(v));
            if let Some(b) = s.base {
                let _ = write!(out, ",{}", format_number(v / b));
            }
        }
        out.push('\n');
    }
    out
}

pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Writes a folder atomically: `fill` writes into a fresh temporary sibling of `dest`, which then
/// replaces `dest`. On any error the temporary folder is removed and `dest` is left as it was.
pub fn write_atomically(dest: &Path, fill: impl FnOnce(&Path) -> Result<(), String>) -> Result<(), String> {
    let parent = match dest.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let leaf = dest
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| format!("`{}` cannot be a result folder: it has no name", dest.display()))?;
    if dest.exists() {
        if !dest.is_dir() {
            return Err(format!("`{}` exists and is not a folder; choose another --out", dest.display()));
        }
        let empty = std::fs::read_dir(dest).map(|mut d| d.next().is_none()).unwrap_or(false);
        if !empty && !dest.join("summary.json").is_file() {
            return Err(format!(
                "`{}` exists and is not an afc result folder (it has no summary.json); refusing to replace it, choose another --out",
                dest.display()
            ));
        }
    }
    std::fs::create_dir_all(&parent)
        .map_err(|e| format!("cannot create the folder `{}`: {e}", parent.display()))?;
    let stamp = format!(
        "{}-{}",
        std::process::id(),
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0)
    );
    let tmp = parent.join(format!(".{leaf}.tmp-{stamp}"));
    std::fs::create_dir(&tmp).map_err(|e| format!("cannot create the folder `{}`: {e}", tmp.display()))?;
    if let Err(e) = fill(&tmp) {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    let old = parent.join(format!(".{leaf}.old-{stamp}"));
    let had_old = dest.exists();
    if had_old {
        if let Err(e) = std::fs::rename(dest, &old) {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(format!("cannot move the older result `{}` aside: {e}", dest.display()));
        }
    }
    if let Err(e) = std::fs::rename(&tmp, dest) {
        if had_old {
            let _ = std::fs::rename(&old, dest);
        }
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(format!("cannot move the result into `{}`: {e}", dest.display()));
    }
    if had_old {
        let _ = std::fs::remove_dir_all(&old);
    }
    Ok(())
}

/// Writes `text` to `dir/name`, naming the file in the error.
pub fn write_file(dir: &Path, name: &str, text: &str) -> Result<(), String> {
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent).map_err(|e| format!("cannot create `{}`: {e}", parent.display()))?;
    }
    std::fs::write(&p, text).map_err(|e| format!("cannot write `{}`: {e}", p.display()))
}

/// A file name from a title: lower-case letters, digits and `_`, other characters dropped or turned
/// into `_`.
pub fn slug(title: &str) -> String {
    let mut s = String::new();
    for c in title.chars() {
        if c.is_ascii_alphanumeric() {
            s.push(c.to_ascii_lowercase());
        } else if !s.ends_with('_') && !s.is_empty() {
            s.push('_');
        }
    }
    let s = s.trim_end_matches('_').to_string();
    if s.is_empty() {
        "panel".to_string()
    } else {
        s.chars().take(48).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sig(name: &str, unit: &str, base: Option<f64>) -> Signal {
        Signal { name: name.into(), unit: unit.into(), source: SignalSource::State(0), base }
    }

    #[test]
    fn csv_has_units_and_per_unit_columns() {
        let signals = vec![sig("T_e", "N*m", Some(2.0)), sig("w", "rad/s", None)];
        let mut rec = Recording::new(2);
        rec.push(0.0, &[1.0, 2.0]);
        rec.push(0.001, &[3.0, 1e-7]);
        let text = csv(&signals, &rec);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "time_s,T_e [N*m],T_e [pu],w [rad/s]");
        assert_eq!(lines[1], "0,1,0.5,2");
        assert_eq!(lines[2], "0.001,3,1.5,1e-7");
    }

    #[test]
    fn stats_find_extremes() {
        let mut rec = Recording::new(1);
        for (t, v) in [(0.0, 1.0), (1.0, 5.0), (2.0, f64::NAN), (3.0, -2.0), (4.0, 0.5)] {
            rec.push(t, &[v]);
        }
        let s = stats(&rec, 0);
        assert_eq!(
            (s.min, s.t_min, s.max, s.t_max, s.final_value, s.non_finite),
            (-2.0, 3.0, 5.0, 1.0, 0.5, 1)
        );
    }

    #[test]
    fn atomic_writes_replace_results_but_not_other_folders() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("a/run");
        write_atomically(&dest, |d| write_file(d, "summary.json", "{}")).unwrap();
        write_atomically(&dest, |d| write_file(d, "summary.json", "{\"v\":2}")).unwrap();
        assert_eq!(std::fs::read_to_string(dest.join("summary.json")).unwrap(), "{\"v\":2}");
        // A failing fill leaves the older result alone and no temporary folder behind.
        assert!(write_atomically(&dest, |_| Err("boom".into())).is_err());
        assert_eq!(std::fs::read_to_string(dest.join("summary.json")).unwrap(), "{\"v\":2}");
        assert_eq!(std::fs::read_dir(dir.path().join("a")).unwrap().count(), 1);
        // A folder with other content is never replaced.
        let other = dir.path().join("other");
        std::fs::create_dir(&other).unwrap();
        std::fs::write(other.join("notes.txt"), "keep").unwrap();
        let e = write_atomically(&other, |d| write_file(d, "summary.json", "{}")).unwrap_err();
        assert!(e.contains("not an afc result folder"), "{e}");
        assert!(other.join("notes.txt").is_file());
    }

    #[test]
    fn slugs() {
        assert_eq!(slug("Motor torque (T_e)"), "motor_torque_t_e");
        assert_eq!(slug("***"), "panel");
    }
}
