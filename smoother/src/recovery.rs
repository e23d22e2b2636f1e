//! The smoother's recovery from a calibration the data reject
//! (`[smoother] restart_calibration_on_inconsistency`).
//!
//! At a report of the rejection check (which ones: below) the calibration restarts: the
//! marginalization prior becomes its marginal on the keyframes plus an independent calibration
//! prior at the restart sigmas (`vicalib_shared::restart::RESTART_SIGMAS`), centred at the current estimate
//! ([`crate::prior::Prior::restart_calibration`]). That removes the initial calibration prior,
//! centred on the rejected guess, and with it every piece of calibration information marginalized
//! so far, all linearized at calibrations the data rejected: a marginalized factor keeps the
//! Jacobian of the estimate it was marginalized at, and information gathered `e` away from the
//! optimum moves the prior's minimum by `O(e^2)` (the residual's second-order term), which no
//! later relinearization of the window undoes. Removing only the initial prior left that part:
//! measured on the fault test's seed (`isolate_the_bias`), restarting the calibration once more
//! at 10 or 20 s, when the estimate was near the truth, removed the rotation and `t_d` bias
//! (0.097 deg, +1.00 ms to 0.027 deg, -0.22 ms and 0.015 deg, -0.58 ms), and the run restarted
//! at 20 s ended where the clean run restarted at 20 s ends (8.9 against 8.0 mm, -0.58 against
//! -0.63 ms, 0.015 against 0.013 deg).
//!
//! So after a restart the calibration keeps restarting while it converges, by this rule: the solve
//! after a restart gives the reference, the estimate `c_r` and its marginal covariance `S_r` (the
//! window's data and the restart prior; the prior holds nothing else of the calibration); at every
//! later step the estimate `c` is tested,
//!
//! ```text
//!     d^2 = e^T S_r^-1 e,   e = c [-] c_r   (rotation, translation, time offset; estimated blocks)
//! ```
//!
//! and a restart follows when `d^2` exceeds the chi-squared quantile of the estimated dimensions at
//! 99.9% ([`RESTART_QUANTILE`]). Reason: the information in the prior was all linearized since the
//! reference, at estimates the data then moved beyond the reference's own uncertainty: the
//! linearization points were wrong by more than the information they carry can tell. For a
//! consistent estimator `c - c_r` has covariance `S_r - S` (the later estimate's information
//! contains the reference's), below `S_r`, so a converged run leaves the region only by chance
//! (0.1% at one step, about twice that over a run by the reflection principle) and the restarts
//! stop; while the calibration converges from a rejected guess each step moves it by more than the
//! window alone knows, so the calibration information is kept out of the prior until it has
//! settled within the window's uncertainty (the window's own covariance is the convergence
//! criterion). A run without a report never restarts: nothing
//! changes there.
//!
//! Which reports restart: the first report of the run when it comes on the rejection check's
//! first full window of frames (`prior_check.frames` frames with tested features, the earliest it
//! can report), and every report after a restart. A report then says the data rejected the initial
//! estimate from the start, which is what a wrong initial calibration does. A first report later in
//! the run says the data accepted the estimate for a while and then something changed, such as a
//! burst of outlier tracks that the gate alone lets into the window (on the outlier test's data:
//! reports at 11.3 s, 51% rejected, and 13.3 s, 92%). There the calibration's marginalized
//! information is what holds the calibration against the bad tracks: restarting at those reports
//! handed the calibration to them and each restart to the next (measured: restarts from 11.3 s to
//! the end, 32.5 deg and 40 m off at the end, against 0.38 deg and 99 mm with the initial prior
//! only removed), so such a report only removes the initial prior. This part of the rule was added
//! after the restart runs of seeds 3000 to 3009 had been seen (a share threshold tried first, 90%
//! rejected, did not separate the two: the second outlier report passes it, and three of those
//! seeds' reports do not).

use crate::features::chi2_quantile;
use vicalib_shared::estimate::{CalibrationCovariance, EstimatedBlocks};
use vicalib_shared::geometry::rotation_error;
use vicalib_shared::state::Calibration;

/// The normal quantile of the restart test (99.9%, module docs).
pub(crate) const RESTART_QUANTILE: f64 = 3.09;

/// Where the recovery stands.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Recovery {
    /// No restart yet: nothing is tested.
    Idle,
    /// Restarted: the next solved estimate becomes the reference.
    Restarted,
    /// The reference estimate and its covariance.
    Watching(Calibration, Box<CalibrationCovariance>),
}

impl Recovery {
    /// After a solve with `calibration` and its marginal `covariance` (MODEL order
    /// `[theta_c, p_CI, t_d]`, zero on fixed blocks): whether the calibration must restart now
    /// (module docs). A restart sets [`Recovery::Restarted`] itself.
    pub(crate) fn must_restart(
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
                let far =
                    match distance_squared(calibration, reference, reference_covariance, estimated)
                    {
                        None => true,
                        Some((_, 0)) => false,
                        Some((d2, k)) => d2 > chi2_quantile(k, RESTART_QUANTILE),
                    };
                if far {
                    *self = Self::Restarted;
                }
                far
            }
        }
    }
}

/// `(e^T S^-1 e, dimension)` over the estimated blocks, `e = c [-] reference`; `None` when `S` is
/// not positive definite there (a reference that cannot be tested is no reference).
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
    use crate::test_data::random_with_faults;
    use crate::{Smoother, SmootherConfig};
    use vicalib_shared::dataset::Dataset;
    use vicalib_shared::geometry::Vec3;
    use vicalib_shared::sim::FaultConfig;

    /// The rule's states and its threshold: nothing before a restart, the first solve after one
    /// sets the reference, and a restart follows a move beyond the 99.9% quantile of 7 degrees of
    /// freedom (24.5 by Wilson-Hilferty) in the reference's covariance, not one within it.
    #[test]
    fn a_restart_follows_a_move_beyond_the_reference_uncertainty() {
        let estimated = EstimatedBlocks::default();
        let c = Calibration {
            r_ci: vicalib_shared::geometry::Rot3::identity(),
            p_ci: Vec3::zeros(),
            t_d: 0.0,
        };
        let sigma = 0.01;
        let covariance = CalibrationCovariance::identity() * sigma * sigma;
        let moved = |dp: f64| Calibration {
            p_ci: Vec3::new(dp, 0.0, 0.0),
            ..c
        };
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

    /// The smoother with the feature gate of the fault test (99%) and the reaction `restart`
    /// (else only the removal of the initial calibration prior, `drop_prior_on_inconsistency`).
    fn gated(restart: bool) -> SmootherConfig {
        SmootherConfig {
            feature_gate: Some(2.33),
            restart_calibration_on_inconsistency: restart,
            ..SmootherConfig::default()
        }
    }

    /// Rotation (deg), translation (mm) and time offset (ms) errors of the current calibration.
    fn errors(data: &Dataset, s: &Smoother) -> String {
        let truth = data.sensor.calibration_truth.expect("simulated");
        let c = s.calibration().expect("a window");
        format!(
            "{:.3} deg, {:.1} mm, {:+.2} ms",
            rotation_error(&truth.r_ci, &c.r_ci).norm().to_degrees(),
            1e3 * (c.p_ci - truth.p_ci).norm(),
            1e3 * (c.t_d - truth.t_d)
        )
    }

    /// A run over `data` with `config`, the prior's calibration also restarted (the prior alone,
    /// [`Smoother::restart_prior`]) at the first step at or after each of `times` (s after the
    /// first IMU sample): the final errors, the restarts of the rule, and the errors every 5 s.
    fn run(name: &str, data: &Dataset, config: &SmootherConfig, times: &[f64]) {
        let mut s = Smoother::new(data, config).expect("a smoother");
        let t0 = data.imu[0].t;
        let (mut next, mut times) = (0.0, times.iter().peekable());
        let mut line = String::new();
        for frame in &data.frames {
            if s.step(frame).expect("a step").is_none() {
                continue;
            }
            let t = frame.stamp - t0;
            if times.next_if(|&&at| t >= at).is_some() {
                line += &format!("; restarted at {t:.1} s from {}", errors(data, &s));
                s.restart_prior();
            }
            if t >= next {
                next += 5.0;
                line += &format!("; {t:.0} s: {}", errors(data, &s));
            }
        }
        let restarts: Vec<String> = s
            .calibration_restarts()
            .iter()
            .map(|t| format!("{:.1}", t - t0))
            .collect();
        println!(
            "{name}: final {}; rule's restarts at [{}] s{line}",
            errors(data, &s),
            restarts.join(", ")
        );
    }

    /// The measurement behind the rule (module docs): on the fault test's seed, the clean data and
    /// the prior 10 sigma off, each with the prior's calibration restarted once at 10 or 20 s, and
    /// the prior 10 sigma off with the initial prior only removed and with the rule. About 30 s:
    /// `cargo test -p vicalib-smoother --release --lib isolate_the_bias -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn isolate_the_bias() {
        let prior = random_with_faults(FaultConfig {
            initial_calibration_offset_sigma: 10.0,
            ..FaultConfig::default()
        });
        let clean = random_with_faults(FaultConfig::default());
        let (drop, rule) = (gated(false), gated(true));
        run("clean", &clean, &rule, &[]);
        run("clean, restarted at 10 s", &clean, &rule, &[10.0]);
        run("clean, restarted at 20 s", &clean, &rule, &[20.0]);
        run("prior off, initial prior removed", &prior, &drop, &[]);
        run(
            "prior off, removed, restarted at 10 s",
            &prior,
            &drop,
            &[10.0],
        );
        run(
            "prior off, removed, restarted at 20 s",
            &prior,
            &drop,
            &[20.0],
        );
        run("prior off, the rule", &prior, &rule, &[]);
    }
}
