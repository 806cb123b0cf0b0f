//! The checks of the `[[array]]` tables (whole arrays at chosen times or at an interval) and of
//! the `[[group]]` tables (element parameters set on the elements found at a position along the
//! chain).

use super::file::ScenarioFile;
use super::ScenarioError;
use crate::output::arrays::{interval_times, ArraySource, ArraySpec, SnapshotPlot, MAX_PLOT_TIMES};
use crate::output::format::{format_number, list_names};
use crate::output::record::ProfileSpec;
use crate::system::System;

/// The most values (rows times elements) one `[[array]]` may record: 1e8 values are about 2 GB of
/// CSV at the 15 to 20 characters a value takes in full precision. The conveyor's 1730 link
/// tensions every 1 ms over 36 s are 6.2e7.
pub const MAX_ARRAY_VALUES: f64 = 1e8;

/// The states of the array state `name` (`chain.v`: the states `chain.v[1]` to `chain.v[n]`), by
/// index, element 1 first; `None` when the system has no state of that name with elements.
pub(super) fn array_states(sys: &dyn System, name: &str) -> Option<Vec<usize>> {
    let prefix = format!("{name}[");
    let mut found: Vec<(usize, usize)> = sys
        .state_names()
        .iter()
        .enumerate()
        .filter_map(|(k, s)| {
            let rest = s.strip_prefix(&prefix)?.strip_suffix(']')?;
            rest.parse::<usize>().ok().map(|e| (e, k))
        })
        .collect();
    found.sort();
    let contiguous = found.iter().enumerate().all(|(j, &(e, _))| e == j + 1);
    (!found.is_empty() && contiguous).then(|| found.into_iter().map(|(_, k)| k).collect())
}

/// The names of the array states of `sys` (`chain.v` for `chain.v[1]`...), for messages.
fn array_state_names(sys: &dyn System) -> Vec<String> {
    let mut v: Vec<String> =
        sys.state_names().iter().filter_map(|s| s.split_once('[').map(|(a, _)| a.to_string())).collect();
    v.dedup();
    v
}

fn times_text(v: &[f64]) -> String {
    format!("[{}]", v.iter().map(|t| format_number(*t)).collect::<Vec<_>>().join(", "))
}

/// Checks the `[[array]]` tables against the system's indexed outputs and array states, the
/// profiles and the run's time span. With `--t-end` shortening the run, times after the new end
/// are left out with a note, like the windows of the other tables.
pub(super) fn check_arrays(
    file: &ScenarioFile,
    origin: &str,
    sys: &dyn System,
    profiles: &[ProfileSpec],
    t_end_overridden: bool,
) -> Result<Vec<ArraySpec>, ScenarioError> {
    let out_names = sys.array_output_names();
    let out_units = sys.array_output_units();
    let out_sizes = sys.array_output_sizes();
    let state_units = sys.state_units();
    let t_end = file.t_end;
    let mut out: Vec<ArraySpec> = Vec::new();
    for (a, af) in file.arrays.iter().enumerate() {
        let name = af.name.clone().unwrap_or_else(|| af.value.clone());
        let what = format!("{origin}: [[array]] #{} \"{name}\"", a + 1);
        let bad = |msg: String| ScenarioError::Invalid(format!("{what}: {msg}"));
        if name.is_empty()
            || !name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
            || name.starts_with('.')
        {
            return Err(bad(format!(
                "name = \"{name}\": an array name is a file name of letters, digits, `_`, `-` and `.`"
            )));
        }
        if out.iter().any(|o| o.name == name) {
            return Err(bad(format!("name = \"{name}\": two arrays have this name; give one a `name`")));
        }
        let (source, unit, size) = if let Some(k) = out_names.iter().position(|n| *n == af.value) {
            (ArraySource::Output(k), out_units.get(k).cloned().unwrap_or_default(), out_sizes[k])
        } else if let Some(idx) = array_states(sys, &af.value) {
            let unit = state_units.get(idx[0]).cloned().unwrap_or_default();
            let n = idx.len();
            (ArraySource::State(idx), unit, n)
        } else {
            let scalar = if sys.output_names().contains(&af.value) || sys.state_names().contains(&af.value) {
                format!(" (`{}` is a single value: record it in [record])", af.value)
            } else {
                String::new()
            };
            return Err(bad(format!(
                "value = \"{}\": `{}` has no indexed output or array state `{}`{scalar}; its indexed outputs are: {}; its array states are: {}",
                af.value,
                sys.name(),
                af.value,
                list_names(&out_names),
                list_names(&array_state_names(sys))
            )));
        };
        for (key, v) in [("from", af.from), ("to", af.to)] {
            if let Some(v) = v {
                if !(v.is_finite() && v >= 0.0 && (v <= t_end || t_end_overridden)) {
                    return Err(bad(format!("{key} = {v}: must be a time in s from 0 to t_end = {t_end}")));
                }
            }
        }
        let (times, interval) = match (&af.times, af.interval) {
            (Some(_), Some(dt)) => {
                return Err(bad(format!(
                    "times and interval = {dt}: give the times or an interval, not both"
                )))
            }
            (None, None) => {
                return Err(bad(
                    "give `times = [..]` (s) or `interval` (s, with optional `from` and `to`)".to_string()
                ))
            }
            (Some(ts), None) => {
                if af.from.is_some() || af.to.is_some() {
                    return Err(bad(format!(
                        "times = {}: `from` and `to` go with `interval`; the times say when",
                        times_text(ts)
                    )));
                }
                if ts.is_empty() {
                    return Err(bad("times = []: give at least one time".to_string()));
                }
                for (k, &t) in ts.iter().enumerate() {
                    if !(t.is_finite() && t >= 0.0) {
                        return Err(bad(format!(
                            "times = {}: {} is not a time of zero or more seconds",
                            times_text(ts),
                            format_number(t)
                        )));
                    }
                    if k > 0 && t <= ts[k - 1] {
                        return Err(bad(format!(
                            "times = {}: the times must increase ({} comes after {})",
                            times_text(ts),
                            format_number(t),
                            format_number(ts[k - 1])
                        )));
                    }
                    if t > t_end && !t_end_overridden {
                        return Err(bad(format!(
                            "times = {}: {} is after the end of the run, t_end = {t_end}",
                            times_text(ts),
                            format_number(t)
                        )));
                    }
                }
                let kept: Vec<f64> = ts.iter().copied().filter(|&t| t <= t_end).collect();
                if kept.len() < ts.len() {
                    eprintln!(
                        "note: {what}: the times after --t-end {t_end} are left out{}",
                        if kept.is_empty() { ", and with them the array" } else { "" }
                    );
                }
                (kept, None)
            }
            (None, Some(dt)) => {
                if !(dt.is_finite() && dt > 0.0) {
                    return Err(bad(format!("interval = {dt}: must be a positive number of seconds")));
                }
                let from = af.from.unwrap_or(0.0);
                let to = af.to.unwrap_or(t_end).min(t_end);
                if from >= to {
                    if t_end_overridden {
                        eprintln!(
                            "note: {what} is left out: it starts at {from} s, at or after --t-end {t_end}"
                        );
                        continue;
                    }
                    return Err(bad(format!(
                        "from = {from}, to = {to}: the recording must end after it starts"
                    )));
                }
                let rows = (to - from) / dt + 1.0;
                if rows * size as f64 > MAX_ARRAY_VALUES {
                    return Err(bad(format!(
                        "interval = {dt}: {rows:.0} rows of {size} elements are {:.1e} values, more than {MAX_ARRAY_VALUES:e} (about 2 GB of CSV); choose a longer interval or a shorter `from`-`to` window",
                        rows * size as f64
                    )));
                }
                (interval_times(from, to, dt), Some(dt))
            }
        };
        if times.is_empty() {
            continue;
        }
        let plot = match &af.profile {
            None => None,
            Some(pname) => {
                let Some(p) = profiles.iter().find(|p| &p.name == pname) else {
                    let names: Vec<&str> = profiles.iter().map(|p| p.name.as_str()).collect();
                    return Err(bad(format!(
                        "profile = \"{pname}\": there is no [[profile]] of that name; the profiles are: {}",
                        list_names(&names)
                    )));
                };
                if !matches!(source, ArraySource::Output(k) if k == p.value) {
                    return Err(bad(format!(
                        "profile = \"{pname}\": the profile is of `{}`, the array of `{}`; a snapshot plot draws the profile's own value",
                        p.value_name, af.value
                    )));
                }
                if interval.is_some() || times.len() > MAX_PLOT_TIMES {
                    return Err(bad(format!(
                        "profile = \"{pname}\": a snapshot plot draws one line per time, for at most {MAX_PLOT_TIMES} `times`; this array has {} (record the others in an array without `profile`)",
                        times.len()
                    )));
                }
                Some(SnapshotPlot {
                    profile: p.name.clone(),
                    title: format!("{} at chosen times", p.title),
                    position: p.position,
                    position_name: p.position_name.clone(),
                    position_unit: p.position_unit.clone(),
                    length: p.length,
                    bins: p.bins,
                    base: p.base,
                    marks: p.marks.clone(),
                })
            }
        };
        out.push(ArraySpec { name, value_name: af.value.clone(), unit, source, size, times, interval, plot });
    }
    Ok(out)
}

/// The 1-based elements of a group: `positions` are the elements' positions (element 1 first);
/// the front is the element nearest to `at`, and the group is it and the `elements - 1` before it
/// (cyclically), or every element with its position in `[at - length, at]`.
pub fn group_elements(
    positions: &[f64],
    at: f64,
    elements: Option<usize>,
    length: Option<f64>,
) -> Vec<usize> {
    let n = positions.len();
    match (elements, length) {
        (Some(count), _) => {
            let front = (0..n)
                .min_by(|&a, &b| (positions[a] - at).abs().total_cmp(&(positions[b] - at).abs()))
                .unwrap_or(0);
            let mut v: Vec<usize> = (0..count.min(n)).map(|j| (front + n - j) % n + 1).collect();
            v.sort();
            v
        }
        (None, Some(len)) => {
            (0..n).filter(|&i| positions[i] >= at - len && positions[i] <= at).map(|i| i + 1).collect()
        }
        (None, None) => Vec::new(),
    }
}

/// Sets the `[[group]]` tables' parameters on `sys`: for each group the elements found at its
/// position ([`group_elements`]) with the positions evaluated from the model at the initial state
/// `x0` (inputs `u0`), moved on by `travel`. Returns per group the elements set, for the summary.
pub(super) fn apply_groups(
    sys: &mut dyn System,
    file: &ScenarioFile,
    origin: &str,
    x0: &[f64],
    u0: &[f64],
) -> Result<Vec<(String, Vec<usize>)>, ScenarioError> {
    let mut done = Vec::new();
    for (g, gf) in file.groups.iter().enumerate() {
        let what = format!("{origin}: [[group]] #{} \"{}\"", g + 1, gf.param);
        let bad = |msg: String| ScenarioError::Invalid(format!("{what}: {msg}"));
        let names = sys.array_output_names();
        let Some(k) = names.iter().position(|n| *n == gf.position) else {
            return Err(bad(format!(
                "position = \"{}\": `{}` has no indexed output `{}`; its indexed outputs are: {}",
                gf.position,
                sys.name(),
                gf.position,
                list_names(&names)
            )));
        };
        let n = sys.array_output_sizes()[k];
        let Some(param) = sys.params().into_iter().find(|p| p.name == gf.param) else {
            let arrays: Vec<String> =
                sys.params().into_iter().filter(|p| p.size.is_some()).map(|p| p.name).collect();
            return Err(bad(format!(
                "param = \"{}\": `{}` has no parameter `{}`; its array parameters are: {}",
                gf.param,
                sys.name(),
                gf.param,
                list_names(&arrays)
            )));
        };
        if param.size.is_none() {
            return Err(bad(format!(
                "param = \"{}\": the parameter is not an array; a group sets one element per chain element",
                gf.param
            )));
        }
        let mut x = x0.to_vec();
        match (gf.travel, &gf.displacement) {
            (Some(d), Some(state)) => {
                if !d.is_finite() {
                    return Err(bad(format!("travel = {d}: must be a finite distance")));
                }
                let Some(idx) = array_states(&*sys, state) else {
                    return Err(bad(format!(
                        "displacement = \"{state}\": `{}` has no array state `{state}`; its array states are: {}",
                        sys.name(),
                        list_names(&array_state_names(&*sys))
                    )));
                };
                for i in idx {
                    x[i] += d;
                }
            }
            (Some(d), None) => {
                return Err(bad(format!(
                    "travel = {d}: give `displacement`, the array state the travel is added to (e.g. \"chain.x\")"
                )))
            }
            (None, Some(state)) => {
                return Err(bad(format!("displacement = \"{state}\": it goes with `travel`, which is missing")))
            }
            (None, None) => {}
        }
        let mut pos = vec![0.0; n];
        sys.array_output(k, 0.0, &x, u0, &mut pos);
        let lo = pos.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = pos.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let spacing = if n > 1 { (hi - lo) / (n - 1) as f64 } else { 0.0 };
        if !(gf.at.is_finite() && gf.at >= 0.0) {
            return Err(bad(format!(
                "at = {}: must be a position of zero or more along `{}`",
                gf.at, gf.position
            )));
        }
        if !(gf.at >= lo - spacing && gf.at <= hi + spacing) {
            return Err(bad(format!(
                "at = {}: outside the chain: its {n} elements are at {} to {} (`{}`)",
                gf.at,
                format_number(lo),
                format_number(hi),
                gf.position
            )));
        }
        let elements = match (gf.elements, gf.length) {
            (Some(_), Some(l)) => {
                return Err(bad(format!("length = {l}: give `elements` or `length`, not both")))
            }
            (None, None) => {
                return Err(bad("give the group's size: `elements` (a count) or `length`".to_string()))
            }
            (Some(c), None) => {
                if c < 1 || c as usize > n {
                    return Err(bad(format!(
                        "elements = {c}: must be a whole number from 1 to the chain's {n}"
                    )));
                }
                group_elements(&pos, gf.at, Some(c as usize), None)
            }
            (None, Some(l)) => {
                if !(l.is_finite() && l > 0.0) {
                    return Err(bad(format!("length = {l}: must be a positive length")));
                }
                let v = group_elements(&pos, gf.at, None, Some(l));
                if v.is_empty() {
                    return Err(bad(format!(
                        "at = {}, length = {l}: no element lies in [{}, {}]",
                        gf.at,
                        format_number(gf.at - l),
                        gf.at
                    )));
                }
                v
            }
        };
        let value = gf.value.unwrap_or(1.0);
        if !value.is_finite() {
            return Err(bad(format!("value = {value}: must be finite")));
        }
        for &e in &elements {
            sys.set_param(&gf.param, Some(e), value)
                .map_err(|source| ScenarioError::SystemAt { at: format!("{what}: element {e}"), source })?;
        }
        done.push((gf.param.clone(), elements));
    }
    Ok(done)
}
