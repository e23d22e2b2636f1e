//! `vicalib observability`: which calibration directions each motion leaves unobservable, beside
//! the paper's Table I and Lemma 5 (the analysis is `vicalib_shared::observability`).

use std::str::FromStr;

use clap::{Args, ValueEnum};
use vicalib_shared::observability::{analyze_motion, markdown, AnalysisConfig, CaseReport};
use vicalib_shared::sensors::MeasurementKind;
use vicalib_shared::trajectory::Motion;

use super::CliResult;

/// Arguments of `vicalib observability`.
#[derive(Args, Debug)]
pub struct ObservabilityArgs {
    /// A motion primitive (random, static, pure-translation, one-axis-rotation, circular-planar,
    /// constant-rate-accel, straight-line, one-axis-translation-two-axis-rotation) or `all`.
    #[arg(long)]
    pub motion: String,
    /// Add global pose measurements (paper eq. 13) to the local ones.
    #[arg(long)]
    pub global_pose: bool,
    /// What the aiding sensor measures of each feature.
    #[arg(long, value_enum, default_value_t = Measurement::Bearing)]
    pub measurement: Measurement,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Md)]
    pub format: Format,
}

/// `--measurement` values, INTERFACE.md's names (of `observability` and `simulate`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Measurement {
    Bearing,
    Range,
    RangeBearing,
}

impl From<Measurement> for MeasurementKind {
    fn from(m: Measurement) -> Self {
        match m {
            Measurement::Bearing => MeasurementKind::Bearing,
            Measurement::Range => MeasurementKind::Range,
            Measurement::RangeBearing => MeasurementKind::RangeBearing,
        }
    }
}

/// `--format`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    Md,
    Json,
}

/// Analyses the requested motions and prints the report on stdout.
pub fn run(args: ObservabilityArgs) -> CliResult {
    let motions = if args.motion == "all" {
        Motion::ALL.to_vec()
    } else {
        vec![Motion::from_str(&args.motion).map_err(|e| e.to_string())?]
    };
    let config = AnalysisConfig::default();
    let cases = motions
        .into_iter()
        .map(|motion| {
            let [local, global] = analyze_motion(motion, args.measurement.into(), &config)
                .map_err(|e| e.to_string())?;
            Ok(if args.global_pose { global } else { local })
        })
        .collect::<Result<Vec<CaseReport>, String>>()?;
    match args.format {
        Format::Md => print!("{}", markdown(&cases, &config)),
        Format::Json => println!(
            "{}",
            serde_json::to_string_pretty(&cases).map_err(|e| e.to_string())?
        ),
    }
    Ok(())
}
