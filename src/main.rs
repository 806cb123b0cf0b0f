//! The `afc` command line: the simulator library joined with the models compiled in at build time.
//! Everything but the entry point lives in [`afc::cli`]; the models are installed here, so that the
//! library never depends on them and a model edit only relinks this binary.

use std::process::ExitCode;

fn main() -> ExitCode {
    afc::system::install_compiled(generated::NAMES, generated::by_name);
    afc::cli::main()
}
