//! The names of the state slots, array states expanded element by element.

/// Expands per-state names over array sizes into one name per state slot, placed at the layout's
/// offsets. `sizes[s]` is `None` for a scalar state and the array length otherwise.
pub(super) fn expand_states(
    names: &[(String, String)],
    sizes: &[Option<usize>],
    offsets: &[usize],
    n: usize,
) -> (Vec<String>, Vec<String>) {
    let mut out_names = vec![String::new(); n];
    let mut out_units = vec![String::new(); n];
    for (s, ((name, unit), size)) in names.iter().zip(sizes).enumerate() {
        let base = offsets.get(s).copied().unwrap_or(0);
        match size {
            None => {
                if base < n {
                    out_names[base] = name.clone();
                    out_units[base] = unit.clone();
                }
            }
            Some(len) => {
                for k in 0..*len {
                    if base + k < n {
                        out_names[base + k] = format!("{name}[{}]", k + 1);
                        out_units[base + k] = unit.clone();
                    }
                }
            }
        }
    }
    (out_names, out_units)
}
