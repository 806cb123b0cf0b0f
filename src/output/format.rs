//! Numbers and names as text: CSV numbers, numbers for people (significant digits, SI prefixes),
//! file-name slugs, name lists in messages.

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

/// The significant digits of numbers meant for people: the terminal's tables, the metrics and the
/// plots' tick labels. Four digits resolve a change of 0.1 % at every magnitude, finer than any
/// comparison with the thesis needs.
pub const SIG_DIGITS: usize = 4;

/// The decimal exponent of `v` after rounding to `digits` significant digits (999.96 at four
/// digits rounds to 1000 and has exponent 3); 0 for zero and non-finite values.
fn rounded_exponent(v: f64, digits: usize) -> i32 {
    if v == 0.0 || !v.is_finite() {
        return 0;
    }
    let s = format!("{:.*e}", digits.saturating_sub(1), v);
    s.rsplit_once('e').and_then(|(_, e)| e.parse().ok()).unwrap_or(0)
}

/// `v` at `digits` significant digits: fixed-point from 1e-3 to below 1e5 (`57.45`, `0.01600`,
/// `12350`), otherwise scientific (`-1.698e6`). Zero is `0`; non-finite values are `NaN`, `inf`.
pub fn format_sig(v: f64, digits: usize) -> String {
    let digits = digits.max(1);
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let e = rounded_exponent(v, digits);
    if (-3..5).contains(&e) {
        let decimals = (digits as i32 - 1 - e).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{:.*e}", digits - 1, v)
    }
}

/// A unit as people write it: `N*m` is `N m`, and `1` (dimensionless) is no unit at all.
pub fn unit_text(unit: &str) -> String {
    if unit == "1" {
        String::new()
    } else {
        unit.replace('*', " ")
    }
}

/// Whether values in `unit` take an SI prefix (`kN m`, `MW`, `kA`, `ms`). Units of several
/// factors other than `N m` keep their form, since a prefix before `rad/s` or `kg m^2` reads
/// wrongly; seconds take only the prefixes below one (`ms`, `us`), since `ks` is not a unit anyone
/// reads a time in.
fn takes_prefix(unit: &str) -> bool {
    matches!(unit, "W" | "A" | "V" | "N" | "N*m" | "J" | "Hz" | "Pa" | "VA" | "var" | "N/m" | "s")
}

/// The SI prefix of a power of 1000, for exponents from -12 to 12.
fn prefix_of(e3: i32) -> &'static str {
    match e3 {
        -12 => "p",
        -9 => "n",
        -6 => "u",
        -3 => "m",
        3 => "k",
        6 => "M",
        9 => "G",
        12 => "T",
        _ => "",
    }
}

/// The power of 1000 (a multiple of 3 from -12 to 12) that puts `v`, rounded to `digits`
/// significant digits, into [1, 1000) in `unit`; 0 for a unit without prefixes.
pub fn si_exponent(v: f64, unit: &str, digits: usize) -> i32 {
    if !takes_prefix(unit) || v == 0.0 || !v.is_finite() {
        return 0;
    }
    let e3 = rounded_exponent(v, digits).div_euclid(3) * 3;
    let e3 = e3.clamp(-12, 12);
    if unit == "s" {
        e3.min(0)
    } else {
        e3
    }
}

/// The unit `unit` scaled by `10^e3` as people write it: `kN m`, `MW`, `ms`.
pub fn prefixed_unit(unit: &str, e3: i32) -> String {
    format!("{}{}", prefix_of(e3), unit_text(unit))
}

/// `v` in `unit` at `digits` significant digits with an SI prefix: `(text, unit)` like
/// `("586.9", "kW")` for 586 900 W or `("-1.698", "MN m")` for -1 698 070 N*m. Units without
/// prefixes are only reformatted: `("5.100", "rad/s")`.
pub fn format_si(v: f64, unit: &str, digits: usize) -> (String, String) {
    let e3 = si_exponent(v, unit, digits);
    (format_sig(v / 10f64.powi(e3), digits), prefixed_unit(unit, e3))
}

/// A table for the terminal: each line indented two spaces, the cells separated by two spaces and
/// padded to their column's widest cell, left-aligned in the columns `left` and right-aligned in
/// the others (numbers), trailing spaces cut. Rows may have fewer cells than others.
pub fn aligned(rows: &[Vec<String>], left: &[usize]) -> String {
    let n = rows.iter().map(Vec::len).max().unwrap_or(0);
    let widths: Vec<usize> = (0..n)
        .map(|c| rows.iter().filter_map(|r| r.get(c)).map(|x| x.chars().count()).max().unwrap_or(0))
        .collect();
    let mut out = String::new();
    for r in rows {
        let cells: Vec<String> = r
            .iter()
            .enumerate()
            .map(|(c, x)| {
                if left.contains(&c) {
                    format!("{x:<w$}", w = widths[c])
                } else {
                    format!("{x:>w$}", w = widths[c])
                }
            })
            .collect();
        out.push_str("  ");
        out.push_str(cells.join("  ").trim_end());
        out.push('\n');
    }
    out
}

/// A signal's entry of summary.json as people read it: the unit with one SI prefix (that of its
/// largest magnitude, so that its values compare) and its minimum, maximum, time of the maximum
/// and final value at four significant digits, `-` where absent.
pub struct SignalText {
    pub unit: String,
    pub min: String,
    pub max: String,
    pub t_max: String,
    pub last: String,
}

impl SignalText {
    /// From one entry of summary.json's `signals` (`unit`, `min`, `max`, `t_max`, `final`).
    pub fn of(entry: &serde_json::Value) -> SignalText {
        let unit = entry["unit"].as_str().unwrap_or("");
        let largest = ["final", "min", "max"]
            .iter()
            .filter_map(|k| entry[*k].as_f64())
            .filter(|x| x.is_finite())
            .fold(0.0f64, |m, x| m.max(x.abs()));
        let e3 = si_exponent(largest, unit, SIG_DIGITS);
        let scaled = |k: &str| {
            entry[k].as_f64().map_or("-".to_string(), |x| format_sig(x / 10f64.powi(e3), SIG_DIGITS))
        };
        SignalText {
            unit: prefixed_unit(unit, e3),
            min: scaled("min"),
            max: scaled("max"),
            t_max: entry["t_max"].as_f64().map_or("-".to_string(), |t| format_sig(t, SIG_DIGITS)),
            last: scaled("final"),
        }
    }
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

/// A list of names for a message, shortened when long.
pub fn list_names<S: AsRef<str>>(names: &[S]) -> String {
    if names.is_empty() {
        return "(none)".to_string();
    }
    const MAX: usize = 24;
    let shown: Vec<&str> = names.iter().take(MAX).map(|s| s.as_ref()).collect();
    if names.len() > MAX {
        format!("{}, ... ({} in all)", shown.join(", "), names.len())
    } else {
        shown.join(", ")
    }
}

/// The text cut at a word boundary to at most about `max` characters, with an ellipsis if cut.
pub fn shorten(text: &str, max: usize) -> String {
    let text = text.split_whitespace().collect::<Vec<_>>().join(" ");
    if text.chars().count() <= max {
        return text;
    }
    let mut out = String::new();
    for word in text.split(' ') {
        if out.chars().count() + word.chars().count() + 1 > max {
            break;
        }
        if !out.is_empty() {
            out.push(' ');
        }
        out.push_str(word);
    }
    if out.is_empty() {
        out = text.chars().take(max).collect();
    }
    out.push_str(" ...");
    out
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slugs() {
        assert_eq!(slug("Motor torque (T_e)"), "motor_torque_t_e");
        assert_eq!(slug("***"), "panel");
    }

    #[test]
    fn significant_digits() {
        let f = |v: f64| format_sig(v, 4);
        assert_eq!(f(-1698070.1740867645), "-1.698e6");
        assert_eq!(f(57.4512), "57.45");
        assert_eq!(f(0.016), "0.01600");
        assert_eq!(f(12345.6), "12346");
        assert_eq!(f(999.96), "1000");
        assert_eq!(f(99999.6), "1.000e5");
        assert_eq!(f(9.999999999999999e-5), "1.000e-4");
        assert_eq!(f(0.0), "0");
        assert_eq!(f(f64::NAN), "NaN");
    }

    #[test]
    fn si_prefixes_in_the_unit() {
        let f = |v: f64, u: &str| format_si(v, u, 4);
        assert_eq!(f(586_900.0, "W"), ("586.9".to_string(), "kW".to_string()));
        assert_eq!(f(1_698_070.17, "W"), ("1.698".to_string(), "MW".to_string()));
        assert_eq!(f(-1_698_070.17, "N*m"), ("-1.698".to_string(), "MN m".to_string()));
        assert_eq!(f(57.45, "A"), ("57.45".to_string(), "A".to_string()));
        assert_eq!(f(999_960.0, "W"), ("1.000".to_string(), "MW".to_string()));
        assert_eq!(f(0.008, "s"), ("8.000".to_string(), "ms".to_string()));
        assert_eq!(f(20.9, "s"), ("20.90".to_string(), "s".to_string()));
        assert_eq!(f(5.1, "rad/s"), ("5.100".to_string(), "rad/s".to_string()));
        assert_eq!(f(0.5, "1"), ("0.5000".to_string(), String::new()));
    }
}
