//! The `polydem` binary: parse arguments, run the command, map errors to an exit code.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = polydem::cli::Cli::parse();
    polydem::init_logging(matches!(cli.command, polydem::cli::Command::Worker(_)));
    match polydem::commands::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            use std::io::Write as _;
            let _ = writeln!(std::io::stderr(), "error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
