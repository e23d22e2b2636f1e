//! `vicalib experiment NAME [--runs N] [--shard I/N] --out DIR` and `vicalib experiment merge DIR...`;
//! `vicalib experiment monitor [--runs N] [--first-seed S] [--scenario FILE] [--only detection|protection]
//! --out DIR`.

use super::CliResult;
use clap::Args;
use std::path::PathBuf;
use vicalib_experiments::job::Shard;
use vicalib_experiments::scenario::Scenario;
use vicalib_experiments::study::{merge, run_study, StudyOptions};
use vicalib_experiments::tables::contrast_markdown;

#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// A built-in scenario (compare, paper-sim, td-zero, monitor), a scenario TOML file, or `merge`.
    pub name: String,
    /// With `merge`: the shard directories to join.
    pub dirs: Vec<PathBuf>,
    /// Seeds per (motion, sensing, estimator); the scenario's own count by default.
    #[arg(long)]
    pub runs: Option<u32>,
    /// Run only slice I of N of the jobs (1 <= I <= N), e.g. one task of a Slurm array.
    #[arg(long)]
    pub shard: Option<Shard>,
    /// Worker threads (all cores by default).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output directory (job records, tables, plots).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// `monitor` only: run one part, `detection` or `protection` (both by default).
    #[arg(long)]
    pub only: Option<String>,
    /// `monitor` only: the first seed (the scenario's `first_seed`, 1000, by default); seeds
    /// `S .. S + runs - 1`, e.g. 2000 for the held-out check of docs/MONITOR.md.
    #[arg(long)]
    pub first_seed: Option<u64>,
    /// `monitor` only: a scenario file in the format of experiments/scenarios/monitor.toml instead
    /// of the built-in one (e.g. `[chain] randomize = false` for the fixed chain).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
}

pub fn run(args: ExperimentArgs) -> CliResult {
    if args.name == "merge" {
        let out = args.out.ok_or("experiment merge: --out DIR is required")?;
        let rows = merge(&args.dirs, &out)?;
        print!("{}", contrast_markdown(&rows));
        eprintln!(
            "merged {} shard directories into {}",
            args.dirs.len(),
            out.display()
        );
        return Ok(());
    }
    if !args.dirs.is_empty() {
        return Err(format!(
            "experiment {}: unexpected arguments {:?} (only `merge` takes directories)",
            args.name, args.dirs
        ));
    }
    let out = args
        .out
        .ok_or_else(|| format!("experiment {}: --out DIR is required", args.name))?;
    if args.name == "monitor" {
        // The motion monitor's detection experiment: its own scenario model (a chained sequence).
        use vicalib_experiments::monitor::{run_monitor_experiment, MonitorPart, MonitorScenario};
        let only = args
            .only
            .as_deref()
            .map(str::parse::<MonitorPart>)
            .transpose()?;
        let mut scenario = match &args.scenario {
            Some(path) => MonitorScenario::load(path)?,
            None => MonitorScenario::builtin(),
        };
        if let Some(seed) = args.first_seed {
            scenario.first_seed = seed;
        }
        print!(
            "{}",
            run_monitor_experiment(&scenario, args.runs, only, &out)?
        );
        return Ok(());
    }
    if args.only.is_some() || args.first_seed.is_some() || args.scenario.is_some() {
        return Err(format!(
            "experiment {}: --only, --first-seed and --scenario apply to the monitor experiment only",
            args.name
        ));
    }
    let scenario = Scenario::load(&args.name)?;
    super::interrupt::install()?;
    let options = StudyOptions {
        runs: args.runs,
        shard: args.shard.unwrap_or(Shard::ALL),
        threads: args.threads,
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
    };
    match run_study(&scenario, &out, &options)? {
        Some(rows) => {
            print!("{}", contrast_markdown(&rows));
            eprintln!("wrote {}", out.display());
        }
        None => eprintln!(
            "shard {} done in {}: join the shards with `vicalib experiment merge`",
            options.shard,
            out.display()
        ),
    }
    Ok(())
}
