//! One job from end to end: simulate, estimate, evaluate.

use crate::job::Job;
use crate::result::{JobResult, RunMetrics, Series};
use crate::scenario::{EstimatorKind, Scenario};
use std::path::Path;
use std::time::Instant;
use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::null_information::{null_information, null_vectors, TrueMotion};
use vicalib_shared::estimate::{evaluate, RunHistory};
use vicalib_shared::geometry::Vec3;
use vicalib_shared::sim::{simulate, SimConfig};
use vicalib_shared::trajectory::build_motion;

/// The simulation config of a job: the defaults, the scenario's `[simulation]` overrides, then the
/// job's motion, seed, sensing and the scenario's duration.
pub fn simulation_config(scenario: &Scenario, job: &Job) -> Result<SimConfig, String> {
    let text = toml::to_string(&scenario.simulation).map_err(|e| e.to_string())?;
    let origin = format!("scenario '{}' [simulation]", scenario.name);
    let mut config =
        SimConfig::from_toml_str(&text, Path::new(&origin)).map_err(|e| e.to_string())?;
    config.motion = job.motion;
    config.seed = job.seed;
    config.duration = Some(scenario.duration);
    config.measure_global_pose = job.sensing.global_pose();
    Ok(config)
}

/// Runs the job's estimator on a dataset with the scenario's estimator overrides.
pub fn estimate(
    scenario: &Scenario,
    estimator: EstimatorKind,
    data: &Dataset,
) -> Result<RunHistory, String> {
    match estimator {
        EstimatorKind::Msckf => {
            let config: vicalib_filter::MsckfConfig = scenario
                .msckf
                .clone()
                .try_into()
                .map_err(|e| format!("scenario '{}' [msckf]: {e}", scenario.name))?;
            vicalib_filter::run_msckf(data, &config).map_err(|e| e.to_string())
        }
        EstimatorKind::Smoother => {
            let config: vicalib_smoother::SmootherConfig = scenario
                .smoother
                .clone()
                .try_into()
                .map_err(|e| format!("scenario '{}' [smoother]: {e}", scenario.name))?;
            vicalib_smoother::run_smoother(data, &config).map_err(|e| e.to_string())
        }
    }
}

fn metrics(scenario: &Scenario, job: &Job) -> Result<RunMetrics, String> {
    let config = simulation_config(scenario, job)?;
    let data = simulate(&config).map_err(|e| e.to_string())?;
    let run = estimate(scenario, job.estimator, &data)?;
    let truth = data
        .sensor
        .calibration_truth
        .ok_or("the simulated dataset has no true calibration")?;
    let initial = data.sensor.calibration_initial.guess;
    let evaluation = evaluate(&run, &data.groundtruth, &truth, &initial)
        .ok_or("the estimator produced no estimate")?;
    let null_information = match &config.trajectory {
        // A trajectory file has no motion whose null vectors the paper names.
        Some(_) => Vec::new(),
        None => {
            let trajectory =
                build_motion(config.motion, &config.motion_parameters, config.duration())
                    .map_err(|e| e.to_string())?;
            let motion = TrueMotion {
                trajectory: &trajectory,
                r_ci: truth.r_ci,
                axis: Vec3::from(config.motion_parameters.axis).normalize(),
            };
            let vectors = null_vectors(job.motion, job.sensing.global_pose());
            null_information(&run, &vectors, &motion)
        }
    };
    Ok(RunMetrics {
        initial_error: evaluation.initial_calibration_error,
        final_error: evaluation.final_calibration_error,
        position_rmse_m: evaluation.position_rmse_m,
        orientation_rmse_deg: evaluation.orientation_rmse_deg,
        mean_nees: evaluation.mean_nees,
        series: Series::new(&run, &evaluation),
        null_information,
    })
}

/// Runs one job; a failure is recorded in the result, not raised.
pub fn execute(scenario: &Scenario, job: &Job) -> JobResult {
    let start = Instant::now();
    let outcome = metrics(scenario, job);
    JobResult {
        job: *job,
        wall_time_s: start.elapsed().as_secs_f64(),
        outcome,
    }
}
