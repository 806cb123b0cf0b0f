//! Result folders: the recorded signals, a summary, plots and a copy of the scenario.
//!
//! A run writes one folder (default `results/<scenario name>/`):
//!
//! - `signals.csv`: a `time_s` column, then one column per recorded signal named with its unit, like
//!   `T_e [N*m]`, each followed by `T_e [pu]` when the signal has a per-unit base;
//! - `summary.json`: the scenario, the system, the integrator settings, the work counters, per signal
//!   the minimum, the maximum, their times (true extremes, tracked at every integrator step, see
//!   [`super::Extremes`]), the recorded samples' extremes and the final value, the event log, and
//!   `warnings`: a list of sentences, empty when there are none (an RK4 step near its stability
//!   bound, a signal that the recording interval aliases), each also printed once on stderr;
//! - `plots/*.svg`: one file per plot panel and `plots/overview.svg` with all panels stacked;
//! - for each `[[profile]]`, `profiles/NAME.csv` (per position bin the largest and smallest value
//!   of an indexed output over the run, see [`super::Profile`]) and `plots/profile_NAME.svg`;
//! - `scenario.toml`: the scenario as given.
//!
//! The folder is written atomically: everything goes into a temporary sibling folder, which is then
//! renamed into place, replacing an older result. A folder that exists but does not hold an afc
//! result (no `summary.json`) and is not empty is never replaced.

use std::path::{Path, PathBuf};

use super::OutputError;

/// Why `name` cannot be the one folder a result gets below `results/`, if it cannot: empty, holding a
/// path separator, or `.`/`..` (any of which would put the result elsewhere).
pub fn result_name_problem(name: &str) -> Option<&'static str> {
    if name.is_empty() {
        Some("it is empty")
    } else if name.contains(['/', '\\']) {
        Some("it holds a path separator")
    } else if name == "." || name == ".." {
        Some("it names the folder itself or its parent")
    } else {
        None
    }
}

/// Writes a folder atomically: `fill` writes into a fresh temporary sibling of `dest`, which then
/// replaces `dest`. On any error the temporary folder is removed and `dest` is left as it was.
pub fn write_atomically<E: From<OutputError>>(
    dest: &Path,
    fill: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    let parent = match dest.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let leaf = dest
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| OutputError::NoFolderName(dest.to_path_buf()))?;
    if dest.exists() {
        if !dest.is_dir() {
            return Err(OutputError::NotAFolder(dest.to_path_buf()).into());
        }
        let empty = std::fs::read_dir(dest).map(|mut d| d.next().is_none()).unwrap_or(false);
        if !empty && !dest.join("summary.json").is_file() {
            return Err(OutputError::NotAResultFolder(dest.to_path_buf()).into());
        }
    }
    std::fs::create_dir_all(&parent)
        .map_err(|source| OutputError::CreateFolder { path: parent.clone(), source })?;
    let stamp = format!(
        "{}-{}",
        std::process::id(),
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0)
    );
    let tmp = parent.join(format!(".{leaf}.tmp-{stamp}"));
    std::fs::create_dir(&tmp).map_err(|source| OutputError::CreateFolder { path: tmp.clone(), source })?;
    if let Err(e) = fill(&tmp) {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    let old = parent.join(format!(".{leaf}.old-{stamp}"));
    let had_old = dest.exists();
    if had_old {
        if let Err(e) = std::fs::rename(dest, &old) {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(OutputError::MoveAside { path: dest.to_path_buf(), source: e }.into());
        }
    }
    if let Err(e) = std::fs::rename(&tmp, dest) {
        if had_old {
            let _ = std::fs::rename(&old, dest);
        }
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(OutputError::MoveInto { path: dest.to_path_buf(), source: e }.into());
    }
    if had_old {
        let _ = std::fs::remove_dir_all(&old);
    }
    Ok(())
}

/// Writes `text` to `dir/name`, naming the file in the error.
pub fn write_file(dir: &Path, name: &str, text: &str) -> Result<(), OutputError> {
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent)
            .map_err(|source| OutputError::CreateDir { path: parent.to_path_buf(), source })?;
    }
    std::fs::write(&p, text).map_err(|source| OutputError::Write { path: p.clone(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_replace_results_but_not_other_folders() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("a/run");
        write_atomically(&dest, |d| write_file(d, "summary.json", "{}")).unwrap();
        write_atomically(&dest, |d| write_file(d, "summary.json", "{\"v\":2}")).unwrap();
        assert_eq!(std::fs::read_to_string(dest.join("summary.json")).unwrap(), "{\"v\":2}");
        // A failing fill leaves the older result alone and no temporary folder behind.
        assert!(write_atomically(&dest, |_| Err(OutputError::Plot("boom".into()))).is_err());
        assert_eq!(std::fs::read_to_string(dest.join("summary.json")).unwrap(), "{\"v\":2}");
        assert_eq!(std::fs::read_dir(dir.path().join("a")).unwrap().count(), 1);
        // A folder with other content is never replaced.
        let other = dir.path().join("other");
        std::fs::create_dir(&other).unwrap();
        std::fs::write(other.join("notes.txt"), "keep").unwrap();
        let e = write_atomically(&other, |d| write_file(d, "summary.json", "{}")).unwrap_err().to_string();
        assert!(e.contains("not an afc result folder"), "{e}");
        assert!(other.join("notes.txt").is_file());
    }
}
