//! Argument parsing and dispatch of the subcommands (INTERFACE.md).

mod compare;
mod experiment;
mod hessian;
mod interrupt;
mod observability;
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
    /// The main job: every motion x both estimators x local / local+global pose, a few seeds,
    /// printed as the contrast table, with files under ./vicalib-out/.
    Compare(compare::CompareArgs),
    /// Simulate a dataset directory along a motion primitive or a TUM trajectory.
    Simulate(simulate::SimulateArgs),
    /// Runs one estimator over a dataset directory and writes its output files.
    Run(run::RunArgs),
    /// Observability of the calibration under a motion: nullspace, paper vectors, per-block ranks.
    Observability(observability::ObservabilityArgs),
    /// Rank report of the smoother's window information matrix.
    Hessian(hessian::HessianArgs),
    /// Runs a study (a built-in scenario or a scenario file), or merges shard directories.
    Experiment(experiment::ExperimentArgs),
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> CliResult {
    match cli.command {
        Command::Compare(args) => compare::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::Run(args) => run::run(&args),
        Command::Observability(args) => observability::run(args),
        Command::Hessian(args) => hessian::run(args),
        Command::Experiment(args) => experiment::run(args),
    }
}
