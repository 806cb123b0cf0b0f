//! The errors of writing result folders and drawing plots.

use std::path::PathBuf;

use thiserror::Error;

/// What can go wrong in `crate::output`; the messages are the ones the command line prints.
#[derive(Debug, Error)]
pub enum OutputError {
    #[error("`{}` cannot be a result folder: it has no name", .0.display())]
    NoFolderName(PathBuf),
    #[error("`{}` exists and is not a folder; choose another --out", .0.display())]
    NotAFolder(PathBuf),
    #[error("`{}` exists and is not an afc result folder (it has no `.afc-result` mark); refusing to replace it, choose another --out", .0.display())]
    NotAResultFolder(PathBuf),
    /// A folder with a summary.json but without the mark: an older afc's result, or not afc's.
    #[error("`{}` holds a summary.json but has no `.afc-result` mark, so it was written by an afc from before the mark or by something else; refusing to replace it: remove it or choose another --out", .0.display())]
    NotMarked(PathBuf),
    /// Another writer holds the lock of the folder.
    #[error("`{}` is being written by another afc process right now (it holds `{}`); wait for it to finish or choose another --out", .dest.display(), .lock.display())]
    Busy { dest: PathBuf, lock: PathBuf },
    #[error("cannot lock `{}`: {source}", .path.display())]
    Lock { path: PathBuf, source: std::io::Error },
    /// A leftover of a killed writer that cannot be removed.
    #[error("cannot remove `{}`, left by an interrupted afc: {source}", .path.display())]
    Cleanup { path: PathBuf, source: std::io::Error },
    #[error("cannot move the result `{}`, left by an interrupted afc, back into place: {source}", .from.display())]
    Restore { from: PathBuf, source: std::io::Error },
    #[error("cannot create the folder `{}`: {source}", .path.display())]
    CreateFolder { path: PathBuf, source: std::io::Error },
    #[error("cannot move the older result `{}` aside: {source}", .path.display())]
    MoveAside { path: PathBuf, source: std::io::Error },
    #[error("cannot move the result into `{}`: {source}", .path.display())]
    MoveInto { path: PathBuf, source: std::io::Error },
    /// A folder on the way to a file inside a result folder.
    #[error("cannot create `{}`: {source}", .path.display())]
    CreateDir { path: PathBuf, source: std::io::Error },
    #[error("cannot write `{}`: {source}", .path.display())]
    Write { path: PathBuf, source: std::io::Error },
    /// A failed plotters call, with its error in debug form (plotters' errors have no better one).
    #[error("cannot draw the plot: {0}")]
    Plot(String),
    /// A summary that serde_json could not serialise.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}
