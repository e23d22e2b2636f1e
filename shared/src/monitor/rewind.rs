//! Rewinding the calibration over the classifier's latency (issue #8, `monitor.rewind`).
//!
//! A classification at time `t` describes the whole window `(t - W, t]`, and with the edge rule
//! ([`super::edges`]) a class starts only once every sub-window of it holds the class, so the
//! motion has satisfied it since its change point `tau`, at or before `t` and typically about a
//! window back ([`super::change_point`]: within the class's thresholds, then at the gyro's noise
//! level; the second step judges the history's intervals by the history's median deviation, so it
//! can land later than the window's start, up to `t` itself).
//! When a class starts holding directions `U` (orthonormal, calibration error coordinates
//! `[theta_c, p_CI, t_d]`), what the motion since `tau` did to the estimate along `U` came from a
//! motion that cannot support it. The rewind undoes it: with `c(tau)` the estimator's calibration
//! at its latest state at or before `tau` (its first state when it started later) and `c(t)` the
//! current one, the correction is
//!
//! ```text
//!     delta = U U^T (c(tau) [-] c(t)),    c(tau) [-] c(t) = [theta, p(tau) - p(t), t_d(tau) - t_d(t)],
//!     theta = -Log(R_CI(tau) R_CI(t)^T)   (MODEL.md: R = Exp(-theta) R_hat),
//! ```
//!
//! applied as the usual error-state injection (`Calibration::perturbed`), so that along the full
//! block it gives back `c(tau)` exactly and along one direction only that component changes.
//!
//! For the filter the updates since `tau` also took variance along `U` that the motion could not
//! support; [`variance_release`] gives it back: `U (U^T (P_cc(tau) - P_cc(t)) U)_+ U^T`, the PSD
//! part (a direction along which the variance grew is left alone; adding a PSD matrix keeps `P`
//! PSD). The information those updates gave along `U` is forgotten with their correction;
//! cross-covariances with the other states are kept (they are what the updates left and stay
//! consistent with the mean's other components).

use std::collections::VecDeque;

use nalgebra::{DMatrix, DVector};

use super::information::symmetric_eigen;
use crate::geometry::rotation_error;
use crate::state::Calibration;

/// Two state times closer than this (s) are the same time (a change point or the history's start
/// falls on a state up to round-off).
const SAME_TIME: f64 = 1e-6;

/// The estimator's calibration (and, for the filter, its marginal covariance `P_cc`) at one state.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationSnapshot {
    pub t: f64,
    pub calibration: Calibration,
    /// `P_cc` (7 x 7), `None` for an estimator without one (the smoother).
    pub covariance: Option<DMatrix<f64>>,
}

/// The snapshots of the last `span_s`: every state in `(t - span_s, t]` and the latest one at or
/// before `t - span_s`, so memory is bounded by the span (the classifier's history, where a change
/// point can lie).
#[derive(Clone, Debug)]
pub struct CalibrationHistory {
    span_s: f64,
    snapshots: VecDeque<CalibrationSnapshot>,
}

impl CalibrationHistory {
    pub fn new(span_s: f64) -> Self {
        Self {
            span_s,
            snapshots: VecDeque::new(),
        }
    }

    /// Adds the snapshot of the newest state (times increasing) and drops those no change point
    /// can precede any more.
    pub fn push(&mut self, snapshot: CalibrationSnapshot) {
        let start = snapshot.t - self.span_s + SAME_TIME;
        while self.snapshots.get(1).is_some_and(|s| s.t <= start) {
            self.snapshots.pop_front();
        }
        self.snapshots.push_back(snapshot);
    }

    /// The snapshot at time `tau`: the latest at or before it, or the oldest when every snapshot
    /// is later (the estimator started after `tau`: its first estimate is the nearest to `tau` it
    /// has). `None` without snapshots.
    pub fn at_or_before(&self, tau: f64) -> Option<&CalibrationSnapshot> {
        let start = tau + SAME_TIME;
        let before = self.snapshots.iter().rev().find(|s| s.t <= start);
        before.or(self.snapshots.front())
    }

    pub fn len(&self) -> usize {
        self.snapshots.len()
    }

    /// Forgets every snapshot: after the estimator restarts its calibration, the values before
    /// the restart are no change point to go back to.
    pub fn clear(&mut self) {
        self.snapshots.clear();
    }

    pub fn is_empty(&self) -> bool {
        self.snapshots.is_empty()
    }
}

/// `U U^T (then [-] now)` (module docs): the correction that takes `now` back to `then` along the
/// columns of `u` (7 x k, orthonormal).
pub fn rewind_correction(u: &DMatrix<f64>, now: &Calibration, then: &Calibration) -> DVector<f64> {
    let theta = rotation_error(&then.r_ci, &now.r_ci);
    let dp = then.p_ci - now.p_ci;
    let full = DVector::from_column_slice(&[
        theta.x,
        theta.y,
        theta.z,
        dp.x,
        dp.y,
        dp.z,
        then.t_d - now.t_d,
    ]);
    u * (u.transpose() * full)
}

/// `U (U^T (then - now) U)_+ U^T` (7 x 7, module docs): the variance the window's updates removed
/// along `u`, the PSD part. `None` if the eigensolver fails.
pub fn variance_release(
    u: &DMatrix<f64>,
    now: &DMatrix<f64>,
    then: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let lost = u.transpose() * (then - now) * u;
    let (values, vectors) = symmetric_eigen(&lost)?;
    let positive = DMatrix::from_diagonal(&values.map(|v| v.max(0.0)));
    Some(u * (&vectors * positive * vectors.transpose()) * u.transpose())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{exp_so3, Vec3};

    fn calibration(angle: f64, p: [f64; 3], t_d: f64) -> Calibration {
        Calibration {
            r_ci: exp_so3(&Vec3::new(0.3 * angle, -0.5 * angle, angle)),
            p_ci: Vec3::from(p),
            t_d,
        }
    }

    #[test]
    fn a_rewind_along_the_full_block_gives_back_the_old_calibration_and_along_one_direction_only_it(
    ) {
        let then = calibration(0.02, [0.01, 0.02, 0.03], 0.04);
        let now = calibration(-0.01, [0.012, 0.017, 0.031], 0.0395);
        let full = rewind_correction(&DMatrix::identity(7, 7), &now, &then);
        let back = now.perturbed(full.as_slice());
        assert!(rotation_error(&back.r_ci, &then.r_ci).norm() < 1e-15);
        assert!((back.p_ci - then.p_ci).norm() < 1e-15);
        assert!((back.t_d - then.t_d).abs() < 1e-15);
        // p_CI along (0, 0.6, 0.8): only that component moves, to its old value.
        let mut u = DMatrix::zeros(7, 1);
        (u[(4, 0)], u[(5, 0)]) = (0.6, 0.8);
        let one = now.perturbed(rewind_correction(&u, &now, &then).as_slice());
        assert_eq!(one.r_ci, now.r_ci);
        assert_eq!(one.t_d, now.t_d);
        let along = |c: &Calibration| 0.6 * c.p_ci.y + 0.8 * c.p_ci.z;
        let across = |c: &Calibration| 0.8 * c.p_ci.y - 0.6 * c.p_ci.z;
        assert!((along(&one) - along(&then)).abs() < 1e-15);
        assert!((across(&one) - across(&now)).abs() < 1e-15);
        assert!((along(&now) - along(&then)).abs() > 1e-3, "a real rewind");
        assert_eq!(one.p_ci.x, now.p_ci.x);
    }

    #[test]
    fn the_release_is_the_psd_part_of_the_lost_variance_along_the_directions() {
        let now = DMatrix::from_diagonal(&DVector::from_element(7, 1e-4));
        let mut then = now.clone();
        // Variance lost along p_CI y (4e-4 -> 1e-4) and gained along t_d.
        then[(4, 4)] = 4e-4;
        then[(6, 6)] = 0.5e-4;
        let mut u = DMatrix::zeros(7, 2);
        (u[(4, 0)], u[(6, 1)]) = (1.0, 1.0);
        let release = variance_release(&u, &now, &then).unwrap();
        let mut expected = DMatrix::zeros(7, 7);
        expected[(4, 4)] = 3e-4;
        assert!((&release - expected).norm() < 1e-18, "{release}");
        // Not along a direction outside U.
        let only_t_d = variance_release(&u.columns(1, 1).into_owned(), &now, &then).unwrap();
        assert!(only_t_d.norm() < 1e-18);
    }

    #[test]
    fn the_history_keeps_its_span_and_the_snapshot_at_or_before_a_time() {
        let mut history = CalibrationHistory::new(1.5);
        let snapshot = |k: usize| CalibrationSnapshot {
            t: 0.1 * k as f64,
            calibration: calibration(0.0, [0.001 * k as f64, 0.0, 0.0], 0.0),
            covariance: None,
        };
        for k in 0..=40 {
            history.push(snapshot(k));
        }
        // States at 2.5 (the window's start, up to round-off) through 4.0.
        assert_eq!(history.len(), 16);
        let start = history.at_or_before(0.1 * 40.0 - 1.5).unwrap();
        assert_eq!(start, &snapshot(25));
        // Between two states: the earlier one.
        assert_eq!(history.at_or_before(3.05), Some(&snapshot(30)));
        assert!(CalibrationHistory::new(1.5).at_or_before(3.0).is_none());
        // Started after tau (first state at 1.0, tau 0.1): the oldest.
        let mut short = CalibrationHistory::new(1.5);
        short.push(snapshot(10));
        short.push(snapshot(11));
        assert_eq!(short.at_or_before(0.1), Some(&snapshot(10)));
        // After a calibration restart: only snapshots pushed since then are rewound to.
        history.clear();
        assert!(history.at_or_before(2.5).is_none());
        history.push(snapshot(41));
        assert_eq!(history.at_or_before(2.6), Some(&snapshot(41)));
    }
}
