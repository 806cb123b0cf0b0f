//! Recording a run in memory: the recorded signals ([`Signal`]), their samples ([`Recording`]),
//! their statistics, and the extremes along the chain of `[[profile]]` tables ([`Profile`]).

use std::fmt::Write as _;

use super::format::{csv_field, format_number};
use crate::system::System;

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
    sample_some(signals, sys, t, x, u, y, row, true);
}

/// [`sample`], leaving the outputs out (as NaN, without evaluating them) unless `with_outputs`:
/// states and inputs cost nothing to read, the outputs one evaluation of the model's output code.
#[allow(clippy::too_many_arguments)]
pub fn sample_some(
    signals: &[Signal],
    sys: &dyn System,
    t: f64,
    x: &[f64],
    u: &[f64],
    y: &mut Vec<f64>,
    row: &mut [f64],
    with_outputs: bool,
) {
    if with_outputs && signals.iter().any(|s| matches!(s.source, SignalSource::Output(_))) {
        y.resize(sys.output_names().len(), 0.0);
        sys.outputs(t, x, u, y);
    }
    for (r, s) in row.iter_mut().zip(signals) {
        *r = match s.source {
            SignalSource::Output(_) if !with_outputs => f64::NAN,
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

/// The extremes of every recorded signal over all the values handed to [`Extremes::fold`]: the
/// solution at every accepted integrator step and event (see [`crate::solve::Observer`]), so that a
/// peak between two recorded samples is not missed. Values that are not finite are left out.
#[derive(Clone, Debug, PartialEq)]
pub struct Extremes {
    /// Per signal `(value, time)` of the first minimum and maximum; NaN while nothing was folded.
    pub min: Vec<(f64, f64)>,
    pub max: Vec<(f64, f64)>,
}

impl Extremes {
    pub fn new(n_signals: usize) -> Extremes {
        Extremes { min: vec![(f64::NAN, f64::NAN); n_signals], max: vec![(f64::NAN, f64::NAN); n_signals] }
    }

    /// Folds in the signals' values `row` at time `t`.
    pub fn fold(&mut self, t: f64, row: &[f64]) {
        for ((lo, hi), &v) in self.min.iter_mut().zip(self.max.iter_mut()).zip(row) {
            if v.is_finite() {
                if lo.0.is_nan() || v < lo.0 {
                    *lo = (v, t);
                }
                if hi.0.is_nan() || v > hi.0 {
                    *hi = (v, t);
                }
            }
        }
    }

    /// The statistics `s` of signal `k` from the recorded samples, with the minimum and maximum
    /// (and their times) replaced by the tracked ones where those are more extreme.
    pub fn widen(&self, k: usize, s: &SignalStats) -> SignalStats {
        let mut w = s.clone();
        if let Some(&(v, t)) = self.min.get(k) {
            if v < w.min || (w.min.is_nan() && v.is_finite()) {
                (w.min, w.t_min) = (v, t);
            }
        }
        if let Some(&(v, t)) = self.max.get(k) {
            if v > w.max || (w.max.is_nan() && v.is_finite()) {
                (w.max, w.t_max) = (v, t);
            }
        }
        w
    }
}

/// The recorded samples alias a signal when their extreme misses the true one (from [`Extremes`])
/// by more than this fraction of the signal's true range. 5 % is well above the round-off of any
/// extreme, and at it a peak of 1 p.u. reads 0.95 p.u. in `signals.csv`.
pub const ALIAS_FRACTION: f64 = 0.05;
/// The fraction of the range the suggested recording interval aims to miss by at most: near a
/// smooth extreme the miss grows with the square of the interval, so the suggestion is the
/// interval times `sqrt(ALIAS_TARGET * range / miss)`.
pub const ALIAS_TARGET: f64 = 0.01;

/// A warning when the recording interval `interval` aliases the signal `name`: the recorded
/// samples' extremes `recorded` miss the true ones `true_stats` by more than [`ALIAS_FRACTION`] of
/// the true range. It gives both values and a suggested interval.
pub fn alias_warning(
    name: &str,
    unit: &str,
    interval: f64,
    recorded: &SignalStats,
    true_stats: &SignalStats,
) -> Option<String> {
    let range = true_stats.max - true_stats.min;
    if !(range.is_finite() && range > 0.0) {
        return None;
    }
    let miss_max = true_stats.max - recorded.max;
    let miss_min = recorded.min - true_stats.min;
    let unit = if unit.is_empty() || unit == "1" { String::new() } else { format!(" {unit}") };
    let (miss, what, t, v, r) = if miss_max >= miss_min {
        (miss_max, "largest", true_stats.t_max, true_stats.max, recorded.max)
    } else {
        (miss_min, "smallest", true_stats.t_min, true_stats.min, recorded.min)
    };
    // A NaN miss (no finite sample) is no aliasing either.
    if miss.is_nan() || miss <= ALIAS_FRACTION * range {
        return None;
    }
    let suggested = crate::solve::round_down_125(interval * (ALIAS_TARGET * range / miss).sqrt());
    Some(format!(
        "the recording interval {} s aliases `{name}`: its {what} value is {}{unit} at t = {} s, but the recorded samples' {what} is {}{unit} ({:.0} % of its range {}); summary.json has the true extremes, and a [record] interval of {} s or less shows them in signals.csv",
        format_number(interval),
        format_number(v),
        format_number(t),
        format_number(r),
        100.0 * miss / range,
        if what == "largest" { "lower" } else { "higher" },
        format_number(suggested),
    ))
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
    /// Per bin, the time of the first largest and smallest value (NaN while none).
    pub t_max: Vec<f64>,
    pub t_min: Vec<f64>,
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
            t_max: vec![f64::NAN; spec.bins],
            t_min: vec![f64::NAN; spec.bins],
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
                self.t_max[b] = t;
            }
            if v < self.min[b] {
                self.min[b] = v;
                self.t_min[b] = t;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracked_extremes_widen_the_recorded_ones() {
        let mut rec = Recording::new(2);
        rec.push(0.0, &[0.0, 1.0]);
        rec.push(1.0, &[0.5, 2.0]);
        let mut ex = Extremes::new(2);
        // Between the samples signal 0 peaks at 0.9; signal 1's tracked values stay inside.
        for (t, row) in [(0.3, [0.9, 1.5]), (0.6, [f64::NAN, 1.2]), (0.8, [0.2, 1.9])] {
            ex.fold(t, &row);
        }
        let s0 = ex.widen(0, &stats(&rec, 0));
        assert_eq!((s0.min, s0.t_min, s0.max, s0.t_max, s0.final_value), (0.0, 0.0, 0.9, 0.3, 0.5));
        let s1 = ex.widen(1, &stats(&rec, 1));
        assert_eq!((s1.min, s1.t_min, s1.max, s1.t_max), (1.0, 0.0, 2.0, 1.0));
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
}
