//! Settings of the MSCKF (TOML/JSON, every field optional: defaults are MODEL.md's paper setup).

use crate::reinit::ReinitializationConfig;
use serde::{Deserialize, Serialize};
use vicalib_shared::estimate::EstimatedBlocks;
use vicalib_shared::imu::ImuChecks;
use vicalib_shared::monitor::information::InformationMonitorConfig;
use vicalib_shared::rejection::RejectionCheckConfig;

/// Everything the filter can be told; `Default` is the paper setup of MODEL.md (11 clones, FEJ on).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MsckfConfig {
    /// Pose clones in the sliding window during an update (the newest included).
    pub window: usize,
    /// Master switch of the calibration: `false` holds `R_CI`, `p_CI` and `t_d` all at the guess.
    pub calibrate: bool,
    /// Which calibration blocks are estimated when `calibrate` is on (the others are held fixed).
    pub estimate: EstimatedBlocks,
    /// First-estimate Jacobians: transition and measurement Jacobians at the first estimate of each
    /// state, so that the linearized system keeps the unobservable directions of MODEL.md.
    pub fej: bool,
    /// Use global pose measurements when the dataset has them.
    pub global_pose_update: bool,
    /// Confidence of the chi-squared gate of each feature (e.g. 0.95).
    pub chi2_confidence: f64,
    /// Fewest observations (clones) of a feature for it to be used.
    pub min_track_length: usize,
    pub triangulation: TriangulationConfig,
    pub init: InitConfig,
    /// The information monitor and the protection of weak calibration directions (issue #8).
    pub monitor: InformationMonitorConfig,
    /// Gap, frozen and saturation checks of the IMU samples (`vicalib_shared::imu::ImuChecks`).
    pub imu_checks: ImuChecks,
    /// Detection of an estimate the data contradict (`vicalib_shared::rejection`).
    pub prior_check: RejectionCheckConfig,
    /// On each detection of the prior check, re-initialize `R_CI` and `t_d` from angular rates and
    /// restart the calibration (`crate::reinit`). Default on.
    pub reinitialize_on_inconsistency: bool,
    pub reinitialization: ReinitializationConfig,
}

impl Default for MsckfConfig {
    fn default() -> Self {
        Self {
            window: 11,
            calibrate: true,
            estimate: EstimatedBlocks::default(),
            fej: true,
            global_pose_update: true,
            chi2_confidence: 0.95,
            min_track_length: 3,
            triangulation: TriangulationConfig::default(),
            init: InitConfig::default(),
            monitor: InformationMonitorConfig::default(),
            imu_checks: ImuChecks::default(),
            prior_check: RejectionCheckConfig::default(),
            reinitialize_on_inconsistency: true,
            reinitialization: ReinitializationConfig::default(),
        }
    }
}

impl MsckfConfig {
    /// The blocks actually estimated: `estimate`, all off when `calibrate` is off.
    pub fn estimated_blocks(&self) -> EstimatedBlocks {
        if self.calibrate {
            self.estimate
        } else {
            EstimatedBlocks {
                rotation: false,
                translation: false,
                time_offset: false,
            }
        }
    }

    /// Checks the values that serde cannot: a window of at least 2 clones, a confidence in (0, 1), ...
    pub fn validate(&self) -> Result<(), String> {
        if self.window < 2 {
            return Err(format!(
                "window must be at least 2 clones, got {}",
                self.window
            ));
        }
        if !(self.chi2_confidence > 0.0 && self.chi2_confidence < 1.0) {
            return Err(format!(
                "chi2_confidence must lie in (0, 1), got {}",
                self.chi2_confidence
            ));
        }
        if self.min_track_length < 2 {
            return Err(format!(
                "min_track_length must be at least 2, got {}",
                self.min_track_length
            ));
        }
        self.triangulation.validate()?;
        self.monitor.validate()?;
        self.imu_checks.validate()?;
        self.prior_check.validate()?;
        self.reinitialization.validate()?;
        self.init.validate()
    }
}

/// Settings of the multi-view Gauss-Newton triangulation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TriangulationConfig {
    /// Gauss-Newton iterations at most.
    pub max_iterations: usize,
    /// Largest condition number of the whitened Gauss-Newton normal matrix in inverse-depth
    /// coordinates `[alpha, beta, rho]`; about `1 / b^2` for a baseline `b` (m) across the ray.
    pub max_condition: f64,
    /// Nearest accepted depth in the anchor camera (m).
    pub min_depth: f64,
    /// Farthest accepted depth in the anchor camera (m).
    pub max_depth: f64,
}

impl Default for TriangulationConfig {
    fn default() -> Self {
        Self {
            max_iterations: 10,
            max_condition: 1e5,
            min_depth: 0.2,
            max_depth: 100.0,
        }
    }
}

impl TriangulationConfig {
    fn validate(&self) -> Result<(), String> {
        let ok = self.max_iterations > 0
            && self.max_condition > 1.0
            && self.min_depth > 0.0
            && self.max_depth > self.min_depth;
        ok.then_some(()).ok_or_else(|| {
            format!("triangulation settings need max_iterations > 0, max_condition > 1, 0 < min_depth < max_depth: {self:?}")
        })
    }
}

/// How the IMU state is initialized.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InitMode {
    /// The true IMU state at the first ground-truth time covered by the IMU.
    GroundTruth,
    /// At rest: gravity direction and gyro bias from the mean IMU reading over `static_duration`,
    /// zero velocity, position and accelerometer bias, yaw zero.
    Static,
}

/// Initial IMU state: its source and 1-sigma per block (the calibration prior is sensor.toml's).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitConfig {
    pub mode: InitMode,
    /// Seconds of IMU data averaged by the static initialization.
    pub static_duration: f64,
    pub sigma: ImuSigmas,
}

impl Default for InitConfig {
    fn default() -> Self {
        Self {
            mode: InitMode::GroundTruth,
            static_duration: 1.0,
            sigma: ImuSigmas::default(),
        }
    }
}

impl InitConfig {
    fn validate(&self) -> Result<(), String> {
        let s = &self.sigma;
        let all = [s.theta, s.b_g, s.v, s.b_a, s.p];
        if !all.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Err(format!("initial sigmas must be positive: {s:?}"));
        }
        if !(self.static_duration.is_finite() && self.static_duration > 0.0) {
            return Err("init.static_duration must be positive".into());
        }
        Ok(())
    }
}

/// Initial 1-sigma of the IMU state blocks (isotropic per block).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuSigmas {
    /// Orientation (rad).
    pub theta: f64,
    /// Gyro bias (rad/s).
    pub b_g: f64,
    /// Velocity (m/s).
    pub v: f64,
    /// Accelerometer bias (m/s^2).
    pub b_a: f64,
    /// Position (m).
    pub p: f64,
}

impl Default for ImuSigmas {
    fn default() -> Self {
        Self {
            theta: 1e-3,
            b_g: 1e-3,
            v: 1e-2,
            b_a: 1e-2,
            p: 1e-3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_paper_setup_and_unknown_keys_are_rejected() {
        let c: MsckfConfig = toml::from_str("").unwrap();
        assert_eq!(c, MsckfConfig::default());
        assert_eq!((c.window, c.fej), (11, true));
        let partial: MsckfConfig =
            toml::from_str("fej = false\n[estimate]\ntime_offset = false").unwrap();
        assert!(!partial.fej && !partial.estimate.time_offset && partial.estimate.rotation);
        assert!(toml::from_str::<MsckfConfig>("windw = 3").is_err());
        let fixed = MsckfConfig {
            calibrate: false,
            ..MsckfConfig::default()
        };
        assert!(!fixed.estimated_blocks().rotation);
    }

    #[test]
    fn validation_rejects_meaningless_values() {
        assert!(MsckfConfig::default().validate().is_ok());
        let bad = [
            MsckfConfig {
                window: 1,
                ..MsckfConfig::default()
            },
            MsckfConfig {
                chi2_confidence: 1.0,
                ..MsckfConfig::default()
            },
            MsckfConfig {
                min_track_length: 1,
                ..MsckfConfig::default()
            },
        ];
        for c in bad {
            assert!(c.validate().is_err(), "{c:?}");
        }
    }
}
