//! The window of the `window` benchmark, shared with the `window_solves` example (callgrind).

use vicalib_shared::dataset::Dataset;
use vicalib_shared::sim::{simulate, SimConfig};
use vicalib_smoother::{Smoother, SmootherConfig};

/// The benchmark's dataset: seed 4, `features` a frame, long enough to fill a window of `keyframes`.
pub fn dataset(features: usize, keyframes: usize) -> Dataset {
    let mut config = SimConfig {
        duration: Some(0.3 + 0.2 * keyframes as f64),
        seed: 4,
        ..SimConfig::default()
    };
    config.features.per_frame = features;
    simulate(&config).expect("simulation")
}

/// The smoother's configuration for a window of `keyframes`.
pub fn config(keyframes: usize) -> SmootherConfig {
    SmootherConfig {
        window: keyframes,
        ..SmootherConfig::default()
    }
}

/// A smoother whose window is full and has just received a new frame, not yet solved.
pub fn ready<'a>(data: &'a Dataset, config: &SmootherConfig) -> Smoother<'a> {
    let mut smoother = Smoother::new(data, config).expect("config");
    let frames = &data.frames;
    let (last, rest) = frames.split_last().expect("frames");
    for frame in rest {
        if smoother.add_frame(frame).expect("frame") {
            smoother.solve().expect("solve");
            smoother.marginalize_if_full().expect("marginalize");
        }
    }
    assert!(smoother.add_frame(last).expect("frame"));
    assert_eq!(smoother.window_len(), config.window);
    smoother
}
