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
//! - `plots/*.svg` and `plots/*.png` (the same drawing): one plot per panel and
//!   `plots/overview` with all panels stacked;
//! - for each `[[profile]]`, `profiles/NAME.csv` (per position bin the largest and smallest value
//!   of an indexed output over the run, see [`super::Profile`]) and `plots/profile_NAME.svg` (`.png`);
//! - `scenario.toml`: the scenario as given;
//! - `.afc-result`: the mark that afc wrote the folder ([`RESULT_MARK`]).
//!
//! # How a folder `DIR/NAME` is written
//!
//! - **One writer per folder.** The writer holds an exclusive lock on `DIR/.NAME.afc-lock` for the
//!   whole time it writes (a sweep: from before its first run); a second afc process (or thread) that
//!   wants the same folder fails at once, naming the folder, instead of racing the first. The lock
//!   file is removed when the writer is done; one left by a killed process is harmless, since the
//!   kernel releases its lock.
//! - **Leftovers of a killed writer are cleaned up** by the next writer of the same folder, holding
//!   the lock: temporary folders `DIR/.NAME.tmp-*` are removed, and a result that a kill left only
//!   as `DIR/.NAME.old-*` (no `DIR/NAME`) is moved back into place first.
//! - **Old or new, never neither.** Everything is written into a fresh temporary folder
//!   `DIR/.NAME.tmp-*` (made by `tempfile`), marked last, and then swapped with `DIR/NAME` in one
//!   atomic exchange (`renameat2(RENAME_EXCHANGE)` on Linux), after which the old result, now under
//!   the temporary name, is removed. Where the exchange is not supported the old result is first
//!   renamed to `DIR/.NAME.old-*` and the new one renamed into place; a kill between the two renames
//!   is repaired by the next writer as above.
//! - **Only afc results are replaced.** `DIR/NAME` is replaced only when it is missing, empty, or
//!   holds the mark `.afc-result`. A folder with other content is refused; so is one that holds a
//!   `summary.json` but no mark, written by an afc from before the mark (or by something else): the
//!   error says to remove it or choose another `--out`, since nothing proves afc wrote it.

use std::fs::File;
use std::path::{Path, PathBuf};

use super::OutputError;

/// The file that marks a folder as an afc result, which a later run may replace.
pub const RESULT_MARK: &str = ".afc-result";

/// The text of [`RESULT_MARK`].
const RESULT_MARK_TEXT: &str =
    "This folder is an afc result: afc replaces it when a later run writes to the same folder.\n";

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

/// The exclusive right to write one result folder, held from [`OutputLock::acquire`] until it is
/// dropped; see the module documentation for the rules.
#[derive(Debug)]
pub struct OutputLock {
    dest: PathBuf,
    parent: PathBuf,
    leaf: String,
    lock_path: PathBuf,
    /// The locked file; the kernel holds the lock as long as this is open.
    file: Option<File>,
}

impl OutputLock {
    /// Takes the lock of `dest`, failing at once when another writer holds it; then cleans up what
    /// killed writers of `dest` left and checks that `dest` may be replaced.
    pub fn acquire(dest: &Path) -> Result<OutputLock, OutputError> {
        let parent = match dest.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let leaf = dest
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .ok_or_else(|| OutputError::NoFolderName(dest.to_path_buf()))?;
        if dest.exists() && !dest.is_dir() {
            return Err(OutputError::NotAFolder(dest.to_path_buf()));
        }
        std::fs::create_dir_all(&parent)
            .map_err(|source| OutputError::CreateFolder { path: parent.clone(), source })?;
        let lock_path = parent.join(format!(".{leaf}.afc-lock"));
        let file = lock_file(dest, &lock_path)?;
        let lock = OutputLock { dest: dest.to_path_buf(), parent, leaf, lock_path, file };
        lock.recover()?;
        replaceable(&lock.dest)?;
        Ok(lock)
    }

    /// The folder this lock is for.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Removes the temporary folders of killed writers and moves back a result that a kill left
    /// only under its aside name. Runs while the lock is held, so no live writer owns them.
    fn recover(&self) -> Result<(), OutputError> {
        let mut asides: Vec<(std::time::SystemTime, PathBuf)> = Vec::new();
        let entries = std::fs::read_dir(&self.parent)
            .map_err(|source| OutputError::Cleanup { path: self.parent.clone(), source })?;
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let path = entry.path();
            if leftover_of(&name, &self.leaf, "tmp") {
                remove_any(&path).map_err(|source| OutputError::Cleanup { path: path.clone(), source })?;
            } else if leftover_of(&name, &self.leaf, "old") {
                let time = entry.metadata().and_then(|m| m.modified()).unwrap_or(std::time::UNIX_EPOCH);
                asides.push((time, path));
            }
        }
        // The newest aside result is the one the last writer moved; older ones are stale.
        asides.sort();
        if !self.dest.exists() {
            if let Some((_, newest)) = asides.pop() {
                std::fs::rename(&newest, &self.dest)
                    .map_err(|source| OutputError::Restore { from: newest.clone(), source })?;
                eprintln!(
                    "note: restored the result `{}` that an interrupted afc left as `{}`",
                    self.dest.display(),
                    newest.display()
                );
            }
        }
        for (_, path) in asides {
            remove_any(&path).map_err(|source| OutputError::Cleanup { path: path.clone(), source })?;
        }
        Ok(())
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Removed while still locked: a writer that opened the file before this point finds, once
        // it holds the lock, that the path no longer names its file and opens it again.
        if self.file.is_some() {
            let _ = std::fs::remove_file(&self.lock_path);
        }
    }
}

/// Opens and locks `lock_path` (without waiting), until the locked file is the one the path
/// names. `None` where the file system cannot lock: the folder is then written unlocked.
fn lock_file(dest: &Path, lock_path: &Path) -> Result<Option<File>, OutputError> {
    let lock_error = |source| OutputError::Lock { path: lock_path.to_path_buf(), source };
    for _ in 0..100 {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(lock_path)
            .map_err(lock_error)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(OutputError::Busy { dest: dest.to_path_buf(), lock: lock_path.to_path_buf() })
            }
            Err(std::fs::TryLockError::Error(e)) if e.kind() == std::io::ErrorKind::Unsupported => {
                return Ok(None)
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(lock_error(e)),
        }
        if names_file(lock_path, &file) {
            return Ok(Some(file));
        }
    }
    Err(lock_error(std::io::Error::other("the lock file keeps being replaced")))
}

/// Whether `path` still names the open `file` (the last holder may have removed it meanwhile).
#[cfg(unix)]
fn names_file(path: &Path, file: &File) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(path), file.metadata()) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn names_file(path: &Path, _file: &File) -> bool {
    path.exists()
}

/// Whether `name` is a temporary (`kind` "tmp") or aside ("old") folder of the result `leaf`:
/// `.LEAF.KIND-` and then only letters, digits and `-` (tempfile's random part, or the
/// process-and-time stamp of older afc versions), so that the leftovers of a result named like
/// `LEAF.tmp-x` are not taken for those of `LEAF`.
fn leftover_of(name: &str, leaf: &str, kind: &str) -> bool {
    name.strip_prefix('.')
        .and_then(|n| n.strip_prefix(leaf))
        .and_then(|n| n.strip_prefix('.'))
        .and_then(|n| n.strip_prefix(kind))
        .and_then(|n| n.strip_prefix('-'))
        .is_some_and(|rest| !rest.is_empty() && rest.chars().all(|c| c.is_ascii_alphanumeric() || c == '-'))
}

fn remove_any(path: &Path) -> std::io::Result<()> {
    if path.is_dir() {
        std::fs::remove_dir_all(path)
    } else {
        std::fs::remove_file(path)
    }
}

/// Whether `dest` may be replaced: missing, empty, or marked as an afc result.
fn replaceable(dest: &Path) -> Result<(), OutputError> {
    if !dest.exists() {
        return Ok(());
    }
    if !dest.is_dir() {
        return Err(OutputError::NotAFolder(dest.to_path_buf()));
    }
    let empty = std::fs::read_dir(dest).map(|mut d| d.next().is_none()).unwrap_or(false);
    if empty || dest.join(RESULT_MARK).is_file() {
        Ok(())
    } else if dest.join("summary.json").is_file() {
        Err(OutputError::NotMarked(dest.to_path_buf()))
    } else {
        Err(OutputError::NotAResultFolder(dest.to_path_buf()))
    }
}

/// Writes a folder atomically: takes its lock ([`OutputLock::acquire`]), then [`write_locked`].
pub fn write_atomically<E: From<OutputError>>(
    dest: &Path,
    fill: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    let lock = OutputLock::acquire(dest)?;
    write_locked(&lock, fill)
}

/// Writes the folder of `lock`: `fill` writes into a fresh temporary sibling, which is marked and
/// then swapped into place. On any error the temporary folder is removed and the folder is left
/// as it was.
pub fn write_locked<E: From<OutputError>>(
    lock: &OutputLock,
    fill: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    let dest = &lock.dest;
    let prefix = format!(".{}.tmp-", lock.leaf);
    let tmp = tempfile::Builder::new().prefix(&prefix).rand_bytes(10).tempdir_in(&lock.parent).map_err(
        |source| OutputError::CreateFolder { path: lock.parent.join(format!("{prefix}*")), source },
    )?;
    fill(tmp.path())?;
    write_file(tmp.path(), RESULT_MARK, RESULT_MARK_TEXT)?;
    // Checked again: something other than afc may have put a folder there meanwhile.
    replaceable(dest)?;
    if !dest.exists() {
        let path = tmp.keep();
        if let Err(source) = std::fs::rename(&path, dest) {
            let _ = std::fs::remove_dir_all(&path);
            return Err(OutputError::MoveInto { path: dest.to_path_buf(), source }.into());
        }
        return Ok(());
    }
    match exchange(tmp.path(), dest) {
        // The old result is now under the temporary name, which `tmp` removes when dropped.
        Ok(()) => Ok(()),
        Err(_) => replace_in_two_renames(tmp, lock).map_err(E::from),
    }
}

/// Swaps two existing folders in one step.
#[cfg(any(target_os = "linux", target_os = "android"))]
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use rustix::fs::{renameat_with, RenameFlags, CWD};
    renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE).map_err(std::io::Error::from)
}

#[cfg(not(any(target_os = "linux", target_os = "android")))]
fn exchange(_a: &Path, _b: &Path) -> std::io::Result<()> {
    Err(std::io::Error::from(std::io::ErrorKind::Unsupported))
}

/// Replaces `dest` with `tmp` where the two cannot be exchanged: `dest` is renamed aside to
/// `.NAME.old-*`, then `tmp` into place; a kill between the two is repaired by the next writer.
fn replace_in_two_renames(tmp: tempfile::TempDir, lock: &OutputLock) -> Result<(), OutputError> {
    let dest = &lock.dest;
    let random = tmp
        .path()
        .file_name()
        .map(|s| s.to_string_lossy().rsplit('-').next().unwrap_or_default().to_string())
        .unwrap_or_default();
    let old = lock.parent.join(format!(".{}.old-{random}", lock.leaf));
    std::fs::rename(dest, &old)
        .map_err(|source| OutputError::MoveAside { path: dest.to_path_buf(), source })?;
    let tmp_path = tmp.keep();
    if let Err(source) = std::fs::rename(&tmp_path, dest) {
        let _ = std::fs::rename(&old, dest);
        let _ = std::fs::remove_dir_all(&tmp_path);
        return Err(OutputError::MoveInto { path: dest.to_path_buf(), source });
    }
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

impl OutputLock {
    /// A scratch folder for files that are streamed while a run goes (`[[array]]` recordings) and
    /// moved into the result by [`move_file`]: a temporary sibling `.NAME.tmp-*`, removed when
    /// dropped, and by the next writer's clean-up if a kill leaves it.
    pub fn scratch(&self) -> Result<tempfile::TempDir, OutputError> {
        let prefix = format!(".{}.tmp-", self.leaf);
        tempfile::Builder::new().prefix(&prefix).rand_bytes(10).tempdir_in(&self.parent).map_err(|source| {
            OutputError::CreateFolder { path: self.parent.join(format!("{prefix}*")), source }
        })
    }
}

/// Moves the file `from` (in a [`OutputLock::scratch`] folder, on the same file system) to
/// `dir/name`, naming the file in the error.
pub fn move_file(dir: &Path, name: &str, from: &Path) -> Result<(), OutputError> {
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent)
            .map_err(|source| OutputError::CreateDir { path: parent.to_path_buf(), source })?;
    }
    std::fs::rename(from, &p).map_err(|source| OutputError::Write { path: p.clone(), source })
}

/// Writes `text` to `dir/name`, naming the file in the error.
pub fn write_file(dir: &Path, name: &str, text: &str) -> Result<(), OutputError> {
    write_bytes(dir, name, text.as_bytes())
}

/// Writes `dir/name` through `write` on a buffered file (a long `signals.csv`, written as it is
/// formatted), naming the file in the error.
pub fn write_with(
    dir: &Path,
    name: &str,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<(), OutputError> {
    use std::io::Write as _;
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent)
            .map_err(|source| OutputError::CreateDir { path: parent.to_path_buf(), source })?;
    }
    let file = std::fs::File::create(&p).map_err(|source| OutputError::Write { path: p.clone(), source })?;
    let mut w = std::io::BufWriter::with_capacity(1 << 16, file);
    write(&mut w).and_then(|()| w.flush()).map_err(|source| OutputError::Write { path: p.clone(), source })
}

/// Writes `bytes` to `dir/name` (a PNG), naming the file in the error.
pub fn write_bytes(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), OutputError> {
    use std::io::Write as _;
    write_with(dir, name, |w| w.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    fn summary(dir: &Path) -> String {
        std::fs::read_to_string(dir.join("summary.json")).unwrap()
    }

    #[test]
    fn atomic_writes_replace_results_but_not_other_folders() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("a/run");
        write_atomically(&dest, |d| write_file(d, "summary.json", "{}")).unwrap();
        assert!(dest.join(RESULT_MARK).is_file());
        write_atomically(&dest, |d| write_file(d, "summary.json", "{\"v\":2}")).unwrap();
        assert_eq!(summary(&dest), "{\"v\":2}");
        // A failing fill leaves the older result alone and nothing else behind: no temporary
        // folder, no lock file.
        assert!(write_atomically(&dest, |_| Err(OutputError::Plot("boom".into()))).is_err());
        assert_eq!(summary(&dest), "{\"v\":2}");
        assert_eq!(names(&dir.path().join("a")), ["run"]);
        // A folder with other content is never replaced.
        let other = dir.path().join("other");
        std::fs::create_dir(&other).unwrap();
        std::fs::write(other.join("notes.txt"), "keep").unwrap();
        let e = write_atomically(&other, |d| write_file(d, "summary.json", "{}")).unwrap_err().to_string();
        assert!(e.contains("not an afc result folder"), "{e}");
        assert!(other.join("notes.txt").is_file());
        // Nor is one with a summary.json but no mark (it was `{}` and anything beside it).
        std::fs::write(other.join("summary.json"), "{}").unwrap();
        let e = write_atomically(&other, |d| write_file(d, "summary.json", "{}")).unwrap_err().to_string();
        assert!(e.contains("has no `.afc-result` mark"), "{e}");
        assert!(other.join("notes.txt").is_file());
        // An empty folder is taken.
        let empty = dir.path().join("empty");
        std::fs::create_dir(&empty).unwrap();
        write_atomically(&empty, |d| write_file(d, "summary.json", "{}")).unwrap();
        assert!(empty.join(RESULT_MARK).is_file());
    }

    #[test]
    fn a_second_writer_fails_at_once_naming_the_folder() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("run");
        let first = OutputLock::acquire(&dest).unwrap();
        let e = OutputLock::acquire(&dest).unwrap_err().to_string();
        assert!(e.contains(&format!("`{}` is being written by another afc", dest.display())), "{e}");
        assert!(e.contains(".run.afc-lock"), "{e}");
        write_locked(&first, |d| write_file(d, "summary.json", "{\"by\":1}")).unwrap();
        drop(first);
        // Released: the next writer gets it, and the lock file is gone.
        write_atomically(&dest, |d| write_file(d, "summary.json", "{\"by\":2}")).unwrap();
        assert_eq!(summary(&dest), "{\"by\":2}");
        assert_eq!(names(dir.path()), ["run"]);
    }

    #[test]
    fn a_killed_writer_s_leftovers_are_cleaned_up_and_an_aside_result_restored() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("run");
        // A kill while filling (this version's and older versions' names), a lock file of a dead
        // process, and another result's temporary folder that must survive.
        for stale in [".run.tmp-Ab12Cd34Ef", ".run.tmp-4242-1766000000000000000"] {
            std::fs::create_dir(dir.path().join(stale)).unwrap();
            std::fs::write(dir.path().join(stale).join("signals.csv"), "t").unwrap();
        }
        std::fs::write(dir.path().join(".run.afc-lock"), "").unwrap();
        std::fs::create_dir(dir.path().join(".run.tmp-x.tmp-Zz9")).unwrap();
        // A kill between the two renames: only the aside copy is left.
        let aside = dir.path().join(".run.old-Qw12Er34Ty");
        write_atomically(&aside, |d| write_file(d, "summary.json", "{\"v\":1}")).unwrap();
        // The next writer fails, but the old result is visible again and the leftovers are gone.
        assert!(write_atomically(&dest, |_| Err(OutputError::Plot("boom".into()))).is_err());
        assert_eq!(summary(&dest), "{\"v\":1}");
        assert_eq!(names(dir.path()), [".run.tmp-x.tmp-Zz9", "run"]);
        // A stale aside copy beside a visible result is simply removed.
        write_atomically(&aside, |d| write_file(d, "summary.json", "{\"v\":0}")).unwrap();
        write_atomically(&dest, |d| write_file(d, "summary.json", "{\"v\":2}")).unwrap();
        assert_eq!(summary(&dest), "{\"v\":2}");
        assert_eq!(names(dir.path()), [".run.tmp-x.tmp-Zz9", "run"]);
    }

    #[test]
    fn the_two_rename_fallback_replaces_the_result() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("run");
        write_atomically(&dest, |d| write_file(d, "summary.json", "{\"v\":1}")).unwrap();
        // Locked first, as a writer does: acquiring cleans up temporary folders of the result.
        let lock = OutputLock::acquire(&dest).unwrap();
        let tmp = tempfile::Builder::new().prefix(".run.tmp-").tempdir_in(dir.path()).unwrap();
        write_file(tmp.path(), "summary.json", "{\"v\":2}").unwrap();
        replace_in_two_renames(tmp, &lock).unwrap();
        drop(lock);
        assert_eq!(summary(&dest), "{\"v\":2}");
        assert_eq!(names(dir.path()), ["run"]);
    }

    #[test]
    fn leftovers_are_recognised_by_their_whole_name() {
        assert!(leftover_of(".run.tmp-Ab12", "run", "tmp"));
        assert!(leftover_of(".run.old-123-456", "run", "old"));
        assert!(!leftover_of(".run.tmp-", "run", "tmp"));
        assert!(!leftover_of(".run.tmp-x.tmp-Ab12", "run", "tmp"));
        assert!(!leftover_of(".runs.tmp-Ab12", "run", "tmp"));
        assert!(!leftover_of("run.tmp-Ab12", "run", "tmp"));
    }

    #[cfg(any(target_os = "linux", target_os = "android"))]
    #[test]
    fn the_exchange_swaps_two_folders() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a"), dir.path().join("b"));
        std::fs::create_dir(&a).unwrap();
        std::fs::create_dir(&b).unwrap();
        std::fs::write(a.join("x"), "a").unwrap();
        // Some file systems lack the exchange; then the fallback above is what runs.
        if exchange(&a, &b).is_ok() {
            assert!(b.join("x").is_file() && !a.join("x").exists());
        }
    }
}
