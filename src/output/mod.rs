//! What a run leaves behind: the recorded signals in memory ([`record`]), `signals.csv` ([`csv`]),
//! whole arrays over time streamed to their files ([`arrays`]), the result folder written atomically ([`folder`]), the SVG plots ([`plot`]) and numbers and
//! names as text ([`mod@format`]).
//!
//! This folder may depend on [`crate::solve`] and [`crate::system`] only.

pub mod arrays;
pub mod csv;
mod error;
pub mod folder;
pub mod format;
pub mod html;
pub mod plot;
pub mod record;

pub use arrays::{ArrayRecorder, ArraySource, ArraySpec, SnapshotPlot};
pub use error::OutputError;
pub use folder::{
    move_file, write_atomically, write_bytes, write_file, write_locked, write_with, OutputLock,
};
pub use record::{Extremes, Profile, ProfileSpec, Recording, Signal, SignalSource};
