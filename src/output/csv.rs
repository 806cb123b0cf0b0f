//! `signals.csv`, written line by line.

use std::fmt::Write as _;

use super::format::{csv_field, format_number};
use super::record::{Recording, Signal};

/// The CSV column name of a signal: `name [unit]`, or just the name when the unit is unknown.
pub fn column_name(s: &Signal) -> String {
    if s.unit.is_empty() {
        s.name.clone()
    } else {
        format!("{} [{}]", s.name, s.unit)
    }
}

/// Writes `signals.csv` line by line to `w`, so that a long recording is never held twice (as
/// samples and as text) in memory.
pub fn write_csv(signals: &[Signal], rec: &Recording, w: &mut impl std::io::Write) -> std::io::Result<()> {
    let mut line = String::from("time_s");
    for s in signals {
        line.push(',');
        line.push_str(&csv_field(&column_name(s)));
        if s.base.is_some() {
            line.push(',');
            line.push_str(&csv_field(&format!("{} [pu]", s.name)));
        }
    }
    line.push('\n');
    w.write_all(line.as_bytes())?;
    for r in 0..rec.len() {
        line.clear();
        line.push_str(&format_number(rec.times[r]));
        for (k, s) in signals.iter().enumerate() {
            let v = rec.value(r, k);
            let _ = write!(line, ",{}", format_number(v));
            if let Some(b) = s.base {
                let _ = write!(line, ",{}", format_number(v / b));
            }
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    Ok(())
}

/// The fields of one CSV line, with the quotes of quoted fields removed.
pub fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::record::SignalSource;

    fn sig(name: &str, unit: &str, base: Option<f64>) -> Signal {
        Signal { name: name.into(), unit: unit.into(), source: SignalSource::State(0), base }
    }

    #[test]
    fn csv_has_units_and_per_unit_columns() {
        let signals = vec![sig("T_e", "N*m", Some(2.0)), sig("w", "rad/s", None)];
        let mut rec = Recording::new(2);
        rec.push(0.0, &[1.0, 2.0]);
        rec.push(0.001, &[3.0, 1e-7]);
        let mut bytes = Vec::new();
        write_csv(&signals, &rec, &mut bytes).expect("written to memory");
        let text = String::from_utf8(bytes).expect("UTF-8");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "time_s,T_e [N*m],T_e [pu],w [rad/s]");
        assert_eq!(lines[1], "0,1,0.5,2");
        assert_eq!(lines[2], "0.001,3,1.5,1e-7");
    }
}
