//! What a run leaves behind: the recorded signals in memory ([`record`]), `signals.csv` ([`csv`]),
//! the result folder written atomically ([`folder`]), the SVG plots ([`plot`]) and numbers and
//! names as text ([`mod@format`]).
//!
//! This folder may depend on [`crate::solve`] and [`crate::system`] only.

pub mod csv;
mod error;
pub mod folder;
pub mod format;
pub mod html;
pub mod plot;
pub mod record;

pub use error::OutputError;
pub use folder::{write_atomically, write_bytes, write_file, write_locked, OutputLock};
pub use record::{Extremes, Profile, ProfileSpec, Recording, Signal, SignalSource};
