//! The `geomimic` command: parses the arguments, dispatches to a subcommand and maps the
//! outcome to an exit code (0 success, 1 error, 2 usage; `compare`: 1 regression, 2 error). Errors are printed here, once.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    let args = cli::Cli::parse_args();
    let error_status = args.error_status();
    match cli::run(args) {
        Ok(status) => ExitCode::from(status),
        // A closed pipe (`geomimic ... | head`) is the reader's choice, not an error.
        Err(e)
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) =>
        {
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {}", message(&e));
            ExitCode::from(error_status)
        }
    }
}

/// The error and its causes, `outer: inner`, leaving out a cause whose text the message
/// already holds (the library's errors print their source themselves).
fn message(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text.push_str(": ");
            text.push_str(&c);
        }
    }
    text
}
