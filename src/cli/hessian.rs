//! `vicalib hessian --data DIR [--format md|json] [--per-window]`: the smoother's window information
//! (INTERFACE.md): spectrum, numerical rank, calibration nullspace and marginal information, with and
//! without the marginalization prior; at the end of the dataset, or after every window solve.

use super::CliResult;
use clap::{Args, ValueEnum};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::PathBuf;
use vicalib_shared::dataset::read_dataset;
use vicalib_smoother::inspection::{BlockMarginal, BlockRanks, HessianReport, Spectrum};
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
    /// One row (md) or object (json) per window solve instead of the full report of the last window.
    #[arg(long)]
    per_window: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Format {
    Md,
    Json,
}

/// Runs the smoother over the dataset and prints the inspection of its last window, or of every
/// window (each right after its solve, before the oldest keyframe is marginalized).
pub fn run(args: HessianArgs) -> CliResult {
    let dataset = read_dataset(&args.data).map_err(|e| e.to_string())?;
    let config = SmootherConfig::default();
    let mut smoother = Smoother::new(&dataset, &config).map_err(|e| e.to_string())?;
    let mut windows = Vec::new();
    for frame in &dataset.frames {
        if !args.per_window {
            smoother.step(frame).map_err(|e| e.to_string())?;
            continue;
        }
        if smoother.add_frame(frame).map_err(|e| e.to_string())? {
            smoother.solve().map_err(|e| e.to_string())?;
            windows.extend(smoother.inspect().map_err(|e| e.to_string())?);
            smoother.marginalize_if_full().map_err(|e| e.to_string())?;
        }
    }
    if !args.per_window {
        windows.extend(smoother.inspect().map_err(|e| e.to_string())?);
    }
    let no_window = "hessian: no camera frame within the IMU samples";
    let text = match (args.per_window, args.format) {
        (false, format) => {
            let report = windows.first().ok_or(no_window)?;
            match format {
                Format::Json => serde_json::to_string_pretty(report).map_err(|e| e.to_string())?,
                Format::Md => markdown(report),
            }
        }
        (true, _) if windows.is_empty() => return Err(no_window.into()),
        (true, Format::Json) => {
            let rows: Vec<WindowRow> = windows.iter().map(WindowRow::of).collect();
            serde_json::to_string_pretty(&rows).map_err(|e| e.to_string())?
        }
        (true, Format::Md) => per_window_markdown(&windows),
    };
    println!("{text}");
    Ok(())
}

/// One window solve in the per-window JSON.
#[derive(Serialize)]
struct WindowRow<'a> {
    end_time: f64,
    keyframes: usize,
    with_prior: SpectrumSummary<'a>,
    measurements_only: SpectrumSummary<'a>,
}

/// A [`Spectrum`] without its eigenvalues, and each block's smallest marginal information and its
/// direction.
#[derive(Serialize)]
struct SpectrumSummary<'a> {
    rank: usize,
    nullity: usize,
    gap: Option<f64>,
    calibration_null_rank: BlockRanks,
    marginal: Vec<MarginalSummary<'a>>,
}

#[derive(Serialize)]
struct MarginalSummary<'a> {
    block: &'static str,
    min_eigenvalue: f64,
    direction: &'a [f64],
}

impl<'a> WindowRow<'a> {
    fn of(report: &'a HessianReport) -> Self {
        Self {
            end_time: report.end_time,
            keyframes: report.keyframes,
            with_prior: SpectrumSummary::of(&report.with_prior),
            measurements_only: SpectrumSummary::of(&report.measurements_only),
        }
    }
}

impl<'a> SpectrumSummary<'a> {
    fn of(spectrum: &'a Spectrum) -> Self {
        Self {
            rank: spectrum.rank,
            nullity: spectrum.nullity,
            gap: spectrum.gap,
            calibration_null_rank: spectrum.calibration_null_rank,
            marginal: spectrum
                .marginal
                .iter()
                .map(|m| MarginalSummary {
                    block: m.block,
                    min_eigenvalue: m.min_eigenvalue,
                    direction: &m.direction,
                })
                .collect(),
        }
    }
}

fn markdown(report: &HessianReport) -> String {
    let mut s = format!(
        "# Window information ({} keyframes, ending at {:.3} s)\n",
        report.keyframes, report.end_time
    );
    for (title, spectrum) in [
        ("with the prior", &report.with_prior),
        ("measurements only", &report.measurements_only),
    ] {
        section(&mut s, title, spectrum);
    }
    s
}

fn null_ranks(spectrum: &Spectrum) -> [usize; 3] {
    let r = &spectrum.calibration_null_rank;
    [r.rotation, r.translation, r.time_offset]
}

fn direction(m: &BlockMarginal) -> String {
    let d: Vec<String> = m.direction.iter().map(|v| format!("{v:+.3}")).collect();
    format!("[{}]", d.join(", "))
}

fn gap(spectrum: &Spectrum) -> String {
    spectrum.gap.map_or("-".into(), |g| format!("{g:.1e}"))
}

fn section(s: &mut String, title: &str, spectrum: &Spectrum) {
    let smallest: Vec<String> = spectrum
        .eigenvalues
        .iter()
        .take(8)
        .map(|v| format!("{v:.2e}"))
        .collect();
    let _ = writeln!(s, "\n## {title}\n");
    let _ = writeln!(
        s,
        "dimension {}, rank {}, nullity {}, gap {}; smallest scaled eigenvalues: {}\n",
        spectrum.dimension,
        spectrum.rank,
        spectrum.nullity,
        gap(spectrum),
        smallest.join(", ")
    );
    let _ = writeln!(
        s,
        "| block | null rank | min marginal information | direction |"
    );
    let _ = writeln!(s, "|---|---|---|---|");
    for (m, rank) in spectrum.marginal.iter().zip(null_ranks(spectrum)) {
        let _ = writeln!(
            s,
            "| {} | {rank} | {:.3e} | {} |",
            m.block,
            m.min_eigenvalue,
            direction(m)
        );
    }
}

/// One table per information (with the prior, measurements only), one row per window solve.
fn per_window_markdown(windows: &[HessianReport]) -> String {
    let mut s = String::from("# Window information, per window solve\n");
    for (title, prior) in [("with the prior", true), ("measurements only", false)] {
        let _ = writeln!(s, "\n## {title}\n");
        let _ = writeln!(
            s,
            "| end (s) | keyframes | rank | nullity | gap | null rank R / p / t_d \
             | min marginal R (direction) | min marginal p (direction) | min marginal t_d |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
        for report in windows {
            let spectrum = if prior {
                &report.with_prior
            } else {
                &report.measurements_only
            };
            let [r, p, t] = null_ranks(spectrum);
            let marginal: Vec<String> = spectrum
                .marginal
                .iter()
                .map(|m| match m.direction.len() {
                    1 => format!("{:.3e}", m.min_eigenvalue),
                    _ => format!("{:.3e} {}", m.min_eigenvalue, direction(m)),
                })
                .collect();
            let _ = writeln!(
                s,
                "| {:.3} | {} | {} | {} | {} | {r} / {p} / {t} | {} |",
                report.end_time,
                report.keyframes,
                spectrum.rank,
                spectrum.nullity,
                gap(spectrum),
                marginal.join(" | ")
            );
        }
    }
    s
}
