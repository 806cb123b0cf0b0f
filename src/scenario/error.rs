//! The errors of finding, reading and checking scenario files.

use std::path::PathBuf;

use thiserror::Error;

use crate::solve::SolveError;
use crate::system::SystemError;

/// The form of a schedule, for the messages.
const SCHEDULE_EXAMPLE: &str = "[[0.0, 0.0], [20.0, 0.0], [20.0, 77000.0]]";

/// What can go wrong in `crate::scenario`; the messages are the ones the command line prints.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// A `--set` that does not parse (its message names the argument).
    #[error(transparent)]
    System(#[from] SystemError),
    #[error(transparent)]
    Solve(#[from] SolveError),
    #[error("{}: cannot read the scenario file: {source}", .path.display())]
    Read { path: PathBuf, source: std::io::Error },
    /// A scenario file that is not valid TOML or has unknown keys or wrong types.
    #[error("{origin}: {message}")]
    Toml { origin: String, message: String },
    #[error("the scenario file `{0}` does not exist")]
    NoScenarioFile(String),
    /// A path that exists but names a folder, a device or another non-file.
    #[error("`{path}` is {what}, not a scenario file")]
    NotAScenarioFile { path: String, what: &'static str },
    #[error("there is no built-in scenario `{name}` in {}; the built-in scenarios are: {known} (or give a path to a .toml file)", .dir.display())]
    UnknownScenario { name: String, dir: PathBuf, known: String },
    #[error("expected a number or a list of [time, value] points like {SCHEDULE_EXAMPLE}")]
    NotASchedule,
    /// Point `point` (1-based) of an input schedule, as written.
    #[error("point {point} `{text}` is not a [time, value] pair of numbers; expected a number or a list of [time, value] points like {SCHEDULE_EXAMPLE}")]
    NotAPoint { point: usize, text: String },
    #[error("the method `{0}` is not known; the methods are `rk4`, `verlet`, `adaptive` and `rodas`")]
    UnknownMethod(String),
    /// `--step` (or a sweep's or validation row's `step`) for a method without a fixed step.
    #[error("--step {step}: the {method} method does not use --step (it applies to rk4 and verlet); remove it or choose another --method")]
    StepNotTaken { step: f64, method: &'static str },
    /// A step that is not a positive finite number of seconds.
    #[error("--step {0}: a step is a positive number of seconds, like 3.1e-5")]
    BadStep(f64),
    /// An error of the system at a place in the scenario (`at`, e.g. the file and key).
    #[error("{at}: {source}")]
    SystemAt { at: String, source: SystemError },
    /// An error of the integrator settings or a schedule at a place in the scenario.
    #[error("{at}: {source}")]
    SolveAt { at: String, source: SolveError },
    /// Another scenario error at a place, e.g. `--method NAME`.
    #[error("{at}: {source}")]
    At { at: String, source: Box<ScenarioError> },
    /// A value or name of the scenario that does not fit its system or the run; the text names
    /// the file, the key and what is wrong.
    #[error("{0}")]
    Invalid(String),
}
