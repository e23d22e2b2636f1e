//! Settings of the smoother (`[smoother]` in a `--config` file); every field has a default.

use serde::{Deserialize, Serialize};
use vicalib_shared::estimate::EstimatedBlocks;
use vicalib_shared::imu::ImuChecks;
use vicalib_shared::monitor::information::InformationMonitorConfig;
use vicalib_shared::rejection::RejectionCheckConfig;

/// Settings of the sliding-window smoother.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SmootherConfig {
    /// Keyframes in the window during a solve (one keyframe per camera frame). Default 11.
    pub window: usize,
    /// Gauss-Newton iterations per window, at most. Default 5.
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost (half the whitened squared residuals, prior
    /// included) by less than this. Default 1e-2.
    pub cost_tolerance: f64,
    /// Initial Levenberg-Marquardt damping (Marquardt: times the Hessian diagonal). Small, because
    /// the window has directions far weaker than its diagonal suggests (position and yaw, held by the
    /// prior only), along which a diagonal damping would crawl. Default 1e-9.
    pub initial_damping: f64,
    /// Huber threshold of the feature measurements, in sigmas of the whitened residual; `None` for
    /// least squares. Default `None`.
    pub huber: Option<f64>,
    /// Chi-squared gate of a feature before it joins the solve, as a standard normal quantile
    /// (e.g. 2.33 for 99%); `None`: no gate. Default `None`.
    pub feature_gate: Option<f64>,
    /// Observations a feature needs before it enters the solve. Default 3.
    pub min_observations: usize,
    /// Depth (m) a new feature starts from before its structure-only refinement. Default 5.
    pub initial_depth: f64,
    /// Re-integrate an IMU factor when the gyro (rad/s) or accelerometer (m/s^2) bias of its first
    /// keyframe moved this far from the biases it was integrated with. Defaults 1e-3 and 1e-2.
    pub rebias_gyro: f64,
    pub rebias_accel: f64,
    /// Which calibration blocks are estimated (the others stay at the initial guess).
    pub estimate: EstimatedBlocks,
    /// Optional bounds on `p_CI` and `t_d`.
    pub bounds: CalibrationBounds,
    /// 1-sigma of the prior on the first keyframe.
    pub initial_state_sigma: StateSigma,
    /// The information monitor and the protection of weak calibration directions (issue #8; its
    /// `window` is the filter's: the smoother judges its keyframe window).
    pub monitor: InformationMonitorConfig,
    /// Gap, frozen and saturation checks of the IMU samples, applied by `run_smoother`.
    pub imu_checks: ImuChecks,
    /// Detection of an estimate the data contradict, from the rejections of `feature_gate`
    /// (`vicalib_shared::rejection`; nothing is tested without a gate).
    pub prior_check: RejectionCheckConfig,
    /// At the first report of `prior_check`, remove the initial calibration prior (centred on the
    /// guess the data contradict) from the marginalization prior (`Prior::remove_initial_calibration`),
    /// so that it no longer pulls the estimate toward that guess. Applies to the reports that do
    /// not restart the calibration (`restart_calibration_on_inconsistency`; a restart removes
    /// that term with the rest).
    /// Default on: it lowers the translation bias after a wrong prior and changes nothing without
    /// a report (docs/RELIABILITY.md).
    pub drop_prior_on_inconsistency: bool,
    /// At a report of `prior_check` that rejects the initial estimate (the first, on the check's
    /// first full window of frames) and at every report after it, restart the calibration, and
    /// keep restarting it while it converges (`smoother/src/recovery.rs`): the prior's calibration
    /// information, linearized at calibrations the data reject, is replaced by a weak prior at the
    /// restart sigmas centred at the current estimate. It includes the removal of
    /// `drop_prior_on_inconsistency`, which applies to the other reports and when this is off.
    /// Default on: it removes the bias that information left (docs/RELIABILITY.md) and changes
    /// nothing without a report.
    pub restart_calibration_on_inconsistency: bool,
    /// For how long (s of IMU time from the first sample) a calibration restart re-runs the
    /// smoother from its start, at the current estimate with the restart sigmas, instead of only
    /// discarding the calibration information (`smoother/src/replay.rs`); 0: never. It bounds the
    /// frames and IMU samples held for it. Default 20.
    pub restart_replay_horizon: f64,
}

impl Default for SmootherConfig {
    fn default() -> Self {
        Self {
            window: 11,
            max_iterations: 5,
            cost_tolerance: 1e-2,
            initial_damping: 1e-9,
            huber: None,
            feature_gate: None,
            min_observations: 3,
            initial_depth: 5.0,
            rebias_gyro: 1e-3,
            rebias_accel: 1e-2,
            estimate: EstimatedBlocks::default(),
            bounds: CalibrationBounds::default(),
            initial_state_sigma: StateSigma::default(),
            monitor: InformationMonitorConfig::default(),
            imu_checks: ImuChecks::default(),
            prior_check: RejectionCheckConfig::default(),
            drop_prior_on_inconsistency: true,
            restart_calibration_on_inconsistency: true,
            restart_replay_horizon: 20.0,
        }
    }
}

/// Closed intervals `[lower, upper]` the calibration must stay in; `None` for no bound.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrationBounds {
    /// Per axis `[lower, upper]` of `p_CI` (m).
    pub p_ci: Option<[[f64; 2]; 3]>,
    /// `[lower, upper]` of `t_d` (s).
    pub t_d: Option<[f64; 2]>,
}

/// 1-sigma of the prior on the first keyframe's state (per axis).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StateSigma {
    /// Orientation (rad).
    pub theta: f64,
    /// Gyroscope bias (rad/s).
    pub b_g: f64,
    /// Velocity (m/s).
    pub v: f64,
    /// Accelerometer bias (m/s^2).
    pub b_a: f64,
    /// Position (m).
    pub p: f64,
}

impl Default for StateSigma {
    fn default() -> Self {
        Self {
            theta: 1e-3,
            b_g: 1e-2,
            v: 1e-2,
            b_a: 1e-1,
            p: 1e-3,
        }
    }
}

impl SmootherConfig {
    /// Checks the values a run cannot work with.
    pub fn validate(&self) -> Result<(), String> {
        if self.window < 2 {
            return Err(format!(
                "smoother window must be at least 2, got {}",
                self.window
            ));
        }
        if self.max_iterations == 0 {
            return Err("smoother max_iterations must be at least 1".into());
        }
        if self.min_observations < 2 {
            return Err("smoother min_observations must be at least 2".into());
        }
        self.imu_checks
            .validate()
            .map_err(|e| format!("smoother {e}"))?;
        self.prior_check
            .validate()
            .map_err(|e| format!("smoother {e}"))?;
        if let Some(z) = self.feature_gate.filter(|z| !(z.is_finite() && *z > 0.0)) {
            return Err(format!("smoother feature_gate must be positive, got {z}"));
        }
        let positive = [
            ("initial_depth", self.initial_depth),
            ("initial_damping", self.initial_damping),
            ("cost_tolerance", self.cost_tolerance),
            ("initial_state_sigma.theta", self.initial_state_sigma.theta),
            ("initial_state_sigma.b_g", self.initial_state_sigma.b_g),
            ("initial_state_sigma.v", self.initial_state_sigma.v),
            ("initial_state_sigma.b_a", self.initial_state_sigma.b_a),
            ("initial_state_sigma.p", self.initial_state_sigma.p),
        ];
        let horizon = self.restart_replay_horizon;
        if !(horizon.is_finite() && horizon >= 0.0) {
            return Err(format!(
                "smoother restart_replay_horizon must be zero or positive, got {horizon}"
            ));
        }
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(format!("smoother {name} must be positive, got {value}"));
            }
        }
        self.monitor.validate()?;
        let bounded = self.bounds.p_ci.is_some() || self.bounds.t_d.is_some();
        if self.monitor.protect && bounded {
            return Err(
                "smoother monitor.protect cannot be combined with calibration bounds (the held step is not box-constrained)".into(),
            );
        }
        let intervals = self
            .bounds
            .p_ci
            .iter()
            .flatten()
            .chain(self.bounds.t_d.iter());
        for [lower, upper] in intervals {
            if !(lower.is_finite() && upper.is_finite() && lower <= upper) {
                return Err(format!(
                    "smoother bound [{lower}, {upper}] is not an interval"
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn protection_is_off_by_default_and_refuses_bounds() {
        let config: SmootherConfig =
            serde_json::from_str(r#"{"monitor": {"protect": true}}"#).unwrap();
        assert!(config.monitor.protect && config.validate().is_ok());
        assert!(!SmootherConfig::default().monitor.is_active());
        let bounded = SmootherConfig {
            bounds: CalibrationBounds {
                t_d: Some([0.0, 0.1]),
                p_ci: None,
            },
            ..config
        };
        let error = bounded.validate().unwrap_err();
        assert!(error.contains("monitor.protect"), "{error}");
    }

    #[test]
    fn a_negative_or_non_finite_replay_horizon_is_refused() {
        for horizon in [-1.0, f64::NAN, f64::INFINITY] {
            let config = SmootherConfig {
                restart_replay_horizon: horizon,
                ..SmootherConfig::default()
            };
            let error = config.validate().unwrap_err();
            assert!(error.contains("restart_replay_horizon"), "{error}");
        }
        let off = SmootherConfig {
            restart_replay_horizon: 0.0,
            ..SmootherConfig::default()
        };
        assert!(off.validate().is_ok());
    }
}
