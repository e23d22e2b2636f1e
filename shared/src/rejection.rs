//! Detection of an estimate the data contradict (both estimators): typically a calibration prior
//! far outside its sigma, or a state gone wrong across an IMU gap.
//!
//! Then the predicted feature residuals are far larger than their covariance claims, so the
//! chi-squared gate (the filter's feature update, the smoother's feature gate) rejects most
//! features. The check counts, over the last `frames` frames that had features to test, the
//! features rejected against those tested; when the rejected share exceeds `max_rejection` it
//! reports "estimate inconsistent with the data" ([`Inconsistency`], with the IMU time), and the
//! count starts over. It only reports: what to do (fix the prior, rerun) is the user's call.

use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Settings of the check (`prior_check` of an estimator's configuration).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RejectionCheckConfig {
    /// Frames over which the rejected share is measured. Default 20 (2 s at 10 Hz).
    pub frames: usize,
    /// Rejected share above which the prior is inconsistent. Default 0.5 (a 95% gate rejects about
    /// 5% of consistent features).
    pub max_rejection: f64,
}

impl Default for RejectionCheckConfig {
    fn default() -> Self {
        Self {
            frames: 20,
            max_rejection: 0.5,
        }
    }
}

impl RejectionCheckConfig {
    pub fn validate(&self) -> Result<(), String> {
        if self.frames == 0 || !(0.0..1.0).contains(&self.max_rejection) {
            return Err(format!(
                "prior_check needs frames >= 1 and max_rejection in [0, 1): {self:?}"
            ));
        }
        Ok(())
    }
}

/// A detection: at IMU time `t`, the share `rejected` of the features tested over the last frames
/// was rejected.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inconsistency {
    pub t: f64,
    pub rejected: f64,
}

/// The rolling count of the check.
#[derive(Clone, Debug, Default)]
pub struct RejectionCheck {
    /// `(tested, gated)` of the last frames with tested features.
    recent: VecDeque<(usize, usize)>,
    /// Every detection, in order (one per window of frames at most).
    pub detections: Vec<Inconsistency>,
}

impl RejectionCheck {
    /// Counts one frame's `tested` and `rejected` features (`t`: its IMU time).
    pub fn record(
        &mut self,
        config: &RejectionCheckConfig,
        t: f64,
        (tested, rejected): (usize, usize),
    ) {
        if tested == 0 {
            return;
        }
        self.recent.push_back((tested, rejected));
        if self.recent.len() > config.frames {
            self.recent.pop_front();
        }
        if self.recent.len() < config.frames {
            return;
        }
        let (tested, rejected) = self
            .recent
            .iter()
            .fold((0, 0), |(t, r), &(a, b)| (t + a, r + b));
        let share = rejected as f64 / tested as f64;
        if share <= config.max_rejection {
            return;
        }
        self.detections.push(Inconsistency { t, rejected: share });
        self.recent.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rejected_share_above_the_limit_over_the_frames_is_reported_once_per_window() {
        let config = RejectionCheckConfig {
            frames: 3,
            max_rejection: 0.5,
        };
        let mut check = RejectionCheck::default();
        for k in 0..3 {
            check.record(&config, k as f64, (10, 1));
        }
        check.record(&config, 3.0, (0, 0));
        assert!(check.detections.is_empty());
        for k in 4..10 {
            check.record(&config, k as f64, (10, 9));
        }
        // Frames 2, 4, 5 reject 19 of 30 (frame 3 tested nothing): detected at 5; the count starts
        // over, and frames 6 to 8 reject 90%: detected at 8.
        let times: Vec<f64> = check.detections.iter().map(|d| d.t).collect();
        assert_eq!(times, [5.0, 8.0]);
        assert!((check.detections[0].rejected - 19.0 / 30.0).abs() < 1e-12);
    }
}
