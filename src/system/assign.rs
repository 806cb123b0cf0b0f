//! Assignments to a model's names: `NAME=VALUE`, an element as `x[3]=VALUE`.

/// Splits `name` or `name[k]` into the name and the 1-based index.
pub fn parse_key(key: &str) -> Result<(String, Option<usize>), String> {
    let key = key.trim();
    match key.split_once('[') {
        None => {
            if key.is_empty() {
                Err("the name is empty".to_string())
            } else {
                Ok((key.to_string(), None))
            }
        }
        Some((name, rest)) => {
            let k = rest
                .strip_suffix(']')
                .and_then(|k| k.trim().parse::<usize>().ok())
                .filter(|&k| k >= 1)
                .ok_or_else(|| {
                format!("`{key}` is not a name or an element like `{}[3]` (indices start at 1)", name.trim())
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
}
