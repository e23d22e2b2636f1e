//! The sigmas a calibration restarts with when the data reject it (an inconsistency report,
//! [`crate::rejection`]): the MSCKF's re-initialization (`filter/src/reinit.rs`) and the
//! smoother's calibration restart (`smoother/src/recovery.rs`) use the same ones.
//!
//! 0.3 rad and 0.05 s are the accuracy of the rate initializer ([`crate::calibration_init`]) with
//! 1 px noise at 10 Hz (translation parallax limits it: within 14 deg and 52 ms in its tests), and
//! 1 m for `p_CI`, which no restart re-estimates (its error is whatever the rejected prior's was; a
//! lever arm is rarely longer).
//!
//! After a restart both estimators keep restarting while the calibration converges, by one rule
//! ([`Recovery`]).

use crate::estimate::{CalibrationCovariance, EstimatedBlocks};
use crate::geometry::rotation_error;
use crate::state::Calibration;

/// Rotation (rad), translation (m), time offset (s).
pub const RESTART_SIGMAS: (f64, f64, f64) = (0.3, 1.0, 0.05);

/// The normal quantile of the restart test (99.9%, [`Recovery`]).
pub const RESTART_QUANTILE: f64 = 3.09;

/// The Wilson-Hilferty chi-squared quantile of `k` degrees of freedom at normal quantile `z`:
/// `k (1 - c + z sqrt(c))^3`, `c = 2 / (9 k)`.
pub fn chi2_quantile(k: usize, z: f64) -> f64 {
    let k = k as f64;
    let c = 2.0 / (9.0 * k);
    k * (1.0 - c + z * c.sqrt()).powi(3)
}

/// The rule by which a calibration, once restarted, keeps restarting while it converges (the
/// smoother's `smoother/src/recovery.rs`, the MSCKF's `filter/src/reinit.rs`).
///
/// The first estimate after a restart gives the reference, the estimate `c_r` and its marginal
/// covariance `S_r` (the data since the restart and the restart sigmas); at every later estimate
/// `c` is tested,
///
/// ```text
///     d^2 = e^T S_r^-1 e,   e = c [-] c_r   (rotation, translation, time offset; estimated blocks)
/// ```
///
/// and a restart follows when `d^2` exceeds the chi-squared quantile of the estimated dimensions
/// at 99.9% ([`RESTART_QUANTILE`]). Reason: the calibration information the estimator keeps was
/// all linearized since the reference, at estimates the data then moved beyond the reference's
/// own uncertainty: the linearization points were wrong by more than the information they carry
/// can tell. For a consistent estimator `c - c_r` has covariance `S_r - S` (the later estimate's
/// information contains the reference's), below `S_r`, so a converged run leaves the region only
/// by chance (0.1% at one step, about twice that over a run by the reflection principle) and the
/// restarts stop; while the calibration converges from a rejected guess each step moves it by
/// more than the reference knows, so the calibration information is kept out of the estimator
/// until it has settled within that uncertainty. A run without a restart never tests: nothing
/// changes there.
#[derive(Clone, Debug, PartialEq)]
pub enum Recovery {
    /// No restart yet: nothing is tested.
    Idle,
    /// Restarted: the next estimate becomes the reference.
    Restarted,
    /// The reference estimate and its covariance.
    Watching(Calibration, Box<CalibrationCovariance>),
}

impl Recovery {
    /// After an estimate `calibration` with its marginal `covariance` (MODEL order
    /// `[theta_c, p_CI, t_d]`, zero on fixed blocks): whether the calibration must restart now
    /// ([`Recovery`]). A restart sets [`Recovery::Restarted`] itself.
    pub fn must_restart(
        &mut self,
        calibration: &Calibration,
        covariance: &CalibrationCovariance,
        estimated: &EstimatedBlocks,
    ) -> bool {
        match self {
            Self::Idle => false,
            Self::Restarted => {
                *self = Self::Watching(*calibration, Box::new(*covariance));
                false
            }
            Self::Watching(reference, reference_covariance) => {
                match distance_squared(calibration, reference, reference_covariance, estimated) {
                    // A reference that cannot be tested is no reference: this estimate becomes
                    // the next one, without a restart (restarting would start a loop wherever the
                    // covariance stays singular).
                    None => {
                        *self = Self::Watching(*calibration, Box::new(*covariance));
                        false
                    }
                    Some((_, 0)) => false,
                    Some((d2, k)) => {
                        let far = d2 > chi2_quantile(k, RESTART_QUANTILE);
                        if far {
                            *self = Self::Restarted;
                        }
                        far
                    }
                }
            }
        }
    }
}

/// `(e^T S^-1 e, dimension)` over the estimated blocks, `e = c [-] reference`; `None` when `S` is
/// not positive definite there (a reference that cannot be tested is replaced, [`Recovery`]).
fn distance_squared(
    c: &Calibration,
    reference: &Calibration,
    s: &CalibrationCovariance,
    estimated: &EstimatedBlocks,
) -> Option<(f64, usize)> {
    let theta = rotation_error(&c.r_ci, &reference.r_ci);
    let p = c.p_ci - reference.p_ci;
    let mut e = [0.0; 7];
    e[..3].copy_from_slice(theta.as_slice());
    e[3..6].copy_from_slice(p.as_slice());
    e[6] = c.t_d - reference.t_d;
    let kept: Vec<usize> = [
        (estimated.rotation, 0..3),
        (estimated.translation, 3..6),
        (estimated.time_offset, 6..7),
    ]
    .into_iter()
    .filter(|(on, _)| *on)
    .flat_map(|(_, r)| r)
    .collect();
    let n = kept.len();
    let sub = nalgebra::DMatrix::from_fn(n, n, |i, j| s[(kept[i], kept[j])]);
    let e = nalgebra::DVector::from_fn(n, |i, _| e[kept[i]]);
    let chol = sub.cholesky()?;
    Some((e.dot(&chol.solve(&e)), n))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Rot3, Vec3};

    /// The calibration at the identity rotation, zero `t_d`, and `p_CI` `dp` along x.
    fn moved(dp: f64) -> Calibration {
        Calibration {
            r_ci: Rot3::identity(),
            p_ci: Vec3::new(dp, 0.0, 0.0),
            t_d: 0.0,
        }
    }

    /// The rule's states and its threshold: nothing before a restart, the first solve after one
    /// sets the reference, and a restart follows a move beyond the 99.9% quantile of 7 degrees of
    /// freedom (24.5 by Wilson-Hilferty) in the reference's covariance, not one within it.
    #[test]
    fn a_restart_follows_a_move_beyond_the_reference_uncertainty() {
        let estimated = EstimatedBlocks::default();
        let c = moved(0.0);
        let sigma = 0.01;
        let covariance = CalibrationCovariance::identity() * sigma * sigma;
        let mut idle = Recovery::Idle;
        assert!(!idle.must_restart(&moved(1.0), &covariance, &estimated));
        assert_eq!(idle, Recovery::Idle);
        let mut recovery = Recovery::Restarted;
        assert!(!recovery.must_restart(&c, &covariance, &estimated));
        assert_eq!(recovery, Recovery::Watching(c, Box::new(covariance)));
        // 4.8 sigma along one axis (23.0) stays, 5.0 sigma (25.0) restarts.
        assert!(!recovery.must_restart(&moved(4.8 * sigma), &covariance, &estimated));
        assert!(recovery.must_restart(&moved(5.0 * sigma), &covariance, &estimated));
        assert_eq!(recovery, Recovery::Restarted);
        // With only the translation estimated the quantile is of 3 dimensions (16.5): 4.5 sigma
        // (20.3) restarts, which 7 would not.
        let translation = EstimatedBlocks {
            rotation: false,
            time_offset: false,
            ..estimated
        };
        let mut recovery = Recovery::Watching(c, Box::new(covariance));
        assert!(recovery.must_restart(&moved(4.5 * sigma), &covariance, &translation));
        let mut recovery = Recovery::Watching(c, Box::new(covariance));
        assert!(!recovery.must_restart(&moved(4.5 * sigma), &covariance, &estimated));
    }

    /// A reference whose covariance is not positive definite is replaced by the next estimate
    /// and its covariance, without a restart; that one is then tested as any reference.
    #[test]
    fn a_reference_that_cannot_be_tested_is_replaced_without_a_restart() {
        let estimated = EstimatedBlocks::default();
        let c = moved(0.0);
        let singular = CalibrationCovariance::zeros();
        let covariance = CalibrationCovariance::identity() * 1e-4;
        let mut recovery = Recovery::Watching(c, Box::new(singular));
        assert!(!recovery.must_restart(&moved(1.0), &covariance, &estimated));
        assert_eq!(
            recovery,
            Recovery::Watching(moved(1.0), Box::new(covariance))
        );
        assert!(recovery.must_restart(&moved(1.1), &covariance, &estimated));
    }
}
