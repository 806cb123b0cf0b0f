//! The `afc` command line; everything but the entry point lives in [`afc::cli`].

use std::process::ExitCode;

fn main() -> ExitCode {
    afc::cli::main()
}
