//! The `vicalib` command line (INTERFACE.md).

mod cli;

use clap::Parser;
use std::process::ExitCode;
use vicalib_shared::interrupt;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        // A command stopped by SIGINT / SIGTERM returns an error after writing what was finished.
        Err(e) => match interrupt::requested() {
            Some(signal) => {
                eprintln!("vicalib: interrupted: outputs are incomplete ({e})");
                ExitCode::from(signal.exit_code())
            }
            None => {
                eprintln!("vicalib: {e}");
                ExitCode::FAILURE
            }
        },
    }
}
