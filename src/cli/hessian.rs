//! `vicalib hessian --data DIR [--format md|json]`: the smoother's window information at the end of
//! the dataset (INTERFACE.md): spectrum, numerical rank, calibration nullspace and marginal
//! information, with and without the marginalization prior.

use super::CliResult;
use clap::{Args, ValueEnum};
use std::fmt::Write as _;
use std::path::PathBuf;
use vicalib_shared::dataset::read_dataset;
use vicalib_smoother::inspection::{HessianReport, Spectrum};
use vicalib_smoother::{Smoother, SmootherConfig};

/// Rank report of the smoother's window information matrix.
#[derive(Args, Debug)]
pub struct HessianArgs {
    /// Dataset directory (as written by `vicalib simulate`).
    #[arg(long, value_name = "DIR")]
    data: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Md)]
    format: Format,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Format {
    Md,
    Json,
}

/// Runs the smoother over the dataset and prints the inspection of its last window.
pub fn run(args: HessianArgs) -> CliResult {
    let dataset = read_dataset(&args.data).map_err(|e| e.to_string())?;
    let config = SmootherConfig::default();
    let mut smoother = Smoother::new(&dataset, &config).map_err(|e| e.to_string())?;
    for frame in &dataset.frames {
        smoother.step(frame).map_err(|e| e.to_string())?;
    }
    let report = smoother
        .inspect()
        .map_err(|e| e.to_string())?
        .ok_or("hessian: no camera frame within the IMU samples")?;
    let text = match args.format {
        Format::Json => serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?,
        Format::Md => markdown(&report),
    };
    println!("{text}");
    Ok(())
}

fn markdown(report: &HessianReport) -> String {
    let mut s = format!("# Window information ({} keyframes)\n", report.keyframes);
    for (title, spectrum) in [
        ("with the prior", &report.with_prior),
        ("measurements only", &report.measurements_only),
    ] {
        section(&mut s, title, spectrum);
    }
    s
}

fn section(s: &mut String, title: &str, spectrum: &Spectrum) {
    let r = &spectrum.calibration_null_rank;
    let smallest: Vec<String> = spectrum
        .eigenvalues
        .iter()
        .take(8)
        .map(|v| format!("{v:.2e}"))
        .collect();
    let _ = writeln!(s, "\n## {title}\n");
    let _ = writeln!(
        s,
        "dimension {}, rank {}, nullity {}; smallest scaled eigenvalues: {}\n",
        spectrum.dimension,
        spectrum.rank,
        spectrum.nullity,
        smallest.join(", ")
    );
    let _ = writeln!(
        s,
        "| block | null rank | min marginal information | direction |"
    );
    let _ = writeln!(s, "|---|---|---|---|");
    for (m, rank) in spectrum
        .marginal
        .iter()
        .zip([r.rotation, r.translation, r.time_offset])
    {
        let direction: Vec<String> = m.direction.iter().map(|v| format!("{v:+.3}")).collect();
        let _ = writeln!(
            s,
            "| {} | {rank} | {:.3e} | [{}] |",
            m.block,
            m.min_eigenvalue,
            direction.join(", ")
        );
    }
}
