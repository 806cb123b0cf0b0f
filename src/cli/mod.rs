//! The `afc` command line: the arguments (clap), the dispatch to the commands, and the one place
//! where errors are rendered for the user.
//!
//! This folder is the top of the simulator: it may depend on every other module.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::run::ProgressMode;

pub use error::CliError;

mod error;
pub mod model;
pub mod report;

#[derive(Parser)]
#[command(
    name = "afc",
    version,
    about = "Dynamic simulation of longwall armoured face conveyors and their drives"
)]
struct Cli {
    /// A folder where model files find their components after their own folder (repeatable; then
    /// the folders of AFC_MODEL_PATH, then the shipped models/).
    #[arg(long = "models", value_name = "DIR", global = true)]
    models: Vec<PathBuf>,
    /// How model files loaded at run time are evaluated: `jit` (default) compiles them to machine
    /// code with Cranelift when loaded, `interp` runs the interpreter (the reference).
    #[arg(long, value_name = "interp|jit", global = true, value_parser = ["interp", "jit"])]
    engine: Option<String>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The torque-speed curve of a motor model, settled at each speed, against the equivalent circuit.
    MotorCurve {
        /// A compiled motor model with the rotor speed as an input, or a path to a .model file.
        #[arg(long, default_value = "induction_motor_em")]
        model: String,
        /// Number of speeds from standstill to synchronous speed.
        #[arg(long, default_value_t = 40)]
        points: usize,
        /// Simulated time to settle at each speed, in seconds.
        #[arg(long, default_value_t = 30.0)]
        settle: f64,
        /// The result folder (default `results/motor_curve`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Fit a motor's equivalent circuit to its datasheet and write the motor as a model variant.
    MotorFit {
        /// The datasheet, e.g. data/motor_thesis.toml (docs/analyses.md gives the format).
        file: PathBuf,
        /// The fitted model's name (default: the datasheet's file stem).
        #[arg(long, value_name = "NAME")]
        name: Option<String>,
        /// The model file to write (default `results/motor_fit/NAME.model`).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// Natural frequencies of the chain from an eigen-analysis of the linearised model (Table 7.2).
    Modes {
        /// A compiled model name or a path to a .model file.
        #[arg(long, default_value = "chain")]
        model: String,
        /// Override a parameter or a state's initial value: `NAME=VALUE`, e.g. `n=20` or `x[3]=0.1`.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Number of lowest modes to print.
        #[arg(long, default_value_t = 21)]
        count: usize,
        /// Loop length L in m for the continuous-string estimate (default 2*263 + 2*1.02).
        #[arg(long = "loop-length", value_name = "L")]
        loop_length: Option<f64>,
        /// The result folder (default `results/modes`).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Friction coefficients from the no-load, recirculation and coal-load tests (thesis Appendix B).
    Identify {
        /// The test data, e.g. data/identify_thesis.toml.
        file: PathBuf,
        /// The result folder (default `results/identify`).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Power spectral density of a recorded signal (Welch), with the polygon and chain frequencies marked.
    Psd {
        /// A result folder of `afc run` or `afc simulate` (it holds signals.csv).
        result_dir: PathBuf,
        /// The signal (its SI column), or a full column name such as `w_m [pu]`.
        #[arg(long, default_value = "w_m")]
        signal: String,
        /// Start of the time window in s (default: the middle of the run).
        #[arg(long, value_name = "T0")]
        from: Option<f64>,
        /// End of the time window in s (default: the end of the run).
        #[arg(long, value_name = "T1")]
        to: Option<f64>,
        /// Welch segment length in s (default: a quarter of the window, seven half-overlapping segments).
        #[arg(long, value_name = "SECONDS")]
        segment: Option<f64>,
        /// Also mark the chain natural frequencies of the model (the eigen-analysis of `afc modes`).
        #[arg(long = "mark-modes")]
        mark_modes: bool,
        /// The polygon frequency marker in Hz (Table 7.2).
        #[arg(long, value_name = "HZ", default_value_t = crate::analysis::modes::THESIS_POLYGON_HZ)]
        polygon: f64,
        /// Upper frequency of the plot and of the peak search, in Hz.
        #[arg(long = "max-freq", value_name = "HZ", default_value_t = crate::analysis::psd::DEFAULT_MAX_FREQ_HZ)]
        max_freq: f64,
        /// The output folder (default `RESULT_DIR/psd_<signal>`).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Compare two result folders: their metrics' differences and each signal overlaid.
    Compare {
        /// The first result folder (A), e.g. results/afc_fc_jam.
        a: PathBuf,
        /// The second result folder (B); differences are B - A.
        b: PathBuf,
        /// A signal to overlay (its SI column, or a full column name such as `T_e [pu]`);
        /// repeatable; default every signal both folders recorded.
        #[arg(long = "signal", value_name = "NAME")]
        signals: Vec<String>,
        /// The output folder (default `results/compare_A_vs_B`).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Work with model files: check, show the derived equations, emit Rust, evaluate.
    Model {
        #[command(subcommand)]
        command: ModelCommand,
    },
    /// Export a model for other tools.
    Export {
        #[command(subcommand)]
        command: ExportCommand,
    },
    /// Run a scenario (a built-in name or a .toml file) and write its result folder.
    Run {
        /// A built-in scenario name (see --list) or a path to a scenario .toml file.
        #[arg(required_unless_present = "list")]
        scenario: Option<String>,
        /// List the built-in scenarios with their descriptions.
        #[arg(long, conflicts_with_all = ["scenario", "out", "set", "t_end", "method", "step"])]
        list: bool,
        /// The result folder (default `results/<scenario name>`).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Override a parameter, hold an input constant or set a state's initial value: `NAME=VALUE`,
        /// array elements as `x[3]=VALUE`; `NAME*=FACTOR` scales a parameter's value.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Override the end time, in seconds.
        #[arg(long = "t-end", value_name = "T")]
        t_end: Option<f64>,
        /// Override the integration method: rk4, verlet, adaptive or rodas (stiff). A fixed step
        /// given in the file for another method is not carried over.
        #[arg(long, value_name = "rk4|verlet|adaptive|rodas")]
        method: Option<String>,
        /// Override the fixed step of rk4 or verlet, in seconds (Verlet's largest: it takes the
        /// smaller of this and half its stability bound).
        #[arg(long, value_name = "H")]
        step: Option<f64>,
    },
    /// Run a sensitivity sweep: one scenario with parameters changed, the runs in parallel.
    Sweep {
        /// The sweep file, e.g. sweeps/table_7_3.toml.
        #[arg(required_unless_present = "merge")]
        file: Option<PathBuf>,
        /// Run only shard K of N (1 <= K <= N): the runs K, K+N, K+2N, ... numbered as in the whole
        /// sweep, for one task of a job array (default folder `results/<sweep name>.shard-K-of-N`).
        #[arg(long, value_name = "K/N", conflicts_with = "merge")]
        shard: Option<String>,
        /// Join the folders of every shard of one sweep into one result folder, as the whole sweep
        /// writes it (instead of running a sweep file).
        #[arg(long, value_name = "DIR", num_args = 1.., conflicts_with_all = ["file", "jobs"])]
        merge: Vec<PathBuf>,
        /// Runs at once, at least 1 (default: the file's `jobs`, else every core); capped to the
        /// number of runs and 4 per core.
        #[arg(long)]
        jobs: Option<usize>,
        /// The result folder (default `results/<sweep name>`).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Rerun the validation table (validation/rows.toml): each row's reference, afc's value, the
    /// difference and the command; writes docs/validation.md and exits 1 when a row leaves its
    /// tolerance.
    Validate {
        /// Also run the rows that need long conveyor runs.
        #[arg(long)]
        full: bool,
        /// Run only this row (repeatable); then a report file is written only with --out.
        #[arg(long = "only", value_name = "ID")]
        only: Vec<String>,
        /// The rows file (default validation/rows.toml of the workspace).
        #[arg(long, value_name = "FILE")]
        rows: Option<PathBuf>,
        /// The report file (default docs/validation.md).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// The time-step study (thesis §7.6): a scenario at a ladder of steps or tolerances per method,
    /// each run's error against a reference run and its cost, with a convergence plot.
    Timestep {
        /// A built-in scenario name or a path to a scenario .toml file.
        scenario: String,
        /// A method to study: rk4, verlet, adaptive or rodas (repeatable, or comma-separated;
        /// default: the scenario's own).
        #[arg(long = "method", value_name = "rk4|verlet|adaptive|rodas")]
        methods: Vec<String>,
        /// The steps in s of rk4 and verlet, comma-separated (default: the method's own step
        /// times 4, 2, 1, 1/2 and 1/4).
        #[arg(long, value_name = "DT1,DT2,...", allow_hyphen_values = true)]
        steps: Option<String>,
        /// The relative tolerances of adaptive and rodas, comma-separated (default
        /// 1e-3,1e-4,1e-5,1e-6,1e-7; atol in the scenario's ratio to rtol).
        #[arg(long, value_name = "RTOL1,RTOL2,...", allow_hyphen_values = true)]
        tolerances: Option<String>,
        /// A metric to compare: a [[metric]] of the scenario or a recorded signal (its largest
        /// value); repeatable (default: the scenario's [[metric]]s).
        #[arg(long = "metric", value_name = "NAME")]
        metrics: Vec<String>,
        /// The run every other is compared with (default: the finest run of the first method).
        #[arg(long, value_name = "METHOD:VALUE", allow_hyphen_values = true)]
        reference: Option<String>,
        /// The end time of every run, in s (default: the scenario's).
        #[arg(long = "end", value_name = "T", allow_hyphen_values = true)]
        end: Option<f64>,
        /// Override a parameter, input or initial state in every run: `NAME=VALUE`
        /// (`NAME*=FACTOR` scales a parameter).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Runs at once, at least 1 (default: every core). Parallel runs slow each other: use
        /// `--jobs 1` for wall times to quote.
        #[arg(long)]
        jobs: Option<usize>,
        /// The result folder (default `results/<scenario>_timestep`).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Simulate a model file loaded at run time and write a result folder.
    Simulate {
        /// The model file.
        file: PathBuf,
        /// End time in seconds.
        #[arg(long = "t-end", value_name = "T")]
        t_end: f64,
        /// Override a parameter, hold an input constant or set a state's initial value: `NAME=VALUE`
        /// (`NAME*=FACTOR` scales a parameter).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// An input schedule: `NAME=t0:v0,t1:v1,...` (piecewise linear; equal times make a step) or
        /// `NAME=VALUE`.
        #[arg(long = "input", value_name = "NAME=SCHEDULE")]
        input: Vec<String>,
        /// The integration method: rk4 (default), verlet, adaptive or rodas (stiff).
        #[arg(long, value_name = "rk4|verlet|adaptive|rodas")]
        method: Option<String>,
        /// RK4 or Verlet step in seconds (default 1e-5 for RK4, 1e-4 for Verlet).
        #[arg(long)]
        step: Option<f64>,
        /// Relative tolerance of the adaptive method (default 1e-6).
        #[arg(long)]
        rtol: Option<f64>,
        /// Absolute tolerance of the adaptive method (default 1e-8).
        #[arg(long)]
        atol: Option<f64>,
        /// Seconds between recorded samples (default t_end/1000).
        #[arg(long)]
        interval: Option<f64>,
        /// The result folder (default `results/<model name>`).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum ExportCommand {
    /// Write an FMI 2.0 Model Exchange FMU of a model (its shared library is built with cargo).
    Fmu {
        /// A model in the model search path (`fc_bench`) or a path to a .model file.
        model: String,
        /// A parameter value the FMU starts from: `NAME=VALUE`, array elements as `NAME[3]=VALUE`
        /// (array lengths are fixed in the FMU).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// The FMU to write (default `MODEL.fmu`).
        #[arg(long, value_name = "FILE.fmu")]
        out: Option<PathBuf>,
        /// A folder for the cargo build, kept so that the next export of this model rebuilds only
        /// what changed (default: a temporary folder).
        #[arg(long, value_name = "DIR")]
        build_dir: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum ModelCommand {
    /// Check model files; exit 1 with diagnostics if any is invalid.
    Check {
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Show the derived first-order equations with the state, input, parameter and output lists.
    Show { file: PathBuf },
    /// Print the generated Rust of a model file.
    Emit { file: PathBuf },
    /// Load a model file at run time and evaluate the right-hand side, the Jacobian and the outputs.
    Eval {
        file: PathBuf,
        /// Override a parameter, input or state: `NAME=VALUE`, array elements as `x[3]=VALUE`.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
        /// Time at which to evaluate.
        #[arg(long, default_value_t = 0.0)]
        t: f64,
    },
}

fn finished(report: &crate::run::Report) -> ExitCode {
    print!("{}", report::describe_run(report));
    // Each warning once, on stderr, as it is in summary.json.
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    ExitCode::SUCCESS
}

/// Parses the command line, runs the command and renders its error, if any, on stderr.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    crate::system::search::set_command_line_folders(cli.models.clone());
    if let Some(e) = cli.engine.as_deref().and_then(crate::system::Engine::from_name) {
        crate::system::set_engine(e);
    }
    let result: Result<ExitCode, CliError> = match cli.command {
        Command::Model { command } => match command {
            ModelCommand::Check { files } => model::check(&files),
            ModelCommand::Show { file } => model::show(&file),
            ModelCommand::Emit { file } => model::emit(&file),
            ModelCommand::Eval { file, set, json, t } => model::eval(&file, &set, json, t),
        },
        Command::Export { command: ExportCommand::Fmu { model, set, out, build_dir } } => {
            let opts = crate::export::FmuOptions { model, sets: set, out, build_dir };
            crate::export::fmu(&opts, &mut |what| eprintln!("{what}"))
                .map(|e| report::describe_fmu(&e))
                .map_err(CliError::from)
        }
        Command::Run { scenario, list, out, set, t_end, method, step } => {
            if list {
                Ok(report::list_scenarios())
            } else {
                let overrides = crate::scenario::Overrides { sets: set, t_end, method, step };
                let name = scenario.unwrap_or_default();
                crate::run::run_scenario(&name, overrides, out.as_deref(), ProgressMode::Auto)
                    .map(|r| finished(&r))
                    .map_err(CliError::from)
            }
        }
        Command::Sweep { file, shard, merge, jobs, out } => match file {
            None => crate::sweep::merge(&merge, out.as_deref())
                .map(|r| {
                    print!("{}", report::describe_merge(&r));
                    ExitCode::SUCCESS
                })
                .map_err(CliError::from),
            Some(file) => shard
                .as_deref()
                .map(crate::sweep::Shard::parse)
                .transpose()
                .and_then(|shard| crate::sweep::run(&file, out.as_deref(), jobs, shard))
                .map(|r| {
                    print!("{}", report::describe_sweep(&r));
                    ExitCode::SUCCESS
                })
                .map_err(CliError::from),
        },
        Command::Timestep {
            scenario,
            methods,
            steps,
            tolerances,
            metrics,
            reference,
            end,
            set,
            jobs,
            out,
        } => {
            let opts = crate::sweep::timestep::Options {
                scenario,
                methods,
                steps,
                tolerances,
                metrics,
                reference,
                t_end: end,
                sets: set,
                out,
                jobs,
            };
            crate::sweep::timestep::run(&opts)
                .map(|r| {
                    print!("{}", report::describe_timestep(&r));
                    ExitCode::SUCCESS
                })
                .map_err(CliError::from)
        }
        Command::MotorCurve { model, points, settle, out } => {
            crate::analysis::motor_curve::run(&model, points, settle, out.as_deref())
                .map(|r| {
                    print!("{r}");
                    ExitCode::SUCCESS
                })
                .map_err(CliError::from)
        }
        Command::MotorFit { file, name, out } => {
            crate::analysis::motor_fit::run(&file, name.as_deref(), out.as_deref())
                .map(|r| {
                    print!("{r}");
                    ExitCode::SUCCESS
                })
                .map_err(CliError::from)
        }
        Command::Modes { model, set, count, loop_length, out } => {
            let opts = crate::analysis::modes::ModesOptions {
                model,
                sets: set,
                loop_length,
                base_dir: PathBuf::from("."),
            };
            crate::analysis::modes::run(&opts, count, out.as_deref())
                .map(|r| {
                    print!("{r}");
                    ExitCode::SUCCESS
                })
                .map_err(CliError::from)
        }
        Command::Psd { result_dir, signal, from, to, segment, mark_modes, polygon, max_freq, out } => {
            let opts = crate::analysis::psd::PsdOptions {
                result_dir,
                signal,
                from,
                to,
                segment,
                mark_modes,
                polygon_hz: polygon,
                max_freq,
                out,
            };
            crate::analysis::psd::run(&opts)
                .map(|r| {
                    print!("{r}");
                    ExitCode::SUCCESS
                })
                .map_err(CliError::from)
        }
        Command::Compare { a, b, signals, out } => {
            let opts = crate::analysis::compare::CompareOptions { a, b, signals, out };
            crate::analysis::compare::run(&opts)
                .map(|r| {
                    print!("{r}");
                    ExitCode::SUCCESS
                })
                .map_err(CliError::from)
        }
        Command::Identify { file, out } => crate::analysis::identify::run(&file, out.as_deref())
            .map(|r| {
                print!("{r}");
                ExitCode::SUCCESS
            })
            .map_err(CliError::from),
        Command::Validate { full, only, rows, out } => {
            let opts = crate::validate::Options { rows, full, only, out };
            crate::validate::run(&opts).map(|r| report::describe_validation(&r)).map_err(CliError::from)
        }
        Command::Simulate { file, t_end, set, input, method, step, rtol, atol, interval, out } => {
            let args = crate::run::SimulateArgs {
                file,
                t_end,
                sets: set,
                inputs: input,
                method,
                step,
                rtol,
                atol,
                interval,
                out,
            };
            crate::run::simulate(&args, ProgressMode::Auto).map(|r| finished(&r)).map_err(CliError::from)
        }
    };
    match result {
        Ok(code) => code,
        Err(error) => {
            let message = error.to_string();
            eprint!("{message}");
            if !message.ends_with('\n') {
                eprintln!();
            }
            ExitCode::FAILURE
        }
    }
}
