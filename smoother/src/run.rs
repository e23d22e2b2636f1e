//! `run_smoother`: the whole dataset through the smoother, one estimate per keyframe.

use crate::{Smoother, SmootherConfig, SmootherError};
use std::time::Instant;
use vicalib_shared::dataset::Dataset;
use vicalib_shared::estimate::RunHistory;

/// Runs the smoother over every frame of `dataset`; the history holds the newest keyframe's
/// estimate after each window solve (the same outputs as the filter).
pub fn run_smoother(
    dataset: &Dataset,
    config: &SmootherConfig,
) -> Result<RunHistory, SmootherError> {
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
    Ok(RunHistory {
        estimator: "smoother".into(),
        settings: serde_json::to_value(config).unwrap_or(serde_json::Value::Null),
        samples,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}
