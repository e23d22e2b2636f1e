//! `vicalib run --estimator NAME --data DIR --out DIR [--config FILE]`: one estimator over a dataset
//! directory, writing the output files of INTERFACE.md.

use super::CliResult;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use vicalib_filter::{run_msckf_with_flags, MsckfConfig};
use vicalib_shared::dataset::{
    dataset_warnings, read_dataset, read_text, toml_error, Dataset, DatasetWarning,
};
use vicalib_shared::estimate::output::{write_interrupted_summary, write_run_output};
use vicalib_shared::estimate::{evaluate, RunHistory};
use vicalib_shared::interrupt;
use vicalib_shared::monitor::information::{FlagSource, InformationFlag};
use vicalib_shared::monitor::{self, MotionMonitorConfig};
use vicalib_smoother::{run_smoother_detailed, SmootherConfig};

/// The estimators `run` can select.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Estimator {
    /// The MSCKF with online calibration.
    Msckf,
    /// The sliding-window smoother.
    Smoother,
}

impl Estimator {
    /// The name `summary.json` records.
    fn name(self) -> &'static str {
        match self {
            Self::Msckf => vicalib_filter::ESTIMATOR,
            Self::Smoother => "smoother",
        }
    }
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
    let dataset = Arc::new(read_dataset(&args.data).map_err(|e| e.to_string())?);
    print_warnings(&dataset_warnings(&args.data, &dataset));
    super::interrupt::install()?;
    eprintln!(
        "vicalib: running {} on {} IMU samples and {} frames (SIGINT or SIGTERM stops it)",
        args.estimator.name(),
        dataset.imu.len(),
        dataset.frames.len()
    );
    let motion_monitor = config.monitor;
    let (history, flags) = estimate_unless_interrupted(args, config, Arc::clone(&dataset))?;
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
    write_monitor(&args.out, &dataset, &history, &flags, &motion_monitor)?;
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
    let count =
        |source: fn(&FlagSource) -> bool| flags.iter().filter(|f| source(&f.source)).count();
    let lines = [
        (
            "information detector: flagged directions",
            count(|s| matches!(s, FlagSource::Information)),
        ),
        (
            "motion hold: held directions",
            count(|s| matches!(s, FlagSource::Motion(_))),
        ),
        (
            "motion hold: rewound directions",
            count(|s| matches!(s, FlagSource::Rewound(_))),
        ),
    ];
    for (what, n) in lines.into_iter().filter(|(_, n)| *n > 0) {
        println!("{what}: {n}");
    }
    monitor::write_degeneracy_csv(out, &events)
        .map_err(|e| format!("writing {}: {e}", out.join("degeneracy.csv").display()))?;
    print!(
        "{}",
        monitor::summary(&report.stretches, report.global_pose)
    );
    Ok(())
}

/// Prints the dataset's warnings to stderr, the first [`SHOWN_WARNINGS`] and a count of the rest.
fn print_warnings(warnings: &[DatasetWarning]) {
    for w in warnings.iter().take(SHOWN_WARNINGS) {
        eprintln!("vicalib: {w}");
    }
    if warnings.len() > SHOWN_WARNINGS {
        let more = warnings.len() - SHOWN_WARNINGS;
        eprintln!("vicalib: ... and {more} more warnings of the same kinds");
    }
}

/// How many dataset warnings `run` prints one by one.
const SHOWN_WARNINGS: usize = 10;

/// Runs the estimator on a worker thread while this one watches for SIGINT / SIGTERM. The
/// estimators run in one pass with nothing to save midway, so a signal ends the run at once: the
/// output directory then holds only a `summary.json` saying it is incomplete.
fn estimate_unless_interrupted(
    args: &RunArgs,
    config: RunConfig,
    dataset: Arc<Dataset>,
) -> Result<(RunHistory, Vec<InformationFlag>), String> {
    let estimator = args.estimator;
    // The estimators' matrices are small (a window of 172 unknowns at the default settings): faer's
    // threads cost more in wake-ups than they save there (measured on the corridor run).
    faer::set_global_parallelism(faer::Par::Seq);
    let worker = std::thread::spawn(move || match estimator {
        Estimator::Msckf => run_with_progress_bar(&dataset, &config.msckf),
        Estimator::Smoother => run_smoother_detailed(&dataset, &config.smoother)
            .map(|run| (run.history, run.flags))
            .map_err(|e| e.to_string()),
    });
    while !worker.is_finished() {
        if let Some(signal) = interrupt::requested() {
            write_interrupted_summary(&args.out, estimator.name(), &signal.name())
                .map_err(|e| format!("writing {}: {e}", args.out.display()))?;
            return Err(format!("run stopped by {}", signal.name()));
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    worker
        .join()
        .map_err(|_| "the estimator thread panicked".to_owned())?
}

/// The `--config` file: UTF-8 TOML with only the `[msckf]`, `[smoother]` and `[monitor]` tables (no
/// table means the defaults); an error names the file, the line and the key.
///
/// `[monitor]` configures the motion classifier of the run: the after-the-fact events of
/// `degeneracy.csv` and, unless the file gives an estimator its own `[msckf.monitor.motion]` /
/// `[smoother.monitor.motion]`, that estimator's in-loop classifier (`hold = "motion"`), so one
/// table sets both by default.
fn read_config(path: Option<&Path>) -> Result<RunConfig, String> {
    let Some(path) = path else {
        return Ok(RunConfig::default());
    };
    let text = read_text(path).map_err(|e| e.to_string())?;
    let mut config: RunConfig =
        toml::from_str(&text).map_err(|e| toml_error(path, &text, &e).to_string())?;
    let table: toml::Table =
        toml::from_str(&text).map_err(|e| toml_error(path, &text, &e).to_string())?;
    let gives_motion = |estimator: &str| {
        table
            .get(estimator)
            .and_then(|e| e.get("monitor"))
            .and_then(|m| m.get("motion"))
            .is_some()
    };
    if !gives_motion("msckf") {
        config.msckf.monitor.motion = config.monitor;
    }
    if !gives_motion("smoother") {
        config.smoother.monitor.motion = config.monitor;
    }
    Ok(config)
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

    #[test]
    fn the_monitor_table_configures_each_estimators_classifier_unless_it_has_its_own() {
        let dir = tempfile::tempdir().unwrap();
        let toml = dir.path().join("run.toml");
        std::fs::write(
            &toml,
            "[monitor]\nwindow_s = 1.0\n[msckf.monitor.motion]\nwindow_s = 2.0\n",
        )
        .unwrap();
        let config = read_config(Some(&toml)).unwrap();
        assert_eq!(config.monitor.window_s, 1.0);
        assert_eq!(config.msckf.monitor.motion.window_s, 2.0);
        assert_eq!(config.smoother.monitor.motion.window_s, 1.0);
        let defaults = read_config(None).unwrap();
        assert_eq!(
            defaults.msckf.monitor.motion,
            MotionMonitorConfig::default()
        );
    }
}
