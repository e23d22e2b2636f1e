//! Monte-Carlo consistency on `random` (paper setup): NEES of the IMU pose in the 95% band with FEJ,
//! and no information gained along the unobservable global yaw with FEJ (some without it).

mod common;

use common::dataset;
use vicalib_filter::consistency::{consistency_run, summarize, ConsistencyReport};
use vicalib_filter::MsckfConfig;
use vicalib_shared::trajectory::Motion;

fn report(seeds: std::ops::Range<u64>, duration: f64, config: &MsckfConfig) -> ConsistencyReport {
    let runs: Vec<_> = seeds
        .map(|seed| {
            consistency_run(&dataset(Motion::Random, duration, seed), config, seed).expect("run")
        })
        .collect();
    summarize(&runs, config.fej)
}

/// Initial IMU errors large enough for the standard EKF's linearization errors to show.
fn loose_start(fej: bool) -> MsckfConfig {
    let mut config = MsckfConfig {
        fej,
        ..MsckfConfig::default()
    };
    config.init.sigma.theta = 0.02;
    config.init.sigma.v = 0.05;
    config.init.sigma.p = 0.05;
    config
}

#[test]
fn fej_filter_is_consistent_on_random_motion() {
    let r = report(0..6, 20.0, &MsckfConfig::default());
    let (lo, hi) = r.band;
    assert!((lo..=hi).contains(&r.anees_orientation), "{r:?}");
    assert!((lo..=hi).contains(&r.anees_position), "{r:?}");
    assert!(r.yaw_information_ratio <= 1.0, "{r:?}");
}

#[test]
fn fej_gains_no_yaw_information_and_the_standard_ekf_does() {
    let with = report(0..4, 20.0, &loose_start(true));
    let without = report(0..4, 20.0, &loose_start(false));
    assert!(with.yaw_information_ratio <= 1.0, "{with:?}");
    assert!(without.yaw_information_ratio > 1.2, "{without:?}");
}

/// The numbers of the report: 20 seeds of 40 s, with and without FEJ, default and loose starts
/// (about a minute in release: run with `--ignored --nocapture`).
#[test]
#[ignore]
fn consistency_numbers_over_twenty_seeds() {
    for (name, fej, config) in [
        ("default start", true, MsckfConfig::default()),
        (
            "default start",
            false,
            MsckfConfig {
                fej: false,
                ..MsckfConfig::default()
            },
        ),
        ("loose start", true, loose_start(true)),
        ("loose start", false, loose_start(false)),
    ] {
        let r = report(0..20, 40.0, &config);
        eprintln!("{name}, fej {fej}: {r:?}");
    }
}
