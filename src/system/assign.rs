//! Assignments to a model's names: `NAME=VALUE`, an element as `x[3]=VALUE`.
//!
//! Every command that takes `--set NAME=VALUE` (`afc run`, `afc simulate`, `afc modes`,
//! `afc model eval`), and the `set` list of a sweep file, parses it with [`parse_assignment`];
//! scenario files write the same keys as `"x[3]" = VALUE`, parsed with [`parse_key`].

use super::SystemError;

/// A parsed `NAME=VALUE` or `NAME[K]=VALUE`.
#[derive(Clone, Debug, PartialEq)]
pub struct Assignment {
    /// The assignment as written, for messages.
    pub text: String,
    /// The left-hand side, trimmed: `x[3]`.
    pub key: String,
    pub name: String,
    /// The 1-based element index.
    pub index: Option<usize>,
    pub value: f64,
}

/// The left-hand side of `NAME=VALUE`, trimmed; the whole text when it has no `=`.
pub fn assigned_key(text: &str) -> &str {
    text.split_once('=').map_or(text, |(lhs, _)| lhs).trim()
}

/// Parses `NAME=VALUE` or `NAME[K]=VALUE`. `example` shows the form in the message of an
/// assignment without `=`, with names of the command at hand (e.g. "`J=40` or `x[3]=0.1`").
pub fn parse_assignment(text: &str, example: &'static str) -> Result<Assignment, SystemError> {
    let (lhs, rhs) =
        text.split_once('=').ok_or_else(|| SystemError::NoEquals { text: text.to_string(), example })?;
    if lhs.trim_end().ends_with('*') {
        return Err(SystemError::ScaleNotTaken { text: text.to_string() });
    }
    let value: f64 = rhs
        .trim()
        .parse()
        .map_err(|_| SystemError::NotANumber { text: text.to_string(), value: rhs.trim().to_string() })?;
    let (name, index) =
        parse_key(lhs).map_err(|e| SystemError::Key { text: text.to_string(), source: Box::new(e) })?;
    Ok(Assignment { text: text.to_string(), key: lhs.trim().to_string(), name, index, value })
}

/// Splits `name` or `name[k]` into the name and the 1-based index.
pub fn parse_key(key: &str) -> Result<(String, Option<usize>), SystemError> {
    let key = key.trim();
    match key.split_once('[') {
        None => {
            if key.is_empty() {
                Err(SystemError::EmptyName)
            } else {
                Ok((key.to_string(), None))
            }
        }
        Some((name, rest)) => {
            let k = rest
                .strip_suffix(']')
                .and_then(|k| k.trim().parse::<usize>().ok())
                .filter(|&k| k >= 1)
                .ok_or_else(|| SystemError::BadIndex {
                key: key.to_string(),
                name: name.trim().to_string(),
            })?;
            Ok((name.trim().to_string(), Some(k)))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_with_indices() {
        assert_eq!(parse_key("x[3]").unwrap(), ("x".to_string(), Some(3)));
        assert_eq!(parse_key("gb.eta").unwrap(), ("gb.eta".to_string(), None));
        assert!(parse_key("x[0]").is_err());
        assert!(parse_key("x[a]").is_err());
    }

    #[test]
    fn assignments_keep_their_messages() {
        let a = parse_assignment(" x[3] = 0.5", "`J=40`").unwrap();
        assert_eq!((a.key.as_str(), a.name.as_str(), a.index, a.value), ("x[3]", "x", Some(3), 0.5));
        let e = parse_assignment("x", "`J=40` or `x[3]=0.1`").unwrap_err();
        assert_eq!(e.to_string(), "--set `x`: expected NAME=VALUE, for example `J=40` or `x[3]=0.1`");
        let e = parse_assignment("J=abc", "").unwrap_err();
        assert_eq!(e.to_string(), "--set `J=abc`: the value `abc` is not a number");
        let e = parse_assignment("x[a]=1", "").unwrap_err();
        assert_eq!(
            e.to_string(),
            "--set `x[a]=1`: `x[a]` is not a name or an element like `x[3]` (indices start at 1)"
        );
        assert_eq!(assigned_key(" k = 2"), "k");
        assert_eq!(assigned_key("k"), "k");
    }
}
