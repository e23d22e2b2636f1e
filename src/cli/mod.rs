//! Argument parsing and dispatch of the subcommands (INTERFACE.md).

mod hessian;
mod run;
mod simulate;

use clap::{Parser, Subcommand};

/// Errors of the command line: a one-line cause, printed by `main`.
pub type CliResult = Result<(), String>;

#[derive(Parser, Debug)]
#[command(
    name = "vicalib",
    version,
    about = "Online spatial and temporal calibration of aided INS, and the motions under which it fails"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Simulate a dataset directory along a motion primitive or a TUM trajectory.
    Simulate(simulate::SimulateArgs),
    /// Runs one estimator over a dataset directory and writes its output files.
    Run(run::RunArgs),
    /// Rank report of the smoother's window information matrix.
    Hessian(hessian::HessianArgs),
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> CliResult {
    match cli.command {
        Command::Simulate(args) => simulate::run(args),
        Command::Run(args) => run::run(&args),
        Command::Hessian(args) => hessian::run(args),
    }
}
