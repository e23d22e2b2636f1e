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
//! What a restart discards is re-gained, early in the run, by the replay
//! ([`crate::replay`], `restart_replay_horizon`): a restart within the horizon re-runs the
//! smoother from its start at the current estimate, so that the data before the restart count
//! again, linearized anew.
//!
//! So after a restart the calibration keeps restarting while it converges, by the rule shared
//! with the MSCKF, [`vicalib_shared::restart::Recovery`]: the solve after a restart gives the
//! reference, the estimate and its marginal covariance (the window's data and the restart prior;
//! the prior holds nothing else of the calibration), and a restart follows when a later estimate
//! leaves the reference's 99.9% chi-squared region. The window's own covariance is then the
//! convergence criterion. A run without a report never restarts: nothing changes there.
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

#[cfg(test)]
mod tests {
    use crate::test_data::random_with_faults;
    use crate::{Smoother, SmootherConfig};
    use vicalib_shared::dataset::Dataset;
    use vicalib_shared::geometry::rotation_error;
    use vicalib_shared::sim::FaultConfig;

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
    /// the prior 10 sigma off with the initial prior only removed and with the rule (and its
    /// replay, `replay.rs`: 0.038 deg, 3.5 mm, +0.16 ms after one restart). About 30 s:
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
