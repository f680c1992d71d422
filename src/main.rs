//! The `geomimic` command: parses the arguments, dispatches to a subcommand and maps the
//! outcome to an exit code (0 success, 1 error, 2 usage). Errors are printed here, once.

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
