//! The checks of the `[[psd]]`, `[[profile]]` and `[[metric]]` tables against the recorded signals, the
//! system's indexed outputs and the run's time span.

use std::path::PathBuf;

use super::file::ScenarioFile;
use super::ScenarioError;
use crate::analysis::metrics::{MetricSpec, Of, Stat};
use crate::analysis::psd::PsdOptions;
use crate::output::format::{format_number, list_names};
use crate::output::plot::format_tick;
use crate::output::record::{ProfileSpec, Signal};
use crate::system::System;

/// A checked `[[psd]]`: the recorded signal and the options of the analysis (whose result folder
/// is set when the run writes its results).
#[derive(Clone, Debug)]
pub struct PsdSpec {
    /// The index of the signal among the recorded ones.
    pub signal: usize,
    pub options: PsdOptions,
}

/// The largest number of bins a profile may have.
pub const MAX_BINS: u64 = 10_000_000;

/// Checks the `[[psd]]` tables against the recorded signals and the run's time span.
///
/// With `--t-end` shortening the run, a spectrum whose window lies beyond the new end is left out
/// (with a note on stderr) rather than refused: a short trial run of a scenario should not fail.
pub(super) fn check_psds(
    file: &ScenarioFile,
    origin: &str,
    signals: &[Signal],
    recorded: &[String],
    t_end_overridden: bool,
) -> Result<Vec<PsdSpec>, ScenarioError> {
    let mut out: Vec<PsdSpec> = Vec::new();
    for (p, pf) in file.psds.iter().enumerate() {
        let what = format!("{origin}: [[psd]] #{} \"{}\"", p + 1, pf.signal);
        if t_end_overridden && [pf.from, pf.to].iter().flatten().any(|&v| v.is_finite() && v > file.t_end) {
            eprintln!("note: {what} is left out: its window ends after --t-end {}", file.t_end);
            continue;
        }
        let signal = signals.iter().position(|s| s.name == pf.signal).ok_or_else(|| {
            ScenarioError::Invalid(format!(
                "{what}: signal = \"{}\": not a recorded signal; the recorded signals are: {}",
                pf.signal,
                list_names(recorded)
            ))
        })?;
        if out.iter().any(|o| o.signal == signal) {
            return Err(ScenarioError::Invalid(format!("{what}: signal = \"{}\": two [[psd]] tables analyse this signal; their results would share a folder", pf.signal)));
        }
        for (key, v) in [("from", pf.from), ("to", pf.to)] {
            if let Some(v) = v {
                if !(v.is_finite() && (0.0..=file.t_end).contains(&v)) {
                    return Err(ScenarioError::Invalid(format!(
                        "{what}: {key} = {v}: must be a time in s from 0 to t_end = {}",
                        file.t_end
                    )));
                }
            }
        }
        if let (Some(a), Some(b)) = (pf.from, pf.to) {
            if a >= b {
                return Err(ScenarioError::Invalid(format!(
                    "{what}: from = {a}, to = {b}: the window must end after it starts"
                )));
            }
        }
        for (key, v) in [("segment", pf.segment), ("polygon", pf.polygon), ("max_freq", pf.max_freq)] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(ScenarioError::Invalid(format!(
                        "{what}: {key} = {v}: must be a positive number"
                    )));
                }
            }
        }
        let mut options = PsdOptions::new(PathBuf::new(), &pf.signal);
        options.from = pf.from;
        options.to = pf.to;
        options.segment = pf.segment;
        options.mark_modes = pf.mark_modes;
        if let Some(v) = pf.polygon {
            options.polygon_hz = v;
        }
        if let Some(v) = pf.max_freq {
            options.max_freq = v;
        }
        out.push(PsdSpec { signal, options });
    }
    Ok(out)
}

/// Checks the `[[profile]]` tables against the system's indexed outputs. With `--t-end` shortening
/// the run, a profile that would start after the new end is left out (with a note), as a spectrum is.
pub(super) fn check_profiles(
    file: &ScenarioFile,
    origin: &str,
    sys: &dyn System,
    t_end_overridden: bool,
) -> Result<Vec<ProfileSpec>, ScenarioError> {
    let names = sys.array_output_names();
    let units = sys.array_output_units();
    let sizes = sys.array_output_sizes();
    let mut out: Vec<ProfileSpec> = Vec::new();
    for (p, pf) in file.profiles.iter().enumerate() {
        let name = pf.name.clone().unwrap_or_else(|| pf.value.clone());
        let what = format!("{origin}: [[profile]] #{} \"{name}\"", p + 1);
        let find = |key: &str, v: &str| -> Result<usize, ScenarioError> {
            names.iter().position(|n| n == v).ok_or_else(|| {
                let scalar = if sys.output_names().iter().any(|o| o == v) {
                    format!(" (`{v}` is a scalar output; a profile needs an indexed output, `output {v}[i]` in a loop)")
                } else {
                    String::new()
                };
                ScenarioError::Invalid(format!(
                    "{what}: {key} = \"{v}\": `{}` has no indexed output `{v}`{scalar}; its indexed outputs are: {}",
                    sys.name(),
                    list_names(&names)
                ))
            })
        };
        if name.is_empty()
            || !name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
            || name.starts_with('.')
        {
            return Err(ScenarioError::Invalid(format!("{what}: name = \"{name}\": a profile name is a file name of letters, digits, `_`, `-` and `.`")));
        }
        if out.iter().any(|o| o.name == name) {
            return Err(ScenarioError::Invalid(format!(
                "{what}: name = \"{name}\": two profiles have this name; give one a `name`"
            )));
        }
        let value = find("value", &pf.value)?;
        let position = find("position", &pf.position)?;
        if sizes[value] != sizes[position] {
            return Err(ScenarioError::Invalid(format!(
                "{what}: position = \"{}\": it has {} elements, but value = \"{}\" has {}; they must be indexed alike",
                pf.position, sizes[position], pf.value, sizes[value]
            )));
        }
        if !(pf.length.is_finite() && pf.length > 0.0) {
            return Err(ScenarioError::Invalid(format!(
                "{what}: length = {}: must be a positive number (positions range over [0, length))",
                pf.length
            )));
        }
        if pf.bins < 1 || pf.bins > MAX_BINS {
            return Err(ScenarioError::Invalid(format!(
                "{what}: bins = {}: must be a whole number from 1 to {MAX_BINS}",
                pf.bins
            )));
        }
        if let Some(b) = pf.base {
            if !(b.is_finite() && b != 0.0) {
                return Err(ScenarioError::Invalid(format!(
                    "{what}: base = {b}: a base must be a finite, non-zero number"
                )));
            }
        }
        let from = pf.from.unwrap_or(0.0);
        if !(from.is_finite() && from >= 0.0) {
            return Err(ScenarioError::Invalid(format!(
                "{what}: from = {from}: must be a time of zero or more seconds"
            )));
        }
        if from > file.t_end && t_end_overridden {
            eprintln!("note: {what} is left out: it starts at {from} s, after --t-end {}", file.t_end);
            continue;
        }
        if from > file.t_end {
            return Err(ScenarioError::Invalid(format!(
                "{what}: from = {from}: the run ends at t_end = {}, so nothing would be recorded",
                file.t_end
            )));
        }
        for &m in &pf.marks {
            if !(m.is_finite() && (0.0..=pf.length).contains(&m)) {
                return Err(ScenarioError::Invalid(format!(
                    "{what}: marks = [.. {m} ..]: a mark must be a position in [0, length = {}]",
                    pf.length
                )));
            }
        }
        if !pf.mark_labels.is_empty() && pf.mark_labels.len() != pf.marks.len() {
            return Err(ScenarioError::Invalid(format!(
                "{what}: mark_labels: {} labels for {} marks; give one label per mark or none",
                pf.mark_labels.len(),
                pf.marks.len()
            )));
        }
        let marks = pf
            .marks
            .iter()
            .enumerate()
            .map(|(k, &m)| (m, pf.mark_labels.get(k).cloned().unwrap_or_else(|| format_tick(m))))
            .collect();
        let title = pf.title.clone().unwrap_or_else(|| format!("largest {} along {}", pf.value, pf.position));
        out.push(ProfileSpec {
            name,
            title,
            value,
            position,
            value_name: pf.value.clone(),
            position_name: pf.position.clone(),
            value_unit: units.get(value).cloned().unwrap_or_default(),
            position_unit: units.get(position).cloned().unwrap_or_default(),
            size: sizes[value],
            length: pf.length,
            bins: pf.bins as usize,
            base: pf.base,
            from,
            marks,
        });
    }
    Ok(out)
}

/// Checks the `[[metric]]` tables against the recorded signals and the checked profiles. With
/// `--t-end` shortening the run, a metric whose window ends after the new end, or whose profile
/// was left out, is left out too (with a note), as a spectrum is.
pub(super) fn check_metrics(
    file: &ScenarioFile,
    origin: &str,
    signals: &[Signal],
    profiles: &[ProfileSpec],
    t_end_overridden: bool,
) -> Result<Vec<MetricSpec>, ScenarioError> {
    let recorded: Vec<&str> = signals.iter().map(|s| s.name.as_str()).collect();
    let mut out: Vec<MetricSpec> = Vec::new();
    for (m, mf) in file.metrics.iter().enumerate() {
        let of_name = mf.signal.clone().or_else(|| mf.profile.clone()).unwrap_or_default();
        let name = mf.name.clone().unwrap_or_else(|| format!("{of_name}_{}", mf.stat.name()));
        let what = format!("{origin}: [[metric]] #{} \"{name}\"", m + 1);
        let invalid = |text: String| Err(ScenarioError::Invalid(format!("{what}: {text}")));
        let (of, base, unit, span) = match (&mf.signal, &mf.profile) {
            (Some(_), Some(_)) | (None, None) => {
                return invalid(
                    "give either `signal` (a recorded signal) or `profile` (the name of a [[profile]]), not both or neither"
                        .to_string(),
                )
            }
            (Some(sig), None) => {
                let Some(k) = signals.iter().position(|s| &s.name == sig) else {
                    return invalid(format!(
                        "signal = \"{sig}\": not a recorded signal; the recorded signals are: {}",
                        list_names(&recorded)
                    ));
                };
                let s = &signals[k];
                (Of::Signal(k), s.base, s.unit.clone(), (0.0, file.t_end, "a time in s from 0 to t_end", "s"))
            }
            (None, Some(prof)) => {
                let Some(k) = profiles.iter().position(|p| &p.name == prof) else {
                    if t_end_overridden && file.profiles.iter().any(|p| p.name.as_ref().unwrap_or(&p.value) == prof) {
                        eprintln!("note: {what} is left out: its profile is left out under --t-end {}", file.t_end);
                        continue;
                    }
                    let names: Vec<&str> = profiles.iter().map(|p| p.name.as_str()).collect();
                    return invalid(format!(
                        "profile = \"{prof}\": the scenario has no [[profile]] of this name; its profiles are: {}",
                        list_names(&names)
                    ));
                };
                let p = &profiles[k];
                let u = if p.position_unit.is_empty() { "" } else { p.position_unit.as_str() };
                (Of::Profile(k), p.base, p.value_unit.clone(), (0.0, p.length, "a position from 0 to the profile's length", u))
            }
        };
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
        {
            return invalid(format!(
                "name = \"{name}\": a metric name is letters, digits, `_`, `-` and `.`, since it names a column of a sweep"
            ));
        }
        if out.iter().any(|o| o.name == name) {
            return invalid(format!("name = \"{name}\": two metrics have this name; give one a `name`"));
        }
        if recorded.contains(&name.as_str()) {
            return invalid(format!(
                "name = \"{name}\": a recorded signal has this name, so a sweep's `metrics` could not tell them apart; give the metric another `name`"
            ));
        }
        let window = match &mf.window {
            None => None,
            Some(w) => {
                let (lo, hi, range, unit) = span;
                let text =
                    format!("window = [{}]", w.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(", "));
                let &[a, b] = w.as_slice() else {
                    return invalid(format!("{text}: a window is two numbers, [from, to]"));
                };
                if matches!(of, Of::Signal(_)) && t_end_overridden && (a > hi || b > hi) {
                    eprintln!("note: {what} is left out: its window ends after --t-end {}", file.t_end);
                    continue;
                }
                for v in [a, b] {
                    if !(v.is_finite() && (lo..=hi).contains(&v)) {
                        return invalid(format!("{text}: {v} is not {range} ({hi} {unit})"));
                    }
                }
                if a >= b {
                    return invalid(format!("{text}: the window must end after it starts"));
                }
                Some((a, b))
            }
        };
        let (scale, unit) = if mf.per_unit {
            match base {
                Some(b) => (b, "pu".to_string()),
                None => {
                    let how = match of {
                        Of::Signal(_) => format!("give it one in [per_unit] {of_name} = ..."),
                        Of::Profile(_) => "give the [[profile]] a `base`".to_string(),
                    };
                    return invalid(format!("per_unit = true, but `{of_name}` has no base; {how}"));
                }
            }
        } else {
            (1.0, unit)
        };
        let unit = if mf.stat == Stat::TimeOfMax { "s".to_string() } else { unit };
        let description = mf.description.clone().unwrap_or_else(|| {
            let over = match (window, of) {
                (Some((a, b)), Of::Signal(_)) => format!(" over {}-{} s", format_number(a), format_number(b)),
                (Some((a, b)), Of::Profile(_)) => {
                    format!(" at {}-{} {}", format_number(a), format_number(b), span.3).trim_end().to_string()
                }
                (None, _) => String::new(),
            };
            let pu = if mf.per_unit { " (pu)" } else { "" };
            format!("{} of {of_name}{pu}{over}", mf.stat.words())
        });
        out.push(MetricSpec { name, description, of, of_name, stat: mf.stat, window, scale, unit });
    }
    Ok(out)
}
