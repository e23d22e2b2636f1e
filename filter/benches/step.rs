//! One camera step of the MSCKF (propagation over 0.1 s of 400 Hz IMU, cloning, feature update,
//! marginalization) with 11 clones and 100 features a frame, in steady state on the random motion.
//!
//! The benchmark runs ten consecutive steps from the same filter state (their work differs with the
//! number of tracks that end); divide the reported time by ten for the mean of one step.

#[path = "../tests/common/mod.rs"]
mod common;

use common::dataset;
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use vicalib_filter::{Msckf, MsckfConfig, Start};
use vicalib_shared::trajectory::Motion;

/// Frames processed before the measured steps (the window fills after 11).
const WARM_UP_FRAMES: usize = 50;
/// Camera steps per benchmark iteration.
const STEPS: usize = 10;

fn camera_steps(c: &mut Criterion) {
    let data = dataset(Motion::Random, 8.0, 7);
    let truth = data.groundtruth[0];
    let start = Start::Known {
        t: truth.t,
        imu: truth.state,
    };
    let mut filter = Msckf::new(&MsckfConfig::default(), &data.sensor, start).expect("filter");
    let split = |frame: usize| {
        data.imu
            .partition_point(|s| s.t <= data.frames[frame].stamp)
    };
    let warm_end = split(WARM_UP_FRAMES - 1);
    for f in &data.frames[..WARM_UP_FRAMES] {
        filter.feed_frame(f.clone()).expect("frame");
    }
    for s in &data.imu[..warm_end] {
        filter.feed_imu(*s).expect("imu");
    }
    let frames = &data.frames[WARM_UP_FRAMES..WARM_UP_FRAMES + STEPS];
    let imu = &data.imu[warm_end..split(WARM_UP_FRAMES + STEPS - 1)];
    assert_eq!(filter.state().map(|s| s.clones.len()), Some(10));
    c.bench_function("10 camera steps, 11 clones, 100 features", |b| {
        b.iter_batched(
            || filter.clone(),
            |mut f| {
                for frame in frames {
                    f.feed_frame(frame.clone()).expect("frame");
                }
                for s in imu {
                    f.feed_imu(*s).expect("imu");
                }
                f
            },
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, camera_steps);
criterion_main!(benches);
