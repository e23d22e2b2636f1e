//! Datasets of the shared simulator for the filter's tests and benchmark (paper setup of MODEL.md).

#![allow(dead_code)]

use vicalib_shared::dataset::Dataset;
use vicalib_shared::sim::{simulate, SimConfig};
use vicalib_shared::trajectory::Motion;

/// `motion` for `duration` seconds from `seed`, with the default (paper) settings.
pub fn dataset(motion: Motion, duration: f64, seed: u64) -> Dataset {
    let config = SimConfig {
        seed,
        duration: Some(duration),
        motion,
        ..SimConfig::default()
    };
    simulate(&config).expect("the default simulation runs")
}

/// As [`dataset`], with the global pose sensor on.
pub fn dataset_with_global_pose(motion: Motion, duration: f64, seed: u64) -> Dataset {
    let config = SimConfig {
        seed,
        duration: Some(duration),
        motion,
        measure_global_pose: true,
        ..SimConfig::default()
    };
    simulate(&config).expect("the default simulation runs")
}

/// `Motion::Random` for `duration` seconds from seed 0 with the sensor faults `faults`.
pub fn faulty_dataset(duration: f64, faults: vicalib_shared::sim::FaultConfig) -> Dataset {
    let config = SimConfig {
        duration: Some(duration),
        faults,
        ..SimConfig::default()
    };
    simulate(&config).expect("the default simulation runs")
}
