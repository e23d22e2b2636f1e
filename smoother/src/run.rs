//! `run_smoother`: the whole dataset through the smoother, one estimate per keyframe.

use crate::{Smoother, SmootherConfig, SmootherError};
use std::time::Instant;
use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::RunHistory;
use vicalib_shared::monitor::information::InformationFlag;

/// Runs the smoother over every frame of `dataset`; the history holds the newest keyframe's
/// estimate after each window solve (the same outputs as the filter).
pub fn run_smoother(
    dataset: &Dataset,
    config: &SmootherConfig,
) -> Result<RunHistory, SmootherError> {
    run_smoother_with_flags(dataset, config).map(|(history, _)| history)
}

/// [`run_smoother`], also returning the information monitor's flags ([`Smoother::flags`]; empty
/// unless `config.monitor` is active).
pub fn run_smoother_with_flags(
    dataset: &Dataset,
    config: &SmootherConfig,
) -> Result<(RunHistory, Vec<InformationFlag>), SmootherError> {
    let start = Instant::now();
    let mut smoother = Smoother::new(dataset, config)?;
    let mut samples = Vec::with_capacity(dataset.frames.len());
    for frame in &dataset.frames {
        if let Some(sample) = smoother.step(frame)? {
            samples.push(sample);
        }
    }
    if samples.is_empty() {
        return Err(SmootherError::NoFrames);
    }
    let history = RunHistory {
        estimator: "smoother".into(),
        settings: serde_json::to_value(config).unwrap_or(serde_json::Value::Null),
        samples,
        wall_time_s: start.elapsed().as_secs_f64(),
        initial_covariance: smoother.initial_covariance(),
        final_covariance: smoother.last_joint_covariance(),
    };
    Ok((history, smoother.take_flags()))
}
