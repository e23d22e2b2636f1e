//! `vicalib run --estimator NAME --data DIR --out DIR [--config FILE]`: one estimator over a dataset
//! directory, writing the output files of INTERFACE.md.

use super::CliResult;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use vicalib_filter::{run_msckf_with_flags, MsckfConfig};
use vicalib_shared::dataset::{read_dataset, Dataset};
use vicalib_shared::estimate::{evaluate, output::write_run_output, RunHistory};
use vicalib_shared::monitor::{self, information::InformationFlag, MotionMonitorConfig};
use vicalib_smoother::{run_smoother_detailed, SmootherConfig};

/// The estimators `run` can select.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Estimator {
    /// The MSCKF with online calibration.
    Msckf,
    /// The sliding-window smoother.
    Smoother,
}

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Which estimator to run.
    #[arg(long, value_enum)]
    pub estimator: Estimator,
    /// Dataset directory (as written by `vicalib simulate`).
    #[arg(long)]
    pub data: PathBuf,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// TOML file; its `[msckf]` and `[smoother]` tables override the estimators' defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// The part of a config file that `run` reads.
#[derive(serde::Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RunConfig {
    #[serde(default)]
    msckf: MsckfConfig,
    #[serde(default)]
    smoother: SmootherConfig,
    /// The motion monitor's settings (`degeneracy.csv`).
    #[serde(default)]
    monitor: MotionMonitorConfig,
}

pub fn run(args: &RunArgs) -> CliResult {
    let config = read_config(args.config.as_deref())?;
    if let Some(path) = &args.config {
        config
            .monitor
            .validate()
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let dataset = read_dataset(&args.data).map_err(|e| e.to_string())?;
    let (history, flags) = match args.estimator {
        Estimator::Msckf => run_with_progress_bar(&dataset, &config.msckf)?,
        Estimator::Smoother => {
            let run =
                run_smoother_detailed(&dataset, &config.smoother).map_err(|e| e.to_string())?;
            (run.history, run.flags)
        }
    };
    let evaluation = dataset.sensor.calibration_truth.and_then(|truth| {
        evaluate(
            &history,
            &dataset.groundtruth,
            &truth,
            &dataset.sensor.calibration_initial.guess,
        )
    });
    write_run_output(&args.out, &history, evaluation.as_ref())
        .map_err(|e| format!("writing {}: {e}", args.out.display()))?;
    write_monitor(&args.out, &dataset, &history, &flags, &config.monitor)?;
    if let Some(e) = evaluation {
        let f = e.final_calibration_error;
        println!(
            "{}: {} updates in {:.2} s; final errors: rotation {:.4} deg, translation {:.4} m, time offset {:.6} s",
            history.estimator,
            history.samples.len(),
            history.wall_time_s,
            f.rotation_deg,
            f.translation_norm_m,
            f.time_offset_s
        );
    }
    Ok(())
}

/// Both detectors over the run: the motion classifier's events and the estimator's information
/// flags (empty unless its `monitor.detect` is on) in `degeneracy.csv` in `out`, and the summary on
/// stdout.
fn write_monitor(
    out: &Path,
    dataset: &Dataset,
    history: &RunHistory,
    flags: &[InformationFlag],
    config: &MotionMonitorConfig,
) -> CliResult {
    let report = monitor::monitor_history(dataset, history, config);
    let mut events = report.events;
    events.extend(monitor::information_events(flags, report.update_interval));
    events.sort_by(|a, b| a.t.total_cmp(&b.t));
    if !flags.is_empty() {
        println!("information monitor: {} flagged verdicts", flags.len());
    }
    monitor::write_degeneracy_csv(out, &events)
        .map_err(|e| format!("writing {}: {e}", out.join("degeneracy.csv").display()))?;
    print!(
        "{}",
        monitor::summary(&report.stretches, report.global_pose)
    );
    Ok(())
}

fn read_config(path: Option<&Path>) -> Result<RunConfig, String> {
    let Some(path) = path else {
        return Ok(RunConfig::default());
    };
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    toml::from_str(&text).map_err(|e| {
        let message: Vec<String> = e
            .to_string()
            .split_whitespace()
            .map(str::to_owned)
            .collect();
        format!("{}: {}", path.display(), message.join(" "))
    })
}

/// Runs the MSCKF with a progress bar on stderr when stderr is a terminal.
fn run_with_progress_bar(
    dataset: &Dataset,
    config: &MsckfConfig,
) -> Result<(RunHistory, Vec<InformationFlag>), String> {
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(dataset.imu.len() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("msckf {bar:40} {percent}% {elapsed}<{eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    });
    let result = run_msckf_with_flags(dataset, config, |done, _| {
        if let Some(bar) = &bar {
            bar.set_position(done as u64);
        }
    });
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    result.map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use vicalib_shared::dataset::write_dataset;
    use vicalib_shared::sim::{simulate, SimConfig};

    #[test]
    fn run_writes_the_output_files_and_rejects_bad_configs() {
        let dir = tempfile::tempdir().unwrap();
        let data_dir = dir.path().join("data");
        let config = SimConfig {
            duration: Some(3.0),
            ..SimConfig::default()
        };
        write_dataset(&data_dir, &simulate(&config).unwrap()).unwrap();
        let out = dir.path().join("out");
        let args = |config: Option<PathBuf>| RunArgs {
            estimator: Estimator::Msckf,
            data: data_dir.clone(),
            out: out.clone(),
            config,
        };
        run(&args(None)).unwrap();
        for file in ["trajectory_tum.txt", "calibration.csv", "summary.json"] {
            assert!(out.join(file).is_file(), "{file}");
        }
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["estimator"], "msckf");
        assert!(summary["final_calibration_error"]["rotation_deg"].is_number());

        let toml = dir.path().join("run.toml");
        std::fs::write(&toml, "[msckf]\nfej = false\n[smoother]\nwindow = 6\n").unwrap();
        run(&args(Some(toml.clone()))).unwrap();
        // Nothing a user gave is silently dropped: a table `run` does not read is an error.
        std::fs::write(&toml, "[msckf]\nfej = false\n[simulation]\nanything = 1\n").unwrap();
        let error = run(&args(Some(toml.clone()))).unwrap_err();
        assert!(error.contains("simulation"), "{error}");
        std::fs::write(&toml, "[msckf]\nwindw = 3\n").unwrap();
        let error = run(&args(Some(toml))).unwrap_err();
        assert!(error.contains("windw") && !error.contains('\n'), "{error}");
    }
}
