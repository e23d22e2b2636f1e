//! The streaming smoother (`SmootherStream`): the same estimates as `run_smoother`, bit for bit, and
//! buffers bounded by the window however long the run.

use vicalib_shared::dataset::Dataset;
use vicalib_shared::sim::{simulate, FaultConfig, Interval, SimConfig};
use vicalib_smoother::{run_smoother_detailed, SmootherConfig, SmootherStream, StreamSizes};

/// The shared simulator's random motion over `duration` s, with global poses and `faults`.
fn data(duration: f64, faults: FaultConfig) -> Dataset {
    let config = SimConfig {
        duration: Some(duration),
        seed: 2,
        measure_global_pose: true,
        faults,
        ..SimConfig::default()
    };
    simulate(&config).unwrap()
}

/// Feeds every measurement of `data` in time order (IMU, global poses, frames), calling `each`
/// after every IMU sample, then finishes.
fn feed(stream: &mut SmootherStream, data: &Dataset, mut each: impl FnMut(&SmootherStream)) {
    let (mut frames, mut globals) = (data.frames.iter().peekable(), data.global_poses.iter());
    let mut globals = std::iter::from_fn(|| globals.next()).peekable();
    for sample in &data.imu {
        while let Some(g) = globals.next_if(|g| g.t <= sample.t) {
            stream.feed_global_pose(*g);
        }
        while let Some(f) = frames.next_if(|f| f.stamp <= sample.t) {
            stream.feed_frame(f.clone()).unwrap();
        }
        stream.feed_imu(*sample).unwrap();
        each(stream);
    }
    for f in frames {
        stream.feed_frame(f.clone()).unwrap();
    }
    stream.finish().unwrap();
}

/// A stream started, like `run_smoother`, from the last true state at or before the IMU time (at
/// the initial `t_d` guess) of the first frame within the IMU samples, the first keyframe.
fn stream_for(data: &Dataset, config: &SmootherConfig) -> SmootherStream {
    let imu_time =
        |f: &vicalib_shared::dataset::Frame| f.stamp - data.sensor.calibration_initial.guess.t_d;
    let first = data
        .frames
        .iter()
        .map(imu_time)
        .find(|t| *t >= data.imu[0].t);
    let t = first.expect("a frame within the IMU samples");
    let before = data.groundtruth.partition_point(|g| g.t <= t);
    let start = data.groundtruth[..before].last().copied();
    SmootherStream::new(&data.sensor, config, start).unwrap()
}

/// With a frozen spell and a dropout for the IMU screen and the gap check, and global poses: the
/// same estimates, final covariance and screen report as the batch run.
#[test]
fn the_stream_gives_the_estimates_of_run_smoother_bit_for_bit() {
    let faults = FaultConfig {
        imu_dropouts: vec![Interval {
            start: 4.0,
            length: 0.3,
        }],
        imu_frozen: vec![Interval {
            start: 2.0,
            length: 0.2,
        }],
        ..FaultConfig::default()
    };
    let data = data(8.0, faults);
    let config = SmootherConfig::default();
    let batch = run_smoother_detailed(&data, &config).unwrap();
    assert!(batch.faults.imu.frozen > 0 && batch.faults.imu.gaps >= 2);
    let mut stream = stream_for(&data, &config);
    feed(&mut stream, &data, |_| {});
    let estimates = stream.take_estimates();
    assert_eq!(estimates.len(), batch.history.samples.len());
    let mut pairs = estimates.iter().zip(&batch.history.samples);
    let first = pairs.position(|(a, b)| a != b);
    assert_eq!(first, None, "the first estimate that differs");
    let smoother = stream.smoother();
    assert_eq!(
        smoother.last_joint_covariance(),
        batch.history.final_covariance
    );
    assert_eq!(
        smoother.initial_covariance(),
        batch.history.initial_covariance
    );
    assert_eq!(stream.screen_report(), &batch.faults.imu);
}

/// With the prior 10 sigma off and the gate, the calibration restarts and the restarts replay
/// the run from its start (`replay.rs`), over the samples and global poses the stream has held for
/// it: still the batch run's estimates, bit for bit.
#[test]
fn the_stream_replays_a_restart_as_the_batch_run_does() {
    let faults = FaultConfig {
        initial_calibration_offset_sigma: 10.0,
        ..FaultConfig::default()
    };
    let data = data(6.0, faults);
    let config = SmootherConfig {
        feature_gate: Some(2.33),
        ..SmootherConfig::default()
    };
    let batch = run_smoother_detailed(&data, &config).unwrap();
    assert!(
        !batch.faults.calibration_restarts.is_empty(),
        "{:?}",
        batch.faults
    );
    let mut stream = stream_for(&data, &config);
    feed(&mut stream, &data, |_| {});
    assert_eq!(
        stream.smoother().calibration_restarts(),
        batch.faults.calibration_restarts
    );
    let estimates = stream.take_estimates();
    assert_eq!(estimates, batch.history.samples);
}

/// Over 24 s (240 frames, 9600 samples) the buffers stay within the window: at most the window's
/// span (11 keyframes, 1.1 s) of IMU plus the samples up to the next frame, at most one waiting
/// frame. What is held for a replay (`replay.rs`) grows with the run during the first
/// `restart_replay_horizon` seconds and is dropped after them.
#[test]
fn the_buffers_stay_bounded_by_the_window() {
    let data = data(24.0, FaultConfig::default());
    let config = SmootherConfig::default();
    let mut stream = stream_for(&data, &config);
    let mut most = StreamSizes::default();
    let mut seen = 0;
    feed(&mut stream, &data, |s| {
        let now = s.sizes();
        if now.keyframes > 0 {
            seen += 1;
            most.imu = most.imu.max(now.imu);
            most.frames = most.frames.max(now.frames);
            most.global_poses = most.global_poses.max(now.global_poses);
            most.keyframes = most.keyframes.max(now.keyframes);
            most.replay_frames = most.replay_frames.max(now.replay_frames);
        }
    });
    eprintln!("largest buffers over {seen} samples: {most:?}");
    assert!(seen > 9_000);
    let rate = data.sensor.imu.rate_hz;
    let window_span = config.window as f64 / data.sensor.camera.rate_hz;
    assert!(
        (most.imu as f64) <= (window_span + 0.2) * rate,
        "IMU buffer {} samples",
        most.imu
    );
    assert!(most.frames <= 1, "{most:?}");
    assert!(most.global_poses <= 2, "{most:?}");
    // Marginalized down to `window - 1` after every step.
    assert_eq!(most.keyframes, config.window - 1);
    assert_eq!(stream.take_estimates().len(), data.frames.len());
    let horizon = config.restart_replay_horizon;
    let camera = data.sensor.camera.rate_hz;
    assert!(
        most.replay_frames as f64 >= (horizon - 1.0) * camera
            && most.replay_frames as f64 <= (horizon + 1.0) * camera,
        "{most:?}"
    );
    let end = stream.sizes();
    assert_eq!((end.replay_frames, end.replay_imu), (0, 0), "{end:?}");
}
