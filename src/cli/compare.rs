//! `vicalib compare`: the README's main job, the built-in `compare` scenario (all eight motions x both
//! estimators x local and local + global pose, 3 seeds of short runs), printed as the contrast table.

use super::CliResult;
use clap::Args;
use std::path::PathBuf;
use vicalib_experiments::job::Shard;
use vicalib_experiments::scenario::Scenario;
use vicalib_experiments::study::{run_study, StudyOptions};
use vicalib_experiments::tables::contrast_markdown;

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Output directory.
    #[arg(long, default_value = "vicalib-out")]
    pub out: PathBuf,
    /// Seeds per cell (3 by default).
    #[arg(long)]
    pub runs: Option<u32>,
    /// Worker threads (all cores by default).
    #[arg(long)]
    pub threads: Option<usize>,
}

pub fn run(args: CompareArgs) -> CliResult {
    let scenario = Scenario::load("compare")?;
    super::interrupt::install()?;
    let options = StudyOptions {
        runs: args.runs,
        shard: Shard::ALL,
        threads: args.threads,
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
    };
    let start = std::time::Instant::now();
    let rows =
        run_study(&scenario, &args.out, &options)?.ok_or("compare: the study did not complete")?;
    print!("{}", contrast_markdown(&rows));
    let disagreements = rows.iter().filter(|r| !r.agrees).count();
    println!(
        "\n{} block cells, {disagreements} disagree with the observability prediction; {:.1} s; files in {}",
        rows.len(),
        start.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}
