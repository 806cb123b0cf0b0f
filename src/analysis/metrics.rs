//! Headline metrics of a run: the mean, RMS, largest or smallest value, or the time of the largest
//! value, of a recorded signal over a time window or of a profile along the chain over a range of
//! positions (the `[[metric]]` tables of a scenario, `docs/scenarios.md`).
//!
//! The means and RMS values are those of the recorded samples in the window, both ends included,
//! each sample weighing the same (what `df[(t >= a) & (t <= b)].mean()` gives on `signals.csv`).
//! The extremes take the recorded samples and, through [`StepExtremes`], the solution at every
//! accepted integrator step inside the window, as `summary.json`'s extremes of whole signals do, so
//! that a peak between two samples is not missed.

use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::output::format::{format_si, SIG_DIGITS};
use crate::output::{Profile, Recording};

/// What a metric takes of its values.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Stat {
    Mean,
    Rms,
    Max,
    Min,
    /// The time (s) of the largest value.
    TimeOfMax,
}

impl Stat {
    /// The name as written in a scenario file.
    pub fn name(self) -> &'static str {
        match self {
            Stat::Mean => "mean",
            Stat::Rms => "rms",
            Stat::Max => "max",
            Stat::Min => "min",
            Stat::TimeOfMax => "time_of_max",
        }
    }

    /// The words for a description: "mean of i_s_MG".
    pub fn words(self) -> &'static str {
        match self {
            Stat::Mean => "mean",
            Stat::Rms => "RMS",
            Stat::Max => "largest",
            Stat::Min => "smallest",
            Stat::TimeOfMax => "time of the largest",
        }
    }

    fn is_extreme(self) -> bool {
        matches!(self, Stat::Max | Stat::Min | Stat::TimeOfMax)
    }
}

/// What a metric is taken of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Of {
    /// A recorded signal, by its index among the recorded signals.
    Signal(usize),
    /// A profile along the chain, by its index among the run's profiles.
    Profile(usize),
}

/// A checked `[[metric]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricSpec {
    pub name: String,
    /// For people: what the metric is, with its window.
    pub description: String,
    pub of: Of,
    /// The signal's or profile's name.
    pub of_name: String,
    pub stat: Stat,
    /// A signal's time window in s, or a profile's range of positions in its position unit; the
    /// whole run or the whole length when absent.
    pub window: Option<(f64, f64)>,
    /// The values are divided by this: a per-unit base, else 1.
    pub scale: f64,
    /// The unit of the metric's value: `s` for the time of the largest value, `pu` per unit,
    /// else the signal's SI unit.
    pub unit: String,
}

impl MetricSpec {
    fn in_window(&self, x: f64) -> bool {
        self.window.is_none_or(|(a, b)| (a..=b).contains(&x))
    }
}

/// A metric's result.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricValue {
    /// NaN when the window holds no finite value.
    pub value: f64,
    /// For the extremes: the time of the value (s).
    pub time: Option<f64>,
    /// For a profile's extremes: the position where the value occurred.
    pub position: Option<f64>,
    /// The recorded samples (signals) or position bins (profiles) that went into the value.
    pub samples: usize,
}

/// The largest and smallest value of each extreme metric on a signal over the solution at every
/// accepted integrator step inside its window, folded in by the run's observer.
#[derive(Clone, Debug, PartialEq)]
pub struct StepExtremes {
    /// Per metric: `(value, time)` of the first largest and smallest value; NaN while none.
    max: Vec<(f64, f64)>,
    min: Vec<(f64, f64)>,
}

impl StepExtremes {
    pub fn new(specs: &[MetricSpec]) -> StepExtremes {
        StepExtremes {
            max: vec![(f64::NAN, f64::NAN); specs.len()],
            min: vec![(f64::NAN, f64::NAN); specs.len()],
        }
    }

    /// Folds in the recorded signals' values `row` at time `t` (non-finite values are left out:
    /// Verlet's observer leaves the outputs out at three steps of four).
    pub fn fold(&mut self, specs: &[MetricSpec], t: f64, row: &[f64]) {
        for (m, spec) in specs.iter().enumerate() {
            let Of::Signal(k) = spec.of else { continue };
            if !spec.stat.is_extreme() || !spec.in_window(t) {
                continue;
            }
            let Some(&v) = row.get(k).filter(|v| v.is_finite()) else { continue };
            let hi = &mut self.max[m];
            if hi.0.is_nan() || v > hi.0 {
                *hi = (v, t);
            }
            let lo = &mut self.min[m];
            if lo.0.is_nan() || v < lo.0 {
                *lo = (v, t);
            }
        }
    }
}

/// The metrics' values from the recording, the extremes between its samples and the profiles.
pub fn evaluate(
    specs: &[MetricSpec],
    rec: &Recording,
    steps: &StepExtremes,
    profiles: &[Profile],
) -> Vec<MetricValue> {
    specs
        .iter()
        .enumerate()
        .map(|(m, spec)| match spec.of {
            Of::Signal(k) => {
                let samples = (0..rec.len())
                    .filter(|&r| spec.in_window(rec.times[r]))
                    .map(|r| (rec.times[r], rec.value(r, k)))
                    .filter(|(_, v)| v.is_finite());
                let tracked = (steps.max[m], steps.min[m]);
                of_samples(spec, samples, tracked)
            }
            Of::Profile(p) => of_profile(spec, &profiles[p]),
        })
        .collect()
}

/// A signal's metric from its finite samples `(t, v)` in the window and the step extremes
/// `tracked` (largest, smallest).
fn of_samples(
    spec: &MetricSpec,
    samples: impl Iterator<Item = (f64, f64)>,
    tracked: ((f64, f64), (f64, f64)),
) -> MetricValue {
    let (mut n, mut sum, mut sum_sq) = (0usize, 0.0, 0.0);
    let (mut hi, mut lo) = tracked;
    for (t, v) in samples {
        n += 1;
        sum += v;
        sum_sq += v * v;
        // A sample equal to a tracked extreme keeps the earlier time, as summary.json's extremes do.
        if hi.0.is_nan() || v > hi.0 || (v == hi.0 && t < hi.1) {
            hi = (v, t);
        }
        if lo.0.is_nan() || v < lo.0 || (v == lo.0 && t < lo.1) {
            lo = (v, t);
        }
    }
    let mean = if n > 0 { sum / n as f64 } else { f64::NAN };
    let (value, time) = match spec.stat {
        Stat::Mean => (mean / spec.scale, None),
        Stat::Rms => (if n > 0 { (sum_sq / n as f64).sqrt() / spec.scale } else { f64::NAN }, None),
        Stat::Max => (hi.0 / spec.scale, Some(hi.1)),
        Stat::Min => (lo.0 / spec.scale, Some(lo.1)),
        Stat::TimeOfMax => (hi.1, Some(hi.1)),
    };
    MetricValue { value, time: time.filter(|t| t.is_finite()), position: None, samples: n }
}

/// A profile's metric over the bins whose middle lies in the window: the extremes of the bins'
/// largest and smallest values (with the time and bin of the largest), and the mean and RMS of the
/// envelope of the largest values.
fn of_profile(spec: &MetricSpec, pr: &Profile) -> MetricValue {
    let bins: Vec<usize> = (0..pr.spec.bins)
        .filter(|&b| {
            let (a, z) = pr.bin_range(b);
            pr.hits[b] > 0 && spec.in_window(0.5 * (a + z))
        })
        .collect();
    let n = bins.len();
    let mid = |b: usize| {
        let (a, z) = pr.bin_range(b);
        0.5 * (a + z)
    };
    let top = bins.iter().copied().fold(None, |best: Option<usize>, b| match best {
        Some(c) if pr.max[c] >= pr.max[b] => Some(c),
        _ => Some(b),
    });
    let bottom = bins.iter().copied().fold(None, |best: Option<usize>, b| match best {
        Some(c) if pr.min[c] <= pr.min[b] => Some(c),
        _ => Some(b),
    });
    let nan = f64::NAN;
    let (value, time, position) = match spec.stat {
        Stat::Mean | Stat::Rms if n == 0 => (nan, None, None),
        Stat::Mean => (bins.iter().map(|&b| pr.max[b]).sum::<f64>() / n as f64 / spec.scale, None, None),
        Stat::Rms => {
            let ms = bins.iter().map(|&b| pr.max[b] * pr.max[b]).sum::<f64>() / n as f64;
            (ms.sqrt() / spec.scale, None, None)
        }
        Stat::Max => {
            top.map_or((nan, None, None), |b| (pr.max[b] / spec.scale, Some(pr.t_max[b]), Some(mid(b))))
        }
        Stat::Min => {
            bottom.map_or((nan, None, None), |b| (pr.min[b] / spec.scale, Some(pr.t_min[b]), Some(mid(b))))
        }
        Stat::TimeOfMax => top.map_or((nan, None, None), |b| (pr.t_max[b], Some(pr.t_max[b]), Some(mid(b)))),
    };
    MetricValue { value, time, position, samples: n }
}

/// The value as people read it: four significant digits with an SI prefix, `("586.9", "kW")`.
pub fn display(spec: &MetricSpec, v: &MetricValue) -> (String, String) {
    if v.value.is_nan() {
        return ("-".to_string(), crate::output::format::unit_text(&spec.unit));
    }
    format_si(v.value, &spec.unit, SIG_DIGITS)
}

/// The `metrics` entry of `summary.json`: per metric, in the scenario's order, its value in the
/// unit `unit` (SI or per unit, without prefix), the value as printed and what it was taken of.
pub fn summary(specs: &[MetricSpec], values: &[MetricValue]) -> serde_json::Value {
    let map: serde_json::Map<String, serde_json::Value> = specs
        .iter()
        .zip(values)
        .map(|(s, v)| {
            let (text, unit) = display(s, v);
            let (kind, of) = match s.of {
                Of::Signal(_) => ("signal", s.of_name.clone()),
                Of::Profile(_) => ("profile", s.of_name.clone()),
            };
            let finite = |x: f64| if x.is_finite() { json!(x) } else { serde_json::Value::Null };
            (
                s.name.clone(),
                json!({
                    "value": finite(v.value),
                    "unit": s.unit,
                    "text": if unit.is_empty() { text } else { format!("{text} {unit}") },
                    "stat": s.stat.name(),
                    kind: of,
                    "window": s.window.map(|(a, b)| json!([a, b])),
                    "time": v.time,
                    "position": v.position,
                    "samples": v.samples,
                    "description": s.description,
                }),
            )
        })
        .collect();
    serde_json::Value::Object(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(stat: Stat, window: Option<(f64, f64)>) -> MetricSpec {
        MetricSpec {
            name: "m".into(),
            description: String::new(),
            of: Of::Signal(0),
            of_name: "x".into(),
            stat,
            window,
            scale: 1.0,
            unit: "A".into(),
        }
    }

    /// The samples 0, 1, ..., 10 at t = 0, 1, ..., 10 s: the window [2, 5] holds 2, 3, 4, 5 (both
    /// ends included), mean 3.5 and RMS sqrt(54/4) by hand.
    #[test]
    fn window_means_by_hand() {
        let mut rec = Recording::new(1);
        for k in 0..=10 {
            rec.push(k as f64, &[k as f64]);
        }
        let specs = [
            spec(Stat::Mean, Some((2.0, 5.0))),
            spec(Stat::Rms, Some((2.0, 5.0))),
            spec(Stat::Max, Some((2.0, 5.0))),
            spec(Stat::TimeOfMax, None),
            spec(Stat::Min, Some((2.5, 5.0))),
        ];
        let steps = StepExtremes::new(&specs);
        let v = evaluate(&specs, &rec, &steps, &[]);
        assert_eq!((v[0].value, v[0].samples), (3.5, 4));
        assert!((v[1].value - (54.0f64 / 4.0).sqrt()).abs() < 1e-15);
        assert_eq!((v[2].value, v[2].time), (5.0, Some(5.0)));
        assert_eq!(v[3].value, 10.0);
        assert_eq!((v[4].value, v[4].time), (3.0, Some(3.0)));
    }

    /// A peak between two samples, folded in from the steps, is the window's largest value, and a
    /// peak outside the window is not.
    #[test]
    fn step_extremes_inside_the_window_count() {
        let mut rec = Recording::new(1);
        for k in 0..=4 {
            rec.push(k as f64, &[1.0]);
        }
        let specs = [spec(Stat::Max, Some((1.0, 3.0))), spec(Stat::TimeOfMax, Some((1.0, 3.0)))];
        let mut steps = StepExtremes::new(&specs);
        steps.fold(&specs, 2.5, &[7.0]);
        steps.fold(&specs, 3.5, &[9.0]);
        steps.fold(&specs, 1.5, &[f64::NAN]);
        let v = evaluate(&specs, &rec, &steps, &[]);
        assert_eq!((v[0].value, v[0].time), (7.0, Some(2.5)));
        assert_eq!(v[1].value, 2.5);
    }

    #[test]
    fn an_empty_window_gives_no_value() {
        let mut rec = Recording::new(1);
        rec.push(0.0, &[1.0]);
        rec.push(1.0, &[1.0]);
        let specs = [spec(Stat::Mean, Some((0.2, 0.8)))];
        let v = evaluate(&specs, &rec, &StepExtremes::new(&specs), &[]);
        assert!(v[0].value.is_nan() && v[0].samples == 0);
        assert_eq!(display(&specs[0], &v[0]).0, "-");
        assert!(summary(&specs, &v)["m"]["value"].is_null());
    }
}
