//! `[inputs]` values: a number or a list of `[time, value]` points, as a schedule and back.

use super::ScenarioError;
use crate::solve::Schedule;

pub(crate) fn value_text(v: &toml::Value) -> String {
    let s = v.to_string();
    if s.len() > 80 {
        format!(
            "{}...",
            &s[..s.char_indices().take_while(|(i, _)| *i < 77).last().map_or(0, |(i, c)| i + c.len_utf8())]
        )
    } else {
        s
    }
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// Turns an `[inputs]` value into a schedule.
pub fn schedule_of(v: &toml::Value) -> Result<Schedule, ScenarioError> {
    if let Some(x) = number(v) {
        return Ok(Schedule::constant(x)?);
    }
    let toml::Value::Array(items) = v else {
        return Err(ScenarioError::NotASchedule);
    };
    let mut points = Vec::with_capacity(items.len());
    for (k, item) in items.iter().enumerate() {
        let pair = match item {
            toml::Value::Array(p) if p.len() == 2 => (number(&p[0]), number(&p[1])),
            _ => (None, None),
        };
        match pair {
            (Some(t), Some(x)) => points.push((t, x)),
            _ => return Err(ScenarioError::NotAPoint { point: k + 1, text: value_text(item) }),
        }
    }
    Ok(Schedule::from_points(points)?)
}

/// The schedule as a TOML value.
pub fn schedule_value(s: &Schedule) -> toml::Value {
    match s {
        Schedule::Constant(v) => toml::Value::Float(*v),
        Schedule::Points(p) => toml::Value::Array(
            p.iter()
                .map(|(t, v)| toml::Value::Array(vec![toml::Value::Float(*t), toml::Value::Float(*v)]))
                .collect(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_schedules_say_why() {
        let v: toml::Value = toml::from_str::<toml::Table>("a = [[0, 1], [2]]").unwrap()["a"].clone();
        assert!(schedule_of(&v).unwrap_err().to_string().contains("point 2 `[2]`"));
        let v: toml::Value = toml::from_str::<toml::Table>("a = [[1, 1], [0, 2]]").unwrap()["a"].clone();
        assert!(schedule_of(&v).unwrap_err().to_string().contains("must not decrease"));
        let v: toml::Value = toml::from_str::<toml::Table>("a = \"x\"").unwrap()["a"].clone();
        assert!(schedule_of(&v).unwrap_err().to_string().contains("expected a number"));
    }
}
