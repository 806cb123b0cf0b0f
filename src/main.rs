//! The `afc` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "afc", version, about = "Dynamic simulation of longwall armoured face conveyors and their drives")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Work with model files: check, show the derived equations, emit Rust, evaluate.
    Model {
        #[command(subcommand)]
        command: ModelCommand,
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Model { command } => match command {
            ModelCommand::Check { files } => afc::model_cmd::check(&files),
            ModelCommand::Show { file } => afc::model_cmd::show(&file),
            ModelCommand::Emit { file } => afc::model_cmd::emit(&file),
            ModelCommand::Eval { file, set, json, t } => afc::model_cmd::eval(&file, &set, json, t),
        },
    };
    match result {
        Ok(code) => code,
        Err(message) => {
            eprint!("{message}");
            if !message.ends_with('\n') {
                eprintln!();
            }
            ExitCode::FAILURE
        }
    }
}
