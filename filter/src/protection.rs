//! The filter's information monitor and the protected update (issue #8, [`information`]).
//!
//! **Information received.** The calibration is constant (no process noise), so propagation,
//! cloning and marginalization leave its marginal covariance `P_cc` unchanged, and each update
//! lowers it. The information the updates of a window brought to a block `b` is then
//!
//! ```text
//!     sum over the updates of   (P_bb^+)^-1 - (P_bb^-)^-1   =   P_bb(end)^-1 - P_bb(start)^-1,
//! ```
//!
//! the exact marginal information for linear-Gaussian updates (the inverse of a marginal covariance
//! is the Schur complement of the joint information onto the block). Accumulating `H^T R^-1 H`
//! projected on the calibration would instead miss the information lost to the states the filter
//! marginalizes as it goes (the clones' correlations, the process noise of the IMU states), so it
//! overstates what the calibration gains. The sum runs per update, with `P_bb^+` the covariance
//! the *optimal* gain would give: while a direction is protected the filter does not take that
//! information, but the monitor still sees it arrive, and releases the direction when it does.
//!
//! **Protection.** While directions `U` (orthonormal, calibration coordinates) are flagged, the
//! calibration rows of the gain are projected, `K_c <- (I - U U^T) K_c`: the update moves the
//! calibration only orthogonally to `U`. The covariance follows the Joseph form of that gain,
//! `P <- (I - K H) P (I - K H)^T + K K^T` (whitened noise), exact for any gain, so `P` stays
//! symmetric positive definite and `U^T P_cc U` is unchanged.
//!
//! **What is held** (`monitor.hold`): the information detector's flags (`information`, the
//! default), the directions the current motion class cannot support (`motion`: the shared online
//! classifier [`MotionHold`] over the IMU the filter was fed and its state after each frame, `R_CI`
//! its current estimate; no ground truth), or both; [`held_flags`] picks them and [`held_basis`]
//! makes the orthonormal `U`.
//!
//! **Rewind** (`monitor.rewind`, [`vicalib_shared::monitor::rewind`]): when the motion's class
//! starts holding `U`, the calibration is first taken back along `U` to its estimate at the
//! window's start, `delta = U U^T (c(t - W) [-] c(t))` injected like an update's correction, and
//! the variance the window's updates removed along `U` is given back,
//! `P_cc <- P_cc + U (U^T (P_cc(t - W) - P_cc(t)) U)_+ U^T`: that information came from a motion that
//! cannot support it, so it is forgotten with the correction (cross-covariances are kept; adding a
//! PSD matrix keeps `P` PSD, and the health check runs after it).
//!
//! [`information`]: vicalib_shared::monitor::information

use crate::error::FilterError;
use crate::health::check_health;
use crate::state::FilterState;
use crate::state_helper;
use nalgebra::{DMatrix, DVector};
use std::collections::VecDeque;
use vicalib_shared::dataset::{CalibrationPrior, SensorConfig};
use vicalib_shared::estimate::EstimatedBlocks;
use vicalib_shared::imu::ImuSample;
use vicalib_shared::monitor::information::{
    held_basis, information_from_covariance, weak_directions, CalibrationBlock, InformationFlag,
    InformationMonitorConfig, ReferenceSigmas, CALIBRATION_DIM,
};
use vicalib_shared::monitor::online::{held_flags, MotionHold};
use vicalib_shared::monitor::StateSample;
use vicalib_shared::state::index;

/// The calibration covariance `P_cc` (7 x 7) around one update.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationChange {
    pub before: DMatrix<f64>,
    /// After the update with the optimal gain (whether or not the applied gain was projected).
    pub after_optimal: DMatrix<f64>,
}

fn calibration_covariance(state: &FilterState) -> DMatrix<f64> {
    state
        .covariance
        .view(
            (index::THETA_C, index::THETA_C),
            (CALIBRATION_DIM, CALIBRATION_DIM),
        )
        .into_owned()
}

/// The EKF update of [`state_helper::update`] (same arguments), with the calibration held along the
/// columns of `held` (`7 x k`, orthonormal; module docs) when given and not empty.
pub fn update(
    state: &mut FilterState,
    first: usize,
    h: &DMatrix<f64>,
    r: &DVector<f64>,
    what: &'static str,
    held: Option<&DMatrix<f64>>,
) -> Result<CalibrationChange, FilterError> {
    let before = calibration_covariance(state);
    match held.filter(|u| u.ncols() > 0) {
        None => {
            state_helper::update(state, first, h, r, what)?;
            Ok(CalibrationChange {
                before,
                after_optimal: calibration_covariance(state),
            })
        }
        Some(u) => protected_update(state, first, h, r, what, u, before),
    }
}

/// The update with the projected gain and its Joseph covariance, with `R = I`:
/// `P <- P - K (H P) - (K (H P))^T + K S K^T`, `S = H P H^T + I`, `K = (H P)^T S^-1`.
fn protected_update(
    state: &mut FilterState,
    first: usize,
    h: &DMatrix<f64>,
    r: &DVector<f64>,
    what: &'static str,
    u: &DMatrix<f64>,
    before: DMatrix<f64>,
) -> Result<CalibrationChange, FilterError> {
    let (hp, chol) = state_helper::innovation(state, first, h, what)?;
    let mut k = chol.solve(&hp).transpose();
    let c = index::THETA_C;
    let optimal_c = k.rows(c, CALIBRATION_DIM) * hp.columns(c, CALIBRATION_DIM);
    let mut after_optimal = &before - optimal_c;
    after_optimal = 0.5 * (&after_optimal + after_optimal.transpose());
    let k_c = k.rows(c, CALIBRATION_DIM).into_owned();
    let projected = &k_c - u * (u.transpose() * &k_c);
    k.rows_mut(c, CALIBRATION_DIM).copy_from(&projected);
    let khp = &k * &hp;
    let p = &mut state.covariance;
    *p -= &khp;
    *p -= khp.transpose();
    let kl = &k * chol.l();
    *p += &kl * kl.transpose();
    state.symmetrize();
    let dx = &k * r;
    state.correct(&dx);
    Ok(CalibrationChange {
        before,
        after_optimal,
    })
}

/// The per-block information of one update and its IMU time.
#[derive(Clone, Debug)]
struct Received {
    t: f64,
    blocks: [Option<DMatrix<f64>>; 3],
}

/// The sliding window of received information, the verdicts and the held directions.
#[derive(Clone, Debug)]
pub struct InformationMonitor {
    config: InformationMonitorConfig,
    estimated: EstimatedBlocks,
    reference: ReferenceSigmas,
    window: VecDeque<Received>,
    /// The flags of the latest verdict.
    current: Vec<InformationFlag>,
    /// Every flag raised, in time order (the motion's held directions among them).
    flags: Vec<InformationFlag>,
    /// The motion classifier, when protection holds the motion's directions.
    motion: Option<MotionHold>,
}

impl InformationMonitor {
    /// After a calibration restart: the motion hold's rewind forgets the values before it.
    pub fn forget_calibration_history(&mut self) {
        if let Some(motion) = self.motion.as_mut() {
            motion.forget_calibration_history();
        }
    }

    /// A monitor of the `estimated` blocks, relative to `prior` unless `config.reference` is set.
    pub fn new(
        config: InformationMonitorConfig,
        estimated: EstimatedBlocks,
        prior: &CalibrationPrior,
    ) -> Self {
        Self {
            config,
            estimated,
            reference: config.reference_sigmas(prior),
            window: VecDeque::new(),
            current: Vec::new(),
            flags: Vec::new(),
            motion: None,
        }
    }

    /// [`InformationMonitor::new`] with the motion's hold when `config.hold` asks for it, for the
    /// filter's `sensor` (prior, IMU, camera rate) with its global poses when `global_pose`.
    pub fn for_sensor(
        config: InformationMonitorConfig,
        estimated: EstimatedBlocks,
        sensor: &SensorConfig,
        global_pose: bool,
    ) -> Self {
        Self {
            motion: MotionHold::for_estimator(&config, sensor, global_pose, estimated),
            ..Self::new(config, estimated, &sensor.calibration_initial)
        }
    }

    /// The directions to hold (`7 x k`), when protection is on and something is held
    /// ([`held_flags`]).
    pub fn held(&self) -> Option<DMatrix<f64>> {
        let motion = self.motion.as_ref().map_or(&[][..], MotionHold::current);
        let held = held_flags(&self.config, &self.current, motion);
        (!held.is_empty()).then(|| held_basis(&held))
    }

    /// Gives the motion classifier the IMU samples of `imu` up to `t` (no-op without it).
    pub fn feed_imu(&mut self, imu: &[ImuSample], t: f64) {
        if let Some(motion) = self.motion.as_mut() {
            motion.push_imu_until(imu, t);
        }
    }

    /// Gives the motion classifier the filter's state (after a frame's update) and records the
    /// directions its class now holds, rewinding the calibration along them when the class starts
    /// holding them and `monitor.rewind` is on (module docs; no-op without the classifier).
    pub fn record_state(
        &mut self,
        imu: &[ImuSample],
        state: &mut FilterState,
    ) -> Result<(), FilterError> {
        let Some(motion) = self.motion.as_mut() else {
            return Ok(());
        };
        let t = state.t;
        motion.push_imu_until(imu, t);
        let sample = StateSample {
            t,
            state: state.imu,
        };
        let held = motion.push_state(sample, &state.calibration.r_ci);
        self.flags.extend_from_slice(held);
        let p_cc = calibration_covariance(state);
        if let Some(rewind) = motion.rewind(t, &state.calibration, Some(&p_cc)) {
            state.calibration = state.calibration.perturbed(rewind.delta.as_slice());
            if let Some(release) = &rewind.release {
                let c = index::THETA_C;
                let mut block = state
                    .covariance
                    .view_mut((c, c), (CALIBRATION_DIM, CALIBRATION_DIM));
                block += release;
            }
            state.symmetrize();
            check_health(state)?;
            self.flags.extend(rewind.flags);
        }
        Ok(())
    }

    /// The flags of the latest verdict.
    pub fn current(&self) -> &[InformationFlag] {
        &self.current
    }

    /// Every flag raised so far (one per weak direction per verdict).
    pub fn flags(&self) -> &[InformationFlag] {
        &self.flags
    }

    pub fn take_flags(&mut self) -> Vec<InformationFlag> {
        std::mem::take(&mut self.flags)
    }

    /// Adds the information of the update at IMU time `t` and gives the verdict on the updates of
    /// the last `config.window` seconds (`(t - window, t]`).
    pub fn record(&mut self, t: f64, change: &CalibrationChange) {
        let blocks = CalibrationBlock::ALL.map(|block| {
            if !block.is_estimated(&self.estimated) {
                return None;
            }
            let r = block.range();
            let marginal = |p: &DMatrix<f64>| {
                information_from_covariance(&p.view((r.start, r.start), (r.len(), r.len())).into())
            };
            Some(marginal(&change.after_optimal)? - marginal(&change.before)?)
        });
        self.window.push_back(Received { t, blocks });
        while self
            .window
            .front()
            .is_some_and(|e| e.t <= t - self.config.window)
        {
            self.window.pop_front();
        }
        self.current.clear();
        for (b, block) in CalibrationBlock::ALL.into_iter().enumerate() {
            if !block.is_estimated(&self.estimated) {
                continue;
            }
            let size = block.range().len();
            let mut sum = DMatrix::zeros(size, size);
            for e in &self.window {
                if let Some(m) = &e.blocks[b] {
                    sum += m;
                }
            }
            let prior = self.reference.information(block);
            if let Some(weak) = weak_directions(t, block, &sum, &prior, self.config.ratio) {
                self.current.extend(weak);
            }
        }
        self.flags.extend_from_slice(&self.current);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::CLONES;
    use crate::state_helper::add_clone;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use vicalib_shared::geometry::{exp_so3, Rot3, Vec3};
    use vicalib_shared::state::{Calibration, ImuState};

    fn state(rng: &mut ChaCha8Rng) -> FilterState {
        let a = DMatrix::from_fn(CLONES, CLONES, |_, _| rng.random_range(-1.0..1.0));
        let p = &a * a.transpose() + DMatrix::identity(CLONES, CLONES) * 0.1;
        let imu = ImuState::at_rest(
            exp_so3(&Vec3::new(0.3, -0.2, 0.5)),
            Vec3::new(1.0, 2.0, 0.0),
        );
        let calibration = Calibration {
            r_ci: Rot3::identity(),
            p_ci: Vec3::zeros(),
            t_d: 0.0,
        };
        let mut s = FilterState::new(0.0, imu, calibration, p);
        add_clone(&mut s, 0, 0.0, &Vec3::new(0.1, 0.2, -0.3));
        s
    }

    #[test]
    fn the_protected_update_is_the_joseph_form_and_holds_the_flagged_directions() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut s = state(&mut rng);
        let n = s.dim();
        let (first, w, m) = (index::THETA_C, n - index::THETA_C, 8);
        let h = DMatrix::from_fn(m, w, |_, _| rng.random_range(-1.0..1.0));
        let r = DVector::from_fn(m, |_, _| rng.random_range(-1.0..1.0));
        // p_CI along (0, 0.6, 0.8) and t_d.
        let mut u = DMatrix::zeros(7, 2);
        (u[(4, 0)], u[(5, 0)], u[(6, 1)]) = (0.6, 0.8, 1.0);
        let p0 = s.covariance.clone();
        let before = s.clone();
        let change = update(&mut s, first, &h, &r, "test", Some(&u)).unwrap();

        // The explicit Joseph form of the projected gain.
        let mut h_full = DMatrix::zeros(m, n);
        h_full.view_mut((0, first), (m, w)).copy_from(&h);
        let sm = &h_full * &p0 * h_full.transpose() + DMatrix::identity(m, m);
        let mut k = &p0 * h_full.transpose() * sm.try_inverse().unwrap();
        let optimal = &p0 - &k * &h_full * &p0;
        let mut pi = DMatrix::identity(n, n);
        let uu = &u * u.transpose();
        let mut block = pi.view_mut((first, first), (7, 7));
        block -= &uu;
        k = &pi * k;
        let ikh = DMatrix::identity(n, n) - &k * &h_full;
        let joseph = &ikh * &p0 * ikh.transpose() + &k * k.transpose();
        assert!((&s.covariance - &joseph).norm() < 1e-10 * joseph.norm());
        assert_eq!(s.covariance, s.covariance.transpose());
        // A fresh clone copies rows of P, so P is only semi-definite: no eigenvalue below round-off.
        let lowest = s.covariance.clone().symmetric_eigenvalues().min();
        assert!(lowest > -1e-12 * joseph.norm(), "P stays PSD: {lowest:e}");
        // No correction and no covariance change along the held directions.
        let dx = &k * &r;
        let dp = s.calibration.p_ci - before.calibration.p_ci;
        assert!((0.6 * dp[1] + 0.8 * dp[2]).abs() < 1e-12);
        assert!((dp - Vec3::new(dx[18], dx[19], dx[20])).norm() < 1e-12);
        assert_eq!(s.calibration.t_d, before.calibration.t_d);
        let held_before = u.transpose() * &change.before * &u;
        let held_after = u.transpose() * calibration_covariance(&s) * &u;
        assert!((held_before - held_after).norm() < 1e-10);
        // The monitor's view: the covariance the optimal gain gives.
        let optimal_c = optimal.view((first, first), (7, 7)).into_owned();
        assert!((&change.after_optimal - optimal_c).norm() < 1e-10);
    }

    #[test]
    fn without_held_directions_it_is_the_optimal_update() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut a = state(&mut rng);
        let mut b = a.clone();
        let n = a.dim();
        let h = DMatrix::from_fn(5, n, |_, _| rng.random_range(-1.0..1.0));
        let r = DVector::from_fn(5, |_, _| rng.random_range(-1.0..1.0));
        let change = update(&mut a, 0, &h, &r, "test", Some(&DMatrix::zeros(7, 0))).unwrap();
        state_helper::update(&mut b, 0, &h, &r, "test").unwrap();
        assert_eq!(a, b);
        assert_eq!(change.after_optimal, calibration_covariance(&b));
    }

    fn change(before: f64, after: f64) -> CalibrationChange {
        let mut after_m = DMatrix::identity(7, 7) * before;
        after_m[(4, 4)] = after;
        CalibrationChange {
            before: DMatrix::identity(7, 7) * before,
            after_optimal: after_m,
        }
    }

    #[test]
    fn the_monitor_flags_what_the_window_did_not_inform_after_one_window() {
        let prior = CalibrationPrior {
            guess: Calibration {
                r_ci: Rot3::identity(),
                p_ci: Vec3::zeros(),
                t_d: 0.0,
            },
            sigma_theta: 0.1,
            sigma_p: 0.1,
            sigma_t_d: 0.1,
        };
        let config = InformationMonitorConfig {
            protect: true,
            ..InformationMonitorConfig::default()
        };
        let mut monitor = InformationMonitor::new(config, EstimatedBlocks::default(), &prior);
        // Updates at 10 Hz that inform only p_CI's y axis, 1/0.0095 - 1/0.01 = 5.3 each: all seven
        // directions are weak at first, p_CI y only until its sum passes 0.1 x 100.
        for k in 0..11 {
            monitor.record(0.1 * k as f64, &change(0.01, 0.0095));
            assert_eq!(
                monitor.current().len(),
                if k == 0 { 7 } else { 6 },
                "at {k}"
            );
        }
        // The window (0, 1] holds 10 updates: p_CI y received 53, the other six directions nothing.
        let current = monitor.current();
        assert_eq!(current.len(), 6);
        assert!(current
            .iter()
            .all(|f| !(f.block == CalibrationBlock::Translation && f.direction[1].abs() > 0.5)));
        assert_eq!(monitor.held().unwrap().ncols(), 6);
        assert_eq!(monitor.flags().len(), 7 + 10 * 6);
        // A stretch without the p_CI y information flags it again once the window forgets it.
        for k in 11..22 {
            monitor.record(0.1 * k as f64, &change(0.01, 0.01));
        }
        assert_eq!(monitor.current().len(), 7);
    }
}
