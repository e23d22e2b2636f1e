//! The filter's reaction to an inconsistent calibration (`[msckf] reinitialize_on_inconsistency`):
//! when the rejection check reports, `R_CI` and `t_d` are re-estimated from the angular rates of
//! the last seconds (`vicalib_shared::calibration_init`) and the calibration restarts: its
//! covariance reset to the [`ReinitializationConfig`] sigmas, its cross-covariances with the IMU
//! state zeroed, the clones and tracks (made with the rejected calibration, whose `t_d` set the
//! clones' times) dropped. The IMU state and its covariance are kept, and so is `p_CI`. (Restarting
//! `p_CI` at the prior guess instead was tried on 20 seeds and not kept: docs/RELIABILITY.md,
//! "Over other seeds".)
//!
//! The guard (`RateComparison::accepts`) decides the values it restarts at: the candidate when
//! the rates explain it at least twice as well as the current calibration, else the current
//! values. The report says the covariance is inconsistent with the features either way; what the
//! guard can tell is only whether the rates favour the candidate's `R_CI` and `t_d` clearly. A
//! candidate they do not favour never replaces the calibration (a poor candidate can land far
//! off: 150 to 300 ms in `t_d` late in the fault tests' motion), and a filter left with a
//! covariance the features contradict keeps gating them and drifts (measured: the first form of
//! the guard, which left the filter as it was after a rejection, ended 1.0 to 5.3 m off on six
//! of 20 seeds where doing nothing ends 0.73 to 0.93 m off; docs/RELIABILITY.md). Every attempt is recorded
//! ([`Reinitialization`]).
//!
//! The updates made while the calibration was far off were linearized there, and the covariance
//! they leave is too confident about it, as the smoother's prior was (`smoother/src/recovery.rs`).
//! So with `restart_while_converging` the calibration keeps restarting after a re-initialization
//! by the smoother's rule (`vicalib_shared::restart::Recovery`): the calibration and its marginal
//! covariance `P_cc` after the first update following the restart with a full window of clones
//! are the reference, and when a later update leaves the estimate outside the reference's 99.9%
//! chi-squared region the
//! calibration restarts again at its current values, as a rejected candidate's does (the same
//! sigmas, cross-covariances zeroed, clones and tracks dropped). The rate initializer is not asked
//! again there: no report says the data reject the estimate, which the filter has just moved
//! there from the features since the restart, and the rates alone are coarser (within 14 deg and
//! 52 ms in their tests) than the features after a few seconds. Recorded in
//! `Msckf::calibration_restarts`.
//!
//! Why a full window: the smoother's reference is its solve after a restart, which holds the
//! window's data (its keyframes survive the restart). The filter's restart drops its clones, so
//! its first update after one rests on a few frames, and its `P_cc` is near the restart sigmas
//! (0.3 rad, 1 m): measured with that reference, the rule fired on 3 of the 20 seeds of
//! `fault-seeds` at 40 s and not on the test's seed, whose convergence it was meant for. With the
//! window full again (`window` clones, the first update before a marginalization) the reference
//! holds a window's data, as the smoother's does.

use crate::state::{FilterState, CLONES};
use serde::{Deserialize, Serialize};
use vicalib_shared::calibration_init::{InitError, RateCalibration, RateComparison};
use vicalib_shared::restart::RESTART_SIGMAS;
use vicalib_shared::state::{index, Calibration};

/// Settings of the re-initialization (`reinitialization` of the filter's configuration).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReinitializationConfig {
    /// Seconds of camera rates and IMU samples kept for it. Default 6.
    pub history: f64,
    /// Half-width of the `t_d` search around the current estimate, in prior sigmas of `t_d`.
    /// Default 20 (the prior can be 10 sigma off, and the correlation needs room on both sides).
    pub search_sigmas: f64,
    /// Sigmas of the restarted calibration: rotation (rad), translation (m), time offset (s);
    /// `None`: the prior's. Defaults `vicalib_shared::restart::RESTART_SIGMAS` (0.3 rad, 1 m,
    /// 0.05 s; the reasons are there).
    pub sigma_theta: Option<f64>,
    pub sigma_p: Option<f64>,
    pub sigma_t_d: Option<f64>,
    /// After a re-initialization, restart the calibration again at its current values whenever
    /// the estimate leaves the 99.9% region of the first update after the restart (module docs,
    /// `vicalib_shared::restart::Recovery`). Default off, by the criterion fixed before the
    /// measurement (default on only if no test data diverge, at least as many of the 40
    /// `fault-seeds` runs end within the clean bounds as without it, and none ends worse than no
    /// reaction): with `relinearize_updates` it gives 16 of 40 against 17; with plain updates 20,
    /// but it diverged on the `t_d`-low test data (docs/RELIABILITY.md).
    pub restart_while_converging: bool,
    /// From the first calibration restart on, iterate every MSCKF update once, linearized again
    /// at its result (one Gauss-Newton step of the iterated EKF, `crate::update_msckf`): the
    /// calibration then starts far from the optimum at the restart sigmas, where the plain
    /// update's linearization error moved the IMU state. A run without a restart is unchanged.
    /// Default on, by the same criterion as `restart_while_converging`: no test data diverge, 17
    /// of the 40 `fault-seeds` runs within the clean bounds against 16 with plain updates, and no
    /// seed worse than no reaction (with plain updates seed 3003 diverges; docs/RELIABILITY.md).
    pub relinearize_updates: bool,
}

impl Default for ReinitializationConfig {
    fn default() -> Self {
        Self {
            history: 6.0,
            search_sigmas: 20.0,
            sigma_theta: Some(RESTART_SIGMAS.0),
            sigma_p: Some(RESTART_SIGMAS.1),
            sigma_t_d: Some(RESTART_SIGMAS.2),
            restart_while_converging: false,
            relinearize_updates: true,
        }
    }
}

impl ReinitializationConfig {
    pub fn validate(&self) -> Result<(), String> {
        let values = [
            ("reinitialization.history", Some(self.history)),
            ("reinitialization.search_sigmas", Some(self.search_sigmas)),
            ("reinitialization.sigma_theta", self.sigma_theta),
            ("reinitialization.sigma_p", self.sigma_p),
            ("reinitialization.sigma_t_d", self.sigma_t_d),
        ];
        for (key, value) in values {
            if let Some(v) = value.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(format!("{key} must be a positive number, got {v}"));
            }
        }
        Ok(())
    }
}

/// One re-initialization attempt: at IMU time `t`, the calibration before it, and the candidate
/// from the rates with the guard's comparison of the two (or why there was none). Unless the
/// guard accepted the candidate ([`Reinitialization::accepted`]) the calibration restarted at
/// its old values; with no candidate (an error) the filter ran on unchanged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reinitialization {
    pub t: f64,
    pub old: Calibration,
    pub outcome: Result<(Calibration, RateCalibration, RateComparison), InitError>,
}

impl Reinitialization {
    /// Whether the candidate replaced the calibration's values.
    pub fn accepted(&self) -> bool {
        matches!(&self.outcome, Ok((_, _, comparison)) if comparison.accepts())
    }
}

/// Restarts the calibration of `state` at `calibration` with the sigmas `(theta, p, t_d)` on the
/// blocks that are estimated (`estimated[0..3]`: rotation, translation, time offset): calibration
/// rows and columns of the covariance set to that diagonal, clones removed (their rows and
/// columns dropped, as marginalizing them does).
pub fn restart_calibration(
    state: &mut FilterState,
    calibration: Calibration,
    (theta, p, t_d): (f64, f64, f64),
    estimated: [bool; 3],
) {
    state.calibration = calibration;
    state.clones.clear();
    let mut covariance = state
        .covariance
        .view((0, 0), (CLONES, CLONES))
        .clone_owned();
    let blocks = [
        (index::THETA_C, 3, theta, estimated[0]),
        (index::P_CI, 3, p, estimated[1]),
        (index::TD, 1, t_d, estimated[2]),
    ];
    for (offset, len, sigma, on) in blocks {
        covariance.rows_mut(offset, len).fill(0.0);
        covariance.columns_mut(offset, len).fill(0.0);
        if on {
            for i in offset..offset + len {
                covariance[(i, i)] = sigma * sigma;
            }
        }
    }
    state.covariance = covariance;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::{PoseClone, CLONE_DIM};
    use nalgebra::DMatrix;
    use vicalib_shared::geometry::{exp_so3, Rot3, Vec3};
    use vicalib_shared::sensors::ImuPose;
    use vicalib_shared::state::ImuState;

    #[test]
    fn settings_must_be_positive() {
        assert!(ReinitializationConfig::default().validate().is_ok());
        let bad = ReinitializationConfig {
            sigma_p: Some(-1.0),
            ..ReinitializationConfig::default()
        };
        let message = bad.validate().unwrap_err();
        assert!(message.contains("reinitialization.sigma_p"), "{message}");
    }

    #[test]
    fn the_restart_keeps_the_imu_block_and_resets_the_calibration() {
        let n = CLONES + 2 * CLONE_DIM;
        let a = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 11) as f64 * 0.1);
        let p0 = &a * a.transpose() + DMatrix::identity(n, n);
        let imu = ImuState::at_rest(Rot3::identity(), Vec3::zeros());
        let old = Calibration {
            r_ci: Rot3::identity(),
            p_ci: Vec3::zeros(),
            t_d: 0.2,
        };
        let mut state = FilterState::new(
            1.0,
            imu,
            old,
            p0.view((0, 0), (CLONES, CLONES)).clone_owned(),
        );
        let pose = ImuPose {
            r_ig: Rot3::identity(),
            p_gi: Vec3::zeros(),
        };
        state.clones.push_back(PoseClone::at_rest(0, pose));
        state.clones.push_back(PoseClone::at_rest(1, pose));
        state.covariance = p0.clone();
        let new = Calibration {
            r_ci: exp_so3(&Vec3::new(0.1, 0.0, 0.0)),
            p_ci: Vec3::new(0.1, 0.0, 0.0),
            t_d: 0.04,
        };
        restart_calibration(&mut state, new, (0.04, 1.0, 0.02), [true, true, false]);
        assert_eq!(state.calibration, new);
        assert!(state.clones.is_empty());
        let p = &state.covariance;
        assert_eq!(p.shape(), (CLONES, CLONES));
        assert_eq!(p.view((0, 0), (15, 15)), p0.view((0, 0), (15, 15)));
        assert_eq!(p.view((0, 15), (15, 7)).norm(), 0.0);
        assert_eq!(p.view((15, 0), (7, 15)).norm(), 0.0);
        let diagonal: Vec<f64> = (15..22).map(|i| p[(i, i)]).collect();
        let expected = [0.0016, 0.0016, 0.0016, 1.0, 1.0, 1.0, 0.0];
        assert!(
            diagonal
                .iter()
                .zip(expected)
                .all(|(a, b)| (a - b).abs() < 1e-15),
            "{diagonal:?}"
        );
        assert_eq!(
            p.view((15, 15), (7, 7)).norm_squared(),
            expected.iter().map(|v| v * v).sum::<f64>()
        );
    }
}
